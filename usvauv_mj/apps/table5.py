"""``usvauv-mj table5``: the USV planners compared (paper Table V), and their Fig. 11 logs.

Every row runs the same held-out seeds (200 000 + e) with the same AUV policy (resolved once,
as ``usvauv-mj run --policy`` resolves it for the FIM planner) and differs only in how the USV
is steered: the FIM planner with each criterion (``aopt``, ``dopt``, the paper's determinant),
the USV held at the origin or at the centre, and the two learned USVs (TD3-R/S, TD3-R/D,
:mod:`usvauv_mj.planning.usv_agent`). Per episode it records the task's metrics (SDR, EC, ARPT,
SSN), the mean and 95th-percentile horizontal positioning error of each AUV for the raw USBL
fixes and for the EKF estimates (against the true positions, every step), and the USV's
distance travelled and propulsive energy; per row, mean ± std over the episodes; paired
tests of every row against FIM (``aopt``) on the same seeds.

Outputs (in ``--out``, never over a file another command made): ``table5.md``,
``table5.csv`` (means and stds), ``episodes.csv`` (every episode), ``paired.md``; with
``--log-dir``, the MCAP log of each row's first episode and ``fig11_positioning_error.png``
(drawn by :func:`usvauv_mj.apps.analysis.plot_positioning_error` from those logs; ``usvauv-mj
analyze LOGS`` draws the same figure).

USV energy: the propulsive work ``sum_i |T_i u|`` of its two propellers (thrust from the
actuator model times the surge speed over ground), sampled once per 1 s control step. It is
the useful work the propellers do on the hull (the effective power of Carlton, "Marine
Propellers and Propulsion", 4th ed. 2019, sec. 6.1), a lower bound of the shaft energy: it
counts nothing for thrust at zero speed, and the Otter model carries no propeller torque
data from which the shaft power could be computed.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["ROWS", "Row", "TableConfig", "run_row_episode", "summarise", "paired_tests",
           "format_table", "main"]


@dataclass(frozen=True)
class Row:
    """One row of the table: a name and the USV planner with its options."""

    name: str
    planner: str
    planner_kwargs: tuple = ()

    def kwargs(self) -> dict:
        return dict(self.planner_kwargs)


ROWS = (
    Row("FIM (aopt)", "fim", (("criterion", "aopt"),)),
    Row("FIM (dopt)", "fim", (("criterion", "dopt"),)),
    Row("FIM (paper det)", "fim", (("criterion", "paper"),)),
    Row("fixed origin", "fixed_origin", (("criterion", "aopt"),)),
    Row("fixed centre", "fixed_center", (("criterion", "aopt"),)),
    Row("TD3-R/S", "td3_rs", (("criterion", "aopt"),)),
    Row("TD3-R/D", "td3_rd", (("criterion", "aopt"),)),
)
"""The rows of Table V (fixed and learned rows report the ``aopt`` criterion at the USV,
for Fig. 8-style comparison; it does not steer them)."""

REFERENCE = "FIM (aopt)"
"""The row every other row is paired against."""

PAIRED_METRICS = (("SDR_Mbps", "SDR (Mbps)"), ("SSN", "SSN"), ("ARPT", "ARPT"),
                  ("raw_mean_m", "raw fix error, mean (m)"),
                  ("ekf_mean_m", "EKF error, mean (m)"),
                  ("usv_distance_m", "USV distance (m)"))


@dataclass(frozen=True)
class TableConfig:
    """A Table V run (validated)."""

    episodes: int = 10
    """Episodes per row (seeds ``seed`` .. ``seed + episodes - 1``)."""
    seed: int = 200_000
    """First held-out seed (training uses 0.., validation 100 000..)."""
    steps: int = 1000
    """Control steps per episode (paper Table II)."""
    n_auvs: int = 2
    """AUVs, 1..4."""
    sea: str = "extreme"
    """Sea preset."""
    policy: str = "auto"
    """The AUV policy of every row (``usvauv-mj run --policy``)."""
    rows: tuple = tuple(r.name for r in ROWS)
    """The rows to run (names of :data:`ROWS`)."""
    workers: int = 1
    """Episodes run in parallel (processes)."""

    def __post_init__(self) -> None:
        from usvauv_mj.hydro.seas import SEA_PRESETS
        from usvauv_mj.safeio import bounded_int

        bounded_int("episodes", self.episodes, 1, 10_000)
        bounded_int("seed", self.seed, 0, 2**32 - 1 - 10_000)
        bounded_int("steps", self.steps, 1, 1_000_000)
        bounded_int("n_auvs", self.n_auvs, 1, 4)
        bounded_int("workers", self.workers, 1, 64)
        if self.sea not in SEA_PRESETS:
            raise ValueError(f"sea = {self.sea!r}; expected one of {', '.join(SEA_PRESETS)}")
        known = [r.name for r in ROWS]
        bad = [r for r in self.rows if r not in known]
        if bad or not self.rows:
            raise ValueError(f"rows = {list(self.rows)!r}; expected names among {known}")


def _row(name: str) -> Row:
    return next(r for r in ROWS if r.name == name)


def _usv_surge_speed(physics) -> float:
    """The USV's speed over ground along its heading (m/s)."""
    sim = physics.simulation
    a = sim.index.usv_dof
    v = physics.data.ptr.qvel[a:a + 2]
    yaw = physics.usv_rpy()[2]
    return float(v[0] * math.cos(yaw) + v[1] * math.sin(yaw))


def run_row_episode(row_name: str, seed: int, cfg: TableConfig,
                    log_path: str | None = None) -> dict:
    """One episode of one row; returns its metrics and positioning statistics.

    Raises:
        FileNotFoundError, ValueError: a missing USV actor or AUV policy.
    """
    from usvauv_mj import suite
    from usvauv_mj.apps.runner import run_episode
    from usvauv_mj.policies.resolve import frozen_auv_policy

    row = _row(row_name)
    policy, description = frozen_auv_policy(cfg.policy, cfg.n_auvs, seed)
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=cfg.n_auvs, sea=cfg.sea, usv_planner=row.planner, random=seed,
        episode_steps=cfg.steps, planner_kwargs=row.kwargs()))
    n = cfg.n_auvs
    raw, ekf = [], []
    usv = {"distance": 0.0, "energy": 0.0, "prev": None}
    physics, task = env.physics, env.task
    act = physics.simulation.index.usv_act
    dt = task.config.control_timestep_s

    def on_step(_k: int) -> None:
        true = physics.auv_positions()[:, :2]
        raw.append(np.hypot(*(task.fix[:, :2] - true).T))  # NaN where no reply was detected
        ekf.append(np.hypot(*(task.estimate[:, :2] - true).T))
        p = physics.usv_position()[:2]
        usv["distance"] += float(np.hypot(*(p - usv["prev"])))
        usv["prev"] = p
        thrust = physics.data.ptr.actuator_force[act]
        usv["energy"] += float(np.sum(np.abs(thrust)) * abs(_usv_surge_speed(physics)) * dt)

    # the USV's start: after the reset, which run_episode does; on_step's first call reads it
    orig_reset = env.reset

    def reset():
        ts = orig_reset()
        usv["prev"] = physics.usv_position()[:2]
        return ts

    env.reset = reset
    meta = {"seed": seed, "task_seed": seed, "episode": 0, "table5_row": row.name,
            "policy": {"spec": cfg.policy, "name": description.split(" ")[0],
                       "description": description}}
    t0 = time.perf_counter()
    metrics, failure, steps = run_episode(env, policy, Path(log_path) if log_path else None,
                                          meta, on_step=on_step)
    wall = time.perf_counter() - t0
    from usvauv_mj.wrappers.common import close_dm_env

    close_dm_env(env)
    raw_a, ekf_a = np.asarray(raw).reshape(-1, n), np.asarray(ekf).reshape(-1, n)
    out = {"row": row.name, "planner": row.planner, "seed": seed, "steps": steps,
           "n_auvs": n, "sea": cfg.sea, "episode_steps": cfg.steps,
           "failure": failure or "", "auv_policy": _shown(description),
           "auv_policy_sha256": _policy_hash(description), "wall_s": wall,
           "SDR_Mbps": metrics["SDR_Mbps"], "EC_W": metrics["EC_W"], "ARPT": metrics["ARPT"],
           "SSN": metrics["SSN"], "usv_distance_m": usv["distance"],
           "usv_energy_kj": usv["energy"] / 1e3,
           "detected_fraction": float(np.mean(np.isfinite(raw_a)))}
    for k in range(n):
        out[f"raw_mean_m_{k}"] = float(np.nanmean(raw_a[:, k]))
        out[f"raw_p95_m_{k}"] = float(np.nanpercentile(raw_a[:, k], 95))
        out[f"ekf_mean_m_{k}"] = float(np.nanmean(ekf_a[:, k]))
        out[f"ekf_p95_m_{k}"] = float(np.nanpercentile(ekf_a[:, k], 95))
    out["raw_mean_m"] = float(np.mean([out[f"raw_mean_m_{k}"] for k in range(n)]))
    out["ekf_mean_m"] = float(np.mean([out[f"ekf_mean_m_{k}"] for k in range(n)]))
    return out


def _shown(description: str) -> str:
    """A policy description with the package's own folder written as ``usvauv_mj/``."""
    import usvauv_mj

    pkg = str(Path(usvauv_mj.__file__).resolve().parent)
    return description.replace(pkg + os.sep, "usvauv_mj/")


def _policy_hash(description: str) -> str:
    """sha256 of the AUV actor file a policy description names (``td3 (PATH)``,
    ``checkpoint PATH``), or ``""`` for a scripted policy: rows resumed from an earlier run
    must have had the same AUV policy, byte for byte."""
    from usvauv_mj.safeio import file_sha256

    path = description.split("(", 1)[1].rstrip(")") if "(" in description else (
        description.split(" ", 1)[1] if description.startswith("checkpoint ") else "")
    return file_sha256(Path(path)) if path and Path(path).is_file() else ""


def _parse(v: str):
    for t in (int, float):
        try:
            return t(v)
        except ValueError:
            pass
    return v


def read_episodes(path: Path) -> list[dict]:
    """The rows of an ``episodes.csv`` written by :func:`run_table`, typed."""
    with open(path, newline="") as f:
        return [{k: _parse(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _job(args):
    row, seed, cfg, log_path = args
    return run_row_episode(row, seed, cfg, log_path)


def table_columns(n_auvs: int) -> list[tuple[str, str]]:
    """(key, header) of the table's columns."""
    cols = [("SDR_Mbps", "SDR (Mbps)"), ("EC_W", "EC (W)"), ("ARPT", "ARPT"), ("SSN", "SSN")]
    for kind, label in (("raw", "raw USBL"), ("ekf", "EKF")):
        for stat in ("mean", "p95"):
            for k in range(n_auvs):
                cols.append((f"{kind}_{stat}_m_{k}", f"{label} {stat} AUV{k} (m)"))
    cols += [("usv_distance_m", "USV distance (m)"), ("usv_energy_kj", "USV energy (kJ)")]
    return cols


def summarise(episodes: list[dict], n_auvs: int) -> list[dict]:
    """Mean and std (ddof 1) of every column per row, in :data:`ROWS` order."""
    out = []
    for row in ROWS:
        eps = [e for e in episodes if e["row"] == row.name]
        if not eps:
            continue
        s = {"row": row.name, "planner": row.planner, "episodes": len(eps),
             "failures": sum(1 for e in eps if e["failure"])}
        for key, _ in table_columns(n_auvs):
            v = np.array([e[key] for e in eps], float)
            s[f"{key}_mean"] = float(np.mean(v))
            s[f"{key}_std"] = float(np.std(v, ddof=1)) if len(v) > 1 else 0.0
        out.append(s)
    return out


def paired_tests(episodes: list[dict], reference: str = REFERENCE) -> list[dict]:
    """Every other row against ``reference`` on the seeds both ran: per metric, the mean
    paired difference (row - reference) with its std and 95 % confidence interval, the seeds
    where the row is higher, the paired t-test's and the Wilcoxon signed-rank test's two-sided
    p-values (:func:`usvauv_mj.stats.paired_difference`; NaN where the differences do not
    vary)."""
    from usvauv_mj.stats import paired_difference

    ref = {e["seed"]: e for e in episodes if e["row"] == reference}
    out = []
    for row in ROWS:
        if row.name == reference:
            continue
        mine = {e["seed"]: e for e in episodes if e["row"] == row.name}
        seeds = sorted(set(ref) & set(mine))
        if len(seeds) < 2:
            continue
        for key, label in PAIRED_METRICS:
            a = np.array([mine[s][key] for s in seeds], float)
            b = np.array([ref[s][key] for s in seeds], float)
            ok = np.isfinite(a) & np.isfinite(b)
            p = paired_difference(a[ok], b[ok])
            out.append({"row": row.name, "metric": label, "n": p.n, "higher": p.better,
                        "diff_mean": p.mean, "diff_std": p.std, "ci_low": p.ci_low,
                        "ci_high": p.ci_high, "p_t": p.p_t, "p_wilcoxon": p.p_wilcoxon})
    return out


def _fmt(v: float) -> str:
    a = abs(v)
    return f"{v:.3f}" if a < 10 else f"{v:.1f}" if a < 1000 else f"{v:.0f}"


def format_table(summary: list[dict], n_auvs: int) -> str:
    """The Markdown table (mean ± std)."""
    cols = table_columns(n_auvs)
    lines = ["| USV | " + " | ".join(h for _, h in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for s in summary:
        cells = [f"{_fmt(s[k + '_mean'])} ± {_fmt(s[k + '_std'])}" for k, _ in cols]
        name = s["row"] + (f" ({s['failures']} failed)" if s["failures"] else "")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_paired(tests: list[dict]) -> str:
    """The paired tests as Markdown."""
    def p(v: float) -> str:
        return "–" if math.isnan(v) else f"{v:.3g}"

    lines = [f"Paired on the same seeds: each row minus {REFERENCE} (higher = seeds where the "
             "row's value is higher; 95 % CI of the mean difference from t; p: two-sided, "
             "paired t-test and Wilcoxon signed-rank; – where the differences do not vary).",
             "", "| USV | metric | n | higher | difference (mean ± std) | 95 % CI | p (t) | "
             "p (Wilcoxon) |", "|---|---|---|---|---|---|---|---|"]
    for t in tests:
        ci = ("–" if math.isnan(t["ci_low"]) else
              f"[{t['ci_low']:+.4f}, {t['ci_high']:+.4f}]")
        lines.append(f"| {t['row']} | {t['metric']} | {t['n']} | {t['higher']} | "
                     f"{t['diff_mean']:+.4f} ± {t['diff_std']:.4f} | {ci} | {p(t['p_t'])} | "
                     f"{p(t['p_wilcoxon'])} |")
    return "\n".join(lines)


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO(newline="")
    keys = list(rows[0])
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _log_name(row: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in row.lower()).strip("_") + ".mcap"


OUTPUT_FILES = ("table5.md", "table5.csv", "episodes.csv", "paired.md")


def run_table(cfg: TableConfig, out_dir: str, log_dir: str | None = None, force: bool = False,
              stream=None, resume: bool = False) -> list[Path]:
    """Runs every row's episodes and writes the outputs; returns their paths.

    With ``resume``, the episodes already in ``out_dir/episodes.csv`` (written by this
    command with the same N, sea, episode length and AUV actor file) are kept and only the
    missing (row, seed) pairs run: rows can be added later (the learned USVs once trained).

    Raises:
        FileNotFoundError, ValueError: a missing USV actor or AUV policy (before any
            episode); OutputError: an output that is not this command's to replace.
    """
    from usvauv_mj.planning.usv_agent import load_usv_actor
    from usvauv_mj.policies.resolve import frozen_auv_policy
    from usvauv_mj.safeio import OutputGuard

    stream = stream or sys.stderr
    guard = OutputGuard(out_dir, "table5", force)
    guard.check(OUTPUT_FILES + (("fig11_positioning_error.png",) if log_dir else ()))
    _, description = frozen_auv_policy(cfg.policy, cfg.n_auvs, cfg.seed)
    for name in cfg.rows:  # a missing actor fails here, before hours of episodes
        if _row(name).planner.startswith("td3_"):
            load_usv_actor(None, _row(name).planner)
    logs = {}
    if log_dir:
        lg = OutputGuard(log_dir, "table5", force)
        names = [_log_name(r) for r in cfg.rows]
        lg.check(names)
        for r, nm in zip(cfg.rows, names, strict=True):
            logs[r] = str(Path(log_dir) / f".partial-{nm}")  # moved into place when done
    jobs = [(r, cfg.seed + e, cfg, logs.get(r) if e == 0 else None)
            for e in range(cfg.episodes) for r in cfg.rows]
    kept = []
    if resume and (Path(out_dir) / "episodes.csv").exists():
        if not guard.owned("episodes.csv"):
            raise ValueError(f"--resume: {Path(out_dir) / 'episodes.csv'} was not made by "
                             "table5 (or was changed since)")
        want = dict(n_auvs=cfg.n_auvs, sea=cfg.sea, episode_steps=cfg.steps,
                    auv_policy_sha256=_policy_hash(description))
        for e in read_episodes(Path(out_dir) / "episodes.csv"):
            bad = {k: (e.get(k), v) for k, v in want.items() if e.get(k) != v}
            if bad:
                raise ValueError(f"--resume: episode {e.get('row')!r} seed {e.get('seed')} "
                                 f"of {out_dir}/episodes.csv was run with another setting "
                                 f"(found, wanted): {bad}")
            kept.append(e)
        done = {(e["row"], e["seed"]) for e in kept}
        for j in jobs:
            if j[3] is not None and (j[0], j[1]) in done:
                raise ValueError(f"--resume with --log-dir: {j[0]!r} is already in "
                                 f"{out_dir}/episodes.csv; its log would not be written")
        jobs = [j for j in jobs if (j[0], j[1]) not in done]
        print(f"table5: resuming, {len(kept)} episode(s) kept from {out_dir}/episodes.csv",
              file=stream)
    print(f"table5: {len(jobs)} episodes to run ({len(cfg.rows)} rows x {cfg.episodes}), AUV "
          f"policy {_shown(description)}, {cfg.workers} worker(s)", file=stream)
    episodes = list(kept)
    t0 = time.perf_counter()
    try:
        if not jobs:
            pass
        elif cfg.workers == 1:
            for i, job in enumerate(jobs):
                episodes.append(_job(job))
                print(f"  [{i + 1}/{len(jobs)}] {job[0]} seed {job[1]}: SDR "
                      f"{episodes[-1]['SDR_Mbps']:.3f} Mbps, EKF "
                      f"{episodes[-1]['ekf_mean_m']:.3f} m ({time.perf_counter() - t0:.0f} s)",
                      file=stream, flush=True)
        else:
            from usvauv_mj.interrupts import process_pool

            # an interrupt terminates the workers: no traceback of theirs, nothing leaked
            with process_pool(cfg.workers) as pool:
                episodes += list(pool.imap(_job, jobs))
    except BaseException:  # interrupted or failed: no unfinished log is left behind
        for tmp in logs.values():
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise
    rank = {r.name: k for k, r in enumerate(ROWS)}
    episodes.sort(key=lambda e: (e["seed"], rank[e["row"]]))
    rows_run = sorted({e["row"] for e in episodes}, key=rank.get)
    summary = summarise(episodes, cfg.n_auvs)
    tests = paired_tests(episodes)
    seeds = sorted({e["seed"] for e in episodes})
    head = (f"# Table V: USV planners (N = {cfg.n_auvs}, {cfg.sea}, episodes of {cfg.steps} "
            f"steps on seeds {seeds[0]}..{seeds[-1]}, the same AUV policy in every row: "
            f"{_shown(description)})\n\nmean ± std over the episodes of each row "
            f"({', '.join(rows_run)}); "
            f"made by `usvauv-mj table5 --episodes {cfg.episodes} --seed {cfg.seed} --steps "
            f"{cfg.steps}` (see episodes.csv for every episode)\n\n")
    files = [guard.write_text("table5.md", head + format_table(summary, cfg.n_auvs) + "\n"),
             guard.write_text("table5.csv", _csv(summary)),
             guard.write_text("episodes.csv", _csv(episodes)),
             guard.write_text("paired.md", format_paired(tests) + "\n")]
    for r, tmp in logs.items():  # the finished logs, recorded as table5's own
        if Path(tmp).exists():
            data = Path(tmp).read_bytes()
            lg.write_bytes(_log_name(r), data)
            os.unlink(tmp)
    # Fig. 11 from every row's log in log_dir (a resumed run adds its rows' logs to the
    # earlier ones)
    fig_rows = [r for r in rows_run if log_dir and lg.owned(_log_name(r))]
    if fig_rows:
        from usvauv_mj.apps import analysis
        from usvauv_mj.logging.reader import read_log

        lgs = [read_log(Path(log_dir) / _log_name(r)) for r in fig_rows]
        sums = [analysis.summarize(x) for x in lgs]
        for s, r in zip(sums, fig_rows, strict=True):
            s.label = r
        p, notes = analysis.plot_positioning_error(
            lgs, sums, Path(out_dir) / "fig11_positioning_error.png", guard)
        files += [p] if p is not None else []
        for note in notes:
            print(f"table5: {note}", file=stream)
    return files


def main(argv: list[str] | None = None) -> int:
    """The ``usvauv-mj table5`` command."""
    p = argparse.ArgumentParser(prog="usvauv-mj table5", description=__doc__.splitlines()[0])
    add_arguments(p)
    args = p.parse_args(argv)
    return run_from_args(args)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("--episodes", type=int, default=10, help="episodes per row (default 10)")
    p.add_argument("--seed", type=int, default=200_000, help="first held-out seed (200000)")
    p.add_argument("--steps", type=int, default=1000, help="steps per episode (1000)")
    p.add_argument("--n-auvs", type=int, default=2, help="AUVs (default 2)")
    p.add_argument("--sea", default="extreme", help="sea preset (default extreme)")
    p.add_argument("--policy", default="auto",
                   help="the AUV policy of every row (as run --policy; default auto)")
    p.add_argument("--rows", nargs="+", default=None, metavar="ROW",
                   help=f"rows to run (default all: {'; '.join(r.name for r in ROWS)})")
    p.add_argument("--workers", type=int, default=1, help="parallel episodes (default 1)")
    p.add_argument("--out", default="results/table5", help="output folder")
    p.add_argument("--log-dir", default=None,
                   help="write each row's first episode as MCAP here and draw Fig. 11")
    p.add_argument("--force", action="store_true",
                   help="replace outputs that table5 did not make")
    p.add_argument("--resume", action="store_true",
                   help="keep the episodes already in --out/episodes.csv (same settings and "
                        "AUV actor) and run only the missing ones")


def run_from_args(args: argparse.Namespace) -> int:
    """Runs the command from parsed options (the CLI catches the errors)."""
    cfg = TableConfig(episodes=args.episodes, seed=args.seed, steps=args.steps,
                      n_auvs=args.n_auvs, sea=args.sea, policy=args.policy,
                      rows=tuple(args.rows) if args.rows else TableConfig().rows,
                      workers=args.workers)
    files = run_table(cfg, args.out, args.log_dir, args.force, resume=args.resume)
    print((Path(args.out) / "table5.md").read_text())
    print(f"wrote {', '.join(str(f) for f in files)}")
    return 0

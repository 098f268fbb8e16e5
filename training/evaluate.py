"""Deterministic evaluation of trained and scripted policies: a table like the paper's Table III.

    # every run under runs/ plus the scripted baselines, N = 2, extreme sea, 10 episodes each
    python -m training.evaluate --runs runs/* --scripted greedy random --n-auvs 2 \
        --seas extreme --episodes 10 --out docs/eval
    # an exported actor (.npz), a checkpoint (.pt) or a run directory are all accepted
    python -m training.evaluate --policy usvauv_mj/assets/td3_n2_extreme_fim.npz

Episodes are played on held-out seeds (``--seed``, default 200 000 + i; training uses the
run's seed and validation 100 000 + i). Rows: every (policy, sea, N) combination; a learned
policy is evaluated at its own N (and, unless ``--seas`` says otherwise, its own sea and
under the other preset too). Prints Markdown, and writes ``table.md``, ``table.csv`` and
``episodes.csv`` (one row per episode) to ``--out``. ``--workers K`` plays the episodes in K
processes: every episode is a pure function of its seed (the task is reseeded and reset
before each), so the table is the same for any K (tested).
"""

from __future__ import annotations

import argparse
import csv
import glob
import io
import json
import os
import sys

if __name__ == "__main__" and not __package__:  # python training/evaluate.py: run as -m
    import os
    import runpy

    sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    runpy.run_module("training.evaluate", run_name="__main__", alter_sys=True)
    sys.exit(0)
import time
from typing import TYPE_CHECKING

import numpy as np

from usvauv_mj.apps.runner import MAX_STEPS
from usvauv_mj.apps.training_scripts import EVAL_SEED, SEA_LABEL
from usvauv_mj.hydro.seas import SEA_PRESETS
from usvauv_mj.planning.planner import RUN_PLANNERS
from usvauv_mj.policies import SCRIPTED_POLICIES, make_policy
from usvauv_mj.policies.actors import NumpyActor, load_actor
from usvauv_mj.policies.resolve import ActorPolicy
from usvauv_mj.safeio import OutputGuard, arg_int

from .episodes import play_episode

if TYPE_CHECKING:
    from usvauv_mj.suite.usv_auv import RewardWeights



def actor_from_path(path: str) -> NumpyActor:
    """A NumPy actor from an ``.npz`` export, a ``.pt`` checkpoint or a run directory (its
    ``best_actor.npz``: the best validation checkpoint, else ``actor.npz``)."""
    if os.path.isdir(path):
        for name in ("best_actor.npz", "actor.npz"):
            p = os.path.join(path, name)
            if os.path.exists(p):
                return load_actor(p)
        raise FileNotFoundError(f"{path} has no best_actor.npz or actor.npz")
    if path.endswith(".npz"):
        return load_actor(path)
    from .checkpoints import load_checkpoint_file, load_module_state
    from .config import ALGORITHMS, Config, override
    from .envs import obs_dim
    from .networks import make_actor, numpy_actor

    ck = load_checkpoint_file(path)  # weights only: a hostile file runs nothing
    data, learner = ck.get("config"), ck.get("learner")
    if not isinstance(data, dict) or not isinstance(learner, dict) or "actor" not in learner:
        raise ValueError(f"the checkpoint {path} is not a training checkpoint (no config and "
                         "learner.actor)")
    data = dict(data)
    algorithm = data.pop("algorithm", "td3")
    if algorithm not in ALGORITHMS:
        raise ValueError(f"the checkpoint {path}: algorithm = {algorithm!r}; expected one of "
                         f"{', '.join(ALGORITHMS)}")
    cfg = override(Config.defaults(algorithm), data, f"the checkpoint {path!r}")
    actor = make_actor(cfg, obs_dim(cfg.env))
    load_module_state(actor, learner["actor"], "learner.actor")
    return numpy_actor(actor, cfg)  # the same meta as the run's exported actor.npz


def auto_jobs(n_auvs: list[int], seas: list[str], seed: int) -> list[tuple]:
    """The rows of ``--policy auto``: for each N the shipped actor that
    ``usvauv_mj/assets/policies.json`` lists for it (as ``usvauv-mj run --policy auto``
    picks it), else the greedy policy, said on stderr.

    Raises:
        ValueError: a malformed manifest.
    """
    from usvauv_mj.policies.manifest import policy_for

    jobs = []
    for n in n_auvs:
        shipped = policy_for(n)
        if shipped is None:
            print(f"evaluate: --policy auto: no shipped actor for N = {n}; a greedy row "
                  "instead", file=sys.stderr)
        for sea in seas:
            if shipped is None:
                jobs.append((f"auto: greedy (no shipped actor for N = {n})",
                             ("scripted", "greedy", n, seed), n, sea))
            else:
                jobs.append((shipped.label, ("actor", shipped.path), n, sea))
    return jobs


def reward_weights(spec: str | None) -> RewardWeights:
    """``None``: the task's default reward; ``paper``: eq. 24 literally; else a JSON object of
    ``RewardWeights`` overrides (e.g. ``{"energy": 1e-4}``).

    Raises:
        ValueError: not JSON, not an object, or an unknown/invalid weight.
    """
    from usvauv_mj.suite.usv_auv import RewardWeights  # the suite imports dm_control

    if spec is None:
        return RewardWeights()
    if spec == "paper":
        return RewardWeights.paper()
    try:
        over = json.loads(spec)
    except (json.JSONDecodeError, RecursionError) as exc:
        why = exc if isinstance(exc, json.JSONDecodeError) else "nested too deep"
        raise ValueError(f"--reward {spec[:80]!r}: expected 'paper' or a JSON object "
                         f"({why})") from None
    return RewardWeights.with_overrides(over, "--reward")


def _make_env(n_auvs: int, sea: str, planner: str, steps: int, reward: RewardWeights | None,
              seed: int = 0, planner_options: tuple = ()):
    from usvauv_mj import suite
    from usvauv_mj.suite.usv_auv import RewardWeights

    return suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=n_auvs, sea=sea, usv_planner=planner, random=np.random.RandomState(seed),
        episode_steps=steps, reward=reward or RewardWeights(),
        planner_kwargs=dict(planner_options)))


def planner_options(planner: str, criterion: str | None, nit: int | None) -> tuple:
    """The FIM planner's options as sorted (key, value) pairs (``--criterion``, ``--nit``).

    Raises:
        ValueError: an option for a planner that has none, or an unknown criterion.
    """
    opts = {k: v for k, v in (("criterion", criterion), ("nit", nit)) if v is not None}
    if opts and planner != "fim":
        raise ValueError(f"--criterion/--nit are options of the fim planner, not {planner!r}")
    if "criterion" in opts:
        from usvauv_mj.planning.fim import validate_criterion

        validate_criterion(opts["criterion"])
    return tuple(sorted(opts.items()))


def evaluate(policy_fn, n_auvs: int, sea: str, planner: str, episodes: int, seed: int,
             steps: int, reward: RewardWeights | None = None) -> list[dict]:
    """Plays ``episodes`` deterministic episodes; ``policy_fn(time_step) -> action``."""
    env = _make_env(n_auvs, sea, planner, steps, reward, seed)
    return [_play(env, policy_fn, seed + i) for i in range(episodes)]


def _play(env, policy_fn, seed: int) -> dict:
    """One episode of an evaluation row: a scripted random policy reseeded per episode, and
    ``failure`` ``""`` when none (the episodes.csv column)."""
    return play_episode(env, policy_fn, seed, seed_policy=True, no_failure="")


# -- one episode of one row, in this process or a worker (envs and policies cached) ----------
_ENVS: dict = {}
_POLICIES: dict = {}


def _policy(spec: tuple):
    """``("actor", path)`` or ``("scripted", name, n_auvs, seed)`` -> ``policy_fn``."""
    if spec not in _POLICIES:
        if spec[0] == "actor":
            _POLICIES[spec] = ActorPolicy(actor_from_path(spec[1]))
        else:
            _POLICIES[spec] = make_policy(spec[1], spec[2], seed=spec[3])
    return _POLICIES[spec]


def _play_unit(unit: tuple) -> tuple[int, int, dict]:
    """``(row, episode, policy spec, n, sea, (planner, options), steps, reward, seed)`` ->
    metrics."""
    row, episode, spec, n, sea, planner, steps, reward, seed = unit
    planner, options = planner if isinstance(planner, tuple) else (planner, ())
    key = (n, sea, planner, options, steps, reward)
    if key not in _ENVS:
        _ENVS[key] = _make_env(n, sea, planner, steps, reward, seed, options)
    return row, episode, _play(_ENVS[key], _policy(spec), seed)


def _hide_no_display_warning() -> None:
    import usvauv_mj

    usvauv_mj.hide_no_display_warning()


def _init_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    _hide_no_display_warning()  # a spawned process starts with the default filters
    # (usvauv_mj.interrupts.process_pool: Ctrl-C is the parent's, SIGTERM ends it silently)


def play_all(jobs: list[tuple], planner: str | tuple, episodes: int, seed: int, steps: int,
             reward: RewardWeights, workers: int = 1, progress: bool = True) -> list[list[dict]]:
    """Every episode of every row ``(label, policy spec, n, sea)``, in ``workers`` processes,
    with a progress bar; returns the rows' episode metrics in seed order."""
    from tqdm import tqdm

    units = [(j, i, spec, n, sea, planner, steps, reward, seed + i)
             for j, (_, spec, n, sea) in enumerate(jobs) for i in range(episodes)]
    out = [[None] * episodes for _ in jobs]
    left = [episodes] * len(jobs)
    t0 = time.perf_counter()
    bar = tqdm(total=len(units), unit="episode", disable=not progress, dynamic_ncols=True,
               file=sys.stderr, desc="evaluate")
    def take(results) -> None:
        for j, i, m in results:
            out[j][i] = m
            left[j] -= 1
            bar.update(1)
            if not left[j]:
                label, _, n, sea = jobs[j]
                bar.write(f"  {label:<24} {sea:<8} N={n}: {episodes} episodes "
                          f"({time.perf_counter() - t0:.0f} s into the evaluation)",
                          file=sys.stderr)

    try:
        if workers > 1 and len(units) > 1:
            from usvauv_mj.interrupts import process_pool

            # an interrupt terminates the workers (no traceback of theirs, nothing leaked)
            with process_pool(min(workers, len(units)), _init_worker) as pool:
                take(pool.imap_unordered(_play_unit, units))
        else:
            take(map(_play_unit, units))
    finally:
        bar.close()
    return out


def _pm(values, fmt: str) -> str:
    v = np.asarray(values, float)
    return f"{v.mean():{fmt}}±{v.std():{fmt}}"


def summarise(label: str, n_auvs: int, sea: str, rows: list[dict]) -> dict:
    traj = np.asarray([r["trajectory_length_m"] for r in rows], float)
    return {
        "policy": label, "sea": SEA_LABEL.get(sea, sea), "N": n_auvs, "episodes": len(rows),
        "SDR (Mbps)": _pm([r["SDR_Mbps"] for r in rows], ".2f"),
        "EC (W)": _pm([r["EC_W"] for r in rows], ".2f"),
        "ARPT": _pm([r["ARPT"] for r in rows], ".2f"),
        "SSN": _pm([r["SSN"] for r in rows], ".1f"),
        "Trajectory lengths (m)": "(" + ", ".join(
            _pm(traj[:, k], ".0f") for k in range(traj.shape[1])) + ")",
        "collisions": _pm([r["collisions"] for r in rows], ".1f"),
        "border": _pm([r["border_violations"] for r in rows], ".1f"),
        "failures": sum(1 for r in rows if r["failure"]),
    }


def markdown(table: list[dict]) -> str:
    if not table:
        return ""
    keys = list(table[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in table]
    return "\n".join(lines)


def main(argv=None) -> list[dict]:
    _hide_no_display_warning()
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", nargs="*", default=[], help="run directories (glob patterns ok)")
    p.add_argument("--policy", nargs="*", default=[],
                   help=".npz actors or .pt checkpoints; auto: the shipped actor for each "
                        "--n-auvs (usvauv_mj/assets/policies.json), else greedy (said on "
                        "stderr)")
    p.add_argument("--scripted", nargs="*", default=list(SCRIPTED_POLICIES),
                   help="scripted baselines (default: greedy random; none: --scripted)")
    p.add_argument("--n-auvs", type=arg_int(1, 4), nargs="*", default=[2],
                   help="N for the scripted rows (learned rows use their own N)")
    p.add_argument("--seas", nargs="*", default=None,
                   help="sea presets (default: ideal extreme for scripted rows; a learned "
                        "policy's own sea plus the other preset)")
    p.add_argument("--planner", default="fim", choices=RUN_PLANNERS, help="USV planner")
    p.add_argument("--criterion", default=None, help="the fim planner's criterion: aopt "
                   "(default), dopt or paper (the paper's det J)")
    p.add_argument("--nit", type=arg_int(1, 1000), default=None,
                   help="the fim planner's differential-evolution generations (default 24)")
    p.add_argument("--episodes", type=arg_int(1, 10_000), default=10,
                   help="episodes per row (>= 10 for "
                   "the paper-style table)")
    p.add_argument("--steps", type=arg_int(1, MAX_STEPS), default=1000,
                   help="steps per episode")
    p.add_argument("--seed", type=arg_int(0, 2**32 - 1 - 10_000), default=EVAL_SEED,
                   help="first held-out seed")
    p.add_argument("--reward", default=None, help="reward of the ARPT column: the task's "
                   "default, 'paper' (eq. 24 literally) or JSON overrides")
    p.add_argument("--out", default=None, help="directory for table.md/.csv, episodes.csv")
    p.add_argument("--force", action="store_true",
                   help="replace files in --out that evaluate did not make")
    p.add_argument("--workers", type=arg_int(1, 64), default=1,
                   help="processes that play episodes in parallel (default 1; the table is "
                        "the same for any number)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    try:
        reward = reward_weights(args.reward)
    except ValueError as exc:
        p.error(str(exc))
    try:
        options = planner_options(args.planner, args.criterion, args.nit)
    except ValueError as exc:
        p.error(str(exc))
    bad = [s for s in args.seas or [] if s not in SEA_PRESETS]
    if bad:
        p.error(f"--seas {' '.join(bad)}: unknown; expected among {', '.join(SEA_PRESETS)}")
    lock = None
    if args.out:  # one writer per folder: a second evaluate (or a training run) is refused
        from usvauv_mj.safeio import FolderLock

        lock = FolderLock(args.out, "usvauv-mj evaluate").acquire()  # FolderBusyError: 2
    try:
        return _main(p, args, reward, options)
    finally:
        if lock is not None:
            lock.release()


def _main(p: argparse.ArgumentParser, args: argparse.Namespace, reward, options) -> list[dict]:
    guard = None
    if args.out:  # refuse before hours of evaluation, not after
        try:
            guard = OutputGuard(args.out, "evaluate", args.force)
            guard.check(["table.md", "table.csv", "episodes.csv"])
        except OSError as exc:
            p.error(str(exc))
    jobs = _jobs(args)
    played = play_all(jobs, (args.planner, options) if options else args.planner,
                      args.episodes, args.seed, args.steps, reward,
                      workers=args.workers, progress=not args.no_progress)
    table, episodes = [], []
    for (label, _, n, sea), rows in zip(jobs, played, strict=True):
        table.append(summarise(label, n, sea, rows))
        episodes += [_episode_row(label, n, sea, r) for r in rows]
    md = markdown(table)
    print(md)
    if guard is not None:
        _write_tables(guard, args, reward, options, md, table, episodes)
    return table


def _jobs(args: argparse.Namespace) -> list[tuple]:
    """The rows to evaluate, ``(label, policy spec, n, sea)``: the ``--runs`` and ``--policy``
    actors, ``--policy auto``'s, then the ``--scripted`` baselines.

    Raises:
        FileNotFoundError: a ``--runs`` pattern that matches nothing.
        ValueError: an unreadable ``--policy`` file, an unknown scripted policy, or nothing
            to evaluate.
    """
    jobs = []
    paths = []  # (path, named): a file named on the command line must load; a run may wait
    for pat in args.runs:
        found = sorted(glob.glob(pat))
        if not found:
            raise FileNotFoundError(f"--runs {pat}: no such run folder")
        paths += [(q, False) for q in found]
    paths += [(q, True) for q in args.policy if q != "auto"]
    if "auto" in args.policy:
        jobs += auto_jobs(args.n_auvs, args.seas or ["ideal", "extreme"], args.seed)
    skipped = []
    for path, named in paths:
        try:
            actor = actor_from_path(path)
        except Exception as exc:  # noqa: BLE001 - any unreadable policy file is named
            why = exc if isinstance(exc, FileNotFoundError | ValueError) else (
                f"{type(exc).__name__}: {exc}")
            if named:  # --policy FILE: bad input, before any episode
                raise ValueError(f"--policy {path}: {why}") from None
            print(f"evaluate: skipping {path}: {why}", file=sys.stderr)
            skipped.append(path)
            continue
        jobs += _actor_jobs(args, path, actor)
    for name in args.scripted:
        make_policy(name, 1)  # an unknown name fails before any episode
        for n in args.n_auvs:
            for sea in args.seas or ["ideal", "extreme"]:
                jobs.append((name, ("scripted", name, n, args.seed), n, sea))
    if not jobs:  # e.g. --runs whose folders hold no actor yet, and --scripted without names
        raise ValueError("nothing to evaluate" + (
            f": every run was skipped ({', '.join(skipped)})" if skipped else
            ": give --runs, --policy or --scripted"))
    return jobs


def _actor_jobs(args: argparse.Namespace, path: str, actor: NumpyActor) -> list[tuple]:
    """The rows of one learned actor: its own sea and the other preset (or ``--seas``), at
    its own N (a shared actor: at each ``--n-auvs``), labelled from its metadata."""
    meta = actor.meta
    alg = str(meta.get("algorithm", "policy")).upper()
    own = meta.get("sea", "extreme")
    seas = args.seas or [own] + [s for s in ("ideal", "extreme") if s != own]
    jobs = []
    for sea in seas:
        label = f"{alg} ({SEA_LABEL.get(own, own)}-trained)"
        if "episode" in meta:  # best_actor.npz: the best validation checkpoint
            label += f" best-val ep {meta['episode']}"
        elif "episodes" in meta:  # actor.npz: the end of training
            label += f" final ep {meta['episodes']}"
        if meta.get("label"):
            label = f"{meta['label']} ({SEA_LABEL.get(own, own)}-trained)"
        # a shared actor drives any team size: one row per --n-auvs
        for n in (args.n_auvs if actor.shared else [actor.n_agents]):
            jobs.append((label, ("actor", os.path.abspath(path)), n, sea))
    return jobs


def _episode_row(label: str, n: int, sea: str, r: dict) -> dict:
    """One row of ``episodes.csv``: an episode's metrics, the lists as JSON."""
    return dict(policy=label, sea=sea, N=n, seed=r["seed"],
                SDR_Mbps=r["SDR_Mbps"], EC_W=r["EC_W"], ARPT=r["ARPT"],
                SSN=r["SSN"], steps=r["steps"], trajectory_length_m=json.dumps(
                    [round(x, 1) for x in r["trajectory_length_m"]]),
                collisions=r["collisions"],
                border_violations=r["border_violations"],
                positioning_error_m=json.dumps(
                    [round(x, 4) for x in r["positioning_error_m"]]),
                failure=r["failure"])


def _write_tables(guard: OutputGuard, args: argparse.Namespace, reward, options: tuple,
                  md: str, table: list[dict], episodes: list[dict]) -> None:
    """``table.md`` (with the evaluation's settings), ``table.csv`` and ``episodes.csv`` in
    ``--out``; says what it wrote on the last line."""
    guard.write_text("table.md",
                     f"Deterministic evaluation, {args.episodes} episodes x {args.steps} "
                     f"steps per row, seeds {args.seed}..{args.seed + args.episodes - 1}, "
                     f"USV planner {args.planner} {dict(options) or ''}, "
                     f"reward {args.reward or 'default'} "
                     f"({reward}).\n\n{md}\n")
    for name, data in (("table.csv", table), ("episodes.csv", episodes)):
        if data:
            buf = io.StringIO(newline="")
            w = csv.DictWriter(buf, fieldnames=list(data[0]))
            w.writeheader()
            w.writerows(data)
            guard.write_text(name, buf.getvalue())
    written = [n for n, data in (("table.md", True), ("table.csv", table),
                                 ("episodes.csv", episodes)) if data]
    print(f"wrote {args.out.rstrip(os.sep)}{os.sep}: {', '.join(written)}")  # the last line


def cli(argv=None) -> int:
    """The script's command line: a failure is a one-line message and an exit status (2 bad
    input, 130 Ctrl-C, 143 SIGTERM, 1 anything else)."""
    from usvauv_mj import interrupts

    try:
        with interrupts.handled():
            main(argv)
    except KeyboardInterrupt as exc:
        print(f"evaluate.py: {interrupts.name(exc)}", file=sys.stderr)
        return interrupts.status(exc)
    except (ValueError, TypeError, OSError) as exc:
        print(f"evaluate.py: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - the CLI boundary
        if os.environ.get("USVAUV_MJ_DEBUG"):
            raise
        print(f"evaluate.py: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(cli())

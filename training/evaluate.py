"""Deterministic evaluation of trained and scripted policies: a table like the paper's Table III.

    # every run under runs/ plus the scripted baselines, N = 2, extreme sea, 10 episodes each
    python training/evaluate.py --runs runs/* --scripted greedy random --n-auvs 2 \
        --seas extreme --episodes 10 --out docs/eval
    # an exported actor (.npz), a checkpoint (.pt) or a run directory are all accepted
    python training/evaluate.py --policy usvauv_mj/assets/td3_n2_extreme_fim.npz

Episodes are played on held-out seeds (``--seed``, default 200 000 + i; training uses the
run's seed and validation 100 000 + i). Rows: every (policy, sea, N) combination; a learned
policy is evaluated at its own N (and, unless ``--seas`` says otherwise, its own sea and
under the other preset too). Prints Markdown, and writes ``table.md``, ``table.csv`` and
``episodes.csv`` (one row per episode) to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import glob
import io
import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from usvauv_mj.hydro.seas import SEA_PRESETS  # noqa: E402
from usvauv_mj.policies import SCRIPTED_POLICIES, make_policy  # noqa: E402
from usvauv_mj.runner import MAX_STEPS, RUN_PLANNERS  # noqa: E402
from usvauv_mj.safeio import OutputGuard, arg_int  # noqa: E402
from usvauv_mj.suite.usv_auv import RewardWeights  # noqa: E402
from usvauv_mj.td3_policy import NumpyActor, load_actor  # noqa: E402

SEA_LABEL = {"ideal": "ISC", "extreme": "ESC"}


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
    import torch

    ck = torch.load(path, weights_only=False)
    cfg, sd = ck["config"], ck["learner"]["actor"]
    n_layers = len({k.split(".")[1] for k in sd if k.startswith("layers.")})
    weights = [(sd[f"layers.{i}.weight"].numpy(), sd[f"layers.{i}.bias"].numpy()[:, 0, :])
               for i in range(n_layers)]
    head = "tanh_gaussian" if cfg["algorithm"] == "sac" else "tanh"
    meta = dict(algorithm=cfg["algorithm"], n_agents=cfg["env"]["n_auvs"],
                sea=cfg["env"]["sea"], usv_planner=cfg["env"]["usv_planner"])
    return NumpyActor(weights, head=head, meta=meta)


def reward_weights(spec: str | None) -> RewardWeights:
    """``None``: the task's default reward; ``paper``: eq. 24 literally; else a JSON object of
    ``RewardWeights`` overrides (e.g. ``{"energy": 1e-4}``).

    Raises:
        ValueError: not JSON, not an object, or an unknown/invalid weight.
    """
    if spec is None:
        return RewardWeights()
    if spec == "paper":
        return RewardWeights.paper()
    try:
        over = json.loads(spec)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--reward {spec!r}: expected 'paper' or a JSON object ({exc})") from None
    return RewardWeights.with_overrides(over, "--reward")


def evaluate(policy_fn, n_auvs: int, sea: str, planner: str, episodes: int, seed: int,
             steps: int, reward: RewardWeights | None = None) -> list[dict]:
    """Plays ``episodes`` deterministic episodes; ``policy_fn(time_step) -> action``."""
    from usvauv_mj import suite

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=n_auvs, sea=sea, usv_planner=planner, random=np.random.RandomState(seed),
        episode_steps=steps, reward=reward or RewardWeights()))
    rows = []
    for i in range(episodes):
        env.task.reseed(seed + i)
        if hasattr(policy_fn, "seed"):  # a scripted random policy: its own stream per episode
            policy_fn.seed = seed + i
        if hasattr(policy_fn, "reset"):
            policy_fn.reset()
        ts = env.reset()
        while not ts.last():
            ts = env.step(np.clip(policy_fn(ts), -1.0, 1.0))
        m = dict(env.task.episode_metrics())
        m["failure"] = env.task.failure or ""
        m["seed"] = seed + i
        rows.append(m)
    return rows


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
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", nargs="*", default=[], help="run directories (glob patterns ok)")
    p.add_argument("--policy", nargs="*", default=[], help=".npz actors or .pt checkpoints")
    p.add_argument("--scripted", nargs="*", default=list(SCRIPTED_POLICIES),
                   help="scripted baselines (default: greedy random; none: --scripted)")
    p.add_argument("--n-auvs", type=arg_int(1, 4), nargs="*", default=[2],
                   help="N for the scripted rows (learned rows use their own N)")
    p.add_argument("--seas", nargs="*", default=None,
                   help="sea presets (default: ideal extreme for scripted rows; a learned "
                        "policy's own sea plus the other preset)")
    p.add_argument("--planner", default="fim", choices=RUN_PLANNERS, help="USV planner")
    p.add_argument("--episodes", type=arg_int(1, 10_000), default=10,
                   help="episodes per row (>= 10 for "
                   "the paper-style table)")
    p.add_argument("--steps", type=arg_int(1, MAX_STEPS), default=1000,
                   help="steps per episode")
    p.add_argument("--seed", type=arg_int(0, 2**32 - 1 - 10_000), default=200_000,
                   help="first held-out seed")
    p.add_argument("--reward", default=None, help="reward of the ARPT column: the task's "
                   "default, 'paper' (eq. 24 literally) or JSON overrides")
    p.add_argument("--out", default=None, help="directory for table.md/.csv, episodes.csv")
    p.add_argument("--force", action="store_true",
                   help="replace files in --out that evaluate did not make")
    args = p.parse_args(argv)
    try:
        reward = reward_weights(args.reward)
    except ValueError as exc:
        p.error(str(exc))
    bad = [s for s in args.seas or [] if s not in SEA_PRESETS]
    if bad:
        p.error(f"--seas {' '.join(bad)}: unknown; expected among {', '.join(SEA_PRESETS)}")
    guard = None
    if args.out:  # refuse before hours of evaluation, not after
        try:
            guard = OutputGuard(args.out, "evaluate", args.force)
            guard.check(["table.md", "table.csv", "episodes.csv"])
        except OSError as exc:
            p.error(str(exc))

    jobs = []  # (label, policy_fn, n, sea)
    paths = [q for pat in args.runs for q in sorted(glob.glob(pat))] + list(args.policy)
    for path in paths:
        try:
            actor = actor_from_path(path)
        except Exception as exc:  # noqa: BLE001 - any unreadable policy file is skipped, named
            exc = f"{type(exc).__name__}: {exc}" if not isinstance(
                exc, FileNotFoundError | ValueError) else exc
            print(f"skipping {path}: {exc}", file=sys.stderr)
            continue
        meta = actor.meta
        alg = str(meta.get("algorithm", "policy")).upper()
        own = meta.get("sea", "extreme")
        seas = args.seas or [own] + [s for s in ("ideal", "extreme") if s != own]
        for sea in seas:
            label = f"{alg} ({SEA_LABEL.get(own, own)}-trained)"
            if "episode" in meta:  # best_actor.npz: the best validation checkpoint
                label += f" best-val ep {meta['episode']}"
            elif "episodes" in meta:  # actor.npz: the end of training
                label += f" final ep {meta['episodes']}"
            jobs.append((label, (lambda a: lambda ts: a(ts.observation["state"]))(actor),
                         actor.n_agents, sea))
    for name in args.scripted:
        for n in args.n_auvs:
            for sea in args.seas or ["ideal", "extreme"]:
                jobs.append((name, make_policy(name, n, seed=args.seed), n, sea))

    table, episodes = [], []
    for label, fn, n, sea in jobs:
        t0 = time.perf_counter()
        rows = evaluate(fn, n, sea, args.planner, args.episodes, args.seed, args.steps, reward)
        table.append(summarise(label, n, sea, rows))
        for r in rows:
            episodes.append(dict(policy=label, sea=sea, N=n, seed=r["seed"],
                                 SDR_Mbps=r["SDR_Mbps"], EC_W=r["EC_W"], ARPT=r["ARPT"],
                                 SSN=r["SSN"], steps=r["steps"], trajectory_length_m=json.dumps(
                                     [round(x, 1) for x in r["trajectory_length_m"]]),
                                 collisions=r["collisions"],
                                 border_violations=r["border_violations"],
                                 failure=r["failure"]))
        print(f"  {label:<24} {sea:<8} N={n}: {len(rows)} episodes in "
              f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)
    md = markdown(table)
    print(md)
    if guard is not None:
        guard.write_text("table.md",
                         f"Deterministic evaluation, {args.episodes} episodes x {args.steps} "
                         f"steps per row, seeds {args.seed}..{args.seed + args.episodes - 1}, "
                         f"USV planner {args.planner}, reward {args.reward or 'default'} "
                         f"({reward}).\n\n{md}\n")
        for name, data in (("table.csv", table), ("episodes.csv", episodes)):
            if data:
                buf = io.StringIO(newline="")
                w = csv.DictWriter(buf, fieldnames=list(data[0]))
                w.writeheader()
                w.writerows(data)
                guard.write_text(name, buf.getvalue())
    return table


def cli(argv=None) -> int:
    """The script's command line: a failure is a one-line message and an exit status."""
    try:
        main(argv)
    except KeyboardInterrupt:
        print("evaluate.py: interrupted", file=sys.stderr)
        return 130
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

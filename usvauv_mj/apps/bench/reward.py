"""Reward of a fixed-speed policy, the paper's eq. 24 literally vs the default (docs/task.md,
"Reward").

Not a timing: the Monte Carlo behind the docs' reward-vs-speed table. Every AUV heads
straight for its current target at one fixed speed (the action range opened down to 0 m/s,
so that holding station is a speed too); each (speed, seed) episode is played once per
reward, on the same seed, so the two rewards see the same trajectories::

    python -m usvauv_mj.apps.bench.reward     # N = 2, extreme, seeds 1 2, 1000 steps
    python -m usvauv_mj.apps.bench.reward --out reward_vs_speed.md

ARPT is summed over the AUVs (``task.episode_metrics()``). "default" is
:class:`RewardWeights` without its failure term (``failure = 0``), so that an episode that
ends early would not hide the per-step balance; a row says how many of its episodes ended
early.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import numpy as np

__all__ = ["fixed_speed_episode", "reward_vs_speed", "format_table", "main"]

SPEEDS_M_S = (0.0, 0.2, 0.4, 0.6, 0.8)


def fixed_speed_episode(speed_m_s: float, reward, n_auvs: int = 2, seed: int = 1,
                        steps: int = 1000, sea: str = "extreme") -> dict:
    """One episode of every AUV heading for its target at ``speed_m_s``.

    Returns:
        ``episode_metrics()`` plus ``terms_per_step`` (each reward term summed over the AUVs,
        mean per step) and ``ended_early``.
    """
    from usvauv_mj import suite
    from usvauv_mj.suite.actions import V_MAX_M_S
    from usvauv_mj.suite.reward import REWARD_TERMS

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=n_auvs, random=seed, episode_steps=steps, sea=sea, reward=reward,
        min_speed_m_s=0.0))
    v = np.full(n_auvs, 2.0 * speed_m_s / V_MAX_M_S - 1.0)
    ts = env.reset()
    sums, n = dict.fromkeys(REWARD_TERMS, 0.0), 0
    while not ts.last():
        d = ts.observation["target_position"] - ts.observation["position_estimate"][:, :2]
        ts = env.step(np.column_stack([v, np.arctan2(d[:, 1], d[:, 0]) / math.pi]))
        for k in REWARD_TERMS:
            sums[k] += float(np.sum(env.task.last_reward_terms[k]))
        n += 1
    out = dict(env.task.episode_metrics())
    out["terms_per_step"] = {k: x / max(n, 1) for k, x in sums.items()}
    out["ended_early"] = n < steps
    return out


def reward_vs_speed(speeds: Sequence[float] = SPEEDS_M_S, seeds: Sequence[int] = (1, 2),
                    n_auvs: int = 2, steps: int = 1000, sea: str = "extreme",
                    progress=None) -> list[dict]:
    """One row per speed: means over ``seeds`` of SSN, EC (W), ARPT under both rewards and the
    collision term's share (under the default reward; the collision weight is the paper's in
    both)."""
    from usvauv_mj.suite.reward import RewardWeights

    rewards = {"paper": RewardWeights.paper(), "default": RewardWeights(failure=0.0)}
    rows = []
    for speed in speeds:
        runs = {name: [fixed_speed_episode(speed, w, n_auvs, s, steps, sea) for s in seeds]
                for name, w in rewards.items()}
        d = runs["default"]
        terms = {f"{name}_{k}": float(np.mean([r["terms_per_step"][k] for r in rs]))
                 for name, rs in runs.items() for k in rs[0]["terms_per_step"]}
        rows.append(dict(**terms,
            speed_m_s=float(speed), n_episodes=sum(map(len, runs.values())),
            SSN=float(np.mean([r["SSN"] for r in d])),
            EC_W=float(np.mean([r["EC_W"] for r in d])),
            ARPT_paper=float(np.mean([r["ARPT"] for r in runs["paper"]])),
            ARPT_default=float(np.mean([r["ARPT"] for r in d])),
            ended_early=int(sum(r["ended_early"] for rs in runs.values() for r in rs)),
        ))
        if progress is not None:
            progress(rows[-1])
    return rows


def format_table(rows: list[dict], n_auvs: int, seeds: Sequence[int], steps: int,
                 sea: str) -> str:
    """The rows as the docs' Markdown table, with a title that states the set-up."""
    best_p = max(range(len(rows)), key=lambda i: rows[i]["ARPT_paper"])
    best_d = max(range(len(rows)), key=lambda i: rows[i]["ARPT_default"])
    lines = [
        f"Reward vs speed: N = {n_auvs}, `{sea}`, seeds {', '.join(map(str, seeds))}, "
        f"{steps} steps; every AUV heads for its target at a fixed speed (action range "
        "opened down to 0 m/s); ARPT summed over the AUVs, mean over the seeds; default = "
        "`RewardWeights(failure=0)`. Regenerate: `python -m usvauv_mj.apps.bench.reward`.",
        "",
        "| speed | SSN | EC (W) | ARPT, eq. 24 literally | ARPT, default | of which collisions "
        "| episodes ended early |",
        "|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(rows):
        p = f"{r['ARPT_paper']:.1f}"
        d = f"{r['ARPT_default']:.2f}"
        lines.append(
            f"| {r['speed_m_s']:g} m/s | {r['SSN']:.1f} | {r['EC_W']:.0f} | "
            f"{'**' + p + '**' if i == best_p else p} | {'**' + d + '**' if i == best_d else d} "
            f"| {r['default_collision']:.2f} | {r['ended_early']} of {r['n_episodes']} |")
    lines += [
        "",
        "The terms per step, summed over the AUVs (mean over the seeds):",
        "",
        "| speed | eq. 24: −0.6 d_target | eq. 24: energy | default: progress | "
        "default: uploads | default: energy | overflow | collisions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['speed_m_s']:g} m/s | {r['paper_target_distance']:.1f} | "
            f"{r['paper_energy']:.1f} | {r['default_target_distance']:.2f} | "
            f"{r['default_transmission']:.2f} | {r['default_energy']:.2f} | "
            f"{r['default_overflow']:.2f} | {r['default_collision']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    from usvauv_mj.hydro.seas import SEA_PRESETS
    from usvauv_mj.safeio import OutputError, arg_float, arg_int, check_output_file

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--speeds", type=arg_float(0.0, 1.0, unit="m/s"), nargs="+",
                   default=list(SPEEDS_M_S), help="fixed speeds (m/s, 0..1; default 0 .. 0.8)")
    p.add_argument("--seeds", type=arg_int(0, 2**31 - 1), nargs="+", default=[1, 2])
    p.add_argument("--n-auvs", type=arg_int(1, 4), default=2)
    p.add_argument("--steps", type=arg_int(1, 100_000), default=1000)
    p.add_argument("--sea", choices=list(SEA_PRESETS), default="extreme")
    p.add_argument("--out", metavar="FILE.md", help="also write the table here")
    p.add_argument("--force", action="store_true", help="replace an --out this did not make")
    a = p.parse_args(argv)
    try:
        if a.out:
            check_output_file(a.out, "bench reward", a.force)
        def progress(r: dict) -> None:
            print(f"{r['speed_m_s']:g} m/s: ARPT paper {r['ARPT_paper']:.1f}, default "
                  f"{r['ARPT_default']:.2f}", file=sys.stderr, flush=True)

        rows = reward_vs_speed(a.speeds, a.seeds, a.n_auvs, a.steps, a.sea, progress=progress)
        text = format_table(rows, a.n_auvs, a.seeds, a.steps, a.sea)
        print(text, end="")
        if a.out:
            from pathlib import Path

            from usvauv_mj.safeio import OutputGuard

            out = Path(a.out)
            OutputGuard(out.parent, "bench reward", a.force).write_text(out.name, text)
    except OutputError as exc:
        raise SystemExit(f"bench reward: {exc}") from None
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""What a target-frame actor does, by situation: its mean speed and heading actions (in the
target frame, where the greedy policy is ``[1, 0]``) binned by the distance to the AUV's
target and by whether a team-mate is within the team observation's range.

A shared actor that is greedy plus collision avoidance should show a heading action near 0
whenever no mate is near; a constant offset there is a learned habit that costs a lone AUV
path length (1 / cos of the offset).

    python -m training.action_profile usvauv_mj/assets/td3_shared_extreme_fim.npz \
        --n-auvs 1 --sea ideal --episodes 5 --seed 100000
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from usvauv_mj.apps.training_scripts import VALIDATION_SEED

__all__ = ["profile", "main", "DISTANCE_BANDS_M"]

DISTANCE_BANDS_M = (0.0, 5.0, 15.0, 40.0, math.inf)
"""Edges of the distance-to-target bands (m)."""


def profile(actor_path: str, n_auvs: int, sea: str, episodes: int, seed: int,
            steps: int = 1000, planner: str = "fim") -> list[dict]:
    """Rows (band, mate near, steps, mean v, mean θ, mean ``|θ|``) over every AUV-step of
    ``episodes`` deterministic episodes on seeds ``seed ..``; θ in units of π (target frame).

    Raises:
        ValueError: the actor does not act in the target frame.
    """
    from training.evaluate import _make_env
    from usvauv_mj.policies.actors import load_actor
    from usvauv_mj.policies.resolve import ActorPolicy
    from usvauv_mj.suite.observations import MATE_DIM, OWN_DIM
    from usvauv_mj.wrappers.common import reseed

    policy = ActorPolicy(load_actor(actor_path))
    if policy.actor.action_frame != "target":
        raise ValueError(f"{actor_path}: its action_frame is {policy.actor.action_frame!r}; "
                         "the profile is of target-frame actors")
    env = _make_env(n_auvs, sea, planner, steps, None, seed)
    samples = []  # (distance, mate near, v, theta)
    for i in range(episodes):
        reseed(env, seed + i)
        ts = env.reset()
        while not ts.last():
            obs = ts.observation
            a = np.clip(policy.actor_action(obs), -1.0, 1.0)
            pos = np.asarray(obs["position_estimate"])[:, :2]
            d = np.linalg.norm(np.asarray(obs["target_position"]) - pos, axis=1)
            near = obs["team"][:, OWN_DIM + MATE_DIM - 1] > 0.5  # the nearest mate slot's mask
            samples.extend(zip(d, near, a[:, 0], a[:, 1], strict=True))
            ts = env.step(policy(ts))
    s = np.array(samples, dtype=float)
    rows = []
    for lo, hi in zip(DISTANCE_BANDS_M[:-1], DISTANCE_BANDS_M[1:], strict=True):
        for near in (False, True):
            m = (s[:, 0] >= lo) & (s[:, 0] < hi) & (s[:, 1] == float(near))
            if m.any():
                rows.append(dict(band=(lo, hi), mate_near=near, steps=int(m.sum()),
                                 v=float(s[m, 2].mean()), theta=float(s[m, 3].mean()),
                                 abs_theta=float(np.abs(s[m, 3]).mean())))
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m training.action_profile",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("actor", help="an exported target-frame actor (.npz)")
    p.add_argument("--n-auvs", type=int, default=1)
    p.add_argument("--sea", default="ideal", choices=("ideal", "extreme"))
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=VALIDATION_SEED,
                   help="first seed (default: the validation seeds, 100000..)")
    p.add_argument("--steps", type=int, default=1000)
    a = p.parse_args(argv)
    if not 1 <= a.n_auvs <= 4 or a.episodes < 1 or a.steps < 1:
        p.error(f"--n-auvs {a.n_auvs} (1..4), --episodes {a.episodes} and --steps {a.steps} "
                "(>= 1) out of range")
    try:
        rows = profile(a.actor, a.n_auvs, a.sea, a.episodes, a.seed, a.steps)
    except (ValueError, FileNotFoundError) as exc:
        print(f"action_profile: error: {exc}", file=sys.stderr)
        return 2
    print(f"{a.actor}: N = {a.n_auvs}, {a.sea} sea, {a.episodes} episodes from seed {a.seed}; "
          "target-frame actions (greedy = v 1, θ 0; θ in units of π)\n")
    print("| distance to target (m) | mate within range | AUV-steps | mean v | mean θ (°) "
          "| mean \\|θ\\| (°) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        lo, hi = r["band"]
        band = f"{lo:g}–{hi:g}" if math.isfinite(hi) else f"≥ {lo:g}"
        print(f"| {band} | {'yes' if r['mate_near'] else 'no'} | {r['steps']} | {r['v']:.3f} "
              f"| {180 * r['theta']:+.1f} | {180 * r['abs_theta']:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

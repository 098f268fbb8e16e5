"""A PettingZoo parallel loop over the team of AUVs, and the same env as AEC.

    pip install -e ".[pettingzoo]"
    python examples/pettingzoo_loop.py --steps 200

Each agent (``auv0`` ... ``auv{N-1}``) steers toward its target from its own observation
(the relative target position is entries 2(N-1) and 2(N-1)+1 of its ``state``, the
docs' observation layout), at full speed.
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np
from pettingzoo.utils.conversions import parallel_to_aec

from usvauv_mj.wrappers import parallel_env


def toward_target(obs: np.ndarray, n_auvs: int) -> np.ndarray:
    """Full speed, heading at the target: from the observation alone."""
    i = 2 * (n_auvs - 1)  # target_dx, target_dy follow the other AUVs' positions
    heading = math.atan2(obs[i + 1], obs[i])
    return np.array([1.0, heading / math.pi], dtype=np.float32)


def main(steps: int, n_auvs: int = 3, seed: int = 0) -> dict:
    env = parallel_env(n_auvs=n_auvs, sea="extreme", usv_planner="fim", seed=seed,
                       episode_steps=steps)
    obs, infos = env.reset(seed=seed)
    totals = dict.fromkeys(env.agents, 0.0)
    while env.agents:
        actions = {a: toward_target(obs[a], n_auvs) for a in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)
        for a, r in rewards.items():
            totals[a] += r
    metrics = infos["auv0"]["metrics"]
    print(f"parallel: {metrics['steps']} steps, SSN {metrics['SSN']}, "
          f"returns {({a: round(r, 2) for a, r in totals.items()})}")
    env.close()

    # the same environment in PettingZoo's agent-by-agent (AEC) form
    aec = parallel_to_aec(parallel_env(n_auvs=n_auvs, seed=seed, episode_steps=5))
    aec.reset(seed=seed)
    for _agent in aec.agent_iter():
        o, r, term, trunc, info = aec.last()
        aec.step(None if term or trunc else toward_target(o, n_auvs))
    aec.close()
    print("AEC: 5 steps played agent by agent")
    return metrics


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=int(os.environ.get("USVAUV_EXAMPLE_STEPS", 200)))
    p.add_argument("--n-auvs", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    main(a.steps, a.n_auvs, a.seed)

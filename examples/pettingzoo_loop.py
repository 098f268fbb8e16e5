"""A PettingZoo parallel loop over the team of AUVs, the global state a centralised critic
would read, and the same env as AEC.

    pip install -e ".[pettingzoo]"
    python examples/pettingzoo_loop.py --steps 200

Each agent (``auv0`` ... ``auv{N-1}``) steers toward its target from its own observation,
at full speed: the entries are found by name in ``env.observation_layout`` (the docs'
observation table as data), so the code is the same for ``observation="state"`` and
``"team"``. ``env.state()`` is the task's global state, named entry by entry in
``env.state_layout``.
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

from usvauv_mj.features import Layout
from usvauv_mj.wrappers import aec_env, parallel_env


def toward_target(obs: np.ndarray, layout: Layout) -> np.ndarray:
    """Full speed, heading at the target: from the observation alone."""
    dx, dy = obs[layout.index("target_dx")], obs[layout.index("target_dy")]
    return np.array([1.0, math.atan2(dy, dx) / math.pi], dtype=np.float32)


def main(steps: int, n_auvs: int = 3, seed: int = 0, observation: str = "team") -> dict:
    env = parallel_env(n_auvs=n_auvs, sea="extreme", usv_planner="fim", seed=seed,
                       episode_steps=steps, observation=observation)
    layout, state_layout = env.observation_layout, env.state_layout
    obs, infos = env.reset(seed=seed)
    totals = dict.fromkeys(env.agents, 0.0)
    states = [env.state()]
    while env.agents:
        actions = {a: toward_target(obs[a], layout) for a in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)
        states.append(env.state())
        for a, r in rewards.items():
            totals[a] += r
    metrics = infos["auv0"]["metrics"]
    print(f"parallel: {metrics['steps']} steps, SSN {metrics['SSN']}, "
          f"returns {({a: round(r, 2) for a, r in totals.items()})}")
    states = np.stack(states)
    fill = states[:, state_layout.slice("node0_fill")].ravel()
    print(f"global state: {states.shape[1]} entries per step ({state_layout.width} named); "
          f"node 0's buffer {fill[0]:.3f} -> {fill[-1]:.3f} of its capacity")
    env.close()

    # the same environment in PettingZoo's agent-by-agent (AEC) form
    aec = aec_env(n_auvs=n_auvs, seed=seed, episode_steps=5, observation=observation)
    aec.reset(seed=seed)
    for _agent in aec.agent_iter():
        o, r, term, trunc, info = aec.last()
        aec.step(None if term or trunc else toward_target(o, layout))
    aec.close()
    print("AEC: 5 steps played agent by agent")
    return metrics


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=int(os.environ.get("USVAUV_EXAMPLE_STEPS", 200)))
    p.add_argument("--n-auvs", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--observation", choices=("state", "team"), default="team")
    a = p.parse_args()
    main(a.steps, a.n_auvs, a.seed, a.observation)

"""A dm_control episode of the data-collection task with the greedy policy.

    python examples/dm_control_greedy.py --steps 300

Every AUV heads for its assigned sensor node at full speed; the task hovers it there while
it uploads. Prints the episode metrics and the reward terms of the last step.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from usvauv_mj import suite
from usvauv_mj.policies import make_policy


def main(steps: int, n_auvs: int = 2, sea: str = "extreme", seed: int = 0) -> dict:
    env = suite.load("usv_auv", "data_collection",
                     task_kwargs=dict(n_auvs=n_auvs, sea=sea, usv_planner="fim", random=seed,
                                      episode_steps=steps))
    policy = make_policy("greedy", n_auvs=n_auvs)
    ts = env.reset()
    returns = np.zeros(n_auvs)
    while not ts.last():
        ts = env.step(policy(ts))  # (n_auvs, 2) in [-1, 1]: [v_norm, theta_norm]
        returns += ts.reward
    metrics = env.task.episode_metrics()
    print(f"{steps} steps, N = {n_auvs}, {sea} sea: SSN {metrics['SSN']}, "
          f"SDR {metrics['SDR_Mbps']:.2f} Mbps, EC {metrics['EC_W']:.0f} W, "
          f"ARPT {metrics['ARPT']:.3f}, returns {np.round(returns, 2).tolist()}")
    print("last step's reward terms:",
          {k: np.round(v, 4).tolist() for k, v in env.task.last_reward_terms.items()})
    env.close()
    return metrics


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=int(os.environ.get("USVAUV_EXAMPLE_STEPS", 300)))
    p.add_argument("--n-auvs", type=int, default=2)
    p.add_argument("--sea", default="extreme", choices=("ideal", "tide", "extreme"))
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    main(a.steps, a.n_auvs, a.sea, a.seed)

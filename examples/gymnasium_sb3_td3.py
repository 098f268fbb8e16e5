"""Train Stable-Baselines3's TD3 on the Gymnasium environment: one AUV, or N AUVs as one agent.

    pip install -e ".[gymnasium]" stable-baselines3
    python examples/gymnasium_sb3_td3.py --steps 5000
    python examples/gymnasium_sb3_td3.py --steps 5000 --n-auvs 3 --observation team

``--n-auvs`` > 1 trains on ``usvauv_mj/MultiAUV-v0``: the AUVs' observations and actions
concatenated into one ``Box`` each and the sum of their rewards, which SB3 takes as it is.

One torch thread: the environment steps one small model at a time, and more threads only
contend for the cores (with two threads the same 150 steps took ~9 x longer on a 2-core
machine). A few thousand steps show the loop working; learning the task takes far more
(the project's own trainer is ``usvauv-mj train``).
"""

from __future__ import annotations

import argparse
import os

import gymnasium
import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.noise import NormalActionNoise

import usvauv_mj  # noqa: F401 - registers usvauv_mj/DataCollection-v0 and MultiAUV-v0

torch.set_num_threads(1)


def main(steps: int, episode_steps: int = 200, seed: int = 0, n_auvs: int = 1,
         observation: str = "state") -> float:
    if n_auvs == 1:
        env = gymnasium.make("usvauv_mj/DataCollection-v0", sea="extreme", usv_planner="fim",
                             seed=seed, episode_steps=episode_steps, observation=observation)
    else:
        env = gymnasium.make("usvauv_mj/MultiAUV-v0", n_auvs=n_auvs, sea="extreme",
                             usv_planner="fim", seed=seed, episode_steps=episode_steps,
                             observation=observation)
    check_env(env.unwrapped)  # SB3's own API check
    dim = env.action_space.shape[0]
    print(f"{env.spec.id}: observation {env.observation_space.shape}, action ({dim},)")
    noise = NormalActionNoise(mean=np.zeros(dim), sigma=0.2 * np.ones(dim))
    model = TD3("MlpPolicy", env, action_noise=noise, learning_starts=min(100, steps // 2),
                batch_size=64, gamma=0.97, policy_kwargs=dict(net_arch=[128, 128]),
                seed=seed, verbose=0, device="cpu")
    model.learn(total_timesteps=steps)
    # one deterministic episode with the trained actor
    obs, info = env.reset(seed=seed + 1)
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        done = terminated or truncated
    print(f"trained {steps} steps; evaluation episode: return {total:.2f}, "
          f"SSN {info['metrics']['SSN']}, failure {info['failure']}")
    env.close()
    return total


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=int(os.environ.get("USVAUV_EXAMPLE_STEPS", 5000)),
                   help="training steps")
    p.add_argument("--episode-steps", type=int, default=None,
                   help="steps per episode (default: min(200, --steps))")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-auvs", type=int, default=1, choices=(1, 2, 3, 4),
                   help="AUVs (> 1: usvauv_mj/MultiAUV-v0)")
    p.add_argument("--observation", choices=("state", "team"), default="state")
    a = p.parse_args()
    main(a.steps, a.episode_steps or min(200, a.steps), a.seed, a.n_auvs, a.observation)

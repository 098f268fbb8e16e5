"""A TorchRL rollout of the multi-AUV environment with a ``MultiAgentMLP`` policy.

    pip install -e ".[training]"
    python examples/torchrl_multiagent.py --steps 100

The policy maps ``("agents", "observation")`` (N, D) to ``("agents", "action")`` (N, 2) with
one MLP whose parameters are shared by the agents (untrained here: TorchRL's losses, e.g.
``TD3Loss``, train it on the same keys; the project's trainer is ``usvauv-mj train``).
"""

from __future__ import annotations

import argparse
import os

import torch
from tensordict.nn import TensorDictModule
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MultiAgentMLP

from usvauv_mj.wrappers import torchrl_env

torch.set_num_threads(1)


def main(steps: int, n_auvs: int = 2, seed: int = 0):
    env = torchrl_env(n_auvs=n_auvs, sea="extreme", usv_planner="fim", seed=seed,
                      episode_steps=steps)
    check_env_specs(env)
    obs_dim = env.observation_spec["agents", "observation"].shape[-1]
    torch.manual_seed(seed)
    net = torch.nn.Sequential(
        MultiAgentMLP(n_agent_inputs=obs_dim, n_agent_outputs=2, n_agents=n_auvs,
                      centralised=False, share_params=True, depth=2, num_cells=64,
                      activation_class=torch.nn.ReLU),
        torch.nn.Tanh())  # actions in [-1, 1], as the environment requires
    policy = TensorDictModule(net, in_keys=[("agents", "observation")],
                              out_keys=[("agents", "action")])
    with torch.no_grad():
        td = env.rollout(steps, policy)
    reward = td["next", "agents", "reward"]
    print(f"rollout: {td.batch_size[0]} steps, reward {tuple(reward.shape)}, "
          f"return per AUV {reward.sum(0).squeeze(-1).tolist()}, "
          f"done at the end: {bool(td['next', 'done'][-1])}")
    env.close()
    return td


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=int(os.environ.get("USVAUV_EXAMPLE_STEPS", 100)))
    p.add_argument("--n-auvs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    main(a.steps, a.n_auvs, a.seed)

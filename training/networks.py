"""Networks: ensembles of independent MLPs (one batched matmul per layer for all members),
the actor and critic factories, Adam, soft target updates and the actor's NumPy export."""

from __future__ import annotations

import dataclasses
import math

import torch
from torch import nn

from usvauv_mj.td3_policy import NumpyActor, load_actor, save_actor

from .config import Config, n_members

GREEDY_TARGET_FRAME_ACTION = (0.96, 0.0)
"""The greedy policy in the target frame at 98 % of V_max (0.96 = tanh(1.95): a saturated
1.0 would leave no gradient for the speed), the start of a greedy-initialised actor and
the prior of ``optim.prior = greedy``."""

__all__ = ["EnsembleLinear", "EnsembleMLP", "make_actor", "make_critic", "make_optimizer",
           "soft_update", "numpy_actor", "export_actor", "load_actor_weights"]


class EnsembleLinear(nn.Module):
    """``members`` independent linear layers: x (E, B, in) -> (E, B, out) in one baddbmm."""

    def __init__(self, members: int, in_features: int, out_features: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(members, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(members, 1, out_features))
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor, sl: slice | None = None) -> torch.Tensor:
        w, b = (self.weight, self.bias) if sl is None else (self.weight[sl], self.bias[sl])
        return torch.baddbmm(b, x, w)


class EnsembleMLP(nn.Module):
    """ReLU MLP ensemble; ``forward(x, sl)`` evaluates only the members in slice ``sl``."""

    def __init__(self, members: int, in_features: int, hidden: list, out_features: int):
        super().__init__()
        sizes = [in_features, *hidden, out_features]
        self.members = members
        self.layers = nn.ModuleList(EnsembleLinear(members, a, b)
                                    for a, b in zip(sizes[:-1], sizes[1:], strict=True))

    def forward(self, x: torch.Tensor, sl: slice | None = None) -> torch.Tensor:
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = layer(x, sl)
            if i < last:
                x = torch.relu(x)
        return x


def make_actor(cfg: Config, obs_dim: int) -> EnsembleMLP:
    """One actor per agent: (N, B, D) -> (N, B, 2) pre-tanh (SAC: (N, B, 4) mean, log_std)."""
    out = 4 if cfg.algorithm == "sac" else 2
    actor = EnsembleMLP(n_members(cfg), obs_dim, list(cfg.network.actor_hidden), out)
    if cfg.network.actor_init == "greedy":
        with torch.no_grad():
            last = actor.layers[-1]
            last.weight.zero_()
            last.bias.zero_()
            last.bias[..., 0] = math.atanh(GREEDY_TARGET_FRAME_ACTION[0])
    elif cfg.network.actor_init != "default":
        load_actor_weights(actor, cfg, cfg.network.actor_init)
    return actor


def load_actor_weights(actor: EnsembleMLP, cfg: Config, path: str) -> None:
    """Starts ``actor`` from an exported actor (``network.actor_init = PATH.npz``): a warm
    start, e.g. a curriculum over N that fine-tunes an actor trained at another team size.

    Raises:
        ValueError: the file is not an exported actor, or it does not fit this run (algorithm,
            members, observation, action frame or layer sizes); the message names both.
    """
    try:
        na = load_actor(path)
    except FileNotFoundError:
        raise ValueError(f"network.actor_init = {path!r}: no such file") from None
    have = dict(algorithm=na.meta.get("algorithm"), observation=na.observation,
                action_frame=na.action_frame)
    want = dict(algorithm=cfg.algorithm, observation=cfg.env.observation,
                action_frame=cfg.env.action_frame)
    for key, v in want.items():
        if (got := have[key]) != v:
            raise ValueError(f"network.actor_init = {path!r}: its {key} is {got!r}; this run "
                             f"expects {v!r}")
    shapes = [tuple(layer.weight.shape) for layer in actor.layers]
    got = [w.shape for w, _ in na.weights]
    if got != shapes:
        raise ValueError(f"network.actor_init = {path!r}: its layers (members, in, out) are "
                         f"{got}; this run's actor has {shapes} (network.shared, "
                         "env.n_auvs, env.observation and network.actor_hidden must match)")
    with torch.no_grad():
        for layer, (w, b) in zip(actor.layers, na.weights, strict=True):
            layer.weight.copy_(torch.as_tensor(w, dtype=layer.weight.dtype))
            layer.bias.copy_(torch.as_tensor(b, dtype=layer.bias.dtype)[:, None, :])


def make_critic(cfg: Config, obs_dim: int) -> EnsembleMLP:
    """Q-networks Q(s_k, a_k) of every agent, members ordered critic-major: member c·N + k is
    critic c of agent k (TD3/SAC: twin critics, DDPG: one)."""
    n_critics = 1 if cfg.algorithm == "ddpg" else 2
    return EnsembleMLP(n_critics * n_members(cfg), obs_dim + 2,
                       list(cfg.network.critic_hidden), 1)


def make_optimizer(params, lr: float, cfg: Config) -> torch.optim.Adam:
    params = list(params)
    if cfg.optim.fused_adam:
        try:
            return torch.optim.Adam(params, lr=lr, fused=True)
        except (RuntimeError, TypeError):
            pass
    return torch.optim.Adam(params, lr=lr)


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """θ' ← τ θ + (1 − τ) θ' for every parameter, in one foreach call."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


def numpy_actor(actor: EnsembleMLP, cfg: Config) -> NumpyActor:
    """The actor's current weights as a torch-free :class:`NumpyActor`."""
    from usvauv_mj.suite.usv_auv import RewardWeights

    with torch.no_grad():
        weights = [(layer.weight.detach().numpy().copy(),
                    layer.bias.detach().numpy()[:, 0, :].copy()) for layer in actor.layers]
    head = "tanh_gaussian" if cfg.algorithm == "sac" else "tanh"
    meta = dict(algorithm=cfg.algorithm, n_agents=n_members(cfg), n_auvs=cfg.env.n_auvs,
                sea=cfg.env.sea, usv_planner=cfg.env.usv_planner,
                obs_dim=int(weights[0][0].shape[1]), shared=cfg.network.shared,
                observation=cfg.env.observation, action_frame=cfg.env.action_frame,
                reward=dataclasses.asdict(RewardWeights(**cfg.env.reward)),
                agent=cfg.env.agent)
    if cfg.env.agent == "usv":  # what usvauv_mj.suite.usv_agent.load_usv_actor checks
        meta.update(usv_reward=cfg.env.usv_reward, auv_policy=cfg.env.auv_policy,
                    usv_planner=f"td3_{cfg.env.usv_reward}")
    return NumpyActor(weights, head=head, meta=meta)


def export_actor(actor: EnsembleMLP, cfg: Config, path: str, **meta) -> str:
    """Writes only the actor's weights (``.npz``, loadable by ``usvauv_mj.td3_policy``)."""
    na = numpy_actor(actor, cfg)
    na.meta.update(meta)
    save_actor(path, na)
    return path

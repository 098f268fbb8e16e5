"""SAC (Haarnoja et al. 2018), the paper's second comparison (Table III): independent learners,
one tanh-Gaussian actor, twin critics and one temperature per AUV, batched across agents.

    python -m training.sac --episodes 450 --n-auvs 2 --sea extreme --output-dir runs/sac_n2

Exploration is the policy's own sampling (the ``exploration`` section is unused); the
deterministic (evaluation) action is ``tanh(mean)``.
"""

from __future__ import annotations

import math
import sys

if __name__ == "__main__" and not __package__:  # python training/sac.py: run as -m
    import os
    import runpy

    sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    runpy.run_module("training.sac", run_name="__main__", alter_sys=True)
    sys.exit(0)

import torch

from . import cli
from .config import Config, n_members
from .networks import (
    critic_input,
    make_actor,
    make_critic,
    make_optimizer,
    soft_update,
    step_on,
    td_step,
)

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0  # the same clamp as usvauv_mj.policies.actors.NumpyActor


class SAC:
    """SAC update over agent ensembles with automatic temperature (target entropy −|A|).
    Critic member c·N + k is critic c of agent k; log α has one entry per agent."""

    def __init__(self, cfg: Config, obs_dim: int) -> None:
        self.cfg, o = cfg, cfg.optim
        self.n = n_members(cfg)
        self.actor = make_actor(cfg, obs_dim)  # outputs [mean, log_std]
        self.critic = make_critic(cfg, obs_dim)
        self.critic_target = make_critic(cfg, obs_dim)
        self.critic_target.load_state_dict(self.critic.state_dict())
        for p in self.critic_target.parameters():
            p.requires_grad_(False)
        self.log_alpha = torch.zeros(self.n, 1, 1, requires_grad=True)
        self.target_entropy = -2.0
        self.actor_opt = make_optimizer(self.actor.parameters(), o.actor_lr, cfg)
        self.critic_opt = make_optimizer(self.critic.parameters(), o.critic_lr, cfg)
        self.alpha_opt = make_optimizer([self.log_alpha], o.alpha_lr, cfg)
        self.n_updates = 0
        self._params = None  # the parameter lists of the update, cached at its first call

    def pi(self, obs):
        """A reparametrised tanh-Gaussian action (N, B, 2) and its log-probability (N, B, 1)."""
        mean, log_std = self.actor(obs).chunk(2, dim=-1)
        std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()
        # a contiguous draw whatever the layout of ``mean``: the same numbers, in the same
        # places, as torch.randn_like of a contiguous tensor
        u = mean + std * torch.randn(mean.shape, dtype=mean.dtype)
        a = torch.tanh(u)
        # log N(u; mean, std) − Σ log(1 − tanh²u), the latter in its stable softplus form
        logp = (-0.5 * ((u - mean) / std).pow(2) - std.log() - 0.5 * math.log(2 * math.pi)
                - 2.0 * (math.log(2.0) - u - torch.nn.functional.softplus(-2.0 * u)))
        return a, logp.sum(-1, keepdim=True)

    def q(self, net, obs, act, frozen: bool = False):
        """Both critics of every agent, (2, N, B, 1)."""
        q = net(critic_input(obs, act, 2), frozen=frozen)
        return q.view(2, self.n, *q.shape[1:])

    def update(self, batch) -> dict:
        """One SAC update; the previous implementation (``training.reference.ReferenceSAC``)
        and TorchRL's ``SACLoss`` give the same losses, gradients and parameters to round-off
        (tested). The critics' step is TD3's (:func:`training.networks.td_step`, gradient
        written out); the actor's loss (autograd) reads the critics as constants (no critic
        weight gradients)."""
        obs, act, rew, next_obs, not_done = batch
        o = self.cfg.optim
        if self._params is None:
            self._params = (self.critic.flat_parameters(), self.actor.flat_parameters(),
                            [self.log_alpha])
        critic_params, actor_params, alpha_params = self._params
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_a, next_logp = self.pi(next_obs)
            q_next = self.q(self.critic_target, next_obs, next_a).amin(0) - alpha * next_logp
            r = rew if self.cfg.env.reward_scale == 1.0 else rew * self.cfg.env.reward_scale
            y = torch.addcmul(r, not_done, q_next, value=o.gamma)
        critic_loss, q = td_step(self.critic, self.critic_opt, critic_params,
                                 critic_input(obs, act, 2), y)
        a, logp = self.pi(obs)
        q_pi = self.q(self.critic, obs, a, frozen=True).amin(0)
        actor_loss = (alpha * logp - q_pi).mean(dim=(1, 2)).sum()
        step_on(self.actor_opt, actor_loss, actor_params)
        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean(
            dim=(1, 2)).sum()
        step_on(self.alpha_opt, alpha_loss, alpha_params)
        soft_update(self.critic_target, self.critic, o.tau)
        self.n_updates += 1
        return {"critic_loss": critic_loss / self.n, "q_mean": q.mean(),
                "actor_loss": actor_loss.detach() / self.n, "alpha": alpha.mean()}

    def state_dict(self) -> dict:
        return dict(actor=self.actor.state_dict(), critic=self.critic.state_dict(),
                    critic_target=self.critic_target.state_dict(),
                    log_alpha=self.log_alpha.detach().clone(),
                    actor_opt=self.actor_opt.state_dict(),
                    critic_opt=self.critic_opt.state_dict(),
                    alpha_opt=self.alpha_opt.state_dict(), n_updates=self.n_updates)

    def load_state_dict(self, sd: dict) -> None:
        for k in ("actor", "critic", "critic_target", "actor_opt", "critic_opt", "alpha_opt"):
            getattr(self, k).load_state_dict(sd[k])
        with torch.no_grad():
            self.log_alpha.copy_(sd["log_alpha"])
        self.n_updates = sd["n_updates"]


def main(argv=None) -> dict | None:
    """Trains (or prints the config with ``--print-config``); the summary dict."""
    return cli.main("sac", SAC, argv)


if __name__ == "__main__":
    sys.exit(cli.cli_main("sac", SAC))

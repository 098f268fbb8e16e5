"""TD3 (paper §III.C, Algorithm 1) for the USV-guided AUV team: independent learners, one actor
and twin critics per AUV, all agents batched in one ensemble matmul per layer.

    python -m training.td3 --episodes 450 --n-auvs 2 --sea extreme --planner fim \
        --output-dir runs/td3_n2_extreme
    python -m training.td3 --resume runs/td3_n2_extreme      # continue a killed run
"""

from __future__ import annotations

import sys

if __name__ == "__main__" and not __package__:  # python training/td3.py: run as -m
    import os
    import runpy

    sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    runpy.run_module("training.td3", run_name="__main__", alter_sys=True)
    sys.exit(0)

import torch

from . import cli
from .checkpoints import ModuleCheckpoint
from .config import Config, n_members
from .networks import (
    GREEDY_TARGET_FRAME_ACTION,
    make_actor,
    make_critic,
    make_optimizer,
    soft_update,
)


class TD3(ModuleCheckpoint):
    """TD3 update (Fujimoto et al. 2018) in plain torch over agent ensembles.

    Shapes: obs (N, B, D), act (N, B, 2), rew (N, B, 1), not_done (1, B, 1). Critic member
    c·N + k is critic c of agent k; losses are summed over agents so that every agent's slice
    of the parameters gets exactly its own gradient (Adam is element-wise, so the agents stay
    independent learners).
    """

    checkpoint_modules = ("actor", "critic", "actor_target", "critic_target", "actor_opt",
                          "critic_opt")
    checkpoint_counters = ("n_critic_updates", "last_actor_loss")
    """``last_actor_loss`` too: a critic-only update reports it, so a resumed run's first
    losses equal the uninterrupted run's."""
    target_smoothing = True
    """Target policy smoothing noise (TD3); DDPG turns it off."""

    def __init__(self, cfg: Config, obs_dim: int) -> None:
        self.cfg, o = cfg, cfg.optim
        self.n = n_members(cfg)
        self.actor = make_actor(cfg, obs_dim)
        self.critic = make_critic(cfg, obs_dim)
        self.actor_target = make_actor(cfg, obs_dim)
        self.critic_target = make_critic(cfg, obs_dim)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())
        for p in (*self.actor_target.parameters(), *self.critic_target.parameters()):
            p.requires_grad_(False)
        self.actor_opt = make_optimizer(self.actor.parameters(), o.actor_lr, cfg)
        self.critic_opt = make_optimizer(self.critic.parameters(), o.critic_lr, cfg)
        self.n_critic_updates = 0
        self.last_actor_loss = torch.tensor(float("nan"))  # no actor update yet
        self.n_critics = self.critic.members // self.n

    def q(self, net, obs, act, sl=None):
        """Q-values (members, B, 1) of the critics in ``sl`` (all: every critic)."""
        x = torch.cat([obs, act], dim=-1)
        reps = (self.n_critics if sl is None else (sl.stop - sl.start) // self.n)
        return net(x.repeat(reps, 1, 1), sl)

    def update(self, batch) -> dict:
        obs, act, rew, next_obs, not_done = batch
        o = self.cfg.optim
        with torch.no_grad():
            next_act = torch.tanh(self.actor_target(next_obs))
            if self.target_smoothing:
                noise = (torch.randn_like(act) * o.target_noise_std).clamp(
                    -o.target_noise_clip, o.target_noise_clip)
                next_act = (next_act + noise).clamp(-1.0, 1.0)
            q_next = self.q(self.critic_target, next_obs, next_act)
            q_next = q_next.view(self.n_critics, self.n, *q_next.shape[1:]).amin(0)
            y = rew * self.cfg.env.reward_scale + o.gamma * not_done * q_next
        q = self.q(self.critic, obs, act).view(self.n_critics, self.n, *y.shape[1:])
        critic_loss = (q - y).pow(2).mean(dim=(2, 3)).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.n_critic_updates += 1
        out = {"critic_loss": critic_loss.detach() / self.n, "q_mean": q.detach().mean()}
        if (self.n_critic_updates % o.policy_delay == 0
                and self.n_critic_updates > o.actor_warmup_updates):
            pi = torch.tanh(self.actor(obs))
            q1 = self.q(self.critic, obs, pi, slice(0, self.n))
            if o.prior == "greedy":  # TD3+BC toward the greedy action (optim.prior)
                lam = o.prior_alpha / q1.detach().abs().mean(dim=(1, 2), keepdim=True)
                prior = pi.new_tensor(GREEDY_TARGET_FRAME_ACTION)
                actor_loss = (-(lam * q1).mean(dim=(1, 2))
                              + (pi - prior).pow(2).mean(dim=(1, 2))).sum()
            else:
                actor_loss = -q1.mean(dim=(1, 2)).sum()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            soft_update(self.actor_target, self.actor, o.tau)
            soft_update(self.critic_target, self.critic, o.tau)
            self.last_actor_loss = actor_loss.detach() / self.n
        out["actor_loss"] = self.last_actor_loss
        return out


def main(argv=None) -> dict | None:
    """Trains (or prints the config with ``--print-config``); the summary dict."""
    return cli.main("td3", TD3, argv)


if __name__ == "__main__":
    sys.exit(cli.cli_main("td3", TD3))

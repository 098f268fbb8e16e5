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
    critic_input,
    make_actor,
    make_critic,
    make_optimizer,
    mlp_forward,
    set_grads,
    soft_update,
    td_step,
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
        self._params = None  # the parameter lists of the update, cached at its first call

    @torch.no_grad()
    def update(self, batch) -> dict:
        """One TD3 update, without autograd: the gradients of the squared TD error and of the
        actor's loss are written out (:func:`training.networks.td_step`,
        :meth:`~training.networks.EnsembleMLP.backward_cached`). The previous implementation
        (``training.reference.ReferenceTD3``) and TorchRL's ``TD3Loss`` give the same losses,
        gradients and parameters to round-off (tested). Per update: one batched forward for
        the target actor, one for both target critics (their input broadcast, not
        repeated), one forward and one backward for both critics, fused Adam; every
        ``policy_delay`` updates: the actor through the first critic read as a constant
        (no critic weight gradients), and one foreach lerp for all the targets."""
        obs, act, rew, next_obs, not_done = batch
        o, nc, n = self.cfg.optim, self.n_critics, self.n
        if self._params is None:
            self._params = (self.critic.flat_parameters(), self.actor.flat_parameters(),
                            [*self.actor_target.flat_parameters(),
                             *self.critic_target.flat_parameters()],
                            [*self.actor.flat_parameters(), *self.critic.flat_parameters()])
        critic_params, actor_params, targets, sources = self._params
        next_act = mlp_forward(next_obs, self.actor_target.flat_parameters())[0].tanh_()
        if self.target_smoothing:
            noise = torch.randn_like(act).mul_(o.target_noise_std).clamp_(
                -o.target_noise_clip, o.target_noise_clip)
            next_act = next_act.add_(noise).clamp_(-1.0, 1.0)
        q_next = mlp_forward(critic_input(next_obs, next_act, nc),
                             self.critic_target.flat_parameters())[0]
        if nc > 1:
            q_next = q_next.view(nc, n, *q_next.shape[1:]).amin(0)
        r = rew if self.cfg.env.reward_scale == 1.0 else rew * self.cfg.env.reward_scale
        y = torch.addcmul(r, not_done, q_next, value=o.gamma)
        critic_loss, q = td_step(self.critic, self.critic_opt, critic_params,
                                 critic_input(obs, act, nc), y)
        self.n_critic_updates += 1
        out = {"critic_loss": critic_loss / n, "q_mean": q.mean()}
        if (self.n_critic_updates % o.policy_delay == 0
                and self.n_critic_updates > o.actor_warmup_updates):
            self.last_actor_loss = self._actor_step(obs, actor_params) / n
            soft_update(targets, sources, o.tau)
        out["actor_loss"] = self.last_actor_loss
        return out

    def _actor_step(self, obs, actor_params) -> torch.Tensor:
        """The deterministic policy gradient through the first critic of every agent (a
        constant here), written out, under ``torch.no_grad()``; returns the actor's loss (a
        sum over agents)."""
        o = self.cfg.optim
        u, cache_a = self.actor.forward_cached(obs)
        pi = u.tanh()
        d = obs.shape[-1]
        q1, cache_q = self.critic.forward_cached(torch.cat([obs, pi], dim=-1), slice(0, self.n))
        b = q1.shape[1]
        if o.prior == "greedy":  # TD3+BC toward the greedy action (optim.prior)
            lam = o.prior_alpha / q1.abs().mean(dim=(1, 2), keepdim=True)
            dev = pi - pi.new_tensor(GREEDY_TARGET_FRAME_ACTION)
            loss = (-(lam * q1).mean(dim=(1, 2)) + dev.pow(2).mean(dim=(1, 2))).sum()
            dq1 = (lam / -b).expand(q1.shape)
        else:  # -Σ_agents mean_B Q1(s, π(s))
            loss = q1.sum() / -b
            dq1 = q1.new_full(q1.shape, -1.0 / b)
        _, dpi = self.critic.backward_cached(cache_q, dq1, weights=False, input_grad=True,
                                             input_cols=slice(d, d + pi.shape[-1]))
        if o.prior == "greedy":
            dpi = dpi + dev * (2.0 / dev[0].numel())
        du = torch.ops.aten.tanh_backward(dpi, pi)
        grads, _ = self.actor.backward_cached(cache_a, du)
        set_grads(actor_params, grads)
        self.actor_opt.step()
        return loss


def main(argv=None) -> dict | None:
    """Trains (or prints the config with ``--print-config``); the summary dict."""
    return cli.main("td3", TD3, argv)


if __name__ == "__main__":
    sys.exit(cli.cli_main("td3", TD3))

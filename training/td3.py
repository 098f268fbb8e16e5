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
    plan_backward,
    plan_forward,
    set_grads,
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
        self._plan = None  # what the update reads (_make_plan), looked up at its first call
        self._dq1 = None  # dL/dQ1 of the actor's loss without a prior, -1/B everywhere

    def __getstate__(self) -> dict:
        """A copy or pickle without :meth:`_make_plan`'s views (they would no longer be views
        of the copy's parameters); the copy makes its own at its first update."""
        state = dict(self.__dict__)
        state["_plan"] = state["_params"] = state["_dq1"] = None
        return state

    def _make_plan(self) -> tuple:
        """What every update reads, looked up once: the networks' layer views
        (:meth:`~training.networks.EnsembleMLP.plan`; the first critic of every agent with the
        rows of the action columns, for the actor's gradient), the parameter lists of the
        optimisers and of the target update, and the config's numbers."""
        o, n, d = self.cfg.optim, self.n, self.critic.layers[0].weight.shape[1] - 2
        return (self.actor_target.plan(), self.critic_target.plan(), self.critic.plan(),
                self.actor.plan(), self.critic.plan(slice(0, n), slice(d, d + 2)),
                self.critic.flat_parameters(), self.actor.flat_parameters(),
                [*self.actor_target.flat_parameters(), *self.critic_target.flat_parameters()],
                [*self.actor.flat_parameters(), *self.critic.flat_parameters()],
                (o.target_noise_std, o.target_noise_clip, o.gamma, o.policy_delay,
                 o.actor_warmup_updates, o.tau, self.cfg.env.reward_scale))

    def update(self, batch) -> dict:
        """One TD3 update, without autograd: the gradients of the squared TD error and of the
        actor's loss are written out (:func:`training.networks.plan_backward`). The previous
        implementation (``training.reference.ReferenceTD3``) and TorchRL's ``TD3Loss`` give
        the same losses, gradients and parameters to round-off (tested); the first
        written-out one (``training.reference.WrittenOutTD3``), the same bit for bit (tested:
        the same ops on the same operands, the parameter views made once). Per update: one
        batched forward for the target actor, one for both target critics (their input one
        [s', a'] and a copy of it, two cats), one forward and one backward for both
        critics, fused Adam; every ``policy_delay`` updates: the actor through the first
        critic read as a constant (no critic weight gradients), and one foreach lerp for all
        the targets."""
        obs, act, rew, next_obs, not_done = batch
        plan = self._plan
        if plan is None:
            plan = self._plan = self._make_plan()
        (p_actor_t, p_critic_t, p_critic, p_actor, p_q1, critic_params, actor_params,
         targets, sources, (noise_std, noise_clip, gamma, delay, warmup, tau, scale)) = plan
        nc, n = self.n_critics, self.n
        grad = torch.is_grad_enabled()
        torch._C._set_grad_enabled(False)  # torch.no_grad()'s switch, without its wrapper
        try:
            next_act = plan_forward(next_obs, p_actor_t, False)[0].tanh_()
            if self.target_smoothing:
                noise = torch.randn_like(act).mul_(noise_std).clamp_(-noise_clip, noise_clip)
                next_act = next_act.add_(noise).clamp_(-1.0, 1.0)
            q_next = plan_forward(_critic_input(next_obs, next_act, nc), p_critic_t, False)[0]
            if nc > 1:
                q_next = q_next.view(nc, n, *q_next.shape[1:]).amin(0)
            y = torch.addcmul(rew if scale == 1.0 else rew * scale, not_done, q_next,
                              value=gamma)
            # the critics' squared TD error, Σ over critics and agents of the mean over the
            # batch: dL/dQ = 2 (Q − y) / B (td_step's, op for op)
            q, inputs = plan_forward(_critic_input(obs, act, nc), p_critic)
            b = y.shape[1]
            qv = q.view(-1, *y.shape)
            diff = qv - y
            flat = diff.view(-1)
            critic_loss = torch.dot(flat, flat) / b
            grads, _ = plan_backward(inputs, p_critic, diff.mul_(2.0 / b).view(q.shape))
            set_grads(critic_params, grads)
            self.critic_opt.step()
            self.n_critic_updates += 1
            out = {"critic_loss": critic_loss / n, "q_mean": qv.mean()}
            if self.n_critic_updates % delay == 0 and self.n_critic_updates > warmup:
                self.last_actor_loss = self._actor_step(obs, p_actor, p_q1, actor_params) / n
                torch._foreach_lerp_(targets, sources, tau)  # soft_update's
        finally:
            torch._C._set_grad_enabled(grad)
        out["actor_loss"] = self.last_actor_loss
        return out

    def _actor_step(self, obs, p_actor, p_q1, actor_params) -> torch.Tensor:
        """The deterministic policy gradient through the first critic of every agent (a
        constant here), written out, with autograd off; returns the actor's loss (a sum over
        agents)."""
        o = self.cfg.optim
        u, inputs_a = plan_forward(obs, p_actor)
        pi = u.tanh()
        q1, inputs_q = plan_forward(torch.cat([obs, pi], dim=-1), p_q1)
        b = q1.shape[1]
        if o.prior == "greedy":  # TD3+BC toward the greedy action (optim.prior)
            lam = o.prior_alpha / q1.abs().mean(dim=(1, 2), keepdim=True)
            dev = pi - pi.new_tensor(GREEDY_TARGET_FRAME_ACTION)
            loss = (-(lam * q1).mean(dim=(1, 2)) + dev.pow(2).mean(dim=(1, 2))).sum()
            dq1 = (lam / -b).expand(q1.shape)
        else:  # -Σ_agents mean_B Q1(s, π(s))
            loss = q1.sum() / -b
            dq1 = self._dq1
            if dq1 is None or dq1.shape != q1.shape:  # a constant: made once (read only)
                dq1 = self._dq1 = q1.new_full(q1.shape, -1.0 / b)
        _, dpi = plan_backward(inputs_q, p_q1, dq1, weights=False, input_grad=True)
        if o.prior == "greedy":
            dpi = dpi + dev * (2.0 / dev[0].numel())
        du = torch.ops.aten.tanh_backward(dpi, pi)
        grads, _ = plan_backward(inputs_a, p_actor, du)
        set_grads(actor_params, grads)
        self.actor_opt.step()
        return loss


def _critic_input(obs: torch.Tensor, act: torch.Tensor, copies: int) -> torch.Tensor:
    """:func:`training.networks.critic_input`'s tensor (the same values in the same layout):
    one [obs, act] and, for twin critics, that repeated by a second cat (two ops instead of
    two broadcasts, a cat and a view)."""
    x = torch.cat([obs, act], dim=-1)
    return x if copies == 1 else torch.cat([x] * copies)


def main(argv=None) -> dict | None:
    """Trains (or prints the config with ``--print-config``); the summary dict."""
    return cli.main("td3", TD3, argv)


if __name__ == "__main__":
    sys.exit(cli.cli_main("td3", TD3))

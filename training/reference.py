"""The previous TD3 / DDPG / SAC updates (plain autograd), kept unchanged as the oracle of the
new ones (``tests/test_training_fast_path.py``: the same losses and parameters to round-off)
and as the baseline that ``python -m training.bench_train`` times in the same run; and the
first written-out TD3 / DDPG update (:class:`WrittenOutTD3`), the bit-for-bit oracle of
today's (``tests/test_update_bits.py``) and the bench's second baseline.

They run the ensembles through plain autograd (one ``baddbmm`` and one ReLU node per layer,
the critic input ``repeat``-ed for the twin critics), ``torch.optim.Adam``'s own ``step``
with ``zero_grad`` / ``backward``, and the actor's loss back-propagated into the critic's
weights as well. Each learner shares its constructor (networks, initial weights, checkpoint
layout) with the new learner it subclasses; only the update differs.
"""

from __future__ import annotations

import math

import torch

from .config import Config
from .ddpg import DDPG
from .networks import (
    GREEDY_TARGET_FRAME_ACTION,
    EnsembleMLP,
    critic_input,
    mlp_forward,
    set_grads,
    soft_update,
    td_step,
)
from .sac import LOG_STD_MAX, LOG_STD_MIN, SAC
from .td3 import TD3

__all__ = ["ReferenceTD3", "ReferenceDDPG", "ReferenceSAC", "WrittenOutTD3", "WrittenOutDDPG",
           "plain_forward", "REFERENCES", "WRITTEN_OUT"]


def plain_forward(net: EnsembleMLP, x: torch.Tensor, sl: slice | None = None) -> torch.Tensor:
    """The ensemble MLP as it ran before: ``baddbmm(b, x, w)`` and ``relu`` per layer."""
    last = len(net.layers) - 1
    for i, layer in enumerate(net.layers):
        w, b = (layer.weight, layer.bias) if sl is None else (layer.weight[sl], layer.bias[sl])
        x = torch.baddbmm(b, x, w)
        if i < last:
            x = torch.relu(x)
    return x


def _plain_adam(learner, cfg: Config, names: dict) -> None:
    """Replaces the learner's optimisers by ``torch.optim.Adam`` (fused as configured) on the
    same parameters (fresh: the learner has not stepped yet)."""
    for name, (params, lr) in names.items():
        params = list(params)
        try:
            opt = torch.optim.Adam(params, lr=lr, fused=cfg.optim.fused_adam)
        except (RuntimeError, TypeError):
            opt = torch.optim.Adam(params, lr=lr)
        setattr(learner, name, opt)


class ReferenceTD3(TD3):
    """TD3's update as it was (Fujimoto et al. 2018; shapes as in :class:`training.td3.TD3`)."""

    def __init__(self, cfg: Config, obs_dim: int) -> None:
        super().__init__(cfg, obs_dim)
        o = cfg.optim
        _plain_adam(self, cfg, dict(actor_opt=(self.actor.parameters(), o.actor_lr),
                                    critic_opt=(self.critic.parameters(), o.critic_lr)))

    def q(self, net, obs, act, sl=None):
        """Q-values (members, B, 1) of the critics in ``sl`` (all: every critic)."""
        x = torch.cat([obs, act], dim=-1)
        reps = (self.n_critics if sl is None else (sl.stop - sl.start) // self.n)
        return plain_forward(net, x.repeat(reps, 1, 1), sl)

    def update(self, batch) -> dict:
        obs, act, rew, next_obs, not_done = batch
        o = self.cfg.optim
        with torch.no_grad():
            next_act = torch.tanh(plain_forward(self.actor_target, next_obs))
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
            pi = torch.tanh(plain_forward(self.actor, obs))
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


class ReferenceDDPG(ReferenceTD3, DDPG):
    """DDPG's update as it was: :class:`ReferenceTD3` with one critic per agent and no target
    smoothing (policy delay 1 through the config)."""

    target_smoothing = False


class ReferenceSAC(SAC):
    """SAC's update as it was (Haarnoja et al. 2018; shapes as in :class:`training.sac.SAC`)."""

    def __init__(self, cfg: Config, obs_dim: int) -> None:
        super().__init__(cfg, obs_dim)
        o = cfg.optim
        _plain_adam(self, cfg, dict(actor_opt=(self.actor.parameters(), o.actor_lr),
                                    critic_opt=(self.critic.parameters(), o.critic_lr),
                                    alpha_opt=([self.log_alpha], o.alpha_lr)))

    def pi(self, obs):
        """A reparametrised tanh-Gaussian action (N, B, 2) and its log-probability (N, B, 1)."""
        mean, log_std = plain_forward(self.actor, obs).chunk(2, dim=-1)
        std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()
        u = mean + std * torch.randn_like(mean)
        a = torch.tanh(u)
        # log N(u; mean, std) − Σ log(1 − tanh²u), the latter in its stable softplus form
        logp = (-0.5 * ((u - mean) / std).pow(2) - std.log() - 0.5 * math.log(2 * math.pi)
                - 2.0 * (math.log(2.0) - u - torch.nn.functional.softplus(-2.0 * u)))
        return a, logp.sum(-1, keepdim=True)

    def q(self, net, obs, act):
        q = plain_forward(net, torch.cat([obs, act], -1).repeat(2, 1, 1))
        return q.view(2, self.n, *q.shape[1:])

    def update(self, batch) -> dict:
        obs, act, rew, next_obs, not_done = batch
        o = self.cfg.optim
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_a, next_logp = self.pi(next_obs)
            q_next = self.q(self.critic_target, next_obs, next_a).amin(0) - alpha * next_logp
            y = rew * self.cfg.env.reward_scale + o.gamma * not_done * q_next
        q = self.q(self.critic, obs, act)
        critic_loss = (q - y).pow(2).mean(dim=(2, 3)).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        a, logp = self.pi(obs)
        q_pi = self.q(self.critic, obs, a).amin(0)
        actor_loss = (alpha * logp - q_pi).mean(dim=(1, 2)).sum()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean(
            dim=(1, 2)).sum()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        soft_update(self.critic_target, self.critic, o.tau)
        self.n_updates += 1
        return {"critic_loss": critic_loss.detach() / self.n, "q_mean": q.detach().mean(),
                "actor_loss": actor_loss.detach() / self.n, "alpha": alpha.mean()}


REFERENCES = {"td3": ReferenceTD3, "ddpg": ReferenceDDPG, "sac": ReferenceSAC}
"""The reference learner of each algorithm."""


class WrittenOutTD3(TD3):
    """TD3's first written-out update, kept unchanged (``mlp_forward`` / ``td_step`` /
    ``forward_cached``, the parameter views re-made on every call, the batch as sampled): the
    same arithmetic as :class:`training.td3.TD3`'s, op for op, so the same losses and
    parameters bit for bit (``tests/test_update_bits.py``)."""

    @torch.no_grad()
    def update(self, batch) -> dict:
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
            self.last_actor_loss = self._written_out_actor_step(obs, actor_params) / n
            soft_update(targets, sources, o.tau)
        out["actor_loss"] = self.last_actor_loss
        return out

    def _written_out_actor_step(self, obs, actor_params) -> torch.Tensor:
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


class WrittenOutDDPG(WrittenOutTD3, DDPG):
    """DDPG's first written-out update: :class:`WrittenOutTD3` without target smoothing."""

    target_smoothing = False


WRITTEN_OUT = {"td3": WrittenOutTD3, "ddpg": WrittenOutDDPG}
"""The first written-out learner of each algorithm that has one."""

"""The previous TD3 / DDPG / SAC updates (plain autograd), kept unchanged as the oracle of the
new ones (``tests/test_update_equivalence.py``: the same losses and parameters to round-off)
and as the baseline that ``python -m training.bench_train`` times in the same run.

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
from .networks import GREEDY_TARGET_FRAME_ACTION, EnsembleMLP, soft_update
from .sac import LOG_STD_MAX, LOG_STD_MIN, SAC
from .td3 import TD3

__all__ = ["ReferenceTD3", "ReferenceDDPG", "ReferenceSAC", "plain_forward", "REFERENCES"]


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

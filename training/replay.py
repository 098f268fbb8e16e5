"""Replay: a ring of tensors laid out (agents, capacity, ...), so that a sampled batch is
already (N, B, ...) for the ensembles; ``fold_agents`` turns it into one shared learner's
batch."""

from __future__ import annotations

import torch

from .config import Config, n_agents

__all__ = ["ReplayBuffer", "make_replay_buffer", "fold_agents"]


class ReplayBuffer:
    """Uniform replay of team transitions; every agent's slice of a sampled index is its own
    (s_k, a_k, r_k, s'_k) — independent learners that share the sampling indices.
    (TorchRL's TensorDictReplayBuffer + LazyTensorStorage works too but samples ~5× slower
    than this indexing, which matters at ~500 updates/s.)"""

    def __init__(self, capacity: int, n_agents: int, obs_dim: int, act_dim: int, seed: int):
        self.capacity, self.size, self.ptr = capacity, 0, 0
        self.obs = torch.zeros(n_agents, capacity, obs_dim)
        self.next_obs = torch.zeros(n_agents, capacity, obs_dim)
        self.act = torch.zeros(n_agents, capacity, act_dim)
        self.rew = torch.zeros(n_agents, capacity, 1)
        self.not_done = torch.zeros(1, capacity, 1)
        self.gen = torch.Generator().manual_seed(seed)

    def extend(self, obs, act, rew, next_obs, terminated) -> None:
        """Adds T transitions: obs/next_obs (T, N, D), act (T, N, 2), rew (T, N), term (T,)."""
        t = len(obs)
        if self.ptr + t <= self.capacity:  # no wrap (every chunk but one per lap): slices
            idx = slice(self.ptr, self.ptr + t)
        else:
            idx = (self.ptr + torch.arange(t)) % self.capacity
        self.obs[:, idx] = torch.as_tensor(obs, dtype=torch.float32).transpose(0, 1)
        self.next_obs[:, idx] = torch.as_tensor(next_obs, dtype=torch.float32).transpose(0, 1)
        self.act[:, idx] = torch.as_tensor(act, dtype=torch.float32).transpose(0, 1)
        self.rew[:, idx] = torch.as_tensor(rew, dtype=torch.float32).transpose(0, 1)[..., None]
        self.not_done[0, idx, 0] = 1.0 - torch.as_tensor(terminated, dtype=torch.float32)
        self.ptr = int((self.ptr + t) % self.capacity)
        self.size = min(self.size + t, self.capacity)

    def sample(self, batch_size: int):
        """A uniform batch (with replacement): ``(obs, act, rew, next_obs, not_done)``, each
        ``(agents, batch_size, ...)`` (``not_done`` ``(1, batch_size, 1)``), contiguous.
        ``index_select`` gathers the same rows as ``x[:, idx]`` into the same layout, about 3
        times faster than advanced indexing (``python -m training.bench_train``)."""
        idx = torch.randint(0, self.size, (batch_size,), generator=self.gen)
        return (self.obs.index_select(1, idx), self.act.index_select(1, idx),
                self.rew.index_select(1, idx), self.next_obs.index_select(1, idx),
                self.not_done.index_select(1, idx))

    def state_dict(self) -> dict:
        s = self.size
        return dict(size=s, ptr=self.ptr, capacity=self.capacity, gen=self.gen.get_state(),
                    obs=self.obs[:, :s].clone(), next_obs=self.next_obs[:, :s].clone(),
                    act=self.act[:, :s].clone(), rew=self.rew[:, :s].clone(),
                    not_done=self.not_done[:, :s].clone())

    def load_state_dict(self, sd: dict) -> None:
        if sd["capacity"] != self.capacity:
            raise ValueError(f"replay capacity {sd['capacity']} != {self.capacity}")
        s = self.size = int(sd["size"])
        self.ptr = int(sd["ptr"])
        self.gen.set_state(sd["gen"])
        for k in ("obs", "next_obs", "act", "rew", "not_done"):
            getattr(self, k)[:, :s] = sd[k]


def make_replay_buffer(cfg: Config, obs_dim: int) -> ReplayBuffer:
    return ReplayBuffer(cfg.replay_buffer.size, n_agents(cfg), obs_dim, 2,
                        seed=cfg.collector.seed + 1)


def fold_agents(batch):
    """A team batch (N, B, ...) -> one shared learner's batch (1, N·B, ...); ``not_done``
    (1, B, 1) is the team's, repeated for every agent."""
    obs, act, rew, next_obs, not_done = batch
    n = obs.shape[0]

    def fold(x):
        return x.reshape(1, -1, x.shape[-1])

    return (fold(obs), fold(act), fold(rew), fold(next_obs),
            fold(not_done.expand(n, -1, -1)))

"""Validation during training: deterministic episodes on held-out seeds (the best by
``logger.validation_metric`` is kept)."""

from __future__ import annotations

import numpy as np
import torch

from usvauv_mj.policies.actors import NumpyActor
from usvauv_mj.policies.resolve import ActorPolicy

from .config import Config
from .envs import make_dm_env, make_env
from .episodes import play_episode

__all__ = ["make_validator", "validate_usv"]


def validate_usv(cfg: Config, actor: NumpyActor, state: dict) -> dict:
    """Deterministic episodes of the USV environment on the held-out validation seeds: the
    task's mean metrics and ``usv_reward``, the mean USV reward per decision."""
    lg = cfg.logger
    if "usv_env" not in state:
        state["usv_env"] = make_env(cfg.env, lg.validation_seed)
    env = state["usv_env"]
    rows = []
    for i in range(lg.validation_episodes):
        env.set_seed(lg.validation_seed + i)
        td, rewards = env.reset(), []
        while True:
            a = np.clip(actor(td["agents", "observation"].numpy().astype(np.float64)), -1, 1)
            td["agents", "action"] = torch.as_tensor(a, dtype=torch.float32)
            nxt = env._step(td)
            rewards.append(float(nxt["agents", "reward"].sum()))
            if bool(nxt["done"]):
                break
            td = nxt
        m = dict(env.task.episode_metrics())
        m["usv_reward"] = float(np.mean(rewards))
        rows.append(m)
    return {k: float(np.mean([r[k] for r in rows]))
            for k in ("ARPT", "SDR_Mbps", "EC_W", "SSN", "collisions", "border_violations",
                      "usv_reward")}


def make_validator(cfg: Config):
    """``validate(numpy_actor) -> dict`` of mean metrics over held-out seeds."""
    lg = cfg.logger
    state = {}

    def validate(actor: NumpyActor) -> dict:
        if cfg.env.agent == "usv":
            return validate_usv(cfg, actor, state)
        if "env" not in state:
            state["env"] = make_dm_env(cfg.env, lg.validation_seed)
        policy = ActorPolicy(actor)
        rows = [play_episode(state["env"], policy, lg.validation_seed + i)
                for i in range(lg.validation_episodes)]
        return {k: float(np.mean([r[k] for r in rows]))
                for k in ("ARPT", "SDR_Mbps", "EC_W", "SSN", "collisions", "border_violations")}

    return validate

"""One deterministic episode of a policy on a held-out seed: the loop that evaluation
(``training/evaluate.py``) and validation during training (``training/validation.py``) share."""

from __future__ import annotations

import numpy as np

from usvauv_mj.wrappers.common import reseed

__all__ = ["play_episode"]


def play_episode(env, policy, seed: int, *, max_steps: int | None = None,
                 seed_policy: bool = False, no_failure: str | None = None) -> dict:
    """One episode of the dm_control ``env``, its task reseeded with ``seed`` and reset, under
    ``policy(time_step) -> action`` (clipped to [-1, 1]); a function of ``seed`` for a
    deterministic policy (or a random one reseeded by ``seed_policy``).

    Args:
        env: a ``usv_auv`` dm_control environment.
        policy: ``policy(time_step) -> action``; its ``reset()``, if it has one, is called
            before the episode.
        seed: the task's seed for this episode.
        max_steps: end the episode after this many steps (None or 0: at the task's end).
        seed_policy: also set ``policy.seed = seed``, if the policy has a ``seed`` (a scripted
            random policy then draws its own stream per episode, as the evaluation table
            does).
        no_failure: the ``failure`` entry of an episode that did not fail (the evaluation
            CSV writes ``""``, validation keeps ``None``).

    Returns:
        The task's episode metrics, with ``failure`` (the task's failure, else
        ``no_failure``) and ``seed``.
    """
    reseed(env, seed)
    if seed_policy and hasattr(policy, "seed"):
        policy.seed = seed
    if hasattr(policy, "reset"):
        policy.reset()
    ts = env.reset()
    steps = 0
    while not ts.last():
        ts = env.step(np.clip(policy(ts), -1.0, 1.0))
        steps += 1
        if max_steps and steps >= max_steps:
            break
    m = dict(env.task.episode_metrics())
    m["failure"] = env.task.failure or no_failure
    m["seed"] = seed
    return m

"""Scripted policies for the data-collection task: ``random`` and ``greedy``.

A policy is a callable ``policy(time_step) -> action`` of shape (n_auvs, 2) in [-1, 1], with
``reset()``; all randomness comes from the generator it is built with.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["RandomPolicy", "GreedyPolicy", "make_policy", "SCRIPTED_POLICIES"]

SCRIPTED_POLICIES = ("greedy", "random")


class RandomPolicy:
    """Uniform random actions in [-1, 1]^2 per AUV."""

    def __init__(self, n_auvs: int, seed: int | None = 0) -> None:
        self.n = n_auvs
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.RandomState(self.seed)

    def __call__(self, time_step) -> np.ndarray:
        del time_step
        return self.rng.uniform(-1.0, 1.0, size=(self.n, 2))


class GreedyPolicy:
    """Head for the assigned node at full speed; the task hovers the AUV once it is there.

    The heading is taken from the observation's *estimated* position to the target, so
    the policy sees what a learned one sees.
    """

    def __init__(self, n_auvs: int) -> None:
        self.n = n_auvs

    def reset(self) -> None:
        pass

    def __call__(self, time_step) -> np.ndarray:
        obs = time_step.observation
        d = obs["target_position"] - obs["position_estimate"][:, :2]
        heading = np.arctan2(d[:, 1], d[:, 0])
        return np.column_stack([np.ones(self.n), heading / math.pi]).clip(-1.0, 1.0)


def make_policy(name: str, n_auvs: int, seed: int | None = 0):
    """``greedy`` or ``random``.

    Raises:
        ValueError: an unknown name.
    """
    if name == "greedy":
        return GreedyPolicy(n_auvs)
    if name == "random":
        return RandomPolicy(n_auvs, seed)
    raise ValueError(f"unknown policy {name!r}; scripted policies: {', '.join(SCRIPTED_POLICIES)}")

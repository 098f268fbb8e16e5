"""The reward of the data-collection task, term by term (paper eq. 24 with the documented
changes of :class:`RewardWeights`).

Every term is (N,), one value per AUV, computed from the *true* geometry; the reward is their
sum. :func:`reward_terms` is a pure function of what the task hands it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from usvauv_mj.validate import Bounds, choice, constrained, validate_fields

__all__ = ["RewardWeights", "REWARD_TERMS", "reward_terms", "collision_penalty",
           "approach_term"]

#: The names of the terms, in the order they are summed.
REWARD_TERMS = ("target_distance", "overflow", "transmission", "energy", "collision", "border",
                "failure")


_APPROACH_FORMS = ("progress", "distance")
_REFUSED = "reward {name} = {value!r}; expected {expected}"
#: A weight is a Python number of any sign (finite: the type check).
_WEIGHT = Bounds(kinds=(int, float), expected="a finite number (any sign)",
                 message="reward weight {name} = {value!r}; expected {expected}")


@dataclass(frozen=True)
class RewardWeights:
    """Weights and form of the reward terms (paper eq. 24, Table II); distances in m, energy in J.

    ``RewardWeights.paper()`` is eq. 24 to the letter: ``-0.6 d_target`` and ``-0.085 E_k``.
    On this task that reward is maximised by *not* collecting (docs/task.md, "Reward"): a finished
    upload hands the AUV a new, farther target, so the absolute-distance term punishes every
    service, and the physical energy of eight T200s (~1 kJ per 1 s step at full speed, against
    the paper's ~150 W) outweighs everything else. The defaults therefore keep the paper's
    terms and weights but

    - reward *progress* toward the target, ``0.6 (d_prev - d)`` with both distances to the
      current target (``approach="progress"``): the paper's "approaching target SNs" group
      without the penalty on a target hand-over; and
    - weigh the physical energy with ``energy = 2.5e-4`` per J, so that it stays a real part of
      the balance (about half of what moving earns at full speed) without outweighing the
      task (docs/task.md, "Reward");

    and add a one-off ``failure`` penalty for the AUV that ends the episode (this environment
    terminates; the paper's did not).

    Every weight may have any finite sign: each term is ``sign * weight * quantity`` with the
    sign of eq. 24 (:func:`reward_terms`), so a negative weight turns a penalty into a bonus
    (e.g. ``border=-0.1`` rewards leaving the area) and 0 removes the term.
    ``collision_range_m`` is a distance (>= 0).
    """

    target_distance: float = constrained(0.6, _WEIGHT)
    """Approach term: ``+w (d_prev - d)`` or the paper's ``-w d`` (per m)."""
    overflow: float = constrained(0.05, _WEIGHT)
    """``-w N_DO``, N_DO the nodes with a full buffer (per node)."""
    transmission: float = constrained(12.0, _WEIGHT)
    """``+w I_TL`` when the AUV finishes an upload (per upload)."""
    energy: float = constrained(2.5e-4, _WEIGHT)
    """``-w E_k``, the AUV's electrical energy over the step (per J)."""
    collision: float = constrained(6.0, _WEIGHT)
    """``-w sum_{j != k} (R - d_kj)^+`` (per m inside the range)."""
    collision_range_m: float = constrained(12.0, _WEIGHT, Bounds(
        ge=0, message=_REFUSED, expected="a finite distance >= 0 (m)"))
    """R, the distance below which the collision term counts (m), >= 0."""
    border: float = constrained(0.1, _WEIGHT)
    """``-w I_border`` when the next commanded position lies outside the area."""
    failure: float = constrained(100.0, _WEIGHT)
    """Paid once by each AUV that ends the episode (leaves the water or the area by > 50 m;
    a divergence: all). Not in eq. 24, whose toolkit never terminated; without it ending
    the episode would be the best thing to do whenever the expected rewards are negative."""
    approach: str = choice("progress", _APPROACH_FORMS, message=_REFUSED)
    """``progress``: ``+w (d_prev - d)``; ``distance``: the paper's ``-w d``."""

    APPROACH_FORMS = _APPROACH_FORMS

    def __post_init__(self) -> None:
        validate_fields(self)  # the types (every weight a finite number), then the ranges

    @classmethod
    def with_overrides(cls, overrides: dict, name: str = "reward") -> RewardWeights:
        """The defaults with ``overrides`` (field -> value) applied.

        Raises:
            ValueError: not a dict, an unknown field (named after ``name``), or a bad value.
        """
        known = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(overrides, dict) or set(overrides) - known:
            raise ValueError(f"{name} = {overrides!r}; expected a dict with keys among "
                             f"{', '.join(sorted(known))}")
        return cls(**overrides)

    @classmethod
    def paper(cls) -> RewardWeights:
        """Eq. 24 with the paper's Table II weights, literally (absolute distance, 0.085 per J, no
        termination penalty)."""
        return cls(energy=0.085, approach="distance", failure=0.0)


def approach_term(w: RewardWeights, true_xy: np.ndarray, prev_xy: np.ndarray,
                  target_xy: np.ndarray, has_target: np.ndarray) -> np.ndarray:
    """The "approaching target SNs" term (N,).

    ``progress``: ``w (d_prev - d)``, both distances to the *current* target (no jump at a
    hand-over), 0 without a target; ``distance``: the paper's ``-w d``.
    """
    d_target = np.linalg.norm(true_xy - target_xy, axis=1)
    if w.approach == "progress":
        d_prev = np.linalg.norm(prev_xy - target_xy, axis=1)
        return w.target_distance * np.where(has_target, d_prev - d_target, 0.0)
    return -w.target_distance * d_target


def collision_penalty(w: RewardWeights, positions_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``sum_{j != k} w_c (R - d_kj)^+`` per AUV (N,), over *all* j != k (the paper's toolkit
    summed j > i only), and the distance matrix ``d_kj`` (m) with ``inf`` on the diagonal."""
    diff = positions_m[:, None, :] - positions_m[None, :, :]
    d_kj = np.linalg.norm(diff, axis=-1)
    np.fill_diagonal(d_kj, np.inf)
    return np.sum(w.collision * np.maximum(w.collision_range_m - d_kj, 0.0), axis=1), d_kj


def reward_terms(w: RewardWeights, *, approach: np.ndarray, collision: np.ndarray,
                 n_full: int, transmitted: np.ndarray, energy_j: np.ndarray,
                 border: np.ndarray, failed: np.ndarray) -> dict[str, np.ndarray]:
    """Every term of the reward (N,) by name (:data:`REWARD_TERMS`), signs included.

    Args:
        w: weights and form.
        approach: :func:`approach_term`.
        collision: the (positive) penalty of :func:`collision_penalty`.
        n_full: N_DO, the nodes with a full buffer.
        transmitted: I_TL, 1 for an AUV that finished an upload this step.
        energy_j: E_k, the AUV's electrical energy over the step (J).
        border: I_border (0/1).
        failed: 1 for an AUV that ended the episode.
    """
    n = len(approach)
    return {
        "target_distance": approach,
        "overflow": np.full(n, -w.overflow * n_full),
        "transmission": w.transmission * transmitted,
        "energy": -w.energy * energy_j,
        "collision": -collision,
        "border": -w.border * border,
        "failure": -w.failure * failed,
    }

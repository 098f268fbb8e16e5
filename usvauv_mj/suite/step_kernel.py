"""The per-step bookkeeping of the data-collection task in one compiled pass.

After the physics of a control step the task needs, from a few small arrays: the reward terms
(:func:`usvauv_mj.suite.reward.approach_term`, :func:`~usvauv_mj.suite.reward.collision_penalty`,
:func:`~usvauv_mj.suite.reward.reward_terms`) and their sum, the border flags I_border, the
AUVs that end the episode, and the episode metrics' accumulators
(:meth:`usvauv_mj.suite.metrics.EpisodeMetrics.add_step`). Written with NumPy, that is about
a hundred small array operations a step; :func:`step_bookkeeping` does it in one call with
the same floating-point operations in the same order, so that the results are bit for bit
those of the NumPy functions, which stay as its oracle (``tests/test_step_kernel.py``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from usvauv_mj.domain import DOMAIN, Domain
from usvauv_mj.suite.reward import REWARD_TERMS, RewardWeights

__all__ = ["StepOutcome", "step_bookkeeping", "SURFACED_Z_M", "FAR_MARGIN_M"]

#: An AUV above this depth has left the water (m, world z).
SURFACED_Z_M = -0.5
#: An AUV farther than this outside the area has left it (m).
FAR_MARGIN_M = 50.0


@numba.njit(cache=True, nogil=True)
def _kernel(true, prev, est, target, node_xy, commanded, energy_j, transmitted, n_full,
            all_failed, w, progress, dt, x_max, y_max, surfaced_z, far_margin, coll_dist,
            terms, reward, border, failed, path_m, err_sum, err_count,
            energy_acc):  # pragma: no cover - compiled
    n = true.shape[0]
    # reward terms (true geometry), rows in REWARD_TERMS order
    for k in range(n):
        node = target[k]
        has = node >= 0
        tx = node_xy[node, 0] if has else true[k, 0]
        ty = node_xy[node, 1] if has else true[k, 1]
        d = math.sqrt((true[k, 0] - tx) ** 2 + (true[k, 1] - ty) ** 2)
        if progress:
            dp = math.sqrt((prev[k, 0] - tx) ** 2 + (prev[k, 1] - ty) ** 2)
            terms[0, k] = w[0] * ((dp - d) if has else 0.0)
        else:
            terms[0, k] = -w[0] * d
        terms[1, k] = -w[1] * n_full
        terms[2, k] = w[2] * transmitted[k]
        terms[3, k] = -w[3] * energy_j[k]
        c = 0.0
        for j in range(n):
            if j == k:
                c += w[4] * 0.0  # the diagonal's (R - inf)^+ = 0, added as NumPy adds it
                continue
            djk = math.sqrt((true[k, 0] - true[j, 0]) ** 2 + (true[k, 1] - true[j, 1]) ** 2
                            + (true[k, 2] - true[j, 2]) ** 2)
            c += w[4] * max(w[5] - djk, 0.0)
        terms[4, k] = -c
        # I_border: the next position predicted from the command leaves the area
        v, th = commanded[k, 0], commanded[k, 1]
        nx = est[k, 0] + (v * dt) * math.cos(th)
        ny = est[k, 1] + (v * dt) * math.sin(th)
        border[k] = 1.0 if (nx < 0 or nx > x_max or ny < 0 or ny > y_max) else 0.0
        terms[5, k] = -w[6] * border[k]
        # terminations: a divergence (all), out of the water, far out of the area
        failed[k] = (all_failed or true[k, 2] > surfaced_z
                     or abs(true[k, 0] - x_max / 2) > x_max / 2 + far_margin
                     or abs(true[k, 1] - y_max / 2) > y_max / 2 + far_margin)
        terms[6, k] = -w[7] * (1.0 if failed[k] else 0.0)
        r = 0.0
        for i in range(7):
            r = r + terms[i, k]
        reward[k] = r
    # metrics accumulators
    collisions = 0
    violations = 0
    reward_sum = 0.0
    for k in range(n):
        reward_sum += reward[k]
        energy_acc[k] += energy_j[k]
        path_m[k] += math.sqrt((true[k, 0] - prev[k, 0]) ** 2 + (true[k, 1] - prev[k, 1]) ** 2
                               + (true[k, 2] - prev[k, 2]) ** 2)
        for j in range(k + 1, n):
            djk = math.sqrt((true[k, 0] - true[j, 0]) ** 2 + (true[k, 1] - true[j, 1]) ** 2
                            + (true[k, 2] - true[j, 2]) ** 2)
            if djk < coll_dist:
                collisions += 1
        x, y = true[k, 0], true[k, 1]
        if x < 0 or x > x_max or y < 0 or y > y_max:
            violations += 1
        e = math.sqrt((est[k, 0] - x) ** 2 + (est[k, 1] - y) ** 2)
        if math.isfinite(e):
            err_sum[k] += e
            err_count[k] += 1.0
    return collisions, violations, reward_sum


class StepOutcome:
    """What :func:`step_bookkeeping` returns: the reward terms by name (``terms``: the rows
    of ``table``, one (7, N) array in :data:`REWARD_TERMS` order), their sum (N,), I_border
    (N,), the AUVs that end the episode (N,) bool, and the indices of those that surfaced or
    left the area (for the failure's message)."""

    __slots__ = ("terms", "table", "reward", "border", "failed", "surfaced", "far")

    def __init__(self, terms, reward, border, failed, surfaced, far, table=None) -> None:
        self.terms, self.reward, self.border = terms, reward, border
        self.failed, self.surfaced, self.far = failed, surfaced, far
        self.table = table


_NONE = np.zeros(0, dtype=np.intp)
_NONE.flags.writeable = False
_weights_of: tuple = (None, None)  # the last RewardWeights and its array, set as one pair


def _weights(w: RewardWeights) -> np.ndarray:
    """The kernel's weight vector of ``w`` (a frozen dataclass: kept for the next call; the
    pair is read and replaced whole, so two callers with other weights never mix them)."""
    global _weights_of
    last, arr = _weights_of
    if last is not w:
        arr = np.array([w.target_distance, w.overflow, w.transmission, w.energy,
                        w.collision, w.collision_range_m, w.border, w.failure])
        arr.flags.writeable = False
        _weights_of = (w, arr)
    return arr


def step_bookkeeping(w: RewardWeights, metrics, *, true_m: np.ndarray, prev_true_m: np.ndarray,
                     estimate_m: np.ndarray, target: np.ndarray, node_xy_m: np.ndarray,
                     commanded: np.ndarray, energy_j: np.ndarray, transmitted: np.ndarray,
                     n_full: int, diverged: bool, control_timestep_s: float,
                     domain: Domain = DOMAIN) -> StepOutcome:
    """The reward terms, border flags, terminations and metric accumulators of one step.

    The same quantities, in the same floating-point order, as ``approach_term``,
    ``collision_penalty``, ``reward_terms`` (summed in :data:`REWARD_TERMS` order), the task's
    border prediction and terminations, and :meth:`EpisodeMetrics.add_step` (whose
    accumulators ``metrics`` it updates in place).

    Args:
        w: the reward's weights and form.
        metrics: the episode's :class:`~usvauv_mj.suite.metrics.EpisodeMetrics`.
        true_m: true AUV positions after the step (N, 3) (m, world).
        prev_true_m: true positions before it (N, 3) (m).
        estimate_m: USBL/EKF estimates after the step (N, 3) (m).
        target: each AUV's target node (N,) (-1: none).
        node_xy_m: the nodes' horizontal positions (n_nodes, 2) (m).
        commanded: commanded speed (m/s) and heading (rad) (N, 2).
        energy_j: each AUV's electrical energy over the step (N,) (J).
        transmitted: I_TL (N,).
        n_full: N_DO.
        diverged: the physics was rolled back (every AUV fails).
        control_timestep_s: one step (s).
        domain: the area.
    """
    n = len(true_m)
    terms = np.empty((len(REWARD_TERMS), n))
    reward = np.empty(n)
    border = np.empty(n)
    failed = np.empty(n, dtype=np.bool_)
    weights = _weights(w)
    collisions, violations, reward_sum = _kernel(
        true_m, prev_true_m, estimate_m, target, node_xy_m, commanded,
        np.ascontiguousarray(energy_j, dtype=np.float64),
        np.ascontiguousarray(transmitted, dtype=np.float64), float(n_full), bool(diverged),
        weights, w.approach == "progress", float(control_timestep_s), float(domain.x_m),
        float(domain.y_m), SURFACED_Z_M, FAR_MARGIN_M, float(metrics.collision_distance_m),
        terms, reward, border, failed, metrics.path_m, metrics.position_error_sum_m,
        metrics.position_error_count, metrics.energy_j)
    metrics.steps += 1
    metrics.reward_sum += reward_sum
    metrics.collisions += collisions
    metrics.border_violations += violations
    if diverged or failed.any():
        surfaced = np.flatnonzero(true_m[:, 2] > SURFACED_Z_M)
        half = np.array([domain.x_m, domain.y_m]) / 2
        far = np.flatnonzero((np.abs(true_m[:, :2] - half) > half + FAR_MARGIN_M).any(axis=1))
    else:  # ``failed`` holds these conditions (and the divergence): none surfaced or left
        surfaced = far = _NONE
    return StepOutcome(dict(zip(REWARD_TERMS, terms, strict=True)), reward, border, failed,
                       surfaced, far, terms)

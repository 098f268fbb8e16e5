"""The compiled per-step bookkeeping against its NumPy oracle, bit for bit."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from usvauv_mj.domain import DOMAIN
from usvauv_mj.suite.metrics import EpisodeMetrics
from usvauv_mj.suite.reward import (
    REWARD_TERMS,
    RewardWeights,
    approach_term,
    collision_penalty,
    reward_terms,
)
from usvauv_mj.suite.step_kernel import FAR_MARGIN_M, SURFACED_Z_M, step_bookkeeping


def _oracle(w, metrics, true, prev, est, target, node_xy, commanded, energy, transmitted,
            n_full, diverged, dt):
    """The task's NumPy bookkeeping, as it was written before the kernel."""
    has = target >= 0
    tgt = np.where(has[:, None], node_xy[np.maximum(target, 0)], true[:, :2])
    approach = approach_term(w, true[:, :2], prev[:, :2], tgt, has)
    collide, _ = collision_penalty(w, true)
    v, th = commanded[:, 0], commanded[:, 1]
    nxt = est[:, :2] + (v * dt)[:, None] * np.column_stack([np.cos(th), np.sin(th)])
    border = DOMAIN.outside(nxt).astype(float)
    failed = np.zeros(len(true), dtype=bool)
    if diverged:
        failed[:] = True
    surfaced = np.flatnonzero(true[:, 2] > SURFACED_Z_M)
    half = np.array([DOMAIN.x_m, DOMAIN.y_m]) / 2
    far = np.flatnonzero((np.abs(true[:, :2] - half) > half + FAR_MARGIN_M).any(axis=1))
    failed[surfaced] = failed[far] = True
    terms = reward_terms(w, approach=approach, collision=collide, n_full=n_full,
                         transmitted=transmitted, energy_j=energy, border=border, failed=failed)
    reward = sum(terms.values())
    metrics.add_step(positions_m=true, prev_positions_m=prev, energy_j=energy, reward=reward,
                     estimate_m=est)
    return terms, reward, border, failed, surfaced, far


def _same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("approach", ["progress", "distance"])
def test_kernel_is_bit_identical_to_the_numpy_oracle(n, approach):
    rng = np.random.default_rng(10 * n + len(approach))
    w = RewardWeights(approach=approach)
    ref_m = EpisodeMetrics(n, 1.0, 5.0)
    ker_m = copy.deepcopy(ref_m)
    node_xy = rng.uniform(10, 190, (30, 2))
    for step in range(300):
        spread = [10.0, 60.0, 300.0][step % 3]  # collisions, near misses, far out of the area
        true = np.column_stack([rng.uniform(-spread / 3, spread, (n, 2)),
                                rng.uniform(-101, -99, n)])
        if step % 13 == 0:
            true[-1, 2] = 0.2  # out of the water
        prev = true + rng.normal(0, 1, (n, 3))
        est = true + rng.normal(0, 0.5, (n, 3))
        if step % 11 == 0:
            est[0, 0] = np.nan  # no estimate: not counted in the positioning error
        target = rng.integers(-1, 30, n)
        commanded = np.column_stack([rng.uniform(0, 2, n), rng.uniform(-np.pi, np.pi, n)])
        energy = rng.uniform(0, 500, n)
        transmitted = (rng.uniform(size=n) < 0.2).astype(float)
        n_full = int(rng.integers(0, 30))
        diverged = step % 37 == 0
        args = (true, prev, est, target, node_xy, commanded, energy, transmitted, n_full,
                diverged, 1.0)
        terms, reward, border, failed, surfaced, far = _oracle(w, ref_m, *args)
        out = step_bookkeeping(w, ker_m, true_m=true, prev_true_m=prev, estimate_m=est,
                               target=target, node_xy_m=node_xy, commanded=commanded,
                               energy_j=energy, transmitted=transmitted, n_full=n_full,
                               diverged=diverged, control_timestep_s=1.0)
        assert list(out.terms) == list(REWARD_TERMS)
        for k in REWARD_TERMS:
            assert _same(out.terms[k], terms[k]), (step, k, out.terms[k], terms[k])
        assert _same(out.reward, reward), step
        assert _same(out.border, border) and _same(out.failed, failed), step
        assert _same(out.surfaced, surfaced) and _same(out.far, far), step
    assert ref_m.as_dict() == ker_m.as_dict()
    for name in ("energy_j", "path_m", "position_error_sum_m", "position_error_count"):
        assert _same(getattr(ker_m, name), getattr(ref_m, name)), name
    assert (ker_m.reward_sum, ker_m.collisions, ker_m.border_violations, ker_m.steps) == (
        ref_m.reward_sum, ref_m.collisions, ref_m.border_violations, ref_m.steps)
    assert ref_m.border_violations > 0 and (n == 1 or ref_m.collisions > 0)  # cases exercised

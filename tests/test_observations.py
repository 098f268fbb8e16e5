"""The compiled observation kernel against its NumPy oracle (own_features, team_features)."""

from __future__ import annotations

import numpy as np
import pytest

from usvauv_mj.suite.observations import (
    K_NEAREST,
    MATE_RANGE_M,
    OWN_DIM,
    observe,
    own_features,
    team_features,
)

_B = 282.842712474619
_V = 1.0


def _reference(est, vel, heading, tgt, rho, border):
    n = len(est)
    p = est[:, :2] / _B
    rel = tgt / _B - p
    own = own_features(p, rel, rho, border, vel[:, :2] / _V, heading)
    others = [np.delete(p, k, axis=0) - p[k] for k in range(n)]
    state = np.concatenate([np.stack([o.reshape(-1) for o in others]) if n > 1
                            else np.zeros((1, 0)), own], axis=1)
    return state, team_features(own, est, vel, _V)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_kernel_equals_numpy_oracle_on_random_geometries(n):
    rng = np.random.default_rng(n)
    for trial in range(200):
        # clusters inside and outside the mate range, some AUVs on top of each other
        spread = [5.0, 40.0, 200.0][trial % 3]
        est = np.column_stack([rng.uniform(0, spread, (n, 2)), rng.uniform(-110, -90, n)])
        if n > 2 and trial % 7 == 0:
            est[1] = est[0]  # zero distance: no unit vector, closeness 1
        if n > 3 and trial % 5 == 0:
            est[3, :2] = est[0, :2] + (est[2, :2] - est[0, :2])[::-1]  # a distance tie
        vel = rng.normal(0, 0.5, (n, 3))
        heading = rng.uniform(-np.pi, np.pi, n)
        tgt = rng.uniform(0, 200, (n, 2))
        border = rng.integers(0, 2, n).astype(float)
        rho = rng.uniform()
        state, team = observe(est, vel, heading, tgt, rho, border, _B, _V)
        ref_state, ref_team = _reference(est, vel, heading, tgt, rho, border)
        assert state.shape == ref_state.shape and team.shape == ref_team.shape
        np.testing.assert_allclose(state, ref_state, rtol=0, atol=1e-14)
        np.testing.assert_allclose(team, ref_team, rtol=0, atol=1e-14)


def test_mates_out_of_range_leave_zero_slots_and_ties_keep_index_order():
    est = np.array([[0.0, 0.0, -100], [10.0, 0.0, -100], [0.0, 10.0, -100],
                    [MATE_RANGE_M + 1, 0.0, -100]])
    vel = np.zeros((4, 3))
    _, team = observe(est, vel, np.zeros(4), np.ones((4, 2)), 0.0, np.zeros(4), _B, _V)
    slots = team[0, OWN_DIM:].reshape(K_NEAREST, -1)
    np.testing.assert_array_equal(slots[0], [1, 0, 1 - 10 / MATE_RANGE_M, 0, 0, 1])  # mate 1
    np.testing.assert_array_equal(slots[1], [0, 1, 1 - 10 / MATE_RANGE_M, 0, 0, 1])  # mate 2
    np.testing.assert_array_equal(slots[2], np.zeros(6))  # mate 3 is out of range


def test_env_observation_is_the_oracles():
    from usvauv_mj import suite
    from usvauv_mj.policies import make_policy

    for n in (1, 3):
        env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
            n_auvs=n, sea="extreme", usv_planner="fixed_center", random=3, episode_steps=40))
        policy = make_policy("greedy", n)
        ts = env.reset()
        while not ts.last():
            ref = env.task.observation_reference()
            for key in ("state", "team"):
                np.testing.assert_allclose(ts.observation[key], ref[key], rtol=0, atol=1e-14)
            ts = env.step(policy(ts))

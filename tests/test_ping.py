"""The compiled USBL ping (sensing.ping) equals its NumPy oracle, draw for draw."""

from __future__ import annotations

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.sensing import (
    AuvEkf,
    AuvEkfConfig,
    AuvNavConfig,
    AuvNavSensors,
    Usbl,
    UsblConfig,
    UsvNavConfig,
    UsvNavSensors,
)
from usvauv_mj.sensing.ping import (
    UsblPing,
    _lu3,
    _mm,
    _solve3_many,
    ping_draw_count,
    ping_reference,
)


def _numpy_blas_is_the_kernels() -> bool:
    """Whether NumPy's matmul and solve round as the kernel reproduces them (OpenBLAS's FMA
    kernels, as on x86-64 with FMA): then the kernel must be bit-identical, else within
    rounding."""
    rng = np.random.default_rng(0)
    for shape in ((2, 3, 3), (6, 6, 6), (3, 6, 6)):
        a, b = rng.standard_normal(shape[:2]), rng.standard_normal(shape[1:])
        out = np.empty((shape[0], shape[2]))
        _mm(a, b, out)
        if out.tobytes() != (a @ b).tobytes():
            return False
    s, b = rng.standard_normal((3, 3)), rng.standard_normal((3, 6))
    lu, piv, x = np.empty((3, 3)), np.zeros(3, np.int64), np.empty((3, 6))
    _lu3(s, lu, piv)
    _solve3_many(lu, piv, b, x)
    return x.tobytes() == np.linalg.solve(s, b).tobytes()


BITWISE = _numpy_blas_is_the_kernels()


def _fields(r, ekf):
    m = r.measurement
    out = dict(phase=m.phase_diff_rad, slant=m.slant_range_m, snr=m.snr_db,
               processed=m.processed_snr_db, sigma=m.sigma_rad, range_sigma=m.range_sigma_m,
               detected=m.detected, frequency=m.frequency_hz, gps=r.gps, rpy=r.rpy, fix=r.fix,
               dvl=r.velocity, heading=r.heading, estimate=r.estimate,
               velocity_estimate=r.velocity_estimate, usv_velocity=r.usv_velocity)
    if ekf is not None:
        s = ekf._s
        out.update(x=s.x, p=s.p, initialized=s.initialized, rejections=s.rejections)
    return out


def _assert_same(a: dict, b: dict, where: str) -> None:
    assert a.keys() == b.keys()
    for key in a:
        x, y = np.asarray(a[key]), np.asarray(b[key])
        assert x.shape == y.shape and x.dtype == y.dtype, (where, key, x.shape, y.shape)
        if BITWISE:
            assert x.tobytes() == y.tobytes(), (where, key, x, y)
        elif x.dtype.kind in "bi":
            np.testing.assert_array_equal(x, y, err_msg=f"{where} {key}")
        else:
            np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=f"{where} {key}")
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * max(1.0, np.nanmax(
                np.abs(x), initial=0.0)), err_msg=f"{where} {key}")


CONFIGS = {
    "default": dict(),
    # a lever arm off the GNSS point, a phase floor, DGPS, a twitchy gate that rejects and
    # re-initialises often
    "variant": dict(usbl=UsblConfig(array_offset_body_m=(0.4, -0.2, -0.5),
                                    phase_noise_floor_rad=0.002),
                    usv_nav=UsvNavConfig.preset("dgps"),
                    auv_nav=AuvNavConfig(dvl_std_m_s=0.05, depth_std_m=0.1),
                    ekf=AuvEkfConfig(gate_sigma=2.0, max_rejections=1)),
}


@pytest.mark.parametrize("config", sorted(CONFIGS))
@pytest.mark.parametrize("use_ekf", [True, False])
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_kernel_equals_the_numpy_oracle_over_random_geometries(n, use_ekf, config):
    cfg = CONFIGS[config]
    usbl = Usbl(cfg.get("usbl"))
    usv_nav, auv_nav = UsvNavSensors(cfg.get("usv_nav")), AuvNavSensors(cfg.get("auv_nav"))
    seen = dict(undetected=0, rejected=0, reinitialised=0, uninitialised=0)
    for episode in range(3):
        rng = np.random.default_rng(100 * n + 10 * episode + use_ekf)
        seed = int(rng.integers(2**31))
        ra, rb = np.random.RandomState(seed), np.random.RandomState(seed)
        ekf_a, ekf_b = ((AuvEkf(usbl, n, cfg.get("ekf")), AuvEkf(usbl, n, cfg.get("ekf")))
                        if use_ekf else (None, None))
        ping = UsblPing(usbl, usv_nav, auv_nav, n, 1.0)
        usv = np.array([250.0, 250.0, 0.2]) + rng.uniform(-20.0, 20.0, 3) * [1.0, 1.0, 0.01]
        auv = np.column_stack([rng.uniform(0.0, 500.0, (n, 2)), rng.uniform(-115.0, -5.0, n)])
        vel = rng.normal(0.0, 0.5, (n, 3))
        prev_a = prev_b = None
        for step in range(25):
            first = step == 0
            rpy = rng.normal(0.0, [0.1, 0.1, 2.0])
            far = auv.copy()
            if step % 7 == 3 or step == 0:  # one AUV out of the USBL's range: no reply, no
                far[rng.integers(n), :2] += 3000.0  # fix (on the first ping: no EKF state)
            if step % 9 == 5:  # a jump the constant-velocity model cannot follow
                auv[rng.integers(n), :2] += rng.uniform(30.0, 60.0)
            yaw = rng.uniform(-np.pi, np.pi, n)
            if ekf_a is not None:
                seen["reinitialised"] += int(np.sum(
                    ekf_a._s.rejections >= ekf_a.config.max_rejections))
            a = ping_reference(usbl, usv_nav, auv_nav, ekf_a, 1.0, usv, rpy, far, vel, yaw, ra,
                               first, *(prev_a or (None, None)))
            b = ping.ping(usv, rpy, far, vel, yaw, rb, ekf_b, first, *(prev_b or (None, None)))
            _assert_same(_fields(a, ekf_a), _fields(b, ekf_b), f"episode {episode} step {step}")
            # the same draws, no more and no fewer
            assert str(ra.get_state()) == str(rb.get_state())
            seen["undetected"] += int(np.sum(~a.measurement.detected))
            if ekf_a is not None:
                seen["rejected"] += int(np.sum(ekf_a._s.rejections > 0))
                seen["uninitialised"] += int(np.sum(~ekf_a._s.initialized))
            prev_a, prev_b = (a.estimate, a.gps), (b.estimate, b.gps)
            usv = usv + rng.normal(0.0, 1.0, 3) * [1.0, 1.0, 0.01]
            auv = auv + vel + rng.normal(0.0, 0.05, (n, 3))
    # the cases the comparison is for did occur
    assert seen["undetected"] > 0
    if use_ekf:
        assert seen["rejected"] > 0 and seen["reinitialised"] > 0 and seen["uninitialised"] > 0


@pytest.mark.parametrize("first", [True, False])
def test_the_draws_come_in_the_documented_order(first):
    n, usbl = 3, Usbl()
    usv_nav, auv_nav = UsvNavSensors(), AuvNavSensors()
    ekf = AuvEkf(usbl, n)
    ping = UsblPing(usbl, usv_nav, auv_nav, n, 1.0)
    usv, rpy = np.array([250.0, 250.0, 0.0]), np.array([0.02, -0.01, 0.7])
    auv = np.array([[200.0, 240.0, -50.0], [300.0, 260.0, -60.0], [260.0, 200.0, -40.0]])
    vel, yaw = np.full((n, 3), 0.3), np.array([0.1, 0.2, 0.3])
    prev = None
    if not first:
        prev = ping.ping(usv, rpy, auv, None, yaw, np.random.RandomState(1), ekf, True)
        prev = (prev.estimate, prev.gps)
    r = ping.ping(usv, rpy, auv, vel, yaw, np.random.RandomState(7), ekf, first,
                  *(prev or (None, None)))
    z = np.random.RandomState(7).standard_normal(ping_draw_count(n, first, True))
    nav, anav = usv_nav.config, auv_nav.config
    o = 3 * n
    std_pos = [nav.gps_horizontal_std_m] * 2 + [nav.gps_vertical_std_m]
    std_att = [nav.roll_pitch_std_rad] * 2 + [nav.heading_std_rad]
    np.testing.assert_allclose(r.gps, usv + np.multiply(std_pos, z[o:o + 3]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.rpy, rpy + np.multiply(std_att, z[o + 3:o + 6]), atol=1e-12)
    o += 6
    if not first:
        np.testing.assert_allclose(r.velocity, vel + anav.dvl_std_m_s
                                   * z[o:o + 3 * n].reshape(n, 3), atol=1e-12)
        o += 3 * n
    np.testing.assert_allclose(r.heading, yaw + anav.heading_std_rad * z[o:o + n], atol=1e-12)
    assert len(z) == o + n + (0 if first else n)  # the depth noises close the ping
    # the range noise: measured minus true slant range is sigma times its draw
    off = auv - (usv + usbl.array_pose(usv, rpy)[1] @ usbl._lever_body)
    slant = np.linalg.norm(off, axis=1)
    np.testing.assert_allclose(r.measurement.slant_range_m - slant,
                               r.measurement.range_sigma_m * z[2 * n:3 * n], atol=1e-9)


def test_non_finite_inputs_raise_and_leave_the_filter_alone():
    usbl = Usbl()
    ping = UsblPing(usbl, UsvNavSensors(), AuvNavSensors(), 2, 1.0)
    ekf = AuvEkf(usbl, 2)
    usv, rpy = np.array([250.0, 250.0, 0.0]), np.zeros(3)
    auv, yaw = np.array([[200.0, 200.0, -50.0], [300.0, 300.0, -50.0]]), np.zeros(2)
    r = ping.ping(usv, rpy, auv, None, yaw, np.random.RandomState(0), ekf, True)
    x, p = ekf._s.x.copy(), ekf._s.p.copy()
    bad_auv = auv.copy()
    bad_auv[1, 2] = np.nan
    inf_usv = usv + [np.inf, 0.0, 0.0]
    for args, match in (((inf_usv, rpy, auv), r"usv_pos_world = .* contains NaN or inf"),
                        ((usv, rpy + np.nan, auv), r"usv_rpy_rad = .* contains NaN or inf"),
                        ((usv, rpy, bad_auv), "auv_pos_world contains NaN or inf")):
        with pytest.raises(ValueError, match=match):
            ping.ping(*args, np.zeros((2, 3)), yaw, np.random.RandomState(0), ekf, False,
                      r.estimate, r.gps)
        with pytest.raises(ValueError, match=match):  # the oracle says the same
            ping_reference(usbl, UsvNavSensors(), AuvNavSensors(), AuvEkf(usbl, 2), 1.0, *args,
                           np.zeros((2, 3)), yaw, np.random.RandomState(0), False, r.estimate,
                           r.gps)
    assert ekf._s.x.tobytes() == x.tobytes() and ekf._s.p.tobytes() == p.tobytes()
    with pytest.raises(ValueError, match=r"expected \(3,\), \(3,\), \(2, 3\), \(2,\)"):
        ping.ping(usv, rpy, auv[:1], None, yaw, np.random.RandomState(0), ekf, True)
    with pytest.raises(ValueError, match="the EKF has 3 AUVs; this ping has 2"):
        ping.ping(usv, rpy, auv, None, yaw, np.random.RandomState(0), AuvEkf(usbl, 3), True)
    with pytest.raises(ValueError, match="dt_s = 0.0 must be finite and > 0"):
        UsblPing(usbl, UsvNavSensors(), AuvNavSensors(), 2, 0.0)


def test_a_singular_innovation_covariance_raises_like_the_oracle():
    # a velocity covariance of -Q becomes exactly 0 in the prediction; with a noiseless DVL the
    # innovation covariance of the velocity update is the zero matrix
    usbl, usv_nav = Usbl(), UsvNavSensors()
    auv_nav = AuvNavSensors(AuvNavConfig(dvl_std_m_s=0.0))
    usv, rpy = np.array([250.0, 250.0, 0.0]), np.zeros(3)
    auv, yaw = np.array([[200.0, 200.0, -50.0], [300.0, 300.0, -50.0]]), np.zeros(2)
    errors = []
    for native in (True, False):
        ekf = AuvEkf(usbl, 2)
        ping = UsblPing(usbl, usv_nav, auv_nav, 2, 1.0)
        r = ping.ping(usv, rpy, auv, None, yaw, np.random.RandomState(0), ekf, True)
        q22 = ekf.config.accel_noise_std_m_s2**2 * 1.0**2
        ekf._s.p[1, 3:, 3:] = -q22 * np.eye(3)
        args = (usv, rpy, auv, np.zeros((2, 3)), yaw, np.random.RandomState(1))
        with pytest.raises(np.linalg.LinAlgError, match="Singular matrix") as info:
            if native:
                ping.ping(*args, ekf, False, r.estimate, r.gps)
            else:
                ping_reference(usbl, usv_nav, auv_nav, ekf, 1.0, *args, False, r.estimate,
                               r.gps)
        errors.append(str(info.value))
    assert errors[0] == errors[1]


@pytest.mark.parametrize("n, use_ekf", [(1, True), (3, False)])
def test_an_episode_with_the_kernel_is_the_episode_with_the_oracle(n, use_ekf):
    envs = [suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=n, sea="extreme", usv_planner="fixed_center", random=3, episode_steps=12,
        use_ekf=use_ekf)) for _ in range(2)]
    oracle = envs[1].task
    oracle._ping = oracle._ping_reference
    actions = np.random.RandomState(5).uniform(-1.0, 1.0, (12, n, 2))
    traces = []
    for env in envs:
        trace = []
        ts = env.reset()
        trace.append(_fields_of_task(env.task))
        for a in actions:
            ts = env.step(a)
            trace.append(_fields_of_task(env.task) | {"qpos": env.physics.data.qpos.copy(),
                                                      "reward": np.asarray(ts.reward)})
        env.physics.hydro.close()
        traces.append(trace)
    assert (envs[0].task.ekf is None) == (not use_ekf)
    for step, (a, b) in enumerate(zip(*traces, strict=True)):
        _assert_same(a, b, f"step {step}")


def _fields_of_task(task) -> dict:
    m = task.last_measurement
    return dict(phase=m.phase_diff_rad, slant=m.slant_range_m, detected=m.detected,
                gps=task.gps, fix=task.fix, estimate=task.estimate,
                velocity_estimate=task.velocity_estimate, heading=task.heading_estimate,
                usv_velocity=task.usv_velocity_estimate, usv_rpy=task.usv_rpy_estimate,
                usv_true_xy=task.usv_true_xy)

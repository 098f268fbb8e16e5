"""USBL simulator: sonar-equation terms, array-frame geometry, realism, estimator and EKF."""

import math

import numpy as np
import pytest

from usvauv_mj.sensing import (
    GPS_PRESETS,
    USBL_FREQUENCIES_HZ,
    AuvEkf,
    AuvEkfConfig,
    Usbl,
    UsblConfig,
    UsvNavConfig,
    UsvNavSensors,
    ambient_noise_psd_db,
    rotation_world_body,
    thorp_absorption_db_per_km,
    transmission_loss_db,
)

TILT = np.radians([5.0, -3.0, 30.0])


def _quiet_usbl(**kw):
    """A USBL with negligible noise (huge source level, no floors)."""
    return Usbl(UsblConfig(source_level_db=300.0, range_noise_floor_m=0.0, **kw))


# --- sonar equation ---------------------------------------------------------------------------


def test_thorp_hand_values():
    # alpha(f) = 0.11 f^2/(1+f^2) + 44 f^2/(4100+f^2) + 2.75e-4 f^2 + 0.003, f in kHz
    assert thorp_absorption_db_per_km(10e3) == pytest.approx(
        0.11 * 100 / 101 + 44 * 100 / 4200 + 2.75e-4 * 100 + 0.003, rel=1e-12
    )
    assert thorp_absorption_db_per_km(10e3) == pytest.approx(1.187, abs=1e-3)
    assert thorp_absorption_db_per_km(1e3) == pytest.approx(0.0690, abs=1e-4)
    a = thorp_absorption_db_per_km(np.array(USBL_FREQUENCIES_HZ))
    assert np.all(np.diff(a) > 0)  # absorption grows with frequency


def test_transmission_loss_spherical_plus_absorption():
    f = 12e3
    tl = transmission_loss_db(1000.0, f, spreading_factor=2.0)
    assert tl == pytest.approx(60.0 + thorp_absorption_db_per_km(f), rel=1e-12)
    assert transmission_loss_db(1000.0, f, 1.5) == pytest.approx(
        45.0 + thorp_absorption_db_per_km(f)
    )
    assert transmission_loss_db(0.1, f) == pytest.approx(transmission_loss_db(1.0, f))


def test_ambient_noise_wind_law_and_thermal_limit():
    # At 12 kHz wind noise dominates: +7.5 (sqrt(w2) - sqrt(w1)) dB between two wind speeds.
    n10 = ambient_noise_psd_db(12e3, 0.5, 10.0)
    n20 = ambient_noise_psd_db(12e3, 0.5, 20.0)
    assert n20 - n10 == pytest.approx(7.5 * (math.sqrt(20) - math.sqrt(10)), abs=0.05)
    # At 1 MHz thermal noise (-15 + 20 log f_kHz = 45 dB) dominates.
    assert ambient_noise_psd_db(1e6, 0.5, 0.0) == pytest.approx(45.0, abs=0.1)
    # Shipping: +20 dB per unit of s where it dominates (100 Hz, calm, busy shipping).
    d = ambient_noise_psd_db(100.0, 1.0, 0.0) - ambient_noise_psd_db(100.0, 0.5, 0.0)
    assert d == pytest.approx(10.0, abs=0.1)


def test_noise_model_crb_laws():
    u = Usbl()
    cfg = u.config
    snr, post, sigma, rs = u.noise_model(150.0, 12e3)
    expected_snr = (
        cfg.source_level_db
        - transmission_loss_db(150.0, 12e3)
        - ambient_noise_psd_db(12e3, cfg.shipping_activity, cfg.wind_speed_m_s)
        - 10 * math.log10(cfg.bandwidth_hz)
        + cfg.directivity_index_db
    )
    assert snr == pytest.approx(expected_snr)
    assert post - snr == pytest.approx(10 * math.log10(cfg.bandwidth_hz * cfg.pulse_duration_s))
    assert sigma == pytest.approx(10 ** (-post / 20))  # 1/sqrt(E/N0)
    # Doubling the pulse doubles E/N0: sigma / sqrt(2).
    u2 = Usbl(UsblConfig(pulse_duration_s=2 * cfg.pulse_duration_s))
    assert u2.noise_model(150.0, 12e3)[2] == pytest.approx(sigma / math.sqrt(2))
    # Further is noisier.
    r = np.array([50.0, 100.0, 200.0, 300.0])
    assert np.all(np.diff(u.noise_model(r, 12e3)[2]) > 0)
    assert np.all(np.diff(u.noise_model(r, 12e3)[3]) >= 0)
    assert rs >= cfg.range_noise_floor_m


# --- geometry and estimator -------------------------------------------------------------------


def test_rotation_is_zyx_and_orthonormal():
    r = rotation_world_body(TILT)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0)
    yaw90 = rotation_world_body([0.0, 0.0, math.pi / 2])
    np.testing.assert_allclose(yaw90 @ [1, 0, 0], [0, 1, 0], atol=1e-15)  # x_body -> +y_world
    roll = rotation_world_body([0.1, 0.0, 0.0])
    np.testing.assert_allclose(roll @ [0, 1, 0], [0, math.cos(0.1), math.sin(0.1)], atol=1e-15)


def test_phase_sign_in_array_frame():
    u = _quiet_usbl(array_offset_body_m=(0.0, 0.0, 0.0))
    usv = np.zeros(3)
    auv = np.array([[0.0, 50.0, -50.0]])  # world +y
    rs = np.random.RandomState(0)
    level = u.measure(usv, np.zeros(3), auv, rs)
    assert level.phase_diff_rad[0, 0] == pytest.approx(0.0, abs=1e-6)
    a = u.phase_scale(12e3)
    assert level.phase_diff_rad[0, 1] == pytest.approx(a / math.sqrt(2), rel=1e-6)
    # Yawed 90 deg: world +y is body +x.
    yawed = u.measure(usv, np.array([0.0, 0.0, math.pi / 2]), auv, rs)
    assert yawed.phase_diff_rad[0, 0] == pytest.approx(a / math.sqrt(2), rel=1e-6)
    assert yawed.phase_diff_rad[0, 1] == pytest.approx(0.0, abs=1e-6)


def test_noise_free_round_trip_with_tilt_and_lever_arm():
    u = _quiet_usbl()
    rs = np.random.RandomState(1)
    usv = np.array([60.0, 140.0, 0.4])
    auv = np.column_stack([rs.uniform(0, 200, 4), rs.uniform(0, 200, 4), rs.uniform(-110, -20, 4)])
    m = u.measure(usv, TILT, auv, rs)
    assert np.all(m.detected)
    np.testing.assert_allclose(u.estimate(m, usv, TILT), auv, atol=1e-4)
    # Ignoring the tilt (level attitude) is wrong by metres: the array frame matters.
    wrong = u.estimate(m, usv, np.array([0.0, 0.0, TILT[2]]))
    assert np.max(np.linalg.norm(wrong - auv, axis=1)) > 3.0


def test_phase_noise_matches_sigma():
    u = Usbl()
    rs = np.random.RandomState(2)
    usv = np.zeros(3)
    auv = np.array([[30.0, -40.0, -90.0], [80.0, 20.0, -60.0]])
    clean = _quiet_usbl().measure(usv, TILT, auv, rs).phase_diff_rad
    err = np.array([u.measure(usv, TILT, auv, rs).phase_diff_rad - clean for _ in range(4000)])
    sigma = u.measure(usv, TILT, auv, rs).sigma_rad
    np.testing.assert_allclose(err.std(axis=0), np.column_stack([sigma, sigma]), rtol=0.06)
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=4 * sigma.max() / math.sqrt(4000))


@pytest.mark.parametrize("k", range(4))
@pytest.mark.parametrize("depth_m", [100.0, 60.0])
def test_realism_horizontal_error_at_150m(k, depth_m):
    """Horizontal error std (DRMS) at 150 m slant range within 0.1-2 % (real USBL class)."""
    u, nav = Usbl(), UsvNavSensors()
    rs = np.random.RandomState(10 + k)
    usv = np.array([100.0, 100.0, 0.0])
    array_world, _ = u.array_pose(usv, TILT)
    horiz = math.sqrt(150.0**2 - (depth_m + array_world[2]) ** 2)
    auv = np.tile([usv[0] + 0.6 * horiz, usv[1] + 0.8 * horiz, -depth_m], (k + 1, 1))
    slant = np.linalg.norm(auv[k] - array_world)
    assert slant == pytest.approx(150.0, abs=0.5)
    err = []
    for _ in range(1500):
        m = u.measure(usv, TILT, auv, rs)
        gps, att = nav.measure(usv, TILT, rs)
        err.append(u.estimate(m, gps, att)[k, :2] - auv[k, :2])
    drms = math.sqrt(np.mean(np.sum(np.square(err), axis=1)))
    print(
        f"AUV {k} ({USBL_FREQUENCIES_HZ[k] / 1e3:.0f} kHz) depth {depth_m:.0f} m: "
        f"horizontal DRMS {drms:.2f} m = {100 * drms / slant:.2f} % of {slant:.0f} m"
    )
    assert 0.001 * slant < drms < 0.02 * slant


def test_undetected_reply_gives_nan():
    u = Usbl(UsblConfig(source_level_db=80.0))
    m = u.measure(
        np.zeros(3), np.zeros(3), np.array([[100.0, 0.0, -50.0]]), np.random.RandomState(0)
    )
    assert not m.detected[0]
    assert np.all(np.isnan(u.estimate(m, np.zeros(3), np.zeros(3))))


def test_nav_sensor_statistics_and_presets():
    nav = UsvNavSensors(UsvNavConfig.preset("dgps"))
    rs = np.random.RandomState(3)
    pos, rpy = np.array([1.0, 2.0, 0.0]), np.zeros(3)
    s = np.array([np.concatenate(nav.measure(pos, rpy, rs)) for _ in range(5000)])
    h, v = GPS_PRESETS["dgps"]
    cfg = nav.config
    np.testing.assert_allclose(
        s.std(axis=0),
        [h, h, v, cfg.roll_pitch_std_rad, cfg.roll_pitch_std_rad, cfg.heading_std_rad],
        rtol=0.05,
    )
    with pytest.raises(ValueError, match="unknown gps preset 'lte'"):
        UsvNavConfig.preset("lte")


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"spacing_m": 0.05}, "spacing_m"),
        ({"bandwidth_hz": -1.0}, "bandwidth_hz"),
        ({"shipping_activity": 1.5}, "shipping_activity"),
        ({"wind_speed_m_s": float("nan")}, "wind_speed_m_s"),
        ({"frequencies_hz": ()}, "frequencies_hz"),
        ({"pulse_duration_s": 1e-4}, "pulse_duration_s"),
    ],
)
def test_config_validation(kw, field):
    with pytest.raises(ValueError, match=field):
        UsblConfig(**kw)


def test_measure_rejects_bad_inputs():
    u, rs = Usbl(), np.random.RandomState(0)
    with pytest.raises(ValueError, match="auv_pos_world"):
        u.measure(np.zeros(3), np.zeros(3), np.zeros((2, 2)), rs)
    with pytest.raises(ValueError, match="NaN"):
        u.measure(np.zeros(3), np.zeros(3), np.array([[1.0, np.nan, -5.0]]), rs)
    with pytest.raises(ValueError, match="n_auvs"):
        u.measure(np.zeros(3), np.zeros(3), -np.ones((5, 3)), rs)


# --- EKF --------------------------------------------------------------------------------------


def test_ekf_measurement_jacobian_matches_finite_differences():
    u = Usbl()
    ekf = AuvEkf(u, 3)
    rs = np.random.RandomState(4)
    gps = np.array([80.0, 120.0, 0.2])
    p = np.column_stack([rs.uniform(0, 200, 3), rs.uniform(0, 200, 3), rs.uniform(-110, -20, 3)])
    h, jac = ekf.measurement_model(p, gps, TILT)
    # The model equals the simulator's noise-free measurement.
    clean = _quiet_usbl().measure(gps, TILT, p, rs)
    np.testing.assert_allclose(h[:, :2], clean.phase_diff_rad, atol=1e-7)
    np.testing.assert_allclose(h[:, 2], clean.slant_range_m, atol=1e-7)
    eps = 1e-4
    for i in range(3):
        dp = np.zeros(3)
        dp[i] = eps
        fd = (
            ekf.measurement_model(p + dp, gps, TILT)[0]
            - ekf.measurement_model(p - dp, gps, TILT)[0]
        ) / (2 * eps)
        np.testing.assert_allclose(jac[:, :, i], fd, rtol=1e-6, atol=1e-10)


def _straight_line_errors(seed, with_dvl):
    u, nav = Usbl(), UsvNavSensors()
    rs = np.random.RandomState(seed)
    ekf = AuvEkf(u, 2)
    usv = np.array([100.0, 100.0, 0.0])
    p0 = np.array([[20.0, 30.0, -60.0], [150.0, 60.0, -90.0]])
    v = np.array([[0.8, 0.3, 0.0], [-0.2, 0.7, 0.0]])
    fix_err, ekf_err = [], []
    for t in range(200):
        truth = p0 + v * t
        m = u.measure(usv, TILT, truth, rs)
        gps, att = nav.measure(usv, TILT, rs)
        if t:
            ekf.predict(1.0)
        ekf.update_usbl(m, gps, att)
        if with_dvl:
            ekf.update_velocity(v + 0.02 * rs.standard_normal(v.shape), 0.02)
            ekf.update_depth(truth[:, 2] + 0.05 * rs.standard_normal(2), 0.05)
        if t >= 20:  # after convergence
            fix_err.append(u.estimate(m, gps, att)[:, :2] - truth[:, :2])
            ekf_err.append(ekf.position[:, :2] - truth[:, :2])
    rms = [math.sqrt(np.mean(np.sum(np.square(e), axis=-1))) for e in (fix_err, ekf_err)]
    return rms


def test_ekf_beats_raw_fixes_on_straight_line():
    fix_rms, ekf_rms = _straight_line_errors(5, with_dvl=False)
    _, dvl_rms = _straight_line_errors(5, with_dvl=True)
    print(f"straight line RMS: fixes {fix_rms:.3f} m, EKF {ekf_rms:.3f} m, EKF+DVL {dvl_rms:.3f} m")
    assert ekf_rms < 0.7 * fix_rms
    assert dvl_rms < ekf_rms


def test_ekf_nan_before_first_fix_and_reinitialises_after_jump():
    u = _quiet_usbl()
    ekf = AuvEkf(u, 1, AuvEkfConfig(max_rejections=2))
    assert np.all(np.isnan(ekf.position))
    rs = np.random.RandomState(6)
    usv = np.zeros(3)
    p = np.array([[10.0, 20.0, -50.0]])
    for _ in range(5):
        ekf.predict(1.0)
        ekf.update_usbl(u.measure(usv, np.zeros(3), p, rs), usv, np.zeros(3))
    np.testing.assert_allclose(ekf.position, p, atol=0.05)
    jumped = p + [[40.0, 0.0, 0.0]]  # a manoeuvre far outside the gate
    accepted = []
    for _ in range(4):
        ekf.predict(1.0)
        accepted.append(
            ekf.update_usbl(u.measure(usv, np.zeros(3), jumped, rs), usv, np.zeros(3))[0]
        )
    assert accepted[:2] == [False, False] and accepted[2]
    np.testing.assert_allclose(ekf.position, jumped, atol=0.5)

"""T200 model: data fit, limits, dead band, inverse map, power and the first-order lag."""

import math

import numpy as np
import pytest

from usvauv_mj.control.thrusters import (
    KGF_N,
    T200_16V_SAMPLES,
    AuvPowerConfig,
    T200Config,
    auv_electrical_power_w,
    clip_thrust,
    fit_power_law,
    fit_thrust_curve,
    lag_coefficient,
    lag_step,
    power_w,
    pwm_to_throttle,
    t200_16v_samples,
    throttle_to_pwm,
    throttle_to_thrust,
    thrust_to_throttle,
)

CFG = T200Config()


def test_samples_are_the_16v_sheet_in_si():
    pwm, thrust, power = t200_16v_samples()
    assert len(pwm) == len(T200_16V_SAMPLES) == 42
    assert np.all(np.diff(pwm) > 0) and np.all(np.diff(thrust) >= 0)
    # Full throttle: 5.25 kgf forward, 4.07 kgf reverse, 381.3 / 388.8 W (SPEC: ~390 W).
    assert thrust[-1] == pytest.approx(5.25 * KGF_N) and thrust[0] == pytest.approx(-4.07 * KGF_N)
    assert power[-1] == 381.3 and power[0] == 388.8


@pytest.mark.parametrize("sign", [1, -1])
def test_default_coefficients_are_the_fit_of_the_samples(sign):
    pwm, thrust, power = t200_16v_samples()
    m = np.sign(thrust) == sign
    k, n = fit_power_law(thrust[m], power[m])
    c = fit_thrust_curve(pwm_to_throttle(pwm[m]), thrust[m], CFG.dead_band_throttle)
    if sign > 0:
        want = (CFG.power_coeff_forward, CFG.power_exponent_forward, CFG.linear_fraction_forward)
    else:
        want = (CFG.power_coeff_reverse, CFG.power_exponent_reverse, CFG.linear_fraction_reverse)
    assert (k, n, c) == pytest.approx(want, rel=2e-4)


def test_power_matches_t200_data_points():
    """Every 16 V sample within 8 % + 1.5 W (the 0.05 A = 0.8 W current resolution)."""
    _, thrust, power = t200_16v_samples()
    err = np.abs(power_w(thrust) - power)
    assert np.all(err <= 0.08 * power + 1.5), np.max(err / (0.08 * power + 1.5))
    # Full throttle is "about 390 W" (SPEC §3; sheet 381 W forward, 389 W reverse).
    p_full = power_w([CFG.max_forward_thrust_n, -CFG.max_reverse_thrust_n])
    assert np.all(np.abs(p_full - 390.0) < 0.05 * 390.0)


def test_power_zero_in_dead_band_and_monotonic():
    assert power_w(0.0) == 0.0
    assert power_w(throttle_to_thrust(0.5 * CFG.dead_band_throttle)) == 0.0
    t = np.linspace(0.0, CFG.max_reverse_thrust_n, 200)
    assert np.all(np.diff(power_w(t)) > 0) and np.all(np.diff(power_w(-t)) > 0)
    # Reverse thrust is less efficient: more power for the same |T| (the two fits cross
    # below ~1 N, where both draw < 1 W, under the sheet's 0.8 W resolution).
    t = t[t >= 2.0]
    assert np.all(power_w(-t) > power_w(t))
    # Momentum theory: exponent ~ 1.5 (motor/ESC losses push it a little higher).
    assert 1.45 < CFG.power_exponent_forward < 1.75 and 1.45 < CFG.power_exponent_reverse < 1.75


def test_power_idle_draw_and_vectorised_shape():
    cfg = T200Config(idle_power_w=0.5)
    t = np.zeros((3, 8))
    np.testing.assert_array_equal(power_w(t, cfg), np.full((3, 8), 0.5))
    # Beyond the limits the power is that of the limit (thrust is clipped first).
    assert power_w(1e3) == power_w(CFG.max_forward_thrust_n)


def test_auv_power_is_thrusters_plus_hotel_load():
    thrust = np.array([[10.0, -10.0, 0, 0, 5, 5, 5, 5], [0.0] * 8])
    p = auv_electrical_power_w(thrust)
    assert p.shape == (2,)
    assert p[1] == AuvPowerConfig().hotel_load_w == 20.0
    assert p[0] == pytest.approx(20.0 + power_w(thrust[0]).sum())
    with pytest.raises(ValueError, match="hotel_load_w"):
        AuvPowerConfig(hotel_load_w=-1.0)


def test_thrust_curve_limits_and_data():
    assert throttle_to_thrust(1.0) == pytest.approx(51.5)
    assert throttle_to_thrust(-1.0) == pytest.approx(-40.2)
    assert throttle_to_thrust(5.0) == throttle_to_thrust(1.0)  # clipped
    assert throttle_to_thrust(-5.0) == throttle_to_thrust(-1.0)
    u = np.linspace(-1, 1, 2001)
    t = throttle_to_thrust(u)
    assert np.all(np.diff(t) >= 0)
    assert t.max() == pytest.approx(51.5) and t.min() == pytest.approx(-40.2)
    # Within 1.8 N (3.5 % of full thrust) of every 16 V sample.
    pwm, thrust, _ = t200_16v_samples()
    assert np.max(np.abs(throttle_to_thrust(pwm_to_throttle(pwm)) - thrust)) < 1.8


def test_dead_band_gives_zero_thrust():
    db = CFG.dead_band_throttle
    assert db == pytest.approx(30.0 / 400.0)
    u = np.linspace(-db, db, 101)
    np.testing.assert_array_equal(throttle_to_thrust(u), 0.0)
    # The sheet's zero-thrust samples (1472 and 1528 us) fall inside the band.
    assert throttle_to_thrust(pwm_to_throttle([1472.0, 1500.0, 1528.0])).tolist() == [0, 0, 0]
    assert throttle_to_thrust(db + 1e-3) > 0 > throttle_to_thrust(-db - 1e-3)


def test_inverse_round_trip():
    db = CFG.dead_band_throttle
    u = np.concatenate([np.linspace(-1, -db - 1e-9, 500), np.linspace(db + 1e-9, 1, 500)])
    np.testing.assert_allclose(thrust_to_throttle(throttle_to_thrust(u)), u, atol=1e-9)
    t = np.linspace(-40.2, 51.5, 1001)
    np.testing.assert_allclose(throttle_to_thrust(thrust_to_throttle(t)), t, atol=1e-9)
    assert thrust_to_throttle(0.0) == 0.0
    # Out-of-range thrust is clipped: full throttle.
    assert thrust_to_throttle(100.0) == pytest.approx(1.0)
    assert thrust_to_throttle(-100.0) == pytest.approx(-1.0)
    # Tiny thrust needs just over the dead band.
    assert thrust_to_throttle(1e-6) == pytest.approx(db, abs=1e-6)


@pytest.mark.parametrize("c", [0.3, 1.0])
def test_inverse_for_other_curve_shapes(c):
    cfg = T200Config(linear_fraction_forward=c, linear_fraction_reverse=c, dead_band_us=0.0)
    t = np.linspace(-cfg.max_reverse_thrust_n, cfg.max_forward_thrust_n, 101)
    np.testing.assert_allclose(throttle_to_thrust(thrust_to_throttle(t, cfg), cfg), t, atol=1e-9)


def test_pwm_conversions_and_clip():
    assert pwm_to_throttle(1900.0) == 1.0 and pwm_to_throttle(1100.0) == -1.0
    np.testing.assert_allclose(throttle_to_pwm(pwm_to_throttle([1234.0, 1777.0])), [1234, 1777])
    np.testing.assert_array_equal(clip_thrust([-100.0, 0.0, 100.0]), [-40.2, 0.0, 51.5])


def test_lag_step_matches_analytic_exponential():
    tau, dt, x0, cmd = 0.1, 0.005, np.array([3.0, -20.0]), np.array([51.5, 10.0])
    x = x0.copy()
    for k in range(1, 201):
        lag_step(x, cmd, dt, tau, out=x)  # in place
        np.testing.assert_allclose(x, cmd + (x0 - cmd) * math.exp(-k * dt / tau), rtol=1e-12)
    # One long step equals many short ones (exact discretisation, not Euler).
    np.testing.assert_allclose(lag_step(x0, cmd, 200 * dt, tau), x, rtol=1e-12)
    # After one time constant, 1 - 1/e of the way.
    np.testing.assert_allclose(lag_step(0.0, 1.0, tau, tau), 1 - math.exp(-1))


def test_lag_step_vector_tau_and_no_lag():
    out = lag_step(np.zeros(3), np.ones(3), 0.01, np.array([0.0, 0.01, math.inf]))
    np.testing.assert_allclose(out, [1.0, 1 - math.exp(-1), 0.0])
    assert lag_coefficient(0.01, 0.0) == 0.0  # tau = 0: the state follows the command
    assert lag_coefficient(0.0, 0.1) == 1.0  # no time, no change


def test_lag_step_equals_mujoco_filterexact():
    """MuJoCo's filterexact (the USV's propeller shaft) integrates the same lag, step for step."""
    mujoco = pytest.importorskip("mujoco")
    tau, dt = 0.1, 0.005
    xml = f"""
    <mujoco><option timestep="{dt}" gravity="0 0 0"/>
      <worldbody><body><joint name="j" type="slide"/><geom size="0.1" mass="1"/>
        <site name="t" quat="1 0 0 0"/></body></worldbody>
      <actuator><general site="t" gear="1 0 0 0 0 0" dyntype="filterexact" dynprm="{tau}"
        ctrllimited="true" ctrlrange="-{CFG.max_reverse_thrust_n} {CFG.max_forward_thrust_n}"/>
      </actuator></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    x = 0.0
    for k in range(60):
        cmd = 80.0 if k < 30 else -30.0  # the first command is beyond the limit: clipped
        d.ctrl[0] = cmd
        mujoco.mj_step(m, d)
        x = lag_step(x, clip_thrust(cmd), dt, tau)
        assert d.act[0] == pytest.approx(x, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"max_forward_thrust_n": 0.0}, "max_forward_thrust_n"),
        ({"max_reverse_thrust_n": -1.0}, "max_reverse_thrust_n"),
        ({"dead_band_us": 400.0}, "dead_band_us"),
        ({"linear_fraction_forward": 0.0}, "linear_fraction_forward"),
        ({"linear_fraction_reverse": 1.5}, "linear_fraction_reverse"),
        ({"power_exponent_forward": 0.5}, "power_exponent_forward"),
        ({"idle_power_w": math.nan}, "idle_power_w"),
        ({"voltage_v": math.inf}, "voltage_v"),
    ],
)
def test_config_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        T200Config(**kwargs)

"""Lamb-Oseen vortices (paper eq. 24): the formula, its invariants, and the drifting field."""

import math

import numpy as np
import pytest

from usvauv_mj.hydro.vortex import (
    PEAK_RADIUS_OVER_DELTA,
    VortexConfig,
    VortexField,
    lamb_oseen_velocity,
    lamb_oseen_vorticity,
)

X0, Y0, GAMMA, DELTA = 80.0, 120.0, 150.0, 20.0


def test_velocity_matches_eq24_at_sample_points():
    rng = np.random.RandomState(1)
    x = rng.uniform(0, 200, 50)
    y = rng.uniform(0, 200, 50)
    r2 = (x - X0) ** 2 + (y - Y0) ** 2
    factor = (1 - np.exp(-r2 / DELTA**2)) / (2 * np.pi * r2)
    vx, vy = lamb_oseen_velocity(x, y, X0, Y0, GAMMA, DELTA)
    np.testing.assert_allclose(vx, -GAMMA * (y - Y0) * factor, rtol=1e-12)
    np.testing.assert_allclose(vy, GAMMA * (x - X0) * factor, rtol=1e-12)


def test_core_rotates_rigidly_and_centre_is_finite():
    # r -> 0: V = Gamma r / (2 pi delta^2), tangential.
    vx, vy = lamb_oseen_velocity(np.array([X0, X0 + 1e-4]), Y0, X0, Y0, GAMMA, DELTA)
    assert vx[0] == 0.0 and vy[0] == 0.0
    assert vy[1] == pytest.approx(GAMMA * 1e-4 / (2 * np.pi * DELTA**2), rel=1e-6)


def _grid(half_width_m: float, n: int):
    s = np.linspace(-half_width_m, half_width_m, n)
    return np.meshgrid(X0 + s, Y0 + s), s[1] - s[0]


def test_field_is_divergence_free():
    (gx, gy), h = _grid(3 * DELTA, 301)
    vx, vy = lamb_oseen_velocity(gx, gy, X0, Y0, GAMMA, DELTA)
    div = np.gradient(vx, h, axis=1) + np.gradient(vy, h, axis=0)
    scale = GAMMA / (2 * np.pi * DELTA**2)  # the core's angular rate (1/s)
    assert np.abs(div[2:-2, 2:-2]).max() < 1e-4 * scale


@pytest.mark.parametrize("r_over_delta", [10.0, 1.0])
def test_circulation_on_a_circle(r_over_delta):
    """Circulation on radius r: Gamma (1 - exp(-r^2/delta^2)) -> Gamma for r >> delta."""
    r = r_over_delta * DELTA
    th = np.linspace(0.0, 2 * np.pi, 2001)[:-1]
    x, y = X0 + r * np.cos(th), Y0 + r * np.sin(th)
    vx, vy = lamb_oseen_velocity(x, y, X0, Y0, GAMMA, DELTA)
    tangential = -vx * np.sin(th) + vy * np.cos(th)
    circulation = tangential.sum() * r * (2 * np.pi / th.size)
    assert circulation == pytest.approx(GAMMA * (1 - np.exp(-(r_over_delta**2))), rel=1e-10)


def test_vorticity_is_the_curl_of_the_velocity():
    (gx, gy), h = _grid(3 * DELTA, 301)
    vx, vy = lamb_oseen_velocity(gx, gy, X0, Y0, GAMMA, DELTA)
    curl = np.gradient(vy, h, axis=1) - np.gradient(vx, h, axis=0)
    w = lamb_oseen_vorticity(gx, gy, X0, Y0, GAMMA, DELTA)
    assert w[150, 150] == pytest.approx(GAMMA / (np.pi * DELTA**2))
    inner = (slice(2, -2), slice(2, -2))
    assert np.abs(curl[inner] - w[inner]).max() < 1e-3 * w.max()


def test_peak_speed_at_1_12_delta():
    r = np.linspace(0.01, 4.0, 40001) * DELTA
    vx, vy = lamb_oseen_velocity(X0 + r, Y0, X0, Y0, GAMMA, DELTA)
    k = int(np.argmax(np.hypot(vx, vy)))
    assert r[k] / DELTA == pytest.approx(1.1209, rel=1e-3)
    assert PEAK_RADIUS_OVER_DELTA == pytest.approx(1.1209, rel=1e-4)
    # exp(s^2) = 1 + 2 s^2 at the peak.
    s = PEAK_RADIUS_OVER_DELTA
    assert math.exp(s * s) == pytest.approx(1 + 2 * s * s, rel=1e-12)
    assert np.hypot(vx, vy)[k] == pytest.approx(0.63817 * GAMMA / (2 * np.pi * DELTA), rel=1e-4)


def test_field_sums_vortices_and_decays_with_depth():
    cfg = VortexConfig(count=3, decay_depth_m=50.0, drift_speed_max_m_s=0.0)
    field = VortexField(cfg)
    field.reset(np.random.RandomState(7))
    x, y = np.array([10.0, 100.0, 150.0]), np.array([30.0, 90.0, 180.0])
    ex = np.zeros(3)
    ey = np.zeros(3)
    for x0, y0, _, _, gam, delta in field.params:
        ux, uy = lamb_oseen_velocity(x, y, x0, y0, gam, delta)
        ex += ux
        ey += uy
    vx0, vy0 = field.velocity(x, y, 0.0, 0.0)
    np.testing.assert_allclose(vx0, ex, rtol=1e-12)
    np.testing.assert_allclose(vy0, ey, rtol=1e-12)
    vx, vy = field.velocity(x, y, -30.0, 0.0)
    np.testing.assert_allclose(vx, ex * math.exp(-30 / 50), rtol=1e-12)
    np.testing.assert_allclose(vy, ey * math.exp(-30 / 50), rtol=1e-12)
    w = field.vorticity(x, y, -30.0, 0.0)
    assert np.all(np.isfinite(w))


def test_draws_respect_the_config():
    cfg = VortexConfig(
        count=6, gamma_min_m2_s=50, gamma_max_m2_s=60, delta_min_m=5, delta_max_m=6,
        margin_m=30, min_separation_m=40, signs="alternating",
    )  # fmt: skip
    field = VortexField(cfg)
    field.reset(np.random.RandomState(0))
    p = field.params
    assert np.all((p[:, 0:2] >= 30) & (p[:, 0:2] <= 170))
    assert np.all((np.abs(p[:, 4]) >= 50) & (np.abs(p[:, 4]) <= 60))
    np.testing.assert_array_equal(np.sign(p[:, 4]), [1, -1, 1, -1, 1, -1])
    assert np.all((p[:, 5] >= 5) & (p[:, 5] <= 6))
    d = np.hypot(*(p[:, None, 0:2] - p[None, :, 0:2]).transpose(2, 0, 1))
    assert d[~np.eye(6, dtype=bool)].min() >= 40


def test_same_seed_same_vortices_different_seed_different():
    a, b, c = (VortexField(VortexConfig(count=5)) for _ in range(3))
    a.reset(np.random.RandomState(11))
    b.reset(np.random.RandomState(11))
    c.reset(np.random.RandomState(12))
    np.testing.assert_array_equal(a.params, b.params)
    assert not np.array_equal(a.params, c.params)


def _run(policy: str, steps: int = 400):
    cfg = VortexConfig(count=4, drift_speed_max_m_s=2.0, boundary=policy, margin_m=0.0)
    field = VortexField(cfg)
    field.reset(np.random.RandomState(3))
    history = []
    for k in range(steps):
        params, t_ref = field.advance(float(k))
        history.append((params, t_ref))
    return field, history


def _centres(entry, t):
    params, t_ref = entry
    return params[:, 0:2] + params[:, 2:4] * (t - t_ref)


def test_reflect_keeps_centres_near_the_region_without_jumps():
    _, history = _run("reflect")
    for k in range(len(history) - 1):
        # Where one interval ends the next starts: the centres never jump.
        np.testing.assert_allclose(
            _centres(history[k], k + 1.0), _centres(history[k + 1], k + 1.0), atol=1e-9
        )
        c = _centres(history[k], float(k))
        assert np.all((c > -2.1) & (c < 202.1))  # at most one step (2 m/s x 1 s) outside
    velocities = np.array([entry[0][:, 2:4] for entry in history])
    assert np.any(np.diff(np.sign(velocities), axis=0) != 0)  # some reflection happened


@pytest.mark.parametrize("policy", ["wrap", "respawn"])
def test_wrap_and_respawn_bring_centres_back_inside(policy):
    _, history = _run(policy)
    jumps = 0
    for k, entry in enumerate(history):
        c = _centres(entry, float(k))
        assert np.all((c >= 0.0) & (c <= 200.0))
        if k:
            jumps += int(np.abs(_centres(history[k - 1], float(k)) - c).max() > 1e-9)
    assert jumps > 0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"count": -1}, "count"),
        ({"delta_min_m": 0.0}, "delta_min_m"),
        ({"gamma_min_m2_s": 300.0}, "gamma_min_m2_s"),
        ({"boundary": "bounce"}, "boundary"),
        ({"margin_m": 150.0}, "margin_m"),
        ({"decay_depth_m": 0.0}, "decay_depth_m"),
        ({"signs": "both"}, "signs"),
    ],
)
def test_config_validation_names_the_field(kwargs, name):
    with pytest.raises(ValueError, match=name):
        VortexConfig(**kwargs)


@pytest.mark.parametrize("policy", ["reflect", "wrap", "respawn"])
def test_advance_hands_on_its_copy_only_while_nothing_changed(policy):
    """advance() returns the same copy again while no centre leaves the region and the
    parameters are unchanged; the values are those of the full boundary treatment each
    time (the oracle: a twin whose handed-on copy is forgotten before every call), and a
    change made in place in ``params`` is seen."""
    cfg = VortexConfig(count=4, drift_speed_max_m_s=3.0, boundary=policy,
                       region_x_m=(0.0, 300.0), region_y_m=(0.0, 300.0))
    fast, ref = VortexField(cfg), VortexField(cfg)
    fast.reset(np.random.RandomState(5))
    ref.reset(np.random.RandomState(5))
    same = 0
    last = None
    for k in range(400):
        ref._handed = None
        p, t = fast.advance(float(k))
        q, u = ref.advance(float(k))
        np.testing.assert_array_equal(p, q)
        assert np.signbit(p).tolist() == np.signbit(q).tolist() and t == u
        same += p is last
        last = p
    assert 0 < same < 400
    fast.params[1, 4] = -0.0 if fast.params[1, 4] == 0.0 else 0.0
    p, _ = fast.advance(400.0)
    assert p is not last
    np.testing.assert_array_equal(p, fast.params)

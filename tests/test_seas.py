"""Sea providers and presets: snapshot consistency, seeding, extreme thresholds, pictures."""

import argparse

import numpy as np
import pytest

from usvauv_mj.apps.sea_plot import add_sea_arguments, plot_sea, run_sea
from usvauv_mj.hydro.fdm import ShallowWaterConfig
from usvauv_mj.hydro.ocean import OceanProvider, OceanSnapshot, StillWater
from usvauv_mj.hydro.seas import (
    AUV_DEPTHS_M,
    EXTREME_SEA,
    SEA_PRESETS,
    Sea,
    SeaConfig,
    bench_fields,
    make_sea,
    sea_statistics,
)


def _extreme(seed: int = 0) -> Sea:
    sea = make_sea("extreme")
    sea.reset(np.random.RandomState(seed), 0.0)
    return sea


def _run(sea: Sea, steps: int, dt_s: float = 1.0) -> OceanSnapshot:
    snap = None
    for k in range(steps):
        snap = sea.advance(k * dt_s, dt_s)
    return snap


def test_presets_are_ocean_providers():
    assert set(SEA_PRESETS) == {"ideal", "tide", "extreme"}
    for name in SEA_PRESETS:
        assert isinstance(make_sea(name), OceanProvider)
    assert isinstance(make_sea("ideal"), StillWater)


def test_unknown_preset_raises_and_lists_the_known_ones():
    with pytest.raises(ValueError, match="known presets: ideal, tide, extreme"):
        make_sea("hurricane")


def test_overrides_reach_the_right_config():
    sea = make_sea("extreme", count=2, depth_m=100.0, background_current_m_s=(0.1, 0.0, 0.0))
    assert sea.config.vortex.count == 2
    assert sea.config.shallow_water.depth_m == 100.0
    assert sea.config.background_current_m_s == (0.1, 0.0, 0.0)
    with pytest.raises(ValueError, match="unknown sea override 'colour'"):
        make_sea("extreme", colour="blue")
    with pytest.raises(ValueError, match="dt_s"):
        make_sea("tide", dt_s=10.0)  # the paper's step: refused with its Courant number


def test_snapshot_matches_direct_evaluation_at_t0_and_t1():
    # the FDM + vortex part (the wind sea is analytic in both and is tested on its own)
    sea = make_sea("extreme", wind_sea=None)
    sea.reset(np.random.RandomState(4), 0.0)
    _run(sea, 5)
    rng = np.random.RandomState(0)
    x, y = rng.uniform(0, 200, 200), rng.uniform(0, 200, 200)
    z = rng.uniform(-110, 0, 200)
    xn = np.arange(51) * 4.0
    gx, gy = np.meshgrid(xn, xn)
    t0 = sea.t_s
    direct = {t0: (sea.sample_direct(x, y, z), sea.sample_direct(gx, gy, -40.0))}
    snap = sea.advance(t0, 1.0)
    direct[t0 + 1.0] = (sea.sample_direct(x, y, z), sea.sample_direct(gx, gy, -40.0))
    assert snap.water_depth_m == 120.0
    for t, ((vel, eta), (v_node, eta_node)) in direct.items():
        # On the grid nodes both describe the same numbers: round-off (horizontal, eta).
        v_s, e_s = snap.sample(gx, gy, -40.0, t)
        np.testing.assert_allclose(v_s[..., :2], v_node[..., :2], rtol=0, atol=1e-12)
        np.testing.assert_allclose(e_s, eta_node, rtol=0, atol=1e-12)
        # Between nodes: bilinear on corners vs on the staggered grid, a 2nd-order difference.
        v_s, e_s = snap.sample(x, y, z, t)
        assert np.abs(v_s[..., :2] - vel[..., :2]).max() < 1e-3
        assert np.abs(e_s - eta).max() < 1e-3
    # w: the snapshot uses the interval's mean eta_t, (eta1 - eta0) / dt, linear in depth.
    (e0, e1) = (direct[t][1][1] for t in (t0, t0 + 1.0))
    h, z = 120.0, -40.0
    e_mid = 0.5 * (e0 + e1)
    w_snap = snap.sample(gx, gy, z, t0 + 0.5)[0][..., 2]
    np.testing.assert_allclose(w_snap, (e1 - e0) * (z + h) / (h + e_mid), rtol=1e-12, atol=1e-15)
    # The direct w is the instantaneous continuity equation -h div(u, v): its trapezoidal mean
    # matches away from the open boundaries (their grid-scale transients have a large eta_t).
    w_mean = 0.5 * (direct[t0][1][0][..., 2] + direct[t0 + 1.0][1][0][..., 2])
    inner = (slice(5, -5), slice(5, -5))
    assert np.abs(w_snap[inner]).max() > 1e-2
    assert np.abs(w_snap[inner] - w_mean[inner]).max() < 0.05 * np.abs(w_snap).max()


def test_snapshot_vortices_are_eq24_at_any_time_in_the_interval():
    sea = make_sea("extreme", forcing=(), random_phase_components=(), wind_sea=None)
    sea.reset(np.random.RandomState(2), 0.0)
    _run(sea, 3)
    snap = sea.advance(3.0, 1.0)
    x, y, z = np.linspace(0, 200, 37), np.linspace(200, 0, 37), np.linspace(-5, -100, 37)
    for t in (3.0, 3.4, 4.0):
        vel, _ = snap.sample(x, y, z, t)
        vx, vy = sea.vortices.velocity(x, y, z, t)
        np.testing.assert_allclose(vel[..., 0], vx, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(vel[..., 1], vy, rtol=1e-12, atol=1e-14)


def test_old_snapshots_stay_valid():
    sea = _extreme()
    first = sea.advance(0.0, 1.0)
    kept = [a.copy() for a in (first.u0, first.u1, first.eta1)]
    _run_from = [sea.advance(float(k), 1.0) for k in range(1, 4)]
    assert _run_from[0].u0 is first.u1  # shared, never rewritten
    for a, b in zip(kept, (first.u0, first.u1, first.eta1), strict=True):
        np.testing.assert_array_equal(a, b)


def test_same_seed_bit_for_bit_different_seed_differs():
    snaps = []
    for seed in (5, 5, 6):
        sea = _extreme(seed)
        snaps.append(_run(sea, 4))
    a, b, c = snaps
    for name in ("u1", "v1", "eta1", "vortices"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.vortices, c.vortices)
    assert not np.array_equal(a.eta1, c.eta1)  # the long-wave phases are drawn too


def test_clock_never_goes_back_and_gaps_are_integrated():
    sea = _extreme()
    sea.advance(0.0, 1.0)
    with pytest.raises(ValueError, match="back in time"):
        sea.advance(0.5, 1.0)
    ref = _extreme()
    for k in range(4):
        ref.advance(float(k), 1.0)
    gap = sea.advance(3.0, 1.0)  # the caller skipped two refreshes
    np.testing.assert_allclose(gap.eta1, ref.snapshot.eta1, rtol=0, atol=1e-9)
    assert gap.grid_t_s == (3.0, 4.0)
    with pytest.raises(ValueError, match="outside the last advanced interval"):
        sea.sample(1.0, 1.0, -1.0, 7.0)


def test_tide_preset_is_the_papers_gentle_tide():
    stats = sea_statistics("tide", duration_s=60.0, every_s=20.0, n_points=21)
    assert 4.9 < stats.eta_min_m <= stats.eta_max_m <= 5.0
    assert stats.peak_current_m_s < 2e-3  # the paper's 12-h tide alone: ~mm/s
    assert stats.max_slope_rad < 1e-6


def test_extreme_preset_is_extreme_for_a_bluerov2():
    stats = sea_statistics("extreme", duration_s=120.0, seed=0, depths_m=AUV_DEPTHS_M)
    assert stats.peak_current_m_s >= 0.5  # at 20..100 m depth
    assert stats.mean_current_m_s >= 0.15
    assert stats.eta_spatial_range_m > 0.1  # a sloped surface, not a uniform rise
    assert stats.max_slope_rad > 1e-3
    assert stats.max_eta_rate_m_s > 0.02  # it heaves
    assert stats.eta_max_m - stats.eta_min_m > 0.5


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_extreme_thresholds_hold_for_other_seeds(seed):
    stats = sea_statistics("extreme", duration_s=30.0, seed=seed, every_s=10.0, n_points=31)
    assert stats.peak_current_m_s >= 0.5
    assert stats.mean_current_m_s >= 0.15


def test_extreme_preset_uses_the_papers_tide():
    forcing = EXTREME_SEA.shallow_water.forcing
    assert forcing[0].amplitude_m == 5.0 and forcing[0].period_s == 43200.0
    assert EXTREME_SEA.vortex.decay_depth_m < np.inf


def test_sea_config_validation():
    with pytest.raises(ValueError, match="random_phase_components"):
        SeaConfig(shallow_water=ShallowWaterConfig(), random_phase_components=(3,))
    with pytest.raises(ValueError, match="background_current_m_s"):
        SeaConfig(background_current_m_s=(0.0, 1.0))


def test_bench_fields_reports_milliseconds():
    ms = bench_fields("extreme", control_steps=3)
    assert 0.0 < ms < 1e3


def test_plot_sea_writes_a_picture(tmp_path):
    out = plot_sea("extreme", [0.0, 3.0], tmp_path / "sea.png", seed=1)
    assert out.exists() and out.stat().st_size > 10_000
    assert plot_sea("ideal", [0.0, 1.0], tmp_path / "ideal.png").exists()
    with pytest.raises(ValueError, match="times_s"):
        plot_sea("extreme", [], tmp_path / "x.png")


def test_sea_cli_arguments(tmp_path, capsys):
    parser = add_sea_arguments(argparse.ArgumentParser())
    args = parser.parse_args(
        ["--preset", "tide", "--times", "1", "2", "--out", str(tmp_path / "s.png")]
    )
    assert args.times == [1.0, 2.0] and args.preset == "tide"
    assert run_sea(args) == 0
    assert (tmp_path / "s.png").exists()
    assert "s.png" in capsys.readouterr().out


def _validated_copy(snap: OceanSnapshot) -> OceanSnapshot:
    """The same snapshot through the checking constructor (the oracle of the sea's own)."""
    import dataclasses

    return OceanSnapshot(**{f.name: getattr(snap, f.name) for f in dataclasses.fields(snap)})


@pytest.mark.parametrize("preset", ["tide", "extreme"])
def test_the_seas_checked_snapshot_equals_the_validated_one(preset):
    """The sea builds its snapshots without re-checking their arrays (a frame's max |eta|
    and addresses come from one compiled pass); field for field, in the C struct the kernel
    reads and in the elevation bound, it is the snapshot the checking constructor makes."""
    import ctypes

    sea = make_sea(preset)
    sea.reset(np.random.RandomState(4), 0.0)
    for k in range(40):
        snap = sea.advance(float(k), 1.0)
        ref = _validated_copy(snap)
        assert snap.eta_bound_m == ref.eta_bound_m
        assert "_eta_bound" not in ref.__dict__
        a, b = snap.to_c(), ref.to_c()
        assert ctypes.string_at(ctypes.addressof(a), ctypes.sizeof(a)) == ctypes.string_at(
            ctypes.addressof(b), ctypes.sizeof(b))
        assert snap.u0 is ref.u0 and snap.eta1 is ref.eta1


def test_frame_summary_is_the_numpy_check():
    from usvauv_mj.hydro.ocean import frame_summary

    rng = np.random.default_rng(0)
    u, v, eta = (rng.standard_normal((7, 9)) for _ in range(3))
    eta[3, 4] = -7.5
    m, addr = frame_summary(u, v, eta, ("u1", "v1", "eta1"))
    assert m == np.abs(eta).max() == 7.5
    assert addr == (u.ctypes.data, v.ctypes.data, eta.ctypes.data)
    assert frame_summary(*(np.zeros((2, 2)) for _ in range(3)), ("a", "b", "c"))[0] == 0.0
    for bad, name in ((u, "u1"), (v, "v1"), (eta, "eta1")):
        for value in (np.nan, np.inf):
            keep = bad[1, 2]
            bad[1, 2] = value
            with pytest.raises(ValueError, match=f"^{name} contains NaN or inf$"):
                frame_summary(u, v, eta, ("u1", "v1", "eta1"))
            bad[1, 2] = keep


def test_a_snapshot_field_set_to_another_array_is_looked_up_again():
    sea = _extreme(1)
    snap = sea.advance(0.0, 1.0)
    first = snap.to_c().grid_u0
    assert first == snap.u0.ctypes.data
    snap.u0 = snap.u0.copy()
    assert snap.to_c().grid_u0 == snap.u0.ctypes.data != first


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_snapshot_points_at_its_own_arrays(how):
    """A copy of a sea's snapshot holds other arrays: its C struct points into them, never
    into the original's (which may be gone, or in another process)."""
    import copy
    import pickle

    snap = _extreme(2).advance(0.0, 1.0)
    snap.to_c()  # fills the original's address cache
    dup = copy.deepcopy(snap) if how == "deepcopy" else pickle.loads(pickle.dumps(snap))
    c = dup.to_c()
    assert c.grid_u0 == dup.u0.ctypes.data != snap.u0.ctypes.data
    assert c.grid_eta1 == dup.eta1.ctypes.data
    assert c.vortex == dup.vortices.ctypes.data != snap.vortices.ctypes.data
    assert dup.eta_bound_m == snap.eta_bound_m


def test_a_snapshot_field_set_anew_gives_the_validated_elevation_bound():
    """Setting a field of a sea-made snapshot drops its precomputed elevation bound, so the
    kernel's "fully submerged below the bound" test stays true."""
    snap = _extreme(3).advance(0.0, 1.0)
    snap.eta_mean_m = 3.0
    assert snap.eta_bound_m == _validated_copy(snap).eta_bound_m
    snap.waves = np.zeros((0, 7))
    assert snap.eta_bound_m == _validated_copy(snap).eta_bound_m
    assert snap.to_c().eta_bound == snap.eta_bound_m


def test_to_c_into_a_used_struct_equals_a_fresh_one():
    """set_ocean fills the kernel's struct in place: every field is written, so a struct that
    held another snapshot (with a grid, then without, then with) ends as a fresh one."""
    import ctypes

    from usvauv_mj.hydro.ocean import _COcean

    def raw(c):
        return ctypes.string_at(ctypes.addressof(c), ctypes.sizeof(c))

    grid_sea, plain_sea = make_sea("extreme"), make_sea("ideal")
    grid_sea.reset(np.random.RandomState(1), 0.0)
    plain_sea.reset(np.random.RandomState(2), 0.0)
    used, grids = _COcean(), []
    for k in range(3):
        for sea in (grid_sea, plain_sea):
            snap = sea.advance(float(k), 1.0)
            assert snap.to_c(used) is used
            assert raw(used) == raw(snap.to_c())
            grids.append(snap.has_grid)
    assert grids == [True, False] * 3


def test_a_snapshot_that_fails_to_convert_leaves_the_kernels_water_as_it_was():
    """set_ocean converts into a scratch struct first: a snapshot whose field was set anew to
    a bad value raises, and the kernel keeps the previous snapshot whole (its struct, and the
    snapshot object that keeps its arrays alive)."""
    import ctypes

    from usvauv_mj.scene import SceneConfig
    from usvauv_mj.sim import Simulation

    def raw(c):
        return ctypes.string_at(ctypes.addressof(c), ctypes.sizeof(c))

    sim = Simulation(SceneConfig(n_auvs=1), sea=make_sea("extreme"))
    sim.reset(np.random.RandomState(3))
    other = make_sea("extreme")
    other.reset(np.random.RandomState(4), 0.0)
    before, held = raw(sim.hydro._cocean), sim.hydro.ocean
    bad = other.advance(0.0, 1.0)
    bad.grid_origin_m = (0.0,)  # one coordinate: to_c fails after writing the first fields
    with pytest.raises(ValueError):
        sim.hydro.set_ocean(bad)
    assert raw(sim.hydro._cocean) == before and sim.hydro.ocean is held
    good = other.advance(1.0, 1.0)
    sim.hydro.set_ocean(good)
    assert raw(sim.hydro._cocean) == raw(good.to_c()) and sim.hydro.ocean is good

"""USV planners: DE finds the criterion's optimum, reproducibility, baselines, Monte Carlo."""

import argparse
import functools

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.stats import ttest_rel

from usvauv_mj.apps.bench.planner import ScenarioConfig, bench_planner, compare_planners
from usvauv_mj.apps.fim_plot import add_fim_map_arguments, plot_fim_map, run_fim_map
from usvauv_mj.planning.fim import CRITERIA, criterion_cost, criterion_cost_grid
from usvauv_mj.planning.planner import (
    PLANNERS,
    ExternalPlanner,
    FimPlanner,
    FimPlannerConfig,
    FixedPlanner,
    make_planner,
)
from usvauv_mj.sensing import USBL_FREQUENCIES_HZ

# The paper's Fig. 9 layouts (sec. V), here at 60 m depth.
GEOMETRIES = {
    2: [(25, 93), (95, 40)],
    3: [(20, 90), (95, 45), (30, 14)],
    4: [(36, 93), (65, 54), (15, 19), (92, 26)],
}


def _auvs(n, depth=60.0):
    return np.array([[x, y, -depth] for x, y in GEOMETRIES[n]], dtype=float)


@functools.cache
def _reference_optimum_of(layout, criterion):
    return _reference_optimum_uncached(np.array(layout), criterion)


def _reference_optimum(auv, criterion):
    return _reference_optimum_of(tuple(map(tuple, np.asarray(auv, float))), criterion).copy()


def _reference_optimum_uncached(auv, criterion):
    """Dense 0.25 m grid search over the area, refined by Nelder-Mead from the best node."""
    f = np.asarray(USBL_FREQUENCIES_HZ[: auv.shape[0]])
    xs = np.linspace(0.0, 200.0, 801)
    cost = criterion_cost_grid(xs, xs, auv, f, criterion)
    iy, ix = np.unravel_index(np.argmin(cost), cost.shape)
    res = minimize(
        lambda p: criterion_cost(p[None], auv, f, criterion)[0],
        [xs[ix], xs[iy]],
        method="Nelder-Mead",
        options={"xatol": 1e-7, "fatol": 1e-15},
    )
    assert np.linalg.norm(res.x - [xs[ix], xs[iy]]) < 0.5  # the refinement stays in the cell
    return res.x


def _global_planner(criterion, **kw):
    # max_speed * interval = 300 m: the search box is the whole area.
    return FimPlanner(criterion=criterion, max_speed_m_s=30.0, replan_interval_s=10.0, **kw)


@pytest.mark.parametrize("optimiser", ["native", "scipy"])
@pytest.mark.parametrize("criterion", CRITERIA)
@pytest.mark.parametrize("n", [2, 3, 4])
def test_de_nit24_finds_global_optimum_within_1m(n, criterion, optimiser):
    """At depth 60 m every criterion has a unique global optimum on these layouts."""
    auv = _auvs(n)
    ref = _reference_optimum(auv, criterion)
    planner = _global_planner(criterion, optimiser=optimiser)
    assert planner.bounds(np.array([100.0, 100.0, 0.0])) == [(0.0, 200.0), (0.0, 200.0)]
    for seed in range(5):
        wp, _ = planner.optimise(np.array([100.0, 100.0, 0.0]), auv, seed)
        assert np.linalg.norm(wp - ref) < 1.0, (seed, wp, ref)
        assert planner.last_result.nit == 24


def test_same_seed_same_waypoint_and_replan_schedule():
    auv = _auvs(3)
    usv = np.array([80.0, 60.0, 0.0])
    a, b = FimPlanner(), FimPlanner()
    a.reset(np.random.RandomState(42))
    b.reset(np.random.RandomState(42))
    wa, wb = a.plan(usv, auv, 0.0), b.plan(usv, auv, 0.0)
    np.testing.assert_array_equal(wa, wb)
    assert a.last_criterion_value == b.last_criterion_value
    # Held between replans, even if the AUVs move; replanned once the interval has passed.
    res0 = a.last_result
    np.testing.assert_array_equal(a.plan(usv, auv + 30.0, 5.0), wa)
    assert a.last_result is res0
    a.plan(usv, auv, a.config.replan_interval_s)
    assert a.last_result is not res0


def test_search_box_is_reachable_square_within_area():
    p = FimPlanner(max_speed_m_s=2.0, replan_interval_s=10.0)
    assert p.bounds(np.array([100.0, 100.0, 0.0])) == [(80.0, 120.0), (80.0, 120.0)]
    assert p.bounds(np.array([5.0, 195.0, 0.0])) == [(0.0, 25.0), (175.0, 200.0)]
    assert p.bounds(np.array([-50.0, 250.0, 0.0])) == [(0.0, 20.0), (180.0, 200.0)]
    p.reset(np.random.RandomState(0))
    usv = np.array([150.0, 150.0, 0.0])
    wp = p.plan(usv, _auvs(2), 0.0)
    assert np.all(np.abs(wp - usv[:2]) <= 20.0 + 1e-9)
    # The optimum is far away (near the AUVs), so the waypoint lies on the box's corner side.
    assert wp[0] < 135.0 and wp[1] < 135.0


def test_nan_estimates_are_ignored_and_all_nan_holds_position():
    p = _global_planner("aopt")
    p.reset(np.random.RandomState(1))
    auv = _auvs(3)
    auv_nan = auv.copy()
    auv_nan[2] = np.nan
    usv = np.array([100.0, 100.0, 0.0])
    wp = p.plan(usv, auv_nan, 0.0)
    ref = _reference_optimum(auv[:2], "aopt")
    assert np.linalg.norm(wp - ref) < 1.0
    q = _global_planner("aopt")
    q.reset(np.random.RandomState(1))
    np.testing.assert_array_equal(q.plan(usv, np.full((2, 3), np.nan), 0.0), usv[:2])
    assert np.isnan(q.last_criterion_value)


def test_planner_errors():
    p = FimPlanner()
    with pytest.raises(RuntimeError, match="reset"):
        p.plan(np.zeros(3), _auvs(2), 0.0)
    p.reset(np.random.RandomState(0))
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        p.plan(np.zeros(3), np.zeros((2, 2)), 0.0)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        p.plan(np.zeros(3), np.zeros((5, 3)), 0.0)
    with pytest.raises(ValueError, match="usv_xyz"):
        p.plan(np.array([np.nan, 0.0, 0.0]), _auvs(2), 0.0)
    with pytest.raises(ValueError, match="unknown FimPlanner options"):
        FimPlanner(nitt=3)
    with pytest.raises(ValueError, match="max_speed_m_s"):
        FimPlannerConfig(max_speed_m_s=0.0)
    with pytest.raises(ValueError, match="area"):
        FimPlannerConfig(area=((0.0, 0.0), (0.0, 200.0)))
    with pytest.raises(ValueError, match="RandomState"):
        p.reset(np.random.default_rng(0))


def test_factory_and_baselines():
    assert isinstance(make_planner("fim", criterion="dopt", nit=6), FimPlanner)
    assert make_planner("fim", nit=6).config.nit == 6
    origin, center = make_planner("fixed_origin"), make_planner("fixed_center", criterion="aopt")
    assert isinstance(origin, FixedPlanner) and origin.name == "fixed_origin"
    for p in (origin, center):
        p.reset(np.random.RandomState(0))
    np.testing.assert_array_equal(origin.plan(np.zeros(3), _auvs(2), 0.0), [0.0, 0.0])
    np.testing.assert_array_equal(center.plan(np.zeros(3), _auvs(2), 0.0), [100.0, 100.0])
    assert origin.last_criterion_value is None
    f = np.asarray(USBL_FREQUENCIES_HZ[:2])
    assert center.last_criterion_value == pytest.approx(
        criterion_cost(np.zeros((1, 3)), _auvs(2), f, "aopt")[0]
    )
    ext = make_planner("external")
    assert isinstance(ext, ExternalPlanner)
    ext.reset(np.random.RandomState(0))
    np.testing.assert_array_equal(ext.plan(np.array([3.0, 4.0, 0.0]), _auvs(2), 0.0), [3.0, 4.0])
    ext.set_waypoint((10.0, 20.0))
    np.testing.assert_array_equal(ext.plan(np.zeros(3), _auvs(2), 1.0), [10.0, 20.0])
    with pytest.raises(ValueError, match="unknown planner 'rl'; known: " + ", ".join(PLANNERS)):
        make_planner("rl")


def test_monte_carlo_fim_beats_fixed_usv():
    """20 paired seeds, 2 AUVs on random legs: FIM planner vs the paper's fixed baselines."""
    cfg = ScenarioConfig(duration_s=200.0, dvl_variant=False)
    default = f"fim:{FimPlannerConfig().criterion}"
    res = compare_planners((default, "fixed_origin", "fixed_center"), range(20), cfg)
    fim = res[default]["fix_err_m"]
    for base in ("fixed_origin", "fixed_center"):
        other = res[base]["fix_err_m"]
        assert fim.mean() < other.mean()
        assert ttest_rel(fim, other).pvalue < 0.01
        assert np.sum(fim < other) >= 17
        assert res[default]["ekf_err_m"].mean() < res[base]["ekf_err_m"].mean()


@pytest.mark.slow
@pytest.mark.parametrize("n_auvs", [2, 4])
def test_monte_carlo_criteria_comparison(n_auvs):
    """Which criterion positions best: the default must be the best of the three."""
    cfg = ScenarioConfig(n_auvs=n_auvs, duration_s=300.0)
    default = FimPlannerConfig().criterion
    order = (default,) + tuple(c for c in CRITERIA if c != default)
    res = compare_planners(
        tuple(f"fim:{c}" for c in order) + ("fixed_origin", "fixed_center"), range(20), cfg
    )
    means = {c: res[f"fim:{c}"]["fix_err_m"].mean() for c in CRITERIA}
    assert min(means, key=means.get) == FimPlannerConfig().criterion


def test_bench_planner_runs_and_agrees(capsys):
    out = bench_planner(nits=(24,), n_auvs=(2,), rounds=2)
    key = "nit24_n2"
    assert set(out) == {f"{k}_{key}" for k in ("ms_native", "ms_scipy", "speedup",
                                               "gap_native_pct", "gap_scipy_pct",
                                               "distance_m")}
    assert out[f"ms_native_{key}"] > 0 and out[f"ms_scipy_{key}"] > 0
    assert out[f"speedup_{key}"] > 0
    # both reach the grid's minimum (the DE's optimum may lie below it: negative)
    assert abs(out[f"gap_native_pct_{key}"]) < 0.1 and abs(out[f"gap_scipy_pct_{key}"]) < 0.1
    assert out[f"distance_m_{key}"] < 0.5
    printed = capsys.readouterr().out
    assert "speed-up over scipy" in printed and "required: >= 20x" in printed


def test_fim_map_picture_and_cli(tmp_path, capsys):
    res = plot_fim_map(
        [(25, 93), (95, 40)], tmp_path / "fim.png", criterion="aopt", depth_m=60.0, resolution_m=2.0
    )
    assert (tmp_path / "fim.png").stat().st_size > 10_000
    assert np.linalg.norm(res["optimum_xy"] - res["grid_optimum_xy"]) < 2.0
    parser = add_fim_map_arguments(argparse.ArgumentParser())
    args = parser.parse_args(
        [
            "--auvs",
            "25,93",
            "95,40",
            "30,14",
            "--out",
            str(tmp_path / "m.png"),
            "--criterion",
            "dopt",
            "--depth-m",
            "50",
            "60",
            "70",
            "--resolution-m",
            "4",
        ]
    )
    assert run_fim_map(args) == 0
    assert "dopt optimum" in capsys.readouterr().out
    assert (tmp_path / "m.png").exists()
    with pytest.raises(SystemExit):
        parser.parse_args(["--auvs", "25;93"])
    with pytest.raises(ValueError, match="depth_m"):
        plot_fim_map([(25, 93), (95, 40)], tmp_path / "x.png", depth_m=[10.0, 20.0, 30.0])

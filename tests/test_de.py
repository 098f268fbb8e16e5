"""The FIM planner's compiled DE (planning/de.py): its oracle, the grid, scipy, the options."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import OptimizeResult, differential_evolution

import usvauv_mj
from usvauv_mj.apps.native_build import _NUMBA_MODULES
from usvauv_mj.planning import de
from usvauv_mj.planning.fim import CRITERIA, _fim_entries, cost_from_fim, criterion_cost_grid
from usvauv_mj.planning.planner import (
    DEFAULT_AREA,
    OPTIMISERS,
    FimPlanner,
    FimPlannerConfig,
    make_objective,
)
from usvauv_mj.sensing import USBL_FREQUENCIES_HZ, UsblConfig


def _scale2(n, sigma_rad=0.02):
    usbl = UsblConfig()
    f = np.asarray(usbl.frequencies_hz[:n], dtype=float)
    return (2.0 * np.pi * f * usbl.spacing_m / (usbl.sound_speed_m_s * sigma_rad)) ** 2


def _random_geometry(rng, n):
    """N AUVs anywhere in the area at 10-100 m depth, and a USV anywhere in it."""
    (x0, x1), (y0, y1) = DEFAULT_AREA
    auv = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n),
                           -rng.uniform(10.0, 100.0, n)])
    usv = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), 0.0])
    return auv, usv


def test_kernel_objective_equals_the_numpy_objective():
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 4):
        auv, _ = _random_geometry(rng, n)
        xy = rng.uniform(0.0, 200.0, (500, 2))
        xy[:n] = auv[:, :2]  # directly above an AUV
        s2 = _scale2(n)
        for criterion in CRITERIA:
            for z in (0.0, 0.3):
                ref = cost_from_fim(*_fim_entries(xy, z, auv, s2), criterion)
                got = de.fim_cost(xy, auv, z, s2, de.CRITERION_CODES[criterion])
                np.testing.assert_allclose(got, ref, rtol=1e-13, atol=0)


CASES = [  # (N, bounds, usv_z, popsize, nit)
    (1, [(0.0, 200.0), (0.0, 200.0)], 0.0, 15, 24),
    (2, [(80.0, 120.0), (80.0, 120.0)], 0.2, 15, 24),
    (3, [(0.0, 25.0), (175.0, 200.0)], -0.1, 15, 12),
    (4, [(10.0, 90.0), (30.0, 31.0)], 0.0, 4, 18),
    (2, [(0.0, 200.0), (0.0, 200.0)], 0.0, 2, 6),  # the minimum population, 5
]


@pytest.mark.parametrize("init", list(de.INITS))
@pytest.mark.parametrize("criterion", CRITERIA)
def test_kernel_equals_its_numpy_oracle(criterion, init):
    """The same draws, the same algorithm: the same population to round-off."""
    rng = np.random.RandomState(7)
    for k, (n, bounds, z, popsize, nit) in enumerate(CASES):
        auv, _ = _random_geometry(rng, n)
        kw = dict(nit=nit, popsize=popsize, init=init, seed=100 + k)
        got = de.solve(bounds, auv, _scale2(n), criterion, z, **kw)
        ref = de.solve_reference(bounds, auv, _scale2(n), criterion, z, **kw)
        np.testing.assert_allclose(got.population, ref.population, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.population_energies, ref.population_energies,
                                   rtol=1e-12, atol=0)
        np.testing.assert_allclose(got.x, ref.x, rtol=0, atol=1e-9)
        assert got.fun == pytest.approx(ref.fun, rel=1e-12, abs=0)
        assert (got.nit, got.nfev, got.success) == (ref.nit, ref.nfev, ref.success) == (
            nit, got.population.shape[0] * (nit + 1), False)
        assert got.population.shape[0] == de.population_size(popsize, init)
        lo, hi = np.array(bounds).T
        assert np.all(got.population >= lo) and np.all(got.population <= hi)
        assert got.fun == got.population_energies.min() == got.population_energies[0]


def test_equal_energies_stop_early_as_scipy_with_zero_tolerances():
    """A box of one point: every energy is the same after the first generation."""
    auv = np.array([[50.0, 60.0, -40.0]])
    for solve in (de.solve, de.solve_reference):
        r = solve([(30.0, 30.0), (70.0, 70.0)], auv, _scale2(1), "aopt", nit=24, seed=1)
        assert (r.nit, r.success) == (1, True)
        assert r.population.shape[0] == 15  # scipy: fixed dimensions do not count
        np.testing.assert_array_equal(r.x, [30.0, 70.0])


def test_draws_come_from_default_rng_in_the_documented_count():
    pop, u = de.draw_uniforms(5, 30, 24, "latinhypercube")
    assert pop is None
    assert u.shape == (30 * 2 + 2 * 29 + 24 * (1 + 30 * 7),)
    np.testing.assert_array_equal(u, np.random.default_rng(5).random(u.size))
    pop, u = de.draw_uniforms(5, 32, 6, "sobol")
    assert pop.shape == (32, 2) and u.shape == (6 * (1 + 32 * 7),)
    assert de.population_size(15, "sobol") == 32 and de.population_size(2, "random") == 5


def _shortfall(cost, best, criterion):
    """How much worse ``cost`` is than ``best`` in the criterion's own quantity (fraction):
    aopt the sum of CRBs (m^2), paper the determinant, dopt the product of determinants."""
    if criterion == "aopt":
        return (cost - best) / best
    if criterion == "paper":
        return 1.0 - cost / best  # both -det < 0
    return math.expm1(cost - best)  # -sum log det


@pytest.mark.parametrize("criterion", CRITERIA)
def test_native_optimum_within_1pct_of_the_grid_and_of_scipy(criterion):
    """60 random geometries (N = 1..4, AUVs and USV anywhere): the default planner's box."""
    rng = np.random.RandomState(26)
    native = FimPlanner(criterion=criterion)
    scipy_ = FimPlanner(criterion=criterion, optimiser="scipy")
    worst = []
    for k in range(60):
        n = 1 + k % 4
        auv, usv = _random_geometry(rng, n)
        (x0, x1), (y0, y1) = native.bounds(usv)
        xs, ys = np.linspace(x0, x1, 201), np.linspace(y0, y1, 201)
        freq = np.asarray(USBL_FREQUENCIES_HZ[:n])
        grid = float(criterion_cost_grid(xs, ys, auv, freq, criterion, 0.02, 0.0).min())
        wp, _ = native.optimise(usv, auv, k)
        assert x0 <= wp[0] <= x1 and y0 <= wp[1] <= y1
        f_native = native.last_result.fun
        scipy_.optimise(usv, auv, k)
        f_scipy = scipy_.last_result.fun
        assert native.last_result.fun == pytest.approx(
            cost_from_fim(*_fim_entries(wp[None], 0.0, auv, _scale2(n)), criterion)[0],
            rel=1e-12)
        worst.append((_shortfall(f_native, grid, criterion),
                      _shortfall(f_native, f_scipy, criterion), k, n))
    assert max(w[0] for w in worst) < 0.01, max(worst)
    assert max(w[1] for w in worst) < 0.01, max(worst, key=lambda w: w[1])


def test_same_seed_same_waypoint_and_a_new_seed_a_new_search():
    auv = np.array([[20.0, 90.0, -60.0], [95.0, 45.0, -60.0], [30.0, 14.0, -60.0]])
    usv = np.array([80.0, 60.0, 0.0])
    a, b = FimPlanner(), FimPlanner()
    assert a.config.optimiser == "native"
    wa, va = a.optimise(usv, auv, 1234)
    wb, vb = b.optimise(usv, auv, 1234)
    np.testing.assert_array_equal(wa, wb)
    assert va == vb
    np.testing.assert_array_equal(a.last_result.population, b.last_result.population)
    a.optimise(usv, auv, 1235)
    assert not np.array_equal(a.last_result.population, b.last_result.population)
    a.reset(np.random.RandomState(3))
    b.reset(np.random.RandomState(3))
    np.testing.assert_array_equal(a.plan(usv, auv, 0.0), b.plan(usv, auv, 0.0))


@pytest.mark.parametrize("init", ["latinhypercube", "sobol"])
def test_scipy_optimiser_is_todays_differential_evolution(init):
    """optimiser='scipy' is exactly the call the planner made before the kernel."""
    rng = np.random.RandomState(4)
    for n in (1, 3):
        auv, usv = _random_geometry(rng, n)
        p = FimPlanner(criterion="dopt", nit=12, init=init, optimiser="scipy")
        wp, value = p.optimise(usv, auv, 77)
        res = differential_evolution(
            make_objective(auv, np.asarray(USBL_FREQUENCIES_HZ[:n]), "dopt", 0.02, 0.0),
            p.bounds(usv), maxiter=12, popsize=15, tol=0.0, atol=0.0, polish=False,
            init=init, vectorized=True, updating="deferred", rng=77)
        np.testing.assert_array_equal(wp, res.x)
        assert value == -res.fun
        assert (p.last_result.nit, p.last_result.nfev) == (res.nit, res.nfev) == (12, 13)


def test_native_polish_is_scipys_lbfgsb():
    auv = np.array([[25.0, 93.0, -60.0], [95.0, 40.0, -60.0]])
    usv = np.array([100.0, 100.0, 0.0])
    kw = dict(max_speed_m_s=30.0, nit=6)
    plain = FimPlanner(**kw)
    polished = FimPlanner(polish=True, **kw)
    scipy_polished = FimPlanner(polish=True, optimiser="scipy", **kw)
    plain.optimise(usv, auv, 5)
    polished.optimise(usv, auv, 5)
    scipy_polished.optimise(usv, auv, 5)
    r0, r1, r2 = plain.last_result, polished.last_result, scipy_polished.last_result
    assert r1.fun < r0.fun and r1.nfev > r0.nfev and r1.jac is not None
    assert r1.population_energies[0] == r1.fun
    # L-BFGS-B ends on the same minimum from the two DEs' (different) starts
    assert np.linalg.norm(r1.x - r2.x) < 1e-3
    assert r1.fun == pytest.approx(r2.fun, rel=1e-9)


def test_last_result_is_an_optimize_result_for_both():
    auv = np.array([[25.0, 93.0, -60.0]])
    for optimiser in OPTIMISERS:
        p = FimPlanner(optimiser=optimiser)
        p.reset(np.random.RandomState(0))
        wp = p.plan(np.array([100.0, 100.0, 0.0]), auv, 0.0)
        r = p.last_result
        assert isinstance(r, OptimizeResult) and r.nit == 24
        np.testing.assert_array_equal(r.x, wp)
        assert p.last_criterion_value == r.fun  # aopt: the value is the cost
        assert r.nfev == (r.population.shape[0] * 25 if optimiser == "native" else 25)


def test_optimiser_and_kernel_errors():
    with pytest.raises(ValueError, match="optimiser = 'numba'; expected one of native, scipy"):
        FimPlannerConfig(optimiser="numba")
    with pytest.raises(ValueError, match="optimiser = 'C'"):
        FimPlanner(optimiser="C")
    auv, s2 = np.array([[1.0, 2.0, -30.0]]), _scale2(1)
    box = [(0.0, 10.0), (0.0, 10.0)]
    for kwargs, match in [
        (dict(bounds=[(0.0, 10.0)]), "bounds"),
        (dict(bounds=[(10.0, 0.0), (0.0, 10.0)]), "bounds"),
        (dict(bounds=[(0.0, math.nan), (0.0, 10.0)]), "bounds"),
        (dict(criterion="det"), "criterion = 'det'"),
        (dict(init="lhs"), "init = 'lhs'"),
        (dict(nit=0), "nit = 0"),
        (dict(popsize=0), "popsize = 0"),
        (dict(auv_xyz=np.zeros((2, 2))), "auv_xyz"),
        (dict(scale2=np.ones(2)), "scale2"),
        (dict(auv_xyz=np.array([[math.inf, 0.0, -3.0]])), "finite"),
    ]:
        args = dict(bounds=box, auv_xyz=auv, scale2=s2, criterion="aopt") | kwargs
        for solve in (de.solve, de.solve_reference):
            with pytest.raises(ValueError, match=match):
                solve(**args)


def test_every_numba_module_is_built_up_front():
    """native_build compiles every module with numba kernels (the planner's DE included)."""
    package = Path(usvauv_mj.__file__).parent
    with_kernels = sorted(str(p.relative_to(package)) for p in package.rglob("*.py")
                          if "numba.njit(" in p.read_text() or "@njit" in p.read_text())
    assert "planning/de.py" in with_kernels
    assert sorted(_NUMBA_MODULES) == with_kernels

"""FIM of the USBL phase differences: finite differences, closed forms, invariances, errors."""

import math

import numpy as np
import pytest

from usvauv_mj.planning.fim import (
    CRITERIA,
    criterion_cost,
    criterion_cost_grid,
    criterion_value,
    fisher_information,
    phase_differences,
    phase_jacobian,
)
from usvauv_mj.planning.planner import FimPlannerConfig
from usvauv_mj.sensing import USBL_FREQUENCIES_HZ

C, D = 1500.0, 0.033


def _geometry(seed, n=4):
    rs = np.random.RandomState(seed)
    usv = np.array([rs.uniform(0, 200), rs.uniform(0, 200), rs.uniform(-0.5, 0.5)])
    auv = np.column_stack([rs.uniform(0, 200, n), rs.uniform(0, 200, n), rs.uniform(-110, -20, n)])
    return usv, auv, np.asarray(USBL_FREQUENCIES_HZ[:n])


@pytest.mark.parametrize("seed", range(6))
def test_jacobian_matches_central_differences(seed):
    usv, auv, f = _geometry(seed)
    g = phase_jacobian(usv, auv, f)
    eps = 1e-4
    for i in range(2):
        dx = np.zeros(3)
        dx[i] = eps
        fd = (phase_differences(usv + dx, auv, f) - phase_differences(usv - dx, auv, f)) / (2 * eps)
        np.testing.assert_allclose(g[:, :, i], fd, rtol=1e-6, atol=1e-12)
    # W.r.t. the AUV's horizontal position the Jacobian is the negative (J is unchanged).
    dk = np.zeros_like(auv)
    dk[:, 0] = eps
    fd_auv = (phase_differences(usv, auv + dk, f) - phase_differences(usv, auv - dk, f)) / (2 * eps)
    np.testing.assert_allclose(-g[:, :, 0], fd_auv, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_fim_closed_forms_symmetry_and_psd(seed):
    usv, auv, f = _geometry(seed)
    sigma = 0.03
    j = fisher_information(usv, auv, f, sigma)
    np.testing.assert_allclose(j, j.transpose(0, 2, 1), rtol=0, atol=1e-18)
    assert np.all(np.linalg.eigvalsh(j) >= -1e-15)
    d = auv - usv
    s = np.linalg.norm(d, axis=1)
    a = 2 * np.pi * f * D / C
    np.testing.assert_allclose(np.linalg.det(j), a**4 * d[:, 2] ** 4 / (sigma**4 * s**8), rtol=1e-9)
    crb = sigma**2 * s**2 * (1 + s**4 / d[:, 2] ** 4) / a**2
    np.testing.assert_allclose(np.trace(np.linalg.inv(j), axis1=1, axis2=2), crb, rtol=1e-9)
    # Eigenvalues: tangential a^2/(sigma S)^2, radial a^2 dz^4 / (sigma^2 S^6).
    ev = np.sort(np.linalg.eigvalsh(j), axis=1)
    np.testing.assert_allclose(ev[:, 1], a**2 / (sigma * s) ** 2, rtol=1e-9)
    np.testing.assert_allclose(ev[:, 0], a**2 * d[:, 2] ** 4 / (sigma**2 * s**6), rtol=1e-7)


def test_fim_shift_invariant_and_scales_as_inverse_variance():
    usv, auv, f = _geometry(7)
    j = fisher_information(usv, auv, f, 0.02)
    shift = np.array([37.0, -12.5, 0.0])
    np.testing.assert_allclose(fisher_information(usv + shift, auv + shift, f, 0.02), j, rtol=1e-12)
    np.testing.assert_allclose(fisher_information(usv, auv, f, 0.06), j / 9.0, rtol=1e-12)
    # Per-AUV sigma.
    sig = np.array([0.01, 0.02, 0.03, 0.04])
    np.testing.assert_allclose(
        fisher_information(usv, auv, f, sig), j * (0.02 / sig[:, None, None]) ** 2, rtol=1e-12
    )
    # Each AUV uses its own frequency: J scales as f^2.
    j12 = fisher_information(usv, auv, np.full(4, 12e3), 0.02)
    np.testing.assert_allclose(j, j12 * (f / 12e3)[:, None, None] ** 2, rtol=1e-12)


def test_offsets_measured_from_the_usv_not_the_origin():
    auv = np.array([[150.0, 150.0, -60.0]])
    f = np.array([12e3])
    far = fisher_information(np.zeros(3), auv, f, 0.02)
    above = fisher_information(np.array([150.0, 150.0, 0.0]), auv, f, 0.02)
    assert np.linalg.det(above) > 100 * np.linalg.det(far)


def test_auv_directly_below_and_level_singular_geometry():
    f = np.array([12e3, 14e3])
    usv = np.array([50.0, 50.0, 0.0])
    auv = np.array([[50.0, 50.0, -80.0], [120.0, 50.0, 0.0]])  # below; level with the array
    j = fisher_information(usv, auv, f, 0.02)
    a = 2 * np.pi * f[0] * D / C
    np.testing.assert_allclose(j[0], np.eye(2) * a**2 / (0.02 * 80.0) ** 2, rtol=1e-12)
    assert np.linalg.det(j[1]) == pytest.approx(0.0, abs=1e-12 * np.trace(j[1]) ** 2)
    for crit in CRITERIA:
        cost = criterion_cost(usv, auv, f, crit, 0.02)
        assert np.all(np.isfinite(cost)), crit


@pytest.mark.parametrize("criterion", CRITERIA)
def test_vectorised_cost_equals_per_candidate_fim(criterion):
    usv, auv, f = _geometry(8, n=3)
    rs = np.random.RandomState(9)
    cand = np.column_stack([rs.uniform(0, 200, 25), rs.uniform(0, 200, 25), rs.uniform(-1, 1, 25)])
    sigma = 0.02
    cost = criterion_cost(cand, auv, f, criterion, sigma)
    for p, c in zip(cand, cost, strict=True):
        j = fisher_information(p, auv, f, sigma)
        if criterion == "paper":
            ref = -np.linalg.det(j.sum(axis=0))
        elif criterion == "dopt":
            ref = -np.sum(np.log(np.linalg.det(j)))
        else:
            ref = np.sum(np.trace(np.linalg.inv(j), axis1=1, axis2=2))
        assert c == pytest.approx(ref, rel=1e-9)
    # (P, 2) candidates at a common height equal (P, 3) ones at that height.
    flat = criterion_cost(cand[:, :2], auv, f, criterion, sigma, usv_z=0.3)
    cand3 = np.column_stack([cand[:, :2], np.full(25, 0.3)])
    np.testing.assert_allclose(flat, criterion_cost(cand3, auv, f, criterion, sigma), rtol=1e-12)
    # value = -cost for maximised criteria, = cost for aopt.
    val = criterion_value(cand, auv, f, criterion, sigma)
    np.testing.assert_allclose(val, -cost if criterion != "aopt" else cost, rtol=1e-12)


@pytest.mark.parametrize("criterion", CRITERIA)
def test_constant_sigma_does_not_move_the_optimum(criterion):
    _, auv, f = _geometry(10, n=3)
    xs = np.linspace(0, 200, 101)
    a = criterion_cost_grid(xs, xs, auv, f, criterion, 0.01)
    b = criterion_cost_grid(xs, xs, auv, f, criterion, 0.1)
    assert np.argmin(a) == np.argmin(b)


def test_bad_inputs_raise_clear_errors():
    usv, auv, f = _geometry(11, n=2)
    with pytest.raises(ValueError, match="unknown criterion 'eopt'; known: paper, dopt, aopt"):
        criterion_cost(usv, auv, f, "eopt")
    with pytest.raises(ValueError, match="nit = 0 must be an integer >= 1"):
        FimPlannerConfig(nit=0)
    with pytest.raises(ValueError, match="unknown criterion"):
        FimPlannerConfig(criterion="det")
    with pytest.raises(ValueError, match=r"auv_xyz must have shape \(N, 3\)"):
        fisher_information(usv, auv[:, :2], f, 0.02)
    with pytest.raises(ValueError, match=r"auv_xyz must have shape \(N, 3\)"):
        fisher_information(usv, auv[0], f[:1], 0.02)
    with pytest.raises(ValueError, match=r"auv_xyz must have shape \(N, 3\)"):
        criterion_cost(usv, np.zeros((0, 3)), np.zeros(0))
    bad = auv.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"NaN or inf \(AUV rows \[1\]\)"):
        fisher_information(usv, bad, f, 0.02)
    with pytest.raises(ValueError, match="NaN"):
        criterion_cost(usv, bad, f)
    with pytest.raises(ValueError, match="usv_xyz"):
        fisher_information(np.array([np.nan, 0.0, 0.0]), auv, f, 0.02)
    with pytest.raises(ValueError, match="candidates contain NaN"):
        criterion_cost(np.array([[np.nan, 1.0]]), auv, f)
    with pytest.raises(ValueError, match="frequency_hz must have shape"):
        fisher_information(usv, auv, f[:1], 0.02)
    with pytest.raises(ValueError, match="sigma_rad"):
        fisher_information(usv, auv, f, 0.0)
    with pytest.raises(ValueError, match="sigma_rad"):
        fisher_information(usv, auv, f, np.array([0.1, 0.1, 0.1]))


def test_paper_criterion_closed_form_and_not_eq7():
    """Two AUVs at equal slant range S and depth, separation angle alpha (same frequency).

    ``J_k = c [I - (1 - q) e_k e_k^T]`` with ``c = a^2/(sigma S)^2``, ``q = sin^4(gamma)``
    (``sin gamma = |dz|/S``), so ``det(J_1 + J_2) = c^2 [4 q + (1 - q)^2 sin^2 alpha]``. The
    paper's eq. (7) gives ``c^2 [6 sin^2 gamma + (sin^4 gamma + 1)^2 sin^2 alpha]`` instead.
    """
    usv = np.zeros(3)
    r, z, sigma = 60.0, -45.0, 0.02
    f = np.array([12e3, 12e3])
    s = math.hypot(r, z)
    c = (2 * np.pi * 12e3 * D / C) ** 2 / (sigma * s) ** 2
    sin_g = abs(z) / s
    q = sin_g**4
    for alpha in (0.3, math.pi / 2, 2.0):
        auv = np.array([[r, 0.0, z], [r * math.cos(alpha), r * math.sin(alpha), z]])
        det = criterion_value(usv, auv, f, "paper", sigma)[0]
        assert det == pytest.approx(c**2 * (4 * q + (1 - q) ** 2 * math.sin(alpha) ** 2), rel=1e-9)
        eq7 = c**2 * (6 * sin_g**2 + (sin_g**4 + 1) ** 2 * math.sin(alpha) ** 2)
        assert abs(det - eq7) > 0.1 * det

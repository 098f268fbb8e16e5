"""Thruster layouts, FRD -> FLU, configuration matrix and direction-preserving allocation."""

import math

import numpy as np
import pytest

from usvauv_mj.control.allocation import (
    BLUEROV2_HEAVY_THRUSTERS,
    BLUEROV2_HEAVY_THRUSTERS_FRD,
    DOF_NAMES,
    USV_THRUSTERS,
    ThrustAllocator,
    ThrusterLayout,
    configuration_matrix,
    frd_to_flu,
    quat_rotating_x_to,
    wrench_frd_to_flu,
)
from usvauv_mj.control.thrusters import T200Config

AUV = BLUEROV2_HEAVY_THRUSTERS
H = math.sqrt(0.5)


def _rotate(q, v):
    """Rotates v by the unit quaternion q = (w, x, y, z)."""
    w, u = q[0], np.asarray(q[1:])
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


# -- frames -----------------------------------------------------------------------------------


def test_frd_to_flu_is_a_rotation_by_pi_about_x():
    np.testing.assert_array_equal(frd_to_flu([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 50, 3))
    np.testing.assert_array_equal(frd_to_flu(frd_to_flu(a)), a)  # its own inverse
    # Proper rotation: cross products (moments r x F) transform like the vectors.
    np.testing.assert_allclose(
        frd_to_flu(np.cross(a, b)), np.cross(frd_to_flu(a), frd_to_flu(b)), atol=1e-14
    )
    # Physical meaning: starboard (FRD +y) is FLU -y, down (FRD +z) is FLU -z.
    np.testing.assert_array_equal(frd_to_flu([0, 1, 0]), [0, -1, 0])
    np.testing.assert_array_equal(frd_to_flu([0, 0, 1]), [0, 0, -1])
    # A yaw-right rate in FRD (+r) is a negative yaw rate in FLU.
    np.testing.assert_array_equal(wrench_frd_to_flu([1, 2, 3, 4, 5, 6]), [1, -2, -3, 4, -5, -6])
    with pytest.raises(ValueError, match="v_frd"):
        frd_to_flu([1.0, 2.0])


def test_layout_is_the_converted_paper_table():
    for i, (name, r_frd, e_frd) in enumerate(BLUEROV2_HEAVY_THRUSTERS_FRD):
        assert AUV.names[i] == name
        x, y, z = r_frd
        np.testing.assert_allclose(AUV.positions_m[i], [x, -y, -z])
        np.testing.assert_allclose(AUV.directions[i], [e_frd[0], -e_frd[1], -e_frd[2]])

    # The paper's polar form: r_i = Rz(a_i) r_0 with its angles, to 1 mm.
    def rz(a, v):
        c, s = math.cos(a), math.sin(a)
        return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])

    pol = [
        (0.0, (0.156, 0.111, 0.085)),
        (5.05, (0.156, 0.111, 0.085)),
        (1.91, (0.156, 0.111, 0.085)),
        (math.pi, (0.156, 0.111, 0.085)),
        (0.0, (0.120, 0.218, 0.0)),
        (4.15, (0.120, 0.218, 0.0)),
        (1.01, (0.120, 0.218, 0.0)),
        (math.pi, (0.120, 0.218, 0.0)),
    ]
    for i, (a, r0) in enumerate(pol):
        np.testing.assert_allclose(frd_to_flu(rz(a, r0)), AUV.positions_m[i], atol=1e-3)
    for i, b in enumerate([0.0, math.pi / 2, 3 * math.pi / 2, math.pi]):
        np.testing.assert_allclose(frd_to_flu(rz(b, (H, -H, 0.0))), AUV.directions[i], atol=1e-12)


def test_layout_geometry_flu():
    r, e = AUV.positions_m, AUV.directions
    # Horizontal thrusters 1-4 at +-45 deg in the xy plane, 85 mm below the CG; verticals +z.
    np.testing.assert_allclose(np.abs(e[:4, :2]), H)
    np.testing.assert_array_equal(e[:4, 2], 0.0)
    np.testing.assert_array_equal(r[:4, 2], -0.085)
    np.testing.assert_array_equal(e[4:], [[0, 0, 1]] * 4)
    # Front right is x > 0, y < 0 in FLU.
    assert r[0, 0] > 0 > r[0, 1] and r[1, 0] > 0 and r[1, 1] > 0
    np.testing.assert_array_equal(AUV.max_forward_n, T200Config().max_forward_thrust_n)
    np.testing.assert_array_equal(AUV.max_reverse_n, T200Config().max_reverse_thrust_n)
    assert AUV.time_constant_s is None  # the T200 follows eq. 19 (actuator_dynamics)
    with pytest.raises(ValueError):
        AUV.positions_m[0, 0] = 1.0  # read-only: the single source of truth


def test_configuration_matrix_columns():
    B = AUV.configuration_matrix
    assert B.shape == (6, 8) and np.linalg.matrix_rank(B) == 6
    for i in range(8):
        np.testing.assert_allclose(B[:3, i], AUV.directions[i])
        np.testing.assert_allclose(B[3:, i], np.cross(AUV.positions_m[i], AUV.directions[i]))
    # A vertical thruster at (x, y, 0) pushing up: roll moment +y, pitch moment -x (FLU).
    x, y, _ = AUV.positions_m[4]
    np.testing.assert_allclose(B[:, 4], [0, 0, 1, y, -x, 0])


def test_site_quaternions_rotate_x_onto_directions():
    q = AUV.site_quaternions()
    assert q.shape == (8, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    for qi, ei in zip(q, AUV.directions, strict=True):
        np.testing.assert_allclose(_rotate(qi, np.array([1.0, 0, 0])), ei, atol=1e-12)
    for e in np.vstack([np.eye(3), -np.eye(3), [[1, 1, 1]], [[-1, 1e-12, 0]]]):
        qe = quat_rotating_x_to(e)
        np.testing.assert_allclose(
            _rotate(qe, np.array([1.0, 0, 0])), e / np.linalg.norm(e), atol=1e-9
        )
    np.testing.assert_array_equal(quat_rotating_x_to([1.0, 0, 0]), [1, 0, 0, 0])
    np.testing.assert_array_equal(quat_rotating_x_to([-1.0, 0, 0]), [0, 0, 0, 1])
    with pytest.raises(ValueError):
        quat_rotating_x_to([0.0, 0, 0])


def test_layout_validation():
    ok = dict(
        names=("a",),
        positions_m=[[0, 0, 0]],
        directions=[[1, 0, 0]],
        max_forward_n=1.0,
        max_reverse_n=1.0,
        time_constant_s=0.1,
    )
    ThrusterLayout(**ok)
    for field, bad, match in [
        ("directions", [[2, 0, 0]], "unit"),
        ("positions_m", [[0, 0]], "positions_m"),
        ("max_reverse_n", 0.0, "max_reverse_n"),
        ("time_constant_s", -1.0, "time_constant_s"),
        ("names", ("a", "b"), "positions_m"),
    ]:
        with pytest.raises(ValueError, match=match):
            ThrusterLayout(**{**ok, field: bad})


# -- allocation -------------------------------------------------------------------------------


def test_allocation_reproduces_feasible_wrenches_exactly():
    alloc = ThrustAllocator(AUV)
    rng = np.random.default_rng(1)
    tau = rng.normal(size=(200, 6)) * [10, 10, 10, 1, 1, 1]  # small: never saturates
    res = alloc.allocate(tau)
    assert res.thrust_n.shape == (200, 8) and res.scale.shape == (200,)
    np.testing.assert_array_equal(res.scale, 1.0)
    np.testing.assert_allclose(alloc.wrench(res.thrust_n), tau, atol=1e-12)
    # A single command (6,) -> (8,) and a scalar scale.
    one = alloc.allocate(tau[0])
    assert one.thrust_n.shape == (8,) and np.ndim(one.scale) == 0
    np.testing.assert_allclose(one.thrust_n, res.thrust_n[0], atol=1e-15)


def test_unweighted_solution_is_the_moore_penrose_pseudo_inverse():
    alloc = ThrustAllocator(AUV)
    np.testing.assert_allclose(alloc.pinv, np.linalg.pinv(AUV.configuration_matrix), atol=1e-12)


def test_weighted_solution_solves_the_constrained_least_squares():
    w = np.array([1, 2, 3, 4, 1, 1, 5, 0.5])
    alloc = ThrustAllocator(AUV, weights=w)
    B = AUV.configuration_matrix
    tau = np.array([5.0, -3.0, 8.0, 0.4, -0.2, 0.7])
    # KKT of min f^T W f s.t. B f = tau:  [2W B^T; B 0] [f; lam] = [0; tau].
    kkt = np.block([[2 * np.diag(w), B.T], [B, np.zeros((6, 6))]])
    f_ref = np.linalg.solve(kkt, np.concatenate([np.zeros(8), tau]))[:8]
    np.testing.assert_allclose(alloc.allocate(tau).thrust_n, f_ref, atol=1e-12)
    # A heavier thruster is used less than with unit weights.
    f1 = ThrustAllocator(AUV).allocate(tau).thrust_n
    assert abs(f_ref[6]) < abs(f1[6])


def test_saturation_preserves_direction_and_respects_asymmetric_limits():
    alloc = ThrustAllocator(AUV)
    rng = np.random.default_rng(2)
    tau = rng.normal(size=(500, 6)) * rng.uniform(1, 2000, size=(500, 1)) * [1, 1, 1, 0.1, 0.1, 0.1]
    res = alloc.allocate(tau)
    f, s = res.thrust_n, res.scale
    assert np.all((s > 0) & (s <= 1)) and np.any(s < 0.05)
    # Sign-dependent limits, to round-off.
    assert np.all(f <= AUV.max_forward_n * (1 + 1e-12))
    assert np.all(f >= -AUV.max_reverse_n * (1 + 1e-12))
    # Produced wrench = s * commanded: parallel (cosine 1 to 1e-12) and scaled by s.
    produced = alloc.wrench(f)
    cos = np.sum(produced * tau, axis=1) / (
        np.linalg.norm(produced, axis=1) * np.linalg.norm(tau, axis=1)
    )
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)
    np.testing.assert_allclose(produced, s[:, None] * tau, rtol=1e-12, atol=1e-9)
    # Signs are those of the unconstrained solution (scaling, not clipping) ...
    np.testing.assert_array_equal(np.sign(f), np.sign(alloc.unconstrained(tau)))
    # ... and where s < 1 one thruster is exactly at its limit: s is the largest feasible.
    sat = s < 1
    lim = np.where(f >= 0, AUV.max_forward_n, AUV.max_reverse_n)
    np.testing.assert_allclose(np.max(np.abs(f[sat]) / lim[sat], axis=1), 1.0, rtol=1e-12)


def test_pure_surge_command_gives_pure_surge():
    alloc = ThrustAllocator(AUV)
    f = alloc.allocate([30.0, 0, 0, 0, 0, 0]).thrust_n
    np.testing.assert_allclose(alloc.wrench(f), [30.0, 0, 0, 0, 0, 0], atol=1e-12)
    # Symmetric layout: the four horizontal thrusters share the load equally (two forward,
    # two reverse), and the verticals only trim the pitch moment of the low thrust line.
    np.testing.assert_allclose(np.abs(f[:4]), 30.0 / (4 * H), rtol=1e-12)
    np.testing.assert_allclose(np.sign(f[:4]), [1, 1, -1, -1])
    np.testing.assert_allclose(f[4:].sum(), 0.0, atol=1e-12)
    My_horizontal = np.cross(AUV.positions_m[:4], f[:4, None] * AUV.directions[:4]).sum(0)[1]
    assert My_horizontal == pytest.approx(-0.085 * 30.0)  # nose-up pitch in FLU is -My ...
    # ... cancelled by the verticals: front pair down, rear pair up.
    assert f[4] == pytest.approx(f[5]) and f[6] == pytest.approx(f[7]) and f[4] < 0 < f[6]


def test_subset_of_dofs_leaves_the_rest_free():
    alloc = ThrustAllocator(AUV, dofs=("surge", "yaw", "heave"))
    tau = np.array([20.0, 1.5, -10.0])
    w = alloc.wrench(alloc.allocate(tau).thrust_n)
    np.testing.assert_allclose(w[[0, 5, 2]], tau, atol=1e-12)
    with pytest.raises(ValueError, match="dofs"):
        ThrustAllocator(AUV, dofs=("surge", "drift"))
    with pytest.raises(ValueError, match="weights"):
        ThrustAllocator(AUV, weights=np.zeros(8))


def test_usv_differential_allocation():
    assert USV_THRUSTERS.names == ("usv_port", "usv_starboard")
    np.testing.assert_allclose(USV_THRUSTERS.positions_m[:, 1], [0.395, -0.395])
    # otter.py: bollard pull 24.4 / 13.6 kgf for the pair at its g = 9.81
    np.testing.assert_allclose(USV_THRUSTERS.max_forward_n, 0.5 * 24.4 * 9.81)
    np.testing.assert_allclose(USV_THRUSTERS.max_reverse_n, 0.5 * 13.6 * 9.81)
    assert USV_THRUSTERS.time_constant_s == 0.1  # otter.py: T_n
    alloc = ThrustAllocator(USV_THRUSTERS, dofs=("surge", "yaw"))
    # Exact inverse of the 2 x 2 map: X = f_p + f_s, N = 0.395 (f_s - f_p).
    f = alloc.allocate([100.0, 10.0]).thrust_n
    np.testing.assert_allclose([f.sum(), 0.395 * (f[1] - f[0])], [100.0, 10.0], atol=1e-12)
    assert f[1] > f[0]  # turning to port (+yaw in FLU) pushes harder on the starboard side
    w = alloc.wrench(f)
    np.testing.assert_allclose(w[[1, 2, 3]], 0.0, atol=1e-12)  # no sway, heave, roll
    # Saturation: direction kept, limits (forward 119.6 N, reverse 66.7 N) respected.
    rng = np.random.default_rng(3)
    tau = rng.normal(size=(300, 2)) * [500.0, 100.0]
    res = alloc.allocate(tau)
    prod = alloc.wrench(res.thrust_n)[:, [0, 5]]
    np.testing.assert_allclose(prod, res.scale[:, None] * tau, rtol=1e-12, atol=1e-9)
    assert np.all(res.thrust_n <= USV_THRUSTERS.max_forward_n * (1 + 1e-12))
    assert np.all(res.thrust_n >= -USV_THRUSTERS.max_reverse_n * (1 + 1e-12))
    assert np.any(res.scale < 0.5)


def test_dof_names_and_uncontrollable_dofs():
    assert DOF_NAMES == ("surge", "sway", "heave", "roll", "pitch", "yaw")
    with pytest.raises(ValueError, match="controllable"):
        ThrustAllocator(USV_THRUSTERS, dofs=("surge", "sway"))
    assert ThrustAllocator(AUV, dofs=(0, 5)).dof_indices == (0, 5)


def test_configuration_matrix_function_matches_layout():
    np.testing.assert_array_equal(
        configuration_matrix(AUV.positions_m, AUV.directions), AUV.configuration_matrix
    )

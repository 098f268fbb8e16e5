"""Thruster layouts and direction-preserving thrust allocation for the AUVs and the USV.

Frames: every array here is in the MuJoCo body frame, **FLU** (x forward, y left, z up), with
the wrench ``tau_body = [Fx, Fy, Fz, Mx, My, Mz]`` (N, N m) taken about the body origin, which
is the centre of gravity (r_G = 0, von Benzon et al. 2022). Fossen's and von Benzon's FRD
numbers (x forward, y starboard, z down) are converted by :func:`frd_to_flu`, the only place
this project does so for thrusters. Beware the rotational signs in FLU: +Mx rolls starboard
down (as in FRD), but +My pitches the nose *down* and +Mz turns the bow to *port* (both the
opposite of FRD).

Thruster ``i`` sits at ``positions_m[i]`` and pushes the vehicle along the unit vector
``directions[i]`` with its thrust ``f_i`` (N); ``f_i > 0`` is the thruster's forward (strong,
efficient) direction, limited to ``max_forward_n[i]``, ``f_i < 0`` its reverse, limited to
``max_reverse_n[i]``. The MJCF places one site per thruster at ``positions_m[i]`` with
``quat = site_quaternions()[i]`` (site +x = ``directions[i]``) and a ``<general>`` actuator with
``gear="1 0 0 0 0 0"``. The AUV's ctrl is thrust with ``ctrlrange="-max_reverse_n max_forward_n"``
(T200 response: eq. 19, :mod:`~usvauv_mj.control.actuator_dynamics`); the USV's ctrl is the
propeller shaft speed (:func:`usv_shaft_speed` of the allocated thrust), lagged by
``dyntype="filterexact" dynprm="time_constant_s"``.

Allocation (Fossen 2021, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed.,
chapter on control allocation, unconstrained least-squares solution): ``tau = B f`` with the
configuration matrix ``B = [e_i; r_i x e_i]`` (6 x n); the unconstrained thrusts are the
weighted least-norm solution ``f = W^-1 B^T (B W^-1 B^T)^-1 tau`` (minimises ``f^T W f``
subject to ``B f = tau``). Saturation scales the whole thrust vector by
the largest ``s`` in (0, 1] that puts every thruster within its sign-dependent limit, so the
produced wrench ``s tau`` keeps the commanded direction; ``s`` is returned for anti-windup.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from usvauv_mj.control.thrusters import T200Config

__all__ = [
    "DOF_NAMES",
    "frd_to_flu",
    "wrench_frd_to_flu",
    "quat_rotating_x_to",
    "ThrusterLayout",
    "configuration_matrix",
    "BLUEROV2_HEAVY_THRUSTERS_FRD",
    "BLUEROV2_HEAVY_THRUSTERS",
    "USV_THRUSTERS",
    "USV_PROP_K_N_S2",
    "usv_shaft_speed",
    "USV_CRUISE_SPEED_M_S",
    "Allocation",
    "ThrustAllocator",
]

#: Names of the six wrench components, in the order of ``tau_body`` (FLU).
DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")

_FRD_TO_FLU = np.array([1.0, -1.0, -1.0])


def frd_to_flu(v_frd) -> np.ndarray:
    """Converts 3-vectors from a FRD body frame (x fwd, y starboard, z down) to FLU.

    The two frames differ by a rotation of pi about x, ``(x, y, z) -> (x, -y, -z)``: a proper
    rotation, so it applies unchanged to positions, forces and (axial) moments and angular
    velocities, and preserves cross products. It is its own inverse.

    Args:
        v_frd: array of shape (..., 3) in FRD.

    Returns:
        The same vectors in FLU, shape (..., 3).
    """
    v = np.asarray(v_frd, dtype=np.float64)
    if v.shape[-1:] != (3,):
        raise ValueError(f"v_frd must have shape (..., 3), got {v.shape}")
    return v * _FRD_TO_FLU + 0.0  # + 0.0 turns -0.0 into 0.0 (cleaner MJCF numbers)


def wrench_frd_to_flu(tau_frd) -> np.ndarray:
    """Converts wrenches ``[F; M]`` (or twists ``[v; w]``) of shape (..., 6) from FRD to FLU."""
    t = np.asarray(tau_frd, dtype=np.float64)
    if t.shape[-1:] != (6,):
        raise ValueError(f"tau_frd must have shape (..., 6), got {t.shape}")
    return t * np.tile(_FRD_TO_FLU, 2) + 0.0


def quat_rotating_x_to(direction) -> np.ndarray:
    """Unit quaternion(s) ``(w, x, y, z)`` of the shortest rotation taking +x onto ``direction``.

    This is the MuJoCo site orientation whose local +x axis is the thruster direction. For
    ``direction = -x`` (no unique shortest rotation) it returns pi about z, ``(0, 0, 0, 1)``.

    Args:
        direction: vector(s) of shape (..., 3); normalised here.

    Returns:
        Quaternions of shape (..., 4), MuJoCo's (w, x, y, z) order, w >= 0.
    """
    e = np.asarray(direction, dtype=np.float64)
    if e.shape[-1:] != (3,):
        raise ValueError(f"direction must have shape (..., 3), got {e.shape}")
    norm = np.linalg.norm(e, axis=-1, keepdims=True)
    if np.any(norm == 0) or not np.all(np.isfinite(norm)):
        raise ValueError("direction must be finite and non-zero")
    e = e / norm
    # q = (1 + x.e, x cross e) normalised; x cross e = (0, -e_z, e_y).
    q = np.stack([1.0 + e[..., 0], np.zeros_like(e[..., 0]), -e[..., 2], e[..., 1]], axis=-1)
    qn = np.linalg.norm(q, axis=-1, keepdims=True)
    anti = qn[..., 0] < 1e-9
    q = np.where(anti[..., None], np.array([0.0, 0.0, 0.0, 1.0]), q / np.maximum(qn, 1e-300))
    return q


def configuration_matrix(positions_m, directions) -> np.ndarray:
    """Thruster configuration matrix ``B`` (6 x n) with ``tau = B f``.

    Column ``i`` is ``[e_i; r_i x e_i]``: the wrench about the body origin of a unit thrust of
    thruster ``i`` (Fossen 2021's thrust configuration matrix, moment arms as cross products).

    Args:
        positions_m: (n, 3) thruster positions ``r_i`` (m), body frame.
        directions: (n, 3) unit thrust directions ``e_i``, body frame.

    Returns:
        ``B``, shape (6, n).
    """
    r = np.asarray(positions_m, dtype=np.float64)
    e = np.asarray(directions, dtype=np.float64)
    return np.vstack([e.T, np.cross(r, e).T])


def _frozen(a, name: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.array(a, dtype=np.float64)  # a private copy
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ThrusterLayout:
    """Where a vehicle's thrusters are, which way they push, and how hard they can.

    Attributes:
        names: one name per thruster (used for MJCF site/actuator names).
        positions_m: (n, 3) positions ``r_i`` (m), body frame FLU, about the body origin.
        directions: (n, 3) unit vectors ``e_i`` (-), body frame FLU: the force on the
            vehicle of positive (forward) thrust.
        max_forward_n: (n,) forward thrust limits (N), > 0.
        max_reverse_n: (n,) reverse thrust magnitudes (N), > 0.
        time_constant_s: first-order lag (s), >= 0, of the actuator state (MJCF
            ``filterexact`` ``dynprm``): the USV's propeller shaft speed. ``None`` where the
            response is not first order (the T200: eq. 19, ``actuator_dynamics``).
        source: where the numbers come from.
    """

    names: tuple[str, ...]
    positions_m: np.ndarray
    directions: np.ndarray
    max_forward_n: np.ndarray
    max_reverse_n: np.ndarray
    time_constant_s: float | None
    source: str = ""

    def __post_init__(self) -> None:
        n = len(self.names)
        if n < 1 or len(set(self.names)) != n:
            raise ValueError(f"names must be >= 1 unique strings, got {self.names!r}")
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "positions_m", _frozen(self.positions_m, "positions_m", (n, 3)))
        d = _frozen(self.directions, "directions", (n, 3))
        if np.max(np.abs(np.linalg.norm(d, axis=1) - 1.0)) > 1e-9:
            norms = np.linalg.norm(d, axis=1)
            raise ValueError(f"directions must be unit vectors, got norms {norms}")
        object.__setattr__(self, "directions", d)
        for name in ("max_forward_n", "max_reverse_n"):
            v = _frozen(np.broadcast_to(getattr(self, name), (n,)), name, (n,))
            if np.any(v <= 0):
                raise ValueError(f"{name} must be > 0, got {v}")
            object.__setattr__(self, name, v)
        tc = self.time_constant_s
        if tc is not None and not (math.isfinite(tc) and tc >= 0):
            raise ValueError(f"time_constant_s must be finite and >= 0, got {self.time_constant_s}")

    @property
    def n_thrusters(self) -> int:
        return len(self.names)

    @property
    def configuration_matrix(self) -> np.ndarray:
        """``B`` (6 x n), see :func:`configuration_matrix`."""
        return configuration_matrix(self.positions_m, self.directions)

    def site_quaternions(self) -> np.ndarray:
        """(n, 4) MuJoCo site quaternions (w, x, y, z) whose +x axis is each direction."""
        return quat_rotating_x_to(self.directions)


# -- BlueROV2 Heavy ---------------------------------------------------------------------------

_H = math.sqrt(0.5)
_T200 = T200Config()

#: BlueROV2 Heavy thrusters as given by von Benzon et al. 2022, "An open-source benchmark
#: simulator: control of a BlueROV2 underwater robot", J. Mar. Sci. Eng. 10(12):1898, Table A1,
#: in that paper's FRD body frame (x fwd, y starboard, z down; origin = CG):
#: ``(name, r_i (m), e_i)``. Table A1 writes r_i = Rz(a_i) (0.156, 0.111, 0.085) with
#: a = (0, 5.05, 1.91, pi) rad and (0.120, 0.218, 0) with a = (0, 4.15, 1.01, pi) rad, i.e. the
#: sign patterns below to 1 mm; and e_i = Rz(b_i) (1, -1, 0)/sqrt2 with b = (0, pi/2, 3pi/4, pi):
#: b_3 = 3pi/4 is a typo (it gives the pure-sway (0, 1, 0)); 3pi/2, used here, is the value that
#: makes the four horizontal thrusters a +-45 deg vectored set with zero net sway and yaw for a
#: surge command. Horizontal thrusters sit 85 mm below the CG (z = +0.085 down).
#: The paper's thrust curve is symmetric, so the sense of e_i for the verticals is ours: all
#: four push *up* (FRD -z) in their forward (strong) direction; the horizontals' forward
#: directions point forward-inboard at the bow pair and aft-inboard at the stern pair, so a
#: surge command uses two thrusters forward and two in reverse either way.
BLUEROV2_HEAVY_THRUSTERS_FRD: tuple[
    tuple[str, tuple[float, float, float], tuple[float, float, float]], ...
] = (
    ("t1_front_right", (0.156, 0.111, 0.085), (_H, -_H, 0.0)),
    ("t2_front_left", (0.156, -0.111, 0.085), (_H, _H, 0.0)),
    ("t3_rear_right", (-0.156, 0.111, 0.085), (-_H, -_H, 0.0)),
    ("t4_rear_left", (-0.156, -0.111, 0.085), (-_H, _H, 0.0)),
    ("t5_vert_front_right", (0.120, 0.218, 0.0), (0.0, 0.0, -1.0)),
    ("t6_vert_front_left", (0.120, -0.218, 0.0), (0.0, 0.0, -1.0)),
    ("t7_vert_rear_right", (-0.120, 0.218, 0.0), (0.0, 0.0, -1.0)),
    ("t8_vert_rear_left", (-0.120, -0.218, 0.0), (0.0, 0.0, -1.0)),
)

#: The single source of truth for the AUV thrusters (FLU body frame), T200 limits of
#: :class:`~usvauv_mj.control.thrusters.T200Config` (16 V); their response is eq. 19.
BLUEROV2_HEAVY_THRUSTERS = ThrusterLayout(
    names=tuple(t[0] for t in BLUEROV2_HEAVY_THRUSTERS_FRD),
    positions_m=frd_to_flu([t[1] for t in BLUEROV2_HEAVY_THRUSTERS_FRD]),
    directions=frd_to_flu([t[2] for t in BLUEROV2_HEAVY_THRUSTERS_FRD]),
    max_forward_n=_T200.max_forward_thrust_n,
    max_reverse_n=_T200.max_reverse_thrust_n,
    time_constant_s=None,  # eq. 19 of von Benzon et al. 2022: control/actuator_dynamics.py
    source="von Benzon et al. 2022 (JMSE 10:1898) Table A1, FRD -> FLU; T200 at 16 V",
)

# -- USV (Otter-like catamaran) ---------------------------------------------------------------

#: Two fixed propellers of Fossen's Otter USV model (PythonVehicleSimulator, vehicles/otter.py,
#: commit 61a8f41 of 2024-03-11, after Maritime Robotics' Otter; Fossen 2021): under the
#: pontoons, lever arm y = +-0.395 m; thrust k n|n| with k_pos = 0.02216 / 2, k_neg =
#: 0.01289 / 2 N s^2 per propeller, shaft speed limited to the bollard pull 24.4 kgf forward and
#: 13.6 kgf reverse for the pair at g = 9.81 (119.7 N / 66.7 N each); shaft-speed time constant
#: T_n = 0.1 s. x = -0.8 m (0.2 m ahead of the transom of the 2.0 m hull) is our placement;
#: z = 0 (the CO's height) follows otter.py, whose thrust has no pitch moment. A hub 0.15 m
#: under the waterline would trim the hull 1.15 deg bow up at full thrust and, through the
#: submerged volume that scales the hull damping, turn the full-thrust circle 13 % faster than
#: Otter's (measured; docs/vehicles.md). Body origin: Otter's CO (midship,
#: centre line, still waterline).
USV_PROP_K_N_S2 = (0.02216 / 2, 0.01289 / 2)
USV_THRUSTERS = ThrusterLayout(
    names=("usv_port", "usv_starboard"),
    positions_m=((-0.8, 0.395, 0.0), (-0.8, -0.395, 0.0)),
    directions=((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
    max_forward_n=0.5 * 24.4 * 9.81,
    max_reverse_n=0.5 * 13.6 * 9.81,
    time_constant_s=0.1,
    source="Fossen, PythonVehicleSimulator otter.py @61a8f41 (lever arm, k, limits, T_n); "
    "x, z ours",
)


#: The USV's cruise speed (m/s): 81 % of the 3.09 m/s that Fossen's Otter reaches at full
#: thrust (otter.py U_max, matched by our model: docs/peer_comparison.md). The remaining
#: ~45 N of thrust is the heading loop's margin, which the Otter needs at speed: it is
#: directionally unstable (a 0.05 rad/s yaw kick at full thrust ends in an 11 m circle).
USV_CRUISE_SPEED_M_S = 2.5


def usv_shaft_speed(thrust_n) -> np.ndarray:
    """The Otter propeller shaft speed (rad/s) that produces ``thrust_n`` (N) in steady state.

    Inverse of thrust = k n|n| (k_pos forward, k_neg reverse; otter.py), the USV actuators'
    ctrl. Vectorised.
    """
    t = np.asarray(thrust_n, dtype=np.float64)
    k = np.where(t > 0, USV_PROP_K_N_S2[0], USV_PROP_K_N_S2[1])
    return np.sign(t) * np.sqrt(np.abs(t) / k)


# -- allocator --------------------------------------------------------------------------------

_ONE_0D = np.array(1.0)  # a 0-d operand is faster than a Python float in small ufuncs


class Allocation(NamedTuple):
    """Result of :meth:`ThrustAllocator.allocate`.

    Attributes:
        thrust_n: (..., n) thrusts (N), within every thruster's limits.
        scale: (...) factor s in (0, 1] applied to the unconstrained thrusts; the produced
            wrench is ``s * tau``. s < 1 means the actuators saturated.
    """

    thrust_n: np.ndarray
    scale: np.ndarray


class ThrustAllocator:
    """Weighted least-norm allocation with direction-preserving saturation, precomputed.

    Args:
        layout: the thrusters.
        dofs: which components of ``tau_body`` are commanded (names from :data:`DOF_NAMES`,
            or indices), in the order the commands are given. Components not listed are left
            free (not constrained to zero). Default: all six.
        weights: (n,) positive thruster weights ``W`` (default all 1): a thruster with a larger
            weight is used less.

    Raises:
        ValueError: unknown DOF, bad weights, or DOFs that the thrusters cannot produce
            independently (``B W^-1 B^T`` singular).
    """

    def __init__(
        self,
        layout: ThrusterLayout,
        dofs: Sequence[str | int] = DOF_NAMES,
        weights=None,
    ) -> None:
        idx = []
        for d in dofs:
            if isinstance(d, str):
                if d not in DOF_NAMES:
                    raise ValueError(f"dofs entry {d!r} is not one of {DOF_NAMES}")
                idx.append(DOF_NAMES.index(d))
            elif isinstance(d, int | np.integer) and 0 <= int(d) < 6:
                idx.append(int(d))
            else:
                raise ValueError(f"dofs entry {d!r} must be a name in {DOF_NAMES} or in 0..5")
        if not idx or len(set(idx)) != len(idx):
            raise ValueError(f"dofs must be non-empty and unique, got {tuple(dofs)!r}")
        n = layout.n_thrusters
        w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
        if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ValueError(f"weights must be {n} finite values > 0, got {weights!r}")
        self.layout = layout
        self.dof_indices = tuple(idx)
        self.weights = w
        self.B = layout.configuration_matrix  # (6, n)
        b = self.B[list(idx)]  # (k, n)
        b_winv = b / w  # B W^-1
        gram = b_winv @ b.T  # B W^-1 B^T, (k, k)
        if np.linalg.matrix_rank(gram, tol=1e-10 * max(1.0, np.abs(gram).max())) < len(idx):
            raise ValueError(
                f"dofs {tuple(DOF_NAMES[i] for i in idx)} are not independently controllable "
                f"by {layout.names}"
            )
        # pinv = W^-1 B^T (B W^-1 B^T)^-1, (n, k); stored transposed for tau @ pinv_T.
        self.pinv = np.linalg.solve(gram, b_winv).T
        self._pinv_t = np.ascontiguousarray(self.pinv.T)
        # ratio_i = max(f_i / fwd_i, -f_i / rev_i) is |f_i| / limit(sign f_i): one of the two
        # terms is >= 0 and is the right one, so no abs/where is needed. Both come out of the
        # same matmul as f: tau @ [pinv^T | pinv^T / fwd | -pinv^T / rev] (one call, not three).
        self._n = n
        self._stacked = np.ascontiguousarray(
            np.hstack(
                [
                    self._pinv_t,
                    self._pinv_t / layout.max_forward_n,
                    self._pinv_t / -layout.max_reverse_n,
                ]
            )
        )

    def unconstrained(self, tau) -> np.ndarray:
        """Least-norm thrusts (N) for commands ``tau`` of shape (..., k), ignoring limits."""
        return np.asarray(tau, dtype=np.float64) @ self._pinv_t

    def allocate(self, tau) -> Allocation:
        """Thrusts for commanded wrench components, scaled to fit the thruster limits.

        Args:
            tau: commands (N, N m) of shape (k,) or (m, k) (m vehicles), components in the
                order of ``dofs``, body frame FLU.

        Returns:
            :class:`Allocation` with ``thrust_n`` of shape (n,) or (m, n) and ``scale`` of
            shape () or (m,). ``B[dofs] @ thrust_n == scale * tau``.
        """
        n = self._n
        g = np.asarray(tau, dtype=np.float64) @ self._stacked  # (..., 3n): f, f/fwd, -f/rev
        ratio = np.maximum(g[..., n : 2 * n], g[..., 2 * n :]).max(axis=-1)
        scale = _ONE_0D / np.maximum(ratio, _ONE_0D)
        return Allocation(g[..., :n] * scale[..., None], scale)

    def wrench(self, thrust_n) -> np.ndarray:
        """Full body wrench (..., 6) (N, N m) produced by thrusts (..., n): ``B f``."""
        return np.asarray(thrust_n, dtype=np.float64) @ self.B.T

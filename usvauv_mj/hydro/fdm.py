"""Linearised 2-D shallow-water (tidal/long-wave) model on an Arakawa C grid (paper eq. 23).

The paper writes eq. (23) with forward Euler in both equations; that scheme is unconditionally
unstable for waves, and its literal time step (10 s) is 120x the explicit limit.
This module integrates the same equations,

    u_t + g eta_x = 0,    v_t + g eta_y = 0,    eta_t + (h u)_x + (h v)_y = 0,

with the forward-backward (symplectic Euler / staggered leapfrog) scheme of Mesinger & Arakawa
(1976, GARP Publ. Ser. 17, ch. 4), written as kick-drift-kick so that eta and (u, v) are both
known at the end of every control interval. On the C grid (Arakawa & Lamb 1977) it is stable for
the Courant number ``Cr = sqrt(g h) dt sqrt(1/dx^2 + 1/dy^2) <= 1`` (dx = dy = 4 m, h = 120 m:
dt <= 0.0824 s); :meth:`ShallowWater.advance` substeps automatically.

Grid layout (``nx = Lx/dx`` by ``ny = Ly/dy`` cells, origin at the south-west corner):
``eta[j, i]`` at cell centres ((i + 1/2) dx, (j + 1/2) dy); ``u[j, i]`` on the x-faces
(i dx, (j + 1/2) dy), i = 0..nx; ``v[j, i]`` on the y-faces ((i + 1/2) dx, j dy), j = 0..ny.

Boundary conditions, one per side (west x = 0, east x = Lx, south y = 0, north y = Ly):

* ``"wall"``: reflecting, no normal flow (u = 0 or v = 0 on the boundary faces). Four walls make
  a closed basin, whose volume is conserved to round-off and which ignores the forcing.
* ``"open"``: Flather (1976) radiating condition relative to the exterior sea state
  (eta_ext, u_ext) given by the forcing waves, ``u_n = u_n,ext + sqrt(g/h) (eta - eta_ext)``
  with n the outward normal (eta weighted between the old and new time level, see ``_drift``).
  With no forcing it absorbs outgoing long waves; with forcing it lets the prescribed waves in
  and the interior's deviations out.
* ``"clamped"``: the paper's literal forcing: eta in a ghost cell outside the face is set to
  eta_ext (Dirichlet); outgoing waves are reflected.

The forcing is a sum of :class:`BoundaryWave` components: either a *level* component
``eta_ext = A cos(omega t + phi)`` with no exterior current (the paper's tide, the surface of a
standing wave near its antinode), or a progressive plane long wave travelling toward
``travel_deg`` with ``eta_ext = A cos(omega t - k.(x - x_c) + phi)``, ``u_ext = sqrt(g/h)
eta_ext (cos, sin)(travel)``, ``k = omega / sqrt(g h)``, x_c the domain centre. Both are exact
solutions of the continuous equations, used to initialise the interior (``initial="exterior"``)
so the run starts without a spin-up transient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from usvauv_mj.domain import DOMAIN
from usvauv_mj.hydro.grid import bilinear
from usvauv_mj.validate import INVALID, choice, in_range, positive, validate_fields
from usvauv_mj.validate import check as _check

__all__ = [
    "BoundaryWave",
    "ShallowWaterConfig",
    "ShallowWater",
    "PAPER_TIDE",
    "BOUNDARY_KINDS",
    "courant_number",
]

#: Boundary condition names accepted by :class:`ShallowWaterConfig` (see the module docstring).
BOUNDARY_KINDS = ("wall", "open", "clamped")
_KIND_CODE = {"wall": 0, "open": 1, "clamped": 2}
_SIDES = ("west", "east", "south", "north")


def courant_number(
    dt_s: float, depth_m: float, dx_m: float, dy_m: float, gravity_m_s2: float = 9.81
) -> float:
    """2-D Courant number of the C-grid forward-backward scheme.

    ``Cr = sqrt(g h) dt sqrt(1/dx^2 + 1/dy^2)``; the scheme is stable for Cr <= 1
    (Mesinger & Arakawa 1976, ch. 4).

    Args:
        dt_s: time step (s).
        depth_m: still-water depth h (m).
        dx_m: x grid spacing (m).
        dy_m: y grid spacing (m).
        gravity_m_s2: gravitational acceleration g (m/s^2).

    Returns:
        The dimensionless Courant number.
    """
    return math.sqrt(gravity_m_s2 * depth_m) * dt_s * math.sqrt(1.0 / dx_m**2 + 1.0 / dy_m**2)


@dataclass(frozen=True)
class BoundaryWave:
    """One harmonic component of the exterior sea state that drives the open boundaries."""

    amplitude_m: float = positive(allow_zero=True, message=INVALID, expected="finite and >= 0")
    """Elevation amplitude A (m), >= 0."""
    period_s: float = positive(message=INVALID, expected="> 0")
    """Period T = 2 pi / omega (s), > 0."""
    phase_rad: float = 0.0
    """Phase phi (rad) at t = 0 at the domain centre."""
    travel_deg: float | None = None
    """Direction of travel (degrees, counter-clockwise from +x) of a progressive plane long wave;
    None = a level component (uniform rise, no exterior current). A level component fills a
    basin through an open side with a lag of about L / sqrt(g h) (6 s over 200 m at 120 m):
    meant for periods much longer than that (tides)."""

    def __post_init__(self) -> None:
        validate_fields(self)  # the types (phase_rad, travel_deg finite), then the ranges

    @property
    def omega_rad_s(self) -> float:
        """Angular frequency omega = 2 pi / T (rad/s)."""
        return 2.0 * math.pi / self.period_s


#: The paper's tide (Table II): eta0 = 5 m, omega = 2 pi / 43200 rad/s, a level component.
PAPER_TIDE = BoundaryWave(amplitude_m=5.0, period_s=43200.0)


@dataclass(frozen=True)
class ShallowWaterConfig:
    """Domain, depth, boundaries, forcing and time stepping of :class:`ShallowWater`."""

    length_x_m: float = positive(DOMAIN.x_m, message=INVALID, expected="finite and > 0")
    """Domain length in x (m); a multiple of dx_m."""
    length_y_m: float = positive(DOMAIN.y_m, message=INVALID, expected="finite and > 0")
    """Domain length in y (m); a multiple of dy_m."""
    dx_m: float = positive(4.0, message=INVALID, expected="finite and > 0")
    """Grid spacing in x (m) (paper Table II: 4 m)."""
    dy_m: float = positive(4.0, message=INVALID, expected="finite and > 0")
    """Grid spacing in y (m)."""
    depth_m: float = positive(DOMAIN.depth_m, message=INVALID, expected="finite and > 0")
    """Uniform still-water depth h (m) (paper Table II: 120 m)."""
    gravity_m_s2: float = positive(9.81, message=INVALID, expected="finite and > 0")
    """Gravitational acceleration g (m/s^2)."""
    boundary_west: str = choice("open", BOUNDARY_KINDS, message=INVALID,
                                expected=f"one of {BOUNDARY_KINDS}")
    """Condition on x = 0, one of BOUNDARY_KINDS (the paper's forced side)."""
    boundary_east: str = choice("wall", BOUNDARY_KINDS, message=INVALID,
                                expected=f"one of {BOUNDARY_KINDS}")
    """Condition on x = Lx, one of BOUNDARY_KINDS."""
    boundary_south: str = choice("wall", BOUNDARY_KINDS, message=INVALID,
                                 expected=f"one of {BOUNDARY_KINDS}")
    """Condition on y = 0, one of BOUNDARY_KINDS."""
    boundary_north: str = choice("wall", BOUNDARY_KINDS, message=INVALID,
                                 expected=f"one of {BOUNDARY_KINDS}")
    """Condition on y = Ly, one of BOUNDARY_KINDS."""
    forcing: tuple[BoundaryWave, ...] = (PAPER_TIDE,)
    """Exterior sea state seen by the open/clamped sides; ignored by walls."""
    initial: str = choice("exterior", ("exterior", "rest"), message=INVALID,
                          expected="'exterior'/'rest'")
    """Initial state at reset: "exterior" (the forcing's exact solution) or "rest"."""
    courant_max: float = in_range(0.0, 1.0, 0.95, lo_open=True, message=INVALID)
    """Target Courant number of the automatic substep, in (0, 1]."""
    dt_s: float | None = positive(None, message=INVALID, expected="> 0 or None")
    """Fixed explicit step (s) that disables automatic substepping; None = automatic. A value
    whose Courant number exceeds 1 (e.g. the paper's 10 s) is refused."""

    def __post_init__(self) -> None:
        validate_fields(self)  # the types (forcing BoundaryWaves), then each field's range
        for name, length, d, dname in (
            ("length_x_m", self.length_x_m, self.dx_m, "dx_m"),
            ("length_y_m", self.length_y_m, self.dy_m, "dy_m"),
        ):
            n = round(length / d)
            _check(
                n >= 2 and abs(n * d - length) <= 1e-9 * length,
                name,
                length,
                f"an integer multiple (>= 2) of the grid spacing {dname} = {d} m",
            )
        if self.dt_s is not None:
            cr = self.courant(self.dt_s)
            if cr > 1.0:
                raise ValueError(
                    f"dt_s = {self.dt_s} s is unstable: Courant number {cr:.3g} > 1 "
                    f"(sqrt(g h) = {self.wave_speed_m_s:.3g} m/s, dx = {self.dx_m} m, "
                    f"dy = {self.dy_m} m; stable dt <= {self.max_stable_dt_s:.4g} s)"
                )

    @property
    def nx(self) -> int:
        """Number of cells in x."""
        return round(self.length_x_m / self.dx_m)

    @property
    def ny(self) -> int:
        """Number of cells in y."""
        return round(self.length_y_m / self.dy_m)

    @property
    def wave_speed_m_s(self) -> float:
        """Long-wave speed c = sqrt(g h) (m/s)."""
        return math.sqrt(self.gravity_m_s2 * self.depth_m)

    @property
    def max_stable_dt_s(self) -> float:
        """Largest stable explicit step (Courant number 1) (s)."""
        return 1.0 / (self.wave_speed_m_s * math.sqrt(1.0 / self.dx_m**2 + 1.0 / self.dy_m**2))

    def courant(self, dt_s: float) -> float:
        """Courant number of a step ``dt_s`` (s) on this grid (see :func:`courant_number`)."""
        return courant_number(dt_s, self.depth_m, self.dx_m, self.dy_m, self.gravity_m_s2)


# -- native kernels ------------------------------------------------------------------------------
_WALL, _OPEN, _CLAMPED = 0, 1, 2
#: Time weight of eta_new in the Flather flux (see :func:`_drift`).
_FLATHER_THETA = 0.3


# _harmonics, _ext, _kick and _drift are inlined (numba IR inlining) into their callers: a
# call between compiled functions passes its arrays with a reference-count increment and
# decrement each, ~20 ns per _ext call, which made 40 % of the FDM step with four open sides
# (200 boundary faces per drift). Inlined, the same operations in the same order remain.
@njit(cache=True, inline="always")
def _harmonics(omega, t, cw, sw):
    for c in range(omega.shape[0]):
        cw[c] = math.cos(omega[c] * t)
        sw[c] = math.sin(omega[c] * t)


@njit(cache=True, inline="always")
def _ext(re, im, side, q, p, cw, sw):
    # Exterior value sum_c Re((re + i im) e^{i omega_c t}).
    acc = 0.0
    for c in range(cw.shape[0]):
        acc += re[side, q, p, c] * cw[c] - im[side, q, p, c] * sw[c]
    return acc


@njit(cache=True, inline="always")
def _kick(u, v, eta, dtk, g, h, dx, dy, kinds, re, im, omega, t_u, t_eta, final, work):
    """Momentum update u -= g dtk eta_x on interior faces, and the wall/clamped faces.

    Open (Flather) faces are set by :func:`_drift`; on the ``final`` half kick they are set to
    the diagnostic Flather value at t_u = t_eta so that the stored state is complete.
    """
    ny, nx = eta.shape
    ax = g * dtk / dx
    ay = g * dtk / dy
    for j in range(ny):
        for i in range(1, nx):
            u[j, i] -= ax * (eta[j, i] - eta[j, i - 1])
    for j in range(1, ny):
        for i in range(nx):
            v[j, i] -= ay * (eta[j, i] - eta[j - 1, i])
    nc = omega.shape[0]
    cwu = work[0, :nc]
    swu = work[1, :nc]
    cwe = work[2, :nc]
    swe = work[3, :nc]
    # the exterior's harmonics, where a side reads them (a clamped side, or an open one on
    # the final half kick): with four open sides, the other kicks skip 12 cos/sin
    need = False
    for side in range(4):
        if kinds[side] == _CLAMPED or (kinds[side] == _OPEN and final):
            need = True
    if need:
        _harmonics(omega, t_u, cwu, swu)
        _harmonics(omega, t_eta, cwe, swe)
    cg = math.sqrt(g / h)
    for side in range(4):
        kind = kinds[side]
        if kind == _OPEN and not final:
            continue
        npts = ny if side < 2 else nx
        for p in range(npts):
            if side == 0:
                e_in = eta[p, 0]
            elif side == 1:
                e_in = eta[p, nx - 1]
            elif side == 2:
                e_in = eta[0, p]
            else:
                e_in = eta[ny - 1, p]
            if kind == _WALL:
                val = 0.0
            elif kind == _OPEN:
                # Flather: outward normal velocity = exterior + sqrt(g/h) (eta - eta_ext).
                e_ext = _ext(re, im, side, 0, p, cwe, swe)
                un_ext = _ext(re, im, side, 2, p, cwu, swu)
                sgn = -1.0 if (side == 0 or side == 2) else 1.0
                val = un_ext + sgn * cg * (e_in - e_ext)
            else:
                # Clamped: ghost-cell elevation = eta_ext, ordinary momentum update.
                e_gh = _ext(re, im, side, 1, p, cwe, swe)
                if side == 0:
                    val = u[p, 0] - ax * (e_in - e_gh)
                elif side == 1:
                    val = u[p, nx] - ax * (e_gh - e_in)
                elif side == 2:
                    val = v[0, p] - ay * (e_in - e_gh)
                else:
                    val = v[ny, p] - ay * (e_gh - e_in)
            if side == 0:
                u[p, 0] = val
            elif side == 1:
                u[p, nx] = val
            elif side == 2:
                v[0, p] = val
            else:
                v[ny, p] = val


@njit(cache=True, inline="always")
def _drift(eta, u, v, dt, g, h, dx, dy, kinds, re, im, omega, t_mid, theta, work, ring, rof, edge):
    """Continuity update eta -= dt ((h u)_x + (h v)_y), Flather faces theta-implicit in eta.

    The Flather flux through an open face acts on the boundary cell as a damping term c dt / d;
    taken explicitly (theta = 0) it makes the scheme unstable below Cr = 1 (measured: at
    Cr ~ 0.95 with four open sides). The face velocity is therefore
    u_n = u_n,ext(t_mid) + sgn sqrt(g/h) (eta_theta - eta_ext(t_mid)) with
    eta_theta = theta eta_new + (1 - theta) eta_old: one scalar division per boundary cell.
    theta = 0.3 keeps the interior limit Cr <= 1 (theta <= 0.1 does not) while reflecting
    less than larger theta (the lag of eta_theta behind the face partly cancels the half-cell
    offset of the cell centre); tests/test_fdm.py checks both.
    """
    ny, nx = eta.shape
    bx = h * dt / dx
    by = h * dt / dy
    cg = math.sqrt(g / h)
    n_ring = ring.shape[0]
    if n_ring:
        nc = omega.shape[0]
        cw = work[0, :nc]
        sw = work[1, :nc]
        _harmonics(omega, t_mid, cw, sw)
        for r in range(n_ring):
            edge[0, r] = eta[ring[r, 0], ring[r, 1]]
        # The eta-independent part K = u_ext - sgn sqrt(g/h) eta_ext goes on the open faces.
        if kinds[0] == _OPEN:
            for p in range(ny):
                u[p, 0] = _ext(re, im, 0, 3, p, cw, sw)
        if kinds[1] == _OPEN:
            for p in range(ny):
                u[p, nx] = _ext(re, im, 1, 3, p, cw, sw)
        if kinds[2] == _OPEN:
            for p in range(nx):
                v[0, p] = _ext(re, im, 2, 3, p, cw, sw)
        if kinds[3] == _OPEN:
            for p in range(nx):
                v[ny, p] = _ext(re, im, 3, 3, p, cw, sw)
    for j in range(ny):
        for i in range(nx):
            eta[j, i] -= bx * (u[j, i + 1] - u[j, i]) + by * (v[j + 1, i] - v[j, i])
    if n_ring:
        fx = bx * cg
        fy = by * cg
        for r in range(n_ring):
            j = ring[r, 0]
            i = ring[r, 1]
            f = ring[r, 2] * fx + ring[r, 3] * fy
            old = edge[0, r]
            new = (eta[j, i] - (1.0 - theta) * f * old) / (1.0 + theta * f)
            eta[j, i] = new
            edge[1, r] = theta * new + (1.0 - theta) * old
        # Complete the open faces: u_n = K + sgn sqrt(g/h) eta_theta.
        if kinds[0] == _OPEN:
            for p in range(ny):
                u[p, 0] -= cg * edge[1, rof[0, p]]
        if kinds[1] == _OPEN:
            for p in range(ny):
                u[p, nx] += cg * edge[1, rof[1, p]]
        if kinds[2] == _OPEN:
            for p in range(nx):
                v[0, p] -= cg * edge[1, rof[2, p]]
        if kinds[3] == _OPEN:
            for p in range(nx):
                v[ny, p] += cg * edge[1, rof[3, p]]


@njit(cache=True)
def _advance(
    eta, u, v, nsub, dt, t0, g, h, dx, dy, kinds, re, im, omega, theta, work, ring, rof, edge
):
    """``nsub`` kick-drift-kick steps of length dt from t0 (state at t0 in, at t0+nsub dt out)."""
    _kick(u, v, eta, 0.5 * dt, g, h, dx, dy, kinds, re, im, omega, t0 + 0.5 * dt, t0, False, work)
    for n in range(nsub):
        t = t0 + (n + 1) * dt
        tm = t - 0.5 * dt
        _drift(eta, u, v, dt, g, h, dx, dy, kinds, re, im, omega, tm, theta, work, ring, rof, edge)
        if n < nsub - 1:
            _kick(u, v, eta, dt, g, h, dx, dy, kinds, re, im, omega, t + 0.5 * dt, t, False, work)
        else:
            _kick(u, v, eta, 0.5 * dt, g, h, dx, dy, kinds, re, im, omega, t, t, True, work)


@njit(cache=True)
def _to_nodes(eta, u, v, eta_n, u_n, v_n):
    """Staggered fields -> (ny+1, nx+1) corner nodes: averages inside, linear extrapolation
    over the half cell at the edges (identical to :meth:`ShallowWater.sample_direct` there)."""
    ny, nx = eta.shape
    for jn in range(ny + 1):
        if jn == 0:
            ja, jb, wa, wb = 0, 1, 1.5, -0.5
        elif jn == ny:
            ja, jb, wa, wb = ny - 1, ny - 2, 1.5, -0.5
        else:
            ja, jb, wa, wb = jn - 1, jn, 0.5, 0.5
        for i_n in range(nx + 1):
            if i_n == 0:
                ia, ib, xa, xb = 0, 1, 1.5, -0.5
            elif i_n == nx:
                ia, ib, xa, xb = nx - 1, nx - 2, 1.5, -0.5
            else:
                ia, ib, xa, xb = i_n - 1, i_n, 0.5, 0.5
            eta_n[jn, i_n] = wa * (xa * eta[ja, ia] + xb * eta[ja, ib]) + wb * (
                xa * eta[jb, ia] + xb * eta[jb, ib]
            )
            u_n[jn, i_n] = wa * u[ja, i_n] + wb * u[jb, i_n]
            v_n[jn, i_n] = xa * v[jn, ia] + xb * v[jn, ib]


# -- Python driver -------------------------------------------------------------------------------
def _centre_weights(x, d, n):
    """Index and weight for linear interpolation between cell centres (k + 1/2) d, k < n,
    extrapolating linearly over the outer half cells."""
    g = x / d - 0.5
    i = np.clip(np.floor(g).astype(np.int64), 0, n - 2)
    return i, g - i


def _face_weights(x, d, n):
    """Index and weight for linear interpolation between faces k d, k <= n."""
    g = x / d
    i = np.clip(np.floor(g).astype(np.int64), 0, n - 1)
    return i, g - i


def _open_ring(nx: int, ny: int, kinds: np.ndarray):
    """The cells that touch an open face: (n, 4) int rows (j, i, open x-faces, open y-faces),
    and for each side and face index p the row of its cell (-1 where the side is not open)."""
    rows = []
    index = {}
    for j in range(ny):
        for i in range(nx):
            nfx = int(i == 0 and kinds[0] == _OPEN) + int(i == nx - 1 and kinds[1] == _OPEN)
            nfy = int(j == 0 and kinds[2] == _OPEN) + int(j == ny - 1 and kinds[3] == _OPEN)
            if nfx or nfy:
                index[(j, i)] = len(rows)
                rows.append((j, i, nfx, nfy))
    face = np.full((4, max(nx, ny)), -1, dtype=np.int64)
    for p in range(ny):
        if kinds[0] == _OPEN:
            face[0, p] = index[(p, 0)]
        if kinds[1] == _OPEN:
            face[1, p] = index[(p, nx - 1)]
    for p in range(nx):
        if kinds[2] == _OPEN:
            face[2, p] = index[(0, p)]
        if kinds[3] == _OPEN:
            face[3, p] = index[(ny - 1, p)]
    return np.array(rows, dtype=np.int64).reshape(-1, 4), face


class ShallowWater:
    """The FDM long-wave field: state arrays, time stepping and interpolation.

    Args:
        config: grid, boundaries and forcing.

    Attributes:
        config: the configuration.
        eta: (ny, nx) elevation at cell centres (m).
        u: (ny, nx+1) x velocity on the x-faces (m/s).
        v: (ny+1, nx) y velocity on the y-faces (m/s).
        t_s: time of the state (s).
    """

    def __init__(self, config: ShallowWaterConfig | None = None) -> None:
        self.config = config if config is not None else ShallowWaterConfig()
        cfg = self.config
        nx, ny = cfg.nx, cfg.ny
        self.eta = np.zeros((ny, nx))
        self.u = np.zeros((ny, nx + 1))
        self.v = np.zeros((ny + 1, nx))
        self.t_s = 0.0
        self._kinds = np.array(
            [_KIND_CODE[getattr(cfg, f"boundary_{s}")] for s in _SIDES], dtype=np.int64
        )
        nc = max(len(cfg.forcing), 1)
        self._omega = np.array([w.omega_rad_s for w in cfg.forcing], dtype=np.float64)
        self._work = np.zeros((4, nc))
        m = max(nx, ny)
        self._ring, self._ring_of_face = _open_ring(nx, ny, self._kinds)
        self._edge = np.zeros((2, max(len(self._ring), 1)))
        self.flather_theta = _FLATHER_THETA
        # q: 0 eta_ext at the boundary cell, 1 at the ghost cell, 2 normal u_ext at the face,
        # 3 the Flather constant u_ext - sgn sqrt(g/h) eta_ext (see _drift).
        self._re = np.zeros((4, 4, m, max(len(cfg.forcing), 0)))
        self._im = np.zeros_like(self._re)
        self._phases = np.array([w.phase_rad for w in cfg.forcing], dtype=np.float64)
        self._substep_cache: dict[float, tuple[int, float]] = {}
        self._tabulate_boundaries()
        self.reset(0.0)

    # -- exterior (forcing) solution --------------------------------------------------------
    def _wave_terms(self, x, y):
        """Per component: complex elevation coefficient at (x, y) and the unit travel vector."""
        cfg = self.config
        c = cfg.wave_speed_m_s
        xc, yc = 0.5 * cfg.length_x_m, 0.5 * cfg.length_y_m
        out = []
        for w, phase in zip(cfg.forcing, self._phases, strict=True):
            if w.travel_deg is None:
                arg = np.full(np.broadcast(x, y).shape, phase)
                ex = ey = 0.0
            else:
                th = math.radians(w.travel_deg)
                ex, ey = math.cos(th), math.sin(th)
                k = w.omega_rad_s / c
                arg = phase - k * (ex * (x - xc) + ey * (y - yc))
            out.append((w.amplitude_m * np.exp(1j * arg), ex, ey))
        return out

    def exterior(self, x, y, t_s: float):
        """The forcing's exact solution (eta_ext, u_ext, v_ext) at points (x, y) and time t_s.

        Args:
            x, y: broadcastable world coordinates (m).
            t_s: time (s).

        Returns:
            (eta, u, v) arrays (m, m/s, m/s) of the broadcast shape.
        """
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        cg = math.sqrt(self.config.gravity_m_s2 / self.config.depth_m)
        eta = np.zeros(x.shape)
        u = np.zeros(x.shape)
        v = np.zeros(x.shape)
        for (cc, ex, ey), w in zip(self._wave_terms(x, y), self.config.forcing, strict=True):
            e = np.real(cc * np.exp(1j * w.omega_rad_s * t_s))
            eta += e
            u += cg * ex * e
            v += cg * ey * e
        return eta, u, v

    def _tabulate_boundaries(self) -> None:
        """Precomputes the exterior's complex coefficients along the four sides, so a kick
        costs two multiply-adds per point and component instead of a cos."""
        cfg = self.config
        nc = len(cfg.forcing)
        if nc == 0:
            return
        dx, dy, lx, ly = cfg.dx_m, cfg.dy_m, cfg.length_x_m, cfg.length_y_m
        yc = (np.arange(cfg.ny) + 0.5) * dy
        xc = (np.arange(cfg.nx) + 0.5) * dx
        cg = math.sqrt(cfg.gravity_m_s2 / cfg.depth_m)
        # side: (points of the interior cell, ghost cell, face) and the normal axis (0 = x).
        geometry = (
            ((0.5 * dx, yc), (-0.5 * dx, yc), (0.0, yc), 0),
            ((lx - 0.5 * dx, yc), (lx + 0.5 * dx, yc), (lx, yc), 0),
            ((xc, 0.5 * dy), (xc, -0.5 * dy), (xc, 0.0), 1),
            ((xc, ly - 0.5 * dy), (xc, ly + 0.5 * dy), (xc, ly), 1),
        )
        self._re[:] = 0.0
        self._im[:] = 0.0
        for side, (cell, ghost, face, axis) in enumerate(geometry):
            for q, (px, py) in enumerate((cell, ghost, face)):
                px, py = np.broadcast_arrays(np.asarray(px, float), np.asarray(py, float))
                npts = px.size
                for c, (cc, ex, ey) in enumerate(self._wave_terms(px, py)):
                    if q == 2:
                        cc = cc * cg * (ex if axis == 0 else ey)
                    self._re[side, q, :npts, c] = cc.real
                    self._im[side, q, :npts, c] = cc.imag
            sgn = -1.0 if side in (0, 2) else 1.0
            for arr in (self._re, self._im):
                arr[side, 3] = arr[side, 2] - sgn * cg * arr[side, 0]

    # -- state ------------------------------------------------------------------------------
    def reset(self, t_s: float = 0.0, phases_rad=None) -> None:
        """Sets the clock and the initial state (see ``config.initial``).

        Args:
            t_s: start time (s).
            phases_rad: optional phase per forcing component (rad), replacing the configured
                ones (e.g. drawn from the task's random state).

        Raises:
            ValueError: a phase array of the wrong length or not finite.
        """
        cfg = self.config
        if phases_rad is not None:
            ph = np.asarray(phases_rad, dtype=np.float64).reshape(-1)
            if ph.shape != (len(cfg.forcing),) or not np.all(np.isfinite(ph)):
                raise ValueError(
                    f"phases_rad must be {len(cfg.forcing)} finite values, got {phases_rad!r}"
                )
            self._phases = ph.copy()
            self._tabulate_boundaries()
        self.t_s = float(t_s)
        self.eta[:] = 0.0
        self.u[:] = 0.0
        self.v[:] = 0.0
        if cfg.initial == "exterior" and cfg.forcing:
            xc = (np.arange(cfg.nx) + 0.5) * cfg.dx_m
            yc = (np.arange(cfg.ny) + 0.5) * cfg.dy_m
            xf = np.arange(cfg.nx + 1) * cfg.dx_m
            yf = np.arange(cfg.ny + 1) * cfg.dy_m
            self.eta[:] = self.exterior(xc[None, :], yc[:, None], self.t_s)[0]
            self.u[:] = self.exterior(xf[None, :], yc[:, None], self.t_s)[1]
            self.v[:] = self.exterior(xc[None, :], yf[:, None], self.t_s)[2]
            self._apply_walls()

    def _apply_walls(self) -> None:
        k = self._kinds
        if k[0] == _WALL:
            self.u[:, 0] = 0.0
        if k[1] == _WALL:
            self.u[:, -1] = 0.0
        if k[2] == _WALL:
            self.v[0, :] = 0.0
        if k[3] == _WALL:
            self.v[-1, :] = 0.0

    def set_state(self, eta=None, u=None, v=None) -> None:
        """Overwrites (part of) the state, e.g. an initial pulse; wall faces are zeroed.

        Args:
            eta: (ny, nx) elevation (m), or None to keep.
            u: (ny, nx+1) x velocity (m/s), or None to keep.
            v: (ny+1, nx) y velocity (m/s), or None to keep.

        Raises:
            ValueError: wrong shape or non-finite values.
        """
        for name, val in (("eta", eta), ("u", u), ("v", v)):
            if val is None:
                continue
            arr = getattr(self, name)
            val = np.asarray(val, dtype=np.float64)
            if val.shape != arr.shape or not np.all(np.isfinite(val)):
                raise ValueError(f"{name} must be finite with shape {arr.shape}, got {val.shape}")
            arr[:] = val
        self._apply_walls()

    # -- stepping ---------------------------------------------------------------------------
    def substeps(self, interval_s: float) -> tuple[int, float]:
        """Number and length of the substeps that make up ``interval_s``.

        Automatic mode: the largest step dividing the interval whose Courant number is at most
        ``config.courant_max``. Fixed mode (``config.dt_s``): the interval must be an integer
        multiple of ``dt_s``.

        Args:
            interval_s: the interval to cover (s), > 0.

        Returns:
            (n, dt_s) with n * dt_s == interval_s.

        Raises:
            ValueError: a non-positive interval, or one that ``config.dt_s`` does not divide.
        """
        hit = self._substep_cache.get(interval_s)
        if hit is not None:
            return hit
        if not (math.isfinite(interval_s) and interval_s > 0):
            raise ValueError(f"interval_s = {interval_s!r} is invalid: must be finite and > 0")
        cfg = self.config
        if cfg.dt_s is None:
            n = max(1, math.ceil(interval_s / (cfg.courant_max * cfg.max_stable_dt_s) - 1e-9))
        else:
            ratio = interval_s / cfg.dt_s
            n = round(ratio)
            if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
                raise ValueError(
                    f"interval_s = {interval_s} s is not an integer multiple of the fixed "
                    f"dt_s = {cfg.dt_s} s (ratio {ratio:.6g})"
                )
        result = (n, interval_s / n)
        if len(self._substep_cache) > 64:  # callers with ever-changing intervals
            self._substep_cache.clear()
        self._substep_cache[interval_s] = result
        return result

    def _run(self, nsub: int, dt: float) -> None:
        cfg = self.config
        _advance(
            self.eta,
            self.u,
            self.v,
            nsub,
            dt,
            self.t_s,
            cfg.gravity_m_s2,
            cfg.depth_m,
            cfg.dx_m,
            cfg.dy_m,
            self._kinds,
            self._re,
            self._im,
            self._omega,
            self.flather_theta,
            self._work,
            self._ring,
            self._ring_of_face,
            self._edge,
        )

    def step(self, dt_s: float) -> None:
        """One explicit step of exactly ``dt_s`` (no substepping).

        Args:
            dt_s: the step (s).

        Raises:
            ValueError: a step whose Courant number exceeds 1 (it would blow up).
        """
        cfg = self.config
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s = {dt_s!r} is invalid: must be finite and > 0")
        cr = cfg.courant(dt_s)
        if cr > 1.0:
            raise ValueError(
                f"explicit step dt_s = {dt_s} s is unstable: Courant number {cr:.3g} > 1 "
                f"(stable dt <= {cfg.max_stable_dt_s:.4g} s); use advance() to substep"
            )
        self._run(1, dt_s)
        self.t_s += dt_s

    def advance(self, interval_s: float) -> None:
        """Advances the state by ``interval_s`` in stable substeps (see :meth:`substeps`).

        Args:
            interval_s: the interval (s), typically the 1 s control step.
        """
        n, dt = self.substeps(interval_s)
        self._run(n, dt)
        self.t_s += interval_s

    # -- output -----------------------------------------------------------------------------
    @property
    def node_shape(self) -> tuple[int, int]:
        """(ny+1, nx+1): the corner-node grid that :meth:`nodes` fills."""
        return (self.config.ny + 1, self.config.nx + 1)

    def nodes(self, out=None):
        """u, v, eta interpolated to the (ny+1, nx+1) cell corners (origin (0, 0), spacing
        (dx, dy)): the grid of an :class:`~usvauv_mj.hydro.ocean.OceanSnapshot`.

        Args:
            out: optional (u, v, eta) preallocated (ny+1, nx+1) float64 arrays.

        Returns:
            (u_node, v_node, eta_node) (m/s, m/s, m).
        """
        if out is None:
            shape = self.node_shape
            out = (np.empty(shape), np.empty(shape), np.empty(shape))
        u_n, v_n, eta_n = out
        _to_nodes(self.eta, self.u, self.v, eta_n, u_n, v_n)
        return u_n, v_n, eta_n

    def sample_direct(self, x, y):
        """Bilinear interpolation of the staggered fields themselves at points (x, y).

        Points are clamped to the domain; over the outer half cell the centre/face values are
        extrapolated linearly (the same rule as :meth:`nodes`, so both agree at the nodes).

        Args:
            x, y: broadcastable world coordinates (m).

        Returns:
            (u, v, eta) arrays (m/s, m/s, m) at the state's time ``t_s``.
        """
        cfg = self.config
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        x = np.clip(x, 0.0, cfg.length_x_m)
        y = np.clip(y, 0.0, cfg.length_y_m)
        ic, fxc = _centre_weights(x, cfg.dx_m, cfg.nx)
        jc, fyc = _centre_weights(y, cfg.dy_m, cfg.ny)
        i_f, fxf = _face_weights(x, cfg.dx_m, cfg.nx)
        jf, fyf = _face_weights(y, cfg.dy_m, cfg.ny)
        eta = bilinear(self.eta, ic, jc, fxc, fyc)
        u = bilinear(self.u, i_f, jc, fxf, fyc)
        v = bilinear(self.v, ic, jf, fxc, fyf)
        return u, v, eta

    def eta_rate(self, x, y):
        """d eta / dt (m/s) at points (x, y), from the continuity equation -h div(u, v).

        The C-grid divergence at the cell centres is interpolated like eta in
        :meth:`sample_direct` (clamped to the domain, linear over the outer half cells).

        Args:
            x, y: broadcastable world coordinates (m).

        Returns:
            The instantaneous surface vertical velocity at the state's time ``t_s`` (m/s).
        """
        cfg = self.config
        rate = -cfg.depth_m * (
            np.diff(self.u, axis=1) / cfg.dx_m + np.diff(self.v, axis=0) / cfg.dy_m
        )
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        ic, fxc = _centre_weights(np.clip(x, 0.0, cfg.length_x_m), cfg.dx_m, cfg.nx)
        jc, fyc = _centre_weights(np.clip(y, 0.0, cfg.length_y_m), cfg.dy_m, cfg.ny)
        return bilinear(rate, ic, jc, fxc, fyc)

    def volume_m3(self) -> float:
        """Displaced volume above the still-water level, sum(eta) dx dy (m^3)."""
        return float(self.eta.sum() * self.config.dx_m * self.config.dy_m)

    def energy_j(self, density_kg_m3: float = 1025.0) -> float:
        """Wave energy rho/2 * sum(g eta^2 + h (u^2 + v^2)) dx dy (J), all faces weighted 1.

        Args:
            density_kg_m3: water density rho (kg/m^3).
        """
        cfg = self.config
        pot = cfg.gravity_m_s2 * float(np.sum(self.eta**2))
        kin = cfg.depth_m * float(np.sum(self.u**2) + np.sum(self.v**2))
        return 0.5 * density_kg_m3 * (pot + kin) * cfg.dx_m * cfg.dy_m

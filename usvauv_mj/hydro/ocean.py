"""Ocean provider interface: water velocity and free-surface elevation at any point and time.

The hydrodynamics kernel never calls Python. It reads an :class:`OceanSnapshot`: plain arrays
that describe the water over one control interval [t0, t1]:

* a uniform current ``current_world`` (m/s, world frame);
* optionally, a regular horizontal grid of depth-uniform velocities ``u``, ``v`` (m/s) and
  elevation ``eta`` (m) at two instants ``t0`` and ``t1``; values in between are interpolated
  linearly in time and bilinearly in space (clamped at the grid edge);
* optionally, a set of drifting Lamb-Oseen vortices (paper eq. 24) whose centres move at
  constant velocity from ``vortex_t_ref``; their velocity decays with depth as
  ``exp(z / vortex_decay_depth_m)`` (``inf`` = depth-uniform).

Python refreshes the snapshot once per control step (:meth:`OceanProvider.advance`);
:meth:`OceanSnapshot.sample` is the NumPy twin of the kernel's sampler and is the test oracle
for it.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numba import njit

from usvauv_mj.domain import DOMAIN
from usvauv_mj.hydro.grid import bilinear, bilinear_gradient

__all__ = [
    "OceanSnapshot",
    "OceanProvider",
    "StillWater",
    "UniformCurrent",
    "VORTEX_COLUMNS",
]

#: Columns of the vortex parameter array: centre x0, y0 (m) at ``vortex_t_ref``, drift
#: velocity vx, vy (m/s), circulation Gamma (m^2/s), core radius delta (m).
VORTEX_COLUMNS = ("x0_m", "y0_m", "vx_m_s", "vy_m_s", "gamma_m2_s", "delta_m")


class _COcean(ctypes.Structure):
    """C mirror of ``OceanState`` in ``_kernel.c`` (keep both in the same order). The array
    pointers are ``c_void_p`` (the addresses of float64 arrays; the C side reads ``double *``,
    of the same size), so that they are set from integer addresses."""

    _fields_ = [
        ("current", ctypes.c_double * 3),
        ("eta_mean", ctypes.c_double),
        ("grid_nx", ctypes.c_int),
        ("grid_ny", ctypes.c_int),
        ("grid_x0", ctypes.c_double),
        ("grid_y0", ctypes.c_double),
        ("grid_dx", ctypes.c_double),
        ("grid_dy", ctypes.c_double),
        ("grid_t0", ctypes.c_double),
        ("grid_t1", ctypes.c_double),
        ("grid_u0", ctypes.c_void_p),
        ("grid_v0", ctypes.c_void_p),
        ("grid_eta0", ctypes.c_void_p),
        ("grid_u1", ctypes.c_void_p),
        ("grid_v1", ctypes.c_void_p),
        ("grid_eta1", ctypes.c_void_p),
        ("n_vortex", ctypes.c_int),
        ("vortex", ctypes.c_void_p),
        ("vortex_t_ref", ctypes.c_double),
        ("vortex_decay_depth", ctypes.c_double),
        ("water_depth", ctypes.c_double),
        ("n_wave", ctypes.c_int),
        ("wave", ctypes.c_void_p),
        ("eta_bound", ctypes.c_double),
    ]


@njit(cache=True)
def _frame_summary(u, v, eta):  # pragma: no cover - compiled
    """(every entry of ``u``, ``v``, ``eta`` finite, max ``|eta|``, the three data addresses) of
    one grid frame, in one pass; the maximum equals ``np.abs(eta).max()`` for finite entries
    (a maximum is exact)."""
    finite = True
    m = 0.0
    for j in range(eta.shape[0]):
        for i in range(eta.shape[1]):
            if not (math.isfinite(u[j, i]) and math.isfinite(v[j, i])
                    and math.isfinite(eta[j, i])):
                finite = False
            a = abs(eta[j, i])
            if a > m:
                m = a
    return finite, m, u.ctypes.data, v.ctypes.data, eta.ctypes.data


def frame_summary(u: np.ndarray, v: np.ndarray, eta: np.ndarray, names: tuple[str, str, str]
                  ) -> tuple[float, tuple[int, int, int]]:
    """max ``|eta|`` of one grid frame (float64, C-contiguous, one shape) whose entries are all
    checked finite, and the three arrays' data addresses, in one compiled pass.

    Raises:
        ValueError: ``"<name> contains NaN or inf"`` for the first of ``u``, ``v``, ``eta``
            (named by ``names``) that holds one, as :class:`OceanSnapshot` says it.
    """
    finite, m, *addresses = _frame_summary(u, v, eta)
    if not finite:
        for name, g in zip(names, (u, v, eta), strict=True):
            if not np.all(np.isfinite(g)):
                raise ValueError(f"{name} contains NaN or inf")
    return m, tuple(addresses)


def _checked_rows(a, name: str, cols: int, positive_col: int, what: str) -> np.ndarray:
    """``a`` as a (k, ``cols``) float64 C-contiguous array whose column ``positive_col`` (the
    quantity ``what``) is > 0; the same array if it is one already."""
    rows = _contig(np.asarray(a, dtype=np.float64).reshape(-1, cols), name)
    if len(rows) and np.any(rows[:, positive_col] <= 0):
        raise ValueError(f"{what} must be > 0, got {rows[:, positive_col]}")
    return rows


def checked_vortices(vortices) -> np.ndarray:
    """``vortices`` as the (n, 6) float64 C-contiguous array of a snapshot (the same array
    if it is one).

    Raises:
        ValueError: a NaN or inf, or a core radius <= 0.
    """
    return _checked_rows(vortices, "vortices", 6, 5, "vortex core radii")


def checked_waves(waves) -> np.ndarray:
    """``waves`` as the (m, 7) float64 C-contiguous array of a snapshot.

    Raises:
        ValueError: a NaN or inf, or a wave number <= 0.
    """
    return _checked_rows(waves, "waves", 7, 5, "wave numbers")


def _contig(a, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    # a NaN or an inf anywhere makes the sum non-finite, so a finite sum proves every entry
    # finite without a boolean temporary; a non-finite sum (or an overflow) is checked exactly
    if not math.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


@dataclass
class OceanSnapshot:
    """The water over one control interval, in the exact form the native kernel reads.

    Attributes:
        current_world: uniform current (m/s), world frame x/y/z.
        eta_mean_m: still-water level (m) where no grid is given (surface z = 0).
        grid_origin_m: (x0, y0) of grid node (0, 0) (m).
        grid_spacing_m: (dx, dy) node spacing (m).
        grid_t_s: (t0, t1), the instants of the two grid frames (s).
        u0, v0, eta0, u1, v1, eta1: (ny, nx) node values at t0 and t1 (m/s, m), or None.
        vortices: (n, 6) array with columns :data:`VORTEX_COLUMNS`, or empty.
        vortex_t_ref_s: time at which the vortex centres equal x0, y0 (s).
        vortex_decay_depth_m: e-folding depth of the vortex velocity (m); inf = uniform.
        water_depth_m: still-water depth h (m); the shallow-water vertical velocity grows
            linearly from 0 at the bed to d(eta)/dt at the surface.
        waves: (m, 7) linear wind-sea components, columns
            :data:`usvauv_mj.hydro.wind_sea.WAVE_COLUMNS`, or empty.
    """

    current_world: np.ndarray = field(default_factory=lambda: np.zeros(3))
    eta_mean_m: float = 0.0
    grid_origin_m: tuple[float, float] = (0.0, 0.0)
    grid_spacing_m: tuple[float, float] = (1.0, 1.0)
    grid_t_s: tuple[float, float] = (0.0, 1.0)
    u0: np.ndarray | None = None
    v0: np.ndarray | None = None
    eta0: np.ndarray | None = None
    u1: np.ndarray | None = None
    v1: np.ndarray | None = None
    eta1: np.ndarray | None = None
    vortices: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    vortex_t_ref_s: float = 0.0
    vortex_decay_depth_m: float = math.inf
    water_depth_m: float = DOMAIN.depth_m
    waves: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))

    def __post_init__(self) -> None:
        self.current_world = _contig(self.current_world, "current_world", (3,))
        grids = [self.u0, self.v0, self.eta0, self.u1, self.v1, self.eta1]
        if any(g is not None for g in grids):
            if any(g is None for g in grids):
                raise ValueError("u0, v0, eta0, u1, v1, eta1 must be given together")
            shape = np.shape(self.u0)
            if len(shape) != 2 or min(shape) < 2:
                raise ValueError(f"grid arrays must be 2-D (ny, nx) with ny, nx >= 2, got {shape}")
            names = ("u0", "v0", "eta0", "u1", "v1", "eta1")
            for name, g in zip(names, grids, strict=True):
                setattr(self, name, _contig(g, name, shape))
            dx, dy = self.grid_spacing_m
            if not (dx > 0 and dy > 0):
                raise ValueError(f"grid_spacing_m must be positive, got {self.grid_spacing_m}")
            t0, t1 = self.grid_t_s
            if not t1 > t0:
                raise ValueError(f"grid_t_s must satisfy t1 > t0, got {self.grid_t_s}")
        self.vortices = checked_vortices(self.vortices)
        self.waves = checked_waves(self.waves)
        if not self.water_depth_m > 0:
            raise ValueError(f"water_depth_m must be > 0, got {self.water_depth_m}")
        if not self.vortex_decay_depth_m > 0:
            raise ValueError(
                f"vortex_decay_depth_m must be > 0 (inf = uniform), got {self.vortex_decay_depth_m}"
            )

    @classmethod
    def of_checked_arrays(cls, *, current_world: np.ndarray, vortices: np.ndarray,
                          vortex_t_ref_s: float, vortex_decay_depth_m: float,
                          waves: np.ndarray, waves_abs_sum: float,
                          grid: dict | None = None, grid_eta_abs_max: tuple[float, float] = (),
                          addresses: dict | None = None) -> OceanSnapshot:
        """A snapshot of arrays its maker has checked already, without checking them again
        (what :class:`~usvauv_mj.hydro.seas.Sea` builds once per control step).

        The arrays must be float64, C-contiguous and valid as ``__init__`` checks them
        (finite; (n, 6) vortices with core radii > 0; (m, 7) waves with wave numbers > 0;
        grids of one (ny, nx) shape, ny, nx >= 2), and never written again.

        Args:
            current_world, vortices, vortex_t_ref_s, vortex_decay_depth_m, waves: as the
                fields of the same names.
            waves_abs_sum: ``float(np.abs(waves[:, 0]).sum())``.
            grid: the grid fields (``grid_origin_m``, ``grid_spacing_m``, ``grid_t_s``,
                ``u0`` ... ``eta1``, ``water_depth_m``), or None for none.
            grid_eta_abs_max: max ``|eta0|`` and max ``|eta1|`` (with a grid).
            addresses: known data addresses by field name (the others are looked up when
                :meth:`to_c` needs them).
        """
        obj = cls.__new__(cls)
        d = obj.__dict__
        d.update(current_world=current_world, eta_mean_m=0.0, grid_origin_m=(0.0, 0.0),
                 grid_spacing_m=(1.0, 1.0), grid_t_s=(0.0, 1.0), u0=None, v0=None, eta0=None,
                 u1=None, v1=None, eta1=None, vortices=vortices,
                 vortex_t_ref_s=vortex_t_ref_s, vortex_decay_depth_m=vortex_decay_depth_m,
                 water_depth_m=DOMAIN.depth_m, waves=waves)
        # eta_bound_m's sums in its order
        bound = 0.0 + waves_abs_sum
        if grid is not None:
            d.update(grid)
            bound += max(grid_eta_abs_max[0], grid_eta_abs_max[1])
        d["_eta_bound"] = bound + 1e-9
        d["_addresses"] = {k: (d[k], a) for k, a in (addresses or {}).items()}
        return obj

    def __setattr__(self, name: str, value) -> None:
        # a field set anew: its cached address and the elevation bound are recomputed on use
        d = self.__dict__
        d.pop("_eta_bound", None)
        d.get("_addresses", {}).pop(name, None)
        object.__setattr__(self, name, value)

    def __getstate__(self) -> dict:
        # a copy (deepcopy, pickle) holds other arrays: their addresses are looked up anew
        state = dict(self.__dict__)
        state.pop("_addresses", None)
        return state

    @property
    def has_grid(self) -> bool:
        return self.u0 is not None

    def address(self, name: str) -> int | None:
        """The data address of array field ``name`` (None for a missing grid, or an empty
        vortex or wave array: NULL), remembered with the array it belongs to (a field set
        to another array is looked up again)."""
        arr = getattr(self, name)
        cache = self.__dict__.setdefault("_addresses", {})
        hit = cache.get(name)
        if hit is not None and hit[0] is arr:
            return hit[1]
        a = None if arr is None or not len(arr) else arr.ctypes.data
        cache[name] = (arr, a)
        return a

    # -- native view -----------------------------------------------------------------------
    def to_c(self, out: _COcean | None = None) -> _COcean:
        """Builds the C struct (or fills ``out``, every field). The snapshot must outlive it
        (it points into our arrays)."""
        c = _COcean() if out is None else out
        d = self.__dict__
        cache = d.get("_addresses")
        if cache is None:
            cache = d["_addresses"] = {}

        def address(name):  # self.address, with its cache looked up here first
            hit = cache.get(name)
            return hit[1] if hit is not None and hit[0] is d.get(name) else self.address(name)

        c.current[:] = self.current_world.tolist()
        c.eta_mean = self.eta_mean_m
        if self.u0 is not None:
            c.grid_ny, c.grid_nx = self.u0.shape
            c.grid_x0, c.grid_y0 = self.grid_origin_m
            c.grid_dx, c.grid_dy = self.grid_spacing_m
            c.grid_t0, c.grid_t1 = self.grid_t_s
            c.grid_u0, c.grid_v0 = address("u0"), address("v0")
            c.grid_eta0, c.grid_u1 = address("eta0"), address("u1")
            c.grid_v1, c.grid_eta1 = address("v1"), address("eta1")
        elif out is not None:  # a fresh struct holds zeros there
            c.grid_ny = c.grid_nx = 0
            c.grid_x0 = c.grid_y0 = c.grid_dx = c.grid_dy = c.grid_t0 = c.grid_t1 = 0.0
            c.grid_u0 = c.grid_v0 = c.grid_eta0 = c.grid_u1 = c.grid_v1 = c.grid_eta1 = None
        c.n_vortex = len(self.vortices)
        c.vortex = address("vortices")
        c.vortex_t_ref = self.vortex_t_ref_s
        c.vortex_decay_depth = (
            0.0 if math.isinf(self.vortex_decay_depth_m) else self.vortex_decay_depth_m
        )
        c.water_depth = self.water_depth_m
        c.n_wave = len(self.waves)
        c.wave = address("waves")
        c.eta_bound = self.eta_bound_m
        return c

    @property
    def eta_bound_m(self) -> float:
        """An upper bound of the surface elevation anywhere over the interval (m)."""
        cached = self.__dict__.get("_eta_bound")
        if cached is not None:
            return cached
        bound = self.eta_mean_m + float(np.abs(self.waves[:, 0]).sum())
        if self.has_grid:
            bound += max(float(np.abs(self.eta0).max()), float(np.abs(self.eta1).max()))
        return bound + 1e-9

    # -- NumPy twin of the kernel's sampler ------------------------------------------------
    def _grid_weights(self, x, y, t):
        ny, nx = self.u0.shape
        gx = np.clip((x - self.grid_origin_m[0]) / self.grid_spacing_m[0], 0.0, nx - 1.0)
        gy = np.clip((y - self.grid_origin_m[1]) / self.grid_spacing_m[1], 0.0, ny - 1.0)
        i = np.minimum(np.floor(gx).astype(np.int64), nx - 2)
        j = np.minimum(np.floor(gy).astype(np.int64), ny - 2)
        fx, fy = gx - i, gy - j
        t0, t1 = self.grid_t_s
        s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        return i, j, fx, fy, s

    def _interp(self, a0, a1, i, j, fx, fy, s):
        return (1 - s) * bilinear(a0, i, j, fx, fy) + s * bilinear(a1, i, j, fx, fy)

    def water(self, x, y, z, t) -> dict[str, np.ndarray]:
        """Everything the kernel reads of the water at points (x, y, z) and time t.

        Returns:
            dict with ``vel`` (..., 3) (m/s, world), ``eta`` and ``eta_rate`` (m, m/s), and
            the horizontal velocity gradient ``dudx, dudy, dvdx, dvdy`` (1/s) and time
            derivative ``dudt, dvdt`` (m/s^2) used for the fluid acceleration.
        """
        x, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (x, y, z)))
        shape = x.shape
        vel = np.zeros(shape + (3,))
        vel[...] = self.current_world
        zero = lambda: np.zeros(shape)  # noqa: E731
        eta, eta_rate = np.full(shape, self.eta_mean_m), zero()
        dudx, dudy, dvdx, dvdy, dudt, dvdt, dwdt = (zero() for _ in range(7))
        if self.has_grid:
            ny, nx = self.u0.shape
            rx = (x - self.grid_origin_m[0]) / self.grid_spacing_m[0]
            ry = (y - self.grid_origin_m[1]) / self.grid_spacing_m[1]
            i, j, fx, fy, s = self._grid_weights(x, y, t)
            t0, t1 = self.grid_t_s
            in_t = 1.0 / (t1 - t0) if t0 <= t <= t1 else 0.0
            in_x = np.where((rx >= 0) & (rx <= nx - 1), 1.0 / self.grid_spacing_m[0], 0.0)
            in_y = np.where((ry >= 0) & (ry <= ny - 1), 1.0 / self.grid_spacing_m[1], 0.0)
            u0, u1 = bilinear(self.u0, i, j, fx, fy), bilinear(self.u1, i, j, fx, fy)
            v0, v1 = bilinear(self.v0, i, j, fx, fy), bilinear(self.v1, i, j, fx, fy)
            e0 = bilinear(self.eta0, i, j, fx, fy)
            e1 = bilinear(self.eta1, i, j, fx, fy)
            vel[..., 0] += (1 - s) * u0 + s * u1
            vel[..., 1] += (1 - s) * v0 + s * v1
            eta = eta + (1 - s) * e0 + s * e1
            eta_rate = (e1 - e0) * in_t
            dudt, dvdt = (u1 - u0) * in_t, (v1 - v0) * in_t
            for a0, a1, dx_out, dy_out in ((self.u0, self.u1, dudx, dudy),
                                           (self.v0, self.v1, dvdx, dvdy)):
                gx0, gy0 = bilinear_gradient(a0, i, j, fx, fy)
                gx1, gy1 = bilinear_gradient(a1, i, j, fx, fy)
                dx_out += ((1 - s) * gx0 + s * gx1) * in_x
                dy_out += ((1 - s) * gy0 + s * gy1) * in_y
        if len(self.vortices):
            decay = (
                np.ones(shape)
                if math.isinf(self.vortex_decay_depth_m)
                else np.exp(np.minimum(z, 0.0) / self.vortex_decay_depth_m)
            )
            dt = t - self.vortex_t_ref_s
            for x0, y0, vx, vy, gam, delta in self.vortices:
                rx = x - (x0 + vx * dt)
                ry = y - (y0 + vy * dt)
                g, gp = _vortex_g(rx * rx + ry * ry, delta * delta)
                K = gam / (2.0 * math.pi) * decay
                uxx, uxy = -K * gp * 2 * rx * ry, -K * (g + gp * 2 * ry * ry)
                vyx, vyy = K * (g + gp * 2 * rx * rx), K * gp * 2 * rx * ry
                vel[..., 0] += -K * g * ry
                vel[..., 1] += K * g * rx
                dudx += uxx
                dudy += uxy
                dvdx += vyx
                dvdy += vyy
                dudt -= uxx * vx + uxy * vy
                dvdt -= vyx * vx + vyy * vy
        if self.has_grid:
            h = self.water_depth_m
            vel[..., 2] += eta_rate * np.clip((z + h) / (h + eta), 0.0, 1.0)
        if len(self.waves):
            h = self.water_depth_m
            ze = np.minimum(z, 0.0)
            for a, kx, ky, om, ph, k, e2 in self.waves:
                th = kx * x + ky * y - om * t + ph
                ct, st = np.cos(th), np.sin(th)
                ep, em = np.exp(k * ze), np.exp(-k * (ze + 2.0 * h))
                C, S = (ep + em) / (1.0 - e2), (ep - em) / (1.0 - e2)
                khx, khy, aoc = kx / k, ky / k, a * om * C
                eta = eta + a * ct
                vel[..., 0] += aoc * ct * khx
                vel[..., 1] += aoc * ct * khy
                vel[..., 2] += a * om * S * st
                dudx -= aoc * st * kx * khx
                dudy -= aoc * st * ky * khx
                dvdx -= aoc * st * kx * khy
                dvdy -= aoc * st * ky * khy
                dudt += aoc * om * st * khx
                dvdt += aoc * om * st * khy
                dwdt -= a * om * om * S * ct
        return {"vel": vel, "eta": eta, "eta_rate": eta_rate, "dudx": dudx, "dudy": dudy,
                "dvdx": dvdx, "dvdy": dvdy, "dudt": dudt, "dvdt": dvdt, "dwdt": dwdt}

    def eta_only(self, x, y, t):
        """Surface elevation (m) alone (grid + wind sea): what the hull columns float on."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        eta = np.full(x.shape, self.eta_mean_m)
        if self.has_grid:
            i, j, fx, fy, s = self._grid_weights(x, y, t)
            eta = eta + self._interp(self.eta0, self.eta1, i, j, fx, fy, s)
        for a, kx, ky, om, ph, _k, _e2 in self.waves:
            eta = eta + a * np.cos(kx * x + ky * y - om * t + ph)
        return eta

    def sample(self, x, y, z, t):
        """Water velocity (m/s, world) and surface elevation (m) at points and a time.

        Args:
            x, y, z: broadcastable arrays of world coordinates (m); z up, surface at 0.
            t: time (s), scalar.

        Returns:
            (vel, eta): vel with shape broadcast(x, y, z) + (3,), eta with shape
            broadcast(x, y).
        """
        w = self.water(x, y, z, t)
        return w["vel"], w["eta"]

    def fluid_acceleration(self, x, y, z, t) -> np.ndarray:
        """Du/Dt = du/dt + (u . grad) u of the horizontal current, plus the wind sea's local
        vertical acceleration (m/s^2, world), (..., 3)."""
        w = self.water(x, y, z, t)
        u, v = w["vel"][..., 0], w["vel"][..., 1]
        a = np.zeros(w["vel"].shape)
        a[..., 0] = w["dudt"] + u * w["dudx"] + v * w["dudy"]
        a[..., 1] = w["dvdt"] + u * w["dvdx"] + v * w["dvdy"]
        a[..., 2] = w["dwdt"]
        return a

    def eta_rate(self, x, y, t):
        """dη/dt (m/s) at the surface: the vertical velocity of the free surface."""
        return self.water(x, y, 0.0, t)["eta_rate"]


def _vortex_g(R, d2):
    """g(R) = (1 - exp(-R/d2)) / R and g'(R), R = r^2, with the near-core series (the twin
    of ``vortex_g`` in ``_kernel.c``)."""
    q = R / d2
    small = q < 1e-4
    qs = np.where(small, q, 1.0)
    Rs = np.where(small, 1.0, R)
    one_m_e = -np.expm1(-np.where(small, 1.0, q))
    e = 1.0 - one_m_e
    g = np.where(small, (1.0 - 0.5 * qs + qs * qs / 6.0) / d2, one_m_e / Rs)
    gp = np.where(small, (-0.5 + qs / 3.0 - qs * qs / 8.0) / (d2 * d2),
                  (np.where(small, 1.0, q) * e - one_m_e) / (Rs * Rs))
    return g, gp


@runtime_checkable
class OceanProvider(Protocol):
    """What the simulator needs from a sea: a snapshot per control interval.

    Implementations advance their own state in :meth:`advance` (once per control step, never
    inside the physics callback), which returns the :class:`OceanSnapshot` of the water over
    that interval. ``reset`` takes the task's ``numpy.random.RandomState`` so that all
    randomness is the task's.
    """

    def reset(self, random: np.random.RandomState, t_s: float = 0.0) -> None: ...

    def advance(self, t_s: float, dt_s: float) -> OceanSnapshot:
        """Advances the fields to ``t_s + dt_s`` and returns the snapshot for [t_s, t_s+dt_s]."""
        ...

    def elevation_m(self, x: float, y: float) -> float:
        """Surface elevation (m) at the provider's current time (to place floating bodies)."""
        ...


class StillWater:
    """Still water and a flat surface at z = 0."""

    def reset(self, random: np.random.RandomState, t_s: float = 0.0) -> None:
        del random, t_s

    def advance(self, t_s: float, dt_s: float) -> OceanSnapshot:
        del t_s, dt_s
        return OceanSnapshot()

    def elevation_m(self, x: float, y: float) -> float:
        del x, y
        return 0.0


class UniformCurrent:
    """A steady, spatially uniform current (m/s, world frame) under a flat surface."""

    def __init__(self, current_world) -> None:
        self.current_world = _contig(current_world, "current_world", (3,))

    def reset(self, random: np.random.RandomState, t_s: float = 0.0) -> None:
        del random, t_s

    def advance(self, t_s: float, dt_s: float) -> OceanSnapshot:
        del t_s, dt_s
        return OceanSnapshot(current_world=self.current_world)

    def elevation_m(self, x: float, y: float) -> float:
        del x, y
        return 0.0

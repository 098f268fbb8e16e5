"""The water at a few points, fast: what the log records of the current at each vehicle.

:meth:`usvauv_mj.hydro.ocean.OceanSnapshot.sample` is the reference, but it also computes the
velocity gradients the kernel needs and loops over vortices and waves in Python (~0.6 ms for
3 points, a sixth of a control step). :func:`water_at` evaluates the same formulas for
velocity and elevation only, compiled (numba, ~2 us for 3 points):

* the snapshot's grid, bilinear in space and linear in time, and the shallow-water vertical
  velocity ``d(eta)/dt (z + h) / (h + eta)``;
* the drifting Lamb-Oseen vortices with their depth decay;
* the linear wind-sea components (:mod:`usvauv_mj.hydro.wind_sea`).

It is tested against ``sample`` to round-off on every sea preset. A snapshot with a field this
module does not know (a newer water model) is sampled with ``sample`` itself, so the log is
never wrong, only slower.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from usvauv_mj.hydro.ocean import OceanSnapshot

__all__ = ["water_at", "KNOWN_SNAPSHOT_FIELDS"]

KNOWN_SNAPSHOT_FIELDS = frozenset({
    "current_world", "eta_mean_m", "grid_origin_m", "grid_spacing_m", "grid_t_s",
    "u0", "v0", "eta0", "u1", "v1", "eta1", "vortices", "vortex_t_ref_s",
    "vortex_decay_depth_m", "water_depth_m", "waves"})
"""The :class:`OceanSnapshot` fields :func:`water_at` implements."""

_FAST_OK: dict[type, bool] = {}


def _fast_ok(snapshot: OceanSnapshot) -> bool:
    cls = type(snapshot)
    ok = _FAST_OK.get(cls)
    if ok is None:
        names = {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) \
            else set()
        # a subclass may override water(), sample() or eta_only(): then only its own
        # methods are right
        ok = (names <= KNOWN_SNAPSHOT_FIELDS
              and all(getattr(cls, m, None) is getattr(OceanSnapshot, m)
                      for m in ("water", "sample", "eta_only")))
        _FAST_OK[cls] = ok
    return ok


def water_at(snapshot: OceanSnapshot, points_m: np.ndarray, t_s: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """Water velocity and surface elevation at points, as ``snapshot.sample`` gives them.

    Args:
        snapshot: the ocean over the current control interval.
        points_m: (M, 3) world positions (m), z up, surface at 0.
        t_s: time (s).

    Returns:
        (vel, eta): vel (M, 3) (m/s, world), eta (M,) (m).
    """
    p = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 3)
    if not _fast_ok(snapshot):
        vel, eta = snapshot.sample(p[:, 0], p[:, 1], p[:, 2], t_s)
        return np.asarray(vel).reshape(-1, 3), np.asarray(eta).reshape(-1)
    if snapshot.has_grid:
        grids = (snapshot.u0, snapshot.v0, snapshot.eta0, snapshot.u1, snapshot.v1,
                 snapshot.eta1)
        grid_x0, grid_y0 = snapshot.grid_origin_m
        grid_dx, grid_dy = snapshot.grid_spacing_m
        t0, t1 = snapshot.grid_t_s
    else:
        grids = (_NO_GRID,) * 6
        grid_x0 = grid_y0 = t0 = 0.0
        grid_dx = grid_dy = t1 = 1.0
    waves = getattr(snapshot, "waves", None)
    if waves is None:
        waves = _NO_WAVES
    vel = np.empty((len(p), 3))
    eta = np.empty(len(p))
    _water_kernel(p, float(t_s), snapshot.current_world,
                  float(snapshot.eta_mean_m), bool(snapshot.has_grid), float(grid_x0),
                  float(grid_y0), float(grid_dx), float(grid_dy), float(t0), float(t1), *grids,
                  snapshot.vortices, float(snapshot.vortex_t_ref_s),
                  float(snapshot.vortex_decay_depth_m), float(snapshot.water_depth_m), waves,
                  vel, eta)
    return vel, eta


_NO_GRID = np.zeros((2, 2))
_NO_WAVES = np.zeros((0, 7))


@numba.njit(cache=True, inline="always")
def _bilinear(a, i, j, w00, w10, w01, w11):  # pragma: no cover - compiled
    return a[j, i] * w00 + a[j, i + 1] * w10 + a[j + 1, i] * w01 + a[j + 1, i + 1] * w11


@numba.njit(cache=True)
def _water_kernel(p, t, current, eta_mean, has_grid, x0, y0, dx, dy, t0, t1, u0, v0, e0, u1,
                  v1, e1, vort, vort_t_ref, decay_depth, h, waves, vel, eta):  # pragma: no cover
    ny, nx = u0.shape
    for n in range(p.shape[0]):
        x, y, z = p[n, 0], p[n, 1], p[n, 2]
        vx, vy, vz = current[0], current[1], current[2]
        e = eta_mean
        if has_grid:
            gx = min(max((x - x0) / dx, 0.0), nx - 1.0)
            gy = min(max((y - y0) / dy, 0.0), ny - 1.0)
            i = min(int(math.floor(gx)), nx - 2)
            j = min(int(math.floor(gy)), ny - 2)
            fx, fy = gx - i, gy - j
            s = min(max((t - t0) / (t1 - t0), 0.0), 1.0)
            w00, w10 = (1 - fx) * (1 - fy), fx * (1 - fy)
            w01, w11 = (1 - fx) * fy, fx * fy
            a_u0 = _bilinear(u0, i, j, w00, w10, w01, w11)
            a_u1 = _bilinear(u1, i, j, w00, w10, w01, w11)
            a_v0 = _bilinear(v0, i, j, w00, w10, w01, w11)
            a_v1 = _bilinear(v1, i, j, w00, w10, w01, w11)
            a_e0 = _bilinear(e0, i, j, w00, w10, w01, w11)
            a_e1 = _bilinear(e1, i, j, w00, w10, w01, w11)
            vx += (1 - s) * a_u0 + s * a_u1
            vy += (1 - s) * a_v0 + s * a_v1
            e += (1 - s) * a_e0 + s * a_e1
            rate = (a_e1 - a_e0) / (t1 - t0) if t0 <= t <= t1 else 0.0
        if vort.shape[0]:
            decay = 1.0 if math.isinf(decay_depth) else math.exp(min(z, 0.0) / decay_depth)
            dt = t - vort_t_ref
            for q in range(vort.shape[0]):
                rx = x - (vort[q, 0] + vort[q, 2] * dt)
                ry = y - (vort[q, 1] + vort[q, 3] * dt)
                d2 = vort[q, 5] * vort[q, 5]
                big_r = rx * rx + ry * ry
                r = big_r / d2
                # g(R) = (1 - exp(-R / delta^2)) / R, its series near the core (as the kernel)
                g = (1.0 - 0.5 * r + r * r / 6.0) / d2 if r < 1e-4 else -math.expm1(-r) / big_r
                k = vort[q, 4] / (2.0 * math.pi) * decay * g
                vx -= k * ry
                vy += k * rx
        if has_grid:
            vz += rate * min(max((z + h) / (h + e), 0.0), 1.0)
        ze = min(z, 0.0)
        for q in range(waves.shape[0]):
            a, kx, ky, om, ph, kk, e2 = (waves[q, 0], waves[q, 1], waves[q, 2], waves[q, 3],
                                         waves[q, 4], waves[q, 5], waves[q, 6])
            th = kx * x + ky * y - om * t + ph
            ct, st = math.cos(th), math.sin(th)
            ep, em = math.exp(kk * ze), math.exp(-kk * (ze + 2.0 * h))
            aoc = a * om * (ep + em) / (1.0 - e2) * ct
            e += a * ct
            vx += aoc * kx / kk
            vy += aoc * ky / kk
            vz += a * om * (ep - em) / (1.0 - e2) * st
        vel[n, 0], vel[n, 1], vel[n, 2] = vx, vy, vz
        eta[n] = e

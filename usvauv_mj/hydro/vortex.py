"""Lamb-Oseen vortex turbulence (paper eq. 24): velocity, vorticity and a drifting vortex field.

A vortex of circulation Gamma (m^2/s) and core radius delta (m) centred at (x0, y0) induces

    V_x = -Gamma (y - y0) / (2 pi r^2) (1 - exp(-r^2 / delta^2)),
    V_y =  Gamma (x - x0) / (2 pi r^2) (1 - exp(-r^2 / delta^2)),
    omega_z = Gamma / (pi delta^2) exp(-r^2 / delta^2),

(Oseen 1912; Lamb, *Hydrodynamics*, 6th ed. 1932, §334a; paper eq. 24). It is divergence-free,
its circulation on a circle of radius r is Gamma (1 - exp(-r^2/delta^2)), and its speed peaks at
r = 1.12091 delta with 0.63817 Gamma / (2 pi delta) (Saffman, *Vortex Dynamics*, 1992, §2.1).

:class:`VortexField` draws several such vortices from the task's ``numpy.random.RandomState``
(position, circulation, sign, core radius, drift) and lets them drift at constant velocity. What
happens when a centre leaves the region is decided at control-step boundaries only (the snapshot
describes each interval by one linear drift):

* ``"reflect"`` (default): the outward drift component is reversed where the centre is outside;
  the centre never jumps, so the velocity field stays continuous in time;
* ``"wrap"``: the centre re-enters from the opposite side (periodic region);
* ``"respawn"``: the vortex is replaced by a fresh draw from the task's random state.

The velocity decays with depth as exp(z / decay_depth_m) (z <= 0, inf = depth-uniform), the
form the native kernel evaluates (``OceanSnapshot.vortex_decay_depth_m``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from usvauv_mj.domain import DOMAIN
from usvauv_mj.validate import INVALID, choice, constrained, positive, validate_fields
from usvauv_mj.validate import check as _check

__all__ = [
    "lamb_oseen_velocity",
    "lamb_oseen_vorticity",
    "VortexConfig",
    "VortexField",
    "VORTEX_BOUNDARY_POLICIES",
    "PEAK_RADIUS_OVER_DELTA",
]

#: r / delta of the speed maximum: the root of exp(s^2) = 1 + 2 s^2.
PEAK_RADIUS_OVER_DELTA = 1.120906422778534

#: What happens to a vortex centre that leaves the region (see the module docstring).
VORTEX_BOUNDARY_POLICIES = ("reflect", "wrap", "respawn")

_MAX_PLACEMENT_TRIES = 1000


def _kernel(rx, ry, delta_m):
    """(1 - exp(-r^2/delta^2)) / r^2, finite (-> 1/delta^2) at the centre."""
    d2 = delta_m * delta_m
    r2 = rx * rx + ry * ry
    small = r2 < 1e-12 * d2
    safe = np.where(small, 1.0, r2)
    return np.where(small, 1.0 / d2, -np.expm1(-r2 / d2) / safe)


def lamb_oseen_velocity(x, y, x0_m, y0_m, gamma_m2_s, delta_m):
    """Velocity of one Lamb-Oseen vortex (paper eq. 24a-b).

    Args:
        x, y: broadcastable arrays of evaluation points (m).
        x0_m, y0_m: vortex centre (m).
        gamma_m2_s: circulation Gamma (m^2/s); positive = counter-clockwise.
        delta_m: core radius delta (m), > 0.

    Returns:
        (vx, vy) arrays (m/s) of the broadcast shape.
    """
    rx = np.asarray(x, dtype=np.float64) - x0_m
    ry = np.asarray(y, dtype=np.float64) - y0_m
    k = gamma_m2_s / (2.0 * math.pi) * _kernel(rx, ry, delta_m)
    return -k * ry, k * rx


def lamb_oseen_vorticity(x, y, x0_m, y0_m, gamma_m2_s, delta_m):
    """Vertical vorticity of one Lamb-Oseen vortex (paper eq. 24c).

    Args:
        x, y: broadcastable arrays of evaluation points (m).
        x0_m, y0_m: vortex centre (m).
        gamma_m2_s: circulation Gamma (m^2/s).
        delta_m: core radius delta (m), > 0.

    Returns:
        omega_z = Gamma / (pi delta^2) exp(-r^2 / delta^2) (1/s).
    """
    rx = np.asarray(x, dtype=np.float64) - x0_m
    ry = np.asarray(y, dtype=np.float64) - y0_m
    return gamma_m2_s / (math.pi * delta_m**2) * np.exp(-(rx * rx + ry * ry) / delta_m**2)


@dataclass(frozen=True)
class VortexConfig:
    """How many vortices, how strong and large, where and how they drift."""

    count: int = constrained(4, ge=0, kinds=(int,), message=INVALID, expected="int >= 0")
    """Number of vortices, >= 0."""
    gamma_min_m2_s: float = 150.0
    """Smallest circulation magnitude ``|Gamma|`` (m^2/s), drawn uniformly up to gamma_max_m2_s."""
    gamma_max_m2_s: float = 250.0
    """Largest circulation magnitude ``|Gamma|`` (m^2/s)."""
    signs: str = choice("random", ("random", "positive", "alternating"), message=INVALID,
                        expected="'random', 'positive' or 'alternating'")
    """Sense of rotation: "random" (+/- with equal odds), "positive" (counter-clockwise),
    "alternating" (+, -, +, ...)."""
    delta_min_m: float = 15.0
    """Smallest core radius delta (m), > 0, drawn uniformly up to delta_max_m."""
    delta_max_m: float = 25.0
    """Largest core radius delta (m)."""
    drift_speed_max_m_s: float = positive(0.2, allow_zero=True, message=INVALID,
                                          expected="finite and >= 0")
    """Largest drift speed of a centre (m/s); speed uniform in [0, max], heading uniform."""
    region_x_m: tuple[float, float] = DOMAIN.area[0]
    """x extent (m) the centres live in."""
    region_y_m: tuple[float, float] = DOMAIN.area[1]
    """y extent (m) the centres live in."""
    margin_m: float = 20.0
    """Centres are placed at least this far inside the region (m), >= 0."""
    min_separation_m: float = positive(0.0, allow_zero=True, message=INVALID,
                                       expected="finite and >= 0")
    """Smallest distance between centres when drawn (m), >= 0 (rejection sampling). Closer
    vortices would merge or pair up; this keeps the initial peaks those of single vortices."""
    boundary: str = choice("reflect", VORTEX_BOUNDARY_POLICIES, message=INVALID,
                           expected=f"one of {VORTEX_BOUNDARY_POLICIES}")
    """What a centre leaving the region does, one of VORTEX_BOUNDARY_POLICIES."""
    decay_depth_m: float = positive(math.inf, message=INVALID, expected="> 0 (inf = uniform)")
    """e-folding depth of the velocity, exp(z / decay_depth_m) (m), > 0; inf = depth-uniform."""

    def __post_init__(self) -> None:
        validate_fields(self)  # the types (gamma_max_m2_s finite), then each field's range
        _check(
            math.isfinite(self.gamma_min_m2_s) and 0 <= self.gamma_min_m2_s <= self.gamma_max_m2_s,
            "gamma_min_m2_s",
            self.gamma_min_m2_s,
            f"finite, in [0, gamma_max_m2_s = {self.gamma_max_m2_s}]",
        )
        _check(
            math.isfinite(self.delta_max_m) and 0 < self.delta_min_m <= self.delta_max_m,
            "delta_min_m",
            self.delta_min_m,
            f"in (0, delta_max_m = {self.delta_max_m}]",
        )
        for name in ("region_x_m", "region_y_m"):
            lo, hi = getattr(self, name)
            _check(math.isfinite(lo) and math.isfinite(hi) and hi > lo, name, (lo, hi), "lo < hi")
        span = min(self.region_x_m[1] - self.region_x_m[0], self.region_y_m[1] - self.region_y_m[0])
        _check(
            math.isfinite(self.margin_m) and 0 <= self.margin_m < span / 2,
            "margin_m",
            self.margin_m,
            f"in [0, {span / 2}) (half the region)",
        )

    @property
    def peak_speed_max_m_s(self) -> float:
        """Largest possible single-vortex peak speed 0.638 Gamma_max / (2 pi delta_min) (m/s)."""
        s = PEAK_RADIUS_OVER_DELTA
        return -math.expm1(-s * s) / s * self.gamma_max_m2_s / (2 * math.pi * self.delta_min_m)


@njit(cache=True)
def _inside_and_unchanged(params, handed, dt, x_lo, y_lo, x_hi, y_hi):  # pragma: no cover
    """Whether ``params`` equals ``handed`` entry for entry (the signs of zeros included) and
    every centre at ``dt`` from ``t_ref_s`` (``x0 + vx dt``, as :meth:`VortexField.centres`)
    lies inside [lo, hi] (none of :meth:`VortexField.advance`'s boundary cases applies)."""
    for k in range(params.shape[0]):
        for j in range(6):
            a, b = params[k, j], handed[k, j]
            if not a == b:  # a NaN counts as a change
                return False
            if a == 0.0 and math.copysign(1.0, a) != math.copysign(1.0, b):
                return False
        cx = params[k, 0] + params[k, 2] * dt
        cy = params[k, 1] + params[k, 3] * dt
        if cx < x_lo or cx > x_hi or cy < y_lo or cy > y_hi:
            return False
    return True


class VortexField:
    """A set of drifting Lamb-Oseen vortices drawn from the task's random state.

    The parameters are kept as an (n, 6) array with columns
    :data:`~usvauv_mj.hydro.ocean.VORTEX_COLUMNS` (x0, y0 at ``t_ref_s``, vx, vy, Gamma, delta),
    exactly what an :class:`~usvauv_mj.hydro.ocean.OceanSnapshot` carries.

    Args:
        config: the vortex population.
    """

    def __init__(self, config: VortexConfig | None = None) -> None:
        self.config = config if config is not None else VortexConfig()
        self.params = np.zeros((self.config.count, 6))
        self.t_ref_s = 0.0
        self._random: np.random.RandomState | None = None
        self._handed: np.ndarray | None = None  # the copy advance() last returned

    def _place(self, random: np.random.RandomState, n: int, others: np.ndarray) -> np.ndarray:
        """n centres inside the region, each >= min_separation_m from the others (m)."""
        cfg = self.config
        (x_lo, x_hi), (y_lo, y_hi), m = cfg.region_x_m, cfg.region_y_m, cfg.margin_m
        placed = [np.asarray(c, dtype=np.float64) for c in others]
        out = np.zeros((n, 2))
        for k in range(n):
            for _ in range(_MAX_PLACEMENT_TRIES):
                cx = random.uniform(x_lo + m, x_hi - m)
                c = np.array([cx, random.uniform(y_lo + m, y_hi - m)])
                if all(np.hypot(*(c - q)) >= cfg.min_separation_m for q in placed):
                    break
            else:
                raise ValueError(
                    f"min_separation_m = {cfg.min_separation_m} m: could not place {n} vortices "
                    f"in the region after {_MAX_PLACEMENT_TRIES} tries each; lower it or count"
                )
            placed.append(c)
            out[k] = c
        return out

    def _draw(
        self,
        random: np.random.RandomState,
        n: int,
        first_index: int = 0,
        others: np.ndarray | None = None,
    ) -> np.ndarray:
        cfg = self.config
        out = np.zeros((n, 6))
        if n == 0:
            return out
        # Draws in a fixed order (positions, drift, circulation, sign, radius): reproducible.
        out[:, 0:2] = self._place(random, n, np.zeros((0, 2)) if others is None else others)
        speed = random.uniform(0.0, cfg.drift_speed_max_m_s, n)
        heading = random.uniform(-math.pi, math.pi, n)
        out[:, 2] = speed * np.cos(heading)
        out[:, 3] = speed * np.sin(heading)
        gamma = random.uniform(cfg.gamma_min_m2_s, cfg.gamma_max_m2_s, n)
        if cfg.signs == "random":
            gamma = gamma * np.where(random.uniform(0.0, 1.0, n) < 0.5, -1.0, 1.0)
        elif cfg.signs == "alternating":
            gamma = gamma * np.where((np.arange(n) + first_index) % 2 == 0, 1.0, -1.0)
        out[:, 4] = gamma
        out[:, 5] = random.uniform(cfg.delta_min_m, cfg.delta_max_m, n)
        return out

    def reset(self, random: np.random.RandomState, t_s: float = 0.0) -> None:
        """Draws a fresh population (and keeps ``random`` for later respawns).

        Args:
            random: the task's random state; every draw goes through it.
            t_s: the time at which the drawn centres apply (s).
        """
        self._random = random
        self.t_ref_s = float(t_s)
        self.params = self._draw(random, self.config.count)
        self._handed = None

    def centres(self, t_s: float) -> np.ndarray:
        """(n, 2) centre positions (m) at time ``t_s`` (linear drift from ``t_ref_s``)."""
        dt = t_s - self.t_ref_s
        return self.params[:, 0:2] + self.params[:, 2:4] * dt

    def _rebase(self, t_s: float) -> None:
        self.params[:, 0:2] = self.centres(t_s)
        self.t_ref_s = float(t_s)

    def advance(self, t_s: float) -> tuple[np.ndarray, float]:
        """Applies the boundary policy at the control-step boundary ``t_s``.

        Args:
            t_s: start of the coming control interval (s).

        Returns:
            (params copy (n, 6), t_ref_s): the vortices for the interval from ``t_s``.
        """
        cfg = self.config
        handed = self._handed
        if (handed is not None and handed.shape == self.params.shape
                and self.params.dtype == np.float64
                and _inside_and_unchanged(self.params, handed, t_s - self.t_ref_s,
                                          cfg.region_x_m[0], cfg.region_y_m[0],
                                          cfg.region_x_m[1], cfg.region_y_m[1])):
            # no centre left the region and nothing changed the parameters since the last
            # call: the same copy again (nobody writes into it), as the code below would
            # return an equal one
            return handed, self.t_ref_s
        if len(self.params):
            c = self.centres(t_s)
            lo = np.array([cfg.region_x_m[0], cfg.region_y_m[0]])
            hi = np.array([cfg.region_x_m[1], cfg.region_y_m[1]])
            out_lo = c < lo
            out_hi = c > hi
            if np.any(out_lo | out_hi):
                self._rebase(t_s)
                p = self.params
                if cfg.boundary == "reflect":
                    vel = p[:, 2:4]
                    vel[:] = np.where(out_lo, np.abs(vel), np.where(out_hi, -np.abs(vel), vel))
                elif cfg.boundary == "wrap":
                    p[:, 0:2] = lo + np.mod(p[:, 0:2] - lo, hi - lo)
                else:
                    gone = np.flatnonzero(np.any(out_lo | out_hi, axis=1))
                    if self._random is None:
                        raise RuntimeError("VortexField.advance before reset(random)")
                    for k in gone:
                        rest = np.delete(p[:, 0:2], k, axis=0)
                        p[k] = self._draw(self._random, 1, first_index=int(k), others=rest)[0]
        self._handed = self.params.copy()
        return self._handed, self.t_ref_s

    def _decay(self, z):
        d = self.config.decay_depth_m
        if math.isinf(d):
            return np.ones_like(np.asarray(z, dtype=np.float64))
        return np.exp(np.minimum(np.asarray(z, dtype=np.float64), 0.0) / d)

    def velocity(self, x, y, z, t_s: float):
        """Summed vortex velocity (m/s) at points and one time, with the depth decay.

        Args:
            x, y, z: broadcastable world coordinates (m), z up (surface 0).
            t_s: time (s) (centres drift linearly from ``t_ref_s``).

        Returns:
            (vx, vy) arrays (m/s) of the broadcast shape.
        """
        x, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (x, y, z)))
        vx = np.zeros(x.shape)
        vy = np.zeros(x.shape)
        for (cx, cy), (_, _, _, _, gam, delta) in zip(self.centres(t_s), self.params, strict=True):
            ux, uy = lamb_oseen_velocity(x, y, cx, cy, gam, delta)
            vx += ux
            vy += uy
        decay = self._decay(z)
        return vx * decay, vy * decay

    def vorticity(self, x, y, z, t_s: float):
        """Summed vertical vorticity (1/s) at points and one time, with the depth decay.

        Args:
            x, y, z: broadcastable world coordinates (m).
            t_s: time (s).

        Returns:
            omega_z array (1/s) of the broadcast shape.
        """
        x, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (x, y, z)))
        w = np.zeros(x.shape)
        for (cx, cy), (_, _, _, _, gam, delta) in zip(self.centres(t_s), self.params, strict=True):
            w += lamb_oseen_vorticity(x, y, cx, cy, gam, delta)
        return w * self._decay(z)

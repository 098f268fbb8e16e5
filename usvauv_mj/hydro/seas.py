"""Sea states: FDM tide/long waves plus Lamb-Oseen vortices as an OceanProvider, and presets.

The parameters of the presets and the reasoning behind them are in the documentation
(``docs/seas.md``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from usvauv_mj.domain import DOMAIN
from usvauv_mj.hydro.fdm import PAPER_TIDE, BoundaryWave, ShallowWater, ShallowWaterConfig
from usvauv_mj.hydro.ocean import (
    OceanProvider,
    OceanSnapshot,
    StillWater,
    checked_vortices,
    checked_waves,
    frame_summary,
)
from usvauv_mj.hydro.vortex import VortexConfig, VortexField
from usvauv_mj.hydro.wind_sea import WindSeaConfig, draw_components
from usvauv_mj.validate import check as _check
from usvauv_mj.validate import validate_fields

__all__ = [
    "SeaConfig",
    "Sea",
    "SeaStatistics",
    "SEA_PRESETS",
    "EXTREME_SEA",
    "TIDE_SEA",
    "AUV_DEPTHS_M",
    "make_sea",
    "sea_statistics",
    "bench_fields",
]

_NO_VORTICES = np.zeros((0, 6))
_NO_VORTICES.flags.writeable = False


def _address(a: np.ndarray) -> int | None:
    """What :meth:`OceanSnapshot.address` gives for the array ``a`` (None: empty)."""
    return a.ctypes.data if len(a) else None

#: Clock mismatch (s) between the caller's t_s and the sea's treated as round-off.
_CLOCK_TOL_S = 1e-6

#: Depths (m, positive down) at which the AUVs work: the preset thresholds are checked there.
AUV_DEPTHS_M = (20.0, 60.0, 100.0)


@dataclass(frozen=True)
class SeaConfig:
    """A sea state: an optional FDM long-wave field, optional vortices and a uniform current."""

    shallow_water: ShallowWaterConfig | None = field(default_factory=ShallowWaterConfig)
    """The tide/long-wave field (depth-uniform currents); None = none (flat surface)."""
    vortex: VortexConfig | None = None
    """The vortex population; None = no vortices."""
    background_current_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Uniform current added everywhere (m/s, world x/y/z)."""
    random_phase_components: tuple[int, ...] = ()
    """Indices into ``shallow_water.forcing`` whose phase is drawn U[0, 2 pi) from the task's
    random state at every reset (after the vortices)."""
    wind_sea: WindSeaConfig | None = None
    """Short-crested linear wind sea (Airy components) on top of the FDM surface; None = none.
    Drawn from the task's random state after the long-wave phases."""

    def __post_init__(self) -> None:
        validate_fields(self)  # the types (background_current_m_s three finite numbers)
        n = 0 if self.shallow_water is None else len(self.shallow_water.forcing)
        for k in self.random_phase_components:
            _check(
                isinstance(k, int) and 0 <= k < n,
                "random_phase_components",
                self.random_phase_components,
                f"indices in [0, {n}) of shallow_water.forcing",
            )


class Sea:
    """An :class:`~usvauv_mj.hydro.ocean.OceanProvider`: FDM field + vortices + uniform current.

    Depth dependence: the FDM currents are depth-uniform (shallow-water theory); the vortex
    velocity is multiplied by exp(z / vortex.decay_depth_m). ``eta`` is the FDM elevation.

    Args:
        config: the sea state.
    """

    def __init__(self, config: SeaConfig | None = None) -> None:
        self.config = config if config is not None else SeaConfig()
        cfg = self.config
        self.water = ShallowWater(cfg.shallow_water) if cfg.shallow_water is not None else None
        self.vortices = VortexField(cfg.vortex) if cfg.vortex is not None else None
        self._current = np.asarray(cfg.background_current_m_s, dtype=np.float64)
        self._decay = cfg.vortex.decay_depth_m if cfg.vortex is not None else math.inf
        self.t_s = 0.0
        self._nodes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._waves = np.zeros((0, 7))
        self._waves_abs_sum = 0.0
        self._nodes_summary: tuple | None = None  # (max |eta|, addresses) of self._nodes
        # the last vortex array checked, and its checked form
        # the last vortex array checked, its checked form and that one's data address
        self._vortices_checked: tuple[np.ndarray, np.ndarray, int | None] | None = None
        self._waves_address: int | None = None
        self.snapshot: OceanSnapshot | None = None
        """The snapshot returned by the last :meth:`advance` (None after a reset)."""

    def reset(self, random: np.random.RandomState, t_s: float = 0.0) -> None:
        """Draws the vortices, then the random wave phases, and sets the clock.

        Args:
            random: the task's random state.
            t_s: start time (s).
        """
        self.t_s = float(t_s)
        if self.vortices is not None:
            self.vortices.reset(random, self.t_s)
        if self.water is not None:
            phases = None
            idx = self.config.random_phase_components
            if idx:
                phases = np.array([w.phase_rad for w in self.water.config.forcing])
                phases[list(idx)] = random.uniform(0.0, 2.0 * math.pi, len(idx))
            self.water.reset(self.t_s, phases_rad=phases)
            self._nodes = self.water.nodes()
            self._nodes_summary = None
        if self.config.wind_sea is not None:
            depth = (self.config.shallow_water.depth_m if self.config.shallow_water is not None
                     else DOMAIN.depth_m)
            self._waves = draw_components(self.config.wind_sea, depth, random)
        else:
            self._waves = np.zeros((0, 7))
        # checked once here (the snapshots of the episode share the array)
        self._waves = checked_waves(self._waves)
        self._waves_abs_sum = float(np.abs(self._waves[:, 0]).sum())
        self._waves_address = _address(self._waves)
        self._nodes_summary = None
        self.snapshot = None

    def advance(self, t_s: float, dt_s: float) -> OceanSnapshot:
        """Advances the fields over [t_s, t_s + dt_s] and returns the snapshot of that interval.

        Args:
            t_s: start of the interval (s): the provider's clock, or later (a gap left by a
                caller that skipped refreshes is integrated first, without a snapshot).
            dt_s: length of the interval (s), > 0 (typically the 1 s control step).

        Returns:
            The :class:`OceanSnapshot` (grids at t_s and t_s + dt_s, vortices, current). Its
            arrays are never written again, so it stays valid after later calls.

        Raises:
            ValueError: ``t_s`` before the provider's clock, or ``dt_s`` <= 0.
        """
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s = {dt_s!r} is invalid: must be finite and > 0")
        gap = t_s - self.t_s
        if gap < -_CLOCK_TOL_S:
            raise ValueError(
                f"advance(t_s = {t_s}) goes back in time: the sea's clock is at {self.t_s} s"
            )
        if gap > _CLOCK_TOL_S and self.water is not None:
            self.water.advance(gap)
            self._nodes = self.water.nodes()
            self._nodes_summary = None
        self.t_s = float(t_s)
        t1 = self.t_s + dt_s
        # the snapshot's arrays are checked here as OceanSnapshot's constructor checks them,
        # each array once: a grid frame when it is made (its max |eta| and addresses kept
        # for the next interval, whose first frame it is), the waves at the reset, the
        # vortex parameters when they change
        grid, eta_max, addresses = None, (), {}
        if self.water is not None:
            u0, v0, eta0 = self._nodes
            if self._nodes_summary is None:
                self._nodes_summary = frame_summary(u0, v0, eta0, ("u0", "v0", "eta0"))
            m0, a0 = self._nodes_summary
            self.water.advance(dt_s)
            u1, v1, eta1 = self.water.nodes()
            m1, a1 = frame_summary(u1, v1, eta1, ("u1", "v1", "eta1"))
            self._nodes = (u1, v1, eta1)
            self._nodes_summary = (m1, a1)
            wc = self.water.config
            grid = dict(grid_origin_m=(0.0, 0.0), grid_spacing_m=(wc.dx_m, wc.dy_m),
                        grid_t_s=(self.t_s, t1), u0=u0, v0=v0, eta0=eta0, u1=u1, v1=v1,
                        eta1=eta1, water_depth_m=wc.depth_m)
            eta_max = (m0, m1)
            addresses = dict(zip(("u0", "v0", "eta0", "u1", "v1", "eta1"), a0 + a1,
                                 strict=True))
        if self.vortices is not None:
            params, t_ref = self.vortices.advance(self.t_s)
            seen = self._vortices_checked
            if seen is None or seen[0] is not params:
                checked = checked_vortices(params)
                seen = self._vortices_checked = (params, checked, _address(checked))
            params, decay = seen[1], self._decay
            addresses["vortices"] = seen[2]
        else:
            params, t_ref, decay = _NO_VORTICES, 0.0, math.inf
            addresses["vortices"] = None
        addresses["waves"] = self._waves_address
        self.snapshot = OceanSnapshot.of_checked_arrays(
            current_world=self._current, vortices=params, vortex_t_ref_s=t_ref,
            vortex_decay_depth_m=decay, waves=self._waves, waves_abs_sum=self._waves_abs_sum,
            grid=grid, grid_eta_abs_max=eta_max, addresses=addresses)
        self.t_s = t1
        return self.snapshot

    def sample_direct(self, x, y, z):
        """Direct evaluation at the clock's time, without the snapshot's node grid.

        The FDM part interpolates the staggered C-grid arrays themselves, with the
        shallow-water vertical velocity w = eta_t (z + h) / (h + eta) (0 at the bed, eta_t at
        the surface) and eta_t = -h div(u, v) from the continuity equation; the vortex part is
        eq. 24 with its depth decay.

        Args:
            x, y, z: broadcastable world coordinates (m), z up.

        Returns:
            (vel, eta): vel (..., 3) (m/s, world), eta (...) (m), like ``OceanSnapshot.sample``.
        """
        x, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (x, y, z)))
        vel = np.zeros(x.shape + (3,))
        vel[...] = self._current
        eta = np.zeros(x.shape)
        if self.water is not None:
            u, v, eta = self.water.sample_direct(x, y)
            vel[..., 0] += u
            vel[..., 1] += v
            h = self.water.config.depth_m
            rate = self.water.eta_rate(x, y)
            vel[..., 2] += rate * np.clip((z + h) / (h + eta), 0.0, 1.0)
        if self.vortices is not None:
            vx, vy = self.vortices.velocity(x, y, z, self.t_s)
            vel[..., 0] += vx
            vel[..., 1] += vy
        if len(self._waves):
            w = OceanSnapshot(waves=self._waves, eta_mean_m=0.0).water(x, y, z, self.t_s)
            vel = vel + w["vel"]
            eta = eta + w["eta"]
        return vel, eta

    def elevation_m(self, x: float, y: float) -> float:
        """Surface elevation (m) at (x, y) at the clock's time."""
        return float(self.sample_direct(x, y, 0.0)[1])

    def sample(self, x, y, z, t_s: float):
        """Water velocity and elevation at points, for analysis and plots.

        Args:
            x, y, z: broadcastable world coordinates (m), z up.
            t_s: a time inside the last advanced interval, or the clock's time (s).

        Returns:
            (vel (..., 3) m/s, eta (...) m).

        Raises:
            ValueError: ``t_s`` outside the last interval (advance the sea there first).
        """
        snap = self.snapshot
        if snap is not None:
            t0, t1 = snap.grid_t_s if snap.has_grid else (self.t_s, self.t_s)
            if snap.has_grid and t0 <= t_s <= t1:
                return snap.sample(x, y, z, t_s)
        if abs(t_s - self.t_s) <= _CLOCK_TOL_S:
            return self.sample_direct(x, y, z)
        raise ValueError(
            f"t_s = {t_s} s is outside the last advanced interval (clock at {self.t_s} s)"
        )


# -- presets -----------------------------------------------------------------------------------
#: The paper's FDM alone: eta = 5 cos(2 pi t / 43200) entering through the west (Flather) side,
#: walls elsewhere. Nearly uniform rise; currents ~1 mm/s.
TIDE_SEA = SeaConfig(shallow_water=ShallowWaterConfig(), vortex=None)

#: Extreme sea (docs/seas.md): the paper's tide + two crossing infragravity long waves through four
#: open sides + four strong Lamb-Oseen vortices decaying slowly with depth.
EXTREME_SEA = SeaConfig(
    shallow_water=ShallowWaterConfig(
        boundary_west="open",
        boundary_east="open",
        boundary_south="open",
        boundary_north="open",
        forcing=(
            PAPER_TIDE,
            BoundaryWave(amplitude_m=0.6, period_s=60.0, travel_deg=30.0),
            BoundaryWave(amplitude_m=0.4, period_s=90.0, travel_deg=120.0),
        ),
    ),
    vortex=VortexConfig(
        count=4,
        gamma_min_m2_s=80.0,
        gamma_max_m2_s=120.0,
        signs="random",
        delta_min_m=15.0,
        delta_max_m=20.0,
        drift_speed_max_m_s=0.1,
        margin_m=20.0,
        min_separation_m=70.0,
        boundary="reflect",
        decay_depth_m=150.0,
    ),
    random_phase_components=(1, 2),
    wind_sea=WindSeaConfig(hs_m=3.0, tp_s=8.0, direction_deg=30.0, spread_deg=30.0,
                           n_components=8),
)

_PRESETS: dict[str, SeaConfig | None] = {"ideal": None, "tide": TIDE_SEA, "extreme": EXTREME_SEA}

#: Names accepted by :func:`make_sea`.
SEA_PRESETS = tuple(_PRESETS)


def _field_names(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def make_sea(name: str, **overrides) -> OceanProvider:
    """Builds a preset sea.

    ``overrides`` may name a field of :class:`SeaConfig`, of :class:`ShallowWaterConfig` or of
    :class:`VortexConfig` (the names are distinct); each goes to its config with
    ``dataclasses.replace`` and is validated there.

    Args:
        name: one of :data:`SEA_PRESETS`.
        **overrides: field values to change.

    Returns:
        ``StillWater()`` for ``"ideal"`` without overrides, else a :class:`Sea`.

    Raises:
        ValueError: unknown preset (the message lists the known ones), an unknown override, or
            one addressed to a part the preset does not have.
    """
    if name not in _PRESETS:
        raise ValueError(f"unknown sea preset {name!r}; known presets: {', '.join(SEA_PRESETS)}")
    cfg = _PRESETS[name]
    if cfg is None:
        if not overrides:
            return StillWater()
        cfg = SeaConfig(shallow_water=None, vortex=None)
    sea_keys, sw_keys, vx_keys = (
        _field_names(SeaConfig),
        _field_names(ShallowWaterConfig),
        _field_names(VortexConfig),
    )
    top, sw, vx = {}, {}, {}
    for key, val in overrides.items():
        if key in sea_keys:
            top[key] = val
        elif key in sw_keys:
            sw[key] = val
        elif key in vx_keys:
            vx[key] = val
        else:
            raise ValueError(
                f"unknown sea override {key!r}; fields: SeaConfig {sorted(sea_keys)}, "
                f"ShallowWaterConfig {sorted(sw_keys)}, VortexConfig {sorted(vx_keys)}"
            )
    cfg = dataclasses.replace(cfg, **top)
    if sw:
        base = cfg.shallow_water if cfg.shallow_water is not None else ShallowWaterConfig()
        cfg = dataclasses.replace(cfg, shallow_water=dataclasses.replace(base, **sw))
    if vx:
        base = cfg.vortex if cfg.vortex is not None else VortexConfig()
        cfg = dataclasses.replace(cfg, vortex=dataclasses.replace(base, **vx))
    return Sea(cfg)


# -- analysis helpers --------------------------------------------------------------------------
@dataclass(frozen=True)
class SeaStatistics:
    """Summary of a sea over a run, on a horizontal grid at the AUV depths."""

    peak_current_m_s: float
    """Largest horizontal current speed at the AUV depths (m/s)."""
    mean_current_m_s: float
    """Mean horizontal current speed over the domain, AUV depths and sample times (m/s)."""
    surface_peak_current_m_s: float
    """Largest horizontal current speed at z = 0 (m/s)."""
    eta_min_m: float
    """Lowest surface elevation (m)."""
    eta_max_m: float
    """Highest surface elevation (m)."""
    eta_spatial_range_m: float
    """Largest max - min of eta across the domain at one instant (m)."""
    max_slope_rad: float
    """Largest surface slope angle ``atan(|grad eta|)`` (rad)."""
    mean_slope_rad: float
    """Mean surface slope angle (rad)."""
    max_eta_rate_m_s: float
    """Largest ``|d eta / dt|`` (m/s): the heave velocity of a floating body."""


def sea_statistics(
    sea: str | OceanProvider,
    duration_s: float = 120.0,
    seed: int = 0,
    depths_m: tuple[float, ...] = AUV_DEPTHS_M,
    n_points: int = 41,
    every_s: float = 5.0,
    dt_s: float = 1.0,
    extent_m: tuple[float, float] = (DOMAIN.x_m, DOMAIN.y_m),
) -> SeaStatistics:
    """Runs a sea for ``duration_s`` and summarises its currents and surface.

    Args:
        sea: a preset name or a provider (it is reset with ``RandomState(seed)``).
        duration_s: simulated time (s).
        seed: random seed.
        depths_m: AUV depths (m, positive down) at which the currents are evaluated.
        n_points: grid points per axis over the domain.
        every_s: sampling interval (s), a multiple of ``dt_s``.
        dt_s: control interval (s).
        extent_m: (Lx, Ly) of the sampled domain (m).

    Returns:
        The :class:`SeaStatistics`.
    """
    provider = make_sea(sea) if isinstance(sea, str) else sea
    provider.reset(np.random.RandomState(seed), 0.0)
    xs = np.linspace(0.0, extent_m[0], n_points)
    ys = np.linspace(0.0, extent_m[1], n_points)
    gx, gy = np.meshgrid(xs, ys)
    depths = np.asarray(depths_m, dtype=np.float64)
    zz = -depths[:, None, None] * np.ones_like(gx)
    xx, yy = gx[None] * np.ones_like(zz), gy[None] * np.ones_like(zz)
    stride = max(1, round(every_s / dt_s))
    speeds, surf, etas, ranges, slopes, rates = [], [], [], [], [], []
    n_steps = round(duration_s / dt_s)
    for k in range(n_steps):
        t0 = k * dt_s
        snap = provider.advance(t0, dt_s)
        if (k + 1) % stride:
            continue
        t1 = t0 + dt_s
        vel, _ = snap.sample(xx, yy, zz, t1)
        speeds.append(np.hypot(vel[..., 0], vel[..., 1]))
        vel0, eta = snap.sample(gx, gy, np.zeros_like(gx), t1)
        surf.append(np.hypot(vel0[..., 0], vel0[..., 1]).max())
        etas.append(eta)
        ranges.append(float(eta.max() - eta.min()))
        ey, ex = np.gradient(eta, ys, xs)
        slopes.append(np.arctan(np.hypot(ex, ey)))
        rates.append(float(np.abs(snap.eta_rate(gx, gy, 0.5 * (t0 + t1))).max()))
    speeds_a = np.asarray(speeds)
    etas_a = np.asarray(etas)
    slopes_a = np.asarray(slopes)
    return SeaStatistics(
        peak_current_m_s=float(speeds_a.max()),
        mean_current_m_s=float(speeds_a.mean()),
        surface_peak_current_m_s=float(max(surf)),
        eta_min_m=float(etas_a.min()),
        eta_max_m=float(etas_a.max()),
        eta_spatial_range_m=float(max(ranges)),
        max_slope_rad=float(slopes_a.max()),
        mean_slope_rad=float(slopes_a.mean()),
        max_eta_rate_m_s=float(max(rates)),
    )


def bench_fields(preset: str = "extreme", control_steps: int = 200, dt_s: float = 1.0) -> float:
    """Median wall time (ms) to advance a preset sea by one control step and build its snapshot.

    The numba kernels are compiled and warmed up first.

    Args:
        preset: one of :data:`SEA_PRESETS`.
        control_steps: number of timed control steps, >= 1.
        dt_s: control interval (s).

    Returns:
        Median milliseconds per control step.
    """
    if control_steps < 1:
        raise ValueError(f"control_steps = {control_steps} is invalid: must be >= 1")
    sea = make_sea(preset)
    sea.reset(np.random.RandomState(0), 0.0)
    t = 0.0
    for _ in range(10):
        sea.advance(t, dt_s)
        t += dt_s
    times = np.empty(control_steps)
    for k in range(control_steps):
        t_start = time.perf_counter()
        sea.advance(t, dt_s)
        times[k] = time.perf_counter() - t_start
        t += dt_s
    return float(np.median(times) * 1e3)

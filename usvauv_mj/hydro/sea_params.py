"""The sea as parameters: the knobs a researcher turns, their physical ranges, and domain
randomisation of them per episode.

A preset (``hydro.seas``) is a full :class:`~usvauv_mj.hydro.seas.SeaConfig`: FDM long waves,
vortices, a wind sea, a uniform current. :class:`SeaParameters` names the quantities one sets
in an experiment (significant wave height, tide, current, vortex count and strength) and
changes only those in the preset; :class:`SeaRandomization` draws some of them afresh at each
episode from ranges. Both are reached through ``TaskConfig(sea_overrides=..., sea_ranges=...)``
(so through ``suite.load(..., task_kwargs=...)`` and ``gymnasium.make(..., **kwargs)``).

Every parameter has a range (:data:`SEA_PARAMETER_RANGES`) with the reason for its bounds, and
two joint limits are checked on the resolved sea: the wind sea's steepness and the vortices'
peak speed. A part the preset lacks (a wind sea in ``tide``, vortices in ``ideal``) is taken
from the ``extreme`` preset and then changed; long waves cannot be added to a preset without
them (their open boundaries are the preset's choice: use ``extreme`` or a ``SeaConfig``).

Per-episode draws (:meth:`SeaRandomization.draw`) come from the task's random state at reset,
*before* every other draw of the episode, one per ranged parameter in the order of
:data:`SEA_PARAMETERS`: ``random.uniform(lo, hi)`` for a real parameter,
``random.randint(lo, hi + 1)`` for ``vortex_count``. Without ranges nothing is drawn, so the
episodes of a preset are those it always had.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from usvauv_mj.hydro.fdm import ShallowWaterConfig
from usvauv_mj.hydro.ocean import OceanProvider, StillWater
from usvauv_mj.hydro.seas import _PRESETS, EXTREME_SEA, SEA_PRESETS, Sea, SeaConfig, make_sea
from usvauv_mj.validate import check as _check

__all__ = [
    "ParameterRange",
    "SEA_PARAMETER_RANGES",
    "SEA_PARAMETERS",
    "SeaParameters",
    "SeaRandomization",
    "MAX_WAVE_STEEPNESS",
    "MAX_CURRENT_M_S",
    "max_wave_steepness",
    "resolve_sea_config",
    "preset_config",
    "build_sea",
]

#: Largest horizontal current (m/s) a parameter may set, uniform or a vortex's peak: the
#: fastest open-ocean currents, the Gulf Stream's core, run at about 2-2.5 m/s (Stommel 1965,
#: *The Gulf Stream*, ch. 1), 2.5x a BlueROV2's ~1 m/s top speed; beyond it no vehicle here
#: makes headway and the task is meaningless.
MAX_CURRENT_M_S = 2.5

#: Limiting significant steepness S_p = 2 pi Hs / (g Tp^2) of a wind sea: 1/15 for Tp <= 8 s,
#: 1/25 for Tp >= 15 s, linear in between (DNV-RP-C205 (2010) §3.5.5.4). Steeper seas break;
#: linear (Airy) theory, which ``wind_sea.py`` uses, does not hold there.
MAX_WAVE_STEEPNESS = ((8.0, 1.0 / 15.0), (15.0, 1.0 / 25.0))


def max_wave_steepness(tp_s: float) -> float:
    """The limiting significant steepness S_p (-) at peak period ``tp_s`` (s)
    (:data:`MAX_WAVE_STEEPNESS`)."""
    (t0, s0), (t1, s1) = MAX_WAVE_STEEPNESS
    if tp_s <= t0:
        return s0
    if tp_s >= t1:
        return s1
    return s0 + (s1 - s0) * (tp_s - t0) / (t1 - t0)


@dataclass(frozen=True)
class ParameterRange:
    """The allowed values of one sea parameter and why."""

    lo: float
    """Smallest value (unit below)."""
    hi: float
    """Largest value."""
    unit: str
    """SI unit (``deg`` for directions, ``-`` for a count)."""
    reason: str
    """Where the bounds come from."""
    integer: bool = False
    """An integer parameter (drawn with ``randint``)."""


#: Every parameter of :class:`SeaParameters`, its range and the reason for it.
SEA_PARAMETER_RANGES: dict[str, ParameterRange] = {
    "hs_m": ParameterRange(
        0.0, 14.0, "m",
        "Douglas sea scale / WMO code 3700: 0 = calm (glassy) to 9 = phenomenal, Hs > 14 m; "
        "jointly, Hs <= S_p g Tp^2 / (2 pi) (steepness limit, DNV-RP-C205 §3.5.5.4)"),
    "tp_s": ParameterRange(
        2.0, 25.0, "s",
        "wind sea (~2 s) to long swell (~25 s) (WMO Guide to Wave Analysis and Forecasting, "
        "WMO-No. 702, ch. 1); the spectrum's components span 0.7-2.5 omega_p"),
    "wave_direction_deg": ParameterRange(
        -360.0, 360.0, "deg", "direction the waves travel toward, counter-clockwise from +x"),
    "wave_spread_deg": ParameterRange(
        0.0, 90.0, "deg", "half-width of the uniform directional spread: 0 = long-crested"),
    "tide_amplitude_m": ParameterRange(
        0.0, 8.0, "m",
        "the largest tidal range on Earth, ~16 m in the Bay of Fundy, is an 8 m amplitude; "
        "A / h <= 0.07 at h = 120 m keeps the linearised eq. 23 valid (paper: 5 m)"),
    "tide_period_s": ParameterRange(
        21600.0, 93600.0, "s",
        "the tidal constituents from the quarter-diurnal M4 (6.2 h) to the diurnal O1 "
        "(25.8 h); a level component needs T >> L / sqrt(g h) = 6 s (fdm.BoundaryWave)"),
    "long_wave_amplitude_m": ParameterRange(
        0.0, 2.0, "m",
        "storm infragravity waves reach ~1-2 m at the coast, cm to dm at 120 m depth "
        "(Bertin et al. 2018); A / h <= 0.017 keeps eq. 23 linear (extreme: 0.6 m)"),
    "long_wave_period_s": ParameterRange(
        40.0, 300.0, "s",
        "the infragravity band, 25-250 s (Bertin et al. 2018), from where eq. 23's "
        "non-dispersive speed sqrt(g h) is within 5 % of linear dispersion at h = 120 m "
        "(T >= 40 s, kh <= 0.57) (extreme: 60 s)"),
    "current_speed_m_s": ParameterRange(
        0.0, MAX_CURRENT_M_S, "m/s",
        "uniform current: up to the Gulf Stream's core speed (MAX_CURRENT_M_S)"),
    "current_direction_deg": ParameterRange(
        -360.0, 360.0, "deg", "direction the current flows toward, counter-clockwise from +x"),
    "vortex_count": ParameterRange(
        0, 8, "-",
        "centres are drawn >= min_separation apart in the 160 m x 160 m inner square; up to 8 "
        "eddies 15-25 m in radius fit it apart (extreme: 4)", integer=True),
    "vortex_circulation_m2_s": ParameterRange(
        0.0, 500.0, "m^2/s",
        "mean |Gamma|; jointly, the peak speed 0.638 Gamma_max / (2 pi delta_min) <= "
        "MAX_CURRENT_M_S (Lamb-Oseen, Saffman 1992 §2.1) (extreme: 100 m^2/s)"),
    "vortex_core_radius_m": ParameterRange(
        2.0, 100.0, "m",
        "mean core radius delta: from the USV's length (2 m; smaller eddies are turbulence "
        "at the vehicles' scale, which their drag model covers) to half the 200 m site "
        "(extreme: 17.5 m)"),
}

#: The parameters in their canonical order (also the order of the per-episode draws).
SEA_PARAMETERS = tuple(SEA_PARAMETER_RANGES)


def _check_param(name: str, value, what: str | None = None):
    """``value`` checked against ``SEA_PARAMETER_RANGES[name]``; returns it as int/float."""
    r = SEA_PARAMETER_RANGES[name]
    label = what or name
    if r.integer:
        ok = (not isinstance(value, bool) and isinstance(value, int | float)
              and float(value).is_integer() and r.lo <= value <= r.hi)
        _check(ok, label, value, f"an integer in {int(r.lo)}..{int(r.hi)} ({r.reason})")
        return int(value)
    ok = (not isinstance(value, bool) and isinstance(value, int | float)
          and math.isfinite(value) and r.lo <= value <= r.hi)
    _check(ok, label, value, f"a finite number in [{r.lo:g}, {r.hi:g}] {r.unit} ({r.reason})")
    return float(value)


@dataclass(frozen=True)
class SeaParameters:
    """Sea quantities to set over a preset; ``None`` keeps the preset's value.

    Ranges and their reasons: :data:`SEA_PARAMETER_RANGES`. How each maps onto the preset's
    :class:`~usvauv_mj.hydro.seas.SeaConfig`: :func:`resolve_sea_config`.
    """

    hs_m: float | None = None
    """Significant wave height Hs of the wind sea (m) (extreme: 3 m, sea state 5)."""
    tp_s: float | None = None
    """Peak period Tp of the wind sea (s) (extreme: 8 s)."""
    wave_direction_deg: float | None = None
    """Mean direction the wind sea travels toward (deg, counter-clockwise from +x)."""
    wave_spread_deg: float | None = None
    """Half-width of the wind sea's directional spread (deg)."""
    tide_amplitude_m: float | None = None
    """Amplitude of the tide, the FDM's level forcing (m) (paper Table II: 5 m)."""
    tide_period_s: float | None = None
    """Period of the tide (s) (paper Table II: 43 200 s)."""
    long_wave_amplitude_m: float | None = None
    """Amplitude of the largest progressive FDM long wave (m); the preset's others keep their
    ratio to it (extreme: 0.6 m and 0.4 m)."""
    long_wave_period_s: float | None = None
    """Period of that long wave (s); the others keep their ratio (extreme: 60 s and 90 s)."""
    current_speed_m_s: float | None = None
    """Speed of the uniform current (m/s) (presets: 0)."""
    current_direction_deg: float | None = None
    """Direction the uniform current flows toward (deg, counter-clockwise from +x); with no
    speed set it turns the preset's current (0 in every preset)."""
    vortex_count: int | None = None
    """Number of Lamb-Oseen vortices (extreme: 4)."""
    vortex_circulation_m2_s: float | None = None
    """Mean circulation magnitude ``|Gamma|`` (m^2/s); each vortex's is drawn from the preset's
    spread scaled to this mean (extreme: U[80, 120], mean 100)."""
    vortex_core_radius_m: float | None = None
    """Mean core radius delta (m), the preset's spread scaled likewise (extreme: U[15, 20])."""

    def __post_init__(self) -> None:
        for name in SEA_PARAMETERS:
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _check_param(name, v))

    @classmethod
    def from_dict(cls, values: dict, name: str = "sea_overrides") -> SeaParameters:
        """``SeaParameters(**values)`` with an unknown key named in the error.

        Raises:
            ValueError: not a dict, an unknown key, or a value out of its range.
        """
        if not isinstance(values, dict):
            raise ValueError(f"{name} = {values!r} is invalid: must be a dict of sea "
                             f"parameters among {', '.join(SEA_PARAMETERS)}")
        unknown = sorted(str(k) for k in values if k not in SEA_PARAMETER_RANGES)
        if unknown:
            raise ValueError(f"{name}: unknown sea parameter(s) {', '.join(unknown)}; known: "
                             f"{', '.join(SEA_PARAMETERS)}")
        return cls(**values)

    def as_dict(self) -> dict:
        """The parameters that are set (name -> value)."""
        return {k: getattr(self, k) for k in SEA_PARAMETERS if getattr(self, k) is not None}

    def __bool__(self) -> bool:
        return bool(self.as_dict())

    def merged(self, other: SeaParameters) -> SeaParameters:
        """These parameters with ``other``'s set ones on top."""
        return dataclasses.replace(self, **other.as_dict())


@dataclass(frozen=True)
class SeaRandomization:
    """Per-episode domain randomisation: parameters drawn uniformly from ranges at reset.

    Build it from a dict ``{name: (lo, hi)}`` (:meth:`from_dict`, which ``TaskConfig`` calls).
    The draw order is that of :data:`SEA_PARAMETERS` whatever the dict's order (module
    docstring), so the same seed gives the same seas.
    """

    ranges: tuple[tuple[str, float, float], ...] = ()
    """``(name, lo, hi)`` per randomised parameter, in :data:`SEA_PARAMETERS` order."""

    def __post_init__(self) -> None:
        if not isinstance(self.ranges, tuple):
            raise ValueError(f"ranges = {self.ranges!r} is invalid: must be a tuple of "
                             "(name, lo, hi)")
        order, out = [], []
        for item in self.ranges:
            _check(isinstance(item, tuple) and len(item) == 3
                   and item[0] in SEA_PARAMETER_RANGES, "sea_ranges", item,
                   f"(name, lo, hi) with name among {', '.join(SEA_PARAMETERS)}")
            name, lo, hi = item
            lo = _check_param(name, lo, f"sea_ranges[{name!r}] low end")
            hi = _check_param(name, hi, f"sea_ranges[{name!r}] high end")
            _check(lo <= hi, f"sea_ranges[{name!r}]", (lo, hi), "(lo, hi) with lo <= hi")
            order.append(SEA_PARAMETERS.index(name))
            out.append((name, lo, hi))
        _check(len(set(order)) == len(order), "sea_ranges", self.ranges,
               "each parameter at most once")
        object.__setattr__(self, "ranges", tuple(out[i] for i in sorted(range(len(out)),
                                                                        key=order.__getitem__)))

    @classmethod
    def from_dict(cls, ranges: dict, name: str = "sea_ranges") -> SeaRandomization:
        """From ``{parameter: (lo, hi)}``.

        Raises:
            ValueError: not a dict, an unknown parameter, a range that is not two values,
                an end outside the parameter's range, or lo > hi.
        """
        if not isinstance(ranges, dict):
            raise ValueError(f"{name} = {ranges!r} is invalid: must be a dict "
                             "{parameter: (lo, hi)}")
        unknown = sorted(str(k) for k in ranges if k not in SEA_PARAMETER_RANGES)
        if unknown:
            raise ValueError(f"{name}: unknown sea parameter(s) {', '.join(unknown)}; known: "
                             f"{', '.join(SEA_PARAMETERS)}")
        items = []
        for key, r in ranges.items():
            _check(isinstance(r, tuple | list) and len(r) == 2, f"{name}[{key!r}]", r,
                   "a (lo, hi) pair")
            items.append((key, r[0], r[1]))
        return cls(tuple(items))

    @property
    def names(self) -> tuple[str, ...]:
        """The randomised parameters, in draw order."""
        return tuple(n for n, _, _ in self.ranges)

    def __bool__(self) -> bool:
        return bool(self.ranges)

    def draw(self, random) -> SeaParameters:
        """One draw per range, in order (module docstring).

        Args:
            random: the task's ``numpy.random.RandomState``.

        Returns:
            The drawn :class:`SeaParameters` (only the ranged ones set).
        """
        out = {}
        for name, lo, hi in self.ranges:
            if SEA_PARAMETER_RANGES[name].integer:
                out[name] = int(random.randint(int(lo), int(hi) + 1))
            else:
                out[name] = float(random.uniform(lo, hi))
        return SeaParameters(**out)

    def corners(self) -> tuple[SeaParameters, ...]:
        """The draws that bound the joint limits: every range at its low end, at its high
        end, and the worst case of the steepness and peak-speed limits (Hs, Gamma and the
        count high; Tp and delta low). Checking these checks every possible draw, since the
        steepness grows with Hs and falls with Tp and the peak speed grows with Gamma and
        falls with delta."""
        lows = {n: lo for n, lo, _ in self.ranges}
        highs = {n: hi for n, _, hi in self.ranges}
        worst = dict(highs)
        for n in ("tp_s", "vortex_core_radius_m"):
            if n in lows:
                worst[n] = lows[n]
        return SeaParameters(**lows), SeaParameters(**highs), SeaParameters(**worst)


def _scaled(values: list[float], target: float, ref: int) -> list[float]:
    """``values`` scaled so that ``values[ref]`` becomes ``target`` (all = target if 0)."""
    if values[ref] == 0.0:
        return [target] * len(values)
    return [v * target / values[ref] for v in values]


def resolve_sea_config(base: SeaConfig | None, params: SeaParameters) -> SeaConfig | None:
    """``base`` (a preset's config; None = still water) with ``params`` applied.

    * wind sea (``hs_m``, ``tp_s``, ``wave_direction_deg``, ``wave_spread_deg``): the base's
      :class:`~usvauv_mj.hydro.wind_sea.WindSeaConfig` (or ``extreme``'s) with these fields;
      then ``Hs <= S_p(Tp) g Tp^2 / (2 pi)`` (:func:`max_wave_steepness`);
    * tide: the level components (``travel_deg=None``) of the FDM forcing, the largest set to
      the amplitude and period, others scaled by the same factors; a base without an FDM gets
      the paper's (``ShallowWaterConfig()``: the tide through the west side, walls elsewhere);
    * long waves: the progressive components likewise (the base must have some), each
      period then >= the range's low end;
    * current: ``background_current_m_s`` = speed (cos, sin)(direction), its vertical part
      kept;
    * vortices: the base's :class:`~usvauv_mj.hydro.vortex.VortexConfig` (or ``extreme``'s)
      with the count and the circulation and radius ranges scaled to the given means; with
      more vortices than the base has, the separation at draw is lowered to
      ``min(base, 0.75 W / sqrt(count))`` (W the side of the square the centres are drawn in)
      so that the rejection sampling succeeds; then the peak speed <= ``MAX_CURRENT_M_S``.

    Args:
        base: the preset's configuration, or None (``ideal``).
        params: the parameters to set.

    Returns:
        ``base`` itself when nothing is set, else the new configuration.

    Raises:
        ValueError: a joint limit exceeded, or long waves asked of a base without them
            (the message names the parameter, its value and the limit).
    """
    if not params:
        return base
    cfg = base if base is not None else SeaConfig(shallow_water=None, vortex=None)
    cfg = _with_wind_sea(cfg, params)
    cfg = _with_fdm_forcing(cfg, params)
    cfg = _with_background_current(cfg, params)
    return _with_vortices(cfg, params)


def _with_wind_sea(cfg: SeaConfig, p: SeaParameters) -> SeaConfig:
    """``cfg`` with the wind-sea parameters of ``p`` set (:func:`resolve_sea_config`).

    Raises:
        ValueError: Hs above the breaking steepness at Tp.
    """
    wave = {k: v for k, v in (("hs_m", p.hs_m), ("tp_s", p.tp_s),
                              ("direction_deg", p.wave_direction_deg),
                              ("spread_deg", p.wave_spread_deg)) if v is not None}
    if not wave:
        return cfg
    ws = dataclasses.replace(cfg.wind_sea or EXTREME_SEA.wind_sea, **wave)
    s_max = max_wave_steepness(ws.tp_s)
    hs_max = s_max * ws.gravity_m_s2 * ws.tp_s**2 / (2.0 * math.pi)
    _check(ws.hs_m <= hs_max + 1e-12, "hs_m", ws.hs_m,
           f"<= {hs_max:.3g} m at tp_s = {ws.tp_s:g} s (steepness 2 pi Hs / (g Tp^2) <= "
           f"{s_max:.3g}: steeper seas break, DNV-RP-C205 §3.5.5.4)")
    return dataclasses.replace(cfg, wind_sea=ws)


def _with_fdm_forcing(cfg: SeaConfig, p: SeaParameters) -> SeaConfig:
    """``cfg`` with the tide and long-wave parameters of ``p`` set on its FDM forcing (the
    paper's FDM when it has none; :func:`resolve_sea_config`).

    Raises:
        ValueError: a kind of component the forcing lacks, or a period below its range.
    """
    tide = p.tide_amplitude_m is not None or p.tide_period_s is not None
    long = p.long_wave_amplitude_m is not None or p.long_wave_period_s is not None
    if not (tide or long):
        return cfg
    sw = cfg.shallow_water if cfg.shallow_water is not None else ShallowWaterConfig()
    forcing = list(sw.forcing)
    for kind, amp, per in (("tide", p.tide_amplitude_m, p.tide_period_s),
                           ("long_wave", p.long_wave_amplitude_m, p.long_wave_period_s)):
        if amp is not None or per is not None:
            _scale_forcing(forcing, kind, amp, per)
    return dataclasses.replace(cfg, shallow_water=dataclasses.replace(
        sw, forcing=tuple(forcing)))


def _scale_forcing(forcing: list, kind: str, amp: float | None, per: float | None) -> None:
    """Sets, in place, the largest ``kind`` (``tide``: level, ``long_wave``: progressive)
    component of ``forcing`` to amplitude ``amp`` and period ``per`` (None: kept), the others
    of that kind scaled by the same factors.

    Raises:
        ValueError: no component of that kind, or a scaled period below the range's low end.
    """
    idx = [i for i, w in enumerate(forcing) if (w.travel_deg is None) == (kind == "tide")]
    if not idx:
        what = "level (tide)" if kind == "tide" else "progressive long-wave"
        name = f"{kind}_amplitude_m" if amp is not None else f"{kind}_period_s"
        raise ValueError(
            f"{name} = {amp if amp is not None else per!r} is invalid: this sea's FDM "
            f"forcing has no {what} component to set (use sea='extreme' or a SeaConfig)")
    ref = max(range(len(idx)), key=lambda j: forcing[idx[j]].amplitude_m)
    amps = [forcing[i].amplitude_m for i in idx]
    pers = [forcing[i].period_s for i in idx]
    if amp is not None:
        amps = _scaled(amps, amp, ref)
    if per is not None:
        pers = _scaled(pers, per, ref)
        lo = SEA_PARAMETER_RANGES[f"{kind}_period_s"].lo
        _check(min(pers) >= lo - 1e-9, f"{kind}_period_s", per,
               f"such that every {kind} component's period stays >= {lo:g} s (the "
               f"others keep their ratio to the largest: {[round(x, 3) for x in pers]})")
    for i, a, t in zip(idx, amps, pers, strict=True):
        forcing[i] = dataclasses.replace(forcing[i], amplitude_m=a, period_s=t)


def _with_background_current(cfg: SeaConfig, p: SeaParameters) -> SeaConfig:
    """``cfg`` with the current's speed and direction of ``p`` set (the vertical part kept)."""
    if p.current_speed_m_s is None and p.current_direction_deg is None:
        return cfg
    cx, cy, cz = cfg.background_current_m_s
    speed = math.hypot(cx, cy) if p.current_speed_m_s is None else p.current_speed_m_s
    heading = (math.degrees(math.atan2(cy, cx)) if p.current_direction_deg is None
               else p.current_direction_deg)
    rad = math.radians(heading)
    return dataclasses.replace(cfg, background_current_m_s=(
        speed * math.cos(rad), speed * math.sin(rad), float(cz)))


def _with_vortices(cfg: SeaConfig, p: SeaParameters) -> SeaConfig:
    """``cfg`` with the vortex count, circulation and core radius of ``p`` set
    (:func:`resolve_sea_config`).

    Raises:
        ValueError: a peak speed above ``MAX_CURRENT_M_S``.
    """
    vort = {k: v for k, v in (("count", p.vortex_count),
                              ("gamma", p.vortex_circulation_m2_s),
                              ("delta", p.vortex_core_radius_m)) if v is not None}
    if not vort:
        return cfg
    base_v = cfg.vortex if cfg.vortex is not None else EXTREME_SEA.vortex
    kw = {}
    if "count" in vort:
        n = vort["count"]
        kw["count"] = n
        if n > base_v.count:
            width = min(base_v.region_x_m[1] - base_v.region_x_m[0],
                        base_v.region_y_m[1] - base_v.region_y_m[0]) - 2 * base_v.margin_m
            kw["min_separation_m"] = min(base_v.min_separation_m, 0.75 * width / math.sqrt(n))
    for key, lo_name, hi_name in (("gamma", "gamma_min_m2_s", "gamma_max_m2_s"),
                                  ("delta", "delta_min_m", "delta_max_m")):
        if key in vort:
            lo, hi = getattr(base_v, lo_name), getattr(base_v, hi_name)
            mean = 0.5 * (lo + hi)
            lo, hi = ((vort[key], vort[key]) if mean == 0.0
                      else (lo * vort[key] / mean, hi * vort[key] / mean))
            kw[lo_name], kw[hi_name] = lo, hi
    vc = dataclasses.replace(base_v, **kw)
    peak = vc.peak_speed_max_m_s
    if peak > MAX_CURRENT_M_S + 1e-12:
        name = "vortex_circulation_m2_s" if "gamma" in vort else "vortex_core_radius_m"
        raise ValueError(
            f"{name} = {vort.get('gamma', vort.get('delta'))!r} is invalid: the vortices' "
            f"peak speed 0.638 Gamma_max / (2 pi delta_min) = {peak:.3g} m/s (Gamma_max = "
            f"{vc.gamma_max_m2_s:.4g} m^2/s, delta_min = {vc.delta_min_m:.4g} m) must be "
            f"<= {MAX_CURRENT_M_S} m/s (MAX_CURRENT_M_S)")
    return dataclasses.replace(cfg, vortex=vc)


def preset_config(sea: str | SeaConfig) -> SeaConfig | None:
    """The configuration of a preset name (None for ``ideal``), or ``sea`` itself.

    Raises:
        ValueError: an unknown preset name.
    """
    if isinstance(sea, SeaConfig):
        return sea
    if sea not in _PRESETS:
        raise ValueError(f"unknown sea {sea!r}; known presets: {', '.join(SEA_PRESETS)}")
    return _PRESETS[sea]


def build_sea(sea: str | SeaConfig, params: SeaParameters | None = None) -> OceanProvider:
    """The provider of a preset (or a config) with ``params`` applied.

    Without parameters a preset name gives exactly ``make_sea(name)`` (the presets' episodes
    are unchanged); a :class:`SeaConfig` gives ``Sea(config)``.

    Args:
        sea: a preset name (:data:`~usvauv_mj.hydro.seas.SEA_PRESETS`) or a ``SeaConfig``.
        params: parameters to set (:func:`resolve_sea_config`); None = none.

    Raises:
        ValueError: an unknown preset, or a parameter the sea cannot take.
    """
    if not params:
        return make_sea(sea) if isinstance(sea, str) else Sea(sea)
    cfg = resolve_sea_config(preset_config(sea), params)
    return StillWater() if cfg is None else Sea(cfg)


"""Vectorised PID with explicit state, derivative on measurement and conditional anti-windup.

One :func:`pid_step` call runs any number of independent channels at once (arrays of shape,
e.g., (n_vehicles, n_axes)); gains broadcast against them. The controller is a pure function:
it takes a :class:`PidState` and returns the next one.

Control law for error ``e = r - y`` (wrapped to (-pi, pi] on the channels that
:attr:`PidGains.angular` marks as angles)::

    u = clip(kp e + ki I - kd dy/dt, output_min, output_max),   I = integral of e dt

* Derivative on measurement: the D term uses ``-dy/dt`` instead of ``de/dt``, so a setpoint
  step causes no derivative kick (Astrom & Murray 2008, Feedback Systems, Sec. 10.5). Pass
  the measured rate (gyro yaw rate, heave velocity) as ``measurement_rate``; otherwise it is
  the backward difference of ``y`` (zero on the first step).
* Anti-windup by conditional integration ("clamping", Astrom & Murray 2008, Sec. 10.4): the
  integrator holds its value on a step where integrating would push a saturated output
  further into saturation, i.e. where (a) the unclipped output exceeds ``[output_min,
  output_max]`` in the direction of ``e``, or (b) the thrust allocation of the previous step
  had to scale the commands down (``actuator_scale < 1``) and ``e`` has the sign of ``u``. (b)
  is how the direction-preserving allocator's scale factor reaches the loops. In addition,
  ``|ki I|`` is clipped to ``integral_limit``.

Cost: ~10-15 us per call for a (n_vehicles, 6) bank on a 2-core development machine,
nearly independent of the number of channels, so stack all vehicles' channels into one bank.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = [
    "wrap_angle",
    "heading_error",
    "PidGains",
    "PidState",
    "pid_init",
    "pid_step",
]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
# 0-d array constants: a ufunc with a 0-d array operand is ~30 % faster than with a Python
# float on small arrays (no scalar conversion), and pid_step is a chain of such ufuncs.
_PI_0D = np.array(_PI)
_INV_TWO_PI_0D = np.array(1.0 / _TWO_PI)
_ZERO_0D = np.array(0.0)
_ONE_0D = np.array(1.0)


_FEW = 8


def _wrap_float(x: float) -> float:
    """:func:`wrap_angle` of one finite float (or NaN): the same operations."""
    r = math.fmod(x, _TWO_PI)
    if r > _PI:
        r -= _TWO_PI
    if r <= -_PI:
        r += _TWO_PI
    return r


def wrap_angle(angle_rad):
    """Wraps angles to the half-open interval (-pi, pi].

    +pi stays +pi and -pi maps to +pi; every other angle ``a`` maps to the unique
    ``a - 2 pi k`` in (-pi, pi).

    Args:
        angle_rad: angle(s) (rad), scalar or array.

    Returns:
        Wrapped angle(s) (rad): a float for a scalar input, else an array of the same shape.
    """
    a = np.asarray(angle_rad, dtype=np.float64)
    if a.ndim == 1 and a.size <= _FEW:
        # a few angles (an autopilot's N headings): the same operations on Python floats,
        # without seven ufunc calls (math.fmod is C's fmod, as np.fmod is); it refuses an
        # infinity, which the ufuncs below turn into NaN
        try:
            return np.array([_wrap_float(x) for x in a.tolist()])
        except ValueError:
            pass
    # fmod is exact, and so are the shifts by 2 pi below (Sterbenz): the result differs from
    # the input by a whole number of (float) turns, and angles already inside are unchanged.
    r = np.fmod(a, _TWO_PI)
    r = np.where(r > _PI, r - _TWO_PI, r)
    r = np.where(r <= -_PI, r + _TWO_PI, r)
    return float(r) if r.ndim == 0 else r


def _wrap_fast(a, turn):
    """``a + turn floor((pi - a) / (2 pi))``: :func:`wrap_angle` where ``turn = 2 pi``.

    Identity where ``turn = 0``. The result lies in (-pi, pi] and is exact at +-pi; it may
    differ from :func:`wrap_angle` by a whole turn only within round-off of +-pi, which no
    controller can tell apart. Four ufunc calls instead of seven.
    """
    return a + turn * np.floor((_PI_0D - a) * _INV_TWO_PI_0D)


def heading_error(psi_ref_rad, psi_rad):
    """Heading error ``wrap_angle(psi_ref - psi)`` (rad) in (-pi, pi]: the shorter turn.

    Positive means turn in the positive yaw sense (to port, counter-clockwise seen from above,
    in the FLU/ENU frames of this project).
    """
    return wrap_angle(np.subtract(psi_ref_rad, psi_rad))


def _as_param(name: str, value) -> np.ndarray:
    a = np.array(value, dtype=np.float64)
    if np.any(np.isnan(a)):
        raise ValueError(f"{name} must not be NaN, got {value!r}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class PidGains:
    """Gains and limits of a bank of PID channels; every field broadcasts to the channels.

    Attributes:
        kp: proportional gain (output units per error unit), >= 0, finite.
        ki: integral gain (output units per error unit per s), >= 0, finite.
        kd: derivative gain (output units per error unit per 1/s), >= 0, finite.
        output_min: lower output clamp (output units); -inf = none.
        output_max: upper output clamp (output units), > output_min; +inf = none.
        integral_limit: bound on ``|ki * integral|`` (output units), >= 0; inf = none.
        anti_windup: conditional integration on saturation (True) or plain integration
            (False, only for comparison).
        angular: which channels are angles (rad): their error ``r - y`` and the finite
            difference of ``y`` are wrapped to (-pi, pi]. ``True`` = all, ``False`` = none, or
            a boolean mask broadcastable to the channels, e.g. ``[False] * 5 + [True]`` for
            yaw in a (n_vehicles, 6) bank.
    """

    kp: float | np.ndarray = 0.0
    ki: float | np.ndarray = 0.0
    kd: float | np.ndarray = 0.0
    output_min: float | np.ndarray = -math.inf
    output_max: float | np.ndarray = math.inf
    integral_limit: float | np.ndarray = math.inf
    anti_windup: bool = True
    angular: bool | tuple[bool, ...] | np.ndarray = False

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            a = _as_param(name, getattr(self, name))
            if not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, a)
        lo = _as_param("output_min", self.output_min)
        hi = _as_param("output_max", self.output_max)
        if np.any(lo >= hi):
            raise ValueError(
                f"output_min must be < output_max, got {self.output_min!r} >= {self.output_max!r}"
            )
        object.__setattr__(self, "output_min", lo)
        object.__setattr__(self, "output_max", hi)
        lim = _as_param("integral_limit", self.integral_limit)
        if np.any(lim < 0):
            raise ValueError(f"integral_limit must be >= 0, got {self.integral_limit!r}")
        object.__setattr__(self, "integral_limit", lim)
        # Bound on the integral itself (error units x s); inf where ki = 0.
        with np.errstate(divide="ignore", invalid="ignore"):
            i_max = np.where(self.ki > 0, lim / np.where(self.ki > 0, self.ki, 1.0), math.inf)
        i_max.setflags(write=False)
        object.__setattr__(self, "_integral_max", i_max)
        object.__setattr__(self, "_has_d", bool(np.any(self.kd > 0)))
        object.__setattr__(self, "_clip_integral", bool(np.any(np.isfinite(i_max))))
        object.__setattr__(
            self, "_clip_output", bool(np.any(np.isfinite(lo)) or np.any(np.isfinite(hi)))
        )
        mask = np.array(self.angular, dtype=bool)
        mask.setflags(write=False)
        object.__setattr__(self, "angular", mask)
        # _wrap: None (no angles), or the per-channel turn length (2 pi or 0) for _wrap_fast.
        turn = np.where(mask, _TWO_PI, 0.0)
        turn.setflags(write=False)
        object.__setattr__(self, "_wrap", turn if mask.any() else None)
        object.__setattr__(self, "_by_shape", {})

    def _params(self, shape: tuple[int, ...]) -> _Params:
        """The parameters broadcast to ``shape`` (cached): same-shape ufuncs are ~2x faster
        than broadcasting ones on arrays this small."""
        p = self._by_shape.get(shape)
        if p is None:

            def b(a):
                out = np.array(np.broadcast_to(a, shape), dtype=np.float64, order="C")
                out.setflags(write=False)
                return out

            p = _Params(
                b(self.kp),
                b(self.ki),
                b(self.kd),
                b(self.output_min),
                b(self.output_max),
                b(-self._integral_max),
                b(self._integral_max),
                None if self._wrap is None else b(self._wrap),
            )
            self._by_shape[shape] = p
        return p


class _Params(NamedTuple):
    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    i_lo: np.ndarray
    i_hi: np.ndarray
    turn: np.ndarray | None


class PidState(NamedTuple):
    """State of a bank of PID channels (all arrays of the channel shape).

    Attributes:
        integral: integral of the error (error units x s).
        prev_measurement: measurement of the previous step (NaN = none yet).
    """

    integral: np.ndarray
    prev_measurement: np.ndarray


def pid_init(shape=(), measurement=None) -> PidState:
    """Initial state: zero integral; previous measurement = ``measurement`` or none (NaN).

    Args:
        shape: channel shape, e.g. (n_vehicles,) or (n_vehicles, 6); ignored if
            ``measurement`` is given.
        measurement: optional current measurement(s), so that the first finite-difference
            derivative is taken from it.

    Returns:
        The state.
    """
    if measurement is not None:
        m = np.array(measurement, dtype=np.float64)
        return PidState(np.zeros(m.shape), m)
    return PidState(np.zeros(shape), np.full(shape, np.nan))


def pid_step(
    gains: PidGains,
    state: PidState,
    setpoint,
    measurement,
    dt_s: float,
    *,
    measurement_rate=None,
    actuator_scale=None,
) -> tuple[np.ndarray, PidState]:
    """One PID update for every channel.

    Args:
        gains: gains and limits (broadcast against the channels).
        state: state from :func:`pid_init` or the previous step.
        setpoint: reference(s) ``r``, channel shape (or broadcastable).
        measurement: measured value(s) ``y``, channel shape.
        dt_s: control interval (s), > 0.
        measurement_rate: optional measured ``dy/dt`` (units of y per s), channel shape; when
            given it is used for the D term instead of the finite difference.
        actuator_scale: optional saturation factor s in (0, 1] of the actuators driven by
            these channels on the previous step (the allocator's ``Allocation.scale``),
            broadcastable to the channels: for (n_vehicles, k) channels pass
            ``scale[:, None]``. s < 1 holds integrators whose error has the sign of the output.

    Returns:
        ``(u, new_state)``: output(s) in ``[output_min, output_max]`` and the next state.
    """
    # Written for speed (a handful of channels at ~10 Hz inside a fast simulation): ~20 ufunc
    # calls on same-shape arrays, no np.clip (slow on small arrays), branches decided by flags
    # precomputed in the gains.
    y = np.asarray(measurement, dtype=np.float64)
    e = np.subtract(setpoint, y)
    g = gains._params(e.shape)
    if g.turn is not None:
        e = _wrap_fast(e, g.turn)
    if measurement_rate is None:
        dy = y - state.prev_measurement
        if g.turn is not None:
            dy = _wrap_fast(dy, g.turn)
        rate = np.where(dy == dy, dy, _ZERO_0D) * (1.0 / dt_s)  # NaN (no previous y) -> 0
    else:
        rate = measurement_rate
    integral = state.integral + e * dt_s
    if gains._clip_integral:
        integral = np.minimum(np.maximum(integral, g.i_lo), g.i_hi)
    u_pd = g.kp * e
    if gains._has_d:
        u_pd = u_pd - g.kd * rate
    u = u_pd + g.ki * integral
    if gains.anti_windup and (gains._clip_output or actuator_scale is not None):
        if gains._clip_output:
            # Saturated in the direction of e <=> u - clip(u) has the sign of e.
            freeze = (u - np.minimum(np.maximum(u, g.lo), g.hi)) * e > _ZERO_0D
            if actuator_scale is not None:
                freeze |= (e * u > _ZERO_0D) & (np.asarray(actuator_scale) < _ONE_0D)
        else:
            freeze = (e * u > _ZERO_0D) & (np.asarray(actuator_scale) < _ONE_0D)
        integral = np.where(freeze, state.integral, integral)
        u = u_pd + g.ki * integral
    if gains._clip_output:
        u = np.minimum(np.maximum(u, g.lo), g.hi)
    return u, PidState(integral, y)

"""Blue Robotics T200 thruster model: thrust curve, dead band, lag, and electrical power.

Everything here is a vectorised NumPy function of a frozen :class:`T200Config`. The curve
represents the T200 on a **16 V** supply with the Basic ESC (Blue Robotics, "T200 Public
Performance Data 10-20V September 2019", sheet "16 V",
https://cad.bluerobotics.com/T200-Public-Performance-Data-10-20V-September-2019.xlsx; the
samples used are in :data:`T200_16V_SAMPLES`).

Conventions:

* ``throttle`` is the normalised PWM command, ``(pwm_us - 1500) / 400`` in [-1, 1].
* ``thrust_n`` is the force along the thruster's *forward* axis (N); positive = forward
  (water enters at the nose cone and leaves through the nozzle), the stronger and more
  efficient direction. Which way that axis points on a vehicle is defined in
  :mod:`usvauv_mj.control.allocation`.

The MuJoCo side models each thruster as a ``<general>`` actuator whose ctrl is the commanded
thrust in newtons, ``ctrlrange = [-max_reverse_thrust_n, max_forward_thrust_n]``; the produced
thrust follows the T200's measured response, von Benzon et al. 2022 eq. 19 (third order,
natively: :mod:`usvauv_mj.control.actuator_dynamics`). Python then needs only the limits, the
throttle <-> thrust map, and :func:`power_w` for the energy metric. :func:`lag_step` is the
exact first-order lag that MuJoCo's ``filterexact`` integrates (the USV's propeller shaft).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from usvauv_mj.validate import in_range, positive, validate_fields

__all__ = [
    "KGF_N",
    "T200_16V_SAMPLES",
    "T200Config",
    "AuvPowerConfig",
    "t200_16v_samples",
    "fit_power_law",
    "fit_thrust_curve",
    "pwm_to_throttle",
    "throttle_to_pwm",
    "throttle_to_thrust",
    "thrust_to_throttle",
    "clip_thrust",
    "power_w",
    "auv_electrical_power_w",
    "accumulate_auv_energy_j",
    "lag_coefficient",
    "lag_step",
]

#: One kilogram-force in newtons (standard gravity, by definition of the unit).
KGF_N = 9.80665

#: Blue Robotics T200 at 16 V, Basic ESC: ``(pwm_us, thrust_kgf, electrical_power_w)``.
#: Every 20 us outside the dead band plus the four samples that bound it, from sheet "16 V" of
#: "T200 Public Performance Data 10-20V September 2019" (Blue Robotics,
#: https://cad.bluerobotics.com/T200-Public-Performance-Data-10-20V-September-2019.xlsx).
#: Power is the measured electrical input (V x I at the supply), thrust is bollard thrust.
#: The sheet reads exactly 0 A and 0 kgf from 1472 to 1528 us (resolution 0.05 A, 0.01 kgf).
T200_16V_SAMPLES: tuple[tuple[float, float, float], ...] = (
    (1100, -4.07, 388.8),
    (1120, -3.87, 353.1),
    (1140, -3.66, 309.1),
    (1160, -3.31, 263.2),
    (1180, -2.99, 224.6),
    (1200, -2.71, 190.9),
    (1220, -2.45, 164.3),
    (1240, -2.20, 137.6),
    (1260, -1.94, 110.2),
    (1280, -1.67, 88.0),
    (1300, -1.44, 70.4),
    (1320, -1.20, 54.2),
    (1340, -1.02, 38.4),
    (1360, -0.82, 27.2),
    (1380, -0.65, 19.2),
    (1400, -0.48, 11.2),
    (1420, -0.32, 6.4),
    (1440, -0.18, 3.2),
    (1460, -0.07, 0.8),
    (1468, -0.04, 0.8),
    (1472, 0.00, 0.0),
    (1528, 0.00, 0.0),
    (1532, 0.04, 0.8),
    (1540, 0.08, 0.8),
    (1560, 0.22, 3.2),
    (1580, 0.40, 6.4),
    (1600, 0.60, 12.8),
    (1620, 0.82, 19.2),
    (1640, 1.03, 28.8),
    (1660, 1.28, 41.6),
    (1680, 1.54, 56.0),
    (1700, 1.82, 73.3),
    (1720, 2.12, 91.0),
    (1740, 2.43, 112.0),
    (1760, 2.76, 139.2),
    (1780, 3.11, 166.4),
    (1800, 3.42, 190.9),
    (1820, 3.82, 223.8),
    (1840, 4.25, 262.6),
    (1860, 4.65, 306.1),
    (1880, 5.01, 348.8),
    (1900, 5.25, 381.3),
)


def t200_16v_samples() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 16 V T200 samples in SI units.

    Returns:
        ``(pwm_us, thrust_n, power_w)``, three float arrays of equal length; thrust is signed
        (negative = reverse), converted from kgf with :data:`KGF_N`.
    """
    a = np.array(T200_16V_SAMPLES, dtype=np.float64)
    return a[:, 0], a[:, 1] * KGF_N, a[:, 2]


_REFUSED = "{name} must be {expected}, got {value!r}"  # the words of _check


def _check(name: str, value: float, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


@dataclass(frozen=True)
class T200Config:
    """Parameters of one T200 thruster at one supply voltage (defaults: 16 V, Basic ESC).

    Thrust curve (throttle ``u`` in [-1, 1], dead band ``d`` = :attr:`dead_band_throttle`)::

        s = max(|u| - d, 0) / (1 - d)                         (0 at the dead band edge, 1 at full)
        T = +T_fwd (c_fwd s + (1 - c_fwd) s^2)   for u >= 0
        T = -T_rev (c_rev s + (1 - c_rev) s^2)   for u <  0

    i.e. thrust is quadratic in rpm and rpm is affine in PWM beyond the dead band (rpm jumps to
    ~300 at the band edge in the data), so thrust has a linear and a quadratic part in ``s``.
    ``c`` was fitted by least squares to the normalised 16 V samples (:func:`fit_thrust_curve`);
    the fit is within 1.8 N (3.5 % of full thrust) of every sample.

    Electrical power per thruster (momentum theory gives ``P ~ |T|^1.5`` for an ideal propeller;
    the exponent is fitted because motor and ESC losses grow faster)::

        P = k_fwd |T|^n_fwd + idle   for T >= 0,     P = k_rev |T|^n_rev + idle   for T < 0

    with ``(k, n)`` fitted to the 16 V samples by :func:`fit_power_law` (least squares on P in
    watts, so large powers, which dominate the energy, weigh most): every sample is matched
    within 8 % + 1.5 W; full throttle gives 375 W forward, 385 W reverse against the sheet's
    381 W / 389 W and the product page's "390 W".

    Attributes:
        voltage_v: supply voltage (V) that all other fields describe. Informational: changing
            it does not rescale the curves; give the fitted values of that voltage's sheet.
        max_forward_thrust_n: full-throttle forward thrust (N). 51.5 N = 5.25 kgf (T200
            product page and 16 V sheet at 1900 us).
        max_reverse_thrust_n: full-throttle reverse thrust magnitude (N), > 0. 40.2 N =
            4.1 kgf (T200 product page); the 16 V sheet reads 4.07 kgf = 39.9 N.
        dead_band_us: half-width of the zero-thrust band around 1500 us (us). The 16 V sheet
            is zero at 1500 +- 28 us and non-zero at +- 32 us; 30 us is the midpoint.
        pwm_neutral_us: PWM pulse of zero throttle (us).
        pwm_half_range_us: PWM span from neutral to full throttle (us): 1100..1900 us.
        linear_fraction_forward: ``c_fwd`` of the forward curve, in (0, 1].
        linear_fraction_reverse: ``c_rev`` of the reverse curve, in (0, 1].
        power_coeff_forward: ``k_fwd`` (W / N^n_fwd), forward branch.
        power_exponent_forward: ``n_fwd`` (-), forward branch.
        power_coeff_reverse: ``k_rev`` (W / N^n_rev), reverse branch.
        power_exponent_reverse: ``n_rev`` (-), reverse branch.
        idle_power_w: draw of a powered, stopped thruster + ESC (W). The 16 V sheet reads 0 A
            in the dead band (resolution 0.05 A, i.e. < 0.8 W), hence 0 by default.
    """

    voltage_v: float = positive(16.0, message=_REFUSED, expected="finite and > 0")
    max_forward_thrust_n: float = positive(51.5, message=_REFUSED, expected="finite and > 0")
    max_reverse_thrust_n: float = positive(40.2, message=_REFUSED, expected="finite and > 0")
    dead_band_us: float = 30.0
    pwm_neutral_us: float = 1500.0
    pwm_half_range_us: float = positive(400.0, message=_REFUSED, expected="finite and > 0")
    linear_fraction_forward: float = in_range(0.0, 1.0, 0.5765, lo_open=True, message=_REFUSED)
    linear_fraction_reverse: float = in_range(0.0, 1.0, 0.6135, lo_open=True, message=_REFUSED)
    power_coeff_forward: float = positive(0.7668, message=_REFUSED, expected="finite and > 0")
    power_exponent_forward: float = in_range(1.0, 3.0, 1.5710, message=_REFUSED)
    power_coeff_reverse: float = positive(0.8168, message=_REFUSED, expected="finite and > 0")
    power_exponent_reverse: float = in_range(1.0, 3.0, 1.6661, message=_REFUSED)
    idle_power_w: float = positive(0.0, allow_zero=True, message=_REFUSED,
                                   expected="finite and >= 0")

    def __post_init__(self) -> None:
        validate_fields(self)  # the types (pwm_neutral_us finite), then each field's range
        _check(
            "dead_band_us",
            self.dead_band_us,
            0.0 <= self.dead_band_us < self.pwm_half_range_us,
            f"in [0, pwm_half_range_us={self.pwm_half_range_us})",
        )

    @property
    def dead_band_throttle(self) -> float:
        """Half-width of the dead band in throttle units (-)."""
        return self.dead_band_us / self.pwm_half_range_us


@dataclass(frozen=True)
class AuvPowerConfig:
    """Electrical power of one AUV: its thrusters plus a constant hotel load.

    Attributes:
        thruster: the T200 model used for every thruster.
        hotel_load_w: everything but propulsion, lights off (W). An estimate, not a
            measurement: Raspberry Pi 4 companion computer ~5 W, Navigator/Pixhawk autopilot
            with IMU and depth sensor ~1 W, low-light HD USB camera 1.1 W (5 V x 0.22 A, Blue
            Robotics spec), 8 idle Basic ESCs < 0.8 W each by the 16 V sheet (taken as ~0), and
            what turns the ROV into a USBL-tracked AUV: a DVL (~4 W) and an acoustic
            modem/USBL transponder (~2-3 W receiving), plus ~10 % DC/DC conversion loss:
            ~17-19 W, rounded up to 20 W.
    """

    thruster: T200Config = field(default_factory=T200Config)
    hotel_load_w: float = positive(20.0, allow_zero=True, message=_REFUSED,
                                   expected="finite and >= 0")

    def __post_init__(self) -> None:
        validate_fields(self)


# -- fits (used to derive the defaults above; tests re-run them) ---------------------------


def fit_power_law(thrust_n, power_w) -> tuple[float, float]:
    """Least-squares fit of ``P = k |T|^n`` to thrust/power samples of one direction.

    Args:
        thrust_n: thrust samples (N), one sign; zero-thrust samples are ignored.
        power_w: electrical power at those samples (W).

    Returns:
        ``(k, n)``: coefficient (W / N^n) and exponent (-).
    """
    from scipy.optimize import curve_fit  # only needed to re-derive the defaults

    t = np.abs(np.asarray(thrust_n, dtype=np.float64))
    p = np.asarray(power_w, dtype=np.float64)
    m = t > 0
    (k, n), _ = curve_fit(lambda x, k, n: k * x**n, t[m], p[m], p0=(1.0, 1.5))
    return float(k), float(n)


def fit_thrust_curve(throttle, thrust_n, dead_band_throttle: float) -> float:
    """Least-squares ``c`` of ``T / T_max = c s + (1 - c) s^2`` for one direction.

    ``T_max`` is the largest sample magnitude; samples inside the dead band are ignored.

    Args:
        throttle: throttle samples (-), one sign.
        thrust_n: thrust at those samples (N).
        dead_band_throttle: dead band half-width (-).

    Returns:
        The linear fraction ``c`` (-).
    """
    u = np.abs(np.asarray(throttle, dtype=np.float64))
    t = np.abs(np.asarray(thrust_n, dtype=np.float64))
    m = u > dead_band_throttle
    s = (u[m] - dead_band_throttle) / (1.0 - dead_band_throttle)
    y = t[m] / t.max()
    basis = s - s * s
    # y - s^2 = c (s - s^2): one unknown, closed form.
    return float(np.dot(y - s * s, basis) / np.dot(basis, basis))


# -- maps -----------------------------------------------------------------------------------


def pwm_to_throttle(pwm_us, cfg: T200Config = T200Config()):
    """Normalised throttle (-) from a PWM pulse width (us); not clipped."""
    return (np.asarray(pwm_us, dtype=np.float64) - cfg.pwm_neutral_us) / cfg.pwm_half_range_us


def throttle_to_pwm(throttle, cfg: T200Config = T200Config()):
    """PWM pulse width (us) from a normalised throttle (-); not clipped."""
    return cfg.pwm_neutral_us + np.asarray(throttle, dtype=np.float64) * cfg.pwm_half_range_us


def throttle_to_thrust(throttle, cfg: T200Config = T200Config()) -> np.ndarray:
    """Steady-state thrust (N) of a throttle command, with dead band and asymmetry.

    Args:
        throttle: normalised PWM command(s), any shape; clipped to [-1, 1].
        cfg: thruster parameters.

    Returns:
        Thrust (N), same shape; exactly 0 for ``|throttle| <= cfg.dead_band_throttle``,
        ``+max_forward_thrust_n`` at +1 and ``-max_reverse_thrust_n`` at -1.
    """
    u = np.clip(np.asarray(throttle, dtype=np.float64), -1.0, 1.0)
    db = cfg.dead_band_throttle
    s = np.maximum(np.abs(u) - db, 0.0) * (1.0 / (1.0 - db))
    fwd = u >= 0
    c = np.where(fwd, cfg.linear_fraction_forward, cfg.linear_fraction_reverse)
    t_max = np.where(fwd, cfg.max_forward_thrust_n, -cfg.max_reverse_thrust_n)
    return t_max * s * (c + (1.0 - c) * s)


def thrust_to_throttle(thrust_n, cfg: T200Config = T200Config()) -> np.ndarray:
    """Throttle (-) that produces a thrust: the inverse of :func:`throttle_to_thrust`.

    Thrust outside ``[-max_reverse_thrust_n, max_forward_thrust_n]`` is clipped first. Zero
    thrust maps to throttle 0 (the middle of the dead band); any non-zero thrust maps to the
    throttle just outside the band that produces it (the quadratic solved in the cancellation-
    free form ``s = 2 r / (c + sqrt(c^2 + 4 (1 - c) r))``).

    Args:
        thrust_n: thrust(s) (N), any shape.
        cfg: thruster parameters.

    Returns:
        Throttle in [-1, 1], same shape.
    """
    t = np.clip(
        np.asarray(thrust_n, dtype=np.float64), -cfg.max_reverse_thrust_n, cfg.max_forward_thrust_n
    )
    fwd = t >= 0
    c = np.where(fwd, cfg.linear_fraction_forward, cfg.linear_fraction_reverse)
    r = np.abs(t) / np.where(fwd, cfg.max_forward_thrust_n, cfg.max_reverse_thrust_n)
    s = 2.0 * r / (c + np.sqrt(c * c + 4.0 * (1.0 - c) * r))
    db = cfg.dead_band_throttle
    return np.sign(t) * (db + (1.0 - db) * s)


def clip_thrust(thrust_n, cfg: T200Config = T200Config()) -> np.ndarray:
    """Thrust (N) clipped to ``[-max_reverse_thrust_n, max_forward_thrust_n]``."""
    return np.clip(
        np.asarray(thrust_n, dtype=np.float64), -cfg.max_reverse_thrust_n, cfg.max_forward_thrust_n
    )


def power_w(thrust_n, cfg: T200Config = T200Config()) -> np.ndarray:
    """Electrical input power (W) of thrusters producing the given steady thrusts.

    ``P = k |T|^n + idle`` with the forward or reverse ``(k, n)`` of ``cfg`` (see
    :class:`T200Config`); thrust is clipped to the thruster's limits first. Zero thrust (the
    dead band) draws ``cfg.idle_power_w``.

    Args:
        thrust_n: thrust(s) (N), any shape, e.g. (n_vehicles, 8).
        cfg: thruster parameters.

    Returns:
        Power (W), same shape.
    """
    t = np.clip(
        np.asarray(thrust_n, dtype=np.float64), -cfg.max_reverse_thrust_n, cfg.max_forward_thrust_n
    )
    fwd = t >= 0
    k = np.where(fwd, cfg.power_coeff_forward, cfg.power_coeff_reverse)
    n = np.where(fwd, cfg.power_exponent_forward, cfg.power_exponent_reverse)
    p = k * np.abs(t) ** n
    if cfg.idle_power_w:
        p += cfg.idle_power_w
    return p


def auv_electrical_power_w(thrust_n, cfg: AuvPowerConfig = AuvPowerConfig()):
    """Total electrical power (W) of AUVs: all thrusters plus the hotel load.

    This is the integrand of the task's EC metric (mean electrical power of an AUV).

    Args:
        thrust_n: thrusts (N), shape (..., n_thrusters), e.g. (n_auvs, 8).
        cfg: thruster model and hotel load.

    Returns:
        Power (W), shape (...), e.g. (n_auvs,).
    """
    return power_w(thrust_n, cfg.thruster).sum(axis=-1) + cfg.hotel_load_w


def accumulate_auv_energy_j(actuator_force, auv_act, cfg: AuvPowerConfig, dt_s: float,
                            energy_j: np.ndarray) -> None:
    """``energy_j[k] += dt_s * auv_electrical_power_w(actuator_force[auv_act[k]])``, in place
    and compiled: the energy meter the simulation runs after every autopilot tick.

    Args:
        actuator_force: ``data.actuator_force`` (N per actuator).
        auv_act: actuator ids of each AUV's thrusters, (n_auvs, n_thrusters).
        cfg: thruster model and hotel load.
        dt_s: the interval the forces are held over (s).
        energy_j: (n_auvs,) accumulated energy (J), updated in place.
    """
    t = cfg.thruster
    _accumulate_energy(actuator_force, auv_act, t.max_forward_thrust_n, t.max_reverse_thrust_n,
                       t.power_coeff_forward, t.power_exponent_forward, t.power_coeff_reverse,
                       t.power_exponent_reverse, t.idle_power_w, cfg.hotel_load_w, dt_s,
                       energy_j)


@numba.njit(cache=True, inline="always")
def _accumulate_energy(force, act, fwd_max, rev_max, kf, nf, kr, nr, idle, hotel, dt,
                       energy):  # pragma: no cover - compiled
    """energy[k] += dt * (sum_i P(T_ki) + hotel): the compiled twin of
    :func:`auv_electrical_power_w` (tested equal)."""
    for k in range(act.shape[0]):
        p = hotel
        for i in range(act.shape[1]):
            t = min(max(force[act[k, i]], -rev_max), fwd_max)
            if t >= 0.0:
                p += kf * t**nf + idle
            else:
                p += kr * (-t) ** nr + idle
        energy[k] += p * dt


# -- first-order lag ------------------------------------------------------------------------


def lag_coefficient(dt_s, tau_s):
    """``exp(-dt / tau)``: the decay of a first-order lag over one step (0 when tau = 0).

    Args:
        dt_s: step (s), >= 0.
        tau_s: time constant(s) (s), >= 0, scalar or array.

    Returns:
        Coefficient(s) in [0, 1], shape of ``tau_s``.
    """
    tau = np.asarray(tau_s, dtype=np.float64)
    # max(tau, tiny) turns tau = 0 into exp(-huge) = 0 without a divide-by-zero warning.
    return np.exp(-dt_s / np.maximum(tau, 1e-300))


def lag_step(thrust_state, thrust_cmd, dt_s, tau_s, out=None) -> np.ndarray:
    """Advance the first-order lag ``tau dT/dt = T_cmd - T`` by one step, exactly.

    With the command held over the step (zero-order hold) the exact solution is
    ``T(t + dt) = T_cmd + (T(t) - T_cmd) exp(-dt / tau)``; MuJoCo's ``dyntype="filterexact"``
    computes the same update.

    Args:
        thrust_state: current thrust(s) (N), any shape.
        thrust_cmd: commanded thrust(s) (N), broadcastable to ``thrust_state``.
        dt_s: step (s), >= 0.
        tau_s: time constant(s) (s), >= 0, scalar or broadcastable array; 0 = no lag.
        out: optional output array (may be ``thrust_state`` itself, to update in place).

    Returns:
        Thrust(s) after the step (N).
    """
    a = lag_coefficient(dt_s, tau_s)
    cmd = np.asarray(thrust_cmd, dtype=np.float64)
    out = np.subtract(thrust_state, cmd, out=out)
    out *= a
    out += cmd
    return out

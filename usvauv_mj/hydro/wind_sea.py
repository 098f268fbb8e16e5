"""Wind sea: linear (Airy) waves from a Pierson-Moskowitz spectrum, for the USV's motions.

The shallow-water equations of the paper (eq. 23) describe long waves only; the short,
dispersive waves that roll and pitch a 2 m USV in a storm are outside them (``docs/seas.md``). This
module adds them as a superposition of linear finite-depth wave components (Airy theory;
Dean & Dalrymple 1991, ch. 3-4):

* elevation ``eta = sum_i a_i cos(theta_i)``, ``theta_i = k_i . x - omega_i t + phi_i``;
* orbital velocity ``u_h = a omega C(z) cos(theta) k_hat``, ``w = a omega S(z) sin(theta)``
  with ``C = cosh(k(z+h))/sinh(kh)``, ``S = sinh(k(z+h))/sinh(kh)``;
* dispersion ``omega^2 = g k tanh(k h)``.

Spectrum: Pierson-Moskowitz in the ITTC/Bretschneider form
``S(omega) = 5/16 Hs^2 omega_p^4 omega^-5 exp(-5/4 (omega_p / omega)^4)`` (DNV-RP-C205
§3.5.5), cut to [0.7, 2.5] omega_p and split into equal bands; the amplitudes are
``a_i = sqrt(2 S(omega_i) d_omega)`` rescaled so that ``4 sqrt(m0) = Hs`` exactly. Directions
spread uniformly over +-``spread_deg`` around the mean. Phases and directions come from the
task's random state. The orbital motion decays as ``exp(k z)``: at the AUVs' 40-100 m it is
a few cm/s or less for Tp = 8 s; the USV rides and tilts with the waves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvauv_mj.validate import constrained, in_range, positive, validate_fields

__all__ = ["WindSeaConfig", "wave_number", "draw_components", "WAVE_COLUMNS"]

#: Columns of the component array handed to the kernel: amplitude a (m), kx, ky (rad/m),
#: omega (rad/s), phase (rad), ``|k|`` (rad/m), exp(-2 k h) (-).
WAVE_COLUMNS = ("a_m", "kx", "ky", "omega", "phase", "k", "exp_m2kh")


@dataclass(frozen=True)
class WindSeaConfig:
    """A short-crested wind sea."""

    hs_m: float = positive(3.0, allow_zero=True, expected="a finite value >= 0 (m)")
    """Significant wave height Hs (m); 3 m = sea state 5, 'rough' (WMO code 3700)."""
    tp_s: float = positive(8.0, expected="a finite period > 0 (s)")
    """Peak period Tp (s); 8 s is the fully developed Pierson-Moskowitz peak for Hs ~ 3 m."""
    direction_deg: float = 30.0
    """Mean direction the waves travel toward (deg, counter-clockwise from +x)."""
    spread_deg: float = in_range(0.0, 90.0, 30.0, expected="0..90 deg")
    """Half-width of the uniform directional spread (deg)."""
    n_components: int = constrained(12, ge=1, kinds=(int,), expected="an integer >= 1")
    """Number of wave components."""
    gravity_m_s2: float = 9.81

    def __post_init__(self) -> None:
        validate_fields(self)


def wave_number(omega_rad_s, depth_m: float, g: float = 9.81) -> np.ndarray:
    """Solves the dispersion relation omega^2 = g k tanh(k h) for k (rad/m) by Newton."""
    w = np.asarray(omega_rad_s, dtype=float)
    k = np.maximum(w * w / g, w / math.sqrt(g * depth_m))  # deep / shallow guesses
    for _ in range(50):
        t = np.tanh(k * depth_m)
        f = g * k * t - w * w
        df = g * t + g * k * depth_m * (1.0 - t * t)
        k_new = k - f / df
        if np.all(np.abs(k_new - k) <= 1e-14 * k_new):
            k = k_new
            break
        k = k_new
    return k


def draw_components(cfg: WindSeaConfig, depth_m: float,
                    random: np.random.RandomState) -> np.ndarray:
    """The (n, 7) component array (:data:`WAVE_COLUMNS`) of one realisation."""
    n = cfg.n_components
    wp = 2.0 * math.pi / cfg.tp_s
    edges = np.linspace(0.7 * wp, 2.5 * wp, n + 1)
    w = 0.5 * (edges[1:] + edges[:-1])
    dw = np.diff(edges)
    s = 5.0 / 16.0 * cfg.hs_m**2 * wp**4 * w**-5 * np.exp(-1.25 * (wp / w) ** 4)
    a = np.sqrt(2.0 * s * dw)
    m0 = 0.5 * np.sum(a * a)
    if m0 > 0:
        a *= cfg.hs_m / (4.0 * math.sqrt(m0))
    k = wave_number(w, depth_m, cfg.gravity_m_s2)
    direction = np.deg2rad(cfg.direction_deg + random.uniform(-cfg.spread_deg, cfg.spread_deg,
                                                              size=n))
    phase = random.uniform(0.0, 2.0 * math.pi, size=n)
    return np.column_stack([a, k * np.cos(direction), k * np.sin(direction), w, phase, k,
                            np.exp(-2.0 * k * depth_m)])

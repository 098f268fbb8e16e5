"""Underwater acoustics shared by the USBL and the node uplink: absorption, spreading, noise.

* Thorp's absorption (Thorp 1967, in the form of Stojanovic 2007, eq. 3);
* one-way transmission loss ``10 k log10(r) + alpha(f) r`` (Urick 1983, ch. 5);
* the ambient-noise PSD of the Wenz (1962) curves in the empirical form of Stojanovic
  (2007), eqs. (7)-(8).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "SOUND_SPEED_M_S",
    "thorp_absorption_db_per_km",
    "ambient_noise_psd_db",
    "transmission_loss_db",
]

#: Speed of sound in sea water (m/s), assumed known and uniform (paper Table II).
SOUND_SPEED_M_S = 1500.0


def thorp_absorption_db_per_km(frequency_hz: np.ndarray | float) -> np.ndarray:
    """Thorp's sea-water absorption coefficient.

    ``alpha = 0.11 f^2/(1+f^2) + 44 f^2/(4100+f^2) + 2.75e-4 f^2 + 0.003`` with ``f`` in kHz
    (Thorp 1967; Stojanovic 2007, eq. 3), valid above a few hundred hertz.

    Args:
        frequency_hz: Frequency (Hz), any shape.

    Returns:
        Absorption (dB/km), same shape.
    """
    f2 = (np.asarray(frequency_hz, dtype=float) * 1e-3) ** 2
    return 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003


def ambient_noise_psd_db(
    frequency_hz: np.ndarray | float, shipping_activity: float, wind_speed_m_s: float
) -> np.ndarray:
    """Ambient-noise power spectral density of the sea (Wenz curves, empirical form).

    Sum of turbulence ``17 - 30 log f``, shipping ``40 + 20(s - 0.5) + 26 log f - 60 log(f +
    0.03)``, wind ``50 + 7.5 w^0.5 + 20 log f - 40 log(f + 0.4)`` and thermal ``-15 + 20 log f``
    (all dB re 1 uPa^2/Hz, ``f`` in kHz), Stojanovic 2007, eqs. (7)-(8), after Wenz 1962 and
    Coates 1990.

    Args:
        frequency_hz: Frequency (Hz), any shape.
        shipping_activity: Shipping factor ``s`` in [0, 1] (0.5 = moderate).
        wind_speed_m_s: Wind speed ``w`` (m/s).

    Returns:
        Noise PSD (dB re 1 uPa^2/Hz), same shape as ``frequency_hz``.
    """
    f = np.asarray(frequency_hz, dtype=float) * 1e-3
    lf = np.log10(f)
    n_turb = 17.0 - 30.0 * lf
    n_ship = 40.0 + 20.0 * (shipping_activity - 0.5) + 26.0 * lf - 60.0 * np.log10(f + 0.03)
    n_wind = 50.0 + 7.5 * math.sqrt(wind_speed_m_s) + 20.0 * lf - 40.0 * np.log10(f + 0.4)
    n_therm = -15.0 + 20.0 * lf
    total = sum(10.0 ** (0.1 * n) for n in (n_turb, n_ship, n_wind, n_therm))
    return 10.0 * np.log10(total)


def transmission_loss_db(
    range_m: np.ndarray | float, frequency_hz: np.ndarray | float, spreading_factor: float = 2.0
) -> np.ndarray:
    """One-way transmission loss ``10 k log10(r) + alpha(f) r``.

    Urick 1983, ch. 5 (spreading factor ``k``: 2 spherical, 1 cylindrical, 1.5 "practical",
    Stojanovic 2007, eq. 2); ``alpha`` from :func:`thorp_absorption_db_per_km`.

    Args:
        range_m: Range (m), broadcastable with ``frequency_hz``; clipped below at 1 m (the
            reference distance of the source level).
        frequency_hz: Frequency (Hz).
        spreading_factor: Spreading exponent ``k`` (-).

    Returns:
        Transmission loss (dB).
    """
    r = np.maximum(np.asarray(range_m, dtype=float), 1.0)
    return 10.0 * spreading_factor * np.log10(r) + thorp_absorption_db_per_km(frequency_hz) * (
        r * 1e-3
    )

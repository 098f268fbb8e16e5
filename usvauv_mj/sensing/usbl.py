"""USBL acoustic positioning: sonar-equation noise, array-frame measurement, estimator and EKF.

The measurement model is the paper's eqs. (1)-(3): for AUV ``k`` the USBL array measures the
phase differences between its two pairs of hydrophones (spacing ``d`` along the array's x and
y axes),

    dphi_x,k = 2 pi f_k d u_x,k / c,    dphi_y,k = 2 pi f_k d u_y,k / c,

with ``u_k = (p_k - p_array) / S_k`` the direction cosines of the AUV **in the array frame**
(the array is bolted under the USV hull, so the USV's roll, pitch and yaw rotate it) and
``S_k`` the slant range, which the USBL measures from the two-way travel time of an
interrogation/reply exchange. (The paper writes the same expressions in the world frame, i.e.
for a level, north-aligned array; eqs. (6)-(7) of the paper are not used: they are not
the determinant of this FIM.)

Noise comes from a sonar equation evaluated per AUV and per ping:

* ``SL``: source level, 135 dB re 1 uPa at 1 m (paper Table II), assumed for the USV
  interrogation and the AUV's transponder reply alike (symmetric link);
* ``TL = 10 k log10(r) + alpha(f) r / 1000`` (Urick 1983, ch. 5), spreading factor ``k``
  (2 = spherical, the default at these ranges in 120 m of water) and Thorp's absorption
  ``alpha(f)`` in dB/km (Thorp 1967, in the form quoted by Stojanovic 2007, eq. 3);
* ``NL``: ambient-noise power spectral density of the Wenz (1962) curves in the empirical form
  of Stojanovic (2007), eqs. (7)-(8) (turbulence, shipping, wind, thermal), integrated over the
  receiver bandwidth ``B`` (``+ 10 log10 B``);
* ``DI``: directivity index of one (baffled) hydrophone of the array;
* processing gain ``10 log10(B T)`` of a matched filter on a pulse of duration ``T`` and
  bandwidth ``B``, which turns the in-band SNR into the energy-to-noise ratio ``E/N0``.

The phase of a tone of known frequency has the Cramer-Rao bound ``var(phi) = 1 / (2 E/N0)``
(Rife & Boorstyn 1974); the difference of two hydrophones with independent noise therefore has
``sigma_dphi = 1 / sqrt(E/N0)``. The arrival time of a pulse of RMS bandwidth ``beta`` has the
bound ``sigma_tau = 1 / (2 pi beta sqrt(2 E/N0))`` (Van Trees 1968 / Urick 1983); two legs of
the round trip give ``sigma_S = c sigma_tau / sqrt(2)``, plus a floor for sound-speed and
transponder-turnaround errors.

The defaults (wind 8 m/s, moderate shipping, ``T = 0.1`` s, ``B = 2`` kHz, ``DI = 3`` dB)
compensate the paper's low 135 dB source level (commercial USBL transponders radiate about
180-190 dB) so that the horizontal error at 150 m slant range is about 1 % of the range, the
accuracy class of real units (0.2-2 %; the paper's toolkit had centimetres at 100 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvauv_mj.sensing.acoustics import (
    SOUND_SPEED_M_S,
    ambient_noise_psd_db,
    transmission_loss_db,
)
from usvauv_mj.sensing.navigation import rotation_world_body
from usvauv_mj.validate import (
    MUST_BE,
    MUST_BE_FINITE,
    Bounds,
    check_points,
    check_vec3,
    constrained,
    in_range,
    positive,
    validate_fields,
)

__all__ = [
    "USBL_FREQUENCIES_HZ",
    "HYDROPHONE_SPACING_M",
    "UsblConfig",
    "UsblMeasurement",
    "Usbl",
    "phase_difference_rad",
]

#: Interrogation frequencies of AUV 0..3 (Hz), paper Table II.
USBL_FREQUENCIES_HZ = (12e3, 14e3, 16e3, 18e3)
#: Hydrophone spacing ``d`` of the USBL array (m), paper Table II.
HYDROPHONE_SPACING_M = 0.033


def phase_difference_rad(
    offset_array_m: np.ndarray,
    frequency_hz: np.ndarray | float,
    sound_speed_m_s: float = SOUND_SPEED_M_S,
    spacing_m: float = HYDROPHONE_SPACING_M,
) -> np.ndarray:
    """Noise-free USBL phase differences, paper eqs. (2)-(3).

    ``dphi_x = 2 pi f d dx / (c S)``, ``dphi_y = 2 pi f d dy / (c S)`` with ``(dx, dy, dz)``
    the offset of the AUV from the array centre, in the frame of the array, and
    ``S = |(dx, dy, dz)|``.

    Args:
        offset_array_m: AUV minus array position (m), shape (..., 3), array frame.
        frequency_hz: Signal frequency (Hz), broadcastable to shape (...).
        sound_speed_m_s: Speed of sound ``c`` (m/s).
        spacing_m: Hydrophone spacing ``d`` (m).

    Returns:
        Phase differences (rad), shape (..., 2).
    """
    offset = np.asarray(offset_array_m, dtype=float)
    slant = np.linalg.norm(offset, axis=-1)
    scale = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float) * spacing_m / sound_speed_m_s
    return offset[..., :2] * (scale / slant)[..., None]

@dataclass(frozen=True)
class UsblConfig:
    """Parameters of the USBL array, the acoustic link and its noise model."""

    frequencies_hz: tuple[float, ...] = constrained(USBL_FREQUENCIES_HZ, gt=0, each=True,
                                                    message=MUST_BE_FINITE)
    """Interrogation frequency of AUV k (Hz); paper Table II: 12/14/16/18 kHz."""
    spacing_m: float = positive(HYDROPHONE_SPACING_M, message=MUST_BE_FINITE)
    """Hydrophone spacing ``d`` (m) along the array's x and y axes (paper Table II)."""
    # Sea water: 1400-1600 m/s over the ocean's temperatures, salinities and depths
    # (Medwin & Clay 1998, "Fundamentals of Acoustical Oceanography", ch. 3); the bounds
    # leave a margin for fresh or unusual water.
    sound_speed_m_s: float = constrained(
        SOUND_SPEED_M_S, Bounds(gt=0, message=MUST_BE_FINITE),
        Bounds(ge=1300.0, le=1700.0, expected="a sound speed of water in [1300, 1700] m/s"))
    """Speed of sound ``c`` (m/s), assumed known and uniform (paper Table II)."""
    source_level_db: float = 135.0
    """Source level (dB re 1 uPa at 1 m) of interrogation and reply (paper Table II)."""
    spreading_factor: float = positive(2.0, message=MUST_BE_FINITE)
    """Geometric spreading exponent ``k`` (-): 2 = spherical (Urick 1983)."""
    shipping_activity: float = in_range(0.0, 1.0, 0.5, message=MUST_BE)
    """Shipping factor ``s`` of the noise model in [0, 1] (Stojanovic 2007); 0.5 = moderate."""
    wind_speed_m_s: float = positive(8.0, allow_zero=True, message=MUST_BE_FINITE)
    """Wind speed (m/s) of the noise model; 8 m/s = Beaufort 5, sea state ~4."""
    directivity_index_db: float = 3.0
    """Directivity index (dB) of one baffled, downward-looking hydrophone (hemisphere: 3 dB)."""
    bandwidth_hz: float = positive(2000.0, message=MUST_BE_FINITE)
    """Receiver bandwidth ``B`` (Hz); 2 kHz = the spacing of the four FDMA channels."""
    pulse_duration_s: float = positive(0.1, message=MUST_BE_FINITE)
    """Duration ``T`` (s) of the coded reply pulse; processing gain ``10 log10(B T)``."""
    detection_threshold_db: float = 10.0
    """Minimum post-processing SNR ``E/N0`` (dB) for a valid fix (below: no detection)."""
    range_noise_floor_m: float = positive(0.05, allow_zero=True, message=MUST_BE_FINITE)
    """Range error std (m) not due to SNR: sound-speed error, transponder turnaround jitter."""
    phase_noise_floor_rad: float = positive(0.0, allow_zero=True, message=MUST_BE_FINITE)
    """Phase-difference error std (rad) not due to SNR (array calibration), added in quadrature."""
    array_offset_body_m: tuple[float, float, float] = (0.0, 0.0, -0.3)
    """Array centre in the USV body frame (m): below the hull, under the GPS reference point."""

    def __post_init__(self) -> None:
        validate_fields(self)  # types (the *_db fields finite), then each field's declared range
        if len(self.frequencies_hz) < 1:
            raise ValueError("frequencies_hz must hold at least one frequency")
        if self.bandwidth_hz * self.pulse_duration_s < 1.0:
            raise ValueError(
                f"bandwidth_hz * pulse_duration_s = {self.bandwidth_hz * self.pulse_duration_s!r}"
                " must be >= 1 (a pulse cannot be shorter than 1/B)"
            )
        f_max = max(self.frequencies_hz)
        if self.spacing_m >= self.sound_speed_m_s / (2.0 * f_max):
            raise ValueError(
                f"spacing_m = {self.spacing_m!r} must be < half a wavelength "
                f"({self.sound_speed_m_s / (2.0 * f_max):.4f} m at {f_max:.0f} Hz and "
                f"sound_speed_m_s = {self.sound_speed_m_s!r}) or the phase differences are "
                "ambiguous"
            )


@dataclass(frozen=True)
class UsblMeasurement:
    """One USBL ping of N AUVs (all arrays indexed by AUV)."""

    phase_diff_rad: np.ndarray
    """Measured phase differences (dphi_x, dphi_y) in the array frame (rad), (N, 2)."""
    slant_range_m: np.ndarray
    """Measured slant range from the array centre (m), (N,)."""
    snr_db: np.ndarray
    """In-band SNR at one hydrophone from the sonar equation (dB), (N,)."""
    processed_snr_db: np.ndarray
    """Post-matched-filter SNR ``E/N0`` (dB), (N,)."""
    sigma_rad: np.ndarray
    """Phase-difference noise std used for this ping (rad), (N,)."""
    range_sigma_m: np.ndarray
    """Slant-range noise std used for this ping (m), (N,)."""
    detected: np.ndarray
    """Whether the reply was detected (``processed_snr_db >= threshold``), (N,) bool."""
    frequency_hz: np.ndarray
    """Frequency of each AUV's channel (Hz), (N,)."""


class Usbl:
    """USBL simulator and position estimator for up to ``len(config.frequencies_hz)`` AUVs."""

    def __init__(self, config: UsblConfig | None = None) -> None:
        """Builds the simulator.

        Args:
            config: Array and noise parameters; defaults to :class:`UsblConfig()`.
        """
        self.config = config if config is not None else UsblConfig()
        self._lever_body = np.asarray(self.config.array_offset_body_m, dtype=float)

    def frequencies(self, n_auvs: int) -> np.ndarray:
        """Channel frequencies of AUVs 0..n-1 (Hz).

        Raises:
            ValueError: if more AUVs than channels are requested.
        """
        freqs = self.config.frequencies_hz
        if not 1 <= n_auvs <= len(freqs):
            raise ValueError(f"n_auvs = {n_auvs} must be in [1, {len(freqs)}] (one channel each)")
        return np.asarray(freqs[:n_auvs], dtype=float)

    def phase_scale(self, frequency_hz: np.ndarray | float) -> np.ndarray:
        """``2 pi f d / c`` (rad): the phase difference of a source along the pair's axis."""
        cfg = self.config
        return (
            2.0
            * np.pi
            * np.asarray(frequency_hz, dtype=float)
            * cfg.spacing_m
            / (cfg.sound_speed_m_s)
        )

    def noise_model(
        self, slant_range_m: np.ndarray | float, frequency_hz: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sonar-equation SNR and the resulting measurement noise, vectorised.

        ``SNR = SL - TL(r, f) - (NL(f) + 10 log10 B) + DI``; ``E/N0 = SNR + 10 log10(B T)``;
        ``sigma_dphi = sqrt(1/(E/N0) + floor^2)`` (Rife & Boorstyn 1974);
        ``sigma_S = sqrt((c sigma_tau)^2 / 2 + floor^2)`` with
        ``sigma_tau = 1/(2 pi beta sqrt(2 E/N0))`` and ``beta = B / sqrt(12)`` the RMS
        bandwidth of a flat spectrum. See the module docstring for the sources.

        Args:
            slant_range_m: Slant range (m), any shape.
            frequency_hz: Frequency (Hz), broadcastable with ``slant_range_m``.

        Returns:
            ``(snr_db, processed_snr_db, sigma_rad, range_sigma_m)``, broadcast shape.
        """
        cfg = self.config
        noise_db = ambient_noise_psd_db(
            frequency_hz, cfg.shipping_activity, cfg.wind_speed_m_s
        ) + 10.0 * math.log10(cfg.bandwidth_hz)
        snr_db = (
            cfg.source_level_db
            - transmission_loss_db(slant_range_m, frequency_hz, cfg.spreading_factor)
            - noise_db
            + cfg.directivity_index_db
        )
        processed_db = snr_db + 10.0 * math.log10(cfg.bandwidth_hz * cfg.pulse_duration_s)
        e_n0 = 10.0 ** (0.1 * processed_db)
        sigma_rad = np.sqrt(1.0 / e_n0 + cfg.phase_noise_floor_rad**2)
        beta_hz = cfg.bandwidth_hz / math.sqrt(12.0)
        sigma_tau_s = 1.0 / (2.0 * np.pi * beta_hz * np.sqrt(2.0 * e_n0))
        range_sigma_m = np.sqrt(
            0.5 * (cfg.sound_speed_m_s * sigma_tau_s) ** 2 + cfg.range_noise_floor_m**2
        )
        return snr_db, processed_db, sigma_rad, range_sigma_m

    def array_pose(
        self, usv_pos_world: np.ndarray, usv_rpy_rad: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Array centre (world, m) and ``R_world_body`` of the array for a USV pose."""
        r_world_body = rotation_world_body(usv_rpy_rad)
        return np.asarray(usv_pos_world, float) + r_world_body @ self._lever_body, r_world_body

    def measure(
        self,
        usv_pos_world: np.ndarray,
        usv_rpy_rad: np.ndarray,
        auv_pos_world: np.ndarray,
        random: np.random.RandomState,
    ) -> UsblMeasurement:
        """Simulates one ping of every AUV from the TRUE USV pose.

        Args:
            usv_pos_world: True USV reference-point position (m), (3,), world frame.
            usv_rpy_rad: True USV roll, pitch, yaw (rad), (3,).
            auv_pos_world: True AUV positions (m), (N, 3), world frame; AUV k uses channel k.
            random: Source of all noise.

        Returns:
            The noisy measurement. Phase differences are wrapped to (-pi, pi]; undetected
            replies still carry (meaningless) noisy values and ``detected = False``.

        Raises:
            ValueError: on bad shapes, NaN inputs or more AUVs than channels.
        """
        usv = check_vec3("usv_pos_world", usv_pos_world)
        rpy = check_vec3("usv_rpy_rad", usv_rpy_rad)
        auv = check_points("auv_pos_world", auv_pos_world)
        freq = self.frequencies(auv.shape[0])
        array_world, r_world_body = self.array_pose(usv, rpy)
        offset_body = (auv - array_world) @ r_world_body  # rows: R^T (p - p_array)
        slant = np.linalg.norm(offset_body, axis=1)
        snr_db, processed_db, sigma_rad, range_sigma = self.noise_model(slant, freq)
        clean = offset_body[:, :2] * (self.phase_scale(freq) / slant)[:, None]
        noisy = clean + sigma_rad[:, None] * random.standard_normal((auv.shape[0], 2))
        wrapped = np.angle(np.exp(1j * noisy))
        slant_meas = slant + range_sigma * random.standard_normal(auv.shape[0])
        return UsblMeasurement(
            phase_diff_rad=wrapped,
            slant_range_m=np.maximum(slant_meas, 0.0),
            snr_db=snr_db,
            processed_snr_db=processed_db,
            sigma_rad=sigma_rad,
            range_sigma_m=range_sigma,
            detected=processed_db >= self.config.detection_threshold_db,
            frequency_hz=freq,
        )

    def estimate(
        self,
        measurement: UsblMeasurement,
        gps_pos_world: np.ndarray,
        measured_rpy_rad: np.ndarray,
    ) -> np.ndarray:
        """AUV world positions from one ping, the USV's GPS fix and its MEASURED attitude.

        The direction cosines in the array frame are ``u_xy = dphi / (2 pi f d / c)``
        (clipped to the unit disc), ``u_z = -sqrt(1 - |u_xy|^2)`` (the AUV is below the array:
        a planar array cannot tell up from down); the array-frame offset ``S u`` is rotated
        into the world with the measured attitude, which compensates the array's tilt up to
        the attitude sensor's error.

        Args:
            measurement: Output of :meth:`measure`.
            gps_pos_world: Measured USV reference-point position (m), (3,).
            measured_rpy_rad: Measured roll, pitch, yaw (rad), (3,).

        Returns:
            Estimated AUV positions (m), (N, 3), world frame; NaN rows where not detected.
        """
        gps = check_vec3("gps_pos_world", gps_pos_world)
        rpy = check_vec3("measured_rpy_rad", measured_rpy_rad)
        u_xy = measurement.phase_diff_rad / self.phase_scale(measurement.frequency_hz)[:, None]
        norm = np.linalg.norm(u_xy, axis=1)
        u_xy = u_xy / np.maximum(norm, 1.0)[:, None]
        u_z = -np.sqrt(np.maximum(1.0 - np.sum(u_xy**2, axis=1), 0.0))
        u_body = np.column_stack([u_xy, u_z])
        array_world, r_world_body = self.array_pose(gps, rpy)
        pos = array_world + (measurement.slant_range_m[:, None] * u_body) @ r_world_body.T
        pos[~measurement.detected] = np.nan
        return pos

"""Navigation sensors: the USV's GNSS and attitude, the AUVs' DVL, depth sensor and AHRS.

All noise is white, Gaussian and independent per sample, drawn from the caller's
``RandomState``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvauv_mj.validate import MUST_BE_FINITE, check_vec3, positive, validate_fields

__all__ = ["GPS_PRESETS", "UsvNavConfig", "UsvNavSensors", "AuvNavConfig", "AuvNavSensors",
           "rotation_world_body"]

#: Per-axis GNSS position noise (horizontal std, vertical std) in metres of the USV's antenna.
#: ``rtk``: carrier-phase RTK (~1-2 cm + 1 ppm, e.g. u-blox ZED-F9P data sheet);
#: ``dgps``: SBAS/DGPS code solution (~0.5 m); ``standalone``: single-frequency autonomous GPS
#: (2.5 m CEP, i.e. about 2.1 m per axis).
GPS_PRESETS = {
    "rtk": (0.02, 0.03),
    "dgps": (0.5, 1.0),
    "standalone": (2.1, 4.0),
}


def rotation_world_body(rpy_rad: np.ndarray) -> np.ndarray:
    """Rotation matrix from body to world, ZYX Euler angles.

    ``R_world_body = Rz(yaw) Ry(pitch) Rx(roll)`` (Fossen 2021, eq. 2.18), for the MuJoCo
    convention of this project: world z up, body x forward, y left, z up.

    Args:
        rpy_rad: Roll, pitch, yaw (rad), shape (3,).

    Returns:
        ``R_world_body``, shape (3, 3): ``v_world = R_world_body @ v_body``.
    """
    roll, pitch, yaw = (float(a) for a in rpy_rad)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class UsvNavConfig:
    """Noise of the USV's own navigation sensors (white, independent per sample)."""

    gps_horizontal_std_m: float = positive(GPS_PRESETS["rtk"][0], allow_zero=True,
                                           message=MUST_BE_FINITE)
    """GNSS horizontal error std per axis (m); default RTK, see :data:`GPS_PRESETS`."""
    gps_vertical_std_m: float = positive(GPS_PRESETS["rtk"][1], allow_zero=True,
                                         message=MUST_BE_FINITE)
    """GNSS vertical error std (m)."""
    roll_pitch_std_rad: float = positive(math.radians(0.1), allow_zero=True,
                                         message=MUST_BE_FINITE)
    """Roll and pitch error std (rad): 0.1 deg, a GNSS-aided MEMS AHRS in waves (0.05-0.1)."""
    heading_std_rad: float = positive(math.radians(0.3), allow_zero=True, message=MUST_BE_FINITE)
    """Heading error std (rad): 0.3 deg, dual-antenna GNSS compass / MEMS AHRS (0.2-0.5)."""

    def __post_init__(self) -> None:
        validate_fields(self)

    @classmethod
    def preset(cls, gps: str = "rtk", **overrides: float) -> UsvNavConfig:
        """A config with the GNSS noise of ``gps`` in :data:`GPS_PRESETS`.

        Raises:
            ValueError: for an unknown preset name.
        """
        if gps not in GPS_PRESETS:
            raise ValueError(f"unknown gps preset {gps!r}; known: {sorted(GPS_PRESETS)}")
        h, v = GPS_PRESETS[gps]
        kw = {"gps_horizontal_std_m": h, "gps_vertical_std_m": v}
        kw.update(overrides)
        return cls(**kw)


class UsvNavSensors:
    """GNSS position and attitude of the USV with additive Gaussian noise."""

    def __init__(self, config: UsvNavConfig | None = None) -> None:
        """Args:
        config: Sensor noise; defaults to :class:`UsvNavConfig()` (RTK).
        """
        self.config = config if config is not None else UsvNavConfig()

    def measure(
        self,
        usv_pos_world: np.ndarray,
        usv_rpy_rad: np.ndarray,
        random: np.random.RandomState,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Noisy GNSS position (m, world) and attitude (rad) from the true pose.

        Returns:
            ``(gps_pos_world (3,), measured_rpy_rad (3,))``.
        """
        cfg = self.config
        pos = check_vec3("usv_pos_world", usv_pos_world)
        rpy = check_vec3("usv_rpy_rad", usv_rpy_rad)
        e = random.standard_normal(6)
        std_pos = np.array([cfg.gps_horizontal_std_m] * 2 + [cfg.gps_vertical_std_m])
        std_att = np.array([cfg.roll_pitch_std_rad] * 2 + [cfg.heading_std_rad])
        return pos + std_pos * e[:3], rpy + std_att * e[3:]


@dataclass(frozen=True)
class AuvNavConfig:
    """Dead-reckoning sensors of every AUV, fused by the EKF."""

    dvl_std_m_s: float = positive(0.02, allow_zero=True, message=MUST_BE_FINITE)
    """DVL velocity-over-ground error std per axis (m/s): ~0.2-1 % of speed for a Nortek
    DVL1000-class unit, taken as 0.02 m/s."""
    depth_std_m: float = positive(0.05, allow_zero=True, message=MUST_BE_FINITE)
    """Pressure depth error std (m): Bar30 +-2 mbar ~ 0.02 m; 0.05 m with calibration error."""
    heading_std_rad: float = positive(math.radians(1.0), allow_zero=True, message=MUST_BE_FINITE)
    """AHRS heading error std (rad): 1 deg, the order of a MEMS AHRS's magnetic heading."""

    def __post_init__(self) -> None:
        validate_fields(self)


class AuvNavSensors:
    """DVL (velocity over ground, world frame through the AHRS), depth and AHRS heading."""

    def __init__(self, config: AuvNavConfig | None = None) -> None:
        self.config = config if config is not None else AuvNavConfig()

    def velocity(self, v_world_m_s: np.ndarray, random: np.random.RandomState) -> np.ndarray:
        """Noisy DVL velocities (m/s, world), (N, 3)."""
        v = np.asarray(v_world_m_s, float)
        return v + random.normal(0.0, self.config.dvl_std_m_s, size=v.shape)

    def heading(self, yaw_rad: np.ndarray, random: np.random.RandomState) -> np.ndarray:
        """Noisy AHRS headings (rad), (N,)."""
        yaw = np.asarray(yaw_rad, float)
        return yaw + random.normal(0.0, self.config.heading_std_rad, yaw.shape[0])

    def depth(self, z_m: np.ndarray, random: np.random.RandomState) -> np.ndarray:
        """Noisy depth readings as heights z (m, z up), (N,)."""
        z = np.asarray(z_m, float)
        return z + random.normal(0.0, self.config.depth_std_m, size=z.shape[0])

"""Sensing: underwater acoustics, the USBL, the AUV EKF and the navigation sensors.

* :mod:`~usvauv_mj.sensing.acoustics` — absorption, spreading, ambient noise (shared by the
  USBL and the sensor nodes' uplink);
* :mod:`~usvauv_mj.sensing.usbl` — the array-frame USBL measurement and its estimator;
* :mod:`~usvauv_mj.sensing.ekf` — the per-AUV EKF (USBL + DVL + depth);
* :mod:`~usvauv_mj.sensing.navigation` — GNSS and attitude of the USV; DVL, depth and AHRS
  of the AUVs;
* :mod:`~usvauv_mj.sensing.ping` — all of the above for one ping of every AUV in one compiled
  call (the task's), with the NumPy code it reproduces as its oracle.
"""

from usvauv_mj.sensing.acoustics import (
    SOUND_SPEED_M_S,
    ambient_noise_psd_db,
    thorp_absorption_db_per_km,
    transmission_loss_db,
)
from usvauv_mj.sensing.ekf import AuvEkf, AuvEkfConfig
from usvauv_mj.sensing.navigation import (
    GPS_PRESETS,
    AuvNavConfig,
    AuvNavSensors,
    UsvNavConfig,
    UsvNavSensors,
    rotation_world_body,
)
from usvauv_mj.sensing.usbl import (
    HYDROPHONE_SPACING_M,
    USBL_FREQUENCIES_HZ,
    Usbl,
    UsblConfig,
    UsblMeasurement,
    phase_difference_rad,
)

__all__ = [
    "SOUND_SPEED_M_S",
    "HYDROPHONE_SPACING_M",
    "USBL_FREQUENCIES_HZ",
    "GPS_PRESETS",
    "Usbl",
    "UsblConfig",
    "UsblMeasurement",
    "UsvNavConfig",
    "UsvNavSensors",
    "AuvNavConfig",
    "AuvNavSensors",
    "AuvEkf",
    "AuvEkfConfig",
    "thorp_absorption_db_per_km",
    "ambient_noise_psd_db",
    "transmission_loss_db",
    "phase_difference_rad",
    "rotation_world_body",
]

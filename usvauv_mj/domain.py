"""The operating domain: the 200 m x 200 m area over 120 m of water (paper Table II).

One :class:`Domain` is the single source of the area and depth: the scene's seabed, the
planner's search area, the sea fields' grids, the sensor field, the observation's
normalisation ``||b||`` (eq. 21), the border flags and the log's scene all read it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvauv_mj.validate import check

__all__ = ["Domain", "DOMAIN", "MAX_AUVS"]

#: Paper: N = 1..4 AUVs (USBL frequencies 12/14/16/18 kHz).
MAX_AUVS = 4


@dataclass(frozen=True)
class Domain:
    """A rectangular area ``[0, x_m] x [0, y_m]`` (world x, y; m) over water ``depth_m`` deep;
    the free surface at z = 0, the seabed plane at z = -depth_m (MuJoCo z up)."""

    x_m: float = 200.0
    """Extent along world x (m); paper Table II."""
    y_m: float = 200.0
    """Extent along world y (m); paper Table II."""
    depth_m: float = 120.0
    """Water depth (m); paper Table II."""

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "depth_m"):
            v = getattr(self, name)
            check(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                  and v > 0, name, v, "a finite length > 0 (m)")

    @property
    def area(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``((0, x_m), (0, y_m))`` (m)."""
        return ((0.0, float(self.x_m)), (0.0, float(self.y_m)))

    @property
    def center_xy(self) -> tuple[float, float]:
        """Centre of the area (m)."""
        return (self.x_m / 2.0, self.y_m / 2.0)

    @property
    def diagonal_m(self) -> float:
        """``||b||`` with ``b = [X_max, Y_max]`` (m): the normaliser of eq. 21."""
        return math.hypot(self.x_m, self.y_m)

    @property
    def seabed_z_m(self) -> float:
        """Height of the seabed (m, z up)."""
        return -float(self.depth_m)

    def outside(self, xy: np.ndarray) -> np.ndarray:
        """Whether each horizontal position (..., 2) lies outside the area (bool, (...))."""
        xy = np.asarray(xy, float)
        x, y = xy[..., 0], xy[..., 1]
        return (x < 0) | (x > self.x_m) | (y < 0) | (y > self.y_m)


#: The paper's domain.
DOMAIN = Domain()

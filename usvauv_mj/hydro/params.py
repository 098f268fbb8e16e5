"""Hydrodynamic parameters of the vehicles (frozen dataclasses, SI units, sources cited).

All matrices are diagonal and written as positive 6-vectors in the order
(surge, sway, heave, roll, pitch, yaw); Fossen writes them with negative signs
(e.g. X_udot = -6.36 kg); here ``added_mass[0] = 6.36`` means M_A[0, 0] = 6.36 kg.
Diagonal matrices are the same in Fossen's FRD body frame and MuJoCo's FLU body frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "WaterParams",
    "RigidBodyHydro",
    "HullHydro",
    "BLUEROV2_HEAVY",
    "OTTER_USV",
    "SEAWATER",
]


def _vec(name: str, value, n: int, nonneg: bool = True) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got {arr.shape[0]}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if nonneg and np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0 (positive-number convention), got {value!r}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class WaterParams:
    """Properties of the water shared by every vehicle."""

    density_kg_m3: float = 1025.0
    """Sea-water density (kg/m^3); 1025 is the standard value used by Fossen (2021) §4.1."""

    def __post_init__(self) -> None:
        from usvauv_mj.safeio import check_field_types

        check_field_types(self)  # types first: a TypeError naming the field
        if not (900.0 <= self.density_kg_m3 <= 1100.0):
            raise ValueError(
                f"density_kg_m3 = {self.density_kg_m3} outside the range of water [900, 1100]"
            )


SEAWATER = WaterParams()


@dataclass(frozen=True)
class RigidBodyHydro:
    """A fully submerged rigid vehicle (Fossen 2021, ch. 6-8).

    Buoyancy rho*g*V_sub acts at ``r_cob_body_m``; the vehicle is treated as submerged by the
    fraction clamp((eta - (z_cob - height/2)) / height, 0, 1), which also scales damping and
    fluid inertia so a vehicle that breaks the surface loses them smoothly.
    """

    volume_m3: float
    """Displaced volume when fully submerged (m^3)."""
    height_m: float
    """Vertical extent used for partial submergence at the surface (m)."""
    r_cob_body_m: tuple[float, float, float]
    """Centre of buoyancy in the body frame, FLU (m)."""
    added_mass: tuple[float, ...]
    """diag(M_A) (kg, kg, kg, kg m^2, kg m^2, kg m^2)."""
    linear_damping: tuple[float, ...]
    """diag(D_l) (N s/m, ..., N m s/rad)."""
    quadratic_damping: tuple[float, ...]
    """diag(D_q) (N s^2/m^2, ..., N m s^2/rad^2)."""

    def __post_init__(self) -> None:
        from usvauv_mj.safeio import check_field_types

        check_field_types(self)  # types first: a TypeError naming the field
        if not (self.volume_m3 > 0 and np.isfinite(self.volume_m3)):
            raise ValueError(f"volume_m3 must be > 0, got {self.volume_m3}")
        if not (self.height_m > 0 and np.isfinite(self.height_m)):
            raise ValueError(f"height_m must be > 0, got {self.height_m}")
        object.__setattr__(self, "r_cob_body_m", _vec("r_cob_body_m", self.r_cob_body_m, 3, False))
        for name in ("added_mass", "linear_damping", "quadratic_damping"):
            object.__setattr__(self, name, _vec(name, getattr(self, name), 6))


@dataclass(frozen=True)
class HullHydro:
    """A surface hull floating on eta(x, y, t), its buoyancy summed over vertical columns.

    Each column is a prism of waterplane area ``column_area_m2`` and height
    ``column_height_m`` whose bottom sits at a body-frame point; it is submerged to the local
    surface elevation, so the hull heaves, rolls and pitches with the waves (strip theory for
    the hydrostatics, Fossen 2021 §4.2). Damping and added mass scale with the submerged
    volume over ``design_volume_m3`` (capped at 1).
    """

    columns_body_m: tuple[tuple[float, float, float], ...]
    """Column bottoms in the body frame, FLU (m)."""
    column_area_m2: float
    """Waterplane area of one column (m^2)."""
    column_height_m: float
    """Height of every column (m)."""
    design_volume_m3: float
    """Displaced volume at the design draft (m^3): mass / density."""
    added_mass: tuple[float, ...]
    linear_damping: tuple[float, ...]
    quadratic_damping: tuple[float, ...]

    def __post_init__(self) -> None:
        from usvauv_mj.safeio import check_field_types

        check_field_types(self)  # types first: a TypeError naming the field
        cols = np.asarray(self.columns_body_m, dtype=float)
        if cols.ndim != 2 or cols.shape[1] != 3 or len(cols) < 3:
            raise ValueError(f"columns_body_m must be (n >= 3, 3), got shape {cols.shape}")
        object.__setattr__(self, "columns_body_m", tuple(map(tuple, cols.tolist())))
        for name in ("column_area_m2", "column_height_m", "design_volume_m3"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ValueError(f"{name} must be > 0, got {v}")
        for name in ("added_mass", "linear_damping", "quadratic_damping"):
            object.__setattr__(self, name, _vec(name, getattr(self, name), 6))

    @property
    def volume_m3(self) -> float:
        """Displaced volume with every column fully submerged (m^3)."""
        return len(self.columns_body_m) * self.column_area_m2 * self.column_height_m


# BlueROV2 Heavy: von Benzon, Sorensen, Uth, Ouerghi, Thomsen & Bjerrum (2022), "An open-source
# benchmark simulator: control of a BlueROV2 underwater robot", J. Mar. Sci. Eng. 10(12):1898,
# Table 1 (SPEC §3): V = 0.0134 m^3, r_B 0.01 m above r_G, added mass and damping as below.
# Height 0.254 m: Blue Robotics BlueROV2 Heavy technical details (254 mm).
BLUEROV2_HEAVY = RigidBodyHydro(
    volume_m3=0.0134,
    height_m=0.254,
    r_cob_body_m=(0.0, 0.0, 0.01),
    added_mass=(6.36, 7.12, 18.69, 0.189, 0.135, 0.222),
    linear_damping=(13.7, 0.0, 33.0, 0.0, 0.8, 0.0),
    quadratic_damping=(141.0, 217.0, 190.0, 1.19, 0.47, 1.5),
)


def _otter_columns(n_per_pontoon: int = 8) -> tuple[tuple[float, float, float], ...]:
    # Two pontoons of length 2.0 m centred at y = +-0.395 m (Fossen's Otter USV,
    # PythonVehicleSimulator otter.py: L = 2.0 m, B = 1.08 m, B_pont = 0.25 m, y_pont = 0.395 m),
    # column bottoms at the keel, z = -0.10 m below the body origin.
    xs = -1.0 + (np.arange(n_per_pontoon) + 0.5) * 2.0 / n_per_pontoon
    return tuple((float(x), y, -0.10) for y in (0.395, -0.395) for x in xs)


_OTTER_MASS_KG = 55.0  # Fossen's Otter, otter.py: m = 55 kg (no payload)
_OTTER_COLUMNS = _otter_columns()
# Waterplane area per column: B_pont * (L / n) * C_w with an assumed waterplane coefficient
# C_w = 0.62 for the rounded pontoons (our choice); the design draft is then
# V / (16 * area) = 0.087 m, far below the 0.35 m column height.
_OTTER_COL_AREA = 0.25 * (2.0 / 8) * 0.62

OTTER_USV = HullHydro(
    columns_body_m=_OTTER_COLUMNS,
    column_area_m2=_OTTER_COL_AREA,
    column_height_m=0.35,
    design_volume_m3=_OTTER_MASS_KG / SEAWATER.density_kg_m3,
    # Added mass, Fossen's Otter (otter.py): Xudot = 0.1 m, Yvdot = 1.5 m, Zwdot = 1.0 m,
    # Kpdot = 0.2 Ix, Mqdot = 0.8 Iy, Nrdot = 1.7 Iz with Ix = 10.3, Iy = Iz = 13.75 kg m^2.
    added_mass=(5.5, 82.5, 55.0, 2.06, 11.0, 23.4),
    # Linear damping: surge 77.5 N s/m (Otter: Xu = m_tot / T_surge ... ~ 24.4 g / U_max with
    # U_max = 3.08 m/s); sway 150; heave/roll/pitch from a damping ratio zeta = 0.2 at the
    # hydrostatic natural frequencies (2 zeta omega (M + A)); yaw 30 N m s/rad.
    linear_damping=(77.5, 150.0, 330.0, 44.0, 91.0, 30.0),
    quadratic_damping=(20.0, 100.0, 100.0, 5.0, 5.0, 20.0),
)

# Keep the mass the USV's buoyancy was sized for next to it, for the model README and tests.
OTTER_MASS_KG = _OTTER_MASS_KG

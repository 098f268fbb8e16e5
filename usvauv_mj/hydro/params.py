"""Hydrodynamic parameters of the vehicles (frozen dataclasses, SI units, sources cited).

All matrices are diagonal and written as positive 6-vectors in the order
(surge, sway, heave, roll, pitch, yaw); Fossen writes them with negative signs
(e.g. X_udot = -6.36 kg); here ``added_mass[0] = 6.36`` means M_A[0, 0] = 6.36 kg.
Diagonal matrices are the same in Fossen's FRD body frame and MuJoCo's FLU body frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usvauv_mj.validate import GOT, constrained, in_range, positive, validate_fields

__all__ = [
    "WaterParams",
    "RigidBodyHydro",
    "HullHydro",
    "BLUEROV2_HEAVY",
    "OTTER_USV",
    "OTTER_MASS_KG",
    "otter_rigid_body",
    "otter_crossflow_cd",
    "section_coefficients",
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

    density_kg_m3: float = in_range(
        900.0, 1100.0, 1025.0, message="{name} = {value} outside the range of water {expected}",
        expected="[900, 1100]")
    """Sea-water density (kg/m^3); 1025 is the standard value used by Fossen (2021) §4.1."""

    def __post_init__(self) -> None:
        validate_fields(self)


SEAWATER = WaterParams()


@dataclass(frozen=True)
class RigidBodyHydro:
    """A fully submerged rigid vehicle (Fossen 2021, ch. 6-8).

    Buoyancy rho*g*V_sub acts at ``r_cob_body_m``; the vehicle is treated as submerged by the
    fraction clamp((eta - (z_cob - height/2)) / height, 0, 1), which also scales damping and
    fluid inertia so a vehicle that breaks the surface loses them smoothly.
    """

    volume_m3: float = positive(message=GOT)
    """Displaced volume when fully submerged (m^3)."""
    height_m: float = positive(message=GOT)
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
        validate_fields(self)
        object.__setattr__(self, "r_cob_body_m", _vec("r_cob_body_m", self.r_cob_body_m, 3, False))
        for name in ("added_mass", "linear_damping", "quadratic_damping"):
            object.__setattr__(self, name, _vec(name, getattr(self, name), 6))


def section_coefficients(fullness: float) -> tuple[float, ...]:
    """Coefficients c0..c4 of a column's section a(eta)/a_w = sum c_i eta^i, eta = h / T.

    ``fullness`` is the column's volume below the section height T over a_w T (a sectional
    block-over-waterplane coefficient): 1 is a prism, 1/2 a V (area linear in h), 1/(p + 1)
    a section growing as eta^p; above 1 the section narrows upward (a bulb, area at the keel
    2 fullness - 1 times the waterline's). Between 1/5 and 1/2 two neighbouring powers are
    mixed; in [1/2, 3/2] the section is linear. Polynomials keep the kernel free of ``pow``.

    Raises:
        ValueError: ``fullness`` outside [0.2, 1.5].
    """
    r = float(fullness)
    if not 0.2 <= r <= 1.5:
        raise ValueError(f"fullness = {fullness!r}; expected a section coefficient in [0.2, 1.5]")
    c = [0.0] * 5
    if r >= 0.5:
        c[0], c[1] = 2.0 * r - 1.0, 2.0 - 2.0 * r
        return tuple(c)
    for p in (1, 2, 3):
        hi, lo = 1.0 / (p + 1), 1.0 / (p + 2)
        if lo <= r <= hi:
            w = (r - lo) / (hi - lo)
            c[p], c[p + 1] = w, 1.0 - w
            return tuple(c)
    raise AssertionError("unreachable")  # pragma: no cover


def _float_array(name: str, value) -> np.ndarray:
    """``value`` as a float array, or a ValueError that names the field."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}; expected numbers") from None


@dataclass(frozen=True)
class HullHydro:
    """A surface hull floating on eta(x, y, t), its buoyancy summed over vertical columns.

    Each column stands on a body-frame point (its keel) and is submerged to the local surface
    elevation, so the hull heaves, rolls and pitches with the waves (strip theory for the
    hydrostatics, Fossen 2021 §4.2). A column's cross-section a(h) grows from the keel as the
    polynomial ``column_sections`` up to ``section_height_m`` (where it equals the waterline
    area ``column_area_m2``) and is wall-sided above, up to ``column_height_m``; its buoyancy
    acts at the centroid of its submerged part, on the column's (body-fixed) axis. Damping and
    added mass scale with the submerged volume over ``design_volume_m3`` (capped at 1), as does
    the cross-flow drag (Fossen 2021 §6.7, eq. 6.114) over ``crossflow_length_m`` centred on
    the body origin, summed as Fossen's gnc.py ``crossFlowDrag`` does: ``crossflow_strips`` + 1
    stations from -L/2 to L/2, each weighted L / ``crossflow_strips``. With its 20 strips the
    end stations' full weight makes the sway force 5 % and the yaw moment 15.5 % larger than
    the exact integral; we keep its sum so the vehicle turns like Otter.
    """

    columns_body_m: tuple[tuple[float, float, float], ...]
    """Column keels in the body frame, FLU (m)."""
    column_area_m2: tuple[float, ...] | float
    """Waterline area of each column (m^2), or one value for all."""
    column_height_m: float = positive(message=GOT)
    """Height of every column, keel to top (m)."""
    design_volume_m3: float = positive(message=GOT)
    """Displaced volume at the design draft (m^3): mass / density."""
    added_mass: tuple[float, ...]
    linear_damping: tuple[float, ...]
    quadratic_damping: tuple[float, ...]
    column_sections: tuple[tuple[float, ...], ...] | None = None
    """Per column, c0..c4 of a(h)/a_w = sum c_i (h/T)^i (default: prisms)."""
    section_height_m: float | None = None
    """T of the section polynomial (m); default ``column_height_m``."""
    crossflow_length_m: float = positive(0.0, allow_zero=True, message=GOT)
    """Length over which the cross-flow drag is integrated (m); 0 = no cross-flow drag."""
    crossflow_draft_m: float = positive(0.0, allow_zero=True, message=GOT)
    """Draft in the cross-flow drag (m)."""
    crossflow_cd: float = positive(0.0, allow_zero=True, message=GOT)
    """2-D cross-flow drag coefficient (-)."""
    crossflow_strips: int = constrained(20, ge=1, kinds=(int,), expected="an integer >= 1",
                                        message="{name} must be {expected}, got {value!r}")
    """Number of strips of the cross-flow sum (it has this many + 1 stations)."""

    def __post_init__(self) -> None:
        validate_fields(self)  # the types, then the heights, volume and cross-flow in range
        cols = _float_array("columns_body_m", self.columns_body_m)
        if cols.ndim != 2 or cols.shape[1] != 3 or len(cols) < 3:
            raise ValueError(f"columns_body_m must be (n >= 3, 3), got shape {cols.shape}")
        n = len(cols)
        object.__setattr__(self, "columns_body_m", tuple(map(tuple, cols.tolist())))
        area = _float_array("column_area_m2", self.column_area_m2)
        if area.ndim > 1 or area.size not in (1, n):
            raise ValueError(f"column_area_m2 must be one value or {n} (one per column), "
                             f"got shape {area.shape}")
        area = np.broadcast_to(area, (n,))
        if not np.all(np.isfinite(area) & (area > 0)):
            raise ValueError(f"column_area_m2 must be > 0 for every column, got {area}")
        object.__setattr__(self, "column_area_m2", tuple(float(a) for a in area))
        sh = self.column_height_m if self.section_height_m is None else self.section_height_m
        if not (0 < sh <= self.column_height_m):
            raise ValueError(
                f"section_height_m = {sh}; expected in (0, column_height_m={self.column_height_m}]"
            )
        object.__setattr__(self, "section_height_m", float(sh))
        sec = (np.tile([1.0, 0, 0, 0, 0], (n, 1)) if self.column_sections is None
               else _float_array("column_sections", self.column_sections))
        if sec.shape != (n, 5) or not np.all(np.isfinite(sec)):
            raise ValueError(f"column_sections must be ({n}, 5) finite, got shape {sec.shape}")
        eta = np.linspace(0.0, 1.0, 11)
        prof = np.polynomial.polynomial.polyval(eta, sec.T)
        if np.any(prof < -1e-12) or not np.allclose(prof[:, -1], 1.0):
            raise ValueError("column_sections must be >= 0 on [0, 1] and equal 1 at eta = 1")
        object.__setattr__(self, "column_sections", tuple(map(tuple, sec.tolist())))
        for name in ("added_mass", "linear_damping", "quadratic_damping"):
            object.__setattr__(self, name, _vec(name, getattr(self, name), 6))

    def column_volume_m3(self, k: int, s_m: float) -> tuple[float, float]:
        """Submerged volume (m^3) of column k at depth ``s_m`` and its centroid height above
        the keel (m) (the NumPy twin of the kernel's column law)."""
        a, T, c = self.column_area_m2[k], self.section_height_m, self.column_sections[k]
        s = min(max(s_m, 0.0), self.column_height_m)
        e = min(s, T) / T
        v = a * T * sum(ci * e ** (i + 1) / (i + 1) for i, ci in enumerate(c))
        q = a * T * T * sum(ci * e ** (i + 2) / (i + 2) for i, ci in enumerate(c))
        if s > T:
            v += a * (s - T)
            q += a * 0.5 * (s * s - T * T)
        return v, (q / v if v > 0 else 0.0)

    @property
    def volume_m3(self) -> float:
        """Displaced volume with every column fully submerged (m^3)."""
        return sum(self.column_volume_m3(k, self.column_height_m)[0]
                   for k in range(len(self.columns_body_m)))


# BlueROV2 Heavy: von Benzon, Sorensen, Uth, Ouerghi, Thomsen & Bjerrum (2022), "An open-source
# benchmark simulator: control of a BlueROV2 underwater robot", J. Mar. Sci. Eng. 10(12):1898,
# Table 1: V = 0.0134 m^3, r_B 0.01 m above r_G, added mass and damping as below.
# Height 0.254 m: Blue Robotics BlueROV2 Heavy technical details (254 mm).
BLUEROV2_HEAVY = RigidBodyHydro(
    volume_m3=0.0134,
    height_m=0.254,
    r_cob_body_m=(0.0, 0.0, 0.01),
    added_mass=(6.36, 7.12, 18.69, 0.189, 0.135, 0.222),
    linear_damping=(13.7, 0.0, 33.0, 0.0, 0.8, 0.0),
    quadratic_damping=(141.0, 217.0, 190.0, 1.19, 0.47, 1.5),
)


# -- Fossen's Otter USV --------------------------------------------------------------------
# Every number below is transcribed from T. I. Fossen's PythonVehicleSimulator,
# src/python_vehicle_simulator/vehicles/otter.py (last changed in commit 61a8f41, 2024-03-11;
# repository state c717e07, 2025-05-13) and lib/gnc.py (crossFlowDrag, Hoerner; commit
# 445c588, 2022-05-09), without payload (the peer comparison's: mp = 0). Fossen's frame is
# NED/FRD with the CO midships on the still waterline; ours is FLU with the same CO.
OTTER_G_M_S2 = 9.81  # otter.py: g
OTTER_MASS_KG = 55.0  # otter.py: m
OTTER_LENGTH_M = 2.0  # otter.py: L
OTTER_BEAM_M = 1.08  # otter.py: B
OTTER_PONTOON_BEAM_M = 0.25  # otter.py: B_pont
OTTER_PONTOON_Y_M = 0.395  # otter.py: y_pont (centre line to the waterline centroid)
OTTER_CW = 0.75  # otter.py: Cw_pont, waterline area coefficient
OTTER_CB = 0.4  # otter.py: Cb_pont, block coefficient
OTTER_RG_FLU_M = (0.2, 0.0, 0.2)  # otter.py: rg = [0.2, 0, -0.2] (NED): CG forward and up
OTTER_LCF_M = -0.2  # otter.py: LCF, the centre of flotation 0.2 m aft of the CO
OTTER_U_MAX_M_S = 6 * 0.5144  # otter.py: Umax = 6 knots
OTTER_T_SWAY_S = 1.0  # otter.py: T_sway
OTTER_T_YAW_S = 1.0  # otter.py: T_yaw
OTTER_ZETA = (0.3, 0.2, 0.4)  # otter.py: relative damping in heave, roll, pitch
OTTER_YAW_QUADRATIC = 10.0  # otter.py: tau_damp[5] -= 10 D[5,5] |r| r
OTTER_BOLLARD_KGF = (24.4, 13.6)  # otter.py: bollard pull forward / reverse of the pair (kgf)
OTTER_K_PROP = (0.02216 / 2, 0.01289 / 2)  # otter.py: k_pos, k_neg of one propeller (N s^2)
OTTER_T_N_S = 0.1  # otter.py: T_n, propeller shaft-speed time constant
OTTER_HOERNER = (  # gnc.py Hoerner: (B / 2T, C_D) of Hoerner's cross-flow drag curve
    (0.0109, 0.1766, 0.3530, 0.4519, 0.4728, 0.4929, 0.4933, 0.5585, 0.6464, 0.8336,
     0.9880, 1.3081, 1.6392, 1.8600, 2.3129, 2.6000, 3.0088, 3.4508, 3.7379, 4.0031),
    (1.9661, 1.9657, 1.8976, 1.7872, 1.5837, 1.2786, 1.2108, 1.0836, 0.9986, 0.8796,
     0.8284, 0.7599, 0.6914, 0.6571, 0.6307, 0.5962, 0.5868, 0.5859, 0.5599, 0.5593),
)


def _skew(a) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def otter_rigid_body(rho: float = SEAWATER.density_kg_m3) -> dict:
    """Otter's rigid-body and hydrodynamic matrices at the CO, FLU (Fossen 2021, ch. 3-6).

    otter.py builds Ig = Ig_CG - m S(r_g)^2 (the inertia shifted to the CO) and then
    MRB = H(r_g)^T diag(m I, Ig) H(r_g), which shifts the rotational block once more: its
    M22 = Ig_CG - 2 m S(r_g)^2. We keep its matrices so the comparison is like for like: the
    inertia about the CG that MuJoCo gets is ``inertia_cg`` = Ig_CG - m S(r_g)^2.

    Returns:
        A dict with ``mass``, ``r_g`` (FLU), ``inertia_cg`` (3 x 3, FLU), ``mass_matrix``
        (6 x 6 at the CO, rigid + added), ``added_mass`` (6,), ``linear_damping`` (6,),
        ``draft``, ``volume``, ``G33``, ``G44``, ``G55``, ``KB``, ``I_T``, ``I_L`` (SI).
    """
    m, L, B, g = OTTER_MASS_KG, OTTER_LENGTH_M, OTTER_BEAM_M, OTTER_G_M_S2
    rg = np.asarray(OTTER_RG_FLU_M)
    Sg = _skew(rg)
    ig_cg = m * np.diag([(0.4 * B) ** 2, (0.25 * L) ** 2, (0.25 * L) ** 2])
    inertia_cg = ig_cg - m * Sg @ Sg
    mrb = np.zeros((6, 6))
    mrb[:3, :3] = m * np.eye(3)
    mrb[:3, 3:] = -m * Sg
    mrb[3:, :3] = m * Sg
    mrb[3:, 3:] = inertia_cg - m * Sg @ Sg
    ma = np.array([0.1 * m, 1.5 * m, 1.0 * m, 0.2 * inertia_cg[0, 0], 0.8 * inertia_cg[1, 1],
                   1.7 * inertia_cg[2, 2]])
    M = mrb + np.diag(ma)
    nabla = m / rho
    draft = nabla / (2 * OTTER_CB * OTTER_PONTOON_BEAM_M * L)
    bp, cw, yp = OTTER_PONTOON_BEAM_M, OTTER_CW, OTTER_PONTOON_Y_M
    aw = cw * L * bp
    i_t = 2 / 12 * L * bp**3 * (6 * cw**3 / ((1 + cw) * (1 + 2 * cw))) + 2 * aw * yp**2
    i_l = 0.8 * 2 / 12 * bp * L**3
    kb = (5 * draft / 2 - 0.5 * nabla / (L * bp)) / 3
    kg = draft + rg[2]
    g33 = rho * g * 2 * aw
    g44 = rho * g * nabla * (kb + i_t / nabla - kg)
    g55 = rho * g * nabla * (kb + i_l / nabla - kg)
    w = np.sqrt([g33 / M[2, 2], g44 / M[3, 3], g55 / M[4, 4]])
    zeta = np.asarray(OTTER_ZETA)
    d = np.array([OTTER_BOLLARD_KGF[0] * g / OTTER_U_MAX_M_S, M[1, 1] / OTTER_T_SWAY_S,
                  *(2 * zeta * w * np.diag(M)[2:5]), M[5, 5] / OTTER_T_YAW_S])
    return dict(mass=m, r_g=rg, inertia_cg=inertia_cg, mass_matrix=M, added_mass=ma,
                linear_damping=d, draft=draft, volume=nabla, G33=g33, G44=g44, G55=g55,
                KB=kb, I_T=i_t, I_L=i_l, waterplane_area=2 * aw)


def otter_crossflow_cd(draft_m: float) -> float:
    """Hoerner's 2-D cross-flow drag coefficient at B_pont / 2T (gnc.py ``Hoerner``)."""
    return float(np.interp(OTTER_PONTOON_BEAM_M / (2 * draft_m), *OTTER_HOERNER))


def _otter_columns(n_per_pontoon: int = 8):
    """Columns whose still-water hydrostatics are Otter's (draft, G33, G44, G55, LCF, LCB).

    otter.py puts the centre of flotation 0.2 m aft of the CO and the CG 0.2 m forward of it,
    and floats level at eta = 0, so its centre of buoyancy is under the CG: its hull carries
    more waterplane aft and more volume forward. The columns do the same with smooth
    distributions along x (one closed form, no fitting): waterline areas a(x) ~ 1 + alpha x +
    gamma (x^2 - <x^2>) give the total 2 C_w L B_pont, the LCF and the I_L about it; volumes
    v(x) ~ a(x) / abar + (beta - alpha) x give the displaced volume with its centroid under
    the CG; each column's section polynomial then has the fullness v / (a T). Columns sit at
    y = +-sqrt(I_T / A_w), so the waterplane's transverse inertia is Otter's I_T.
    """
    hull = otter_rigid_body()
    T, area, nabla = hull["draft"], hull["waterplane_area"], hull["volume"]
    x = -1.0 + (np.arange(n_per_pontoon) + 0.5) * 2.0 / n_per_pontoon  # pontoon 2 m long
    m2, m4 = np.mean(x**2), np.mean(x**4)
    lcf, lcb = OTTER_LCF_M, OTTER_RG_FLU_M[0]
    alpha = lcf / m2
    # I_L / A_w = <shape_a (x - lcf)^2> = m2 + lcf^2 - 2 lcf alpha m2 + gamma (m4 - m2^2)
    gamma = (hull["I_L"] / area - m2 - lcf**2 + 2 * lcf * alpha * m2) / (m4 - m2**2)
    shape_a = 1 + alpha * x + gamma * (x**2 - m2)
    beta = lcb / m2
    shape_v = shape_a + (beta - alpha) * x
    a = area / (2 * n_per_pontoon) * shape_a
    v = nabla / (2 * n_per_pontoon) * shape_v
    y = float(np.sqrt(hull["I_T"] / area))
    cols, areas, sections = [], [], []
    for side in (y, -y):
        for xi, ai, vi in zip(x, a, v, strict=True):
            cols.append((float(xi), side, -T))
            areas.append(float(ai))
            sections.append(section_coefficients(vi / (ai * T)))
    return tuple(cols), tuple(areas), tuple(sections)


_OTTER = otter_rigid_body()
_OTTER_COLS, _OTTER_AREAS, _OTTER_SECTIONS = _otter_columns()

OTTER_USV = HullHydro(
    columns_body_m=_OTTER_COLS,
    column_area_m2=_OTTER_AREAS,
    column_sections=_OTTER_SECTIONS,
    section_height_m=_OTTER["draft"],
    # keel to deck: 0.35 m, the hull height of the model's geometry (ours)
    column_height_m=0.35,
    design_volume_m3=_OTTER["volume"],
    added_mass=tuple(_OTTER["added_mass"]),
    linear_damping=tuple(_OTTER["linear_damping"]),
    # otter.py's only quadratic term: yaw, 10 D[5,5] |r| r; the rest is cross-flow drag
    quadratic_damping=(0.0, 0.0, 0.0, 0.0, 0.0,
                       OTTER_YAW_QUADRATIC * float(_OTTER["linear_damping"][5])),
    crossflow_length_m=OTTER_LENGTH_M,
    crossflow_draft_m=_OTTER["draft"],
    crossflow_cd=otter_crossflow_cd(_OTTER["draft"]),
    crossflow_strips=20,
)

"""Fisher information of the USBL phase differences (paper eqs. 1-5) and the planning criteria.

For AUV ``k`` at horizontal offset ``(dx, dy) = (x_k - x, y_k - y)`` and vertical offset
``dz = z_k - z`` from the USV (a level array, as in the paper), with ``S = |(dx, dy, dz)|`` and
``a_k = 2 pi f_k d / c``, the measurement is ``h_k = a_k [dx, dy] / S`` (eqs. 2-3). Its
Jacobian with respect to the USV's horizontal position ``X = [x, y]`` is

    dh_k/dX = -(a_k / S^3) [[S^2 - dx^2, -dx dy], [-dx dy, S^2 - dy^2]],

the same matrix with a ``+`` sign with respect to the AUV's horizontal position (the sign
cancels in ``J``). With ``u_k ~ N(0, sigma^2 I)`` the per-AUV FIM is
``J_k = G_k^T G_k / sigma^2`` (eqs. 4-5). Its closed form,
``J_k = a_k^2 / (sigma^2 S^2) P^2`` with ``P = I - [dx, dy]^T [dx, dy] / S^2``, gives
``det J_k = a_k^4 dz^4 / (sigma^4 S^8)`` and ``trace J_k^-1 = sigma^2 S^2 (1 + S^4/dz^4) / a_k^2``,
which the tests use as oracles. The paper's eqs. (6)-(7) are not this determinant;
its toolkit measured ``p_k`` from the origin and used one frequency for all AUVs:
here offsets are from the USV and every AUV uses its own channel.

Criteria (``CRITERIA``), each with a cost to minimise:

* ``paper``: ``det(sum_k J_k)``, the paper's objective (maximise; cost ``-det``);
* ``dopt``: ``sum_k log det J_k`` (maximise; cost ``-sum log det``): D-optimal per AUV;
* ``aopt``: ``sum_k trace J_k^-1`` (minimise; cost itself): the sum of the AUVs' horizontal
  position Cramer-Rao bounds (m^2).

Singular geometry: ``J_k`` is singular only when ``dz = 0`` (AUV level with the array; directly
below the USV it is ``a^2/(sigma^2 S^2) I``, perfectly conditioned). ``dopt`` and ``aopt`` add
``REGULARISER * trace(J_k) / 2 * I`` to ``J_k`` (a relative Tikhonov term, 1e-12), so the cost
stays finite (large) instead of ``inf``/``nan``; ``paper`` needs none (a determinant of a PSD
matrix is a finite number >= 0).
"""

from __future__ import annotations

import math

import numpy as np

from usvauv_mj.sensing import HYDROPHONE_SPACING_M, SOUND_SPEED_M_S, phase_difference_rad

__all__ = [
    "CRITERIA",
    "CRITERION_SENSE",
    "REGULARISER",
    "phase_differences",
    "phase_jacobian",
    "fisher_information",
    "criterion_value",
    "criterion_cost",
    "criterion_cost_grid",
    "cost_from_fim",
    "validate_criterion",
]

#: Names of the planning criteria.
CRITERIA = ("paper", "dopt", "aopt")
#: Whether the criterion's natural value is maximised (+1) or minimised (-1).
CRITERION_SENSE = {"paper": 1, "dopt": 1, "aopt": -1}
#: Relative Tikhonov term added to each J_k for ``dopt``/``aopt`` (see the module docstring).
REGULARISER = 1e-12


def validate_criterion(criterion: str) -> str:
    """Returns ``criterion`` or raises ``ValueError`` naming the known ones."""
    if criterion not in CRITERIA:
        raise ValueError(f"unknown criterion {criterion!r}; known: {', '.join(CRITERIA)}")
    return criterion


def _check_inputs(
    usv_xyz: np.ndarray,
    auv_xyz: np.ndarray,
    frequency_hz: np.ndarray,
    sigma_rad: float | np.ndarray,
    sound_speed_m_s: float,
    spacing_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    usv = np.asarray(usv_xyz, dtype=float)
    if usv.shape != (3,):
        raise ValueError(f"usv_xyz must have shape (3,), got {usv.shape}")
    auv = _check_auv(auv_xyz)
    freq = _check_freq(frequency_hz, auv.shape[0])
    sigma = np.asarray(sigma_rad, dtype=float)
    if sigma.ndim > 1 or (sigma.ndim == 1 and sigma.shape[0] != auv.shape[0]):
        raise ValueError(
            f"sigma_rad must be a scalar or shape ({auv.shape[0]},), got {sigma.shape}"
        )
    if not np.all(np.isfinite(usv)):
        raise ValueError(f"usv_xyz = {usv.tolist()} contains NaN or inf")
    if not (np.all(np.isfinite(sigma)) and np.all(sigma > 0)):
        raise ValueError(f"sigma_rad = {sigma.tolist()} must be finite and > 0")
    for name, v in (("sound_speed_m_s", sound_speed_m_s), ("spacing_m", spacing_m)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} = {v!r} must be finite and > 0")
    return usv, auv, freq, sigma


def _check_auv(auv_xyz: np.ndarray) -> np.ndarray:
    auv = np.asarray(auv_xyz, dtype=float)
    if auv.ndim != 2 or auv.shape[1] != 3 or auv.shape[0] < 1:
        raise ValueError(f"auv_xyz must have shape (N, 3) with N >= 1, got {auv.shape}")
    if not np.all(np.isfinite(auv)):
        bad = np.flatnonzero(~np.all(np.isfinite(auv), axis=1)).tolist()
        raise ValueError(f"auv_xyz contains NaN or inf (AUV rows {bad})")
    return auv


def _check_freq(frequency_hz: np.ndarray, n: int) -> np.ndarray:
    freq = np.asarray(frequency_hz, dtype=float)
    if freq.shape != (n,):
        raise ValueError(f"frequency_hz must have shape ({n},) (one per AUV), got {freq.shape}")
    if not (np.all(np.isfinite(freq)) and np.all(freq > 0)):
        raise ValueError(f"frequency_hz = {freq.tolist()} must be finite and > 0")
    return freq


def phase_differences(
    usv_xyz: np.ndarray,
    auv_xyz: np.ndarray,
    frequency_hz: np.ndarray,
    sound_speed_m_s: float = SOUND_SPEED_M_S,
    spacing_m: float = HYDROPHONE_SPACING_M,
) -> np.ndarray:
    """``h_k(X)`` of eqs. (2)-(3) for a level array at ``usv_xyz``, (N, 2) rad."""
    usv = np.asarray(usv_xyz, dtype=float)
    auv = _check_auv(auv_xyz)
    return phase_difference_rad(auv - usv, frequency_hz, sound_speed_m_s, spacing_m)


def phase_jacobian(
    usv_xyz: np.ndarray,
    auv_xyz: np.ndarray,
    frequency_hz: np.ndarray,
    sound_speed_m_s: float = SOUND_SPEED_M_S,
    spacing_m: float = HYDROPHONE_SPACING_M,
) -> np.ndarray:
    """Analytic Jacobian ``G_k = dh_k / dX`` w.r.t. the USV's horizontal position ``X``.

    Args:
        usv_xyz: USV (array) position (m), (3,), world frame.
        auv_xyz: AUV positions (m), (N, 3), world frame.
        frequency_hz: Channel frequency of each AUV (Hz), (N,).
        sound_speed_m_s: Speed of sound ``c`` (m/s).
        spacing_m: Hydrophone spacing ``d`` (m).

    Returns:
        (N, 2, 2) rad/m; rows are (dphi_x, dphi_y), columns (x, y). The Jacobian w.r.t. the
        AUV's horizontal position is its negative.

    Raises:
        ValueError: on bad shapes or non-finite inputs.
    """
    usv, auv, freq, _ = _check_inputs(
        usv_xyz, auv_xyz, frequency_hz, 1.0, sound_speed_m_s, spacing_m
    )
    d = auv - usv
    s2 = np.sum(d * d, axis=1)
    s = np.sqrt(s2)
    a = 2.0 * np.pi * freq * spacing_m / sound_speed_m_s
    c = -a / (s2 * s)
    g = np.empty((auv.shape[0], 2, 2))
    g[:, 0, 0] = c * (s2 - d[:, 0] ** 2)
    g[:, 1, 1] = c * (s2 - d[:, 1] ** 2)
    g[:, 0, 1] = g[:, 1, 0] = -c * d[:, 0] * d[:, 1]
    return g


def fisher_information(
    usv_xyz: np.ndarray,
    auv_xyz: np.ndarray,
    frequency_hz: np.ndarray,
    sigma_rad: float | np.ndarray,
    sound_speed_m_s: float = SOUND_SPEED_M_S,
    spacing_m: float = HYDROPHONE_SPACING_M,
) -> np.ndarray:
    """Per-AUV FIM ``J_k = G_k^T G_k / sigma^2`` of the phase differences (eqs. 1-5).

    Args:
        usv_xyz: USV (array) position (m), (3,), world frame.
        auv_xyz: AUV positions (m), (N, 3), world frame.
        frequency_hz: Channel frequency of each AUV (Hz), (N,).
        sigma_rad: Phase-difference noise std (rad): a scalar (the paper's constant sigma) or
            one per AUV, (N,).
        sound_speed_m_s: Speed of sound ``c`` (m/s).
        spacing_m: Hydrophone spacing ``d`` (m).

    Returns:
        (N, 2, 2) FIM w.r.t. the horizontal position (1/m^2), symmetric PSD.

    Raises:
        ValueError: on bad shapes, NaN positions, non-positive sigma/frequency.
    """
    usv, auv, freq, sigma = _check_inputs(
        usv_xyz, auv_xyz, frequency_hz, sigma_rad, sound_speed_m_s, spacing_m
    )
    g = phase_jacobian(usv, auv, freq, sound_speed_m_s, spacing_m)
    inv_var = np.broadcast_to(1.0 / sigma**2, (auv.shape[0],))
    return np.einsum("nki,nkj->nij", g, g) * inv_var[:, None, None]


def _fim_entries(
    cand_xy: np.ndarray,
    usv_z: float | np.ndarray,
    auv: np.ndarray,
    scale2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """J_k entries (J00, J01, J11), each (P, N), for P candidate USV positions.

    ``usv_z`` is a scalar or (P, 1); ``scale2 = a_k^2 / sigma_k^2`` (N,). Pure numpy, no loop
    over candidates: closed-form entries of ``G^T G`` (G is symmetric).
    """
    dx = auv[:, 0] - cand_xy[:, 0, None]
    dy = auv[:, 1] - cand_xy[:, 1, None]
    dz2 = (auv[:, 2] - usv_z) ** 2
    dx2 = dx * dx
    dy2 = dy * dy
    dxy = dx * dy
    s2 = dx2 + dy2 + dz2
    w = scale2 / (s2 * s2 * s2)
    a = s2 - dx2
    b = s2 - dy2
    j00 = w * (a * a + dxy * dxy)
    j11 = w * (b * b + dxy * dxy)
    j01 = -w * dxy * (a + b)
    return j00, j01, j11


def cost_from_fim(j00: np.ndarray, j01: np.ndarray, j11: np.ndarray, criterion: str) -> np.ndarray:
    """Cost to minimise from the FIM entries of shape (..., N); returns shape (...)."""
    if criterion == "paper":
        s00, s01, s11 = j00.sum(-1), j01.sum(-1), j11.sum(-1)
        return -(s00 * s11 - s01 * s01)
    eps = REGULARISER * 0.5 * (j00 + j11)
    r00 = j00 + eps
    r11 = j11 + eps
    det = r00 * r11 - j01 * j01
    if criterion == "dopt":
        return -np.log(det).sum(-1)
    if criterion == "aopt":
        return ((r00 + r11) / det).sum(-1)
    raise ValueError(f"unknown criterion {criterion!r}; known: {', '.join(CRITERIA)}")


def _candidates(usv_candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    cand = np.asarray(usv_candidates, dtype=float)
    if cand.ndim == 1:
        cand = cand[None, :]
    if cand.ndim != 2 or cand.shape[1] not in (2, 3):
        raise ValueError(f"usv candidates must have shape (P, 2) or (P, 3), got {cand.shape}")
    if not np.all(np.isfinite(cand)):
        raise ValueError("usv candidates contain NaN or inf")
    return cand[:, :2], (cand[:, 2] if cand.shape[1] == 3 else None)


def criterion_cost(
    usv_candidates: np.ndarray,
    auv_xyz: np.ndarray,
    frequency_hz: np.ndarray,
    criterion: str = "dopt",
    sigma_rad: float | np.ndarray = 1.0,
    usv_z: float = 0.0,
    sound_speed_m_s: float = SOUND_SPEED_M_S,
    spacing_m: float = HYDROPHONE_SPACING_M,
) -> np.ndarray:
    """Cost to minimise of a criterion at P candidate USV positions, vectorised.

    Args:
        usv_candidates: (P, 2) horizontal candidates at height ``usv_z``, or (P, 3) with their
            own heights (m), world frame. A single (2,) or (3,) candidate is accepted.
        auv_xyz: AUV positions (m), (N, 3).
        frequency_hz: Channel frequency of each AUV (Hz), (N,).
        criterion: One of :data:`CRITERIA`.
        sigma_rad: Phase noise std (rad), scalar or (N,). A common constant does not move the
            optimum of any criterion.
        usv_z: Array height (m) for (P, 2) candidates.
        sound_speed_m_s: Speed of sound (m/s).
        spacing_m: Hydrophone spacing (m).

    Returns:
        (P,) costs: ``-det(sum J)``, ``-sum log det J_k`` or ``sum trace J_k^-1`` (m^2).

    Raises:
        ValueError: for an unknown criterion, bad shapes or non-finite inputs.
    """
    validate_criterion(criterion)
    auv = _check_auv(auv_xyz)
    freq = _check_freq(frequency_hz, auv.shape[0])
    xy, z = _candidates(usv_candidates)
    sigma = np.broadcast_to(np.asarray(sigma_rad, float), (auv.shape[0],))
    if not (np.all(np.isfinite(sigma)) and np.all(sigma > 0)):
        raise ValueError(f"sigma_rad = {np.asarray(sigma_rad).tolist()} must be finite and > 0")
    scale2 = (2.0 * np.pi * freq * spacing_m / sound_speed_m_s / sigma) ** 2
    heights = usv_z if z is None else z[:, None]
    return cost_from_fim(*_fim_entries(xy, heights, auv, scale2), criterion)


def criterion_value(
    usv_candidates: np.ndarray,
    auv_xyz: np.ndarray,
    frequency_hz: np.ndarray,
    criterion: str = "dopt",
    sigma_rad: float | np.ndarray = 1.0,
    **kwargs: float,
) -> np.ndarray:
    """The criterion's natural value (det, sum log det, or sum of CRBs in m^2), (P,).

    Same arguments as :func:`criterion_cost`; ``value = -cost`` for the maximised criteria.
    """
    cost = criterion_cost(usv_candidates, auv_xyz, frequency_hz, criterion, sigma_rad, **kwargs)
    return cost * (-1.0 if CRITERION_SENSE[criterion] > 0 else 1.0)


def criterion_cost_grid(
    x_m: np.ndarray,
    y_m: np.ndarray,
    auv_xyz: np.ndarray,
    frequency_hz: np.ndarray,
    criterion: str = "dopt",
    sigma_rad: float | np.ndarray = 1.0,
    usv_z: float = 0.0,
    **kwargs: float,
) -> np.ndarray:
    """Cost on the grid ``x_m`` x ``y_m`` (1-D axes); returns (len(y_m), len(x_m))."""
    xx, yy = np.meshgrid(np.asarray(x_m, float), np.asarray(y_m, float))
    cand = np.column_stack([xx.ravel(), yy.ravel()])
    cost = criterion_cost(cand, auv_xyz, frequency_hz, criterion, sigma_rad, usv_z, **kwargs)
    return cost.reshape(xx.shape)

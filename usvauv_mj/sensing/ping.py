"""One USBL ping as one compiled call: measurement, USV and AUV navigation sensors, fix, EKF.

Every control step the task pings every AUV (:meth:`usvauv_mj.sensing.usbl.Usbl.measure`),
reads the USV's GNSS and attitude (:class:`~usvauv_mj.sensing.navigation.UsvNavSensors`), the
AUVs' DVL, AHRS heading and depth (:class:`~usvauv_mj.sensing.navigation.AuvNavSensors`),
computes the raw fixes (:meth:`~usvauv_mj.sensing.usbl.Usbl.estimate`) and runs the EKF
(:class:`~usvauv_mj.sensing.ekf.AuvEkf`: predict, DVL, depth, USBL update in the Joseph form).
In NumPy that is ~200 small array operations, about 1 ms of dispatch for a few microseconds of
arithmetic. :class:`UsblPing` does the same in one numba kernel for all AUVs;
:func:`ping_reference` is the NumPy code it reproduces, kept as its test oracle.

**Random draws.** The kernel draws nothing: :meth:`UsblPing.ping` takes every normal variate of
the ping from the episode's ``RandomState`` in ONE ``standard_normal(k)`` call, which yields the
same numbers as the oracle's sequence of calls (numpy's legacy Gaussian stream does not depend
on how it is split into calls, and ``normal(0, s, size)`` is ``0 + s * standard_normal(size)``).
In the order of :func:`ping_draw_count`:

1. ``2 N`` USBL phase-difference noises, AUV-major (``x``, ``y`` of AUV 0, then AUV 1, ...);
2. ``N`` slant-range noises;
3. 6 USV navigation noises: GNSS ``x, y, z``, then roll, pitch, yaw;
4. except on the first ping: ``3 N`` DVL noises, AUV-major;
5. ``N`` AUV heading noises;
6. with the EKF and except on the first ping: ``N`` depth noises.

**Bit-identity.** The kernel follows the oracle operation by operation, and where NumPy hands
an operation to OpenBLAS it reproduces the order of that library's kernels (as measured on x86-64
with FMA, NumPy 2.4's OpenBLAS): matrix products with at least two rows accumulate in fused
multiply-adds (:func:`_fma`), row-vector products without, ``np.linalg.solve`` is LAPACK's
``getf2`` LU with reciprocal pivots and ``getrs`` through ``trsm`` (several right-hand sides)
or ``trsv`` (one), and ``einsum`` sums three terms of contiguous rows as
``(a0 b0 + a2 b2) + a1 b1``, of strided ones in order. There the
results are bit-identical to the oracle (the golden episode does not change); where NumPy's
BLAS takes other kernels they differ by rounding only (``tests/test_ping.py`` checks 1e-12).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from usvauv_mj.sensing.acoustics import ambient_noise_psd_db, thorp_absorption_db_per_km
from usvauv_mj.sensing.ekf import AuvEkf
from usvauv_mj.sensing.navigation import AuvNavSensors, UsvNavSensors
from usvauv_mj.sensing.usbl import Usbl, UsblMeasurement
from usvauv_mj.validate import check_finite_positive

__all__ = ["PingResult", "UsblPing", "ping_draw_count", "ping_reference"]


class PingResult(NamedTuple):
    """What one ping gives the task (world frame, SI units; N AUVs)."""

    measurement: UsblMeasurement
    """The raw USBL ping."""
    gps: np.ndarray
    """Measured USV reference-point position (m), (3,)."""
    rpy: np.ndarray
    """Measured USV roll, pitch, yaw (rad), (3,)."""
    fix: np.ndarray
    """Raw USBL position fixes (m), (N, 3); NaN rows where no reply was detected."""
    velocity: np.ndarray
    """DVL velocities (m/s), (N, 3); zeros on the first ping (the AUVs start at rest)."""
    heading: np.ndarray
    """AHRS headings (rad), (N,)."""
    estimate: np.ndarray
    """Position estimates (m), (N, 3): the EKF's (or the fix without it), else the last one."""
    velocity_estimate: np.ndarray
    """Velocity estimates (m/s), (N, 3): the EKF's, or the DVL's without it."""
    usv_velocity: np.ndarray
    """USV velocity over ground from two GNSS fixes (m/s), (2,); zeros on the first ping."""


def ping_draw_count(n_auvs: int, first: bool, use_ekf: bool) -> int:
    """Number of standard normal variates one ping draws (the order: module docstring)."""
    n = int(n_auvs)
    return 3 * n + 6 + (0 if first else 3 * n) + n + (n if use_ekf and not first else 0)


def ping_reference(usbl: Usbl, usv_nav: UsvNavSensors, auv_nav: AuvNavSensors,
                   ekf: AuvEkf | None, dt_s: float, usv_pos_world: np.ndarray,
                   usv_rpy_rad: np.ndarray, auv_pos_world: np.ndarray,
                   auv_vel_world: np.ndarray | None, auv_yaw_rad: np.ndarray,
                   random: np.random.RandomState, first: bool,
                   prev_estimate: np.ndarray | None, prev_gps: np.ndarray | None) -> PingResult:
    """The ping in NumPy through the sensor and filter classes: the oracle of :class:`UsblPing`.

    Args: as :meth:`UsblPing.ping`, plus the sensors, the filter (``None``: no EKF) and the
    control step ``dt_s`` (s).
    """
    n = np.asarray(auv_pos_world).shape[0]
    meas = usbl.measure(usv_pos_world, usv_rpy_rad, auv_pos_world, random)
    gps, rpy = usv_nav.measure(usv_pos_world, usv_rpy_rad, random)
    fix = usbl.estimate(meas, gps, rpy)
    usv_velocity = (np.zeros(2) if first else
                    (np.asarray(gps, float)[:2] - prev_gps[:2]) / dt_s)
    # deployment: the launch positions are known (surveyed at the surface), the AUVs at rest
    prev = auv_pos_world if first else prev_estimate
    vel = np.zeros((n, 3)) if first else auv_nav.velocity(auv_vel_world, random)
    heading = auv_nav.heading(auv_yaw_rad, random)
    if ekf is None:
        est = np.where(np.isnan(fix), prev, fix)
        vel_est = vel
    else:
        nav = auv_nav.config
        if not first:
            ekf.predict(dt_s)
            ekf.update_velocity(vel, std_m_s=nav.dvl_std_m_s)
            depth = auv_nav.depth(np.asarray(auv_pos_world, float)[:, 2], random)
            ekf.update_depth(depth, std_m=nav.depth_std_m)
        ekf.update_usbl(meas, gps, rpy)
        est = ekf.position
        est = np.where(np.isnan(est), prev, est)
        vel_est = vel if first else ekf.velocity
    return PingResult(meas, gps, np.asarray(rpy, float), fix, vel, heading, est, vel_est,
                      usv_velocity)


# --- the kernel ------------------------------------------------------------------------------

# scalar parameters, par[...]
_SL, _DI, _TL, _GAIN, _PHASE_FLOOR2, _TAU, _C, _RANGE_FLOOR2, _THRESHOLD = range(9)
_LEVER = 9  # 3: array centre in the USV body frame (m)
_STD_POS = 12  # 3: GNSS noise std x, y, z (m)
_STD_ATT = 15  # 3: attitude noise std roll, pitch, yaw (rad)
_DVL_STD, _HEADING_STD, _DEPTH_STD, _DT = 18, 19, 20, 21
_DVL_VAR, _DEPTH_VAR, _INIT_VEL_VAR, _ATT_STD, _GPS_STD, _GPS_VAR, _GATE2, _MAX_REJ = range(22, 30)
_N_PAR = 30
# per-channel parameters, chan[k, ...]
_A, _NOISE_DB, _ALPHA = range(3)
# status codes
_OK, _BAD_USV_POS, _BAD_USV_RPY, _BAD_AUV_POS, _SINGULAR = range(5)


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` with one rounding (``llvm.fma``), as OpenBLAS's FMA kernels compute it."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]),
                                            "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@numba.njit(cache=True)
def _rotation(rpy, r):
    """``R_world_body`` of ZYX Euler angles into ``r`` (navigation.rotation_world_body)."""
    cr, sr = math.cos(rpy[0]), math.sin(rpy[0])
    cp, sp = math.cos(rpy[1]), math.sin(rpy[1])
    cy, sy = math.cos(rpy[2]), math.sin(rpy[2])
    r[0, 0] = cy * cp
    r[0, 1] = cy * sp * sr - sy * cr
    r[0, 2] = cy * sp * cr + sy * sr
    r[1, 0] = sy * cp
    r[1, 1] = sy * sp * sr + cy * cr
    r[1, 2] = sy * sp * cr - cy * sr
    r[2, 0] = -sp
    r[2, 1] = cp * sr
    r[2, 2] = cp * cr


@numba.njit(cache=True)
def _gemv_t3(r, v, i):
    """Row ``i`` of ``r @ v`` (3x3 times 3-vector) in the order of OpenBLAS's dgemv_t."""
    return 0.0 + _fma(r[i, 2], v[2], _fma(r[i, 0], v[0], r[i, 1] * v[1]))


@numba.njit(cache=True)
def _array_pose(pos, rpy, lever, r, out):
    """Array centre ``pos + R lever`` into ``out`` and ``R_world_body`` into ``r``."""
    _rotation(rpy, r)
    for i in range(3):
        out[i] = pos[i] + _gemv_t3(r, lever, i)


@numba.njit(cache=True)
def _row_times(v, r, fused, out):
    """``v @ r`` (3-vector times 3x3): one row of an (M, 3) @ (3, 3) matmul, in BLAS's order
    (gemm: fused multiply-adds for M >= 2; a row vector, M = 1: plain)."""
    for j in range(3):
        if fused:
            out[j] = _fma(v[2], r[2, j], _fma(v[1], r[1, j], _fma(v[0], r[0, j], 0.0)))
        else:
            out[j] = ((0.0 + v[0] * r[0, j]) + v[1] * r[1, j]) + v[2] * r[2, j]


@numba.njit(cache=True)
def _mm(a, b, out):
    """``out = a @ b`` as OpenBLAS's dgemm accumulates it (fused, in order of the inner index)."""
    m, k = a.shape
    n = b.shape[1]
    for i in range(m):
        for j in range(n):
            acc = 0.0
            for q in range(k):
                acc = _fma(a[i, q], b[q, j], acc)
            out[i, j] = acc


@numba.njit(cache=True)
def _sum3(a0, b0, a1, b1, a2, b2):
    """``a . b`` of three terms in the order of ``np.einsum``'s inner loop on contiguous rows."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@numba.njit(cache=True)
def _lu3(s, lu, piv):
    """LU of a 3x3 with partial pivoting as LAPACK's getf2 in OpenBLAS (reciprocal pivots,
    left-looking columns); False if a pivot is exactly zero (numpy: "Singular matrix")."""
    for i in range(3):
        for j in range(3):
            lu[i, j] = s[i, j]
    # column 0
    p = 0
    big = abs(lu[0, 0])
    for i in range(1, 3):
        if abs(lu[i, 0]) > big:
            big, p = abs(lu[i, 0]), i
    piv[0] = p
    lu[0, 0], lu[p, 0] = lu[p, 0], lu[0, 0]
    if lu[0, 0] == 0.0:
        return False
    inv = 1.0 / lu[0, 0]
    lu[1, 0] = lu[1, 0] * inv
    lu[2, 0] = lu[2, 0] * inv
    # column 1
    lu[0, 1], lu[p, 1] = lu[p, 1], lu[0, 1]
    for i in range(1, 3):
        lu[i, 1] = lu[i, 1] - (0.0 + lu[i, 0] * lu[0, 1])
    p1 = 2 if abs(lu[2, 1]) > abs(lu[1, 1]) else 1
    piv[1] = p1
    for j in range(2):
        lu[1, j], lu[p1, j] = lu[p1, j], lu[1, j]
    if lu[1, 1] == 0.0:
        return False
    lu[2, 1] = lu[2, 1] * (1.0 / lu[1, 1])
    # column 2
    lu[0, 2], lu[p, 2] = lu[p, 2], lu[0, 2]
    lu[1, 2], lu[p1, 2] = lu[p1, 2], lu[1, 2]
    lu[1, 2] = lu[1, 2] - (0.0 + lu[1, 0] * lu[0, 2])
    lu[2, 2] = lu[2, 2] - ((0.0 + lu[2, 0] * lu[0, 2]) + lu[2, 1] * lu[1, 2])
    piv[2] = 2
    return lu[2, 2] != 0.0


@numba.njit(cache=True)
def _permuted(lu, piv, b, c):
    """Column ``c`` of ``b`` with the LU's row interchanges applied (LAPACK's laswp)."""
    y0, y1, y2 = b[0, c], b[1, c], b[2, c]
    if piv[0] == 1:
        y0, y1 = y1, y0
    elif piv[0] == 2:
        y0, y2 = y2, y0
    if piv[1] == 2:
        y1, y2 = y2, y1
    return y0, y1, y2


@numba.njit(cache=True)
def _solve3_many(lu, piv, b, out):
    """``out = S^-1 b`` for a 3 x m ``b`` as getrs through trsm (m > 1): fused block update of
    the last row, reciprocal diagonals."""
    i00, i11, i22 = 1.0 / lu[0, 0], 1.0 / lu[1, 1], 1.0 / lu[2, 2]
    for c in range(b.shape[1]):
        y0, y1, y2 = _permuted(lu, piv, b, c)
        y1 = y1 - lu[1, 0] * y0
        y2 = y2 - _fma(lu[2, 1], y1, lu[2, 0] * y0)
        x2 = y2 * i22
        x1 = (y1 - lu[1, 2] * x2) * i11
        x0 = ((y0 - lu[0, 2] * x2) - lu[0, 1] * x1) * i00
        out[0, c], out[1, c], out[2, c] = x0, x1, x2


@numba.njit(cache=True)
def _solve3_one(lu, piv, b, out):
    """``out = S^-1 b`` for one right-hand side (a 3-vector) as getrs through trsv: plain
    column updates, divisions by the diagonal."""
    y0, y1, y2 = b[0], b[1], b[2]
    if piv[0] == 1:
        y0, y1 = y1, y0
    elif piv[0] == 2:
        y0, y2 = y2, y0
    if piv[1] == 2:
        y1, y2 = y2, y1
    y1 = y1 - lu[1, 0] * y0
    y2 = (y2 - lu[2, 0] * y0) - lu[2, 1] * y1
    x2 = y2 / lu[2, 2]
    x1 = (y1 - lu[1, 2] * x2) / lu[1, 1]
    x0 = ((y0 - lu[0, 2] * x2) - lu[0, 1] * x1) / lu[0, 0]
    out[0], out[1], out[2] = x0, x1, x2


@numba.njit(cache=True)
def _gain(p, h, r, hp, k, lu, piv):
    """Kalman gain ``k = (S^-1 H P)^T`` (6 x m) of ``S = H P H^T + R``, with ``hp = H P`` and
    (m = 3) the LU of S and its pivots; False when S is singular."""
    m = h.shape[0]
    _mm(h, p, hp)
    s = np.empty((m, m))
    _mm(hp, h.T, s)
    for i in range(m):
        for j in range(m):
            s[i, j] = s[i, j] + r[i, j]
    x = np.empty((m, 6))
    if m == 1:  # 1 x 1: getrs's trsm multiplies by the reciprocal pivot
        if s[0, 0] == 0.0:
            return False
        inv = 1.0 / s[0, 0]
        for j in range(6):
            x[0, j] = hp[0, j] * inv
    else:
        if not _lu3(s, lu, piv):
            return False
        _solve3_many(lu, piv, hp, x)
    for i in range(6):
        for j in range(m):
            k[i, j] = x[j, i]
    return True


@numba.njit(cache=True)
def _apply(x, p, k, h, r, innov, x_out, p_out):
    """``x + K innov`` and the Joseph form ``(I-KH) P (I-KH)^T + K R K^T``, symmetrised, into
    ``x_out, p_out`` (which may be ``x, p``: each is read before it is written)."""
    m = h.shape[0]
    for i in range(6):
        corr = 0.0  # einsum("nij,nj->ni") on the transposed solve: in order of j
        for j in range(m):
            corr = corr + k[i, j] * innov[j]
        x_out[i] = x[i] + corr
    kh = np.empty((6, 6))
    _mm(k, h, kh)
    for i in range(6):
        for j in range(6):
            kh[i, j] = (1.0 if i == j else 0.0) - kh[i, j]  # I - K H
    a = np.empty((6, 6))
    _mm(kh, p, a)
    out = np.empty((6, 6))
    _mm(a, kh.T, out)
    kr = np.empty((6, m))
    _mm(k, r, kr)
    krk = np.empty((6, 6))
    _mm(kr, k.T, krk)
    for i in range(6):
        for j in range(6):
            out[i, j] = out[i, j] + krk[i, j]
    for i in range(6):
        for j in range(6):
            p_out[i, j] = 0.5 * (out[i, j] + out[j, i])


@numba.njit(cache=True)
def _linear_update(x, p, z, h, r):
    """Kalman update of one AUV with ``z = H x + noise R`` in place; False if S is singular."""
    m = h.shape[0]
    innov = np.empty(m)
    for i in range(m):
        acc = 0.0
        for q in range(6):
            acc = _fma(x[q], h[i, q], acc)  # x @ h.T (h holds zeros and ones: exact)
        innov[i] = z[i] - acc
    hp = np.empty((m, 6))
    k = np.empty((6, m))
    if not _gain(p, h, r, hp, k, np.empty((3, 3)), np.zeros(3, np.int64)):
        return False
    _apply(x, p, k, h, r, innov, x, p)
    return True


@numba.njit(cache=True)
def _ping_kernel(usv_pos, usv_rpy, auv_pos, auv_vel, auv_yaw, z, prev_est, prev_gps, chan, par,
                 f, q, first, use_ekf, x, p, init, rej, phase, slant_meas, snr, proc, sig, rsig,
                 det, gps, rpy_m, fix, dvl, heading, est, vel_est, usv_vel):
    """One ping of all N AUVs; the EKF state ``x, p, init, rej`` is updated in place.

    Args:
        usv_pos, usv_rpy: True USV position (m) and attitude (rad), (3,) each.
        auv_pos, auv_vel, auv_yaw: True AUV positions (m) (N, 3), velocities (m/s) (N, 3)
            (unused on the first ping) and headings (rad) (N,).
        z: The ping's standard normal draws, in the module docstring's order.
        prev_est, prev_gps: The last estimates (N, 3) and GNSS fix (3,) (unused when first).
        chan, par: Per-channel (N, 3) and scalar (``_N_PAR``) parameters.
        f, q: The EKF's transition matrix and process noise over one step, (6, 6).
        first, use_ekf: The episode's first ping (no DVL, no predict); whether the EKF runs.
        x, p, init, rej: EKF state (N, 6), covariance (N, 6, 6), initialised (N,) and
            consecutive rejections (N,).
        phase ... usv_vel: The outputs, filled in: the phase differences (N, 2), measured
            slant ranges, SNR, processed SNR, phase and range sigma (N,), whether each reply
            was detected (N,) bool, the GNSS fix and measured attitude (3,), the fixes and DVL
            velocities (N, 3), the headings (N,), the position and velocity estimates
            (N, 3) and the USV's velocity (2,). (Filled in rather than returned: boxing 15
            arrays would cost more than the ping.)

    Returns:
        0, or which input is not finite (1 USV position, 2 USV attitude, 3 AUV positions;
        nothing changed) or 4 (a singular innovation covariance, numpy's LinAlgError).
    """
    n = auv_pos.shape[0]
    for k in range(n):
        for i in range(3):
            dvl[k, i] = 0.0
    usv_vel[0] = usv_vel[1] = 0.0
    status = _OK
    for i in range(3):
        if not math.isfinite(usv_pos[i]):
            status = _BAD_USV_POS
    if status == _OK:
        for i in range(3):
            if not math.isfinite(usv_rpy[i]):
                status = _BAD_USV_RPY
    if status == _OK:
        for k in range(n):
            for i in range(3):
                if not math.isfinite(auv_pos[k, i]):
                    status = _BAD_AUV_POS
    if status != _OK:
        return status

    lever = par[_LEVER:_LEVER + 3]
    r_true = np.empty((3, 3))
    array_true = np.empty(3)
    _array_pose(usv_pos, usv_rpy, lever, r_true, array_true)
    d = np.empty(3)
    off = np.empty(3)
    # --- Usbl.measure, Usbl.noise_model ---
    for k in range(n):
        for i in range(3):
            d[i] = auv_pos[k, i] - array_true[i]
        _row_times(d, r_true, n > 1, off)  # (p - p_array) @ R: the body-frame offset
        s = math.sqrt((off[0] * off[0] + off[1] * off[1]) + off[2] * off[2])
        rr = s if not s < 1.0 else 1.0  # np.maximum(s, 1) (NaN stays NaN)
        tl = par[_TL] * math.log10(rr) + chan[k, _ALPHA] * (rr * 1e-3)
        snr[k] = ((par[_SL] - tl) - chan[k, _NOISE_DB]) + par[_DI]
        proc[k] = snr[k] + par[_GAIN]
        e_n0 = 10.0 ** (0.1 * proc[k])
        sig[k] = math.sqrt(1.0 / e_n0 + par[_PHASE_FLOOR2])
        ct = par[_C] * (1.0 / (par[_TAU] * math.sqrt(2.0 * e_n0)))
        rsig[k] = math.sqrt(0.5 * (ct * ct) + par[_RANGE_FLOOR2])
        scale = chan[k, _A] / s
        for i in range(2):
            noisy = off[i] * scale + sig[k] * z[2 * k + i]
            phase[k, i] = math.atan2(math.sin(noisy), math.cos(noisy))  # angle(exp(1j x))
        sm = s + rsig[k] * z[2 * n + k]
        slant_meas[k] = sm if not sm < 0.0 else 0.0
        det[k] = proc[k] >= par[_THRESHOLD]
    # --- UsvNavSensors.measure ---
    o = 3 * n
    for i in range(3):
        gps[i] = usv_pos[i] + par[_STD_POS + i] * z[o + i]
        rpy_m[i] = usv_rpy[i] + par[_STD_ATT + i] * z[o + 3 + i]
    o += 6
    # --- Usbl.estimate: the fixes from the measured pose ---
    r_m = np.empty((3, 3))
    array_m = np.empty(3)
    _array_pose(gps, rpy_m, lever, r_m, array_m)
    for k in range(n):
        ux = phase[k, 0] / chan[k, _A]
        uy = phase[k, 1] / chan[k, _A]
        norm = math.sqrt(ux * ux + uy * uy)
        norm = norm if not norm < 1.0 else 1.0
        ux, uy = ux / norm, uy / norm
        t = 1.0 - (ux * ux + uy * uy)
        uz = -math.sqrt(t if not t < 0.0 else 0.0)
        d[0], d[1], d[2] = slant_meas[k] * ux, slant_meas[k] * uy, slant_meas[k] * uz
        for j in range(3):
            if n > 1:  # (S u) @ R^T: gemm
                v = _fma(d[2], r_m[j, 2], _fma(d[1], r_m[j, 1], _fma(d[0], r_m[j, 0], 0.0)))
            else:  # a row vector times an F-ordered matrix: dgemv_t
                v = _gemv_t3(r_m, d, j)
            fix[k, j] = array_m[j] + v if det[k] else np.nan
    if not first:
        for i in range(2):
            usv_vel[i] = (gps[i] - prev_gps[i]) / par[_DT]
    # --- AuvNavSensors.velocity, .heading ---
    if not first:
        for k in range(n):
            for i in range(3):
                dvl[k, i] = auv_vel[k, i] + (0.0 + par[_DVL_STD] * z[o + 3 * k + i])
        o += 3 * n
    for k in range(n):
        heading[k] = auv_yaw[k] + (0.0 + par[_HEADING_STD] * z[o + k])
    o += n
    if not use_ekf:
        for k in range(n):
            for i in range(3):
                prev = auv_pos[k, i] if first else prev_est[k, i]
                est[k, i] = prev if math.isnan(fix[k, i]) else fix[k, i]
                vel_est[k, i] = dvl[k, i]
        return status

    # --- AuvEkf.predict, .update_velocity, .update_depth ---
    if not first:
        h_v = np.zeros((3, 6))
        r_v = np.zeros((3, 3))
        for i in range(3):
            h_v[i, 3 + i] = 1.0
            r_v[i, i] = par[_DVL_VAR]
        h_d = np.zeros((1, 6))
        h_d[0, 2] = 1.0
        r_d = np.empty((1, 1))
        r_d[0, 0] = par[_DEPTH_VAR]
        z_d = np.empty(1)
        fp = np.empty((6, 6))
        x_k = np.empty(6)
        for k in range(n):
            for i in range(6):  # x @ F^T: gemm for N >= 2, a row vector for N = 1
                acc = 0.0
                for jj in range(6):
                    if n > 1:
                        acc = _fma(x[k, jj], f[i, jj], acc)
                    else:
                        acc = acc + x[k, jj] * f[i, jj]
                x_k[i] = acc
            for i in range(6):
                x[k, i] = x_k[i]
            _mm(f, p[k], fp)
            _mm(fp, f.T, p[k])
            for i in range(6):
                for jj in range(6):
                    p[k, i, jj] = p[k, i, jj] + q[i, jj]
        for k in range(n):
            if init[k] and (math.isfinite(dvl[k, 0]) and math.isfinite(dvl[k, 1])
                            and math.isfinite(dvl[k, 2])):
                if not _linear_update(x[k], p[k], dvl[k], h_v, r_v):
                    status = _SINGULAR
        for k in range(n):
            z_d[0] = auv_pos[k, 2] + (0.0 + par[_DEPTH_STD] * z[o + k])
            if init[k] and math.isfinite(z_d[0]):
                if not _linear_update(x[k], p[k], z_d, h_d, r_d):
                    status = _SINGULAR
        o += n
    # --- AuvEkf.update_usbl ---
    max_rej = int(par[_MAX_REJ])
    new = np.zeros(n, np.bool_)
    m_upd = 0
    for k in range(n):
        new[k] = det[k] and ((not init[k]) or rej[k] >= max_rej)
        if det[k] and not new[k]:
            m_upd += 1
    hf = np.zeros((3, 6))
    r_u = np.zeros((3, 3))
    jb = np.empty((3, 3))
    innov = np.empty(3)
    hp = np.empty((3, 6))
    gain = np.empty((6, 3))
    sol = np.empty(3)
    lu = np.empty((3, 3))
    piv = np.zeros(3, np.int64)
    for k in range(n):
        a = chan[k, _A]
        if new[k]:  # (re-)initialise from the fix
            std = (slant_meas[k] * sig[k]) / a * 3.0
            std = std if (std >= rsig[k] or math.isnan(std)) else rsig[k]  # np.maximum
            for i in range(3):
                x[k, i] = fix[k, i]
                x[k, 3 + i] = 0.0
            for i in range(6):
                for jj in range(6):
                    p[k, i, jj] = 0.0
            for i in range(3):
                p[k, i, i] = std * std
                p[k, 3 + i, 3 + i] = par[_INIT_VEL_VAR]
            init[k] = True
            rej[k] = 0
            continue
        if not det[k]:
            continue
        # measurement_model: h = [a u_x, a u_y, S] of the array-frame offset, Jacobian
        for i in range(3):
            d[i] = x[k, i] - array_m[i]
        _row_times(d, r_m, m_upd > 1, off)
        s = math.sqrt((off[0] * off[0] + off[1] * off[1]) + off[2] * off[2])
        u0, u1, u2 = off[0] / s, off[1] / s, off[2] / s
        u = (u0, u1, u2)
        for jj in range(3):
            jb[0, jj] = a * (((1.0 if jj == 0 else 0.0) - u0 * u[jj]) / s)
            jb[1, jj] = a * (((1.0 if jj == 1 else 0.0) - u1 * u[jj]) / s)
            jb[2, jj] = u[jj]
        for i in range(3):  # jac = jac_body @ R^T, the position block of H
            for jj in range(3):
                hf[i, jj] = _fma(jb[i, 2], r_m[jj, 2],
                                 _fma(jb[i, 1], r_m[jj, 1], _fma(jb[i, 0], r_m[jj, 0], 0.0)))
        innov[0] = phase[k, 0] - a * u0
        innov[1] = phase[k, 1] - a * u1
        innov[2] = slant_meas[k] - s
        for i in range(2):
            innov[i] = math.atan2(math.sin(innov[i]), math.cos(innov[i]))
        ag = (a * par[_GPS_STD]) / s
        aa = a * par[_ATT_STD]
        var_phi = (sig[k] * sig[k] + aa * aa) + ag * ag
        r_u[0, 0] = var_phi
        r_u[1, 1] = var_phi
        r_u[2, 2] = rsig[k] * rsig[k] + par[_GPS_VAR]
        if not _gain(p[k], hf, r_u, hp, gain, lu, piv):
            status = _SINGULAR
            continue
        _solve3_one(lu, piv, innov, sol)
        d2 = 0.0 + _sum3(innov[0], sol[0], innov[1], sol[1], innov[2], sol[2])
        if d2 <= par[_GATE2]:
            _apply(x[k], p[k], gain, hf, r_u, innov, x[k], p[k])
            rej[k] = 0
        else:
            rej[k] += 1
    for k in range(n):
        for i in range(3):
            prev = auv_pos[k, i] if first else prev_est[k, i]
            e = x[k, i] if init[k] else np.nan
            est[k, i] = prev if math.isnan(e) else e
            vel_est[k, i] = dvl[k, i] if first else x[k, 3 + i]
    return status


# --- the wrapper -----------------------------------------------------------------------------


class UsblPing:
    """The ping of :func:`ping_reference` in one compiled call (see the module docstring)."""

    def __init__(self, usbl: Usbl, usv_nav: UsvNavSensors, auv_nav: AuvNavSensors, n_auvs: int,
                 dt_s: float) -> None:
        """Precomputes the parameters of one task's ping.

        Args:
            usbl: The USBL (array, acoustic link, noise model); the EKF must use the same.
            usv_nav: The USV's GNSS and attitude sensors.
            auv_nav: The AUVs' DVL, depth sensor and AHRS.
            n_auvs: Number of AUVs ``N`` (one channel each).
            dt_s: Control step (s): the EKF's prediction horizon and the GNSS velocity's base.

        Raises:
            ValueError: more AUVs than channels, or a ``dt_s`` that is not finite and > 0.
        """
        dt_s = float(dt_s)
        check_finite_positive("dt_s", dt_s)
        self.usbl, self.n, self.dt_s = usbl, int(n_auvs), dt_s
        cfg = usbl.config
        freq = usbl.frequencies(self.n)
        self._freq = freq
        # the same expressions as Usbl.noise_model / transmission_loss_db, evaluated once
        self._chan = np.ascontiguousarray(np.column_stack([
            usbl.phase_scale(freq),
            ambient_noise_psd_db(freq, cfg.shipping_activity, cfg.wind_speed_m_s)
            + 10.0 * math.log10(cfg.bandwidth_hz),
            thorp_absorption_db_per_km(freq),
        ]))
        par = np.zeros(_N_PAR)
        par[_SL] = cfg.source_level_db
        par[_DI] = cfg.directivity_index_db
        par[_TL] = 10.0 * cfg.spreading_factor
        par[_GAIN] = 10.0 * math.log10(cfg.bandwidth_hz * cfg.pulse_duration_s)
        par[_PHASE_FLOOR2] = cfg.phase_noise_floor_rad**2
        par[_TAU] = 2.0 * np.pi * (cfg.bandwidth_hz / math.sqrt(12.0))
        par[_C] = cfg.sound_speed_m_s
        par[_RANGE_FLOOR2] = cfg.range_noise_floor_m**2
        par[_THRESHOLD] = cfg.detection_threshold_db
        par[_LEVER:_LEVER + 3] = np.asarray(cfg.array_offset_body_m, dtype=float)
        nav = usv_nav.config
        par[_STD_POS:_STD_POS + 3] = [nav.gps_horizontal_std_m] * 2 + [nav.gps_vertical_std_m]
        par[_STD_ATT:_STD_ATT + 3] = [nav.roll_pitch_std_rad] * 2 + [nav.heading_std_rad]
        anav = auv_nav.config
        par[_DVL_STD] = anav.dvl_std_m_s
        par[_HEADING_STD] = anav.heading_std_rad
        par[_DEPTH_STD] = anav.depth_std_m
        par[_DT] = dt_s
        par[_DVL_VAR] = anav.dvl_std_m_s**2
        par[_DEPTH_VAR] = anav.depth_std_m**2
        self._par = par
        self._ekf_config = None
        self._f = np.eye(6)
        self._f[:3, 3:] = dt_s * np.eye(3)
        self._q = np.zeros((6, 6))
        self._none_state = (np.zeros((self.n, 6)), np.zeros((self.n, 6, 6)),
                            np.zeros(self.n, bool), np.zeros(self.n, np.int64))
        self._dummy_n3 = np.zeros((self.n, 3))
        self._dummy_3 = np.zeros(3)

    def _use_ekf_config(self, ekf: AuvEkf) -> None:
        """The filter's tuning into the parameters (once per config)."""
        if ekf.usbl is not self.usbl and ekf.usbl.config != self.usbl.config:
            raise ValueError("the EKF models another USBL than this ping's")
        if ekf.n != self.n:
            raise ValueError(f"the EKF has {ekf.n} AUVs; this ping has {self.n}")
        cfg = ekf.config
        dt = self.dt_s
        # as AuvEkf.predict builds them
        q1 = cfg.accel_noise_std_m_s2**2 * np.array(
            [[dt**4 / 4.0, dt**3 / 2.0], [dt**3 / 2.0, dt**2]])
        self._q = np.ascontiguousarray(np.kron(q1, np.eye(3)))
        par = self._par
        par[_INIT_VEL_VAR] = cfg.initial_velocity_std_m_s**2
        par[_ATT_STD] = cfg.attitude_std_rad
        par[_GPS_STD] = cfg.gps_std_m
        par[_GPS_VAR] = cfg.gps_std_m**2
        par[_GATE2] = cfg.gate_sigma**2
        par[_MAX_REJ] = cfg.max_rejections
        self._ekf_config = cfg

    def ping(self, usv_pos_world: np.ndarray, usv_rpy_rad: np.ndarray,
             auv_pos_world: np.ndarray, auv_vel_world: np.ndarray | None,
             auv_yaw_rad: np.ndarray, random: np.random.RandomState, ekf: AuvEkf | None,
             first: bool, prev_estimate: np.ndarray | None = None,
             prev_gps: np.ndarray | None = None) -> PingResult:
        """One ping of every AUV; ``ekf``'s state is updated in place.

        Args:
            usv_pos_world: True USV reference-point position (m), (3,).
            usv_rpy_rad: True USV roll, pitch, yaw (rad), (3,).
            auv_pos_world: True AUV positions (m), (N, 3).
            auv_vel_world: True AUV velocities (m/s), (N, 3); unused (may be None) when first.
            auv_yaw_rad: True AUV headings (rad), (N,).
            random: The episode's random state; the ping draws
                :func:`ping_draw_count` standard normals from it, in one call.
            ekf: The filter, or None to use the raw fixes.
            first: The episode's first ping: no DVL, no prediction, the AUVs at rest at their
                (surveyed) true positions.
            prev_estimate: The last position estimates (m), (N, 3), kept where there is no new
                one; unused when first.
            prev_gps: The last GNSS fix (m), (3,), for the USV's velocity; unused when first.

        Returns:
            The :class:`PingResult`, equal to :func:`ping_reference`'s.

        Raises:
            ValueError: a shape other than these, or a non-finite true USV position, attitude
                or AUV position (the state is left as it was; the draws are consumed).
            numpy.linalg.LinAlgError: a singular innovation covariance.
        """
        n = self.n
        usv = np.asarray(usv_pos_world, dtype=float)
        rpy = np.asarray(usv_rpy_rad, dtype=float)
        auv = np.asarray(auv_pos_world, dtype=float)
        yaw = np.asarray(auv_yaw_rad, dtype=float)
        if usv.shape != (3,) or rpy.shape != (3,) or auv.shape != (n, 3) or yaw.shape != (n,):
            raise ValueError(f"shapes {usv.shape}, {rpy.shape}, {auv.shape}, {yaw.shape}: "
                             f"expected (3,), (3,), ({n}, 3), ({n},) for the USV position, "
                             "attitude, AUV positions and headings")
        if first:
            vel, prev_est, prev_g = self._dummy_n3, self._dummy_n3, self._dummy_3
        else:
            vel = np.asarray(auv_vel_world, dtype=float)
            prev_est = np.asarray(prev_estimate, dtype=float)
            prev_g = np.asarray(prev_gps, dtype=float)
            if vel.shape != (n, 3) or prev_est.shape != (n, 3) or prev_g.shape != (3,):
                raise ValueError(f"shapes {vel.shape}, {prev_est.shape}, {prev_g.shape}: "
                                 f"expected ({n}, 3), ({n}, 3), (3,) for the AUV velocities, "
                                 "the last estimates and the last GNSS fix")
        if ekf is None:
            x, p, init, rej = self._none_state
        else:
            if ekf.config is not self._ekf_config:
                self._use_ekf_config(ekf)
            s = ekf._s
            x, p, init, rej = s.x, s.p, s.initialized, s.rejections
        z = random.standard_normal(ping_draw_count(n, first, ekf is not None))
        phase, slant, snr, proc, sig, rsig = (np.empty((n, 2)), np.empty(n), np.empty(n),
                                              np.empty(n), np.empty(n), np.empty(n))
        det, gps, rpy_m = np.empty(n, dtype=bool), np.empty(3), np.empty(3)
        fix, dvl, heading = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
        est, vel_est, usv_vel = np.empty((n, 3)), np.empty((n, 3)), np.empty(2)
        status = _ping_kernel(usv, rpy, auv, vel, yaw, z, prev_est, prev_g, self._chan,
                              self._par, self._f, self._q, bool(first), ekf is not None, x, p,
                              init, rej, phase, slant, snr, proc, sig, rsig, det, gps, rpy_m,
                              fix, dvl, heading, est, vel_est, usv_vel)
        if status != _OK:
            if status == _BAD_USV_POS:
                raise ValueError(f"usv_pos_world = {usv.tolist()} contains NaN or inf")
            if status == _BAD_USV_RPY:
                raise ValueError(f"usv_rpy_rad = {rpy.tolist()} contains NaN or inf")
            if status == _BAD_AUV_POS:
                raise ValueError("auv_pos_world contains NaN or inf")
            raise np.linalg.LinAlgError("Singular matrix")
        meas = UsblMeasurement(phase_diff_rad=phase, slant_range_m=slant, snr_db=snr,
                               processed_snr_db=proc, sigma_rad=sig, range_sigma_m=rsig,
                               detected=det, frequency_hz=self._freq.copy())
        return PingResult(meas, gps, rpy_m, fix, dvl, heading, est, vel_est, usv_vel)

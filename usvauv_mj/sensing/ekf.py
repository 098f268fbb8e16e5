"""EKF per AUV: constant-velocity dead reckoning fused with raw USBL pings, DVL and depth."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvauv_mj.sensing.usbl import Usbl, UsblMeasurement
from usvauv_mj.validate import (
    MUST_BE,
    MUST_BE_FINITE,
    check_finite_positive,
    constrained,
    positive,
    validate_fields,
)

__all__ = ["AuvEkfConfig", "AuvEkf"]


@dataclass(frozen=True)
class AuvEkfConfig:
    """Tuning of the per-AUV constant-velocity EKF."""

    accel_noise_std_m_s2: float = positive(0.05, message=MUST_BE_FINITE)
    """Std of the white acceleration driving the constant-velocity model (m/s^2)."""
    initial_velocity_std_m_s: float = positive(1.0, message=MUST_BE_FINITE)
    """Prior velocity std (m/s) at initialisation from the first fix."""
    attitude_std_rad: float = positive(math.radians(0.2), allow_zero=True, message=MUST_BE_FINITE)
    """Attitude error (rad) folded into the phase noise: ``sigma^2 + (2 pi f d / c)^2 s^2``."""
    gps_std_m: float = positive(0.03, allow_zero=True, message=MUST_BE_FINITE)
    """USV position error (m) folded into the phase and range noise."""
    gate_sigma: float = positive(5.0, message=MUST_BE_FINITE)
    """Innovations beyond this Mahalanobis distance (std units, chi2 with 3 dof) are rejected."""
    max_rejections: int = constrained(3, ge=1, kinds=(int,), message=MUST_BE,
                                      expected="an integer >= 1")
    """After this many consecutive rejected pings an AUV is re-initialised from its fix (a
    manoeuvre the constant-velocity model missed must not lock the filter out)."""

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass
class _EkfState:
    x: np.ndarray  # (N, 6): position (3), velocity (3), world frame
    p: np.ndarray  # (N, 6, 6)
    initialized: np.ndarray  # (N,) bool
    rejections: np.ndarray  # (N,) int, consecutive gated-out pings


class AuvEkf:
    """EKF per AUV (vectorised over N): constant-velocity dead reckoning + raw USBL pings.

    State ``[p_world (3), v_world (3)]``. :meth:`predict` propagates the constant-velocity
    model with white-acceleration process noise (Bar-Shalom et al. 2001, sec. 6.3.2);
    :meth:`update_usbl` fuses the RAW measurement ``[dphi_x, dphi_y, S]`` through the
    array-frame model of :class:`Usbl` (analytic Jacobian), using the USV's measured pose;
    :meth:`update_velocity` fuses a DVL-like world-frame velocity and :meth:`update_depth`
    a pressure depth. An AUV is initialised from its first detected fix, and re-initialised
    after ``max_rejections`` consecutive pings outside the innovation gate.
    """

    def __init__(self, usbl: Usbl, n_auvs: int, config: AuvEkfConfig | None = None) -> None:
        """Args:
        usbl: The USBL whose measurement model and channels the filter uses.
        n_auvs: Number of AUVs ``N``.
        config: Filter tuning; defaults to :class:`AuvEkfConfig()`.
        """
        self.usbl = usbl
        self.config = config if config is not None else AuvEkfConfig()
        self.freq_hz = usbl.frequencies(n_auvs)
        self.n = n_auvs
        self._s = _EkfState(
            x=np.zeros((n_auvs, 6)),
            p=np.tile(np.eye(6) * 1e6, (n_auvs, 1, 1)),
            initialized=np.zeros(n_auvs, dtype=bool),
            rejections=np.zeros(n_auvs, dtype=int),
        )
        self._fq: tuple[float, np.ndarray, np.ndarray] | None = None  # cached F, Q for one dt

    @property
    def position(self) -> np.ndarray:
        """Estimated AUV positions (m), (N, 3), world; NaN for AUVs not yet initialised."""
        out = self._s.x[:, :3].copy()
        out[~self._s.initialized] = np.nan
        return out

    @property
    def velocity(self) -> np.ndarray:
        """Estimated AUV velocities (m/s), (N, 3), world."""
        return self._s.x[:, 3:].copy()

    @property
    def covariance(self) -> np.ndarray:
        """State covariance, (N, 6, 6)."""
        return self._s.p.copy()

    def predict(self, dt_s: float) -> None:
        """Propagates the constant-velocity model over ``dt_s`` seconds."""
        dt_s = float(dt_s)
        if self._fq is None or self._fq[0] != dt_s:
            check_finite_positive("dt_s", dt_s)
            f = np.eye(6)
            f[:3, 3:] = dt_s * np.eye(3)
            q1 = self.config.accel_noise_std_m_s2**2 * np.array(
                [[dt_s**4 / 4.0, dt_s**3 / 2.0], [dt_s**3 / 2.0, dt_s**2]]
            )
            self._fq = (dt_s, f, np.kron(q1, np.eye(3)))
        _, f, q = self._fq
        s = self._s
        s.x = s.x @ f.T
        s.p = f @ s.p @ f.T + q

    def _linear_update(self, z: np.ndarray, h: np.ndarray, r: np.ndarray, mask: np.ndarray) -> None:
        """Kalman update of the AUVs in ``mask`` with z (N, m) = h (m, 6) x + noise r (N, m, m)."""
        s = self._s
        mask = mask & s.initialized
        if not np.any(mask):
            return
        x, p = s.x[mask], s.p[mask]
        innov = z[mask] - x @ h.T
        s_inn = h @ p @ h.T + r[mask]
        k = np.linalg.solve(s_inn, h @ p).transpose(0, 2, 1)  # P H^T S^-1 (S, P symmetric)
        s.x[mask] = x + np.einsum("nij,nj->ni", k, innov)
        s.p[mask] = _joseph(p, k, np.broadcast_to(h, (k.shape[0],) + h.shape), r[mask])

    def update_velocity(self, velocity_world: np.ndarray, std_m_s: float) -> None:
        """Fuses a velocity measurement (DVL rotated to world by the AUV's AHRS), (N, 3)."""
        v = np.asarray(velocity_world, float)
        h = np.zeros((3, 6))
        h[:, 3:] = np.eye(3)
        r = np.tile(np.eye(3) * std_m_s**2, (self.n, 1, 1))
        self._linear_update(v, h, r, np.all(np.isfinite(v), axis=1))

    def update_depth(self, z_world_m: np.ndarray, std_m: float) -> None:
        """Fuses pressure-sensor depths as world z (m), (N,)."""
        z = np.asarray(z_world_m, float).reshape(self.n, 1)
        h = np.zeros((1, 6))
        h[0, 2] = 1.0
        r = np.full((self.n, 1, 1), std_m**2)
        self._linear_update(z, h, r, np.isfinite(z[:, 0]))

    def measurement_model(
        self,
        pos_world: np.ndarray,
        gps_pos_world: np.ndarray,
        measured_rpy_rad: np.ndarray,
        frequency_hz: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Predicted ``[dphi_x, dphi_y, S]`` (M, 3) and its Jacobian w.r.t. position (M, 3, 3).

        ``h = [a dx/S, a dy/S, S]`` with ``(dx, dy, dz) = R^T (p - p_array)`` and
        ``a = 2 pi f d / c``; ``dh/dp = dh/d(offset) R^T``.

        Args:
            pos_world: AUV positions (m), (M, 3), world frame.
            gps_pos_world: USV reference-point position (m), (3,).
            measured_rpy_rad: USV attitude (rad), (3,).
            frequency_hz: Channel of each row (Hz), (M,); default: this filter's N channels.
        """
        array_world, r_wb = self.usbl.array_pose(gps_pos_world, measured_rpy_rad)
        off = (np.asarray(pos_world, float) - array_world) @ r_wb  # (N, 3) body
        slant = np.linalg.norm(off, axis=1)
        a = self.usbl.phase_scale(self.freq_hz if frequency_hz is None else frequency_hz)
        u = off / slant[:, None]
        h = np.column_stack([a * u[:, 0], a * u[:, 1], slant])
        eye = np.eye(3)
        # d(u_i)/d(off) = (e_i - u_i u) / S
        du = (eye[None, :2, :] - u[:, :2, None] * u[:, None, :]) / slant[:, None, None]
        jac_body = np.concatenate([a[:, None, None] * du, u[:, None, :]], axis=1)
        return h, jac_body @ r_wb.T

    def update_usbl(
        self,
        measurement: UsblMeasurement,
        gps_pos_world: np.ndarray,
        measured_rpy_rad: np.ndarray,
    ) -> np.ndarray:
        """EKF update with one raw ping; initialises AUVs without a state from the fix.

        Args:
            measurement: Output of :meth:`Usbl.measure`.
            gps_pos_world: Measured USV position (m), (3,).
            measured_rpy_rad: Measured USV attitude (rad), (3,).

        Returns:
            (N,) bool: which AUVs were updated (detected, inside the gate, or initialised).
        """
        cfg = self.config
        s = self._s
        det = np.asarray(measurement.detected, bool)
        a = self.usbl.phase_scale(self.freq_hz)
        new = det & (~s.initialized | (s.rejections >= cfg.max_rejections))
        if np.any(new):
            fix = self.usbl.estimate(measurement, gps_pos_world, measured_rpy_rad)
            # Prior from the fix: cross-range std ~ S sigma/a, radial ~ range std; use the max.
            std = np.maximum(
                measurement.slant_range_m[new] * measurement.sigma_rad[new] / a[new] * 3.0,
                measurement.range_sigma_m[new],
            )
            s.x[new, :3] = fix[new]
            s.x[new, 3:] = 0.0
            p0 = np.zeros((int(new.sum()), 6, 6))
            p0[:, :3, :3] = np.eye(3) * (std**2)[:, None, None]
            p0[:, 3:, 3:] = np.eye(3) * cfg.initial_velocity_std_m_s**2
            s.p[new] = p0
            s.initialized[new] = True
            s.rejections[new] = 0
        upd = det & ~new
        accepted = new.copy()
        if np.any(upd):
            x, p = s.x[upd], s.p[upd]
            h_pred, jac = self.measurement_model(
                x[:, :3], gps_pos_world, measured_rpy_rad, self.freq_hz[upd]
            )
            slant = h_pred[:, 2]
            au = a[upd]
            z = np.column_stack([measurement.phase_diff_rad[upd], measurement.slant_range_m[upd]])
            innov = z - h_pred
            innov[:, :2] = np.angle(np.exp(1j * innov[:, :2]))
            var_phi = (
                measurement.sigma_rad[upd] ** 2
                + (au * cfg.attitude_std_rad) ** 2
                + (au * cfg.gps_std_m / slant) ** 2
            )
            var_s = measurement.range_sigma_m[upd] ** 2 + cfg.gps_std_m**2
            r = np.zeros((x.shape[0], 3, 3))
            r[:, 0, 0] = r[:, 1, 1] = var_phi
            r[:, 2, 2] = var_s
            hfull = np.concatenate([jac, np.zeros_like(jac)], axis=2)  # (M, 3, 6)
            s_inn = hfull @ p @ hfull.transpose(0, 2, 1) + r
            d2 = np.einsum("ni,ni->n", innov, np.linalg.solve(s_inn, innov[..., None])[..., 0])
            ok = d2 <= cfg.gate_sigma**2
            k = np.linalg.solve(s_inn, hfull @ p).transpose(0, 2, 1)
            x_new = x + np.einsum("nij,nj->ni", k, innov)
            p_new = _joseph(p, k, hfull, r)
            idx = np.flatnonzero(upd)
            s.x[idx[ok]] = x_new[ok]
            s.p[idx[ok]] = p_new[ok]
            accepted[idx[ok]] = True
            s.rejections[idx[ok]] = 0
            s.rejections[idx[~ok]] += 1
        return accepted


def _joseph(p: np.ndarray, k: np.ndarray, h: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Joseph-form covariance update ``(I-KH) P (I-KH)^T + K R K^T`` (batched, keeps PSD)."""
    i_kh = np.eye(p.shape[-1])[None] - k @ h
    out = i_kh @ p @ i_kh.transpose(0, 2, 1) + k @ r @ k.transpose(0, 2, 1)
    return 0.5 * (out + out.transpose(0, 2, 1))

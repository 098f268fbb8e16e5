"""The episode metrics (paper §IV.C), in one place: the task accumulates them step by step and
:func:`usvauv_mj.apps.analysis.recompute_metrics` recomputes them from a log with the same code.

SDR: sum data rate of the service events (Mbps); EC: mean electrical power of an AUV over
the episode (W); ARPT: sum over steps and AUVs of the reward / T; SSN: service events;
trajectory length per AUV (m); collisions (pairs closer than ``collision_distance_m``);
border violations (AUV-steps outside the area); mean horizontal USBL/EKF positioning error
per AUV (m).
"""

from __future__ import annotations

import numpy as np

from usvauv_mj.domain import DOMAIN, Domain

__all__ = ["EpisodeMetrics", "MetricsSnapshot", "METRIC_KEYS"]

#: The keys of :meth:`EpisodeMetrics.as_dict`, in order.
METRIC_KEYS = ("SDR_Mbps", "EC_W", "ARPT", "SSN", "trajectory_length_m", "collisions",
               "border_violations", "positioning_error_m", "steps")


class EpisodeMetrics:
    """Accumulates the metrics of one episode of N AUVs.

    Args:
        n_auvs: number of AUVs.
        control_timestep_s: one step (s).
        collision_distance_m: distance below which two AUVs count as colliding (m).
        domain: the area whose border counts.
    """

    def __init__(self, n_auvs: int, control_timestep_s: float, collision_distance_m: float,
                 domain: Domain = DOMAIN) -> None:
        self.n = int(n_auvs)
        self.control_timestep_s = float(control_timestep_s)
        self.collision_distance_m = float(collision_distance_m)
        self.domain = domain
        self.service_rates_bps: list[float] = []
        self.service_events = 0
        self.energy_j = np.zeros(self.n)
        self.reward_sum = 0.0
        self.steps = 0
        self.path_m = np.zeros(self.n)
        self.collisions = 0
        self.border_violations = 0
        self.position_error_sum_m = np.zeros(self.n)
        self.position_error_count = np.zeros(self.n)
        self._iu = np.triu_indices(self.n, 1)

    def add_service(self, rate_bps: float) -> None:
        """One finished upload at ``rate_bps`` (bit/s)."""
        self.service_rates_bps.append(rate_bps)
        self.service_events += 1

    def add_step(self, *, positions_m: np.ndarray, prev_positions_m: np.ndarray,
                 energy_j: np.ndarray, reward: np.ndarray, estimate_m: np.ndarray) -> None:
        """One control step.

        Args:
            positions_m: true AUV positions after the step (N, 3) (m).
            prev_positions_m: true positions before it (N, 3) (m).
            energy_j: each AUV's electrical energy over the step (N,) (J).
            reward: the step's reward per AUV (N,).
            estimate_m: the USBL/EKF position estimates after the step (N, 3) (m; NaN: none).
        """
        self.steps += 1
        self.energy_j += energy_j
        self.reward_sum += float(reward.sum())
        self.path_m += np.linalg.norm(positions_m - prev_positions_m, axis=1)
        d = np.linalg.norm(positions_m[:, None, :] - positions_m[None, :, :], axis=-1)
        self.collisions += int(np.count_nonzero(d[self._iu] < self.collision_distance_m))
        self.border_violations += int(np.count_nonzero(self.domain.outside(positions_m[:, :2])))
        err = np.linalg.norm(estimate_m[:, :2] - positions_m[:, :2], axis=1)
        ok = np.isfinite(err)
        self.position_error_sum_m[ok] += err[ok]
        self.position_error_count[ok] += 1

    def snapshot(self) -> MetricsSnapshot:
        """The accumulators as they are now, copied (a few small arrays): the metrics of the
        steps so far, computed only when :meth:`MetricsSnapshot.as_dict` is first called."""
        return MetricsSnapshot(tuple(self.service_rates_bps), self.service_events,
                               self.energy_j.copy(), self.reward_sum, self.steps,
                               self.path_m.copy(), self.collisions, self.border_violations,
                               self.position_error_sum_m.copy(),
                               self.position_error_count.copy(), self.control_timestep_s)

    def as_dict(self) -> dict:
        """The metrics over the steps so far (keys :data:`METRIC_KEYS`; a positioning error
        without any estimate is NaN)."""
        return self.snapshot().as_dict()


class MetricsSnapshot:
    """The accumulators of :class:`EpisodeMetrics` at one step; :meth:`as_dict` computes the
    metrics from them once, when first asked (a step record that nobody reads costs the
    copies only)."""

    __slots__ = ("_state", "_dict")

    def __init__(self, *state) -> None:
        self._state = state
        self._dict: dict | None = None

    def as_dict(self) -> dict:
        """The metrics (keys :data:`METRIC_KEYS`); the same dict on every call."""
        if self._dict is None:
            (rates, events, energy_j, reward_sum, steps, path_m, collisions, border,
             err_sum, err_count, dt) = self._state
            t = max(steps, 1) * dt
            # the values of np.sum, ndarray.mean and err_sum / err_count (NaN where there is
            # no estimate), without their Python-level wrappers and the errstate context
            err = np.divide(err_sum, err_count, out=np.full(err_sum.shape, np.nan),
                            where=err_count > 0)
            self._dict = {
                "SDR_Mbps": float(np.add.reduce(np.array(rates, dtype=np.float64)) / 1e6),
                "EC_W": float(np.add.reduce(energy_j) / energy_j.size / t),
                "ARPT": reward_sum / max(steps, 1),
                "SSN": events,
                "trajectory_length_m": path_m.tolist(),
                "collisions": collisions,
                "border_violations": border,
                "positioning_error_m": err.tolist(),
                "steps": steps,
            }
        return self._dict

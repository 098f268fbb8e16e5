"""The convergence rule of paper §IV.D: moving averages of SDR, EC and ARPT that stay flat
for ``patience`` consecutive episodes."""

from __future__ import annotations

import math

import numpy as np

from .config import Config

__all__ = ["ConvergenceMonitor", "make_convergence_monitor"]


class ConvergenceMonitor:
    """Tracks SDR, EC and ARPT per episode. The slope at episode t is the least-squares slope
    (per episode) of the moving average over its last ``window`` values."""

    METRICS = ("SDR_Mbps", "EC_W", "ARPT")

    def __init__(self, window: int, slope: float, patience: int) -> None:
        self.window, self.slope_max, self.patience = window, slope, patience
        self.history: dict[str, list] = {k: [] for k in self.METRICS}
        self.flat_run = 0
        self.converged_at: int | None = None

    def _slope(self, values: list) -> float:
        w = self.window
        if len(values) < 2 * w - 1:
            return math.inf
        x = np.asarray(values[-(2 * w - 1):], float)
        ma = np.convolve(x, np.ones(w) / w, mode="valid")  # last w moving averages
        t = np.arange(w) - (w - 1) / 2
        return float(np.dot(t, ma - ma.mean()) / np.dot(t, t))

    def update(self, episode: int, metrics: dict) -> dict:
        slopes = {}
        for k in self.METRICS:
            self.history[k].append(float(metrics[k]))
            slopes[k] = self._slope(self.history[k])
        flat = all(abs(s) < self.slope_max for s in slopes.values())
        self.flat_run = self.flat_run + 1 if flat else 0
        if self.converged_at is None and self.flat_run >= self.patience:
            self.converged_at = episode
        return slopes

    def state_dict(self) -> dict:
        return dict(history=self.history, flat_run=self.flat_run, converged_at=self.converged_at)

    def load_state_dict(self, sd: dict) -> None:
        self.history = {k: list(v) for k, v in sd["history"].items()}
        self.flat_run, self.converged_at = sd["flat_run"], sd["converged_at"]


def make_convergence_monitor(cfg: Config) -> ConvergenceMonitor:
    lg = cfg.logger
    return ConvergenceMonitor(lg.convergence_window, lg.convergence_slope,
                              lg.convergence_patience)

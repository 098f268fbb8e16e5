"""The convergence rule of paper §IV.D: the 25-episode moving averages of SDR, EC and ARPT
stay flat for ``patience`` consecutive episodes, each against a threshold in its own units."""

from __future__ import annotations

import sys

if __name__ == "__main__" and not __package__:  # python training/convergence.py: run as -m
    import os
    import runpy

    sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    runpy.run_module("training.convergence", run_name="__main__", alter_sys=True)
    sys.exit(0)

import math

import numpy as np

from .config import Config

__all__ = ["ConvergenceMonitor", "make_convergence_monitor", "ma_slope", "noise_slope_std",
           "replay_log"]


def _slope_weights(window: int) -> np.ndarray:
    """a with ``ma_slope(x) = a · x`` for the last ``2·window − 1`` values x."""
    t = np.arange(window) - (window - 1) / 2
    c = t / np.dot(t, t)  # least-squares slope of ``window`` equally spaced values
    a = np.zeros(2 * window - 1)
    for k in range(window):  # moving average k covers values k .. k + window − 1
        a[k:k + window] += c[k] / window
    return a


def ma_slope(values, window: int) -> float:
    """Least-squares slope (per episode) of the last ``window`` moving averages (each over
    ``window`` values) of ``values``; inf while fewer than ``2·window − 1`` values exist."""
    if len(values) < 2 * window - 1:
        return math.inf
    x = np.asarray(values[-(2 * window - 1):], float)
    ma = np.convolve(x, np.ones(window) / window, mode="valid")
    t = np.arange(window) - (window - 1) / 2
    return float(np.dot(t, ma - ma.mean()) / np.dot(t, t))


def noise_slope_std(window: int) -> float:
    """Standard deviation of :func:`ma_slope` for independent values of unit standard
    deviation and no trend: ``‖a‖`` for the slope's weights a (0.0124 for a window of 25).
    A flat series of spread σ shows slopes of about this × σ per episode."""
    return float(np.linalg.norm(_slope_weights(window)))


class ConvergenceMonitor:
    """Tracks SDR (Mbps), EC (W) and ARPT per episode. At episode t each metric's slope is
    :func:`ma_slope` of its history; the episode is flat when every ``|slope|`` is below that
    metric's threshold, and the run has converged after ``patience`` flat episodes in a row.

    Args:
        window: the moving-average window (paper §IV.D: 25).
        slopes: per metric (``SDR_Mbps``, ``EC_W``, ``ARPT``) the ``|slope|`` per episode, in
            the metric's units, below which it counts as flat.
        patience: consecutive flat episodes (paper §IV.D: 50).
    """

    METRICS = ("SDR_Mbps", "EC_W", "ARPT")

    def __init__(self, window: int, slopes: dict[str, float], patience: int) -> None:
        if set(slopes) != set(self.METRICS):
            raise ValueError(f"slopes = {slopes!r}; expected a threshold for each of "
                             f"{', '.join(self.METRICS)}")
        self.window, self.slope_max, self.patience = window, dict(slopes), patience
        self.history: dict[str, list] = {k: [] for k in self.METRICS}
        self.flat_run = 0
        self.converged_at: int | None = None

    def update(self, episode: int, metrics: dict) -> dict:
        slopes = {}
        for k in self.METRICS:
            self.history[k].append(float(metrics[k]))
            slopes[k] = ma_slope(self.history[k], self.window)
        flat = all(abs(s) < self.slope_max[k] for k, s in slopes.items())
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
    return ConvergenceMonitor(lg.convergence_window, {
        "SDR_Mbps": lg.convergence_slope_sdr_mbps, "EC_W": lg.convergence_slope_ec_w,
        "ARPT": lg.convergence_slope_arpt}, lg.convergence_patience)


def replay_log(path: str, cfg: Config | None = None) -> dict:
    """The rule replayed on a run's ``train.csv`` (one row per episode): the episode it
    converged at (None: never), the longest flat stretch, and per metric the fraction of the
    episodes (once a slope exists) whose slope is below its threshold."""
    import csv

    monitor = make_convergence_monitor(cfg or Config())
    longest, flat, n = 0, dict.fromkeys(monitor.METRICS, 0), 0
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            slopes = monitor.update(int(row["episode"]),
                                    {k: float(row[k]) for k in monitor.METRICS})
            longest = max(longest, monitor.flat_run)
            if all(math.isfinite(s) for s in slopes.values()):
                n += 1
                for k, s in slopes.items():
                    flat[k] += abs(s) < monitor.slope_max[k]
    return dict(converged_at=monitor.converged_at, longest_flat_run=longest,
                flat_fraction={k: round(v / n, 2) if n else None for k, v in flat.items()})


if __name__ == "__main__":
    import json
    import sys

    from training.envs import hide_no_display_warning

    hide_no_display_warning()

    for p in sys.argv[1:] or ["results/training-runs/td3_train.csv"]:
        print(p, json.dumps(replay_log(p)))

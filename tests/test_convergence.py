"""The convergence rule of paper §IV.D with a threshold per metric in its own units
(``training/convergence.py``; the defaults in ``LoggerConfig``)."""

from __future__ import annotations

import numpy as np
import pytest

try:
    import torch  # noqa: F401

    from training import cli, config, convergence
except ImportError:  # pragma: no cover - installed without the training extras
    cli = config = convergence = None

pytestmark = pytest.mark.skipif(cli is None, reason="training extras not installed")

# the spread of the shipped TD3 over 10 evaluation episodes (results/training-runs/table.md, N = 2,
# ESC): the scale the default thresholds are derived from
SIGMA = dict(SDR_Mbps=0.45, EC_W=55.23, ARPT=1.01)
LEVEL = dict(SDR_Mbps=1.8, EC_W=585.0, ARPT=-0.67)


def _defaults() -> dict:
    lg = config.LoggerConfig()
    return dict(SDR_Mbps=lg.convergence_slope_sdr_mbps, EC_W=lg.convergence_slope_ec_w,
                ARPT=lg.convergence_slope_arpt)


def test_the_noise_slope_is_what_independent_noise_gives():
    rng = np.random.default_rng(0)
    w = 25
    slopes = [convergence.ma_slope(rng.standard_normal(2 * w - 1), w) for _ in range(4000)]
    assert np.std(slopes) == pytest.approx(convergence.noise_slope_std(w), rel=0.05)
    assert convergence.noise_slope_std(w) == pytest.approx(0.0124, abs=5e-5)
    # a linear trend is recovered exactly
    assert convergence.ma_slope(list(3.0 + 0.7 * np.arange(60)), w) == pytest.approx(0.7)


def test_the_defaults_are_twice_the_noise_slope_in_each_metrics_units():
    f = 2 * convergence.noise_slope_std(config.LoggerConfig().convergence_window)
    for k, v in _defaults().items():
        assert v == pytest.approx(f * SIGMA[k], rel=0.05), k


def _run(monitor, episodes, trend=None, noise=1.0, seed=0):
    rng = np.random.default_rng(seed)
    trend = trend or {}
    for ep in range(1, episodes + 1):
        monitor.update(ep, {k: LEVEL[k] + trend.get(k, 0.0) * ep
                            + noise * SIGMA[k] * rng.standard_normal() for k in SIGMA})
    return monitor.converged_at


def test_a_noisy_plateau_converges_with_per_metric_thresholds_and_not_with_one():
    w, patience = 25, 50
    per_metric = convergence.ConvergenceMonitor(w, _defaults(), patience)
    # episode-to-episode spread at half the calibration scale: every slope is within the
    # thresholds (4 standard deviations of its noise), so the first chance counts
    assert _run(per_metric, 200, noise=0.5) == 2 * w - 1 + patience - 1
    one = convergence.ConvergenceMonitor(w, dict(SDR_Mbps=0.2, EC_W=0.2, ARPT=0.2), patience)
    assert _run(one, 400, noise=0.5) is None  # EC's noise alone is ~0.3 W per episode


@pytest.mark.parametrize("metric,per_episode", [("SDR_Mbps", 0.03), ("EC_W", 3.0),
                                                ("ARPT", 0.06)])
def test_a_drifting_metric_blocks_convergence(metric, per_episode):
    m = convergence.ConvergenceMonitor(25, _defaults(), 50)
    assert _run(m, 300, trend={metric: per_episode}, noise=0.5) is None


def test_an_old_runs_single_threshold_sets_the_three(tmp_path):
    cfg = config.override(config.Config(), {"logger": {"convergence_slope": 0.2}})
    lg = cfg.logger
    assert (lg.convergence_slope_sdr_mbps, lg.convergence_slope_ec_w,
            lg.convergence_slope_arpt) == (0.2, 0.2, 0.2)
    cfg, _ = cli.make_config("td3", ["--set", "logger.convergence_slope_ec_w=2.5",
                                     "--output-dir", str(tmp_path / "r")])
    assert cfg.logger.convergence_slope_ec_w == 2.5
    with pytest.raises(ValueError, match="logger.convergence_slope_arpt = 0.0"):
        config.override(config.Config(), {"logger": {"convergence_slope_arpt": 0}})


def test_replay_log_on_a_train_csv(tmp_path):
    rng = np.random.default_rng(1)
    lines = ["episode,SDR_Mbps,EC_W,ARPT"]
    for ep in range(1, 121):
        lines.append(f"{ep},{1.8 + 0.2 * rng.standard_normal()},"
                     f"{585 + 20 * rng.standard_normal()},{-0.6 + 0.4 * rng.standard_normal()}")
    (tmp_path / "train.csv").write_text("\n".join(lines) + "\n")
    got = convergence.replay_log(str(tmp_path / "train.csv"))
    assert got["converged_at"] == 98 and got["longest_flat_run"] == 120 - 48
    assert got["flat_fraction"] == dict(SDR_Mbps=1.0, EC_W=1.0, ARPT=1.0)

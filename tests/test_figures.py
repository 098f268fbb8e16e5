"""The quick start's and training's figures, checked for what a reader needs: the legend
covers no data, markers are explained, serviced nodes are marked, the criterion has its
unit and direction, the buffers' colours have a bar; the terminal table fits 80 columns;
learning curves over seeds with bands and robust limits."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.apps import analysis
from usvauv_mj.apps.runner import planner_kwargs
from usvauv_mj.logging import LogConfig, McapLogger, read_log
from usvauv_mj.policies import make_policy


def _episode(path, steps, planner="fim", seed=3, sea="ideal", criterion=None):
    kw = planner_kwargs(planner)
    if criterion:
        kw["criterion"] = criterion
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea=sea, usv_planner=planner, random=seed, episode_steps=steps,
        planner_kwargs=kw))
    pol = make_policy("greedy", 2, seed)
    ts = env.reset()
    with McapLogger(path, env, metadata={"seed": seed, "task_seed": seed,
                                         "policy": {"name": "greedy"}},
                    config=LogConfig(flush_interval_steps=50)) as log:
        log.log_reset()
        while not ts.last():
            ts = env.step(pol(ts))
            log.log_step()
    return read_log(path)


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    d = tmp_path_factory.mktemp("figlogs")
    lg = _episode(d / "a.mcap", 160)
    s = analysis.summarize(lg)
    analysis._labels([s])
    return lg, s, d


def _boxes(fig):
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    return r


def _overlap(a, b) -> bool:
    return not (a.x1 <= b.x0 or b.x1 <= a.x0 or a.y1 <= b.y0 or b.y1 <= a.y0)


def test_trajectories_legend_is_outside_and_explains_every_marker(logged):
    lg, s, _ = logged
    fig, notes = analysis.trajectories_figure([lg], [s])
    r = _boxes(fig)
    (legend,) = fig.legends
    box = legend.get_window_extent(r)
    for ax in fig.axes:
        if ax.get_visible():
            assert not _overlap(box, ax.get_window_extent(r)), ax.get_title()
    texts = {t.get_text() for t in legend.get_texts()}
    for needed in ("USV", "USV end", "AUV 0", "AUV 1", "AUV start", "AUV end", "sensor node",
                   "serviced node", "USBL/EKF estimate"):
        assert needed in texts


def test_trajectories_mark_the_serviced_nodes_and_zoom_on_the_estimates(logged):
    lg, s, _ = logged
    task = lg.topic("/task")
    served = set()  # the node an AUV had targeted the step before it finished an upload
    for prev, cur in zip(task[:-1], task[1:], strict=True):
        for k, x in enumerate(cur["reward_terms"]["transmission"]):
            if x > 0:
                served.add(int(prev["target"][k]))
    assert served, "the episode should service a node"
    assert set(analysis._serviced_nodes(lg).tolist()) == served
    fig, _ = analysis.trajectories_figure([lg], [s])
    main = fig.axes[0]
    (zoom,) = [a for a in fig.axes if a.get_title().startswith("zoom")]
    assert f"{len(served)} of 30 nodes serviced" in main.get_title()
    rings = [c for c in main.collections if c.get_offsets().shape[0] == len(served)
             and np.allclose(c.get_facecolors()[:, 3] if len(c.get_facecolors()) else 0, 0)]
    assert rings  # one hollow ring per serviced node
    assert zoom.get_visible() and "USBL/EKF" in zoom.get_title()
    x0, x1 = zoom.get_xlim()
    assert 5.0 <= x1 - x0 <= 60.0  # metres, not the 200 m map


def test_the_map_shows_a_track_that_left_the_area_and_the_area_boundary(logged):
    """A failed episode ends with an AUV more than 50 m outside the area: the map widens to
    show where it went and draws the area's boundary (named in the legend); a track inside
    the area keeps the area as the map."""
    import matplotlib.pyplot as plt

    from usvauv_mj.domain import DOMAIN

    lg, s, _ = logged
    fig, _ = analysis.trajectories_figure([lg], [s])
    assert fig.axes[0].get_xlim() == (0, DOMAIN.x_m) and fig.axes[0].get_ylim() == (
        0, DOMAIN.y_m)
    assert "operating area" not in {t.get_text() for t in fig.legends[0].get_texts()}
    plt.close(fig)
    fig, ax = plt.subplots()
    handles: dict = {}
    xy = np.array([[43.0, 165.0], [-51.0, 140.0], [120.0, 60.0], [np.nan, np.nan]])
    analysis._map_limits(ax, xy, handles)
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert x0 < -51.0 and x1 > DOMAIN.x_m and y0 < 0.0 and y1 > DOMAIN.y_m
    (area,) = ax.patches
    assert area.get_xy() == (0.0, 0.0) and (area.get_width(), area.get_height()) == (
        DOMAIN.x_m, DOMAIN.y_m)
    assert "operating area" in handles
    plt.close(fig)


def test_criterion_axis_has_unit_and_direction(logged, tmp_path):
    lg, s, _ = logged
    fig, _ = analysis.criterion_figure([lg], [s])
    label = fig.axes[0].get_ylabel()
    assert "m²" in label and "lower is better" in label  # aopt, the default criterion
    d = _episode(tmp_path / "d.mcap", 30, criterion="dopt")
    sd = analysis.summarize(d)
    fig, _ = analysis.criterion_figure([d], [sd])
    assert "higher is better" in fig.axes[0].get_ylabel()
    fig, _ = analysis.criterion_figure([lg, d], [s, sd])  # mixed: said in the label
    assert "lower is better" in fig.axes[0].get_ylabel()
    assert "higher is better" in fig.axes[0].get_ylabel()


def test_buffers_have_a_colour_bar_a_distinct_capacity_line_and_an_outside_legend(logged):
    lg, s, _ = logged
    fig, _ = analysis.buffers_figure([lg], [s])
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert any("data rate" in lb for lb in labels)  # the colour bar
    ax = fig.axes[0]
    cap = [ln for ln in ax.lines if ln.get_label().startswith("buffer capacity")][0]
    ndo = [ln for a in fig.axes for ln in a.lines if ln.get_label() == "full buffers N_DO"][0]
    assert cap.get_color() != ndo.get_color()
    r = _boxes(fig)
    legend = ax.get_legend()
    assert not _overlap(legend.get_window_extent(r), ax.get_window_extent(r))
    rates = {float(x) for x in lg.topic("/task/nodes")[0]["rates_per_step"]}
    cbar = [a for a in fig.axes if "data rate" in a.get_ylabel()][0]
    assert {float(t) for t in cbar.get_yticks()} >= rates  # a tick per discrete rate


def test_terminal_table_fits_80_columns_and_spells_out_the_metrics(logged):
    lg, s, _ = logged
    rows = analysis.metrics_rows([s])
    rows = [dict(rows[0], log=f"/a/very/long/folder/name/of/a/run/episode_{i:03d}.mcap",
                 planner=p, seed=i, status="failed: AUV(s) [0] left the area by > 50 m"
                 if i == 1 else "complete") for i, p in enumerate(
                     ("fim (aopt)", "fixed_center", "td3_rs", "fixed_origin"))]
    out = analysis.format_terminal_table(rows)
    lines = out.splitlines()
    assert max(len(ln) for ln in lines) <= 80
    for word in ("SDR: sum data rate", "EC: mean electrical power", "ARPT: average reward",
                 "SSN: serviced sensor nodes"):
        assert word in " ".join(lines)
    assert any(ln.startswith("* ") for ln in lines)  # the failure's footnote, in full
    assert "episode_001.mcap: failed: AUV(s) [0] left the area by > 50 m" in " ".join(lines)
    assert any("episode_000.mcap" in ln for ln in lines)  # a long path keeps its end
    assert "failed*" in out and "fixed_center" in out


# -- learning curves ----------------------------------------------------------------------
def _train_csv(path, values, val_every=5):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        keys = ["SDR_Mbps", "EC_W", "ARPT", "SSN"]
        w.writerow(["episode", *keys, *(f"val_{k}" for k in keys), "converged"])
        for i, v in enumerate(values, start=1):
            val = [v] * 4 if i % val_every == 0 else [""] * 4
            w.writerow([i, v, 600 + v, v, 10 * v, *val, ""])


def test_learning_curves_band_over_seeds_and_robust_limits(tmp_path):
    from training import plot_curves as pc

    rng = np.random.default_rng(0)
    a = rng.normal(1.0, 0.1, 60)
    b = rng.normal(2.0, 0.1, 60)
    a[30] = -120.0  # one episode that ended with the failure penalty
    for name, vals in (("s0.csv", a), ("s1.csv", b)):
        _train_csv(tmp_path / name, vals)
    curves = [pc.load_curve(str(tmp_path / n)) for n in ("s0.csv", "s1.csv")]
    ep, mean, lo, hi = pc._group_curve(curves, "ARPT", 10)
    ma = [np.convolve(v, np.ones(10) / 10, mode="valid") for v in (a, b)]
    np.testing.assert_allclose(mean[9:], (ma[0] + ma[1]) / 2, rtol=1e-12)
    np.testing.assert_allclose(hi[9:] - mean[9:], np.std(np.stack(ma), axis=0), rtol=1e-9)
    assert np.all(np.isnan(mean[:9]))
    fig = pc.curves_figure([("TD3, N = 2", curves)], window=10, title="test")
    ax = [x for x in fig.axes if x.get_title().startswith("ARPT")][0]
    lo_lim, hi_lim = ax.get_ylim()
    assert lo_lim > -60.0 and hi_lim < 5.0  # the outlier does not flatten the panel
    assert any("off-scale episodes: 1 below" in t.get_text() for t in ax.texts)
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "TD3, N = 2 (2 seeds)" in texts and any("over the seeds" in t for t in texts)


def test_learning_curve_labels_say_what_the_runs_are(tmp_path):
    from training import plot_curves as pc

    run = tmp_path / "td3_r9"
    run.mkdir()
    _train_csv(run / "train.csv", np.ones(30))
    (run / "config.json").write_text(json.dumps({
        "algorithm": "td3", "env": {"n_auvs": 4, "sea": "extreme", "observation": "team"},
        "network": {"shared": True}, "replay_buffer": {"size": 200000}}))
    assert pc.describe(pc.load_curve(str(run))) == \
        "TD3 shared, N = 4, extreme, team observation, replay 2e5"
    assert pc.parse_spec("SAC, replay 2e5=a/train.csv,b") == ("SAC, replay 2e5",
                                                              ["a/train.csv", "b"])
    assert pc.parse_spec("runs/x") == (None, ["runs/x"])
    with pytest.raises(ValueError, match="empty label"):
        pc.parse_spec("=runs/x")
    with pytest.raises(FileNotFoundError, match="train.csv"):
        pc.load_curve(str(tmp_path / "nothing"))
    out = tmp_path / "c.png"
    assert pc.main([f"mine={run}", "--out", str(out), "--window", "5"]) == str(out)
    assert out.stat().st_size > 0

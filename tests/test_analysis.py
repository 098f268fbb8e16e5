"""Offline analysis: metrics recomputed from the logs, figures, truncated and bad input."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.apps import analysis, cli
from usvauv_mj.apps.runner import planner_kwargs
from usvauv_mj.logging import LogConfig, McapLogger, read_log
from usvauv_mj.logging.schemas import METRIC_KEYS
from usvauv_mj.policies import make_policy

STEPS = 40


def _episode(path, planner="fim", seed=0, steps=STEPS, policy="greedy"):
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="extreme", usv_planner=planner, random=seed, episode_steps=steps,
        planner_kwargs=planner_kwargs(planner)))
    pol = make_policy(policy, 2, seed)
    ts = env.reset()
    with McapLogger(path, env, metadata={"seed": seed, "task_seed": seed,
                                         "policy": {"name": policy}},
                    config=LogConfig(flush_interval_steps=5)) as log:
        log.log_reset()
        while not ts.last():
            ts = env.step(pol(ts))
            log.log_step()
    return env.task.metrics


@pytest.fixture(scope="module")
def two_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    fim, fixed = d / "fim.mcap", d / "fixed.mcap"
    return (fim, _episode(fim)), (fixed, _episode(fixed, planner="fixed_center", seed=1,
                                                  policy="random"))


def _assert_metrics_equal(got: dict, want: dict) -> None:
    assert set(got) == set(want)
    for k in METRIC_KEYS:
        np.testing.assert_allclose(np.asarray(got[k], float), np.asarray(want[k], float),
                                   rtol=1e-12, atol=1e-12, err_msg=k)


def test_recomputed_metrics_equal_the_tasks(two_logs):
    for path, metrics in two_logs:
        got, steps, notes = analysis.recompute_metrics(read_log(path))
        assert steps == STEPS and notes == []
        _assert_metrics_equal(got, metrics)
        # independent of the logged metrics: nothing of /task/metrics is used
        assert metrics["SSN"] == got["SSN"] and metrics["steps"] == STEPS


def test_analyze_writes_the_table_and_the_figures(two_logs, tmp_path):
    (fim, m_fim), (fixed, m_fixed) = two_logs
    report = analysis.analyze([fim, fixed], tmp_path)
    assert report.notes == []
    names = {p.name for p in report.files}
    assert names == {"metrics.md", "metrics.csv", "trajectories.png", "positioning_error.png",
                     "fim_criterion.png", "node_buffers.png"}
    for p in report.files:
        assert p.stat().st_size > 0
    assert [s.label for s in report.summaries] == ["fim / greedy", "fixed_center / random"]
    with open(tmp_path / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["planner"] for r in rows] == ["fim", "fixed_center"]
    for r, m in zip(rows, (m_fim, m_fixed), strict=True):
        assert float(r["SDR_Mbps"]) == m["SDR_Mbps"]
        assert float(r["ARPT"]) == m["ARPT"]
        assert int(r["SSN"]) == m["SSN"]
        assert [float(x) for x in r["trajectory_length_m"].split(";")] == \
            m["trajectory_length_m"]
    md = (tmp_path / "metrics.md").read_text()
    assert "fixed_center" in md and f"{m_fim['SDR_Mbps']:.3f}" in md


def test_truncated_log_gives_a_partial_result(two_logs, tmp_path):
    (fim, _), _ = two_logs
    data = fim.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    report = analysis.analyze([cut], tmp_path / "out")
    (s,) = report.summaries
    assert 0 < s.steps < STEPS and s.partial
    assert any("truncated" in n for n in report.notes)
    assert any(f"partial: the metrics cover {s.steps} of {STEPS} steps" in n
               for n in report.notes)
    # the metrics of the steps it holds are the task's metrics at that step
    logged = {m["step"]: m for m in read_log(fim).topic("/task/metrics")}[s.steps]
    _assert_metrics_equal(s.metrics, {k: logged[k] for k in METRIC_KEYS})
    assert "partial" in report.table


def test_log_without_a_channel_skips_what_needs_it(two_logs, tmp_path):
    (fim, _), _ = two_logs
    log = read_log(fim)
    del log.messages["/water/field"]
    del log.messages["/planning"]
    s = analysis.summarize(log)
    files, notes = analysis.make_figures([log], [s], tmp_path)
    assert {p.name for p in files} == {"trajectories.png", "positioning_error.png",
                                       "node_buffers.png"}
    assert any("/water/field" in n for n in notes)
    assert any("/planning" in n for n in notes)
    del log.messages["/task"]
    with pytest.raises(analysis.AnalysisError, match="/task"):
        analysis.summarize(log)


def _analyze_cli(capsys, *args):
    rc = cli.main(["analyze", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_analyze_regenerates_the_metrics(two_logs, tmp_path, capsys):
    (fim, m_fim), _ = two_logs
    rc, out, err = _analyze_cli(capsys, fim, "--out", tmp_path)
    assert rc == 0, err
    assert f"{m_fim['SDR_Mbps']:.3f}" in out and f"{m_fim['ARPT']:.2f}" in out
    assert (tmp_path / "trajectories.png").exists()


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all\n" * 40,
                                     b"\x89MCAP0\r\n" + b"\xff" * 100])
def test_cli_analyze_rejects_a_bad_file_without_a_traceback(tmp_path, capsys, content):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    rc, out, err = _analyze_cli(capsys, bad, "--out", tmp_path / "out")
    assert rc == 2
    assert err.startswith("usvauv-mj analyze: error: ")
    assert "bad.mcap" in err and "Traceback" not in err + out


def test_cli_analyze_missing_file_and_mixed_input(two_logs, tmp_path, capsys):
    rc, _, err = _analyze_cli(capsys, tmp_path / "nope.mcap", "--out", tmp_path)
    assert rc == 2 and "no such file" in err and "Traceback" not in err
    (fim, _), _ = two_logs
    bad = tmp_path / "bad.mcap"
    bad.write_text("garbage")
    rc, out, err = _analyze_cli(capsys, fim, bad, "--out", tmp_path / "mixed", "--no-figures")
    assert rc == 0  # a partial result that says what was missing
    assert "warning: skipped" in err and "bad.mcap" in err
    assert "fim.mcap" in out

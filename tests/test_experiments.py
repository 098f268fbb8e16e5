"""``usvauv-mj experiment``: specs, budgets and seeds, the Ray grid (killed and resumed), the
aggregation against a hand computation, and the planner options of ``run`` / ``evaluate``."""

from __future__ import annotations

import csv
import glob
import hashlib
import json
import math
import os
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from usvauv_mj.apps import experiments
from usvauv_mj.apps.experiments import report
from usvauv_mj.apps.experiments import specs as S
from usvauv_mj.apps.experiments.report import Row, paired

ROOT = Path(__file__).resolve().parents[1]

try:
    import ray  # noqa: F401
    import torch  # noqa: F401
except ImportError:  # pragma: no cover - installed without the experiments extras
    ray = None
needs_ray = pytest.mark.skipif(ray is None, reason="experiments extras (ray, torch) not installed")


# -- budgets, seeds, specs -------------------------------------------------------------------
def test_budget_and_seeds_parse_and_refuse_bad_values():
    assert experiments.parse_budget("paper").episodes == 450
    assert experiments.parse_budget("paper").steps_per_episode == 1000
    assert experiments.parse_budget("smoke").cpus_per_trial == 1
    assert experiments.parse_budget("paper").cpus_per_trial == 2
    b = experiments.parse_budget("120")
    assert (b.episodes, b.steps_per_episode, b.name) == (120, 1000, "120-episodes")
    for bad in ("0", "-3", "lots", "1e9"):
        with pytest.raises(ValueError, match=f"--budget '{bad}'"):
            experiments.parse_budget(bad)
    assert experiments.parse_seeds("3") == (0, 1, 2)
    assert experiments.parse_seeds("0,4,7") == (0, 4, 7)
    for bad in ("0", "x", "0,0", "1,-1", "101"):
        with pytest.raises(ValueError, match=f"--seeds '{bad}'"):
            experiments.parse_seeds(bad)


def test_every_artefact_has_a_spec_and_shared_trials_are_shared():
    names = experiments.spec_names()
    for name in ("table3", "fig5", "fig6", "table4", "shared", "fig8", "fig9", "fig10",
                 "table5", "table6", "all"):
        assert name in names
    budget, seeds = experiments.parse_budget("paper"), (0, 1, 2)
    assert experiments.parse_budget("450") is budget  # the paper's budget by its number
    t3 = experiments.get_spec("table3")
    assert {c.label for c in t3.conditions} == {f"{a} ({s})" for a in ("TD3", "DDPG", "SAC")
                                                for s in ("ISC", "ESC")}
    assert len(t3.trials(seeds)) == 18

    def key(spec, label, seed=0):
        c = next(c for c in experiments.get_spec(spec).conditions if c.label == label)
        return c.trial.__class__(**{**c.trial.__dict__, "seed": seed}).key(budget)

    # the default configuration (TD3, extreme, N = 2, FIM at nit 24, default reward) is one
    # trial, whichever training grid asks for it
    same = {key("table3", "TD3 (ESC)"), key("table4", "N=2"), key("fig5", "energy x 1"),
            key("fig6", "safety x 1")}
    assert len(same) == 1
    assert key("table3", "TD3 (ESC)", 0) != key("table3", "TD3 (ESC)", 1)
    assert key("shared", "shared TD3 N=2") != key("table4", "N=2")  # the recipe is identity
    # the frame ablation: its compass-heading rows are Table IV's trials (trained once), its
    # target-frame rows differ by the recipe, which changes the action frame and nothing else
    for n in (2, 4):
        assert key("frame", f"TD3, compass heading N={n}") == key("table4", f"N={n}")
        assert key("frame", f"TD3, target frame N={n}") != key("table4", f"N={n}")
    recipe = json.loads(S.recipe_path("target_frame").read_text())
    assert {k: v for k, v in recipe.items() if k != "_comment"} == {
        "env": {"action_frame": "target"}}
    # the paper ran the compass rows only: the target-frame rows carry no paper numbers and
    # their comparison is the project's question, not a claim of the paper's
    frame = experiments.get_spec("frame")
    assert not frame.comparisons and frame.questions == (
        ("TD3, target frame N=2", "TD3, compass heading N=2"),
        ("TD3, target frame N=4", "TD3, compass heading N=4"))
    assert [bool(c.paper) for c in frame.conditions] == [True, False, True, False]
    n_all, _ = S.projected_cost_s(experiments.resolve("all"), budget, seeds, 2)
    n_sum = sum(S.projected_cost_s([s], budget, seeds, 2)[0]
                for s in experiments.resolve("all"))
    assert n_all < n_sum  # counted once
    with pytest.raises(ValueError, match="unknown experiment 'table9'"):
        experiments.get_spec("table9")


def test_evaluation_only_artefacts_train_nothing_and_share_equal_rows():
    kinds = {n: experiments.get_spec(n).kind for n in experiments.spec_names() if n != "all"}
    assert {n for n, k in kinds.items() if k == "evaluation"} == {"table5", "table6", "fig8",
                                                                  "fig10"}
    assert {n for n, k in kinds.items() if k == "training"} == {"table3", "table4", "fig5",
                                                                "fig6", "shared", "frame"}
    for n in ("table5", "table6", "fig8", "fig10"):
        spec = experiments.get_spec(n)
        assert not spec.conditions and spec.trials((0, 1, 2)) == []
        # rows differ only in the USV planner, its options or N: one sea, one actor
        assert {r.sea for r in spec.evaluations} == {"extreme"}
    sha, eb = "0" * 64, S.EvalBudget()

    def row_key(name, label):
        r = next(r for r in experiments.get_spec(name).evaluations if r.label == label)
        return r.key(sha, eb)

    same = {row_key("table5", "FIM (aopt)"), row_key("table6", "nit=24"),
            row_key("fig8", "N=2, USV on aopt"), row_key("fig10", "FIM (aopt)")}
    assert len(same) == 1
    assert row_key("table5", "FIM (paper's -det J)") == row_key("fig8", "N=2, USV on -det J")
    assert row_key("table6", "nit=6") != row_key("table6", "nit=24")
    r = next(iter(experiments.get_spec("table6").evaluations))
    assert r.key(sha, eb) != r.key("1" * 64, eb) != r.key(sha, S.EvalBudget(episodes=21))
    rows, cost = S.projected_eval_cost_s(experiments.resolve("all"), eb, 2)
    assert rows == 14 and cost > 0  # 7 + 3 + 4 + 0 distinct rows
    assert eb.episodes >= 20 and eb.first_seed == 200_000
    assert S.eval_budget(experiments.parse_budget("smoke")) == S.EvalBudget(episodes=2,
                                                                           steps=25)
    for bad in (dict(episodes=0), dict(steps=0), dict(first_seed=0)):
        with pytest.raises(ValueError, match="evaluation"):
            S.EvalBudget(**bad)
    with pytest.raises(ValueError, match="options of the fim planner"):
        S.EvalRow("x", planner="fixed_center", planner_options={"nit": 6})


def test_trial_command_lines_carry_the_configuration():
    budget = experiments.parse_budget("smoke")
    c = next(c for c in experiments.get_spec("fig5").conditions if c.label == "energy x 2")
    argv = c.trial.train_argv(budget, "/x/run")
    assert argv[argv.index("--output-dir") + 1] == "/x/run"
    assert argv[argv.index("--episodes") + 1] == "2" and "--sync" in argv
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
    assert sets == ['env.reward={"energy": 0.0005}']
    ev = c.trial.eval_argv(budget, "/x/run/actor.npz", "/x/run/eval")
    assert ev[ev.index("--episodes") + 1] == "2"
    # the greedy and random baselines on the same held-out episodes as the trial's actor
    assert ev[ev.index("--scripted") + 1:ev.index("--scripted") + 3] == ["greedy", "random"]
    t = S.TrialSpec(planner_options={"nit": 6})
    ev = t.eval_argv(budget, "/a.npz", "/e")
    assert ev[ev.index("--nit") + 1] == "6"
    c = next(c for c in experiments.get_spec("fig6").conditions if c.label == "safety x 10")
    sets = [a for a in c.trial.train_argv(budget, "/r") if a.startswith("env.reward=")]
    assert json.loads(sets[0].partition("=")[2]) == {"border": 1.0, "collision": 60.0}
    # the shared-TD3 recipe: its config file, hashed into the trial's identity
    c = next(c for c in experiments.get_spec("shared").conditions if c.trial.n_auvs == 4)
    argv = c.trial.train_argv(budget, "/r")
    assert argv[0] == "--config" and argv[1].endswith("training/config/td3_shared_prior.json")
    assert c.trial.identity(budget)["recipe"]["name"] == "shared_prior"
    assert c.trial.dirname(budget).startswith("td3_shared_prior-extreme-n4-fim-s0-")
    assert "recipe" not in S.TrialSpec().identity(budget)  # earlier trials keep their keys
    with pytest.raises(ValueError, match="recipe = 'nope'"):
        S.TrialSpec(recipe="nope")


def test_trial_specs_refuse_bad_fields():
    for kw, msg in ((dict(algorithm="ppo"), "algorithm = 'ppo'"),
                    (dict(sea="calm"), "sea = 'calm'"), (dict(n_auvs=5), "n_auvs = 5"),
                    (dict(planner_options={"popsize": 3}), "planner_options"),
                    (dict(reward={"speed": 1.0}), "reward = "), (dict(seed=-1), "seed = -1")):
        with pytest.raises(ValueError, match=msg):
            S.TrialSpec(**kw)


def test_table5_takes_the_rl_usv_planners_when_the_runner_has_them(monkeypatch):
    from usvauv_mj.planning import planner

    monkeypatch.setattr(planner, "RUN_PLANNERS", ("fim", "fixed_origin", "fixed_center"))
    labels = [r.label for r in S._build()["table5"].evaluations]
    assert labels == ["FIM (aopt)", "FIM (dopt)", "FIM (paper's -det J)", "fixed centre",
                      "fixed origin"]
    monkeypatch.setattr(planner, "RUN_PLANNERS", (*planner.RUN_PLANNERS, "td3_rs", "td3_rd"))
    t5 = S._build()["table5"]
    rows = {r.label: r for r in t5.evaluations}
    assert rows["TD3-R/S"].paper["SSN"] == "39.0±10.35"
    assert rows["TD3-R/S"].task_options() == {"criterion": "aopt"}  # reported, not steering
    assert ("FIM (aopt)", "TD3-R/D") in t5.comparisons
    assert t5.paired_metrics[0] == "positioning error (m)"  # Fig. 11's claim


def test_table5_command_is_experiment_table5_with_the_same_options():
    """``usvauv-mj table5`` is an alias: the parsed options are those of ``experiment
    table5`` (its spec, rows and statistics are the experiment's; only ``--seeds``, of the
    training grids, is not offered)."""
    from usvauv_mj.apps.cli import build_parser

    opts = ["--budget", "smoke", "--episodes", "3", "--policy", "p.npz", "--out", "o",
            "--records", "r", "--report", "--force", "--cpus", "1"]
    alias = vars(build_parser().parse_args(["table5", *opts]))
    full = vars(build_parser().parse_args(["experiment", "table5", *opts]))
    assert alias.pop("command") == "table5" and full.pop("command") == "experiment"
    assert alias == full
    with pytest.raises(SystemExit):
        build_parser().parse_args(["table5", "--seeds", "2"])


def test_an_evaluation_episode_reports_the_tasks_own_positioning_error():
    """The EKF error curve of an evaluation-only row, recomputed per step from the task's
    records, averages to the task's own positioning metric; its raw fixes are worse."""
    from usvauv_mj.apps.experiments import tasks
    from usvauv_mj.policies.manifest import policy_for

    out = tasks.evaluation_episode(policy_for(2).path, 2, "extreme", "fixed_center",
                                   {"criterion": "aopt"}, 12, 200000, False)
    m, ekf = out["metrics"], out["steps"]["ekf_m"]
    assert m["steps"] == 12 and ekf.shape == (12,) and np.all(np.isfinite(ekf))
    assert m["positioning_error_m"] == pytest.approx(float(np.mean(ekf)), rel=1e-9)
    assert m["raw_error_m"] > m["positioning_error_m"] > 0.0


def test_paired_comparison_counts_wins_in_the_metric_direction():
    a = Row("A", None, [0, 1, 2], [{"ARPT": 1.0, "EC (W)": 100.0}, {"ARPT": 0.0, "EC (W)": 90.0},
                                   {"ARPT": 2.0, "EC (W)": 300.0}], {})
    b = Row("B", None, [0, 2, 5], [{"ARPT": 0.5, "EC (W)": 150.0}, {"ARPT": 3.0, "EC (W)": 10.0},
                                   {"ARPT": 9.0, "EC (W)": 1.0}], {})
    p = paired(a, b, "ARPT")  # common seeds 0 and 2: +0.5 and -1.0
    assert (p["n"], p["A better on"], p["mean A − B"]) == (2, "1/2", "-0.250")
    # t with 1 degree of freedom: mean ± 12.706 * std / sqrt(2), std = 1.5 / sqrt(2)
    half = 12.7062047 * (1.5 / math.sqrt(2)) / math.sqrt(2)
    assert p["95 % CI"] == f"[{-0.25 - half:.3f}, {-0.25 + half:.3f}]"
    assert p["CI excludes 0"] == "no"
    p = paired(a, b, "EC (W)")  # lower is better: 100 < 150 wins, 300 > 10 loses
    assert p["A better on"] == "1/2"
    a.values[0]["positioning error (m)"], a.values[2]["positioning error (m)"] = 0.1, 0.2
    b.values[0]["positioning error (m)"], b.values[1]["positioning error (m)"] = 0.3, 0.4
    p = paired(a, b, "positioning error (m)")  # lower is better, on both common seeds
    assert (p["A better on"], p["mean A − B"]) == ("2/2", "-0.200")
    assert p["paired t p"] == "–"  # -0.2 both times: no spread, no test; the CI is the mean
    assert (p["95 % CI"], p["CI excludes 0"]) == ("[-0.200, -0.200]", "yes")
    b.values[0]["positioning error (m)"], b.values[1]["positioning error (m)"] = 0.1003, 0.2001
    p = paired(a, b, "positioning error (m)")  # a tenth of a millimetre: not "-0.000"
    assert (p["A better on"], p["mean A − B"]) == ("2/2", "-0.0002")


def test_the_statistics_helper_against_a_hand_computation():
    from scipy import stats as sps

    from usvauv_mj.stats import mean_ci, paired_difference

    a = [1.0, 2.0, 4.0, 7.0, 7.5]
    b = [0.5, 2.5, 3.0, 5.0, 6.0]
    d = np.subtract(a, b)  # 0.5, -0.5, 1, 2, 1.5
    p = paired_difference(a, b)
    sd = statistics.stdev(d)
    half = sps.t.ppf(0.975, 4) * sd / math.sqrt(5)
    assert (p.n, p.better) == (5, 4)
    assert p.mean == pytest.approx(0.9) and p.std == pytest.approx(sd)
    assert (p.ci_low, p.ci_high) == pytest.approx((0.9 - half, 0.9 + half))
    t = 0.9 / (sd / math.sqrt(5))
    assert p.p_t == pytest.approx(2 * sps.t.sf(t, 4))
    assert p.p_wilcoxon == pytest.approx(sps.wilcoxon(d).pvalue)
    assert paired_difference(a, b, higher_is_better=False).better == 1
    one = paired_difference([1.0], [3.0])
    assert (one.n, one.mean, one.better) == (1, -2.0, 0) and math.isnan(one.ci_low)
    assert paired_difference([], []).n == 0
    m, lo, hi, n = mean_ci([1.0, 2.0, 3.0, float("nan")])
    assert (m, n) == (2.0, 3) and (lo, hi) == pytest.approx(
        (2.0 - sps.t.ppf(0.975, 2) / math.sqrt(3), 2.0 + sps.t.ppf(0.975, 2) / math.sqrt(3)))
    with pytest.raises(ValueError, match="2 of A against 3 of B"):
        paired_difference([1, 2], [1, 2, 3])
    with pytest.raises(ValueError, match="finite"):
        paired_difference([1, float("nan")], [1, 2])
    with pytest.raises(ValueError, match="confidence = 1.5"):
        paired_difference([1, 2], [1, 2], confidence=1.5)


def test_fig9_draws_the_paper_layout_and_its_optima_table(tmp_path):
    from usvauv_mj.apps.experiments.figures import FIGURE_FILES

    res = experiments.run_experiment("fig9", experiments.parse_budget("paper"), (0,),
                                     out=str(tmp_path / "fig9"), write=lambda _: None)
    names = sorted(p.name for p in res.outputs["fig9"])
    assert names == sorted(FIGURE_FILES["fim_maps"]) and "fig9_fim_maps.png" in names
    for name in names:
        if name.endswith(".png"):
            assert (tmp_path / "fig9" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the optima are the committed table's (the DE is seeded)
    assert ((tmp_path / "fig9" / "table.csv").read_text()
            == (ROOT / "results" / "fig9" / "table.csv").read_text())


COMMITTED_WITH_MATPLOTLIB = "3.11.2"
"""The matplotlib that drew the committed figures (a PNG's bytes depend on its version)."""


@pytest.mark.parametrize("argv, out", [
    (["experiment", "table4", "--budget", "smoke", "--seeds", "1"],
     "results/table4/budget-smoke"),
    (["experiment", "fig10", "--budget", "smoke"], "results/fig10/eval-2x25"),
    (["table5"], "results/table5"),
    (["experiment", "table4"], "results/table4"),
    (["experiment", "shared"], "results/shared"),
    (["experiment", "table3"], "results/table3"),
    (["experiment", "table6"], "results/table6"),
    (["experiment", "fig8"], "results/fig8"),
    (["experiment", "fig10"], "results/fig10"),
    (["experiment", "frame"], "results/frame")],
    ids=["table4-smoke", "fig10-smoke", "table5-alias", "table4", "shared", "table3", "table6",
         "fig8", "fig10", "frame"])
def test_report_from_a_clone_rebuilds_the_committed_tables_byte_for_byte(tmp_path, argv, out):
    """The committed records (``results/records/``) are all ``--report`` needs: in a copy
    of them and of the committed outputs, as a fresh clone has them (no trial folders, no
    Ray), it writes every table that ``experiment`` made byte for byte, and every figure too
    (with the matplotlib that drew them); ``usvauv-mj table5`` is ``experiment table5``."""
    import shutil

    import matplotlib

    shutil.copytree(ROOT / "results" / "records", tmp_path / "results" / "records")
    shutil.copytree(ROOT / out, tmp_path / out)
    manifest = json.loads((ROOT / out / ".usvauv-mj-outputs.json").read_text())["files"]
    committed = {p.name: p.read_bytes() for p in (ROOT / out).iterdir()
                 if manifest.get(p.name, {}).get("command") == "experiment"}
    for name in committed:
        if name.endswith((".md", ".csv", ".png")):
            (tmp_path / out / name).unlink()  # written again from the records alone
    env = {**_env(), "RAY_ADDRESS": "127.0.0.1:1"}  # nothing may start or join Ray
    r = _cli(*argv, "--report", cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    assert "recorded; nothing run" in r.stderr
    names = [n for n in committed if n.endswith((".md", ".csv", ".png"))]
    assert any(n.endswith(".md") for n in names)
    assert any(n.endswith(".png") for n in names) or out == "results/frame"  # tables only
    for name in names:
        if name.endswith(".png") and matplotlib.__version__ != COMMITTED_WITH_MATPLOTLIB:
            continue
        assert (tmp_path / out / name).read_bytes() == committed[name], name
    assert not (tmp_path / "runs").exists()


def test_fig7_draws_error_bars_only_where_n_exceeds_one_and_names_its_seeds(monkeypatch):
    """Table IV with N = 4 on one seed of three: no zero-width bar at N = 4, its n written
    under its tick, one figure legend that names what is drawn, and a footer that names each
    row's seeds instead of claiming 0, 1, 2 for all."""
    from matplotlib.container import ErrorbarContainer

    from usvauv_mj.apps.experiments import figures, report

    def vals(k):
        return {"ARPT": 0.1 * k, "SDR (Mbps)": 1.0 + k, "EC (W)": 100.0 + k, "SSN": 10.0 + k}

    rows = [Row(f"N={n}", n, [0, 1, 2] if n < 4 else [0],
                [vals(k) for k in ([0, 1, 2] if n < 4 else [0])], {},
                {"greedy": [vals(5)] * (3 if n < 4 else 1)}) for n in (1, 2, 3, 4)]
    drawn = []
    monkeypatch.setattr(figures, "_save", lambda guard, name, fig, tag: drawn.append((fig, tag)))
    spec = experiments.get_spec("table4")
    tag = f"budget 100-episodes, {report._seeds_text(rows, (0, 1, 2))}"
    figures._bars(spec, rows, [], experiments.parse_budget("100"), (0, 1, 2), None, tag)
    (fig, footer), = drawn
    assert footer == "budget 100-episodes, seeds N=1: 0, 1, 2; N=2: 0, 1, 2; N=3: 0, 1, 2; " \
                     "N=4: 0"
    for ax in fig.axes:
        (bars,) = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
        xs = sorted({round(float(x), 6) for seg in bars.lines[2][0].get_segments()
                     for x, _ in seg})
        assert xs == [1.0, 2.0, 3.0], ax.get_title()  # none at N = 4 (n = 1)
        ticks = [t.get_text() for t in ax.get_xticklabels()]
        assert ticks == ["1\nn=3", "2\nn=3", "3\nn=3", "4\nn=1"]
        assert not ax.texts  # no note on a bar, where an error bar or a mark would cross it
        labels = ax.get_legend_handles_labels()[1]
        assert labels == ["greedy (the same episodes)", "trained (mean over seeds)"]
        assert ax.get_legend() is None  # one legend for the figure, over no panel's data
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [
        "trained (mean over seeds)", "greedy (the same episodes)"]
    assert report._seeds_text(rows[:3], (0, 1, 2)) == "seeds 0, 1, 2"


def test_fig5_writes_each_weights_n_under_its_tick(monkeypatch):
    """Figs. 5 and 6: n under each weight's tick (not a note beside the point, where the
    error bar crosses it), error bars only where n > 1."""
    from matplotlib.container import ErrorbarContainer

    from usvauv_mj.apps.experiments import figures

    spec = experiments.get_spec("fig5")
    vals = {"SDR (Mbps)": 1.0, "EC (W)": 500.0, "SSN": 10.0}
    rows = [Row(c.label, c.x, seeds, [dict(vals) for _ in seeds], {})
            for c, seeds in zip(spec.conditions, ([0, 1], [0], [0, 1, 2], [0, 1]),
                                strict=True)]
    drawn = []
    monkeypatch.setattr(figures, "_save", lambda guard, name, fig, tag: drawn.append(fig))
    figures._sweep(spec, rows, [], experiments.parse_budget("10"), (0, 1, 2), None, "tag")
    (fig,) = drawn
    for ax in fig.axes:
        ticks = [t.get_text() for t in ax.get_xticklabels()]
        assert ticks == [f"{c.x:g}\nn={k}" for c, k in zip(spec.conditions, (2, 1, 3, 2),
                                                           strict=True)]
        assert not ax.texts
        (bars,) = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
        assert len(bars.lines[2][0].get_segments()) == 3  # none at the n = 1 weight


def test_fig4_says_which_conditions_no_panel_draws_yet(monkeypatch, tmp_path):
    """Table III with only TD3 (ESC) recorded: the ideal-sea panels are not left blank but
    say which conditions have no record yet, and the extreme-sea legend names the missing
    ones beside the one it draws."""
    from dataclasses import replace
    from types import SimpleNamespace

    from usvauv_mj.apps.experiments import figures

    spec, budget = experiments.get_spec("table3"), experiments.parse_budget("smoke")
    (td3,) = [c for c in spec.conditions if c.label == "TD3 (ESC)"]
    trials = []
    for s in (0, 1):
        d = tmp_path / f"s{s}"
        d.mkdir()
        (d / "train.csv").write_text("episode,SDR_Mbps,EC_W,ARPT\n" + "".join(
            f"{e},{0.1 * e + s},{500 + e},{-1 - s}\n" for e in range(30)))
        trials.append(SimpleNamespace(key=replace(td3.trial, seed=s).key(budget),
                                      record_dir=d, recorded=True))
    drawn = []
    monkeypatch.setattr(figures, "_save", lambda guard, name, fig, tag: drawn.append(fig))
    figures._curves(spec, [], trials, budget, (0, 1), None, "tag")
    (fig,) = drawn
    ideal, extreme = fig.axes[:3], fig.axes[3:]
    for ax in ideal:
        assert not ax.get_lines()
        (note,) = [t.get_text() for t in ax.texts]
        assert note.startswith("no trial recorded yet:")
        assert all(lab in note for lab in ("TD3 (ISC)", "DDPG (ISC)", "SAC (ISC)")), note
    for ax in extreme:
        assert len(ax.get_lines()) == 1 and not ax.texts
    legend = extreme[0].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["TD3 (ESC) (n=2)"]
    assert legend.get_title().get_text() == "n=0 (not recorded yet): DDPG (ESC), SAC (ESC)"


def test_the_report_says_how_failed_episodes_ended(tmp_path):
    """From the records: each row's failed episodes over its seeds with their causes (the
    AUVs they name left out) and the step they ended at; a baseline once, not per seed; a
    row with no failure is left out."""
    from dataclasses import replace
    from types import SimpleNamespace

    from usvauv_mj.apps.experiments import report

    spec, budget = experiments.get_spec("table4"), experiments.parse_budget("smoke")
    head = "policy,seed,steps,failure\n"
    eps = {(2, 0): "TD3,1,300,AUV(s) [1] left the area by > 50 m\nTD3,2,1000,\n"
                   "greedy,1,1000,\nrandom,1,400,AUV(s) [0] left the water\n",
           (2, 1): "TD3,1,100,AUV(s) [0] left the area by > 50 m\n"
                   'TD3,2,200,"AUV(s) [0, 1] left the area by > 50 m"\n'
                   "greedy,1,1000,\nrandom,1,400,AUV(s) [0] left the water\n",
           (1, 0): "TD3,1,1000,\ngreedy,1,1000,\nrandom,1,1000,\n"}
    trials = []
    for (n, seed), text in eps.items():
        (cond,) = [c for c in spec.conditions if c.x == n]
        d = tmp_path / f"n{n}s{seed}"
        d.mkdir()
        (d / "episodes.csv").write_text(head + text)
        trials.append(SimpleNamespace(key=replace(cond.trial, seed=seed).key(budget),
                                      record_dir=d, recorded=True, budget=budget))
    cells = report.failure_cells(spec, trials, (0, 1))
    assert cells == [
        {"policy": "N=2", "failed / episodes": "3/4",
         "how they ended": "left the area by > 50 m (3)",
         "steps at the end, median [min, max]": "200 [100, 300]"},
        {"policy": "random (N=2)", "failed / episodes": "1/1",
         "how they ended": "left the water (1)",
         "steps at the end, median [min, max]": "400 [400, 400]"}]
    # a divergence names its time and values: the causes still count over episodes
    assert report._cause("simulation diverged: non-finite state at t = 412.000 s (indices "
                         "[3 4])") == "simulation diverged"
    diverged = [{"failure": f"simulation diverged: generalised velocity 61.2 exceeds 50.0 at "
                            f"t = {t:.3f} s", "steps": str(t)} for t in (97, 120)]
    assert report._failure_row("X", diverged + [{"failure": "", "steps": "1000"}]) == {
        "policy": "X", "failed / episodes": "2/3", "how they ended": "simulation diverged (2)",
        "steps at the end, median [min, max]": "108.5 [97, 120]"}
    # a record without its steps still reports its failures
    assert report._failure_row("Y", [{"failure": "AUV(s) [0] left the water", "steps": ""}])[
        "steps at the end, median [min, max]"] == "–"


def test_the_report_says_how_often_training_episodes_ended_early(tmp_path):
    """Per row, the share of training episodes with ``terminated`` in each sixth of the
    budget, the mean over the recorded seeds; a record of a shorter run has no share in the
    blocks it did not reach; a row without a record is left out."""
    from dataclasses import replace
    from types import SimpleNamespace

    from usvauv_mj.apps.experiments import report

    spec = experiments.get_spec("table4")
    budget = replace(experiments.parse_budget("smoke"), episodes=12)
    term = {0: [1] * 6 + [0] * 6, 1: [1, 0] * 6}  # seed 0: learns to stay in; seed 1: not
    trials = []
    for seed, flags in [*term.items(), (2, [1, 1, 1])]:
        (cond,) = [c for c in spec.conditions if c.x == (2 if seed < 2 else 3)]
        d = tmp_path / f"s{seed}"
        d.mkdir()
        (d / "train.csv").write_text("episode,terminated\n" + "".join(
            f"{i + 1},{f}\n" for i, f in enumerate(flags)))
        (d / "episodes.csv").write_text("policy,seed\nTD3,1\n")
        trials.append(SimpleNamespace(key=replace(cond.trial, seed=seed if seed < 2 else 0)
                                      .key(budget), record_dir=d, recorded=True))
    cells = report.early_end_cells(spec, trials, budget, (0, 1))
    heads = [f"episodes {a}–{a + 1}" for a in range(1, 12, 2)]
    assert cells == [
        {"policy": "N=2", "n": 2, **dict(zip(heads, ["0.75"] * 3 + ["0.25"] * 3, strict=True))},
        {"policy": "N=3", "n": 1, **dict(zip(heads, ["1.00"] + ["–"] * 5, strict=True))}]


def test_each_budget_writes_to_its_own_folder():
    table4, fig9 = experiments.get_spec("table4"), experiments.get_spec("fig9")
    parse = experiments.parse_budget
    assert experiments.out_dir(table4, parse("paper")) == Path("results/table4")
    assert experiments.out_dir(table4, parse("100")) == Path("results/table4/budget-100")
    assert experiments.out_dir(table4, parse("smoke")) == Path(
        "results/table4/budget-smoke")
    assert experiments.out_dir(fig9, parse("10")) == Path("results/fig9")  # no training
    assert experiments.out_dir(table4, parse("10"), "x") == Path("x")
    assert experiments.out_dir(table4, parse("10"), "x", several=True) == Path("x/table4")
    table6 = experiments.get_spec("table6")  # evaluation only: by its episodes and actor
    assert experiments.out_dir(table6, parse("smoke")) == Path("results/table6")
    assert experiments.out_dir(table6, parse("smoke"), ebudget=S.EvalBudget(2, 25)) == Path(
        "results/table6/eval-2x25")
    from usvauv_mj.policies.manifest import SHIPPED_TD3_N2_EXTREME_FIM as other

    assert experiments.out_dir(table6, parse("paper"), policy=other).name.startswith(
        "eval-20x1000-actor-")


def test_a_title_says_less_than_the_paper_only_when_it_is():
    spec = experiments.get_spec("table4")
    for text, less in (("paper", False), ("450", False), ("1000", False), ("449", True),
                       ("10", True), ("smoke", True)):
        title = report._header(spec, experiments.parse_budget(text), (0, 1)).splitlines()[0]
        assert ("less than the paper's 450 episodes" in title) is less, (text, title)


def test_eta_counts_the_work_left_of_resumed_trials(tmp_path):
    from usvauv_mj.apps.experiments.ray_grid import Progress, episodes_logged

    assert episodes_logged(tmp_path) == 0  # no train.csv yet
    (tmp_path / "train.csv").write_text("episode,ARPT\n1,0.1\n2,0.2\n3,0.3\n")
    assert episodes_logged(tmp_path) == 3
    lines = []
    p = Progress("t", total=3, slots=2, guess_s=100.0, write=lines.append, eval_s=10.0,
                 eval_slots=2)
    # one trial resumed at 3 of 4 episodes (a quarter left) and one new, on 2 slots: the
    # guess for 1.25 trials of training, plus 3 evaluations of 10 s on 2 CPUs
    assert p.eta_s(1.25, 3) == pytest.approx(100.0 * 1.25 / 2 + 10.0 * 3 / 2)
    p.finished(30.0, 0.25)  # the resumed one: 30 s for a quarter, 120 s a trial
    assert p.eta_s(1.0) == pytest.approx(120.0 / 2)
    p.finished(180.0, 1.0)  # and a whole one in 180 s: 210 s for 1.25 trials, 168 s each
    assert p.eta_s(1.0) == pytest.approx(168.0 / 2)
    p.finished(5.0, 0.0)  # nothing trained (already done): no information
    assert p.eta_s(1.0) == pytest.approx(84.0)
    p.show(2, 1, 0, 1, 3, work_left=0.5)  # 168 s x 0.5 / 2 slots + 2 evaluations x 10 s / 2
    assert len(lines) == 1 and lines[0].startswith(
        "[t] trials: 2 done / 1 running / 0 pending of 3; evaluations 1/3; elapsed ")
    assert lines[0].endswith(", ETA 0:00:52")


def _cli(*argv, cwd=None, env=None):
    return subprocess.run([sys.executable, "-m", "usvauv_mj.apps.cli", *argv], capture_output=True,
                          text=True, cwd=cwd, env=env or _env(), timeout=300)


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    env["MUJOCO_GL"] = "disable"
    return env


class _FakeRay:
    """Ray's calls that ``run_grid`` makes, run in order: a task runs when submitted, and
    ``wait`` hands back the oldest task in flight; ``log`` is the order of submission."""

    def __init__(self, cpus: int) -> None:
        self.cpus, self.log, self.results = cpus, [], {}

    def cluster_resources(self) -> dict:
        return {"CPU": float(self.cpus)}

    def remote(self, fn=None, **_kw):
        if fn is None:
            return self.remote
        fake = self

        class Remote:
            def options(self, **_kw):
                return self

            def remote(self, *args):
                ref = object()
                fake.log.append((fn.__name__, args))
                fake.results[ref] = fn(*args)
                return ref

        return Remote()

    def wait(self, refs, num_returns=1, timeout=None):
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref):
        return self.results.pop(ref)

    def shutdown(self) -> None:
        pass


def test_evaluations_go_before_the_next_trainings(tmp_path, monkeypatch):
    from usvauv_mj.apps.experiments import ray_grid as grid
    from usvauv_mj.apps.experiments import tasks

    fake = _FakeRay(cpus=2)
    monkeypatch.setattr(grid, "_init_ray", lambda address, num_cpus: fake)
    monkeypatch.setattr(tasks, "train_trial", _fake_train)
    monkeypatch.setattr(tasks, "evaluate_trial", _fake_evaluate)
    trials = grid.plan_trials(experiments.resolve("table4"), experiments.parse_budget("10"),
                              (0, 1), tmp_path / "trials", tmp_path / "records")
    res = grid.run_grid("table4", trials, write=lambda _: None)  # N = 1..4: 2-CPU trainings
    assert not res.failures
    order = [(fn, Path(args[1]).name if fn == "_fake_train" else Path(args[1]).parent.name)
             for fn, args in fake.log]
    names = [t.run_dir.name for t in trials]
    # each trial is evaluated before the next one trains (Ray's queue alone would run every
    # training first: they were all waiting when the first evaluation came)
    assert order == [x for n in names for x in (("_fake_train", n), ("_fake_evaluate", n))]
    # and each evaluated trial is recorded: its files, and its actor where it is small
    for t in trials:
        meta = json.loads((t.record_dir / "trial.json").read_text())
        assert meta["key"] == t.key and meta["identity"] == t.spec.identity(t.budget)
        assert meta["env_steps"] == 1234 and meta["evaluation"]["baselines"] == [
            "greedy", "random"]
        for name in ("config.json", "train.csv", "summary.json", "episodes.csv"):
            assert (t.record_dir / name).read_bytes() == (
                (t.eval_dir if name == "episodes.csv" else t.run_dir) / name).read_bytes()
        # one 134 KB network per AUV: kept at every N; one of 250 KB per AUV (a wider
        # network) is over the limit and named
        kept = t.spec.seed == 0
        assert (t.record_dir / "actor.npz").is_file() == kept
        assert (meta["actor"]["file"] is None) != kept
        if kept:
            assert (t.record_dir / "actor.npz").read_bytes() == t.actor.read_bytes()
            assert meta["files"]["actor.npz"] == meta["actor"]["sha256"]
        else:
            assert meta["actor"]["note"] == (f"not kept: {250_000 * t.spec.n_auvs} bytes > "
                                             f"{200_000 * t.spec.n_auvs}")
    assert not list((tmp_path / "records").rglob(".tmp-*"))  # every record renamed in place
    # a re-run with the records alone (no trial folders: a fresh clone) runs nothing
    import shutil

    shutil.rmtree(tmp_path / "trials")
    fake.log.clear()
    lines = []
    res = grid.run_grid("table4", trials, write=lines.append)
    assert not fake.log and set(res.actions.values()) == {"recorded"}
    assert "nothing to run" in lines[-1]


def test_the_frame_ablation_reports_its_question_not_a_claim_of_the_papers(tmp_path,
                                                                          monkeypatch):
    """``frame``'s table pairs each target-frame row with its compass-heading row on the same
    seeds, said to be this project's question; only the compass rows have paper numbers."""
    from usvauv_mj.apps.experiments import ray_grid as grid
    from usvauv_mj.apps.experiments import tasks

    fake = _FakeRay(cpus=2)
    monkeypatch.setattr(grid, "_init_ray", lambda address, num_cpus: fake)
    monkeypatch.setattr(tasks, "train_trial", _fake_train)
    def evaluate(argv, out_dir):  # every column of a real evaluation, two episodes
        head = ("policy,sea,N,seed,SDR_Mbps,EC_W,ARPT,SSN,steps,trajectory_length_m,"
                "collisions,border_violations,positioning_error_m,failure\n")
        n = int(argv[argv.index("--n-auvs") + 1])
        lines = [f'{p},extreme,{n},{200_000 + e},1.0,500.0,0.1,{3 + e},1000,"{[9.0] * n}",0,'
                 f'0,"{[0.2] * n}",\n' for p in ("TD3", "greedy", "random") for e in (0, 1)]
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "episodes.csv").write_text(head + "".join(lines))
        return dict(state="done", action="evaluated")

    monkeypatch.setattr(tasks, "evaluate_trial", evaluate)
    budget = experiments.parse_budget("10")
    trials = grid.plan_trials(experiments.resolve("frame"), budget, (0,), tmp_path / "trials",
                              tmp_path / "records")
    assert not grid.run_grid("frame", trials, write=lambda _: None).failures
    experiments.run_experiment("frame", budget, (0,), out=str(tmp_path / "out"),
                               trials_dir=str(tmp_path / "trials"),
                               records_dir=str(tmp_path / "records"), report_only=True)
    text = (tmp_path / "out" / "table.md").read_text()
    assert "the paper's claims (A beats B), this project's questions (A against B: the " \
           "paper ran no such comparison) and every row against the baselines" in text
    for n in (2, 4):
        assert f"| TD3, target frame N={n} | TD3, compass heading N={n} | SSN |" in text
    paper = text.split("The paper's numbers")[1].split("\n\n")[1]
    assert "compass heading N=2" in paper and "target frame" not in paper


def test_a_record_written_without_its_actor_gets_it_from_the_trial_folder(tmp_path):
    """A record the old 200 KB limit left without its actor gets that actor when the grid
    next skips the trial: only the file whose SHA-256 the record names, within the per-AUV
    limit; nothing else in the record changes, and a record with its actor stays as it is."""
    from usvauv_mj.apps.experiments import ray_grid as grid
    from usvauv_mj.apps.experiments import records

    budget = experiments.parse_budget("10")
    trials = grid.plan_trials([experiments.get_spec("table4")], budget, (0,),
                              tmp_path / "trials", tmp_path / "records")
    t = next(x for x in trials if x.spec.n_auvs == 2)
    _fake_train("td3", str(t.run_dir), [], [], t.spec.identity(budget))
    _fake_evaluate([], str(t.eval_dir))
    t.write_record()
    meta_path = t.record_dir / "trial.json"
    meta = json.loads(meta_path.read_text())
    size = t.actor.stat().st_size
    # as the 200 KB limit wrote it
    (t.record_dir / "actor.npz").unlink()
    del meta["files"]["actor.npz"]
    meta["actor"] = {"file": None, "bytes": size, "sha256": meta["actor"]["sha256"],
                     "note": f"not kept: {size} bytes > 200000"}
    meta_path.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    before = {p.name: p.read_bytes() for p in t.record_dir.iterdir()}
    good = t.actor.read_bytes()
    # another actor in the trial folder (retrained, say): not the one that was evaluated
    t.actor.write_bytes(b"y" * size)
    assert not t.attach_actor() and {p.name for p in t.record_dir.iterdir()} == set(before)
    t.actor.write_bytes(good)
    lines = []
    res = grid.run_grid("table4", [t], write=lines.append)
    assert res.actions == {t.key: "recorded"} and not res.failures
    assert "added its evaluated actor" in lines[0] and t.record_dir.name in lines[0]
    after = json.loads(meta_path.read_text())
    assert (t.record_dir / "actor.npz").read_bytes() == good
    assert after["actor"] == {"file": "actor.npz", "bytes": size,
                              "sha256": meta["actor"]["sha256"], "note": None}
    assert after["files"] == {**meta["files"], "actor.npz": meta["actor"]["sha256"]}
    assert {k: v for k, v in after.items() if k not in ("actor", "files")} == {
        k: v for k, v in meta.items() if k not in ("actor", "files")}
    assert sorted(p.name for p in t.record_dir.iterdir()) == sorted([*before, "actor.npz"])
    assert not t.attach_actor()  # it has its actor now: nothing changes
    # a call interrupted between the two renames (the actor in, trial.json not yet) is
    # completed by the next
    meta_path.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    assert t.attach_actor() and json.loads(meta_path.read_text()) == after
    # an actor over the per-AUV limit stays out
    assert records.actor_max_bytes(2) == 400_000 and records.actor_max_bytes(0) == 200_000
    big = tmp_path / "big"
    big.mkdir()
    (big / "actor.npz").write_bytes(b"z" * 400_001)
    rec = tmp_path / "rec"
    rec.mkdir()
    (rec / "trial.json").write_text(json.dumps({
        "identity": {"n_auvs": 2}, "files": {},
        "actor": {"file": None, "bytes": 400_001,
                  "sha256": records._sha(big / "actor.npz"), "note": "not kept"}}))
    assert not records.attach_actor(rec, big) and not (rec / "actor.npz").exists()
    (rec / "trial.json").write_text("{not json")  # a broken record: left alone
    assert not records.attach_actor(rec, t.run_dir)
    assert not list(tmp_path.rglob(".tmp-*"))


def test_a_grid_runs_seed_major_and_resumes_a_part_trained_trial_first(tmp_path, monkeypatch):
    """Plan order is every row's first seed before any row's second, across artefacts too
    (a grid cut short has each row at n >= 1); a trial an interruption left with a
    checkpoint goes before fresh ones, one cut off before its first checkpoint (it restarts
    from scratch) keeps its place."""
    from usvauv_mj.apps.experiments import ray_grid as grid
    from usvauv_mj.apps.experiments import tasks

    budget = experiments.parse_budget("10")
    trials = grid.plan_trials(experiments.resolve("table3"), budget, (0, 1, 2),
                              tmp_path / "trials", tmp_path / "records")
    assert [t.spec.seed for t in trials] == [0] * 6 + [1] * 6 + [2] * 6
    assert len({t.condition.label for t in trials[:6]}) == 6  # each of Table III's rows
    every = grid.plan_trials(experiments.resolve("all"), budget, (0, 1, 2), tmp_path / "t",
                             None)
    seeds = [t.spec.seed for t in every]
    assert seeds == sorted(seeds) and len(every) == 60  # all's 20 distinct rows, 3 seeds each
    fake = _FakeRay(cpus=2)
    monkeypatch.setattr(grid, "_init_ray", lambda address, num_cpus: fake)
    monkeypatch.setattr(tasks, "train_trial", _fake_train)
    monkeypatch.setattr(tasks, "evaluate_trial", _fake_evaluate)
    part, early = trials[7], trials[2]  # cut off after a checkpoint; before the first one
    for t in (part, early):
        t.run_dir.mkdir(parents=True)
        (t.run_dir / "train.csv").write_text("episode,frames\n1,10\n2,20\n3,30\n")
    (part.run_dir / "checkpoints").mkdir()
    (part.run_dir / "checkpoints" / "last.pt").write_bytes(b"checkpoint")
    assert (part.state(), early.state()) == ("resumable", "new")
    res = grid.run_grid("table3", trials[:9], write=lambda _: None)
    assert not res.failures
    order = [Path(args[1]).name for fn, args in fake.log if fn == "_fake_train"]
    assert order == [part.run_dir.name] + [t.run_dir.name for t in trials[:9] if t is not part]


def _fake_train(algorithm, run_dir, new_argv, budget_argv, identity):
    """A training that writes what a finished run leaves (the actor: one 134 KB network per
    AUV with seed 0, as the paper's; one of 250 KB per AUV, over the record's limit, with any
    other seed)."""
    d = Path(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    (d / ".started").write_text(json.dumps({"t": time.time()}))
    (d / "config.json").write_text(json.dumps({"identity": identity}))
    (d / "train.csv").write_text("episode,frames,ARPT\n1,1234,0.5\n")
    n = identity["n_auvs"]
    (d / "actor.npz").write_bytes(b"x" * n * (134_000 if identity["seed"] == 0 else 250_000))
    (d / "summary.json").write_text(json.dumps({"frames": 1234, "episodes": 1}))
    return dict(state="done", action="started", wall_s=1.0)


def _fake_evaluate(argv, out_dir):
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    (Path(out_dir) / "episodes.csv").write_text(
        "policy,sea,N,seed,SDR_Mbps\nTD3,extreme,2,200000,1.0\ngreedy,extreme,2,200000,2.0\n")
    return dict(state="done", action="evaluated")


def test_an_empty_evaluation_is_not_an_evaluation(tmp_path, monkeypatch):
    """A header-only ``episodes.csv`` (a crash, a hostile file) is neither counted by
    ``--report`` nor recorded; the grid evaluates the trial again."""
    from usvauv_mj.apps.experiments import ray_grid as grid
    from usvauv_mj.apps.experiments import records, tasks

    budget = experiments.parse_budget("smoke")
    (t,) = grid.plan_trials([experiments.get_spec("table4")], budget, (0,), tmp_path / "trials",
                            tmp_path / "records")[:1]
    _fake_train("td3", str(t.run_dir), [], [], t.spec.identity(budget))
    t.eval_dir.mkdir(parents=True)
    (t.eval_dir / "episodes.csv").write_text("policy,sea,N,seed,SDR_Mbps\n")
    assert t.state() == "done" and not t.evaluated and not t.recorded
    with pytest.raises(FileNotFoundError, match="holds no evaluated episode"):
        t.write_record()
    with pytest.raises(ValueError, match="none of table4's 4 trials at budget smoke"):
        experiments.run_experiment("table4", budget, (0,), out=str(tmp_path / "out"),
                                   trials_dir=str(tmp_path / "trials"),
                                   records_dir=str(tmp_path / "records"), report_only=True)
    assert records.data_rows(t.eval_dir / "episodes.csv") == 0
    fake = _FakeRay(cpus=2)
    monkeypatch.setattr(grid, "_init_ray", lambda address, num_cpus: fake)
    monkeypatch.setattr(tasks, "run_training_command",
                        lambda argv, log: _fake_evaluate(argv, t.eval_dir) and 0)
    res = grid.run_grid("table4", [t], write=lambda _: None)
    assert [fn for fn, _ in fake.log] == ["evaluate_trial"] and not res.failures
    assert t.evaluated and t.recorded


def test_a_trial_killed_before_its_first_checkpoint_starts_over(tmp_path, monkeypatch):
    """Ctrl-C in a grid's first seconds leaves a trial with its config and an empty
    ``checkpoints/``: the re-run starts it over (it used to fail "already holds a run" on every
    re-run); a folder with a run the experiment did not make is left alone."""
    from usvauv_mj.apps.experiments import tasks

    calls = []

    def fake_cli(argv, log):
        d = Path(argv[argv.index("--output-dir") + 1])
        calls.append((list(argv), sorted(p.name for p in d.iterdir())))
        (d / "config.json").write_text("{}")
        (d / "checkpoints").mkdir()
        (d / "summary.json").write_text("{}")
        return 0

    monkeypatch.setattr(tasks, "run_training_command", fake_cli)
    d = tmp_path / "trial"
    d.mkdir()
    (d / tasks.TRIAL_MARKER).write_text("{}")
    (d / "config.json").write_text("{}")
    (d / "checkpoints").mkdir()  # empty: killed before episode 1's checkpoint
    (d / "tb").mkdir()
    argv = ["--seed", "0", "--output-dir", str(d)]
    out = tasks.train_trial("td3", str(d), argv, ["--episodes", "2"], {"seed": 0})
    assert (out["state"], out["action"]) == ("done", "restarted"), out
    (cmd, seen), = calls
    assert "--resume" not in cmd and "--force" not in cmd
    assert "config.json" not in seen and "checkpoints" not in seen and "tb" not in seen
    assert tasks.TRIAL_MARKER in seen  # the experiment's own files stay
    attempts = [json.loads(x)["action"] for x in
                (d / "experiment_attempts.jsonl").read_text().splitlines()]
    assert attempts == ["restarted"]
    # without the marker, the run is someone else's: refused, nothing removed
    other = tmp_path / "other"
    other.mkdir()
    (other / "config.json").write_text("{}")
    (other / "checkpoints").mkdir()
    with pytest.raises(FileExistsError, match="the experiment did not make"):
        tasks.train_trial("td3", str(other), argv, [], {})
    assert sorted(p.name for p in other.iterdir()) == [tasks.LOCK, ".started", "checkpoints",
                                                       "config.json"]


def test_evaluation_only_artefact_on_paired_seeds_from_records(tmp_path, monkeypatch):
    """Fig. 10 and Table VI at a tiny size, the episodes played in this process (a Ray that
    runs each task when it is submitted): every row on the same held-out seeds, one record per
    distinct row (nit 24 is both artefacts'), and ``--report`` from a copy of the records
    writes the same bytes."""
    import shutil

    from usvauv_mj.apps.experiments import ray_grid as grid

    monkeypatch.setattr(grid, "_init_ray", lambda address, num_cpus: _FakeRay(cpus=2))
    budget = experiments.parse_budget("smoke")
    rec, kw = tmp_path / "rec", dict(write=lambda _: None, eval_episodes=2)
    r10 = experiments.run_experiment("fig10", budget, (0,), out=str(tmp_path / "fig10"),
                                     records_dir=str(rec), **kw)
    assert not r10.failures and set(r10.actions.values()) == {"evaluated"}
    lines: list[str] = []
    r6 = experiments.run_experiment("table6", budget, (0,), out=str(tmp_path / "table6"),
                                    records_dir=str(rec), **{**kw, "write": lines.append})
    assert sorted(r6.actions.values()) == ["evaluated"] * 3 + ["recorded"]  # nit 24: fig10's
    counts = [int(m) for m in re.findall(r"episodes (\d+)/6;", "\n".join(lines))]
    assert counts and counts == sorted(counts)  # a recorded row's episodes still count
    rows = sorted((rec / "evaluations" / "2x25").iterdir())
    assert len(rows) == 4
    seeds = set()
    for d in rows:
        meta = json.loads((d / "record.json").read_text())
        assert meta["identity"]["first_seed"] == 200_000 and meta["identity"]["steps"] == 25
        assert meta["actor"]["path"] == "usvauv_mj/assets/td3_shared_extreme_fim.npz"
        eps = list(csv.DictReader(open(d / "episodes.csv", encoding="utf-8")))
        seeds.add(tuple(int(e["seed"]) for e in eps))
        with np.load(d / "curves.npz") as c:
            assert c["ekf_m_mean"].shape == (25,) and int(c["ekf_m_n"][0]) == 2
        with np.load(d / "trace.npz") as z:
            assert int(z["seed"]) == 200_000 and z["nodes_xy"].shape == (30, 2)
    assert seeds == {(200000, 200001)}  # paired: the same seeds in every row
    text = (tmp_path / "table6" / "table.md").read_text()
    assert "evaluation only, 2 episodes x 25 steps per row" in text and "nit=24 | nit=6" in text
    paired_rows = list(csv.DictReader(open(tmp_path / "table6" / "paired.csv",
                                           encoding="utf-8")))
    assert {r["B"] for r in paired_rows} == {"nit=6", "nit=12", "nit=18"}
    assert all(r["n"] == "2" for r in paired_rows)
    # from a copy of the records (no Ray, nothing played), the same bytes
    clone = tmp_path / "clone"
    shutil.copytree(rec, clone / "rec")
    for name in ("fig10", "table6"):
        shutil.copytree(tmp_path / name, clone / name)
    monkeypatch.setattr(grid, "_init_ray", None)  # nothing may start Ray
    for name in ("fig10", "table6"):
        experiments.run_experiment(name, budget, (0,), out=str(clone / name),
                                   records_dir=str(clone / "rec"), report_only=True, **kw)
        for f in sorted((tmp_path / name).iterdir()):
            assert (clone / name / f.name).read_bytes() == f.read_bytes(), (name, f.name)
    # Fig. 10: every window (the third too) has the tracks, the nodes and the start markers
    from usvauv_mj.apps.experiments import evaluation, figures

    eb = S.EvalBudget(2, 25)
    spec = experiments.get_spec("fig10")
    plans = evaluation.plan_evaluations([spec], eb, "auto", rec)["fig10"]
    drawn = []
    monkeypatch.setattr(figures, "_save", lambda guard, name, fig, tag: drawn.append(fig))
    figures._trajectories_eval(spec, report.eval_rows(spec, plans), plans, eb, None, "tag")
    (fig,) = drawn
    assert len(fig.axes) == 3
    for ax in fig.axes:
        tracks = [ln for ln in ax.lines if len(ln.get_xdata()) > 1]
        assert len(tracks) == 3  # AUV 0, AUV 1, the USV, each moving in this window
        starts = [ln for ln in ax.lines if ln.get_marker() == "o" and len(ln.get_xdata()) == 1]
        assert len(starts) == 3
        assert ax.collections and len(ax.collections[0].get_offsets()) == 30  # the nodes
    legend = fig.axes[0].get_legend_handles_labels()[1]
    assert {"AUV 0", "AUV 1", "USV", "sensor node", "start of the window"} <= set(legend)
    # one legend beside the windows, none inside one, where it would hide nodes or tracks
    assert all(ax.get_legend() is None for ax in fig.axes)
    (fig_legend,) = fig.legends
    assert set(legend) <= {t.get_text() for t in fig_legend.get_texts()}
    # an actor that cannot serve a row's N is refused before anything runs
    from usvauv_mj.policies.manifest import SHIPPED_TD3_N2_EXTREME_FIM as n2_only

    with pytest.raises(ValueError, match="independent learners for N = 2, but a row needs "
                                         "N = 3"):
        experiments.run_experiment("fig8", budget, (0,), out=str(tmp_path / "f8"),
                                   records_dir=str(rec), policy=n2_only, **kw)
    assert not (tmp_path / "f8").exists()


def test_cli_lists_the_artefacts_and_refuses_bad_options(tmp_path):
    r = _cli("experiment", "--list", "--budget", "smoke", "--seeds", "2", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for name in experiments.spec_names():
        assert f"\n{name} " in r.stdout
    assert "budget smoke" in r.stdout and "seeds 0, 1" in r.stdout
    lines = {ln.split()[0]: ln.split() for ln in r.stdout.splitlines()[4:] if ln.strip()
             and not ln.startswith("cost")}
    # name kind trials shared rows episodes cost: every artefact with its own projection
    assert lines["table4"][1:3] == ["training", "8"] and lines["shared"][1:3] == ["training",
                                                                                  "4"]
    # FIM on aopt is table6's, fig8's and fig10's row too, FIM on -det J fig8's
    assert lines["table5"][1:6] == ["evaluation", "0", "2", "7", "14"]
    assert lines["fig9"][1] == "none"
    for name in ("table3", "table4", "shared", "table5", "table6", "fig8", "fig10"):
        h, m, sec = map(int, lines[name][6].split(":"))
        assert h * 3600 + m * 60 + sec > 0, name
        assert lines[name][7:9] == ["0", lines[name][6]], name  # no records here: all left
    # against the committed records: Table IV's 12 paper-budget trials and Table V's 7 rows
    # are recorded (a run would skip them), so nothing of them is left to pay for
    r = _cli("experiment", "--list", "--records", str(ROOT / "results" / "records"),
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = {ln.split()[0]: ln.split() for ln in r.stdout.splitlines()[4:] if ln.strip()
             and not ln.startswith("cost")}
    assert lines["table4"][7:9] == ["12", "0:00:00"]
    assert lines["table5"][7:9] == ["7", "0:00:00"]
    # another actor's rows are not the shipped one's: a run with it would evaluate them
    other = ROOT / "usvauv_mj" / "assets" / "td3_shared_alpha1_extreme_fim.npz"
    r = _cli("experiment", "--list", "--records", str(ROOT / "results" / "records"),
             "--policy", str(other), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    mine = {ln.split()[0]: ln.split() for ln in r.stdout.splitlines()[4:] if ln.strip()
            and not ln.startswith("cost")}
    assert int(mine["table5"][7]) < 7 and mine["table5"][8] != "0:00:00"
    assert mine["table4"][7:9] == ["12", "0:00:00"]  # training grids do not use --policy
    def secs(hms):
        h, m, sec = map(int, hms.split(":"))
        return h * 3600 + m * 60 + sec

    assert int(lines["table3"][7]) >= 3 and secs(lines["table3"][8]) < secs(lines["table3"][6])
    for argv, msg in ((["nope"], "unknown experiment 'nope'"),
                      (["table3", "--budget", "many"], "--budget 'many'"),
                      (["table3", "--seeds", "1,1"], "--seeds '1,1'"),
                      (["table3", "--cpus", "2", "--address", "127.0.0.1:1"],
                       "--cpus 2 sizes the local Ray")):
        r = _cli("experiment", *argv, cwd=tmp_path)
        assert r.returncode == 2 and msg in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not any(tmp_path.iterdir())  # nothing was written


# -- planner options of run and evaluate ----------------------------------------------------
def test_run_and_evaluate_take_the_planner_options():
    from usvauv_mj.apps.runner import RunConfig, planner_kwargs

    assert planner_kwargs("fim", "paper", 6) == {"criterion": "paper", "nit": 6}
    assert planner_kwargs("fim") == {}
    assert planner_kwargs("fixed_center", "dopt") == {"criterion": "dopt"}
    RunConfig(criterion="paper", nit=6)
    with pytest.raises(ValueError, match="unknown criterion 'best'"):
        RunConfig(criterion="best")
    with pytest.raises(ValueError, match="nit = 0"):
        RunConfig(nit=0)
    with pytest.raises(ValueError, match="nit = 6 is an option of the fim planner"):
        RunConfig(planner="fixed_origin", nit=6)
    from training import evaluate

    opts = evaluate.planner_options("fim", "paper", 12)
    env = evaluate._make_env(2, "ideal", "fim", 5, None, 0, opts)
    assert (env.task.planner.config.criterion, env.task.planner.config.nit) == ("paper", 12)
    with pytest.raises(ValueError, match="options of the fim planner"):
        evaluate.planner_options("fixed_origin", None, 6)


# -- the smoke grid on local Ray: killed mid-run, re-run to completion --------------------------
def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _wait_until_no_trial_is_held(trials, timeout_s: float = 120.0) -> None:
    """A Ray worker of the killed command can outlive it (outside its process group) and
    finish the trial it was training; wait until no trial's lock (``tasks.py``: an flock on
    ``<trial>/.lock``) is held, so the snapshot below is what the re-run will find."""
    import fcntl

    t0 = time.time()
    while True:
        held = []
        for lock_path in glob.glob(str(trials / "*" / ".lock")):
            with open(lock_path, "a") as f:
                try:
                    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    fcntl.flock(f, fcntl.LOCK_UN)
                except OSError:
                    held.append(lock_path)
        if not held:
            return
        assert time.time() - t0 < timeout_s, f"trials still held after {timeout_s} s: {held}"
        time.sleep(0.2)


@pytest.fixture(scope="module")
def smoke_grid(tmp_path_factory):
    """Runs ``table3 --budget smoke --seeds 2``, SIGKILLs it once some trials have finished,
    notes what was on disk, then re-runs the same command to completion."""
    base = tmp_path_factory.mktemp("experiment")
    trials, out, recs = base / "trials", base / "out", base / "records"
    argv = [sys.executable, "-m", "usvauv_mj.apps.cli", "experiment", "table3", "--budget", "smoke",
            "--seeds", "2", "--out", str(out), "--trials-dir", str(trials), "--cpus", "2",
            "--records", str(recs)]
    with open(base / "first.log", "w") as log:
        proc = subprocess.Popen(argv, cwd=base, env=_env(), stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
    try:
        t0 = time.time()
        while len(glob.glob(str(trials / "*" / "summary.json"))) < 2:
            assert proc.poll() is None, (base / "first.log").read_text()
            assert time.time() - t0 < 240, "no trial finished in 240 s"
            time.sleep(0.2)
        os.kill(proc.pid, signal.SIGKILL)  # kill -9 of the command, mid-grid
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    time.sleep(1.0)
    try:  # what Ray left of the killed command (its session, started by this test)
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    _wait_until_no_trial_is_held(trials)
    before = {}
    for d in sorted(trials.iterdir()):
        summary, attempts = d / "summary.json", d / "experiment_attempts.jsonl"
        before[d.name] = dict(
            done=summary.is_file(), sha=_sha(summary) if summary.is_file() else None,
            attempts=attempts.read_text() if attempts.is_file() else "",
            resumable=(d / "checkpoints" / "last.pt").is_file() and not summary.is_file(),
            recorded=(recs / "trials" / "smoke" / d.name / "trial.json").is_file())
    second = subprocess.run(argv, cwd=base, env=_env(), capture_output=True, text=True,
                            timeout=600)
    third = subprocess.run(argv, cwd=base, env=_env(), capture_output=True, text=True,
                           timeout=300)
    return dict(trials=trials, out=out, before=before, second=second, third=third, recs=recs)


@needs_ray
def test_killed_grid_completes_without_redoing_finished_trials(smoke_grid):
    g = smoke_grid
    assert g["second"].returncode == 0, g["second"].stderr[-3000:]
    err = g["second"].stderr
    assert "trials:" in err and "running" in err and "pending" in err and "ETA" in err
    dirs = sorted(g["trials"].iterdir())
    assert len(dirs) == 12  # 3 algorithms x 2 seas x 2 seeds
    finished_before = [n for n, b in g["before"].items() if b["done"]]
    assert len(finished_before) >= 2
    for d in dirs:
        assert (d / "summary.json").is_file() and (d / "eval-2x25" / "episodes.csv").is_file()
        assert (g["recs"] / "trials" / "smoke" / d.name / "trial.json").is_file()
        log = d / "experiment_attempts.jsonl"
        attempts = [json.loads(line)["action"] for line in
                    (log.read_text() if log.is_file() else "").splitlines()]
        b = g["before"].get(d.name, {"done": False, "resumable": False})
        if b["done"]:  # not redone: no attempt since, its summary untouched
            assert (log.read_text() if log.is_file() else "") == b["attempts"], d.name
            assert _sha(d / "summary.json") == b["sha"]
        elif b["resumable"]:  # killed after a checkpoint: resumed from it
            assert attempts[-1] == "resumed", (d.name, attempts)
    # finished before the kill: recorded then (evaluated too) or now, never trained again
    recorded = sum(1 for b in g["before"].values() if b["recorded"])
    done_only = len(finished_before) - recorded
    assert (f"{recorded} recorded" in g["second"].stdout) == (recorded > 0)
    assert (f"{done_only} skipped" in g["second"].stdout) == (done_only > 0)
    # a third run has nothing to do: no Ray, the same tables
    assert g["third"].returncode == 0, g["third"].stderr
    assert "nothing to run" in g["third"].stderr
    assert "12 recorded" in g["third"].stdout


@needs_ray
def test_smoke_aggregation_equals_a_hand_computation(smoke_grid):
    g = smoke_grid
    out, trials = g["out"], g["trials"]
    table = {r["policy"]: r for r in csv.DictReader(open(out / "table.csv", encoding="utf-8"))}
    learned = {"TD3 (ISC)", "TD3 (ESC)", "DDPG (ISC)", "DDPG (ESC)", "SAC (ISC)", "SAC (ESC)"}
    assert set(table) == learned | {f"{b} ({x})" for b in ("greedy", "random") for x in learned}
    for label, row in table.items():
        if label not in learned:
            continue
        alg, sea = label.split(" (")
        sea = {"ISC)": "ideal", "ESC)": "extreme"}[sea]
        per_seed = {}
        for s in (0, 1):
            (d,) = glob.glob(str(trials / f"{alg.lower()}-{sea}-n2-fim-s{s}-*"))
            eps = list(csv.DictReader(open(Path(d) / "eval-2x25" / "episodes.csv",
                                           encoding="utf-8")))
            # the trial's actor and the two baselines, on the same two held-out episodes
            assert sorted(e["policy"] for e in eps)[-4:] == ["greedy", "greedy", "random",
                                                             "random"]
            assert {(e["policy"], int(e["seed"])) for e in eps if e["policy"] == "greedy"} \
                == {("greedy", 200000), ("greedy", 200001)}
            eps = [e for e in eps if e["policy"] not in ("greedy", "random")]
            assert len(eps) == 2 and {int(e["seed"]) for e in eps} == {200000, 200001}
            per_seed[s] = {k: statistics.fmean(float(e[k]) for e in eps)
                           for k in ("SDR_Mbps", "EC_W", "ARPT", "SSN")}
        assert row["n"] == "2"
        for col, key, fmt in (("SDR (Mbps)", "SDR_Mbps", ".2f"), ("EC (W)", "EC_W", ".2f"),
                              ("ARPT", "ARPT", ".2f"), ("SSN", "SSN", ".1f")):
            vals = [per_seed[0][key], per_seed[1][key]]
            mean, std = statistics.fmean(vals), statistics.stdev(vals)
            assert row[col] == f"{mean:{fmt}}±{std:{fmt}}", (label, col, row[col], vals)
    text = (out / "table.md").read_text()
    assert "budget smoke" in text and "less than the paper's 450 episodes" in text
    assert "seeds 0, 1" in text and "11.20±1.93" in text  # the paper's TD3 (ISC) SDR
    paired_rows = list(csv.DictReader(open(out / "paired.csv", encoding="utf-8")))
    assert {(r["A"], r["B"]) for r in paired_rows} >= {("TD3 (ESC)", "DDPG (ESC)"),
                                                       ("TD3 (ISC)", "SAC (ISC)"),
                                                       ("SAC (ESC)", "greedy"),
                                                       ("DDPG (ISC)", "random")}
    # every row reports the environment steps its training had: 2 episodes x <= 25 steps
    for row in table.values():
        if row["policy"] in ("TD3 (ISC)", "TD3 (ESC)", "DDPG (ISC)", "DDPG (ESC)",
                             "SAC (ISC)", "SAC (ESC)"):
            assert 2 <= float(row["training env steps"].split("±")[0]) <= 50
    png = (out / "fig4_curves.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


@needs_ray
def test_report_writes_interim_tables_from_what_is_evaluated(smoke_grid, tmp_path):
    g = smoke_grid
    base = ["experiment", "table3", "--budget", "smoke", "--records", str(g["recs"]),
            "--trials-dir", str(tmp_path / "no-trials")]  # the records alone: a fresh clone
    r = _cli(*base, "--seeds", "2", "--report", "--out", str(tmp_path / "all"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "report only: 12 of 12 trials recorded; nothing run" in r.stderr
    assert "Ray" not in r.stderr and "trials:" not in r.stderr  # nothing ran
    for name in ("table.md", "table.csv", "seeds.csv", "paired.csv", "fig4_curves.png"):
        # the grid's own files, byte for byte
        assert (tmp_path / "all" / name).read_bytes() == (g["out"] / name).read_bytes(), name
    # seeds 0..2 while only 0 and 1 are recorded: every row with n = 2, and a note says so
    r = _cli(*base, "--seeds", "3", "--report", "--out", str(tmp_path / "part"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(open(tmp_path / "part" / "table.csv", encoding="utf-8")))
    rows = [row for row in rows if not row["policy"].startswith(("greedy", "random"))]
    assert len(rows) == 6 and {row["n"] for row in rows} == {"2"}
    text = (tmp_path / "part" / "table.md").read_text()
    assert "interim: 12 of 18 trials evaluated and recorded" in text
    assert not (tmp_path / "no-trials").exists()  # it made no trial directory
    # nothing recorded there (another budget): an error that names what it looked for
    r = _cli(*base[:3], "7", *base[4:], "--report", "--out", str(tmp_path / "none"),
             cwd=tmp_path)
    assert r.returncode == 2 and "none of table3's 18 trials at budget 7-episodes" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "none").exists()


def test_a_trial_that_another_experiment_is_training_is_left_alone(tmp_path):
    import fcntl

    from usvauv_mj.apps.experiments import tasks

    d = tmp_path / "trial"
    d.mkdir()
    with open(d / tasks.LOCK, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        out = tasks.train_trial("td3", str(d), ["--episodes", "1"], ["--episodes", "1"], {})
    assert (out["state"], out["action"]) == ("failed", "busy")
    assert "another experiment is training this trial" in out["status"]
    assert sorted(p.name for p in d.iterdir()) == [tasks.LOCK]  # nothing started
    assert tasks.trial_state(d) == "new"
    # its evaluation too: one process writes it, the other says so
    ev = d / "eval-2x25"
    ev.mkdir()
    with open(ev / tasks.LOCK, "a") as l1:
        fcntl.flock(l1, fcntl.LOCK_EX | fcntl.LOCK_NB)
        out = tasks.evaluate_trial(["--policy", "x.npz"], str(ev))
        assert (out["state"], out["action"]) == ("failed", "busy")
        assert "another experiment is evaluating this trial" in out["status"]
    assert sorted(p.name for p in ev.iterdir()) == [tasks.LOCK]


@needs_ray
def test_a_trial_killed_after_a_checkpoint_is_resumed_from_it(tmp_path):
    """Deterministic, unlike the kill in the smoke grid: a smoke trial trained to its episode-1
    checkpoint, with what the end of the run writes removed (as a kill would leave it), is
    resumed by the grid's task: its first episode is not played again."""
    from usvauv_mj.apps.experiments import ray_grid as grid
    from usvauv_mj.apps.experiments import tasks
    from usvauv_mj.apps.experiments.specs import SMOKE_BUDGET

    (t,) = [x for x in grid.plan_trials(experiments.resolve("table3"), SMOKE_BUDGET, (0,),
                                        tmp_path)
            if (x.spec.algorithm, x.spec.sea) == ("td3", "ideal")]
    argv = t.spec.train_argv(SMOKE_BUDGET, str(t.run_dir))
    identity = t.spec.identity(SMOKE_BUDGET)
    out = tasks.train_trial("td3", str(t.run_dir), [*argv, "--episodes", "1"], [], identity)
    assert (out["state"], out["action"]) == ("done", "started"), out
    first = (t.run_dir / "train.csv").read_text().splitlines()
    assert len(first) == 2  # header + episode 1
    for name in ("summary.json", "actor.npz"):  # the kill came before the run's end
        (t.run_dir / name).unlink()
    assert tasks.trial_state(t.run_dir) == "resumable"
    out = tasks.train_trial("td3", str(t.run_dir), argv,
                            ["--episodes", str(SMOKE_BUDGET.episodes)], identity)
    assert (out["state"], out["action"]) == ("done", "resumed"), out
    rows = (t.run_dir / "train.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[:2] == first  # episode 1 kept, episode 2 added
    attempts = [json.loads(x)["action"] for x in
                (t.run_dir / "experiment_attempts.jsonl").read_text().splitlines()]
    assert attempts == ["started", "resumed"]
    # its actor, played as an evaluation-only row, with the USV on the paper's -det J
    out = tasks.evaluation_episode(str(t.actor), 2, "ideal", "fim", {"criterion": "paper"},
                                   SMOKE_BUDGET.steps_per_episode, 200000, True)
    n = out["metrics"]["steps"]
    assert out["seed"] == 200000 and 1 <= n <= SMOKE_BUDGET.steps_per_episode
    z = out["trace"]
    assert z["auv_xy"].shape == (n, 2, 2) and out["steps"]["neg_det_j"].shape == (n,)
    assert np.all(out["steps"]["neg_det_j"] < 0) and np.all(out["steps"]["aopt"] > 0)


def test_run_cli_refuses_planner_options_it_cannot_use(tmp_path):
    r = _cli("run", "--planner", "fixed_origin", "--nit", "6", "--steps", "5", cwd=tmp_path)
    assert r.returncode == 2 and "nit = 6 is an option of the fim planner" in r.stderr
    r = _cli("run", "--criterion", "best", cwd=tmp_path)
    assert r.returncode == 2 and "--criterion" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "runs").exists()


@needs_ray
def test_the_grid_runs_on_a_ray_cluster_given_by_address(tmp_path):
    """A Ray head started apart (``ray start --head``, its own session and temp dir, stopped
    by killing that session: ``ray stop`` would stop every Ray on the machine); the command
    joins it with ``--address`` from another folder, with a relative ``--trials-dir``."""
    import socket
    import tempfile

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    env = {**_env(), "RAY_AUTH_MODE": "disabled"}
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # Ray's socket paths must stay short
    ray_bin = str(Path(sys.executable).with_name("ray"))
    head = subprocess.Popen([ray_bin, "start", "--head", "--block", f"--port={port}",
                             "--num-cpus=2", "--include-dashboard=false", f"--temp-dir={temp}",
                             "--disable-usage-stats"], env=env, start_new_session=True,
                            cwd=tmp_path,  # a relative path resolved by a worker lands here
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        work = tmp_path / "elsewhere"
        work.mkdir()
        t0 = time.time()
        while True:  # until the head's GCS answers
            assert head.poll() is None, "ray start --head exited"
            assert time.time() - t0 < 90, "no Ray head after 90 s"
            with socket.socket() as sock:
                if sock.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.5)
        r = _cli("experiment", "fig10", "--budget", "smoke", "--address",
                 f"127.0.0.1:{port}", "--records", "recs", "--out", "out", cwd=work, env=env)
        assert r.returncode == 0, r.stderr[-3000:]
        (d,) = (work / "recs" / "evaluations" / "2x25").iterdir()  # where the command looks
        assert (d / "record.json").is_file() and (d / "trace.npz").is_file()
        assert (work / "out" / "fig10_trajectories.png").is_file()
    finally:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(head.pid, sig)
            except ProcessLookupError:
                break
            time.sleep(2.0)
        head.wait(timeout=30)


@needs_ray
def test_a_ray_address_that_does_not_answer_fails_at_once(tmp_path):
    """Ray itself retries an address where no head runs for minutes (flooding warnings); the
    command refuses it before Ray starts, with one line and exit status 2, and writes
    nothing (RAY_ADDRESS too)."""
    for argv, env in ((["--address", "127.0.0.1:1"], _env()),
                      ([], {**_env(), "RAY_ADDRESS": "127.0.0.1:1"})):
        t0 = time.time()
        r = _cli("experiment", "table3", "--budget", "smoke", *argv, cwd=tmp_path, env=env)
        assert time.time() - t0 < 30
        assert r.returncode == 2, r.stderr
        assert "--address 127.0.0.1:1: no Ray cluster answers there" in r.stderr
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
        assert not any(tmp_path.iterdir())
    from usvauv_mj.apps.experiments.ray_grid import check_address

    for bad in ("nohost", "host:port", "host:70000"):
        with pytest.raises(ValueError, match="expected host:port"):
            check_address(bad)
    check_address("auto")  # Ray's own lookup: not checked here


def test_without_ray_the_command_says_what_to_install(tmp_path):
    code = ("import sys; sys.modules['ray'] = None; from usvauv_mj.apps.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    r = subprocess.run([sys.executable, "-c", code, "experiment", "table3", "--budget", "smoke"],
                       capture_output=True, text=True, cwd=tmp_path, env=_env(), timeout=120)
    assert r.returncode == 2, r.stderr
    assert "ray is not installed" in r.stderr and "usvauv_mj[experiments]" in r.stderr
    assert "Traceback" not in r.stderr and not any(tmp_path.iterdir())


def test_row_curves_carry_quantiles_over_the_episodes_still_running():
    """A row's curves keep the 10/50/90 % percentiles over the episodes running at each step
    (Fig. 8 draws them on a log axis, where a ± std band of a skewed CRB crosses zero)."""
    from usvauv_mj.apps.experiments.evaluation import CURVES, summarise_row

    rng = np.random.default_rng(3)
    steps, eps = 6, 5
    data = rng.lognormal(0.0, 1.0, size=(eps, steps))
    results = []
    for i in range(eps):
        n = steps if i else 3  # the first episode ends after 3 steps
        results.append({"seed": i, "metrics": {"seed": i}, "trace": None,
                        "steps": {q: list(data[i, :n]) for q in CURVES}})
    _, curves, _ = summarise_row(results, steps)
    for q in CURVES:
        lo, mid, hi = (curves[f"{q}_q{p}"] for p in (10, 50, 90))
        assert np.all(lo <= mid) and np.all(mid <= hi)
        np.testing.assert_allclose(mid[:3], np.median(data[:, :3], axis=0), rtol=1e-6)
        np.testing.assert_allclose(mid[3:], np.median(data[1:, 3:], axis=0), rtol=1e-6)
        assert np.all(lo > 0)  # inside the data: a positive quantity keeps a positive band

"""``usvauv-mj run``: end to end with a short episode, options, policies, bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest

from usvauv_mj.apps import analysis, cli, runner
from usvauv_mj.logging import read_log
from usvauv_mj.logging.schemas import METRIC_KEYS
from usvauv_mj.policies import resolve


def _run_cli(capsys, *args):
    rc = cli.main(["run", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_run_end_to_end_and_analyze_regenerates_its_metrics(tmp_path, capsys):
    rc, out, err = _run_cli(capsys, "--steps", 30, "--out", tmp_path, "--no-progress")
    assert rc == 0, err
    assert "Traceback" not in err
    (run_dir,) = list(tmp_path.iterdir())
    assert re.fullmatch(r"\d{8}-\d{6}", run_dir.name)
    names = {p.name for p in run_dir.iterdir()}
    assert names == {"episode_000.mcap", "metrics.md", "metrics.csv", "trajectories.png",
                     "positioning_error.png", "fim_criterion.png", "node_buffers.png",
                     ".usvauv-mj-outputs.json"}  # the manifest of what `run` wrote
    assert "episode_000.mcap" in out and "extreme" in out
    assert f"wrote {run_dir}" in out
    # the table printed by the run is the one analysis rebuilds from the log
    log = read_log(run_dir / "episode_000.mcap")
    assert log.complete and log.end["steps"] == 30
    printed = log.end["metrics"]
    recomputed, steps, _ = analysis.recompute_metrics(log)
    assert steps == 30
    for k in METRIC_KEYS:
        np.testing.assert_allclose(np.asarray(recomputed[k], float),
                                   np.asarray(printed[k], float), rtol=1e-12, err_msg=k)
    rows = analysis.metrics_rows([analysis.summarize(log)])
    table = analysis.format_metrics_table(rows)
    md = (run_dir / "metrics.md").read_text()
    assert table.splitlines()[2].split("|")[7:15] == [
        line for line in md.splitlines() if line.startswith("| episode_000")][0].split("|")[7:15]
    # the terminal's table (80 columns, the metrics spelled out below it): the same metrics
    term = analysis.format_terminal_table(rows).splitlines()
    printed_row = [ln for ln in out.splitlines() if ln.startswith("episode_000")][0]
    assert printed_row.split()[1:7] == [ln for ln in term
                                        if ln.startswith("episode_000")][0].split()[1:7]
    start = out.splitlines().index([ln for ln in out.splitlines()
                                    if ln.startswith("log ")][0])
    block = out.splitlines()[start:]
    block = block[:[i for i, ln in enumerate(block) if ln.startswith("Per-AUV")][0] + 1]
    assert max(len(ln) for ln in block) <= 80 and "SSN: serviced sensor nodes" in " ".join(block)


def test_run_api_episodes_seeds_and_physics_log(tmp_path):
    res = runner.run(runner.RunConfig(steps=6, episodes=2, seed=5, out_dir=str(tmp_path),
                                      physics_log=True, figures=False, progress=False))
    assert [e.seed for e in res.episodes] == [5, 6]
    assert [e.steps for e in res.episodes] == [6, 6]
    for e in res.episodes:
        log = read_log(e.log_path)
        assert log.start["task_seed"] == e.seed and log.start["episode"] == e.episode
        assert log.start["physics_log"] is True
        assert len(log.topic("/physics/vehicles")) == 6 * 10
        assert log.end["metrics"] == e.metrics
    assert res.episodes[0].metrics != res.episodes[1].metrics  # different seeds
    # an episode re-run alone with its seed is the same episode
    again = runner.run(runner.RunConfig(steps=6, seed=6, out_dir=str(tmp_path),
                                        figures=False, progress=False))
    assert again.episodes[0].metrics == res.episodes[1].metrics
    assert again.run_dir != res.run_dir


def test_run_with_an_actor_checkpoint(tmp_path):
    td3 = pytest.importorskip("usvauv_mj.policies.actors")
    rng = np.random.RandomState(0)
    dims = [16, 16, 2]  # N = 2: state dim 14 + 2 (N - 1) = 16
    weights = [(rng.normal(0, 0.3, (2, a, b)), np.zeros((2, b))) for a, b in
               zip(dims[:-1], dims[1:], strict=True)]
    path = tmp_path / "actor.npz"
    td3.save_actor(str(path), td3.NumpyActor(weights, meta={"n_agents": 2}))
    policy = resolve.load_policy(path, 2)
    res = runner.run(runner.RunConfig(steps=5, policy=str(path), out_dir=str(tmp_path / "o"),
                                      figures=False, progress=False))
    assert res.policy == f"checkpoint {path}" and res.episodes[0].steps == 5
    with pytest.raises(ValueError, match="drives 2 AUVs, the run has 3"):
        resolve.load_policy(path, 3)
    assert callable(policy)
    old = tmp_path / "old.npz"  # the eq. 21-only layout of earlier versions
    td3.save_actor(str(old), td3.NumpyActor([(w[:, :8] if i == 0 else w, b) for i, (w, b) in
                                             enumerate(weights)], meta={"n_agents": 2}))
    with pytest.raises(ValueError, match="reads 8-wide .state. observations.*16 wide"):
        resolve.load_policy(old, 2)


@pytest.mark.parametrize("args,message", [
    (["--n-auvs", "0"], "n_auvs = 0; expected an integer in 1..4"),
    (["--n-auvs", "5"], "n_auvs = 5"),
    (["--seed", "-1"], "seed = -1"),
    (["--policy", "missing.npz"], "policy checkpoint 'missing.npz' not found"),
])
def test_bad_options_fail_fast_with_a_message(tmp_path, capsys, args, message):
    rc, out, err = _run_cli(capsys, *args, "--steps", 3, "--out", tmp_path / "runs",
                            "--no-progress")
    assert rc == 2
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists()  # nothing was run


@pytest.mark.parametrize("args", [["--sea", "stormy"], ["--planner", "magic"],
                                  ["--steps", "0"], ["--episodes", "x"]])
def test_bad_choices_are_argparse_errors(capsys, args):
    with pytest.raises(SystemExit) as e:
        cli.main(["run", *args])
    assert e.value.code == 2
    assert "usvauv-mj run: error: argument --" in capsys.readouterr().err


def test_unreadable_checkpoint(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_text("not a checkpoint")
    rc, _, err = _run_cli(capsys, "--policy", bad, "--out", tmp_path / "runs", "--no-progress")
    assert rc == 2 and "not a readable actor checkpoint" in err


def test_named_policies_resolve():
    pol, desc = resolve.resolve_policy("greedy", 2, 0)
    assert desc == "greedy"
    pol, desc = resolve.resolve_policy("auto", 3, 0)
    assert desc.startswith("td3")  # the shared actor serves N = 1..4
    pol, desc = resolve.resolve_policy("random", 2, 0)
    assert desc == "random"


@pytest.mark.parametrize("field,value", [("n_auvs", 0), ("episodes", 0), ("steps", -3),
                                         ("sea", "stormy"), ("planner", "external"),
                                         ("seed", 1.5), ("policy", "")])
def test_run_config_names_the_bad_field(field, value):
    with pytest.raises(ValueError, match=field):
        runner.RunConfig(**{field: value})


@pytest.mark.slow
def test_default_run_completes_its_episode(tmp_path, capsys):
    # how long it takes is `usvauv-mj bench run`'s business (STYLE 10), not a test's
    rc, out, err = _run_cli(capsys, "--out", tmp_path, "--no-progress")
    assert rc == 0, err
    (run_dir,) = list(tmp_path.iterdir())
    assert read_log(run_dir / "episode_000.mcap").end["steps"] == 1000

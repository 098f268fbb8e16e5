"""Run folders: one writer at a time, ``--force`` replaces the whole run (and only it),
``--resume`` keeps the run's configuration, a checkpoint that does not fit is one line, and
``evaluate`` fails when it evaluates nothing. Every refusal is exit status 2 with one line,
and leaves the folder as it was (by hash)."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.test_faults import ENV, needs_torch, run_cli, tree_hashes

try:
    import torch

    from training import checkpoints, config
    from training import cli as train_cli
    from training import evaluate as train_evaluate
    from training.sac import SAC
    from training.td3 import TD3
    from training.train_log import Logger, json_safe
except ImportError:  # pragma: no cover - installed without the training extras
    torch = train_cli = None

pytestmark = needs_torch

TINY = ["--frames", "20", "--steps-per-episode", "10", "--learning-starts", "10", "--sync",
        "--checkpoint-every", "1", "--validate-every", "0", "--no-progress"]
"""A real training run of a few seconds: 2 episodes of 10 steps, a checkpoint after each."""


def _fake_run(d: Path, algorithm: str = "td3", **sections) -> Path:
    """A run folder as training leaves it: a real config.json, the other files as bytes."""
    cfg = config.override(config.Config.defaults(algorithm),
                          {"logger": {"output_dir": str(d)}, **sections})
    (d / "checkpoints").mkdir(parents=True)
    (d / "tb").mkdir()
    (d / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
    (d / "train.csv").write_text("episode,frames\n1,50\n2,100\n")
    (d / "summary.json").write_text("{}")
    (d / "checkpoints" / "last.pt").write_bytes(b"checkpoint")
    (d / "checkpoints" / "best.pt").write_bytes(b"checkpoint")
    (d / "actor.npz").write_bytes(b"actor")
    (d / "best_actor.npz").write_bytes(b"best actor")
    (d / "tb" / "events.out.tfevents.1.host.1.0").write_bytes(b"events")
    return d


_HOLDER = """
import sys, time
from usvauv_mj.safeio import FolderLock
FolderLock(sys.argv[1], "td3.py (--resume)").acquire()
print("ready", flush=True)
time.sleep(600)
"""


def _hold(folder: Path) -> subprocess.Popen:
    """A second process that holds ``folder``'s lock (as a running training does)."""
    proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(folder)], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
    return proc


def test_a_second_writer_of_a_run_folder_is_refused_naming_the_holder(tmp_path, capsys):
    run = _fake_run(tmp_path / "run")
    holder = _hold(run)
    try:
        before = tree_hashes(run)
        for argv in (["--resume", str(run)], ["--output-dir", str(run), "--force", *TINY],
                     ["--output-dir", str(run)]):
            rc = train_cli.cli_main("td3", TD3, argv)
            err = capsys.readouterr().err
            assert rc == 2, (argv, err)
            assert f"pid {holder.pid} on {socket.gethostname()}" in err, err
            assert "td3.py (--resume)" in err and "one writer at a time" in err
            assert len(err.strip().splitlines()) == 1
        rc, _, err = run_cli(capsys, "evaluate", "--scripted", "greedy", "--episodes", 1,
                             "--steps", 2, "--no-progress", "--out", run)
        assert rc == 2 and f"pid {holder.pid}" in err, err
        assert tree_hashes(run) == before  # the holder's lock file included
    finally:
        holder.kill()
        holder.wait()
    # killed, its lock is the kernel's to release: a stale lock file blocks nobody
    assert (run / ".usvauv-mj.lock").exists()
    from usvauv_mj.safeio import FolderLock

    FolderLock(run, "test").acquire().release()
    assert not (run / ".usvauv-mj.lock").exists()


@pytest.mark.slow  # ~25 s: a real run, then a real resume in a second process
def test_two_resumes_of_one_run_cannot_both_train(tmp_path, capsys):
    """The issue's corruption: two ``train td3 --resume DIR`` at once both ran and wrote
    episodes twice into ``train.csv``. Now the second is refused; SIGTERM ends the first
    with 143 and one line; the CSV holds each episode once."""
    run = tmp_path / "run"
    assert train_cli.cli_main("td3", TD3, ["--output-dir", str(run), *TINY]) == 0
    capsys.readouterr()
    summary = (run / "summary.json").read_text()
    json.loads(summary, parse_constant=lambda c: pytest.fail(f"{c} in summary.json"))
    assert json.loads(summary)["best_validation"] is None  # no validation: was -Infinity
    first = subprocess.Popen([sys.executable, "-m", "training.td3", "--resume", str(run),
                              "--frames", "100000000"], env=ENV, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        lock = run / ".usvauv-mj.lock"
        deadline = time.time() + 120
        while time.time() < deadline and f'"pid": {first.pid}' not in (
                lock.read_text() if lock.exists() else ""):
            assert first.poll() is None, first.stderr.read()
            time.sleep(0.2)
        rc = train_cli.cli_main("td3", TD3, ["--resume", str(run), "--frames", "40"])
        err = capsys.readouterr().err
        assert rc == 2 and f"pid {first.pid}" in err, err
        time.sleep(1.0)  # let it train a few episodes
        first.send_signal(signal.SIGTERM)
        _, first_err = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert first.returncode == 143, first_err
    lines = [ln for ln in first_err.strip().splitlines() if "GLFW" not in ln
             and "warnings.warn" not in ln]
    assert "Traceback" not in first_err and lines[-1].startswith(
        "td3.py: terminated (SIGTERM); continue with --resume"), first_err
    with open(run / "train.csv") as f:
        episodes = [int(r["episode"]) for r in csv.DictReader(f)]
    assert episodes == list(range(1, len(episodes) + 1))
    assert not lock.exists()
    assert json.loads((run / "config.json").read_text())["collector"]["total_frames"] == \
        100_000_000  # the new budget is recorded


def test_force_replaces_the_whole_run_and_nothing_else(tmp_path, capsys):
    run = _fake_run(tmp_path / "run")
    (run / "notes.txt").write_text("mine")
    (run / "tb" / "mine.txt").write_text("mine too")
    (run / "experiment_trial.json").write_text("{}")
    cfg, args = train_cli.make_config("sac", ["--output-dir", str(run), "--force", *TINY])
    lock = train_cli.start_run(cfg, args, "sac.py")
    lock.release()
    err = capsys.readouterr().err
    assert "removed the previous run's 8 file(s)" in err, err
    left = sorted(str(p.relative_to(run)) for p in run.rglob("*"))
    assert left == ["experiment_trial.json", "notes.txt", "tb", "tb/mine.txt"], left


def test_force_then_evaluate_sees_only_the_new_run(tmp_path, capsys):
    """``train sac --force`` over a TD3 run left the TD3 ``best_actor.npz``, which
    ``evaluate --runs`` then evaluated; now the folder holds the SAC run's files only."""
    run = tmp_path / "run"
    assert train_cli.cli_main("td3", TD3, ["--output-dir", str(run), *TINY,
                                           "--validate-every", "1"]) == 0
    assert (run / "best_actor.npz").exists()
    assert train_cli.cli_main("sac", SAC, ["--output-dir", str(run), "--force", *TINY]) == 0
    capsys.readouterr()
    assert not (run / "best_actor.npz").exists()
    assert json.loads((run / "config.json").read_text())["algorithm"] == "sac"
    from training.evaluate import actor_from_path

    assert actor_from_path(str(run)).meta["algorithm"] == "sac"
    assert not list((run / "checkpoints").glob("best.pt"))


@pytest.mark.parametrize("argv,expected", [
    (["--set", "env.episode_steps=30"], ["env.episode_steps = 1000 in the run, 30 asked"]),
    (["--n-auvs", "3", "--sea", "ideal"], ["env.n_auvs = 2 in the run, 3 asked",
                                          "env.sea = 'extreme' in the run, 'ideal' asked"]),
    (["--set", "network.actor_hidden=[64]"],
     ["network.actor_hidden = [128, 128, 128] in the run, [64] asked"]),
    (["--sync"], ["collector.async_collection = True in the run, False asked"]),
    (["--output-dir", "elsewhere"], ["a resumed run writes into its own folder"]),
    (["--force"], ["expected one"]),
], ids=["episode_steps", "n_auvs_and_sea", "actor_hidden", "sync", "output_dir", "force"])
def test_resume_refuses_a_changed_configuration_naming_what_differs(tmp_path, capsys, argv,
                                                                      expected):
    run = _fake_run(tmp_path / "run")
    before = tree_hashes(run)
    rc = train_cli.cli_main("td3", TD3, ["--resume", str(run), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and all(e in err for e in expected), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert tree_hashes(run) == before


def test_resume_records_and_announces_a_new_budget(tmp_path, capsys):
    run = _fake_run(tmp_path / "run")
    cfg, args = train_cli.make_config("td3", ["--resume", str(run), "--episodes", "900",
                                              "--no-progress", "--n-auvs", "2"])
    assert cfg.collector.total_episodes == 900 and not cfg.logger.progress_bar
    train_cli.start_run(cfg, args, "td3.py").release()
    err = capsys.readouterr().err
    assert "collector.total_episodes 450 -> 900 (recorded in its config.json)" in err, err
    saved = json.loads((run / "config.json").read_text())
    assert saved["collector"]["total_episodes"] == 900
    assert saved["logger"]["progress_bar"] is True  # how it reports is not recorded


def test_allow_changes_branches_a_run_recording_what_changed(tmp_path, capsys):
    """The documented branch of a run (``--resume DIR --set optim.prior_alpha=1.0``) needs
    ``--allow-changes`` now; the new value is in config.json, and so is the history."""
    run = _fake_run(tmp_path / "run")
    cfg, args = train_cli.make_config("td3", ["--resume", str(run), "--episodes", "240",
                                              "--set", "optim.prior_alpha=1.0",
                                              "--allow-changes"])
    assert cfg.optim.prior_alpha == 1.0
    train_cli.start_run(cfg, args, "td3.py").release()
    err = capsys.readouterr().err
    assert "optim.prior_alpha 2.5 -> 1.0" in err and "total_episodes 450 -> 240" in err, err
    saved = json.loads((run / "config.json").read_text())
    assert saved["optim"]["prior_alpha"] == 1.0
    assert saved["_changed_on_resume"] == ["optim.prior_alpha: 2.5 -> 1.0"]
    assert config.override(config.Config.defaults("td3"), saved).optim.prior_alpha == 1.0
    rc = train_cli.cli_main("td3", TD3, ["--allow-changes", "--output-dir", str(tmp_path / "n")])
    assert rc == 2 and "--allow-changes is an option of --resume" in capsys.readouterr().err


def test_a_checkpoint_that_does_not_fit_is_one_line_naming_the_field(tmp_path, capsys):
    small = config.override(config.Config.defaults("td3"),
                            {"network": {"actor_hidden": [64, 64, 64]}})
    with pytest.raises(ValueError) as err:
        TD3(config.Config.defaults("td3"), 16).load_state_dict(TD3(small, 16).state_dict())
    text = str(err.value)
    assert "\n" not in text and "learner.actor" in text and "layers.0.weight" in text
    assert "([2, 16, 64]) in the checkpoint, ([2, 16, 128]) in this run's config" in text
    # through the command line: a run whose config.json was edited after its checkpoint
    run = _fake_run(tmp_path / "run")
    cfg = config.override(config.Config.defaults("td3"), {"logger": {"output_dir": str(run)}})
    save, _ = checkpoints.make_checkpointer(cfg)
    save("last.pt", dict(learner=TD3(small, 40).state_dict(), replay_buffer={},
                         convergence={}, counters={}, rng={}, collector={},
                         config=small.to_dict()))
    rc = train_cli.cli_main("td3", TD3, ["--resume", str(run), "--no-progress"])
    out = capsys.readouterr().err
    assert rc == 2 and "does not fit this run's networks" in out, out
    assert len(out.strip().splitlines()) == 1 and "Traceback" not in out


def test_train_csv_is_append_safe_and_a_torn_row_is_dropped_on_resume(tmp_path):
    cfg = config.override(config.Config.defaults("td3"), {"logger": {
        "output_dir": str(tmp_path), "tensorboard": False}})
    log = Logger(cfg, None)
    for ep in (1, 2, 3):
        log.log({"episode": ep, "frames": 10 * ep})
    log.close()
    with open(tmp_path / "train.csv", "a") as f:
        f.write("4,40,")  # a crash in the middle of a row
    Logger(cfg, resume_episodes=5).close()  # the checkpoint is ahead of the torn row
    lines = (tmp_path / "train.csv").read_text().splitlines(keepends=True)
    assert len(lines) == 4 and all(ln.endswith("\n") for ln in lines)
    assert [ln.split(",")[0] for ln in lines[1:]] == ["1", "2", "3"]
    assert not list(tmp_path.glob(".train.csv.*"))  # no temporary file left


def test_summary_values_are_valid_json():
    s = json_safe({"best": -math.inf, "losses": {"a": math.nan, "b": torch.tensor(1.5)},
                   "n": 3, "ok": True, "name": "td3", "none": None})
    assert s == {"best": None, "losses": {"a": None, "b": 1.5}, "n": 3, "ok": True,
                 "name": "td3", "none": None}
    json.dumps(s, allow_nan=False)


# -- evaluate: nothing evaluated is a failure --------------------------------------------------
@pytest.mark.parametrize("what", ["missing_policy", "garbage_policy", "missing_runs",
                                  "runs_without_actor"])
def test_evaluate_that_evaluates_nothing_fails_and_leaves_the_old_tables(tmp_path, capsys,
                                                                         what):
    out = tmp_path / "eval"
    rc, _, _ = run_cli(capsys, "evaluate", "--scripted", "greedy", "--n-auvs", 1, "--seas",
                       "ideal", "--episodes", 1, "--steps", 2, "--no-progress", "--out", out)
    assert rc == 0
    before = tree_hashes(out)
    if what == "missing_policy":
        args, message = ["--policy", tmp_path / "missing.npz"], "missing.npz"
    elif what == "garbage_policy":
        (tmp_path / "garbage.npz").write_text("not an actor")
        args, message = ["--policy", tmp_path / "garbage.npz"], "not a usable exported actor"
    elif what == "missing_runs":
        args, message = ["--runs", tmp_path / "no_such_run"], "no such run folder"
    else:
        (tmp_path / "run").mkdir()
        args, message = ["--runs", tmp_path / "run"], "nothing to evaluate: every run was skipped"
    rc, _, err = run_cli(capsys, "evaluate", *args, "--scripted", "--episodes", 1, "--steps",
                         2, "--no-progress", "--out", out)
    assert rc == 2 and message in err, err
    assert tree_hashes(out) == before
    rc = train_evaluate.cli([*map(str, args), "--scripted", "--no-progress"])
    assert rc == 2 and message in capsys.readouterr().err


def test_the_lock_file_is_gone_after_a_clean_run(tmp_path, capsys):
    out = tmp_path / "eval"
    rc, _, err = run_cli(capsys, "evaluate", "--scripted", "greedy", "--n-auvs", 1, "--seas",
                         "ideal", "--episodes", 1, "--steps", 2, "--no-progress", "--out", out)
    assert rc == 0, err
    assert sorted(os.listdir(out)) == [".usvauv-mj-outputs.json", "episodes.csv", "table.csv",
                                       "table.md"]

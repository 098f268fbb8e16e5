"""Fault injection: each defect of issue 18, reproduced, with the fixed behaviour asserted —
no traceback, a clear message, a non-zero exit status, and files unchanged (by hash).

Most cases run the command line in-process (``cli.main`` / the training scripts'
``cli_main``): an uncaught exception would fail the test just as a traceback would reach a
user. The kills (SIGKILL of a logging process, Ctrl-C of ``usvauv-mj run``) use real
subprocesses with a few steps each.
"""

from __future__ import annotations

import copy
import errno
import hashlib
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from tests._proc import sigkill_when_ready
from usvauv_mj import suite
from usvauv_mj.apps import cli, runner
from usvauv_mj.logging import LogConfig, McapLogger, read_log
from usvauv_mj.safeio import MANIFEST, OutputExistsError, OutputGuard

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, MUJOCO_GL="disable", RL_LOGGING_LEVEL="WARNING", OMP_NUM_THREADS="1",
           PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))

try:
    import torch

    from training import checkpoints, collector, config
    from training import cli as train_cli
    from training.ddpg import DDPG
    from training.sac import SAC
    from training.td3 import TD3
except ImportError:  # pragma: no cover - installed without the training extras
    torch = train_cli = None

needs_torch = pytest.mark.skipif(train_cli is None, reason="training extras not installed")


def tree_hashes(folder: Path) -> dict[str, str]:
    """SHA-256 of every file under ``folder`` (relative path -> hash)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def run_cli(capsys, *args) -> tuple[int, str, str]:
    """``usvauv-mj ARGS`` in-process; argparse's own refusals count as exit status 2."""
    try:
        rc = cli.main([str(a) for a in args])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return rc, out, err


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A finished 5-step ``usvauv-mj run`` (no figures)."""
    parent = tmp_path_factory.mktemp("runs")
    res = runner.run(runner.RunConfig(steps=5, out_dir=str(parent), figures=False,
                                      progress=False, planner="fixed_center"))
    return res.run_dir


@pytest.fixture
def fake_td3_run(tmp_path) -> Path:
    """A folder with what a TD3 run leaves: config, CSV, checkpoint, exported actors."""
    d = tmp_path / "td3run"
    (d / "checkpoints").mkdir(parents=True)
    (d / "config.json").write_text('{"algorithm": "td3", "env": {"n_auvs": 2}}')
    (d / "train.csv").write_text("episode,frames\n1,50\n2,100\n")
    (d / "checkpoints" / "last.pt").write_bytes(b"checkpoint bytes")
    (d / "actor.npz").write_bytes(b"actor bytes")
    (d / "best_actor.npz").write_bytes(b"best actor bytes")
    return d


# -- 1. a training command over an existing run ----------------------------------------------------
@needs_torch
def test_1_training_refuses_to_overwrite_an_existing_run(fake_td3_run, capsys):
    before = tree_hashes(fake_td3_run)
    rc = train_cli.cli_main("td3", TD3, ["--output-dir", str(fake_td3_run), "--frames",
                                           "10", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "already holds a run" in err and "--resume" in err and "--force" in err
    assert "Traceback" not in err
    assert tree_hashes(fake_td3_run) == before


# -- 2. analyze over a run's own metrics -----------------------------------------------------------
def test_2_analyze_refuses_to_replace_a_runs_own_metrics(run_dir, capsys):
    before = tree_hashes(run_dir)
    rc, _, err = run_cli(capsys, "analyze", run_dir / "episode_000.mcap", "--out", run_dir)
    assert rc == 2
    assert "would overwrite" in err and "metrics.csv" in err and "made by 'run'" in err
    assert "--force" in err
    assert tree_hashes(run_dir) == before
    # its own outputs it may replace, and --force allows the rest
    out = run_dir.parent / "analysis"
    for _ in range(2):
        rc, _, err = run_cli(capsys, "analyze", run_dir / "episode_000.mcap", "--out", out,
                             "--no-figures")
        assert rc == 0, err


# -- 3. resuming another algorithm's run -----------------------------------------------------------
@needs_torch
@pytest.mark.parametrize("algorithm,learner", [("ddpg", "DDPG"), ("sac", "SAC")])
def test_3_resume_refuses_another_algorithms_run(fake_td3_run, capsys, algorithm, learner):
    before = tree_hashes(fake_td3_run)
    rc = train_cli.cli_main(algorithm, {"DDPG": DDPG, "SAC": SAC}[learner],
                              ["--resume", str(fake_td3_run), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "that is a td3 run" in err and "python -m training.td3" in err
    assert "Traceback" not in err and "KeyError" not in err
    assert tree_hashes(fake_td3_run) == before


@needs_torch
def test_3_a_checkpoint_of_another_learner_is_refused_by_name(tmp_path):
    cfg = config.override(config.Config.defaults("sac"), {"logger": {"output_dir": str(tmp_path)}})
    save, load = checkpoints.make_checkpointer(cfg)
    save("last.pt", dict(learner={}, replay_buffer={}, convergence={}, counters={}, rng={},
                         collector={}, config={"algorithm": "td3"}))
    with pytest.raises(ValueError, match="holds a td3 learner, not sac"):
        load("last.pt")
    (tmp_path / "checkpoints" / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="junk.pt cannot be read"):
        load("junk.pt")


# -- 4. logs killed mid-run, read by MCAP's default reader -----------------------------------------
_LOGGING_CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from usvauv_mj import suite
    from usvauv_mj.logging import LogConfig, McapLogger

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="ideal", usv_planner="fixed_center", random=0, episode_steps=100000))
    env.reset()
    log = McapLogger(sys.argv[1], env, config=LogConfig(flush_interval_steps=5))
    log.log_reset()
    k = 0
    while True:
        env.step(np.zeros((2, 2)))
        log.log_step()
        k += 1
        if k == 12:
            print("ready", flush=True)
""")


def _default_reader_messages(path: Path) -> list:
    """What ``mcap.reader.make_reader(f).iter_messages()`` gives (the default, seeking
    reader on a file) — it must not raise."""
    import orjson
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(ch.topic, orjson.loads(m.data)) for _, ch, m in make_reader(f).iter_messages()]


def test_4_sigkilled_log_is_read_by_the_default_mcap_reader(tmp_path):
    path = tmp_path / "killed.mcap"
    rc = sigkill_when_ready([sys.executable, "-c", _LOGGING_CHILD, str(path)], ENV)
    assert rc == -signal.SIGKILL
    msgs = _default_reader_messages(path)
    steps = sorted({m["step"] for t, m in msgs if t == "/vehicles"})
    assert steps[:11] == list(range(11))  # committed every 5 steps: at least 0..10
    log = read_log(path)
    assert not log.complete and log.end is None  # the commit trailer has no summary
    assert any("interrupted" in p for p in log.problems)


def _tiny_env(steps: int = 50):
    return suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="ideal", usv_planner="fixed_center", random=0, episode_steps=steps))


def test_4_abort_writes_a_summary_while_the_writer_is_alive(tmp_path):
    env = _tiny_env()
    env.reset()
    path = tmp_path / "aborted.mcap"
    with pytest.raises(RuntimeError, match="boom"):
        with McapLogger(path, env, config=LogConfig(flush_interval_steps=100)) as log:
            log.log_reset()
            for _ in range(7):
                env.step(np.zeros((2, 2)))
                log.log_step()
            raise RuntimeError("boom")
    msgs = _default_reader_messages(path)
    assert max(m["step"] for t, m in msgs if t == "/vehicles") == 7  # nothing lost
    lg = read_log(path)
    assert lg.complete  # a summary was written
    aborted = lg.metadata["episode_aborted"]
    assert aborted["steps"] == 7 and "boom" in aborted["reason"]
    assert aborted["metrics"]["steps"] == 7
    assert any("aborted after 7 steps" in p for p in lg.problems)


def test_4_a_full_disk_keeps_the_log_readable_to_its_last_commit(tmp_path):
    env = _tiny_env()
    env.reset()
    path = tmp_path / "full.mcap"
    log = McapLogger(path, env, config=LogConfig(flush_interval_steps=3))
    log.log_reset()
    for _ in range(6):
        env.step(np.zeros((2, 2)))
        log.log_step()
    committed = path.read_bytes()

    def enospc(fd, data, offset):  # the disk fills up: a partial write, then ENOSPC
        os.pwrite(fd, bytes(data[: len(data) // 3]), offset)
        raise OSError(errno.ENOSPC, "No space left on device")

    log._sink._pwrite = enospc
    with pytest.raises(OSError, match="No space left on device.*readable up to its last"):
        for _ in range(3):
            env.step(np.zeros((2, 2)))
            log.log_step()
    log.abort("OSError")  # never raises
    assert path.read_bytes() == committed  # cut back to the last commit and its trailer
    msgs = _default_reader_messages(path)
    assert max(m["step"] for t, m in msgs if t == "/vehicles") == 6


def test_4_the_log_is_readable_after_every_single_write(tmp_path):
    """A kill can land between any two writes of the logger: the file as it is after each
    one must read with the default reader, and never lose what an earlier state held."""
    env = _tiny_env()
    env.reset()
    path = tmp_path / "each.mcap"
    log = McapLogger(path, env, config=LogConfig(flush_interval_steps=2))
    states = []

    def recording_pwrite(fd, data, offset):
        n = os.pwrite(fd, data, offset)
        states.append(path.read_bytes())
        return n

    log._sink._pwrite = recording_pwrite
    log.log_reset()
    for _ in range(9):
        env.step(np.zeros((2, 2)))
        log.log_step()
    log.abort("test")
    assert len(states) >= 8
    counts = []
    for i, data in enumerate(states):
        snap = tmp_path / f"state{i}.mcap"
        snap.write_bytes(data)
        counts.append(len(_default_reader_messages(snap)))
    assert counts == sorted(counts) and counts[-1] > 0  # all readable, none loses data


def test_4_log_repair_rewrites_a_truncated_log(tmp_path, capsys):
    env = _tiny_env()
    env.reset()
    path = tmp_path / "full.mcap"
    with McapLogger(path, env, config=LogConfig(flush_interval_steps=2)) as log:
        log.log_reset()
        for _ in range(10):
            env.step(np.zeros((2, 2)))
            log.log_step()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size * 4 // 5])  # past the 1st chunk
    before = tree_hashes(tmp_path)
    rc, out, _ = run_cli(capsys, "log", "repair", cut)
    assert rc == 0 and "unfinished" in out
    repaired = tmp_path / "cut.repaired.mcap"
    assert len(_default_reader_messages(repaired)) == sum(
        len(v) for v in read_log(cut).messages.values()) > 0
    assert read_log(repaired).complete
    # it never overwrites: a second repair refuses, nothing changes
    after = tree_hashes(tmp_path)
    rc, _, err = run_cli(capsys, "log", "repair", cut)
    assert rc == 2 and "exists" in err
    assert tree_hashes(tmp_path) == after and {k: after[k] for k in before} == before


# -- 5. hangs and huge allocations -----------------------------------------------------------------
@pytest.mark.parametrize("args,message", [
    (["sea", "--times", "inf"], "argument --times: expected a finite number in [0, 86400]"),
    (["sea", "--times", "1e7"], "argument --times"),
    (["fim-map", "--auvs", "25,93", "--resolution-m", "0.001"], "argument --resolution-m"),
    (["control-demo", "--seconds", "100000000"], "argument --seconds: expected an integer"),
])
def test_5_unbounded_work_is_refused_at_once(tmp_path, capsys, args, message):
    t0 = time.perf_counter()
    rc, _, err = run_cli(capsys, *args, "--out", tmp_path / "x.png")
    assert rc == 2 and message in err
    assert time.perf_counter() - t0 < 30  # refused, not computed (a loose bound)
    assert list(tmp_path.iterdir()) == []


def test_5_library_entry_points_refuse_the_same_values(tmp_path):
    from usvauv_mj.apps.control_demo import step_responses
    from usvauv_mj.apps.fim_plot import plot_fim_map
    from usvauv_mj.apps.sea_plot import plot_sea

    with pytest.raises(ValueError, match="times_s = inf"):
        plot_sea("ideal", [float("inf")], tmp_path / "a.png")
    with pytest.raises(ValueError, match="resolution_m = 0.001 gives a 4e"):
        plot_fim_map([(25.0, 93.0)], tmp_path / "b.png", resolution_m=0.001)
    with pytest.raises(ValueError, match=r"duration_s = 100000000.0; expected .* \(0, 3600\]"):
        step_responses(1e8)
    assert list(tmp_path.iterdir()) == []


# -- 6. the log grows linearly ---------------------------------------------------------------------
def test_6_usv_path_messages_stay_bounded(tmp_path):
    env = _tiny_env(80)
    env.reset()
    path = tmp_path / "path.mcap"
    cfg = LogConfig(path_interval_steps=5, path_max_poses=8, flush_interval_steps=50)
    usv = []
    with McapLogger(path, env, config=cfg) as log:
        log.log_reset()
        usv.append(env.physics.usv_position())
        for _ in range(80):
            env.step(np.zeros((2, 2)))
            log.log_step()
            usv.append(env.physics.usv_position())
    paths = read_log(path).topic("/usv/path")
    assert len(paths) == 16
    assert max(len(m["poses"]) for m in paths) <= cfg.path_max_poses + 1
    last = paths[-1]["poses"]
    first_xyz = [last[0]["position"][k] for k in "xyz"]
    end_xyz = [last[-1]["position"][k] for k in "xyz"]
    np.testing.assert_allclose(first_xyz, usv[0], atol=1e-9)  # the whole track ...
    np.testing.assert_allclose(end_xyz, usv[-1], atol=1e-9)  # ... up to the USV


# -- 7. the training command line ------------------------------------------------------------------
@needs_torch
@pytest.mark.parametrize("args,message", [
    (["--frames", "-5"], "collector.total_frames = -5"),
    (["--episodes", "0"], "collector.total_episodes = 0"),
    (["--checkpoint-every", "0"], "logger.checkpoint_every_episodes = 0"),
    (["--n-auvs", "9"], "env.n_auvs = 9"),
    (["--sea", "stormy"], "env.sea = 'stormy'"),
    (["--planner", "magic"], "env.usv_planner = 'magic'"),
    (["--steps-per-episode", "0"], "env.episode_steps = 0"),
    (["--learning-starts", "-1"], "collector.init_random_frames = -1"),
    (["--seed", "-3"], "collector.seed = -3"),
    (["--validate-every", "-1"], "logger.validation_every_episodes = -1"),
    (["--set", "optim.tau=1e"], "optim.tau = '1e'; expected a number"),
    (["--set", "nope.x=1"], "unknown config key 'nope.x'"),
    (["--set", "optim.tau=abc"], "optim.tau = 'abc'; expected a number"),
    (["--set", "env.sea=typhoon"], "env.sea = 'typhoon'; expected one of ideal, tide, extreme"),
    (["--set", "network.shared=maybe"], "network.shared = 'maybe'; expected true or false"),
    (["--set", "env.n_auvs=2.5"], "env.n_auvs = '2.5'; expected an integer"),
    (["--set", "network.actor_hidden=[128,"], "network.actor_hidden = '[128,': not valid JSON"),
    (["--set", "env.task=3"], "env.task = 3; expected a JSON object"),
    (["--set", "env.sea.x=1"], "unknown config key 'env.sea.x'"),
    (["--config", "/dev/null"], "--config '/dev/null' is not valid JSON"),
    (["--set", "optim.gamma=2"], "optim.gamma = 2.0"),
    (["--set", "network.actor_hidden=[0]"], "network.actor_hidden = [0]"),
    (["--set", "env.task={\"service_radius_m\": -5}"], "env.task: service_radius_m = -5"),
    (["--config", "/nonexistent.json"], "--config '/nonexistent.json' not found"),
    (["--resume", "/nonexistent"], "no such run folder"),
])
def test_7_bad_training_options_are_one_line_messages(tmp_path, capsys, args, message):
    out = tmp_path / "run"
    rc = train_cli.cli_main("td3", TD3, [*args, "--output-dir", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err and err.startswith("td3.py: error: ")
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()  # nothing was started


@needs_torch
def test_7_a_bad_option_in_a_real_script_process_is_a_message(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "training.td3", "--frames", "-5",
                           "--output-dir", str(tmp_path / "r")], env=ENV, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    assert "td3.py: error: collector.total_frames = -5" in proc.stderr
    assert "Traceback" not in proc.stderr


@needs_torch
def test_7_a_full_disk_during_a_checkpoint_leaves_the_previous_one(tmp_path, monkeypatch):
    cfg = config.override(config.Config(), {"logger": {"output_dir": str(tmp_path)}})
    save, _ = checkpoints.make_checkpointer(cfg)
    save("last.pt", {"a": 1})
    before = tree_hashes(tmp_path)
    real_save = torch.save

    def full_disk(obj, f, *a, **kw):
        real_save(obj, f, *a, **kw)  # some bytes land, then the C++ writer fails
        raise RuntimeError("[enforce fail at inline_container.cc:664] . unexpected pos 64 vs 0"
                           "\nPytorchStreamWriter failed writing file data/0: file write failed")

    monkeypatch.setattr(torch, "save", full_disk)
    with pytest.raises(OSError, match=r"cannot write the checkpoint .*last.pt .*intact"):
        save("last.pt", {"a": 2})
    assert tree_hashes(tmp_path) == before  # no last.pt.tmp, last.pt unchanged


# -- 8. task_kwargs --------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs,field", [
    (dict(uplink=None), "uplink"), (dict(network=None), "network"),
    (dict(service_radius_m=-5), "service_radius_m"),
    (dict(service_radius_m=float("nan")), "service_radius_m"),
    (dict(use_ekf="no"), "use_ekf"), (dict(random=True), "random"),
    (dict(physics_timestep_s=0), "physics_timestep_s"),
    (dict(control_timestep_s=float("nan")), "control_timestep_s"),
    (dict(random=1.5), "random"), (dict(reward=None), "reward"),
    (dict(planner_kwargs=None), "planner_kwargs"), (dict(n_auvs=True), "n_auvs"),
])
def test_8_bad_task_kwargs_name_the_field(kwargs, field):
    with pytest.raises((ValueError, TypeError), match=field):
        suite.load("usv_auv", "data_collection", task_kwargs=kwargs)


def test_8_episode_metrics_before_reset_is_a_clear_error():
    env = _tiny_env()
    with pytest.raises(RuntimeError, match=r"call env.reset\(\) first"):
        env.task.episode_metrics()


# -- 9. copies -------------------------------------------------------------------------------------
def test_9_copies_refuse_clearly_instead_of_losing_the_physics():
    env = _tiny_env()
    env.reset()
    env.step(np.zeros((2, 2)))
    t = env.physics.data.time
    for make_copy in (lambda: copy.deepcopy(env), lambda: pickle.dumps(env),
                      lambda: env.physics.copy(), lambda: copy.deepcopy(env.physics),
                      lambda: pickle.dumps(env.physics), lambda: copy.copy(env.physics),
                      lambda: copy.deepcopy(env.physics.hydro)):
        with pytest.raises(TypeError, match="cannot be copied or pickled"):
            make_copy()
    env.step(np.zeros((2, 2)))  # the original is untouched and steps on
    assert env.physics.data.time == pytest.approx(t + 1.0)


# -- 10. huge numbers ------------------------------------------------------------------------------
@pytest.mark.parametrize("args,message", [
    (["--steps", "99999999999999999999"], "argument --steps: expected an integer in 1..1000000"),
    (["--seed", "99999999999999999999"], "seed = 99999999999999999999"),
    (["--episodes", "99999999999999999999"], "argument --episodes"),
    (["--n-auvs", "99999999999999999999"], "n_auvs = 99999999999999999999"),
])
def test_10_huge_numbers_are_refused_before_any_folder(tmp_path, capsys, args, message):
    rc, _, err = run_cli(capsys, "run", *args, "--out", tmp_path / "runs", "--no-progress")
    assert rc == 2 and message in err
    assert not (tmp_path / "runs").exists()


# -- 11. decompression bomb ------------------------------------------------------------------------
def _bomb(declared: int, expands_to: int) -> bytes:
    """A small MCAP file whose one zstd chunk declares ``declared`` bytes and expands to
    ``expands_to`` bytes of zeros."""
    import zstandard
    from mcap.data_stream import RecordBuilder
    from mcap.records import Chunk, DataEnd, Footer, Header

    c = zstandard.ZstdCompressor(level=19).compressobj()
    block = bytes(1 << 20)
    data = b"".join(c.compress(block) for _ in range(expands_to >> 20)) + c.flush()
    b = RecordBuilder()
    Header(profile="", library="bomb").write(b)
    Chunk(message_start_time=0, message_end_time=0, uncompressed_size=declared,
          uncompressed_crc=0, compression="zstd", data=data).write(b)
    DataEnd(0).write(b)
    Footer(0, 0, 0).write(b)
    return b"\x89MCAP0\r\n" + bytes(b.end()) + b"\x89MCAP0\r\n"


@pytest.mark.parametrize("declared,expands_to", [(2**40, 64 << 20), (1024, 256 << 20)])
def test_11_a_decompression_bomb_is_refused(tmp_path, capsys, declared, expands_to):
    bomb = tmp_path / "bomb.mcap"
    bomb.write_bytes(_bomb(declared, expands_to))
    assert bomb.stat().st_size < 64 * 1024
    t0 = time.perf_counter()
    rc, _, err = run_cli(capsys, "analyze", bomb, "--out", tmp_path / "out", "--no-figures")
    assert rc == 2 and "no usable log" in err
    assert time.perf_counter() - t0 < 30  # bounded work (a loose bound; it was 103 s)
    problems = " ".join(read_log(bomb).problems)
    assert ("declares 1099511627776 bytes uncompressed" in problems if declared > 2**30
            else "holds more bytes than the 1024 it declares" in problems), problems


# -- 12. bad actor files ---------------------------------------------------------------------------
def _actor_file(tmp_path: Path, name: str, weights) -> Path:
    from usvauv_mj.policies.actors import NumpyActor, save_actor

    path = tmp_path / name
    if callable(weights):
        weights(path)
    else:
        actor = NumpyActor.__new__(NumpyActor)  # bypass the constructor's checks
        actor.weights, actor.head, actor.meta = weights, "tanh", {"n_agents": 2}
        save_actor(str(path), actor)
    return path


@pytest.mark.parametrize("kind,message", [
    ("nan", "non-finite"), ("truncated", "not a readable actor checkpoint"),
    ("wide", "returns actions of shape"), ("text", "not a readable actor checkpoint"),
])
def test_12_bad_actor_files_name_the_file_and_leave_no_run_folder(tmp_path, capsys, kind,
                                                                    message):
    rng = np.random.RandomState(0)
    good = [(rng.normal(0, 0.3, (2, 16, 16)), np.zeros((2, 16))),
            (rng.normal(0, 0.3, (2, 16, 2)), np.zeros((2, 2)))]
    if kind == "nan":
        good[1][0][0, 0, 0] = np.nan
        path = _actor_file(tmp_path, "nan.npz", good)
    elif kind == "wide":
        path = _actor_file(tmp_path, "wide.npz", [good[0], (rng.normal(0, 0.3, (2, 16, 3)),
                                                            np.zeros((2, 3)))])
    elif kind == "truncated":
        full = _actor_file(tmp_path, "full.npz", good)
        path = tmp_path / "truncated.npz"
        path.write_bytes(full.read_bytes()[:300])
    else:
        path = tmp_path / "text.npz"
        path.write_text("not an actor")
    rc, _, err = run_cli(capsys, "run", "--policy", path, "--steps", 3, "--out",
                         tmp_path / "runs", "--no-progress")
    assert rc == 2 and message in err and str(path) in err
    assert not (tmp_path / "runs").exists()


# -- 13. other CLI holes ---------------------------------------------------------------------------
@pytest.mark.parametrize("command", [["sea", "--times", "1"], ["fim-map", "--auvs", "25,93"],
                                     ["control-demo", "--seconds", "1"]])
@pytest.mark.parametrize("where", ["under_a_file", "unwritable"])
def test_13_unwritable_outputs_are_messages(tmp_path, capsys, command, where):
    blocker = tmp_path / "a_file"
    blocker.write_text("keep me")
    out = (blocker / "x.png") if where == "under_a_file" else Path("/proc/usvauv-mj/x.png")
    before = tree_hashes(tmp_path)
    rc, _, err = run_cli(capsys, *command, "--out", out)
    assert rc == 2 and "cannot" in err
    assert tree_hashes(tmp_path) == before


def test_13_run_into_a_file_is_a_message(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("keep me")
    before = tree_hashes(tmp_path)
    rc, _, err = run_cli(capsys, "run", "--steps", 2, "--out", blocker, "--no-progress",
                         "--policy", "greedy")
    assert rc == 2 and "usvauv-mj run: error:" in err and "a_file" in err
    assert tree_hashes(tmp_path) == before


@pytest.mark.parametrize("args,message", [(["--times", "nan"], "argument --times"),
                                          (["--depth", "nan"], "argument --depth"),
                                          (["--depth", "500"], "argument --depth")])
def test_13_sea_refuses_nan(tmp_path, capsys, args, message):
    rc, _, err = run_cli(capsys, "sea", *args, "--out", tmp_path / "x.png")
    assert rc == 2 and message in err


def test_13_commands_refuse_to_overwrite_what_they_did_not_make(tmp_path, capsys):
    precious = tmp_path / "sea.png"
    precious.write_bytes(b"someone's picture")
    before = tree_hashes(tmp_path)
    rc, _, err = run_cli(capsys, "sea", "--preset", "ideal", "--times", "0", "--out", precious)
    assert rc == 2 and "not made by usvauv-mj" in err and "--force" in err
    assert tree_hashes(tmp_path) == before
    # its own output it replaces; --force replaces anything
    mine = tmp_path / "mine.png"
    for _ in range(2):
        rc, _, err = run_cli(capsys, "sea", "--preset", "ideal", "--times", "0", "--out", mine)
        assert rc == 0, err
    rc, _, err = run_cli(capsys, "sea", "--preset", "ideal", "--times", "0", "--out", precious,
                         "--force")
    assert rc == 0 and precious.read_bytes() != b"someone's picture"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_13_ctrl_c_on_run_writes_the_finished_episodes(tmp_path, sig):
    out = tmp_path / "runs"
    proc = subprocess.Popen([sys.executable, "-m", "usvauv_mj.apps.cli", "run", "--episodes", "3",
                             "--steps", "8", "--sea", "ideal", "--planner", "fixed_center",
                             "--policy", "greedy", "--no-progress", "--no-figures", "--out",
                             str(out)], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=tmp_path)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not list(out.glob("*/episode_001.mcap")):
            time.sleep(0.05)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + sig, stderr  # 130 Ctrl-C, 143 SIGTERM
    word = "interrupted" if sig == signal.SIGINT else "terminated (SIGTERM)"
    assert "Traceback" not in stderr and f"usvauv-mj run: {word}; wrote" in stderr
    (run_dir,) = list(out.iterdir())
    rows = (run_dir / "metrics.csv").read_text().splitlines()
    assert len(rows) >= 2 and "episode_000.mcap" in rows[1]  # the finished episode(s)
    assert any(line.startswith("episode_000.mcap ") for line in stdout.splitlines())
    finished = {line.split(",")[0] for line in rows[1:]}
    for log in sorted(run_dir.glob("*.mcap")):  # every log, finished or not, reads
        messages = _default_reader_messages(log)  # raises if the default reader cannot
        # the signal may land before the interrupted episode's first record: that log may be
        # empty, but a finished episode's log holds its records
        assert messages or log.name not in finished, log.name


# -- 14. resume logs -------------------------------------------------------------------------------
@needs_torch
def test_14_td3_checkpoints_its_last_actor_loss():
    cfg = config.override(config.Config(), {"network": {"actor_hidden": [8], "critic_hidden": [8]}})
    from usvauv_mj.suite.usv_auv import state_dim

    d = state_dim(2)
    gen = torch.Generator().manual_seed(0)
    batch = (torch.randn(2, 4, d, generator=gen), torch.rand(2, 4, 2, generator=gen) * 2 - 1,
             torch.randn(2, 4, 1, generator=gen), torch.randn(2, 4, d, generator=gen),
             torch.ones(1, 4, 1))
    torch.manual_seed(1)
    a = TD3(cfg, d)
    a.update(batch)
    a.update(batch)  # the second update is an actor update (policy delay 2)
    sd = copy.deepcopy(a.state_dict())
    third = a.update(batch)  # a critic-only update reports the last actor loss
    b = TD3(cfg, d)
    b.load_state_dict(sd)
    third_resumed = b.update(batch)
    assert torch.isfinite(third_resumed["actor_loss"])
    assert float(third_resumed["actor_loss"]) == float(third["actor_loss"])


# -- 15. the callback taken away -------------------------------------------------------------------
def test_15_a_lost_passive_callback_stops_the_step():
    import mujoco

    from usvauv_mj.hydro.native import CallbackLost

    env = _tiny_env()
    env.reset()
    env.step(np.zeros((2, 2)))
    ours = mujoco.get_mjcb_passive()
    t = env.physics.data.time
    try:
        mujoco.set_mjcb_passive(None)  # "another library" clears it
        with pytest.raises(CallbackLost, match="no longer the usvauv-mj hydrodynamics"):
            env.step(np.zeros((2, 2)))
        assert env.physics.data.time == t  # refused before anything moved
    finally:
        mujoco.set_mjcb_passive(ours)
    env.step(np.zeros((2, 2)))
    assert env.physics.data.time == pytest.approx(t + 1.0)


# -- further: workers, atomic writes, ownership ----------------------------------------------------
@needs_torch
def test_a_dead_collector_worker_is_a_message():
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=os._exit, args=(3,))
    proc.start()
    child.close()
    col = collector.Collector.__new__(collector.Collector)
    col.conn, col.proc, col.async_ = parent, proc, True
    with pytest.raises(RuntimeError, match="collector process exited with status 3"):
        col._recv()


def test_a_failed_atomic_write_leaves_the_old_file(tmp_path):
    guard = OutputGuard(tmp_path, "test")
    path = guard.write_text("a.txt", "old")
    before = tree_hashes(tmp_path)

    def fail(f):
        f.write(b"half of the new")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError, match="No space left"):
        guard.write_with("a.txt", fail)
    assert path.read_text() == "old" and tree_hashes(tmp_path) == before


def test_ownership_is_per_command_and_per_content(tmp_path):
    a = OutputGuard(tmp_path, "analyze")
    a.write_text("metrics.csv", "x")
    a.write_text("metrics.csv", "y")  # its own, unchanged since: replaced
    with pytest.raises(OutputExistsError, match="made by 'analyze'"):
        OutputGuard(tmp_path, "run").write_text("metrics.csv", "z")
    (tmp_path / "metrics.csv").write_text("edited by hand")
    with pytest.raises(OutputExistsError, match="changed since it was written"):
        a.write_text("metrics.csv", "w")
    OutputGuard(tmp_path, "run", force=True).write_text("metrics.csv", "z")
    assert (tmp_path / "metrics.csv").read_text() == "z"
    assert (tmp_path / MANIFEST).exists()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]

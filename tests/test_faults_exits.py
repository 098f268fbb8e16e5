"""Exit statuses that tell the truth, and the smaller holes: an interrupt is 130 (Ctrl-C) or
143 (SIGTERM) with one line, no worker traceback and no temporary file, for the commands with
workers or temporary files; a command that did nothing useful fails; every option says its
range and accepts what it advertises."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from tests.test_faults import ENV, ROOT, run_cli, tree_hashes
from usvauv_mj import suite
from usvauv_mj.logging import LogConfig, McapLogger


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(x) for x in f.read().split()]
    except OSError:
        return []


def _interrupt(argv: list[str], sig: int, group: bool, settle_s: float = 3.0):
    """Starts ``argv`` in its own session, waits for its worker processes, signals it (the
    whole process group, as Ctrl-C does, or the parent alone, as ``kill`` does); returns
    (process, stderr, the worker pids)."""
    proc = subprocess.Popen(argv, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and len(_children(proc.pid)) < 3:  # 2 + resource tracker
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.1)
        kids = _children(proc.pid)
        assert len(kids) >= 3, "the workers never started"
        time.sleep(settle_s)  # the workers import and start their episodes
        os.killpg(proc.pid, sig) if group else proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc, err, kids


def _gone(pids: list[int], timeout: float = 10.0) -> bool:
    deadline = time.time() + timeout
    while time.time() < deadline:
        alive = []
        for p in pids:
            try:
                with open(f"/proc/{p}/stat") as f:
                    if f.read().split(")")[-1].split()[0] != "Z":
                        alive.append(p)
            except OSError:
                pass
        if not alive:
            return True
        time.sleep(0.2)
    return False


CLI = [sys.executable, "-m", "usvauv_mj.apps.cli"]


@pytest.mark.parametrize("sig,group", [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["evaluate-ctrl-c", "evaluate-sigterm"])
def test_an_interrupted_command_with_workers_stops_them_quietly(tmp_path, sig, group):
    out = tmp_path / "out"
    argv = [*CLI, "evaluate", "--scripted", "greedy", "--n-auvs", "1", "--seas", "ideal",
            "--planner", "fixed_center", "--episodes", "40", "--steps", "1000",
            "--workers", "2", "--no-progress", "--out", str(out)]
    proc, err, kids = _interrupt(argv, sig, group)
    word = "interrupted" if sig == signal.SIGINT else "terminated (SIGTERM)"
    lines = [ln for ln in err.strip().splitlines() if "native kernels" not in ln]
    assert proc.returncode == 128 + sig, err
    assert lines == [f"usvauv-mj evaluate: {word}"], err  # no worker traceback
    assert "leaked" not in err and "Traceback" not in err
    assert _gone(kids), "worker processes outlived the command"
    left = [str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file()]
    assert left == [], left  # no temporary file, no partial log, no lock file


_REPAIR_CHILD = textwrap.dedent("""
    import sys, time
    from mcap.writer import Writer
    from usvauv_mj.apps import cli

    add = Writer.add_message

    def slow(self, *a, **kw):  # the first message copied: say so, then be slow
        print("ready", flush=True)
        time.sleep(60)
        return add(self, *a, **kw)

    Writer.add_message = slow
    sys.exit(cli.main(["log", "repair", sys.argv[1]]))
""")


def _tiny_log(path: Path, steps: int = 10) -> Path:
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="ideal", usv_planner="fixed_center", random=0, episode_steps=50))
    env.reset()
    with McapLogger(path, env, config=LogConfig(flush_interval_steps=2)) as log:
        log.log_reset()
        for _ in range(steps):
            env.step(np.zeros((2, 2)))
            log.log_step()
    return path


def test_a_terminated_log_repair_leaves_no_temporary_file(tmp_path):
    src = _tiny_log(tmp_path / "run.mcap")
    proc = subprocess.Popen([sys.executable, "-c", _REPAIR_CHILD, str(src)], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, err
    assert err.strip() == "usvauv-mj log: terminated (SIGTERM)", err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_log_repair_that_copies_no_message_fails(tmp_path, capsys):
    src = _tiny_log(tmp_path / "run.mcap")
    data = bytearray(src.read_bytes())
    i = 8  # after the magic: records are opcode (1 byte), length (8), body
    while data[i] != 0x06:  # to the first chunk
        i += 9 + struct.unpack_from("<Q", data, i + 1)[0]
    data[i + 9 + struct.unpack_from("<Q", data, i + 1)[0] // 2] ^= 0x40  # a bit flipped in
    # the middle of the first chunk: it no longer decompresses (or its CRC fails)
    flipped = tmp_path / "flipped.mcap"
    flipped.write_bytes(bytes(data))
    before = tree_hashes(tmp_path)
    rc, _, err = run_cli(capsys, "log", "repair", flipped)
    assert rc == 2 and "no readable message to copy" in err and "not written" in err, err
    rc, _, err = run_cli(capsys, "log", "repair", tmp_path)
    assert rc == 2 and "a folder, not a log file" in err, err
    assert tree_hashes(tmp_path) == before


def _rewrite(src: Path, dst: Path, change) -> Path:
    """A copy of the log ``src`` with ``change(topic, message dict)`` applied to every
    message and ``change("metadata:" + name, dict)`` to every metadata record."""
    import orjson
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.writer import Writer

    from usvauv_mj.logging.reader import iter_records

    with open(src, "rb") as f, open(dst, "wb") as g:
        w = Writer(g)
        w.start(profile="", library="test")
        schemas, channels, topics = {0: 0}, {}, {}
        for r in iter_records(f, src.stat().st_size):
            if isinstance(r, Schema):
                schemas[r.id] = w.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel):
                channels[r.id] = w.register_channel(r.topic, r.message_encoding,
                                                    schemas[r.schema_id])
                topics[r.id] = r.topic
            elif isinstance(r, Message):
                m = change(topics[r.channel_id], orjson.loads(r.data))
                w.add_message(channels[r.channel_id], r.log_time, orjson.dumps(m),
                              r.publish_time)
            elif isinstance(r, Metadata):
                meta = {k: orjson.loads(v) for k, v in r.metadata.items()}
                meta = change("metadata:" + r.name, meta)
                w.add_metadata(r.name, {k: orjson.dumps(v).decode() for k, v in meta.items()})
        w.finish()
    return dst


@pytest.mark.parametrize("where,message", [
    ("position", "/vehicles step 3: field auv.position_m is missing or not numbers"),
    ("n_auvs", "usvauv_mj.task_config.n_auvs = 'two'; expected an integer"),
    ("shape", "/task step 2: field reward has shape (3,); expected (2,)"),
])
def test_analyze_skips_a_semantically_broken_log_naming_the_file_and_field(tmp_path, capsys,
                                                                          where, message):
    good = _tiny_log(tmp_path / "good.mcap")

    def change(topic, m):
        if where == "position" and topic == "/vehicles" and m.get("step") == 3:
            m["auv"]["position_m"] = "here"
        if where == "n_auvs" and topic == "metadata:usvauv_mj":
            m["task_config"]["n_auvs"] = "two"
        if where == "shape" and topic == "/task" and m.get("step") == 2:
            m["reward"] = [0.0, 0.0, 0.0]
        return m

    bad = _rewrite(good, tmp_path / "bad.mcap", change)
    rc, out, err = run_cli(capsys, "analyze", good, bad, "--out", tmp_path / "a",
                           "--no-figures")
    assert rc == 0, err
    assert f"skipped {bad}: {bad}: " in err and message in err, err
    assert "good.mcap" in out and "bad.mcap" not in out
    rc, _, err = run_cli(capsys, "analyze", bad, "--out", tmp_path / "b", "--no-figures")
    assert rc == 2 and "no usable log" in err and message in err


def test_fim_map_refuses_auvs_far_outside_the_area_with_the_range(capsys, tmp_path):
    rc, _, err = run_cli(capsys, "fim-map", "--auvs", "1e9,5", "--out", tmp_path / "f.png")
    assert rc == 2 and "expected x in -50..250 m and y in -50..250 m" in err, err
    from usvauv_mj.apps.fim_plot import fim_map

    with pytest.raises(ValueError, match="within 50 m of the area"):
        fim_map([(25.0, 93.0), (400.0, 5.0)])
    assert not (tmp_path / "f.png").exists()


def test_fim_map_accepts_its_advertised_finest_resolution(monkeypatch):
    from usvauv_mj.apps import fim_plot

    shapes = []

    def grid(xs, ys, *a):  # the cost grid itself is the planner's (tested there)
        shapes.append((len(ys), len(xs)))
        return np.hypot(*np.meshgrid(xs - 25.0, ys - 93.0))

    monkeypatch.setattr(fim_plot, "criterion_cost_grid", grid)
    res = fim_plot.fim_map([(25.0, 93.0)], resolution_m=0.2, nit=1)
    assert shapes == [(1001, 1001)] and fim_plot.MAX_GRID_POINTS == 1001 * 1001
    assert res["grid_optimum_xy"] is not None
    with pytest.raises(ValueError, match="at most"):
        fim_plot.fim_map([(25.0, 93.0)], resolution_m=0.199)


def test_run_refusal_does_not_advise_a_force_it_lacks(tmp_path, capsys):
    video = tmp_path / "film.mp4"
    video.write_bytes(b"someone's film")
    rc, _, err = run_cli(capsys, "run", "--video", video, "--steps", 2, "--out",
                         tmp_path / "runs", "--no-progress")
    assert rc == 2 and "would overwrite" in err and "it has no --force" in err, err
    assert "pass --force" not in err and video.read_bytes() == b"someone's film"


@pytest.mark.parametrize("script,args", [("td3.py", ["--print-config"]),
                                         ("evaluate.py", ["--help"])])
def test_training_scripts_run_as_files(tmp_path, script, args):
    """``python training/td3.py``, the way TorchRL's own scripts are run (it ended in an
    ImportError traceback: a relative import without a package)."""
    proc = subprocess.run([sys.executable, str(ROOT / "training" / script), *args], env=ENV,
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert ('"algorithm": "td3"' in proc.stdout if script == "td3.py"
            else "--workers" in proc.stdout)

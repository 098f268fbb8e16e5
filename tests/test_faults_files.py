"""Hostile files: no file a user gives can run code, and none can make a command use unbounded
memory; each is refused with a one-line message and exit status 2.

A loader that would run code is given a file whose unpickling runs ``touch MARKER``: the test
proves the marker was never created. The memory bombs (an ``.npz`` actor declaring a
16 x 2e7 layer, an MCAP log of lz4 chunks of ``[{},{},...]`` JSON) run in a child process
under ``RLIMIT_AS`` (2 GiB of address space), which the old code exceeded (4.5 GB and 6.3 GB
peaks): the child must refuse the file quickly, with a message.
"""

from __future__ import annotations

import io
import json
import os
import resource
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.test_faults import ENV, needs_torch, run_cli, tree_hashes

try:
    import torch

    from training import cli as train_cli
    from training import config as train_config
    from training import evaluate
    from training.td3 import TD3
except ImportError:  # pragma: no cover - installed without the training extras
    torch = train_cli = None

MEMORY_LIMIT = 2 * 2**30
"""Address space of the children that open a bomb (the refused commands need ~1 GiB)."""


class _RunsCode:
    """Unpickling this runs ``touch <marker>`` (what a hostile pickle does)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _limited(argv: list[str], timeout: float = 120) -> tuple[subprocess.CompletedProcess, float]:
    """``argv`` in a child under ``RLIMIT_AS`` = :data:`MEMORY_LIMIT`; (result, wall s)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))

    env = dict(ENV, OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    t0 = time.perf_counter()
    proc = subprocess.run(argv, env=env, preexec_fn=limit, capture_output=True, text=True,
                          timeout=timeout)
    return proc, time.perf_counter() - t0


def _cli(*args) -> list[str]:
    return [sys.executable, "-m", "usvauv_mj.apps.cli", *map(str, args)]


# -- code execution ------------------------------------------------------------------------------
@needs_torch
def test_a_checkpoint_that_would_run_code_is_refused_by_evaluate(tmp_path, capsys):
    marker = tmp_path / "ran"
    evil = tmp_path / "policy.pt"
    torch.save({"config": _RunsCode(marker), "learner": {}}, evil)
    rc, _, err = run_cli(capsys, "evaluate", "--policy", evil, "--scripted", "--episodes", 1,
                         "--steps", 2, "--no-progress", "--out", tmp_path / "eval")
    assert rc == 2 and "refused" in err and str(evil) in err and "posix.system" in err, err
    assert not marker.exists()
    assert not (tmp_path / "eval" / "table.md").exists()


@needs_torch
def test_a_checkpoint_that_would_run_code_is_refused_by_resume(tmp_path, capsys):
    marker = tmp_path / "ran"
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    cfg = train_config.override(train_config.Config.defaults("td3"),
                                {"logger": {"output_dir": str(run)}})
    (run / "config.json").write_text(json.dumps(cfg.to_dict()))
    torch.save({"learner": _RunsCode(marker), "config": {"algorithm": "td3"}},
               run / "checkpoints" / "last.pt")
    before = tree_hashes(run)
    rc = train_cli.cli_main("td3", TD3, ["--resume", str(run), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "refused, not loaded" in err and "last.pt" in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not marker.exists()
    assert tree_hashes(run) == before  # nothing written: no train.csv rewrite, no lock left


@needs_torch
def test_a_compressed_checkpoint_is_refused_before_it_is_unpacked(tmp_path):
    from training.checkpoints import load_checkpoint_file

    path = tmp_path / "packed.pt"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("archive/data.pkl", b"\0" * 100_000)
    with pytest.raises(ValueError, match="compressed entries"):
        load_checkpoint_file(str(path))


def test_an_actor_file_that_would_run_code_is_refused(tmp_path, capsys):
    marker = tmp_path / "ran"
    evil = tmp_path / "actor.npz"
    np.savez(evil, W0=np.array([_RunsCode(marker)], dtype=object), meta=np.array("{}"))
    for command in (["run", "--policy", evil, "--steps", 2, "--out", tmp_path / "runs",
                     "--no-progress", "--no-figures"],
                    ["evaluate", "--policy", evil, "--scripted", "--no-progress"]):
        rc, _, err = run_cli(capsys, *command)
        assert rc == 2 and str(evil) in err and "dtype object" in err, err
        assert not marker.exists()
    assert not (tmp_path / "runs").exists()


# -- memory bombs ----------------------------------------------------------------------------------
def _npy_header(shape: tuple, descr: str) -> bytes:
    b = io.BytesIO()
    np.lib.format.write_array_header_1_0(b, {"descr": descr, "fortran_order": False,
                                             "shape": shape})
    return b.getvalue()


@pytest.fixture(scope="module")
def npz_bomb(tmp_path_factory) -> Path:
    """A 5.6 MB ``.npz`` actor whose layer W0 is 16 x 2e7 float32 zeros (1.28 GB)."""
    path = tmp_path_factory.mktemp("bomb") / "bomb.npz"
    shape = (16, 20_000_000, 1)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        with z.open("W0.npy", "w", force_zip64=True) as f:
            f.write(_npy_header(shape, "<f4"))
            block, left = bytes(1 << 24), 4 * int(np.prod(shape))
            while left:
                f.write(block[: min(left, len(block))])
                left -= min(left, len(block))
        for name, arr in (("b0", np.zeros((16, 1), np.float32)),
                          ("meta", np.array(json.dumps({"n_layers": 1, "head": "tanh"})))):
            with z.open(f"{name}.npy", "w") as f:
                np.lib.format.write_array(f, arr)
    return path


def test_an_actor_declaring_a_huge_layer_is_refused_from_its_header(npz_bomb, tmp_path):
    assert npz_bomb.stat().st_size < 8 * 2**20
    proc, wall = _limited(_cli("run", "--policy", npz_bomb, "--steps", 3, "--out",
                               tmp_path / "runs", "--no-progress", "--no-figures"))
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "refused before reading" in proc.stderr and "(16, 20000000, 1)" in proc.stderr
    assert "Traceback" not in proc.stderr and "MemoryError" not in proc.stderr
    assert wall < 60
    assert not (tmp_path / "runs").exists()


def test_actor_headers_are_read_without_the_arrays(npz_bomb):
    from usvauv_mj.policies.actors import MAX_ACTOR_PARAMETERS, check_actor_headers

    with pytest.raises(ValueError, match="at most"):
        check_actor_headers(str(npz_bomb))
    assert 16 * 20_000_000 > MAX_ACTOR_PARAMETERS
    shipped = check_actor_headers(str(Path(__file__).parents[1] / "usvauv_mj" / "assets"
                                      / "td3_n2_extreme_fim.npz"))
    assert shipped["W0"] == (2, 16, 128) and shipped["meta"] == ()


@pytest.fixture(scope="module")
def json_bomb(tmp_path_factory) -> Path:
    """A 1 MB MCAP log: 4 lz4 chunks of ~60 MiB (240 MiB in all, inside the reader's
    decompression budget) of ``[{},{},...]`` JSON messages: 84 M dicts if decoded."""
    from mcap.writer import CompressionType, Writer

    path = tmp_path_factory.mktemp("bomb") / "bomb.mcap"
    size = 30 * 2**20
    body = b"[" + b"{}," * (size // 3 - 1) + b"{}]"
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.LZ4, chunk_size=50 * 2**20)
        w.start(profile="", library="bomb")
        channel = w.register_channel("/vehicles", "json", w.register_schema("v", "jsonschema",
                                                                              b"{}"))
        for i in range(8):  # two messages a chunk
            w.add_message(channel, i, body, i)
        w.finish()
    return path


def test_a_log_of_json_bombs_is_refused_in_bounded_memory(json_bomb, tmp_path):
    from usvauv_mj.logging.reader import MAX_EXPANSION, MIN_TOTAL_BYTES

    assert json_bomb.stat().st_size < 2 * 2**20
    assert 8 * 30 * 2**20 < max(MIN_TOTAL_BYTES, MAX_EXPANSION * json_bomb.stat().st_size)
    proc, wall = _limited(_cli("analyze", json_bomb, "--out", tmp_path / "out",
                               "--no-figures"))
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "no usable log" in proc.stderr and "Python objects" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and wall < 60


def test_the_reader_counts_objects_before_it_builds_them(json_bomb):
    import tracemalloc

    from usvauv_mj.logging.reader import MIN_OBJECTS, read_log

    tracemalloc.start()
    try:
        log = read_log(json_bomb)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert not log.messages and any("Python objects" in p for p in log.problems)
    assert peak < 400 * 2**20  # the decompressed chunk, not 84 M dicts (5.4 GB)
    assert MIN_OBJECTS <= 2**21


def test_many_tiny_messages_spend_the_object_budget_too(tmp_path, monkeypatch):
    """A small file: one lz4 chunk of 200 k one-byte messages (which the reader decodes one
    at a time); each message costs its record too, so the object budget (lowered here to
    64 k, 2 M in use) ends the reading near 16 k messages instead of building 200 k."""
    import struct

    import lz4.frame
    from mcap.data_stream import RecordBuilder
    from mcap.records import Channel, Chunk, DataEnd, Footer, Header

    from usvauv_mj.logging import reader

    monkeypatch.setattr(reader, "MIN_OBJECTS", 2**16)
    ch = RecordBuilder()
    Channel(id=1, topic="/task", message_encoding="json", schema_id=0, metadata={}).write(ch)
    message = struct.pack("<BQHIQQ", 0x05, 23, 1, 0, 0, 0) + b"0"
    records = bytes(ch.end()) + message * 200_000
    b = RecordBuilder()
    Header(profile="", library="tiny").write(b)
    Chunk(message_start_time=0, message_end_time=0, uncompressed_size=len(records),
          uncompressed_crc=0, compression="lz4", data=lz4.frame.compress(records)).write(b)
    DataEnd(0).write(b)
    Footer(0, 0, 0).write(b)
    path = tmp_path / "tiny.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + bytes(b.end()) + b"\x89MCAP0\r\n")
    assert path.stat().st_size < 1 << 20
    log = reader.read_log(path)
    assert 0 < len(log.messages["/task"]) <= 2**16 // 4 + 1
    assert any("Python objects" in p for p in log.problems), log.problems


# -- deep JSON -------------------------------------------------------------------------------------
@needs_torch
def test_a_config_nested_200000_deep_is_a_message(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000 + "]" * 200_000)
    rc = train_cli.cli_main("td3", TD3, ["--config", str(deep), "--output-dir",
                                         str(tmp_path / "r")])  # python -m training.td3
    err = capsys.readouterr().err
    assert rc == 2 and "nested too deep" in err and "Traceback" not in err
    proc = subprocess.run([sys.executable, "-m", "usvauv_mj.apps.cli", "train", "td3", "--config",
                           str(deep), "--output-dir", str(tmp_path / "r")],
                          env=ENV, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]  # it was 1 through usvauv-mj train
    assert "nested too deep" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "r").exists()


@needs_torch
def test_deep_values_in_set_and_reward_are_messages(tmp_path, capsys):
    deep = "[" * 100_000 + "]" * 100_000
    rc = train_cli.cli_main("td3", TD3, ["--set", f"network.actor_hidden={deep}",
                                         "--output-dir", str(tmp_path / "r")])
    assert rc == 2 and "nested too deep" in capsys.readouterr().err
    rc = train_cli.cli_main("td3", TD3, ["--set", 'env.task={"a": ' + "[" * 40 + "]" * 40 + "}",
                                         "--output-dir", str(tmp_path / "r")])
    assert rc == 2 and "more than 32 levels" in capsys.readouterr().err
    with pytest.raises(ValueError, match="nested too deep"):
        evaluate.reward_weights("{\"a\": " + deep + "}")


def test_a_huge_manifest_counts_as_none(tmp_path):
    from usvauv_mj.safeio import MANIFEST, MAX_MANIFEST_BYTES, OutputExistsError, OutputGuard

    (tmp_path / "x.txt").write_text("mine")
    (tmp_path / MANIFEST).write_bytes(b"[" + b"{}," * (MAX_MANIFEST_BYTES // 3) + b"{}]")
    with pytest.raises(OutputExistsError, match="not made by usvauv-mj"):
        OutputGuard(tmp_path, "sea").check(["x.txt"])


def test_plot_curves_refuses_a_summary_nested_too_deep(tmp_path, capsys):
    from training import plot_curves

    run = tmp_path / "run"
    run.mkdir()
    (run / "train.csv").write_text("episode,SDR_Mbps,EC_W,ARPT,SSN\n1,1,1,1,1\n")
    (run / "summary.json").write_text("[" * 100_000 + "]" * 100_000)
    assert plot_curves.cli([str(run), "--out", str(tmp_path / "c.png")]) == 2
    err = capsys.readouterr().err
    assert "summary.json is not a readable summary" in err and "Traceback" not in err
    assert not (tmp_path / "c.png").exists()

"""The package as a user meets it: ``usvauv-mj train``/``evaluate`` through the package's CLI,
help on every option, the first-run note, a clear message without a C compiler, TensorBoard
hparams. (Building and installing the wheel: ``test_wheel.py``, slow.)"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, MUJOCO_GL="disable", RL_LOGGING_LEVEL="WARNING", OMP_NUM_THREADS="1",
           PYTHONPATH=str(ROOT))


def cli(*args: str, env: dict | None = None, cwd: Path | None = None,
        timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "usvauv_mj.apps.cli", *args], env=env or ENV,
                          capture_output=True, text=True, timeout=timeout, cwd=cwd or ROOT)


def _actions(parser: argparse.ArgumentParser, where: str):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _actions(sub, f"{where} {name}")
        elif not isinstance(action, argparse._HelpAction):
            yield where, action


def test_every_cli_option_has_help():
    from usvauv_mj.apps.cli import build_parser

    missing = [f"{where} {a.option_strings or a.dest}" for where, a in
               _actions(build_parser(), "usvauv-mj") if not (a.help or "").strip()]
    assert not missing, missing


def test_every_training_script_option_has_help():
    pytest.importorskip("torch")
    from usvauv_mj.apps import training_scripts

    cli = training_scripts.load("cli")
    missing = [f"{a.option_strings or a.dest}" for _, a in
               _actions(cli.make_parser("td3"), "train") if not (a.help or "").strip()]
    assert not missing, missing


@pytest.mark.parametrize("command", [["train", "td3", "--help"], ["train", "sac", "--help"],
                                     ["evaluate", "--help"]])
def test_train_and_evaluate_help_lists_their_options(command):
    pytest.importorskip("torch")
    proc = cli(*command)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"usage: usvauv-mj {' '.join(command[:-1])}")
    for option in (["--episodes", "--resume", "--set"] if command[0] == "train"
                   else ["--workers", "--runs", "--no-progress"]):
        assert option in proc.stdout


def test_cli_trains_evaluates_in_parallel_and_logs_hparams(tmp_path):
    """``usvauv-mj train td3`` (tiny budget, TensorBoard on) then ``usvauv-mj evaluate`` with 1
    and 2 worker processes: the same table."""
    pytest.importorskip("torchrl")
    pytest.importorskip("tensorboard")
    run = tmp_path / "td3"
    proc = cli("train", "td3", "--frames", "100", "--steps-per-episode", "50",
               "--learning-starts", "64", "--sync", "--validate-every", "0", "--no-progress",
               "--output-dir", str(run), "--n-auvs", "1", "--sea", "ideal")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "trained 2 episode(s), 100 steps" in proc.stdout
    assert (run / "actor.npz").is_file()
    last = proc.stdout.strip().splitlines()[-1]  # the last line names the outputs
    assert last.startswith(f"wrote {run}/: config.json, train.csv, summary.json, actor.npz")
    assert last.endswith(f"; TensorBoard {run}/tb/")

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import plugin_data_pb2

    ea = EventAccumulator(str(run / "tb"))
    ea.Reload()
    content = ea.PluginTagToContent("hparams")
    info = plugin_data_pb2.HParamsPluginData.FromString(
        content["_hparams_/session_start_info"]).session_start_info
    assert info.hparams["env.n_auvs"].number_value == 1
    assert info.hparams["env.sea"].string_value == "ideal"
    assert info.hparams["algorithm"].string_value == "td3"
    assert info.hparams["optim.tau"].number_value == pytest.approx(1e-3)
    experiment = plugin_data_pb2.HParamsPluginData.FromString(
        content["_hparams_/experiment"]).experiment
    assert "train/ARPT" in {m.name.tag for m in experiment.metric_infos}
    assert "train/ARPT" in ea.Tags()["scalars"]

    tables = []
    for workers in ("1", "2"):
        out = tmp_path / f"eval{workers}"
        proc = cli("evaluate", "--runs", str(run), "--scripted", "random", "--seas", "ideal",
                   "--n-auvs", "1", "--episodes", "2", "--steps", "12", "--workers", workers,
                   "--out", str(out))
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert "4/4" in proc.stderr  # the progress bar counted every episode
        assert proc.stdout.strip().splitlines()[-1] == (
            f"wrote {out}/: table.md, table.csv, episodes.csv")
        with open(out / "episodes.csv") as f:
            tables.append(list(csv.DictReader(f)))
    assert len(tables[0]) == 4 and tables[0] == tables[1]
    assert {r["policy"] for r in tables[0]} == {"TD3 (ISC-trained) final ep 2", "random"}


def test_evaluate_refuses_bad_workers():
    pytest.importorskip("torch")
    proc = cli("evaluate", "--workers", "0")
    assert proc.returncode == 2 and "--workers: expected an integer in 1..64, got 0" in proc.stderr


def test_the_first_run_says_once_that_it_compiles_the_native_kernels(tmp_path):
    env = dict(ENV, USVAUV_MJ_CACHE=str(tmp_path / "cache"))
    notes = []
    for _ in range(2):
        proc = cli("run", "--steps", "2", "--n-auvs", "1", "--policy", "greedy",
                   "--no-figures", "--no-progress", "--out", str(tmp_path / "runs"), env=env)
        assert proc.returncode == 0, proc.stderr[-3000:]
        notes.append([line for line in proc.stderr.splitlines() if "native kernels" in line])
    assert len(notes[0]) == 2
    assert "first run: compiling the native kernels" in notes[0][0]
    assert notes[0][1].startswith("usvauv-mj: native kernels compiled in ")
    assert notes[1] == []


def test_a_missing_c_compiler_gives_one_clear_message(tmp_path):
    env = dict(ENV, USVAUV_MJ_CACHE=str(tmp_path / "cache"), CC=str(tmp_path / "no-such-cc"))
    proc = cli("run", "--steps", "2", "--no-progress", "--out", str(tmp_path / "runs"),
               env=env)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "apt-get install gcc" in lines[0] and "no-such-cc" in lines[0]
    assert not (tmp_path / "runs").exists()


def test_training_scripts_are_found_in_a_checkout():
    from usvauv_mj.apps import training_scripts

    where, installed = training_scripts.training_dir()
    assert where == ROOT / "training" and not installed
    argv, cwd = training_scripts.command("bench_train")
    assert argv[-2:] == ["-m", "training.bench_train"] and cwd == ROOT


def test_the_wheel_carries_every_file_the_package_needs(tmp_path):
    """Built here without isolation (the venv's setuptools): every tracked module and data
    file of usvauv_mj/, the top-level models/ and training/ (not its results, its figures nor
    the no-overwrite manifest that records which command made them) is in it."""
    import shutil
    import zipfile

    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps",
                           "--no-build-isolation", "-q", "-w", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    if proc.returncode != 0 and "No module named" in proc.stderr:
        pytest.skip(f"cannot build without isolation here: {proc.stderr[-300:]}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    (wheel,) = tmp_path.glob("usvauv_mj-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    tracked = subprocess.run(["git", "ls-files", "usvauv_mj", "models", "training"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout.split()
    want = set()
    for path in tracked:
        if path.endswith((".png", ".usvauv-mj-outputs.json")) or "/__pycache__/" in path:
            continue
        if path.startswith("models/"):
            want.add("usvauv_mj/" + path)
        elif path.startswith("training/"):
            want.add("usvauv_mj/" + path)
        else:
            want.add(path)
    assert not want - names, sorted(want - names)
    assert not any("/results/" in n for n in names)  # results stay in the repository
    meta = zipfile.ZipFile(wheel).read(
        next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "Requires-Python: <3.13,>=3.11" in meta and "License-Expression: Apache-2.0" in meta
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert not any(n.endswith("py.typed") for n in names)


def test_train_without_torch_says_which_extras_to_install(tmp_path):
    # a torch that cannot be imported, as in an install without the training extras
    # (sys.modules['torch'] = None would not do: scipy and others look torch up there)
    fake = tmp_path / "no_torch" / "torch"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(
        "raise ModuleNotFoundError(\"No module named 'torch'\", name='torch')\n")
    env = dict(ENV, PYTHONPATH=f"{fake.parent}{os.pathsep}{ROOT}")
    proc = cli("train", "td3", "--frames", "10", env=env)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert "pip install 'usvauv_mj[training]'" in proc.stderr

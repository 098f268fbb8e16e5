"""Slow: build the wheel, install it into a fresh venv outside the repository (no system site
packages) and use it from a temporary directory: ``usvauv-mj run``, then with the extras
``usvauv-mj train``/``evaluate`` and the Gymnasium, PettingZoo and TorchRL entries."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _run(cmd: list, cwd: Path, env: dict, timeout: int = 1200) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def test_the_wheel_installs_and_runs_outside_the_repository(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(MUJOCO_GL="disable", RL_LOGGING_LEVEL="WARNING", OMP_NUM_THREADS="1",
               USVAUV_MJ_CACHE=str(tmp_path / "cache"))
    wheels = tmp_path / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", ROOT, "--no-deps", "-w", wheels], tmp_path, env)
    (wheel,) = wheels.glob("usvauv_mj-*.whl")
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", venv], tmp_path, env)  # no system site packages
    py, exe = venv / "bin" / "python", venv / "bin" / "usvauv-mj"
    # the base install: the machine's pip configuration finds every dependency
    _run([py, "-m", "pip", "install", "-q", wheel], tmp_path, env)
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = _run([py, "-c", "import usvauv_mj, usvauv_mj.scene as s; "
                            "print(usvauv_mj.__file__); print(s.models_dir())"], work, env)
    pkg, models = where.stdout.split()
    assert pkg.startswith(str(venv)) and models.startswith(str(venv))

    proc = _run([exe, "run", "--steps", "50", "--out", "runs", "--no-progress"], work, env)
    assert "first run: compiling the native kernels" in proc.stderr
    (run_dir,) = (work / "runs").iterdir()
    names = {p.name for p in run_dir.iterdir()}
    assert {"episode_000.mcap", "metrics.md", "metrics.csv"} <= names
    # the shipped actor travelled with the wheel
    assert "policy: td3 (" in proc.stdout and "site-packages/usvauv_mj/assets/" in proc.stdout

    # the optional extras (torch: the CPU wheel 2.13.0 that the pin selects)
    _run([py, "-m", "pip", "install", "-q", f"usvauv_mj[training,gymnasium,pettingzoo] @ "
          f"{wheel.as_uri()}"], tmp_path, env)
    proc = _run([exe, "train", "td3", "--frames", "100", "--steps-per-episode", "50",
                 "--learning-starts", "64", "--validate-every", "0", "--no-progress",
                 "--output-dir", "td3"], work, env)  # the collector in a second process
    assert "trained 2 episode(s), 100 steps" in proc.stdout
    assert (work / "td3" / "actor.npz").is_file() and (work / "td3" / "tb").is_dir()
    # `usvauv-mj bench train` runs the installed script as a module
    proc = _run([py, "-m", "usvauv_mj.training.bench_train", "--help"], work, env)
    assert "--frames" in proc.stdout
    proc = _run([exe, "evaluate", "--runs", "td3", "--scripted", "greedy", "--seas", "ideal",
                 "--episodes", "2", "--steps", "10", "--workers", "2", "--out", "eval"],
                work, env)
    assert (work / "eval" / "table.md").is_file() and "| greedy |" in proc.stdout
    code = (
        "import gymnasium, usvauv_mj\n"
        "from usvauv_mj.wrappers import parallel_env, torchrl_env\n"
        "e = gymnasium.make('usvauv_mj/DataCollection-v0', sea='ideal', seed=0)\n"
        "o, _ = e.reset(seed=0); assert o.shape == (14,)\n"
        "p = parallel_env(n_auvs=2, sea='ideal', seed=0); p.reset(seed=0)\n"
        "t = torchrl_env(n_auvs=2, sea='ideal', seed=0); t.rollout(3)\n"
        "print('ok')\n")
    assert _run([py, "-c", code], work, env).stdout.strip() == "ok"

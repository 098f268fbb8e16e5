"""Library hygiene a user sees first: importing prints nothing without a display, and torch
gets one CPU thread unless the user chose otherwise (``usvauv_mj.threads``)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _run(code: str, **env_changes) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM",
                        "OMP_NUM_THREADS", "MKL_NUM_THREADS", "USVAUV_MJ_TORCH_THREADS")}
    env["PYTHONPATH"] = ROOT
    for k, v in env_changes.items():
        if v is not None:
            env[k] = v
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


def test_import_prints_nothing_without_display_or_mujoco_gl():
    code = ("import usvauv_mj, usvauv_mj.suite\n"
            "from usvauv_mj import suite\n"
            "env = suite.load('usv_auv', 'data_collection', task_kwargs=dict(n_auvs=1, "
            "sea='ideal', random=0, episode_steps=2))\n"
            "env.reset()\n"
            "import os; assert 'MUJOCO_GL' not in os.environ\n")
    out = _run(code)
    assert out.returncode == 0, out.stderr
    assert out.stderr == "" and out.stdout == ""


def test_the_warning_filter_is_left_out_when_mujoco_gl_is_chosen():
    code = ("import warnings, usvauv_mj, os\n"
            "hidden = any(f[1] is not None and 'DISPLAY' in f[1].pattern "
            "for f in warnings.filters)\n"
            "print(hidden, os.environ.get('MUJOCO_GL'))\n")
    assert _run(code).stdout.split() == ["True", "None"]
    assert _run(code, MUJOCO_GL="disable").stdout.split() == ["False", "disable"]


_THREADS = ("import torch\n"
            "torch.set_num_threads(2)\n"
            "from usvauv_mj.threads import configure_torch_threads\n"
            "print(configure_torch_threads(), torch.get_num_threads())\n")


@pytest.mark.parametrize("env, expect", [
    ({}, ["1", "1"]),
    ({"USVAUV_MJ_TORCH_THREADS": "3"}, ["3", "3"]),
    ({"USVAUV_MJ_TORCH_THREADS": "keep"}, ["None", "2"]),
    ({"OMP_NUM_THREADS": "2"}, ["None", "2"]),
])
def test_torch_threads_rule(env, expect):
    pytest.importorskip("torch")
    out = _run(_THREADS, **env)
    assert out.stdout.split() == expect, out.stderr


def test_torch_threads_never_imports_torch_and_refuses_a_bad_setting():
    out = _run("import sys\nfrom usvauv_mj.threads import configure_torch_threads\n"
               "print(configure_torch_threads(), 'torch' in sys.modules)\n")
    assert out.stdout.split() == ["None", "False"], out.stderr
    out = _run("from usvauv_mj.threads import configure_torch_threads\n"
               "configure_torch_threads()\n", USVAUV_MJ_TORCH_THREADS="many")
    assert out.returncode != 0 and "USVAUV_MJ_TORCH_THREADS = 'many'" in out.stderr


def test_set_torch_threads_refuses_a_bad_count_and_settles_the_count():
    pytest.importorskip("torch")
    out = _run("import torch\nfrom usvauv_mj.threads import configure_torch_threads, "
               "set_torch_threads\n"
               "print(set_torch_threads(2), configure_torch_threads(once=True), "
               "torch.get_num_threads())\n"
               "set_torch_threads(0)\n")
    assert out.stdout.split() == ["2", "None", "2"], out.stderr
    assert out.returncode != 0 and "torch threads = 0" in out.stderr

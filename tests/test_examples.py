"""Every script in examples/ runs as a user would run it (``python examples/NAME.py``), at a
smoke size; a missing optional dependency skips it, naming the package."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(name: str, *args: str, needs: tuple[str, ...] = (), gl: str = "disable",
         cwd: Path | None = None) -> str:
    missing = [m for m in needs if importlib.util.find_spec(m) is None]
    if missing:
        pytest.skip(f"examples/{name}.py needs {', '.join(missing)} "
                    "(pip install -e '.[examples]')")
    env = dict(os.environ, MUJOCO_GL=gl, PYTHONPATH=str(ROOT), USVAUV_EXAMPLE_STEPS="12")
    if gl == "osmesa":
        env["PYOPENGL_PLATFORM"] = "osmesa"
    proc = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), *args], env=env,
                          cwd=cwd or ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    return proc.stdout


def test_every_example_is_tested_and_documented():
    scripts = {p.stem for p in EXAMPLES.glob("*.py")}
    tested = {"dm_control_greedy", "gymnasium_sb3_td3", "pettingzoo_loop", "torchrl_multiagent",
              "render_video", "read_log_and_plot"}
    assert scripts == tested
    page = (ROOT / "docs" / "examples.md").read_text()
    for name in scripts:
        assert f"../examples/{name}.py" in page, name


def test_dm_control_greedy():
    out = _run("dm_control_greedy")  # size from USVAUV_EXAMPLE_STEPS
    assert "12 steps, N = 2, extreme sea: SSN" in out and "reward terms" in out


def test_gymnasium_sb3_td3_trains_with_one_torch_thread():
    assert "torch.set_num_threads(1)" in (EXAMPLES / "gymnasium_sb3_td3.py").read_text()
    out = _run("gymnasium_sb3_td3", "--steps", "40", "--episode-steps", "20",
               needs=("stable_baselines3", "gymnasium", "torch"))
    assert "trained 40 steps; evaluation episode: return" in out
    assert "usvauv_mj/DataCollection-v0: observation (14,), action (2,)" in out


def test_gymnasium_sb3_td3_trains_the_team_as_one_agent():
    out = _run("gymnasium_sb3_td3", "--steps", "30", "--episode-steps", "15", "--n-auvs", "3",
               "--observation", "team", needs=("stable_baselines3", "gymnasium", "torch"))
    assert "usvauv_mj/MultiAUV-v0: observation (96,), action (6,)" in out
    assert "trained 30 steps; evaluation episode: return" in out


def test_pettingzoo_loop():
    out = _run("pettingzoo_loop", "--steps", "10", needs=("pettingzoo",))
    assert "parallel: 10 steps, SSN" in out and "AEC: 5 steps" in out
    assert "global state: 201 entries per step (201 named)" in out  # N = 3
    out = _run("pettingzoo_loop", "--steps", "10", "--observation", "state",
               needs=("pettingzoo",))
    assert "parallel: 10 steps, SSN" in out


def test_torchrl_multiagent():
    out = _run("torchrl_multiagent", "--steps", "8", needs=("torchrl", "tensordict"))
    assert "rollout: 8 steps, reward (8, 2, 1)" in out and "done at the end: True" in out


def test_read_log_and_plot(tmp_path):
    out = _run("read_log_and_plot", "--out", str(tmp_path / "log"), "--steps", "10")
    assert (tmp_path / "log" / "episode.mcap").stat().st_size > 0
    png = (tmp_path / "log" / "trajectories.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert "auv_m (11, 2, 3)" in out and "error_m (11, 2)" in out
    # run again into the same folder: refused, nothing replaced
    proc = subprocess.run([sys.executable, str(EXAMPLES / "read_log_and_plot.py"), "--out",
                           str(tmp_path / "log"), "--steps", "5"],
                          env=dict(os.environ, MUJOCO_GL="disable", PYTHONPATH=str(ROOT)),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "exists" in proc.stderr
    assert (tmp_path / "log" / "trajectories.png").read_bytes() == png


def test_render_video(tmp_path):
    from tests.test_rendering import _PACKAGES, _PROBE, _env

    for backend in ("egl", "osmesa"):
        probe = subprocess.run([sys.executable, "-c", _PROBE], env=_env(backend), cwd=ROOT,
                               capture_output=True, text=True, timeout=120)
        if probe.returncode == 0:
            break
    else:
        pytest.skip(f"examples/render_video.py: {_PACKAGES}")
    if importlib.util.find_spec("imageio") is None or \
            importlib.util.find_spec("imageio_ffmpeg") is None:
        pytest.skip("examples/render_video.py needs imageio and imageio-ffmpeg "
                    "(pip install -e '.[video]')")
    video = tmp_path / "ep.mp4"
    out = _run("render_video", "--steps", "4", "--out", str(video), "--size", "160x120",
               "--camera", "auv0_track", gl=backend)
    # 10 frames per simulated second (the video's default rate) over 4 steps, plus the first
    assert "41 frames from auv0_track" in out
    import imageio.v2 as imageio

    frames = imageio.mimread(str(video))
    assert len(frames) == 41 and frames[0].shape == (120, 160, 3)


def test_render_video_without_gl_says_what_to_set(tmp_path):
    proc = subprocess.run([sys.executable, str(EXAMPLES / "render_video.py"), "--steps", "2",
                           "--out", str(tmp_path / "x.mp4")],
                          env=dict(os.environ, MUJOCO_GL="disable", PYTHONPATH=str(ROOT)),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "MUJOCO_GL=egl" in proc.stderr
    assert not (tmp_path / "x.mp4").exists()

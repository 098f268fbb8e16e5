"""Rendered pictures and videos, checked as a person would check them.

dm_control fixes its GL backend at import and the package never sets ``MUJOCO_GL``, so the
pictures are made in child processes with ``MUJOCO_GL=egl`` (or ``osmesa``), whichever works
here (tests/render_checks.py); without either the tests skip, naming the Debian packages. The
README's test command installs them where they are missing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
_PACKAGES = ("no headless OpenGL backend: install Debian's libegl1 libegl-mesa0 libgl1-mesa-dri "
             "(MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa), e.g. sh scripts/headless-gl.sh")
_PROBE = ("from dm_control import mujoco; "
          "mujoco.Physics.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody>"
          "</mujoco>').render(8, 8)")


def _env(backend: str) -> dict:
    env = dict(os.environ, MUJOCO_GL=backend, PYTHONPATH=str(ROOT))
    if backend == "osmesa":
        env["PYOPENGL_PLATFORM"] = "osmesa"
    return env


@pytest.fixture(scope="session")
def gl_backend() -> str:
    """``egl`` or ``osmesa``: the first that renders in a child process."""
    errors = []
    for backend in ("egl", "osmesa"):
        r = subprocess.run([sys.executable, "-c", _PROBE], env=_env(backend), cwd=ROOT,
                           capture_output=True, text=True, timeout=120)
        if r.returncode == 0:
            return backend
        errors.append(f"{backend}: {r.stderr.strip().splitlines()[-1:] or r.returncode}")
    pytest.skip(f"{_PACKAGES} ({'; '.join(map(str, errors))})")


@pytest.fixture(scope="session")
def checks(gl_backend, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("render") / "checks.json"
    r = subprocess.run([sys.executable, str(ROOT / "tests" / "render_checks.py"), str(out)],
                       env=_env(gl_backend), cwd=out.parent, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(out.read_text())


def test_the_overview_is_not_an_empty_scene(checks):
    o = checks["overview"]
    # the empty scene is the sky alone: a smooth gradient
    assert o["std"] > 3 * o["empty_std"]
    assert o["mean_abs_diff"] > 40
    assert o["changed_share"] > 0.3


def test_the_auv_fills_a_sensible_share_of_its_track_camera(checks):
    a = checks["auv0_track"]
    assert 0.02 < a["share"] < 0.5
    row, col = a["centre"]
    assert 0.3 < row < 0.7 and 0.35 < col < 0.65  # and it is in the middle of the frame


def test_the_rendered_water_surface_follows_eta_at_a_probe_point(checks):
    probes = checks["water"]["probes"]
    for p in probes:
        assert p["rendered"] == pytest.approx(p["eta"], abs=0.05), p
    etas = [p["eta"] for p in probes]
    assert max(etas) - min(etas) > 0.2  # the sea moved between the probes, and so did the mesh


def test_a_nodes_colour_changes_when_its_buffer_empties(checks):
    n = checks["node"]
    assert n["fill_before"] == 1.0 and n["fill_after"] == 0.0
    r0, g0, _ = n["rgb_before"]
    r1, g1, _ = n["rgb_after"]
    assert r0 > g0 + 40  # full: red
    assert g1 > r1 + 40  # emptied by the service: green


def test_rendering_does_not_change_the_episode(checks):
    assert checks["episode"] == {"qpos_equal": True, "rewards_equal": True}


def test_the_auv_camera_sees_the_seabed_another_auv_and_a_node(checks):
    f = checks["fpv"]
    assert f["seabed_share"] > 0.3  # the lower part of the view is seabed, not blue water
    assert f["seabed_std"] > 6  # with texture and relief, not a flat colour
    assert f["auv1_pixels"] >= 4  # the AUV 8 m ahead (0.46 m long: ~3 deg at 160 x 120)
    assert f["node_pixels"] > 3  # the node 20 m ahead on the seabed


def test_gymnasium_rgb_array_is_the_render_paths_frame(checks):
    g = checks["gymnasium"]
    assert g["shape"] == [480, 640, 3] and g["dtype"] == "uint8"
    assert g["equal"] and g["std"] > 10


def test_run_video_writes_an_mp4_at_ten_frames_per_simulated_second(gl_backend, tmp_path):
    import imageio.v3 as iio

    video = tmp_path / "ep.mp4"
    cmd = [sys.executable, "-m", "usvauv_mj.apps.cli", "run", "--steps", "3", "--policy", "greedy",
           "--video", str(video), "--camera", "usv_track", "--video-size", "160x120",
           "--fps", "5", "--no-figures", "--no-progress", "--out", str(tmp_path / "runs")]
    r = subprocess.run(cmd, env=_env(gl_backend), cwd=tmp_path, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    frames = iio.imread(video)
    assert frames.shape == (31, 120, 160, 3)  # t = 0, 0.1, ..., 3 s (--frame-rate 10)
    assert float(np.std(frames[-1])) > 10
    # the sea and the USV move between the frames inside a step, not only from step to step
    inside = [float(np.abs(frames[k + 1].astype(float) - frames[k]).mean()) for k in (12, 15)]
    assert min(inside) > 0.5
    meta = iio.immeta(video)
    assert meta["fps"] == pytest.approx(5.0)
    # a file the run did not make is never replaced (checked before anything is simulated)
    foreign = tmp_path / "mine.mp4"
    foreign.write_bytes(b"not usvauv-mj's")
    cmd[cmd.index(str(video))] = str(foreign)
    r = subprocess.run(cmd, env=_env(gl_backend), cwd=tmp_path, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 2 and "would overwrite" in r.stderr and "Traceback" not in r.stderr
    assert foreign.read_bytes() == b"not usvauv-mj's"
    assert not list(tmp_path.glob(".*.part.mp4"))  # no temporary file left behind


def test_render_writes_a_still_at_the_requested_time(gl_backend, tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "still.png"
    cmd = [sys.executable, "-m", "usvauv_mj.apps.cli", "render", "--camera", "auv1_fpv", "--time",
           "3", "--size", "64x48", "--policy", "greedy", "--out", str(out)]
    r = subprocess.run(cmd, env=_env(gl_backend), cwd=tmp_path, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert iio.imread(out).shape == (48, 64, 3)
    assert "t = 3 s" in r.stdout
    # its own still it may replace; a file it did not make only with --force
    foreign = tmp_path / "foreign.png"
    foreign.write_bytes(b"x")
    cmd[cmd.index(str(out))] = str(foreign)
    r = subprocess.run(cmd, env=_env(gl_backend), cwd=tmp_path, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 2 and "would overwrite" in r.stderr and foreign.read_bytes() == b"x"
    r = subprocess.run(cmd + ["--force"], env=_env(gl_backend), cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and iio.imread(foreign).shape == (48, 64, 3)


def test_rendering_without_a_backend_is_a_clear_error_not_a_traceback(tmp_path):
    cmd = [sys.executable, "-m", "usvauv_mj.apps.cli", "render", "--time", "1", "--out",
           str(tmp_path / "x.png")]
    r = subprocess.run(cmd, env=_env("disable"), cwd=tmp_path, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 2
    assert "MUJOCO_GL=egl" in r.stderr and "libosmesa6" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("argv, needle", [
    (["render", "--camera", "auv3_fpv", "--out", "x.png"], "auv3_fpv"),
    (["render", "--time", "2.5", "--out", "x.png"], "whole number"),
    (["render", "--out", "x.jpg"], ".png"),
    (["run", "--video", "x.avi"], ".mp4"),
    (["run", "--video", "x.mp4", "--camera", "top"], "top"),
    (["run", "--video", "x.mp4", "--frame-rate", "3"], "frame_rate_hz = 3.0"),
])
def test_bad_render_options_name_the_value(argv, needle, tmp_path, capsys):
    from usvauv_mj.apps.cli import main

    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert main(argv) == 2
    finally:
        os.chdir(cwd)
    assert needle in capsys.readouterr().err


def test_video_paths_name_each_episode_and_refuse_existing_files(tmp_path):
    from usvauv_mj.apps.runner import RunConfig

    cfg = RunConfig(episodes=3, video=str(tmp_path / "ep.mp4"))
    assert [p.name for p in cfg.video_paths(None)] == ["ep.mp4", "ep_e1.mp4", "ep_e2.mp4"]
    default = RunConfig(episodes=2, video="")
    assert [p.name for p in default.video_paths(tmp_path)] == ["episode_000.mp4",
                                                               "episode_001.mp4"]
    (tmp_path / "ep_e1.mp4").write_bytes(b"not ours")
    with pytest.raises(FileExistsError, match="ep_e1.mp4"):
        RunConfig(episodes=2, video=str(tmp_path / "ep.mp4"))


@pytest.mark.parametrize("kwargs, needle", [
    (dict(fps=0), "fps"), (dict(fps=True), "fps"), (dict(width=641), "width"),
    (dict(height=8), "height"), (dict(path="a.gif"), ".mp4"),
])
def test_video_config_names_the_bad_value(kwargs, needle):
    from usvauv_mj.rendering.video import VideoConfig

    args = dict(path="a.mp4") | kwargs
    with pytest.raises(ValueError, match=needle):
        VideoConfig(**args)

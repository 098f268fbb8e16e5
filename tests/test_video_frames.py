"""Video frames at the physics' pace: which simulated instants a video shows, without GL
(the frame itself is stubbed; tests/test_rendering.py renders real ones in a child process)."""

from __future__ import annotations

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.rendering import video as V

pytest.importorskip("imageio_ffmpeg")


def _film(tmp_path, monkeypatch, rate_hz, steps=3, name="a.mp4"):
    times = []

    def fake_frame(env, *args, **kwargs):
        times.append(float(env.physics.data.time))
        return np.zeros((16, 16, 3), np.uint8)

    monkeypatch.setattr(V, "render_frame", fake_frame)
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=1, sea="extreme", usv_planner="fixed_center", random=4, episode_steps=steps))
    rec = V.VideoRecorder(env, V.VideoConfig(str(tmp_path / name), width=16, height=16,
                                             frame_rate_hz=rate_hz))
    ts = env.reset()
    rec.record()
    while not ts.last():
        ts = env.step(np.array([[0.5, 0.25]]))
        rec.record()
    rec.close()
    return times, env, rec


@pytest.mark.parametrize("rate_hz", [1, 2, 5, 10])
def test_frames_are_taken_at_the_chosen_simulated_rate(tmp_path, monkeypatch, rate_hz):
    times, env, rec = _film(tmp_path, monkeypatch, rate_hz)
    np.testing.assert_allclose(times, np.arange(3 * rate_hz + 1) / rate_hz, atol=1e-9)
    assert rec.frames == len(times)
    assert env.physics.simulation._observers == []  # closed: nothing left behind


def test_filming_inside_the_steps_changes_nothing(tmp_path, monkeypatch):
    _, filmed, _ = _film(tmp_path, monkeypatch, 10, name="b.mp4")
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=1, sea="extreme", usv_planner="fixed_center", random=4, episode_steps=3))
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.array([[0.5, 0.25]]))
    np.testing.assert_array_equal(env.physics.data.qpos, filmed.physics.data.qpos)


def test_frame_rates_the_autopilot_cannot_give_are_refused(tmp_path):
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=1, sea="ideal", random=0, episode_steps=2))
    with pytest.raises(ValueError, match=r"frame_rate_hz = 3.*1, 2, 5, 10"):
        V.VideoRecorder(env, V.VideoConfig(str(tmp_path / "c.mp4"), frame_rate_hz=3))
    for bad in (0, -1.0, float("nan"), 1000.0, True):
        with pytest.raises(ValueError, match="frame_rate_hz"):
            V.VideoConfig("x.mp4", frame_rate_hz=bad)
    from usvauv_mj.apps.runner import RunConfig

    with pytest.raises(ValueError, match=r"video_frame_rate_hz = 4.0.*1, 2, 5, 10"):
        RunConfig(video=str(tmp_path / "d.mp4"), video_frame_rate_hz=4.0)

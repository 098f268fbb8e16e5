"""``usvauv-mj bench render``: the cost of a frame, of a filmed episode, and of the visuals.

Three figures, each against its baseline in the same run:

- milliseconds per 640 x 480 frame for the overview, an AUV's chase camera and the 2 x 2 grid
  (render + overlay; the GPU here may be Mesa's llvmpipe on the CPU);
- a filmed episode's wall time over the same episode (same seed) unfilmed: ``video_over_plain``;
- the physics of the render twin (the scene with its visual geoms, cameras, lights and water)
  over the environment's model, which leaves them out (``visuals_physics_cost``): what every
  step would pay if the visuals were in the stepped model. The environment steps the model
  without them, so an episode that does not render pays nothing for them.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from usvauv_mj.apps.bench.timing import timed

__all__ = ["bench_render"]


def _median_ms(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` in ms (:func:`usvauv_mj.apps.bench.timing.timed`)."""
    return timed(fn, repeats) * 1e3


def _episode_s(steps: int, video_path: Path | None) -> float:
    from usvauv_mj import suite
    from usvauv_mj.policies import make_policy
    from usvauv_mj.rendering.video import VideoConfig, VideoRecorder

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="extreme", random=0, episode_steps=steps))
    policy = make_policy("greedy", 2, 0)
    rec = None
    if video_path is not None:
        env.physics.render(16, 16, camera_id="overview")  # GL context outside the timing
        rec = VideoRecorder(env, VideoConfig(str(video_path)))
    t0 = time.perf_counter()
    ts = env.reset()
    if rec is not None:
        rec.record()
    while not ts.last():
        ts = env.step(policy(ts))
        if rec is not None:
            rec.record()
    if rec is not None:
        rec.close()
    return time.perf_counter() - t0


def _physics_steps_s(xml_model: mujoco.MjModel, steps: int) -> float:
    from usvauv_mj.hydro.native import Hydrodynamics
    from usvauv_mj.sim import default_vehicle_params

    hydro = Hydrodynamics(xml_model, default_vehicle_params(xml_model))
    try:
        d = mujoco.MjData(xml_model)
        lo, hi = xml_model.actuator_ctrlrange.T
        d.ctrl[:] = np.random.RandomState(0).uniform(lo, hi) * 0.3
        return _median_ms(lambda: mujoco.mj_step(xml_model, d, nstep=steps), 5) / 1e3
    finally:
        hydro.close()


def bench_render(frames: int = 20, steps: int = 60, physics_steps: int = 20000) -> dict:
    """Runs the three measurements and prints a table and one JSON line.

    Raises:
        ValueError: no GL backend (``MUJOCO_GL`` unset headless, or ``disable``).
    """
    from usvauv_mj import suite
    from usvauv_mj.policies import make_policy
    from usvauv_mj.rendering.video import gl_backend_problem, render_frame
    from usvauv_mj.scene import SceneConfig, build_scene_xml

    problem = gl_backend_problem()
    if problem:
        raise ValueError(f"bench render: {problem}")
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="extreme", random=0))
    ts = env.reset()
    policy = make_policy("greedy", 2, 0)
    for _ in range(30):
        ts = env.step(policy(ts))
    frame_ms = {}
    for cam in ("overview", "auv0_track", "grid"):
        frame_ms[cam] = _median_ms(lambda c=cam: render_frame(env, c, 480, 640), frames)
    with tempfile.TemporaryDirectory() as tmp:
        plain_s = _episode_s(steps, None)
        video_s = _episode_s(steps, Path(tmp) / "bench.mp4")
        plain_s = min(plain_s, _episode_s(steps, None))
    bare_model = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=2)))
    full_model = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=2,
                                                                            visuals=True)))
    bare_s = _physics_steps_s(bare_model, physics_steps)
    full_s = _physics_steps_s(full_model, physics_steps)
    result = {
        "ms_per_frame_640x480_overview": round(frame_ms["overview"], 1),
        "ms_per_frame_640x480_auv0_track": round(frame_ms["auv0_track"], 1),
        "ms_per_frame_640x480_grid": round(frame_ms["grid"], 1),
        "video_over_plain": round(video_s / plain_s, 2),
        "plain_ms_per_step": round(plain_s / steps * 1e3, 2),
        "video_ms_per_step": round(video_s / steps * 1e3, 2),
        "visuals_physics_cost": round(full_s / bare_s, 3),
        "visual_geoms": int(full_model.ngeom - bare_model.ngeom),
    }
    rows = [
        ("frame 640 x 480, overview", f"{frame_ms['overview']:.1f} ms"),
        ("frame 640 x 480, auv0_track", f"{frame_ms['auv0_track']:.1f} ms"),
        ("frame 640 x 480, 2 x 2 grid", f"{frame_ms['grid']:.1f} ms"),
        (f"episode of {steps} steps, plain", f"{plain_s:.2f} s"),
        (f"episode of {steps} steps, filmed (overview)", f"{video_s:.2f} s  "
         f"(video_over_plain = {video_s / plain_s:.2f})"),
        (f"physics: render twin ({result['visual_geoms']} more geoms) / env model",
         f"{full_s * 1e3:.1f} / {bare_s * 1e3:.1f} ms per {physics_steps} steps  "
         f"(visuals_physics_cost = {full_s / bare_s:.3f})"),
        ("GL", f"{_gl_renderer(env)}"),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    print(json.dumps(result))
    return result


def _gl_renderer(env) -> str:
    import os

    return f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}"

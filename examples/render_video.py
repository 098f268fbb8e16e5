"""Film an episode from a camera into an MP4, headless.

    pip install -e ".[video]"
    MUJOCO_GL=egl python examples/render_video.py --steps 120 --camera auv0_track

Cameras: ``overview``, ``usv_track``, ``auv{k}_track``, ``auv{k}_fpv`` and the 2 x 2 ``grid``.
One frame for the reset and one per 1 s step; the file is never written over one that
another command made. Without a display set ``MUJOCO_GL=egl`` (or ``osmesa``).
"""

from __future__ import annotations

import argparse
import os
import sys

from usvauv_mj.rendering.video import VideoConfig, VideoRecorder, gl_backend_problem


def main(steps: int, out: str, camera: str = "overview", seed: int = 0,
         size: tuple[int, int] = (480, 360)) -> int:
    problem = gl_backend_problem()
    if problem:
        sys.exit(f"render_video: {problem}")
    from usvauv_mj import suite
    from usvauv_mj.policies import make_policy

    env = suite.load("usv_auv", "data_collection",
                     task_kwargs=dict(n_auvs=2, sea="extreme", random=seed, episode_steps=steps))
    policy = make_policy("greedy", n_auvs=2)
    video = VideoRecorder(env, VideoConfig(path=out, camera=camera, fps=10, width=size[0],
                                           height=size[1]), command="example")
    try:
        ts = env.reset()
        video.record()
        while not ts.last():
            ts = env.step(policy(ts))
            video.record()
    finally:
        video.close()
        env.close()
    print(f"wrote {out}: {video.frames} frames from {camera}")
    return video.frames


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=int(os.environ.get("USVAUV_EXAMPLE_STEPS", 120)))
    p.add_argument("--camera", default="overview")
    p.add_argument("--out", default="runs/examples/episode.mp4")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--size", default="480x360", help="WIDTHxHEIGHT, even numbers")
    a = p.parse_args()
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    w, h = (int(v) for v in a.size.lower().split("x"))
    main(a.steps, a.out, a.camera, a.seed, (w, h))

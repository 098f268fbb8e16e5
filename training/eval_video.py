"""The evaluation video of a training run (``--eval-video``): one deterministic episode of
the final actor on the first evaluation seed, filmed at ``logger.eval_video_frame_rate_hz``
frames per simulated second (inside the control steps, at the autopilot's ticks:
:class:`usvauv_mj.rendering.video.VideoRecorder`) into ``<run>/eval_video.mp4``, and into
the loggers that take video (TensorBoard as an animated GIF of at most
:data:`LOGGED_FRAMES` frames, W&B, MLflow).

The episode is played in the training's own environment (``envs.make_env``: the same
observation, action frame and agent), through the NumPy interface the collector uses; the
actor acts deterministically. Filming only reads the simulation, so the episode is the one
an unfilmed run would play.
"""

from __future__ import annotations

import importlib.util
import math
import os
import sys

import numpy as np

from usvauv_mj.apps.training_scripts import EVAL_SEED

from .config import Config
from .envs import make_env

__all__ = ["EVAL_SEED", "VIDEO_NAME", "LOGGED_FRAMES", "LOGGED_WIDTH", "video_problem",
           "eval_video_wanted", "film_eval_video", "record_eval_video"]

VIDEO_NAME = "eval_video.mp4"
"""The video's file in the run folder."""
LOGGED_FRAMES = 200
"""At most this many frames (evenly spaced, the first and the last included) go to the
loggers: a 1000 s episode at 10 frames per simulated second has 10 001, too many for a GIF."""
LOGGED_WIDTH = 320
"""The logged frames' width (pixels; the height keeps the aspect ratio)."""


def video_problem() -> str | None:
    """Why no video can be made in this process (no offscreen GL backend, or no
    imageio-ffmpeg), or None."""
    from usvauv_mj.rendering.video import gl_backend_problem

    problem = gl_backend_problem()
    if problem:
        return problem
    missing = [m for m in ("imageio", "imageio_ffmpeg", "PIL")
               if importlib.util.find_spec(m) is None]
    if missing:
        return (f"{', '.join(missing)} not installed: pip install 'usvauv_mj[video]'")
    return None


def eval_video_wanted(cfg: Config) -> bool:
    """Whether the run films its evaluation episode: ``logger.eval_video`` and a process that
    can render (else a one-line note on stderr, at the start of the run, and the run goes on
    without the video)."""
    if not cfg.logger.eval_video:
        return False
    why = video_problem()
    if why:
        warn(f"skipped: {why}")
        return False
    return True


def film_eval_video(cfg: Config, actor, episode: int, logger) -> list[str]:
    """:func:`record_eval_video`, a failure said on stderr rather than raised (the run's
    results are written by then). Returns the video's path and where else it went, or
    ``[]``."""
    try:
        path, where = record_eval_video(cfg, actor, episode, logger)
    except Exception as exc:  # noqa: BLE001 - the trained actor is saved; the video is extra
        warn(f"not recorded ({type(exc).__name__}: {exc})" if not isinstance(exc, ValueError)
             else f"not recorded: {exc}")
        return []
    return [path, *where]


def record_eval_video(cfg: Config, actor, episode: int, logger) -> tuple[str, list[str]]:
    """Films one evaluation episode of ``actor`` and logs it.

    Args:
        cfg: the run's config (``logger.eval_video_*``).
        actor: the final actor (a :class:`usvauv_mj.td3_policy.NumpyActor`).
        episode: the training episode it comes after (the loggers' step).
        logger: the run's :class:`~.train_log.Logger`.

    Returns:
        The video's path and where else it went.

    Raises:
        ValueError: offscreen rendering fails, or the file exists and is not this
            command's.
    """
    from usvauv_mj.rendering.video import VideoConfig, VideoRecorder

    lg = cfg.logger
    path = os.path.join(lg.output_dir, VIDEO_NAME)
    env = make_env(cfg.env, EVAL_SEED)
    try:
        env.set_seed(EVAL_SEED)
        dm = env.dm_env
        try:  # a GL backend that is set but fails: one line, before any frame
            dm.physics.render(16, 16, camera_id="overview")
        except Exception as exc:  # noqa: BLE001 - any GL failure is the same user error
            raise ValueError(f"offscreen rendering failed ({type(exc).__name__}: {exc}); "
                             "headless, set MUJOCO_GL=egl or MUJOCO_GL=osmesa") from None
        w, h = lg.eval_video_size
        rate = float(lg.eval_video_frame_rate_hz)
        recorder = VideoRecorder(dm, VideoConfig(path, lg.eval_video_camera, 30, w, h,
                                                 frame_rate_hz=rate), command="train")
        limit = lg.eval_video_steps or cfg.env.episode_steps
        try:
            obs, _ = env.reset_arrays()
            recorder.record()
            for _ in range(limit):
                a = np.clip(actor(obs), -1.0, 1.0).astype(np.float32)
                obs, _, _, last, _ = env.step_arrays(a)
                recorder.record()
                if last:
                    break
        finally:
            recorder.close()
    finally:
        env.close()
    frames = _logged_frames(path, recorder.frames)
    # the GIF plays the subsample in the video's own playback time (30 fps of all frames)
    fps = 30.0 * len(frames) / max(recorder.frames, 1)
    return path, logger.log_video(frames, path, max(fps, 1.0), episode)


def _logged_frames(path: str, total: int) -> np.ndarray:
    """At most :data:`LOGGED_FRAMES` evenly spaced frames of the video, :data:`LOGGED_WIDTH`
    pixels wide, read back one at a time (the whole video would not fit in memory)."""
    import imageio.v2 as imageio
    from PIL import Image

    keep = set(np.linspace(0, max(total - 1, 0), min(total, LOGGED_FRAMES)).round().astype(int)
               .tolist())
    out = []
    reader = imageio.get_reader(path)
    try:
        for i, frame in enumerate(reader):
            if i in keep:
                im = Image.fromarray(np.asarray(frame))
                if im.width > LOGGED_WIDTH:
                    im = im.resize((LOGGED_WIDTH, max(2, math.ceil(im.height * LOGGED_WIDTH
                                                                    / im.width))))
                out.append(np.asarray(im.convert("RGB")))
    finally:
        reader.close()
    if not out:
        raise ValueError(f"{path}: the video has no frame")
    return np.stack(out)


def warn(message: str) -> None:
    """A note about the video on stderr (the training itself is not affected)."""
    print(f"eval video: {message}", file=sys.stderr)

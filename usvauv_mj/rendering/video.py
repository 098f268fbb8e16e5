"""Frames with an overlay, camera grids and episode videos (imageio-ffmpeg).

:func:`render_frame` is the function a wrapper calls for an RGB frame of a ``usv_auv``
environment (a Gymnasium ``render_mode="rgb_array"`` included): it renders through
``env.physics.render`` (:func:`usvauv_mj.rendering.visuals.render`) and adds the overlay.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "DEFAULT_FRAME_RATE_HZ",
    "MAX_FRAME_RATE_HZ",
    "GRID",
    "VideoConfig",
    "camera_choices",
    "check_camera",
    "gl_backend_problem",
    "overlay_lines",
    "render_frame",
    "VideoRecorder",
    "video_to_gif",
]

GRID = "grid"
"""Camera name of the 2 x 2 grid: overview, usv_track, auv0_track, auv0_fpv."""
_GRID_CAMERAS = ("overview", "usv_track", "auv0_track", "auv0_fpv")
_MAX_SIZE = (1920, 1080)  # the scene's offscreen buffer (usvauv_mj.scene.world)
DEFAULT_FRAME_RATE_HZ = 10.0
"""Video frames per simulated second by default: 10, so an 8 s wave spans 80 frames."""
MAX_FRAME_RATE_HZ = 100.0
"""At most one frame per physics step (0.01 s) in principle; in practice the autopilot's
rate (10 Hz) bounds it, since frames are taken at its ticks."""
_TIME_TOL_S = 1e-6


def camera_choices(n_auvs: int) -> list[str]:
    """The cameras of a scene with ``n_auvs`` AUVs, and ``grid``."""
    names = ["overview", "usv_track"]
    for k in range(n_auvs):
        names += [f"auv{k}_track", f"auv{k}_fpv"]
    return names + [GRID]


def check_camera(camera: str, n_auvs: int) -> str:
    """Returns ``camera`` if a scene with ``n_auvs`` AUVs has it.

    Raises:
        ValueError: naming the camera and the known ones.
    """
    known = camera_choices(n_auvs)
    if camera not in known:
        raise ValueError(f"camera {camera!r} is not in the scene (N = {n_auvs}); expected one "
                         f"of {', '.join(known)}")
    return camera


def gl_backend_problem() -> str | None:
    """Why offscreen rendering cannot work in this process, or None if it may.

    The package never sets ``MUJOCO_GL``; this reads it (dm_control picks its backend from it
    at import) and names the Debian packages of the two headless backends.
    """
    gl = os.environ.get("MUJOCO_GL")
    hint = ("set MUJOCO_GL=egl (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 "
            "libgl1-mesa-dri) or MUJOCO_GL=osmesa (apt-get install libosmesa6); with a display, "
            "MUJOCO_GL=glfw")
    if gl is not None and gl.lower() == "disable":
        return f"rendering is disabled (MUJOCO_GL=disable): {hint}"
    if gl is None and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        return f"no display and MUJOCO_GL is not set: {hint}"
    return None


@dataclass(frozen=True)
class VideoConfig:
    """An episode video."""

    path: str
    """Output file (``.mp4``); it must not exist yet."""
    camera: str = "overview"
    """A camera of the scene, or ``grid`` (overview, usv_track, auv0_track, auv0_fpv)."""
    fps: int = 30
    """Frames per second of the file (playback): with ``frame_rate_hz`` = 10 simulated
    frames a second, 30 fps plays 3x faster than the simulation."""
    width: int = 640
    """Frame width (pixels, even)."""
    height: int = 480
    """Frame height (pixels, even)."""
    overlay: bool = True
    """Draw time, SSN and each AUV's state on the frames."""
    frame_rate_hz: float = DEFAULT_FRAME_RATE_HZ
    """Frames per *simulated* second, rendered inside the control steps (after the autopilot
    ticks, :meth:`usvauv_mj.sim.Simulation.add_observer`), so that the 8 s waves, the USV's
    roll and heave are seen; it must divide the autopilot's rate (10 Hz: 1, 2, 5 or 10).
    1 = one frame per 1 s control step."""

    def __post_init__(self) -> None:
        if not isinstance(self.path, str) or not self.path.lower().endswith(".mp4"):
            raise ValueError(f"video path = {self.path!r}; expected a file name ending in .mp4")
        if isinstance(self.fps, bool) or not isinstance(self.fps, int) or not 1 <= self.fps <= 120:
            raise ValueError(f"fps = {self.fps!r}; expected an integer in 1..120")
        r = self.frame_rate_hz
        if (isinstance(r, bool) or not isinstance(r, int | float) or not math.isfinite(r)
                or not 0 < r <= MAX_FRAME_RATE_HZ):
            raise ValueError(f"frame_rate_hz = {r!r}; expected a number in (0, "
                             f"{MAX_FRAME_RATE_HZ:g}] frames per simulated second")
        for name, v, hi in (("width", self.width, _MAX_SIZE[0]),
                            ("height", self.height, _MAX_SIZE[1])):
            if (isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= hi or v % 2):
                raise ValueError(f"{name} = {v!r}; expected an even integer in 16..{hi} pixels")


def overlay_lines(env) -> tuple[str, str]:
    """The overlay's two columns: labels and values (time, SSN, each AUV's state)."""
    task, physics = env.task, env.physics
    t = float(physics.data.time)
    metrics = getattr(task, "metrics", None) or {}
    labels, values = ["time", "SSN"], [f"{t:7.1f} s", str(int(metrics.get("SSN", 0)))]
    net = getattr(task, "network", None)
    servicing = getattr(task, "servicing", None)
    uploads = getattr(task, "uploads", None)  # the upload protocol's state, if the task has it
    left = getattr(uploads, "left_s", getattr(task, "service_left_s", None))
    if net is not None and getattr(net, "target", None) is not None:
        pos = physics.auv_positions()
        for k, node in enumerate(np.asarray(net.target).tolist()):
            labels.append(f"AUV {k}")
            if node < 0:
                values.append("idle")
            elif servicing is not None and servicing[k]:
                values.append(f"uploading node {node}" + (
                    f", {float(left[k]):.0f} s left" if left is not None else ""))
            else:
                d = math.hypot(*(pos[k, :2] - net.xy[node]))
                values.append(f"travelling to node {node}, {d:.0f} m")
    return "\n".join(labels), "\n".join(values)


def _draw_text(img: np.ndarray, rows: list[tuple[str, str]], corner: str) -> np.ndarray:
    """Draws rows of (label, value) in a translucent box in a corner of ``img`` (PIL; its
    scalable default font, sized to the frame)."""
    from PIL import Image, ImageDraw, ImageFont

    h = img.shape[0]
    size = max(9, round(h / 30))
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        font = ImageFont.load_default()
    im = Image.fromarray(img).convert("RGBA")
    layer = Image.new("RGBA", im.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    pad, line = max(3, size // 3), round(size * 1.25)
    label_w = max((draw.textlength(a, font=font) for a, _ in rows), default=0)
    value_w = max((draw.textlength(b, font=font) for _, b in rows), default=0)
    gap = size if value_w else 0
    box_w, box_h = int(label_w + gap + value_w + 2 * pad), int(len(rows) * line + 2 * pad)
    x0 = 0 if "left" in corner else im.size[0] - box_w
    y0 = 0 if "top" in corner else im.size[1] - box_h
    draw.rectangle((x0, y0, x0 + box_w, y0 + box_h), fill=(0, 0, 0, 140))
    for i, (a, b) in enumerate(rows):
        y = y0 + pad + i * line
        draw.text((x0 + pad, y), a, font=font, fill=(190, 200, 210, 255))
        if b:
            draw.text((x0 + pad + label_w + gap, y), b, font=font, fill=(255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(im, layer).convert("RGB"))


def _one(env, camera: str, height: int, width: int, status: list | None, label: bool
         ) -> np.ndarray:
    img = np.asarray(env.physics.render(height, width, camera_id=camera))
    if status:
        img = _draw_text(img, status, "top left")
    if label:
        img = _draw_text(img, [(camera, "")], "bottom left")
    return img


def render_frame(env, camera: str = "overview", height: int = 480, width: int = 640,
                 overlay: bool = True) -> np.ndarray:
    """An RGB frame of a ``usv_auv`` environment: one camera, or the 2 x 2 ``grid``.

    This is the render entry point for wrappers (a Gymnasium ``render_mode="rgb_array"``
    returns ``render_frame(env)``): it goes through ``env.physics.render``, so the
    dm_control-style call and the wrapper draw the same scene.

    Args:
        env: a ``suite.load("usv_auv", ...)`` environment (after ``reset``).
        camera: a camera name (:func:`camera_choices`) or ``grid``.
        height, width: frame size (pixels); grid tiles are half of each.
        overlay: draw the time, SSN and the AUVs' states (and camera names on a grid).

    Returns:
        (height, width, 3) uint8.

    Raises:
        ValueError: an unknown camera or a bad size.
    """
    status = list(zip(*(c.split("\n") for c in overlay_lines(env)), strict=True)) \
        if overlay else None
    if camera != GRID:
        return _one(env, camera, height, width, status, False)
    if height % 2 or width % 2:
        raise ValueError(f"a grid needs an even size, got {width} x {height}")
    h, w = height // 2, width // 2
    tiles = [_one(env, cam, h, w, status if i == 0 else None, overlay)
             for i, cam in enumerate(_GRID_CAMERAS)]
    return np.concatenate([np.concatenate(tiles[:2], axis=1),
                           np.concatenate(tiles[2:], axis=1)], axis=0)


class VideoRecorder:
    """Writes an episode into an MP4 (H.264, imageio-ffmpeg) at ``config.frame_rate_hz``
    frames per simulated second.

    :meth:`record` (after the reset and after every step) takes the frame that is due at the
    current time; the frames that fall inside a control step are taken by an observer of the
    simulation (:meth:`usvauv_mj.sim.Simulation.add_observer`), called after every autopilot
    tick, which only reads: the episode is the same filmed or not. Frame k shows the state at
    simulated time t0 + k / frame_rate_hz (t0 the first :meth:`record`).

    The frames go to a temporary file beside the target; :meth:`close` moves the finished
    video into place through :class:`usvauv_mj.safeio.OutputGuard`, which records it as
    ``command``'s output and never replaces a file another command (or a person) made.

    Args:
        env: the environment to film.
        config: the video.
        command: the command the video belongs to (its ownership record).
        force: replace an existing file whoever made it.

    Raises:
        OutputExistsError: the file exists and is not ``command``'s (and no ``force``).
        ValueError: an unknown camera, a frame rate that does not divide the autopilot's, or
            imageio / imageio-ffmpeg missing (the ``video`` extra).
    """

    def __init__(self, env, config: VideoConfig, command: str = "run",
                 force: bool = False) -> None:
        from usvauv_mj.safeio import OutputGuard

        self.config = config
        self.env = env
        check_camera(config.camera, len(env.physics.auv_positions()))
        self._period_s = 1.0 / float(config.frame_rate_hz)
        self._sim = getattr(env.physics, "simulation", None)
        ap = getattr(self._sim, "autopilot", None)
        if ap is not None:
            ratio = float(ap.config.rate_hz) / float(config.frame_rate_hz)
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
                raise ValueError(
                    f"frame_rate_hz = {config.frame_rate_hz!r}; frames are taken at the "
                    f"autopilot's ticks ({ap.config.rate_hz:g} Hz): expected a rate that "
                    f"divides it (e.g. {_divisors(ap.config.rate_hz)})")
        elif config.frame_rate_hz != 1:
            raise ValueError(f"frame_rate_hz = {config.frame_rate_hz!r} needs the simulation's "
                             "autopilot ticks (a usv_auv environment); without them a frame "
                             "is taken per step: use frame_rate_hz = 1")
        self._next_s: float | None = None
        self._last_s = -math.inf
        self.path = Path(config.path)
        if self.path.is_dir():
            raise ValueError(f"video path {self.path} is a folder; expected a .mp4 file name")
        self._guard = OutputGuard(self.path.parent, command, force)
        self._guard.check([self.path.name])  # before any frame is rendered
        try:
            import imageio.v2 as imageio
            import imageio_ffmpeg  # noqa: F401 - the encoder imageio needs for MP4
        except ImportError as exc:  # pragma: no cover - the video extra
            raise ValueError(f"videos need imageio and imageio-ffmpeg ({exc}): pip install -e "
                             "'.[video]'") from None
        self._tmp = self.path.with_name(f".{self.path.stem}.part{self.path.suffix}")
        self._writer = imageio.get_writer(str(self._tmp), fps=config.fps, codec="libx264",
                                          quality=6, macro_block_size=2,
                                          ffmpeg_log_level="error",
                                          output_params=["-pix_fmt", "yuv420p"])
        self.frames = 0
        self._observer = None
        if self._sim is not None and config.frame_rate_hz != 1:
            self._observer = self._sim.add_observer(self._on_tick)

    def _take(self, t: float) -> None:
        c = self.config
        self._writer.append_data(render_frame(self.env, c.camera, c.height, c.width, c.overlay))
        self.frames += 1
        self._last_s = t
        while self._next_s <= t + _TIME_TOL_S:
            self._next_s += self._period_s

    def _on_tick(self, sim) -> None:
        if self._next_s is not None and self._writer is not None:
            t = float(sim.data.time)
            if t >= self._next_s - _TIME_TOL_S:
                self._take(t)

    def record(self) -> None:
        """Takes the frame due now (after a reset: the first frame of the episode; after a
        step, the step's last; the ones inside the step were taken at the ticks)."""
        t = float(self.env.physics.data.time)
        if self._next_s is None or t < self._last_s - _TIME_TOL_S:  # (re)started episode
            self._next_s = t
        if t >= self._next_s - _TIME_TOL_S:
            self._take(t)

    def close(self) -> None:
        """Finishes the file and moves it into place (also after an interrupted episode: the
        frames so far make a valid video)."""
        if self._observer is not None:
            self._sim.remove_observer(self._observer)
            self._observer = None
        if self._writer is None:
            return
        import shutil

        self._writer.close()
        self._writer = None
        try:
            with open(self._tmp, "rb") as src:
                self._guard.write_with(self.path.name, lambda f: shutil.copyfileobj(src, f))
        finally:
            self._tmp.unlink(missing_ok=True)


def check_tick_frame_rate(name: str, frame_rate_hz: float) -> None:
    """Refuses a frame rate that does not divide the autopilot's tick rate (frames are taken
    at its ticks, :class:`~usvauv_mj.control.autopilot.AutopilotConfig`).

    Raises:
        ValueError: naming ``name``, the value and the rates that divide the ticks.
    """
    from usvauv_mj.control.autopilot import AutopilotConfig

    tick_hz = float(AutopilotConfig().rate_hz)
    ratio = tick_hz / float(frame_rate_hz)
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
        raise ValueError(f"{name} = {frame_rate_hz!r}; frames are taken at the autopilot's "
                         f"ticks ({tick_hz:g} Hz): expected one of {_divisors(tick_hz)}")


def _divisors(rate_hz: float) -> str:
    """The frame rates that divide an autopilot rate, for an error message."""
    n = round(rate_hz)
    if abs(n - rate_hz) > 1e-9:
        return f"{rate_hz:g}"
    return ", ".join(str(d) for d in range(1, n + 1) if n % d == 0)


def video_to_gif(video: str | Path, gif: str | Path, every: int = 10, colors: int = 128,
                 frame_ms: int = 150) -> Path:
    """A small animated GIF of every ``every``-th frame of a video (adaptive palettes of
    ``colors`` colours, no dithering: what the docs show).

    Raises:
        OutputExistsError: ``gif`` exists and was not made by this function.
        ValueError: bad ``every`` or ``colors``.
    """
    import imageio.v3 as iio
    from PIL import Image

    from usvauv_mj.safeio import check_output_file

    out = check_output_file(gif, "video_to_gif")
    if not (isinstance(every, int) and every >= 1 and isinstance(colors, int)
            and 2 <= colors <= 256):
        raise ValueError(f"every = {every!r}, colors = {colors!r}; expected every >= 1 and "
                         "colors in 2..256")
    frames = [Image.fromarray(f).quantize(colors=colors, method=Image.Quantize.MEDIANCUT,
                                          dither=Image.Dither.NONE)
              for f in iio.imread(Path(video))[::every]]
    from usvauv_mj.safeio import OutputGuard

    return OutputGuard(out.parent, "video_to_gif").write_with(
        out.name, lambda f: frames[0].save(f, format="GIF", save_all=True,
                                           append_images=frames[1:], duration=frame_ms, loop=0,
                                           optimize=True))

"""``usvauv-mj render``: a still of an episode at a given simulated time."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ["StillConfig", "render_still"]


@dataclass(frozen=True)
class StillConfig:
    """A still: which episode, when, from where (validated)."""

    out: str
    """Output PNG; it must not exist."""
    camera: str = "overview"
    """A camera of the scene or ``grid``."""
    time_s: float = 0.0
    """Simulated time of the picture (s): a whole number of 1 s control steps."""
    size: tuple[int, int] = (640, 480)
    """Width, height (pixels, even)."""
    n_auvs: int = 2
    """Number of AUVs, 1..4."""
    sea: str = "extreme"
    """Sea preset."""
    planner: str = "fim"
    """USV planner."""
    policy: str = "auto"
    """Policy of the AUVs (as ``usvauv-mj run --policy``)."""
    seed: int = 0
    """Task seed."""
    overlay: bool = True
    """Draw time, SSN and the AUVs' states."""
    force: bool = False
    """Replace ``out`` even if another command (or a person) made it."""

    def __post_init__(self) -> None:
        from usvauv_mj.apps.runner import RunConfig
        from usvauv_mj.rendering.video import VideoConfig, check_camera
        from usvauv_mj.safeio import check_output_file
        from usvauv_mj.validate import validate_fields

        validate_fields(self)  # the types; time_s, size and the episode are checked below
        if not self.out.lower().endswith(".png"):
            raise ValueError(f"out = {self.out!r}; expected a file name ending in .png")
        t = self.time_s
        if not (isinstance(t, int | float) and math.isfinite(t) and t >= 0
                and abs(t - round(t)) < 1e-9):
            raise ValueError(f"time = {t!r}; expected a whole number of seconds >= 0 (the "
                             "control step is 1 s)")
        RunConfig(n_auvs=self.n_auvs, sea=self.sea, planner=self.planner, policy=self.policy,
                  seed=self.seed, steps=max(1, int(round(t))))  # validates the episode
        check_camera(self.camera, self.n_auvs)
        if len(self.size) != 2:
            raise ValueError(f"size = {self.size!r}; expected (width, height) in pixels")
        try:
            VideoConfig("x.mp4", self.camera, 10, *self.size)
        except ValueError as exc:
            raise ValueError(f"size: {exc}") from None
        check_output_file(self.out, "render", self.force)  # refused before any simulation


def render_still(cfg: StillConfig) -> Path:
    """Runs the episode of ``cfg`` to ``cfg.time_s`` and writes the picture.

    Returns:
        The PNG written.

    Raises:
        ValueError: a bad configuration, no GL backend, or an episode that ended earlier.
    """
    try:
        import imageio.v3 as iio
    except ImportError as exc:  # pragma: no cover - the video extra
        raise ValueError(f"stills need imageio ({exc}): pip install -e '.[video]'") from None

    from usvauv_mj import suite
    from usvauv_mj.apps.runner import planner_kwargs
    from usvauv_mj.policies.resolve import resolve_policy
    from usvauv_mj.rendering.video import gl_backend_problem, render_frame
    from usvauv_mj.rendering.visuals import record_tracks

    problem = gl_backend_problem()
    if problem:
        raise ValueError(f"render: {problem}")
    steps = int(round(cfg.time_s))
    policy, _ = resolve_policy(cfg.policy, cfg.n_auvs, cfg.seed,
                               notify=lambda line: print(f"usvauv-mj render: {line}",
                                                         file=sys.stderr))
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=cfg.n_auvs, sea=cfg.sea, usv_planner=cfg.planner, random=cfg.seed,
        episode_steps=max(steps, 1), planner_kwargs=planner_kwargs(cfg.planner)))
    if hasattr(policy, "reset"):
        policy.reset()
    ts = env.reset()
    record_tracks(env.physics)
    for _ in range(steps):
        if ts.last():
            raise ValueError(f"the episode ended at t = {env.physics.data.time:.0f} s before "
                             f"{cfg.time_s:g} s ({env.task.failure})")
        ts = env.step(policy(ts))
        record_tracks(env.physics)  # the overview draws the way there
    w, h = cfg.size
    try:
        img = render_frame(env, cfg.camera, h, w, cfg.overlay)
    except Exception as exc:  # noqa: BLE001 - a GL failure: one clear message
        raise ValueError(f"render: offscreen rendering failed ({type(exc).__name__}: {exc}); "
                         "headless, set MUJOCO_GL=egl (apt-get install libegl1 libegl-mesa0 "
                         "libgl1-mesa-dri) or MUJOCO_GL=osmesa (apt-get install libosmesa6)"
                         ) from None
    from usvauv_mj.safeio import OutputGuard

    out = Path(cfg.out)
    return OutputGuard(out.parent, "render", cfg.force).write_with(
        out.name, lambda f: iio.imwrite(f, img, extension=".png"))

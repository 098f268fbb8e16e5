"""The main job, ``usvauv-mj run``: episodes of the full system, logged, tabulated and drawn.

By default one episode of the full system: N = 2 AUVs in the ``extreme`` sea, the USV on the
FIM planner, the AUVs on the shipped actor for N (``--policy auto``: the ``greedy`` scripted
policy, said on stderr, for an N that no shipped actor serves). Everything goes to
``runs/<timestamp>/``:

==========================  ======================================================
``episode_000.mcap``        the MCAP log of episode 0 (:mod:`usvauv_mj.logging`)
``metrics.md``, ``.csv``    the task's episode metrics, one row per episode
``episode_000.mp4``         with ``--video``: the episode filmed, 10 frames per second
``trajectories.png`` ...    the figures of :mod:`usvauv_mj.apps.analysis`, from the logs
==========================  ======================================================

Episode ``e`` of a run with seed ``s`` uses seed ``s + e`` for the task (its ``RandomState``)
and for a random policy, in a fresh environment, so that every episode can be re-run alone.
"""

from __future__ import annotations

import datetime
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from usvauv_mj.domain import MAX_AUVS
from usvauv_mj.planning.fim import CRITERIA
from usvauv_mj.planning.planner import RUN_PLANNERS
from usvauv_mj.policies.resolve import POLICY_NAMES, Policy, resolve_policy
from usvauv_mj.validate import UNKNOWN, choice, integer_in, validate_fields

__all__ = [
    "MAX_EPISODES",
    "MAX_STEPS",
    "RunConfig",
    "RunInterrupted",
    "EpisodeResult",
    "RunResult",
    "RUN_PLANNERS",
    "planner_kwargs",
    "run_episode",
    "run",
]


MAX_STEPS = 1_000_000
"""Longest episode a run accepts (steps of 1 s: 11.6 simulated days, hours of compute; its
log ~2 GB). Larger numbers are typing errors, and beyond 2**64 they cannot even be logged."""
MAX_EPISODES = 10_000
"""Most episodes one run accepts (each has its own log)."""
RUN_ADVICE = ("choose another --video path (run never replaces a file it did not make: it "
              "has no --force; delete or move the file to replace it)")
"""What a refused output of ``run`` tells the user (``run`` has no ``--force``)."""


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C (SIGINT); :attr:`result` holds the finished episodes, whose
    metrics table was written, and the notes (the interrupted episode's log is readable but
    unfinished)."""

    def __init__(self, result: RunResult) -> None:
        super().__init__("interrupted")
        self.result = result


@dataclass(frozen=True)
class RunConfig:
    """A run of ``usvauv-mj run`` (validated)."""

    n_auvs: int = integer_in(1, MAX_AUVS, 2)
    """Number of AUVs, 1..4."""
    sea: str = "extreme"
    """Sea preset (``usvauv_mj.hydro.seas.SEA_PRESETS``)."""
    planner: str = choice("fim", RUN_PLANNERS)
    """USV planner, one of :data:`RUN_PLANNERS`."""
    criterion: str | None = choice(None, CRITERIA, message=UNKNOWN, expected=", ".join(CRITERIA))
    """The FIM planner's criterion (``aopt``, ``dopt`` or ``paper``: the paper's det J; None:
    the planner's default, aopt); a fixed planner reports it at its position."""
    nit: int | None = integer_in(1, 1000, None)
    """The FIM planner's differential-evolution generations (None: its default, 24)."""
    policy: str = "auto"
    """One of :data:`POLICY_NAMES`, or the path of an actor checkpoint."""
    episodes: int = integer_in(1, MAX_EPISODES, 1)
    """Episodes to run."""
    seed: int = integer_in(0, 2**32 - 1 - 10_000, 0)
    """Seed of episode 0 (episode e uses seed + e)."""
    steps: int = integer_in(1, MAX_STEPS, 1000)
    """Control steps (1 s each) per episode."""
    out_dir: str = "runs"
    """Parent folder: the run writes into ``out_dir/<YYYYmmdd-HHMMSS>/``."""
    physics_log: bool = False
    """Also log the vehicles at the autopilot rate (10 Hz)."""
    figures: bool = True
    """Draw the figures after the episodes."""
    progress: bool = True
    """Show a progress bar on stderr."""
    video: str | None = None
    """Film the episodes: an ``.mp4`` path for episode 0 (episode e > 0 adds ``_e<e>``), ``""``
    for ``<run folder>/episode_000.mp4``, None for no video. Never overwrites a file."""
    video_camera: str = "overview"
    """Camera of the video (``usvauv_mj.rendering.video.camera_choices``) or ``grid``."""
    video_fps: int = 30
    """Frames per second of the video file (playback)."""
    video_frame_rate_hz: float = 10.0
    """Video frames per simulated second, taken inside the control steps (1, 2, 5 or 10 with
    the 10 Hz autopilot; 1 = one per step): 10 shows the waves, the USV's roll and heave."""
    video_size: tuple[int, int] = (640, 480)
    """Video frame width, height (pixels, even)."""

    def __post_init__(self) -> None:
        validate_fields(self)  # the types, then each field's declared range
        from usvauv_mj.hydro.seas import SEA_PRESETS  # loaded on use, as the sea itself

        if self.sea not in SEA_PRESETS:
            raise ValueError(f"sea = {self.sea!r}; known presets: {', '.join(SEA_PRESETS)}")
        if self.nit is not None:
            if self.planner != "fim":
                raise ValueError(f"nit = {self.nit!r} is an option of the fim planner, not "
                                 f"of {self.planner!r}")
        if not isinstance(self.policy, str) or not self.policy:
            raise ValueError(f"policy = {self.policy!r}; expected one of "
                             f"{', '.join(POLICY_NAMES)} or a checkpoint path")
        if not isinstance(self.out_dir, str | os.PathLike) or not str(self.out_dir):
            raise ValueError(f"out_dir = {self.out_dir!r}; expected a folder path")
        if self.video is not None:
            from usvauv_mj.rendering.video import VideoConfig, camera_choices, check_tick_frame_rate

            if self.video and not self.video.lower().endswith(".mp4"):
                raise ValueError(f"video = {self.video!r}; expected a file name ending in .mp4 "
                                 "(or '' for the run folder's episode_000.mp4)")
            if self.video_camera not in camera_choices(self.n_auvs):
                raise ValueError(f"video_camera = {self.video_camera!r} is not in the scene "
                                 f"(N = {self.n_auvs}); expected one of "
                                 f"{', '.join(camera_choices(self.n_auvs))}")
            size = self.video_size
            if not (isinstance(size, tuple) and len(size) == 2):
                raise ValueError(f"video_size = {size!r}; expected (width, height) in pixels")
            for name, args in (("video_fps", dict(fps=self.video_fps)),
                               ("video_frame_rate_hz",
                                dict(frame_rate_hz=self.video_frame_rate_hz)),
                               ("video_size", dict(width=size[0], height=size[1]))):
                try:
                    VideoConfig("x.mp4", **args)
                except ValueError as exc:
                    raise ValueError(f"{name}: {exc}") from None
            check_tick_frame_rate("video_frame_rate_hz", self.video_frame_rate_hz)
            from usvauv_mj.safeio import check_output_file

            for path in self.video_paths(None):  # refused before anything is simulated
                check_output_file(path, "run", advice=RUN_ADVICE)

    def video_paths(self, run_dir: Path | None) -> list[Path]:
        """The video file of each episode (empty without a video; with the default name,
        only once the run folder is known)."""
        if self.video is None or (not self.video and run_dir is None):
            return []
        first = Path(self.video) if self.video else run_dir / "episode_000.mp4"
        if not self.video:
            return [run_dir / f"episode_{e:03d}.mp4" for e in range(self.episodes)]
        return [first] + [first.with_name(f"{first.stem}_e{e}{first.suffix}")
                          for e in range(1, self.episodes)]


@dataclass
class EpisodeResult:
    """One episode of a run."""

    episode: int
    seed: int
    steps: int
    metrics: dict
    failure: str | None
    log_path: Path | None
    wall_s: float


@dataclass
class RunResult:
    """A whole run."""

    run_dir: Path
    config: RunConfig
    policy: str
    episodes: list[EpisodeResult] = field(default_factory=list)
    table: str = ""
    """The Markdown table of ``metrics.md``."""
    terminal_table: str = ""
    """The table for the terminal: at most 80 columns, with the metrics' legend."""
    files: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0


# -- episodes -----------------------------------------------------------------------------------
def planner_kwargs(planner: str, criterion: str | None = None, nit: int | None = None) -> dict:
    """Options of the USV planner: ``criterion`` and ``nit`` for the FIM planner (None: its
    defaults); a fixed or learned planner also evaluates the FIM planner's criterion at the
    USV's position, so that the runs' criterion curves (Fig. 8) compare."""
    if planner.startswith("fixed") or planner.startswith("td3_"):
        from usvauv_mj.planning.planner import FimPlannerConfig

        return {"criterion": criterion or FimPlannerConfig().criterion}
    opts = {}
    if criterion is not None:
        opts["criterion"] = criterion
    if nit is not None:
        opts["nit"] = nit
    return opts


def _run_dir(parent: Path) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    for i in range(1000):
        d = parent / (stamp if i == 0 else f"{stamp}-{i}")
        try:
            d.mkdir(parents=True, exist_ok=False)
            return d
        except FileExistsError:
            continue
    raise FileExistsError(f"cannot create a run folder under {parent}")


def run_episode(env, policy: Policy, log_path: Path | None = None, metadata: dict | None = None,
                physics_log: bool = False, on_step: Callable[[int], None] | None = None,
                recorder=None) -> tuple[dict, str | None, int]:
    """Runs one episode of ``env`` under ``policy``, logging it to ``log_path`` if given.

    A crash or an interrupt ends the log through ``McapLogger.abort`` (readable, with an
    ``episode_aborted`` record) and is re-raised. A ``recorder``
    (:class:`usvauv_mj.rendering.video.VideoRecorder`) films the reset state and every step;
    without one nothing is rendered.

    Returns:
        (the task's episode metrics, its failure or None, the steps run).
    """
    from usvauv_mj.logging.mcap_log import LogConfig, McapLogger

    if hasattr(policy, "reset"):
        policy.reset()
    ts = env.reset()
    logger = None
    if log_path is not None:
        logger = McapLogger(log_path, env, metadata=metadata,
                            config=LogConfig(physics_rate=physics_log))
    steps = 0
    try:
        if logger is not None:
            logger.log_reset()
        if recorder is not None:
            recorder.record()
        while not ts.last():
            ts = env.step(policy(ts))
            steps += 1
            if logger is not None:
                logger.log_step()
            if recorder is not None:
                recorder.record()
            if on_step is not None:
                on_step(steps)
    except BaseException as exc:
        if logger is not None:
            logger.abort(f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__)
        if recorder is not None:
            recorder.close()
        raise
    if logger is not None:
        logger.close()
    if recorder is not None:
        recorder.close()
    task = env.task
    metrics = task.metrics if task.metrics is not None else task.episode_metrics()
    return metrics, task.failure, steps


def _video_recorder(env, cfg: RunConfig, path: Path):
    """A recorder for one episode, after a probe frame that turns a missing GL backend into
    a clear error before anything is simulated."""
    from usvauv_mj.rendering.video import VideoConfig, VideoRecorder

    try:  # before the reset: rendering draws nothing from the task's random state
        env.physics.render(16, 16, camera_id="overview")
    except Exception as exc:  # noqa: BLE001 - any GL failure is the same user error
        raise ValueError(f"--video: offscreen rendering failed ({type(exc).__name__}: {exc}); "
                         "headless, set MUJOCO_GL=egl (apt-get install libegl1 libegl-mesa0 "
                         "libgl1-mesa-dri) or MUJOCO_GL=osmesa (apt-get install libosmesa6)"
                         ) from None
    w, h = cfg.video_size
    return VideoRecorder(env, VideoConfig(str(path), cfg.video_camera, cfg.video_fps, w, h,
                                          frame_rate_hz=cfg.video_frame_rate_hz))


def run(config: RunConfig, stream=None) -> RunResult:
    """Runs ``config``: the episodes, their logs, the metrics table and the figures.

    Args:
        config: the run.
        stream: where to print progress notes (default stderr); the table is not printed
            here (see the CLI).

    Returns:
        The :class:`RunResult`.

    Raises:
        ValueError, FileNotFoundError: a bad policy (before anything is simulated).
    """
    from usvauv_mj.safeio import OutputGuard

    t_start = time.perf_counter()
    stream = stream or sys.stderr
    cfg = config
    # resolve the policy first: a bad checkpoint fails before any simulation or folder
    policy, description = _check_before_simulating(cfg, stream)
    run_dir = _run_dir(Path(cfg.out_dir))
    guard = OutputGuard(run_dir, "run", advice=RUN_ADVICE)
    result = RunResult(run_dir=run_dir, config=cfg, policy=description)
    bar = _progress_bar(cfg)
    interrupted = False
    try:
        for e in range(cfg.episodes):
            seed = cfg.seed + e
            if e:
                policy, description = resolve_policy(cfg.policy, cfg.n_auvs, seed)
            _play_run_episode(cfg, e, seed, policy, description, run_dir, result, bar)
    except KeyboardInterrupt:
        interrupted = True
        e = len(result.episodes)
        result.notes.append(
            f"interrupted during episode {e}: {run_dir / f'episode_{e:03d}.mcap'} is readable "
            f"but unfinished; the table holds the {e} finished episode(s)")
    finally:
        if bar is not None:
            bar.close()
    _tabulate(cfg, result, description, guard)
    if cfg.figures and not interrupted:
        _draw_figures(result, guard)
    result.files = [r.log_path for r in result.episodes] + result.files
    result.wall_s = time.perf_counter() - t_start
    if interrupted:
        raise RunInterrupted(result)
    return result


def _check_before_simulating(cfg: RunConfig, stream) -> tuple[Policy, str]:
    """The run's policy and its description, after the checks that must fail before any
    simulation or folder: the policy, the USV actor of a ``td3_*`` planner, a video's GL
    backend.

    Raises:
        ValueError, FileNotFoundError: a bad policy, a missing USV actor, no GL backend.
    """
    policy, description = resolve_policy(
        cfg.policy, cfg.n_auvs, cfg.seed,
        notify=lambda line: print(f"usvauv-mj run: {line}", file=stream))
    if cfg.planner.startswith("td3_"):  # a missing USV actor fails before any folder exists
        from usvauv_mj.planning.usv_agent import load_usv_actor

        load_usv_actor(None, cfg.planner)
    if cfg.video is not None:
        from usvauv_mj.rendering.video import gl_backend_problem

        problem = gl_backend_problem()
        if problem:
            raise ValueError(f"--video: {problem}")
    return policy, description


def _progress_bar(cfg: RunConfig):
    """The run's step progress bar on stderr, or None without ``cfg.progress``."""
    if not cfg.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=cfg.episodes * cfg.steps, file=sys.stderr, unit="step",
                mininterval=0.5, dynamic_ncols=True, leave=False)


def _episode_metadata(cfg: RunConfig, e: int, seed: int, description: str) -> dict:
    """The metadata of episode ``e``'s MCAP log: seeds, policy, the run's config, argv."""
    return {"seed": cfg.seed, "task_seed": seed, "episode": e,
            "policy": {"spec": cfg.policy, "name": description.split(" ")[0],
                       "description": description},
            "run_config": {k: getattr(cfg, k) for k in cfg.__dataclass_fields__},
            "argv": sys.argv}


def _play_run_episode(cfg: RunConfig, e: int, seed: int, policy: Policy, description: str,
                      run_dir: Path, result: RunResult, bar) -> None:
    """Episode ``e`` of the run on task seed ``seed``: logged (and filmed with ``--video``),
    its :class:`EpisodeResult` (and a note if it failed) added to ``result``."""
    from usvauv_mj import suite

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=cfg.n_auvs, sea=cfg.sea, usv_planner=cfg.planner, random=seed,
        episode_steps=cfg.steps,
        planner_kwargs=planner_kwargs(cfg.planner, cfg.criterion, cfg.nit)))
    log_path = run_dir / f"episode_{e:03d}.mcap"
    meta = _episode_metadata(cfg, e, seed, description)
    if bar is not None:
        bar.set_description(f"episode {e + 1}/{cfg.episodes}")
    done = 0

    def on_step(k: int, _bar=bar) -> None:
        nonlocal done
        if _bar is not None:
            _bar.update(k - done)
        done = k

    recorder = None
    if cfg.video is not None:
        recorder = _video_recorder(env, cfg, cfg.video_paths(run_dir)[e])
        result.files.append(recorder.path)
    t0 = time.perf_counter()
    metrics, failure, steps = run_episode(env, policy, log_path, meta,
                                          cfg.physics_log, on_step, recorder)
    if bar is not None and steps < cfg.steps:
        bar.update(cfg.steps - steps)  # an episode that ended early
    result.episodes.append(EpisodeResult(
        episode=e, seed=seed, steps=steps, metrics=metrics, failure=failure,
        log_path=log_path, wall_s=time.perf_counter() - t0))
    if failure:
        result.notes.append(f"episode {e} ended early after {steps} steps: {failure}")


def _tabulate(cfg: RunConfig, result: RunResult, description: str, guard) -> None:
    """The metrics table of the finished episodes: ``result.table``,
    ``result.terminal_table`` and, if any episode finished, ``metrics.md``/``metrics.csv``."""
    from usvauv_mj.apps import analysis

    rows = analysis.metrics_rows([
        {"log": r.log_path.name, "planner": cfg.planner, "policy": description.split(" ")[0],
         "sea": cfg.sea, "seed": r.seed, "N": cfg.n_auvs, "metrics": r.metrics,
         "status": f"failed: {r.failure}" if r.failure else "complete"}
        for r in result.episodes])
    result.table = analysis.format_metrics_table(rows)
    result.terminal_table = analysis.format_terminal_table(rows)
    if result.episodes:
        result.files += analysis.write_metrics(rows, result.run_dir, guard)


def _draw_figures(result: RunResult, guard) -> None:
    """The run's figures from its logs, into ``result.files``, with their notes and the logs'
    notes into ``result.notes``."""
    from usvauv_mj.apps import analysis
    from usvauv_mj.logging.reader import read_log

    logs = [read_log(r.log_path) for r in result.episodes]
    summaries = [analysis.summarize(lg) for lg in logs]
    for s in summaries:
        s.label = f"{s.planner} / seed {s.seed}" if len(summaries) > 1 else s.planner
    figs, notes = analysis.make_figures(logs, summaries, result.run_dir, guard)
    result.files += figs
    result.notes += notes
    for s in summaries:
        result.notes += [f"{s.path.name}: {n}" for n in s.notes]

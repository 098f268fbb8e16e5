"""The training log's optional backends from ``torchrl.record.loggers`` (``csv``, ``wandb``,
``mlflow``), beside ``train.csv`` (always) and TensorBoard (``logger.tensorboard``), and the
``--logger`` / ``--eval-video`` options that choose them.

Each backend is imported only when it is chosen; a chosen backend whose package is missing
is refused before the run starts, in one line naming the package and the extra to install.
Every backend gets the scalars TensorBoard gets, under the same tags, at the same step (the
episode), and the config as hyper-parameters.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
from pathlib import Path

__all__ = ["BACKENDS", "LOGGER_CHOICES", "check_logger_config", "check_backends_installed",
           "add_logging_options", "logging_overrides", "Backend", "open_backends"]

BACKENDS = ("csv", "wandb", "mlflow")
"""The ``logger.backends`` names: ``torchrl.record.loggers`` ``CSVLogger``, ``WandbLogger``,
``MLFlowLogger``."""
LOGGER_CHOICES = ("tensorboard", *BACKENDS, "none")
"""What ``--logger`` takes (``none``: ``train.csv`` only)."""
_PACKAGE = {"csv": "torchrl", "wandb": "wandb", "mlflow": "mlflow"}
"""The package each backend imports (the CSV logger needs torchrl alone)."""
_EXTRA = {"csv": "training", "wandb": "wandb", "mlflow": "mlflow"}
"""The extra of ``pyproject.toml`` that installs it."""
CSV_DIR = "csv"
"""The CSV backend's folder in the run (``csv/scalars/<tag>.csv``, ``csv/texts/``)."""
WANDB_DIR = "wandb"
"""W&B's own folder in the run."""
MLFLOW_DB = "mlflow.db"
"""The MLflow tracking database in the run (without ``MLFLOW_TRACKING_URI``)."""
MLFLOW_ARTIFACTS = "mlflow_artifacts"
"""The MLflow artifacts (the evaluation video) in the run (without ``MLFLOW_TRACKING_URI``)."""


def check_logger_config(lg, env) -> None:
    """Checks the logging fields of a ``LoggerConfig`` (``backends``, ``eval_video_*``) for
    the ``EnvConfig`` ``env``.

    Raises:
        ValueError, TypeError: the message names the field, its value and what was expected.
    """
    b = lg.backends
    if not isinstance(b, list) or not all(isinstance(x, str) for x in b):
        raise TypeError(f"logger.backends = {b!r}; expected a JSON list of names among "
                        f"{', '.join(BACKENDS)}")
    bad = [x for x in b if x not in BACKENDS]
    if bad:
        extra = (" (TensorBoard is logger.tensorboard; --logger sets both)"
                 if "tensorboard" in bad else "")
        raise ValueError(f"logger.backends = {b!r}; expected names among "
                         f"{', '.join(BACKENDS)}{extra}")
    if len(set(b)) != len(b):
        raise ValueError(f"logger.backends = {b!r}; expected each name once")
    from usvauv_mj.rendering.video import VideoConfig, check_camera, check_tick_frame_rate

    size = lg.eval_video_size
    if (not isinstance(size, list) or len(size) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in size)):
        raise ValueError(f"logger.eval_video_size = {size!r}; expected [width, height] in "
                         "pixels, e.g. [640, 480]")
    for name, kw in (("logger.eval_video_frame_rate_hz",
                      dict(frame_rate_hz=lg.eval_video_frame_rate_hz)),
                     ("logger.eval_video_size", dict(width=size[0], height=size[1]))):
        try:
            VideoConfig("eval_video.mp4", **kw)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    check_tick_frame_rate("logger.eval_video_frame_rate_hz", lg.eval_video_frame_rate_hz)
    if env.agent == "usv" and lg.eval_video_frame_rate_hz == 1:
        # one frame per control step: the USV's steps are its decisions, several seconds each
        raise ValueError("logger.eval_video_frame_rate_hz = 1 with env.agent = 'usv': one "
                         "frame per decision; expected 2, 5 or 10 frames per simulated second")
    if not isinstance(lg.eval_video_camera, str):
        raise TypeError(f"logger.eval_video_camera = {lg.eval_video_camera!r}; expected a "
                        "camera name")
    try:
        check_camera(lg.eval_video_camera, env.n_auvs)
    except ValueError as exc:
        raise ValueError(f"logger.eval_video_camera: {exc}") from None


def check_backends_installed(cfg) -> None:
    """Refuses a chosen backend whose package is not installed, before the run starts.

    Raises:
        ValueError: one line naming the backend, the package and the extra.
    """
    for name in cfg.logger.backends:
        package = _PACKAGE[name]
        if importlib.util.find_spec(package) is None:
            raise ValueError(f"--logger {name}: the {package} package is not installed: pip "
                             f"install 'usvauv_mj[{_EXTRA[name]}]' (or pip install {package})")


_DEFAULT_RATE = object()
"""``--eval-video`` without HZ (not a string: argparse would convert it with ``type``)."""


def add_logging_options(p) -> None:
    """``--logger`` and ``--eval-video`` on a training script's parser."""
    p.add_argument("--logger", nargs="+", metavar="NAME",
                   help="where the scalars go besides train.csv: tensorboard (the default), "
                        "csv, wandb, mlflow, several (--logger tensorboard csv) or none "
                        "(logger.tensorboard and logger.backends)")
    p.add_argument("--eval-video", nargs="?", type=float, const=_DEFAULT_RATE, default=None,
                   metavar="HZ",
                   help="at the end, film one evaluation episode of the final actor into "
                        "eval_video.mp4 and the loggers, HZ frames per simulated second (1, "
                        "2, 5 or 10; default 10); needs MUJOCO_GL=egl or osmesa without a "
                        "display (logger.eval_video*)")


def logging_overrides(args) -> dict:
    """The config keys that ``--logger`` and ``--eval-video`` set (``{}`` without them).

    Raises:
        ValueError: an unknown name, or ``none`` with another.
    """
    over = {}
    if args.logger is not None:
        names = [n for item in args.logger for n in item.split(",") if n]
        bad = [n for n in names if n not in LOGGER_CHOICES]
        if bad or not names:
            raise ValueError(f"--logger {' '.join(args.logger)}; expected one or more of "
                             f"{', '.join(LOGGER_CHOICES)}")
        if "none" in names and len(names) > 1:
            raise ValueError(f"--logger {' '.join(args.logger)}: none means train.csv only; "
                             "expected it alone")
        over["logger.tensorboard"] = "tensorboard" in names
        over["logger.backends"] = list(dict.fromkeys(n for n in names if n in BACKENDS))
    if args.eval_video is not None:
        over["logger.eval_video"] = True
        if args.eval_video is not _DEFAULT_RATE:  # HZ given (checked with the config)
            over["logger.eval_video_frame_rate_hz"] = float(args.eval_video)
    return over


class Backend:
    """One ``torchrl.record.loggers`` logger: scalars, hyper-parameters, the video.

    Args:
        name: ``csv``, ``wandb`` or ``mlflow``.
        run_dir: the run's folder.
        resume_episodes: the checkpoint's episode count on resume (None: a new run).
    """

    def __init__(self, name: str, run_dir: str, resume_episodes: int | None) -> None:
        self.name = name
        self.run_dir = run_dir
        self.where = ""  # what the run's last line says about it
        if name == "csv":
            from torchrl.record.loggers.csv import CSVLogger

            if resume_episodes is not None:
                _cut_csv_scalars(os.path.join(run_dir, CSV_DIR), resume_episodes)
            self.logger = CSVLogger(exp_name=CSV_DIR, log_dir=run_dir)
            self.where = f"CSV logger {os.path.join(run_dir, CSV_DIR)}/"
        elif name == "wandb":
            from torchrl.record.loggers.wandb import WandbLogger

            self.logger = WandbLogger(exp_name=os.path.basename(os.path.abspath(run_dir)),
                                      save_dir=run_dir,
                                      project=os.environ.get("WANDB_PROJECT", "usvauv-mj"),
                                      log_env_packages=False)
            url = getattr(self.logger.experiment, "url", None)
            self.where = f"W&B {url or os.path.join(run_dir, WANDB_DIR)}"
        elif name == "mlflow":
            from torchrl.record.loggers.mlflow import MLFlowLogger

            uri = os.environ.get("MLFLOW_TRACKING_URI")
            kw = {}
            if not uri:
                uri = f"sqlite:///{os.path.abspath(os.path.join(run_dir, MLFLOW_DB))}"
                kw["artifact_location"] = Path(run_dir, MLFLOW_ARTIFACTS).resolve().as_uri()
            self.logger = MLFlowLogger(exp_name="usvauv-mj", tracking_uri=uri, **kw)
            self.where = f"MLflow {uri}"
        else:  # the config's check keeps this out
            raise ValueError(f"logging backend {name!r}; expected one of {', '.join(BACKENDS)}")

    def log_scalars(self, scalars: dict[str, float], step: int) -> None:
        """One episode's scalars, in one call (W&B and MLflow: one request)."""
        self.logger.log_metrics({k: float(v) for k, v in scalars.items()}, step=step)

    def log_hparams(self, flat: dict) -> None:
        """The config (flattened keys; lists and dicts as JSON text)."""
        hp = {k: v if isinstance(v, bool | int | float | str) else json.dumps(v)
              for k, v in flat.items()}
        if self.name == "mlflow":  # MLFlowLogger.log_hparams needs omegaconf
            import mlflow

            mlflow.set_experiment(experiment_id=self.logger.id)
            mlflow.log_params(hp)
        else:
            self.logger.log_hparams(hp)

    def log_video(self, tag: str, frames, mp4_path: str, fps: int, step: int) -> str | None:
        """The evaluation video: W&B gets ``frames`` ((T, H, W, 3) uint8), MLflow the MP4 as
        an artifact, the CSV backend nothing (the MP4 is in the run folder). Returns what it
        logged, or None."""
        if self.name == "wandb":
            import torch

            video = torch.as_tensor(frames).permute(0, 3, 1, 2)[None]  # (1, T, C, H, W)
            self.logger.log_video(tag, video, step=step, fps=fps)
            return f"{tag} in W&B"
        if self.name == "mlflow":
            import mlflow

            mlflow.set_experiment(experiment_id=self.logger.id)
            mlflow.log_artifact(mp4_path, "videos")
            return f"videos/{os.path.basename(mp4_path)} in MLflow"
        return None

    def close(self) -> None:
        if self.name == "csv":  # CSVExperiment keeps its files open until collected
            for f in getattr(self.logger.experiment, "files", {}).values():
                f.close()
            return
        self.logger.close()  # W&B: finishes the run
        if self.name == "mlflow":  # MLFlowLogger leaves its run active
            import mlflow

            mlflow.end_run()


def open_backends(cfg, resume_episodes: int | None) -> list[Backend]:
    """The chosen backends, opened (closes the ones opened if a later one fails)."""
    out = []
    try:
        for name in cfg.logger.backends:
            out.append(Backend(name, cfg.logger.output_dir, resume_episodes))
    except BaseException:
        for b in out:
            b.close()
        raise
    return out


def _cut_csv_scalars(root: str, episodes: int) -> None:
    """On resume, drops the CSV backend's rows after the checkpoint's episode (the logger
    appends), so that no step is written twice."""
    scalars = os.path.join(root, "scalars")
    if not os.path.isdir(scalars):
        return
    from usvauv_mj.safeio import atomic_write_text

    for folder, _dirs, files in os.walk(scalars):
        for f in files:
            if not f.endswith(".csv"):
                continue
            path = os.path.join(folder, f)
            with open(path, newline="") as fh:
                lines = [ln for ln in fh.readlines() if ln.endswith("\n")]  # no torn line
            keep = []
            for ln in lines:
                row = next(csv.reader([ln]), [])
                try:
                    if int(row[0]) <= episodes:
                        keep.append(ln)
                except (ValueError, IndexError):
                    continue
            if len(keep) != len(lines):
                atomic_write_text(path, "".join(keep))

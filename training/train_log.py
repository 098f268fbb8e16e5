"""The training log: one CSV row per episode, mirrored to TensorBoard (scalars, and the
config as hparams and as text). Named ``train_log`` so as not to shadow the stdlib
``logging``."""

from __future__ import annotations

import json
import math
import os

from .config import Config

__all__ = ["CSV_FIELDS", "Logger", "make_logger", "json_safe"]


CSV_FIELDS = ["episode", "frames", "updates", "wall_s", "return", "ARPT", "SDR_Mbps", "EC_W",
              "SSN", "trajectory_length_m", "collisions", "border_violations",
              "positioning_error_m", "steps", "terminated", "sigma", "critic_loss",
              "actor_loss", "q_mean", "alpha", "env_steps_per_s", "updates_per_s",
              "val_ARPT", "val_SDR_Mbps", "val_EC_W", "val_SSN", "converged",
              "val_usv_reward"]


class Logger:
    """Appends one CSV row per episode and mirrors the numbers to TensorBoard. On resume the
    CSV is cut back to the checkpoint's episode count, so no row is duplicated, and keeps its
    own columns (a run started before a column was added goes on without it, rather than
    writing rows longer than its header).

    ``train.csv`` is append-safe: the header is written atomically (temporary file, fsync,
    rename), each row is one ``write`` of a whole line to a file opened ``O_APPEND``, then
    fsync-ed, so a reader sees whole rows and a crash can leave at most one torn last line,
    which a resume drops (it keeps only whole lines, up to the checkpoint's episode)."""

    def __init__(self, cfg: Config, resume_episodes: int | None) -> None:
        from usvauv_mj.safeio import atomic_write_text

        d = cfg.logger.output_dir
        os.makedirs(d, exist_ok=True)
        self.path = os.path.join(d, "train.csv")
        self.fields = list(CSV_FIELDS)
        if resume_episodes is not None and os.path.exists(self.path):
            with open(self.path) as f:
                lines = [ln for ln in f.readlines() if ln.endswith("\n")]  # no torn line
            if lines and lines[0].strip():
                self.fields = lines[0].strip().split(",")
            atomic_write_text(self.path, "".join(lines[: 1 + resume_episodes]))
        elif resume_episodes is None or not os.path.exists(self.path):
            atomic_write_text(self.path, ",".join(CSV_FIELDS) + "\n")
        self.tb = None
        if cfg.logger.tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                # on resume, drop the events logged after the checkpoint
                purge = None if resume_episodes is None else resume_episodes + 1
                self.tb = SummaryWriter(os.path.join(d, "tb"), purge_step=purge)
            except ImportError:  # pragma: no cover - tensorboard missing
                self.tb = None
        if self.tb is not None and resume_episodes is None:
            self._log_hparams(cfg)

    def _log_hparams(self, cfg: Config) -> None:
        """The run's config as TensorBoard hparams (the HPARAMS tab), beside its scalars:
        every config key, flattened (``optim.tau``); lists and dicts as JSON text."""
        from torch.utils.tensorboard.summary import hparams

        hp = {}
        for key, value in _flatten(cfg.to_dict()).items():
            hp[key] = value if isinstance(value, bool | int | float | str) else json.dumps(value)
        metrics = {f"train/{k}": 0.0 for k in ("return", "ARPT", "SDR_Mbps", "EC_W", "SSN",
                                               "val_ARPT")}
        writer = self.tb._get_file_writer()
        for summary in hparams(hp, metrics):
            writer.add_summary(summary)
        self.tb.add_text("config", "```\n" + json.dumps(cfg.to_dict(), indent=2) + "\n```", 0)

    def log(self, row: dict) -> None:
        def fmt(v):
            if v is None:
                return ""
            if isinstance(v, list | tuple):
                return '"' + " ".join(f"{x:.1f}" for x in v) + '"'
            if isinstance(v, float):
                return f"{v:.6g}"
            return str(v)

        line = (",".join(fmt(row.get(k)) for k in self.fields) + "\n").encode("utf-8")
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:  # one write of the whole row (a short write is retried from where it stopped)
            view = memoryview(line)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        if self.tb is not None:
            step = int(row["episode"])
            for k, v in row.items():
                if isinstance(v, int | float) and not isinstance(v, bool) and v is not None \
                        and k != "episode" and math.isfinite(float(v)):
                    self.tb.add_scalar(f"train/{k}", v, step)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def json_safe(value):
    """``value`` with every non-finite float (no validation yet: a best score of -inf; a NaN
    loss) as ``None`` and tensors / NumPy scalars as floats, so that ``json.dumps`` writes
    valid JSON (which has no ``Infinity`` or ``NaN``)."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if value is None or isinstance(value, bool | int | str):
        return value
    try:
        f = float(value)
    except (TypeError, ValueError):
        return str(value)
    return f if math.isfinite(f) else None


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and k not in ("task", "reward"):  # those two stay JSON objects
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def make_logger(cfg: Config, resume_episodes: int | None = None) -> Logger:
    return Logger(cfg, resume_episodes)

"""The training log: one CSV row per episode, mirrored to TensorBoard (scalars, and the
config as hparams and as text) and to the optional ``torchrl.record.loggers`` backends
(:mod:`.log_backends`). Named ``train_log`` so as not to shadow the stdlib ``logging``.

Per episode, besides the metrics and losses (``train/<key>``): each agent's return
(``return/<agent>``; CSV ``agent_returns``) and each term of the task's reward summed over
the episode (:data:`usvauv_mj.suite.reward.REWARD_TERMS`), the mean over the agents
(``reward/<term>``; CSV ``reward_<term>``: they add up to ``return``) and per agent
(``reward_<agent>/<term>``). With ``env.agent = usv`` the learner's reward is the USV's, so
the AUVs' terms are not logged.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from usvauv_mj.suite.reward import REWARD_TERMS

from .config import Config, n_agents

__all__ = ["CSV_FIELDS", "Logger", "make_logger", "json_safe", "agent_names", "outputs_line"]


CSV_FIELDS = ["episode", "frames", "updates", "wall_s", "return", "ARPT", "SDR_Mbps", "EC_W",
              "SSN", "trajectory_length_m", "collisions", "border_violations",
              "positioning_error_m", "steps", "terminated", "sigma", "critic_loss",
              "actor_loss", "q_mean", "alpha", "env_steps_per_s", "updates_per_s",
              "val_ARPT", "val_SDR_Mbps", "val_EC_W", "val_SSN", "converged",
              "val_usv_reward", "agent_returns", *(f"reward_{t}" for t in REWARD_TERMS)]


class Logger:
    """Appends one CSV row per episode and mirrors the numbers to TensorBoard and the
    backends of ``logger.backends`` (opened first, closed by :meth:`close`). On resume the
    CSV is cut back to the checkpoint's episode count, so no row is duplicated, and keeps its
    own columns (a run started before a column was added goes on without it, rather than
    writing rows longer than its header).

    ``train.csv`` is append-safe: the header is written atomically (temporary file, fsync,
    rename), each row is one ``write`` of a whole line to a file opened ``O_APPEND``, then
    fsync-ed, so a reader sees whole rows and a crash can leave at most one torn last line,
    which a resume drops (it keeps only whole lines, up to the checkpoint's episode)."""

    def __init__(self, cfg: Config, resume_episodes: int | None) -> None:
        from usvauv_mj.safeio import atomic_write_text

        from .log_backends import open_backends

        d = cfg.logger.output_dir
        os.makedirs(d, exist_ok=True)
        # first: a backend that cannot start (a W&B login) fails before anything is written
        self.backends = open_backends(cfg, resume_episodes)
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
        self.agents = agent_names(cfg)
        self.auv_terms = cfg.env.agent != "usv"  # the learner's reward is the task's
        self._returns = np.zeros(len(self.agents))
        self.tb = None
        if cfg.logger.tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                # on resume, drop the events logged after the checkpoint
                purge = None if resume_episodes is None else resume_episodes + 1
                self.tb = SummaryWriter(os.path.join(d, "tb"), purge_step=purge)
            except ImportError:  # pragma: no cover - tensorboard missing
                self.tb = None
        self.tb_dir = os.path.join(d, "tb") if self.tb is not None else None
        if resume_episodes is None:
            if self.tb is not None:
                self._log_hparams(cfg)
            flat = _flatten(cfg.to_dict())
            for b in self.backends:
                b.log_hparams(flat)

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

    def add_rewards(self, rewards) -> None:
        """The rewards (T, N) of a collected chunk, added to the current episode's per-agent
        returns (a chunk never crosses an episode end: the episode :meth:`log` logs next
        is the one they belong to)."""
        self._returns += np.asarray(rewards, dtype=np.float64).sum(axis=0)

    def _episode_fields(self, row: dict) -> tuple[dict, dict]:
        """The CSV fields and the scalars (tag -> value) of the per-agent returns and of the
        reward terms (``row["reward_terms"]``: term -> the episode's sum per AUV)."""
        returns, self._returns = self._returns, np.zeros_like(self._returns)
        fields = {"agent_returns": returns.tolist()}
        scalars = {f"return/{a}": float(r) for a, r in zip(self.agents, returns, strict=True)}
        terms = row.get("reward_terms") if self.auv_terms else None
        if isinstance(terms, dict):
            for t in REWARD_TERMS:
                per_agent = np.asarray(terms.get(t, ()), dtype=np.float64)
                if per_agent.shape != (len(self.agents),):
                    continue
                fields[f"reward_{t}"] = scalars[f"reward/{t}"] = float(per_agent.mean())
                for a, v in zip(self.agents, per_agent, strict=True):
                    scalars[f"reward_{a}/{t}"] = float(v)
        return fields, scalars

    def log(self, row: dict) -> None:
        """One episode: a CSV row, and the numbers to TensorBoard and the backends (step: the
        episode)."""
        fields, extra = self._episode_fields(row)
        row = {**{k: v for k, v in row.items() if k != "reward_terms"}, **fields}

        def fmt(k, v):
            if v is None:
                return ""
            if isinstance(v, list | tuple):  # lengths and errors in m to 0.1 m
                f = ".6g" if k == "agent_returns" else ".1f"
                return '"' + " ".join(f"{x:{f}}" for x in v) + '"'
            if isinstance(v, float):
                return f"{v:.6g}"
            return str(v)

        line = (",".join(fmt(k, row.get(k)) for k in self.fields) + "\n").encode("utf-8")
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:  # one write of the whole row (a short write is retried from where it stopped)
            view = memoryview(line)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        if self.tb is None and not self.backends:
            return
        step = int(row["episode"])
        scalars = {f"train/{k}": v for k, v in row.items()
                   if isinstance(v, int | float) and not isinstance(v, bool)
                   and k != "episode" and not k.startswith("reward_")
                   and math.isfinite(float(v))}
        scalars.update((k, v) for k, v in extra.items() if math.isfinite(v))
        if self.tb is not None:
            for tag, v in scalars.items():
                self.tb.add_scalar(tag, v, step)
        for b in self.backends:
            b.log_scalars(scalars, step)

    def log_video(self, frames: np.ndarray, mp4_path: str, fps: float, step: int) -> list[str]:
        """The evaluation video (frames (T, H, W, 3) uint8, a subsample of the MP4's): an
        animated GIF in TensorBoard (``eval/video``, the IMAGES tab: what
        ``SummaryWriter.add_video`` writes, without needing moviepy) and into the backends
        that take video. Returns where it went (a backend that fails is said on stderr)."""
        import sys

        where = []
        if self.tb is not None:
            self.tb._get_file_writer().add_summary(_gif_summary("eval/video", frames, fps), step)
            self.tb.flush()
            where.append(f"eval/video in {self.tb_dir}")
        for b in self.backends:
            try:
                got = b.log_video("eval/video", frames, mp4_path, round(fps), step)
            except Exception as exc:  # noqa: BLE001 - the video file is written already
                print(f"eval video: not logged to {b.name} ({type(exc).__name__}: {exc})",
                      file=sys.stderr)
                continue
            if got:
                where.append(got)
        return where

    def outputs(self) -> list[str]:
        """Where the loggers write (for the run's last line)."""
        out = [f"TensorBoard {self.tb_dir}/"] if self.tb is not None else []
        return out + [b.where for b in self.backends]

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()
        for b in self.backends:
            b.close()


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


def outputs_line(cfg: Config, logger: Logger, video: list[str]) -> str:
    """The training's last line: where its outputs went (the run folder and its files, the
    loggers, the video; ``video``: its path and where else it went, or ``[]``)."""
    d = cfg.logger.output_dir
    files = [f for f in ("config.json", "train.csv", "summary.json", "actor.npz",
                         "best_actor.npz", os.path.join("checkpoints", "last.pt"),
                         os.path.join("checkpoints", "best.pt"))
             if os.path.isfile(os.path.join(d, f))]
    parts = [f"wrote {d.rstrip(os.sep)}{os.sep}: {', '.join(files)}", *logger.outputs()]
    if video:
        parts.append(f"video {video[0]}" + (f" ({', '.join(video[1:])})" if video[1:] else ""))
    return "; ".join(parts)


def agent_names(cfg: Config) -> list[str]:
    """The learners' agents as the logs name them: ``auv0``, ``auv1``, ... (PettingZoo's
    names), or ``usv``."""
    return ["usv"] if cfg.env.agent == "usv" else [f"auv{k}" for k in range(n_agents(cfg))]


def _gif_summary(tag: str, frames: np.ndarray, fps: float):
    """A TensorBoard image summary holding ``frames`` as an animated GIF (PIL)."""
    import io

    from PIL import Image
    from tensorboard.compat.proto.summary_pb2 import Summary

    frames = np.asarray(frames, dtype=np.uint8)
    # one palette for all frames, from a few of them (per-frame palettes: 10x slower, larger)
    sample = frames[np.linspace(0, len(frames) - 1, min(8, len(frames))).astype(int)]
    palette = Image.fromarray(np.concatenate(sample, axis=0)).quantize(
        colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE)
              for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                   duration=max(20, round(1000 / fps)), loop=0)
    t, h, w, c = frames.shape
    image = Summary.Image(height=h, width=w, colorspace=c, encoded_image_string=buf.getvalue())
    return Summary(value=[Summary.Value(tag=tag, image=image)])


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

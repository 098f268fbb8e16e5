"""``make_*`` factories shared by ``td3.py``, ``ddpg.py`` and ``sac.py`` (TorchRL sota layout).

Everything here is built from the typed config (:class:`Config`), converted once from the JSON
file and the command line at the edge (:func:`make_config`).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import multiprocessing as mp
import os
import random
import sys
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from usvauv_mj.td3_policy import ActorPolicy, NumpyActor, save_actor
from usvauv_mj.wrappers.common import reseed

__all__ = [
    "Config", "ModuleCheckpoint", "make_config", "make_env", "make_dm_env", "make_actor",
    "make_critic",
    "make_optimizer", "make_replay_buffer", "make_collector", "make_logger",
    "make_validator", "make_checkpointer", "make_convergence_monitor", "make_exploration",
    "EnsembleMLP", "ReplayBuffer", "export_actor", "numpy_actor",
]

GREEDY_TARGET_FRAME_ACTION = (0.96, 0.0)
"""The greedy policy in the target frame at 98 % of V_max (0.96 = tanh(1.95): a saturated
1.0 would leave no gradient for the speed), the start of a greedy-initialised actor and
the prior of ``optim.prior = greedy``."""

CONFIG_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "config")


# --------------------------------------------------------------------------------------------
# config (grouped by concern; defaults = paper Table II and SPEC §2)
# --------------------------------------------------------------------------------------------
@dataclass
class EnvConfig:
    n_auvs: int = 2
    """Number of AUVs (agents), 1..4."""
    sea: str = "extreme"
    """Sea preset: ``ideal`` or ``extreme`` (``usvauv_mj.hydro.seas``)."""
    usv_planner: str = "fim"
    """USV planner: ``fim``, ``fixed_origin``, ``fixed_center``."""
    episode_steps: int = 1000
    """Steps (1 s each) per episode (SPEC §2)."""
    reward_scale: float = 1.0
    """Rewards are multiplied by this in the learner only (logs show the raw reward). The raw
    per-step reward is O(1) (progress <= 0.48, energy 0.02..0.3 per AUV, overflow 0..-1.5),
    with rare penalties (collision down to -72 per step, failure -100), so Q ~ r/(1-γ) is
    O(10): no scaling needed (0.1 left the differences between actions, ~0.03 per step,
    below the critic's resolution: measured, the learner idled)."""
    task: dict = field(default_factory=dict)
    """Other ``TaskConfig`` fields, e.g. ``{"min_speed_m_s": 0.2}``."""
    reward: dict = field(default_factory=dict)
    """Overrides of ``usvauv_mj.suite.usv_auv.RewardWeights`` (e.g. ``{"energy": 1e-4}``;
    ``{"approach": "distance", "energy": 0.085}`` is eq. 24 literally)."""
    observation: str = "state"
    """What each agent sees: ``state`` (eq. 21 + navigation, width grows with N: the paper)
    or ``team`` (own part + the 3 nearest team-mates with a mask, the same width for every N;
    ``usvauv_mj.suite.observations``)."""
    action_frame: str = "absolute"
    """Heading action: ``absolute`` (eq. 22: the paper) or ``target`` (relative to the
    bearing of the AUV's target, so that [1, 0] is the greedy policy)."""


@dataclass
class CollectorConfig:
    total_episodes: int = 450
    """Training episodes (paper Table II)."""
    total_frames: int = 0
    """If > 0, stop after this many environment steps instead (tiny budgets)."""
    init_random_frames: int = 1280
    """Transitions collected before learning starts (SPEC §2)."""
    frames_per_batch: int = 50
    """Steps collected per round trip with the collector (never across an episode end)."""
    async_collection: bool = True
    """Step the environment in a second process while this one learns (2 cores). The data
    of a chunk are collected with the actor of ≤ 2 chunks earlier; False: in-process, the
    exact paper interleaving when ``frames_per_batch`` = 1."""
    seed: int = 0
    """Seed of the training environment, the exploration noise and the networks."""


@dataclass
class ReplayBufferConfig:
    size: int = 20_000
    """Replay capacity (paper Table II: 2e4)."""
    batch_size: int = 64
    """Minibatch size (paper Table II)."""


@dataclass
class NetworkConfig:
    actor_hidden: list = field(default_factory=lambda: [128, 128, 128])
    """Actor hidden layers (paper §IV.A: 3 × 128 ReLU, tanh output)."""
    critic_hidden: list = field(default_factory=lambda: [128, 128])
    """Critic hidden layers (paper §IV.A: twin 2 × 128 ReLU)."""
    shared: bool = False
    """One actor and one pair of critics for all AUVs, trained on every AUV's transitions
    (N times the data per update); False: the paper's independent learners."""
    actor_init: str = "default"
    """``default`` (nn.Linear's) or ``greedy``: the actor's last layer starts at zero weights
    and a bias of [atanh(0.96), 0], so with ``env.action_frame = target`` the untrained actor
    is the greedy policy at 98 % speed (a residual on the greedy script)."""


@dataclass
class OptimConfig:
    actor_lr: float = 1e-3
    """Actor learning rate (paper Table II)."""
    critic_lr: float = 1e-3
    """Critic learning rate (paper Table II)."""
    alpha_lr: float = 1e-3
    """SAC temperature learning rate."""
    gamma: float = 0.97
    """Discount factor (paper Table II)."""
    tau: float = 1e-3
    """Soft target update rate (paper Table II)."""
    policy_delay: int = 2
    """Critic updates per actor/target update (TD3; DDPG/SAC use 1)."""
    target_noise_std: float = 0.1
    """Target policy smoothing noise N(0, 0.1) (paper Table II)."""
    target_noise_clip: float = 1.0
    """... clipped to ±1 (paper Table II)."""
    actor_warmup_updates: int = 0
    """Critic updates before the first actor update: the critic first learns the value of
    the initial (e.g. greedy-initialised) actor instead of steering it with random Q."""
    prior: str = "none"
    """``none`` or ``greedy``: add TD3+BC's behaviour term (Fujimoto & Gu 2021) toward the
    greedy action of the target frame, [0.96, 0], to the actor loss:
    ``-prior_alpha Q / mean|Q| + mean (pi - a_greedy)^2``; the actor leaves greedy only
    where the critic's gain outweighs the distance (a residual on the script)."""
    prior_alpha: float = 2.5
    """TD3+BC's alpha: the weight of the normalised Q against the prior term."""
    utd_ratio: float = 1.0
    """Gradient updates per environment step once learning has started."""
    fused_adam: bool = True
    """``Adam(fused=True)`` (+35 % here, SPEC §6)."""
    num_threads: int = 1
    """torch threads of the learner (a second one gains nothing here, SPEC §6)."""


@dataclass
class ExplorationConfig:
    sigma_init: float = 0.8
    """Gaussian exploration std at the start (SPEC §2)."""
    sigma_decay: float = 0.99998
    """Multiplied into sigma at every update (SPEC §2)."""
    sigma_min: float = 0.1
    """Floor of sigma (SPEC §2)."""


@dataclass
class LoggerConfig:
    output_dir: str = "runs/td3"
    """Run directory: config, CSV, TensorBoard, checkpoints, exported actor."""
    checkpoint_every_episodes: int = 10
    """Episodes between two resumable checkpoints (``last.pt``)."""
    validation_every_episodes: int = 25
    """Episodes between two deterministic validation rounds (0: never)."""
    validation_episodes: int = 2
    """Episodes per validation round (held-out seeds)."""
    validation_seed: int = 100_000
    """First held-out seed of validation (evaluation uses 200 000+)."""
    validation_metric: str = "ARPT"
    """Validation metric that selects ``best.pt`` (higher is better)."""
    convergence_window: int = 25
    """Moving-average window of the convergence test (paper §IV.D)."""
    convergence_slope: float = 0.2
    """|slope| (per episode) below which a moving average counts as flat (paper §IV.D)."""
    convergence_patience: int = 50
    """Consecutive flat episodes that declare convergence (paper §IV.D)."""
    stop_on_convergence: bool = False
    """End training at convergence (False: run the whole budget, as the paper reports)."""
    tensorboard: bool = True
    """Write TensorBoard scalars beside the CSV."""
    progress_bar: bool = True
    """tqdm progress bar."""


@dataclass
class Config:
    algorithm: str = "td3"
    """``td3``, ``ddpg`` or ``sac``."""
    env: EnvConfig = field(default_factory=EnvConfig)
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    replay_buffer: ReplayBufferConfig = field(default_factory=ReplayBufferConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Checks every field's type and range (called after each change of the config).

        Raises:
            ValueError, TypeError: the message names the field (``section.name``), its value
                and what was expected.
        """
        from usvauv_mj.hydro.seas import SEA_PRESETS
        from usvauv_mj.runner import RUN_PLANNERS
        from usvauv_mj.safeio import bounded_int, finite_number

        if self.algorithm not in ("td3", "ddpg", "sac"):
            raise ValueError(f"algorithm = {self.algorithm!r}; expected td3, ddpg or sac")
        for name, section in (("env", EnvConfig), ("collector", CollectorConfig),
                              ("replay_buffer", ReplayBufferConfig),
                              ("network", NetworkConfig), ("optim", OptimConfig),
                              ("exploration", ExplorationConfig), ("logger", LoggerConfig)):
            if not isinstance(getattr(self, name), section):
                raise TypeError(f"{name} = {getattr(self, name)!r}; expected a "
                                f"{section.__name__} (a JSON object in the config file)")
        e, c, r, n, o, x, lg = (self.env, self.collector, self.replay_buffer, self.network,
                                self.optim, self.exploration, self.logger)
        big = 2**31 - 1
        bounded_int("env.n_auvs", e.n_auvs, 1, 4)
        if e.sea not in SEA_PRESETS:
            raise ValueError(f"env.sea = {e.sea!r}; expected one of {', '.join(SEA_PRESETS)}")
        if e.usv_planner not in RUN_PLANNERS:
            raise ValueError(f"env.usv_planner = {e.usv_planner!r}; expected one of "
                             f"{', '.join(RUN_PLANNERS)}")
        for name, v, lo, hi in (
                ("env.episode_steps", e.episode_steps, 1, 10**6),
                ("collector.total_episodes", c.total_episodes, 1, 10**7),
                ("collector.total_frames", c.total_frames, 0, 10**10),
                ("collector.init_random_frames", c.init_random_frames, 0, 10**10),
                ("collector.frames_per_batch", c.frames_per_batch, 1, 10**6),
                ("collector.seed", c.seed, 0, 2**32 - 1 - 2 * 10**5),
                ("replay_buffer.size", r.size, 1, 10**8),
                ("replay_buffer.batch_size", r.batch_size, 1, 10**6),
                ("optim.policy_delay", o.policy_delay, 1, 10**6),
                ("optim.actor_warmup_updates", o.actor_warmup_updates, 0, 10**9),
                ("optim.num_threads", o.num_threads, 1, 1024),
                ("logger.checkpoint_every_episodes", lg.checkpoint_every_episodes, 1, big),
                ("logger.validation_every_episodes", lg.validation_every_episodes, 0, big),
                ("logger.validation_episodes", lg.validation_episodes, 1, 10**4),
                ("logger.validation_seed", lg.validation_seed, 0, 2**32 - 1 - 10**4),
                ("logger.convergence_window", lg.convergence_window, 1, 10**6),
                ("logger.convergence_patience", lg.convergence_patience, 1, 10**7)):
            bounded_int(name, v, lo, hi)
        for name, v, lo, hi, lo_open in (
                ("env.reward_scale", e.reward_scale, 0.0, 1e6, True),
                ("optim.actor_lr", o.actor_lr, 0.0, 1.0, True),
                ("optim.critic_lr", o.critic_lr, 0.0, 1.0, True),
                ("optim.alpha_lr", o.alpha_lr, 0.0, 1.0, True),
                ("optim.gamma", o.gamma, 0.0, 1.0, True),
                ("optim.tau", o.tau, 0.0, 1.0, True),
                ("optim.target_noise_std", o.target_noise_std, 0.0, 10.0, False),
                ("optim.target_noise_clip", o.target_noise_clip, 0.0, 10.0, False),
                ("optim.utd_ratio", o.utd_ratio, 0.0, 1000.0, False),
                ("optim.prior_alpha", o.prior_alpha, 0.0, 1e6, True),
                ("exploration.sigma_init", x.sigma_init, 0.0, 10.0, False),
                ("exploration.sigma_decay", x.sigma_decay, 0.0, 1.0, True),
                ("exploration.sigma_min", x.sigma_min, 0.0, 10.0, False),
                ("logger.convergence_slope", lg.convergence_slope, 0.0, 1e9, False)):
            finite_number(name, v, lo, hi, lo_open=lo_open)
        for name, v in (("network.actor_hidden", n.actor_hidden),
                        ("network.critic_hidden", n.critic_hidden)):
            if not isinstance(v, list) or not v or not all(
                    isinstance(h, int) and not isinstance(h, bool) and 1 <= h <= 4096
                    for h in v):
                raise ValueError(f"{name} = {v!r}; expected a non-empty list of layer widths "
                                 "in 1..4096")
        from usvauv_mj.suite.actions import ACTION_FRAMES
        from usvauv_mj.suite.observations import OBSERVATIONS

        for name, v, allowed in (("env.observation", e.observation, OBSERVATIONS),
                                 ("env.action_frame", e.action_frame, ACTION_FRAMES),
                                 ("network.actor_init", n.actor_init, ("default", "greedy")),
                                 ("optim.prior", o.prior, ("none", "greedy"))):
            if v not in allowed:
                raise ValueError(f"{name} = {v!r}; expected one of {', '.join(allowed)}")
        for name, v in (("network.actor_init", n.actor_init), ("optim.prior", o.prior)):
            if v == "greedy" and (self.algorithm == "sac" or e.action_frame != "target"):
                raise ValueError(f"{name} = 'greedy' needs env.action_frame = 'target' and a "
                                 "deterministic actor (td3 or ddpg)")
        for name in ("collector.async_collection", "optim.fused_adam", "network.shared",
                     "logger.stop_on_convergence", "logger.tensorboard",
                     "logger.progress_bar"):
            sec, leaf = name.split(".")
            if not isinstance(getattr(getattr(self, sec), leaf), bool):
                raise TypeError(f"{name} = {getattr(getattr(self, sec), leaf)!r}; expected "
                                "true or false")
        if lg.validation_metric not in ("ARPT", "SDR_Mbps", "EC_W", "SSN"):
            raise ValueError(f"logger.validation_metric = {lg.validation_metric!r}; expected "
                             "ARPT, SDR_Mbps, EC_W or SSN")
        if not isinstance(lg.output_dir, str) or not lg.output_dir:
            raise ValueError(f"logger.output_dir = {lg.output_dir!r}; expected a folder path")
        from usvauv_mj.suite.usv_auv import RewardWeights, TaskConfig

        RewardWeights.with_overrides(self.env.reward, "env.reward")  # validates it
        own = {"n_auvs", "sea", "usv_planner", "episode_steps", "reward", "random",
               "observation", "action_frame"}
        fields = {f.name for f in dataclasses.fields(TaskConfig)} - own
        if not isinstance(self.env.task, dict) or set(self.env.task) - fields:
            raise ValueError(f"env.task = {self.env.task!r}; expected a dict with keys among "
                             f"{', '.join(sorted(fields))}")
        try:  # the task's own checks (types and ranges of every field)
            TaskConfig(n_auvs=e.n_auvs, sea=e.sea, usv_planner=e.usv_planner,
                       episode_steps=e.episode_steps,
                       reward=RewardWeights.with_overrides(e.reward), **e.task)
        except (ValueError, TypeError) as exc:
            raise type(exc)(f"env.task: {exc}") from None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _coerce(key: str, cur, value):
    """``value`` for the field ``key`` whose default is ``cur``: the same JSON type (an int
    is a valid float), else a ``TypeError`` naming the key."""
    if isinstance(cur, bool):
        ok = isinstance(value, bool)
    elif isinstance(cur, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(cur, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        value = float(value) if ok else value
    elif isinstance(cur, str):
        ok = isinstance(value, str)
    elif isinstance(cur, list):
        ok = isinstance(value, list)
    elif isinstance(cur, dict):
        ok = isinstance(value, dict)
    else:  # pragma: no cover - every field has one of the types above
        ok = True
    if not ok:
        raise TypeError(f"config key {key!r} = {value!r}; expected a {type(cur).__name__}")
    return value


def _merge(obj, data: dict, where: str = ""):
    if not isinstance(data, dict):
        raise TypeError(f"config {where.rstrip('.') or 'file'} = {data!r}; expected a JSON "
                        "object")
    for key, value in data.items():
        if key.startswith("_"):
            continue  # comments
        if not hasattr(obj, key):
            raise ValueError(f"unknown config key {where}{key!r}")
        cur = getattr(obj, key)
        if dataclasses.is_dataclass(cur):
            _merge(cur, value, f"{where}{key}.")
        else:
            setattr(obj, key, _coerce(f"{where}{key}", cur, value))
    return obj


def _read_json(path: str, what: str) -> dict:
    try:
        with open(path) as f:
            return json.load(f)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} {path!r} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise OSError(f"cannot read {what} {path!r}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} {path!r} is not valid JSON: {exc}") from None


RUN_FILES = ("config.json", "train.csv", "summary.json", "actor.npz", "best_actor.npz",
             "checkpoints", "tb")
"""What a training run writes into its ``logger.output_dir``."""


def check_new_run_dir(output_dir: str, force: bool) -> None:
    """Refuses to start a new run over an existing one (``--resume`` continues it,
    ``--force`` replaces it).

    Raises:
        FileExistsError: ``output_dir`` holds a run's files and not ``force``.
        NotADirectoryError: ``output_dir`` is a file.
    """
    if os.path.exists(output_dir) and not os.path.isdir(output_dir):
        raise NotADirectoryError(f"--output-dir {output_dir!r} is a file, not a folder")
    found = [f for f in RUN_FILES if os.path.lexists(os.path.join(output_dir, f))]
    if found and not force:
        raise FileExistsError(
            f"--output-dir {output_dir!r} already holds a run ({', '.join(found)}); "
            f"continue it with --resume {output_dir}, choose another --output-dir, or pass "
            "--force to replace it")


def check_resumable(run_dir: str, algorithm: str) -> dict:
    """The saved config of a run that ``algorithm`` can resume.

    Raises:
        FileNotFoundError: no such run, or no ``config.json`` / ``checkpoints/last.pt``.
        ValueError: the run was made by another algorithm (its learner state would be
            misread: a TD3 run resumed by DDPG, a SAC learner fed a TD3 checkpoint).
    """
    if not os.path.isdir(run_dir):
        raise FileNotFoundError(f"--resume {run_dir!r}: no such run folder")
    data = _read_json(os.path.join(run_dir, "config.json"), "the run's config")
    if not os.path.isfile(os.path.join(run_dir, "checkpoints", "last.pt")):
        raise FileNotFoundError(f"--resume {run_dir!r}: no checkpoints/last.pt (the run never "
                                "reached its first checkpoint)")
    theirs = data.get("algorithm") if isinstance(data, dict) else None
    if theirs != algorithm:
        raise ValueError(f"--resume {run_dir!r}: that is a {theirs} run; resume it with "
                         f"python -m training.{theirs} (this is {algorithm}.py)")
    return data


def _parse_set(item: str) -> tuple[str, object]:
    key, sep, value = item.partition("=")
    if not sep or not key:
        raise ValueError(f"--set {item!r}; expected KEY=VALUE, e.g. optim.tau=0.005")
    if value[:1] in "[{0123456789-tfn" or value[:1] == '"':
        try:
            return key, json.loads(value)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--set {item!r}: the value is not valid JSON ({exc})") from None
    return key, value


def make_parser(algorithm: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=f"{algorithm.upper()} on usv_auv/data_collection")
    p.add_argument("--config", default=os.path.join(CONFIG_DIR, f"{algorithm}.json"),
                   help="JSON config (defaults: paper Table II)")
    p.add_argument("--n-auvs", type=int, help="number of AUVs (env.n_auvs)")
    p.add_argument("--sea", help="sea preset (env.sea)")
    p.add_argument("--planner", help="USV planner (env.usv_planner)")
    p.add_argument("--episodes", type=int, help="training episodes (collector.total_episodes)")
    p.add_argument("--frames", type=int, help="total environment steps (collector.total_frames)")
    p.add_argument("--steps-per-episode", type=int, help="env.episode_steps")
    p.add_argument("--learning-starts", type=int, help="collector.init_random_frames")
    p.add_argument("--seed", type=int, help="collector.seed")
    p.add_argument("--output-dir", help="logger.output_dir")
    p.add_argument("--resume", metavar="DIR", help="resume the run in DIR from its last.pt")
    p.add_argument("--force", action="store_true",
                   help="start a new run even if --output-dir holds one (replaces its files)")
    p.add_argument("--sync", action="store_true", help="collect in-process (no second process)")
    p.add_argument("--checkpoint-every", type=int, help="logger.checkpoint_every_episodes")
    p.add_argument("--validate-every", type=int, help="logger.validation_every_episodes")
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any config key, e.g. --set optim.tau=0.005 (JSON value)")
    return p


def make_config(algorithm: str, argv=None) -> tuple[Config, argparse.Namespace]:
    """The run's config: the JSON file, then the command line; on ``--resume`` the run's own
    saved config (command-line overrides other than the budget are ignored then).

    Raises:
        ValueError, TypeError: a bad option or config value (the message names it).
        FileNotFoundError: a missing ``--config`` or ``--resume`` run.
        FileExistsError: ``--output-dir`` holds a run and neither ``--resume`` nor
            ``--force`` was given.
    """
    args = make_parser(algorithm).parse_args(argv)
    cfg = Config(algorithm=algorithm)
    if args.resume:
        _merge(cfg, check_resumable(args.resume, algorithm))
        cfg.logger.output_dir = args.resume
    else:
        _merge(cfg, _read_json(args.config, "--config"))
    over = {
        "env.n_auvs": args.n_auvs, "env.sea": args.sea, "env.usv_planner": args.planner,
        "collector.total_episodes": args.episodes, "collector.total_frames": args.frames,
        "env.episode_steps": args.steps_per_episode,
        "collector.init_random_frames": args.learning_starts, "collector.seed": args.seed,
        "logger.output_dir": args.output_dir,
        "logger.checkpoint_every_episodes": args.checkpoint_every,
        "logger.validation_every_episodes": args.validate_every,
    }
    if args.resume:  # a resumed run keeps its environment and seed; the budget may grow
        over = {k: v for k, v in over.items() if k.startswith("collector.total")}
    for item in args.set:
        key, value = _parse_set(item)
        over[key] = value
    for key, value in over.items():
        if value is None:
            continue
        head, _, leaf = key.rpartition(".")
        obj = cfg
        for part in filter(None, head.split(".")):
            obj = getattr(obj, part, None)
            if not dataclasses.is_dataclass(obj):
                raise ValueError(f"unknown config key {key!r}")
        if not hasattr(obj, leaf) or dataclasses.is_dataclass(getattr(obj, leaf)) or (
                leaf.startswith("_")):
            raise ValueError(f"unknown config key {key!r}")
        setattr(obj, leaf, _coerce(key, getattr(obj, leaf), value))
    if args.sync:
        cfg.collector.async_collection = False
    if args.no_progress:
        cfg.logger.progress_bar = False
    cfg.validate()
    if not args.resume:
        check_new_run_dir(cfg.logger.output_dir, args.force)
    return cfg, args


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def hide_no_display_warning() -> None:
    """Hides GLFW's warning on a machine without a display (as ``usvauv-mj`` does): without
    ``MUJOCO_GL``, dm_control tries GLFW first even when nothing is rendered."""
    warnings.filterwarnings("ignore", message=r".*DISPLAY environment variable is missing")


def quiet_torchrl() -> None:
    """TorchRL logs at INFO unless ``RL_LOGGING_LEVEL`` says otherwise when it is first
    imported (its logger's level is set then); a script's ``main`` calls this before that."""
    os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")


def cli_main(algorithm: str, learner_factory, argv=None) -> int:
    """A training script's command line: every failure is a one-line message and an exit
    status (2 bad input, 1 a failure while training, 130 interrupted), never a traceback
    (``USVAUV_MJ_DEBUG=1`` shows it).

    Returns:
        The exit status (0: trained; the summary is in ``summary.json``).
    """
    import signal

    hide_no_display_warning()
    quiet_torchrl()
    prog = f"{algorithm}.py"
    try:  # SIGTERM (a scheduler's stop) ends the run like Ctrl-C: the worker is shut down
        signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:  # not the main thread
        pass
    try:
        cfg, args = make_config(algorithm, argv)
    except (ValueError, TypeError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    try:
        train(cfg, args, learner_factory)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; continue with --resume {cfg.logger.output_dir} (from the "
              "last checkpoint)", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI boundary
        if os.environ.get("USVAUV_MJ_DEBUG"):
            raise
        kind = "" if isinstance(exc, OSError | RuntimeError) else f"{type(exc).__name__}: "
        print(f"{prog}: error: {kind}{exc}", file=sys.stderr)
        return 1
    return 0


# --------------------------------------------------------------------------------------------
# environment: usvauv_mj.wrappers.torchrl_env (a TorchRL EnvBase with an agents dimension)
# --------------------------------------------------------------------------------------------
def _task_kwargs(env_cfg: EnvConfig) -> dict:
    from usvauv_mj.suite.usv_auv import RewardWeights

    return dict(n_auvs=env_cfg.n_auvs, sea=env_cfg.sea, usv_planner=env_cfg.usv_planner,
                episode_steps=env_cfg.episode_steps, reward=RewardWeights(**env_cfg.reward),
                **env_cfg.task)


def obs_dim(env_cfg: EnvConfig) -> int:
    """Width of one agent's observation."""
    from usvauv_mj.suite.observations import team_dim
    from usvauv_mj.suite.usv_auv import state_dim

    return team_dim() if env_cfg.observation == "team" else state_dim(env_cfg.n_auvs)


def n_members(cfg: Config) -> int:
    """Networks per role: 1 with parameter sharing, else one per AUV."""
    return 1 if cfg.network.shared else cfg.env.n_auvs


def fold_agents(batch):
    """A team batch (N, B, ...) -> one shared learner's batch (1, N·B, ...); ``not_done``
    (1, B, 1) is the team's, repeated for every agent."""
    obs, act, rew, next_obs, not_done = batch
    n = obs.shape[0]

    def fold(x):
        return x.reshape(1, -1, x.shape[-1])

    return (fold(obs), fold(act), fold(rew), fold(next_obs),
            fold(not_done.expand(n, -1, -1)))


def make_dm_env(env_cfg: EnvConfig, seed: int):
    """The dm_control environment ``usv_auv/data_collection`` with its own RandomState."""
    from usvauv_mj.wrappers import make_dm_env as make

    return make(seed=seed, **_task_kwargs(env_cfg))


def __getattr__(name):  # UsvAuvEnv lives in the package; torchrl is imported on demand
    if name == "UsvAuvEnv":
        from usvauv_mj.wrappers.torchrl_api import UsvAuvEnv

        return UsvAuvEnv
    raise AttributeError(name)


def make_env(env_cfg: EnvConfig, seed: int = 0):
    """The TorchRL environment :class:`usvauv_mj.wrappers.torchrl_api.UsvAuvEnv` (passes
    ``torchrl.envs.utils.check_env_specs``; done keys also under ``("agents", ...)``)."""
    from usvauv_mj.wrappers import torchrl_env

    return torchrl_env(seed=seed, observation=env_cfg.observation,
                       action_frame=env_cfg.action_frame, **_task_kwargs(env_cfg))


# --------------------------------------------------------------------------------------------
# networks: ensembles of independent MLPs, one batched matmul per layer for all members
# --------------------------------------------------------------------------------------------
class EnsembleLinear(nn.Module):
    """``members`` independent linear layers: x (E, B, in) -> (E, B, out) in one baddbmm."""

    def __init__(self, members: int, in_features: int, out_features: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(members, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(members, 1, out_features))
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor, sl: slice | None = None) -> torch.Tensor:
        w, b = (self.weight, self.bias) if sl is None else (self.weight[sl], self.bias[sl])
        return torch.baddbmm(b, x, w)


class EnsembleMLP(nn.Module):
    """ReLU MLP ensemble; ``forward(x, sl)`` evaluates only the members in slice ``sl``."""

    def __init__(self, members: int, in_features: int, hidden: list, out_features: int):
        super().__init__()
        sizes = [in_features, *hidden, out_features]
        self.members = members
        self.layers = nn.ModuleList(EnsembleLinear(members, a, b)
                                    for a, b in zip(sizes[:-1], sizes[1:], strict=True))

    def forward(self, x: torch.Tensor, sl: slice | None = None) -> torch.Tensor:
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = layer(x, sl)
            if i < last:
                x = torch.relu(x)
        return x


def make_actor(cfg: Config, obs_dim: int) -> EnsembleMLP:
    """One actor per agent: (N, B, D) -> (N, B, 2) pre-tanh (SAC: (N, B, 4) mean, log_std)."""
    out = 4 if cfg.algorithm == "sac" else 2
    actor = EnsembleMLP(n_members(cfg), obs_dim, list(cfg.network.actor_hidden), out)
    if cfg.network.actor_init == "greedy":
        with torch.no_grad():
            last = actor.layers[-1]
            last.weight.zero_()
            last.bias.zero_()
            last.bias[..., 0] = math.atanh(GREEDY_TARGET_FRAME_ACTION[0])
    return actor


def make_critic(cfg: Config, obs_dim: int) -> EnsembleMLP:
    """Q-networks Q(s_k, a_k) of every agent, members ordered critic-major: member c·N + k is
    critic c of agent k (TD3/SAC: twin critics, DDPG: one)."""
    n_critics = 1 if cfg.algorithm == "ddpg" else 2
    return EnsembleMLP(n_critics * n_members(cfg), obs_dim + 2,
                       list(cfg.network.critic_hidden), 1)


def make_optimizer(params, lr: float, cfg: Config) -> torch.optim.Adam:
    params = list(params)
    if cfg.optim.fused_adam:
        try:
            return torch.optim.Adam(params, lr=lr, fused=True)
        except (RuntimeError, TypeError):
            pass
    return torch.optim.Adam(params, lr=lr)


def numpy_actor(actor: EnsembleMLP, cfg: Config) -> NumpyActor:
    """The actor's current weights as a torch-free :class:`NumpyActor`."""
    from usvauv_mj.suite.usv_auv import RewardWeights

    with torch.no_grad():
        weights = [(layer.weight.detach().numpy().copy(),
                    layer.bias.detach().numpy()[:, 0, :].copy()) for layer in actor.layers]
    head = "tanh_gaussian" if cfg.algorithm == "sac" else "tanh"
    meta = dict(algorithm=cfg.algorithm, n_agents=n_members(cfg), n_auvs=cfg.env.n_auvs,
                sea=cfg.env.sea, usv_planner=cfg.env.usv_planner,
                obs_dim=int(weights[0][0].shape[1]), shared=cfg.network.shared,
                observation=cfg.env.observation, action_frame=cfg.env.action_frame,
                reward=dataclasses.asdict(RewardWeights(**cfg.env.reward)))
    return NumpyActor(weights, head=head, meta=meta)


def export_actor(actor: EnsembleMLP, cfg: Config, path: str, **meta) -> str:
    """Writes only the actor's weights (``.npz``, loadable by ``usvauv_mj.td3_policy``)."""
    na = numpy_actor(actor, cfg)
    na.meta.update(meta)
    save_actor(path, na)
    return path


# --------------------------------------------------------------------------------------------
# replay buffer: a ring of tensors laid out (agents, capacity, ...), so a sampled batch is
# already (N, B, ...) for the ensembles
# --------------------------------------------------------------------------------------------
class ReplayBuffer:
    """Uniform replay of team transitions; every agent's slice of a sampled index is its own
    (s_k, a_k, r_k, s'_k) — independent learners that share the sampling indices.
    (TorchRL's TensorDictReplayBuffer + LazyTensorStorage works too but samples ~5× slower
    than this indexing, which matters at ~500 updates/s.)"""

    def __init__(self, capacity: int, n_agents: int, obs_dim: int, act_dim: int, seed: int):
        self.capacity, self.size, self.ptr = capacity, 0, 0
        self.obs = torch.zeros(n_agents, capacity, obs_dim)
        self.next_obs = torch.zeros(n_agents, capacity, obs_dim)
        self.act = torch.zeros(n_agents, capacity, act_dim)
        self.rew = torch.zeros(n_agents, capacity, 1)
        self.not_done = torch.zeros(1, capacity, 1)
        self.gen = torch.Generator().manual_seed(seed)

    def extend(self, obs, act, rew, next_obs, terminated) -> None:
        """Adds T transitions: obs/next_obs (T, N, D), act (T, N, 2), rew (T, N), term (T,)."""
        t = len(obs)
        idx = (self.ptr + torch.arange(t)) % self.capacity
        self.obs[:, idx] = torch.as_tensor(obs, dtype=torch.float32).transpose(0, 1)
        self.next_obs[:, idx] = torch.as_tensor(next_obs, dtype=torch.float32).transpose(0, 1)
        self.act[:, idx] = torch.as_tensor(act, dtype=torch.float32).transpose(0, 1)
        self.rew[:, idx] = torch.as_tensor(rew, dtype=torch.float32).transpose(0, 1)[..., None]
        self.not_done[0, idx, 0] = 1.0 - torch.as_tensor(terminated, dtype=torch.float32)
        self.ptr = int((self.ptr + t) % self.capacity)
        self.size = min(self.size + t, self.capacity)

    def sample(self, batch_size: int):
        idx = torch.randint(0, self.size, (batch_size,), generator=self.gen)
        return (self.obs[:, idx], self.act[:, idx], self.rew[:, idx], self.next_obs[:, idx],
                self.not_done[:, idx])

    def state_dict(self) -> dict:
        s = self.size
        return dict(size=s, ptr=self.ptr, capacity=self.capacity, gen=self.gen.get_state(),
                    obs=self.obs[:, :s].clone(), next_obs=self.next_obs[:, :s].clone(),
                    act=self.act[:, :s].clone(), rew=self.rew[:, :s].clone(),
                    not_done=self.not_done[:, :s].clone())

    def load_state_dict(self, sd: dict) -> None:
        if sd["capacity"] != self.capacity:
            raise ValueError(f"replay capacity {sd['capacity']} != {self.capacity}")
        s = self.size = int(sd["size"])
        self.ptr = int(sd["ptr"])
        self.gen.set_state(sd["gen"])
        for k in ("obs", "next_obs", "act", "rew", "not_done"):
            getattr(self, k)[:, :s] = sd[k]


def make_replay_buffer(cfg: Config, obs_dim: int) -> ReplayBuffer:
    return ReplayBuffer(cfg.replay_buffer.size, cfg.env.n_auvs, obs_dim, 2,
                        seed=cfg.collector.seed + 1)


# --------------------------------------------------------------------------------------------
# exploration schedule (SPEC §2): sigma = max(floor, sigma0 · decay^updates)
# --------------------------------------------------------------------------------------------
def make_exploration(cfg: Config):
    e = cfg.exploration

    def sigma(updates: int) -> float:
        return max(e.sigma_min, e.sigma_init * e.sigma_decay ** updates)

    return sigma


# --------------------------------------------------------------------------------------------
# collector: plays the TorchRL env with a NumPy copy of the actor, in-process or in a second
# process; chunks never cross an episode end, so episode ends are clean checkpoint points
# --------------------------------------------------------------------------------------------
class _Collector:
    """In-process collector; the same object runs inside the worker process."""

    def __init__(self, env_cfg: EnvConfig, seed: int, stochastic_actor: bool) -> None:
        torch.set_num_threads(1)
        self.env = make_env(env_cfg, seed)
        self.env.set_seed(seed)
        self.noise = np.random.default_rng(seed + 7)
        self.stochastic = stochastic_actor
        self.td = None  # current TensorDict; None: reset at the next step
        self.episode_step = 0

    def collect(self, weights, head, n_steps: int, sigma: float, random_actions: bool):
        actor = NumpyActor(weights, head=head, meta={"shared": len(weights[0][0]) == 1})
        env, n = self.env, self.env.n_agents
        obs_l, act_l, rew_l, nxt_l, term_l, serv_l = [], [], [], [], [], []
        episodes = []
        t0 = time.perf_counter()
        for _ in range(n_steps):
            if self.td is None:
                self.td = env.reset()
                self.episode_step = 0
            s = self.td["agents", "observation"].numpy()
            if random_actions:
                a = self.noise.uniform(-1.0, 1.0, size=(n, 2))
            elif self.stochastic:
                a = actor.sample(s, self.noise)
            else:
                a = actor(s) + sigma * self.noise.standard_normal((n, 2))
            a = np.clip(a, -1.0, 1.0).astype(np.float32)
            self.td["agents", "action"] = torch.from_numpy(a)
            # EnvBase._step directly: the public step() adds ~0.8 ms of key/spec bookkeeping
            # per call here (~14 % of an env step); the data are the same (check_env_specs)
            nxt = env._step(self.td)
            obs_l.append(s)
            act_l.append(a)
            rew_l.append(nxt["agents", "reward"].numpy()[:, 0])
            nxt_l.append(nxt["agents", "observation"].numpy())
            term_l.append(bool(nxt["terminated"]))
            serv_l.append(self.td["agents", "servicing"].numpy()[:, 0])
            self.episode_step += 1
            if bool(nxt["done"]):
                m = dict(env.task.episode_metrics())
                m["failure"] = env.task.failure
                m["terminated"] = bool(nxt["terminated"])
                episodes.append(m)
                self.td = None
                break
            self.td = nxt
        return dict(obs=np.asarray(obs_l), act=np.asarray(act_l), rew=np.asarray(rew_l),
                    next_obs=np.asarray(nxt_l), terminated=np.asarray(term_l),
                    servicing=np.asarray(serv_l), episodes=episodes,
                    seconds=time.perf_counter() - t0)

    def get_state(self) -> dict:
        if self.td is not None:
            raise RuntimeError("collector state is only taken between episodes")
        return dict(task_random=self.env.task.random.get_state(),
                    noise=self.noise.bit_generator.state)

    def set_state(self, state: dict) -> None:
        self.env.task.random.set_state(state["task_random"])
        self.noise.bit_generator.state = state["noise"]
        self.td = None


def _worker(conn, env_cfg, seed, stochastic):
    import signal

    hide_no_display_warning()  # a spawned process starts with the default warning filters
    # Ctrl-C reaches the whole process group: the learner handles it and closes this worker
    # (which would otherwise die in recv() with a traceback of its own)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        os.nice(int(os.environ.get("USVAUV_COLLECTOR_NICE", "0")))
    except OSError:
        pass
    try:
        col = _Collector(env_cfg, seed, stochastic)
    except Exception as exc:  # noqa: BLE001 - reported to the learner, which exits cleanly
        conn.send(("error", _worker_error(exc, "starting the environment")))
        return
    conn.send(("ready", None))
    while True:
        try:
            cmd, arg = conn.recv()
        except (EOFError, OSError):  # the learner is gone
            return
        try:
            if cmd == "collect":
                res = col.collect(*arg)
            elif cmd == "get_state":
                res = col.get_state()
            elif cmd == "set_state":
                res = col.set_state(arg)
            elif cmd == "close":
                conn.send(("ok", None))
                return
            else:
                raise ValueError(f"unknown command {cmd!r}")
            conn.send(("ok", res))
        except Exception as exc:  # report to the learner rather than hang it
            conn.send(("error", _worker_error(exc, f"running {cmd!r}")))


def _worker_error(exc: BaseException, doing: str) -> str:
    """One line for the user; the traceback too with ``USVAUV_MJ_DEBUG=1``."""
    msg = f"{type(exc).__name__} while {doing}: {exc}"
    if os.environ.get("USVAUV_MJ_DEBUG"):
        import traceback

        msg += "\n" + traceback.format_exc()
    return msg


class Collector:
    """``start(actor, n, sigma, random_actions)`` then ``wait()`` -> batch dict.

    Asynchronous: the environment steps in a spawned worker process while the caller learns
    between ``start`` and ``wait``. Synchronous: ``start`` collects, ``wait`` returns it.
    """

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.head = "tanh_gaussian" if cfg.algorithm == "sac" else "tanh"
        stochastic = cfg.algorithm == "sac"
        self.async_ = cfg.collector.async_collection
        seed = cfg.collector.seed
        if self.async_:
            ctx = mp.get_context("spawn")
            self.conn, child = ctx.Pipe()
            self.proc = ctx.Process(target=_worker, args=(child, cfg.env, seed, stochastic),
                                    daemon=True)
            self.proc.start()
            try:
                self._recv()
            except BaseException:
                self.close()
                raise
        else:
            self.local = _Collector(cfg.env, seed, stochastic)
        self._result = None

    def _recv(self):
        try:
            status, res = self.conn.recv()
        except (EOFError, OSError):
            self.proc.join(timeout=5)
            code = self.proc.exitcode
            how = (f"was killed by signal {-code}" if code is not None and code < 0
                   else f"exited with status {code}" if code is not None else "stopped answering")
            raise RuntimeError(f"the collector process {how} (out of memory?); the run can "
                               "continue from its last checkpoint with --resume") from None
        if status == "error":
            raise RuntimeError(f"the collector process failed: {res}")
        return res

    def _send(self, msg) -> None:
        try:
            self.conn.send(msg)
        except (BrokenPipeError, EOFError, OSError):
            self._recv()  # raises with the worker's exit status
            raise

    def _call(self, cmd, arg=None):
        if self.async_:
            self._send((cmd, arg))
            return self._recv()
        return getattr(self.local, cmd)(*(() if arg is None else (arg,)))

    def start(self, actor: NumpyActor, n_steps: int, sigma: float, random_actions: bool):
        arg = (actor.weights, self.head, n_steps, sigma, random_actions)
        if self.async_:
            self._send(("collect", arg))
        else:
            self._result = self.local.collect(*arg)

    def wait(self) -> dict:
        if self.async_:
            return self._recv()
        res, self._result = self._result, None
        return res

    def get_state(self) -> dict:
        return self._call("get_state")

    def set_state(self, state: dict) -> None:
        self._call("set_state", state)

    def close(self) -> None:
        if self.async_ and self.proc.is_alive():
            try:
                self.conn.send(("close", None))
                self.conn.recv()
            except (OSError, EOFError):
                pass
            self.proc.join(timeout=5)
            if self.proc.is_alive():
                self.proc.terminate()


def make_collector(cfg: Config) -> Collector:
    return Collector(cfg)


# --------------------------------------------------------------------------------------------
# validation: deterministic episodes on held-out seeds
# --------------------------------------------------------------------------------------------
def run_episode(dm_env, policy, seed: int, max_steps: int | None = None) -> dict:
    """One episode of ``dm_env`` reseeded with ``seed``; ``policy(time_step) -> action``."""
    reseed(dm_env, seed)
    if hasattr(policy, "reset"):
        policy.reset()
    ts = dm_env.reset()
    steps = 0
    while not ts.last():
        ts = dm_env.step(np.clip(policy(ts), -1.0, 1.0))
        steps += 1
        if max_steps and steps >= max_steps:
            break
    m = dict(dm_env.task.episode_metrics())
    m["failure"] = dm_env.task.failure
    return m


def make_validator(cfg: Config):
    """``validate(numpy_actor) -> dict`` of mean metrics over held-out seeds."""
    lg = cfg.logger
    state = {}

    def validate(actor: NumpyActor) -> dict:
        if "env" not in state:
            state["env"] = make_dm_env(cfg.env, lg.validation_seed)
        policy = ActorPolicy(actor)
        rows = [run_episode(state["env"], policy, lg.validation_seed + i)
                for i in range(lg.validation_episodes)]
        return {k: float(np.mean([r[k] for r in rows]))
                for k in ("ARPT", "SDR_Mbps", "EC_W", "SSN", "collisions", "border_violations")}

    return validate


# --------------------------------------------------------------------------------------------
# convergence (paper §IV.D): 25-episode moving averages with |slope| < 0.2 per episode for
# 50 consecutive episodes
# --------------------------------------------------------------------------------------------
class ConvergenceMonitor:
    """Tracks SDR, EC and ARPT per episode. The slope at episode t is the least-squares slope
    (per episode) of the moving average over its last ``window`` values."""

    METRICS = ("SDR_Mbps", "EC_W", "ARPT")

    def __init__(self, window: int, slope: float, patience: int) -> None:
        self.window, self.slope_max, self.patience = window, slope, patience
        self.history: dict[str, list] = {k: [] for k in self.METRICS}
        self.flat_run = 0
        self.converged_at: int | None = None

    def _slope(self, values: list) -> float:
        w = self.window
        if len(values) < 2 * w - 1:
            return math.inf
        x = np.asarray(values[-(2 * w - 1):], float)
        ma = np.convolve(x, np.ones(w) / w, mode="valid")  # last w moving averages
        t = np.arange(w) - (w - 1) / 2
        return float(np.dot(t, ma - ma.mean()) / np.dot(t, t))

    def update(self, episode: int, metrics: dict) -> dict:
        slopes = {}
        for k in self.METRICS:
            self.history[k].append(float(metrics[k]))
            slopes[k] = self._slope(self.history[k])
        flat = all(abs(s) < self.slope_max for s in slopes.values())
        self.flat_run = self.flat_run + 1 if flat else 0
        if self.converged_at is None and self.flat_run >= self.patience:
            self.converged_at = episode
        return slopes

    def state_dict(self) -> dict:
        return dict(history=self.history, flat_run=self.flat_run, converged_at=self.converged_at)

    def load_state_dict(self, sd: dict) -> None:
        self.history = {k: list(v) for k, v in sd["history"].items()}
        self.flat_run, self.converged_at = sd["flat_run"], sd["converged_at"]


def make_convergence_monitor(cfg: Config) -> ConvergenceMonitor:
    lg = cfg.logger
    return ConvergenceMonitor(lg.convergence_window, lg.convergence_slope,
                              lg.convergence_patience)


# --------------------------------------------------------------------------------------------
# logging: CSV (one row per episode) + TensorBoard
# --------------------------------------------------------------------------------------------
CSV_FIELDS = ["episode", "frames", "updates", "wall_s", "return", "ARPT", "SDR_Mbps", "EC_W",
              "SSN", "trajectory_length_m", "collisions", "border_violations",
              "positioning_error_m", "steps", "terminated", "sigma", "critic_loss",
              "actor_loss", "q_mean", "alpha", "env_steps_per_s", "updates_per_s",
              "val_ARPT", "val_SDR_Mbps", "val_EC_W", "val_SSN", "converged"]


class Logger:
    """Appends one CSV row per episode and mirrors the numbers to TensorBoard. On resume the
    CSV is cut back to the checkpoint's episode count, so no row is duplicated."""

    def __init__(self, cfg: Config, resume_episodes: int | None) -> None:
        d = cfg.logger.output_dir
        os.makedirs(d, exist_ok=True)
        self.path = os.path.join(d, "train.csv")
        if resume_episodes is not None and os.path.exists(self.path):
            from usvauv_mj.safeio import atomic_write_text

            with open(self.path) as f:
                lines = f.readlines()
            atomic_write_text(self.path, "".join(lines[: 1 + resume_episodes]))
        elif resume_episodes is None or not os.path.exists(self.path):
            with open(self.path, "w") as f:
                f.write(",".join(CSV_FIELDS) + "\n")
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

        with open(self.path, "a") as f:
            f.write(",".join(fmt(row.get(k)) for k in CSV_FIELDS) + "\n")
        if self.tb is not None:
            step = int(row["episode"])
            for k, v in row.items():
                if isinstance(v, int | float) and not isinstance(v, bool) and v is not None \
                        and k != "episode" and math.isfinite(float(v)):
                    self.tb.add_scalar(f"train/{k}", v, step)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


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


# --------------------------------------------------------------------------------------------
# checkpoints: atomic (temp file + os.replace); everything needed to resume exactly
# --------------------------------------------------------------------------------------------
def rng_state() -> dict:
    # the legacy global NumPy generator is saved too: any library code may draw from it
    return dict(torch=torch.get_rng_state(), numpy=np.random.get_state(),  # noqa: NPY002
                python=random.getstate())


def set_rng_state(s: dict) -> None:
    torch.set_rng_state(s["torch"])
    np.random.set_state(s["numpy"])  # noqa: NPY002
    random.setstate(s["python"])


def make_checkpointer(cfg: Config):
    """``save(name, state)`` / ``load(name)`` under the run directory, atomically."""
    d = os.path.join(cfg.logger.output_dir, "checkpoints")
    os.makedirs(d, exist_ok=True)

    def save(name: str, state: dict) -> str:
        path = os.path.join(d, name)
        tmp = path + ".tmp"
        try:
            torch.save(state, tmp)
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except (OSError, RuntimeError) as exc:  # a full disk: torch raises RuntimeError
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            why = getattr(exc, "strerror", None) or str(exc).splitlines()[0][:200]
            raise OSError(f"cannot write the checkpoint {path} ({why}); the previous "
                          f"{name}, if any, is intact (disk full?)") from None
        return path

    def load(name: str) -> dict:
        path = os.path.join(d, name)
        try:
            ck = torch.load(path, weights_only=False)
        except FileNotFoundError:
            raise FileNotFoundError(f"no checkpoint {path}") from None
        except Exception as exc:  # noqa: BLE001 - a damaged file, whatever torch says
            raise ValueError(f"the checkpoint {path} cannot be read ({type(exc).__name__}: "
                             f"{str(exc).splitlines()[0][:200] if str(exc) else ''})") from None
        keys = {"learner", "replay_buffer", "convergence", "counters", "rng", "collector",
                "config"}
        missing = sorted(keys - set(ck)) if isinstance(ck, dict) else sorted(keys)
        if missing:
            raise ValueError(f"the checkpoint {path} is not a training checkpoint (missing "
                             f"{', '.join(missing)})")
        theirs = ck["config"].get("algorithm") if isinstance(ck["config"], dict) else None
        if theirs != cfg.algorithm:
            raise ValueError(f"the checkpoint {path} holds a {theirs} learner, not "
                             f"{cfg.algorithm}")
        return ck

    return save, load


def save_config(cfg: Config) -> None:
    d = cfg.logger.output_dir
    os.makedirs(d, exist_ok=True)
    from usvauv_mj.safeio import atomic_write_text

    atomic_write_text(os.path.join(d, "config.json"), json.dumps(cfg.to_dict(), indent=2))


# --------------------------------------------------------------------------------------------
# the training loop shared by the three scripts (each script owns its learner's update)
# --------------------------------------------------------------------------------------------
class ModuleCheckpoint:
    """``state_dict`` / ``load_state_dict`` of a learner from the names of its modules and
    optimisers (``checkpoint_modules``) and counters (``checkpoint_counters``)."""

    checkpoint_modules: tuple[str, ...] = ()
    checkpoint_counters: tuple[str, ...] = ()

    def state_dict(self) -> dict:
        sd = {k: getattr(self, k).state_dict() for k in self.checkpoint_modules}
        sd.update({k: getattr(self, k) for k in self.checkpoint_counters})
        return sd

    def load_state_dict(self, sd: dict) -> None:
        missing = [k for k in self.checkpoint_modules if k not in sd]
        if missing:
            raise ValueError(f"the checkpoint has no {', '.join(missing)}: it was not written "
                             f"by {type(self).__name__}")
        for k in self.checkpoint_modules:
            getattr(self, k).load_state_dict(sd[k])
        for k in self.checkpoint_counters:
            if k in sd:  # counters added later keep their initial value on old checkpoints
                setattr(self, k, sd[k])


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """θ' ← τ θ + (1 − τ) θ' for every parameter, in one foreach call."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


def train(cfg: Config, args: argparse.Namespace, learner_factory) -> dict:
    """Collect → store → update, with checkpoints, validation, logs and convergence.

    ``learner_factory(cfg, obs_dim)`` returns an object with ``actor`` (EnsembleMLP),
    ``update(batch) -> dict`` of float losses, ``state_dict()`` and ``load_state_dict()``.
    Returns a summary dict (also written to ``summary.json``).
    """
    from tqdm import tqdm

    torch.set_num_threads(cfg.optim.num_threads)
    resume = bool(args.resume)
    save_ckpt, load_ckpt = make_checkpointer(cfg)
    torch.manual_seed(cfg.collector.seed)
    np.random.seed(cfg.collector.seed)  # noqa: NPY002
    random.seed(cfg.collector.seed)
    width = obs_dim(cfg.env)
    learner = learner_factory(cfg, width)
    buffer = make_replay_buffer(cfg, width)

    def sample():
        batch = buffer.sample(cfg.replay_buffer.batch_size)
        return fold_agents(batch) if cfg.network.shared else batch
    sigma_of = make_exploration(cfg)
    monitor = make_convergence_monitor(cfg)
    validate = make_validator(cfg)
    c = dict(frames=0, updates=0, episodes=0, owed=0.0, wall_s=0.0, best=-math.inf,
             best_episode=None, last_losses={}, learn_s=0.0, learning_wall_s=0.0,
             learning_frames=0)
    collector_state = None
    if resume:
        ck = load_ckpt("last.pt")
        learner.load_state_dict(ck["learner"])
        buffer.load_state_dict(ck["replay_buffer"])
        monitor.load_state_dict(ck["convergence"])
        c.update(ck["counters"])
        set_rng_state(ck["rng"])
        collector_state = ck["collector"]
    else:
        save_config(cfg)
    logger = make_logger(cfg, c["episodes"] if resume else None)
    collector = make_collector(cfg)
    if collector_state is not None:
        collector.set_state(collector_state)
    col = cfg.collector
    episode_frames = cfg.env.episode_steps

    def done() -> bool:
        if col.total_frames > 0:
            return c["frames"] >= col.total_frames
        return c["episodes"] >= col.total_episodes

    def checkpoint(name: str) -> None:
        save_ckpt(name, dict(
            learner=learner.state_dict(), replay_buffer=buffer.state_dict(),
            convergence=monitor.state_dict(), counters=dict(c), rng=rng_state(),
            collector=collector.get_state(), config=cfg.to_dict()))

    total = (math.ceil(col.total_frames / episode_frames) if col.total_frames > 0
             else col.total_episodes)
    bar = tqdm(total=total, initial=c["episodes"], unit="ep", dynamic_ncols=True,
               disable=not cfg.logger.progress_bar, desc=cfg.algorithm.upper())
    t_start = time.perf_counter() - c["wall_s"]
    ep_updates, ep_update_s, ep_losses = 0, 0.0, []
    t_chunk = time.perf_counter()
    try:
        while not done():
            n = cfg.collector.frames_per_batch
            if col.total_frames > 0:
                n = min(n, col.total_frames - c["frames"])
            random_actions = False  # the paper explores with Gaussian noise from the start
            collector.start(numpy_actor(learner.actor, cfg), n, sigma_of(c["updates"]),
                            random_actions)
            # learn while the worker steps the environment
            t0 = time.perf_counter()
            k = int(c["owed"])
            for _ in range(k):
                ep_losses.append(learner.update(sample()))
                c["updates"] += 1
            c["owed"] -= k
            ep_updates += k
            ep_update_s += time.perf_counter() - t0
            c["learn_s"] += time.perf_counter() - t0
            batch = collector.wait()
            if c["frames"] >= col.init_random_frames:
                c["learning_wall_s"] += time.perf_counter() - t_chunk
                c["learning_frames"] += len(batch["obs"])
            t_chunk = time.perf_counter()
            t = len(batch["obs"])
            buffer.extend(batch["obs"], batch["act"], batch["rew"], batch["next_obs"],
                          batch["terminated"])
            before = c["frames"]
            c["frames"] += t
            learn_frames = max(0, c["frames"] - max(before, col.init_random_frames))
            c["owed"] += learn_frames * cfg.optim.utd_ratio
            c["ep_return"] = c.get("ep_return", 0.0) + float(batch["rew"].sum())
            c["ep_env_s"] = c.get("ep_env_s", 0.0) + batch["seconds"]
            c["ep_frames"] = c.get("ep_frames", 0) + t
            for m in batch["episodes"]:
                c["episodes"] += 1
                c["wall_s"] = time.perf_counter() - t_start
                ep = c["episodes"]
                slopes = monitor.update(ep, m)
                losses = _mean_losses(ep_losses) or c["last_losses"]
                c["last_losses"] = losses
                row = dict(m, episode=ep, frames=c["frames"], updates=c["updates"],
                           wall_s=c["wall_s"],
                           sigma=None if cfg.algorithm == "sac" else sigma_of(c["updates"]),
                           converged=monitor.converged_at,
                           env_steps_per_s=c["ep_frames"] / max(c["ep_env_s"], 1e-9),
                           updates_per_s=ep_updates / ep_update_s if ep_update_s else None,
                           **losses)
                row["return"] = c["ep_return"] / cfg.env.n_auvs
                row["terminated"] = int(m["terminated"])
                lg = cfg.logger
                if lg.validation_every_episodes and ep % lg.validation_every_episodes == 0:
                    v = validate(numpy_actor(learner.actor, cfg))
                    row.update({f"val_{k}": v[k] for k in ("ARPT", "SDR_Mbps", "EC_W", "SSN")})
                    score = v[lg.validation_metric]
                    if score > c["best"]:
                        c["best"], c["best_episode"] = score, ep
                        export_actor(learner.actor, cfg, os.path.join(lg.output_dir,
                                     "best_actor.npz"), episode=ep, validation=v)
                        checkpoint("best.pt")
                logger.log(row)
                bar.update(1)
                bar.set_postfix(ret=f"{row['return']:.0f}", SDR=f"{m['SDR_Mbps']:.2f}",
                                SSN=m["SSN"], refresh=False)
                ep_updates, ep_update_s, ep_losses = 0, 0.0, []
                c["ep_return"], c["ep_env_s"], c["ep_frames"] = 0.0, 0.0, 0
                del slopes
                if ep % cfg.logger.checkpoint_every_episodes == 0 or done():
                    checkpoint("last.pt")
                if cfg.logger.stop_on_convergence and monitor.converged_at is not None:
                    break
            if cfg.logger.stop_on_convergence and monitor.converged_at is not None:
                break
        # pay the updates still owed for the last chunk (for the exported actor); last.pt
        # keeps them owed, so that a resumed run replays exactly what this one would have done
        k = int(c["owed"])
        t0 = time.perf_counter()
        for _ in range(k):
            learner.update(sample())
            c["updates"] += 1
        c["owed"] -= k
        c["learn_s"] += time.perf_counter() - t0
        c["wall_s"] = time.perf_counter() - t_start
        export_actor(learner.actor, cfg, os.path.join(cfg.logger.output_dir, "actor.npz"),
                     episodes=c["episodes"], frames=c["frames"])
    finally:
        bar.close()
        collector.close()
        logger.close()
    summary = dict(algorithm=cfg.algorithm, episodes=c["episodes"], frames=c["frames"],
                   updates=c["updates"], wall_s=c["wall_s"], converged_at=monitor.converged_at,
                   best_validation=c["best"], best_episode=c["best_episode"],
                   losses=c["last_losses"], learn_s=c["learn_s"],
                   updates_per_s=c["updates"] / c["learn_s"] if c["learn_s"] else None,
                   learning_frames=c["learning_frames"],
                   learning_wall_s=c["learning_wall_s"],
                   steps_per_s_learning=(c["learning_frames"] / c["learning_wall_s"]
                                         if c["learning_wall_s"] else None))
    from usvauv_mj.safeio import atomic_write_text

    atomic_write_text(os.path.join(cfg.logger.output_dir, "summary.json"),
                      json.dumps(summary, indent=2, default=float))
    return summary


def _mean_losses(items: list) -> dict:
    if not items:
        return {}
    out = {}
    for k in items[0]:
        v = np.array([float(i[k]) for i in items])
        v = v[np.isfinite(v)]  # e.g. no actor update yet in TD3's first critic step
        out[k] = float(v.mean()) if v.size else float("nan")
    return out

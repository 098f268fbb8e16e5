"""The typed training config, grouped by concern (TorchRL sota layout): the only defaults
(paper Table II; the per-algorithm differences in :meth:`Config.defaults`).

Converted once at the edge (``cli.make_config``) from an optional JSON file (``--config``),
a run's saved ``config.json`` and the command line; the rest of the stack reads only these
frozen dataclasses.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import typing
from dataclasses import dataclass, field

# ALGORITHMS, the learners of training/ (td3.py, ddpg.py, sac.py): the one list, which the
# command line reads without importing torch
from usvauv_mj.apps.training_scripts import ALGORITHMS, VALIDATION_SEED

__all__ = ["Config", "EnvConfig", "CollectorConfig", "ReplayBufferConfig", "NetworkConfig",
           "OptimConfig", "ExplorationConfig", "LoggerConfig", "ALGORITHMS", "SECTIONS",
           "override", "parse_text", "read_json", "check_depth", "n_members", "n_agents"]

MAX_JSON_BYTES = 16 * 2**20
"""Largest ``--config`` or ``config.json`` read (bytes; a config is a few kB)."""


@dataclass(frozen=True)
class EnvConfig:
    n_auvs: int = 2
    """Number of AUVs (agents), 1..4."""
    sea: str = "extreme"
    """Sea preset: ``ideal`` or ``extreme`` (``usvauv_mj.hydro.seas``)."""
    usv_planner: str = "fim"
    """USV planner: ``fim``, ``fixed_origin``, ``fixed_center``."""
    episode_steps: int = 1000
    """Steps (1 s each) per episode (paper Table II)."""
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
    agent: str = "auvs"
    """Who learns: ``auvs`` (the AUV team: the paper's TD3) or ``usv`` (the USV steered by
    TD3 alone, the paper's TD3-R/S and TD3-R/D, with the AUVs on a frozen policy:
    ``usvauv_mj.wrappers.torchrl_usv.UsvAgentEnv``; ``env.usv_planner``, ``observation``
    and ``action_frame`` are the AUVs' and unused then)."""
    usv_reward: str = "rs"
    """With ``agent = usv``: ``rs`` (sparse: target nodes covered) or ``rd`` (dense: the
    USBL pings' SNR at the USV), ``usvauv_mj.planning.usv_agent``."""
    auv_policy: str = "auto"
    """With ``agent = usv``: the frozen AUV policy, as ``usvauv-mj run --policy`` (``auto``:
    the shipped AUV actor; or an actor file)."""


@dataclass(frozen=True)
class CollectorConfig:
    total_episodes: int = 450
    """Training episodes (paper Table II)."""
    total_frames: int = 0
    """If > 0, stop after this many environment steps instead (tiny budgets)."""
    init_random_frames: int = 1280
    """Transitions collected before learning starts (paper Table II)."""
    frames_per_batch: int = 50
    """Steps collected per round trip with the collector (never across an episode end)."""
    async_collection: bool = True
    """Step the environment in a second process while this one learns (2 cores). The data
    of a chunk are collected with the actor of ≤ 2 chunks earlier; False: in-process, the
    exact paper interleaving when ``frames_per_batch`` = 1."""
    seed: int = 0
    """Seed of the training environment, the exploration noise and the networks."""


@dataclass(frozen=True)
class ReplayBufferConfig:
    size: int = 20_000
    """Replay capacity (paper Table II: 2e4)."""
    batch_size: int = 64
    """Minibatch size (paper Table II)."""


@dataclass(frozen=True)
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
    is the greedy policy at 98 % speed (a residual on the greedy script); or the path of an
    exported actor (``.npz``, e.g. a shipped one) to start from (a warm start: a curriculum
    over N fine-tunes an actor trained at another team size; its layers must match)."""


@dataclass(frozen=True)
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
    """Critic updates per actor/target update (TD3: 2; ``Config.defaults`` gives DDPG 1, and
    SAC, which updates its actor at every step, 1)."""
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
    """``Adam(fused=True)`` (+35 % updates/s in measurements)."""
    num_threads: int = 1
    """torch threads of the learner (a second one gained nothing in measurements)."""


@dataclass(frozen=True)
class ExplorationConfig:
    sigma_init: float = 0.8
    """Gaussian exploration std at the start (paper Table II)."""
    sigma_decay: float = 0.99998
    """Multiplied into sigma at every update (paper Table II)."""
    sigma_min: float = 0.1
    """Floor of sigma (paper Table II)."""


@dataclass(frozen=True)
class LoggerConfig:
    output_dir: str = "runs/td3"
    """Run directory: config, CSV, TensorBoard, checkpoints, exported actor."""
    checkpoint_every_episodes: int = 10
    """Episodes between two resumable checkpoints (``last.pt``)."""
    validation_every_episodes: int = 25
    """Episodes between two deterministic validation rounds (0: never)."""
    validation_episodes: int = 2
    """Episodes per validation round (held-out seeds)."""
    validation_seed: int = VALIDATION_SEED
    """First held-out seed of validation (evaluation uses 200 000+)."""
    validation_metric: str = "ARPT"
    """Validation metric that selects ``best.pt`` (higher is better)."""
    convergence_window: int = 25
    """Moving-average window of the convergence test (paper §IV.D)."""
    convergence_slope_sdr_mbps: float = 0.011
    """``|slope|`` of SDR's moving average (Mbps per episode) below which it counts as flat.
    Paper §IV.D's single 0.2 mixes units (it is why EC, in W, never let the rule fire); each
    metric's threshold here is twice the slope that episode-to-episode noise alone gives a
    flat series: 2 × 0.0124 σ for a 25-episode window (``convergence.noise_slope_std``),
    with σ the spread of the shipped TD3 over 10 evaluation episodes
    (results/training-runs/table.md, N = 2, ESC: SDR ±0.45 Mbps, EC ±55 W, ARPT ±1.01)."""
    convergence_slope_ec_w: float = 1.4
    """``|slope|`` of EC's moving average (W per episode) that counts as flat (2 × 0.0124 × 55 W;
    see ``convergence_slope_sdr_mbps``)."""
    convergence_slope_arpt: float = 0.025
    """``|slope|`` of ARPT's moving average (reward per step, per episode) that counts as flat
    (2 × 0.0124 × 1.01; see ``convergence_slope_sdr_mbps``)."""
    convergence_patience: int = 50
    """Consecutive flat episodes that declare convergence (paper §IV.D)."""
    stop_on_convergence: bool = False
    """End training at convergence (False: run the whole budget, as the paper reports)."""
    tensorboard: bool = True
    """Write TensorBoard scalars beside the CSV (``tb/``)."""
    backends: list = field(default_factory=list)
    """Other logging backends, from ``torchrl.record.loggers``, that get the same scalars:
    ``csv`` (``CSVLogger``, ``csv/``), ``wandb`` (``WandbLogger``), ``mlflow``
    (``MLFlowLogger``); each needs its package, imported only when named
    (``--logger`` sets this and ``tensorboard``; ``train.csv`` is always written)."""
    progress_bar: bool = True
    """tqdm progress bar."""
    eval_video: bool = False
    """At the end of training, film one deterministic episode of the final actor on the
    first evaluation seed (200 000) into ``eval_video.mp4`` and the loggers that take video
    (skipped, with a message, without an offscreen GL backend)."""
    eval_video_frame_rate_hz: float = 10.0
    """Frames per simulated second of the video (1, 2, 5 or 10: the autopilot's ticks; 10
    shows the waves, roll and heave; with ``env.agent = usv`` 2, 5 or 10)."""
    eval_video_steps: int = 0
    """Control steps filmed (0: the whole episode, ``env.episode_steps``)."""
    eval_video_camera: str = "overview"
    """Camera of the video (``overview``, ``usv_track``, ``auv<k>_track``, ``auv<k>_fpv`` or
    ``grid``)."""
    eval_video_size: list = field(default_factory=lambda: [640, 480])
    """Width and height of the video's frames (pixels, even)."""



_BIG = 2**31 - 1
#: The integer fields and their ranges (inclusive), checked in this order.
_INT_RANGES = (
    ("env.episode_steps", 1, 10**6),
    ("collector.total_episodes", 1, 10**7),
    ("collector.total_frames", 0, 10**10),
    ("collector.init_random_frames", 0, 10**10),
    ("collector.frames_per_batch", 1, 10**6),
    ("collector.seed", 0, 2**32 - 1 - 2 * 10**5),
    ("replay_buffer.size", 1, 10**8),
    ("replay_buffer.batch_size", 1, 10**6),
    ("optim.policy_delay", 1, 10**6),
    ("optim.actor_warmup_updates", 0, 10**9),
    ("optim.num_threads", 1, 1024),
    ("logger.checkpoint_every_episodes", 1, _BIG),
    ("logger.validation_every_episodes", 0, _BIG),
    ("logger.validation_episodes", 1, 10**4),
    ("logger.validation_seed", 0, 2**32 - 1 - 10**4),
    ("logger.convergence_window", 1, 10**6),
    ("logger.convergence_patience", 1, 10**7),
    ("logger.eval_video_steps", 0, 10**6),
)
#: The real fields: (name, low, high, low end open), checked in this order.
_FLOAT_RANGES = (
    ("env.reward_scale", 0.0, 1e6, True),
    ("optim.actor_lr", 0.0, 1.0, True),
    ("optim.critic_lr", 0.0, 1.0, True),
    ("optim.alpha_lr", 0.0, 1.0, True),
    ("optim.gamma", 0.0, 1.0, True),
    ("optim.tau", 0.0, 1.0, True),
    ("optim.target_noise_std", 0.0, 10.0, False),
    ("optim.target_noise_clip", 0.0, 10.0, False),
    ("optim.utd_ratio", 0.0, 1000.0, False),
    ("optim.prior_alpha", 0.0, 1e6, True),
    ("exploration.sigma_init", 0.0, 10.0, False),
    ("exploration.sigma_decay", 0.0, 1.0, True),
    ("exploration.sigma_min", 0.0, 10.0, False),
    ("logger.convergence_slope_sdr_mbps", 0.0, 1e9, True),
    ("logger.convergence_slope_ec_w", 0.0, 1e9, True),
    ("logger.convergence_slope_arpt", 0.0, 1e9, True),
)

@dataclass(frozen=True)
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

    @classmethod
    def defaults(cls, algorithm: str) -> Config:
        """The defaults of ``algorithm``: the sections' own (paper Table II) with the
        algorithm's differences, ``optim.policy_delay`` 1 for DDPG and SAC (DDPG updates its
        actor and targets at every step; SAC's update has no delay) and
        ``logger.output_dir`` ``runs/<algorithm>``.

        Raises:
            ValueError: an unknown algorithm.
        """
        if algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm = {algorithm!r}; expected one of "
                             f"{', '.join(ALGORITHMS)}")
        return cls(algorithm=algorithm,
                   optim=OptimConfig(policy_delay=2 if algorithm == "td3" else 1),
                   logger=LoggerConfig(output_dir=f"runs/{algorithm}"))

    def validate(self) -> None:
        """Checks every field's type and range (called after each change of the config).

        Raises:
            ValueError, TypeError: the message names the field (``section.name``), its value
                and what was expected.
        """
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm = {self.algorithm!r}; expected one of "
                             f"{', '.join(ALGORITHMS)}")
        for name, section in SECTIONS.items():
            if not isinstance(getattr(self, name), section):
                raise TypeError(f"{name} = {getattr(self, name)!r}; expected a "
                                f"{section.__name__} (a JSON object in the config file)")
        self._check_ranges()
        self._check_choices()
        self._check_flags_and_logger()
        self._check_task()

    def _field(self, name: str):
        """The value of ``section.name``."""
        sec, leaf = name.split(".")
        return getattr(getattr(self, sec), leaf)

    def _check_ranges(self) -> None:
        """The environment's names and the numbers of :data:`_INT_RANGES` and
        :data:`_FLOAT_RANGES`, then the layer widths."""
        from usvauv_mj.hydro.seas import SEA_PRESETS
        from usvauv_mj.planning.planner import RUN_PLANNERS
        from usvauv_mj.safeio import bounded_int, finite_number

        e = self.env
        bounded_int("env.n_auvs", e.n_auvs, 1, 4)
        if e.sea not in SEA_PRESETS:
            raise ValueError(f"env.sea = {e.sea!r}; expected one of {', '.join(SEA_PRESETS)}")
        if e.usv_planner not in RUN_PLANNERS:
            raise ValueError(f"env.usv_planner = {e.usv_planner!r}; expected one of "
                             f"{', '.join(RUN_PLANNERS)}")
        for name, lo, hi in _INT_RANGES:
            bounded_int(name, self._field(name), lo, hi)
        for name, lo, hi, lo_open in _FLOAT_RANGES:
            finite_number(name, self._field(name), lo, hi, lo_open=lo_open)
        for name in ("network.actor_hidden", "network.critic_hidden"):
            v = self._field(name)
            if not isinstance(v, list) or not v or not all(
                    isinstance(h, int) and not isinstance(h, bool) and 1 <= h <= 4096
                    for h in v):
                raise ValueError(f"{name} = {v!r}; expected a non-empty list of layer widths "
                                 "in 1..4096")

    def _check_choices(self) -> None:
        """The named options and the combinations they allow."""
        from usvauv_mj.planning.usv_agent import USV_REWARDS
        from usvauv_mj.suite.actions import ACTION_FRAMES
        from usvauv_mj.suite.observations import OBSERVATIONS

        e, n, o = self.env, self.network, self.optim
        for name, v, allowed in (("env.observation", e.observation, OBSERVATIONS),
                                 ("env.action_frame", e.action_frame, ACTION_FRAMES),
                                 ("optim.prior", o.prior, ("none", "greedy"))):
            if v not in allowed:
                raise ValueError(f"{name} = {v!r}; expected one of {', '.join(allowed)}")
        if n.actor_init not in ("default", "greedy"):
            if not isinstance(n.actor_init, str) or not n.actor_init.endswith(".npz"):
                raise ValueError(f"network.actor_init = {n.actor_init!r}; expected default, "
                                 "greedy or the path of an exported actor (.npz)")
        for name, v, allowed in (("env.agent", e.agent, ("auvs", "usv")),
                                 ("env.usv_reward", e.usv_reward, USV_REWARDS)):
            if v not in allowed:
                raise ValueError(f"{name} = {v!r}; expected one of {', '.join(allowed)}")
        if not isinstance(e.auv_policy, str) or not e.auv_policy:
            raise ValueError(f"env.auv_policy = {e.auv_policy!r}; expected auto, greedy, "
                             "random or an actor file")
        for name, v in (("network.actor_init", n.actor_init), ("optim.prior", o.prior)):
            if e.agent == "usv" and v == "greedy":
                raise ValueError(f"{name} = 'greedy' is the AUVs' greedy action; env.agent = "
                                 "'usv' has none")
            if v == "greedy" and (self.algorithm == "sac" or e.action_frame != "target"):
                raise ValueError(f"{name} = 'greedy' needs env.action_frame = 'target' and a "
                                 "deterministic actor (td3 or ddpg)")

    def _check_flags_and_logger(self) -> None:
        """The true/false fields, the validation metric and the output folder."""
        lg = self.logger
        for name in ("collector.async_collection", "optim.fused_adam", "network.shared",
                     "logger.stop_on_convergence", "logger.tensorboard",
                     "logger.progress_bar", "logger.eval_video"):
            if not isinstance(self._field(name), bool):
                raise TypeError(f"{name} = {self._field(name)!r}; expected true or false")
        from .log_backends import check_logger_config

        check_logger_config(lg, self.env)
        metrics = ("ARPT", "SDR_Mbps", "EC_W", "SSN") + (("usv_reward",) if self.env.agent
                                                          == "usv" else ())
        if lg.validation_metric not in metrics:
            raise ValueError(f"logger.validation_metric = {lg.validation_metric!r}; expected "
                             f"one of {', '.join(metrics)}")
        if not isinstance(lg.output_dir, str) or not lg.output_dir:
            raise ValueError(f"logger.output_dir = {lg.output_dir!r}; expected a folder path")

    def _check_task(self) -> None:
        """The reward and the task's own options, by the task's own checks."""
        from usvauv_mj.suite.usv_auv import RewardWeights, TaskConfig

        e = self.env
        RewardWeights.with_overrides(e.reward, "env.reward")  # validates it
        own = {"n_auvs", "sea", "usv_planner", "episode_steps", "reward", "random",
               "observation", "action_frame"}
        fields = {f.name for f in dataclasses.fields(TaskConfig)} - own
        if not isinstance(e.task, dict) or set(e.task) - fields:
            raise ValueError(f"env.task = {e.task!r}; expected a dict with keys among "
                             f"{', '.join(sorted(fields))}")
        try:  # the task's own checks (types and ranges of every field)
            TaskConfig(n_auvs=e.n_auvs, sea=e.sea, usv_planner=e.usv_planner,
                       episode_steps=e.episode_steps,
                       reward=RewardWeights.with_overrides(e.reward), **e.task)
        except (ValueError, TypeError) as exc:
            raise type(exc)(f"env.task: {exc}") from None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


SECTIONS = {"env": EnvConfig, "collector": CollectorConfig,
            "replay_buffer": ReplayBufferConfig, "network": NetworkConfig,
            "optim": OptimConfig, "exploration": ExplorationConfig, "logger": LoggerConfig}
"""The config's sections, by the name they have in ``Config`` and in a JSON config."""


LEGACY_KEYS = {("logger", "convergence_slope"): (
    "convergence_slope_sdr_mbps", "convergence_slope_ec_w", "convergence_slope_arpt")}
"""Keys of older configs and the keys that replaced them: ``logger.convergence_slope`` (one
threshold for the three metrics, up to commit 6ff5437) sets the three per-metric ones, so a
run started with it resumes with the rule it ran with."""


def n_members(cfg: Config) -> int:
    """Networks per role: 1 with parameter sharing or for the USV, else one per AUV."""
    return 1 if cfg.network.shared else n_agents(cfg)


def n_agents(cfg: Config) -> int:
    """Agents of the environment: the AUVs, or the USV alone (``env.agent = usv``)."""
    return 1 if cfg.env.agent == "usv" else cfg.env.n_auvs


def field_type(section: str, name: str) -> type:
    """The type (``bool``, ``int``, ``float``, ``str``, ``list`` or ``dict``) of config key
    ``section.name``.

    Raises:
        ValueError: no such key.
    """
    cls = SECTIONS.get(section)
    hints = typing.get_type_hints(cls) if cls is not None else {}
    if name.startswith("_") or name not in hints:
        raise ValueError(f"unknown config key {f'{section}.{name}'!r}")
    return hints[name]


def _typed(key: str, typ: type, value):
    """``value`` (a JSON value) as the field's type ``typ`` (an integer is a valid float).

    Raises:
        TypeError: another type; the message names the key, the value and the type.
    """
    if typ is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        value = float(value) if ok else value
    elif typ is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, typ)
    if not ok:
        raise TypeError(f"{key} = {value!r}; expected {_WHAT[typ]}")
    return value


_WHAT = {bool: "true or false", int: "an integer", float: "a number", str: "a string",
         list: "a JSON list", dict: "a JSON object"}


def override(cfg: Config, data: dict, source: str = "the config file") -> Config:
    """A copy of ``cfg`` with the values of ``data``, a nested dict of JSON values
    (``{"optim": {"tau": 0.005}}``) such as a ``--config`` file or a run's ``config.json``;
    keys starting with ``_`` are comments. The copy is validated as a whole.

    Raises:
        ValueError, TypeError: an unknown key, a value of the wrong type or out of range (the
            message names ``section.key``).
    """
    if not isinstance(data, dict):
        raise TypeError(f"{source} = {data!r}; expected a JSON object")
    top = {}
    for key, value in data.items():
        if key.startswith("_"):
            continue
        if key == "algorithm":
            top[key] = _typed(key, str, value)
            continue
        if key not in SECTIONS:
            raise ValueError(f"unknown config key {key!r} in {source}; expected "
                             f"algorithm, {', '.join(SECTIONS)}")
        if not isinstance(value, dict):
            raise TypeError(f"{key} = {value!r}; expected a JSON object of "
                            f"{SECTIONS[key].__name__} fields")
        changes = {}
        for leaf, v in value.items():
            if leaf.startswith("_"):
                continue
            if (key, leaf) in LEGACY_KEYS:  # a run made before the key was split
                v = _typed(f"{key}.{leaf}", float, v)
                changes.update({new: v for new in LEGACY_KEYS[key, leaf]
                                if new not in value})
                continue
            changes[leaf] = _typed(f"{key}.{leaf}", field_type(key, leaf), v)
        top[key] = dataclasses.replace(getattr(cfg, key), **changes)
    return dataclasses.replace(cfg, **top)


_TRUE, _FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")


def parse_text(key: str, text: str):
    """The value of config key ``key`` (``section.name``) written as ``text`` on the command
    line, converted by the field's type: ``true``/``false`` for a flag, ``1e-4`` for a number,
    ``ideal`` for a string (a JSON-quoted ``"ideal"`` too), JSON for a list or a dict.

    Raises:
        ValueError: an unknown key or a text that is not of the field's type (the message
            names the key, the text and what was expected).
    """
    section, dot, name = key.partition(".")
    if not dot or "." in name:
        raise ValueError(f"unknown config key {key!r}; expected section.name, e.g. "
                         "optim.tau")
    typ = field_type(section, name)
    t = text.strip()
    if typ is bool:
        if t.lower() in _TRUE + _FALSE:
            return t.lower() in _TRUE
    elif typ is int:
        try:
            return int(t)
        except ValueError:
            try:  # 2e4 is an integer too
                f = float(t)
            except ValueError:
                f = math.nan
            if math.isfinite(f) and f.is_integer():
                return int(f)
    elif typ is float:
        try:
            return float(t)
        except ValueError:
            pass
    elif typ is str:
        if t.startswith('"'):
            try:
                value = json.loads(t)
            except json.JSONDecodeError as exc:
                raise ValueError(f"{key} = {text!r}: not a valid JSON string ({exc})") \
                    from None
            if isinstance(value, str):
                return value
        else:
            return text
    else:
        try:
            value = json.loads(t)
        except (json.JSONDecodeError, RecursionError) as exc:
            why = exc if isinstance(exc, json.JSONDecodeError) else "nested too deep"
            raise ValueError(f"{key} = {text[:80]!r}: not valid JSON ({why}); expected "
                             f"{_WHAT[typ]}") from None
        return _typed(key, typ, check_depth(value, key))
    raise ValueError(f"{key} = {text!r}; expected {_WHAT[typ]}")


MAX_JSON_DEPTH = 32
"""Deepest nesting of lists and objects a config value may have (a config has 2 levels, a
``env.task`` value a few more); deeper would exhaust the recursion of the checks."""


def check_depth(value, what: str, limit: int = MAX_JSON_DEPTH):
    """``value`` (parsed JSON) if it is nested at most ``limit`` deep.

    Raises:
        ValueError: deeper (the message names ``what``).
    """
    stack = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        if isinstance(v, dict | list):
            if depth > limit:
                raise ValueError(f"{what} is nested more than {limit} levels deep; a config "
                                 "has two")
            stack += [(x, depth + 1) for x in (v.values() if isinstance(v, dict) else v)]
    return value


def read_json(path: str, what: str) -> dict:
    """The JSON document in ``path``; ``what`` names it in the errors.

    Raises:
        FileNotFoundError, OSError, ValueError: missing, unreadable or not JSON.
    """
    if os.path.isdir(path):
        raise IsADirectoryError(f"{what} {path!r} is a folder, not a JSON file")
    try:
        size = os.path.getsize(path)
        if size > MAX_JSON_BYTES:
            raise ValueError(f"{what} {path!r} is {size} bytes; a config is at most "
                             f"{MAX_JSON_BYTES} bytes")
        with open(path, encoding="utf-8") as f:
            return check_depth(json.load(f), f"{what} {path!r}")
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} {path!r} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise OSError(f"cannot read {what} {path!r}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} {path!r} is not valid JSON: {exc}") from None
    except RecursionError:  # [[[[...]]]]: Python's parser recurses per level
        raise ValueError(f"{what} {path!r} is nested too deep to be a config (a config "
                         "has two levels)") from None

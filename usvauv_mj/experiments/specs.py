"""Declarative specs of the paper's experiments: one per table or figure (``usvauv-mj experiment``).

An :class:`ExperimentSpec` is a list of :class:`Condition` rows (one training configuration
each: algorithm x sea x N x reward weights x USV planner x planner options), trained once per
seed, evaluated on held-out episodes, aggregated over seeds and drawn. A trial is one
(condition, seed): its identity is a hash of everything that changes its result, so two
artefacts that need the same training run (``table3``'s TD3 in the extreme sea is also
``table4``'s N = 2, ``fig5``'s energy x 1 and ``table6``'s nit 24) share one trial directory.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace

__all__ = [
    "ALGORITHMS",
    "Budget",
    "parse_budget",
    "parse_seeds",
    "TrialSpec",
    "Condition",
    "ExperimentSpec",
    "SPECS",
    "spec_names",
    "get_spec",
    "resolve",
    "projected_cost_s",
    "STEPS_PER_S_LEARNING",
]

ALGORITHMS = ("td3", "ddpg", "sac")
SEA_LABEL = {"ideal": "ISC", "extreme": "ESC"}

STEPS_PER_S_LEARNING = 102.0
"""Env steps per second while learning, TD3 with the paper's settings, N = 2, on the 2-core
development machine as last measured (``usvauv-mj bench train`` on 2026-12-17, idle:
102 steps/s, 73 min for 450 x 1000 steps; the day before 76 steps/s, 99 min; earlier
261 steps/s, 28.8 min: that shared machine's speed varies;
``training/results/shared/bench_train.txt``). The basis of
``--list``'s projected cost; a trial then holds both cores. Early in training many episodes
end before 1000 steps, so the projection is an upper bound."""
EVAL_STEPS_PER_S = 117.0
"""Env steps per second of a deterministic evaluation episode, N = 2, on the development
machine as last measured (``usvauv-mj bench env`` on 2026-12-17, idle: 8.53 ms per step,
117 x real time; the same command gave 2.99 ms per step on a faster machine
(docs/measurements.md), and 14.8 ms on a busy one)."""
STARTUP_S = 30.0
"""Seconds a trial spends before its first step (imports, kernels, env) on the loaded 2-core
machine (measured: a 60-step smoke trial took 31 s of wall time inside the script)."""

# defaults the specs normalise away, so that a condition equal to the default configuration
# hashes to the default trial (FimPlannerConfig: criterion aopt, nit 24; RewardWeights())
_PLANNER_DEFAULTS = {"criterion": "aopt", "nit": 24}
_REWARD_DEFAULTS = {"target_distance": 0.6, "overflow": 0.05, "transmission": 12.0,
                    "energy": 2.5e-4, "collision": 6.0, "collision_range_m": 12.0,
                    "border": 0.1, "failure": 100.0, "approach": "progress"}


@dataclass(frozen=True)
class Budget:
    """How much every trial trains and every evaluation plays (``--budget``)."""

    name: str
    """``paper``, ``smoke`` or ``<K>-episodes``."""
    episodes: int
    """Training episodes per trial."""
    steps_per_episode: int = 1000
    """Steps (1 s) per training and evaluation episode."""
    eval_episodes: int = 10
    """Held-out evaluation episodes per trial (the seed's value is their mean)."""
    learning_starts: int | None = None
    """Random transitions before the first update (None: the config's 1280)."""
    sync: bool = False
    """Collect in the learner's process (1 CPU) instead of a second process (2 CPUs)."""
    checkpoint_every: int | None = None
    """Episodes between two resumable checkpoints (None: the config's 10)."""

    def __post_init__(self) -> None:
        for name in ("episodes", "steps_per_episode", "eval_episodes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"budget {name} = {v!r}; expected an integer >= 1")
        for name in ("learning_starts", "checkpoint_every"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise ValueError(f"budget {name} = {v!r}; expected None or an integer >= 1")
        if not isinstance(self.sync, bool):
            raise ValueError(f"budget sync = {self.sync!r}; expected True or False")

    @property
    def cpus_per_trial(self) -> int:
        """CPUs a training trial holds: the learner, plus the collector's process."""
        return 1 if self.sync else 2

    def train_argv(self) -> list[str]:
        """The budget's options of ``python -m training.td3`` (a new run)."""
        argv = ["--episodes", str(self.episodes),
                "--steps-per-episode", str(self.steps_per_episode)]
        if self.learning_starts is not None:
            argv += ["--learning-starts", str(self.learning_starts)]
        if self.checkpoint_every is not None:
            argv += ["--checkpoint-every", str(self.checkpoint_every)]
        if self.sync:
            argv += ["--sync"]
        return argv

    def describe(self) -> str:
        """One line for every table and figure."""
        tag = "the paper's budget" if self.name == "paper" else f"budget {self.name}"
        return (f"{tag}: {self.episodes} training episodes x {self.steps_per_episode} steps "
                f"per seed, evaluation {self.eval_episodes} episodes x "
                f"{self.steps_per_episode} steps per seed")

    def identity(self) -> dict:
        """What of the budget changes a trial's result."""
        return dict(episodes=self.episodes, steps=self.steps_per_episode,
                    learning_starts=self.learning_starts, sync=self.sync)


PAPER_BUDGET = Budget("paper", episodes=450)
SMOKE_BUDGET = Budget("smoke", episodes=2, steps_per_episode=25, eval_episodes=2,
                      learning_starts=20, sync=True, checkpoint_every=1)
MAX_EPISODES = 100_000


def parse_budget(text: str) -> Budget:
    """``paper`` (450 x 1000, the default), ``smoke`` (seconds, for tests) or an episode count.

    Raises:
        ValueError: anything else (the message says what is expected).
    """
    t = str(text).strip().lower()
    if t == "paper":
        return PAPER_BUDGET
    if t == "smoke":
        return SMOKE_BUDGET
    try:
        k = int(t)
    except ValueError:
        raise ValueError(f"--budget {text!r}; expected paper, smoke or a number of training "
                         f"episodes (1..{MAX_EPISODES})") from None
    if not 1 <= k <= MAX_EPISODES:
        raise ValueError(f"--budget {text!r}; expected a number of training episodes in "
                         f"1..{MAX_EPISODES}")
    return Budget(f"{k}-episodes", episodes=k)


def parse_seeds(text: str) -> tuple[int, ...]:
    """``K`` (seeds 0..K-1) or an explicit comma-separated list (``0,3,7``).

    Raises:
        ValueError: not a count in 1..100 nor a list of distinct seeds in 0..2**31-1.
    """
    t = str(text).strip()
    parts = [p.strip() for p in t.split(",")]
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise ValueError(f"--seeds {text!r}; expected a count (e.g. 3) or a comma-separated "
                         "list of seeds (e.g. 0,1,2)") from None
    if len(values) == 1 and "," not in t:
        k = values[0]
        if not 1 <= k <= 100:
            raise ValueError(f"--seeds {text!r}; expected a count in 1..100 (or a list)")
        return tuple(range(k))
    if any(not 0 <= v < 2**31 for v in values) or len(set(values)) != len(values):
        raise ValueError(f"--seeds {text!r}; expected distinct seeds in 0..{2**31 - 1}")
    return tuple(values)


def _items(d: dict, defaults: dict) -> tuple:
    """Sorted (key, value) pairs of ``d`` without those equal to their default."""
    return tuple(sorted((k, v) for k, v in d.items() if defaults.get(k, object()) != v))


@dataclass(frozen=True)
class TrialSpec:
    """One training configuration (a trial once a seed is set)."""

    algorithm: str = "td3"
    sea: str = "extreme"
    n_auvs: int = 2
    planner: str = "fim"
    planner_options: tuple = ()
    """(key, value) pairs of the planner's options (``criterion``, ``nit``), defaults dropped."""
    reward: tuple = ()
    """(key, value) pairs of ``RewardWeights`` overrides, defaults dropped."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm = {self.algorithm!r}; expected one of "
                             f"{', '.join(ALGORITHMS)}")
        if self.sea not in SEA_LABEL:
            raise ValueError(f"sea = {self.sea!r}; expected ideal or extreme")
        if isinstance(self.n_auvs, bool) or not isinstance(self.n_auvs, int) or not (
                1 <= self.n_auvs <= 4):
            raise ValueError(f"n_auvs = {self.n_auvs!r}; expected an integer in 1..4")
        if not isinstance(self.planner, str) or not self.planner:
            raise ValueError(f"planner = {self.planner!r}; expected a USV planner's name")
        opts, reward = dict(self.planner_options), dict(self.reward)
        if set(opts) - set(_PLANNER_DEFAULTS):
            raise ValueError(f"planner_options = {opts!r}; expected keys among "
                             f"{', '.join(_PLANNER_DEFAULTS)}")
        if set(reward) - set(_REWARD_DEFAULTS):
            raise ValueError(f"reward = {reward!r}; expected RewardWeights fields among "
                             f"{', '.join(_REWARD_DEFAULTS)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not (
                0 <= self.seed < 2**31):
            raise ValueError(f"seed = {self.seed!r}; expected an integer in 0..{2**31 - 1}")
        object.__setattr__(self, "planner_options", _items(opts, _PLANNER_DEFAULTS))
        object.__setattr__(self, "reward", _items(reward, _REWARD_DEFAULTS))

    def identity(self, budget: Budget) -> dict:
        return dict(algorithm=self.algorithm, sea=self.sea, n_auvs=self.n_auvs,
                    planner=self.planner, planner_options=dict(self.planner_options),
                    reward=dict(self.reward), seed=self.seed, budget=budget.identity())

    def key(self, budget: Budget) -> str:
        """12 hex digits of the SHA-256 of :meth:`identity`."""
        blob = json.dumps(self.identity(budget), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:12]

    def dirname(self, budget: Budget) -> str:
        """``td3-extreme-n2-fim-s0-<key>``: readable, and unique by the key."""
        return (f"{self.algorithm}-{self.sea}-n{self.n_auvs}-{self.planner}-s{self.seed}-"
                f"{self.key(budget)}")

    def train_argv(self, budget: Budget, output_dir: str) -> list[str]:
        """Options of a new run of ``python -m training.<algorithm>``."""
        argv = ["--n-auvs", str(self.n_auvs), "--sea", self.sea, "--planner", self.planner,
                "--seed", str(self.seed), "--output-dir", output_dir, "--no-progress",
                *budget.train_argv()]
        if self.planner_options:
            task = {"planner_kwargs": dict(self.planner_options)}
            argv += ["--set", "env.task=" + json.dumps(task, sort_keys=True)]
        if self.reward:
            argv += ["--set", "env.reward=" + json.dumps(dict(self.reward), sort_keys=True)]
        return argv

    def eval_argv(self, budget: Budget, actor: str, out: str) -> list[str]:
        """Options of ``python -m training.evaluate`` for this trial's final actor."""
        argv = ["--policy", actor, "--scripted", "--n-auvs", str(self.n_auvs),
                "--seas", self.sea, "--planner", self.planner,
                "--episodes", str(budget.eval_episodes),
                "--steps", str(budget.steps_per_episode), "--no-progress", "--out", out]
        opts = dict(self.planner_options)
        if "criterion" in opts:
            argv += ["--criterion", str(opts["criterion"])]
        if "nit" in opts:
            argv += ["--nit", str(opts["nit"])]
        if self.reward:
            argv += ["--reward", json.dumps(dict(self.reward), sort_keys=True)]
        return argv


@dataclass(frozen=True)
class Condition:
    """One row of a table (or one point of a figure): a trial configuration, all seeds."""

    label: str
    trial: TrialSpec
    x: float | None = None
    """The swept value of a figure (weight factor, N, nit), if any."""
    paper: dict = field(default_factory=dict)
    """The paper's numbers for this row, by column (``SDR (Mbps)``: ``"11.20±1.93"``)."""
    trace: bool = False
    """Also record one traced episode (positions, criterion, positioning error per step)."""
    trace_criteria: tuple[str, ...] = ()
    """USV criteria under which the traced episode is played again: the same trained actor,
    the USV planning on that criterion instead of the trial's own (Fig. 8's -det J)."""


@dataclass(frozen=True)
class ExperimentSpec:
    """One artefact of the paper: its grid, its evaluation and what it draws."""

    name: str
    title: str
    paper_ref: str
    conditions: tuple[Condition, ...] = ()
    table: bool = True
    """Write ``table.md`` / ``table.csv`` (mean ± std over seeds, n)."""
    figures: tuple[str, ...] = ()
    """Figure kinds of :mod:`usvauv_mj.experiments.figures`."""
    comparisons: tuple[tuple[str, str], ...] = ()
    """Paired (a, b) row labels where the paper claims a beats b."""
    paired_metrics: tuple[str, ...] = ("ARPT", "SDR (Mbps)", "SSN")
    """The metrics of those comparisons (columns of the table)."""
    x_label: str = ""

    def trials(self, seeds: tuple[int, ...]) -> list[tuple[Condition, TrialSpec]]:
        return [(c, replace(c.trial, seed=s)) for c in self.conditions for s in seeds]


# -- the paper's numbers (paper.tex, Tables III-VI) --------------------------------------------
def _paper(sdr, ec, arpt, ssn, traj=None) -> dict:
    d = {"SDR (Mbps)": sdr, "EC (W)": ec, "ARPT": arpt, "SSN": ssn}
    if traj:
        d["Trajectory lengths (m)"] = traj
    return d


_T3 = {  # Table III
    ("td3", "ideal"): _paper("11.20±1.93", "138.19±3.80", "-60.69±7.81", "47.0±5.52",
                             "(1354±75, 1340±45)"),
    ("td3", "extreme"): _paper("10.78±1.70", "147.81±5.09", "-62.95±8.60", "45.4±6.81",
                               "(1389±38, 1371±34)"),
    ("ddpg", "ideal"): _paper("6.63±0.97", "73.72±1.11", "-80.70±6.94", "30.8±3.97",
                              "(1138±41, 1089±63)"),
    ("ddpg", "extreme"): _paper("6.35±1.57", "77.23±0.89", "-82.28±7.41", "29.6±4.91",
                                "(1108±34, 1095±42)"),
    ("sac", "ideal"): _paper("5.97±2.66", "111.57±13.23", "-87.86±13.10", "27.2±7.35",
                             "(1156±89, 1171±78)"),
    ("sac", "extreme"): _paper("5.58±2.35", "117.76±17.30", "-89.58±15.22", "25.0±6.62",
                               "(1132±94, 1109±62)"),
}
_T4 = {  # Table IV
    1: _paper("5.94±1.03", "111.47±5.79", "-23.87±3.27", "26.8±1.04", "(1309±91)"),
    2: _T3[("td3", "extreme")],
    3: _paper("16.39±2.90", "139.72±4.18", "-78.26±7.84", "70.3±12.45",
              "(1418±108, 1452±72, 1380±71)"),
    4: _paper("21.02±2.94", "124.83±6.63", "-92.21±7.51", "88.7±13.74",
              "(1445±125, 1407±159, 1512±153, 1420±86)"),
}
_T5 = {  # Table V
    "fim": _paper("10.78±1.70", "147.81±5.09", "-62.95±8.60", "45.4±6.81"),
    "td3_rs": _paper("9.28±2.74", "154.14±9.40", "-65.89±9.45", "39.0±10.35"),
    "td3_rd": _paper("10.47±2.23", "150.37±9.51", "-64.38±8.25", "44.9±8.41"),
}
_T6 = {  # Table VI
    6: _paper("8.67±2.29", "156.31±9.23", "-67.51±10.32", "37.3±7.93"),
    12: _paper("10.08±1.66", "155.45±6.25", "-65.64±6.30", "43.0±6.82"),
    18: _paper("10.40±1.88", "149.92±9.11", "-63.81±7.56", "44.5±6.68"),
    24: _paper("10.82±2.10", "152.17±7.56", "-62.09±8.81", "46.3±7.57"),
}

FIG9_AUVS = {  # paper §IV, the Fig. 9 configurations: AUVs and the paper's optimum (m)
    2: (((25.0, 93.0), (95.0, 40.0)), (28.67, 46.01)),
    3: (((20.0, 90.0), (95.0, 45.0), (30.0, 14.0)), (39.50, 33.45)),
    4: (((36.0, 93.0), (65.0, 54.0), (15.0, 19.0), (92.0, 26.0)), (43.77, 40.17)),
}

ENERGY_FACTORS = (0.25, 0.5, 1.0, 2.0)
SAFETY_FACTORS = (0.1, 0.3, 1.0, 3.0, 10.0)
NITS = (6, 12, 18, 24)


def _label(alg: str, sea: str) -> str:
    return f"{alg.upper()} ({SEA_LABEL[sea]})"


def _td3(**kw) -> TrialSpec:
    return TrialSpec(algorithm="td3", sea="extreme", **kw)


def _planners() -> tuple[str, ...]:
    """Table V's USV planners: FIM, the two fixed USVs, and the RL USVs where the runner has
    them (``td3_rs``, ``td3_rd``)."""
    from usvauv_mj.runner import RUN_PLANNERS

    order = ("fim", "td3_rs", "td3_rd", "fixed_center", "fixed_origin")
    return tuple(p for p in order if p in RUN_PLANNERS)


def _build() -> dict[str, ExperimentSpec]:
    specs = {}
    specs["table3"] = ExperimentSpec(
        "table3", "RL algorithms in the ideal and the extreme sea (Table III, Fig. 4)",
        "Table III, Fig. 4",
        tuple(Condition(_label(a, s), TrialSpec(algorithm=a, sea=s), paper=_T3[(a, s)])
              for a in ALGORITHMS for s in ("ideal", "extreme")),
        figures=("curves",),
        comparisons=(("TD3 (ISC)", "DDPG (ISC)"), ("TD3 (ISC)", "SAC (ISC)"),
                     ("TD3 (ESC)", "DDPG (ESC)"), ("TD3 (ESC)", "SAC (ESC)")))
    specs["fig5"] = ExperimentSpec(
        "fig5", "Energy weight x 0.25 / 0.5 / 1 / 2, TD3, N = 2, extreme sea (Fig. 5)",
        "Fig. 5",
        tuple(Condition(f"energy x {k:g}", _td3(reward={"energy": 2.5e-4 * k}), x=k)
              for k in ENERGY_FACTORS),
        figures=("sweep",), x_label="energy weight factor")
    specs["fig6"] = ExperimentSpec(
        "fig6", "Safety weight x 0.1 ... 10, TD3, N = 2, extreme sea (Fig. 6)", "Fig. 6",
        tuple(Condition(f"safety x {k:g}", _td3(reward={"collision": 6.0 * k,
                                                        "border": 0.1 * k}), x=k)
              for k in SAFETY_FACTORS),
        figures=("sweep",), x_label="safety weight factor")
    specs["table4"] = ExperimentSpec(
        "table4", "Team size N = 1..4, TD3, extreme sea (Table IV, Fig. 7)", "Table IV, Fig. 7",
        tuple(Condition(f"N={n}", _td3(n_auvs=n), x=n, paper=_T4[n]) for n in range(1, 5)),
        figures=("bars",), x_label="N (AUVs)")
    specs["fig8"] = ExperimentSpec(
        "fig8", "The FIM criterion over an episode, N = 2, 3, 4 (Fig. 8; aopt and the paper's "
        "-det J)", "Fig. 8",
        tuple(Condition(f"N={n}", _td3(n_auvs=n), x=n, trace=True, trace_criteria=("paper",))
              for n in (2, 3, 4)),
        table=False, figures=("criterion",))
    specs["fig9"] = ExperimentSpec(
        "fig9", "FIM maps with their optima, N = 2, 3, 4 (Fig. 9)", "Fig. 9", (),
        table=False, figures=("fim_maps",))
    specs["fig10"] = ExperimentSpec(
        "fig10", "Trajectories in three time windows, TD3, N = 2, extreme sea (Fig. 10)",
        "Fig. 10", (Condition("TD3 (ESC)", _td3(), trace=True),),
        table=False, figures=("trajectories",))
    planners = _planners()
    specs["table5"] = ExperimentSpec(
        "table5", "USV planners, TD3, N = 2, extreme sea (Table V, Fig. 11)", "Table V, Fig. 11",
        tuple(Condition(f"TD3 {p} (ESC)", _td3(planner=p), paper=_T5.get(p, {}), trace=True)
              for p in planners),
        figures=("positioning",),
        comparisons=tuple(("TD3 fim (ESC)", f"TD3 {p} (ESC)") for p in planners if p != "fim"),
        paired_metrics=("positioning error (m)", "ARPT", "SDR (Mbps)", "SSN"))
    specs["table6"] = ExperimentSpec(
        "table6", "FIM optimisation iterations nit = 6 / 12 / 18 / 24, TD3, N = 2, extreme sea "
        "(Table VI, Fig. 12)", "Table VI, Fig. 12",
        tuple(Condition(f"nit={k}", _td3(planner_options={"nit": k}), x=k, paper=_T6[k],
                        trace=True) for k in NITS),
        figures=("positioning_bars",), x_label="nit",
        comparisons=tuple(("nit=24", f"nit={k}") for k in NITS if k != 24),
        paired_metrics=("positioning error (m)", "ARPT", "SDR (Mbps)", "SSN"))
    return specs


SPECS: dict[str, ExperimentSpec] = {}
"""Every artefact's spec by name, built on first use (``table5`` asks the runner which USV
planners exist)."""


def _specs() -> dict[str, ExperimentSpec]:
    if not SPECS:
        SPECS.update(_build())
    return SPECS


def spec_names() -> tuple[str, ...]:
    """Every artefact, then ``all``."""
    return (*_specs(), "all")


def get_spec(name: str) -> ExperimentSpec:
    """The spec named ``name``.

    Raises:
        ValueError: an unknown name (the message lists the known ones).
    """
    specs = _specs()
    if name not in specs:
        raise ValueError(f"unknown experiment {name!r}; known: {', '.join(spec_names())}")
    return specs[name]


def resolve(name: str) -> list[ExperimentSpec]:
    """``[spec]``, or every spec for ``all``."""
    if name == "all":
        return list(_specs().values())
    return [get_spec(name)]


def projected_cost_s(specs: list[ExperimentSpec], budget: Budget, seeds: tuple[int, ...],
                     cpus: int) -> tuple[int, float]:
    """Distinct trials of ``specs`` and their projected wall time on ``cpus`` CPUs of this
    machine (s): training at :data:`STEPS_PER_S_LEARNING`, evaluation at
    :data:`EVAL_STEPS_PER_S`, trials ``cpus // cpus_per_trial`` at a time."""
    trials = {t.key(budget): t for s in specs for _, t in s.trials(seeds)}
    steps = budget.episodes * budget.steps_per_episode
    eval_steps = budget.eval_episodes * budget.steps_per_episode
    per_trial = STARTUP_S + steps / STEPS_PER_S_LEARNING
    per_eval = eval_steps / EVAL_STEPS_PER_S
    slots = max(1, cpus // budget.cpus_per_trial)
    total = math.ceil(len(trials) / slots) * per_trial + len(trials) * per_eval / max(1, cpus)
    return len(trials), total

"""Declarative specs of the paper's experiments: one per table or figure (``usvauv-mj experiment``).

Two kinds of artefact:

- **Training grids** (Tables III and IV, Figs. 4-7, the project's shared-TD3 recipe): an
  :class:`ExperimentSpec` lists :class:`Condition` rows (one training configuration each:
  algorithm x sea x N x reward weights x USV planner x planner options x recipe), trained once
  per seed, evaluated on held-out episodes beside the greedy and random baselines, aggregated
  over seeds and drawn. A trial is one (condition, seed): its identity is a hash of everything
  that changes its result, so two artefacts that need the same training run (``table3``'s TD3
  in the extreme sea is also ``table4``'s N = 2 and ``fig5``'s energy x 1) share one trial.
- **Evaluation-only artefacts** (Tables V and VI, Figs. 8 and 10-12): :class:`EvalRow` rows
  that play one trained actor (the shipped one by default) on the same held-out seeds, the USV
  planner, its options or N the only thing that changes between rows; nothing is trained.

Seeds: a training run draws its episodes from ``RandomState(seed)`` (seeds 0, 1, 2, ...),
validation plays seeds 100 000 + i, and every evaluation (of a trial or of an evaluation-only
row) plays seeds 200 000 + i, i < 10 000: the three ranges are disjoint.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from dataclasses import dataclass, field, replace

from usvauv_mj.apps.training_scripts import ALGORITHMS, EVAL_SEED, SEA_LABEL

__all__ = [
    "ALGORITHMS",
    "EVAL_SEED",
    "Budget",
    "EvalBudget",
    "EvalRow",
    "RECIPES",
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
    "projected_eval_cost_s",
    "eval_budget",
    "recipe_path",
    "STEPS_PER_S_LEARNING",
]

BASELINES = ("greedy", "random")
"""The scripted AUV policies evaluated beside every trial's actor on the same episodes."""
RECIPES = {"shared_prior": "td3_shared_prior.json", "target_frame": "td3_target_frame.json"}
"""Training recipes (``training/config/<file>``, the training script's ``--config``): the
project's shared TD3 with a greedy prior, the recipe of the shipped actors; the paper's
independent learners with the heading in the target frame (the ``frame`` ablation)."""

STEPS_PER_S_LEARNING = 274.0
"""Env steps per second while learning, TD3 with the paper's settings, N = 2, on the 2-core
development machine as last measured (``usvauv-mj bench train`` on 2026-12-23, the median of
3 rounds: 274 steps/s, 27 min for 450 x 1000 steps; ``docs/results/bench_train.txt``; on
2026-12-17, before the compiled planner, ping and control step, 102 steps/s: that shared
machine's speed also varies). The basis of ``--list``'s projected cost; a trial then holds
both cores. Early in training many episodes end before 1000 steps, so the projection is an
upper bound."""
EVAL_STEPS_PER_S = 318.0
"""Env steps per second of a deterministic evaluation episode, N = 2, on the development
machine as last measured (``usvauv-mj bench env`` on 2026-12-23: 3.15 ms per full step,
``docs/results/bench_env.txt``; 8.53 ms on 2026-12-17 before the compiled kernels)."""
STARTUP_S = 30.0
"""Seconds a trial spends before its first step (imports, kernels, env) on the loaded 2-core
machine (measured: a 60-step smoke trial took 31 s of wall time inside the script)."""


@functools.cache
def _planner_defaults() -> dict:
    """The FIM planner options a spec may set, with the library's defaults
    (:class:`~usvauv_mj.planning.planner.FimPlannerConfig`): a condition equal to them is
    normalised away, so that it hashes to the default trial."""
    from usvauv_mj.planning.planner import FimPlannerConfig

    c = FimPlannerConfig()
    return {"criterion": c.criterion, "nit": c.nit}


@functools.cache
def _reward_defaults() -> dict:
    """The reward's fields with the library's defaults
    (:class:`~usvauv_mj.suite.reward.RewardWeights`), normalised away as
    :func:`_planner_defaults`."""
    from usvauv_mj.suite.reward import RewardWeights

    return dataclasses.asdict(RewardWeights())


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

    @property
    def tag(self) -> str:
        """The budget's folder in the records tree: ``smoke``, else ``<episodes>x<steps>``."""
        return "smoke" if self.name == "smoke" else f"{self.episodes}x{self.steps_per_episode}"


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
    if k == PAPER_BUDGET.episodes:  # the paper's budget by its number: the same trials
        return PAPER_BUDGET
    return Budget(f"{k}-episodes", episodes=k)


@dataclass(frozen=True)
class EvalBudget:
    """How an evaluation-only artefact plays each row: ``episodes`` episodes of ``steps``
    steps on the held-out seeds ``first_seed`` .. ``first_seed + episodes - 1``, the same for
    every row (paired)."""

    episodes: int = 20
    """Episodes per row (the paired seeds; >= 20 for the paper's artefacts)."""
    steps: int = 1000
    """Steps (1 s) per episode."""
    first_seed: int = EVAL_SEED

    def __post_init__(self) -> None:
        for name, hi in (("episodes", 10_000), ("steps", 100_000)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
                raise ValueError(f"evaluation {name} = {v!r}; expected an integer in 1..{hi}")
        if self.first_seed != EVAL_SEED:
            raise ValueError(f"evaluation first_seed = {self.first_seed!r}; expected "
                             f"{EVAL_SEED} (the held-out range)")

    @property
    def tag(self) -> str:
        """Its folder in the records tree: ``<episodes>x<steps>``."""
        return f"{self.episodes}x{self.steps}"

    def describe(self) -> str:
        return (f"{self.episodes} paired episodes x {self.steps} steps per row, held-out "
                f"seeds {self.first_seed}..{self.first_seed + self.episodes - 1}")


def eval_budget(budget: Budget, episodes: int | None = None) -> EvalBudget:
    """The evaluation of an evaluation-only artefact under ``--budget`` (its steps per
    episode: 1000, or the smoke budget's 25) and ``--episodes`` (default 20; smoke 2).

    Raises:
        ValueError: a bad episode count.
    """
    default = 2 if budget.name == "smoke" else 20
    return EvalBudget(episodes=default if episodes is None else episodes,
                      steps=budget.steps_per_episode)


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


def recipe_path(name: str):
    """The config file of recipe ``name`` (``training/config/``).

    Raises:
        ValueError: an unknown recipe; FileNotFoundError: its file is missing.
    """
    from pathlib import Path

    from usvauv_mj.apps.training_scripts import training_dir

    if name not in RECIPES:
        raise ValueError(f"recipe {name!r}; expected one of {', '.join(RECIPES)}")
    path = Path(training_dir()[0]) / "config" / RECIPES[name]
    if not path.is_file():
        raise FileNotFoundError(f"the recipe {name!r} needs {path}, which is missing")
    return path


_RECIPE_SHA: dict[str, str] = {}


def recipe_sha256(name: str) -> str:
    """12 hex digits of the SHA-256 of recipe ``name``'s settings (its JSON without the
    ``_comment``, keys sorted): a changed recipe is a new trial, a changed comment is not."""
    if name not in _RECIPE_SHA:
        data = json.loads(recipe_path(name).read_text(encoding="utf-8"))
        data.pop("_comment", None)
        blob = json.dumps(data, sort_keys=True).encode()
        _RECIPE_SHA[name] = hashlib.sha256(blob).hexdigest()[:12]
    return _RECIPE_SHA[name]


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
    recipe: str = ""
    """A training recipe of :data:`RECIPES` (``--config`` of the training script), or ``""``
    for the training defaults: the paper's Table II settings."""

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
        if set(opts) - set(_planner_defaults()):
            raise ValueError(f"planner_options = {opts!r}; expected keys among "
                             f"{', '.join(_planner_defaults())}")
        if set(reward) - set(_reward_defaults()):
            raise ValueError(f"reward = {reward!r}; expected RewardWeights fields among "
                             f"{', '.join(_reward_defaults())}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not (
                0 <= self.seed < 2**31):
            raise ValueError(f"seed = {self.seed!r}; expected an integer in 0..{2**31 - 1}")
        if self.recipe and self.recipe not in RECIPES:
            raise ValueError(f"recipe = {self.recipe!r}; expected '' (the paper's settings) or "
                             f"one of {', '.join(RECIPES)}")
        object.__setattr__(self, "planner_options", _items(opts, _planner_defaults()))
        object.__setattr__(self, "reward", _items(reward, _reward_defaults()))

    def identity(self, budget: Budget) -> dict:
        out = dict(algorithm=self.algorithm, sea=self.sea, n_auvs=self.n_auvs,
                   planner=self.planner, planner_options=dict(self.planner_options),
                   reward=dict(self.reward), seed=self.seed, budget=budget.identity())
        if self.recipe:  # absent for the paper's settings: the keys of earlier trials hold
            out["recipe"] = {"name": self.recipe, "sha256": recipe_sha256(self.recipe)}
        return out

    def key(self, budget: Budget) -> str:
        """12 hex digits of the SHA-256 of :meth:`identity`."""
        blob = json.dumps(self.identity(budget), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:12]

    def dirname(self, budget: Budget) -> str:
        """``td3-extreme-n2-fim-s0-<key>`` (a recipe's name after the algorithm's): readable,
        and unique by the key."""
        alg = f"{self.algorithm}_{self.recipe}" if self.recipe else self.algorithm
        return f"{alg}-{self.sea}-n{self.n_auvs}-{self.planner}-s{self.seed}-{self.key(budget)}"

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
        if self.recipe:
            argv = ["--config", str(recipe_path(self.recipe)), *argv]
        return argv

    def eval_argv(self, budget: Budget, actor: str, out: str) -> list[str]:
        """Options of ``python -m training.evaluate`` for this trial's final actor, with the
        greedy and random baselines on the same held-out episodes (the tables' paired
        baselines)."""
        argv = ["--policy", actor, "--scripted", *BASELINES, "--n-auvs", str(self.n_auvs),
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


@dataclass(frozen=True)
class EvalRow:
    """One row of an evaluation-only artefact: a trained actor played under one USV planner
    (with its options) at one N, on the artefact's paired held-out seeds."""

    label: str
    n_auvs: int = 2
    sea: str = "extreme"
    planner: str = "fim"
    planner_options: tuple = ()
    """(key, value) pairs of the FIM planner's options (``criterion``, ``nit``), defaults
    dropped (so equal rows of two artefacts are one evaluation)."""
    x: float | None = None
    """The swept value (nit, N), if any."""
    paper: dict = field(default_factory=dict)
    """The paper's numbers for this row, by column."""

    def __post_init__(self) -> None:
        TrialSpec(sea=self.sea, n_auvs=self.n_auvs, planner=self.planner,
                  planner_options=self.planner_options)  # the same checks as a trial's
        opts = dict(self.planner_options)
        if opts and self.planner != "fim":
            raise ValueError(f"planner_options = {opts!r}: options of the fim planner, not "
                             f"{self.planner!r}")
        object.__setattr__(self, "planner_options", _items(opts, _planner_defaults()))

    def task_options(self) -> dict:
        """The task's ``planner_kwargs``: the row's options; a USV that does not plan on a
        criterion (fixed, learned) reports aopt's value at its position."""
        opts = dict(self.planner_options)
        if self.planner != "fim":
            opts.setdefault("criterion", "aopt")
        return opts

    def identity(self, actor_sha256: str, budget: EvalBudget) -> dict:
        return dict(actor_sha256=actor_sha256, n_auvs=self.n_auvs, sea=self.sea,
                    planner=self.planner, planner_options=dict(self.planner_options),
                    episodes=budget.episodes, steps=budget.steps, first_seed=budget.first_seed)

    def key(self, actor_sha256: str, budget: EvalBudget) -> str:
        """12 hex digits of the SHA-256 of :meth:`identity`."""
        blob = json.dumps(self.identity(actor_sha256, budget), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:12]

    def dirname(self, actor_sha256: str, budget: EvalBudget) -> str:
        """``n2-extreme-fim-nit6-<key>``: readable, and unique by the key."""
        opts = "".join(f"-{k}{v}" for k, v in self.planner_options)
        return (f"n{self.n_auvs}-{self.sea}-{self.planner}{opts}-"
                f"{self.key(actor_sha256, budget)}")


@dataclass(frozen=True)
class ExperimentSpec:
    """One artefact of the paper: its grid (or its evaluation rows) and what it draws."""

    name: str
    title: str
    paper_ref: str
    conditions: tuple[Condition, ...] = ()
    """Training rows (a training grid)."""
    table: bool = True
    """Write ``table.md`` / ``table.csv`` (mean ± std, n)."""
    figures: tuple[str, ...] = ()
    """Figure kinds of :mod:`usvauv_mj.apps.experiments.figures`."""
    comparisons: tuple[tuple[str, str], ...] = ()
    """Paired (a, b) row labels where the paper claims a beats b."""
    questions: tuple[tuple[str, str], ...] = ()
    """Paired (a, b) row labels that this project asks about (an ablation the paper did not
    run): reported as a against b, claiming nothing."""
    paired_metrics: tuple[str, ...] = ("ARPT", "SDR (Mbps)", "SSN")
    """The metrics of those comparisons (columns of the table)."""
    x_label: str = ""
    evaluations: tuple[EvalRow, ...] = ()
    """Evaluation rows (an evaluation-only artefact: nothing is trained)."""

    @property
    def kind(self) -> str:
        """``training``, ``evaluation`` or ``none`` (Fig. 9: computed, neither)."""
        return "training" if self.conditions else "evaluation" if self.evaluations else "none"

    def trials(self, seeds: tuple[int, ...]) -> list[tuple[Condition, TrialSpec]]:
        """Every (condition, trial) pair, seed-major: each condition's first seed before any
        condition's second, so a grid cut short (a session's end) has every row at n >= 1
        rather than some rows complete and the rest empty."""
        return [(c, replace(c.trial, seed=s)) for s in seeds for c in self.conditions]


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


EVAL_METRICS = ("positioning error (m)", "raw USBL error (m)", "SDR (Mbps)", "SSN", "ARPT",
                "EC (W)")
"""The paired metrics of the evaluation-only artefacts (the positioning errors first: the claim
of Figs. 11 and 12)."""


def _table5_rows() -> tuple[EvalRow, ...]:
    """Table V's USV planners: FIM on each criterion, the RL USVs where the runner has them
    (``td3_rs``, ``td3_rd``), and the two fixed USVs."""
    from usvauv_mj.planning import planner

    rows = [EvalRow("FIM (aopt)", paper=_T5["fim"]),
            EvalRow("FIM (dopt)", planner_options={"criterion": "dopt"}),
            EvalRow("FIM (paper's -det J)", planner_options={"criterion": "paper"})]
    for name, label in (("td3_rs", "TD3-R/S"), ("td3_rd", "TD3-R/D")):
        if name in planner.RUN_PLANNERS:
            rows.append(EvalRow(label, planner=name, paper=_T5[name]))
    rows += [EvalRow("fixed centre", planner="fixed_center"),
             EvalRow("fixed origin", planner="fixed_origin")]
    return tuple(rows)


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
    specs["shared"] = ExperimentSpec(
        "shared", "The project's recipe: shared TD3 + greedy prior (training/config/"
        "td3_shared_prior.json, the shipped actors' recipe), N = 2 and 4, extreme sea "
        "(Table IV's rows)", "Table IV",
        tuple(Condition(f"shared TD3 N={n}", _td3(n_auvs=n, recipe="shared_prior"), x=n,
                        paper=_T4[n]) for n in (2, 4)),
        figures=("bars",), x_label="N (AUVs)")
    specs["frame"] = ExperimentSpec(
        "frame", "The heading's frame: the paper's independent TD3 with eq. 22's compass "
        "heading (Table IV's trials) and with the heading in the target frame (training/"
        "config/td3_target_frame.json, the one change), N = 2 and 4, extreme sea", "Table IV",
        tuple(Condition(f"{label} N={n}", _td3(n_auvs=n, recipe=recipe), x=n,
                        paper=_T4[n] if not recipe else {})  # the paper ran the compass rows
              for n in (2, 4) for label, recipe in (("TD3, compass heading", ""),
                                                    ("TD3, target frame", "target_frame"))),
        questions=tuple((f"TD3, target frame N={n}", f"TD3, compass heading N={n}")
                        for n in (2, 4)))
    specs["fig8"] = ExperimentSpec(
        "fig8", "The FIM criterion over an episode, N = 2, 3, 4, the USV on aopt and on the "
        "paper's -det J, one trained actor (Fig. 8)", "Fig. 8",
        evaluations=tuple(EvalRow(f"N={n}, USV on {label}", n_auvs=n, x=n,
                                  planner_options={"criterion": c})
                          for n in (2, 3, 4)
                          for c, label in (("aopt", "aopt"), ("paper", "-det J"))),
        figures=("criterion",),
        comparisons=tuple((f"N={n}, USV on aopt", f"N={n}, USV on -det J") for n in (2, 3, 4)),
        paired_metrics=EVAL_METRICS)
    specs["fig9"] = ExperimentSpec(
        "fig9", "FIM maps with their optima, N = 2, 3, 4 (Fig. 9)", "Fig. 9", (),
        table=False, figures=("fim_maps",))
    specs["fig10"] = ExperimentSpec(
        "fig10", "Trajectories in three time windows, one trained actor, N = 2, extreme sea, "
        "FIM (aopt) (Fig. 10)", "Fig. 10", evaluations=(EvalRow("FIM (aopt)"),),
        figures=("trajectories",), paired_metrics=EVAL_METRICS)
    rows5 = _table5_rows()
    specs["table5"] = ExperimentSpec(
        "table5", "USV planners, one trained actor, N = 2, extreme sea (Table V, Fig. 11)",
        "Table V, Fig. 11", evaluations=rows5, figures=("positioning",),
        comparisons=tuple(("FIM (aopt)", r.label) for r in rows5 if r.label != "FIM (aopt)"),
        paired_metrics=EVAL_METRICS)
    specs["table6"] = ExperimentSpec(
        "table6", "FIM optimisation iterations nit = 6 / 12 / 18 / 24, one trained actor, "
        "N = 2, extreme sea (Table VI, Fig. 12)", "Table VI, Fig. 12",
        evaluations=tuple(EvalRow(f"nit={k}", planner_options={"nit": k}, x=k, paper=_T6[k])
                          for k in NITS),
        figures=("positioning_bars",), x_label="nit",
        comparisons=tuple(("nit=24", f"nit={k}") for k in NITS if k != 24),
        paired_metrics=EVAL_METRICS)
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
                     cpus: int, done: frozenset[str] = frozenset()) -> tuple[int, float]:
    """Distinct trials of ``specs`` and their projected wall time on ``cpus`` CPUs of this
    machine (s): training at :data:`STEPS_PER_S_LEARNING`, evaluation (the actor and the
    :data:`BASELINES`) at :data:`EVAL_STEPS_PER_S`, trials ``cpus // cpus_per_trial`` at a
    time; ``done``: trial keys left out (recorded already)."""
    trials = {t.key(budget): t for s in specs for _, t in s.trials(seeds)
              if t.key(budget) not in done}
    steps = budget.episodes * budget.steps_per_episode
    eval_steps = budget.eval_episodes * budget.steps_per_episode * (1 + len(BASELINES))
    per_trial = STARTUP_S + steps / STEPS_PER_S_LEARNING
    per_eval = eval_steps / EVAL_STEPS_PER_S
    slots = max(1, cpus // budget.cpus_per_trial)
    total = math.ceil(len(trials) / slots) * per_trial + len(trials) * per_eval / max(1, cpus)
    return len(trials), total


def projected_eval_cost_s(specs: list[ExperimentSpec], budget: EvalBudget,
                          cpus: int, done: frozenset = frozenset()) -> tuple[int, float]:
    """Distinct evaluation rows of ``specs`` (rows equal in two artefacts counted once) and
    their projected wall time on ``cpus`` CPUs (s): every episode a 1-CPU task at
    :data:`EVAL_STEPS_PER_S` (the N = 2 rate, for every N), at its full length; ``done``:
    rows ``(n_auvs, sea, planner, planner_options)`` left out (recorded already)."""
    rows = {(r.n_auvs, r.sea, r.planner, r.planner_options) for s in specs
            for r in s.evaluations} - set(done)
    if not rows:
        return 0, 0.0
    episodes = len(rows) * budget.episodes
    per_episode = budget.steps / EVAL_STEPS_PER_S
    return len(rows), STARTUP_S + math.ceil(episodes / max(1, cpus)) * per_episode

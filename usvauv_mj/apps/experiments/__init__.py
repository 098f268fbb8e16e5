"""The paper's experiments as code: ``usvauv-mj experiment NAME`` (specs, a Ray grid, reports).

:mod:`~usvauv_mj.apps.experiments.specs` declares one spec per table or figure;
:mod:`~usvauv_mj.apps.experiments.ray_grid` trains a training grid's trials and evaluates them
on Ray,
:mod:`~usvauv_mj.apps.experiments.evaluation` plays an evaluation-only artefact's rows on Ray;
:mod:`~usvauv_mj.apps.experiments.records` keeps what each finished trial or row left (in git);
:mod:`~usvauv_mj.apps.experiments.report` aggregates the records into tables and
:mod:`~usvauv_mj.apps.experiments.figures` draws them. The training stack is reached only through
its command lines (``usvauv-mj train`` / ``evaluate``).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from usvauv_mj.apps.experiments.records import DEFAULT_RECORDS_DIR
from usvauv_mj.apps.experiments.specs import (
    EVAL_STEPS_PER_S,
    STARTUP_S,
    STEPS_PER_S_LEARNING,
    Budget,
    EvalBudget,
    ExperimentSpec,
    eval_budget,
    get_spec,
    parse_budget,
    parse_seeds,
    projected_cost_s,
    projected_eval_cost_s,
    resolve,
    spec_names,
)

__all__ = [
    "Budget",
    "ExperimentSpec",
    "ExperimentResult",
    "get_spec",
    "list_specs",
    "out_dir",
    "parse_budget",
    "parse_seeds",
    "resolve",
    "run_experiment",
    "spec_names",
    "eval_budget",
    "DEFAULT_TRIALS_DIR",
    "DEFAULT_RECORDS_DIR",
]

DEFAULT_TRIALS_DIR = os.path.join("runs", "experiments")
"""Where trial directories (checkpoints, logs, evaluations) go by default: under ``runs/``,
which git ignores; on a cluster, a folder every node sees (``--trials-dir``)."""


@dataclass
class ExperimentResult:
    """What ``run_experiment`` did."""

    outputs: dict[str, list[Path]] = field(default_factory=dict)
    """Spec name -> files written."""
    actions: dict[str, str] = field(default_factory=dict)
    """Trial directory (or evaluation row's record) -> recorded / skipped / started / resumed
    / restarted / evaluated / failed (reported: ``--report``)."""
    failures: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def _recorded(budget: Budget, seeds: tuple[int, ...], ebudget: EvalBudget,
              records_dir: str | os.PathLike, policy: str = "auto"
              ) -> tuple[frozenset[str], frozenset]:
    """The trial keys and the evaluation rows (of ``policy``'s actors) that a run would skip:
    those with a finished record in ``records_dir``, by the run's own test."""
    from usvauv_mj.apps.experiments import evaluation
    from usvauv_mj.apps.experiments.ray_grid import plan_trials

    specs = resolve("all")
    trials = plan_trials(specs, budget, seeds, Path(DEFAULT_TRIALS_DIR), Path(records_dir))
    done = frozenset(t.key for t in trials if t.recorded)
    rows = set()
    for spec in specs:
        if not spec.evaluations:
            continue
        try:  # per artefact: an actor missing for one N leaves the others' rows counted
            plans = evaluation.plan_evaluations([spec], ebudget, policy, records_dir)
        except (OSError, ValueError):  # --list shows the cost; a run names the problem
            continue
        rows |= {(p.row.n_auvs, p.row.sea, p.row.planner, p.row.planner_options)
                 for p in plans[spec.name] if p.recorded}
    return done, frozenset(rows)


def list_specs(budget: Budget, seeds: tuple[int, ...], cpus: int | None = None,
               eval_episodes: int | None = None,
               records_dir: str | os.PathLike | None = None, policy: str = "auto") -> str:
    """The ``--list`` table: every artefact, its grid size and projected cost here, how
    many of its trials (evaluation rows, of ``policy``'s actors) ``records_dir`` has
    recorded and the cost of the rest."""
    from usvauv_mj.apps.experiments.ray_grid import _fmt_s

    cpus = cpus or os.cpu_count() or 1
    ebudget = eval_budget(budget, eval_episodes)
    done, done_rows = _recorded(budget, seeds, ebudget, records_dir or DEFAULT_RECORDS_DIR,
                                policy)
    lines = [f"training grids: {budget.describe()}; seeds {', '.join(map(str, seeds))}; "
             f"{cpus} CPUs, {max(1, cpus // budget.cpus_per_trial)} trial(s) at a time",
             f"evaluation-only artefacts: {ebudget.describe()}, one trained actor (the shipped "
             "one for each N, or --policy)",
             "", f"{'name':<8} {'kind':<10} {'trials':>6} {'shared':>6} {'rows':>4} "
             f"{'episodes':>8} {'cost here':>10} {'recorded':>8} {'left':>10}  artefact"]
    specs_all = [s for s in resolve("all")]
    keys = {s.name: {t.key(budget) for _, t in s.trials(seeds)} for s in specs_all}
    rkeys = {s.name: {(r.n_auvs, r.sea, r.planner, r.planner_options) for r in s.evaluations}
             for s in specs_all}
    for name in spec_names():
        specs = resolve(name)
        n, cost = projected_cost_s(specs, budget, seeds, cpus)
        rows, ecost = projected_eval_cost_s(specs, ebudget, cpus)
        cost += ecost
        n_left, left = projected_cost_s(specs, budget, seeds, cpus, done)
        rows_left, eleft = projected_eval_cost_s(specs, ebudget, cpus, done_rows)
        left += eleft
        recorded = (n - n_left) + (rows - rows_left)
        if name == "all":
            title, kind, shared = "every artefact (shared trials and rows counted once)", \
                "", ""
        else:
            title, kind = specs[0].title, specs[0].kind
            mine = keys[name] or rkeys[name]
            others = set().union(*((keys if keys[name] else rkeys)[o] for o in keys
                                   if o != name))
            shared = len(mine & others) if mine else ""
        lines.append(f"{name:<8} {kind:<10} {n:>6} {shared!s:>6} {rows:>4} "
                     f"{rows * ebudget.episodes:>8} {_fmt_s(cost):>10} {recorded:>8} "
                     f"{_fmt_s(left):>10}  {title}")
    lines += ["", f"cost: training at {STEPS_PER_S_LEARNING:.0f} env steps/s while learning "
              "(usvauv-mj bench train, N = 2, as last measured on the 2-core development "
              "machine), evaluation at "
              f"{EVAL_STEPS_PER_S:.0f} steps/s (every N at the N = 2 rate), "
              f"{STARTUP_S:.0f} s start-up per trial, every episode at its full length (an "
              "upper bound: early episodes often end sooner); a trial's evaluation plays its "
              "actor and the greedy and random baselines. A row counts all of its trials (or "
              "evaluation rows); 'shared' of them are another artefact's too, run once for "
              "both and free for the second (all counts each once); 'episodes': evaluation "
              "episodes of an evaluation-only artefact; 'recorded': its trials (evaluation "
              f"rows) with a finished record in {records_dir or DEFAULT_RECORDS_DIR}, which "
              "a run skips; 'left': the cost of the others, each as a whole (a trial resumed "
              "from a checkpoint costs less)"]
    return "\n".join(lines)


def out_dir(spec: ExperimentSpec, budget: Budget, out: str | None = None,
            several: bool = False, ebudget: EvalBudget | None = None,
            policy: str = "auto") -> Path:
    """Where an artefact's tables and figures go.

    A training grid: ``results/<name>/`` at the paper's budget, ``results/<name>/
    budget-<K>/`` at another, so that a grid at one budget never replaces the tables of
    another. An evaluation-only artefact: ``results/<name>/`` for 20 episodes x 1000 steps
    of the shipped actor, else ``results/<name>/eval-<E>x<S>[-actor-<sha>]/``. Fig. 9:
    ``results/fig9/``. ``out`` (``--out``): that folder instead (with several artefacts,
    ``out/<name>/``)."""
    if out is not None:
        return Path(out) / spec.name if several else Path(out)
    base = Path("results") / spec.name
    if spec.kind == "evaluation":
        ebudget = ebudget or EvalBudget()
        if ebudget == EvalBudget() and policy == "auto":
            return base
        tail = ""
        if policy != "auto":
            from usvauv_mj.safeio import file_sha256

            tail = f"-actor-{file_sha256(policy)[:8]}" if os.path.isfile(policy) else ""
        return base / f"eval-{ebudget.tag}{tail}"
    if budget.name == "paper" or not spec.conditions:
        return base
    return base / f"budget-{budget.episodes if budget.name.endswith('-episodes') else budget.name}"


EVAL_TABLE_FILES = ("table.md", "table.csv", "paired.csv", "episodes_by_row.csv")
TRAIN_TABLE_FILES = ("table.md", "table.csv", "seeds.csv", "paired.csv")


def run_experiment(name: str, budget: Budget, seeds: tuple[int, ...], out: str | None = None,
                   trials_dir: str | None = None, address: str | None = None,
                   num_cpus: int | None = None, force: bool = False,
                   write=None, report_only: bool = False, records_dir: str | None = None,
                   policy: str = "auto", eval_episodes: int | None = None
                   ) -> ExperimentResult:
    """Runs artefact ``name`` (or ``all``): a training grid's trials and evaluations, or an
    evaluation-only artefact's rows, on Ray; records each finished one; then writes its
    tables and figures from the records under ``experiments/<name>/`` (``out``: elsewhere).

    With ``report_only`` nothing runs (no Ray): the tables and figures are written from the
    records so far, each row with its n, and a note names the rows still missing, so a grid
    that takes several sessions shows its interim results; from a fresh clone it rebuilds the
    committed tables and figures byte for byte.

    Args:
        records_dir: the records tree (default ``results/records``).
        policy: the actor of the evaluation-only artefacts (``auto``: the shipped one for
            each N; or an ``.npz`` file).
        eval_episodes: their paired episodes per row (default 20; smoke budget 2).

    Raises:
        ValueError: an unknown name, a policy that cannot serve a row; with ``report_only``,
            nothing recorded yet.
        OutputExistsError: an output file that this command did not make (without ``force``),
            refused before anything runs.
    """
    import time

    from usvauv_mj.apps.experiments import evaluation
    from usvauv_mj.apps.experiments import ray_grid as grid

    t0 = time.time()
    write = write or (lambda s: print(s, file=sys.stderr, flush=True))
    specs = resolve(name)
    train_specs = [s for s in specs if s.kind == "training"]
    eval_specs = [s for s in specs if s.kind == "evaluation"]
    if eval_episodes is not None and not eval_specs:
        raise ValueError(f"--episodes {eval_episodes}: {name} is not an evaluation-only "
                         "artefact (its trials' evaluation is the budget's)")
    if not report_only and (address or os.environ.get("RAY_ADDRESS")):
        grid.check_address(address or os.environ["RAY_ADDRESS"])  # before any folder is made
    rdir = Path(records_dir or DEFAULT_RECORDS_DIR)
    # absolute: Ray tasks (on a cluster, on other nodes) do not share the driver's folder
    tdir = Path(trials_dir or DEFAULT_TRIALS_DIR).absolute()
    trials = grid.plan_trials(train_specs, budget, seeds, tdir, rdir.absolute())
    ebudget = eval_budget(budget, eval_episodes)
    plans = evaluation.plan_evaluations(eval_specs, ebudget, policy, rdir.absolute())
    unique_plans = list({p.key: p for ps in plans.values() for p in ps}.values())
    recorded = sum(1 for t in trials if t.recorded) + sum(1 for p in unique_plans
                                                          if p.recorded)
    if report_only and (trials or unique_plans) and not recorded:
        raise ValueError(_nothing_recorded(name, trials, unique_plans, budget, seeds,
                                           ebudget, rdir))
    # refuse before hours of training, not after
    guards = _output_guards(specs, budget, out, ebudget, policy, force)
    result = ExperimentResult()
    if report_only:
        what = ("trials and rows" if trials and unique_plans else "rows" if unique_plans
                else "trials")
        write(f"[{name}] report only: {recorded} of {len(trials) + len(unique_plans)} {what} "
              "recorded; nothing run")
        result.actions = {str(t.record_dir): "reported" for t in trials}
        result.actions.update({str(p.record_dir): "reported" for p in unique_plans})
    else:
        _run_trials_and_rows(name, trials, unique_plans, address, num_cpus, write, result)
    for spec in specs:
        _write_spec_report(spec, plans, trials, budget, seeds, ebudget, guards[spec.name],
                           result)
    result.wall_s = time.time() - t0
    return result


def _nothing_recorded(name: str, trials: list, unique_plans: list, budget: Budget,
                      seeds: tuple[int, ...], ebudget: EvalBudget, rdir: Path) -> str:
    """The message of a ``--report`` that finds no record of any of ``name``'s trials and
    rows in ``rdir``."""
    what = (f"{len(trials)} trials at budget {budget.name}, seeds "
            f"{', '.join(map(str, seeds))}" if trials else "") + (
        "; " if trials and unique_plans else "") + (
        f"{len(unique_plans)} evaluation rows ({ebudget.describe()})" if unique_plans
        else "")
    return (f"--report: none of {name}'s {what} has a record in {rdir}; "
            "expected the --records, --budget, --seeds (and --policy, --episodes) "
            "of the grid's own command")


def _output_guards(specs: list[ExperimentSpec], budget: Budget, out: str | None,
                   ebudget: EvalBudget, policy: str, force: bool) -> dict:
    """Each artefact's :class:`~usvauv_mj.safeio.OutputGuard`, by name, after checking that
    every table and figure it will write is this command's to replace.

    Raises:
        OutputExistsError: an output file that this command did not make (without ``force``).
    """
    from usvauv_mj.apps.experiments import figures
    from usvauv_mj.safeio import OutputGuard

    guards = {}
    for spec in specs:
        g = OutputGuard(out_dir(spec, budget, out, len(specs) > 1, ebudget, policy),
                        "experiment", force)
        names = []
        if spec.table and spec.kind != "none":
            names = list(EVAL_TABLE_FILES if spec.kind == "evaluation" else TRAIN_TABLE_FILES)
        for kind in spec.figures:
            names += list(figures.FIGURE_FILES.get(kind, (f"{spec.name}.png",)))
        g.check(names)
        guards[spec.name] = g
    return guards


def _run_trials_and_rows(name: str, trials: list, unique_plans: list, address: str | None,
                         num_cpus: int | None, write, result: ExperimentResult) -> None:
    """Runs the training trials and the evaluation rows on Ray; their failures and what
    happened to each (by folder) into ``result``."""
    from usvauv_mj.apps.experiments import evaluation
    from usvauv_mj.apps.experiments import ray_grid as grid

    if trials:
        res = grid.run_grid(name, trials, address=address, num_cpus=num_cpus, write=write)
        result.failures += res.failures
        result.actions.update({str(t.run_dir): res.actions.get(t.key, "?")
                               for t in trials})
    if unique_plans:
        eres = evaluation.run_evaluations(name, unique_plans, address=address,
                                          num_cpus=num_cpus, write=write)
        result.failures += eres.failures
        result.actions.update({str(p.record_dir): eres.actions.get(p.key, "?")
                               for p in unique_plans})


def _write_spec_report(spec: ExperimentSpec, plans: dict, trials: list, budget: Budget,
                       seeds: tuple[int, ...], ebudget: EvalBudget, guard,
                       result: ExperimentResult) -> None:
    """Artefact ``spec``'s tables and figures from the records so far (an interim note when
    rows or trials are missing), into ``result.outputs`` and ``result.notes``."""
    from usvauv_mj.apps.experiments import report

    notes: list[str] = []
    if spec.kind == "evaluation":
        mine = plans[spec.name]
        k = sum(1 for p in mine if p.recorded)
        if k < len(mine):
            notes.append(f"interim: {k} of {len(mine)} rows evaluated and recorded; "
                         "re-running the command without --report finishes them")
        result.outputs[spec.name] = report.write_eval_report(spec, mine, ebudget, guard, notes)
    else:
        keys = {k.key(budget) for _, k in spec.trials(seeds)}
        own = [t for t in trials if t.key in keys]
        k = sum(1 for t in own if t.recorded)
        if k < len(own):
            notes.append(f"interim: {k} of {len(own)} trials evaluated and recorded; "
                         "re-running the command without --report finishes the grid")
        result.outputs[spec.name] = report.write_report(spec, own, budget, seeds, guard, notes)
    result.notes += notes

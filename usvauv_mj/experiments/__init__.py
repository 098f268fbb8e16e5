"""The paper's experiments as code: ``usvauv-mj experiment NAME`` (specs, a Ray grid, reports).

:mod:`~usvauv_mj.experiments.specs` declares one spec per table or figure,
:mod:`~usvauv_mj.experiments.grid` runs its trials and evaluations on Ray,
:mod:`~usvauv_mj.experiments.report` aggregates them over seeds into tables and
:mod:`~usvauv_mj.experiments.figures` draws them. The training stack is reached only through
its command lines (``usvauv-mj train`` / ``evaluate``).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

from usvauv_mj.experiments.specs import (
    EVAL_STEPS_PER_S,
    STARTUP_S,
    STEPS_PER_S_LEARNING,
    Budget,
    ExperimentSpec,
    get_spec,
    parse_budget,
    parse_seeds,
    projected_cost_s,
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
    "traced_trials",
    "DEFAULT_TRIALS_DIR",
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
    """Trial directory -> skipped / started / resumed / restarted (reported: ``--report``)."""
    failures: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def list_specs(budget: Budget, seeds: tuple[int, ...], cpus: int | None = None) -> str:
    """The ``--list`` table: every artefact, its grid size and projected cost here."""
    from usvauv_mj.experiments.grid import _fmt_s

    cpus = cpus or os.cpu_count() or 1
    lines = [f"{budget.describe()}; seeds {', '.join(map(str, seeds))}; {cpus} CPUs, "
             f"{max(1, cpus // budget.cpus_per_trial)} trial(s) at a time",
             "", f"{'name':<8} {'trials':>6} {'shared':>6} {'cost here':>10}  artefact"]
    keys = {name: {t.key(budget) for s in resolve(name) for _, t in s.trials(seeds)}
            for name in spec_names() if name != "all"}
    for name in spec_names():
        specs = resolve(name)
        n, cost = projected_cost_s(specs, budget, seeds, cpus)
        title = "every artefact (shared trials counted once)" if name == "all" else \
            specs[0].title
        shared = "" if name == "all" else len(keys[name] & set().union(
            *(k for other, k in keys.items() if other != name)))
        lines.append(f"{name:<8} {n:>6} {shared:>6} {_fmt_s(cost):>10}  {title}")
    lines += ["", f"cost: training at {STEPS_PER_S_LEARNING:.0f} env steps/s while learning "
              "(usvauv-mj bench train, N = 2, as last measured on the 2-core development "
              "machine), evaluation at "
              f"{EVAL_STEPS_PER_S:.0f} steps/s, {STARTUP_S:.0f} s start-up per trial, every "
              "episode at its full length (an upper bound: early episodes often end sooner). "
              "A row counts all of its trials; 'shared' of them are trials of another "
              "artefact too, trained once for both and free for the second (all counts each "
              "trial once)"]
    return "\n".join(lines)


def traced_trials(specs: list[ExperimentSpec], trials, seeds: tuple[int, ...]
                  ) -> dict[str, tuple[str | None, ...]]:
    """The trials that get a traced episode (each traced row's first seed), each with the USV
    criteria to trace it under: None (the trial's own USV) first, then the rows'
    ``trace_criteria``."""
    traced: dict[str, tuple[str | None, ...]] = {}
    for t in trials:
        if t.spec.seed != seeds[0]:
            continue
        for c in (c for s in specs for c in s.conditions):
            if c.trace and replace(c.trial, seed=t.spec.seed) == t.spec:
                traced[t.key] = tuple(dict.fromkeys((*traced.get(t.key, (None,)),
                                                     *c.trace_criteria)))
    return traced


def out_dir(spec: ExperimentSpec, budget: Budget, out: str | None = None,
            several: bool = False) -> Path:
    """Where an artefact's tables and figures go: ``experiments/<name>/`` at the paper's
    budget (or for an artefact with no training), ``experiments/<name>/budget-<K>/`` at
    another, so that a grid at one budget never replaces the tables of another; ``out``
    (``--out``): that folder instead (with several artefacts, ``out/<name>/``)."""
    if out is not None:
        return Path(out) / spec.name if several else Path(out)
    base = Path("experiments") / spec.name
    if budget.name == "paper" or not spec.conditions:
        return base
    return base / f"budget-{budget.episodes if budget.name.endswith('-episodes') else budget.name}"


def run_experiment(name: str, budget: Budget, seeds: tuple[int, ...], out: str | None = None,
                   trials_dir: str | None = None, address: str | None = None,
                   num_cpus: int | None = None, force: bool = False,
                   write=None, report_only: bool = False) -> ExperimentResult:
    """Runs artefact ``name`` (or ``all``): its trials and evaluations on Ray, then its
    tables and figures under ``experiments/<name>/`` (``out``: elsewhere).

    With ``report_only`` nothing runs (no Ray): the tables and figures are written from the
    trials evaluated so far, each row with its n, and a note names the rows still missing
    seeds, so a grid that takes several sessions shows its interim results.

    Raises:
        ValueError: an unknown name; with ``report_only``, no trial evaluated yet.
        OutputExistsError: an output file that this command did not make (without ``force``),
            refused before anything runs.
    """
    import time

    from usvauv_mj.experiments import figures, grid, report
    from usvauv_mj.safeio import OutputGuard

    t0 = time.time()
    specs = resolve(name)
    # absolute: Ray tasks (on a cluster, on other nodes) do not share the driver's folder
    tdir = Path(trials_dir or DEFAULT_TRIALS_DIR).absolute()
    trials = grid.plan_trials(specs, budget, seeds, tdir)
    evaluated = sum(1 for t in trials if (t.eval_dir / "episodes.csv").is_file())
    if report_only and trials and not evaluated:  # a wrong --trials-dir, budget or seeds
        raise ValueError(f"--report: none of {name}'s {len(trials)} trials at budget "
                         f"{budget.name}, seeds {', '.join(map(str, seeds))} is evaluated in "
                         f"{tdir}; expected the --trials-dir, --budget and --seeds of the "
                         "grid's own command")
    guards = {}
    for spec in specs:  # refuse before hours of training, not after
        g = OutputGuard(out_dir(spec, budget, out, len(specs) > 1), "experiment", force)
        names = ["table.md", "table.csv", "seeds.csv", "paired.csv"] if spec.table else []
        for kind in spec.figures:
            names += list(figures.FIGURE_FILES.get(kind, (f"{spec.name}.png",)))
        g.check(names)
        guards[spec.name] = g
    traced = traced_trials(specs, trials, seeds)
    if report_only:
        res = grid.GridResult(trials)
        res.actions = {t.key: "reported" for t in trials}
        (write or (lambda s: print(s, file=sys.stderr, flush=True)))(
            f"[{name}] report only: {evaluated} of {len(trials)} trials evaluated; nothing run")
    else:
        res = grid.run_grid(name, trials, address=address, num_cpus=num_cpus, write=write,
                            traced=traced)
    result = ExperimentResult(failures=list(res.failures))
    result.actions = {str(t.run_dir): res.actions.get(t.key, "?") for t in trials}
    for spec in specs:
        keys = {k.key(budget) for _, k in spec.trials(seeds)}
        own = [t for t in trials if t.key in keys]
        notes = [f for f in res.failures if any(str(t.run_dir) in f for t in own)]
        if report_only:
            k = sum(1 for t in own if (t.eval_dir / "episodes.csv").is_file())
            if k < len(own):
                notes.append(f"interim report (--report): {k} of {len(own)} trials evaluated; "
                             "re-running the command without --report finishes the grid")
        result.outputs[spec.name] = report.write_report(spec, own, budget, seeds,
                                                        guards[spec.name], notes)
        result.notes += notes
    result.wall_s = time.time() - t0
    return result

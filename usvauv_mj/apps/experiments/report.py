"""The tables of an experiment, from its records only: aggregation, paired comparisons.

**Training grids.** Each seed's value of a metric is the mean over its evaluation episodes
(from the trial's record); a row is the mean ± sample standard deviation (ddof = 1) of those
seed values, with n the number of seeds, and the environment steps its training had (early
ends shorten episodes). The greedy and random baselines are played on the same evaluation
episodes as every trial; each trial is paired with them, and with the rows the paper claims it
beats, seed by seed.

**Evaluation-only artefacts.** Each row is the mean ± sample std over its paired episodes (n
episodes, the same held-out seeds in every row); each comparison pairs two rows episode by
episode.

Every paired difference is :func:`usvauv_mj.stats.paired_difference`: the mean difference
A − B, its 95 % confidence interval (t), the paired t-test's and the Wilcoxon test's p and on
how many seeds A is better. Everything here reads the records
(:mod:`~usvauv_mj.apps.experiments.records`), never a trial's folder, so ``--report`` from a clone
writes the same bytes as the grid.
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from usvauv_mj.apps.experiments.records import csv_text, markdown_table, read_csv
from usvauv_mj.apps.experiments.specs import (
    BASELINES,
    EVAL_SEED,
    PAPER_BUDGET,
    Budget,
    EvalBudget,
    ExperimentSpec,
)
from usvauv_mj.stats import format_ci, format_diff, mean_std, paired_difference

__all__ = ["METRICS", "seed_values", "baseline_values", "aggregate", "paired", "write_report",
           "write_eval_report", "eval_rows", "Row", "failure_cells", "early_end_cells"]

METRICS = (  # (column, episodes.csv field, format, higher is better)
    ("SDR (Mbps)", "SDR_Mbps", ".2f", True),
    ("EC (W)", "EC_W", ".2f", False),
    ("ARPT", "ARPT", ".2f", True),
    ("SSN", "SSN", ".1f", True),
    ("collisions", "collisions", ".1f", False),
    ("border", "border_violations", ".1f", False),
    ("positioning error (m)", "positioning_error_m", ".3f", False),
    ("raw USBL error (m)", "raw_error_m", ".3f", False),
    ("USV distance (m)", "usv_distance_m", ".0f", False),
)


def _value(v: str) -> float:
    """A metric cell: a number, or a JSON list (per AUV) whose mean is the value."""
    return float(np.mean(json.loads(v))) if v.startswith("[") else float(v)


def _episode_values(rows: list[dict]) -> dict:
    """The mean of every metric over ``rows`` (episodes), trajectory lengths per AUV and the
    failed episodes."""
    out: dict = {"episodes": len(rows)}
    for col, key, _, _ in METRICS:
        if key not in rows[0]:
            continue
        vals = np.asarray([_value(r[key]) for r in rows], float)
        fin = vals[np.isfinite(vals)]
        out[col] = float(fin.mean()) if fin.size else math.nan
    traj = np.asarray([json.loads(r["trajectory_length_m"]) for r in rows], float)
    out["Trajectory lengths (m)"] = traj.mean(axis=0).tolist()
    out["failures"] = sum(1 for r in rows if r.get("failure"))
    return out


def _record_rows(trial, name: str = "episodes.csv") -> list[dict] | None:
    """The rows of file ``name`` of ``trial``'s record; None: no record or no rows."""
    if trial is None or trial.record_dir is None or not trial.recorded:
        return None
    return read_csv(trial.record_dir / name) or None


def _trial(by_key: dict, cond, seed: int, budget: Budget):
    """Condition ``cond``'s trial for ``seed`` among ``by_key`` (key -> trial), or None."""
    return by_key.get(replace(cond.trial, seed=seed).key(budget))


def seed_values(trial) -> dict | None:
    """One seed: the mean of each metric over its evaluation episodes of its own actor (the
    baselines' rows left out), and ``env steps`` (its training's); None: no record.

    ``Trajectory lengths (m)`` is a list (per AUV); ``failures`` counts failed episodes.
    """
    rows = _record_rows(trial)
    if rows is None:
        return None
    own = [r for r in rows if r.get("policy") not in BASELINES]
    if not own:
        return None
    out = _episode_values(own)
    meta = json.loads((trial.record_dir / "trial.json").read_text(encoding="utf-8"))
    out["env steps"] = float(meta["env_steps"]) if meta.get("env_steps") is not None \
        else math.nan
    return out


def baseline_values(trial, name: str) -> dict | None:
    """The baseline ``name``'s means over the same evaluation episodes as ``trial``'s actor."""
    rows = _record_rows(trial)
    if rows is None:
        return None
    mine = [r for r in rows if r.get("policy") == name]
    return _episode_values(mine) if mine else None


def _pm(mean: float, std: float, fmt: str) -> str:
    if math.isnan(mean):
        return "–"
    return f"{mean:{fmt}}" if math.isnan(std) else f"{mean:{fmt}}±{std:{fmt}}"


@dataclass
class Row:
    label: str
    x: float | None
    seeds: list[int]
    """The seeds (training seeds; an evaluation row's: its episode seeds) with a value."""
    values: list[dict]
    """Per seed (in ``seeds`` order)."""
    paper: dict
    baselines: dict = field(default_factory=dict)
    """Baseline name -> its values on each seed's evaluation episodes (``seeds`` order)."""


def aggregate(spec: ExperimentSpec, trials: list, seeds: tuple[int, ...]) -> list[Row]:
    """The spec's rows, each with its recorded seeds' values and baselines."""
    by_key = {t.key: t for t in trials}
    rows = []
    for cond in spec.conditions:
        got_seeds, vals, base = [], [], {b: [] for b in BASELINES}
        for s in seeds:
            t = _trial(by_key, cond, s, trials[0].budget) if trials else None
            v = seed_values(t) if t is not None else None
            if v is not None:
                got_seeds.append(s)
                vals.append(v)
                for b in BASELINES:
                    base[b].append(baseline_values(t, b))
        rows.append(Row(cond.label, cond.x, got_seeds, vals, dict(cond.paper),
                        {b: v for b, v in base.items() if v and all(x is not None for x in v)}))
    return rows


def _cause(failure: str) -> str:
    """A failure's cause without the AUVs, times and values it names, so that causes count
    over episodes: ``AUV(s) [1] left the area by > 50 m`` -> ``left the area by > 50 m``;
    ``simulation diverged: non-finite state at t = 412.000 s ...`` -> ``simulation
    diverged``."""
    text = failure.strip()
    if text.startswith("simulation diverged"):
        return "simulation diverged"
    return re.sub(r"^AUV\(s\) \[[\d, ]*\] ", "", text)


def _steps(e: dict) -> float:
    try:
        return float(e.get("steps") or "nan")
    except ValueError:
        return math.nan


def _failure_row(label: str, episodes: list[dict]) -> dict | None:
    failed = [e for e in episodes if e.get("failure")]
    if not failed:
        return None
    steps = np.asarray([_steps(e) for e in failed])
    steps = steps[np.isfinite(steps)]
    causes = Counter(_cause(e["failure"]) for e in failed)
    return {"policy": label, "failed / episodes": f"{len(failed)}/{len(episodes)}",
            "how they ended": "; ".join(f"{c} ({k})" for c, k in
                                        sorted(causes.items(), key=lambda x: (-x[1], x[0]))),
            "steps at the end, median [min, max]":
                f"{np.median(steps):g} [{steps.min():g}, {steps.max():g}]" if steps.size
                else "–"}


def failure_cells(spec: ExperimentSpec, trials: list, seeds: tuple[int, ...]) -> list[dict]:
    """How each row's failed evaluation episodes ended, from the records: over the episodes
    of all its recorded seeds (a baseline: its episodes, the same for every seed), the
    failed count, each cause with its count and the step at which they ended (median, range).
    Rows without a failed episode are left out."""
    by_key = {t.key: t for t in trials}
    own, base = [], []
    for cond in spec.conditions:
        eps, recs = [], []
        for s in seeds:
            t = _trial(by_key, cond, s, trials[0].budget) if trials else None
            rows = _record_rows(t)
            if rows is None or not [r for r in rows if r.get("policy") not in BASELINES]:
                continue
            eps += [r for r in rows if r.get("policy") not in BASELINES]
            recs.append(rows)
        if (r := _failure_row(cond.label, eps)) is not None:
            own.append(r)
        for b in BASELINES:  # as in the baselines' table: only where every seed played it
            mine = [[e for e in rows if e.get("policy") == b] for rows in recs]
            if mine and all(mine) and (r := _failure_row(f"{b} ({cond.label})",
                                                         mine[0])) is not None:
                base.append(r)
    return own + base


EARLY_END_BLOCKS = 6
"""Training episodes are cut into this many equal blocks for :func:`early_end_cells`."""


def early_end_cells(spec: ExperimentSpec, trials: list, budget: Budget,
                    seeds: tuple[int, ...]) -> list[dict]:
    """How often training episodes ended early (an AUV failed) as training went on: per row,
    the share of episodes with ``terminated`` in each of :data:`EARLY_END_BLOCKS` equal
    blocks of the budget's episodes, the mean over its recorded seeds (from their
    ``train.csv``). It tells a policy that learned to stay in the water and the area from
    one whose episodes kept ending early. Rows without a record are left out."""
    by_key = {t.key: t for t in trials}
    n_blocks = max(1, min(EARLY_END_BLOCKS, budget.episodes))
    edges = np.linspace(0, budget.episodes, n_blocks + 1).round().astype(int)
    heads = [f"episodes {a + 1}–{b}" if b > a + 1 else f"episode {b}"
             for a, b in zip(edges[:-1], edges[1:], strict=True)]
    out = []
    for cond in spec.conditions:
        shares = []
        for s in seeds:
            rows = _record_rows(_trial(by_key, cond, s, budget), "train.csv")
            if rows is None or "terminated" not in rows[0]:
                continue
            term = np.asarray([str(r["terminated"]).strip() not in ("", "0", "False")
                               for r in rows], float)
            # a block the run did not reach (a record of a shorter run) has no share
            shares.append([float(term[a:b].mean()) if b <= term.size else math.nan
                           for a, b in zip(edges[:-1], edges[1:], strict=True)])
        if shares:
            cells = {}
            for h, col in zip(heads, zip(*shares, strict=True), strict=True):
                got = [v for v in col if math.isfinite(v)]
                cells[h] = f"{sum(got) / len(got):.2f}" if got else "–"
            out.append({"policy": cond.label, "n": len(shares), **cells})
    return out


def row_cells(row: Row, n_label: str = "n") -> dict:
    """The Markdown/CSV cells of one row."""
    cells = {"policy": row.label, n_label: len(row.values)}
    for col, _, fmt, _ in METRICS:
        if row.values and col in row.values[0]:
            cells[col] = _pm(*mean_std([v[col] for v in row.values])[:2], fmt)
    if row.values:
        traj = np.asarray([v["Trajectory lengths (m)"] for v in row.values], float)
        cells["Trajectory lengths (m)"] = "(" + ", ".join(
            _pm(*mean_std(traj[:, k])[:2], ".0f") for k in range(traj.shape[1])) + ")"
        if "env steps" in row.values[0]:
            cells["training env steps"] = _pm(*mean_std([v["env steps"]
                                                         for v in row.values])[:2], ".0f")
        cells["failed episodes"] = sum(v["failures"] for v in row.values)
    return cells


def _direction(metric: str) -> bool:
    return next(h for c, _, _, h in METRICS if c == metric)


def _paired_cells(a_label: str, b_label: str, metric: str, va, vb) -> dict:
    p = paired_difference(va, vb, higher_is_better=_direction(metric))
    return {"A": a_label, "B": b_label, "metric": metric, "n": p.n,
            "A better on": f"{p.better}/{p.n}",
            "mean A − B": format_diff(p.mean) if p.n else "–",
            "95 % CI": format_ci(p),
            "CI excludes 0": ("yes" if p.excludes_zero else "no") if p.n > 1 else "–",
            "paired t p": "–" if math.isnan(p.p_t) else f"{p.p_t:.3g}",
            "Wilcoxon p": "–" if math.isnan(p.p_wilcoxon) else f"{p.p_wilcoxon:.3g}"}


def _finite_pairs(va: list[float], vb: list[float]) -> tuple[list[float], list[float]]:
    ok = [i for i, (x, y) in enumerate(zip(va, vb, strict=True))
          if math.isfinite(x) and math.isfinite(y)]
    return [va[i] for i in ok], [vb[i] for i in ok]


def paired(a: Row, b: Row, metric: str) -> dict:
    """A vs B on ``metric`` over their common seeds (the cells of one comparison)."""
    common = [s for s in a.seeds if s in b.seeds and metric in a.values[a.seeds.index(s)]
              and metric in b.values[b.seeds.index(s)]]
    va = [a.values[a.seeds.index(s)][metric] for s in common]
    vb = [b.values[b.seeds.index(s)][metric] for s in common]
    return _paired_cells(a.label, b.label, metric, *_finite_pairs(va, vb))


def paired_baseline(a: Row, name: str, metric: str) -> dict:
    """Row ``a`` against baseline ``name`` on the same evaluation episodes, seed by seed."""
    base = a.baselines.get(name, [])
    va = [v[metric] for v in a.values if metric in v]
    vb = [v[metric] for v in base if metric in v]
    if len(va) != len(vb):
        va, vb = [], []
    return _paired_cells(a.label, name, metric, *_finite_pairs(va, vb))


def _header(spec: ExperimentSpec, budget: Budget, seeds: tuple[int, ...]) -> str:
    pb = PAPER_BUDGET
    less = (f" — less than the paper's {pb.episodes} episodes" if budget.episodes < pb.episodes
            else f" — less than the paper's {pb.steps_per_episode} steps per episode"
            if budget.steps_per_episode < pb.steps_per_episode else "")
    return (f"# {spec.title} — budget {budget.name}{less}, seeds {', '.join(map(str, seeds))}"
            f"\n\n{budget.describe()}; seeds {', '.join(map(str, seeds))}. Each seed's value "
            f"is the mean of its evaluation episodes (held-out seeds {EVAL_SEED}.."
            f"{EVAL_SEED + budget.eval_episodes - 1}, deterministic, the final actor); a row is "
            "the mean ± sample std (ddof 1) over its n seeds; `training env steps` is the "
            "environment steps its training had (episodes end early when an AUV fails). "
            "Greedy and random are played on the same evaluation episodes as every trial.")


def _seeds_text(rows: list[Row], seeds: tuple[int, ...]) -> str:
    """The seeds a figure's data come from: ``seeds 0, 1, 2`` or, where rows differ, each
    row's."""
    if all(r.seeds == list(seeds) for r in rows if r.values):
        return f"seeds {', '.join(map(str, seeds))}"
    parts = [f"{r.label}: {', '.join(map(str, r.seeds)) or 'none'}" for r in rows]
    return "seeds " + "; ".join(parts)


def write_report(spec: ExperimentSpec, trials: list, budget: Budget,
                 seeds: tuple[int, ...], guard, notes: list[str]) -> list[Path]:
    """Writes a training grid's tables (Markdown, CSV) and figures (PNG) through ``guard``."""
    files: list[Path] = []
    rows = aggregate(spec, trials, seeds)
    tag = f"budget {budget.name}, {_seeds_text(rows, seeds)}"
    missing = [r.label for r in rows if len(r.values) < len(seeds)]
    if missing:
        notes.append(f"{spec.name}: rows without every seed recorded: {', '.join(missing)}")
    if spec.table and rows:
        cells = [row_cells(r) for r in rows]
        text = [_header(spec, budget, seeds), "", markdown_table(cells)]
        base_cells = []
        for r in rows:
            for b, vals in r.baselines.items():
                # the same episodes for every seed: its values per seed coincide
                c = row_cells(Row(f"{b} ({r.label})", r.x, r.seeds[:1], vals[:1], {}),
                              n_label="seeds")
                c.pop("seeds", None)
                base_cells.append({"policy": c.pop("policy"),
                                   "episodes": vals[0]["episodes"], **c})
        if base_cells:
            text += ["", "The scripted baselines on the same evaluation episodes (each row "
                     "the mean over its episodes; the same for every training seed):", "",
                     markdown_table(base_cells)]
        early = early_end_cells(spec, trials, budget, seeds)
        if early:
            text += ["", "Training episodes that ended early (an AUV failed), the share per "
                     "block of the training, mean over the recorded seeds:", "",
                     markdown_table(early)]
        fails = failure_cells(spec, trials, seeds)
        if fails:
            text += ["", "How the failed episodes ended (an episode ends early when an AUV "
                     "leaves the water or the area by > 50 m, or the simulation diverges; "
                     "each cause with its count of episodes):", "", markdown_table(fails)]
        paper = [dict(policy=r.label, **r.paper) for r in rows if r.paper]
        if paper:
            text += ["", f"The paper's numbers ({spec.paper_ref}; its kinematic 2-D toolkit, "
                     "its reward and budget):", "", markdown_table(paper)]
        comps = [paired(_row(rows, a), _row(rows, b), m)
                 for a, b in (*spec.comparisons, *spec.questions)
                 for m in spec.paired_metrics if _row(rows, a) and _row(rows, b)]
        comps += [paired_baseline(r, b, m) for r in rows for b in BASELINES
                  if b in r.baselines for m in spec.paired_metrics]
        if comps:
            asked = (", this project's questions (A against B: the paper ran no such "
                     "comparison)" if spec.questions else "")
            text += ["", "Paired over training seeds (each seed's evaluation episodes on both "
                     f"sides): the paper's claims (A beats B){asked} and every row against the "
                     "baselines; 95 % CI of the mean difference from t with n − 1 degrees of "
                     "freedom:", "", markdown_table(comps)]
            files.append(guard.write_text("paired.csv", csv_text(comps)))
        if notes:
            text += ["", *[f"Note: {n}" for n in notes]]
        files.append(guard.write_text("table.md", "\n".join(text) + "\n"))
        files.append(guard.write_text("table.csv", csv_text(cells + base_cells)))
        per_seed = [dict(policy=r.label, seed=s, **{k: (json.dumps([round(x, 1) for x in v])
                                                       if isinstance(v, list) else v)
                                                    for k, v in val.items()})
                    for r in rows for s, val in zip(r.seeds, r.values, strict=True)]
        if per_seed:
            files.append(guard.write_text("seeds.csv", csv_text(per_seed)))
    from usvauv_mj.apps.experiments import figures

    for kind in spec.figures:
        files += figures.draw(kind, spec, rows, trials, budget, seeds, guard, tag)
    return files


def _row(rows: list[Row], label: str) -> Row | None:
    return next((r for r in rows if r.label == label), None)


# -- evaluation-only artefacts ----------------------------------------------------------------
def eval_rows(spec: ExperimentSpec, plans: list) -> list[Row]:
    """The spec's evaluation rows from their records: each episode one "seed" (its episode
    seed), its metrics as they are (a mean over one episode)."""
    out = []
    for row, plan in zip(spec.evaluations, plans, strict=True):
        seeds, vals = [], []
        if plan.recorded:
            for r in read_csv(plan.record_dir / "episodes.csv"):
                seeds.append(int(r["seed"]))
                vals.append(_episode_values([r]))
        out.append(Row(row.label, row.x, seeds, vals, dict(row.paper)))
    return out


def _eval_header(spec: ExperimentSpec, budget: EvalBudget, plans: list) -> str:
    actors = list(dict.fromkeys((p.actor_label, p.actor_sha256, p.row.n_auvs) for p in plans))
    by_actor: dict = {}
    for label, sha, n in actors:
        by_actor.setdefault((label, sha), []).append(n)
    who = "; ".join(f"{label} (sha256 {sha[:12]}…, N = {', '.join(map(str, ns))})"
                    for (label, sha), ns in by_actor.items())
    return (f"# {spec.title} — evaluation only, {budget.episodes} episodes x {budget.steps} "
            f"steps per row\n\nNothing trained: one trained actor per N, {who}, played on "
            f"{budget.describe()}; the USV planner, its options or N are the only thing that "
            "changes between rows. A row is the mean ± sample std (ddof 1) over its n "
            "episodes; `positioning error` is the EKF estimate's horizontal error, `raw USBL "
            "error` the raw fix's (both against the true positions, mean over the steps and "
            "the AUVs).")


def _plan_text(budget: EvalBudget, plans: list) -> str:
    actors = sorted({p.actor_sha256[:12] for p in plans})
    return (f"{budget.episodes} episodes x {budget.steps} steps per row, seeds "
            f"{budget.first_seed}..{budget.first_seed + budget.episodes - 1}, actor "
            f"{', '.join(actors)}")


def write_eval_report(spec: ExperimentSpec, plans: list, budget: EvalBudget, guard,
                      notes: list[str]) -> list[Path]:
    """Writes an evaluation-only artefact's tables and figures through ``guard``."""
    files: list[Path] = []
    rows = eval_rows(spec, plans)
    missing = [r.label for r in rows if not r.values]
    if missing:
        notes.append(f"{spec.name}: rows not evaluated yet: {', '.join(missing)}")
    if spec.table:
        cells = []
        for r in rows:
            c = row_cells(r, n_label="episodes")
            cells.append({"row": c.pop("policy"), **c})
        text = [_eval_header(spec, budget, plans), "", markdown_table(cells)]
        paper = [dict(row=r.label, **r.paper) for r in rows if r.paper]
        if paper:
            text += ["", f"The paper's numbers ({spec.paper_ref}; its kinematic 2-D toolkit, "
                     "each row a separately trained policy):", "", markdown_table(paper)]
        comps = [paired(_row(rows, a), _row(rows, b), m) for a, b in spec.comparisons
                 for m in spec.paired_metrics if _row(rows, a) and _row(rows, b)
                 and _row(rows, a).values and _row(rows, b).values]
        if comps:
            text += ["", "Paired episode by episode (the same held-out seeds in both rows; "
                     "the paper's claim is that A beats B); 95 % CI of the mean difference "
                     "from t with n − 1 degrees of freedom:", "", markdown_table(comps)]
            files.append(guard.write_text("paired.csv", csv_text(comps)))
        if notes:
            text += ["", *[f"Note: {n}" for n in notes]]
        files.append(guard.write_text("table.md", "\n".join(text) + "\n"))
        files.append(guard.write_text("table.csv", csv_text(cells)))
        per_ep = [dict(row=r.label, **{k: (json.dumps([round(x, 1) for x in v])
                                           if isinstance(v, list) else v)
                                       for k, v in val.items() if k != "episodes"}, seed=s)
                  for r in rows for s, val in zip(r.seeds, r.values, strict=True)]
        if per_ep:
            files.append(guard.write_text("episodes_by_row.csv", csv_text(per_ep)))
    from usvauv_mj.apps.experiments import figures

    tag = _plan_text(budget, plans)
    for kind in spec.figures:
        files += figures.draw_eval(kind, spec, rows, plans, budget, guard, tag)
    return files

"""Evaluation-only artefacts: one trained actor played on paired held-out seeds, one row per
USV planner (or nit, or N), on Ray; each finished row recorded.

Every row of an artefact plays the same held-out seeds (200 000 + i, i < episodes) with the
same actor: the shipped one for the row's N (``--policy auto``, ``usvauv_mj/assets/
policies.json``) or the ``--policy PATH`` given; the USV planner and its options (or N) are
the only thing that changes between rows, so rows are compared pairwise, seed by seed. Every
episode is a 1-CPU Ray task (:func:`~usvauv_mj.apps.experiments.tasks.evaluation_episode`); when a
row's episodes are all in, its record (:mod:`~usvauv_mj.apps.experiments.records`) is written: its
episodes, its per-step curves (means over the episodes) and its first episode step by step.
Rows equal in two artefacts (FIM on aopt at nit 24, N = 2, is Table V's FIM row, Table VI's
nit 24, Fig. 8's N = 2 on aopt and Fig. 10's row) are one record.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usvauv_mj.apps.experiments import records
from usvauv_mj.apps.experiments.specs import EvalBudget, EvalRow, ExperimentSpec

__all__ = ["EvalPlan", "EvalResult", "resolve_actor", "plan_evaluations", "run_evaluations",
           "summarise_row", "CURVES", "CURVE_QUANTILES"]

CURVES = ("raw_m", "ekf_m", "neg_det_j", "aopt")
"""The per-step quantities of a row's ``curves.npz`` (each with ``_mean``, ``_std``, ``_n``
and the quantiles of :data:`CURVE_QUANTILES` as ``_q10``, ``_q50``, ``_q90``)."""

CURVE_QUANTILES = (10, 50, 90)
"""Percentiles over the episodes still running at each step: a band that stays inside the
data (a ± std band of a skewed, positive quantity such as a CRB crosses zero)."""


def _shown(path: str) -> str:
    """A path with the package's own folder written as ``usvauv_mj/``."""
    import usvauv_mj

    pkg = str(Path(usvauv_mj.__file__).resolve().parent)
    p = str(Path(path).resolve())
    return "usvauv_mj/" + p[len(pkg) + 1:] if p.startswith(pkg + os.sep) else path


def resolve_actor(policy: str, n_auvs: int) -> tuple[str, str, str]:
    """The actor of a row at ``n_auvs``: ``auto`` is the shipped one for that N, else
    ``policy`` is an ``.npz`` actor (a shared actor serves any N; independent learners only
    their own N).

    Returns:
        (path, SHA-256 of the file, label).

    Raises:
        ValueError: no shipped actor for N, an unreadable actor or one for another N.
        FileNotFoundError: no such file.
    """
    from usvauv_mj.policies.actors import load_actor
    from usvauv_mj.safeio import file_sha256

    if policy == "auto":
        from usvauv_mj.policies.manifest import policy_for

        shipped = policy_for(n_auvs)
        if shipped is None:
            raise ValueError(f"--policy auto: no shipped actor serves N = {n_auvs} "
                             "(usvauv_mj/assets/policies.json); expected --policy PATH")
        return shipped.path, file_sha256(shipped.path), shipped.label
    if not os.path.isfile(policy):
        raise FileNotFoundError(f"--policy {policy!r}: no such file; expected an .npz actor "
                                "(a run's actor.npz or best_actor.npz) or auto")
    actor = load_actor(policy)
    if not actor.shared and actor.n_agents != n_auvs:
        raise ValueError(f"--policy {policy}: independent learners for N = {actor.n_agents}, "
                         f"but a row needs N = {n_auvs} (a shared actor serves any N)")
    label = str(actor.meta.get("label") or f"{str(actor.meta.get('algorithm', 'td3')).upper()}"
                f" actor {Path(policy).name}")
    return os.path.abspath(policy), file_sha256(policy), label


@dataclass
class EvalPlan:
    """One row to evaluate (or already recorded) and where its record goes."""

    row: EvalRow
    actor_path: str
    actor_sha256: str
    actor_label: str
    budget: EvalBudget
    record_dir: Path

    @property
    def key(self) -> str:
        return self.row.key(self.actor_sha256, self.budget)

    @property
    def recorded(self) -> bool:
        return records.has_record(self.record_dir, "record.json")

    def meta(self) -> dict:
        """``record.json`` (before its file list)."""
        return dict(key=self.key, identity=self.row.identity(self.actor_sha256, self.budget),
                    label=self.row.label, task_options=self.row.task_options(),
                    actor={"path": _shown(self.actor_path), "sha256": self.actor_sha256,
                           "label": self.actor_label})


def plan_evaluations(specs: list[ExperimentSpec], budget: EvalBudget, policy: str,
                     records_dir: str | os.PathLike) -> dict[str, list[EvalPlan]]:
    """Every spec's rows as plans (a row equal in two specs: one plan, shared).

    Returns:
        Spec name -> its plans, in its rows' order.

    Raises:
        ValueError, FileNotFoundError: an actor that cannot serve a row (:func:`resolve_actor`).
    """
    actors: dict[int, tuple[str, str, str]] = {}
    by_key: dict[str, EvalPlan] = {}
    out: dict[str, list[EvalPlan]] = {}
    for spec in specs:
        plans = []
        for row in spec.evaluations:
            if row.n_auvs not in actors:
                actors[row.n_auvs] = resolve_actor(policy, row.n_auvs)
            path, sha, label = actors[row.n_auvs]
            key = row.key(sha, budget)
            if key not in by_key:
                by_key[key] = EvalPlan(row, path, sha, label, budget, records.eval_record_dir(
                    records_dir, budget.tag, row.dirname(sha, budget)))
            plans.append(by_key[key])
        out[spec.name] = plans
    return out


def summarise_row(results: list[dict], steps: int) -> tuple[list[dict], dict, dict | None]:
    """A row's episodes (by seed), its per-step curves and its first episode's trace.

    Args:
        results: :func:`~usvauv_mj.apps.experiments.tasks.evaluation_episode`'s outputs.
        steps: the episodes' full length (curves are padded with NaN past an early end).

    Returns:
        (episode rows, curves: ``t_s`` and, per :data:`CURVES` quantity, the mean over the
        episodes still running at each step, its sample std (NaN for one) and their count,
        the first seed's trace or None). Each quantity also has its
        :data:`CURVE_QUANTILES` percentiles over the same episodes (NaN where none runs).
    """
    results = sorted(results, key=lambda r: r["seed"])
    episodes = [dict(r["metrics"]) for r in results]
    curves: dict = {"t_s": np.arange(1, steps + 1, dtype=np.float32)}
    for q in CURVES:
        m = np.full((len(results), steps), np.nan)
        for i, r in enumerate(results):
            v = np.asarray(r["steps"][q], float)[:steps]
            m[i, :v.size] = v
        n = np.sum(np.isfinite(m), axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            total = np.nansum(m, axis=0)
            mean = np.where(n > 0, total / np.maximum(n, 1), np.nan)
            dev = np.nansum((m - mean) ** 2, axis=0)
            std = np.where(n > 1, np.sqrt(dev / np.maximum(n - 1, 1)), np.nan)
        curves[f"{q}_mean"] = mean.astype(np.float32)
        curves[f"{q}_std"] = std.astype(np.float32)
        curves[f"{q}_n"] = n.astype(np.int16)
        running = n > 0
        for pct in CURVE_QUANTILES:
            qv = np.full(steps, np.nan)
            if np.any(running):
                with np.errstate(invalid="ignore"):
                    qv[running] = np.nanpercentile(m[:, running], pct, axis=0)
            curves[f"{q}_q{pct}"] = qv.astype(np.float32)
    trace = results[0]["trace"] if results and results[0]["trace"] is not None else None
    return episodes, curves, trace


@dataclass
class EvalResult:
    """What :func:`run_evaluations` did."""

    actions: dict[str, str] = field(default_factory=dict)
    """Row key -> recorded (found), evaluated (this run) or failed."""
    failures: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def run_evaluations(name: str, plans: list[EvalPlan], address: str | None = None,
                    num_cpus: int | None = None,
                    write: Callable[[str], None] | None = None) -> EvalResult:
    """Plays every episode of every row without a record, on Ray, and records each row as
    its last episode comes in; returns when all are recorded or failed.

    Args:
        name: the artefact, for the progress lines.
        plans: the rows (each once: :func:`plan_evaluations` shares equal rows).
        address: a Ray cluster (None: ``RAY_ADDRESS``, else a local Ray on this machine).
        num_cpus: CPUs of the local Ray.
        write: where progress lines go (default stderr).
    """
    from usvauv_mj.apps.experiments import ray_grid as grid
    from usvauv_mj.apps.experiments import tasks
    from usvauv_mj.apps.experiments.ray_grid import _fmt_s
    from usvauv_mj.apps.experiments.specs import EVAL_STEPS_PER_S

    write = write or (lambda s: print(s, file=sys.stderr, flush=True))
    t0 = time.time()
    res = EvalResult()
    unique = list({p.key: p for p in plans}.values())
    todo = []
    for p in unique:
        if p.recorded:
            res.actions[p.key] = "recorded"
        else:
            todo.append(p)
    if not todo:
        write(f"[{name}] all {len(unique)} rows are evaluated and recorded (nothing to run)")
        return res
    ray = grid._init_ray(address, num_cpus)
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        refs = _submit_episodes(ray.remote(num_cpus=1)(tasks.evaluation_episode), todo)
        got: dict[str, list[dict]] = {p.key: [] for p in todo}
        failed: set[str] = set()
        total = sum(p.budget.episodes for p in todo)
        walls: list[float] = []
        last = ""
        done_eps = 0  # episodes back so far (a recorded row's leave ``got``)
        while refs:
            left = total - done_eps
            per = (float(np.mean(walls)) if walls
                   else todo[0].budget.steps / EVAL_STEPS_PER_S)
            rows_done = sum(1 for p in todo if p.key in res.actions)
            line = (f"[{name}] evaluation rows: {rows_done} done / {len(todo) - rows_done} "
                    f"to go of {len(todo)} ({len(unique) - len(todo)} recorded before)"
                    f"{f' / {len(failed)} failed' if failed else ''}; episodes "
                    f"{done_eps}/{total}")
            if line != last:
                last = line
                write(f"{line}; elapsed {_fmt_s(time.time() - t0)}, ETA "
                      f"{_fmt_s(per * left / max(1, cpus))}")
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=2.0)
            for ref in ready:
                done_eps += 1
                _take_episode(ray, ref, refs.pop(ref), got, failed, walls, res)
    finally:
        ray.shutdown()
    res.wall_s = time.time() - t0
    return res


def _submit_episodes(play, todo: list[EvalPlan]) -> dict:
    """Every episode of every row in ``todo`` submitted to Ray (``play``: the remote
    :func:`~usvauv_mj.apps.experiments.tasks.evaluation_episode`, a row's first episode
    traced); returns ref -> its row."""
    refs: dict = {}
    for p in todo:
        for i in range(p.budget.episodes):
            seed = p.budget.first_seed + i
            ref = play.remote(p.actor_path, p.row.n_auvs, p.row.sea, p.row.planner,
                              p.row.task_options(), p.budget.steps, seed,
                              seed == p.budget.first_seed)
            refs[ref] = p
    return refs


def _take_episode(ray, ref, p: EvalPlan, got: dict[str, list[dict]], failed: set[str],
                  walls: list[float], res: EvalResult) -> None:
    """One finished episode of row ``p``: kept in ``got`` (its wall time in ``walls``) and,
    when it is the row's last, the row summarised and recorded. A crashed episode fails its
    row (once, in ``failed`` and ``res``); the episodes of a failed row are dropped."""
    try:
        out = ray.get(ref)
    except Exception as exc:  # noqa: BLE001 - an episode's crash fails its row
        why = (str(exc).strip().splitlines() or [""])[-1]
        if p.key not in failed:
            failed.add(p.key)
            res.actions[p.key] = "failed"
            res.failures.append(f"evaluation of {p.row.label} ({p.record_dir.name})"
                                f" failed: {type(exc).__name__}: {why}")
        return
    if p.key in failed:
        return
    walls.append(float(out.get("wall_s", 0.0)))
    got[p.key].append(out)
    if len(got[p.key]) == p.budget.episodes:
        episodes, curves, trace = summarise_row(got.pop(p.key), p.budget.steps)
        try:
            records.write_eval_record(p.record_dir, p.meta(), episodes, curves, trace)
            res.actions[p.key] = "evaluated"
        except OSError as exc:
            failed.add(p.key)
            res.actions[p.key] = "failed"
            res.failures.append(f"recording {p.record_dir} failed ({exc})")

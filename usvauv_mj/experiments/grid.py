"""Runs an experiment's grid on Ray: training trials, then their evaluations and traces.

Ray is started inside the command on the local machine's cores (``address="local"``), or joins a
cluster (``--address`` / ``RAY_ADDRESS``; the trials directory must then be shared by the
nodes). Every training run is a Ray task that declares its CPUs (2: learner + collector
process; 1 with the smoke budget's in-process collection); evaluations and traces are
1-CPU tasks submitted as soon as their trial finishes. Re-running a command skips finished
trials and evaluations and resumes killed trials from their checkpoints.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from usvauv_mj.experiments.specs import Budget, Condition, ExperimentSpec, TrialSpec
from usvauv_mj.experiments.tasks import trial_state

__all__ = ["Trial", "GridResult", "plan_trials", "run_grid", "Progress"]

EVAL_SEED = 200_000
"""``training.evaluate``'s first held-out seed (training uses the run's seed, validation
100 000 + i)."""


@dataclass
class Trial:
    """One (condition, seed) of an experiment and where its files are."""

    condition: Condition
    spec: TrialSpec
    run_dir: Path
    budget: Budget

    @property
    def key(self) -> str:
        return self.spec.key(self.budget)

    @property
    def actor(self) -> Path:
        """The final actor (end of training), the one that is evaluated."""
        return self.run_dir / "actor.npz"

    @property
    def eval_dir(self) -> Path:
        return self.run_dir / f"eval-{self.budget.eval_episodes}x{self.budget.steps_per_episode}"

    @property
    def trace_path(self) -> Path:
        return self.trace_file(None)

    def trace_file(self, criterion: str | None) -> Path:
        """The traced episode with the trial's own USV (None), or with the USV planning on
        ``criterion`` instead."""
        usv = "" if criterion is None else f"-usv-{criterion}"
        return self.run_dir / f"trace-seed{EVAL_SEED}-{self.budget.steps_per_episode}{usv}.npz"

    def state(self) -> str:
        return trial_state(self.run_dir)


@dataclass
class GridResult:
    """What a grid run did."""

    trials: list[Trial]
    actions: dict[str, str] = field(default_factory=dict)
    """Trial key -> skipped, started, resumed, restarted (this invocation)."""
    failures: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def plan_trials(specs: list[ExperimentSpec], budget: Budget, seeds: tuple[int, ...],
                trials_dir: Path) -> list[Trial]:
    """Every trial of ``specs``, each once (artefacts that share a configuration share it)."""
    out: dict[str, Trial] = {}
    for spec in specs:
        for cond, t in spec.trials(seeds):
            k = t.key(budget)
            if k not in out:
                out[k] = Trial(cond, t, trials_dir / t.dirname(budget), budget)
    return list(out.values())


def _fmt_s(s: float) -> str:
    s = max(0, int(round(s)))
    h, rem = divmod(s, 3600)
    return f"{h}:{rem // 60:02d}:{rem % 60:02d}"


def episodes_logged(run_dir: Path) -> int:
    """Training episodes a trial has logged so far (rows of its ``train.csv``)."""
    try:
        with open(run_dir / "train.csv", encoding="utf-8") as f:
            return max(0, sum(1 for _ in f) - 1)
    except OSError:
        return 0


class Progress:
    """Trials done / running / pending and an ETA, one line per change (stderr).

    The ETA counts the work left, not the trials left: a trial resumed at episode k of E has
    1 − k/E of its training to go. A whole trial's cost is the wall time of the trials finished
    in this run over the share of a trial they trained, summed over them (before the first:
    ``guess_s``); the evaluations left add ``eval_s`` each on ``eval_slots`` CPUs.
    """

    def __init__(self, name: str, total: int, slots: int, guess_s: float,
                 write: Callable[[str], None] | None = None, eval_s: float = 0.0,
                 eval_slots: int = 1) -> None:
        self.name, self.total, self.slots, self.guess_s = name, total, max(1, slots), guess_s
        self.eval_s, self.eval_slots = eval_s, max(1, eval_slots)
        self.t0 = time.time()
        self.walls: list[tuple[float, float]] = []
        """Per finished trial: (its wall time, the share of the trial it trained)."""
        self.write = write or (lambda line: print(line, file=sys.stderr, flush=True))
        self.last = ""

    def finished(self, wall_s: float, share: float) -> None:
        """A trial finished after ``wall_s`` s of training ``share`` (0..1] of it."""
        if share > 0.0:
            self.walls.append((wall_s, share))

    def eta_s(self, work_left: float, evals_left: int = 0) -> float:
        """``work_left``: trials still to train, in whole trials (resumed ones count their
        share left); ``evals_left``: evaluations and traces not yet done."""
        per = (sum(w for w, _ in self.walls) / sum(s for _, s in self.walls) if self.walls
               else self.guess_s)
        return (per * work_left / self.slots
                + self.eval_s * evals_left / self.eval_slots)

    def show(self, done: int, running: int, pending: int, evals_done: int, evals_total: int,
             failed: int = 0, work_left: float | None = None) -> None:
        if work_left is None:
            work_left = float(running + pending)
        line = (f"[{self.name}] trials: {done} done / {running} running / {pending} pending"
                f"{f' / {failed} failed' if failed else ''} of {self.total}; evaluations "
                f"{evals_done}/{evals_total}; elapsed {_fmt_s(time.time() - self.t0)}, ETA "
                f"{_fmt_s(self.eta_s(work_left, max(0, evals_total - evals_done - failed)))}")
        if line.split("; elapsed")[0] != self.last:
            self.last = line.split("; elapsed")[0]
            self.write(line)


def _init_ray(address: str | None, num_cpus: int | None):
    try:
        import ray
    except ModuleNotFoundError:
        raise ModuleNotFoundError("ray is not installed: pip install 'usvauv_mj[experiments]' "
                                  "(ray[default] 2.60)", name="ray") from None
    address = address or os.environ.get("RAY_ADDRESS") or None
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    kw = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    if address:
        ray.init(address=address, **kw)
    else:
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count() or 1,
                 object_store_memory=100 * 1024 * 1024, **kw)
    return ray


def run_grid(name: str, trials: list[Trial], address: str | None = None,
             num_cpus: int | None = None, write: Callable[[str], None] | None = None,
             traced: dict[str, tuple[str | None, ...]] | set[str] | None = None
             ) -> GridResult:
    """Trains every trial not yet done, then evaluates (and traces) every trial not yet
    evaluated, all on Ray; returns when all have finished or failed.

    Args:
        name: the experiment's name, for the progress lines.
        trials: from :func:`plan_trials`.
        address: a Ray cluster (None: ``RAY_ADDRESS``, else a local Ray on the local machine).
        num_cpus: CPUs of the local Ray (default: all of the local machine's).
        write: where progress lines go (default stderr).
        traced: keys of the trials that also need traced episodes, each with the USV
            criteria to trace (None: the trial's own USV); a set: their own USV only.
    """
    from usvauv_mj.experiments import tasks
    from usvauv_mj.experiments.specs import EVAL_STEPS_PER_S, STARTUP_S, STEPS_PER_S_LEARNING

    traced = ({k: (None,) for k in traced} if isinstance(traced, set | frozenset)
              else dict(traced or {}))
    t0 = time.time()
    result = GridResult(trials)
    if not trials:
        return result
    budget = trials[0].budget

    def eval_needed(t: Trial) -> bool:
        return not (t.eval_dir / "episodes.csv").is_file()

    def trace_needed(t: Trial) -> bool:
        return any(not t.trace_file(c).is_file() for c in traced.get(t.key, ()))

    if all(t.state() == "done" and not eval_needed(t) and not trace_needed(t) for t in trials):
        for t in trials:
            result.actions[t.key] = "skipped"
        (write or (lambda s: print(s, file=sys.stderr)))(
            f"[{name}] all {len(trials)} trials and their evaluations are done (nothing to run)")
        return result

    ray = _init_ray(address, num_cpus)
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        slots = max(1, cpus // budget.cpus_per_trial)
        guess = STARTUP_S + budget.episodes * budget.steps_per_episode / STEPS_PER_S_LEARNING
        eval_guess = STARTUP_S + budget.eval_episodes * budget.steps_per_episode / \
            EVAL_STEPS_PER_S
        progress = Progress(name, len(trials), slots, guess, write, eval_s=eval_guess,
                            eval_slots=cpus)
        train = ray.remote(tasks.train_trial)
        evaluate = ray.remote(num_cpus=1)(tasks.evaluate_trial)
        trace = ray.remote(num_cpus=1)(tasks.trace_episode)
        pending_train: dict = {}
        submitted_at: dict[str, float] = {}
        follow: dict = {}  # eval/trace refs -> (trial, kind)
        done_keys: set[str] = set()
        evals_total = len(trials) + sum(len(traced.get(t.key, ())) for t in trials)
        evals_done = 0
        share_left: dict[str, float] = {}  # trial key -> share of its training left at submission

        cost: dict = {}  # ref in flight -> the CPUs it holds
        to_train: list[Trial] = []  # in plan order, submitted as CPUs free up

        def submit_followups(t: Trial) -> None:
            nonlocal evals_done
            if eval_needed(t):
                ref = evaluate.remote(t.spec.eval_argv(budget, str(t.actor), str(t.eval_dir)),
                                      str(t.eval_dir))
                follow[ref] = (t, "evaluation")
                cost[ref] = 1
            else:
                evals_done += 1
            for crit in traced.get(t.key, ()):
                if t.trace_file(crit).is_file():
                    evals_done += 1
                    continue
                opts = dict(t.spec.planner_options)
                if crit is not None:
                    opts["criterion"] = crit
                ref = trace.remote(str(t.actor), t.spec.n_auvs, t.spec.sea, t.spec.planner,
                                   opts, budget.steps_per_episode, EVAL_SEED,
                                   str(t.trace_file(crit)))
                follow[ref] = (t, "trace")
                cost[ref] = 1

        def top_up() -> None:
            """Submits the next trainings while their CPUs are free. Evaluations and traces go
            first (they are submitted as soon as a trial finishes and hold their CPU here), so
            a finished trial is evaluated, and ``--report`` can show it, while the grid goes
            on, instead of after every training (Ray would give the CPUs to the trainings that
            were queued before)."""
            while to_train:
                held = sum(cost.values())
                if held and held + budget.cpus_per_trial > cpus:
                    return
                t = to_train.pop(0)
                ref = train.options(num_cpus=budget.cpus_per_trial).remote(
                    t.spec.algorithm, str(t.run_dir), t.spec.train_argv(budget, str(t.run_dir)),
                    ["--episodes", str(budget.episodes)], t.spec.identity(budget))
                pending_train[ref] = t
                cost[ref] = budget.cpus_per_trial
                submitted_at[t.key] = time.time()

        for t in trials:
            if t.state() == "done":
                result.actions[t.key] = "skipped"
                done_keys.add(t.key)
                submit_followups(t)
                continue
            to_train.append(t)
            share_left[t.key] = 1.0 - min(episodes_logged(t.run_dir), budget.episodes) / \
                budget.episodes

        def running_now() -> list[Trial]:
            out = []
            for t in pending_train.values():
                started = t.run_dir / ".started"
                try:
                    s = json.loads(started.read_text())["t"]
                except (OSError, ValueError, KeyError):
                    continue
                if s >= submitted_at[t.key] - 1.0:
                    out.append(t)
            return out

        def work_left(running: list[Trial]) -> float:
            left = sum(share_left[t.key] for t in [*pending_train.values(), *to_train])
            for t in running:  # what it has trained since its submission
                left -= share_left[t.key] - (1.0 - min(episodes_logged(t.run_dir),
                                                       budget.episodes) / budget.episodes)
            return max(0.0, left)

        failed = 0
        while pending_train or follow or to_train:
            top_up()
            running = running_now()
            progress.show(len(done_keys), len(running),
                          len(pending_train) - len(running) + len(to_train), evals_done,
                          evals_total, failed, work_left(running))
            refs = list(pending_train) + list(follow)
            ready, _ = ray.wait(refs, num_returns=1, timeout=2.0)
            for ref in ready:
                cost.pop(ref, None)
                try:
                    out = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a task's crash is one failure
                    last = (str(exc).strip().splitlines() or [""])[-1]  # the cause, one line
                    out = dict(state="failed", status=f"{type(exc).__name__}: {last}")
                if ref in pending_train:
                    t = pending_train.pop(ref)
                    result.actions[t.key] = out.get("action", "failed")
                    if out["state"] == "done":
                        done_keys.add(t.key)
                        if out.get("action") != "skipped":  # trained here, not found done
                            progress.finished(float(out.get("wall_s", 0.0)), share_left[t.key])
                        submit_followups(t)
                    else:
                        failed += 1
                        why = (out.get("status") if out.get("action") == "busy" else
                               f"exit status {out.get('status')}; see "
                               f"{t.run_dir / 'experiment.log'}")
                        result.failures.append(f"training {t.run_dir} failed ({why})")
                else:
                    t, kind = follow.pop(ref)
                    if out["state"] == "done":
                        evals_done += 1
                    else:
                        failed += 1
                        where = t.eval_dir / "evaluate.log" if kind == "evaluation" else t.run_dir
                        why = (out.get("status") if out.get("action") == "busy" else
                               f"exit status {out.get('status')}; see {where}")
                        result.failures.append(f"{kind} of {t.run_dir} failed ({why})")
        progress.show(len(done_keys), 0, 0, evals_done, evals_total, failed)
    finally:
        ray.shutdown()
    result.wall_s = time.time() - t0
    return result

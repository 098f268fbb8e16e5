"""Runs an experiment's grid on Ray: training trials, then their evaluations and records.

Ray is started inside the command on the local machine's cores (``address="local"``), or joins a
cluster (``--address`` / ``RAY_ADDRESS``; the trials directory must then be shared by the
nodes; an address where no Ray answers is refused within seconds). Every training run is a Ray
task that declares its CPUs (2: learner + collector process; 1 with the smoke budget's
in-process collection); evaluations are 1-CPU tasks submitted as soon as their trial finishes,
and an evaluated trial's record (:mod:`~usvauv_mj.apps.experiments.records`) is written at once.
Re-running a command skips every trial that has a record (adding the evaluated actor to a
record written without it, :func:`~usvauv_mj.apps.experiments.records.attach_actor`), records
the finished and evaluated ones, evaluates the finished ones, resumes killed trials from their
checkpoints and restarts those killed before their first checkpoint.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from usvauv_mj.apps.experiments import records
from usvauv_mj.apps.experiments.specs import (
    BASELINES,
    EVAL_SEED,
    Budget,
    Condition,
    ExperimentSpec,
    TrialSpec,
)
from usvauv_mj.apps.experiments.tasks import trial_state

__all__ = ["Trial", "GridResult", "plan_trials", "run_grid", "Progress", "init_ray",
           "check_address", "EVAL_SEED"]


@dataclass
class Trial:
    """One (condition, seed) of an experiment and where its files are."""

    condition: Condition
    spec: TrialSpec
    run_dir: Path
    budget: Budget
    record_dir: Path | None = None
    """Its record (:mod:`~usvauv_mj.apps.experiments.records`); None: none is kept."""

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
    def recorded(self) -> bool:
        """True if its record is written (the trial is done, evaluated and kept)."""
        return (self.record_dir is not None and records.has_record(self.record_dir)
                and records.data_rows(self.record_dir / "episodes.csv") > 0)

    @property
    def evaluated(self) -> bool:
        """True if its evaluation holds at least one episode (an empty ``episodes.csv``, a
        header only, is not an evaluation)."""
        return records.data_rows(self.eval_dir / "episodes.csv") > 0

    def evaluation_settings(self) -> dict:
        """What a record states about its evaluation."""
        return dict(episodes=self.budget.eval_episodes, steps=self.budget.steps_per_episode,
                    first_seed=EVAL_SEED, baselines=list(BASELINES), actor="actor.npz")

    def write_record(self) -> Path | None:
        """Writes its record (once) if it keeps one."""
        if self.record_dir is None:
            return None
        return records.write_trial_record(self.record_dir, self.run_dir, self.eval_dir,
                                          self.spec.identity(self.budget), self.key,
                                          self.evaluation_settings())

    def attach_actor(self) -> bool:
        """Adds the evaluated actor from the trial's folder to a record written without it
        (:func:`~usvauv_mj.apps.experiments.records.attach_actor`)."""
        if self.record_dir is None:
            return False
        return records.attach_actor(self.record_dir, self.run_dir)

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
                trials_dir: Path, records_dir: Path | None = None) -> list[Trial]:
    """Every trial of ``specs``, each once (artefacts that share a configuration share it),
    seed-major across all of them: every row's first seed before any row's second, so a
    grid cut short has every row of every artefact at n >= 1; ``records_dir``: the records
    tree (None: no records)."""
    out: dict[str, Trial] = {}
    for spec in specs:
        for cond, t in spec.trials(seeds):
            k = t.key(budget)
            if k not in out:
                rec = (records.trial_record_dir(records_dir, budget.tag, t.dirname(budget))
                       if records_dir is not None else None)
                out[k] = Trial(cond, t, trials_dir / t.dirname(budget), budget, rec)
    return sorted(out.values(), key=lambda t: seeds.index(t.spec.seed))  # stable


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


def check_address(address: str, timeout_s: float = 10.0) -> None:
    """Refuses a Ray address where nothing answers, before Ray tries (``ray.init`` would retry
    for minutes). ``auto`` and ``local`` are Ray's own lookups and pass.

    Raises:
        ConnectionError: nothing accepts a connection at ``host:port`` within ``timeout_s``.
        ValueError: not ``[ray://]host:port``.
    """
    import socket

    if address in ("auto", "local"):
        return
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--address {address!r}; expected host:port (or ray://host:port, "
                         "auto)")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        why = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise ConnectionError(f"--address {address}: no Ray cluster answers there ({why}); "
                              "expected the address of a running Ray head (ray start --head "
                              "prints it), or no --address for a local Ray") from None


def init_ray(address: str | None, num_cpus: int | None):
    """Ray, started on this machine's cores or joined at ``address`` (else ``RAY_ADDRESS``).

    Raises:
        ModuleNotFoundError: Ray is not installed.
        ConnectionError, ValueError: an address where no Ray answers (:func:`check_address`).
    """
    try:
        import ray
    except ModuleNotFoundError:
        raise ModuleNotFoundError("ray is not installed: pip install 'usvauv_mj[experiments]' "
                                  "(ray[default] 2.60)", name="ray") from None
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        check_address(address)
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    kw = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    if address:
        ray.init(address=address, **kw)
    else:
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count() or 1,
                 object_store_memory=100 * 1024 * 1024, **kw)
    return ray


_init_ray = init_ray  # the tests' seam


def run_grid(name: str, trials: list[Trial], address: str | None = None,
             num_cpus: int | None = None, write: Callable[[str], None] | None = None
             ) -> GridResult:
    """Trains every trial without a record that is not yet done, evaluates every trial not
    yet evaluated and records each evaluated one, all on Ray; returns when all have finished
    or failed.

    Args:
        name: the experiment's name, for the progress lines.
        trials: from :func:`plan_trials`.
        address: a Ray cluster (None: ``RAY_ADDRESS``, else a local Ray on the local machine).
        num_cpus: CPUs of the local Ray (default: all of the local machine's).
        write: where progress lines go (default stderr).
    """
    write = write or (lambda s: print(s, file=sys.stderr, flush=True))
    t0 = time.time()
    result = GridResult(trials)
    if not trials:
        return result
    # what is done already: recorded, or finished and evaluated (recorded now)
    attached = []
    for t in trials:
        if t.recorded:
            result.actions[t.key] = "recorded"
            try:
                if t.attach_actor():
                    attached.append(t.record_dir.name)
            except OSError as exc:  # the record stays as it is; the grid goes on
                write(f"[{name}] could not add its actor to the record {t.record_dir} "
                      f"({exc})")
        elif t.state() == "done" and t.evaluated:
            result.actions[t.key] = "skipped"
            _record(t, result)
    if attached:
        write(f"[{name}] added its evaluated actor (actor.npz, the SHA-256 its record names) "
              f"to {len(attached)} record(s) written without it: {', '.join(attached)}")
    if all(k in result.actions for k in (t.key for t in trials)):
        write(f"[{name}] all {len(trials)} trials are done and evaluated (nothing to run)")
        return result
    ray = _init_ray(address, num_cpus)
    try:
        _GridRun(ray, name, trials, result, write).run()
    finally:
        ray.shutdown()
    result.wall_s = time.time() - t0
    return result


def _record(t: Trial, result: GridResult) -> bool:
    """Writes the record of an evaluated trial; False (and a failure) if it cannot."""
    try:
        t.write_record()
    except OSError as exc:
        result.failures.append(f"recording {t.run_dir} failed ({exc})")
        return False
    return True


class _GridRun:
    """One run of :func:`run_grid` on a started Ray: the trainings still to submit, the
    trainings and evaluations in flight and the CPUs they hold, and the progress shown."""

    def __init__(self, ray, name: str, trials: list[Trial], result: GridResult,
                 write: Callable[[str], None]) -> None:
        from usvauv_mj.apps.experiments import tasks
        from usvauv_mj.apps.experiments.specs import (
            EVAL_STEPS_PER_S,
            STARTUP_S,
            STEPS_PER_S_LEARNING,
        )

        self.ray, self.result = ray, result
        self.budget = budget = trials[0].budget
        self.cpus = int(ray.cluster_resources().get("CPU", 1))
        slots = max(1, self.cpus // budget.cpus_per_trial)
        guess = STARTUP_S + budget.episodes * budget.steps_per_episode / STEPS_PER_S_LEARNING
        eval_guess = STARTUP_S + budget.eval_episodes * budget.steps_per_episode * (
            1 + len(BASELINES)) / EVAL_STEPS_PER_S
        self.progress = Progress(name, len(trials), slots, guess, write, eval_s=eval_guess,
                                 eval_slots=self.cpus)
        self.train = ray.remote(tasks.train_trial)
        self.evaluate = ray.remote(num_cpus=1)(tasks.evaluate_trial)
        self.pending_train: dict = {}  # training refs -> trial
        self.submitted_at: dict[str, float] = {}
        self.follow: dict = {}  # evaluation refs -> trial
        self.done_keys: set[str] = set(result.actions)
        self.evals_total = len(trials)
        self.evals_done = len(self.done_keys)
        self.share_left: dict[str, float] = {}  # trial key -> its training left at submission
        self.cost: dict = {}  # ref in flight -> the CPUs it holds
        self.to_train: list[Trial] = []  # in plan order, submitted as CPUs free up
        self.failed = 0
        for t in trials:
            if t.key in result.actions:
                continue
            if t.state() == "done":
                result.actions[t.key] = "skipped"
                self.done_keys.add(t.key)
                self.submit_evaluation(t)
                continue
            self.to_train.append(t)
            self.share_left[t.key] = 1.0 - min(episodes_logged(t.run_dir), budget.episodes) / \
                budget.episodes
        # a trial that an interruption left with a checkpoint resumes before a fresh one
        # starts (then plan order): that is work already paid for (one cut off before its
        # first checkpoint restarts from scratch, so it keeps its place)
        self.to_train.sort(key=lambda t: t.state() != "resumable")

    def submit_evaluation(self, t: Trial) -> None:
        if t.evaluated:
            self.evals_done += 1
            _record(t, self.result)
            return
        ref = self.evaluate.remote(t.spec.eval_argv(self.budget, str(t.actor), str(t.eval_dir)),
                                   str(t.eval_dir))
        self.follow[ref] = t
        self.cost[ref] = 1

    def top_up(self) -> None:
        """Submits the next trainings while their CPUs are free. Evaluations go first (they
        are submitted as soon as a trial finishes and hold their CPU here), so a finished trial
        is evaluated and recorded, and ``--report`` can show it, while the grid goes on,
        instead of after every training (Ray would give the CPUs to the trainings that were
        queued before)."""
        budget = self.budget
        while self.to_train:
            held = sum(self.cost.values())
            if held and held + budget.cpus_per_trial > self.cpus:
                return
            t = self.to_train.pop(0)
            ref = self.train.options(num_cpus=budget.cpus_per_trial).remote(
                t.spec.algorithm, str(t.run_dir), t.spec.train_argv(budget, str(t.run_dir)),
                ["--episodes", str(budget.episodes)], t.spec.identity(budget))
            self.pending_train[ref] = t
            self.cost[ref] = budget.cpus_per_trial
            self.submitted_at[t.key] = time.time()

    def running_now(self) -> list[Trial]:
        """The submitted trainings whose worker has started (its ``.started`` stamp)."""
        out = []
        for t in self.pending_train.values():
            started = t.run_dir / ".started"
            try:
                s = json.loads(started.read_text())["t"]
            except (OSError, ValueError, KeyError):
                continue
            if s >= self.submitted_at[t.key] - 1.0:
                out.append(t)
        return out

    def work_left(self, running: list[Trial]) -> float:
        """Trainings left, in whole trials' worth."""
        budget = self.budget
        left = sum(self.share_left[t.key] for t in [*self.pending_train.values(),
                                                     *self.to_train])
        for t in running:  # what it has trained since its submission
            left -= self.share_left[t.key] - (1.0 - min(episodes_logged(t.run_dir),
                                                        budget.episodes) / budget.episodes)
        return max(0.0, left)

    def run(self) -> None:
        """Submits, waits and collects until nothing is left to train or evaluate."""
        while self.pending_train or self.follow or self.to_train:
            self.top_up()
            running = self.running_now()
            self.progress.show(len(self.done_keys), len(running),
                               len(self.pending_train) - len(running) + len(self.to_train),
                               self.evals_done, self.evals_total, self.failed,
                               self.work_left(running))
            refs = list(self.pending_train) + list(self.follow)
            ready, _ = self.ray.wait(refs, num_returns=1, timeout=2.0)
            for ref in ready:
                self.collect(ref)
        self.progress.show(len(self.done_keys), 0, 0, self.evals_done, self.evals_total,
                           self.failed)

    def collect(self, ref) -> None:
        """Takes in one finished training (then evaluates it) or evaluation (then records)."""
        self.cost.pop(ref, None)
        try:
            out = self.ray.get(ref)
        except Exception as exc:  # noqa: BLE001 - a task's crash is one failure
            last = (str(exc).strip().splitlines() or [""])[-1]  # the cause, one line
            out = dict(state="failed", status=f"{type(exc).__name__}: {last}")
        result = self.result
        if ref in self.pending_train:
            t = self.pending_train.pop(ref)
            result.actions[t.key] = out.get("action", "failed")
            if out["state"] == "done":
                self.done_keys.add(t.key)
                if out.get("action") != "skipped":  # trained here, not found done
                    self.progress.finished(float(out.get("wall_s", 0.0)),
                                           self.share_left[t.key])
                self.submit_evaluation(t)
            else:
                self.failed += 1
                why = (out.get("status") if out.get("action") == "busy" else
                       f"exit status {out.get('status')}; see {t.run_dir / 'experiment.log'}")
                result.failures.append(f"training {t.run_dir} failed ({why})")
        else:
            t = self.follow.pop(ref)
            if out["state"] == "done" and t.evaluated:
                self.evals_done += 1
                _record(t, result)
            else:
                self.failed += 1
                why = (out.get("status") if out.get("action") == "busy" else
                       f"exit status {out.get('status')}; see {t.eval_dir / 'evaluate.log'}")
                result.failures.append(f"evaluation of {t.run_dir} failed ({why})")

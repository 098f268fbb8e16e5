"""What a Ray worker runs: a training trial, an evaluation of its actor, an evaluation episode.

Training and evaluation go through the training stack's command lines only
(``usvauv-mj train ALG ...``, ``usvauv-mj evaluate ...``, called in the worker's process so
that a worker reused for the next trial does not import torch again); nothing here reads the
training stack's internals. A trial has finished when its run directory holds
``summary.json``; it is resumable when it holds ``checkpoints/last.pt``; a directory of the
experiment's own (its marker, :data:`TRIAL_MARKER`) that holds anything else of a training run
was killed before its first checkpoint and is started over. An evaluation-only artefact's
episodes (:func:`evaluation_episode`) need no training stack: the actor is an ``.npz``.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import time
from pathlib import Path

__all__ = ["trial_state", "run_training_command", "train_trial", "evaluate_trial",
           "evaluation_episode", "TRIAL_MARKER", "LOCK", "OWN_FILES"]

TRIAL_MARKER = "experiment_trial.json"
"""Written by the experiment into every trial directory it makes: the trial's identity, so
that it only ever starts over a directory it made itself."""
LOCK = ".experiment.lock"
"""The flock of the process that trains (or evaluates) a trial now."""
OWN_FILES = frozenset({TRIAL_MARKER, LOCK, ".started", "experiment.log",
                       "experiment_attempts.jsonl"})
"""The experiment's own files in a trial directory; anything else is the training run's."""


def trial_state(run_dir: str | os.PathLike) -> str:
    """``done`` (``summary.json``), ``resumable`` (``checkpoints/last.pt``) or ``new``."""
    d = Path(run_dir)
    if (d / "summary.json").is_file():
        return "done"
    if (d / "checkpoints" / "last.pt").is_file():
        return "resumable"
    return "new"


def _worker_env() -> None:
    os.environ.setdefault("MUJOCO_GL", "disable")
    os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")
    os.environ["OMP_NUM_THREADS"] = "1"


def run_training_command(argv: list[str], log_path: str | os.PathLike) -> int:
    """``usvauv-mj train ALGORITHM ...`` or ``usvauv-mj evaluate ...`` in this process, as a
    function call (:mod:`usvauv_mj.apps.training_scripts` through the commands' boundary,
    :func:`usvauv_mj.apps.command.run_command`), its output appended to ``log_path``; its
    status."""
    _worker_env()
    from usvauv_mj.apps import training_scripts
    from usvauv_mj.apps.command import run_command

    command, options = argv[0], list(argv[1:])
    if command == "train":
        name, fn = "train", lambda: training_scripts.train(options[0], options[1:])
    elif command == "evaluate":
        name, fn = "evaluate", lambda: training_scripts.evaluate(options)
    else:
        raise ValueError(f"command {command!r}; expected train or evaluate")
    old_term = signal.getsignal(signal.SIGTERM) if _main_thread() else None
    with open(log_path, "a", encoding="utf-8") as log, contextlib.redirect_stdout(log), \
            contextlib.redirect_stderr(log):
        print(f"$ usvauv-mj {' '.join(argv)}  # {time.strftime('%Y-%m-%d %H:%M:%S')} on "
              f"{socket.gethostname()} pid {os.getpid()}", flush=True)
        try:
            status = run_command(name, fn)
        finally:
            if old_term is not None:  # `train` makes SIGTERM an interrupt; give it back
                signal.signal(signal.SIGTERM, old_term)
        print(f"# exit status {status}", flush=True)
    return status


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def train_trial(algorithm: str, run_dir: str, new_argv: list[str], budget_argv: list[str],
                identity: dict) -> dict:
    """Trains one trial to the end: resumes it from ``checkpoints/last.pt`` if it has one,
    restarts a directory of its own that never reached a checkpoint, else starts it.

    Returns:
        ``{"state": done|failed, "action": started|resumed|restarted|skipped, "status",
        "wall_s", "run_dir"}``.
    """
    t0 = time.time()
    d = Path(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    with _exclusive(d / LOCK) as mine:  # two experiments sharing a trial: one trains it
        if not mine:
            return dict(state="failed", action="busy", wall_s=0.0, run_dir=run_dir,
                        status=BUSY.format("training"))
        return _train_locked(algorithm, d, new_argv, budget_argv, identity, t0)


def _train_locked(algorithm: str, d: Path, new_argv: list[str], budget_argv: list[str],
                  identity: dict, t0: float) -> dict:
    run_dir = str(d)
    marker = d / TRIAL_MARKER
    (d / ".started").write_text(json.dumps({"t": t0, "host": socket.gethostname(),
                                            "pid": os.getpid()}))
    state = trial_state(d)
    if state == "done":
        return dict(state="done", action="skipped", status=0, wall_s=0.0, run_dir=run_dir)
    if state == "resumable":
        action, argv = "resumed", ["--resume", str(d), *budget_argv]
    else:
        action, argv = "started", list(new_argv)
        leftovers = sorted(p for p in d.iterdir() if p.name not in OWN_FILES)
        if leftovers:  # killed before its first checkpoint (an empty checkpoints/, a config)
            if not marker.is_file():
                raise FileExistsError(f"{d} holds a run the experiment did not make "
                                      f"({', '.join(p.name for p in leftovers)})")
            for p in leftovers:  # the experiment's own run, with nothing to resume from
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p)
                else:
                    p.unlink()
            action = "restarted"
    if not marker.is_file():
        marker.write_text(json.dumps(identity, indent=2, sort_keys=True))
    status = run_training_command(["train", algorithm, *argv], d / "experiment.log")
    with open(d / "experiment_attempts.jsonl", "a", encoding="utf-8") as f:
        f.write(json.dumps({"action": action, "status": status, "t_start": t0,
                            "t_end": time.time()}) + "\n")
    ok = status == 0 and trial_state(d) == "done"
    return dict(state="done" if ok else "failed", action=action, status=status,
                wall_s=time.time() - t0, run_dir=run_dir)


BUSY = ("another experiment is {} this trial now; re-run this command when it has "
        "finished")


@contextlib.contextmanager
def _exclusive(lock_path: Path):
    """An flock on ``lock_path`` if no other process holds it: yields True, else False (two
    experiments that share a trial, or a worker of a killed command still at work)."""
    import fcntl

    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            yield False
            return
        yield True


def evaluate_trial(eval_argv: list[str], out_dir: str) -> dict:
    """``usvauv-mj evaluate`` of one trial's actor into ``out_dir`` (done: ``episodes.csv``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with _exclusive(out / LOCK) as mine:
        if not mine:
            return dict(state="failed", action="busy", status=BUSY.format("evaluating"),
                        wall_s=0.0, out_dir=out_dir)
        return _evaluate_locked(eval_argv, out)


def _evaluate_locked(eval_argv: list[str], out: Path) -> dict:
    t0, out_dir = time.time(), str(out)
    from usvauv_mj.apps.experiments.records import data_rows

    if data_rows(out / "episodes.csv") > 0:
        return dict(state="done", action="skipped", status=0, wall_s=0.0, out_dir=out_dir)
    if (out / "episodes.csv").exists():  # empty or a header only: not an evaluation
        (out / "episodes.csv").unlink()
    status = run_training_command(["evaluate", *eval_argv], out / "evaluate.log")
    ok = status == 0 and data_rows(out / "episodes.csv") > 0
    return dict(state="done" if ok else "failed", action="evaluated", status=status,
                wall_s=time.time() - t0, out_dir=out_dir)




# -- evaluation-only artefacts: one episode of a trained actor --------------------------------
_EVAL_ENVS: dict = {}
_EVAL_POLICIES: dict = {}


def _eval_env(n_auvs: int, sea: str, planner: str, options: tuple, steps: int):
    """The worker's environment for a row (the last two kept: a worker plays many episodes of
    one row in a row, and an environment holds its native model)."""
    key = (n_auvs, sea, planner, options, steps)
    if key not in _EVAL_ENVS:
        from usvauv_mj import suite
        from usvauv_mj.wrappers.common import close_dm_env

        while len(_EVAL_ENVS) >= 2:
            close_dm_env(_EVAL_ENVS.pop(next(iter(_EVAL_ENVS))))
        _EVAL_ENVS[key] = suite.load("usv_auv", "data_collection", task_kwargs=dict(
            n_auvs=n_auvs, sea=sea, usv_planner=planner, random=0, episode_steps=steps,
            planner_kwargs=dict(options)))
    return _EVAL_ENVS[key]


def evaluation_episode(actor_path: str, n_auvs: int, sea: str, planner: str,
                       planner_options: dict, steps: int, seed: int, trace: bool) -> dict:
    """One deterministic episode of a trained actor on held-out seed ``seed`` (the task
    reseeded and reset, as ``usvauv-mj evaluate`` plays it), with the USV on ``planner``.

    Returns:
        ``{"seed", "metrics"`` (the episode's metrics, positioning errors, the criterion at
        the USV, the USV's distance), ``"steps"`` (per step: the horizontal error of the raw
        USBL fix and of the EKF estimate, each the mean over the AUVs, the paper's -det J and
        aopt at the USV), ``"trace"`` (with ``trace``: true positions, estimates, the USV,
        the nodes, targets and service flags per step, else None), ``"wall_s"}``.
    """
    _worker_env()
    import numpy as np

    from usvauv_mj.policies.actors import load_actor
    from usvauv_mj.policies.resolve import ActorPolicy
    from usvauv_mj.wrappers.common import reseed

    t0 = time.perf_counter()
    env = _eval_env(n_auvs, sea, planner, tuple(sorted(planner_options.items())), steps)
    if actor_path not in _EVAL_POLICIES:
        _EVAL_POLICIES[actor_path] = ActorPolicy(load_actor(actor_path))
    policy = _EVAL_POLICIES[actor_path]
    reseed(env, int(seed))
    policy.reset()
    ts = env.reset()
    task, physics = env.task, env.physics
    freq = np.asarray(task.config.usbl.frequencies_hz[:n_auvs], float)
    usv_prev = np.asarray(physics.usv_position(), float)[:2].copy()
    start = dict(auv_start_xy=np.asarray(physics.auv_positions(), float)[:, :2].copy(),
                 usv_start_xy=usv_prev.copy())
    per_step = {k: [] for k in ("raw_m", "ekf_m", "neg_det_j", "aopt")}
    tr = {k: [] for k in ("t_s", "auv_xy", "estimate_xy", "usv_xy", "target", "servicing")}
    usv_distance = 0.0
    with np.errstate(invalid="ignore"):
        while not ts.last():
            ts = env.step(np.clip(policy(ts), -1.0, 1.0))
            rec = task.last_record
            auv = np.asarray(rec.auv_true_m, float)
            usv = np.asarray(physics.usv_position(), float).reshape(3)
            _record_step_errors(per_step, rec, auv, usv, freq)
            usv_distance += float(np.hypot(*(usv[:2] - usv_prev)))
            usv_prev = usv[:2].copy()
            if trace:
                tr["t_s"].append(rec.t_s)
                tr["auv_xy"].append(auv[:, :2])
                tr["estimate_xy"].append(np.asarray(rec.estimate_m, float)[:, :2])
                tr["usv_xy"].append(usv[:2])
                tr["target"].append(np.asarray(rec.target))
                tr["servicing"].append(np.asarray(rec.servicing, bool))
    steps_arr = {k: np.asarray(v, float) for k, v in per_step.items()}
    metrics = _evaluation_metrics(task, int(seed), steps_arr, usv_distance)
    out_trace = _trace_arrays(task, tr, start, int(seed)) if trace else None
    return {"seed": int(seed), "metrics": metrics, "steps": steps_arr, "trace": out_trace,
            "wall_s": time.perf_counter() - t0}


def _record_step_errors(per_step: dict, rec, auv, usv, freq) -> None:
    """Appends one step's horizontal errors of the raw USBL fix and of the EKF estimate (each
    the mean over the AUVs, NaN when none is finite) and the paper's -det J and aopt at the
    USV to ``per_step``."""
    import numpy as np

    from usvauv_mj.planning.fim import criterion_value

    sigma = 0.02  # FimPlannerConfig.sigma_rad: a constant that does not move the optimum
    raw = np.hypot(*(np.asarray(rec.fix_m, float)[:, :2] - auv[:, :2]).T)
    ekf = np.hypot(*(np.asarray(rec.estimate_m, float)[:, :2] - auv[:, :2]).T)
    per_step["raw_m"].append(np.nanmean(raw) if np.isfinite(raw).any() else np.nan)
    per_step["ekf_m"].append(np.nanmean(ekf) if np.isfinite(ekf).any() else np.nan)
    per_step["neg_det_j"].append(
        -float(criterion_value(usv[None], auv, freq, "paper", sigma)[0]))
    per_step["aopt"].append(float(criterion_value(usv[None], auv, freq, "aopt",
                                                  sigma)[0]))


def _evaluation_metrics(task, seed: int, steps_arr: dict, usv_distance: float) -> dict:
    """An evaluation episode's row: the task's metrics (the lists as JSON, the positioning
    error as the mean over the AUVs), the raw fixes' mean error, the USV's distance and the
    criteria's means."""
    import numpy as np

    m = dict(task.episode_metrics())
    raw_all = steps_arr["raw_m"]
    return {
        "seed": seed, "steps": int(m["steps"]), "failure": task.failure or "",
        "SDR_Mbps": m["SDR_Mbps"], "EC_W": m["EC_W"], "ARPT": m["ARPT"], "SSN": m["SSN"],
        "collisions": m["collisions"], "border_violations": m["border_violations"],
        "trajectory_length_m": json.dumps([round(x, 1) for x in m["trajectory_length_m"]]),
        "positioning_error_m": float(np.nanmean(m["positioning_error_m"]))
        if np.isfinite(m["positioning_error_m"]).any() else float("nan"),
        "raw_error_m": float(np.nanmean(raw_all)) if np.isfinite(raw_all).any()
        else float("nan"),
        "usv_distance_m": usv_distance,
        "neg_det_j_mean": float(np.mean(steps_arr["neg_det_j"])),
        "aopt_mean": float(np.mean(steps_arr["aopt"])),
    }


def _trace_arrays(task, tr: dict, start: dict, seed: int) -> dict:
    """The traced episode as compact arrays: positions float32, targets int16, with the
    start positions and the nodes."""
    import numpy as np

    nodes = np.asarray(task.network.positions, float)[:, :2]
    out_trace = {**{k: np.asarray(v) for k, v in tr.items()}, **start,
                 "nodes_xy": nodes, "seed": seed}
    for k in ("auv_xy", "estimate_xy", "usv_xy", "auv_start_xy", "usv_start_xy",
              "nodes_xy"):
        out_trace[k] = out_trace[k].astype(np.float32)
    out_trace["target"] = out_trace["target"].astype(np.int16)
    return out_trace

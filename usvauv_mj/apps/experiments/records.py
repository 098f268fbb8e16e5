"""The committed records of the experiments: what every table and figure is rebuilt from.

A training trial's folder (``--trials-dir``, outside git) holds checkpoints, TensorBoard
events and logs; its **record** (``results/records/trials/<budget>/<trial>/``, in git)
holds what the tables and figures read: ``trial.json`` (its identity, the evaluation's
settings, the files and their SHA-256), ``config.json``, ``train.csv``, ``summary.json``,
``episodes.csv`` (the held-out evaluation of its final actor beside the greedy and random
baselines on the same episodes) and ``actor.npz``, the evaluated actor, where it is at most
:func:`actor_max_bytes` (every actor of the paper's network sizes fits). An evaluation-only
row's record
(``results/records/evaluations/<episodes>x<steps>/<row>/``) holds ``record.json``,
``episodes.csv`` (every paired episode), ``curves.npz`` (per-step means over the episodes) and
``trace.npz`` (the first episode, step by step).

A record is written once, when its trial (or row) has finished, into a temporary folder that
is then renamed into place (atomic: a reader sees all of it or nothing); it is never
rewritten. ``usvauv-mj experiment NAME --report`` reads records only, so a fresh clone
rebuilds every committed table and figure, byte for byte; the grid skips every trial or row
whose record exists. The one change a record takes is :func:`attach_actor`: the actor of a
record written while the size limit left it out, from the trial's folder, and only the file
whose SHA-256 the record already names.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["ACTOR_MAX_BYTES_PER_AUV", "actor_max_bytes", "attach_actor", "DEFAULT_RECORDS_DIR",
           "TRIAL_FILES", "trial_record_dir", "write_trial_record", "has_record",
           "write_eval_record", "eval_record_dir",
           "csv_text", "markdown_table", "read_csv", "data_rows"]

DEFAULT_RECORDS_DIR = os.path.join("results", "records")
"""The records tree (in git), relative to the folder the command runs in (the repository)."""

ACTOR_MAX_BYTES_PER_AUV = 200_000
"""The largest final actor a trial record keeps, per AUV of the trial (:func:`actor_max_bytes`).
An actor file holds one network per independent learner (134 KB each for the paper's
128 x 128 x 128 actor: 540 KB at N = 4) or one shared network (142 KB at any N), so each of the
experiments' actors fits; a wider network's is left out, and the record says so."""


def actor_max_bytes(n_auvs: int) -> int:
    """The largest actor file a record of an ``n_auvs``-AUV trial keeps (bytes)."""
    return ACTOR_MAX_BYTES_PER_AUV * max(1, int(n_auvs))

TRIAL_FILES = ("config.json", "train.csv", "summary.json")
"""The training run's files a trial record copies (with the evaluation's ``episodes.csv``)."""


def read_csv(path: str | os.PathLike) -> list[dict]:
    """The rows of a CSV file (empty if it has a header only, or nothing)."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def data_rows(path: str | os.PathLike) -> int:
    """Data rows of a CSV file (0 if it is missing, empty or a header only)."""
    try:
        return len(read_csv(path))
    except (OSError, UnicodeDecodeError, csv.Error):
        return 0


def markdown_table(rows: list[dict]) -> str:
    """``rows`` as a Markdown table (the columns of every row, in their first order)."""
    if not rows:
        return ""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    out += ["| " + " | ".join(str(r.get(k, "")) for k in keys) + " |" for r in rows]
    return "\n".join(out)


def csv_text(rows: list[dict]) -> str:
    """``rows`` as CSV (the union of their keys, in first-seen order)."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def has_record(record_dir: str | os.PathLike, marker: str = "trial.json") -> bool:
    """True if ``record_dir`` is a finished record (its ``marker`` is written last)."""
    return (Path(record_dir) / marker).is_file()


def trial_record_dir(root: str | os.PathLike, budget_tag: str, dirname: str) -> Path:
    """Where the record of trial ``dirname`` at budget ``budget_tag`` lives."""
    return Path(root) / "trials" / budget_tag / dirname


def eval_record_dir(root: str | os.PathLike, budget_tag: str, dirname: str) -> Path:
    """Where the record of evaluation row ``dirname`` at ``budget_tag`` lives."""
    return Path(root) / "evaluations" / budget_tag / dirname


def _sha(path: Path) -> str:
    from usvauv_mj.safeio import file_sha256

    return file_sha256(path)


def _publish(tmp: Path, final: Path) -> Path:
    """Renames the finished folder ``tmp`` to ``final``; if another writer got there first,
    theirs stays and ``tmp`` goes."""
    try:
        os.rename(tmp, final)
    except OSError:
        if has_record(final) or has_record(final, "record.json"):
            shutil.rmtree(tmp, ignore_errors=True)
            return final
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _tmp_dir(final: Path) -> Path:
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{final.name}-", dir=final.parent))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp's 0700 would outlive the rename
    return tmp


def write_trial_record(record_dir: str | os.PathLike, run_dir: str | os.PathLike,
                       eval_dir: str | os.PathLike, identity: dict, key: str,
                       evaluation: dict) -> Path:
    """Writes the record of a finished, evaluated trial (once; an existing record stays).

    Args:
        record_dir: the record's folder (:func:`trial_record_dir`).
        run_dir: the trial's run folder (``summary.json`` there: finished).
        eval_dir: its evaluation's folder (``episodes.csv`` with at least one episode).
        identity: the trial's identity (``TrialSpec.identity``).
        key: its key.
        evaluation: the evaluation's settings (episodes, steps, first seed, baselines).

    Returns:
        ``record_dir``.

    Raises:
        FileNotFoundError: the run has not finished, or its evaluation holds no episode.
    """
    final, run, ev = Path(record_dir), Path(run_dir), Path(eval_dir)
    if has_record(final):
        return final
    missing = [str(run / n) for n in TRIAL_FILES if not (run / n).is_file()]
    if missing:
        raise FileNotFoundError(f"cannot record trial {run}: missing {', '.join(missing)}")
    if data_rows(ev / "episodes.csv") == 0:
        raise FileNotFoundError(f"cannot record trial {run}: {ev / 'episodes.csv'} holds no "
                                "evaluated episode")
    tmp = _tmp_dir(final)
    try:
        files = {}
        for name in TRIAL_FILES:
            shutil.copyfile(run / name, tmp / name)
            files[name] = _sha(tmp / name)
        shutil.copyfile(ev / "episodes.csv", tmp / "episodes.csv")
        files["episodes.csv"] = _sha(tmp / "episodes.csv")
        actor = run / "actor.npz"
        size = actor.stat().st_size if actor.is_file() else None
        limit = actor_max_bytes(identity.get("n_auvs", 1))
        kept = size is not None and size <= limit
        if kept:
            shutil.copyfile(actor, tmp / "actor.npz")
            files["actor.npz"] = _sha(tmp / "actor.npz")
        summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
        meta = {"record": 1, "key": key, "identity": identity, "evaluation": evaluation,
                "env_steps": summary.get("frames"), "episodes": summary.get("episodes"),
                "files": files,
                "actor": {"file": "actor.npz" if kept else None, "bytes": size,
                          "sha256": _sha(actor) if size is not None else None,
                          "note": None if kept or size is None else
                          f"not kept: {size} bytes > {limit}"}}
        (tmp / "trial.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n",
                                        encoding="utf-8")
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return _publish(tmp, final)


def attach_actor(record_dir: str | os.PathLike, run_dir: str | os.PathLike) -> bool:
    """Adds its actor to a trial record that was written without it (a smaller size limit left
    it out), from the trial's folder: only the file whose SHA-256 the record names (the actor
    that was evaluated) and only where it fits :func:`actor_max_bytes`. The actor file goes
    in first and ``trial.json`` is then replaced, each atomically: between the two a reader
    finds ``actor.npz`` beside a ``trial.json`` that does not list it yet (the tables read
    neither), and a call interrupted there is completed by the next.

    Returns:
        True if the actor was added; False if the record has one, is not a finished record,
        or the trial's folder holds no actor, another one (a different SHA-256) or one over
        the limit.

    Raises:
        OSError: the record's folder cannot be written.
    """
    final, actor = Path(record_dir), Path(run_dir) / "actor.npz"
    if not has_record(final) or not actor.is_file():
        return False
    try:
        meta = json.loads((final / "trial.json").read_text(encoding="utf-8"))
        info, files = meta["actor"], meta["files"]
        n_auvs = meta["identity"].get("n_auvs", 1)
        if not isinstance(files, dict) or (info.get("file") is not None
                                           and (final / "actor.npz").is_file()):
            return False
        size = actor.stat().st_size
        if size != info.get("bytes") or size > actor_max_bytes(n_auvs):
            return False
        sha = _sha(actor)
        if sha != info.get("sha256"):
            return False
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False
    fd, tmp = tempfile.mkstemp(prefix=".tmp-actor-", suffix=".npz", dir=final)
    os.close(fd)
    try:
        shutil.copyfile(actor, tmp)
        if _sha(Path(tmp)) != sha:  # changed while it was copied
            return False
        mode = 0o666 & ~_umask()
        os.chmod(tmp, mode)
        os.replace(tmp, final / "actor.npz")
        meta["files"] = {**files, "actor.npz": sha}
        meta["actor"] = {"file": "actor.npz", "bytes": size, "sha256": sha, "note": None}
        fd, tmp = tempfile.mkstemp(prefix=".tmp-trial-", suffix=".json", dir=final)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        os.chmod(tmp, mode)
        os.replace(tmp, final / "trial.json")
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return True


def write_eval_record(record_dir: str | os.PathLike, meta: dict, episodes: list[dict],
                      curves: dict, trace: dict | None) -> Path:
    """Writes the record of one evaluation row (once; an existing record stays).

    Args:
        record_dir: its folder (:func:`eval_record_dir`).
        meta: ``record.json``'s content (identity, key, the actor).
        episodes: one dict per episode (``episodes.csv``).
        curves: per-step arrays (``curves.npz``).
        trace: the first episode's arrays (``trace.npz``), or None.

    Returns:
        ``record_dir``.
    """
    import numpy as np

    final = Path(record_dir)
    if has_record(final, "record.json"):
        return final
    tmp = _tmp_dir(final)
    try:
        (tmp / "episodes.csv").write_text(csv_text(episodes), encoding="utf-8")
        np.savez_compressed(tmp / "curves.npz", **curves)
        if trace is not None:
            np.savez_compressed(tmp / "trace.npz", **trace)
        files = {p.name: _sha(p) for p in sorted(tmp.iterdir())}
        (tmp / "record.json").write_text(json.dumps({**meta, "record": 1, "files": files},
                                                    indent=2, sort_keys=True) + "\n",
                                         encoding="utf-8")
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return _publish(tmp, final)

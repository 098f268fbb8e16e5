"""What a run directory holds and how a run resumes exactly: the run-folder checks, atomic
checkpoints (temp file + ``os.replace``), the RNG states and the learners' state dicts.

A checkpoint is read with :func:`load_checkpoint_file`: ``torch.load(weights_only=True)``
with NumPy arrays as the only objects allowed besides tensors and plain data, so a ``.pt``
that someone else made (a shared ``--trials-dir``, a downloaded policy) cannot run code when
it is loaded; its entries must be stored uncompressed (as ``torch.save`` writes them), so
that what it holds is bounded by its size on disk."""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import random
import zipfile

import numpy as np
import torch

from .config import Config, read_json

__all__ = ["RUN_FILES", "check_new_run_dir", "check_resumable", "clear_run", "save_config",
           "rng_state", "set_rng_state", "make_checkpointer", "load_checkpoint_file",
           "load_module_state", "ModuleCheckpoint"]


RUN_FILES = ("config.json", "train.csv", "summary.json", "actor.npz", "best_actor.npz",
             "checkpoints", "tb", "eval_video.mp4", "csv", "wandb", "mlflow.db",
             "mlflow_artifacts")
"""What a training run writes into its ``logger.output_dir`` (the last five with
``--eval-video`` and the ``csv``, ``wandb`` and ``mlflow`` loggers)."""


def check_new_run_dir(output_dir: str, force: bool) -> None:
    """Refuses to start a new run over an existing one (``--resume`` continues it,
    ``--force`` replaces it).

    Raises:
        FileExistsError: ``output_dir`` holds a run's files and not ``force``.
        NotADirectoryError: ``output_dir`` is a file.
    """
    if os.path.exists(output_dir) and not os.path.isdir(output_dir):
        raise NotADirectoryError(f"--output-dir {output_dir!r} is a file, not a folder")
    found = [f for f in RUN_FILES if os.path.lexists(os.path.join(output_dir, f))]
    if found and not force:
        raise FileExistsError(
            f"--output-dir {output_dir!r} already holds a run ({', '.join(found)}); "
            f"continue it with --resume {output_dir}, choose another --output-dir, or pass "
            "--force to replace it")


def clear_run(output_dir: str) -> list[str]:
    """Removes the files of the training run in ``output_dir`` (``--force``): the
    :data:`RUN_FILES`, the checkpoints (``*.pt`` and their temporaries), the TensorBoard
    event files, the CSV logger's ``.csv`` / ``.txt`` files, what W&B and MLflow wrote in
    their folders, and these folders once empty; anything else in the folder (files that a
    run does not write) stays.

    Returns:
        What was removed (paths relative to ``output_dir``).
    """
    removed = []
    for name in RUN_FILES:
        path = os.path.join(output_dir, name)
        if os.path.isfile(path) or os.path.islink(path):
            os.unlink(path)
            removed.append(name)
    for sub, ours in (("checkpoints", lambda f: f.endswith((".pt", ".pt.tmp"))),
                      ("tb", lambda f: f.startswith("events.out.tfevents.")),
                      ("csv", lambda f: f.endswith((".csv", ".txt"))),  # torchrl's CSVLogger
                      ("wandb", lambda f: True), ("mlflow_artifacts", lambda f: True)):
        top = os.path.join(output_dir, sub)
        if not os.path.isdir(top) or os.path.islink(top):
            continue
        for root, _dirs, files in os.walk(top, topdown=False):
            for f in files:
                if ours(f):
                    os.unlink(os.path.join(root, f))
                    removed.append(os.path.relpath(os.path.join(root, f), output_dir))
            with contextlib.suppress(OSError):  # not empty: something the run did not write
                os.rmdir(root)
    return removed


def check_resumable(run_dir: str, algorithm: str) -> dict:
    """The saved config of a run that ``algorithm`` can resume.

    Raises:
        FileNotFoundError: no such run, or no ``config.json`` / ``checkpoints/last.pt``.
        ValueError: the run was made by another algorithm (its learner state would be
            misread: a TD3 run resumed by DDPG, a SAC learner fed a TD3 checkpoint).
    """
    if not os.path.isdir(run_dir):
        raise FileNotFoundError(f"--resume {run_dir!r}: no such run folder")
    data = read_json(os.path.join(run_dir, "config.json"), "the run's config")
    if not os.path.isfile(os.path.join(run_dir, "checkpoints", "last.pt")):
        raise FileNotFoundError(f"--resume {run_dir!r}: no checkpoints/last.pt (the run never "
                                "reached its first checkpoint)")
    theirs = data.get("algorithm") if isinstance(data, dict) else None
    if theirs != algorithm:
        raise ValueError(f"--resume {run_dir!r}: that is a {theirs} run; resume it with "
                         f"python -m training.{theirs} (this is {algorithm}.py)")
    return data


def save_config(cfg: Config) -> None:
    d = cfg.logger.output_dir
    os.makedirs(d, exist_ok=True)
    from usvauv_mj.safeio import atomic_write_text

    atomic_write_text(os.path.join(d, "config.json"), json.dumps(cfg.to_dict(), indent=2))


def rng_state() -> dict:
    # the legacy global NumPy generator is saved too: any library code may draw from it
    return dict(torch=torch.get_rng_state(), numpy=np.random.get_state(),  # noqa: NPY002
                python=random.getstate())


def set_rng_state(s: dict) -> None:
    torch.set_rng_state(s["torch"])
    np.random.set_state(s["numpy"])  # noqa: NPY002
    random.setstate(s["python"])


def make_checkpointer(cfg: Config):
    """``save(name, state)`` / ``load(name)`` under the run directory, atomically."""
    d = os.path.join(cfg.logger.output_dir, "checkpoints")
    os.makedirs(d, exist_ok=True)

    def save(name: str, state: dict) -> str:
        path = os.path.join(d, name)
        tmp = path + ".tmp"
        try:
            torch.save(state, tmp)
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except (OSError, RuntimeError) as exc:  # a full disk: torch raises RuntimeError
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            why = getattr(exc, "strerror", None) or str(exc).splitlines()[0][:200]
            raise OSError(f"cannot write the checkpoint {path} ({why}); the previous "
                          f"{name}, if any, is intact (disk full?)") from None
        return path

    def load(name: str) -> dict:
        path = os.path.join(d, name)
        ck = load_checkpoint_file(path)
        keys = {"learner", "replay_buffer", "convergence", "counters", "rng", "collector",
                "config"}
        missing = sorted(keys - set(ck)) if isinstance(ck, dict) else sorted(keys)
        if missing:
            raise ValueError(f"the checkpoint {path} is not a training checkpoint (missing "
                             f"{', '.join(missing)})")
        theirs = ck["config"].get("algorithm") if isinstance(ck["config"], dict) else None
        if theirs != cfg.algorithm:
            raise ValueError(f"the checkpoint {path} holds a {theirs} learner, not "
                             f"{cfg.algorithm}")
        return ck

    return save, load


def _numpy_globals() -> list:
    """What a checkpoint may hold besides tensors and plain data: NumPy arrays (the replay
    buffer, NumPy's RNG state), under their NumPy 2 and NumPy 1 names."""
    from numpy._core import multiarray

    allowed = [np.ndarray, np.dtype, multiarray._reconstruct,
               (multiarray._reconstruct, "numpy.core.multiarray._reconstruct")]
    allowed += [type(np.dtype(c)) for c in "?bBhHiIlLqQefdgFDGSUV"]
    return allowed


def load_checkpoint_file(path: str) -> dict:
    """A ``.pt`` checkpoint as a dict, loaded without running any code it may carry.

    Raises:
        FileNotFoundError: no such file.
        ValueError: not a checkpoint ``torch.save`` wrote (not a zip archive, compressed
            entries, objects other than tensors, NumPy arrays and plain data: a pickle that
            would build them, or run code, is refused, not executed), or damaged.
    """
    if not os.path.isfile(path):
        what = "a folder, not a file" if os.path.isdir(path) else "no such file"
        raise FileNotFoundError(f"the checkpoint {path}: {what}")
    try:
        with zipfile.ZipFile(path) as z:
            packed = [i.filename for i in z.infolist() if i.compress_type != zipfile.ZIP_STORED]
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"the checkpoint {path} cannot be read (not a zip archive as "
                         f"torch.save writes: {exc})") from None
    if packed:  # torch.save stores its entries: nothing can expand beyond the file's size
        raise ValueError(f"the checkpoint {path} has compressed entries ({packed[0]}, ...); "
                         "torch.save writes none: refused")
    try:
        with torch.serialization.safe_globals(_numpy_globals()):
            ck = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # noqa: BLE001 - a damaged or hostile file, whatever torch says
        text = str(exc).strip()
        if isinstance(exc, pickle.UnpicklingError) or "Weights only load" in text:
            import re

            found = re.search(r"(?:GLOBAL|global:?) ([\w.]+)", text)
            raise ValueError(
                f"the checkpoint {path} holds objects other than tensors, arrays and plain "
                f"data{' (' + found.group(1) + ')' if found else ''}: refused, not loaded "
                "(loading them could run code)") from None
        first = text.splitlines()[0][:200] if text else ""
        raise ValueError(f"the checkpoint {path} cannot be read ({type(exc).__name__}"
                         f"{': ' + first if first else ''})") from None
    if not isinstance(ck, dict):
        raise ValueError(f"the checkpoint {path} holds a {type(ck).__name__}, not a dict of "
                         "training state")
    return ck


def load_module_state(module, state, what: str) -> None:
    """``module.load_state_dict(state)`` with a mismatch as one line naming the field.

    Raises:
        ValueError: ``state`` does not fit ``module`` (another network size, a missing or an
            unexpected entry), e.g. ``learner.actor: size mismatch for layers.0.weight``.
    """
    try:
        module.load_state_dict(state)
    except (RuntimeError, ValueError, KeyError, TypeError) as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        detail = next((ln for ln in lines[1:] if ln), lines[0] if lines else type(exc).__name__)
        if detail.startswith("size mismatch for"):  # "... copying a param with shape ..."
            field, _, rest = detail[len("size mismatch for "):].partition(":")
            shapes = [p.split("torch.Size(")[-1].split(")")[0] for p in rest.split("shape")[1:]]
            detail = (f"size mismatch for {field.strip()}: ({shapes[0]}) in the checkpoint, "
                      f"({shapes[1]}) in this run's config") if len(shapes) == 2 else detail
        raise ValueError(f"the checkpoint's {what} does not fit this run's networks: "
                         f"{detail[:300]} (was the run's config.json changed?)") from None


class ModuleCheckpoint:
    """``state_dict`` / ``load_state_dict`` of a learner from the names of its modules and
    optimisers (``checkpoint_modules``) and counters (``checkpoint_counters``)."""

    checkpoint_modules: tuple[str, ...] = ()
    checkpoint_counters: tuple[str, ...] = ()

    def state_dict(self) -> dict:
        sd = {k: getattr(self, k).state_dict() for k in self.checkpoint_modules}
        sd.update({k: getattr(self, k) for k in self.checkpoint_counters})
        return sd

    def load_state_dict(self, sd: dict) -> None:
        missing = [k for k in self.checkpoint_modules if k not in sd]
        if missing:
            raise ValueError(f"the checkpoint has no {', '.join(missing)}: it was not written "
                             f"by {type(self).__name__}")
        for k in self.checkpoint_modules:
            load_module_state(getattr(self, k), sd[k], f"learner.{k}")
        for k in self.checkpoint_counters:
            if k in sd:  # counters added later keep their initial value on old checkpoints
                setattr(self, k, sd[k])

"""What a run directory holds and how a run resumes exactly: the run-folder checks, atomic
checkpoints (temp file + ``os.replace``), the RNG states and the learners' state dicts."""

from __future__ import annotations

import contextlib
import json
import os
import random

import numpy as np
import torch

from .config import Config, read_json

__all__ = ["RUN_FILES", "check_new_run_dir", "check_resumable", "save_config", "rng_state",
           "set_rng_state", "make_checkpointer", "ModuleCheckpoint"]


RUN_FILES = ("config.json", "train.csv", "summary.json", "actor.npz", "best_actor.npz",
             "checkpoints", "tb")
"""What a training run writes into its ``logger.output_dir``."""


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
        try:
            ck = torch.load(path, weights_only=False)
        except FileNotFoundError:
            raise FileNotFoundError(f"no checkpoint {path}") from None
        except Exception as exc:  # noqa: BLE001 - a damaged file, whatever torch says
            raise ValueError(f"the checkpoint {path} cannot be read ({type(exc).__name__}: "
                             f"{str(exc).splitlines()[0][:200] if str(exc) else ''})") from None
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
            getattr(self, k).load_state_dict(sd[k])
        for k in self.checkpoint_counters:
            if k in sd:  # counters added later keep their initial value on old checkpoints
                setattr(self, k, sd[k])

"""Where the training scripts are, for the command line (the library never imports them).

A wheel carries the repository's top-level ``training/`` as ``usvauv_mj.training`` (setup.py);
a checkout has ``training/`` beside the ``usvauv_mj`` folder and runs its scripts there (as
``python training/td3.py`` does, with ``training/`` on ``sys.path``, which spawned collector
processes inherit).
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["training_dir", "load", "command", "TRAINING_EXTRAS_HINT"]

TRAINING_EXTRAS_HINT = ("install the training extras: pip install 'usvauv_mj[training]' "
                        "(torch==2.13.0, the CPU wheel: README, 'Installing')")


def _package_dir() -> Path:
    import usvauv_mj

    return Path(usvauv_mj.__file__).resolve().parent


def training_dir() -> tuple[Path, bool]:
    """The scripts' folder and whether it is the installed package (``usvauv_mj.training``).

    Raises:
        FileNotFoundError: neither layout has them.
    """
    pkg = _package_dir()
    checkout = pkg.parent / "training"
    if (checkout / "utils.py").is_file() and not (pkg / "training").is_dir():
        return checkout, False
    if (pkg / "training" / "utils.py").is_file():
        return pkg / "training", True
    raise FileNotFoundError(f"the training scripts are not installed (looked in "
                            f"{pkg / 'training'} and {checkout})")


def load(name: str) -> ModuleType:
    """Imports training script ``name`` (``td3``, ``ddpg``, ``sac``, ``evaluate``, ...).

    Raises:
        FileNotFoundError: no training scripts.
        ModuleNotFoundError: torch or torchrl is missing (the message says what to install).
    """
    where, installed = training_dir()
    try:
        if installed:
            return importlib.import_module(f"usvauv_mj.training.{name}")
        if str(where) not in sys.path:
            sys.path.insert(0, str(where))
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name in ("torch", "torchrl", "tensordict"):
            raise ModuleNotFoundError(f"{exc.name} is not installed: {TRAINING_EXTRAS_HINT}",
                                      name=exc.name) from None
        raise


def command(name: str) -> list[str]:
    """The command line that runs training script ``name`` in a new Python process."""
    where, installed = training_dir()
    if installed:
        return [sys.executable, "-m", f"usvauv_mj.training.{name}"]
    return [sys.executable, str(where / f"{name}.py")]

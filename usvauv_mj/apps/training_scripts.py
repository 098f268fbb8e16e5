"""Where the training scripts are, for the command line (the library never imports them).

A wheel carries the repository's top-level ``training/`` as ``usvauv_mj.training`` (setup.py);
a checkout has ``training/`` beside the ``usvauv_mj`` folder, a package imported as ``training``
from the repository root (``python -m training.td3`` there) or as ``usvauv_mj.training`` through
an editable install (``pip install -e .`` maps it like the wheel).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["ALGORITHMS", "SEA_LABEL", "VALIDATION_SEED", "EVAL_SEED", "training_dir", "load",
           "command", "load_script", "train", "evaluate", "TRAINING_EXTRAS_HINT"]

ALGORITHMS = ("td3", "ddpg", "sac")
"""The algorithms the training scripts train (``usvauv-mj train ALGORITHM``; the one list:
the command line, the experiment specs and ``training/config.py`` read it)."""

SEA_LABEL = {"ideal": "ISC", "extreme": "ESC"}
"""The paper's names of the two sea presets in tables (ideal / extreme sea conditions), for
``training/evaluate.py`` and the experiment specs."""

VALIDATION_SEED = 100_000
"""The first seed of the validation episodes (``training/config.py``'s
``logger.validation_seed``). Training draws its episodes from the run's seed (0, 1, 2, ...),
validation from 100 000 + i and every evaluation from :data:`EVAL_SEED` + i, i < 10 000:
three disjoint ranges."""

EVAL_SEED = 200_000
"""The first held-out evaluation seed (``usvauv-mj evaluate --seed``, the evaluation video,
the experiments' evaluations)."""

TRAINING_EXTRAS_HINT = ("install the training extras: pip install 'usvauv_mj[training]' "
                        "(torch==2.13.0, the CPU wheel: docs/getting-started.md)")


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
    if (checkout / "td3.py").is_file() and not (pkg / "training").is_dir():
        return checkout, False
    if (pkg / "training" / "td3.py").is_file():
        return pkg / "training", True
    raise FileNotFoundError(f"the training scripts are not installed (looked in "
                            f"{pkg / 'training'} and {checkout})")


def load(name: str) -> ModuleType:
    """Imports training script ``name`` (``td3``, ``ddpg``, ``sac``, ``evaluate``, ...).

    Raises:
        FileNotFoundError: no training scripts.
        ModuleNotFoundError: torch or torchrl is missing (the message says what to install).
    """
    package = _package_name()
    try:
        return importlib.import_module(f"{package}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name in ("torch", "torchrl", "tensordict"):
            raise ModuleNotFoundError(f"{exc.name} is not installed: {TRAINING_EXTRAS_HINT}",
                                      name=exc.name) from None
        raise


def _package_name() -> str:
    """``usvauv_mj.training`` or, in a checkout, whichever name imports *its* ``training/``.

    Raises:
        FileNotFoundError: no training scripts, or a checkout's are not importable.
    """
    where, installed = training_dir()
    if installed:
        return "usvauv_mj.training"
    for package in ("training", "usvauv_mj.training"):
        try:
            spec = importlib.util.find_spec(package)
        except ImportError:
            continue
        if spec is not None and spec.origin and \
                Path(spec.origin).resolve() == (where / "__init__.py").resolve():
            return package
    raise FileNotFoundError(f"the training scripts in {where} are not importable here: run "
                            f"from {where.parent} (python -m training.td3), or add it to "
                            f"PYTHONPATH, or install the checkout with pip install -e "
                            f"{where.parent}")


def command(name: str) -> tuple[list[str], Path | None]:
    """The command line that runs training script ``name`` in a new Python process, and the
    folder to run it in (a checkout's root, where ``training`` is importable; ``None``:
    anywhere)."""
    where, installed = training_dir()
    if installed:
        return [sys.executable, "-m", f"usvauv_mj.training.{name}"], None
    return [sys.executable, "-m", f"training.{name}"], where.parent


def load_script(name: str) -> ModuleType:
    """:func:`load` for a command: no scripts, or no torch, is a
    :class:`~usvauv_mj.apps.command.CommandUnavailable` (exit status 2, what to install)."""
    from usvauv_mj.apps.command import CommandUnavailable

    try:
        return load(name)
    except (FileNotFoundError, ModuleNotFoundError) as exc:
        raise CommandUnavailable(str(exc)) from None


def _call_script(prog: str, fn, argv: list[str]):
    """Runs a training script's ``main(argv)`` with ``prog`` as its name in help and errors."""
    old = sys.argv[0]
    sys.argv[0] = prog
    try:
        return fn(argv)
    finally:
        sys.argv[0] = old


def _asks_help(options: list[str]) -> bool:
    return any(a in ("-h", "--help") for a in options)


def train(algorithm: str, options: list[str]) -> int:
    """``usvauv-mj train ALGORITHM [options]``: training script ``algorithm`` (``td3``,
    ``ddpg``, ``sac``) on ``options``, the native kernels built first; prints one line of
    what it trained. Errors as :func:`usvauv_mj.apps.command.run_command` reports them."""
    from usvauv_mj.apps.native_build import ensure_built

    module = load_script(algorithm)  # a missing torch fails before any build
    if not _asks_help(options):
        ensure_built()
    summary = _call_script(f"usvauv-mj train {algorithm}", module.main, list(options))
    if isinstance(summary, dict):
        print(f"trained {summary.get('episodes')} episode(s), {summary.get('frames')} steps, "
              f"{summary.get('updates')} updates in {float(summary.get('wall_s') or 0):.0f} s")
        if summary.get("outputs"):
            print(summary["outputs"])  # the last line: where the outputs went
    return 0


def evaluate(options: list[str]) -> int:
    """``usvauv-mj evaluate [options]``: ``training/evaluate.py`` on ``options`` (every
    option, ``--help`` included, is its own), the native kernels built first."""
    from usvauv_mj.apps.native_build import ensure_built

    module = load_script("evaluate")
    if not _asks_help(options):
        ensure_built()
    _call_script("usvauv-mj evaluate", module.main, list(options))
    return 0

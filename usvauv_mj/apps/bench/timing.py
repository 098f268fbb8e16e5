"""What every benchmark shares: a median timer, the table-and-JSON printer, a callback guard."""

from __future__ import annotations

import contextlib
import json
import statistics
import time
from collections.abc import Callable

import mujoco

__all__ = ["timed", "emit", "python_callback"]


def timed(fn: Callable[[], object], repeats: int = 5, warmup: bool = True) -> float:
    """Median wall time (s) of ``fn()`` over ``repeats`` runs, after one warm-up run unless
    ``warmup`` is False."""
    if warmup:
        fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def emit(rows: list[tuple[str, str]], result: dict) -> dict:
    """Prints a two-column table and the JSON line."""
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    print(json.dumps(result))
    return result


@contextlib.contextmanager
def python_callback(cb):
    """Installs a Python ``mjcb_passive`` and restores the previous callback on exit."""
    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(cb)
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(previous)

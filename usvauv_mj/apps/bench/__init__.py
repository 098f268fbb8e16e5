"""Benchmarks: each measures its figure against a baseline in the same run and prints the ratio.

Every bench prints a human-readable table and ends with one line of JSON. ``usvauv-mj bench
<name>`` runs ``BENCHES[name]``. The benchmarks observe the library; nothing in the library
imports them.
"""

from __future__ import annotations

import importlib

#: Where each public name lives. The modules load on first use (PEP 562), so that
#: ``python -m usvauv_mj.apps.bench.planner`` does not find its own module already imported by
#: this package (runpy's RuntimeWarning) and importing the package stays cheap.
_HOMES = {
    "bench_log": "log", "bench_ping": "ping", "bench_planner": "planner", "bench_render": "render",
    "bench_control": "throughput", "bench_env": "throughput", "bench_physics": "throughput",
    "bench_run": "throughput",
    "bench_sea": "throughput", "bench_train": "throughput", "bench_vec": "vec", "emit": "timing",
    "timed": "timing",
}

__all__ = ["BENCHES", "bench_physics", "bench_sea", "bench_control", "bench_planner",
           "bench_ping", "bench_env", "bench_run", "bench_train", "bench_log", "bench_render",
           "bench_vec", "emit", "timed"]

#: ``usvauv-mj bench <name>`` -> the name of the function it runs (``BENCHES`` resolves them).
_BENCH_NAMES = {
    "physics": "bench_physics",
    "sea": "bench_sea",
    "control": "bench_control",
    "planner": "bench_planner",
    "ping": "bench_ping",
    "env": "bench_env",
    "run": "bench_run",
    "train": "bench_train",
    "log": "bench_log",
    "render": "bench_render",
    "vec": "bench_vec",
}


def __getattr__(name: str):
    if name == "BENCHES":  # ``usvauv-mj bench <name>`` -> the function it runs
        return {key: __getattr__(fn) for key, fn in _BENCH_NAMES.items()}
    if name in _HOMES:
        return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

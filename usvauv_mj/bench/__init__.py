"""Benchmarks: each measures its figure against a baseline in the same run and prints the ratio.

Every bench prints a human-readable table and ends with one line of JSON. ``usvauv-mj bench
<name>`` runs ``BENCHES[name]``. The benchmarks observe the library; nothing in the library
imports them.
"""

from __future__ import annotations

from usvauv_mj.bench.log import bench_log
from usvauv_mj.bench.planner import bench_planner
from usvauv_mj.bench.render import bench_render
from usvauv_mj.bench.sim import (
    bench_control,
    bench_env,
    bench_physics,
    bench_run,
    bench_sea,
    bench_train,
)
from usvauv_mj.bench.timing import emit, timed

__all__ = ["BENCHES", "bench_physics", "bench_sea", "bench_control", "bench_planner",
           "bench_env", "bench_run", "bench_train", "bench_log", "bench_render", "emit", "timed"]

#: ``usvauv-mj bench <name>`` -> the function it runs.
BENCHES = {
    "physics": bench_physics,
    "sea": bench_sea,
    "control": bench_control,
    "planner": bench_planner,
    "env": bench_env,
    "run": bench_run,
    "train": bench_train,
    "log": bench_log,
    "render": bench_render,
}

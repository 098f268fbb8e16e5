"""``usvauv-mj bench log``: the cost of MCAP logging against the same episode without a log."""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from usvauv_mj.apps.bench.timing import emit

__all__ = ["bench_log"]


def _make(steps: int, seed: int):
    from usvauv_mj import suite
    from usvauv_mj.policies import make_policy

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="extreme", usv_planner="fim", random=seed, episode_steps=steps))
    return env, make_policy("greedy", 2, seed)


def _lockstep(steps: int, seed: int, path: Path, physics_rate: bool = False
              ) -> tuple[float, float, float]:
    """The same episode twice, stepped alternately: one plain, one logged. Timing them step
    by step side by side exposes both to the same load of a shared machine.

    Returns:
        (plain s, logged s including the logger, of which inside the logger s).

    Raises:
        RuntimeError: the two trajectories differ.
    """
    from usvauv_mj.logging.mcap_log import LogConfig, McapLogger

    (env_p, pol_p), (env_l, pol_l) = _make(steps, seed), _make(steps, seed)
    ts_p, ts_l = env_p.reset(), env_l.reset()
    t_plain = t_logged = t_in = 0.0
    a = time.perf_counter()
    logger = McapLogger(path, env_l, metadata={"seed": seed},
                        config=LogConfig(physics_rate=physics_rate))
    logger.log_reset()
    t_in += time.perf_counter() - a
    t_logged += time.perf_counter() - a

    def plain():
        nonlocal ts_p, t_plain
        a = time.perf_counter()
        ts_p = env_p.step(pol_p(ts_p))
        t_plain += time.perf_counter() - a

    def logged():
        nonlocal ts_l, t_logged, t_in
        a = time.perf_counter()
        ts_l = env_l.step(pol_l(ts_l))
        b = time.perf_counter()
        logger.log_step()
        c = time.perf_counter()
        t_logged += c - a
        t_in += c - b

    for k in range(steps):
        for fn in ((plain, logged) if k % 2 else (logged, plain)):  # alternate the order
            fn()
    a = time.perf_counter()
    logger.close()
    t_in += time.perf_counter() - a
    t_logged += time.perf_counter() - a
    pos_p, pos_l = env_p.physics.auv_positions(), env_l.physics.auv_positions()
    if not np.array_equal(pos_p, pos_l):
        raise RuntimeError(f"logging changed the trajectory: {pos_p.tolist()} != "
                           f"{pos_l.tolist()}")
    return t_plain, t_logged, t_in


def bench_log(steps: int = 300, repeats: int = 2, seed: int = 0) -> dict:
    """The same episode (N = 2, extreme, FIM planner, greedy) without and with MCAP logging.

    The plain and the logged episode run side by side in lock-step (alternating steps), so
    that both see the same load. Two estimates of the fractional slowdown, each the median
    over ``repeats``: end to end, ``t_logged / t_plain - 1`` (``logging_overhead_end_to_end``),
    and the time spent inside the logger's calls over ``t_plain``
    (``logging_overhead_in_logger``); ``logging_overhead`` is the larger of the two (the
    target: <= 0.15). One more run with physics-rate logging (every autopilot
    tick) gives ``physics_log_overhead`` (end to end).

    Args:
        steps: control steps per episode.
        repeats: lock-step runs.
        seed: task and policy seed.

    Returns:
        The JSON-ready result (also printed, last line).

    Raises:
        RuntimeError: the logged episode's trajectory differs from the plain one.
    """
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        _lockstep(10, seed, path)  # warm-up: imports, numba caches, first-call costs
        runs = [_lockstep(steps, seed, path) for _ in range(repeats)]
        size = path.stat().st_size
        t_pp, t_pl, _ = _lockstep(steps, seed, path, physics_rate=True)
        size_phys = path.stat().st_size
    ratios = [t_l / t_p - 1.0 for t_p, t_l, _ in runs]
    inside = [t_i / t_p for t_p, _, t_i in runs]
    end_to_end = statistics.median(ratios)
    overhead = max(end_to_end, statistics.median(inside))
    t_plain = statistics.median(t_p for t_p, _, _ in runs)
    t_logged = statistics.median(t_l for _, t_l, _ in runs)
    result = {
        "bench": "log",
        "steps": steps,
        "plain_ms_per_step": round(t_plain / steps * 1e3, 3),
        "logged_ms_per_step": round(t_logged / steps * 1e3, 3),
        "logger_ms_per_step": round(statistics.median(t_i for _, _, t_i in runs) / steps * 1e3,
                                    3),
        "logging_overhead": round(overhead, 4),
        "logging_overhead_end_to_end": round(end_to_end, 4),
        "logging_overhead_in_logger": round(statistics.median(inside), 4),
        "physics_log_overhead": round(t_pl / t_pp - 1.0, 4),
        "log_bytes_per_step": round(size / (steps + 1)),
        "physics_log_bytes_per_step": round(size_phys / (steps + 1)),
        "requirement": "logging_overhead <= 0.15",
        "ok": overhead <= 0.15,
    }
    rows = [
        ("episode", f"N = 2, extreme, FIM planner, greedy, {steps} steps, seed {seed}"),
        ("method", f"plain and logged side by side in lock-step, median of {repeats}"),
        ("plain", f"{result['plain_ms_per_step']:.3f} ms/step"),
        ("with MCAP log", f"{result['logged_ms_per_step']:.3f} ms/step"),
        ("inside the logger", f"{result['logger_ms_per_step']:.3f} ms/step "
                              f"({result['logging_overhead_in_logger']:.1%} of plain)"),
        ("end to end", f"{end_to_end:.1%} slower"),
        ("logging overhead", f"{overhead:.1%} (the larger of the two; required <= 15 %)"),
        ("physics-rate log", f"{result['physics_log_overhead']:.1%} overhead, "
                             f"{result['physics_log_bytes_per_step']} B/step "
                             f"(control rate: {result['log_bytes_per_step']} B/step)"),
        ("same trajectory", "yes (bit for bit)"),
    ]
    return emit(rows, result)

"""The USBL ping (measurement, navigation sensors, fix, EKF): compiled kernel vs its NumPy oracle.

``python -m usvauv_mj.apps.bench.ping`` times :meth:`DataCollection._ping` (one
:class:`usvauv_mj.sensing.ping.UsblPing` call) against :meth:`DataCollection._ping_reference`
(the NumPy code it reproduces) in the same task state, for N = 1..4, in alternating rounds
(median), and prints the ratio.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from usvauv_mj.apps.bench.timing import emit

__all__ = ["bench_ping"]


def _round(fn, physics, pings: int) -> float:
    t0 = time.perf_counter()
    for _ in range(pings):
        fn(physics)
    return (time.perf_counter() - t0) / pings


def bench_ping(n_auvs: tuple[int, ...] = (1, 2, 3, 4), rounds: int = 9, pings: int = 200,
               warmup_steps: int = 5) -> dict:
    """Milliseconds per ping, native and NumPy, side by side in one run.

    Args:
        n_auvs: The team sizes to time.
        rounds: Alternating rounds per N (the median is reported).
        pings: Pings per round and implementation.
        warmup_steps: Environment steps before timing (the EKF is running).
    """
    from usvauv_mj import suite

    result: dict = {"rounds": rounds, "pings_per_round": pings, "n": {}}
    rows = [("pings", f"{rounds} alternating rounds x {pings} pings each, extreme sea, EKF on")]
    for n in n_auvs:
        env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
            n_auvs=n, sea="extreme", usv_planner="fixed_center", random=0,
            episode_steps=warmup_steps + 2))
        try:
            env.reset()
            for _ in range(warmup_steps):
                env.step(np.zeros((n, 2)))
            task, physics = env.task, env.physics
            native, numpy_ = [], []
            for _ in range(rounds):
                native.append(_round(task._ping, physics, pings))
                numpy_.append(_round(task._ping_reference, physics, pings))
        finally:
            env.physics.hydro.close()
        nat_ms, ref_ms = statistics.median(native) * 1e3, statistics.median(numpy_) * 1e3
        result["n"][str(n)] = {"native_ms": round(nat_ms, 4), "numpy_ms": round(ref_ms, 4),
                               "speedup": round(ref_ms / nat_ms, 1)}
        rows.append((f"N = {n}", f"native {nat_ms:.4f} ms, NumPy {ref_ms:.4f} ms per ping: "
                                 f"{ref_ms / nat_ms:.1f} x"))
    return emit(rows, result)


if __name__ == "__main__":
    bench_ping()

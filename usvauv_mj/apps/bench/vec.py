"""Environments stepped side by side: ``gymnasium.make_vec`` with one process per environment
against one environment stepped alone.

``python -m usvauv_mj.apps.bench.vec`` (or ``usvauv-mj bench vec``) steps ``usvauv_mj/MultiAUV-v0``
(N = 2, extreme sea, FIM planner) alone, then as ``num_envs`` environments in their own
processes (``vectorization_mode="async"``), in alternating rounds, with the same seeded
random actions, and prints the aggregate environment steps per second of each, their ratio
(the median of the per-round ratios) and the aggregate real-time factor.

The ratio is at most the number of free cores, and less where the cores are not free (other
work) or not independent (a virtual machine's cores share their host's). Each round therefore
also measures the machine: a pure-Python loop as long as that round's lone environment, in one
process, then in ``num_envs`` processes at once. The environments' ratio over the machine's,
per round, is the share of the machine's own parallel speed-up that the environments got
(1.0: all of it); the rounds alternate their order (environments first, then the machine, then
the other way round) so that a drifting load hits both alike.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from usvauv_mj.apps.bench.timing import emit
from usvauv_mj.safeio import bounded_int

__all__ = ["bench_vec"]

ENV_ID = "usvauv_mj/MultiAUV-v0"

#: The most environments a run starts (each is a process, and the machine's loop has as many).
MAX_ENVS = 64

#: The most rounds, and steps per round and environment, a run takes (about an hour here).
MAX_ROUNDS, MAX_STEPS = 100, 10_000

#: Iterations of the pure-Python loop that measure its rate before each round's machine check.
SPIN_CALIBRATION = 200_000


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _spin(n: int) -> float:
    """A pure-Python loop of ``n`` iterations; its wall time (s)."""
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i * i
    return time.perf_counter() - t0


def _machine_ratio(pool: ProcessPoolExecutor, workers: int, seconds: float) -> float:
    """How much more work ``workers`` processes do at once than one alone: ``workers`` x the
    time of one loop alone over the time of ``workers`` loops at once, each loop about
    ``seconds`` long alone."""
    rate = SPIN_CALIBRATION / pool.submit(_spin, SPIN_CALIBRATION).result()  # iterations/s
    n = max(1, int(rate * seconds))
    alone = pool.submit(_spin, n).result()
    t0 = time.perf_counter()
    for f in [pool.submit(_spin, n) for _ in range(workers)]:
        f.result()
    return workers * alone / (time.perf_counter() - t0)


def _steps_per_s(env, actions: np.ndarray, vector: bool) -> float:
    """Environment steps per second (summed over a vector env's environments) of stepping
    ``env`` through ``actions``; a single env is reset where its episode ends, a vector env
    resets its own (Gymnasium's autoreset)."""
    t0 = time.perf_counter()
    for a in actions:
        if vector:
            env.step(a)
        else:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
    seconds = time.perf_counter() - t0
    return actions.shape[0] * (actions.shape[1] if vector else 1) / seconds


def bench_vec(num_envs: int | None = None, rounds: int = 6, steps: int = 300,
              n_auvs: int = 2) -> dict:
    """Aggregate steps/s of ``num_envs`` environments in their own processes against one alone.

    Args:
        num_envs: Environments of the vector env, 1..:data:`MAX_ENVS` (default: the cores
            this process may use).
        rounds: Alternating rounds (one environment alone, the vector env, the machine),
            1..:data:`MAX_ROUNDS`.
        steps: Steps per round of each environment, 1..:data:`MAX_STEPS`.
        n_auvs: AUVs per environment, 1..4.

    Returns:
        The JSON line's dict: both rates (steps/s), the per-round ratios and their median,
        the machine's per-round ratios and the per-round shares with their medians.

    Raises:
        SystemExit: gymnasium is not installed (the ``gymnasium`` extra).
        ValueError: ``num_envs``, ``rounds``, ``steps`` or ``n_auvs`` out of range or not an
            integer.
    """
    cores = _cores()
    num_envs = bounded_int("num_envs", min(cores, MAX_ENVS) if num_envs is None else num_envs,
                           1, MAX_ENVS)
    rounds = bounded_int("rounds", rounds, 1, MAX_ROUNDS)
    steps = bounded_int("steps", steps, 1, MAX_STEPS)
    try:
        import gymnasium
    except ImportError:
        raise SystemExit("usvauv-mj bench vec needs gymnasium: pip install -e '.[gymnasium]'"
                         ) from None
    import usvauv_mj  # noqa: F401  (registers the environments)

    kwargs = dict(n_auvs=n_auvs, sea="extreme", usv_planner="fim")
    seeds = list(range(num_envs))
    rng = np.random.default_rng(0)
    with contextlib.ExitStack() as stack:
        t0 = time.perf_counter()
        vec = gymnasium.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="async",
                                 **kwargs)
        stack.callback(vec.close)
        alone = gymnasium.make(ENV_ID, **kwargs)
        stack.callback(alone.close)
        vec.reset(seed=seeds)
        alone.reset(seed=seeds[0])
        start_s = time.perf_counter() - t0
        dt_s = float(alone.unwrapped.task.config.control_timestep_s)  # simulated s per step
        # the machine's loop: fresh interpreters (spawn), never a fork of this process
        pool = stack.enter_context(ProcessPoolExecutor(
            max_workers=num_envs, mp_context=multiprocessing.get_context("spawn")))
        for f in [pool.submit(_spin, 1) for _ in range(num_envs)]:  # its workers started
            f.result()
        single, many, machine = [], [], []
        for r in range(rounds):
            actions = rng.uniform(-1.0, 1.0, (steps, num_envs, 2 * n_auvs)).astype(np.float32)
            if r % 2 == 0:
                single.append(_steps_per_s(alone, actions[:, 0], vector=False))
                many.append(_steps_per_s(vec, actions, vector=True))
                machine.append(_machine_ratio(pool, num_envs, steps / single[-1]))
            else:
                machine.append(_machine_ratio(pool, num_envs, steps / single[-1]))
                many.append(_steps_per_s(vec, actions, vector=True))
                single.append(_steps_per_s(alone, actions[:, 0], vector=False))
    ratios = [m / s for m, s in zip(many, single, strict=True)]
    one, agg, ratio = statistics.median(single), statistics.median(many), statistics.median(ratios)
    shares = [r / m for r, m in zip(ratios, machine, strict=True)]
    machine_ratio, share = statistics.median(machine), statistics.median(shares)
    rows = [
        ("environments", f"{ENV_ID}, N = {n_auvs}, extreme, FIM planner, random actions; "
                         f"{rounds} alternating rounds x {steps} steps per environment"),
        ("cores this process may use", str(cores)),
        ("start-up (processes, models, first reset)", f"{start_s:.1f} s"),
        ("one environment alone (median of the rounds)",
         f"{one:,.0f} steps/s  ({one * dt_s:,.0f} x real time)"),
        (f"{num_envs} environments, one process each",
         f"{agg:,.0f} steps/s in all  ({agg * dt_s:,.0f} x real time)"),
        (f"ratio ({num_envs} side by side / one alone)",
         f"{ratio:.2f}  (median of {rounds} rounds: "
         + ", ".join(f"{r:.2f}" for r in ratios) + ")"),
        (f"the machine: a pure-Python loop, {num_envs} processes / one",
         f"{machine_ratio:.2f}  (median; per round "
         + ", ".join(f"{m:.2f}" for m in machine) + ")"),
        ("the environments' ratio / the machine's, per round",
         f"{share:.2f}  (median; per round " + ", ".join(f"{x:.2f}" for x in shares) + ")"),
    ]
    return emit(rows, {"num_envs": num_envs, "cores": cores, "n_auvs": n_auvs,
                       "rounds": rounds, "steps": steps, "start_s": round(start_s, 2),
                       "steps_per_s_one": round(one, 1), "steps_per_s_all": round(agg, 1),
                       "ratio": round(ratio, 3), "ratios": [round(r, 3) for r in ratios],
                       "machine_ratio": round(machine_ratio, 3),
                       "machine_ratios": [round(m, 3) for m in machine],
                       "shares": [round(x, 3) for x in shares],
                       "share_of_machine": round(share, 3)})


if __name__ == "__main__":
    bench_vec()

"""Benchmarks: each measures its figure against a baseline in the same run and prints the ratio.

Every bench prints a human-readable table and ends with one line of JSON.
"""

from __future__ import annotations

import contextlib
import json
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np

__all__ = ["bench_physics", "timed", "emit"]


def timed(fn: Callable[[], object], repeats: int = 5) -> float:
    """Median wall time (s) of ``fn()`` over ``repeats`` runs, after one warm-up run."""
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
def _python_callback(cb):
    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(cb)
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(previous)


def bench_physics(steps: int = 20000, numpy_steps: int = 1000, repeats: int = 5) -> dict:
    """Steps the 1 USV + 2 AUV scene bare, with native hydro, and with the NumPy reference."""
    from usvauv_mj.hydro import reference
    from usvauv_mj.scene import SceneConfig
    from usvauv_mj.sim import Simulation

    sim = Simulation(SceneConfig(n_auvs=2))
    m, d = sim.model, sim.data
    rng = np.random.RandomState(0)
    lo, hi = m.actuator_ctrlrange.T
    ctrl = rng.uniform(lo, hi) * 0.3

    def run(n):
        def go():
            sim.reset()
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d, nstep=n)
        return go

    hydro_s = timed(run(steps), repeats)
    with _python_callback(reference.python_callback(sim.hydro)):
        numpy_s = timed(run(numpy_steps), max(1, repeats // 2))
    # Bare: no callback, and gravity off so that the vehicles, without buoyancy, hang where the
    # hydro run keeps them instead of falling onto the seabed (contacts would cost extra).
    sim.hydro.close()
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    bare_s = timed(run(steps), repeats)
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    bare = steps / bare_s
    hydro = steps / hydro_s
    numpy_rate = numpy_steps / numpy_s
    dt = float(m.opt.timestep)
    result = {
        "bare_steps_per_s": round(bare, 1),
        "hydro_steps_per_s": round(hydro, 1),
        "numpy_steps_per_s": round(numpy_rate, 1),
        "hydro_over_bare": round(hydro / bare, 3),
        "native_over_numpy": round(hydro / numpy_rate, 1),
        "realtime_factor": round(hydro * dt, 1),
        "timestep_s": dt,
    }
    rows = [
        ("scene", "1 USV + 2 AUVs (3 free bodies, 18 thrusters)"),
        ("timestep", f"{dt} s"),
        ("bare (no callback, no gravity)", f"{bare:,.0f} steps/s"),
        ("native hydro", f"{hydro:,.0f} steps/s  ({hydro / bare:.2f} x bare)"),
        ("NumPy reference (Python cb)", f"{numpy_rate:,.0f} steps/s  "
                                        f"(native is {hydro / numpy_rate:.0f} x faster)"),
        ("real-time factor (native)", f"{hydro * dt:,.0f} x"),
    ]
    return emit(rows, result)


def bench_control(seconds: int = 60, repeats: int = 3) -> dict:
    """One simulated minute of 1 USV + 2 AUVs with hydrodynamics, with the autopilots in the
    loop (10 Hz) and with fixed thrusts; the ratio of throughputs."""
    from usvauv_mj.control.autopilot import Autopilot
    from usvauv_mj.scene import SceneConfig
    from usvauv_mj.sim import Simulation

    sim = Simulation(SceneConfig(n_auvs=2))
    ap = Autopilot(sim.model, 2)
    fixed = np.zeros(sim.model.nu)
    fixed[ap.auv_act[:, :4]] = 10.0

    def with_autopilot():
        sim.reset()
        ap.reset()
        ap.track([0.6, 0.4], [0.5, -2.0], [-30.0, -40.0])
        ap.set_usv_waypoint([150.0, 120.0])
        for _ in range(seconds):
            sim.advance(1.0, controller=ap)

    def with_fixed_thrust():
        sim.reset()
        for _ in range(seconds):
            sim.advance(1.0, ctrl=fixed)

    t_ap = timed(with_autopilot, repeats)
    t_fixed = timed(with_fixed_thrust, repeats)
    ratio = t_fixed / t_ap
    ticks = seconds * ap.config.rate_hz
    result = {
        "autopilot_s_per_sim_minute": round(t_ap * 60 / seconds, 4),
        "fixed_thrust_s_per_sim_minute": round(t_fixed * 60 / seconds, 4),
        "autopilot_us_per_tick": round((t_ap - t_fixed) / ticks * 1e6, 1),
        "autopilot_over_fixed_thrust": round(ratio, 3),
    }
    rows = [
        ("scene", f"1 USV + 2 AUVs, {seconds} s simulated, dt {sim.timestep_s} s"),
        ("autopilot rate", f"{ap.config.rate_hz:g} Hz"),
        ("with autopilots", f"{t_ap * 1e3:.1f} ms  ({seconds / t_ap:,.0f} x real time)"),
        ("fixed thrusts", f"{t_fixed * 1e3:.1f} ms  ({seconds / t_fixed:,.0f} x real time)"),
        ("cost per tick", f"{(t_ap - t_fixed) / ticks * 1e6:.1f} us (all vehicles)"),
        ("throughput ratio", f"{ratio:.3f}"),
    ]
    return emit(rows, result)


def bench_sea(control_steps: int = 200, repeats: int = 5) -> dict:
    """The cost of the extreme sea's fields for one 1 s control step against the physics of
    that same second (1 USV + 2 AUVs with hydrodynamics in that sea)."""
    from usvauv_mj.hydro.seas import bench_fields, make_sea
    from usvauv_mj.scene import SceneConfig
    from usvauv_mj.sim import Simulation

    field_ms = bench_fields("extreme", control_steps=control_steps)
    sim = Simulation(SceneConfig(n_auvs=2), sea=make_sea("extreme"))
    sim.reset(np.random.RandomState(0))
    for _ in range(5):
        sim.advance(1.0)
    n = sim.substeps(1.0)
    m, d = sim.model, sim.data

    def physics_second():
        for _ in range(10):
            mujoco.mj_step(m, d, nstep=n)

    physics_ms = timed(physics_second, repeats) / 10 * 1e3
    result = {
        "field_ms_per_control_step": round(field_ms, 4),
        "physics_ms_per_control_step": round(physics_ms, 4),
        "field_over_physics": round(field_ms / physics_ms, 3),
    }
    rows = [
        ("sea", "extreme: FDM tide + 2 long waves on a 51 x 51 grid, 4 vortices"),
        ("fields, 1 s control step", f"{field_ms:.3f} ms (advance + snapshot)"),
        ("physics, same second", f"{physics_ms:.3f} ms ({n} steps, 1 USV + 2 AUVs)"),
        ("ratio", f"{field_ms / physics_ms:.3f}"),
    ]
    return emit(rows, result)


def bench_planner() -> dict:
    """One FIM optimisation at nit 6/12/18/24 for N = 2 and 4, vectorised vs scalar."""
    from usvauv_mj.planning.bench import bench_planner as run

    result = run()
    import json

    print(json.dumps(result))
    return result


def bench_env(episodes: int = 2, steps: int = 1000) -> dict:
    """Full episodes of N = 2 under ``extreme`` with the FIM planner and the greedy policy;
    every step includes physics, fields, autopilots, USBL, the amortised planner,
    observation and reward. Baseline in the same run: the bare physics of those steps."""
    import time

    from usvauv_mj import suite
    from usvauv_mj.policies import make_policy

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="extreme", usv_planner="fim", random=0, episode_steps=steps))
    policy = make_policy("greedy", 2)
    total, n = 0.0, 0
    for _ in range(episodes):
        ts = env.reset()
        t0 = time.perf_counter()
        while not ts.last():
            ts = env.step(policy(ts))
            n += 1
        total += time.perf_counter() - t0
    ms = total / n * 1e3
    m, d = env.physics.model.ptr, env.physics.data.ptr
    sub = int(round(1.0 / m.opt.timestep))
    bare_ms = timed(lambda: mujoco.mj_step(m, d, nstep=sub * 20), 3) / 20 * 1e3
    result = {
        "ms_per_step_n2": round(ms, 3),
        "realtime_factor": round(1000.0 / ms, 1),
        "physics_only_ms_per_step": round(bare_ms, 3),
        "env_over_physics": round(ms / bare_ms, 2),
        "steps": n,
    }
    rows = [
        ("episodes", f"{episodes} x {steps} steps, N = 2, extreme, FIM planner, greedy"),
        ("full step", f"{ms:.3f} ms  ({1000.0 / ms:,.0f} x real time)"),
        ("physics alone (same steps)", f"{bare_ms:.3f} ms"),
        ("paper's toolkit (2-D kinematic)", "~13 ms"),
    ]
    return emit(rows, result)




def bench_train(frames: int = 2000) -> dict:
    """TD3 with the paper's settings for N = 2 under ``extreme``: runs ``training/
    bench_train.py`` in a subprocess (the library never imports ``training/``) and relays its
    table and JSON line (``steps_per_s``, ``projected_minutes_paper_protocol``)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "training" / "bench_train.py"
    if not script.is_file():
        raise FileNotFoundError(
            f"{script} not found: `bench train` needs the repository's training/ folder"
        )
    proc = subprocess.run([sys.executable, str(script), "--frames", str(frames)],
                          capture_output=True, text=True)
    sys.stdout.write(proc.stdout)
    if proc.returncode != 0:
        raise RuntimeError(f"training/bench_train.py failed ({proc.returncode}):\n"
                           f"{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_log() -> dict:
    """The same episode with and without MCAP logging (``usvauv_mj.logging.bench``)."""
    from usvauv_mj.logging.bench import bench_log as run

    return run()


def bench_render() -> dict:
    """Frame cost, a filmed episode over a plain one, and what the visuals cost the physics
    (``usvauv_mj.rendering.bench``)."""
    from usvauv_mj.rendering.bench import bench_render as run

    return run()

"""Benchmarks of the simulation: bare and hydro physics, autopilots, sea fields, the env."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from usvauv_mj.apps.bench.timing import emit, python_callback, timed

__all__ = ["bench_physics", "bench_control", "bench_sea", "bench_env", "bench_run",
           "bench_train"]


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

    with python_callback(reference.python_callback(sim.hydro)):
        numpy_s = timed(run(numpy_steps), max(1, repeats // 2))
    # Bare: no hydro callback, and gravity off so that the vehicles, without buoyancy, hang
    # where the hydro run keeps them instead of falling onto the seabed (contacts would cost
    # extra). The thrusters keep their native dynamics (T200 eq. 19, Otter n|n|): they are
    # actuators, not hydrodynamics, and replace MuJoCo's built-in filter a bare run had before.
    # "no_act" also drops those (for the record). The three runs alternate within each round
    # and the ratio is the median of the per-round ratios, so a shared machine's load, which
    # drifts over seconds, hits all of them alike.
    runs = {k: _physics_variant(m, run(steps), k) for k in ("hydro", "bare", "no_act")}
    for f in runs.values():
        f()  # warm-up
    samples = {k: [] for k in runs}
    for _ in range(2 * repeats):
        for k, f in runs.items():
            samples[k].append(f())
    hydro_s, bare_s, no_act_s = (float(np.median(samples[k])) for k in runs)
    ratio = float(np.median(np.array(samples["bare"]) / np.array(samples["hydro"])))
    sim.close()
    return _physics_report(steps, numpy_steps, bare_s, no_act_s, hydro_s, numpy_s, ratio,
                           float(m.opt.timestep))


def _physics_variant(m, go, kind: str):
    """``go`` (the stepping of a run) timed once as ``kind``: ``hydro`` (as the scene is),
    ``bare`` (no hydro callback, gravity off) or ``no_act`` (bare, and no actuator
    callbacks either); the callbacks and the gravity flag restored after."""
    gravity = int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)

    def timed_once():
        saved = (mujoco.get_mjcb_passive(), mujoco.get_mjcb_act_dyn(),
                 mujoco.get_mjcb_act_gain())
        if kind != "hydro":
            mujoco.set_mjcb_passive(None)
            m.opt.disableflags |= gravity
        if kind == "no_act":
            mujoco.set_mjcb_act_dyn(None)
            mujoco.set_mjcb_act_gain(None)
        try:
            t0 = time.perf_counter()
            go()
            return time.perf_counter() - t0
        finally:
            mujoco.set_mjcb_passive(saved[0])
            mujoco.set_mjcb_act_dyn(saved[1])
            mujoco.set_mjcb_act_gain(saved[2])
            m.opt.disableflags &= ~gravity
    return timed_once


def _physics_report(steps: int, numpy_steps: int, bare_s: float, no_act_s: float,
                    hydro_s: float, numpy_s: float, ratio: float, dt: float) -> dict:
    """:func:`bench_physics`'s rates, printed and returned."""
    bare = steps / bare_s
    hydro = steps / hydro_s
    numpy_rate = numpy_steps / numpy_s
    result = {
        "bare_steps_per_s": round(bare, 1),
        "bare_without_actuator_callbacks_steps_per_s": round(steps / no_act_s, 1),
        "hydro_steps_per_s": round(hydro, 1),
        "numpy_steps_per_s": round(numpy_rate, 1),
        "hydro_over_bare": round(ratio, 3),
        "native_over_numpy": round(hydro / numpy_rate, 1),
        "realtime_factor": round(hydro * dt, 1),
        "timestep_s": dt,
    }
    rows = [
        ("scene", "1 USV + 2 AUVs (3 free bodies, 18 thrusters)"),
        ("timestep", f"{dt} s"),
        ("bare (no hydro, no gravity)", f"{bare:,.0f} steps/s"),
        ("  without our actuator callbacks", f"{steps / no_act_s:,.0f} steps/s"),
        ("native hydro", f"{hydro:,.0f} steps/s  ({ratio:.2f} x bare, median of rounds)"),
        ("NumPy reference (Python cb)", f"{numpy_rate:,.0f} steps/s  "
                                        f"(native is {hydro / numpy_rate:.0f} x faster)"),
        ("real-time factor (native)", f"{hydro * dt:,.0f} x"),
    ]
    return emit(rows, result)


def bench_control(seconds: int = 60, repeats: int = 3) -> dict:
    """One simulated minute of 1 USV + 2 AUVs with hydrodynamics, with the autopilots in the
    loop (10 Hz) and with fixed thrusts; the ratio of throughputs. Then the control step as
    the environment runs it (``Simulation.step_control``: autopilots, physics, energy meter),
    in one native call per step and in the per-tick Python loop, alternated in rounds, each
    against the fixed-thrust physics of the same round: the cost per tick of each."""
    from usvauv_mj.scene import SceneConfig
    from usvauv_mj.sim import Simulation

    sim = Simulation(SceneConfig(n_auvs=2))
    ap = sim.attach_autopilot()
    fixed = np.zeros(sim.model.nu)
    fixed[ap.auv_act[:, :4]] = 10.0
    n = sim.substeps(1.0)

    def commands():
        sim.reset()
        ap.reset()
        ap.track([0.6, 0.4], [0.5, -2.0], [-30.0, -40.0])
        ap.set_usv_waypoint([150.0, 120.0])

    def with_autopilot():
        commands()
        for _ in range(seconds):
            sim.advance(1.0, controller=ap)

    def with_fixed_thrust():
        sim.reset()
        for _ in range(seconds):
            sim.advance(1.0, ctrl=fixed)

    def step_control(native):
        def go():
            commands()
            for _ in range(seconds):
                sim.step_control(n, native=native)
        return go

    t_ap = timed(with_autopilot, repeats)
    t_fixed = timed(with_fixed_thrust, repeats)
    ticks = seconds * ap.config.rate_hz
    # native vs the per-tick loop: alternating rounds, each with its own fixed-thrust baseline
    samples = _alternating_samples({"native": step_control(True),
                                    "python": step_control(False),
                                    "fixed": with_fixed_thrust}, max(5, 2 * repeats + 1))
    med = {k: float(np.median(v)) for k, v in samples.items()}
    per_tick = {k: float(np.median(np.subtract(samples[k], samples["fixed"]))) / ticks * 1e6
                for k in ("native", "python")}
    return _control_report(seconds, sim.timestep_s, ap.config.rate_hz, ticks, t_ap, t_fixed,
                           med, per_tick, len(samples["native"]))


def _alternating_samples(runs: dict, rounds: int) -> dict[str, list[float]]:
    """Each of ``runs`` (native, python, fixed) timed once per round after a warm-up, the
    order reversed every other round."""
    for go in runs.values():
        go()  # warm-up: loads (or compiles) the kernels
    samples: dict[str, list[float]] = {k: [] for k in runs}
    for r in range(rounds):
        for name in (("native", "python", "fixed") if r % 2 else ("fixed", "python", "native")):
            t0 = time.perf_counter()
            runs[name]()
            samples[name].append(time.perf_counter() - t0)
    return samples


def _control_report(seconds: int, timestep_s: float, rate_hz: float, ticks: float,
                    t_ap: float, t_fixed: float, med: dict, per_tick: dict,
                    n_rounds: int) -> dict:
    """:func:`bench_control`'s figures, printed and returned."""
    ratio = t_fixed / t_ap
    result = {
        "autopilot_s_per_sim_minute": round(t_ap * 60 / seconds, 4),
        "fixed_thrust_s_per_sim_minute": round(t_fixed * 60 / seconds, 4),
        "autopilot_us_per_tick": round((t_ap - t_fixed) / ticks * 1e6, 1),
        "autopilot_over_fixed_thrust": round(ratio, 3),
        "step_control_native_s_per_sim_minute": round(med["native"] * 60 / seconds, 4),
        "step_control_python_s_per_sim_minute": round(med["python"] * 60 / seconds, 4),
        "step_control_native_us_per_tick": round(per_tick["native"], 1),
        "step_control_python_us_per_tick": round(per_tick["python"], 1),
        "step_control_native_over_python": round(med["native"] / med["python"], 3),
    }
    rows = [
        ("scene", f"1 USV + 2 AUVs, {seconds} s simulated, dt {timestep_s} s"),
        ("autopilot rate", f"{rate_hz:g} Hz"),
        ("with autopilots", f"{t_ap * 1e3:.1f} ms  ({seconds / t_ap:,.0f} x real time)"),
        ("fixed thrusts", f"{t_fixed * 1e3:.1f} ms  ({seconds / t_fixed:,.0f} x real time)"),
        ("cost per tick", f"{(t_ap - t_fixed) / ticks * 1e6:.1f} us (all vehicles)"),
        ("throughput ratio", f"{ratio:.3f}"),
        ("step_control, native", f"{med['native'] * 1e3:.1f} ms, "
                                 f"{per_tick['native']:.1f} us per tick over fixed thrusts"),
        ("step_control, per-tick loop", f"{med['python'] * 1e3:.1f} ms, "
                                        f"{per_tick['python']:.1f} us per tick over fixed thrusts"),
        ("native / per-tick loop", f"{med['native'] / med['python']:.3f} (time; medians of "
                                   f"{n_rounds} alternating rounds)"),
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


def _env_rounds(n_auvs: int, rounds: int, steps: int) -> dict:
    """``rounds`` alternating rounds at N = ``n_auvs``: one episode of ``steps`` env steps
    (greedy, extreme, FIM planner) timed with the per-bucket profile, then the same episode
    again (same seed), untimed, in which the bare physics of every control step is timed from
    that step's exact state (``mj_step`` over the step's substeps with the native
    hydrodynamics and thruster dynamics installed, without autopilots, sea refresh, sensing,
    planner or task; the state is restored before the environment steps on). Returns
    per-step medians (ms) and the median of the per-round ratios."""
    from usvauv_mj import suite
    from usvauv_mj.policies import make_policy

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=n_auvs, sea="extreme", usv_planner="fim", random=0, episode_steps=steps))
    policy = make_policy("greedy", n_auvs)
    sim, task = env.physics.simulation, env.task
    m, d = env.physics.model.ptr, env.physics.data.ptr
    sub = int(round(task.config.control_timestep_s / m.opt.timestep))
    spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    state = np.empty(mujoco.mj_stateSize(m, spec))
    keys = ("physics", "planner", "usbl_ekf", "fields")
    env_ms, bare_ms, ratios = [], [], []
    profile: dict[str, float] = {}
    n_total = 0
    for r in range(rounds + 1):  # round 0 warms up (compiled kernels, caches)
        task.reseed(1000 + r)
        ts = env.reset()
        prof: dict[str, float] = {}
        sim.profile = task.profile = prof
        n = 0
        t0 = time.perf_counter()
        while not ts.last():
            ts = env.step(policy(ts))
            n += 1
        step_s = (time.perf_counter() - t0) / n
        sim.profile = task.profile = None
        if r == 0:
            continue
        task.reseed(1000 + r)  # the same episode again: the bare physics of its states
        ts = env.reset()
        bare_s = 0.0
        while not ts.last():
            action = policy(ts)
            mujoco.mj_getState(m, d, state, spec)
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, nstep=sub)
            bare_s += time.perf_counter() - t0
            mujoco.mj_setState(m, d, state, spec)
            ts = env.step(action)
        bare_s /= n
        env_ms.append(step_s * 1e3)
        bare_ms.append(bare_s * 1e3)
        ratios.append(step_s / bare_s)
        for k in keys:
            profile[k] = profile.get(k, 0.0) + prof.get(k, 0.0)
        profile["task"] = profile.get("task", 0.0) + step_s * n - sum(prof.get(k, 0.0)
                                                                         for k in keys)
        n_total += n
    ms = float(np.median(env_ms))
    parts = {k: profile[k] / n_total * 1e3 for k in (*keys, "task")}
    # the buckets are rescaled to the median step so that they add up to it
    scale = ms / sum(parts.values())
    return {"ms_per_step": ms, "bare_ms_per_step": float(np.median(bare_ms)),
            "env_over_physics": float(np.median(ratios)),
            "profile_ms_per_step": {k: v * scale for k, v in parts.items()},
            "rounds": rounds, "steps": steps}


def bench_env(rounds: int = 3, steps: int = 500, n_auvs: tuple[int, ...] = (1, 2, 3, 4)) -> dict:
    """Full episodes at N = 1..4 under ``extreme`` with the FIM planner and the greedy policy;
    every step includes physics, fields, autopilots, USBL, the amortised planner,
    observation and reward. Baseline in the same run: the bare physics of those steps, timed
    from each step's own state (MuJoCo with the native hydrodynamics and thruster dynamics,
    without the rest), alternated with the episodes round by round; the ratio is the median
    of the per-round ratios.

    The profile splits the step into the physics (autopilots, MuJoCo with the native
    hydrodynamics, energy meter), the DE planner, the USBL ping with the navigation sensors
    and the EKF, the sea fields, and the rest of the task (action, uploads, reward, metrics,
    record, observation, dm_control), from the simulation's and the task's ``profile``.
    """
    labels = {"physics": "physics (autopilots, MuJoCo + hydro, energy)",
              "planner": "FIM planner (DE, every 10 steps)",
              "usbl_ekf": "USBL, navigation sensors, EKF",
              "fields": "sea fields (FDM, vortices, wind sea)",
              "task": "rest: task (uploads, reward, metrics, record, obs), dm_control, policy"}
    per_n = {n: _env_rounds(n, rounds, steps) for n in n_auvs}
    rows = [("episodes", f"{rounds} rounds x {steps} steps per N, extreme, FIM planner, "
                         "greedy; each round: an episode, then the bare physics of its states")]
    for n, res in per_n.items():
        ms = res["ms_per_step"]
        rows += [
            (f"N = {n}: full step", f"{ms:.3f} ms  ({1000.0 / ms:,.0f} x real time)"),
            *((f"  {labels[k]}", f"{v:.3f} ms  ({v / ms:.0%})")
              for k, v in res["profile_ms_per_step"].items()),
            ("  bare physics (MuJoCo + native hydro only)", f"{res['bare_ms_per_step']:.3f} ms"),
            (f"  full step / bare physics (N = {n})",
             f"{res['env_over_physics']:.2f}  (median of {rounds} rounds)"),
        ]
    rows.append(("paper's toolkit (2-D kinematic)", "~13 ms"))
    result = {
        "per_n": {str(n): {"ms_per_step": round(r["ms_per_step"], 3),
                           "bare_ms_per_step": round(r["bare_ms_per_step"], 3),
                           "env_over_physics": round(r["env_over_physics"], 2),
                           "profile_ms_per_step": {k: round(v, 3) for k, v in
                                                   r["profile_ms_per_step"].items()}}
                  for n, r in per_n.items()},
        "rounds": rounds,
        "steps": steps,
    }
    if 2 in per_n:  # the headline figures (N = 2, the paper's default)
        r2 = per_n[2]
        result.update(ms_per_step_n2=round(r2["ms_per_step"], 3),
                      realtime_factor=round(1000.0 / r2["ms_per_step"], 1),
                      physics_only_ms_per_step=round(r2["bare_ms_per_step"], 3),
                      env_over_physics=round(r2["env_over_physics"], 2),
                      profile_ms_per_step=result["per_n"]["2"]["profile_ms_per_step"])
    return emit(rows, result)


def bench_run(steps: int = 1000) -> dict:
    """The main job as ``usvauv-mj run`` runs it by default (one episode of ``steps`` with
    its MCAP log, metrics table and figures) against the same episode stepped bare (no log,
    no figures) in the same process: the wall time of each and their ratio, and whether the
    run stays under the one minute the project promises."""
    import tempfile

    from usvauv_mj import suite
    from usvauv_mj.apps.runner import RunConfig, run
    from usvauv_mj.policies.resolve import resolve_policy

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="extreme", usv_planner="fim", random=0, episode_steps=steps))
    policy, desc = resolve_policy("auto", 2, 0)

    def bare():
        ts = env.reset()
        while not ts.last():
            ts = env.step(policy(ts))

    t0 = time.perf_counter()
    bare()
    bare_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run(RunConfig(steps=steps, out_dir=tmp, progress=False))
        run_s = time.perf_counter() - t0
        files = len(res.files)
    result = {
        "run_s": round(run_s, 2),
        "bare_episode_s": round(bare_s, 2),
        "run_over_bare": round(run_s / bare_s, 2),
        "steps": steps,
        "policy": desc,
        "requirement": "run_s < 60",
        "ok": run_s < 60.0,
    }
    rows = [
        ("episode", f"N = 2, extreme, FIM planner, {desc}, {steps} steps"),
        ("usvauv-mj run (log, table, figures)", f"{run_s:.2f} s ({files} files)"),
        ("the same episode, bare", f"{bare_s:.2f} s"),
        ("run / bare", f"{run_s / bare_s:.2f}"),
        ("under a minute", "yes" if run_s < 60.0 else "NO"),
    ]
    return emit(rows, result)


def bench_train(frames: int = 2000) -> dict:
    """TD3 with the paper's settings for N = 2 under ``extreme``: runs ``python -m
    training.bench_train`` (installed: ``usvauv_mj.training.bench_train``) in a subprocess (the
    library never imports ``training/``) and relays its table and JSON line
    (``steps_per_s``, ``projected_minutes_paper_protocol``)."""
    import json
    import subprocess
    import sys

    from usvauv_mj.apps import training_scripts

    argv, cwd = training_scripts.command("bench_train")
    proc = subprocess.run([*argv, "--frames", str(frames)], capture_output=True, text=True,
                          cwd=cwd)
    sys.stdout.write(proc.stdout)
    if proc.returncode != 0:
        raise RuntimeError(f"training.bench_train failed ({proc.returncode}):\n"
                           f"{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])

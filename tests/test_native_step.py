"""The native control step (all autopilot ticks of a step in one call) against its oracle, the
per-tick Python loop of :meth:`Simulation.step_control`: bit for bit."""

from __future__ import annotations

import ctypes
import inspect

import mujoco
import numba
import numpy as np
import pytest

from usvauv_mj.control import native_step
from usvauv_mj.control.native_step import NativeStepUnavailable
from usvauv_mj.hydro.seas import make_sea
from usvauv_mj.scene import SceneConfig
from usvauv_mj.sim import Simulation

STEPS = 14


def _sim(n: int) -> Simulation:
    sim = Simulation(SceneConfig(n_auvs=n), sea=make_sea("extreme"))
    sim.reset(np.random.RandomState(3))
    sim.attach_autopilot()
    return sim


def _command(sim: Simulation, step: int) -> None:
    """Track, hold and USV-waypoint commands that change during the run (mode switches,
    a speed step that the slew limits, a heading turn, the USV's arrival)."""
    ap, n = sim.autopilot, sim.n_auvs
    if step == 0:
        ap.track(np.linspace(0.3, 0.8, n), np.linspace(-2.5, 2.5, n), np.linspace(-30, -40, n))
        ap.set_usv_waypoint([60.0, 40.0])
    elif step == 4:
        ap.hold([[5.0, 8.0]], -33.0, which=[0], heading_rad=1.0)
        if n > 1:
            ap.track(0.8, 3.1, -35.0, which=np.arange(1, n))
        ap.set_usv_waypoint(None)
    elif step == 8:
        ap.track(np.full(n, 0.5), np.full(n, -3.1), np.full(n, -31.0))
        x, y = sim.data.xpos[ap.usv_body, :2]
        ap.set_usv_waypoint([x + 0.5, y])  # inside the arrival radius
    elif step == 11:
        ap.set_usv_waypoint([-50.0, 70.0])


def _state(sim: Simulation) -> bytes:
    d, ap = sim.data, sim.autopilot
    parts = [d.qpos, d.qvel, d.act, d.ctrl, d.actuator_force, np.array([d.time]), sim.energy_j,
             ap.speed_cmd, ap.state.integral, ap.scale, ap.auv_thrust, ap._usv_integral,
             ap.usv_scale, ap.usv_thrust]
    return b"".join(np.ascontiguousarray(p).tobytes() for p in parts)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_native_control_steps_are_bit_identical_to_the_python_loop(n):
    native, python = _sim(n), _sim(n)
    try:
        assert _state(native) == _state(python)
        for step in range(STEPS):
            _command(native, step)
            _command(python, step)
            assert native.step_control(100, native=True) is None
            assert python.step_control(100, native=False) is None
            assert _state(native) == _state(python), f"step {step} differs"
        assert np.all(native.energy_j > 0)  # the meter ran
        assert native.data.time == pytest.approx(STEPS * 1.0)
    finally:
        native.close()
        python.close()


def test_a_diverged_step_is_rolled_back_as_in_the_python_loop():
    native, python = _sim(2), _sim(2)
    try:
        for sim in (native, python):
            _command(sim, 0)
            sim.step_control(100)
            sim.data.qvel[8] = np.nan
        r_native = native.step_control(100, native=True)
        r_python = python.step_control(100, native=False)
        assert r_native is not None and "diverged" in r_native
        assert r_native == r_python == native.failure == python.failure
        assert _state(native) == _state(python)
        assert np.all(np.isfinite(native.data.qpos))
    finally:
        native.close()
        python.close()


def test_a_mujoco_error_in_the_native_step_raises_like_mj_step():
    native, python = _sim(1), _sim(1)
    try:
        for sim, flag in ((native, True), (python, False)):
            _command(sim, 0)
            sim.step_control(100)
            sim.model.opt.integrator = 99  # mj_step calls mju_error("invalid integrator")
            with pytest.raises(mujoco.FatalError, match="mj_step: invalid integrator"):
                sim.step_control(100, native=flag)
        assert _state(native) == _state(python)  # the same partial tick, no rollback
        # the bindings' own error handling is intact afterwards (our handler was removed)
        with pytest.raises(mujoco.FatalError, match="invalid integrator"):
            mujoco.mj_step(native.model, native.data)
        native.model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        # the sea went on over the failed interval; the physics (not rolled back) goes on
        assert native.step_control(100, refresh_ocean=False, native=True) is None
    finally:
        native.close()
        python.close()


def test_observers_run_in_the_python_loop():
    sim = _sim(1)
    try:
        seen = []
        obs = sim.add_observer(lambda s: seen.append(float(s.data.time)))
        sim.step_control(100)  # native=None: falls back to the per-tick loop
        assert len(seen) == 10
        with pytest.raises(ValueError, match="observers"):
            sim.step_control(100, native=True)
        with pytest.raises(ValueError, match="native = 'yes'"):
            sim.step_control(100, native="yes")
        sim.remove_observer(obs)
        sim.step_control(100, native=True)
        assert len(seen) == 10
    finally:
        sim.close()


def test_a_python_mujoco_callback_makes_the_step_fall_back():
    sim = _sim(1)
    calls = []
    assert native_step.unavailable() is None
    mujoco.set_mjcb_control(lambda m, d: calls.append(1))
    try:
        assert "mjcb_control" in native_step.unavailable()
        with pytest.raises(NativeStepUnavailable, match="mjcb_control"):
            sim.step_control(100, native=True)
        assert sim.step_control(100) is None  # the Python loop, which runs the callback
        assert len(calls) == 100
        mujoco.set_mjcb_control(None)
        assert native_step.unavailable() is None
    finally:
        mujoco.set_mjcb_control(None)
        sim.close()


def test_the_native_step_uses_the_loaded_libmujoco():
    """The mjcb_passive global of the library it steps with is the hydrodynamics callback
    the mujoco package installed (a second copy of libmujoco would have none)."""
    sim = _sim(1)
    try:
        lib = native_step.mujoco_library()
        ours = ctypes.c_void_p.in_dll(lib, "mjcb_passive").value
        assert ours and ours == ctypes.cast(mujoco.get_mjcb_passive(), ctypes.c_void_p).value
    finally:
        sim.close()


def _reachable_kernels(fn, seen):
    """The numba dispatchers ``fn`` calls, transitively (by the global names it loads)."""
    for name in fn.__code__.co_names:
        obj = fn.__globals__.get(name)
        if isinstance(obj, numba.core.registry.CPUDispatcher) and obj not in seen:
            seen.add(obj)
            _reachable_kernels(obj.py_func, seen)
    return seen


def test_the_kernel_cache_is_keyed_on_the_kernels_it_inlines():
    """numba's cache only tracks the cached function's own file; the key of the sources of
    every other module whose kernels it inlines is in the kernel's closure, which the cache
    index hashes (so an edit of autopilot.py recompiles it)."""
    cells = [c.cell_contents for c in native_step._kernel.py_func.__closure__]
    assert native_step._dependency_key() in cells
    inlined = _reachable_kernels(native_step._kernel.py_func, set())
    files = {inspect.getfile(k.py_func) for k in inlined}
    assert {inspect.getfile(native_step._auv_tick_kernel.py_func),
            inspect.getfile(native_step._accumulate_energy.py_func)} <= files
    keyed = {m.__file__ for m in native_step._DEPENDENCIES} | {native_step.__file__}
    assert files <= keyed, f"kernels inlined from modules outside the cache key: {files - keyed}"


_CHECK_CASES = {
    "healthy": lambda d: None,
    "nan qpos": lambda d: d.qpos.__setitem__(3, np.nan),
    "inf qvel": lambda d: d.qvel.__setitem__(0, np.inf),
    "-inf qpos": lambda d: d.qpos.__setitem__(-1, -np.inf),
    "too fast": lambda d: d.qvel.__setitem__(2, 60.0),
    "too fast backwards": lambda d: d.qvel.__setitem__(-1, -50.5),
    "at the bound": lambda d: d.qvel.__setitem__(1, 50.0),
    "bad qacc warning": lambda d: setattr(d.warning[mujoco.mjtWarning.mjWARN_BADQACC],
                                          "number", 1),
    "bad ctrl warning": lambda d: setattr(d.warning[mujoco.mjtWarning.mjWARN_BADCTRL],
                                          "number", 2),
    "harmless warning": lambda d: setattr(d.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL],
                                          "number", 1),
}


@pytest.mark.parametrize("case", list(_CHECK_CASES))
def test_the_native_state_check_agrees_with_check_state(case):
    from usvauv_mj.sim import MAX_SPEED_M_S, SimulationDiverged, check_state

    sim = _sim(2)
    try:
        sim.step_control(100)
        _CHECK_CASES[case](sim.data)
        lib = native_step.stepper_library()
        lib.stepper_check.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double]
        native_fails = lib.stepper_check(sim.model._address, sim.data._address, MAX_SPEED_M_S)
        try:
            check_state(sim.model, sim.data)
            python_fails = 0
        except SimulationDiverged:
            python_fails = 1
        assert native_fails == python_fails
        assert python_fails == (case not in ("healthy", "at the bound", "harmless warning"))
    finally:
        sim.close()


def test_bench_control_reports_the_native_and_the_per_tick_step(capsys):
    from usvauv_mj.apps.bench.throughput import bench_control

    res = bench_control(seconds=2, repeats=1)
    out = capsys.readouterr().out
    assert "step_control, native" in out and "per-tick loop" in out
    for key in ("autopilot_us_per_tick", "step_control_native_us_per_tick",
                "step_control_python_us_per_tick"):
        assert np.isfinite(res[key])
    assert res["step_control_native_s_per_sim_minute"] > 0
    assert res["step_control_native_over_python"] > 0


def test_a_process_forked_during_a_native_step_gets_mujocos_timer_back():
    """The native step turns MuJoCo's profiling timer (mjcb_time) off while it runs and back
    on after; a child forked while a step runs in another thread has no such thread, so it
    starts with the timer restored (and its own native steps leave it so)."""
    import os
    import threading
    import time

    lib = native_step.stepper_library()
    timer = ctypes.c_void_p.in_dll(native_step.mujoco_library(), "mjcb_time")
    original = timer.value
    assert original  # the bindings install their wall-clock timer
    xml = ('<mujoco><option timestep="0.001"/><worldbody><body><freejoint/>'
           '<geom size=".1"/></body></worldbody></mujoco>')
    m, m2 = mujoco.MjModel.from_xml_string(xml), mujoco.MjModel.from_xml_string(xml)
    d, d2 = mujoco.MjData(m), mujoco.MjData(m2)
    step = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
                            ctypes.c_char_p, ctypes.c_int)(
        ctypes.cast(lib.stepper_step, ctypes.c_void_p).value)
    msg = ctypes.create_string_buffer(1200)
    assert step(m._address, d._address, 5, msg, 1200) == 0 and timer.value == original
    running = threading.Thread(target=step, args=(m._address, d._address, 2_000_000, msg, 1200))
    running.start()
    try:
        deadline = time.monotonic() + 10
        while timer.value is not None and time.monotonic() < deadline:
            time.sleep(0.001)
        assert timer.value is None  # off while the step runs
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: report the timer before and after steps of its own
            before = timer.value
            step(m2._address, d2._address, 5, ctypes.create_string_buffer(1200), 1200)
            mujoco.mj_step(m2, d2)
            os.write(write, f"{before} {timer.value}".encode())
            os._exit(0)
        os.close(write)
        got = os.read(read, 200).decode().split()
        os.waitpid(pid, 0)
        assert got == [str(original), str(original)]
    finally:
        running.join()
    assert timer.value == original

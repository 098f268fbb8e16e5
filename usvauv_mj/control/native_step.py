"""The autopilots' whole control step in one native call: every tick, with the physics.

:meth:`usvauv_mj.sim.Simulation.step_control` runs, per autopilot tick (10 per 1 s control
step), the speed-setpoint slew, the AUV and USV autopilot kernels, the write of
``data.ctrl``, ``k`` MuJoCo steps and the energy meter. In Python that is ~30 calls a tick,
0.3-0.45 ms of call overhead per control step beyond the physics. :func:`control_step` does
all the ticks of a step in one compiled call with no Python in between:

* the tick kernels are the same numba functions :meth:`Autopilot.tick
  <usvauv_mj.control.autopilot.Autopilot.tick>` calls (``_auv_tick_kernel``,
  ``_usv_tick_kernel``) and the meter is the one ``accumulate_auv_energy_j`` calls
  (``_accumulate_energy``); the slew is the same arithmetic as ``Autopilot._slew``. So the
  floating-point operations and their order are those of the per-tick Python loop, and the
  result is bit-identical to it (``tests/test_native_step.py``).
* the physics is MuJoCo's C ``mj_step`` of the very libmujoco the ``mujoco`` package loaded
  (its ``mjcb_passive`` / ``mjcb_act_dyn`` globals hold the hydrodynamics and the thruster
  dynamics), reached from numba through ``_stepper.c``: that shim catches a MuJoCo error
  the way the bindings' ``mujoco.mj_step`` does (a thread-local log handler and a longjmp),
  so an error raises :class:`mujoco.FatalError` here too instead of ending the process.

Why this design rather than porting the tick to C: the numba kernels already exist and are
tested against the NumPy reference, and reusing them keeps one implementation and bit
identity for free; C is used only for what numba cannot do safely (``setjmp``). The numba
cache only tracks the file of the cached function, so the kernel is keyed (through its
closure, which numba hashes into the cache index) on the sources of the modules whose
kernels it inlines: editing ``autopilot.py`` or ``thrusters.py`` recompiles it.

Python-level MuJoCo callbacks cannot be run from here (their exceptions could not be
reported), so :func:`python_callbacks` lists them and the simulation falls back to the
per-tick loop while any is installed; so it does while an observer is registered.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import threading
from pathlib import Path

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from usvauv_mj.control import autopilot as _autopilot_module
from usvauv_mj.control import thrusters as _thrusters_module
from usvauv_mj.control.allocation import USV_PROP_K_N_S2
from usvauv_mj.control.autopilot import (
    HEADING_INTEGRATOR_BAND_RAD,
    Autopilot,
    _auv_tick_kernel,
    _usv_tick_kernel,
)
from usvauv_mj.control.thrusters import AuvPowerConfig, _accumulate_energy
from usvauv_mj.hydro.native import NativeBuildError, compile_library

__all__ = [
    "NativeStepUnavailable",
    "control_step",
    "mujoco_library",
    "python_callbacks",
    "stepper_library",
    "unavailable",
]

_SRC = Path(__file__).with_name("_stepper.c")
_MSG_BYTES = 1200
_lock = threading.Lock()
_lib: ctypes.CDLL | None = None
_mj: ctypes.CDLL | None = None
_step_address: list[int] = []

_CALLBACK_GETTERS = ("passive", "act_dyn", "act_gain", "act_bias", "control", "sensor",
                     "time", "contactfilter")


class NativeStepUnavailable(RuntimeError):
    """The native control step cannot run here (the message says why); the per-tick Python
    loop gives the same result."""


def mujoco_library() -> ctypes.CDLL:
    """The libmujoco the ``mujoco`` package loaded (never a second copy).

    Raises:
        NativeStepUnavailable: it is not found among the loaded libraries.
    """
    global _mj
    if _mj is not None:
        return _mj
    pkg = Path(mujoco.__file__).parent
    names = [str(p) for p in sorted(pkg.glob("libmujoco*")) if p.is_file()]
    names += [f"libmujoco.so.{mujoco.__version__}", f"libmujoco.{mujoco.__version__}.dylib"]
    mode = getattr(os, "RTLD_NOLOAD", 0) | getattr(os, "RTLD_LAZY", 1)
    for name in names:
        try:
            lib = ctypes.CDLL(name, mode=mode)  # RTLD_NOLOAD: only an already loaded one
        except OSError:
            continue
        if all(hasattr(lib, s) for s in ("mj_step", "_mjPRIVATE_setTlsLogHandler",
                                         "_mjPRIVATE_getGlobalLogHandler", "mjcb_passive")):
            _mj = lib
            return lib
    raise NativeStepUnavailable(
        f"the libmujoco that mujoco {mujoco.__version__} loaded was not found under {pkg} "
        "(or lacks mj_step and its log-handler accessors)")


def stepper_library() -> ctypes.CDLL:
    """Compiles (once, cached by content hash) and loads ``_stepper.c``, pointed at MuJoCo.

    Raises:
        NativeStepUnavailable: libmujoco is not found.
        usvauv_mj.hydro.native.NativeBuildError: no C compiler, or it failed.
    """
    global _lib
    with _lock:
        if _lib is None:
            mj = mujoco_library()
            lib = ctypes.CDLL(str(compile_library(_SRC, "libusvauv_stepper")))
            lib.stepper_init.argtypes = [ctypes.c_void_p] * 3
            lib.stepper_init.restype = ctypes.c_int
            addr = [ctypes.cast(getattr(mj, s), ctypes.c_void_p).value for s in
                    ("mj_step", "_mjPRIVATE_setTlsLogHandler", "_mjPRIVATE_getGlobalLogHandler")]
            if lib.stepper_init(*addr) != 1:
                raise NativeStepUnavailable("libmujoco's mj_step has no address")
            _step_address.append(ctypes.cast(lib.stepper_step, ctypes.c_void_p).value)
            _lib = lib
        return _lib


def python_callbacks() -> list[str]:
    """The MuJoCo callbacks now set to Python functions (``mjcb_passive``, ...): the native
    step cannot call them, so it is not used while any is set."""
    out = []
    for name in _CALLBACK_GETTERS:
        cb = getattr(mujoco, f"get_mjcb_{name}")()
        if cb is not None and not isinstance(cb, ctypes._CFuncPtr):
            out.append(f"mjcb_{name}")
    return out


def unavailable() -> str | None:
    """Why :func:`control_step` cannot run now (``None``: it can): libmujoco or the shim
    cannot be loaded, the ``mjcb_passive`` the bindings report is not the loaded libmujoco's
    (a second copy of the library would step without the hydrodynamics), or a Python
    callback is set."""
    try:
        stepper_library()
    except (NativeStepUnavailable, NativeBuildError, OSError) as exc:
        return str(exc)
    cb = mujoco.get_mjcb_passive()
    ours = ctypes.c_void_p.in_dll(mujoco_library(), "mjcb_passive").value
    theirs = ctypes.cast(cb, ctypes.c_void_p).value if cb is not None else None
    if theirs is None:
        return "mjcb_passive is not set (no hydrodynamics installed)"
    if ours != theirs:
        return ("the loaded libmujoco's mjcb_passive is not the callback the mujoco package "
                f"reports ({ours} vs {theirs}): a second copy of the library?")
    bad = python_callbacks()
    if bad:
        return f"Python MuJoCo callbacks are set ({', '.join(bad)})"
    return None


@intrinsic
def _stepper_call(typingctx, fn, m, d, k, msg, msg_len):  # pragma: no cover - compiled
    """``((int (*)(void*, void*, int, char*, int)) fn)(m, d, k, msg, msg_len)``: a call
    through a function address handed in at run time (so that the kernel can be cached)."""
    for t in (fn, m, d, k, msg, msg_len):
        if not isinstance(t, types.Integer):
            return None
    sig = types.int32(fn, m, d, k, msg, msg_len)

    def codegen(context, builder, signature, args):
        f, pm, pd, nk, pmsg, nmsg = args
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(i32, [i8p, i8p, i32, i8p, i32])
        fp = builder.inttoptr(f, fnty.as_pointer())
        return builder.call(fp, [builder.inttoptr(pm, i8p), builder.inttoptr(pd, i8p),
                                 builder.trunc(nk, i32), builder.inttoptr(pmsg, i8p),
                                 builder.trunc(nmsg, i32)])

    return sig, codegen


def _dependency_key() -> str:
    h = hashlib.sha256()
    for mod in (_autopilot_module, _thrusters_module):
        h.update(Path(mod.__file__).read_bytes())
    return h.hexdigest()


def _make_kernel(dependency_key: str):
    @numba.njit(cache=True, nogil=True)
    def kernel(
        step_fn, m_ptr, d_ptr, n_ticks, k, msg_ptr, msg_len,
        xmat, xpos, qvel, ctrl, actuator_force,
        auv_body, auv_dof, auv_act, hold, speed_ref, speed_cmd, slew_step, heading_ref,
        depth_ref, hold_xy, gains, integral, scale, pinv_t, inv_fwd, neg_inv_rev, dl, dq, dt,
        band, auv_thrust,
        usv_body, usv_dof, usv_act, waypoint, has_waypoint, max_speed, arrival, slowdown,
        usv_gains, usv_integral, usv_scale, usv_pinv_t, usv_inv_fwd, usv_neg_inv_rev,
        usv_thrust, k_pos, k_neg, usv_ctrl,
        fwd_max, rev_max, kf, nf, kr, nr, idle, hotel, dt_tick, energy,
    ):  # pragma: no cover - compiled; checked against the per-tick loop
        """Every tick of one control step; returns -1, or the tick at which MuJoCo raised
        an error (its message is at ``msg_ptr``)."""
        _ = dependency_key  # in the closure: the cache index hashes it
        for tick in range(n_ticks):
            # Autopilot._slew: speed_cmd += clip(speed_ref - speed_cmd, -step, step)
            for i in range(speed_cmd.shape[0]):
                e = speed_ref[i] - speed_cmd[i]
                if e < -slew_step:
                    e = -slew_step
                elif e > slew_step:
                    e = slew_step
                speed_cmd[i] += e
            _auv_tick_kernel(xmat, xpos, qvel, auv_body, auv_dof, hold, speed_cmd, heading_ref,
                             depth_ref, hold_xy, gains, integral, scale, pinv_t, inv_fwd,
                             neg_inv_rev, dl, dq, dt, band, auv_thrust)
            for a in range(auv_act.shape[0]):
                for j in range(auv_act.shape[1]):
                    ctrl[auv_act[a, j]] = auv_thrust[a, j]
            _usv_tick_kernel(xmat, xpos, qvel, usv_body, usv_dof, waypoint, has_waypoint,
                             max_speed, arrival, slowdown, usv_gains, usv_integral, usv_scale,
                             usv_pinv_t, usv_inv_fwd, usv_neg_inv_rev, dt, usv_thrust, k_pos,
                             k_neg, usv_ctrl)
            for j in range(usv_act.shape[0]):
                ctrl[usv_act[j]] = usv_ctrl[j]
            if _stepper_call(step_fn, m_ptr, d_ptr, k, msg_ptr, msg_len) != 0:
                return tick
            _accumulate_energy(actuator_force, auv_act, fwd_max, rev_max, kf, nf, kr, nr, idle,
                               hotel, dt_tick, energy)
        return -1

    return kernel


_kernel = _make_kernel(_dependency_key())
_msg = threading.local()


def control_step(model: mujoco.MjModel, data: mujoco.MjData, autopilot: Autopilot,
                 power: AuvPowerConfig, n_ticks: int, k: int, dt_tick_s: float,
                 energy_j: np.ndarray, check: bool = True) -> None:
    """Runs ``n_ticks`` autopilot ticks of ``k`` physics steps each, natively.

    Per tick, as :meth:`Simulation.step_control
    <usvauv_mj.sim.Simulation.step_control>`'s Python loop does: ``autopilot.tick(data)``,
    ``mujoco.mj_step(model, data, k)``, ``accumulate_auv_energy_j(data.actuator_force,
    autopilot.auv_act, power, dt_tick_s, energy_j)``; the same bits come out.

    Args:
        model, data: the MuJoCo model and its data (stepped in place).
        autopilot: the vehicles' autopilots (their state is advanced in place).
        power: the energy meter's power model.
        n_ticks: ticks to run (>= 0).
        k: physics steps per tick (>= 1).
        dt_tick_s: the interval the meter integrates each tick over (s).
        energy_j: (n_auvs,) accumulated energy (J), updated in place.
        check: check :func:`unavailable` first (the caller did if False).

    Raises:
        NativeStepUnavailable: it cannot run now (:func:`unavailable` says why).
        mujoco.FatalError: MuJoCo raised an error in a step (the steps before it stand).
    """
    if check:
        why = unavailable()
        if why is not None:
            raise NativeStepUnavailable(why)
    ap, cfg, t = autopilot, autopilot.config, power.thruster
    dt = cfg.dt_s
    msg = getattr(_msg, "buf", None)
    if msg is None:
        msg = _msg.buf = np.zeros(_MSG_BYTES, dtype=np.uint8)
    wp = ap.usv_waypoint
    tick = _kernel(
        _step_address[0], model._address, data._address, n_ticks, k, msg.ctypes.data,
        _MSG_BYTES,
        data.xmat, data.xpos, data.qvel, data.ctrl, data.actuator_force,
        ap.auv_body, ap.auv_dof, ap.auv_act, ap.hold_mode, ap.speed_ref, ap.speed_cmd,
        cfg.speed_slew_m_s2 * dt, ap.heading_ref, ap.depth_ref, ap.hold_xy, ap._packed_gains,
        ap.state.integral, ap.scale, ap._pinv_t, ap._inv_fwd, ap._neg_inv_rev, ap._dl, ap._dq,
        dt, HEADING_INTEGRATOR_BAND_RAD, ap.auv_thrust,
        ap.usv_body, ap.usv_dof, ap.usv_act, ap._no_waypoint if wp is None else wp,
        wp is not None, cfg.usv_max_speed_m_s, cfg.usv_arrival_radius_m, cfg.usv_slowdown_m,
        ap._usv_gains, ap._usv_integral, ap.usv_scale, ap._usv_pinv_t, ap._usv_inv_fwd,
        ap._usv_neg_inv_rev, ap.usv_thrust, USV_PROP_K_N_S2[0], USV_PROP_K_N_S2[1],
        ap._usv_ctrl,
        t.max_forward_thrust_n, t.max_reverse_thrust_n, t.power_coeff_forward,
        t.power_exponent_forward, t.power_coeff_reverse, t.power_exponent_reverse,
        t.idle_power_w, power.hotel_load_w, dt_tick_s, energy_j,
    )
    if tick >= 0:
        text = bytes(msg).split(b"\0", 1)[0].decode("utf-8", "replace")
        raise mujoco.FatalError(f"{text} (in the physics of autopilot tick {tick})")

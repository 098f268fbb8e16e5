"""The autopilots' whole control step in one native call: every tick, with the physics.

:meth:`usvauv_mj.sim.Simulation.step_control` runs, per autopilot tick (10 per 1 s control
step), the speed-setpoint slew, the AUV and USV autopilot kernels, the write of
``data.ctrl``, ``k`` MuJoCo steps and the energy meter, then checks the state. In Python
that is ~30 calls a tick, 0.3-0.45 ms of call overhead per control step beyond the physics.
:class:`NativeControlStep` does all the ticks of a step and the check in one compiled call
with no Python in between:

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
  The shim also holds the test of :func:`usvauv_mj.sim.check_state` (without its message,
  which Python writes only for a state that fails it).

Why this design rather than porting the tick to C: the numba kernels already exist and are
tested against the NumPy reference, and reusing them keeps one implementation and bit
identity for free; C is used only for what numba cannot do safely (``setjmp``). The numba
cache only tracks the file of the cached function, so the kernel is keyed (through its
closure, which numba hashes into the cache index) on the sources of the modules whose
kernels it inlines: editing ``autopilot.py`` or ``thrusters.py`` recompiles it.

Python-level MuJoCo callbacks cannot be run from here (their exceptions could not be
reported), so :func:`unavailable` says so while any is set and the simulation falls back
to the per-tick loop; so it does while an observer is registered.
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
    "NativeControlStep",
    "NativeStepUnavailable",
    "mujoco_library",
    "python_callbacks",
    "stepper_library",
    "unavailable",
]

_SRC = Path(__file__).with_name("_stepper.c")
_MSG_BYTES = 1200
_CALLBACKS = ("passive", "act_dyn", "act_gain", "act_bias", "control", "sensor", "time",
              "contactfilter")
_lock = threading.Lock()
_lib: ctypes.CDLL | None = None
_mj: ctypes.CDLL | None = None
_addresses: dict[str, int] = {}
_globals: list[ctypes.c_void_p] = []  # live views of libmujoco's mjcb_* (passive first)
_clean: list[tuple | None] = [None]  # the last mjcb_* values found free of Python callbacks


class NativeStepUnavailable(RuntimeError):
    """The native control step cannot run here (the message says why); the per-tick Python
    loop gives the same result."""


def mujoco_library() -> ctypes.CDLL:
    """The libmujoco the ``mujoco`` package loaded (never a second copy: ``RTLD_NOLOAD``).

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
    need = ("mj_step", "_mjPRIVATE_setTlsLogHandler", "_mjPRIVATE_getGlobalLogHandler",
            "mjcb_time", *(f"mjcb_{c}" for c in _CALLBACKS))
    for name in names:
        try:
            lib = ctypes.CDLL(name, mode=mode)  # RTLD_NOLOAD: only an already loaded one
        except OSError:
            continue
        if all(hasattr(lib, s) for s in need):
            _mj = lib
            return lib
    raise NativeStepUnavailable(
        f"the libmujoco that mujoco {mujoco.__version__} loaded was not found under {pkg} "
        "(or lacks mj_step, its log-handler accessors or the mjcb_* callbacks)")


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
            lib.stepper_init.argtypes = [ctypes.c_void_p] * 4
            lib.stepper_init.restype = ctypes.c_int
            addr = [ctypes.cast(getattr(mj, s), ctypes.c_void_p).value for s in
                    ("mj_step", "_mjPRIVATE_setTlsLogHandler", "_mjPRIVATE_getGlobalLogHandler")]
            addr.append(ctypes.addressof(ctypes.c_void_p.in_dll(mj, "mjcb_time")))
            if lib.stepper_init(*addr) != 1:
                raise NativeStepUnavailable("libmujoco's mj_step has no address")
            for fn in ("stepper_step", "stepper_check"):
                _addresses[fn] = ctypes.cast(getattr(lib, fn), ctypes.c_void_p).value
            _globals[:] = [ctypes.c_void_p.in_dll(mj, f"mjcb_{c}") for c in _CALLBACKS]
            _lib = lib
        return _lib


def python_callbacks() -> list[str]:
    """The MuJoCo callbacks now set to Python functions (``mjcb_control``, ...): the native
    step cannot call them, so it is not used while any is set."""
    out = []
    for name in _CALLBACKS:
        cb = getattr(mujoco, f"get_mjcb_{name}")()
        if cb is not None and not isinstance(cb, ctypes._CFuncPtr):
            out.append(f"mjcb_{name}")
    return out


def unavailable() -> str | None:
    """Why the native control step cannot run now (``None``: it can).

    It cannot if libmujoco or the shim cannot be loaded, if a Python MuJoCo callback is
    set, or if the ``mjcb_passive`` the bindings report is not the one in the libmujoco it
    steps with (a second copy of the library would step without the hydrodynamics). The
    callbacks are re-examined only when one of libmujoco's ``mjcb_*`` globals changed since
    they were last found clean (a Python callback is installed as the bindings' trampoline,
    an address no native callback has), so the check is cheap before every control step.
    """
    if not _globals:
        try:
            stepper_library()
        except (NativeStepUnavailable, NativeBuildError, OSError) as exc:
            return str(exc)
    values = tuple([g.value for g in _globals])
    if values == _clean[0]:
        return None
    bad = python_callbacks()
    if bad:
        return f"Python MuJoCo callbacks are set ({', '.join(bad)})"
    cb = mujoco.get_mjcb_passive()
    if cb is None:
        return "mjcb_passive is not set (no hydrodynamics installed)"
    theirs = ctypes.cast(cb, ctypes.c_void_p).value
    if values[0] != theirs:
        return ("the loaded libmujoco's mjcb_passive is not the callback the mujoco package "
                f"reports ({values[0]} vs {theirs}): a second copy of the library?")
    _clean[0] = values
    return None


_I8P = ir.IntType(8).as_pointer()
_I32 = ir.IntType(32)


def _as_pointer(builder, v):
    return builder.inttoptr(v, _I8P)


@intrinsic
def _stepper_step(typingctx, fn, m, d, k, msg, msg_len):  # pragma: no cover - compiled
    """``stepper_step(m, d, k, msg, msg_len)`` of ``_stepper.c`` at the run-time address
    ``fn`` (an argument, not a constant, so that the kernel can be cached); the pointers
    are integer addresses."""
    if not all(isinstance(t, types.Integer) for t in (fn, m, d, k, msg, msg_len)):
        return None
    sig = types.int32(fn, m, d, k, msg, msg_len)

    def codegen(context, builder, signature, args):
        f, pm, pd, nk, pmsg, nmsg = args
        fnty = ir.FunctionType(_I32, [_I8P, _I8P, _I32, _I8P, _I32])
        fp = builder.inttoptr(f, fnty.as_pointer())
        return builder.call(fp, [_as_pointer(builder, pm), _as_pointer(builder, pd),
                                 context.cast(builder, nk, signature.args[3], types.int32),
                                 _as_pointer(builder, pmsg),
                                 context.cast(builder, nmsg, signature.args[5], types.int32)])

    return sig, codegen


@intrinsic
def _stepper_check(typingctx, fn, m, d, max_speed):  # pragma: no cover - compiled
    """``stepper_check(m, d, max_speed)`` of ``_stepper.c`` at the run-time address ``fn``."""
    if not (all(isinstance(t, types.Integer) for t in (fn, m, d))
            and isinstance(max_speed, types.Float)):
        return None
    sig = types.int32(fn, m, d, max_speed)

    def codegen(context, builder, signature, args):
        f, pm, pd, v = args
        fnty = ir.FunctionType(_I32, [_I8P, _I8P, ir.DoubleType()])
        fp = builder.inttoptr(f, fnty.as_pointer())
        return builder.call(fp, [_as_pointer(builder, pm), _as_pointer(builder, pd),
                                 context.cast(builder, v, signature.args[3], types.float64)])

    return sig, codegen


# iprm: the integer parameters of the kernel, by position
_I_STEP, _I_CHECK, _I_MODEL, _I_DATA, _I_MSG, _I_MSG_LEN, _I_USV_BODY, _I_USV_DOF = range(8)
# fprm: the float parameters
(_F_SLEW, _F_DL, _F_DQ, _F_DT, _F_BAND, _F_USV_SPEED, _F_ARRIVAL, _F_SLOWDOWN, _F_K_POS,
 _F_K_NEG, _F_FWD_MAX, _F_REV_MAX, _F_KF, _F_NF, _F_KR, _F_NR, _F_IDLE, _F_HOTEL,
 _F_MAX_SPEED) = range(19)


#: The modules whose numba kernels the control-step kernel inlines (a test checks the list).
_DEPENDENCIES = (_autopilot_module, _thrusters_module)


def _dependency_key() -> str:
    h = hashlib.sha256()
    for mod in _DEPENDENCIES:
        h.update(Path(mod.__file__).read_bytes())
    return h.hexdigest()


def _make_kernel(dependency_key: str):
    @numba.njit(cache=True, nogil=True)
    def kernel(
        n_ticks, k, dt_tick, energy, iprm, fprm,
        xmat, xpos, qvel, ctrl, actuator_force,
        auv_body, auv_dof, auv_act, gains, pinv_t, inv_fwd, neg_inv_rev,
        usv_act, usv_pinv_t, usv_inv_fwd, usv_neg_inv_rev,
        hold, speed_ref, speed_cmd, heading_ref, depth_ref, hold_xy, integral, scale,
        auv_thrust, waypoint, has_waypoint, usv_gains, usv_integral, usv_scale, usv_thrust,
        usv_ctrl,
    ):  # pragma: no cover - compiled; checked against the per-tick loop
        """Every tick of one control step, then the state check. Returns -1 (the state
        passes check_state), -2 (it does not) or the tick at which MuJoCo raised an error
        (its message is at ``iprm[_I_MSG]``)."""
        _ = dependency_key  # in the closure: the cache index hashes it
        slew = fprm[_F_SLEW]
        dt = fprm[_F_DT]
        for tick in range(n_ticks):
            # Autopilot._slew: speed_cmd += clip(speed_ref - speed_cmd, -step, step)
            for i in range(speed_cmd.shape[0]):
                e = speed_ref[i] - speed_cmd[i]
                if e < -slew:
                    e = -slew
                elif e > slew:
                    e = slew
                speed_cmd[i] += e
            _auv_tick_kernel(xmat, xpos, qvel, auv_body, auv_dof, hold, speed_cmd, heading_ref,
                             depth_ref, hold_xy, gains, integral, scale, pinv_t, inv_fwd,
                             neg_inv_rev, fprm[_F_DL], fprm[_F_DQ], dt, fprm[_F_BAND],
                             auv_thrust)
            for a in range(auv_act.shape[0]):
                for j in range(auv_act.shape[1]):
                    ctrl[auv_act[a, j]] = auv_thrust[a, j]
            _usv_tick_kernel(xmat, xpos, qvel, iprm[_I_USV_BODY], iprm[_I_USV_DOF], waypoint,
                             has_waypoint, fprm[_F_USV_SPEED], fprm[_F_ARRIVAL],
                             fprm[_F_SLOWDOWN], usv_gains, usv_integral, usv_scale, usv_pinv_t,
                             usv_inv_fwd, usv_neg_inv_rev, dt, usv_thrust, fprm[_F_K_POS],
                             fprm[_F_K_NEG], usv_ctrl)
            for j in range(usv_act.shape[0]):
                ctrl[usv_act[j]] = usv_ctrl[j]
            if _stepper_step(iprm[_I_STEP], iprm[_I_MODEL], iprm[_I_DATA], k, iprm[_I_MSG],
                             iprm[_I_MSG_LEN]) != 0:
                return tick
            _accumulate_energy(actuator_force, auv_act, fprm[_F_FWD_MAX], fprm[_F_REV_MAX],
                               fprm[_F_KF], fprm[_F_NF], fprm[_F_KR], fprm[_F_NR],
                               fprm[_F_IDLE], fprm[_F_HOTEL], dt_tick, energy)
        if _stepper_check(iprm[_I_CHECK], iprm[_I_MODEL], iprm[_I_DATA],
                          fprm[_F_MAX_SPEED]) != 0:
            return -2
        return -1

    return kernel


_kernel = _make_kernel(_dependency_key())


class NativeControlStep:
    """The native control step of one model, data, autopilot and power model.

    What does not change between steps (addresses, ids, gains, allocation matrices, limits,
    the MjData arrays, which are views of its memory) is gathered once here; the autopilot's
    state and commands, which :meth:`Autopilot.reset` and mode switches rebind, are read at
    every :meth:`run`.

    Args:
        model, data: the MuJoCo model and its data.
        autopilot: the vehicles' autopilots.
        power: the energy meter's power model.
        max_speed_m_s: the speed bound of :func:`usvauv_mj.sim.check_state`.

    Raises:
        NativeStepUnavailable: libmujoco is not found.
        usvauv_mj.hydro.native.NativeBuildError: the shim cannot be compiled.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, autopilot: Autopilot,
                 power: AuvPowerConfig, max_speed_m_s: float) -> None:
        stepper_library()
        self.model, self.data, self.autopilot, self.power = model, data, autopilot, power
        ap, cfg, t = autopilot, autopilot.config, power.thruster
        dt = cfg.dt_s
        self._msg = np.zeros(_MSG_BYTES, dtype=np.uint8)
        self._iprm = np.array(
            [_addresses["stepper_step"], _addresses["stepper_check"], model._address,
             data._address, self._msg.ctypes.data, _MSG_BYTES, ap.usv_body, ap.usv_dof],
            dtype=np.int64)
        # the same Python floats the per-tick loop hands the kernels (exact in float64)
        self._fprm = np.array(
            [cfg.speed_slew_m_s2 * dt, ap._dl, ap._dq, dt, HEADING_INTEGRATOR_BAND_RAD,
             cfg.usv_max_speed_m_s, cfg.usv_arrival_radius_m, cfg.usv_slowdown_m,
             USV_PROP_K_N_S2[0], USV_PROP_K_N_S2[1], t.max_forward_thrust_n,
             t.max_reverse_thrust_n, t.power_coeff_forward, t.power_exponent_forward,
             t.power_coeff_reverse, t.power_exponent_reverse, t.idle_power_w,
             power.hotel_load_w, max_speed_m_s], dtype=np.float64)
        self._fixed = (
            self._iprm, self._fprm,
            data.xmat, data.xpos, data.qvel, data.ctrl, data.actuator_force,
            ap.auv_body, ap.auv_dof, ap.auv_act, ap._packed_gains, ap._pinv_t, ap._inv_fwd,
            ap._neg_inv_rev, ap.usv_act, ap._usv_pinv_t, ap._usv_inv_fwd, ap._usv_neg_inv_rev,
        )

    def bound_to(self, model, data, autopilot, power) -> bool:
        """True if this step was built for exactly these objects."""
        return (self.model is model and self.data is data and self.autopilot is autopilot
                and self.power is power)

    def run(self, n_ticks: int, k: int, dt_tick_s: float, energy_j: np.ndarray) -> bool:
        """Runs ``n_ticks`` autopilot ticks of ``k`` physics steps each, then the state check.

        Per tick, as :meth:`Simulation.step_control
        <usvauv_mj.sim.Simulation.step_control>`'s Python loop does:
        ``autopilot.tick(data)``, ``mujoco.mj_step(model, data, k)``,
        ``accumulate_auv_energy_j(data.actuator_force, autopilot.auv_act, power, dt_tick_s,
        energy_j)``; the same bits come out. The caller checks :func:`unavailable` first.

        Args:
            n_ticks: ticks to run (>= 0).
            k: physics steps per tick (>= 1).
            dt_tick_s: the interval the meter integrates each tick over (s).
            energy_j: (n_auvs,) accumulated energy (J), updated in place.

        Returns:
            Whether the final state passes :func:`usvauv_mj.sim.check_state` (call it for
            the message when not).

        Raises:
            mujoco.FatalError: MuJoCo raised an error in a step (the steps before it stand).
        """
        ap = self.autopilot
        wp = ap.usv_waypoint
        code = _kernel(
            n_ticks, k, dt_tick_s, energy_j, *self._fixed,
            ap.hold_mode, ap.speed_ref, ap.speed_cmd, ap.heading_ref, ap.depth_ref, ap.hold_xy,
            ap.state.integral, ap.scale, ap.auv_thrust, ap._no_waypoint if wp is None else wp,
            wp is not None, ap._usv_gains, ap._usv_integral, ap.usv_scale, ap.usv_thrust,
            ap._usv_ctrl,
        )
        if code >= 0:
            text = bytes(self._msg).split(b"\0", 1)[0].decode("utf-8", "replace")
            raise mujoco.FatalError(f"{text} (in the physics of autopilot tick {code})")
        return code == -1

"""Native actuator dynamics: the T200's measured thrust response and the Otter's n|n| thrust.

MuJoCo's own actuator filter is first order; the T200's measured response (von Benzon et al.
2022, J. Mar. Sci. Eng. 10(12):1898, eq. 19) is third order, and the Otter's propellers
produce k n|n| from a lagged shaft speed (Fossen, PythonVehicleSimulator ``otter.py``). Both
run natively inside MuJoCo's step, as ``mjcb_act_dyn`` / ``mjcb_act_gain`` from
``_actuators.c`` (no Python per physics step):

* **T200**: ``dyntype="user"``, ``actdim="3"``; the zero-order-hold discretisation of
  K(s) = (6136 s + 108700) / (s^3 + 89 s^2 + 9258 s + 108700) at the model's timestep sits in
  ``actuator_dynprm`` (:func:`t200_dynprm`), so the discrete step is exact for the
  piecewise-constant ctrl MuJoCo holds over a step.
* **Otter propeller**: ``dyntype="filterexact"`` on the shaft speed (T_n = 0.1 s, MuJoCo's
  exact first-order filter), ``gaintype="user"`` with ``gainprm = [k_pos, k_neg, ..., tag]``.

Why callbacks with the numbers in the model, not a per-model registry: the callbacks are pure
functions of (m, d), so any model that carries the tag works in any process, two models never
see each other's numbers, and a model without the tag falls through to whatever callback was
installed before. :class:`NativeActuators` configures a model (rewrites the T200
coefficients for its timestep) and keeps the callbacks installed while any instance lives;
the last one to close restores the previous callbacks.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
import weakref
from pathlib import Path

import mujoco
import numpy as np
from scipy.signal import cont2discrete

from usvauv_mj.callbacks import SharedInstall
from usvauv_mj.hydro.native import compile_library

__all__ = [
    "T200_TF_NUM",
    "T200_TF_DEN",
    "ACTUATOR_TAG",
    "NativeActuators",
    "actuator_library",
    "callbacks_installed",
    "configure_model",
    "t200_dynprm",
    "t200_zoh",
]

#: Numerator of eq. 19 of von Benzon et al. 2022 (JMSE 10:1898), highest power first.
T200_TF_NUM = (6136.0, 108700.0)
#: Denominator of eq. 19 (same source); K(0) = 1.
T200_TF_DEN = (1.0, 89.0, 9258.0, 108700.0)
#: The marker in the last parameter slot of the actuators ``_actuators.c`` owns.
ACTUATOR_TAG = 19022.0

_SRC = Path(__file__).with_name("_actuators.c")
_ACT = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int)
_lock = threading.Lock()
_lib: ctypes.CDLL | None = None


def actuator_library() -> ctypes.CDLL:
    """Compiles (once, cached by content hash) and loads ``_actuators.c``."""
    global _lib
    with _lock:
        if _lib is None:
            lib = ctypes.CDLL(str(compile_library(_SRC, "libusvauv_actuators")))
            lib.actuators_set_previous.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
            lib.actuators_tag.restype = ctypes.c_double
            if lib.actuators_tag() != ACTUATOR_TAG:
                raise RuntimeError("_actuators.c and actuator_dynamics.py disagree on the tag")
            _lib = lib
        return _lib


def t200_zoh(dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of eq. 19 at step ``dt_s``.

    Returns:
        ``(b, a)``: H(z) = (b[0] z^2 + b[1] z + b[2]) / (z^3 + a[0] z^2 + a[1] z + a[2]).

    Raises:
        ValueError: ``dt_s`` is not a positive finite number.
    """
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s = {dt_s!r}; expected a positive time step (s)")
    num, den, _ = cont2discrete((T200_TF_NUM, T200_TF_DEN), float(dt_s), method="zoh")
    num = np.atleast_2d(num)[0]
    # cont2discrete returns a numerator of degree 3 with a (numerically) zero leading term.
    return np.asarray(num[-3:], dtype=float), np.asarray(den[1:], dtype=float)


def t200_dynprm(dt_s: float) -> np.ndarray:
    """The 10 ``dynprm`` values of a T200 actuator for timestep ``dt_s`` (see ``_actuators.c``)."""
    b, a = t200_zoh(dt_s)
    out = np.zeros(10)
    out[0:3], out[3:6], out[6], out[9] = b, a, dt_s, ACTUATOR_TAG
    return out


def configure_model(model: mujoco.MjModel) -> int:
    """Rewrites every tagged T200 actuator's coefficients for ``model.opt.timestep``.

    Returns:
        The number of T200 actuators configured.
    """
    n = 0
    for i in range(model.nu):
        if model.actuator_dynprm[i, 9] == ACTUATOR_TAG and model.actuator_actnum[i] == 3:
            model.actuator_dynprm[i] = t200_dynprm(float(model.opt.timestep))
            n += 1
    return n


def _is_native(fn) -> bool:
    return isinstance(fn, ctypes._CFuncPtr)


@contextlib.contextmanager
def callbacks_installed():
    """Installs the native ``mjcb_act_dyn`` and ``mjcb_act_gain``; restores the previous ones.

    Actuators without the tag go to the previous callbacks when those are native.

    Raises:
        RuntimeError: a Python-level act_dyn/act_gain callback is installed (it cannot be
            chained natively, and dropping it silently would break its model).
    """
    lib = actuator_library()
    dyn = ctypes.cast(lib.actuators_dyn, _ACT)
    gain = ctypes.cast(lib.actuators_gain, _ACT)
    prev_dyn, prev_gain = mujoco.get_mjcb_act_dyn(), mujoco.get_mjcb_act_gain()
    for name, prev in (("mjcb_act_dyn", prev_dyn), ("mjcb_act_gain", prev_gain)):
        if prev is not None and not _is_native(prev):
            raise RuntimeError(
                f"{name} already holds a Python callback ({prev!r}); the native actuator "
                "dynamics cannot chain it"
            )
    lib.actuators_set_previous(
        ctypes.cast(prev_dyn, ctypes.c_void_p) if prev_dyn is not None else None,
        ctypes.cast(prev_gain, ctypes.c_void_p) if prev_gain is not None else None,
    )
    mujoco.set_mjcb_act_dyn(dyn)
    mujoco.set_mjcb_act_gain(gain)
    try:
        yield
    finally:
        mujoco.set_mjcb_act_dyn(prev_dyn)
        mujoco.set_mjcb_act_gain(prev_gain)
        lib.actuators_set_previous(None, None)


_INSTALL = SharedInstall(callbacks_installed, mujoco.get_mjcb_act_dyn)
"""Reference-counted installation shared by all live :class:`NativeActuators`."""


class NativeActuators:
    """Keeps the native actuator callbacks installed for one model and configures it.

    Args:
        model: the compiled model; its T200 coefficients are rewritten for its timestep.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.n_t200 = configure_model(model)
        _INSTALL.acquire()
        self._finalizer = weakref.finalize(self, _INSTALL.release)

    def close(self) -> None:
        """Releases the callbacks (restored when the last instance closes)."""
        self._finalizer()

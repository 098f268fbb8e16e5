"""First-run build of the native kernels (the C libraries and the numba kernels).

The C hydrodynamics, actuator-dynamics and stepping libraries are compiled into
``~/.cache/usvauv_mj`` and the numba kernels into their ``__pycache__`` (``cache=True``) the
first time they run: seconds to tens of seconds, depending on the machine and its load.
:func:`ensure_built` does that up front, says so on ``stream`` once, and reports how long it
took, so that a command's progress bar does not start with a "step" of that length. A marker
in the cache folder, keyed by the versions and the kernels' sources, records that it was done.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from pathlib import Path

__all__ = ["ensure_built", "build_marker"]

# the modules that hold numba kernels (numba's own cache is keyed by each file's stamp)
_NUMBA_MODULES = (
    "control/autopilot.py",
    "control/native_step.py",
    "control/thrusters.py",
    "hydro/fdm.py",
    "hydro/ocean.py",
    "hydro/vortex.py",
    "hydro/water.py",
    "planning/de.py",
    "sensing/ping.py",
    "suite/global_state.py",
    "suite/observations.py",
    "suite/step_kernel.py",
)


def _c_libraries() -> list[Path]:
    """Where the compiled C libraries (hydrodynamics, actuator dynamics, the native control
    step's physics shim, the Poisson draws) are cached."""
    from usvauv_mj.control.actuator_dynamics import _SRC as actuators_src
    from usvauv_mj.control.native_step import _SRC as stepper_src
    from usvauv_mj.hydro.native import kernel_path, library_path
    from usvauv_mj.suite.poisson import poisson_library_path

    libs = [kernel_path(), library_path(actuators_src, "libusvauv_actuators"),
            library_path(stepper_src, "libusvauv_stepper")]
    poisson = poisson_library_path()  # None where NumPy ships no static library to link
    return libs if poisson is None else [*libs, poisson]


def build_marker() -> Path:
    """The marker file for this combination of versions and kernel sources."""
    import mujoco
    import numba

    import usvauv_mj
    from usvauv_mj.hydro.native import _cache_dir

    package = Path(usvauv_mj.__file__).resolve().parent
    h = hashlib.sha256()
    for part in (usvauv_mj.__version__, mujoco.__version__, numba.__version__, sys.version,
                 *(p.name for p in _c_libraries()), str(package)):
        h.update(part.encode())
    for rel in _NUMBA_MODULES:
        p = package / rel
        if p.exists():
            st = p.stat()
            h.update(f"{rel}:{st.st_mtime_ns}:{st.st_size}".encode())
    return _cache_dir() / f"built-{h.hexdigest()[:16]}"


def _build() -> None:
    """Runs every kernel once: the C kernel and the numba kernels compile and are cached."""
    import numpy as np

    from usvauv_mj import suite
    from usvauv_mj.control.actuator_dynamics import actuator_library
    from usvauv_mj.control.native_step import stepper_library
    from usvauv_mj.hydro.native import kernel_library
    from usvauv_mj.hydro.water import water_at
    from usvauv_mj.planning.planner import FimPlanner
    from usvauv_mj.sensing import AuvEkf, AuvNavSensors, Usbl, UsvNavSensors
    from usvauv_mj.sensing.ping import UsblPing
    from usvauv_mj.suite.poisson import poisson_library

    kernel_library()
    actuator_library()
    stepper_library()
    poisson_library()
    # the planner's DE kernel, with the argument types of every later solve
    FimPlanner().optimise(np.array([100.0, 100.0, 0.0]), np.array([[50.0, 50.0, -30.0]]), 0)
    # the USBL/EKF ping, with and without the filter (one compiled signature)
    usbl = Usbl()
    ping = UsblPing(usbl, UsvNavSensors(), AuvNavSensors(), 1, 1.0)
    rnd, auv = np.random.RandomState(0), np.array([[250.0, 250.0, -50.0]])
    for ekf in (AuvEkf(usbl, 1), None):
        r = ping.ping(np.array([250.0, 260.0, 0.0]), np.zeros(3), auv, None, np.zeros(1), rnd,
                      ekf, True)
        ping.ping(np.array([250.0, 260.0, 0.0]), np.zeros(3), auv, np.zeros((1, 3)),
                  np.zeros(1), rnd, ekf, False, r.estimate, r.gps)

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=1, sea="extreme", usv_planner="fixed_center", random=np.random.RandomState(0),
        episode_steps=2))
    try:
        env.reset()
        env.step(np.zeros((1, 2)))
        env.task.global_state(env.physics)  # the global state's compiled pass
        sim = getattr(env.physics, "simulation", None)
        snap = getattr(sim, "snapshot", None)
        if snap is not None:
            water_at(snap, np.zeros((1, 3)), float(env.physics.data.time))
    finally:
        env.physics.hydro.close()


def ensure_built(stream=None, prog: str = "usvauv-mj") -> float | None:
    """Builds the native kernels if this installation has not yet, saying so on ``stream``.

    Args:
        stream: where the two lines go (default stderr).
        prog: the name the lines start with.

    Returns:
        The seconds the build took, or ``None`` if it had been done already.

    Raises:
        usvauv_mj.hydro.native.NativeBuildError: no C compiler (the message says which to
            install) or the kernel does not compile.
    """
    stream = sys.stderr if stream is None else stream
    from usvauv_mj.hydro.native import find_compiler

    marker = build_marker()
    if marker.exists():
        return None
    if not all(p.exists() for p in _c_libraries()):
        find_compiler()  # no compiler: its message alone, before any note
    print(f"{prog}: first run: compiling the native kernels (C hydrodynamics and thruster "
          "dynamics, numba autopilot, control-step, sea, energy, USBL/EKF, task and planner "
          "kernels); they are cached for later runs ...",
          file=stream, flush=True)
    t0 = time.perf_counter()
    _build()
    seconds = time.perf_counter() - t0
    print(f"{prog}: native kernels compiled in {seconds:.1f} s", file=stream, flush=True)
    try:
        marker.parent.mkdir(parents=True, exist_ok=True)
        tmp = marker.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(f"compiled in {seconds:.1f} s\n")
        os.replace(tmp, marker)
    except OSError:  # a read-only cache: the kernels still work, the note comes again
        pass
    return seconds

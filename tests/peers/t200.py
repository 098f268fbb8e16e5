"""Independent transcription of the T200 thrust response of von Benzon et al. 2022.

Source: F. von Benzon, F. F. Sorensen, E. Uth, J. Ouerghi, T. Thomsen and J. Bjerrum (2022),
"An open-source benchmark simulator: control of a BlueROV2 underwater robot", J. Mar. Sci.
Eng. 10(12):1898, eq. 19; the same transfer function is in the repository ViktorNfa/
bluerov2_dynamics, ``fossen/thrust_dynamics.m`` and ``fossen/BlueROV2.py`` (``ThrusterLag``;
both last changed in commit 50e73cc1, 2026-01-26):

    K(s) = (6136 s + 108700) / (s^3 + 89 s^2 + 9258 s + 108700).

Here it is the continuous ODE y''' + 89 y'' + 9258 y' + 108700 y = 6136 u' + 108700 u in
controllable canonical form, integrated with RK4 at a step far below its fastest time
constant, independent of the project's zero-order-hold discretisation.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["step_response", "t200_step_metrics", "crossing_time", "mujoco_step_response"]

NUM = (6136.0, 108700.0)
DEN = (89.0, 9258.0, 108700.0)


def step_response(duration_s: float, dt_s: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Unit-step response of K(s): (t, y)."""
    a2, a1, a0 = DEN
    b1, b0 = NUM
    A = np.array([[0, 1, 0], [0, 0, 1], [-a0, -a1, -a2]], dtype=float)
    Bv = np.array([0.0, 0.0, 1.0])
    C = np.array([b0, b1, 0.0])
    x = np.zeros(3)
    n = int(round(duration_s / dt_s))
    ys = np.empty(n + 1)
    ys[0] = 0.0

    def f(x):
        return A @ x + Bv

    for k in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * dt_s * k1)
        k3 = f(x + 0.5 * dt_s * k2)
        k4 = f(x + dt_s * k3)
        x = x + dt_s / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ys[k + 1] = C @ x
    return np.arange(n + 1) * dt_s, ys


def crossing_time(t, y, level: float) -> float:
    """First time y reaches ``level`` (linear interpolation between samples)."""
    k = int(np.argmax(y >= level))
    return float(t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


def mujoco_step_response(thrust_n: float, duration_s: float, dt_s: float):
    """The produced thrust of one BlueROV2 T200 actuator in MuJoCo after a step command."""
    from usvauv_mj.control.actuator_dynamics import NativeActuators
    from usvauv_mj.scene import models_dir

    m = mujoco.MjModel.from_xml_path(str(models_dir() / "bluerov2" / "bluerov2.xml"))
    m.opt.timestep = dt_s
    m.opt.gravity[:] = 0
    acts = NativeActuators(m)
    try:
        d = mujoco.MjData(m)
        d.ctrl[0] = thrust_n
        n = int(round(duration_s / dt_s))
        ys = np.empty(n + 1)
        for k in range(n + 1):
            mujoco.mj_forward(m, d)
            ys[k] = d.actuator_force[0]
            mujoco.mj_step(m, d)
        return np.arange(n + 1) * dt_s, ys
    finally:
        acts.close()


def t200_step_metrics(dt_s: float = 0.001) -> dict:
    """{"t63": (ours, peer), "t96": (ours, peer)} for a 30 N step."""
    tp, yp = step_response(0.2)
    to, yo = mujoco_step_response(30.0, 0.2, dt_s)
    yo = yo / 30.0
    return {name: (crossing_time(to, yo, lvl), crossing_time(tp, yp, lvl))
            for name, lvl in (("t63", 0.632), ("t96", 0.96))}

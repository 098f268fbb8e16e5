"""Our MuJoCo USV against the NumPy transcription of Fossen's Otter, on the same inputs.

Every quantity is measured by one procedure applied to both models' time series (no
quantity is read off a parameter, except Otter's draft, which its model never moves from).
``python -m tests.peers.usv_compare`` prints the table of docs/vehicles.md; its output is
committed as ``docs/peer_comparison.md``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from tests.peers.otter import Otter
from tests.peers.t200 import t200_step_metrics
from usvauv_mj.control.allocation import USV_THRUSTERS, usv_shaft_speed
from usvauv_mj.scene import models_dir
from usvauv_mj.sim import Simulation

__all__ = ["OursUsv", "PeerUsv", "compare", "format_table", "heave_pitch_modes"]

T_MAX_N = float(USV_THRUSTERS.max_forward_n[0])  # one propeller, full forward thrust


class OursUsv:
    """The project's USV (models/usv, native hydro and actuators), stand-alone in still water."""

    name = "project"

    def __init__(self, dt_s: float = 0.01) -> None:
        model = mujoco.MjModel.from_xml_path(str(models_dir() / "usv" / "scene.xml"))
        model.opt.timestep = dt_s
        self.sim = Simulation(model=model)
        self.bid = self.sim.hydro.body_ids["usv"]

    def run(self, n_cmd, duration_s, qpos=None, qvel=None, ctrl0=None):
        """Constant shaft-speed commands (port, starboard; rad/s) from rest or a given state.

        Returns:
            (t, surge speed, sway speed, yaw rate (FLU, + to port), heave z (m, up),
            pitch (rad, + bow down), heading (rad)) sampled every physics step.
        """
        sim, m, d = self.sim, self.sim.model, self.sim.data
        sim.reset()
        if qpos is not None:
            d.qpos[:7] = qpos
        if qvel is not None:
            d.qvel[:6] = qvel
        if ctrl0 is not None:
            d.act[:2] = ctrl0
        mujoco.mj_forward(m, d)
        d.ctrl[:2] = n_cmd
        steps = int(round(duration_s / m.opt.timestep))
        out = np.zeros((steps + 1, 7))
        for k in range(steps + 1):
            R = d.xmat[self.bid].reshape(3, 3)
            v = R.T @ d.qvel[:3]
            out[k] = (d.time, v[0], v[1], d.qvel[5], d.xpos[self.bid, 2],
                      np.arcsin(np.clip(-R[2, 0], -1, 1)), np.arctan2(R[1, 0], R[0, 0]))
            if k < steps:
                mujoco.mj_step(m, d)
        return out.T

    def shaft(self, thrust_n):
        return usv_shaft_speed(thrust_n)

    def straight(self, frac, duration_s):
        n = self.shaft(frac * T_MAX_N)
        return self.run([n, n], duration_s)

    def turn(self, frac_port, frac_stbd, duration_s, yaw_rate0=0.0):
        n = self.shaft(np.array([frac_port, frac_stbd]) * T_MAX_N)
        return self.run(n, duration_s, qvel=[0, 0, 0, 0, 0, yaw_rate0])

    def disturbed(self, frac, u0, yaw_rate0, duration_s):
        n = self.shaft(frac * T_MAX_N)
        return self.run([n, n], duration_s, qvel=[u0, 0, 0, 0, 0, yaw_rate0], ctrl0=[n, n])

    def free_decay(self, heave_m, pitch_rad, duration_s):
        """Released from the CO ``heave_m`` below rest, bow ``pitch_rad`` down, engines off."""
        q = np.array([0.0, 0.0, -heave_m, np.cos(pitch_rad / 2), 0, np.sin(pitch_rad / 2), 0])
        return self.run([0.0, 0.0], duration_s, qpos=q)

    def draft_m(self) -> float:
        """Depth of the keel below the still surface after 30 s at rest."""
        sim = self.sim
        sim.reset()
        sim.advance(30.0)
        keel = min(c[2] for c in sim.hydro.vehicles["usv"].columns_body_m)
        return float(-(sim.data.xpos[self.bid, 2] + keel))

    def stiffness(self):
        """(G33, G44, G55) at the CO: central differences of the restoring generalised force
        (hydro buoyancy + gravity) at rest, velocity zero."""
        sim, m, d = self.sim, self.sim.model, self.sim.data
        out = []
        for dof, h in ((2, 1e-4), (3, 1e-4), (4, 1e-4)):
            f = []
            for s in (-1, 1):
                sim.reset()
                d.qvel[:] = 0
                if dof == 2:
                    d.qpos[2] += s * h
                else:
                    ax = np.zeros(3)
                    ax[dof - 3] = 1
                    quat = np.zeros(4)
                    mujoco.mju_axisAngle2Quat(quat, ax, s * h)
                    d.qpos[3:7] = quat
                mujoco.mj_forward(m, d)
                f.append(d.qfrc_passive[dof] - d.qfrc_bias[dof])
            out.append(-(f[1] - f[0]) / (2 * h))
        return tuple(out)


class PeerUsv:
    """The Otter transcription behind the same interface (outputs converted to FLU)."""

    name = "Otter"

    def __init__(self, dt_s: float = 0.01) -> None:
        self.o = Otter()
        self.dt = dt_s

    def run(self, n_cmd, duration_s, eta0=None, nu0=None, n0=None):
        t, eta, nu = self.o.simulate(n_cmd, duration_s, self.dt, eta0, nu0, n0)
        # NED/FRD -> world z up / FLU: v, r, heave and pitch change sign
        return t, nu[:, 0], -nu[:, 1], -nu[:, 5], -eta[:, 2], -eta[:, 4], -eta[:, 5]

    def shaft(self, thrust_n):
        return self.o.shaft_speed(thrust_n)

    def straight(self, frac, duration_s):
        n = self.shaft(frac * T_MAX_N)
        return self.run([n, n], duration_s)

    def turn(self, frac_port, frac_stbd, duration_s, yaw_rate0=0.0):
        n = self.shaft(np.array([frac_port, frac_stbd]) * T_MAX_N)
        return self.run(n, duration_s, nu0=[0, 0, 0, 0, 0, -yaw_rate0])

    def disturbed(self, frac, u0, yaw_rate0, duration_s):
        n = self.shaft(frac * T_MAX_N)
        return self.run([n, n], duration_s, nu0=[u0, 0, 0, 0, 0, -yaw_rate0], n0=[n, n])

    def free_decay(self, heave_m, pitch_rad, duration_s):
        # heave down = +z (NED); bow down = -theta (NED: theta > 0 is bow up)
        return self.run([0.0, 0.0], duration_s, eta0=[0, 0, heave_m, 0, -pitch_rad, 0])

    def draft_m(self) -> float:
        return float(self.o.T)

    def stiffness(self):
        # restoring at the CO; pitch about the CO includes the LCF^2 G33 term of H^T G H
        return float(self.o.G[2, 2]), float(self.o.G[3, 3]), float(self.o.G[4, 4])


def t63(t, u):
    """First time u reaches 63.2 % of its final value (linear interpolation)."""
    target = 0.632 * u[-1]
    k = int(np.argmax(u >= target))
    return float(t[k - 1] + (target - u[k - 1]) * (t[k] - t[k - 1]) / (u[k] - u[k - 1]))


def heave_pitch_modes(t, z, theta):
    """Natural periods (s) and damping ratios of the coupled heave-pitch free decay.

    A linear 2-DOF oscillator sampled at dt obeys x_{k+1} = A1 x_k + A2 x_{k-1} exactly
    (x = (z, theta)); A1, A2 are fitted by least squares and the eigenvalues mu of the
    companion matrix give the continuous poles lambda = log(mu) / dt, so omega_n = |lambda|,
    zeta = -Re(lambda) / |lambda|. Returns ((T_1, zeta_1), (T_2, zeta_2)), fastest first.
    """
    dt = t[1] - t[0]
    x = np.stack([z - z[-1], theta - theta[-1]], axis=1)
    X = np.hstack([x[1:-1], x[:-2]])
    Y = x[2:]
    coef, *_ = np.linalg.lstsq(X, Y, rcond=None)
    A1, A2 = coef[:2].T, coef[2:].T
    comp = np.block([[A1, A2], [np.eye(2), np.zeros((2, 2))]])
    lam = np.log(np.linalg.eigvals(comp).astype(complex)) / dt
    lam = lam[lam.imag > 0]
    wn = np.abs(lam)
    order = np.argsort(-wn)
    return tuple((float(2 * np.pi / wn[i]), float(-lam[i].real / wn[i])) for i in order)


def measure(v) -> dict:
    """Every row of the comparison for one model."""
    out = {}
    for frac in (0.25, 0.5, 1.0):
        # 20 s: both models are directionally unstable at speed (the next rows), so a
        # round-off asymmetry would grow into a circle over a longer straight run
        t, u, vv, *_ = v.straight(frac, 20.0)
        U = np.hypot(u, vv)
        out[f"speed_{int(frac * 100)}"] = float(U[-200:].mean())
        if frac == 1.0:
            out["t63"] = t63(t, U)
    t, u, vv, r, *_ = v.turn(0.75, 0.25, 150.0)
    U, rr = np.hypot(u, vv)[-2000:].mean(), r[-2000:].mean()
    out["turn_rate"] = float(abs(rr))
    out["turn_radius"] = float(U / abs(rr))
    t, u, vv, r, *_ = v.disturbed(1.0, 3.0, 0.05, 200.0)
    U, rr = np.hypot(u, vv)[-2000:].mean(), r[-2000:].mean()
    out["stability_rate"] = float(abs(rr))
    out["stability_radius"] = float(U / abs(rr)) if abs(rr) > 1e-6 else float("inf")
    t, *_, z, theta, _ = v.free_decay(0.01, 0.005, 8.0)
    (T1, z1), (T2, z2) = heave_pitch_modes(t, z, theta)
    out.update(mode1_period=T1, mode1_zeta=z1, mode2_period=T2, mode2_zeta=z2)
    out["draft"] = v.draft_m()
    out["G33"], out["G44"], out["G55"] = v.stiffness()
    return out


ROWS = (
    ("speed_25", "surge speed, 25 % thrust (m/s)", 0.10),
    ("speed_50", "surge speed, 50 % thrust (m/s)", 0.10),
    ("speed_100", "surge speed, 100 % thrust (m/s)", 0.10),
    ("t63", "time to 63 % of full speed (s)", 0.10),
    ("turn_rate", "turn rate, 75 % / 25 % thrust (rad/s)", 0.10),
    ("turn_radius", "turn radius, 75 % / 25 % thrust (m)", 0.20),
    ("stability_rate", "yaw rate 200 s after a 0.05 rad/s kick, full thrust (rad/s)", 0.10),
    ("stability_radius", "circle it settles into (m)", 0.20),
    ("mode1_period", "heave-pitch mode 1: period (s)", 0.10),
    ("mode1_zeta", "heave-pitch mode 1: damping ratio", 0.10),
    ("mode2_period", "heave-pitch mode 2: period (s)", 0.10),
    ("mode2_zeta", "heave-pitch mode 2: damping ratio", 0.10),
    ("draft", "draft at rest (m)", 0.10),
    ("G33", "G33 (N/m)", 0.10),
    ("G44", "G44 (N m/rad)", 0.10),
    ("G55", "G55 at the CO (N m/rad)", 0.10),
)


def compare(dt_s: float = 0.01) -> dict:
    """{key: (ours, otter)} for every row of :data:`ROWS`."""
    ours, peer = measure(OursUsv(dt_s)), measure(PeerUsv(dt_s))
    return {k: (ours[k], peer[k]) for k, *_ in ROWS}


def format_table(rows: dict, t200: dict | None = None) -> str:
    lines = ["| quantity | project | peer | difference | target |", "|---|---|---|---|---|"]
    for key, label, tol in ROWS:
        a, b = rows[key]
        lines.append(f"| {label} | {a:.4g} | {b:.4g} | {100 * (a - b) / b:+.1f} % | "
                     f"±{100 * tol:.0f} % |")
    if t200 is not None:
        for key, label in (("t63", "T200 thrust: time to 63 % (s)"),
                           ("t96", "T200 thrust: time to 96 % (s)")):
            a, b = t200[key]
            lines.append(f"| {label} | {a:.4g} | {b:.4g} | {100 * (a - b) / b:+.1f} % | ±5 % |")
    return "\n".join(lines)


if __name__ == "__main__":
    rows = compare()
    print("USV: project (MuJoCo, dt = 0.01 s) vs Fossen's Otter (otter.py @61a8f41, RK4, "
          "dt = 0.01 s), no payload, still water")
    print("T200: project (MuJoCo, dt = 0.001 s) vs eq. 19 of von Benzon et al. 2022 (RK4, "
          "dt = 1e-5 s)")
    print()
    print(format_table(rows, t200_step_metrics()))

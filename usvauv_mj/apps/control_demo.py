"""Step responses of the autopilots on the MuJoCo model, and their picture."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usvauv_mj.safeio import check_output_file, finite_number, save_figure

__all__ = ["MAX_DURATION_S", "step_responses", "step_metrics", "usv_step_responses",
           "plot_control_demo"]

MAX_DURATION_S = 3600.0
"""Longest demo (s of simulated time): ~1 min of computing here and ~3 MB of records; the
step responses settle within 30 s. (The simulation is imported where it runs, so that the
command line reads this bound without loading it.)"""


def step_responses(duration_s: float = 40.0) -> dict[str, np.ndarray]:
    """Runs, in still water, three AUVs through a speed step (0 -> 0.6 m/s), a heading step
    (0 -> 90 deg at 0.3 m/s) and a depth step (-30 -> -35 m), recording every tick.

    Returns:
        dict with ``t_s`` (T,), ``speed_m_s``, ``heading_rad``, ``depth_m`` (T,) of the
        respective vehicle, their references, and ``thrust_n`` (T, 3, 8).

    Raises:
        ValueError: ``duration_s`` not in (0, :data:`MAX_DURATION_S`] s.
    """
    duration_s = finite_number("duration_s", duration_s, 0.0, MAX_DURATION_S, lo_open=True,
                               unit="s")
    from usvauv_mj.control.autopilot import Autopilot
    from usvauv_mj.scene import SceneConfig
    from usvauv_mj.sim import Simulation

    sim = Simulation(SceneConfig(n_auvs=3, auv_positions_m=(
        (40.0, 60.0, -30.0), (100.0, 60.0, -30.0), (160.0, 60.0, -30.0))))
    sim.reset()
    sim.refresh_ocean(1.0)
    ap = Autopilot(sim.model, 3)
    refs = {"speed": 0.6, "heading": np.pi / 2, "depth": -35.0}
    ap.track([refs["speed"], 0.3, 0.0], [0.0, refs["heading"], 0.0], [-30.0, -30.0, -35.0])
    n = int(duration_s * ap.config.rate_hz)
    out = {k: np.empty(n) for k in ("t_s", "speed_m_s", "heading_rad", "depth_m")}
    out["thrust_n"] = np.empty((n, 3, 8))
    for i in range(n):
        sim.advance(ap.config.dt_s, controller=ap, refresh_ocean=False)
        R = sim.data.xmat[ap.auv_body].reshape(-1, 3, 3)
        v = sim.data.qvel[ap.auv_dof[0] : ap.auv_dof[0] + 3]
        out["t_s"][i] = sim.data.time
        out["speed_m_s"][i] = (R[0].T @ v)[0]
        out["heading_rad"][i] = np.arctan2(R[1, 1, 0], R[1, 0, 0])
        out["depth_m"][i] = sim.data.xpos[ap.auv_body[2], 2]
        out["thrust_n"][i] = ap.auv_thrust
    sim.close()
    out.update({f"{k}_ref": np.asarray(v) for k, v in refs.items()})
    return out


def _overshoot_and_settling(t, y, y0, ref, band=0.02):
    """Overshoot (% of the step) and the 2 % settling time (s) of a step from y0 to ref."""
    step = ref - y0
    over = max(0.0, float(np.max((y - ref) * np.sign(step)))) / abs(step) * 100.0
    outside = np.flatnonzero(np.abs(y - ref) > band * abs(step))
    if not len(outside):
        return over, 0.0
    if outside[-1] + 1 >= len(t):
        return over, float("inf")
    return over, float(t[outside[-1] + 1] - t[0])


def usv_step_responses(duration_s: float = 40.0) -> dict[str, np.ndarray]:
    """The USV in still water: a straight leg from rest (speed 0 -> cruise) and a 90 deg turn
    at cruise (waypoint abeam, 150 m away, after a 15 s straight run), the latter recorded as
    the heading error to the line of sight (the quantity its loop drives to 0)."""
    from usvauv_mj.control.autopilot import Autopilot
    from usvauv_mj.scene import SceneConfig
    from usvauv_mj.sim import Simulation

    out = {}
    for case in ("speed", "heading"):
        sim = Simulation(SceneConfig(n_auvs=1))
        sim.reset()
        sim.refresh_ocean(1.0)
        ap = Autopilot(sim.model, 1)
        ap.track([0.0], [0.0], [-30.0])
        p0 = sim.data.xpos[ap.usv_body, :2].copy()
        n = int(duration_s * ap.config.rate_hz)
        t, y = np.empty(n), np.empty(n)
        ap.set_usv_waypoint(p0 + [400.0, 0.0])
        if case == "heading":
            for _ in range(int(15 * ap.config.rate_hz)):
                sim.advance(ap.config.dt_s, controller=ap, refresh_ocean=False)
            p1 = sim.data.xpos[ap.usv_body, :2]
            ap.set_usv_waypoint(p1 + [0.0, 150.0])
        t0 = sim.data.time
        for i in range(n):
            sim.advance(ap.config.dt_s, controller=ap, refresh_ocean=False)
            R = sim.data.xmat[ap.usv_body].reshape(3, 3)
            v = sim.data.qvel[ap.usv_dof : ap.usv_dof + 3]
            t[i] = sim.data.time - t0
            if case == "speed":
                y[i] = (R.T @ v)[0]
            else:
                los = ap.usv_waypoint - sim.data.xpos[ap.usv_body, :2]
                err = np.arctan2(los[1], los[0]) - np.arctan2(R[1, 0], R[0, 0])
                y[i] = (err + np.pi) % (2 * np.pi) - np.pi
        sim.close()
        out[f"usv_{case}"] = (t, y)
    out["usv_speed_ref"] = ap.config.usv_max_speed_m_s
    return out


def step_metrics(duration_s: float = 40.0) -> list[tuple[str, float, float]]:
    """(step, overshoot %, 2 % settling time s) of the AUV and USV step responses: the table of
    the docs' "Low-level control" (docs/control.md)."""
    r = step_responses(duration_s)
    t = r["t_s"]
    rows = [
        ("AUV speed 0 -> 0.6 m/s", *_overshoot_and_settling(t, r["speed_m_s"], 0.0, 0.6)),
        ("AUV heading 0 -> 90 deg at 0.3 m/s",
         *_overshoot_and_settling(t, r["heading_rad"], 0.0, np.pi / 2)),
        ("AUV depth -30 -> -35 m", *_overshoot_and_settling(t, r["depth_m"], -30.0, -35.0)),
    ]
    u = usv_step_responses(duration_s)
    ref = float(u["usv_speed_ref"])
    rows.append((f"USV speed 0 -> {ref:g} m/s",
                 *_overshoot_and_settling(*u["usv_speed"], 0.0, ref)))
    rows.append((f"USV heading error 90 -> 0 deg at {ref:g} m/s",
                 *_overshoot_and_settling(*u["usv_heading"], np.pi / 2, 0.0)))
    return rows


def plot_control_demo(out_path: str | Path, duration_s: float = 40.0, force: bool = False
                      ) -> Path:
    """Plots the three step responses and the thruster commands to a PNG.

    Raises:
        ValueError: a bad duration.
        OutputError: ``out_path`` cannot be written or is not this command's to replace
            (``force`` replaces it anyway).
    """
    finite_number("duration_s", duration_s, 0.0, MAX_DURATION_S, lo_open=True, unit="s")
    check_output_file(out_path, "control-demo", force)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = step_responses(duration_s)
    t = r["t_s"]
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    ax[0, 0].plot(t, r["speed_m_s"], label="surge speed")
    ax[0, 0].axhline(float(r["speed_ref"]), ls="--", c="k", lw=0.8, label="reference")
    ax[0, 0].set(title="Speed step (AUV 0)", xlabel="t (s)", ylabel="u (m/s)")
    ax[0, 1].plot(t, np.rad2deg(r["heading_rad"]), label="heading")
    ax[0, 1].axhline(np.rad2deg(float(r["heading_ref"])), ls="--", c="k", lw=0.8)
    ax[0, 1].set(title="Heading step at 0.3 m/s (AUV 1)", xlabel="t (s)", ylabel="yaw (deg)")
    ax[1, 0].plot(t, r["depth_m"], label="z")
    ax[1, 0].axhline(float(r["depth_ref"]), ls="--", c="k", lw=0.8)
    ax[1, 0].set(title="Depth step (AUV 2)", xlabel="t (s)", ylabel="z (m)")
    for i in range(8):
        ax[1, 1].plot(t, r["thrust_n"][:, 0, i], lw=0.8, label=f"thr{i}")
    ax[1, 1].set(title="Thrust commands (AUV 0)", xlabel="t (s)", ylabel="thrust (N)")
    ax[1, 1].legend(ncol=4, fontsize=7)
    for a in ax.flat:
        a.grid(alpha=0.3)
    try:
        return save_figure(fig, out_path, "control-demo", force, dpi=110)
    finally:
        plt.close(fig)

"""Autopilots and USV guidance on the MuJoCo model with hydrodynamics."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

from usvauv_mj.control.actuator_dynamics import t200_dynprm
from usvauv_mj.control.allocation import BLUEROV2_HEAVY_THRUSTERS, USV_THRUSTERS, usv_shaft_speed
from usvauv_mj.control.autopilot import Autopilot
from usvauv_mj.scene import SceneConfig, models_dir
from usvauv_mj.sim import Simulation
from usvauv_mj.suite.actions import V_MAX_M_S, action_to_command


def _setup(n=1, sea=None, positions=None):
    sim = Simulation(SceneConfig(n_auvs=n, auv_positions_m=positions), sea=sea)
    sim.reset()
    ap = Autopilot(sim.model, n)
    return sim, ap


def _run(sim, ap, seconds, record):
    out = []
    for _ in range(int(seconds * ap.config.rate_hz)):
        sim.advance(ap.config.dt_s, controller=ap, refresh_ocean=False)
        out.append(record(sim))
    return np.array(out)


def _surge(sim, ap, k=0):
    R = sim.data.xmat[ap.auv_body[k]].reshape(3, 3)
    return (R.T @ sim.data.qvel[ap.auv_dof[k] : ap.auv_dof[k] + 3])[0]


def _yaw(sim, body):
    R = sim.data.xmat[body].reshape(3, 3)
    return np.arctan2(R[1, 0], R[0, 0])


def test_compiled_tick_equals_the_numpy_reference():
    sim, ap = _setup(3)
    ap.track([0.5, 0.8, 0.3], [0.0, 1.5, 3.0], [-30, -35, -40])
    ap.hold([[100, 120]], -40, which=[2])
    ap.set_usv_waypoint([150, 100])
    sim.refresh_ocean(1.0)
    _run(sim, ap, 5, lambda s: 0)
    rng = np.random.default_rng(0)
    sim.data.qvel[:] += rng.normal(scale=0.2, size=sim.model.nv)
    mujoco.mj_forward(sim.model, sim.data)
    ap.scale[:] = [1.0, 0.5, 1.0]  # one vehicle saturated on the previous tick
    ref, d2 = copy.deepcopy(ap), copy.copy(sim.data)
    ap.tick(sim.data)
    ref.tick_reference(d2)
    np.testing.assert_allclose(ap.auv_thrust, ref.auv_thrust, atol=1e-10)
    np.testing.assert_allclose(ap.state.integral, ref.state.integral, atol=1e-12)
    np.testing.assert_allclose(ap.scale, ref.scale, atol=1e-12)
    np.testing.assert_allclose(sim.data.ctrl, d2.ctrl, atol=1e-10)


def test_speed_step_settles_within_the_documented_bounds():
    """Documented bounds: 0 -> 0.6 m/s settles to within 2 % in under 6 s, overshoot < 5 %."""
    sim, ap = _setup()
    sim.refresh_ocean(1.0)
    ap.track([0.6], [0.0], [-30.0])
    u = _run(sim, ap, 20, lambda s: _surge(s, ap))
    t = np.arange(1, len(u) + 1) * ap.config.dt_s
    assert u.max() < 0.6 * 1.05
    outside = np.flatnonzero(np.abs(u - 0.6) > 0.02 * 0.6)
    settle = t[outside[-1]] if outside.size else 0.0
    assert settle < 6.0


def test_heading_turn_from_plus_179_to_minus_179_takes_the_short_way():
    sim, ap = _setup()
    sim.refresh_ocean(1.0)
    ap.track([0.0], [np.deg2rad(179.0)], [-30.0])
    _run(sim, ap, 25, lambda s: 0)
    assert np.rad2deg(_yaw(sim, ap.auv_body[0])) == pytest.approx(179.0, abs=0.5)
    ap.track([0.0], [np.deg2rad(-179.0)], [-30.0])
    yaw = _run(sim, ap, 20, lambda s: _yaw(s, ap.auv_body[0]))
    # the short way crosses +-180 deg: |yaw| stays above 170 deg throughout
    assert np.abs(np.rad2deg(yaw)).min() > 170.0
    assert np.rad2deg(yaw[-1]) == pytest.approx(-179.0, abs=0.5)


def test_depth_step_settles_within_0_2_m():
    sim, ap = _setup()
    sim.refresh_ocean(1.0)
    ap.track([0.3], [0.0], [-35.0])
    z = _run(sim, ap, 40, lambda s: s.data.xpos[ap.auv_body[0], 2])
    assert np.abs(z[-100:] + 35.0).max() < 0.2
    assert z.min() > -35.0 - 1.0  # overshoot under 1 m on a 5 m step


def test_roll_and_pitch_are_held_level_at_full_speed():
    sim, ap = _setup()
    sim.refresh_ocean(1.0)
    ap.track([V_MAX_M_S], [0.7], [-30.0])

    def tilt(s):
        R = s.data.xmat[ap.auv_body[0]].reshape(3, 3)
        return np.arccos(np.clip(R[2, 2], -1, 1))

    angles = _run(sim, ap, 30, tilt)
    assert np.rad2deg(angles[-100:]).max() < 1.0
    assert _surge(sim, ap) == pytest.approx(V_MAX_M_S, rel=0.02)


def test_no_thruster_command_ever_exceeds_its_limits():
    sim, ap = _setup(2)
    sim.refresh_ocean(1.0)
    rng = np.random.default_rng(5)
    fwd = BLUEROV2_HEAVY_THRUSTERS.max_forward_n
    rev = BLUEROV2_HEAVY_THRUSTERS.max_reverse_n
    for _ in range(30):
        ap.track(rng.uniform(-3, 3, 2), rng.uniform(-4, 4, 2), rng.uniform(-100, -5, 2))
        ap.set_usv_waypoint(rng.uniform(0, 200, 2))
        for _ in range(5):
            sim.advance(ap.config.dt_s, controller=ap, refresh_ocean=False)
            assert np.all(ap.auv_thrust <= fwd + 1e-9)
            assert np.all(ap.auv_thrust >= -rev - 1e-9)
            assert np.all(ap.usv_thrust <= USV_THRUSTERS.max_forward_n + 1e-9)
            assert np.all(ap.usv_thrust >= -USV_THRUSTERS.max_reverse_n - 1e-9)
            lo, hi = sim.model.actuator_ctrlrange.T
            assert np.all((sim.data.ctrl >= lo - 1e-9) & (sim.data.ctrl <= hi + 1e-9))


def test_saturated_wrench_keeps_the_commanded_direction():
    sim, ap = _setup()
    sim.refresh_ocean(1.0)
    ap.track([3.0], [2.0], [-80.0])  # far beyond what the thrusters can give
    ap.speed_cmd[:] = 3.0  # skip the setpoint slew
    ap.tick(sim.data)
    assert ap.scale[0] < 1.0
    produced = ap.auv_alloc.wrench(ap.auv_thrust[0])
    # reconstruct the demand from the unconstrained allocation of the same tick
    demand = produced / ap.scale[0]
    unconstrained = ap.auv_alloc.unconstrained(demand)
    np.testing.assert_allclose(unconstrained * ap.scale[0], ap.auv_thrust[0], atol=1e-9)
    cos = produced @ demand / (np.linalg.norm(produced) * np.linalg.norm(demand))
    assert cos == pytest.approx(1.0, abs=1e-12)


def test_anti_windup_recovers_after_saturation():
    """A 40 m dive saturates the vertical thrusters; with anti-windup the depth overshoots
    under 1.5 m and settles within 0.2 m less than 40 s after first reaching the target."""
    sim, ap = _setup(positions=((100.0, 100.0, -20.0),))
    sim.refresh_ocean(1.0)
    ap.track([0.0], [0.0], [-60.0])
    z = _run(sim, ap, 120, lambda s: s.data.xpos[ap.auv_body[0], 2])
    t = np.arange(1, len(z) + 1) * ap.config.dt_s
    reached = t[np.argmax(z <= -60.0)]
    assert z.min() > -61.5
    outside = np.flatnonzero(np.abs(z + 60.0) > 0.2)
    assert t[outside[-1]] - reached < 40.0


def test_usv_reaches_a_waypoint_50_m_away_within_2_m():
    sim, ap = _setup()
    sim.refresh_ocean(1.0)
    start = sim.data.xpos[ap.usv_body, :2].copy()
    goal = start + [30.0, 40.0]
    ap.set_usv_waypoint(goal)
    _run(sim, ap, 90, lambda s: 0)
    assert np.linalg.norm(sim.data.xpos[ap.usv_body, :2] - goal) < 2.0


def test_usv_cruises_at_its_cruise_speed_and_the_planner_reach_assumes_it():
    """On a long leg the Otter-like USV holds the guidance's cruise speed (within 3 %: the
    speed loop's PI settles it; 2.5 m/s is 81 % of Otter's top speed), and the planner's
    reachable square is that speed times the replan interval."""
    from usvauv_mj.control.allocation import USV_CRUISE_SPEED_M_S
    from usvauv_mj.planning.planner import FimPlannerConfig

    sim, ap = _setup()
    sim.refresh_ocean(1.0)
    start = sim.data.xpos[ap.usv_body, :2].copy()
    ap.set_usv_waypoint(start + [90.0, 0.0])
    speed = _run(sim, ap, 25, lambda s: np.linalg.norm(s.data.qvel[ap.usv_dof:ap.usv_dof + 2]))
    assert ap.config.usv_max_speed_m_s == USV_CRUISE_SPEED_M_S
    assert speed[-50:].mean() == pytest.approx(USV_CRUISE_SPEED_M_S, rel=0.03)
    assert FimPlannerConfig().max_speed_m_s == USV_CRUISE_SPEED_M_S


def test_usv_speed_and_heading_steps_settle():
    """Pole-placed loops on the Otter-like hull (default_usv_gains): the speed step to cruise
    settles (2 %) in < 5 s without overshoot, a 90 deg line-of-sight turn at cruise in < 12 s
    with < 10 % overshoot (measured 3.1 s / 0 % and 8.2 s / 4.1 %, docs/control.md)."""
    from usvauv_mj.apps.control_demo import _overshoot_and_settling, usv_step_responses

    r = usv_step_responses(30.0)
    over, settle = _overshoot_and_settling(*r["usv_speed"], 0.0, r["usv_speed_ref"])
    assert over < 1.0 and settle < 5.0
    over, settle = _overshoot_and_settling(*r["usv_heading"], np.pi / 2, 0.0)
    assert over < 10.0 and settle < 12.0


def test_action_maps_to_speed_and_heading_as_in_eq_22():
    speed, heading = action_to_command(np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.5]]))
    v_min = V_MAX_M_S * 1.2 / 2.2  # the paper's 1.2-2.2 m/s, scaled to the vehicle
    np.testing.assert_allclose(speed, [v_min, V_MAX_M_S, (v_min + V_MAX_M_S) / 2])
    np.testing.assert_allclose(heading, [-np.pi, np.pi, np.pi / 2])
    speed, _ = action_to_command(np.array([-1.0, 0.0]), v_min=0.0)
    assert speed == 0.0


def test_autopilot_rate_must_divide_the_step():
    sim, ap = _setup()
    with pytest.raises(ValueError, match="does not divide|multiple"):
        sim.advance(0.125, controller=ap)


def test_model_thruster_sites_match_the_allocation_layout():
    """The MJCF thruster sites and the allocator's layout are one geometry."""
    for vehicle, layout in (("bluerov2", BLUEROV2_HEAVY_THRUSTERS), ("usv", USV_THRUSTERS)):
        m = mujoco.MjModel.from_xml_path(str(models_dir() / vehicle / f"{vehicle}.xml"))
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        body = int(m.site("thr0").bodyid[0])
        R_b = d.xmat[body].reshape(3, 3)
        for i in range(layout.n_thrusters):
            site = m.site(f"thr{i}")
            pos_body = R_b.T @ (d.site_xpos[site.id] - d.xpos[body])
            axis_body = R_b.T @ d.site_xmat[site.id].reshape(3, 3)[:, 0]
            np.testing.assert_allclose(pos_body, layout.positions_m[i], atol=1e-9)
            np.testing.assert_allclose(axis_body, layout.directions[i], atol=1e-7)
            act = m.actuator(f"thr{i}")
            if vehicle == "bluerov2":
                np.testing.assert_allclose(act.ctrlrange, [-layout.max_reverse_n[i],
                                                           layout.max_forward_n[i]], rtol=1e-6)
                # eq. 19 discretised at the file's timestep
                np.testing.assert_allclose(act.dynprm, t200_dynprm(m.opt.timestep), rtol=1e-10)
            else:
                # ctrl = shaft speed: its limits produce the thrust limits, k n|n|
                lo, hi = act.ctrlrange
                k_pos, k_neg = act.gainprm[:2]
                np.testing.assert_allclose([k_neg * lo * abs(lo), k_pos * hi * hi],
                                           [-layout.max_reverse_n[i], layout.max_forward_n[i]],
                                           rtol=1e-6)
                np.testing.assert_allclose(usv_shaft_speed([hi * hi * act.gainprm[0]]), [hi])
                assert act.dynprm[0] == pytest.approx(layout.time_constant_s)

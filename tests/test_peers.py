"""Our vehicles against independent transcriptions of their published models (issue 19).

Peers: ``tests/peers/otter.py`` (Fossen's Otter, PythonVehicleSimulator otter.py @61a8f41)
and ``tests/peers/t200.py`` (von Benzon et al. 2022, eq. 19). Both are given the same inputs
as the MuJoCo models and measured by the same procedures (``tests/peers/usv_compare.py``).
"""

from __future__ import annotations

import ctypes
import gc

import mujoco
import numpy as np
import pytest

from tests.peers import t200
from tests.peers.usv_compare import ROWS, OursUsv, PeerUsv, compare, t63
from usvauv_mj.control.actuator_dynamics import (
    ACTUATOR_TAG,
    NativeActuators,
    configure_model,
    t200_dynprm,
)
from usvauv_mj.scene import SceneConfig, build_scene


# --------------------------------------------------------------------------- T200, eq. 19
def test_t200_samples_equal_the_continuous_step_response_at_every_physics_step():
    """Zero-order hold is exact for a step: every sample equals the continuous response at
    that instant (the peer's RK4 at 1e-5 s is accurate to ~1e-12)."""
    tp, yp = t200.step_response(0.2, 1e-5)
    for dt in (0.01, 0.002):
        to, yo = t200.mujoco_step_response(20.0, 0.2, dt)
        idx = np.rint(to / 1e-5).astype(int)
        np.testing.assert_allclose(yo / 20.0, yp[idx], atol=1e-8)


def test_t200_t63_and_t96_match_eq19_within_5_percent():
    """At dt = 1 ms the crossing times resolve to a few 0.1 ms; the target is 5 %."""
    tp, yp = t200.step_response(0.2)
    to, yo = t200.mujoco_step_response(-30.0, 0.2, 0.001)  # reverse thrust: same response
    for lvl in (0.632, 0.96):
        ours, peer = t200.crossing_time(to, yo / -30.0, lvl), t200.crossing_time(tp, yp, lvl)
        assert ours == pytest.approx(peer, rel=0.05)
    assert t200.crossing_time(tp, yp, 0.632) == pytest.approx(0.0200, abs=2e-4)
    assert t200.crossing_time(tp, yp, 0.96) == pytest.approx(0.0331, abs=2e-4)


def test_t200_command_is_clamped_to_its_limits():
    to, yo = t200.mujoco_step_response(500.0, 1.0, 0.01)
    assert yo[-1] == pytest.approx(51.5, rel=1e-6)


def test_scene_timestep_rewrites_the_t200_coefficients():
    m = build_scene(SceneConfig(n_auvs=1, timestep_s=0.005))
    assert configure_model(m) == 8
    tagged = m.actuator_dynprm[:, 9] == ACTUATOR_TAG
    np.testing.assert_allclose(m.actuator_dynprm[tagged], np.tile(t200_dynprm(0.005), (8, 1)))


def _callback_addresses() -> tuple:
    """The installed ``mjcb_act_dyn`` / ``mjcb_act_gain`` as function addresses (None: none)."""
    return tuple(None if cb is None else ctypes.cast(cb, ctypes.c_void_p).value
                 for cb in (mujoco.get_mjcb_act_dyn(), mujoco.get_mjcb_act_gain()))


def test_untagged_user_actuators_and_other_models_are_left_alone():
    """The callbacks are process-global: a user-dynamics actuator of another model that does
    not carry the tag is not touched (no previous callback: its act_dot stays 0)."""
    xml = """<mujoco><worldbody><body><freejoint/><geom size="0.1" mass="1"/><site name="s"/>
      </body></worldbody><actuator><general site="s" dyntype="user" actdim="3"
      dynprm="1 2 3 4 5 6 0.002 0 0 7"/></actuator></mujoco>"""
    other = mujoco.MjModel.from_xml_string(xml)
    gc.collect()  # environments of earlier tests that are only unreachable release theirs
    before = _callback_addresses()
    ours = build_scene(SceneConfig(n_auvs=1))
    acts = NativeActuators(ours)
    try:
        d = mujoco.MjData(other)
        d.ctrl[0] = 1.0
        mujoco.mj_step(other, d)
        np.testing.assert_array_equal(d.act, 0.0)
    finally:
        acts.close()
    # closing ours restores what was there: nothing, or (while another simulation of this
    # process still lives) the same native callbacks
    assert _callback_addresses() == before


def test_a_t200_model_at_a_foreign_timestep_gives_nan_not_a_wrong_response():
    m = mujoco.MjModel.from_xml_string(build_scene_xml_one_auv())
    acts = NativeActuators(m)  # configures for 0.01 s
    try:
        m.opt.timestep = 0.004  # changed behind its back
        d = mujoco.MjData(m)
        d.ctrl[2] = 10.0
        mujoco.mj_step(m, d)
        t200_act = slice(int(m.actuator_actadr[2]), int(m.actuator_actadr[2]) + 24)
        assert np.isnan(d.act_dot[t200_act]).all()
        assert np.isfinite(d.act_dot[:2]).all()  # the USV's filterexact shafts are fine
        configure_model(m)
        d = mujoco.MjData(m)
        d.ctrl[2] = 10.0
        mujoco.mj_step(m, d)
        assert np.isfinite(d.act).all()
    finally:
        acts.close()


def build_scene_xml_one_auv() -> str:
    from usvauv_mj.scene import build_scene_xml

    return build_scene_xml(SceneConfig(n_auvs=1))


# --------------------------------------------------------------------------- USV vs Otter
def test_usv_still_water_hydrostatics_match_otter():
    """Draft, G33, G44 and G55 (at the CO). Tolerances: draft 0.5 % (the column law is exact;
    30 s of settling); G33 0.5 % (central difference); G44, G55 2 %: our columns' centre of
    buoyancy is 0.080 m above the keel against otter.py's Morrish estimate 0.094 m, which
    lowers GM_T by 0.7 % and GM_L by 0.3 %."""
    ours, peer = OursUsv(), PeerUsv()
    assert ours.draft_m() == pytest.approx(peer.draft_m(), rel=0.005)
    g_ours, g_peer = ours.stiffness(), peer.stiffness()
    assert g_ours[0] == pytest.approx(g_peer[0], rel=0.005)
    np.testing.assert_allclose(g_ours[1:], g_peer[1:], rtol=0.02)


def test_usv_full_thrust_speed_and_t63_match_otter():
    """Tolerance 3 %: the peer is RK4 at 0.01 s, ours MuJoCo's implicitfast at 0.01 s with
    the anisotropic added mass applied from the previous step; both models reach Otter's
    U_max (the speed X_u was sized for, otter.py) within 1.1 %."""
    ours, peer = OursUsv(), PeerUsv()
    res = []
    for v in (ours, peer):
        t, u, vv, *_ = v.straight(1.0, 15.0)
        U = np.hypot(u, vv)
        res.append((U[-100:].mean(), t63(t, U)))
    assert res[0][0] == pytest.approx(res[1][0], rel=0.03)
    assert res[0][1] == pytest.approx(res[1][1], rel=0.03)
    assert res[1][0] == pytest.approx(6 * 0.5144, rel=0.011)


@pytest.mark.slow
def test_usv_matches_otter_on_every_row_of_the_issue_table():
    """Every row within its target (10 %, radii 20 %), as ``python -m
    tests.peers.usv_compare`` prints it; measured differences are <= 2.5 % on all rows
    (docs/peer_comparison.md), so a 10 % target still catches a lost term."""
    rows = compare()
    for key, label, tol in ROWS:
        ours, peer = rows[key]
        assert ours == pytest.approx(peer, rel=tol), label

"""The data-collection task as a dm_control environment."""

from __future__ import annotations

import math

import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from usvauv_mj import suite
from usvauv_mj.control.thrusters import auv_electrical_power_w
from usvauv_mj.policies import make_policy
from usvauv_mj.suite.usv_auv import Environment


def _env(n=2, steps=60, seed=0, **kw):
    kw.setdefault("sea", "extreme")
    return suite.load("usv_auv", "data_collection",
                      task_kwargs=dict(n_auvs=n, random=seed, episode_steps=steps, **kw))


def _rollout(env, policy, record=None):
    ts = env.reset()
    out = []
    while not ts.last():
        ts = env.step(policy(ts))
        if record is not None:
            out.append(record(env, ts))
    return out


# ------------------------------------------------------------------ dm_env conformance
def _conformance_case(n):
    class Case(test_utils.EnvironmentTestMixin, absltest.TestCase):
        def make_object_under_test(self):
            return _env(n=n, steps=15)

    Case.__name__ = f"DmEnvConformanceN{n}"
    return Case


DmEnvConformanceN1 = _conformance_case(1)
DmEnvConformanceN2 = _conformance_case(2)
DmEnvConformanceN3 = _conformance_case(3)
DmEnvConformanceN4 = _conformance_case(4)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_specs_have_the_papers_shapes(n):
    env = _env(n=n, steps=5)
    assert isinstance(env, Environment)
    obs = env.observation_spec()
    assert obs["state"].shape == (n, 6 + 2 * (n - 1) + 8)  # eq. 21 + navigation (8)
    act = env.action_spec()
    assert act.shape == (n, 2)
    np.testing.assert_array_equal(act.minimum, -1.0)
    np.testing.assert_array_equal(act.maximum, 1.0)
    assert env.reward_spec().shape == (n,)
    env.reset()
    ts = env.step(np.zeros((n, 2)))
    assert ts.reward.shape == (n,)


def test_load_rejects_unknown_domain_and_task():
    with pytest.raises(ValueError, match="domain"):
        suite.load("cartpole", "data_collection")
    with pytest.raises(ValueError, match="task"):
        suite.load("usv_auv", "swim")


# ------------------------------------------------------------------ determinism
def _trace(seed, steps=40):
    env = _env(seed=seed, steps=steps)
    pol = make_policy("random", 2, seed=7)
    rec = _rollout(env, pol, lambda e, ts: np.concatenate(
        [e.physics.auv_positions().ravel(), ts.observation["state"].ravel(), ts.reward]))
    return np.array(rec)


def test_same_seed_same_episode_and_different_seed_different_episode():
    a, b, c = _trace(3), _trace(3), _trace(4)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1.0


# ------------------------------------------------------------------ reward and metrics
class _Converge:
    """Every AUV heads for the centre; after ``turn`` steps all head west out of the area:
    they meet (collision term) and cross the border (border term)."""

    def __init__(self, n, turn):
        self.n, self.turn, self.t = n, turn, 0

    def __call__(self, ts):
        self.t += 1
        est = ts.observation["position_estimate"][:, :2]
        d = np.array([100.0, 100.0]) - est
        heading = (np.full(self.n, math.pi) if self.t > self.turn
                   else np.arctan2(d[:, 1], d[:, 0]))
        return np.column_stack([np.ones(self.n), heading / math.pi]).clip(-1.0, 1.0)


@pytest.mark.parametrize("case", ["greedy", "converge"])
def test_every_reward_term_matches_an_independent_recomputation(case):
    """Each term of eq. 24 recomputed from what the test sees itself (true positions,
    buffers, the action, the thrusters' power at every tick), not from the task's code."""
    from usvauv_mj.control.thrusters import AuvPowerConfig
    from usvauv_mj.suite.sensor_network import NetworkConfig

    n = 2 if case == "greedy" else 3
    kw = {} if case == "greedy" else dict(network=NetworkConfig(capacity_units=1200.0))
    env = _env(n=n, steps=120 if case == "greedy" else 250, seed=1, sea="ideal", **kw)
    pol = make_policy("greedy", n) if case == "greedy" else _Converge(n, turn=100)
    task, physics = env.task, env.physics
    w, pc = task.config.reward, AuvPowerConfig()
    dt_tick = physics.autopilot.config.dt_s
    tick_power = []
    physics.simulation.add_observer(lambda sim: tick_power.append(auv_electrical_power_w(
        sim.data.actuator_force[sim.index.auv_act], pc)))
    ts = env.reset()
    prev_xy = physics.auv_positions()[:, :2]
    net = task.network
    fired = dict.fromkeys(("target_distance", "overflow", "transmission", "energy",
                           "collision", "border"), False)
    while not ts.last():
        was_servicing = task.servicing.copy()
        action = pol(ts)
        tick_power.clear()
        ts = env.step(action)
        terms = task.last_record.reward_terms
        pos = physics.auv_positions()
        xy = pos[:, :2]
        # approach: distance gained toward the current target
        tgt = net.xy[net.target]
        gain = np.linalg.norm(prev_xy - tgt, axis=1) - np.linalg.norm(xy - tgt, axis=1)
        expect = np.where(net.target >= 0, w.target_distance * gain, 0.0)
        np.testing.assert_allclose(terms["target_distance"], expect, rtol=1e-12, atol=1e-12)
        # overflow: every AUV pays for every full buffer
        full = int(np.count_nonzero(net.buffers >= net.config.capacity_units))
        np.testing.assert_array_equal(terms["overflow"], np.full(n, -w.overflow * full))
        # transmission: an upload ended this step
        done = was_servicing & ~task.servicing
        np.testing.assert_array_equal(terms["transmission"], w.transmission * done)
        # energy: the power at the end of every tick of the step (the first tick's
        # observer saw the previous step's last force; the end of the step is read here)
        p_end = tick_power[1:] + [auv_electrical_power_w(physics.auv_thrusts(), pc)]
        np.testing.assert_allclose(terms["energy"], -w.energy * dt_tick * np.sum(p_end, axis=0),
                                   rtol=1e-9)
        # collision: all ordered pairs j != k closer than the range
        col = np.zeros(n)
        for k in range(n):
            for j in range(n):
                if j != k:
                    dkj = float(np.linalg.norm(pos[k] - pos[j]))
                    col[k] += w.collision * max(w.collision_range_m - dkj, 0.0)
        np.testing.assert_allclose(terms["collision"], -col, rtol=1e-12, atol=1e-12)
        # border: the next position predicted from the estimate and the commanded motion
        v = task.config.min_speed_m_s + (action[:, 0] + 1.0) / 2.0 * (
            0.8 - task.config.min_speed_m_s)
        nxt = ts.observation["position_estimate"][:, :2] + v[:, None] * np.column_stack(
            [np.cos(math.pi * action[:, 1]), np.sin(math.pi * action[:, 1])])
        out = (nxt < 0.0).any(axis=1) | (nxt > 200.0).any(axis=1)
        np.testing.assert_array_equal(terms["border"], -w.border * out)
        np.testing.assert_array_equal(terms["failure"], np.zeros(n))  # nothing ended
        np.testing.assert_allclose(sum(terms.values()), ts.reward, rtol=0, atol=1e-9)
        for k in fired:
            fired[k] |= bool(np.any(terms[k] != 0))
        prev_xy = xy
    if case == "greedy":
        assert fired["target_distance"] and fired["transmission"] and fired["energy"]
    else:
        assert fired["collision"] and fired["border"] and fired["overflow"]


def test_metrics_match_an_independent_recomputation():
    env = _env(steps=200, sea="ideal")
    pol = make_policy("greedy", 2)
    physics = env.physics
    ap = physics.autopilot
    tick_power = []

    def record_power(sim):
        # actual (lagged) thrust at each tick: a left Riemann sum of the power, against the
        # task's right sum at the end of each tick
        tick_power.append(auv_electrical_power_w(sim.data.actuator_force[sim.index.auv_act]))

    physics.simulation.add_observer(record_power)
    ts = env.reset()
    tick_power.clear()
    services, positions, rewards = [], [physics.auv_positions()], []
    while not ts.last():
        was_servicing = env.task.servicing.copy()
        ts = env.step(pol(ts))
        rewards.append(ts.reward.copy())
        positions.append(physics.auv_positions())
        done = was_servicing & ~env.task.servicing  # an upload ended
        if done.any():
            services.append(env.task.service_rate[done].tolist())
    m = env.task.metrics
    dt_tick = ap.config.dt_s
    ec_independent = np.sum(tick_power, axis=0).mean() * dt_tick / (m["steps"] * 1.0)
    assert m["EC_W"] == pytest.approx(ec_independent, rel=0.02)
    assert m["SSN"] == sum(len(s) for s in services) > 0
    assert m["SDR_Mbps"] == pytest.approx(sum(sum(s) for s in services) / 1e6, rel=1e-12)
    assert m["ARPT"] == pytest.approx(np.sum(rewards) / len(rewards), rel=1e-12)
    path = np.linalg.norm(np.diff(np.array(positions), axis=0), axis=2).sum(axis=0)
    np.testing.assert_allclose(m["trajectory_length_m"], path, rtol=1e-12)


def test_observation_is_built_from_the_usbl_estimates():
    env = _env(n=3, steps=30)
    pol = make_policy("greedy", 3)
    b = math.hypot(200.0, 200.0)

    def check(e, ts):
        obs = ts.observation
        est = e.task.estimate
        np.testing.assert_array_equal(obs["position_estimate"], est)
        p = est[:, :2] / b
        for k in range(3):
            others = np.delete(p, k, axis=0) - p[k]
            np.testing.assert_allclose(obs["state"][k, :4], others.ravel(), atol=1e-12)
            tgt = e.task.network.xy[e.task.network.target[k]] / b - p[k]
            np.testing.assert_allclose(obs["state"][k, 4:6], tgt, atol=1e-12)
            np.testing.assert_allclose(obs["state"][k, 6:8], p[k], atol=1e-12)
        # own velocity (DVL/EKF) and heading (AHRS): estimates close to the truth
        v_true = e.physics.auv_velocities()[:, :2] / 0.8
        np.testing.assert_allclose(obs["state"][:, 10:12], e.task.velocity_estimate[:, :2] / 0.8,
                                   atol=1e-12)
        assert np.abs(obs["state"][:, 10:12] - v_true).max() < 0.25
        psi = e.physics.auv_yaws()
        np.testing.assert_allclose(np.hypot(obs["state"][:, 12], obs["state"][:, 13]), 1.0)
        dpsi = np.angle(np.exp(1j * (np.arctan2(obs["state"][:, 13], obs["state"][:, 12]) - psi)))
        assert np.abs(dpsi).max() < math.radians(5.0)
        # the target's bearing, absolute and relative to the (estimated) heading
        rel = obs["state"][:, 4:6]
        beta = np.arctan2(rel[:, 1], rel[:, 0])
        psi_est = np.arctan2(obs["state"][:, 13], obs["state"][:, 12])
        np.testing.assert_allclose(obs["state"][:, 14:16],
                                   np.column_stack([np.cos(beta), np.sin(beta)]), atol=1e-12)
        np.testing.assert_allclose(obs["state"][:, 16:18], np.column_stack(
            [np.cos(beta - psi_est), np.sin(beta - psi_est)]), atol=1e-12)
        # the estimate is not the truth (USBL noise) but close to it
        err = np.linalg.norm(est[:, :2] - e.physics.auv_positions()[:, :2], axis=1)
        assert np.all(err > 0) and np.all(err < 5.0)
        targets = e.task.network.target
        assert len(set(targets[targets >= 0].tolist())) == np.count_nonzero(targets >= 0)

    _rollout(env, pol, check)


@pytest.mark.parametrize("seed", range(5))
def test_greedy_collects_clearly_more_than_random(seed):
    ssn = {}
    for name in ("greedy", "random"):
        env = _env(steps=300, seed=seed)
        _rollout(env, make_policy(name, 2, seed=seed))
        ssn[name] = env.task.metrics["SSN"]
    assert ssn["greedy"] >= ssn["random"] + 3


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("action, match", [
    (np.full((2, 2), np.nan), "NaN"),
    (np.array([[0.0, np.inf], [0.0, 0.0]]), "inf"),
    (np.zeros((3, 2)), "shape"),
    (np.zeros(4), "shape"),
    (np.array([[1.5, 0.0], [0.0, 0.0]]), r"\[-1, 1\]"),
])
def test_bad_actions_are_refused(action, match):
    env = _env(steps=5)
    env.reset()
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_auvs=0), "n_auvs"),
    (dict(n_auvs=5), "n_auvs"),
    (dict(sea="stormy"), "stormy.*ideal"),
    (dict(usv_planner="teleport"), "teleport"),
    (dict(episode_steps=0), "episode_steps"),
    (dict(control_timestep_s=0.0123), "control_timestep_s"),
])
def test_bad_task_kwargs_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        suite.load("usv_auv", "data_collection", task_kwargs=kwargs)


# ------------------------------------------------------------------ stress
def test_a_full_extreme_episode_with_random_actions_stays_finite():
    env = _env(steps=1000, seed=11)
    pol = make_policy("random", 2, seed=11)
    ts = env.reset()
    n = 0
    while not ts.last():
        ts = env.step(pol(ts))
        n += 1
        assert all(np.all(np.isfinite(v)) for v in ts.observation.values())
        assert np.all(np.isfinite(ts.reward))
    assert n == 1000 and ts.discount == 1.0  # truncation, not failure
    assert env.task.failure is None
    d = env.physics.data.ptr
    assert all(d.warning[w].number == 0 for w in range(len(d.warning)))


def test_a_diverged_simulation_terminates_with_a_reason():
    env = _env(steps=50)
    ts = env.reset()
    env.physics.data.ptr.qvel[6] = np.nan  # an AUV's state is corrupted
    ts = env.step(np.zeros((2, 2)))
    assert ts.last() and ts.discount == 0.0
    assert "diverged" in env.task.failure
    assert all(np.all(np.isfinite(v)) for v in ts.observation.values())
    np.testing.assert_array_equal(env.task.last_reward_terms["failure"], [-100.0, -100.0])


def test_leaving_the_area_terminates_and_only_the_leaver_pays():
    env = _env(steps=50)
    env.reset()
    env.step(np.zeros((2, 2)))
    assert not np.any(env.task.last_reward_terms["failure"])
    p = env.physics.auv_positions()
    p[1, 0] = -60.0  # 60 m west of the area
    env.physics.set_auv_positions(p)
    ts = env.step(np.zeros((2, 2)))
    assert ts.last() and ts.discount == 0.0
    assert "[1] left the area" in env.task.failure
    np.testing.assert_array_equal(env.task.last_reward_terms["failure"], [0.0, -100.0])


def test_compiled_energy_integration_equals_the_thruster_power_model():
    from usvauv_mj.control.thrusters import AuvPowerConfig, accumulate_auv_energy_j

    rng = np.random.default_rng(0)
    force = rng.uniform(-60, 60, size=20)
    act = np.arange(16).reshape(2, 8)
    pc = AuvPowerConfig()
    energy = np.zeros(2)
    accumulate_auv_energy_j(force, act, pc, 0.1, energy)
    np.testing.assert_allclose(energy, 0.1 * auv_electrical_power_w(force[act], pc), rtol=1e-12)


def test_reward_weights_scale_their_terms():
    from usvauv_mj.suite.usv_auv import RewardWeights

    base = _env(steps=20, seed=2)
    half = _env(steps=20, seed=2, reward=RewardWeights(energy=1.25e-4, target_distance=0.3))
    pol = make_policy("random", 2, seed=1)
    rec = lambda e, ts: dict(e.task.last_reward_terms)  # noqa: E731
    a, b = _rollout(base, pol, rec), _rollout(half, make_policy("random", 2, seed=1), rec)
    for ta, tb in zip(a, b, strict=True):
        np.testing.assert_allclose(tb["energy"], 0.5 * ta["energy"], rtol=1e-12)
        np.testing.assert_allclose(tb["target_distance"], 0.5 * ta["target_distance"], rtol=1e-12)
        np.testing.assert_array_equal(tb["collision"], ta["collision"])
    with pytest.raises(ValueError, match="collision_range_m"):
        RewardWeights(collision_range_m=-1.0)
    with pytest.raises(ValueError, match="energy"):
        RewardWeights(energy=float("inf"))
    with pytest.raises(ValueError, match="approach"):
        RewardWeights(approach="closeness")
    with pytest.raises(ValueError, match="border"):
        RewardWeights(border=float("nan"))


def _true_xy_and_targets(e, ts):
    net = e.task.network
    tgt = np.where(net.target[:, None] >= 0, net.xy[np.maximum(net.target, 0)], np.nan)
    return (e.physics.auv_positions()[:, :2].copy(), tgt, net.target.copy(),
            dict(e.task.last_reward_terms))


def test_progress_term_is_the_distance_gained_toward_the_current_target():
    env = _env(steps=300, seed=3, sea="ideal")
    pol = make_policy("greedy", 2)
    ts = env.reset()
    prev = env.physics.auv_positions()[:, :2].copy()
    handovers = 0
    last_target = env.task.network.target.copy()
    while not ts.last():
        ts = env.step(pol(ts))
        xy, tgt, target, terms = _true_xy_and_targets(env, ts)
        expect = 0.6 * (np.linalg.norm(prev - tgt, axis=1) - np.linalg.norm(xy - tgt, axis=1))
        np.testing.assert_allclose(terms["target_distance"], expect, rtol=1e-12, atol=1e-12)
        # never more than what the AUV moved: no jump when a new target is handed over
        assert np.all(np.abs(terms["target_distance"])
                      <= 0.6 * np.linalg.norm(xy - prev, axis=1) + 1e-12)
        handovers += int(np.count_nonzero(target != last_target))
        last_target, prev = target, xy
    assert handovers >= 2  # the hand-over case was exercised


def test_paper_reward_is_eq_24_literally():
    from usvauv_mj.suite.usv_auv import RewardWeights

    w = RewardWeights.paper()
    assert (w.approach, w.energy, w.target_distance) == ("distance", 0.085, 0.6)
    env = _env(steps=30, seed=4, reward=w)
    pol = make_policy("random", 2, seed=2)
    for xy, tgt, target, terms in _rollout(env, pol, _true_xy_and_targets):
        ok = target >= 0
        np.testing.assert_allclose(terms["target_distance"][ok],
                                   -0.6 * np.linalg.norm(xy - tgt, axis=1)[ok], rtol=1e-12)


def _arpt(reward, speed_m_s, steps=400, seed=5):
    """(metrics, mean reward terms per step) of one AUV heading for its target at a fixed
    speed (m/s); the action range is opened down to 0 m/s to compare holding station."""
    from usvauv_mj.suite.actions import V_MAX_M_S

    env = _env(n=1, steps=steps, seed=seed, reward=reward, min_speed_m_s=0.0)

    def pol(ts):
        d = ts.observation["target_position"] - ts.observation["position_estimate"][:, :2]
        return np.column_stack([np.full(1, 2.0 * speed_m_s / V_MAX_M_S - 1.0),
                                np.arctan2(d[:, 1], d[:, 0]) / math.pi])

    terms = _rollout(env, pol, lambda e, ts: dict(e.task.last_reward_terms))
    return env.task.episode_metrics(), {k: float(np.mean([t[k] for t in terms])) for k in terms[0]}


def test_default_reward_pays_for_collecting_and_the_papers_does_not():
    """The reason for the changes to eq. 24 (docs/task.md, "Reward"): with the paper's reward,
    holding station beats collecting; with the default one, collecting beats holding station
    while the energy it costs stays a real part of the balance."""
    from usvauv_mj.suite.usv_auv import RewardWeights

    paper, default = RewardWeights.paper(), RewardWeights()
    (still_p, _), (go_p, _) = _arpt(paper, 0.0), _arpt(paper, 0.6)
    assert go_p["SSN"] >= 3 and still_p["SSN"] == 0
    assert still_p["ARPT"] > go_p["ARPT"]
    (still, _), (go, _), (full, terms) = (_arpt(default, 0.0), _arpt(default, 0.6),
                                          _arpt(default, 0.8))
    assert go["ARPT"] > still["ARPT"] + 0.2 and full["ARPT"] > still["ARPT"] + 0.2
    gain = terms["target_distance"] + terms["transmission"]
    assert 0.2 * gain < -terms["energy"] < gain


def test_speed_range_starts_at_the_papers_ratio():
    from usvauv_mj.suite.actions import V_MAX_M_S

    env = _env(steps=5)
    env.reset()
    env.step(np.array([[-1.0, 0.0], [1.0, 0.0]]))
    np.testing.assert_allclose(env.task.commanded[:, 0], [V_MAX_M_S * 1.2 / 2.2, V_MAX_M_S])
    with pytest.raises(ValueError, match="min_speed_m_s"):
        _env(min_speed_m_s=0.9)


def test_reward_vs_speed_command_writes_its_table_and_keeps_foreign_files(tmp_path, capsys):
    """``python -m usvauv_mj.apps.bench.reward``: the docs' reward-vs-speed table; holding
    station beats moving under eq. 24 literally, and not under the default reward."""
    from usvauv_mj.apps.bench import reward

    out = tmp_path / "reward_vs_speed.md"
    argv = ["--speeds", "0", "0.6", "--seeds", "1", "--steps", "40", "--out", str(out)]
    assert reward.main(argv) == 0
    text = out.read_text()
    assert text == capsys.readouterr().out
    first, terms = text.split("The terms per step")
    rows = [ln for ln in first.splitlines() if ln.startswith("| 0")]
    assert len(rows) == 2 and len([ln for ln in terms.splitlines() if ln.startswith("| 0")]) == 2
    still, go = ([c.strip(" *") for c in r.split("|")[1:-1]] for r in rows)
    assert float(still[1]) == 0 and float(go[1]) > 0  # SSN: only the moving AUVs collect
    assert float(still[3]) > float(go[3])  # eq. 24 literally: holding station wins
    assert float(go[4]) > float(still[4])  # the default: collecting wins
    assert reward.main(argv) == 0  # its own file: replaced
    foreign = tmp_path / "notes.md"
    foreign.write_text("mine")
    with pytest.raises(SystemExit, match="notes.md"):
        reward.main(argv[:-1] + [str(foreign)])
    assert foreign.read_text() == "mine"
    with pytest.raises(SystemExit):
        reward.main(["--speeds", "1.5"])
    assert "expected a finite number in [0, 1] m/s, got '1.5'" in capsys.readouterr().err

"""Every observation in every interface, the multi-AUV Gymnasium environment, the observation
layouts as data, and the task's global state (PettingZoo ``state()``, TorchRL ``"state"``),
each checked with the framework's own API test and against the task underneath."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.domain import DOMAIN
from usvauv_mj.suite.actions import V_MAX_M_S
from usvauv_mj.suite.global_state import state_dim, state_layout
from usvauv_mj.suite.observations import Layout, observation_layout, team_dim
from usvauv_mj.suite.usv_auv import state_dim as obs_state_dim
from usvauv_mj.wrappers import (
    GYMNASIUM_ID,
    GYMNASIUM_MULTI_ID,
    INTERFACES,
    make_dm_env,
)
from usvauv_mj.wrappers import observation_layout as interface_layout

KINDS = ("state", "team")
# the frameworks' checkers warn that an unbounded Box is unbounded (the observations and the
# state have no hard bounds), and PettingZoo's AEC test that agents are not named "x_0"
_EXPECTED_WARNINGS = (r".*(minimum|maximum) (observation |state )?space value is",
                      r".*Box observation space (minimum|maximum) value is",
                      r".*agents to be named in the format")


@pytest.fixture
def strict_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for pattern in _EXPECTED_WARNINGS:
            warnings.filterwarnings("ignore", message=pattern)
        yield


def _dm(n=2, seed=4, steps=6, **kw):
    return make_dm_env(n_auvs=n, sea="extreme", usv_planner="fim", seed=seed,
                       episode_steps=steps, **kw)


def _actions(n, steps, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, (steps, n, 2)).astype(np.float32)


# -- the task's observation= -------------------------------------------------------------------
@pytest.mark.parametrize("kind", KINDS)
def test_suite_load_keeps_the_chosen_observation_only(kind):
    env = suite.load("usv_auv", "data_collection",
                     task_kwargs=dict(n_auvs=2, random=1, episode_steps=3, observation=kind))
    both = _dm(seed=1, steps=3)
    ts, ref = env.reset(), both.reset()
    other = {"state": "team", "team": "state"}[kind]
    assert kind in ts.observation and other not in ts.observation
    assert set(env.observation_spec()) == set(ts.observation)
    assert set(both.observation_spec()) >= {"state", "team"}  # None: both, as always
    np.testing.assert_array_equal(ts.observation[kind], ref.observation[kind])
    assert env.task.observation_layout().kind == kind
    env.close()
    both.close()


@pytest.mark.parametrize("bad, says", [
    ("local", "expected one of 'state', 'team'"), ("State", "expected one of 'state', 'team'"),
    ("", "expected one of 'state', 'team'"), (3, "expected a string or None")])
def test_suite_load_refuses_an_unknown_observation(bad, says):
    with pytest.raises((ValueError, TypeError), match=rf"observation = {bad!r}; {says}"):
        suite.load("usv_auv", "data_collection", task_kwargs=dict(observation=bad))


def _builders():
    gymnasium = pytest.importorskip("gymnasium")
    pytest.importorskip("pettingzoo")
    pytest.importorskip("torchrl")
    from usvauv_mj.wrappers import aec_env, parallel_env, torchrl_env
    from usvauv_mj.wrappers.torchrl_usv import UsvAgentEnv

    return {
        "gymnasium": lambda **kw: gymnasium.make(GYMNASIUM_ID, episode_steps=3, **kw),
        "gymnasium_multi": lambda **kw: gymnasium.make(GYMNASIUM_MULTI_ID, episode_steps=3,
                                                       **kw),
        "pettingzoo": lambda **kw: parallel_env(episode_steps=3, **kw),
        "pettingzoo_aec": lambda **kw: aec_env(episode_steps=3, **kw),
        "torchrl": lambda **kw: torchrl_env(episode_steps=3, **kw),
        "torchrl_usv": lambda **kw: UsvAgentEnv(episode_steps=3, auv_policy="greedy", **kw),
    }


@pytest.mark.parametrize("interface", ["gymnasium", "gymnasium_multi", "pettingzoo",
                                       "pettingzoo_aec", "torchrl", "torchrl_usv"])
def test_every_interface_refuses_an_unknown_observation_naming_the_choices(interface):
    build = _builders()[interface]
    want = "'usv'" if interface == "torchrl_usv" else "'state', 'team'"
    for bad in ("local", "global"):
        with pytest.raises(ValueError, match=rf"observation = '{bad}'; expected one of {want}"):
            build(observation=bad)
    if interface == "torchrl_usv":
        with pytest.raises(ValueError, match="observation = 'team'"):
            build(observation="team")
    else:
        with pytest.raises(ValueError, match="action_frame = 'world'"):
            build(action_frame="world")


@pytest.mark.parametrize("kind", KINDS)
def test_every_interface_hands_out_the_task_observation_it_was_asked_for(kind):
    """The same seed and actions: each interface's observation is the task's ``kind`` rows,
    float32, and its layout's width is the observation's."""
    b = _builders()
    steps, n = 3, 2
    acts = _actions(n, steps, seed=7)
    ref = _dm(n, seed=9, steps=steps)
    want = [ref.reset().observation[kind]]
    want += [ref.step(a.astype(np.float64)).observation[kind] for a in acts]
    ref.close()
    want = np.asarray(want, np.float32)

    env = b["gymnasium_multi"](n_auvs=n, seed=9, observation=kind).unwrapped
    got = [env.reset(seed=9)[0]] + [env.step(a.reshape(-1))[0] for a in acts]
    np.testing.assert_array_equal(np.stack(got), want.reshape(steps + 1, -1))
    assert env.observation_layout == interface_layout("gymnasium_multi", kind, n)
    env.close()

    pz = b["pettingzoo"](n_auvs=n, seed=9, observation=kind)
    obs, _ = pz.reset(seed=9)
    got = [np.stack([obs["auv0"], obs["auv1"]])]
    for a in acts:
        obs = pz.step({"auv0": a[0], "auv1": a[1]})[0]
        got.append(np.stack([obs["auv0"], obs["auv1"]]))
    np.testing.assert_array_equal(np.stack(got), want)
    assert pz.observation_layout == interface_layout("pettingzoo", kind, n)
    assert pz.observation_space("auv1").shape == (len(pz.observation_layout),)
    pz.close()

    import torch

    t = b["torchrl"](n_auvs=n, seed=9, observation=kind)
    td = t.reset()
    got = [td["agents", "observation"].numpy()]
    for a in acts:
        td["agents", "action"] = torch.from_numpy(a)
        td = t.step(td)["next"]
        got.append(td["agents", "observation"].numpy())
    np.testing.assert_array_equal(np.stack(got), want)
    assert t.observation_layout == interface_layout("torchrl", kind, n)
    t.close()

    one = _dm(1, seed=9, steps=steps)
    want1 = np.asarray(one.reset().observation[kind][0], np.float32)
    one.close()
    g = b["gymnasium"](seed=9, observation=kind).unwrapped
    np.testing.assert_array_equal(g.reset(seed=9)[0], want1)
    assert g.observation_space.shape == ((team_dim(),) if kind == "team" else
                                         (obs_state_dim(1),))
    g.close()


def test_a_wrapper_on_a_task_that_left_the_observation_out_says_so():
    pytest.importorskip("torchrl")
    from usvauv_mj.wrappers.torchrl_api import UsvAuvEnv

    dm = _dm(observation="team")
    with pytest.raises(ValueError, match="observation = 'state', but the task was built with "
                                         "observation = 'team'"):
        UsvAuvEnv(dm_env=dm)
    env = UsvAuvEnv(dm_env=dm, observation="team")
    assert env.reset()["agents", "observation"].shape == (2, team_dim())
    env.close()


# -- the multi-AUV Gymnasium environment -------------------------------------------------------
@pytest.mark.parametrize("n_auvs, kind", [(1, "state"), (2, "team"), (3, "state"),
                                          (4, "team")])
def test_the_multi_auv_gymnasium_env_passes_check_env(n_auvs, kind, strict_warnings):
    gymnasium = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(GYMNASIUM_MULTI_ID, n_auvs=n_auvs, seed=0, episode_steps=5,
                         observation=kind)
    assert env.spec.id == "usvauv_mj/MultiAUV-v0"
    d = team_dim() if kind == "team" else obs_state_dim(n_auvs)
    assert env.observation_space == gymnasium.spaces.Box(-np.inf, np.inf, (n_auvs * d,),
                                                         np.float32)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (2 * n_auvs,), np.float32)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_the_multi_auv_env_steps_the_team_with_the_joint_action():
    gymnasium = pytest.importorskip("gymnasium")
    n, steps = 3, 4
    acts = _actions(n, steps, seed=3)
    ref = _dm(n, seed=5, steps=steps)
    ref.reset()
    env = gymnasium.make(GYMNASIUM_MULTI_ID, n_auvs=n, seed=5, episode_steps=steps)
    mean = gymnasium.make(GYMNASIUM_MULTI_ID, n_auvs=n, seed=5, episode_steps=steps,
                          team_reward="mean")
    env.reset(seed=5)
    mean.reset(seed=5)
    for i, a in enumerate(acts):
        ts = ref.step(a.astype(np.float64))
        obs, reward, terminated, truncated, info = env.step(a.reshape(-1))
        r_mean = mean.step(a.reshape(-1))[1]
        np.testing.assert_array_equal(info["agent_rewards"], ts.reward)
        assert reward == pytest.approx(float(np.sum(ts.reward)), abs=1e-12)
        assert r_mean == pytest.approx(float(np.mean(ts.reward)), abs=1e-12)
        assert reward == pytest.approx(sum(info["reward_terms"].values()), abs=1e-9)
        for term, per in info["agent_reward_terms"].items():
            assert per.shape == (n,) and info["reward_terms"][term] == pytest.approx(per.sum())
        assert info["servicing"].shape == (n,)
        assert (terminated, truncated) == (False, i == steps - 1)
        layout = env.unwrapped.observation_layout
        for k in range(n):  # AUV k's block is its state row
            np.testing.assert_array_equal(obs[layout.slice(f"auv{k}.")],
                                          ts.observation["state"][k].astype(np.float32))
    assert info["metrics"]["steps"] == steps and info["failure"] is None
    u = env.unwrapped
    with pytest.raises(ValueError, match="reset"):
        u.step(np.zeros(2 * n, np.float32))
    u.reset(seed=1)
    with pytest.raises(ValueError, match=r"expected \(6,\)"):
        u.step(np.zeros(2, np.float32))
    with pytest.raises(ValueError, match="outside"):
        u.step(np.full(2 * n, 1.5, np.float32))
    with pytest.raises(ValueError, match="team_reward = 'max'"):
        gymnasium.make(GYMNASIUM_MULTI_ID, team_reward="max")
    for e in (env, mean):
        e.close()
    ref.close()


def test_the_multi_auv_env_with_one_auv_is_the_single_auv_env():
    gymnasium = pytest.importorskip("gymnasium")
    single = gymnasium.make(GYMNASIUM_ID, seed=2, episode_steps=3)
    multi = gymnasium.make(GYMNASIUM_MULTI_ID, n_auvs=1, seed=2, episode_steps=3)
    np.testing.assert_array_equal(single.reset(seed=2)[0], multi.reset(seed=2)[0])
    for a in _actions(1, 3, seed=1):
        s, m = single.step(a[0]), multi.step(a[0])
        np.testing.assert_array_equal(s[0], m[0])
        assert s[1:4] == m[1:4]
    with pytest.raises(ValueError, match="usvauv_mj/MultiAUV-v0"):
        gymnasium.make(GYMNASIUM_ID, n_auvs=2)
    single.close()
    multi.close()


def test_a_target_frame_action_is_the_absolute_one_it_stands_for():
    """``action_frame="target"`` in Gymnasium and PettingZoo: the same episode as the
    absolute action ``from_target_frame`` makes of it."""
    gymnasium = pytest.importorskip("gymnasium")
    pytest.importorskip("pettingzoo")
    from usvauv_mj.suite.actions import from_target_frame
    from usvauv_mj.wrappers import parallel_env

    n, acts = 2, _actions(2, 3, seed=4)
    ref = _dm(n, seed=6, steps=3)
    ts = ref.reset()
    env = gymnasium.make(GYMNASIUM_MULTI_ID, n_auvs=n, seed=6, episode_steps=3,
                         action_frame="target", observation="team")
    pz = parallel_env(n_auvs=n, seed=6, episode_steps=3, action_frame="target")
    env.reset(seed=6)
    pz.reset(seed=6)
    for a in acts:
        o = ts.observation
        ts = ref.step(from_target_frame(a.astype(np.float64), o["position_estimate"],
                                        o["target_position"]))
        np.testing.assert_array_equal(env.step(a.reshape(-1))[0],
                                      ts.observation["team"].astype(np.float32).reshape(-1))
        obs = pz.step({"auv0": a[0], "auv1": a[1]})[0]
        np.testing.assert_array_equal(obs["auv1"], ts.observation["state"][1].astype(np.float32))
    for e in (env, pz, ref):
        e.close()


# -- layouts as data ---------------------------------------------------------------------------
def test_a_layout_names_units_and_places_every_entry():
    lay = observation_layout("team")
    assert isinstance(lay, Layout) and lay.width == len(lay) == team_dim()
    rows = lay.rows()
    assert [r[0] for r in rows] == list(lay.names)
    assert all(isinstance(u, str) and u for _, u, _ in rows)
    assert [r[2] for r in rows] == [slice(i, i + 1) for i in range(team_dim())]
    assert lay.index("vx") == 6 and lay.slice("vx") == slice(6, 7)
    assert lay.slice("mate2_") == slice(20, 26)
    assert lay[lay.index("mate1_closeness")].unit == "-"
    assert lay.as_dicts()[0] == dict(index=0, name="target_dx", unit="m / ||b||",
                                     meaning=lay[0].meaning)
    with pytest.raises(ValueError, match="no entry 'speed'"):
        lay.index("speed")
    with pytest.raises(ValueError, match="no entry named 'speed'"):
        lay.slice("speed")
    joint = interface_layout("gymnasium_multi", "state", 3)
    assert joint.kind == "joint_state" and joint.width == 3 * obs_state_dim(3)
    assert joint.slice("auv2.") == slice(2 * obs_state_dim(3), 3 * obs_state_dim(3))
    assert joint[joint.index("auv1.own_x")].unit == "m / ||b||"


@pytest.mark.parametrize("interface", INTERFACES)
def test_every_interface_layout_has_the_width_of_its_observation(interface):
    for n in (1, 2, 3, 4):
        if interface == "gymnasium" and n > 1:
            with pytest.raises(ValueError, match="one AUV"):
                interface_layout(interface, "state", n)
            continue
        if interface == "torchrl_usv":
            assert interface_layout(interface, None, n).width == 26
            with pytest.raises(ValueError, match="expected one of 'usv'"):
                interface_layout(interface, "state", n)
            continue
        for kind in KINDS:
            d = team_dim() if kind == "team" else obs_state_dim(n)
            want = n * d if interface == "gymnasium_multi" else d
            assert interface_layout(interface, kind, n).width == want, (interface, kind, n)
    with pytest.raises(ValueError, match="interface = 'rllib'"):
        interface_layout("rllib")


def test_the_usv_layout_is_the_usv_observation():
    from usvauv_mj.planning.usv_agent import UsvView, usv_observation

    lay = observation_layout("usv")
    view = UsvView(gps_xy=np.array([150.0, 40.0]), velocity_xy=np.array([1.25, -2.5]),
                   heading_rad=0.3, auv_xy=np.array([[20.0, 30.0], [60.0, 190.0]]),
                   target_xy=np.array([[25.0, 35.0], [70.0, 150.0]]))
    o = usv_observation(view)
    assert o.shape == (lay.width,)
    assert o[lay.index("usv_x")] == pytest.approx(0.5)
    assert o[lay.index("usv_vy")] == pytest.approx(-1.0)
    assert o[lay.index("auv1_target_dy")] == pytest.approx((150.0 - 40.0) / 100.0)
    assert o[lay.index("auv1_mask")] == 1.0 and o[lay.index("auv2_mask")] == 0.0
    assert np.all(o[lay.slice("auv3_")] == 0.0)


# -- the global state --------------------------------------------------------------------------
def test_the_global_state_is_the_task_entry_by_entry():
    """Every entry recomputed from the physics and the task's parts, by name."""
    env = _dm(3, seed=8, steps=30)
    from usvauv_mj.policies import make_policy

    policy = make_policy("greedy", 3)
    ts = env.reset()
    for _ in range(12):
        ts = env.step(policy(ts))
    task, physics = env.task, env.physics
    s = task.global_state(physics)
    lay = task.state_layout()
    assert lay == state_layout(3, 30) and s.shape == (state_dim(3),) == (lay.width,)
    assert lay.width == 2 + 13 * 3 + 10 + 5 * 30
    got = dict(zip(lay.names, s, strict=True))
    b, net = DOMAIN.diagonal_m, task.network
    true, vel, yaw = physics.auv_positions(), physics.auv_velocities(), physics.auv_yaws()
    assert got["time_fraction"] == pytest.approx(12 / 30)
    assert got["rho_overflow"] == pytest.approx(net.n_full / 30)
    for k in range(3):
        p = f"auv{k}_"
        assert got[p + "x"] == pytest.approx(true[k, 0] / b)
        assert got[p + "z"] == pytest.approx(true[k, 2] / DOMAIN.depth_m)
        assert got[p + "vy"] == pytest.approx(vel[k, 1] / V_MAX_M_S)
        assert got[p + "sin_heading"] == pytest.approx(np.sin(yaw[k]))
        tgt = net.xy[net.target[k]]
        assert got[p + "target_dx"] == pytest.approx((tgt[0] - true[k, 0]) / b)
        assert got[p + "est_err_y"] == pytest.approx(task.estimate[k, 1] - true[k, 1])
        assert got[p + "servicing"] == float(task.servicing[k])
    usv = physics.usv_position()
    assert got["usv_x"] == pytest.approx(usv[0] / b)
    assert got["usv_roll"] == pytest.approx(physics.usv_rpy()[0])
    assert got["usv_waypoint_dy"] == pytest.approx((task.usv_waypoint[1] - usv[1]) / b)
    for j in (0, 17, 29):
        p = f"node{j}_"
        assert got[p + "x"] == pytest.approx(net.xy[j, 0] / b)
        assert got[p + "fill"] == pytest.approx(net.buffers[j] / 5000.0)
        assert got[p + "rate"] == pytest.approx(net.rates[j] / 12.0)
        assert got[p + "targeted"] == float(j in set(net.target.tolist()))
    assert np.all(np.isfinite(s))
    env.close()


def test_the_compiled_global_state_equals_its_numpy_oracle():
    """Over an episode with uploads (servicing, upload time left, targets handed over)."""
    from usvauv_mj.policies import make_policy
    from usvauv_mj.suite.global_state import global_state, global_state_reference

    env = _dm(3, seed=0, steps=300)
    policy = make_policy("greedy", 3)
    ts, serviced, handed = env.reset(), 0, 0
    targets = env.task.network.target.copy()
    while not ts.last():
        np.testing.assert_allclose(global_state(env.task, env.physics),
                                   global_state_reference(env.task, env.physics),
                                   rtol=0, atol=1e-12)
        ts = env.step(policy(ts))
        serviced += int(env.task.servicing.sum())
        handed += int(np.any(env.task.network.target != targets))
        targets = env.task.network.target.copy()
    assert serviced > 0 and handed > 0  # the episode exercised the upload entries
    env.close()


def test_reading_the_global_state_leaves_the_episode_as_it_was():
    acts = _actions(2, 8, seed=2)

    def run(read: bool):
        env = _dm(2, seed=3, steps=8)
        ts = env.reset()
        out = []
        for a in acts:
            if read:
                env.task.global_state(env.physics)
            ts = env.step(a.astype(np.float64))
            out.append(np.concatenate([ts.observation["state"].ravel(), ts.reward,
                                       env.physics.data.qpos]))
        s = env.task.global_state(env.physics)
        env.close()
        return np.stack(out), s

    (a, sa), (b, sb) = run(True), run(False)
    assert a.tobytes() == b.tobytes() and sa.tobytes() == sb.tobytes()


def test_the_global_state_needs_an_episode():
    env = _dm()
    with pytest.raises(RuntimeError, match="reset"):
        env.task.global_state(env.physics)
    env.close()
    with pytest.raises(ValueError, match="n_nodes = 0"):
        state_layout(2, 0)


@pytest.mark.parametrize("n_auvs", [1, 3])
def test_pettingzoo_state_passes_the_api_and_state_tests(n_auvs, strict_warnings):
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import api_test, parallel_api_test, state_test

    from usvauv_mj.wrappers import aec_env, parallel_env

    make = functools.partial(parallel_env, n_auvs=n_auvs, sea="extreme", seed=0,
                             episode_steps=6, observation="team")
    env = make()
    assert env.state_space.shape == (state_dim(n_auvs),)
    assert env.state_layout == state_layout(n_auvs)
    with pytest.raises(RuntimeError, match="reset"):
        env.state()
    parallel_api_test(env, num_cycles=10)
    aec = aec_env(n_auvs=n_auvs, seed=0, episode_steps=6)
    api_test(aec, num_cycles=10)
    state_test(aec_env(n_auvs=n_auvs, seed=0, episode_steps=6), make(), num_cycles=10)
    # the state is the task's, after reset and after every step
    env.reset(seed=3)
    np.testing.assert_array_equal(env.state(), env.task.global_state(
        env.dm_env.physics).astype(np.float32))
    env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert env.state_space.contains(env.state())
    np.testing.assert_array_equal(env.state(), env.task.global_state(
        env.dm_env.physics).astype(np.float32))
    aec.reset(seed=0)
    assert aec.state().shape == aec.state_space.shape == (state_dim(n_auvs),)
    assert aec.observation_layout == interface_layout("pettingzoo", "state", n_auvs)
    assert aec.observation_space("auv0").shape == (aec.observation_layout.width,)
    assert aec.state_layout == env.state_layout
    for e in (env, aec):
        e.close()


@pytest.mark.parametrize("n_auvs, kind", [(1, "state"), (2, "team"), (4, "state")])
def test_torchrl_state_key_passes_check_env_specs(n_auvs, kind):
    pytest.importorskip("torchrl")
    import torch
    from torchrl.envs.utils import check_env_specs

    from usvauv_mj.wrappers import torchrl_env

    env = torchrl_env(n_auvs=n_auvs, seed=0, episode_steps=4, observation=kind)
    assert env.observation_spec["state"].shape == (state_dim(n_auvs),)
    check_env_specs(env)
    td = env.rollout(5, break_when_any_done=False)
    assert td["state"].shape == td["next", "state"].shape == (5, state_dim(n_auvs))
    # the state of the step's end is the task's then: replay it on a dm_control env
    ref = _dm(n_auvs, seed=0, steps=4)
    env.set_seed(0)
    td = env.reset()
    ref.reset()
    np.testing.assert_array_equal(td["state"].numpy(), ref.task.global_state(
        ref.physics).astype(np.float32))
    td["agents", "action"] = torch.full((n_auvs, 2), 0.5)
    nxt = env.step(td)["next"]
    ref.step(np.full((n_auvs, 2), 0.5))
    np.testing.assert_array_equal(nxt["state"].numpy(), ref.task.global_state(
        ref.physics).astype(np.float32))
    assert env.state_layout.width == state_dim(n_auvs)
    env.close()
    ref.close()


def test_the_usv_agent_env_has_the_state_key_and_its_layouts():
    pytest.importorskip("torchrl")
    from torchrl.envs.utils import check_env_specs

    from usvauv_mj.wrappers.torchrl_usv import UsvAgentEnv

    env = UsvAgentEnv(n_auvs=2, seed=1, episode_steps=25, auv_policy="greedy")
    check_env_specs(env)
    td = env.rollout(2)
    assert td["next", "state"].shape == (2, state_dim(2))
    assert env.observation_layout == observation_layout("usv")
    assert env.state_layout == state_layout(2)
    env.close()


def test_gymnasium_global_state_and_check_env_with_it(strict_warnings):
    gymnasium = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(GYMNASIUM_MULTI_ID, n_auvs=2, seed=0, episode_steps=4).unwrapped
    check_env(env, skip_render_check=True)
    env.reset(seed=0)
    s = env.global_state()
    assert s.dtype == np.float32 and s.shape == (env.state_layout.width,) == (state_dim(2),)
    env.close()

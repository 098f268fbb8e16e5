"""The USV as a learning agent (issue 16): observation, action bounds and both rewards against
independent computations, the TorchRL environment, the learned planners td3_rs / td3_rd in
suite.load and ``usvauv-mj run``."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.domain import DOMAIN
from usvauv_mj.planning import usv_agent
from usvauv_mj.planning.usv_agent import (
    OBS_DIM,
    UsvAgentConfig,
    UsvView,
    action_to_waypoint,
    usv_observation,
    usv_reward,
)
from usvauv_mj.policies import manifest
from usvauv_mj.policies.actors import NumpyActor, save_actor


def _usv_actor(reward: str, seed: int = 0, hidden: int = 8) -> NumpyActor:
    """A small random USV actor (the file format of the shipped ones)."""
    rng = np.random.default_rng(seed)
    w = [(rng.normal(0, 0.5, (1, OBS_DIM, hidden)), rng.normal(0, 0.1, (1, hidden))),
         (rng.normal(0, 0.5, (1, hidden, 2)), rng.normal(0, 0.1, (1, 2)))]
    return NumpyActor(w, meta=dict(agent="usv", usv_reward=reward, shared=False,
                                   n_agents=1, obs_dim=OBS_DIM))


@pytest.fixture
def usv_actors(tmp_path, monkeypatch):
    """The shipped USV actors if they exist, else random ones put in their place."""
    paths = dict(manifest.SHIPPED_USV_ACTORS)
    for name, reward in (("td3_rs", "rs"), ("td3_rd", "rd")):
        if not os.path.isfile(paths[name]):
            paths[name] = str(tmp_path / f"usv_{name}.npz")
            save_actor(paths[name], _usv_actor(reward, seed=len(reward) + ord(reward[1])))
    monkeypatch.setattr(manifest, "SHIPPED_USV_ACTORS", paths)
    return paths


def _env(planner="external", steps=40, seed=3, **kw):
    return suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=2, sea="extreme", usv_planner=planner, random=seed, episode_steps=steps, **kw))


# -- observation --------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_observation_layout_is_fixed_and_masks_absent_auvs(n):
    rng = np.random.default_rng(n)
    view = UsvView(gps_xy=np.array([150.0, 40.0]), velocity_xy=np.array([1.25, -2.5]),
                   heading_rad=0.3, auv_xy=rng.uniform(0, 200, (n, 2)),
                   target_xy=rng.uniform(10, 190, (n, 2)))
    o = usv_observation(view)
    assert o.shape == (OBS_DIM,) == (26,)
    np.testing.assert_allclose(o[:6], [0.5, -0.6, 0.5, -1.0, math.cos(0.3), math.sin(0.3)])
    for k in range(4):
        s = o[6 + 5 * k: 11 + 5 * k]
        if k < n:
            np.testing.assert_allclose(s[:2], (view.auv_xy[k] - [150, 40]) / 100.0)
            np.testing.assert_allclose(s[2:4], (view.target_xy[k] - [150, 40]) / 100.0)
            assert s[4] == 1.0
        else:
            assert np.all(s == 0.0)
    with pytest.raises(ValueError, match="N in 1..4"):
        usv_observation(UsvView(view.gps_xy, view.velocity_xy, 0.0, np.zeros((5, 2)),
                                np.zeros((5, 2))))


def test_the_view_is_what_the_usv_measures():
    env = _env(steps=20)
    env.reset()
    task, physics = env.task, env.physics
    prev_gps = np.asarray(task.gps, float)[:2].copy()
    v0 = task.usv_view()
    np.testing.assert_array_equal(v0.velocity_xy, [0.0, 0.0])  # deployment: at rest
    for _ in range(5):
        prev_gps = np.asarray(task.gps, float)[:2].copy()
        env.step(np.zeros((2, 2)))
    v = task.usv_view()
    np.testing.assert_allclose(v.gps_xy, np.asarray(task.gps)[:2])
    np.testing.assert_allclose(v.velocity_xy, (np.asarray(task.gps)[:2] - prev_gps) / 1.0)
    assert abs(v.gps_xy - physics.usv_position()[:2]).max() < 0.2  # RTK GPS, cm-level
    assert abs(math.remainder(v.heading_rad - physics.usv_rpy()[2], 2 * math.pi)) < 0.05
    np.testing.assert_allclose(v.auv_xy, task.estimate[:, :2])
    net = task.network
    np.testing.assert_allclose(v.target_xy, net.xy[net.target])


# -- action -------------------------------------------------------------------------------------
def test_action_stays_inside_the_reachable_square_and_the_area():
    cfg = UsvAgentConfig()
    assert cfg.reach_m == pytest.approx(25.0)  # 2.5 m/s x 10 s: the FIM planner's box
    rng = np.random.default_rng(0)
    from usvauv_mj.planning.planner import FimPlanner

    fim = FimPlanner()
    for _ in range(500):
        usv = rng.uniform(-30, 230, 2)
        a = rng.uniform(-1, 1, 2)
        wp = action_to_waypoint(a, usv, cfg)
        (x0, x1), (y0, y1) = fim.bounds(np.array([*usv, 0.0]))
        assert x0 - 1e-9 <= wp[0] <= x1 + 1e-9 and y0 - 1e-9 <= wp[1] <= y1 + 1e-9
        assert not DOMAIN.outside(wp)
    np.testing.assert_allclose(action_to_waypoint([1, -1], [100, 100], cfg), [125, 75])
    np.testing.assert_allclose(action_to_waypoint([0, 0], [100, 100], cfg), [100, 100])
    np.testing.assert_allclose(action_to_waypoint([-1, -1], [10, 190], cfg), [0, 165])
    for bad in ([1.5, 0], [np.nan, 0], [0, 0, 0]):
        with pytest.raises(ValueError, match="USV action"):
            action_to_waypoint(bad, [100, 100], cfg)


def test_agent_config_is_validated():
    with pytest.raises(ValueError, match="reward = 'dense'"):
        UsvAgentConfig(reward="dense")
    with pytest.raises(ValueError, match="coverage_radius_m = -1"):
        UsvAgentConfig(coverage_radius_m=-1.0)


# -- rewards ------------------------------------------------------------------------------------
def _snr_by_hand(usv_pos, R_world_body, auv_pos, f_hz):
    """The USBL sonar equation written out from its sources (Urick; Thorp; Stojanovic)."""
    array = usv_pos + R_world_body @ np.array([0.0, 0.0, -0.3])
    r = np.linalg.norm(auv_pos - array, axis=1)
    f = f_hz / 1e3
    alpha = 0.11 * f**2 / (1 + f**2) + 44 * f**2 / (4100 + f**2) + 2.75e-4 * f**2 + 0.003
    tl = 20 * np.log10(r) + alpha * r / 1e3
    nl = 10 * np.log10(10 ** ((17 - 30 * np.log10(f)) / 10)
                       + 10 ** ((40 + 26 * np.log10(f) - 60 * np.log10(f + 0.03)) / 10)
                       + 10 ** ((50 + 7.5 * math.sqrt(8.0) + 20 * np.log10(f)
                                 - 40 * np.log10(f + 0.4)) / 10)
                       + 10 ** ((-15 + 20 * np.log10(f)) / 10))
    return 135.0 - tl - (nl + 10 * math.log10(2000.0)) + 3.0


def _snr_at_range(r, f_hz):
    f = f_hz / 1e3
    alpha = 0.11 * f**2 / (1 + f**2) + 44 * f**2 / (4100 + f**2) + 2.75e-4 * f**2 + 0.003
    # the noise terms cancel in SNR - SNR_ref (same frequency): only the losses differ
    return -(20 * np.log10(r) + alpha * r / 1e3)


def test_rewards_against_independent_computations():
    env = _env(steps=30)
    env.reset()
    task, physics = env.task, env.physics
    rs, rd = UsvAgentConfig(reward="rs"), UsvAgentConfig(reward="rd")
    covered_seen = set()
    for step in range(25):
        tgt = task.network.xy[task.network.target]
        if step == 0:  # first far from every target node, then over AUV 0's: R/S sees both
            grid = np.stack(np.meshgrid(np.arange(5, 200, 10.0), np.arange(5, 200, 10.0)),
                            -1).reshape(-1, 2)
            far = grid[np.argmax(np.min(np.linalg.norm(grid[:, None] - tgt, axis=2), 1))]
            physics.set_usv_position(far)
        if step == 12:
            physics.set_usv_position(tgt[0])
        env.step(np.zeros((2, 2)))
        usv = physics.usv_position()
        net = task.network
        d = np.hypot(*(net.xy[net.target] - usv[:2]).T)
        expect_rs = np.mean(d <= 25.0)
        assert usv_reward(task, rs) == pytest.approx(expect_rs, abs=1e-12)
        covered_seen.add(expect_rs)
        R = physics.data.ptr.xmat[physics.index.usv_body].reshape(3, 3)
        f = np.array([12e3, 14e3])
        snr = _snr_by_hand(usv, R, physics.auv_positions(), f)
        np.testing.assert_allclose(task.last_measurement.snr_db, snr, atol=1e-9)
        r = np.linalg.norm(physics.auv_positions() - (usv + R @ [0, 0, -0.3]), axis=1)
        # SNR_k - SNR_k(100 m): the same source, noise and DI, so only the losses differ
        expect_rd = np.mean((_snr_at_range(r, f) - _snr_at_range(100.0, f)) / 10.0)
        assert usv_reward(task, rd) == pytest.approx(expect_rd, abs=1e-9)
    assert {0.5} <= covered_seen and 0.0 in covered_seen  # both outcomes occurred


def test_rd_is_zero_right_above_at_cruise_depth_and_falls_with_range():
    from usvauv_mj.sensing.usbl import Usbl

    usbl = Usbl()
    f = np.array([12e3, 14e3])
    ref = usbl.noise_model(100.0, f)[0]
    from usvauv_mj.planning.usv_agent import snr_reward

    assert snr_reward(usbl.noise_model(100.0, f)[0], ref, 10.0) == pytest.approx(0.0)
    at_200 = snr_reward(usbl.noise_model(200.0, f)[0], ref, 10.0)
    # spherical spreading alone: -20 log10(2) dB = -0.602; Thorp adds ~0.1-0.2 dB per 100 m
    assert -0.65 < at_200 < -0.602


# -- the TorchRL environment --------------------------------------------------------------------
def test_torchrl_usv_env_interface_and_one_step_is_one_replan_interval():
    pytest.importorskip("torchrl")
    import torch
    from torchrl.envs.utils import check_env_specs

    from usvauv_mj.wrappers.torchrl_api import UsvAuvEnv
    from usvauv_mj.wrappers.torchrl_usv import UsvAgentEnv

    env = UsvAgentEnv(n_auvs=2, sea="extreme", seed=4, usv_reward="rd", episode_steps=35)
    assert env.n_agents == 1 and env.decision_steps == 10
    check_env_specs(env)
    auv = UsvAuvEnv(n_auvs=1, episode_steps=5)
    try:  # the same keys as the AUV environment's
        assert set(env.observation_spec.keys(True, True)) == set(
            auv.observation_spec.keys(True, True))
        assert set(env.done_spec.keys(True, True)) == set(auv.done_spec.keys(True, True))
    finally:
        auv.close()
    td = env.reset()
    t0 = env.task.step_count
    a = torch.tensor([[0.6, -0.2]])
    td["agents", "action"] = a
    gps = env.task.usv_view().gps_xy
    out = env.step(td)["next"]
    assert env.task.step_count - t0 == 10
    np.testing.assert_allclose(env.last_waypoint, gps + 25.0 * np.array([0.6, -0.2]),
                               atol=1e-5)
    np.testing.assert_allclose(env.task.usv_waypoint, env.last_waypoint)
    assert out["agents", "reward"].shape == (1, 1)
    assert float(out["agents", "reward"]) == pytest.approx(float(np.mean(env.last_rewards)),
                                                           abs=1e-6)
    td = env.rollout(10)  # 35 steps: 4 decisions, the last one cut short by the time limit
    assert td.shape[0] == 4 and bool(td["next", "truncated"][-1])
    assert not bool(td["next", "terminated"][-1])
    assert len(env.last_rewards) == 5
    assert env.task.episode_metrics()["steps"] == 35
    env.close()


def test_learned_planner_in_the_task_replays_the_training_environment(usv_actors):
    """The deployed planner (suite.load usv_planner='td3_rs') and the TorchRL environment it
    was trained in steer the USV identically when driven by the same actor."""
    pytest.importorskip("torchrl")
    import torch

    from usvauv_mj.policies.actors import load_actor
    from usvauv_mj.wrappers.torchrl_usv import UsvAgentEnv

    actor = load_actor(usv_actors["td3_rs"])
    env = UsvAgentEnv(n_auvs=2, seed=11, usv_reward="rs", episode_steps=40)
    td = env.reset()
    wps = []
    for _ in range(4):
        td["agents", "action"] = torch.as_tensor(
            actor(td["agents", "observation"].double().numpy()), dtype=torch.float32)
        td = env.step(td)["next"]
        wps.append(env.last_waypoint)
    usv_env = env.task.usv_true_xy.copy()
    env.close()

    from usvauv_mj.policies.resolve import resolve_policy

    policy, _ = resolve_policy("auto", 2, 11)
    dm = _env("td3_rs", steps=40, seed=11)
    ts = dm.reset()
    held = []
    while not ts.last():
        ts = dm.step(policy(ts))
        if dm.task.step_count % 10 == 1:  # decision d was taken at the start of step 10 d
            held.append(dm.task.usv_waypoint.copy())
    np.testing.assert_allclose(np.array(held), np.array(wps), atol=1e-4)  # float32 in the env
    np.testing.assert_allclose(dm.task.usv_true_xy, usv_env, atol=1e-2)


# -- planners by name -----------------------------------------------------------------------------
def test_missing_shipped_actor_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(manifest, "SHIPPED_USV_ACTORS",
                        {"td3_rs": str(tmp_path / "none.npz"), "td3_rd": str(tmp_path / "x")})
    with pytest.raises(FileNotFoundError, match="USV actor for planner 'td3_rs' not found"):
        _env("td3_rs")
    from usvauv_mj.apps import cli

    assert cli.main(["run", "--planner", "td3_rd", "--steps", "3", "--out",
                     str(tmp_path / "runs")]) == 2
    assert not (tmp_path / "runs").exists()  # refused before any folder


def test_wrong_actors_are_refused(tmp_path):
    from usvauv_mj.policies.manifest import SHIPPED_TD3_N2_EXTREME_FIM

    with pytest.raises(ValueError, match="not a USV actor"):
        _env("td3_rs", planner_kwargs={"actor": SHIPPED_TD3_N2_EXTREME_FIM})
    p = tmp_path / "rd.npz"
    save_actor(str(p), _usv_actor("rd"))
    with pytest.raises(ValueError, match="trained on reward 'rd'"):
        _env("td3_rs", planner_kwargs={"actor": str(p)})


def test_run_td3_planners_log_and_analyze_draws_the_comparison(usv_actors, tmp_path, capsys):
    from usvauv_mj.apps import analysis, cli
    from usvauv_mj.logging import read_log

    logs = []
    for planner in ("fim", "td3_rs", "td3_rd"):
        out = tmp_path / planner
        rc = cli.main(["run", "--planner", planner, "--steps", "25", "--seed", "200000",
                       "--out", str(out), "--no-progress", "--no-figures"])
        assert rc == 0, capsys.readouterr().err
        (log_path,) = out.glob("*/episode_000.mcap")
        log = read_log(log_path)
        assert log.complete and log.end["steps"] == 25
        assert log.start["task_config"]["usv_planner"] == planner
        assert log.start["policy"]["name"] == "td3"  # the shipped AUV policy in every run
        wps = {tuple(m["waypoint_m"]) for m in log.topic("/planning")}
        if planner != "fim":
            assert len(wps) >= 2  # the learned USV replanned (steps 0, 10, 20)
        logs.append(log_path)
    rep = analysis.analyze(logs, tmp_path / "fig11")
    assert [s.label for s in rep.summaries] == ["fim", "td3_rs", "td3_rd"]
    assert (tmp_path / "fig11" / "positioning_error.png").stat().st_size > 10_000


# -- training (training/: the same loop, env.agent = usv) ----------------------------------------
def test_tiny_usv_training_run_exports_a_usv_actor_and_resumes(tmp_path):
    pytest.importorskip("torchrl")
    import csv
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, MUJOCO_GL="disable", RL_LOGGING_LEVEL="WARNING", OMP_NUM_THREADS="1")
    out = str(tmp_path / "usv")
    args = ["--set", "env.agent=usv", "--set", "env.usv_reward=rd", "--steps-per-episode", "30",
            "--learning-starts", "4", "--checkpoint-every", "1", "--validate-every", "2",
            "--set", "logger.validation_episodes=1", "--set", "logger.validation_metric=usv_reward",
            "--set", "logger.tensorboard=false", "--set", "optim.utd_ratio=2", "--no-progress"]

    def train(*extra):
        proc = subprocess.run([sys.executable, "-m", "training.td3", *extra], env=env, cwd=root,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]

    train("--frames", "12", "--output-dir", out, *args)
    with open(os.path.join(out, "train.csv")) as f:
        rows = list(csv.DictReader(f))
    # 30 control steps = 3 USV decisions per episode: 4 episodes of 3 frames
    assert [r["frames"] for r in rows] == ["3", "6", "9", "12"]
    assert [r["steps"] for r in rows] == ["30"] * 4  # the AUV task ran its whole episode
    assert int(rows[-1]["updates"]) > 0 and rows[1]["val_usv_reward"] != ""
    actor = usv_agent.load_usv_actor(os.path.join(out, "actor.npz"), "td3_rd")
    assert actor.meta["agent"] == "usv" and actor.meta["auv_policy"] == "auto"
    dm = _env("td3_rd", steps=12, planner_kwargs={"actor": os.path.join(out, "actor.npz")})
    ts = dm.reset()
    while not ts.last():
        ts = dm.step(np.zeros((2, 2)))
    assert dm.task.episode_metrics()["steps"] == 12
    train("--resume", out, "--frames", "15")
    with open(os.path.join(out, "train.csv")) as f:
        assert [r["episode"] for r in csv.DictReader(f)] == ["1", "2", "3", "4", "5"]

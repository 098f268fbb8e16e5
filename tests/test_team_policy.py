"""The pieces of the shared-parameter learner (issue 15): the N-independent ``team``
observation, the target-frame action, shared actors, and the greedy-initialised actor."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from usvauv_mj.policies.actors import NumpyActor
from usvauv_mj.policies.resolve import ActorPolicy
from usvauv_mj.suite.actions import from_target_frame, to_target_frame
from usvauv_mj.suite.observations import (
    K_NEAREST,
    MATE_DIM,
    MATE_RANGE_M,
    OWN_DIM,
    team_dim,
    team_features,
)


def _slots_by_hand(xy, v, k, v_max):
    """The mate slots of AUV k, written out with plain loops (the oracle)."""
    mates = []
    for m in range(len(xy)):
        if m == k:
            continue
        dx, dy = xy[m][0] - xy[k][0], xy[m][1] - xy[k][1]
        d = math.sqrt(dx * dx + dy * dy)
        if d < MATE_RANGE_M:
            mates.append((d, m, dx, dy))
    mates.sort()
    out = [0.0] * (MATE_DIM * K_NEAREST)
    for j, (d, m, dx, dy) in enumerate(mates[:K_NEAREST]):
        out[j * MATE_DIM:(j + 1) * MATE_DIM] = [
            dx / d, dy / d, 1.0 - d / MATE_RANGE_M, (v[m][0] - v[k][0]) / v_max,
            (v[m][1] - v[k][1]) / v_max, 1.0]
    return out


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_team_features_match_a_hand_computation(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        xy = rng.uniform(0.0, 120.0, size=(n, 3))  # mates both within and beyond 60 m
        v = rng.normal(size=(n, 3))
        own = rng.normal(size=(n, OWN_DIM))
        got = team_features(own, xy, v, 0.8)
        assert got.shape == (n, team_dim())
        np.testing.assert_array_equal(got[:, :OWN_DIM], own)
        for k in range(n):
            np.testing.assert_allclose(got[k, OWN_DIM:], _slots_by_hand(xy, v, k, 0.8),
                                       atol=1e-12)


def test_a_lone_auv_and_one_whose_mates_are_far_see_the_same():
    own = np.ones((1, OWN_DIM))
    alone = team_features(own, np.zeros((1, 3)), np.zeros((1, 3)), 0.8)
    far = team_features(np.ones((3, OWN_DIM)),
                        np.array([[0, 0, 0], [MATE_RANGE_M + 1, 0, 0], [0, -200, 0.0]]),
                        np.ones((3, 3)), 0.8)
    np.testing.assert_array_equal(far[0], alone[0])


@pytest.fixture(scope="module")
def env3():
    from usvauv_mj import suite

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=3, sea="extreme", random=np.random.RandomState(3), episode_steps=40))
    yield env
    env.close()


def test_env_team_observation_is_state_without_the_mates_plus_slots(env3):
    from usvauv_mj.suite.usv_auv import V_MAX_M_S

    ts = env3.reset()
    for _ in range(5):
        ts = env3.step(np.tile([1.0, 0.3], (3, 1)))
    o = ts.observation
    assert o["team"].shape == (3, team_dim())
    # state = [the mates' relative positions 2(N-1), own part]; team = [own part, slots]
    np.testing.assert_allclose(o["team"][:, :OWN_DIM], o["state"][:, 2 * 2:], atol=1e-12)
    task = env3.task
    for k in range(3):
        np.testing.assert_allclose(
            o["team"][k, OWN_DIM:],
            _slots_by_hand(task.estimate[:, :2], task.velocity_estimate[:, :2], k, V_MAX_M_S),
            atol=1e-12)


def test_target_frame_zero_heading_is_the_greedy_policy(env3):
    from usvauv_mj.policies import GreedyPolicy

    ts = env3.reset()
    for _ in range(3):
        ts = env3.step(np.tile([0.5, -0.2], (3, 1)))
    o = ts.observation
    a = from_target_frame(np.tile([1.0, 0.0], (3, 1)), o["position_estimate"],
                          o["target_position"])
    np.testing.assert_allclose(a, GreedyPolicy(3)(ts), atol=1e-12)


def test_target_frame_round_trip_and_range():
    rng = np.random.default_rng(0)
    for _ in range(200):
        pos = rng.uniform(-500, 500, size=(4, 3))
        tgt = rng.uniform(-500, 500, size=(4, 2))
        a = rng.uniform(-1, 1, size=(4, 2))
        b = from_target_frame(a, pos, tgt)
        assert np.all(b >= -1.0) and np.all(b < 1.0)
        np.testing.assert_allclose(b[:, 0], a[:, 0])
        back = to_target_frame(b, pos, tgt)
        # the heading is an angle: compare on the circle
        np.testing.assert_allclose(np.cos(math.pi * back[:, 1]), np.cos(math.pi * a[:, 1]),
                                   atol=1e-9)
        np.testing.assert_allclose(np.sin(math.pi * back[:, 1]), np.sin(math.pi * a[:, 1]),
                                   atol=1e-9)
        # the absolute heading points delta away from the target's bearing
        beta = np.arctan2(tgt[:, 1] - pos[:, 1], tgt[:, 0] - pos[:, 0])
        np.testing.assert_allclose(np.cos(math.pi * b[:, 1]), np.cos(beta + math.pi * a[:, 1]),
                                   atol=1e-9)


def _weights(members, sizes, seed):
    rng = np.random.default_rng(seed)
    return [(rng.normal(size=(members, a, b)), rng.normal(size=(members, b)))
            for a, b in zip(sizes[:-1], sizes[1:], strict=True)]


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_a_shared_actor_acts_row_by_row_for_any_team_size(n):
    w = _weights(1, [5, 7, 2], 0)
    shared = NumpyActor(w, meta={"shared": True})
    x = np.random.default_rng(n).normal(size=(n, 5))
    got = shared(x)
    for k in range(n):
        h = np.maximum(x[k] @ w[0][0][0] + w[0][1][0], 0.0)
        np.testing.assert_allclose(got[k], np.tanh(h @ w[1][0][0] + w[1][1][0]), atol=1e-12)


def test_an_independent_actor_refuses_another_team_size():
    actor = NumpyActor(_weights(2, [5, 3, 2], 1))
    assert not actor.shared
    with pytest.raises(ValueError, match=r"expected \(2, 5\)"):
        actor(np.zeros((3, 5)))


def test_bad_meta_is_named():
    with pytest.raises(ValueError, match="observation = 'pixels'"):
        NumpyActor(_weights(1, [3, 2], 0), meta={"observation": "pixels"})
    with pytest.raises(ValueError, match="action_frame = 'body'"):
        NumpyActor(_weights(1, [3, 2], 0), meta={"action_frame": "body"})


def test_greedy_initialised_actor_drives_like_greedy_at_96_percent(env3):
    pytest.importorskip("torch")
    from training.config import Config, override
    from training.networks import make_actor, numpy_actor

    cfg = override(Config(), {"env": {"n_auvs": 3, "observation": "team",
                                      "action_frame": "target"},
                              "network": {"shared": True, "actor_init": "greedy"}})
    actor = ActorPolicy(numpy_actor(make_actor(cfg, team_dim()), cfg))
    assert actor.actor.shared and actor.actor.observation == "team"
    from usvauv_mj.policies import GreedyPolicy

    ts = env3.reset()
    for _ in range(4):
        ts = env3.step(np.tile([1.0, 0.1], (3, 1)))
    a = actor(ts)
    np.testing.assert_allclose(a[:, 0], 0.96, atol=1e-12)
    np.testing.assert_allclose(a[:, 1], GreedyPolicy(3)(ts)[:, 1], atol=1e-12)


def test_greedy_init_needs_the_target_frame():
    pytest.importorskip("torch")
    from training.config import Config, override

    with pytest.raises(ValueError, match="action_frame = 'target'"):
        override(Config(), {"network": {"actor_init": "greedy"}})
    with pytest.raises(ValueError, match="env.action_frame = 'body'"):
        override(Config(), {"network": {"actor_init": "greedy"},
                            "env": {"action_frame": "body"}})


def test_fold_agents_stacks_every_agents_transitions():
    torch = pytest.importorskip("torch")
    from training.replay import fold_agents

    n, b, d = 3, 5, 4
    obs = torch.arange(n * b * d, dtype=torch.float32).reshape(n, b, d)
    act = torch.randn(n, b, 2)
    rew = torch.randn(n, b, 1)
    nd = (torch.rand(1, b, 1) > 0.5).float()
    fo, fa, fr, fn, fd = fold_agents((obs, act, rew, obs + 1, nd))
    assert fo.shape == (1, n * b, d) and fd.shape == (1, n * b, 1)
    for k in range(n):
        np.testing.assert_array_equal(fo[0, k * b:(k + 1) * b].numpy(), obs[k].numpy())
        np.testing.assert_array_equal(fa[0, k * b:(k + 1) * b].numpy(), act[k].numpy())
        np.testing.assert_array_equal(fr[0, k * b:(k + 1) * b].numpy(), rew[k].numpy())
        np.testing.assert_array_equal(fd[0, k * b:(k + 1) * b].numpy(), nd[0].numpy())


def test_a_tiny_shared_run_exports_a_policy_for_every_team_size(tmp_path):
    pytest.importorskip("torchrl")
    from training import td3
    from usvauv_mj.policies.actors import load_actor

    out = tmp_path / "run"
    td3.main(["--frames", "120", "--steps-per-episode", "40", "--learning-starts", "40",
              "--n-auvs", "3", "--sync", "--no-progress", "--output-dir", str(out),
              "--set", "network.shared=true", "--set", 'env.observation="team"',
              "--set", 'env.action_frame="target"', "--set", 'network.actor_init="greedy"',
              "--set", "logger.validation_every_episodes=0", "--set", "logger.tensorboard=false"])
    actor = load_actor(str(out / "actor.npz"))
    assert actor.shared and actor.n_agents == 1 and actor.obs_dim == team_dim()
    assert actor.meta["n_auvs"] == 3 and actor.action_frame == "target"
    for n in (1, 2, 4):
        assert actor(np.zeros((n, team_dim()))).shape == (n, 2)
    # a .pt checkpoint evaluates as the same kind of actor (meta from the run's config)
    from training.evaluate import actor_from_path

    ck = actor_from_path(str(out / "checkpoints" / "last.pt"))
    assert (ck.shared, ck.observation, ck.action_frame, ck.meta["n_auvs"]) == (
        True, "team", "target", 3)


def test_compare_runs_blocks_by_hand(tmp_path, capsys):
    from training.compare_runs import main, summarise_run

    rows = [dict(episode=str(i + 1), ARPT=str(0.1 * i), SSN=str(i), collisions=str(2 * i),
                 terminated="True" if i == 2 else "False",
                 val_ARPT="0.5" if i == 3 else "", val_SSN="7" if i == 3 else "")
            for i in range(5)]
    b = summarise_run(rows, 4)
    assert [(x["first"], x["last"]) for x in b] == [(1, 4), (5, 5)]
    assert b[0]["ARPT"] == pytest.approx((0.0 + 0.1 + 0.2 + 0.3) / 4)
    assert b[0]["SSN"] == pytest.approx(1.5) and b[0]["collisions"] == pytest.approx(3.0)
    assert b[0]["early_ends"] == 1 and b[1]["early_ends"] == 0
    assert b[0]["validation"] == [(4, 0.5, 7.0)] and b[1]["validation"] == []
    path = tmp_path / "train.csv"
    import csv

    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    assert main([f"a run={path}", "--block", "4"]) == 0
    assert "| a run | 1–4 | +0.15 | 1.5 | 3.0 | 1 | 4: +0.50, 7.0 |" in capsys.readouterr().out
    assert main([f"x={tmp_path / 'missing.csv'}"]) == 2


def test_greedy_prior_actor_loss_is_td3_bc_toward_greedy():
    torch = pytest.importorskip("torch")
    import copy

    from training.config import Config, override
    from training.networks import GREEDY_TARGET_FRAME_ACTION
    from training.td3 import TD3

    cfg = override(Config(), {"env": {"n_auvs": 2, "observation": "team",
                                      "action_frame": "target"},
                              "network": {"shared": True},
                              "optim": {"prior": "greedy", "policy_delay": 1,
                                        "fused_adam": False}})
    torch.manual_seed(0)
    d = team_dim()
    learner = TD3(cfg, d)
    actor0 = copy.deepcopy(learner.actor)
    b = 32
    batch = (torch.randn(1, b, d), torch.rand(1, b, 2) * 2 - 1, torch.randn(1, b, 1),
             torch.randn(1, b, d), torch.ones(1, b, 1))
    out = learner.update(batch)
    with torch.no_grad():  # the critic after its step, the actor before its own
        pi = torch.tanh(actor0(batch[0]))
        q1 = learner.critic(torch.cat([batch[0], pi], -1), slice(0, 1))
        lam = cfg.optim.prior_alpha / q1.abs().mean()
        want = -lam * q1.mean() + ((pi - torch.tensor(GREEDY_TARGET_FRAME_ACTION)) ** 2).mean()
    assert float(out["actor_loss"]) == pytest.approx(float(want), rel=1e-5)


def test_paired_counts_wins_per_team_size_by_hand(tmp_path, capsys):
    import csv

    from training.paired import main, paired

    rows = []
    for n in (1, 2):
        for seed in range(4):
            rows.append(dict(policy="A", sea="extreme", N=str(n), seed=str(seed),
                             ARPT=str(seed * n), SSN="1", SDR_Mbps="0"))
            rows.append(dict(policy="B", sea="extreme", N=str(n), seed=str(seed),
                             ARPT=str(1.5 * n), SSN="2", SDR_Mbps="0"))
    # N = 2: A - B = 2*seed - 3 = -3, -1, 1, 3 -> 2 wins, mean 0, sample std sqrt(20/3)
    w, k, mu, sd = paired(rows, "A", "B", "extreme", "ARPT", 2)
    assert (w, k, mu) == (2, 4, 0.0) and sd == pytest.approx(math.sqrt(20 / 3))
    # all pairs: N = 1 adds seed - 1.5 -> wins at seeds 2, 3
    w, k, mu, _ = paired(rows, "A", "B", "extreme", "ARPT")
    assert (w, k, mu) == (4, 8, 0.0)
    path = tmp_path / "episodes.csv"
    with open(path, "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
    assert main([str(path), "--a", "A", "--b", "B", "--sea", "extreme", "--n-auvs", "1",
                 "2"]) == 0
    out = capsys.readouterr().out
    assert "| B | extreme | 2 | ARPT | 2 | 4 | +0.00 ± 2.58 |" in out
    assert "| B | extreme | 1 | SSN | 0 | 4 | -1.00 ± 0.00 |" in out


def test_actor_init_from_a_file_starts_from_its_weights_and_refuses_a_misfit(tmp_path):
    pytest.importorskip("torch")
    from training.config import Config, override
    from training.networks import make_actor, numpy_actor
    from usvauv_mj.policies.actors import load_actor
    from usvauv_mj.policies.manifest import SHIPPED_TD3_N2_EXTREME_FIM

    path = os.path.join(os.path.dirname(SHIPPED_TD3_N2_EXTREME_FIM), "td3_shared_extreme_fim.npz")
    base = {"env": {"n_auvs": 1, "observation": "team", "action_frame": "target"},
            "network": {"shared": True, "actor_init": path}}
    cfg = override(Config(), base)
    got = numpy_actor(make_actor(cfg, team_dim()), cfg)
    x = np.random.default_rng(0).standard_normal((4, team_dim()))
    np.testing.assert_allclose(got(x), load_actor(path)(x), atol=1e-6)
    # independent learners at N = 2 have two members: the shared file does not fit
    misfit = override(Config(), {**base, "env": {**base["env"], "n_auvs": 2},
                                 "network": {"shared": False, "actor_init": path}})
    with pytest.raises(ValueError, match=r"network.actor_init = .*layers"):
        make_actor(misfit, team_dim())
    other = override(Config(), {**base, "env": {"n_auvs": 1}})  # the state observation
    with pytest.raises(ValueError, match="its observation is 'team'; this run expects 'state'"):
        make_actor(other, 14)
    gone = override(Config(), {**base, "network": {"shared": True,
                                                   "actor_init": str(tmp_path / "x.npz")}})
    with pytest.raises(ValueError, match="no such file"):
        make_actor(gone, team_dim())
    with pytest.raises(ValueError, match="expected default, greedy or the path"):
        override(Config(), {"network": {"actor_init": "warm"}})


def test_action_profile_of_a_constant_actor_is_that_constant(tmp_path):
    """An actor whose output ignores its input (zero weights, bias = [atanh 0.8, atanh 0.1])
    profiles as v 0.8, θ 0.1 π = +18° in every band; at N = 1 no mate is ever near."""
    from training.action_profile import profile
    from usvauv_mj.policies.actors import save_actor

    w = [(np.zeros((1, team_dim(), 2)), np.array([[math.atanh(0.8), math.atanh(0.1)]]))]
    path = str(tmp_path / "const.npz")
    save_actor(path, NumpyActor(w, meta={"shared": True, "observation": "team",
                                         "action_frame": "target"}))
    rows = profile(path, n_auvs=1, sea="ideal", episodes=1, seed=100_000, steps=40)
    assert rows and sum(r["steps"] for r in rows) == 40
    for r in rows:
        assert not r["mate_near"]
        assert r["v"] == pytest.approx(0.8, abs=1e-6)
        assert r["theta"] == pytest.approx(0.1, abs=1e-6) == r["abs_theta"]
    with pytest.raises(ValueError, match="action_frame is 'absolute'"):
        save_actor(path, NumpyActor(w, meta={"shared": True, "observation": "team"}))
        profile(path, n_auvs=1, sea="ideal", episodes=1, seed=0, steps=5)

"""The shared TD3 actor that ``--policy auto`` runs for every N (issue 15; plain NumPy)."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from usvauv_mj import runner, suite
from usvauv_mj.policies import make_policy
from usvauv_mj.shipped_policies import MANIFEST
from usvauv_mj.suite.observations import team_dim
from usvauv_mj.suite.usv_auv import RewardWeights
from usvauv_mj.td3_policy import ActorPolicy, load_actor

PATH = os.path.join(os.path.dirname(MANIFEST), "td3_shared_extreme_fim.npz")


@pytest.fixture(scope="module")
def actor():
    return load_actor(PATH)


def test_the_shared_actor_matches_the_default_task(actor):
    m = actor.meta
    assert actor.shared and actor.n_agents == 1 and m["n_auvs"] == 4
    assert (m["algorithm"], m["sea"], m["usv_planner"]) == ("td3", "extreme", "fim")
    assert (actor.observation, actor.action_frame, actor.obs_dim) == ("team", "target",
                                                                       team_dim())
    assert m["reward"] == dataclasses.asdict(RewardWeights())  # trained on today's reward
    for n in (1, 2, 3, 4):
        _, desc = runner.make_run_policy("auto", n, 0)
        assert desc == f"td3 ({PATH})"


def _play(policy, n, seed, steps=300):
    env = suite.load("usv_auv", "data_collection",
                     task_kwargs=dict(n_auvs=n, sea="extreme", random=seed, episode_steps=steps))
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts))
    m = env.task.episode_metrics()
    m["failure"] = env.task.failure
    env.close()
    return m


@pytest.mark.parametrize("n", [1, 3])
def test_the_shared_actor_collects_at_any_team_size(actor, n):
    """Held-out seeds (training used 0, validation 100 000+, evaluation 200 000+)."""
    seeds = (314_159, 271_828)
    td3 = [_play(ActorPolicy(actor), n, s) for s in seeds]
    rnd = [_play(make_policy("random", n, seed=s), n, s) for s in seeds]
    assert all(m["failure"] is None for m in td3)
    assert sum(m["SSN"] for m in td3) >= sum(m["SSN"] for m in rnd) + 2 * n
    assert np.mean([m["ARPT"] for m in td3]) > np.mean([m["ARPT"] for m in rnd])

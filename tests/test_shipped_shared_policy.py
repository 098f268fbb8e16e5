"""The shared TD3 actors that ``--policy auto`` runs (issue 15; plain NumPy): episode 170 of
the N = 4 run for N = 1, 2 and its alpha = 1 branch at episode 240 for N = 3, 4."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.policies import make_policy, resolve
from usvauv_mj.policies.actors import load_actor
from usvauv_mj.policies.manifest import MANIFEST
from usvauv_mj.policies.resolve import ActorPolicy
from usvauv_mj.suite.observations import team_dim
from usvauv_mj.suite.usv_auv import RewardWeights

ASSETS = os.path.dirname(MANIFEST)
PATH = os.path.join(ASSETS, "td3_shared_extreme_fim.npz")
PATH_ALPHA1 = os.path.join(ASSETS, "td3_shared_alpha1_extreme_fim.npz")


@pytest.mark.parametrize("path, episode, served", [(PATH, 170, (1, 2)),
                                                   (PATH_ALPHA1, 240, (3, 4))])
def test_the_shared_actors_match_the_default_task(path, episode, served):
    a = load_actor(path)
    m = a.meta
    assert a.shared and a.n_agents == 1 and m["n_auvs"] == 4 and m["episode"] == episode
    assert (m["algorithm"], m["sea"], m["usv_planner"]) == ("td3", "extreme", "fim")
    assert (a.observation, a.action_frame, a.obs_dim) == ("team", "target", team_dim())
    assert m["reward"] == dataclasses.asdict(RewardWeights())  # trained on today's reward
    for n in served:
        _, desc = resolve.resolve_policy("auto", n, 0)
        assert desc == f"td3 ({path})"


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


@pytest.mark.parametrize("path, n", [(PATH, 1), (PATH_ALPHA1, 3)])
def test_the_shipped_actor_collects_at_its_team_sizes(path, n):
    """Held-out seeds (training used 0, validation 100 000+, evaluation 200 000+); each
    actor at a team size it was not trained at (both trained at N = 4)."""
    seeds = (314_159, 271_828)
    td3 = [_play(ActorPolicy(load_actor(path)), n, s) for s in seeds]
    rnd = [_play(make_policy("random", n, seed=s), n, s) for s in seeds]
    assert all(m["failure"] is None for m in td3)
    assert sum(m["SSN"] for m in td3) >= sum(m["SSN"] for m in rnd) + 2 * n
    assert np.mean([m["ARPT"] for m in td3]) > np.mean([m["ARPT"] for m in rnd])

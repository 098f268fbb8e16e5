"""The paper-configuration TD3 actor in ``usvauv_mj/assets`` (independent learners, N = 2;
trained with ``python -m training.td3``), kept as a reference.

These tests need neither torch nor the training extras: the actor is plain NumPy.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.policies import make_policy, resolve
from usvauv_mj.policies.actors import load_actor
from usvauv_mj.policies.manifest import SHIPPED_TD3_N2_EXTREME_FIM
from usvauv_mj.suite.usv_auv import RewardWeights, state_dim


@pytest.fixture(scope="module")
def actor():
    return load_actor(SHIPPED_TD3_N2_EXTREME_FIM)


def test_the_shipped_actor_matches_the_default_task(actor):
    meta = actor.meta
    assert (meta["algorithm"], meta["n_agents"], meta["sea"], meta["usv_planner"]) == (
        "td3", 2, "extreme", "fim")
    assert meta["reward"] == dataclasses.asdict(RewardWeights())  # trained on today's reward
    assert meta["obs_dim"] == state_dim(2)
    # the paper's independent learners: a reference since issue 15 (auto runs the shared
    # actor), still usable by path
    policy, desc = resolve.resolve_policy(SHIPPED_TD3_N2_EXTREME_FIM, 2, 0)
    assert desc == f"checkpoint {SHIPPED_TD3_N2_EXTREME_FIM}"


def _play(policy, seed, steps=300):
    env = suite.load("usv_auv", "data_collection",
                     task_kwargs=dict(n_auvs=2, sea="extreme", random=seed, episode_steps=steps))
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts))
    return env.task.episode_metrics()


def test_the_shipped_actor_collects_and_beats_random(actor):
    """Held-out seeds (training used 0, validation 100 000+, evaluation 200 000+)."""
    seeds = (314_159, 271_828)
    td3 = [_play(lambda ts: np.clip(actor(ts.observation["state"]), -1.0, 1.0), seed=s)
           for s in seeds]
    rnd = [_play(make_policy("random", 2, seed=s), seed=s) for s in seeds]
    assert sum(m["SSN"] for m in td3) >= sum(m["SSN"] for m in rnd) + 4
    assert np.mean([m["ARPT"] for m in td3]) > np.mean([m["ARPT"] for m in rnd])

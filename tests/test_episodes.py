"""The one deterministic episode loop (``training/episodes.py``) that evaluation
(``training/evaluate.py``) and validation during training (``training/validation.py``) share."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from training import evaluate
from training.episodes import play_episode
from usvauv_mj.policies import make_policy
from usvauv_mj.policies.actors import load_actor
from usvauv_mj.policies.resolve import ActorPolicy

ACTOR = "usvauv_mj/assets/td3_n2_extreme_fim.npz"
STEPS = 6
KEYS = ("ARPT", "SDR_Mbps", "EC_W", "SSN", "collisions", "border_violations")


def test_evaluation_and_validation_play_the_same_episodes():
    validation = pytest.importorskip("training.validation")  # needs torch
    from training.config import Config

    cfg = Config.defaults("td3")
    cfg = dataclasses.replace(cfg, env=dataclasses.replace(
        cfg.env, episode_steps=STEPS, usv_planner="fixed_center", sea="ideal"))
    lg = cfg.logger
    actor = load_actor(ACTOR)
    validated = validation.make_validator(cfg)(actor)
    rows = evaluate.evaluate(ActorPolicy(actor), cfg.env.n_auvs, "ideal", "fixed_center",
                             lg.validation_episodes, lg.validation_seed, STEPS)
    assert [r["seed"] for r in rows] == [lg.validation_seed + i
                                         for i in range(lg.validation_episodes)]
    assert all(r["steps"] == STEPS and r["failure"] == "" for r in rows)
    assert validated == {k: float(np.mean([r[k] for r in rows])) for k in KEYS}
    assert validated["EC_W"] > 0.0  # the AUVs moved: the comparison is of real episodes


def test_play_episode_options():
    env = evaluate._make_env(2, "ideal", "fixed_center", STEPS, None)
    greedy = make_policy("greedy", 2)
    full = play_episode(env, greedy, 7)
    assert full["steps"] == STEPS and full["failure"] is None and full["seed"] == 7
    assert play_episode(env, greedy, 7, no_failure="")["failure"] == ""
    cut = play_episode(env, greedy, 7, max_steps=2)
    assert cut["steps"] == 2
    assert play_episode(env, greedy, 7) == full  # a pure function of the seed

    random = make_policy("random", 2, seed=0)
    first = play_episode(env, random, 3, seed_policy=True)
    assert random.seed == 3
    play_episode(env, random, 4, seed_policy=True)
    assert play_episode(env, random, 3, seed_policy=True) == first  # its own stream per seed
    unseeded = make_policy("random", 2, seed=0)
    assert play_episode(env, unseeded, 3)["EC_W"] != first["EC_W"]  # seed_policy matters
    assert unseeded.seed == 0

"""The interfaces (Gymnasium, PettingZoo, TorchRL for the AUVs and for the USV, and the
dm_control environment underneath) misused the same way, answered the same way: a ``step``
with no episode running says "call reset()" (Gymnasium and TorchRL used to fail on
``reward = None`` after dm_control had silently started a new episode), and a non-finite or
out-of-range action is refused everywhere (the TorchRL wrappers used to clip it)."""

from __future__ import annotations

import numpy as np
import pytest

from usvauv_mj.wrappers import gymnasium_env, parallel_env
from usvauv_mj.wrappers.common import NO_EPISODE

try:
    import torch
    from tensordict import TensorDict

    from usvauv_mj.wrappers import torchrl_env
except ImportError:  # pragma: no cover - installed without torchrl
    torch = None

needs_torchrl = pytest.mark.skipif(torch is None, reason="torchrl not installed")
KW = dict(sea="ideal", usv_planner="fixed_center", seed=0, episode_steps=2)
BAD_ACTIONS = [([np.nan, 0.0], "NaN or inf"), ([np.inf, 0.0], "NaN or inf"),
               ([1.5, 0.0], r"outside \[-1, 1\]"), ([0.0, -1.01], r"outside \[-1, 1\]")]


class _Gym:
    def __init__(self):
        self.env = gymnasium_env(**KW)

    def reset(self):
        self.env.reset()

    def step(self, a):
        _, _, term, trunc, _ = self.env.step(np.asarray(a, np.float32))
        return term or trunc

    def steps(self):
        return self.env.unwrapped.task.step_count


class _PettingZoo:
    def __init__(self):
        self.env = parallel_env(n_auvs=2, **KW)

    def reset(self):
        self.env.reset()

    def step(self, a):
        _, _, term, trunc, _ = self.env.step({k: np.asarray(a, np.float32)
                                              for k in self.env.possible_agents})
        return any(term.values()) or any(trunc.values())

    def steps(self):
        return self.env.task.step_count


class _TorchRL:
    def __init__(self, usv: bool = False):
        if usv:
            from usvauv_mj.wrappers.torchrl_usv import UsvAgentEnv

            self.env = UsvAgentEnv(n_auvs=1, sea="ideal", seed=0, episode_steps=12,
                                   auv_policy="greedy")
        else:
            self.env = torchrl_env(n_auvs=2, **KW)

    def reset(self):
        self.env.reset()

    def step(self, a):
        n = self.env.n_agents
        td = TensorDict({"agents": TensorDict(
            {"action": torch.tensor([a] * n, dtype=torch.float32)}, batch_size=[n])},
            batch_size=[])
        return bool(self.env.step(td)["next", "done"].item())

    def steps(self):
        return self.env.task.step_count


def _interfaces():
    out = [pytest.param(_Gym, id="gymnasium"), pytest.param(_PettingZoo, id="pettingzoo")]
    out += [pytest.param(_TorchRL, id="torchrl", marks=needs_torchrl),
            pytest.param(lambda: _TorchRL(usv=True), id="torchrl_usv", marks=needs_torchrl)]
    return out


@pytest.mark.parametrize("make", _interfaces())
def test_a_step_without_an_episode_says_call_reset(make):
    w = make()
    with pytest.raises(ValueError, match="call reset"):  # before the first reset
        w.step([0.5, 0.0])
    w.reset()
    done = False
    for _ in range(5):
        done = w.step([0.5, 0.0])
        if done:
            break
    assert done
    steps = w.steps()
    with pytest.raises(ValueError) as err:  # after the end: no silent new episode
        w.step([0.5, 0.0])
    assert str(err.value) == NO_EPISODE and w.steps() == steps
    w.reset()
    w.step([0.5, 0.0])  # a reset starts the next one


@pytest.mark.parametrize("make", _interfaces())
@pytest.mark.parametrize("action,message", BAD_ACTIONS, ids=["nan", "inf", "above", "below"])
def test_a_bad_action_is_refused_by_every_interface(make, action, message):
    w = make()
    w.reset()
    with pytest.raises(ValueError, match=message):
        w.step(action)
    assert w.steps() == 0  # refused before anything moved
    w.step([1.0, -1.0])  # the bounds themselves are valid


@pytest.mark.parametrize("action,message", BAD_ACTIONS, ids=["nan", "inf", "above", "below"])
def test_the_dm_control_environment_refuses_the_same_actions(action, message):
    from usvauv_mj.wrappers.common import make_dm_env

    env = make_dm_env(n_auvs=1, **KW)
    env.reset()
    with pytest.raises(ValueError, match=message):
        env.step(np.array([action]))

"""Gymnasium, PettingZoo and TorchRL views of the task: their frameworks' own API checkers,
determinism, termination vs truncation, and TorchRL in ParallelEnv and a multi-process
collector."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest

from usvauv_mj.suite.usv_auv import state_dim
from usvauv_mj.wrappers import GYMNASIUM_ID, make_dm_env, parallel_env, torchrl_env

gymnasium = pytest.importorskip("gymnasium")

# gymnasium's checker warns that an unbounded Box is "probably too low/high": the state has
# no hard bounds (velocities, relative positions), so those two warnings are expected
_INF_BOUNDS = r".*Box observation space (minimum|maximum) value is"


def _fail_on_warnings():
    ctx = warnings.catch_warnings()
    ctx.__enter__()
    warnings.simplefilter("error")
    warnings.filterwarnings("ignore", message=_INF_BOUNDS)
    return ctx


# -- Gymnasium ---------------------------------------------------------------------------------
def test_gymnasium_env_is_registered_and_passes_check_env():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(GYMNASIUM_ID, sea="extreme", usv_planner="fim", seed=0,
                         episode_steps=5)
    assert env.spec.id == "usvauv_mj/DataCollection-v0"
    assert env.observation_space == gymnasium.spaces.Box(-np.inf, np.inf, (state_dim(1),),
                                                         np.float32)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    ctx = _fail_on_warnings()
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        ctx.__exit__(None, None, None)
    env.close()


def test_gymnasium_time_limit_truncates_and_a_failure_terminates():
    env = gymnasium.make(GYMNASIUM_ID, sea="ideal", seed=3, episode_steps=4)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == (14,) and "servicing" in info
    flags = []
    for _ in range(4):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        assert isinstance(reward, float)
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        flags.append((terminated, truncated))
    assert flags == [(False, False)] * 3 + [(False, True)]
    assert info["failure"] is None and info["metrics"]["steps"] == 4

    env.reset(seed=3)
    u = env.unwrapped
    p = u.dm_env.physics.auv_positions()
    p[0, 0] = -60.0  # 60 m west of the area: a failure
    u.dm_env.physics.set_auv_positions(p)
    obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert terminated and not truncated
    assert "left the area" in info["failure"] and reward <= -100.0
    env.close()


def test_gymnasium_reset_seed_is_deterministic_and_seeds_differ():
    env = gymnasium.make(GYMNASIUM_ID, sea="extreme", seed=0, episode_steps=10)
    a = np.array([0.5, -0.25], np.float32)

    def roll(seed):
        obs = [env.reset(seed=seed)[0]]
        obs += [env.step(a)[0] for _ in range(3)]
        return np.stack(obs)

    first, again, other = roll(11), roll(11), roll(12)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    env.close()


def test_gymnasium_refuses_bad_arguments():
    with pytest.raises(ValueError, match="n_auvs = 2"):
        gymnasium.make(GYMNASIUM_ID, n_auvs=2)
    with pytest.raises(ValueError, match="render_mode = 'ansi'"):
        gymnasium.make(GYMNASIUM_ID, render_mode="ansi")
    with pytest.raises(ValueError, match="unknown sea 'stormy'"):
        gymnasium.make(GYMNASIUM_ID, sea="stormy")
    env = gymnasium.make(GYMNASIUM_ID, sea="ideal", seed=0).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError):
        env.step(np.array([2.0, 0.0]))  # outside [-1, 1]: the task refuses it
    env.close()


_RENDER_CHILD = """
import numpy as np, gymnasium, usvauv_mj
from gymnasium.utils.env_checker import check_env
from usvauv_mj.wrappers import parallel_env
env = gymnasium.make("usvauv_mj/DataCollection-v0", sea="ideal", seed=0, episode_steps=4,
                     render_mode="rgb_array", render_kwargs=dict(height=120, width=160))
check_env(env.unwrapped)  # its render check included
env.reset(seed=0)
frame = env.render()
assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 0
pz = parallel_env(n_auvs=2, sea="ideal", seed=0, render_mode="rgb_array",
                  render_kwargs=dict(height=90, width=120))
pz.reset(seed=0)
assert pz.render().shape == (90, 120, 3)
print("rendered")
"""


def test_gymnasium_and_pettingzoo_render_rgb_arrays():
    """In a child process with a headless GL backend (dm_control fixes it at import)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    pytest.importorskip("pettingzoo")
    root = Path(__file__).resolve().parents[1]
    errors = []
    for backend in ("egl", "osmesa"):
        env = dict(os.environ, MUJOCO_GL=backend, PYTHONPATH=str(root))
        if backend == "osmesa":
            env["PYOPENGL_PLATFORM"] = "osmesa"
        r = subprocess.run([sys.executable, "-W", "ignore", "-c", _RENDER_CHILD], env=env,
                           cwd=root, capture_output=True, text=True, timeout=300)
        if r.returncode == 0:
            assert "rendered" in r.stdout
            return
        errors.append(f"{backend}: {r.stderr[-600:]}")
    if any("AssertionError" in e or "check_env" in e for e in errors):
        raise AssertionError("\n".join(errors))
    pytest.skip("no headless OpenGL backend (sh scripts/headless-gl.sh): " + " | ".join(errors))


# -- PettingZoo --------------------------------------------------------------------------------
@pytest.mark.parametrize("n_auvs", [1, 2, 3, 4])
def test_pettingzoo_parallel_api_and_seed_tests(n_auvs):
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    make = functools.partial(parallel_env, n_auvs=n_auvs, sea="extreme", usv_planner="fim",
                             seed=0, episode_steps=6)
    env = make()
    assert env.possible_agents == [f"auv{k}" for k in range(n_auvs)]
    ctx = _fail_on_warnings()
    try:
        parallel_api_test(env, num_cycles=10)
        parallel_seed_test(make, num_cycles=10)
    finally:
        ctx.__exit__(None, None, None)
    env.close()


def test_pettingzoo_per_agent_rewards_and_team_end():
    pytest.importorskip("pettingzoo")
    env = parallel_env(n_auvs=2, sea="ideal", usv_planner="fixed_center", seed=5,
                       episode_steps=3)
    ref = make_dm_env(n_auvs=2, sea="ideal", usv_planner="fixed_center", seed=5,
                      episode_steps=3)
    obs, infos = env.reset()
    ts = ref.reset()
    np.testing.assert_array_equal(obs["auv1"], ts.observation["state"][1].astype(np.float32))
    actions = {"auv0": np.array([1.0, 0.5], np.float32), "auv1": np.array([-1.0, 0.0],
                                                                           np.float32)}
    for step in range(3):
        obs, rew, term, trunc, infos = env.step(actions)
        ts = ref.step(np.stack([actions["auv0"], actions["auv1"]]).astype(np.float64))
        assert [rew["auv0"], rew["auv1"]] == pytest.approx(list(ts.reward))
        assert rew["auv0"] != rew["auv1"]
        assert trunc == {"auv0": step == 2, "auv1": step == 2}
        assert term == {"auv0": False, "auv1": False}
    assert env.agents == [] and infos["auv0"]["metrics"]["steps"] == 3
    with pytest.raises(ValueError, match="reset"):
        env.step(actions)
    env.reset(seed=1)
    with pytest.raises(ValueError, match="expected exactly"):
        env.step({"auv0": actions["auv0"]})
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env(n_auvs=1, render_mode="human")
    env.close()
    ref.physics.hydro.close()


# -- TorchRL -----------------------------------------------------------------------------------
torch = pytest.importorskip("torch")


@pytest.mark.parametrize("n_auvs", [1, 2, 3, 4])
def test_torchrl_check_env_specs_and_per_agent_done_keys(n_auvs):
    pytest.importorskip("torchrl")
    from torchrl.envs.utils import check_env_specs

    env = torchrl_env(n_auvs=n_auvs, sea="extreme", usv_planner="fim", seed=0,
                      episode_steps=4)
    check_env_specs(env)
    td = env.rollout(6, break_when_any_done=False)
    assert td["agents", "observation"].shape == (6, n_auvs, state_dim(n_auvs))
    nxt = td["next"]
    for key in ("done", "terminated", "truncated"):
        assert nxt["agents", key].shape == (6, n_auvs, 1)
        assert torch.equal(nxt["agents", key], nxt[key][:, None, :].expand(6, n_auvs, 1))
    # the time limit (step 4) is a truncation, not a termination
    assert nxt["truncated"][:, 0].tolist() == [False, False, False, True, False, False]
    assert not nxt["terminated"].any()
    env.close()


def test_torchrl_losses_read_the_per_agent_done_keys_without_a_copy():
    """TorchRL's TD3Loss over MultiAgentMLP, with the ``agents`` group's keys, as in its MARL
    examples: no done key has to be copied by hand."""
    pytest.importorskip("torchrl")
    from torchrl.modules import MultiAgentMLP
    from torchrl.modules.tensordict_module import Actor, ValueOperator
    from torchrl.objectives import TD3Loss

    env = torchrl_env(n_auvs=2, sea="ideal", seed=0, episode_steps=3)
    n, d = env.n_agents, env.obs_dim
    actor = Actor(torch.nn.Sequential(
        MultiAgentMLP(d, 2, n, centralised=False, share_params=False, depth=1, num_cells=16),
        torch.nn.Tanh()), in_keys=[("agents", "observation")], out_keys=[("agents", "action")],
        spec=env.full_action_spec["agents", "action"])

    class Critic(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.net = MultiAgentMLP(d + 2, 1, n, centralised=False, share_params=False,
                                     depth=1, num_cells=16)

        def forward(self, obs, act):
            return self.net(torch.cat([obs, act], -1))

    critic = ValueOperator(Critic(), in_keys=[("agents", "observation"), ("agents", "action")],
                           out_keys=[("agents", "state_action_value")])
    loss = TD3Loss(actor_network=actor, qvalue_network=critic,
                   action_spec=env.full_action_spec["agents", "action"], num_qvalue_nets=2)
    loss.set_keys(action=("agents", "action"), reward=("agents", "reward"), done=("agents", "done"),
                  terminated=("agents", "terminated"), priority=("agents", "td_error"),
                  state_action_value=("agents", "state_action_value"))
    td = env.rollout(3, policy=actor, break_when_any_done=False)
    out = loss(td)
    total = out["loss_actor"] + out["loss_qvalue"]
    assert torch.isfinite(total)
    total.backward()
    env.close()


def _make_env_n2():
    return torchrl_env(n_auvs=2, sea="ideal", usv_planner="fixed_center", seed=0,
                       episode_steps=5)


def test_torchrl_env_runs_in_a_parallel_env():
    pytest.importorskip("torchrl")
    from torchrl.envs import ParallelEnv

    penv = ParallelEnv(2, _make_env_n2, mp_start_method="spawn")
    try:
        penv.set_seed(0)
        td = penv.rollout(7, break_when_any_done=False)
        assert td.batch_size == (2, 7)
        assert td["next", "agents", "reward"].shape == (2, 7, 2, 1)
        assert torch.isfinite(td["next", "agents", "reward"]).all()
        # each worker truncates at its own step 5 and is reset by the ParallelEnv
        assert td["next", "truncated"][:, :, 0].sum().item() == 2
        assert td["next", "agents", "truncated"][:, 4].all()
        # the two workers got different seeds: different observations
        assert not torch.equal(td[0]["agents", "observation"], td[1]["agents", "observation"])
    finally:
        penv.close()


def test_torchrl_env_runs_in_a_multi_process_collector():
    pytest.importorskip("torchrl")
    from torchrl.collectors import MultiSyncCollector

    collector = MultiSyncCollector([_make_env_n2, _make_env_n2], policy=None,
                                   frames_per_batch=8, total_frames=16)
    try:
        batches = list(collector)
    finally:
        collector.shutdown()
    assert len(batches) == 2
    for b in batches:
        assert b.numel() == 8
        assert torch.isfinite(b["next", "agents", "reward"]).all()
        assert (b["agents", "action"].abs() <= 1).all()


# -- torch threads -----------------------------------------------------------------------------
def _fresh_python(code: str, **env_changes):
    """``code`` in a new interpreter without the thread variables (plus ``env_changes``)."""
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "USVAUV_MJ_TORCH_THREADS")}
    env.update(PYTHONPATH=root, MUJOCO_GL="disable", **env_changes)
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=300, cwd=root)


_BUILD = ("import torch\n"
          "torch.set_num_threads(2)\n"
          "from usvauv_mj.wrappers import torchrl_env\n"
          "{before}"
          "env = torchrl_env(n_auvs=1, sea='ideal', seed=0, episode_steps=2)\n"
          "a = torch.get_num_threads()\n"
          "torch.set_num_threads(3)  # chosen after the first environment: kept\n"
          "env2 = torchrl_env(n_auvs=1, sea='ideal', seed=1, episode_steps=2)\n"
          "print(a, torch.get_num_threads())\n")


@pytest.mark.parametrize("before, env_changes, expect", [
    ("", {}, ["1", "3"]),  # no variable: the first environment sets one thread
    ("", {"USVAUV_MJ_TORCH_THREADS": "keep"}, ["2", "3"]),
    ("", {"OMP_NUM_THREADS": "2"}, ["2", "3"]),
    ("from usvauv_mj.threads import set_torch_threads\nset_torch_threads(2)\n", {},
     ["2", "3"]),  # what training/ does with optim.num_threads
])
def test_the_torchrl_env_sets_one_torch_thread_unless_chosen(before, env_changes, expect):
    pytest.importorskip("torchrl")
    out = _fresh_python(_BUILD.format(before=before), **env_changes)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split() == expect, out.stderr[-3000:]


def test_the_gymnasium_env_sets_torch_threads_only_when_torch_is_imported():
    code = ("import sys\n"
            "import gymnasium, usvauv_mj\n"
            "env = gymnasium.make('usvauv_mj/DataCollection-v0', sea='ideal', seed=0)\n"
            "print('torch' in sys.modules)\n"
            "import torch\n"
            "torch.set_num_threads(2)\n"
            "env2 = gymnasium.make('usvauv_mj/DataCollection-v0', sea='ideal', seed=1)\n"
            "print(torch.get_num_threads())\n")
    pytest.importorskip("torch")
    out = _fresh_python(code)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split() == ["False", "1"], out.stderr[-3000:]

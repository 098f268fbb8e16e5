"""Training scripts (``training/``): the TorchRL env, the batched learners, and smoke runs of
``td3.py``/``ddpg.py``/``sac.py`` with a tiny budget, resume and evaluation."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

try:  # the training extras (torch, torchrl) are optional; the shipped policy needs neither
    import torch
    import torchrl  # noqa: F401

    from training import cli, config, convergence, envs, networks, replay
except ImportError:  # pragma: no cover - installed without the training extras
    torch = cli = None

needs_torch = pytest.mark.skipif(cli is None, reason="training extras not installed")

ENV = dict(os.environ, MUJOCO_GL="disable", RL_LOGGING_LEVEL="WARNING", OMP_NUM_THREADS="1")
TINY = ["--steps-per-episode", "50", "--learning-starts", "64", "--checkpoint-every", "1",
        "--validate-every", "2", "--set", "logger.validation_episodes=1",
        "--set", "logger.tensorboard=false", "--no-progress"]


def run_script(name: str, *args: str) -> subprocess.CompletedProcess:
    module = "training." + name.removesuffix(".py")  # the scripts are modules of the package
    proc = subprocess.run([sys.executable, "-m", module, *args], env=ENV,
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def read_csv(path: str) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def test_an_exported_actor_loads_without_torch_and_acts(tmp_path):
    from usvauv_mj.policies.actors import NumpyActor, save_actor

    rng = np.random.default_rng(0)
    sizes = [8, 128, 128, 128, 2]
    weights = [(rng.normal(scale=0.1, size=(2, a, b)), np.zeros((2, b)))
               for a, b in zip(sizes[:-1], sizes[1:], strict=True)]
    path = tmp_path / "actor.npz"
    save_actor(str(path), NumpyActor(weights, meta={"algorithm": "td3", "sea": "extreme",
                                                     "usv_planner": "fim"}))
    code = ("import sys, numpy as np; sys.modules['torch'] = None\n"
            "from usvauv_mj.policies.actors import load_actor\n"
            f"a = load_actor({str(path)!r})\n"
            "assert a.meta['algorithm'] == 'td3' and a.meta['sea'] == 'extreme'\n"
            "assert a.meta['usv_planner'] == 'fim' and a.n_agents == 2\n"
            "x = a(np.random.default_rng(0).standard_normal((2, 8)))\n"
            "assert x.shape == (2, 2) and np.all(np.abs(x) <= 1)\n")
    proc = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True,
                          text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 0, proc.stderr


@needs_torch
@pytest.mark.parametrize("n_auvs", [1, 2])
def test_torchrl_env_passes_check_env_specs(n_auvs):
    from torchrl.envs.utils import check_env_specs

    env = envs.make_env(config.EnvConfig(n_auvs=n_auvs, episode_steps=5), seed=0)
    check_env_specs(env)
    td = env.rollout(8, break_when_any_done=False)
    assert td["agents", "observation"].shape == (8, n_auvs, 14 + 2 * (n_auvs - 1))
    assert td["next", "agents", "reward"].shape == (8, n_auvs, 1)
    # the time limit is a truncation (LAST with discount 1), not a termination
    assert td["next", "truncated"][4].item() and not td["next", "terminated"][4].item()


@needs_torch
def test_numpy_actor_matches_torch_ensemble_and_round_trips(tmp_path):
    from usvauv_mj.policies.actors import load_actor

    cfg = config.Config()
    actor = networks.make_actor(cfg, 8)
    s = torch.randn(2, 5, 8)
    want = torch.tanh(actor(s)).detach().numpy()
    na = networks.numpy_actor(actor, cfg)
    got = np.stack([na(s[:, i].numpy()) for i in range(5)], axis=1)
    np.testing.assert_allclose(got, want, atol=1e-5)
    path = str(tmp_path / "a.npz")
    networks.export_actor(actor, cfg, path)
    back = load_actor(path)
    np.testing.assert_allclose(back(s[:, 0].numpy()), want[:, 0], atol=1e-5)
    assert back.meta["algorithm"] == "td3" and back.n_agents == 2
    # the reward it was trained on travels with it
    import dataclasses

    from usvauv_mj.suite.usv_auv import RewardWeights

    assert back.meta["reward"] == dataclasses.asdict(RewardWeights())
    cfg = config.override(cfg, {"env": {"reward": {"energy": 1e-4}}})
    networks.export_actor(actor, cfg, path)
    assert load_actor(path).meta["reward"]["energy"] == 1e-4


def test_config_refuses_a_bad_reward_override():
    with pytest.raises(ValueError, match="env.reward"):
        cli.make_config("td3", ["--set", 'env.reward={"speed": 1}'])
    with pytest.raises(ValueError, match="collision_range_m"):
        cli.make_config("td3", ["--set", 'env.reward={"collision_range_m": -1}'])
    cfg, _ = cli.make_config("td3", ["--set", 'env.reward={"energy": -1}'])  # any sign
    assert cfg.env.reward == {"energy": -1}
    cfg, _ = cli.make_config("td3", ["--set", 'env.reward={"approach": "distance"}'])
    assert cfg.env.reward == {"approach": "distance"}


@needs_torch
def test_ensemble_members_are_independent():
    """The gradient of agent 0's loss never reaches agent 1's parameters."""
    net = networks.EnsembleMLP(2, 4, [8, 8], 1)
    net(torch.randn(2, 3, 4))[0].sum().backward()
    for layer in net.layers:
        assert layer.weight.grad[1].abs().max() == 0 and layer.weight.grad[0].abs().max() > 0


@needs_torch
def test_convergence_monitor_follows_the_paper_rule():
    paper = dict(SDR_Mbps=0.2, EC_W=0.2, ARPT=0.2)  # one threshold for all (the paper's)
    flat = convergence.ConvergenceMonitor(window=25, slopes=paper, patience=50)
    rng = np.random.default_rng(0)
    for ep in range(1, 200):
        flat.update(ep, dict(SDR_Mbps=5 + 0.01 * rng.standard_normal(), EC_W=100.0,
                             ARPT=-60.0))
    assert flat.converged_at == 2 * 25 - 1 + 50 - 1
    ramp = convergence.ConvergenceMonitor(window=25, slopes=paper, patience=50)
    for ep in range(1, 200):
        ramp.update(ep, dict(SDR_Mbps=5.0, EC_W=100.0, ARPT=-100.0 + 0.5 * ep))
    assert ramp.converged_at is None


@needs_torch
def test_replay_buffer_state_round_trip():
    buf = replay.ReplayBuffer(10, 2, 3, 2, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        buf.extend(rng.standard_normal((4, 2, 3)), rng.standard_normal((4, 2, 2)),
                   rng.standard_normal((4, 2)), rng.standard_normal((4, 2, 3)), np.zeros(4))
    other = replay.ReplayBuffer(10, 2, 3, 2, seed=1)
    other.load_state_dict(buf.state_dict())
    for a, b in zip(buf.sample(5), other.sample(5), strict=True):
        assert torch.equal(a, b)
    assert other.size == 10 and other.ptr == 2


@needs_torch
def test_td3_smoke_resume_exact_and_evaluate(tmp_path):
    """200 frames in one go == 100 frames, killed, resumed to 200 (async collector)."""
    full, part = str(tmp_path / "full"), str(tmp_path / "part")
    run_script("td3.py", "--frames", "200", "--output-dir", full, *TINY)
    run_script("td3.py", "--frames", "100", "--output-dir", part, *TINY)
    ck = torch.load(os.path.join(part, "checkpoints", "last.pt"), weights_only=False)
    assert ck["counters"]["episodes"] == 2 and ck["counters"]["frames"] == 100
    # the last chunk's updates are still owed (they run while the next chunk is collected)
    assert ck["counters"]["updates"] + ck["counters"]["owed"] == 100 - 64
    run_script("td3.py", "--resume", part, "--frames", "200")
    rows_full = read_csv(os.path.join(full, "train.csv"))
    rows_part = read_csv(os.path.join(part, "train.csv"))
    assert [r["episode"] for r in rows_part] == ["1", "2", "3", "4"]
    for a, b in zip(rows_full, rows_part, strict=True):
        for k in ("frames", "updates", "return", "SSN", "sigma", "critic_loss", "actor_loss",
                  "val_ARPT", "agent_returns", "reward_target_distance", "reward_energy"):
            assert a[k] == b[k], (k, a[k], b[k])
    assert all(math.isfinite(float(r["critic_loss"])) for r in rows_full[2:])
    assert all(math.isfinite(float(r["actor_loss"])) for r in rows_full[2:])
    s_full = json.load(open(os.path.join(full, "summary.json")))
    s_part = json.load(open(os.path.join(part, "summary.json")))
    assert s_full["updates"] == s_part["updates"] == 200 - 64
    # the learning phase's own accounting: every learning chunk, the updates run during it
    ph = s_full["loop_phases"]
    assert ph["frames"] == s_full["learning_frames"] and ph["chunks"] >= 1
    assert 0 < ph["updates"] <= s_full["updates"] and ph["env_cpu_s"] > 0
    a = np.load(os.path.join(full, "actor.npz"))
    b = np.load(os.path.join(part, "actor.npz"))
    for k in a.files:
        if k != "meta":
            np.testing.assert_array_equal(a[k], b[k])
    out = run_script("evaluate.py", "--runs", full, "--scripted", "greedy", "--seas", "extreme",
                     "--episodes", "1", "--steps", "20", "--out", str(tmp_path / "eval"))
    assert "| TD3 (ESC-trained) best-val ep " in out.stdout and "| greedy |" in out.stdout
    table = read_csv(str(tmp_path / "eval" / "table.csv"))
    assert len(table) == 2 and table[0]["policy"].startswith("TD3 (ESC-trained) best-val")
    assert table[1]["policy"] == "greedy" and table[0]["sea"] == "ESC"


@needs_torch
@pytest.mark.parametrize("script", ["ddpg.py", "sac.py"])
def test_ddpg_and_sac_smoke(tmp_path, script):
    out = str(tmp_path / "run")
    run_script(script, "--frames", "150", "--output-dir", out, "--sync", *TINY)
    rows = read_csv(os.path.join(out, "train.csv"))
    assert len(rows) == 3 and rows[-1]["updates"] == str(150 - 64 - 50)
    assert math.isfinite(float(rows[-1]["critic_loss"]))
    assert math.isfinite(float(rows[-1]["actor_loss"]))
    assert os.path.exists(os.path.join(out, "checkpoints", "last.pt"))
    assert os.path.exists(os.path.join(out, "actor.npz"))


@needs_torch
@pytest.mark.slow
def test_bench_train_prints_a_projection():
    out = run_script("bench_train.py", "--frames", "200", "--rounds", "1")
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["rounds"] == 1 and res["loop_over_bare_physics_per_round"] == [
        res["loop_over_bare_physics"]]
    assert res["steps_per_s"] > 0 and res["projected_minutes_paper_protocol"] > 0
    # the baseline bound: the loop cannot beat the slower of its two parts alone
    floor = min(res["env_steps_per_s_alone"], res["updates_per_s_alone"])
    assert res["floor_minutes_paper_protocol"] == pytest.approx(450_000 / floor / 60, abs=0.06)
    assert res["projected_minutes_paper_protocol"] >= res["floor_minutes_paper_protocol"] * 0.5
    assert "baseline: the slower part alone" in out.stdout
    # the bare physics and the update's baselines are measured in the same run
    assert res["loop_over_bare_physics"] == pytest.approx(
        res["steps_per_s"] / res["bare_physics_steps_per_s"], rel=0.01)
    assert res["ms_per_update"] == pytest.approx(1e3 / res["updates_per_s_alone"], rel=0.01)
    assert res["reference_ms_per_update"] > 0 and res["products_ms_per_update"] > 0
    # TD3: 14 products per critic update, 16 more per actor step (every second update)
    assert res["products_per_update"] == 22
    assert res["loop_steps_per_s_at_env_target"] > 0
    assert "for the previous update (ratio" in out.stdout and "bare physics (MuJoCo" in out.stdout
    # the parts at once bound the loop too; the loop's phases; both processes' threads
    assert res["both_floor_steps_per_s"] == pytest.approx(
        1e3 / max(res["both_env_ms_per_step"], res["both_update_ms"]), rel=0.01)
    assert res["loop_over_both_floor"] == pytest.approx(
        res["steps_per_s"] / res["both_floor_steps_per_s"], abs=0.01)
    assert res["loop_env_cpu_ms_per_step"] > 0 and res["loop_update_cpu_ms"] > 0
    assert res["collector_threads"]["torch_threads"] == 1
    assert res["learner_threads"]["torch_threads"] == 1
    assert "both parts at once" in out.stdout and "in the loop, per step" in out.stdout

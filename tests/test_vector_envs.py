"""Gymnasium's vector API on the registered environments: ``gymnasium.make_vec`` in one
process (``sync``) and one process per environment (``async``) steps each environment exactly
as the environment alone, through its own seeded reset, its episode's end and Gymnasium's
autoreset."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import usvauv_mj  # noqa: E402,F401  (registers the environments)

EPISODE_STEPS = 4
STEPS = 10  # two episodes of 4 steps, each followed by its autoreset step
SEEDS = (3, 7)


def _actions(action_shape: tuple[int, ...]) -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform(-1.0, 1.0, (STEPS, len(SEEDS), *action_shape)).astype(np.float32)


def _alone(env_id: str, seed: int, actions: np.ndarray, **kwargs) -> list[dict]:
    """The environment on its own, reset again without a seed after each episode's end (what
    Gymnasium's next-step autoreset does): one dict per step of the vector env."""
    env = gymnasium.make(env_id, **kwargs)
    try:
        obs, _ = env.reset(seed=seed)
        rows, ended = [dict(obs=obs)], False
        for a in actions:
            if ended:
                obs, _ = env.reset()
                rows.append(dict(obs=obs, reward=0.0, terminated=False, truncated=False))
                ended = False
                continue
            obs, reward, terminated, truncated, info = env.step(a)
            rows.append(dict(obs=obs, reward=reward, terminated=terminated,
                             truncated=truncated, metrics=info.get("metrics")))
            ended = terminated or truncated
        return rows
    finally:
        env.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("env_id, kwargs", [
    ("usvauv_mj/DataCollection-v0", {}),
    ("usvauv_mj/MultiAUV-v0", {"n_auvs": 2}),
])
def test_make_vec_steps_each_env_as_it_runs_alone(mode, env_id, kwargs):
    kwargs = dict(kwargs, sea="extreme", episode_steps=EPISODE_STEPS)
    vec = gymnasium.make_vec(env_id, num_envs=len(SEEDS), vectorization_mode=mode, **kwargs)
    try:
        actions = _actions(vec.single_action_space.shape)
        obs, _ = vec.reset(seed=list(SEEDS))
        got = [dict(obs=obs)]
        for a in actions:
            obs, reward, terminated, truncated, info = vec.step(a)
            got.append(dict(obs=obs, reward=reward, terminated=terminated,
                            truncated=truncated, info=info))
    finally:
        vec.close()
    ends = 0
    for k, seed in enumerate(SEEDS):
        alone = _alone(env_id, seed, actions[:, k], **kwargs)
        for t, (g, a) in enumerate(zip(got, alone, strict=True)):
            np.testing.assert_array_equal(g["obs"][k], a["obs"], err_msg=f"env {k}, step {t}")
            if t == 0:
                continue
            assert float(g["reward"][k]) == a["reward"], (k, t)  # bit for bit
            assert bool(g["terminated"][k]) == a["terminated"], (k, t)
            assert bool(g["truncated"][k]) == a["truncated"], (k, t)
            if a.get("metrics") is not None:  # an episode's last step: its metrics
                ends += 1
                assert g["info"]["_metrics"][k]
                for name, value in a["metrics"].items():
                    assert g["info"]["metrics"][name][k] == value, (k, t, name)
    # both episodes of both environments ended inside the steps (at the time limit)
    assert ends == 2 * len(SEEDS)
    assert not np.array_equal(got[1]["obs"][0], got[1]["obs"][1])  # the seeds differ


def test_make_vec_reports_a_bad_keyword_as_the_environment_does():
    for mode in ("sync", "async"):
        with pytest.raises(ValueError, match=r"n_auvs = 9; expected an integer in 1\.\.4"):
            gymnasium.make_vec("usvauv_mj/MultiAUV-v0", num_envs=2, vectorization_mode=mode,
                               n_auvs=9)


def test_bench_vec_reports_both_rates_and_their_ratio(capsys):
    from usvauv_mj.apps.bench import BENCHES, bench_vec

    assert BENCHES["vec"] is bench_vec
    result = bench_vec(num_envs=2, rounds=2, steps=3)
    assert result["num_envs"] == 2 and len(result["ratios"]) == 2
    assert result["steps_per_s_one"] > 0 and result["steps_per_s_all"] > 0
    assert result["ratio"] == pytest.approx(float(np.median(result["ratios"])), abs=1e-3)
    assert len(result["machine_ratios"]) == 2 and all(m > 0 for m in result["machine_ratios"])
    shares = [r / m for r, m in zip(result["ratios"], result["machine_ratios"], strict=True)]
    assert result["share_of_machine"] == pytest.approx(float(np.median(shares)), abs=2e-3)
    out = capsys.readouterr().out
    assert "one environment alone" in out and "2 environments, one process each" in out
    assert "the environments' ratio / the machine's" in out
    assert len(result["shares"]) == 2
    for name, bad, expected in (("num_envs", 0, "an integer in 1..64"),
                                ("num_envs", 65, "an integer in 1..64"),
                                ("num_envs", 1.5, "an integer in 1..64"),
                                ("rounds", 0, "an integer in 1..100"),
                                ("steps", True, "an integer in 1..10000")):
        with pytest.raises(ValueError, match=rf"{name} = {bad!r}; expected {expected}"):
            bench_vec(**{name: bad})

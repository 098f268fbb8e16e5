"""The golden episode: N = 2, ``extreme``, FIM planner, greedy policy, 300 steps, seed 0.

Recorded once before the library was restructured (issue 12) and reproduced bit for bit by
``tests/test_golden.py``. A change that is *meant* to alter trajectories (new physics, new
parameters) regenerates it and says so in its commit::

    PYTHONPATH=. MUJOCO_GL=disable python -m tests.golden.record
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

GOLDEN_PATH = Path(__file__).with_name("episode_n2_extreme_fim_greedy.npz")
STEPS = 300
SEED = 0
N_AUVS = 2
TERMS = ("target_distance", "overflow", "transmission", "energy", "collision", "border",
         "failure")


def record_episode(steps: int = STEPS, seed: int = SEED) -> dict[str, np.ndarray]:
    """Runs the golden episode and returns what is compared, per control step.

    Returns:
        ``qpos`` (T+1, nq), ``qvel`` (T+1, nv), ``act`` (T+1, na), ``estimate`` (T+1, N, 3),
        ``reward`` (T, N), ``term_<name>`` (T, N) for every reward term, ``energy_j`` (T, N)
        and ``metrics`` (the final metrics, as JSON text).
    """
    from usvauv_mj import suite
    from usvauv_mj.policies import make_policy

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=N_AUVS, sea="extreme", usv_planner="fim", random=seed, episode_steps=steps))
    policy = make_policy("greedy", N_AUVS, seed)
    ts = env.reset()
    d = env.physics.data.ptr
    rec: dict[str, list] = {k: [] for k in ("qpos", "qvel", "act", "estimate")}
    per_step: dict[str, list] = {"reward": [], "energy_j": []}
    per_step.update({f"term_{k}": [] for k in TERMS})

    def state():
        rec["qpos"].append(d.qpos.copy())
        rec["qvel"].append(d.qvel.copy())
        rec["act"].append(d.act.copy())
        rec["estimate"].append(np.asarray(ts.observation["position_estimate"], float).copy())

    state()
    while not ts.last():
        ts = env.step(policy(ts))
        state()
        per_step["reward"].append(np.asarray(ts.reward, float).copy())
        terms = _reward_terms(env)
        for k in TERMS:
            per_step[f"term_{k}"].append(np.asarray(terms[k], float).copy())
        per_step["energy_j"].append(_energy(env))
    out = {k: np.array(v) for k, v in {**rec, **per_step}.items()}
    out["metrics"] = np.array(json.dumps(_metrics(env), sort_keys=True))
    return out


def _reward_terms(env) -> dict:
    task = env.task
    rec = getattr(task, "last_record", None)
    if rec is not None:  # the typed per-step record (issue 12)
        return rec.reward_terms
    return task.last_reward_terms


def _energy(env) -> np.ndarray:
    sim = getattr(env.physics, "simulation", None)
    if sim is not None:
        return np.asarray(sim.energy_j, float).copy()
    return np.asarray(env.physics.energy_j, float).copy()


def _metrics(env) -> dict:
    task = env.task
    m = task.metrics if task.metrics is not None else task.episode_metrics()
    return m if isinstance(m, dict) else m.as_dict()


def save(path: Path = GOLDEN_PATH) -> Path:
    """Records the episode and writes it, compressed."""
    np.savez_compressed(path, **record_episode())
    return path


if __name__ == "__main__":  # pragma: no cover
    p = save()
    print(f"wrote {p} ({p.stat().st_size / 1024:.0f} KiB)")

"""The golden episode (N = 2, extreme, FIM planner, greedy, 300 steps, seed 0) bit for bit.

The file was recorded before the library was restructured (issue 12); a refactor must not
change a single bit of it. A change meant to alter trajectories regenerates it with
``python -m tests.golden.record`` and says why in its commit.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.golden.record import GOLDEN_PATH, STEPS, TERMS, record_episode


@pytest.fixture(scope="module")
def golden():
    with np.load(GOLDEN_PATH) as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module")
def replay():
    return record_episode()


def test_golden_file_is_the_episode_it_claims(golden):
    assert golden["reward"].shape == (STEPS, 2)
    assert golden["qpos"].shape[0] == STEPS + 1
    assert json.loads(str(golden["metrics"]))["steps"] == STEPS
    # a real episode: the AUVs travel and the greedy policy collects
    m = json.loads(str(golden["metrics"]))
    assert min(m["trajectory_length_m"]) > 100.0
    assert m["SSN"] >= 1


@pytest.mark.parametrize("key", ["qpos", "qvel", "act", "estimate", "reward", "energy_j",
                                 *(f"term_{k}" for k in TERMS)])
def test_replay_is_bit_identical(golden, replay, key):
    assert replay[key].dtype == golden[key].dtype
    assert replay[key].shape == golden[key].shape
    # bit for bit (NaN == NaN): not allclose
    same = replay[key].tobytes() == golden[key].tobytes()
    assert same, f"{key} differs from step {_first_difference(replay[key], golden[key])} on"


def _first_difference(a: np.ndarray, b: np.ndarray) -> int | None:
    rows = a.reshape(len(a), -1).view(np.uint8) != b.reshape(len(b), -1).view(np.uint8)
    hit = np.flatnonzero(rows.any(axis=1))
    return int(hit[0]) if hit.size else None


def test_replay_metrics_are_identical(golden, replay):
    assert json.loads(str(replay["metrics"])) == json.loads(str(golden["metrics"]))

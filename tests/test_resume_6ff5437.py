"""A checkpoint written by commit 6ff5437's training code (before the stack was split and the
config reworked; the long shared runs were started with it) resumes bit-identically: the run
of ``tests/golden/resume_6ff5437/run`` (100 frames) resumed to 200 frames gives the CSV rows
and the actor of the same run made in one go by 6ff5437 (``expected/``)."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

try:
    import torch  # noqa: F401

    from training import cli
    from training.td3 import TD3
except ImportError:  # pragma: no cover - installed without the training extras
    cli = TD3 = None

pytestmark = pytest.mark.skipif(cli is None, reason="training extras not installed")

GOLDEN = Path(__file__).resolve().parent / "golden" / "resume_6ff5437"
TIMING = {"wall_s", "env_steps_per_s", "updates_per_s"}  # wall-clock, not results


def test_a_6ff5437_checkpoint_resumes_bit_identically(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(GOLDEN / "run", run)
    rc = cli.cli_main("td3", TD3, ["--resume", str(run), "--frames", "200", "--no-progress"])
    assert rc == 0
    with open(run / "train.csv") as f:
        got = list(csv.DictReader(f))  # a row longer than the header: values under None
    with open(GOLDEN / "expected" / "train.csv") as f:
        want = list(csv.DictReader(f))
    assert len(got) == len(want) == 4
    for g, w in zip(got, want, strict=True):
        assert {k: v for k, v in g.items() if k not in TIMING} == {
            k: v for k, v in w.items() if k not in TIMING}
    a, b = np.load(run / "actor.npz"), np.load(GOLDEN / "expected" / "actor.npz")
    weights = [k for k in b.files if k != "meta"]
    assert weights and sorted(weights) == sorted(k for k in a.files if k != "meta")
    for k in weights:
        assert np.array_equal(a[k], b[k]), k

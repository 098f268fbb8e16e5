"""A checkpoint written by commit 6ff5437's training code (before the stack was split and the
config reworked; the long shared runs were started with it) resumes: the run of
``tests/golden/resume_6ff5437/run`` (100 frames) resumed to 200 frames gives the CSV rows and
the actor of ``expected/`` (its README says how that was recorded) -- bit-identically with the
update of that time (``training.reference.ReferenceTD3``, the same arithmetic), and to
round-off with today's written-out update (the same update, other rounding)."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

try:
    import torch  # noqa: F401

    from training import cli
    from training.reference import ReferenceTD3
    from training.td3 import TD3
except ImportError:  # pragma: no cover - installed without the training extras
    cli = TD3 = ReferenceTD3 = None

pytestmark = pytest.mark.skipif(cli is None, reason="training extras not installed")

GOLDEN = Path(__file__).resolve().parent / "golden" / "resume_6ff5437"
TIMING = {"wall_s", "env_steps_per_s", "updates_per_s"}  # wall-clock, not results


def _close(got: str, want: str) -> bool:
    """Two CSV cells equal, numbers within round-off (1e-4 relative at 6 digits)."""
    if got == want:
        return True
    try:
        return all(abs(float(g) - float(w)) <= 1e-4 * max(abs(float(w)), 1e-3)
                   for g, w in zip(got.split(), want.split(), strict=True))
    except ValueError:
        return False


@pytest.mark.parametrize("learner,exact", [("reference", True), ("current", False)])
def test_a_6ff5437_checkpoint_resumes(tmp_path, learner, exact):
    run = tmp_path / "run"
    shutil.copytree(GOLDEN / "run", run)
    cls = ReferenceTD3 if learner == "reference" else TD3
    rc = cli.cli_main("td3", cls, ["--resume", str(run), "--frames", "200", "--no-progress"])
    assert rc == 0
    with open(run / "train.csv") as f:
        got = list(csv.DictReader(f))  # a row longer than the header: values under None
    with open(GOLDEN / "expected" / "train.csv") as f:
        want = list(csv.DictReader(f))
    assert len(got) == len(want) == 4
    for g, w in zip(got, want, strict=True):
        g = {k: v for k, v in g.items() if k not in TIMING}
        w = {k: v for k, v in w.items() if k not in TIMING}
        if exact:
            assert g == w
        else:
            assert g.keys() == w.keys()
            assert all(_close(g[k], w[k]) for k in w), [(k, g[k], w[k]) for k in w
                                                         if not _close(g[k], w[k])]
    a, b = np.load(run / "actor.npz"), np.load(GOLDEN / "expected" / "actor.npz")
    weights = [k for k in b.files if k != "meta"]
    assert weights and sorted(weights) == sorted(k for k in a.files if k != "meta")
    for k in weights:
        if exact:
            assert np.array_equal(a[k], b[k]), k
        else:  # Adam turns round-off into up to one step (lr 1e-3) where a gradient is ~0
            np.testing.assert_allclose(a[k], b[k], rtol=1e-5, atol=2e-5, err_msg=k)

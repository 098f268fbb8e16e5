"""``python -m training.failure_modes``: a trial record's actor replayed on the record's own
evaluation episodes (each checked against ``episodes.csv``), with the edge each failed
episode's AUVs left by and the share of headings at the action's bound."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from training import failure_modes as fm  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "results" / "records" / "trials" / "smoke"


def test_exit_edges_name_the_side_more_than_50_m_out():
    xy = np.array([[-51.0, 100.0], [-49.0, 100.0], [260.0, 100.0], [100.0, -60.0],
                   [100.0, 251.0], [-40.0, -40.0], [100.0, 100.0]])
    assert fm.exit_edges(xy, (200.0, 200.0)) == ["west", None, "east", "south", "north",
                                                   "west", None]  # a corner: 56.6 m out


def test_a_record_replays_as_recorded_and_a_bad_folder_is_refused(tmp_path, capsys):
    (rec,) = [p for p in SMOKE.iterdir() if "-n1-" in p.name]
    row = fm.replay_record(str(rec))
    meta = json.loads((rec / "trial.json").read_text())
    assert row["N"] == 1 and row["episodes"] == meta["evaluation"]["episodes"] == 2
    assert row["replayed as recorded"] == row["episodes"]  # steps, nodes and failure agree
    assert row["failed"] == 0 and row["AUV-steps"] == 2 * meta["evaluation"]["steps"]
    assert 0.0 <= row["heading within 18° of west"] <= 1.0
    # a record whose actor was left out is named and skipped; a folder that is no record
    # is refused with exit status 2
    bare = tmp_path / "bare"
    shutil.copytree(rec, bare)
    (bare / "actor.npz").unlink()
    assert fm.main([str(rec), str(bare)]) == 0
    out = capsys.readouterr().out
    assert rec.name in out and "skipped:" in out and "no actor.npz" in out
    assert fm.main([str(tmp_path)]) == 2
    assert "is not a trial record" in capsys.readouterr().err
    # an episode that does not replay as recorded is not counted as one
    import csv

    edited = tmp_path / "edited"
    shutil.copytree(rec, edited)
    rows = list(csv.DictReader((edited / "episodes.csv").open(newline="")))
    first = next(r for r in rows if r["policy"] not in ("greedy", "random"))
    first["steps"] = str(int(first["steps"]) - 1)
    with (edited / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    assert fm.replay_record(str(edited))["replayed as recorded"] == row["episodes"] - 1

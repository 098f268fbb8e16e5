"""``python -m training.failure_modes``: a trial record's actor replayed on the record's own
evaluation episodes (each checked against ``episodes.csv``), with the edge each failed
episode's AUVs left by and the share of headings at the action's bound."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from training import failure_modes as fm  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "results" / "records" / "trials" / "smoke"


def test_exit_edges_follow_the_tasks_rule_more_than_50_m_past_an_edge_in_x_or_y():
    xy = np.array([[-51.0, 100.0], [-49.0, 100.0], [260.0, 100.0], [100.0, -60.0],
                   [100.0, 251.0], [-47.0, -26.0], [-60.0, -55.0], [100.0, 100.0]])
    # (-47, -26) is 54 m from the area's corner but less than 50 m past either edge: the task
    # does not end the episode there, so it is not out
    assert fm.exit_edges(xy, (200.0, 200.0)) == ["west", None, "east", "south", "north",
                                                   None, "west", None]


def test_a_constant_west_actor_leaves_by_the_west_edge_as_the_evaluation_plays_it(tmp_path):
    """An actor whose heading output is 0.999 whatever it sees (eq. 22: due west) commands
    west at every step, at its bound, and its AUVs end the episode past the west edge; the
    replay agrees with the evaluation's own loop (``training.evaluate``) on the episode."""
    from training.evaluate import _make_env, _play
    from usvauv_mj.policies.actors import NumpyActor, save_actor
    from usvauv_mj.policies.resolve import ActorPolicy
    from usvauv_mj.suite.observations import observation_layout

    n, dim = 2, len(observation_layout("state"))
    bias = np.tile([math.atanh(0.5), math.atanh(0.999)], (n, 1))
    rec = tmp_path / "rec"
    rec.mkdir()
    save_actor(str(rec / "actor.npz"), NumpyActor([(np.zeros((n, dim, 2)), bias)]))
    env = _make_env(n, "ideal", "fixed_center", 400, None, 200_000)
    ep = _play(env, ActorPolicy(NumpyActor([(np.zeros((n, dim, 2)), bias)])), 200_000)
    assert "left the area" in ep["failure"] and ep["steps"] < 400
    (rec / "trial.json").write_text(json.dumps({
        "identity": {"n_auvs": n, "sea": "ideal", "planner": "fixed_center", "seed": 0,
                     "reward": {}, "planner_options": {}},
        "evaluation": {"steps": 400, "first_seed": 200_000}}))
    with (rec / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["policy", "seed", "steps", "SSN", "failure"])
        w.writeheader()
        w.writerow({"policy": "TD3", "seed": 200_000, "steps": ep["steps"], "SSN": ep["SSN"],
                    "failure": ep["failure"]})
        w.writerow({"policy": "greedy", "seed": 200_000, "steps": 1, "SSN": 0, "failure": ""})
    row = fm.replay_record(str(rec))
    assert row["replayed as recorded"] == 1 and row["failed"] == 1
    named = ep["failure"].split("[")[1].split("]")[0].split(",")
    assert row["AUVs out, by edge"] == f"west {len(named)}"
    assert row["commanded heading within 18° of west"] == 1.0
    assert row["heading output at its bound"] == 1.0
    assert row["AUV-steps"] == n * ep["steps"]


def test_a_record_replays_as_recorded_and_a_bad_folder_is_refused(tmp_path, capsys):
    (rec,) = [p for p in SMOKE.iterdir() if "-n1-" in p.name]
    row = fm.replay_record(str(rec))
    meta = json.loads((rec / "trial.json").read_text())
    assert row["N"] == 1 and row["episodes"] == meta["evaluation"]["episodes"] == 2
    assert row["replayed as recorded"] == row["episodes"]  # steps, nodes and failure agree
    assert row["failed"] == 0 and row["AUV-steps"] == 2 * meta["evaluation"]["steps"]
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
    # a broken record is refused with what was expected, not a traceback
    broken = tmp_path / "broken"
    shutil.copytree(rec, broken)
    (broken / "trial.json").write_text("{}")
    assert fm.main([str(broken)]) == 2
    assert "is not a trial record's" in capsys.readouterr().err
    # an episode that does not replay as recorded is not counted as one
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


def test_a_paper_budget_record_still_replays_as_recorded(tmp_path):
    """Table IV's N = 2 seed 1 actor on its first held-out episode (158 steps, AUV 1 out past
    the west edge) plays now as it did when the grid evaluated it: a change to the simulator
    that alters the committed results fails here, not silently in the tables."""
    rec = ROOT / "results" / "records" / "trials" / "450x1000" / \
        "td3-extreme-n2-fim-s1-0148796efb8e"
    one = tmp_path / rec.name
    one.mkdir()
    for name in ("trial.json", "actor.npz"):
        shutil.copyfile(rec / name, one / name)
    lines = (rec / "episodes.csv").read_text().splitlines(keepends=True)
    first = [ln for ln in lines[1:] if ",200000," in ln and not ln.startswith(("greedy",
                                                                               "random"))]
    assert len(first) == 1 and ",158," in first[0]
    (one / "episodes.csv").write_text(lines[0] + first[0])
    row = fm.replay_record(str(one))
    assert (row["replayed as recorded"], row["failed"], row["AUVs out, by edge"]) == (
        1, 1, "west 1"), ("the simulator no longer plays a committed record's episode as it "
                          "was recorded: the records in results/records/ describe another "
                          "simulator (re-run the grids, or say in the docs why not)")

"""The manifest of the shipped AUV actors (``usvauv_mj/assets/policies.json``) and ``--policy
auto``: the entry for the run's N whatever the planner, else greedy, said on stderr (no torch
needed)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from usvauv_mj.apps import cli
from usvauv_mj.policies import manifest as shipped_policies
from usvauv_mj.policies import resolve
from usvauv_mj.policies.actors import NumpyActor, load_actor, save_actor

#: The paper's independent-learner actor (N = 2): kept in assets/ for reference and
#: ``--policy PATH``, not listed (the shared actor serves N = 2).
REFERENCE_ACTORS = {"td3_n2_extreme_fim.npz"}


#: The shipped shared actors and the team sizes each was chosen for on validation seeds
#: (results/training-runs/shared/continued/selection.md).
SHIPPED = {"td3_shared_extreme_fim.npz": (1, 2), "td3_shared_alpha1_extreme_fim.npz": (3, 4)}


def test_the_manifest_lists_a_shared_actor_for_every_n():
    entries = shipped_policies.shipped_policies()
    assert {os.path.basename(e.path): e.n_auvs for e in entries} == SHIPPED
    for entry in entries:
        assert entry.algorithm == "td3" and entry.label and entry.label.isascii()
        assert os.path.dirname(entry.path) == os.path.dirname(shipped_policies.MANIFEST)
        actor = load_actor(entry.path)
        assert actor.shared and actor.observation == "team" and actor.action_frame == "target"
        assert all(shipped_policies.policy_for(n) == entry for n in entry.n_auvs)
    assert shipped_policies.served() == [1, 2, 3, 4]
    # every AUV actor in assets/ is in the manifest or a named reference (none shipped and
    # forgotten); the USV's actors (meta agent = usv, issue 16) are not AUV policies
    listed = {os.path.basename(p.path) for p in shipped_policies.shipped_policies()}
    assets = os.path.dirname(shipped_policies.MANIFEST)
    auv = {f for f in os.listdir(assets) if f.endswith(".npz")
           and load_actor(os.path.join(assets, f)).meta.get("agent", "auv") == "auv"}
    assert auv == listed | REFERENCE_ACTORS


@pytest.fixture
def only_n2(monkeypatch, tmp_path):
    """A manifest that serves N = 2 only (the reference actor), in place of the package's."""
    import shutil

    assets = os.path.dirname(shipped_policies.MANIFEST)
    shutil.copy(os.path.join(assets, "td3_n2_extreme_fim.npz"), tmp_path / "two.npz")
    m = _manifest(tmp_path, [{"file": "two.npz", "n_auvs": [2], "label": "independent"}])
    policy_for, served = shipped_policies.policy_for, shipped_policies.served
    monkeypatch.setattr(shipped_policies, "policy_for", lambda n, manifest=m: policy_for(n, m))
    monkeypatch.setattr(shipped_policies, "served", lambda manifest=m: served(m))
    return m


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_auto_picks_the_entry_for_n(n):
    lines = []
    policy, desc = resolve.resolve_policy("auto", n, 0, notify=lines.append)
    assert desc == f"td3 ({shipped_policies.policy_for(n).path})" and lines == []
    assert policy.actor.shared


@pytest.mark.parametrize("n", [1, 3, 4])
def test_auto_without_an_entry_falls_back_to_greedy_and_says_why(n, only_n2):
    lines = []
    policy, desc = resolve.resolve_policy("auto", n, 0, notify=lines.append)
    assert desc.startswith("greedy (no shipped actor for N = ")
    (line,) = lines
    assert f"no shipped actor for N = {n}" in line and "policies.json serves N = 2" in line
    assert line.endswith("using the greedy policy") and "\n" not in line
    with pytest.raises(FileNotFoundError, match=f"--policy td3: no shipped actor for N = {n}"):
        resolve.resolve_policy("td3", n, 0)


def _run(capsys, *args):
    rc = cli.main(["run", *map(str, args), "--no-progress", "--no-figures"])
    return (rc, *capsys.readouterr())


def test_run_says_on_stderr_when_auto_falls_back(tmp_path, capsys, only_n2):
    rc, out, err = _run(capsys, "--n-auvs", 3, "--steps", 3, "--planner", "fixed_center",
                        "--out", tmp_path / "a")
    assert rc == 0, err
    fallback = [ln for ln in err.splitlines() if "--policy auto" in ln]
    assert fallback == ["usvauv-mj run: --policy auto: no shipped actor for N = 3 "
                        "(usvauv_mj/assets/policies.json serves N = 2); using the greedy "
                        "policy"]
    assert "policy: greedy" in out
    # a fixed planner no longer falls back silently: N = 2 takes the shipped actor
    rc, out, err = _run(capsys, "--n-auvs", 2, "--steps", 3, "--planner", "fixed_center",
                        "--out", tmp_path / "b")
    assert rc == 0, err
    assert "policy: td3 (" in out and "--policy auto" not in err


def _actor(path, n_agents: int, shared: bool) -> str:
    rng = np.random.default_rng(0)
    weights = [(rng.standard_normal((n_agents, 4, 8)), np.zeros((n_agents, 8))),
               (rng.standard_normal((n_agents, 8, 2)), np.zeros((n_agents, 2)))]
    save_actor(str(path), NumpyActor(weights, meta=dict(algorithm="td3", shared=shared,
                                                        n_agents=n_agents)))
    return os.path.basename(path)


def _manifest(tmp_path, entries) -> str:
    path = tmp_path / "policies.json"
    path.write_text(json.dumps({"policies": entries}))
    return str(path)


def test_a_shared_actor_serves_every_n_it_lists(tmp_path):
    shared = _actor(tmp_path / "shared.npz", 1, True)
    two = _actor(tmp_path / "two.npz", 2, False)
    m = _manifest(tmp_path, [{"file": two, "n_auvs": [2], "label": "independent N = 2"},
                             {"file": shared, "n_auvs": [1, 3, 4], "label": "shared"}])
    assert [shipped_policies.policy_for(n, m).label for n in (1, 2, 3, 4)] == [
        "shared", "independent N = 2", "shared", "shared"]


@pytest.mark.parametrize("entry,message", [
    ({"file": "two.npz", "n_auvs": [3], "label": "x"}, "independent learners for N = 2 only"),
    ({"file": "../two.npz", "n_auvs": [2], "label": "x"}, "expected a file name in"),
    ({"file": "missing.npz", "n_auvs": [2], "label": "x"}, "cannot be read"),
    ({"file": "two.npz", "n_auvs": [], "label": "x"}, "n_auvs = []"),
    ({"file": "two.npz", "n_auvs": [5], "label": "x"}, "team sizes in 1..4"),
    ({"file": "two.npz", "n_auvs": [2], "label": ""}, "label = ''"),
    ({"file": "two.npz", "n_auvs": [2], "label": "x", "sea": "ideal"}, "expected an object"),
])
def test_a_bad_manifest_entry_is_named(tmp_path, entry, message):
    _actor(tmp_path / "two.npz", 2, False)
    m = _manifest(tmp_path, [entry])
    with pytest.raises(ValueError, match="policies\\[0\\]") as info:
        shipped_policies.shipped_policies(m)
    assert message in str(info.value)


def test_one_n_served_twice_is_refused(tmp_path):
    a = _actor(tmp_path / "a.npz", 1, True)
    b = _actor(tmp_path / "b.npz", 1, True)
    m = _manifest(tmp_path, [{"file": a, "n_auvs": [1, 2], "label": "a"},
                             {"file": b, "n_auvs": [2, 3], "label": "b"}])
    with pytest.raises(ValueError, match="N = 2 is already served by a.npz"):
        shipped_policies.shipped_policies(m)


def test_evaluate_policy_auto_rows(capsys, only_n2):
    from training import evaluate

    jobs = evaluate.auto_jobs([2, 3], ["extreme"], 200_000)
    entry = shipped_policies.policy_for(2)
    assert jobs == [(entry.label, ("actor", entry.path), 2, "extreme"),
                    ("auto: greedy (no shipped actor for N = 3)",
                     ("scripted", "greedy", 3, 200_000), 3, "extreme")]
    err = capsys.readouterr().err
    assert err.strip() == ("evaluate: --policy auto: no shipped actor for N = 3; a greedy "
                           "row instead")

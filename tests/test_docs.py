"""The documentation: it builds with warnings as errors, its generated tables match the code,
its snippets run, and the README is a short overview whose links resolve."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"


def _missing(*modules: str) -> list[str]:
    return [m for m in modules if importlib.util.find_spec(m) is None]


def _build(out: Path) -> Path:
    """``sphinx-build -W`` of docs/ into ``out`` (nothing is written into docs/)."""
    missing = _missing("sphinx", "furo", "myst_parser")
    if missing:
        pytest.skip(f"the docs need {', '.join(missing)}: pip install -e '.[docs]'")
    env = dict(os.environ, MUJOCO_GL="disable", PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-d", str(out / "doctrees"), str(DOCS), str(out / "html")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-6000:]
    return out / "html"


def test_the_docs_build_with_warnings_as_errors(tmp_path):
    """One build (under pytest-xdist a fixture would build once per worker), then what the
    generated pages must hold."""
    html = _build(tmp_path)
    pages = {p.relative_to(html).as_posix() for p in html.rglob("*.html")}
    for page in ("index.html", "getting-started.html", "vehicles.html", "seas.html",
                 "control.html", "usbl-fim.html", "task.html", "interfaces/dm_control.html",
                 "interfaces/gymnasium.html", "interfaces/pettingzoo.html",
                 "interfaces/torchrl.html", "interfaces/usv-agent.html", "logs.html",
                 "rendering.html", "training.html", "reproducing.html", "guarantees.html",
                 "architecture.html", "api/index.html", "api/suite.html", "examples.html",
                 "changelog.html", "contributing.html", "measurements.html", "paper.html"):
        assert page in pages, page
    # the API reference is generated from the docstrings
    api = (html / "api" / "suite.html").read_text()
    assert "usvauv_mj.suite.observations.observation_layout" in api
    assert "RewardWeights" in api
    _the_log_page_lists_every_topic_and_field(html)
    _the_task_page_lists_every_observation_entry(html)
    _the_pages_list_the_global_state_the_usv_observation_and_the_interfaces(html)


def _the_log_page_lists_every_topic_and_field(html: Path) -> None:
    from usvauv_mj.logging.schemas import ALL_SCHEMAS, TOPICS

    text = (html / "logs.html").read_text()
    for topic, schema in TOPICS.items():
        assert f"<code class=\"docutils literal notranslate\"><span class=\"pre\">{topic}" \
            f"</span></code>" in text, topic
        assert schema in text
    for name, schema in ALL_SCHEMAS.items():
        for field in schema["properties"]:
            assert f"<span class=\"pre\">{field}" in text, (name, field)


def _the_task_page_lists_every_observation_entry(html: Path) -> None:
    from usvauv_mj.suite.observations import observation_layout

    text = (html / "task.html").read_text()
    for kind, n in [("state", 1), ("state", 4), ("team", 2)]:
        for f in observation_layout(kind, n):
            assert f"<span class=\"pre\">{f.name}</span>" in text, f.name


def _the_pages_list_the_global_state_the_usv_observation_and_the_interfaces(html: Path) -> None:
    from usvauv_mj.suite.global_state import (
        STATE_AUV,
        STATE_NODE,
        STATE_USV,
        state_dim,
        state_layout,
    )
    from usvauv_mj.suite.observations import observation_layout
    from usvauv_mj.wrappers.layouts import INTERFACES

    task = (html / "task.html").read_text()
    layout = state_layout(2)
    names = ([f.name for f in layout[:2]] + [f"auv0_{f.name}" for f in STATE_AUV]
             + [f"usv_{f.name}" for f in STATE_USV] + [f"node0_{f.name}" for f in STATE_NODE])
    for name in names:  # each in the row of its index
        cell = (f"<td><p>{layout.index(name)}</p></td>\n<td><p><code class=\"docutils literal "
                f"notranslate\"><span class=\"pre\">{name}</span>")
        assert cell in task, name
    for n in (1, 2, 3, 4):
        assert f"N = {n}: {state_dim(n)}" in task
    usv = (html / "interfaces" / "usv-agent.html").read_text()
    for f in observation_layout("usv"):
        assert f"<span class=\"pre\">{f.name}</span>" in usv, f.name
    index = (html / "interfaces" / "index.html").read_text()
    for interface in INTERFACES:
        assert f"<span class=\"pre\">{interface}</span>" in index, interface


@pytest.mark.parametrize("n_auvs", [1, 2, 3, 4])
def test_the_documented_observation_layout_is_the_observation(n_auvs):
    """Every entry of the layout recomputed from the estimates the task exposes."""
    from usvauv_mj import suite
    from usvauv_mj.domain import DOMAIN
    from usvauv_mj.policies import make_policy
    from usvauv_mj.suite.actions import V_MAX_M_S
    from usvauv_mj.suite.observations import MATE_RANGE_M, observation_layout

    env = suite.load("usv_auv", "data_collection",
                     task_kwargs=dict(n_auvs=n_auvs, sea="extreme", random=3))
    policy = make_policy("greedy", n_auvs)
    ts = env.reset()
    for _ in range(3):
        ts = env.step(policy(ts))
    task, obs = env.task, ts.observation
    b = DOMAIN.diagonal_m
    est = obs["position_estimate"][:, :2]
    tgt = obs["target_position"]
    vel = task.velocity_estimate[:, :2]
    psi = task.heading_estimate
    beta = np.arctan2(tgt[:, 1] - est[:, 1], tgt[:, 0] - est[:, 0])
    rho = task.network.n_full / task.network.config.n_nodes

    def own(k: int) -> dict[str, float]:
        return {"target_dx": (tgt[k, 0] - est[k, 0]) / b, "target_dy": (tgt[k, 1] - est[k, 1]) / b,
                "own_x": est[k, 0] / b, "own_y": est[k, 1] / b, "rho_overflow": rho,
                "border": task._border[k], "vx": vel[k, 0] / V_MAX_M_S,
                "vy": vel[k, 1] / V_MAX_M_S, "cos_heading": np.cos(psi[k]),
                "sin_heading": np.sin(psi[k]), "cos_bearing": np.cos(beta[k]),
                "sin_bearing": np.sin(beta[k]), "cos_rel_bearing": np.cos(beta[k] - psi[k]),
                "sin_rel_bearing": np.sin(beta[k] - psi[k])}

    layout = observation_layout("state", n_auvs)
    assert obs["state"].shape == (n_auvs, len(layout))
    for k in range(n_auvs):
        want = own(k)
        others = [j for j in range(n_auvs) if j != k]
        for j, m in enumerate(others):
            want[f"other{j + 1}_dx"] = (est[m, 0] - est[k, 0]) / b
            want[f"other{j + 1}_dy"] = (est[m, 1] - est[k, 1]) / b
        got = dict(zip([f.name for f in layout], obs["state"][k], strict=True))
        assert got.keys() == want.keys()
        for name in got:
            assert got[name] == pytest.approx(want[name], abs=1e-9), (k, name)

    team = observation_layout("team", n_auvs)
    assert obs["team"].shape == (n_auvs, len(team))
    names = [f.name for f in team]
    for k in range(n_auvs):
        row = dict(zip(names, obs["team"][k], strict=True))
        for name, value in own(k).items():
            assert row[name] == pytest.approx(value, abs=1e-9), (k, name)
        d = np.hypot(*(est - est[k]).T)
        near = [m for m in np.argsort(d, kind="stable") if m != k and d[m] < MATE_RANGE_M]
        for slot in range(3):
            p = f"mate{slot + 1}_"
            if slot < len(near):
                m = near[slot]
                assert row[p + "ux"] == pytest.approx((est[m, 0] - est[k, 0]) / d[m], abs=1e-9)
                assert row[p + "closeness"] == pytest.approx(1 - d[m] / MATE_RANGE_M, abs=1e-9)
                assert row[p + "dvy"] == pytest.approx((vel[m, 1] - vel[k, 1]) / V_MAX_M_S,
                                                       abs=1e-9)
                assert row[p + "mask"] == 1.0
            else:
                assert all(row[p + f] == 0.0 for f in ("ux", "uy", "closeness", "mask"))
    env.close()


def test_observation_layout_refuses_bad_arguments():
    from usvauv_mj.suite.observations import observation_layout

    with pytest.raises(ValueError, match="kind = 'states'"):
        observation_layout("states")
    with pytest.raises(ValueError, match="n_auvs = 5"):
        observation_layout("state", 5)


def _snippets(page: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)


@pytest.mark.parametrize("page, needs", [
    ("interfaces/dm_control.md", None), ("interfaces/gymnasium.md", "gymnasium"),
    ("interfaces/pettingzoo.md", "pettingzoo"), ("interfaces/torchrl.md", "torchrl"),
    ("logs.md", None), ("getting-started.md", None)])
def test_every_snippet_runs(page, needs, capsys):
    if needs:
        pytest.importorskip(needs)
    code = _snippets(DOCS / page)
    assert code, page
    for extra in code[1:]:  # a page's further snippets: each runs and prints
        namespace = {"__name__": "docs_snippet"}
        exec(compile(extra, f"docs/{page}", "exec"), namespace)
        printed = capsys.readouterr().out
        assert printed.strip(), (page, extra)
        if "make_vec" in extra:  # what the page says it prints
            assert printed.startswith("(4, 32) (4,)"), printed
    namespace: dict = {"__name__": "docs_snippet"}
    exec(compile(code[0], f"docs/{page}", "exec"), namespace)
    out = capsys.readouterr().out
    assert out.strip()
    namespace["env"].close()
    if page.endswith("torchrl.md"):
        assert "torch.Size([10, 2, 1]) torch.Size([10, 2, 1])" in out
    if page == "getting-started.md":
        assert "'SSN'" in out
    if page == "logs.md":
        assert out.startswith("31 True")  # the reset and 30 steps, a closed log


def test_the_readme_is_short_and_keeps_the_test_command():
    text = README.read_text()
    assert len(text.encode()) <= 12 * 1024, len(text.encode())
    block = re.search(r"<!-- test-command -->\n```bash\n(.+?)\n```", text, flags=re.S)
    assert block and "pytest" in block.group(1) and ".[dev," in block.group(1)
    for extra in ("docs", "examples", "training", "gymnasium", "pettingzoo", "experiments"):
        assert extra in block.group(1), extra
    assert "![" in text[:1500]  # a picture near the top


def test_the_readme_links_resolve():
    text = README.read_text()
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text)
    assert len(links) > 15
    for link in links:
        if link.startswith(("http://", "https://")):
            continue
        assert (ROOT / link).exists(), link


def test_the_readme_quick_start_runs_as_written(capsys):
    text = README.read_text()
    section = text[text.index("## Quick start"):]
    code = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    assert len(code.strip().splitlines()) <= 11
    namespace: dict = {"__name__": "readme_quick_start"}
    exec(compile(code, "README.md quick start", "exec"), namespace)
    assert "'SSN'" in capsys.readouterr().out
    namespace["env"].close()


_USER_FACING = [README, ROOT / "CHANGELOG.md", ROOT / "CONTRIBUTING.md",
                ROOT / "training" / "README.md", *DOCS.rglob("*.md"),
                *(ROOT / "models").rglob("README.md")]


@pytest.mark.parametrize("pattern", [r"SPEC\b", r"\bSTYLE\b", r"\bthis machine",
                                     r"\b[Ii]ssues? \d", r"\bthe issue\b"])
def test_no_user_facing_text_refers_to_what_a_user_cannot_see(pattern):
    hits = [f"{p.relative_to(ROOT)}: {line.strip()[:80]}"
            for p in _USER_FACING for line in p.read_text().splitlines()
            if re.search(pattern, line)]
    assert not hits, hits


def test_citation_names_the_software_and_the_paper():
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] and cff["message"] and cff["authors"]
    assert cff["type"] == "software" and "usvauv-mj" in cff["title"]
    paper = cff["preferred-citation"]
    assert paper["title"].startswith("Never Too Cocky to Cooperate")
    assert [a["family-names"] for a in paper["authors"]][:2] == ["Xu", "Xie"]


def test_the_extending_pages_scripts_run_and_do_what_they_say(capsys):
    sea, usv = _snippets(DOCS / "extending.md")
    namespace: dict = {"__name__": "docs_snippet"}
    exec(compile(sea, "docs/extending.md", "exec"), namespace)
    still, tide = namespace["still"], namespace["tide"]
    assert still[0] == pytest.approx(60.0, abs=2.0)  # 0.5 m/s east for 120 s, on its track
    assert abs(still[1]) < 0.5
    assert abs(tide[1]) > 3.0  # the provider's current pushed it off the track
    assert capsys.readouterr().out.startswith("still water: moved")
    namespace = {"__name__": "docs_snippet"}
    exec(compile(usv, "docs/extending.md", "exec"), namespace)
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out] == ["external", "fim"]
    assert namespace["m"]["steps"] == 120
    gap = {line.split()[0]: float(line.split("USV to the centroid (m):")[1].split()[0])
           for line in out}
    assert gap["external"] < 2.0 and gap["external"] < gap["fim"]  # it went where it was told

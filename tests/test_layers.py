"""The package's layers, as ``[tool.importlinter]`` in pyproject.toml declares them: no module
imports from a layer above its own, no two modules import each other in a loop, and the task
loads without any application."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _graph():
    grimp = pytest.importorskip("grimp")
    return grimp.build_graph("usvauv_mj", "training", include_external_packages=False,
                             cache_dir=None)  # no cache folder in the checkout


def test_the_layer_contract_is_kept():
    pytest.importorskip("importlinter")
    code = ("import sys\n"
            "from importlinter.cli import lint_imports\n"
            f"sys.exit(lint_imports(config_filename={str(ROOT / 'pyproject.toml')!r}, "
            "no_cache=True, no_logo=True))\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "the library's layers KEPT" in out.stdout


def _cycles(graph) -> list[list[str]]:
    """The strongly connected sets of more than one module (Tarjan)."""
    adj = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in graph.modules}
    index, low, stack, on, out, count = {}, {}, [], set(), [], itertools.count()

    def visit(v):
        index[v] = low[v] = next(count)
        stack.append(v)
        on.add(v)
        for w in adj[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10_000))
    try:
        for m in sorted(adj):
            if m not in index:
                visit(m)
    finally:
        sys.setrecursionlimit(limit)
    return out


def test_no_module_imports_another_in_a_loop():
    graph = _graph()
    assert _cycles(graph) == []
    # the check finds a loop where there is one
    graph.add_import(importer="usvauv_mj.domain", imported="usvauv_mj.sim")
    assert any("usvauv_mj.domain" in c and "usvauv_mj.sim" in c for c in _cycles(graph))


def test_the_task_loads_without_any_application():
    code = ("import sys\n"
            "import usvauv_mj.suite as s\n"
            "env = s.load('usv_auv', 'data_collection', task_kwargs=dict(n_auvs=1, "
            "episode_steps=2, random=0))\n"
            "env.reset()\n"
            "print(sorted(m for m in sys.modules if m.startswith(('usvauv_mj.apps', "
            "'usvauv_mj.wrappers', 'usvauv_mj.logging', 'usvauv_mj.policies.resolve', "
            "'training', 'usvauv_mj.training'))))\n")
    env = dict(os.environ, MUJOCO_GL="disable", PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


#: What a code folder may hold besides Python: the C kernels, the shipped actors and their
#: manifest, the Foxglove layout, the training recipes and the training scripts' README.
CODE_FOLDER_DATA = ("usvauv_mj/hydro/*.c", "usvauv_mj/control/*.c", "usvauv_mj/suite/*.c",
                    "usvauv_mj/assets/*",
                    "usvauv_mj/rendering/foxglove_layout.json", "training/config/*.json",
                    "training/README.md")


def test_results_stay_out_of_the_code_folders():
    """Generated tables, CSVs and figures live under ``results/`` (by artefact), not in
    ``usvauv_mj/`` or ``training/``; no results folder is named like a code package."""
    import fnmatch

    tracked = subprocess.run(["git", "ls-files", "usvauv_mj", "training"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout.split()
    if not tracked:
        pytest.skip("not a git checkout")
    strays = [p for p in tracked if not p.endswith(".py")
              and not any(fnmatch.fnmatch(p, g) for g in CODE_FOLDER_DATA)]
    assert strays == []
    packages = {p.name for p in (ROOT / "usvauv_mj").iterdir() if (p / "__init__.py").is_file()}
    packages |= {"training", "usvauv_mj"}
    results = {p.name for p in (ROOT / "results").iterdir() if p.is_dir()}
    assert not results & packages, results & packages

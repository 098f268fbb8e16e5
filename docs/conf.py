"""Sphinx configuration of the usvauv-mj documentation (Sphinx 9, furo, MyST).

Built with warnings as errors by ``tests/test_docs.py``::

    sphinx-build -W -b html docs /tmp/usvauv-mj-docs
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the checkout's usvauv_mj and training/
sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))
os.environ.setdefault("MUJOCO_GL", "disable")  # autodoc imports modules; nothing renders

from usvauv_mj import __version__  # noqa: E402

project = "usvauv-mj"
author = "usvauv-mj contributors"
copyright = "usvauv-mj contributors, Apache-2.0"
release = version = __version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "usvauv_docs",
]

source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "results/*", "peer_comparison.md", "_ext"]

myst_enable_extensions = ["colon_fence", "dollarmath", "deflist"]
myst_heading_anchors = 3

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_mock_imports: list[str] = []
autosummary_generate = False
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = True  # an "Attributes:" section must not document a field twice

# Dataclass fields named alike in several configs (``steps``, ``planner``, ``policy``) make
# Sphinx's implicit links from type fields ambiguous; an ambiguous implicit link is not an
# error in the docs, so only that warning class is silenced (bad markup, a missing page,
# anchor or included file still fail the -W build).
suppress_warnings = ["ref.python"]

html_theme = "furo"
html_title = f"usvauv-mj {release}"
html_static_path: list[str] = []
html_logo = None
pygments_style = "sphinx"

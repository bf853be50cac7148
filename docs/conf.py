"""Sphinx configuration of the uavspoof-env documentation (MyST Markdown, furo).

Build: ``sphinx-build -W --keep-going -n -b html docs docs/_build/html`` (``pip install -e
".[docs]"``). The environment card's tables, the API page and the committed result tables
are generated at build time by ``docs/_ext/uavspoof_docs.py`` into ``docs/_generated/``; the
benchmark tables are the files the benchmarks write (``benchmarks/results/*.md``), included as they are.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))  # the packages, importable from a checkout without installing
sys.path.insert(0, str(DOCS / "_ext"))

project = "uavspoof-env"
author = "the uavspoof-env authors"
copyright = "2026, the uavspoof-env authors"
release = version = tomllib.loads((DOCS.parent / "pyproject.toml").read_text())["project"]["version"]

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "uavspoof_docs",
]

source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store"]

# MyST: heading anchors (h1-h3) with GitHub's slugs, so "## Gain and D" is decisions.md#gain-and-d
myst_heading_anchors = 3
myst_enable_extensions: list[str] = []

# autodoc: docstrings are reST with numpydoc-style sections
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the signatures keep the names; types are in the docstrings
autodoc_inherit_docstrings = False  # the libraries' own docstrings (gymnasium's Google style) are not ours
autodoc_mock_imports = ["ray", "benchmarl", "torchrl", "tianshou", "tensordict"]
napoleon_google_docstring = False
napoleon_numpy_docstring = True

# nitpicky (-n). What stays unresolved, by rule rather than one by one:
nitpick_ignore_regex = [
    # other libraries and the standard library: no inventory to link to (no network at build time)
    (
        r"py:.*",
        r"(numpy|np|scipy|gymnasium|pettingzoo|stable_baselines3|torch|torchrl|tensordict|benchmarl|casadi|numba|ray|supersuit|importlib|collections)(\..*)?",
    ),
    # private helpers (a leading underscore anywhere in the path) are not in the reference
    (r"py:.*", r"(.*\.)?_[A-Za-z]\w*(\..*)?"),
    # module constants have no docstrings, so autodoc documents none of them
    (r"py:data", r".*"),
    # a numpydoc type field written as prose or a shape ("(N+1, 4)"), not a name
    (r"py:class", r".*[^\w.].*|\d.*"),
]
# names that docstrings cite unqualified from another module (Sphinx resolves only qualified ones)
nitpick_ignore = [
    ("py:class", "ScenarioConfig"),
    ("py:func", "make_scenario"),
    ("py:func", "thread_chunks"),
    ("py:class", "AutoresetMode"),
    ("py:meth", "LearningReward.step_terms"),
]

html_theme = "furo"
html_title = "uavspoof-env"
html_static_path: list[str] = []

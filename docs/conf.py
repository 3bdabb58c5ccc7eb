"""Sphinx configuration of the sb3-gaxnet documentation.

Build with ``make docs`` (``python -m sphinx -W --keep-going -b html docs docs/_build/html``).
The build reads only the installed packages and the files of this repository: nothing is fetched
from the network (no intersphinx inventories, no remote images).
"""

from __future__ import annotations

import sb3_gaxnet

# -- Project -------------------------------------------------------------------------------------
project = "sb3-gaxnet"
author = "the sb3-gaxnet authors"
copyright = "the sb3-gaxnet authors, MIT License"
release = sb3_gaxnet.__version__
version = ".".join(release.split(".")[:2])

# -- General -------------------------------------------------------------------------------------
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext"}
root_doc = "index"
# docs/results/ holds the committed benchmark outputs: its Markdown tables are included into
# reproducing.rst, never built as pages of their own.
exclude_patterns = ["_build", "results", "Thumbs.db", ".DS_Store"]
templates_path: list[str] = []

# No network at build time.
intersphinx_mapping: dict[str, tuple[str, str | None]] = {}

nitpicky = False
default_role = "literal"

# -- Autodoc -------------------------------------------------------------------------------------
# The docstrings are reST with :param: fields, as in Stable-Baselines3 and sb3-contrib.
autodoc_default_options = {
    "members": True,
    "member-order": "bysource",
    "show-inheritance": True,
}
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented"
# Only this project's own docstrings: methods that override Gymnasium, SB3 or PettingZoo ones
# without a docstring of their own stay undocumented instead of inheriting a foreign format.
autodoc_inherit_docstrings = False
autodoc_class_signature = "mixed"
autoclass_content = "class"
autodoc_preserve_defaults = True

# -- MyST (Markdown includes: CHANGELOG.md and the tables of docs/results/) ----------------------
myst_heading_anchors = 3

# -- HTML ----------------------------------------------------------------------------------------
html_theme = "sphinx_rtd_theme"
html_title = f"sb3-gaxnet {release}"
html_static_path: list[str] = []
html_theme_options = {
    "navigation_depth": 3,
    "collapse_navigation": False,
}
html_show_sourcelink = False

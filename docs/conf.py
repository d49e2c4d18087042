"""Sphinx configuration of the exo_design documentation (``make docs``; warnings are errors there)."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent))

from exo_design.version import __version__  # noqa: E402

project = "exo_design"
author = "exo_design developers"
copyright = "2026, exo_design developers"
release = version = __version__

extensions = ["myst_nb", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "cli_reference", "file_formats",
              "review_notebooks"]
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
nb_execution_mode = "off"  # the site renders notebooks, never runs them (review_notebooks: executed by make report)
nb_merge_streams = True
nb_render_markdown_format = "myst"  # the notebooks' Markdown outputs hold tables, which CommonMark lacks
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]
html_theme = "furo"
html_title = f"exo_design {__version__}"
napoleon_google_docstring = False
napoleon_numpy_docstring = True
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc sections hold the types and units
nitpicky = False

"""Sphinx configuration: MyST Markdown pages, the API from the docstrings, and the design-file
reference generated from the schema at every build (``_ext/design_reference.py``)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

import ttdesign

project = "ttdesign"
author = "ttdesign developers"
copyright = "ttdesign developers"
version = release = ttdesign.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "design_reference",
]
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build", "_generated"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
napoleon_numpy_docstring = True
napoleon_google_docstring = False

html_theme = "alabaster"
html_title = f"ttdesign {release}"
# Wide enough for the design-file reference and the comparison tables.
html_theme_options = {"page_width": "1320px", "sidebar_width": "220px", "body_max_width": "none"}
html_static_path = ["_static"]
html_css_files = ["custom.css"]

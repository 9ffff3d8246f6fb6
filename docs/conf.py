"""Sphinx configuration of the viscobond documentation.

Build: ``python -m sphinx -W -b html docs docs/_build/html`` (``pip install -e ".[docs]"``).
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "_ext"))

project = "viscobond"
author = "the viscobond developers"
copyright = "viscobond developers, MIT licence"
try:
    from importlib.metadata import version as _version

    release = _version("viscobond")
except Exception:  # noqa: BLE001 - building from a tree that is not installed
    release = "0.1.0"
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "viscodocs",         # docs/_ext/viscodocs.py: schema tables, the namespace
]

exclude_patterns = ["_build", "examples/*-out", "Thumbs.db", ".DS_Store"]
root_doc = "index"
language = "en"
today_fmt = "%Y-%m-%d"

# -- autodoc / napoleon -----------------------------------------------------------------
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "none"          # signatures only; the docstrings say the types
autodoc_preserve_defaults = True    # show defaults as written (np.inf, not inf)
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True

# -- HTML -------------------------------------------------------------------------------
html_theme = "alabaster"
html_title = f"viscobond {release}"
html_theme_options = {"description": "bonded spheres around the Maxwell viscoelastic bond",
                      "fixed_sidebar": True}
html_static_path = []

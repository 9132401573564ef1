"""Sphinx configuration of the momex_opt documentation site.

Build (from the repository root; the README's "Documentation" section has the command)::

    .venv/bin/python -m sphinx -W --keep-going -b html docs docs/_build/html

Warnings are errors (``-W``), in CI too: ``tests/test_docs_build.py`` builds a copy of
this folder. No warning class is silenced. Nothing is fetched from the network
(no intersphinx) and no notebook is executed (``nb_execution_mode = "off"``; the test
suite runs every notebook, ``tests/test_notebooks.py``).
"""

from pathlib import Path
import sys

import momex_opt

sys.path.insert(0, str(Path(__file__).parent / "_ext"))   # momex_docs

project = "momex_opt"
author = "momex_opt contributors"
copyright = "momex_opt contributors, MIT licence"
release = momex_opt.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",          # MyST Markdown pages and the jupytext notebooks (includes myst_parser)
    "momex_docs",       # docs/_ext/momex_docs.py
]

# The source folder: Markdown and reStructuredText pages here, the notebooks through
# the symlink notebooks -> ../notebooks (jupytext percent scripts, read as notebooks).
# Only the .py files there are notebooks: this file is not one, and an .ipynb pair of
# a notebook (jupytext --set-formats ipynb,py:percent) would be a second copy of it.
exclude_patterns = ["_build", "_ext", "_templates", "*.py",
                    "notebooks/*.ipynb", "notebooks/.ipynb_checkpoints"]
root_doc = "index"
# docstrings write time derivatives with primes (x' = A x): no curly quotes
smartquotes = False
templates_path = ["_templates"]

# --- API reference: a page per module (docs/_ext/momex_docs.py writes api/*.rst),
# a page per object (autosummary, generated/*.rst) -----------------------------------
# The top-level namespace (momex_opt.__all__) first; then the subpackages and modules,
# each with the names of its __all__ (or, without one, what it defines) that are not
# top-level names, and links to the top-level pages for those that are: an object is
# documented once. Re-exported constants get their definition's #: comment.
momex_api_modules = [
    "momex_opt",
    "momex_opt.orbit", "momex_opt.formation", "momex_opt.linear", "momex_opt.stability",
    "momex_opt.certify", "momex_opt.sim", "momex_opt.ocp", "momex_opt.mpc",
    "momex_opt.campaign",
    "momex_opt.problems", "momex_opt.plots", "momex_opt.results", "momex_opt.progress",
]
autosummary_generate = True   # set to the api/*.rst pages by momex_docs.write_api_pages
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "none"          # the numpydoc Parameters sections give types and units
autodoc_preserve_defaults = True    # show `j2=True`, not evaluated constants

numpydoc_show_class_members = False   # the class template lists members (autodoc)
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()    # formatting is checked by docutils under -W

# --- MyST and notebooks -------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
nb_custom_formats = {".py": "momex_docs.read_percent_script"}
nb_execution_mode = "off"

# --- HTML ---------------------------------------------------------------------------
html_theme = "alabaster"
html_title = f"momex_opt {release}"
html_static_path = []
html_theme_options = {
    "description": "Satellite formations held by momentum exchange",
    "fixed_sidebar": True,
    "page_width": "1240px",       # the wide tables of docs/*.md (mutation_report)
    "sidebar_width": "240px",
    "body_max_width": "none",
}


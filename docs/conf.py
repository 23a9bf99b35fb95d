"""Sphinx configuration of servoarm's documentation site (``make docs``).

Sphinx was chosen over MkDocs because its autodoc reads the docstrings of the installed package
(numpydoc sections through napoleon), sphinx-gallery runs the tutorials as scripts while the site
is built (their figures and printed numbers are the build's own), and its search index is a
script file, so the search works from a folder opened from disk. The API pages and the schema
pages are generated here from the package itself, so that they cannot drift from the code.
"""

import sys
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))

import generate  # noqa: E402  (docs/generate.py: API and schema pages from the package)

project = "servoarm"
author = "the servoarm developers"
from importlib.metadata import version as _version  # noqa: E402

release = _version("servoarm")

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = [
    "_build",
    "tutorials/*.py",
    "tutorials/README.txt",
    "generated/tutorials/*.ipynb",
    "generated/tutorials/*.py",
    "generated/tutorials/*.zip",
    "generated/tutorials/*.json",
]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]

autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_numpy_docstring = True
napoleon_google_docstring = False

sphinx_gallery_conf = {
    "examples_dirs": "tutorials",
    "gallery_dirs": "generated/tutorials",
    "filename_pattern": r"/\d\d_",  # every numbered tutorial runs while the site is built
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "matplotlib_animations": False,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "write_computation_times": False,
}

html_theme = "furo"
html_title = f"servoarm {release}"
html_show_sourcelink = False
html_static_path = []

generate.write_pages(HERE / "generated")
html_show_search_summary = False  # the summaries are fetched, which a page opened from disk may not do

"""Sphinx configuration of the hri-envs site: ``make docs`` builds it into docs/_build/html with
warnings as errors and nitpicky cross-references (``-W -n``)."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # the packages of this checkout, not an installed copy
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

project = "hri-envs"
author = "the hri-envs authors"
copyright = "2026, the hri-envs authors"  # noqa: A001 (Sphinx's name)
from hri_envs import __version__ as release  # noqa: E402

version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "hri_docs",  # the env pages and the API pages, generated from the registry at build time
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_ext", "**/README.md"]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 4

html_theme = "furo"
html_title = "hri-envs"
html_static_path: list[str] = []

# Extras a machine may lack are mocked, so the API pages build everywhere (CI installs them all).
autodoc_mock_imports = [name for name in ("qi", "mediapipe", "ray") if importlib.util.find_spec(name) is None]
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the docstrings say the types, in words and shapes
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True}
napoleon_numpy_docstring = True
napoleon_google_docstring = True  # the docstrings use "Args:" and "Returns:"
napoleon_use_rtype = False
napoleon_use_ivar = True  # "Attributes:" as fields: dataclass fields are documented by autodoc already

nitpicky = True
# Other projects' names are not checked: their inventories (intersphinx) cannot be fetched by a
# build that must pass offline from a clean clone. Private names (a leading underscore) are not
# part of the API reference, so a base class or helper named that way has no page to link to.
_THIRD_PARTY = (
    "numpy np torch gymnasium gym stable_baselines3 sb3 pybullet ray qi mediapipe cv2 PIL matplotlib "
    "imageio tqdm rich tensorboard skimage"
).split()
_EXTERNAL = "|".join(sorted({*_THIRD_PARTY, *sys.stdlib_module_names}, key=len, reverse=True))
nitpick_ignore_regex = [
    (r"py:.*", rf"({_EXTERNAL})(\..*)?"),
    (r"py:.*", r"(.*\.)?_[A-Za-z]\w*(\..*)?"),
]
autodoc_inherit_docstrings = False  # a torch or Gymnasium method docstring is theirs to render

# napoleon makes a cross-reference of each word of a parameter's type; these are words, not types.
nitpick_ignore = [("py:class", "sequence")]

"""Doctests of the three packages (``pytest --doctest-modules hri_envs predictors agents``): a
module that imports an extra this machine lacks (libqi's ``qi``, ``mediapipe``, ``ray``) at its
top level is not collected, and the skip says which extra would bring it."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

EXTRAS = {"qi": "robot", "mediapipe": "pose", "ray": "ray"}
PACKAGES = ("hri_envs", "predictors", "agents")
_ROOT = Path(__file__).resolve().parent


def _missing_extra(path: Path) -> str | None:
    """The first extra whose module ``path`` imports at its top level and is not installed."""
    try:
        tree = ast.parse(path.read_text())
    except (OSError, SyntaxError):
        return None
    for node in tree.body:
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        for name in names:
            top = name.split(".")[0]
            if top in EXTRAS and importlib.util.find_spec(top) is None:
                return top
    return None


def pytest_ignore_collect(collection_path: Path, config) -> bool | None:
    path = Path(collection_path)
    if path.suffix != ".py" or not config.getoption("doctestmodules", False):
        return None
    try:
        package = path.resolve().relative_to(_ROOT).parts[0]
    except ValueError:
        return None
    if package in PACKAGES and path.name != "conftest.py":
        missing = _missing_extra(path)
        if missing:
            print(
                f"conftest: {path.relative_to(_ROOT)} not collected: it needs {missing!r} (the {EXTRAS[missing]!r} extra)"
            )
            return True
    return None

"""Shared fixtures: the real Human3.6M directory (skips cleanly without it)."""

import os
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def h36m_dir() -> Path:
    raw = os.environ.get("HRI_H36M_DIR")
    if not raw:
        pytest.skip("HRI_H36M_DIR is not set: the real Human3.6M recordings are not available here")
    path = Path(raw)
    if not path.is_dir():
        pytest.skip(f"HRI_H36M_DIR={raw} is not a directory")
    return path

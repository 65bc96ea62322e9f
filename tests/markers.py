"""Skip markers shared by the test files (``from markers import needs_qi``)."""

import importlib.util

import pytest

#: libqi's Python bindings: the real-robot bridge and the fake Pepper need them.
HAVE_QI = importlib.util.find_spec("qi") is not None
needs_qi = pytest.mark.skipif(
    not HAVE_QI, reason="libqi's Python bindings (pip install qi, the 'robot' extra) are not installed"
)

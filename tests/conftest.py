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


@pytest.fixture(autouse=True)
def _default_sigint():
    """Every test starts and ends with Python's own Ctrl-C handler. A test that leaves another
    one (or SIG_IGN, which child processes inherit) would turn later Ctrl-C tests into hangs;
    it is restored here and named in a warning, so the leak is found without breaking the rest."""
    import signal
    import warnings

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    handler = signal.getsignal(signal.SIGINT)
    if handler is not signal.default_int_handler:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        warnings.warn(f"the test left SIGINT handled by {handler!r}; restored Python's default", stacklevel=1)

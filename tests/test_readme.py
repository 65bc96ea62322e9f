"""Every Python block of the README runs as written, each in a fresh interpreter (a block that
registers a forecaster name must not meet the name from an earlier block). A block that reads
Human3.6M (``motion="h36m"``, ``HRI_H36M_DIR``) skips without the recordings."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCKS = re.findall(r"^```python\n(.*?)^```", (ROOT / "README.md").read_text(), re.S | re.M)


def test_the_readme_has_python_blocks_and_fits():
    assert len(BLOCKS) >= 3  # the quickstart, and a forecaster of your own in each space
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_block_runs(index, tmp_path):
    code = BLOCKS[index]
    if ("h36m" in code or "HRI_H36M_DIR" in code) and not os.environ.get("HRI_H36M_DIR"):
        pytest.skip("this README block reads Human3.6M: HRI_H36M_DIR is not set")
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    done = subprocess.run(
        [sys.executable, "-c", code + "\nprint('block finished')"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, f"README block {index} failed:\n{code}\n{done.stderr[-3000:]}"
    assert done.stdout.strip().endswith("block finished")

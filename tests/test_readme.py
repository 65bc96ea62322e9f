"""Every Python block of the README and of the site's guide pages (docs/*.md) runs as written,
each in a fresh interpreter (a block that registers a forecaster name must not meet the name
from an earlier block). A block that reads Human3.6M (``motion="h36m"``, ``HRI_H36M_DIR``) skips
without the recordings."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCKS = FENCE.findall((ROOT / "README.md").read_text())
ALL_BLOCKS = [(page.relative_to(ROOT), code) for page in PAGES for code in FENCE.findall(page.read_text())]


def test_the_readme_has_python_blocks_and_fits():
    assert len(BLOCKS) >= 3  # the quickstart, and a forecaster of your own in each space
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


@pytest.mark.slow
@pytest.mark.parametrize("page, code", ALL_BLOCKS, ids=[f"{p}:{i}" for i, (p, _) in enumerate(ALL_BLOCKS)])
def test_python_block_runs(page, code, tmp_path):
    if page.name == "real_robot.md":
        pytest.skip("this block talks to a real Pepper over NAOqi (docs/real_robot.md)")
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
    assert done.returncode == 0, f"{page}: a Python block failed:\n{code}\n{done.stderr[-3000:]}"
    assert done.stdout.strip().endswith("block finished")

"""No figure lost: every number of an old README (a git revision) that the current README no
longer holds must appear somewhere under docs/. Prints the missing ones; exit 1 if any.

    python tools/check_readme_numbers.py [REV]     # REV: the revision of the old README (HEAD~1)
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

from predictors.cli import HelpFormatter

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"(?<![\w.])[-+]?\d[\d,]*(?:\.\d+)?(?![\w])")


def numbers(text: str) -> set[str]:
    return {m.group().lstrip("+-") for m in NUMBER.finditer(text)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    p.add_argument("rev", nargs="?", default="HEAD~1", help="git revision holding the old README.md")
    args = p.parse_args(argv)
    old = subprocess.run(
        ["git", "show", f"{args.rev}:README.md"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    kept = numbers((ROOT / "README.md").read_text())
    docs = set()
    for path in (ROOT / "docs").rglob("*"):
        if path.suffix in (".md", ".json", ".rst") and "_build" not in path.parts:
            docs |= numbers(path.read_text(errors="replace"))
    left = numbers(old) - kept
    missing = sorted(left - docs)
    print(
        f"{len(numbers(old))} distinct numbers in the old README, {len(left)} left it, {len(missing)} of those not in docs/"
    )
    for n in missing:
        print("missing:", n)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())

"""``python -m predictors {evaluate,plot,list} ...``: the package's command lines (``--help``
lists them)."""

from __future__ import annotations

import sys

COMMANDS = """
  evaluate   the Human3.6M benchmark (python -m predictors.evaluate --help)
  plot       Figure-3 stick figures and error-vs-horizon plots (python -m predictors.plot --help)
  list       every forecaster name the registry resolves, with its description
Training is python -m predictors.train --help."""


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    usage = "usage: python -m predictors {evaluate,plot,list} [args ...]"
    if not argv or argv[0] in ("-h", "--help"):
        print(usage)
        print(COMMANDS)
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command == "evaluate":
        from .evaluate import main as run
    elif command == "plot":
        from .plot import main as run
    elif command == "list":
        import predictors

        for name in predictors.names():
            print(predictors.describe(name))
        return 0
    else:
        print(f"{usage}\npredictors: error: unknown command {command!r}", file=sys.stderr)
        return 2
    return run(rest)


if __name__ == "__main__":
    sys.exit(main())

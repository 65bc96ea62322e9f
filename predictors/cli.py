"""What the command lines of :mod:`predictors` and :mod:`agents` share: one class of usage error,
the one wrapper that turns errors into exit codes, the help formatter, the signal flag and the
``--subject`` check.

The libraries raise; only :func:`run_cli` (called from each command's ``__main__`` guard)
decides how a process ends:

* :class:`UsageError` (a bad argument, a run directory that does not fit, data that cannot
  be read; also the error types a command names in ``usage_errors``): one line
  ``PROG: error: MESSAGE`` on stderr, exit code 2;
* :class:`RunError` (a run that cannot go on: a full disk, a dead worker): the same one line,
  exit code 1; what was written before it stays whole;
* :class:`Interrupted` or ``KeyboardInterrupt`` (Ctrl-C, SIGTERM; the command has saved what it
  had and said so): exit code 130;
* anything else is a bug, and keeps its traceback. ``HRI_DEBUG=1`` shows every traceback.

Light: no torch, no Gymnasium.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Callable
from typing import Any, NoReturn

__all__ = [
    "HelpFormatter",
    "Interrupted",
    "RunError",
    "StopOnSignal",
    "UsageError",
    "check_subject",
    "one_line",
    "run_cli",
]


class UsageError(ValueError):
    """A bad argument, or an input (a file, a directory, a run) that does not fit: one line and
    exit code 2 from :func:`run_cli`."""


class RunError(RuntimeError):
    """A run that cannot go on (a full disk, a dead worker); its files up to then are whole:
    one line and exit code 1 from :func:`run_cli`."""


class Interrupted(Exception):
    """Stopped by a signal after saving what there was (the command has said what and where):
    exit code 130 from :func:`run_cli`."""


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (its type's name when it has none)."""
    return " ".join(str(exc.args[0] if isinstance(exc, KeyError) and exc.args else exc).split()) or type(exc).__name__


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """``--help`` shows every option's default and keeps the description's own line breaks (an
    option that is required, a flag, or one whose default is None, which its help explains,
    shows none)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.required or action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def check_subject(parser: argparse.ArgumentParser, subject: int, need_data: bool = True) -> None:
    """A ``--subject`` argument: one of Human3.6M's subjects and, with ``need_data``, one whose
    recordings are in ``$HRI_H36M_DIR``; else ``parser``'s one-line error (exit code 2)."""
    from hri_envs.motion.h36m import DataNotFoundError, parse_subjects, subject_root

    try:
        parse_subjects(subject)
        if need_data:
            subject_root(subject)
    except (ValueError, DataNotFoundError) as exc:
        parser.error(f"--subject {subject}: {exc}")


def run_cli(main: Callable[[], Any], prog: str, usage_errors: tuple[type[BaseException], ...] = ()) -> NoReturn:
    """Run ``main()`` and exit: with its return value when it is an int (else 0), or with the
    code of the error it raised (see the module docstring). ``prog`` prefixes the one line."""
    code: int
    reported: tuple[type[BaseException], ...] = (UsageError, RunError, *usage_errors)
    try:
        result = main()
        code = result if isinstance(result, int) and not isinstance(result, bool) else 0
    except (Interrupted, KeyboardInterrupt):
        code = 130
    except reported as exc:
        if os.environ.get("HRI_DEBUG"):
            raise
        hint = " (HRI_DEBUG=1 shows the traceback)" if isinstance(exc, TypeError) else ""
        print(f"{prog}: error: {one_line(exc)}{hint}", file=sys.stderr, flush=True)
        code = 1 if isinstance(exc, RunError) else 2
    raise SystemExit(code)


class StopOnSignal:
    """Ctrl-C and SIGTERM set ``signum`` instead of raising wherever the program happens to
    be (in the middle of writing a checkpoint, say); the loop reads it at its next step and
    stops there, so what it writes then is whole. A context manager (the previous handlers
    come back on exit), or :meth:`install` / :meth:`restore`. Outside the main thread signals
    stay as they are."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    @property
    def stopped(self) -> bool:
        return self.signum is not None

    def _handle(self, signum, frame) -> None:
        self.signum = signum

    def install(self) -> StopOnSignal:
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: signals stay as they are
                pass
        return self

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    def __enter__(self) -> StopOnSignal:
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()

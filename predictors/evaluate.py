"""The Human3.6M motion-prediction benchmark (Euler-angle error), library and CLI.

Reproduces ``motion_prediction_protocol.md`` exactly: for each action, the 8 seeded test
windows of the subject (:func:`predictors.windows.test_windows`), the predictor called with
the 50 observed frames ``(8, 50, 99)`` float32, ``horizon=25`` and ``actions=[action] * 8``,
its 25 un-normalised 99-column frames compared with the true frames 50..74 by
:func:`hri_envs.motion.euler_error`, the mean over the 8 windows, reported at frames
1, 3, 7, 9, 13, 24 (80 ... 1000 ms); the average row is the mean over the evaluated actions.

Library::

    from predictors.evaluate import evaluate
    res = evaluate("zero_velocity", "/data/h3.6m", subject=11, actions="all")
    res.results["walking"][80]; res.missing; res.average; print(res.to_markdown())
    results, missing = res                     # it also unpacks as (results, missing)

The training loop can call it every validation step: test windows are cached in memory.

CLI::

    python -m predictors.evaluate --data-dir DIR [--subject 5] --predictor NAME
        [--checkpoint PATH] [--actions walking,eating,smoking,discussion | all] [--json OUT.json]

``--data-dir`` defaults to ``$HRI_H36M_DIR``; ``--actions`` defaults to the four actions of the
literature's tables (walking, eating, smoking, discussion); ``--checkpoint`` is passed to
``make`` as ``checkpoint=PATH``. Errors (bad data directory, unknown predictor or action) are one
line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from hri_envs.forecasting import make
from hri_envs.motion import (
    ACTIONS, HORIZON_FRAMES, HORIZONS_MS, DataNotFoundError, H36MDataset, MotionClip, NormalizationStats,
    euler_error, parse_actions, resolve_data_dir,
)

from .windows import FPS, SOURCE_LEN, TARGET_LEN, TEST_SEED, test_windows

#: The four actions of the literature's tables; the CLI's default.
DEFAULT_ACTIONS = ("walking", "eating", "smoking", "discussion")


@dataclass
class EvaluationResult:
    """What :func:`evaluate` returns.

    Attributes:
        predictor: the predictor's name.
        subject: the evaluated subject.
        results: ``{action: {80: e, 160: e, 320: e, 400: e, 560: e, 1000: e}}`` for the
            evaluated actions, in the requested order.
        missing: requested actions not evaluated because a sub-action is absent.
        per_frame: ``{action: (25,) array}``: the mean error at every predicted frame.
        starts: ``{action: [8 starts]}``: the seeded draw used.
        seconds: wall-clock time of the evaluation.
        actions: the requested actions, in order (evaluated and missing).
    """

    predictor: str
    subject: int
    results: dict[str, dict[int, float]]
    missing: list[str]
    per_frame: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    starts: dict[str, list[int]] = field(default_factory=dict, repr=False)
    seconds: float = 0.0
    actions: tuple[str, ...] = ()

    def __iter__(self):
        """``results, missing = evaluate(...)``."""
        yield self.results
        yield self.missing

    @property
    def average(self) -> dict[int, float] | None:
        """The mean over evaluated actions per horizon, or None when none was evaluated."""
        if not self.results:
            return None
        return {ms: float(np.mean([r[ms] for r in self.results.values()])) for ms in HORIZONS_MS}

    def to_json_dict(self) -> dict:
        """``{"predictor", "subject", "results": {action: {"80": e, ...}}, "missing"}``."""
        return {
            "predictor": self.predictor,
            "subject": self.subject,
            "results": {a: {str(ms): float(e) for ms, e in r.items()} for a, r in self.results.items()},
            "missing": list(self.missing),
        }

    def to_markdown(self, decimals: int = 3) -> str:
        """The table: one row per requested action (missing ones say so), then the average."""
        order = list(self.actions) or [a for a in ACTIONS if a in self.results or a in self.missing]
        lines = ["| action | " + " | ".join(str(ms) for ms in HORIZONS_MS) + " |",
                 "|---|" + "---|" * len(HORIZONS_MS)]
        for a in order:
            if a in self.results:
                cells = [f"{self.results[a][ms]:.{decimals}f}" for ms in HORIZONS_MS]
            else:
                cells = ["missing"] * len(HORIZONS_MS)
            lines.append(f"| {a} | " + " | ".join(cells) + " |")
        avg = self.average
        if avg is not None:
            lines.append(f"| average ({len(self.results)}) | " + " | ".join(f"{avg[ms]:.{decimals}f}" for ms in HORIZONS_MS) + " |")
        return "\n".join(lines)


def _predictor_name(predictor: Any) -> str:
    if isinstance(predictor, str):
        return predictor
    return str(getattr(predictor, "name", None) or type(predictor).__name__)


def _subject_dataset(data_dir, subject: int) -> H36MDataset:
    root = resolve_data_dir(data_dir)
    folder = root / f"S{int(subject)}"
    if not folder.is_dir() or not any(folder.glob("*.txt*")):
        hint = " (subject 5, the test subject, is not in the shared copy; try --subject 11)" if int(subject) == 5 else ""
        raise DataNotFoundError(f"no recordings of subject {int(subject)} in {str(root)!r}{hint}")
    return H36MDataset(root, subjects=[int(subject)], actions=ACTIONS, warn_missing=False)


def predict_windows(predictor: Any, windows: np.ndarray, action: str, subject: int | None = None,
                    label: str | None = None) -> np.ndarray:
    """The protocol's call on (B, 75, 99) windows: ``predict(frames 0..49, 25, [action] * B)``.

    Privileged forecasters (``privileged = True``) are first bound to the windows with
    ``bind_episode(clips, 49)``. Returns the (B, 25, 99) prediction; a wrong shape raises
    ValueError.
    """
    windows = np.asarray(windows, dtype=np.float32)
    history = np.array(windows[:, :SOURCE_LEN], dtype=np.float32)  # a writable copy
    if getattr(predictor, "privileged", False) and callable(getattr(predictor, "bind_episode", None)):
        predictor.bind_episode([MotionClip(w, fps=FPS, action=action, subject=subject) for w in windows],
                               [SOURCE_LEN - 1] * len(windows))
    prediction = np.asarray(predictor.predict(history, TARGET_LEN, actions=[action] * len(windows)))
    expected = (len(windows), TARGET_LEN, windows.shape[-1])
    if prediction.shape != expected:
        raise ValueError(f"predictor {label or _predictor_name(predictor)!r} returned shape {prediction.shape} "
                         f"for {action}; expected {expected} (B, horizon, 99)")
    return prediction


def evaluate(predictor: Any, data_dir: str | Path | None = None, subject: int = 5,
             actions: Sequence[str] | str = "all", stats: NormalizationStats | None = None, *,
             seed: int = TEST_SEED, name: str | None = None) -> EvaluationResult:
    """Run the benchmark on one subject.

    Args:
        predictor: anything with ``predict(history, horizon, actions=None)`` (a registered name
            is built with :func:`hri_envs.forecasting.make`). Privileged forecasters
            (``privileged = True``, e.g. the oracle) get ``bind_episode(clips, 49)`` with the
            8 windows first.
        data_dir: the Human3.6M root (default ``$HRI_H36M_DIR``).
        subject: the evaluated subject (5 is the protocol's test subject; 11 the usual
            validation subject).
        actions: "all", a comma-separated string or a sequence of names.
        stats: optional training statistics. None (the default) compares with the raw ground
            truth (protocol section 5). Given, the ground truth first goes through
            normalise / un-normalise (ignored columns replaced by the training mean), the
            reference code's model evaluation; the protocol notes this changes no value at 3
            decimals.
        seed: the test-draw seed (the protocol's 1234567890).
        name: the name reported for the predictor.

    Returns:
        :class:`EvaluationResult` (``results`` {action: {ms: error}}, ``missing`` [actions]).

    Raises:
        DataNotFoundError: no data directory, or no recording of the subject at all.
        ValueError: an unknown action, or a prediction of the wrong shape.
    """
    t0 = time.perf_counter()
    wanted = tuple(dict.fromkeys(parse_actions(actions)))  # in order, without repeats
    dataset = _subject_dataset(data_dir, subject)
    if isinstance(predictor, str):
        name = name or predictor
        predictor = make(predictor)
    label = name or _predictor_name(predictor)
    results: dict[str, dict[int, float]] = {}
    per_frame: dict[str, np.ndarray] = {}
    starts_by_action: dict[str, list[int]] = {}
    missing: list[str] = []
    for action in wanted:
        if not (dataset.has(subject, action, 1) and dataset.has(subject, action, 2)):
            missing.append(action)
            continue
        windows, starts = test_windows(dataset, subject, action, seed=seed)
        target = windows[:, SOURCE_LEN:]
        if stats is not None:
            target = stats.unnormalize(stats.normalize(target.astype(np.float64)))
        prediction = predict_windows(predictor, windows, action, subject, label)
        errors = euler_error(prediction.astype(np.float32), target).mean(axis=0)
        per_frame[action] = errors
        results[action] = {ms: float(errors[f]) for ms, f in zip(HORIZONS_MS, HORIZON_FRAMES)}
        starts_by_action[action] = starts
    return EvaluationResult(label, int(subject), results, missing, per_frame, starts_by_action,
                            time.perf_counter() - t0, tuple(wanted))


# ---------------------------------------------------------------------------------------------
# CLI


class _CliError(Exception):
    pass


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def build_predictor(name: str, checkpoint: str | None = None) -> Any:
    """``make(name)`` or ``make(name, checkpoint=PATH)``; errors become one-line messages."""
    kwargs = {} if checkpoint is None else {"checkpoint": checkpoint}
    try:
        return make(name, **kwargs)
    except (KeyError, ValueError, TypeError, ImportError, OSError) as exc:
        raise _CliError(_one_line(exc)) from exc


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m predictors.evaluate",
        description="Human3.6M motion-prediction benchmark (Euler-angle error at 80-1000 ms).")
    p.add_argument("--data-dir", default=None, help="Human3.6M root holding S<n>/ (default: $HRI_H36M_DIR)")
    p.add_argument("--subject", type=int, default=5, help="evaluated subject (default 5, the test subject)")
    p.add_argument("--predictor", required=True, help="a registered forecaster name (hri_envs.forecasting.names())")
    p.add_argument("--checkpoint", default=None, help="passed to the predictor's factory as checkpoint=PATH")
    p.add_argument("--actions", default=",".join(DEFAULT_ACTIONS),
                   help="comma-separated action names or 'all' (default: walking,eating,smoking,discussion)")
    p.add_argument("--json", dest="json_out", default=None, metavar="OUT.json", help="also write the results as JSON")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        try:
            actions = parse_actions(args.actions)
            if not actions:
                raise ValueError("--actions is empty")
            resolve_data_dir(args.data_dir)
        except (ValueError, DataNotFoundError) as exc:
            raise _CliError(_one_line(exc)) from exc
        predictor = build_predictor(args.predictor, args.checkpoint)
        try:
            res = evaluate(predictor, args.data_dir, subject=args.subject, actions=actions, name=args.predictor)
        except (DataNotFoundError, ValueError) as exc:
            raise _CliError(_one_line(exc)) from exc
        print(f"Euler-angle error, Human3.6M subject {res.subject}, predictor {res.predictor} "
              f"(mean over 8 seeded windows per action; {res.seconds:.2f} s)\n")
        print(res.to_markdown())
        if res.missing:
            print(f"\nmissing (a sub-action is absent for S{res.subject}, not evaluated): {', '.join(res.missing)}")
        if args.json_out:
            try:
                out = Path(args.json_out)
                if out.parent != Path(""):
                    out.parent.mkdir(parents=True, exist_ok=True)
                out.write_text(json.dumps(res.to_json_dict(), indent=2) + "\n")
            except OSError as exc:
                raise _CliError(f"cannot write {args.json_out}: {_one_line(exc)}") from exc
    except _CliError as exc:
        print(f"predictors.evaluate: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The Human3.6M motion-prediction benchmarks, library and CLI: the Euler-angle error and the 3D
mean per-joint position error (MPJPE, mm).

The 3D protocol (``metric="mpjpe"``, ``--metric mpjpe``; its golden numbers are also held by
``tests/test_evaluate.py``): 256 seeded windows per action (the same draw continued), the
observed frames given to the forecaster in its own space (exp-maps, or body-frame joint
positions for a ``space = "positions"`` forecaster), exp-map forecasts turned into positions by
forward kinematics with the root removed, the prediction completed from its 22 joints
(:func:`hri_envs.motion.positions.complete_joints`) and compared with the truth over all 32
joints (:func:`hri_envs.motion.positions.mpjpe_mm`).

The Euler protocol:
Reproduces the benchmark protocol exactly (the golden numbers are held by
``tests/test_evaluate.py``): for each action, the 8 seeded test
windows of the subject (:func:`predictors.windows.test_windows`), the predictor called with
the 50 observed frames ``(8, 50, 99)`` float32, ``horizon=25`` and ``actions=[action] * 8``,
its 25 un-normalised 99-column frames compared with the true frames 50..74 by
:func:`hri_envs.motion.euler_error`, the mean over the 8 windows, reported at frames
1, 3, 7, 9, 13, 24 (80 ... 1000 ms); the average row is the mean over the evaluated actions.

Library::

    from predictors.evaluate import evaluate
    res = evaluate("zero_velocity", "DIR", subject=11, actions="all")
    res.results["walking"][80]; res.missing; res.average; print(res.to_markdown())
    results, missing = res                     # it also unpacks as (results, missing)

The training loop can call it every validation step: test windows are cached in memory.
The module keeps the benchmark whole (its result type, the paired statistics between
predictors and the command line that prints them), hence its length of about 460 lines.

CLI::

    python -m predictors.evaluate --data-dir DIR [--subject 5] --predictor NAME
        [--checkpoint PATH] [--actions walking,eating,smoking,discussion | all] [--json OUT.json]
        [--windows N] [--stderr] [--metric euler|mpjpe|euler,mpjpe]

``--data-dir`` defaults to ``$HRI_H36M_DIR``; ``--actions`` defaults to the four actions of the
literature's tables (walking, eating, smoking, discussion); ``--checkpoint`` is passed to
``make`` as ``checkpoint=PATH``. ``--metric euler,mpjpe`` prints both tables; the JSON then
holds ``{"euler": ..., "mpjpe": ...}`` (one metric: that result's JSON alone). ``--windows N`` evaluates N windows per action instead of the
protocol's 8 (the same seeded draw continued: the first 8 are the protocol's), ``--stderr`` adds
the standard error over the windows to every cell; with 8 windows one action's mean moves by
a few hundredths between checkpoints, so compare predictors on a few hundred windows, paired
(:func:`paired_difference`). Errors (bad data directory, unknown predictor or action) are one
line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hri_envs.forecasting import forecaster_space, make
from hri_envs.motion import (
    ACTIONS,
    FPS,
    DataNotFoundError,
    H36MDataset,
    MotionClip,
    NormalizationStats,
    euler_error,
    parse_actions,
    resolve_data_dir,
)
from hri_envs.motion.h36m import subject_root
from hri_envs.motion.positions import body_frame_positions, complete_joints, mpjpe_mm, predicted_joints

from .cli import HelpFormatter
from .realism import realism_metrics
from .results import (  # noqa: F401  (re-exported: the benchmark's results are part of its API)
    DEFAULT_ACTIONS,
    FRAME_MS,
    MAX_HORIZON_MS,
    METRICS,
    EvaluationResult,
    action_average,
    horizon_frame,
    paired_difference,
    report_horizons,
)
from .windows import NUM_TEST_WINDOWS, SOURCE_LEN, TARGET_LEN, TEST_SEED, test_windows

#: The errors ``evaluate(metric=...)`` takes: the Euler protocol and the 3D (MPJPE) protocol.
ERROR_METRICS = ("euler", "mpjpe")
#: Windows per action of the 3D protocol (128 seeded pairs).
MPJPE_WINDOWS = 256


def _predictor_name(predictor: Any) -> str:
    if isinstance(predictor, str):
        return predictor
    return str(getattr(predictor, "name", None) or type(predictor).__name__)


def _subject_dataset(data_dir, subject: int) -> H36MDataset:
    return H36MDataset(subject_root(subject, data_dir), subjects=[int(subject)], actions=ACTIONS, warn_missing=False)


def predict_windows(
    predictor: Any,
    windows: np.ndarray,
    action: str,
    subject: int | None = None,
    label: str | None = None,
    action_labels: bool = True,
    horizon: int = TARGET_LEN,
) -> np.ndarray:
    """The protocol's call on (B, 50 + horizon, 99) windows: ``predict(frames 0..49, horizon, [action] * B)``
    (``actions=None`` with ``action_labels=False``: the action unknown, as in the envs' default).

    Privileged forecasters (``privileged = True``) are first bound to the windows with
    ``bind_episode(clips, 49)``. Returns the (B, horizon, 99) prediction; a wrong shape raises
    ValueError.
    """
    windows = np.asarray(windows, dtype=np.float32)
    history = np.array(windows[:, :SOURCE_LEN], dtype=np.float32)  # a writable copy
    if getattr(predictor, "privileged", False) and callable(getattr(predictor, "bind_episode", None)):
        predictor.bind_episode(
            [MotionClip(w, fps=FPS, action=action, subject=subject) for w in windows], [SOURCE_LEN - 1] * len(windows)
        )
    labels = [action] * len(windows) if action_labels else None
    positions = forecaster_space(predictor) == "positions"
    if positions:  # a position-space forecaster reads the body-frame joints of the same frames
        history = body_frame_positions(history).astype(np.float32)
    prediction = np.asarray(predictor.predict(history, int(horizon), actions=labels))
    expected = (len(windows), int(horizon)) + ((32, 3) if positions else (windows.shape[-1],))
    if prediction.shape != expected:
        raise ValueError(
            f"predictor {label or _predictor_name(predictor)!r} returned shape {prediction.shape} "
            f"for {action}; expected {expected} (B, horizon, {'32, 3' if positions else '99'})"
        )
    return prediction


def predict_positions(
    predictor: Any,
    windows: np.ndarray,
    action: str,
    subject: int | None = None,
    label: str | None = None,
    action_labels: bool = True,
    horizon: int = TARGET_LEN,
) -> np.ndarray:
    """:func:`predict_windows` as body-frame positions (B, horizon, 32, 3), completed as the 3D
    protocol does: the 22 predicted joints kept, their duplicates copied, the fixed joints set.
    Exp-map forecasts go through forward kinematics with the root removed."""
    prediction = predict_windows(predictor, windows, action, subject, label, action_labels, horizon)
    return protocol_positions(prediction)


def protocol_positions(prediction: np.ndarray) -> np.ndarray:
    """A forecast of either space, (B, h, 99) exp-map or (B, h, 32, 3) positions, as the 3D
    protocol scores it: body-frame joints, completed from the 22 predicted ones."""
    prediction = np.asarray(prediction)
    if prediction.ndim == 3:  # exp-map frames
        prediction = body_frame_positions(prediction)
    return complete_joints(predicted_joints(prediction))


def evaluate(
    predictor: Any,
    data_dir: str | Path | None = None,
    subject: int = 5,
    actions: Sequence[str] | str = "all",
    stats: NormalizationStats | None = None,
    *,
    seed: int = TEST_SEED,
    name: str | None = None,
    num_windows: int | None = None,
    action_labels: bool = True,
    horizon_ms: int = 1000,
    metrics: Sequence[str] = (),
    metric: str = "euler",
    progress: bool = False,
) -> EvaluationResult:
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
        num_windows: windows per action: None takes the protocol's (8 for "euler", 256 for
            "mpjpe"); more compare predictors with less variance (the same seeded draw
            continued; the first 8 are the Euler protocol's, the first 256 the 3D one's).
        action_labels: give the predictor each window's action (the protocol); False calls
            ``predict(..., actions=None)``, the cost of not knowing the action (a robot, the
            camera path and the envs' default do not know it).
        horizon_ms: how far to predict, 1000 (the protocol) to 4000 ms in steps of 40 ms. Beyond
            1000 ms the windows are longer (the same starts; the draw keeps 150 frames after
            each) and the columns 2000, 3000, 4000 (up to ``horizon_ms``, and ``horizon_ms``
            itself) follow the standard six, which do not change.
        metrics: realism metrics beside the error, "npss" and / or "pskl"
            (:mod:`predictors.realism`, over the whole horizon and each second, in
            ``result.realism``; on Euler columns for "euler", on joint coordinates for "mpjpe").
        metric: the error. "euler": the Euler-angle protocol (radians), exp-map forecasters
            only. "mpjpe": the 3D protocol (``mpjpe_protocol.md``): the mean per-joint
            position error in mm over the 32 body-frame joints, for forecasters of either
            space (exp-map forecasts go through forward kinematics with the root removed).
        progress: a progress bar on stderr, one tick an action (shown after the first second).

    Returns:
        :class:`EvaluationResult` (``results`` {action: {ms: error}}, ``missing`` [actions]).

    Raises:
        DataNotFoundError: no data directory, or no recording of the subject at all.
        ValueError: an unknown action, a prediction of the wrong shape, or num_windows < 1.
    """
    t0 = time.perf_counter()
    num_windows, realism_wanted = _check_metrics(metric, num_windows, metrics)
    horizons, horizon = report_horizons(horizon_ms)
    wanted = tuple(dict.fromkeys(parse_actions(actions)))  # in order, without repeats
    dataset = _subject_dataset(data_dir, subject)
    if isinstance(predictor, str):
        name = name or predictor
        predictor = make(predictor)
    label = name or _predictor_name(predictor)
    if metric == "euler" and forecaster_space(predictor) == "positions":
        raise ValueError(
            f"predictor {label!r} forecasts joint positions, which have no Euler angles; score it with "
            "metric='mpjpe' (--metric mpjpe)"
        )
    scored = {}
    from tqdm import tqdm

    bar = tqdm(
        wanted,
        desc=f"{label} {metric}",
        unit="action",
        disable=not progress,
        dynamic_ncols=True,
        leave=False,
        delay=1.0,  # shown once an evaluation takes more than a second: a fast one (or its error) stays clean
        mininterval=1.0,  # at most 15 ticks: a log gets a line a second at most
    )
    for action in bar:
        if dataset.has(subject, action, 1) and dataset.has(subject, action, 2):
            scored[action] = _score_action(
                predictor,
                dataset,
                subject,
                action,
                label,
                horizons,
                horizon,
                seed,
                num_windows,
                stats,
                action_labels,
                realism_wanted,
                metric,
            )
    return EvaluationResult(
        label,
        int(subject),
        {a: r[0] for a, r in scored.items()},
        [a for a in wanted if a not in scored],
        {a: r[1] for a, r in scored.items()},
        {a: r[2] for a, r in scored.items()},
        time.perf_counter() - t0,
        tuple(wanted),
        {a: r[3] for a, r in scored.items()},
        int(num_windows),
        horizons,
        {a: r[4] for a, r in scored.items() if r[4] is not None},
        metric,
    )


def _check_metrics(metric: str, num_windows: int | None, metrics: Sequence[str]) -> tuple[int, tuple[str, ...]]:
    """(the windows per action, the realism metrics wanted) of :func:`evaluate`'s arguments."""
    if metric not in ERROR_METRICS:
        raise ValueError(f"unknown metric {metric!r}; known: {', '.join(ERROR_METRICS)}")
    if num_windows is None:
        num_windows = MPJPE_WINDOWS if metric == "mpjpe" else NUM_TEST_WINDOWS
    if int(num_windows) < 1:
        raise ValueError(f"num_windows must be >= 1, got {num_windows}")
    realism = tuple(m for m in metrics if m not in ERROR_METRICS)  # "euler" in the list: the default error
    unknown = sorted(set(realism) - set(METRICS))
    if unknown:
        raise ValueError(f"unknown metrics {unknown}; known: {', '.join(METRICS)}")
    return int(num_windows), realism


def _score_action(
    predictor,
    dataset,
    subject: int,
    action: str,
    label: str,
    horizons,
    horizon: int,
    seed: int,
    num_windows: int,
    stats,
    action_labels: bool,
    realism_wanted,
    metric: str = "euler",
):
    """One action's (results, per-frame mean, starts, per-window errors, realism or None)."""
    windows, starts = test_windows(
        dataset, subject, action, seed=seed, num_windows=num_windows, window_len=SOURCE_LEN + horizon
    )
    target = windows[:, SOURCE_LEN:]
    if metric == "mpjpe":
        target = body_frame_positions(target)
        prediction = predict_positions(predictor, windows, action, subject, label, action_labels, horizon)
        window_errors = mpjpe_mm(prediction, target)
    else:
        if stats is not None:
            target = stats.unnormalize(stats.normalize(target.astype(np.float64)))
        prediction = predict_windows(predictor, windows, action, subject, label, action_labels, horizon)
        window_errors = euler_error(prediction.astype(np.float32), target)
    errors = window_errors.mean(axis=0)
    results = {ms: float(errors[horizon_frame(ms)]) for ms in horizons}
    realism = realism_metrics(prediction, target, realism_wanted) if realism_wanted else None
    return results, errors, starts, window_errors, realism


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
        description="Human3.6M motion-prediction benchmarks: the Euler-angle error and the 3D MPJPE at 80-1000 ms.",
        formatter_class=HelpFormatter,
    )
    p.add_argument("--data-dir", default=None, help="Human3.6M root holding S<n>/ (default: $HRI_H36M_DIR)")
    p.add_argument("--subject", type=int, default=5, help="evaluated subject (5: the test subject)")
    p.add_argument("--predictor", required=True, help="a registered forecaster name (hri_envs.forecasting.names())")
    p.add_argument("--checkpoint", default=None, help="passed to the predictor's factory as checkpoint=PATH")
    p.add_argument(
        "--actions",
        default=",".join(DEFAULT_ACTIONS),
        help="comma-separated action names or 'all'",
    )
    p.add_argument(
        "--windows",
        type=int,
        default=None,
        metavar="N",
        help="windows per action (default: the protocol's, 8 for euler and 256 for mpjpe; more: the same "
        "seeded draw continued, for comparisons with less variance)",
    )
    p.add_argument(
        "--metric",
        default="euler",
        help="comma-separated errors: euler (the Euler-angle protocol, exp-map forecasters) and / or mpjpe "
        "(the 3D protocol, mm, either kind of forecaster)",
    )
    p.add_argument(
        "--no-labels", action="store_true", help="do not tell the predictor the action (predict(..., actions=None))"
    )
    p.add_argument("--stderr", action="store_true", help="print every cell as mean ± standard error over the windows")
    p.add_argument(
        "--horizon-ms",
        type=int,
        default=1000,
        help=f"predict this far (1000, the protocol, to {MAX_HORIZON_MS}; columns 2000/3000/4000 follow)",
    )
    p.add_argument(
        "--metrics",
        default="euler",
        help="comma-separated: euler (always), npss, pskl (realism over the horizon and each second)",
    )
    p.add_argument("--json", dest="json_out", default=None, metavar="OUT.json", help="also write the results as JSON")
    p.add_argument("--no-progress-bar", action="store_true", help="no progress bar (one tick an action) on stderr")
    return p


def _print_result(res: EvaluationResult, args: argparse.Namespace, metrics: Sequence[str]) -> None:
    protocol = MPJPE_WINDOWS if res.metric == "mpjpe" else NUM_TEST_WINDOWS
    title = "MPJPE (mm, 32 body-frame joints)" if res.metric == "mpjpe" else "Euler-angle error"
    print(
        f"{title}, Human3.6M subject {res.subject}, predictor {res.predictor} "
        f"(mean over {res.num_windows} seeded windows per action"
        f"{'' if res.num_windows == protocol else f'; the protocol uses {protocol}'}"
        f"{'; without action labels' if args.no_labels else ''}; {res.seconds:.2f} s)\n"
    )
    print(res.to_markdown(decimals=1 if res.metric == "mpjpe" else 3, stderr=args.stderr))
    if res.realism:
        print(f"\nrealism (mean over actions; {', '.join(metrics)}):\n")
        print(res.realism_markdown())
    if res.missing:
        print(f"\nmissing (a sub-action is absent for S{res.subject}, not evaluated): {', '.join(res.missing)}")
    print()


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        try:
            actions = parse_actions(args.actions)
            if not actions:
                raise ValueError("--actions is empty")
            if args.windows is not None and args.windows < 1:
                raise ValueError(f"--windows must be >= 1, got {args.windows}")
            errors = tuple(dict.fromkeys(m.strip() for m in args.metric.split(",") if m.strip()))
            bad = [m for m in errors if m not in ERROR_METRICS]
            if bad or not errors:
                raise ValueError(
                    f"--metric {args.metric!r}: expected a comma-separated list of {', '.join(ERROR_METRICS)}"
                )
            resolve_data_dir(args.data_dir)
        except (ValueError, DataNotFoundError) as exc:
            raise _CliError(_one_line(exc)) from exc
        predictor = build_predictor(args.predictor, args.checkpoint)
        metrics = tuple(m.strip() for m in args.metrics.split(",") if m.strip() and m.strip() not in ERROR_METRICS)
        results = {}
        for error in errors:
            try:
                res = evaluate(
                    predictor,
                    args.data_dir,
                    subject=args.subject,
                    actions=actions,
                    name=args.predictor,
                    num_windows=args.windows,
                    action_labels=not args.no_labels,
                    horizon_ms=args.horizon_ms,
                    metrics=metrics,
                    metric=error,
                    progress=not args.no_progress_bar,
                )
            except (DataNotFoundError, ValueError) as exc:
                raise _CliError(_one_line(exc)) from exc
            if not res.results:
                raise _CliError(
                    f"nothing evaluated: every requested action ({', '.join(res.missing)}) lacks a "
                    f"sub-action recording for S{res.subject} in the data directory"
                )
            _print_result(res, args, metrics)
            results[error] = res
        if args.json_out:
            only = next(iter(results.values()))
            payload = only.to_json_dict() if len(results) == 1 else {m: r.to_json_dict() for m, r in results.items()}
            try:
                out = Path(args.json_out)
                if out.parent != Path(""):
                    out.parent.mkdir(parents=True, exist_ok=True)
                out.write_text(json.dumps(payload, indent=2) + "\n")
            except OSError as exc:
                raise _CliError(f"cannot write {args.json_out}: {_one_line(exc)}") from exc
    except _CliError as exc:
        print(f"predictors.evaluate: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

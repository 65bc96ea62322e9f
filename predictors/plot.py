"""Figures for forecasters: the seed paper's Figure 3 layout and error-versus-horizon plots.

CLI::

    python -m predictors.plot --data-dir DIR --predictor NAME [--predictor NAME2 ...]
        [--checkpoint PATH ...] --action smoking [--subject 11] [--window 0] --out FIG.png
        [--errors-out ERR.png] [--error-actions walking,eating,...|all] [--view side|front]
        [--every K]

Two figures are written:

* ``--out FIG.png``, the stick figures (Figure 3 layout): for test window ``--window`` (0..7
  of the protocol's seeded draw) of ``--action``, one row for the ground truth and one per
  predictor. Every row shows the same last observed frames in black, then the predicted frames
  in colour (the ground truth's own future in green); predictor rows also show the true pose
  as a faint grey ghost behind each prediction. By default the predicted columns are the
  benchmark's horizons (80, 160, 320, 400, 560, 1000 ms) and the observed ones are 1.2, 0.8,
  0.4 and 0 s before the first predicted frame; ``--every K`` draws every K-th frame instead.
  Row labels give that window's Euler error at 80 / 400 / 1000 ms.
* ``--errors-out`` (default: ``FIG_errors.png`` next to ``--out``), the error-versus-horizon
  plot: one panel per action of ``--error-actions`` (default: ``--action``), the mean Euler
  error over the 8 test windows at every predicted frame (40 ... 1000 ms) for each predictor,
  markers at the reported horizons.

Poses are :func:`hri_envs.motion.forward_kinematics` of the exp-map frames (root at the
origin, as the literature draws them), drawn with :mod:`hri_envs.motion.draw`.
``--checkpoint`` is given once per ``--predictor`` in order (``none`` for a predictor without
one), or as ``NAME=PATH``. ``--subject`` defaults to 11, the subject the shared data can show.
Errors are one line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hri_envs.forecasting import forecaster_space
from hri_envs.motion import (
    FPS,
    HORIZON_FRAMES,
    HORIZONS_MS,
    DataNotFoundError,
    euler_error,
    forward_kinematics,
    parse_actions,
    resolve_data_dir,
)
from hri_envs.motion.kinematics import _SUITE_AXES
from hri_envs.motion.positions import body_frame_positions, mpjpe_mm

from .cli import HelpFormatter
from .evaluate import (
    ERROR_METRICS,
    _CliError,
    _one_line,
    _subject_dataset,
    build_predictor,
    predict_windows,
    protocol_positions,
)
from .windows import NUM_TEST_WINDOWS, SOURCE_LEN, TARGET_LEN, test_windows

OBSERVED_COLOR = "k"
TRUTH_COLOR = "tab:green"
GHOST_COLOR = "0.55"
PREDICTOR_COLORS = ("tab:red", "tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
MS_PER_FRAME = 1000 // FPS


def _frames_to_show(every: int | None, horizon: int = TARGET_LEN) -> tuple[list[int], list[int]]:
    """(observed window indices, predicted window indices) of the columns."""
    if every is None:
        observed = [SOURCE_LEN - 1 - 10 * k for k in (3, 2, 1, 0)]
        extra = [f - 1 for f in (50, 75, 100) if f <= horizon]  # 2, 3, 4 s
        predicted = [SOURCE_LEN + f for f in list(HORIZON_FRAMES) + extra]
    else:
        every = int(every)
        if every < 1:
            raise ValueError(f"--every must be >= 1, got {every}")
        observed = [SOURCE_LEN - 1 - every * k for k in (3, 2, 1, 0) if SOURCE_LEN - 1 - every * k >= 0]
        predicted = list(range(SOURCE_LEN - 1 + every, SOURCE_LEN + horizon, every))
    return observed, predicted


def _ms(index: int) -> str:
    """Label of window frame ``index``: ms after the last observed frame (frame 49)."""
    delta = (index - (SOURCE_LEN - 1)) * MS_PER_FRAME
    return f"{delta:+d} ms" if delta else "0 ms"


def _draw_row(ax, joints, ghost, cols, offsets, view: str, color, sep: float, limits) -> None:
    """One row of stick figures: the frames ``cols`` of ``joints`` side by side, the true pose
    as a faint ghost under every predicted frame."""
    from hri_envs.motion.draw import draw_skeleton

    for k, c in enumerate(cols):
        if ghost is not None and c >= SOURCE_LEN:
            draw_skeleton(ax, ghost[c], color=GHOST_COLOR, lw=2.2, alpha=0.35, view=view, offset=(offsets[k], 0.0))
        draw_skeleton(
            ax,
            joints[c],
            color=OBSERVED_COLOR if c < SOURCE_LEN else color,
            lw=1.6,
            view=view,
            offset=(offsets[k], 0.0),
        )
    x0, x1, y0, y1 = limits
    ax.axvline(sep, color="0.8", lw=0.8, ls="--")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_axis_off()


def _label_row(ax, label: str, error, color, limits, column_frames, offsets, unit: str = "") -> None:
    """The row's name (with its error at 80 / 400 / 1000 ms for a predictor) and, on the
    first row, each column's time."""
    x0, x1, y0, y1 = limits
    text = label
    if error is not None:
        digits = 0 if unit == "mm" else 2
        shown = (HORIZON_FRAMES[0], HORIZON_FRAMES[3], HORIZON_FRAMES[5])
        text += "\n" + " / ".join(f"{error[f]:.{digits}f}" for f in shown)
        text += f"\n{unit + ' ' if unit else ''}(80/400/1000 ms)"
    ax.text(x0, 0.5 * (y0 + y1), text, ha="right", va="center", fontsize=8, color=color)
    for k, c in enumerate(column_frames or ()):
        ax.text(
            offsets[k],
            y1 + 0.03,
            _ms(c),
            ha="center",
            va="bottom",
            fontsize=7,
            color=OBSERVED_COLOR if c < SOURCE_LEN else "0.25",
        )


def plot_window(
    predictions: dict[str, np.ndarray],
    window: np.ndarray,
    out: str | Path,
    *,
    title: str = "",
    view: str = "side",
    every: int | None = None,
    dpi: int = 130,
    metric: str = "euler",
) -> Path:
    """The Figure-3 stick figures for one window.

    Args:
        predictions: {row label: (H, 99) predicted exp-map frames or (H, 32, 3) body-frame
            joint positions (a position-space forecaster's)}, in row order. Rows are labelled
            with their Euler error, or with their MPJPE (mm) when ``metric`` is "mpjpe" or the
            row holds positions.
        window: (50 + H, 99) the true window (frames 0..49 observed, then the H to predict;
            H = 25 in the benchmark, up to 100 for 4 s).
        out: the PNG to write.
        view: "side" (the person faces right) or "front" (:func:`hri_envs.motion.draw.project`).
        every: draw every ``every``-th frame instead of the benchmark's horizons.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from hri_envs.motion.draw import project

    observed, predicted = _frames_to_show(every, len(window) - SOURCE_LEN)
    cols = observed + predicted
    truth = forward_kinematics(np.asarray(window, np.float64))  # (75, 32, 3)
    rows = [("ground truth", truth, TRUTH_COLOR, None)]
    for k, (label, pred) in enumerate(predictions.items()):
        joints = np.concatenate([truth[:SOURCE_LEN], _suite_joints(pred)])
        rows.append((label, joints, PREDICTOR_COLORS[k % len(PREDICTOR_COLORS)], truth))

    shown = np.stack([r[1][cols] for r in rows])  # (rows, cols, 32, 3)
    xy = project(shown, view)
    width = float((xy[..., 0].max(-1) - xy[..., 0].min(-1)).max())
    step = width + 0.2
    centre = float(xy[..., 0].mean())
    gap = 0.5 * step  # extra space between the observed and the predicted columns
    offsets = [k * step + (gap if c >= SOURCE_LEN else 0.0) - centre for k, c in enumerate(cols)]
    y0, y1 = float(xy[..., 1].min()) - 0.05, float(xy[..., 1].max()) + 0.05
    x0, x1 = -0.5 * step - 0.05, (len(cols) - 0.5) * step + gap + 0.05

    row_h, left_in, top_in, bottom_in = 1.55, 1.45, 0.6, 0.15
    content_w = row_h * 0.96 * (x1 - x0) / (y1 - y0)
    fig = Figure(figsize=(left_in + content_w + 0.1, row_h * len(rows) + top_in + bottom_in), dpi=dpi)
    FigureCanvasAgg(fig)
    left = left_in / fig.get_figwidth()
    right = (left_in + content_w) / fig.get_figwidth()
    top = 1 - top_in / fig.get_figheight()
    bottom = bottom_in / fig.get_figheight()
    height = (top - bottom) / len(rows)
    sep = offsets[len(observed) - 1] + 0.5 * (step + gap)
    for r, (label, joints, color, ghost) in enumerate(rows):
        ax = fig.add_axes((left, top - (r + 1) * height, right - left, height * 0.96))
        error, unit = None, ""
        if ghost is not None:
            error, unit = _window_error(predictions[label], np.asarray(window[SOURCE_LEN:]), metric)
        _draw_row(ax, joints, ghost, cols, offsets, view, color, sep, (x0, x1, y0, y1))
        _label_row(
            ax,
            label,
            error,
            color if r else "k",
            (x0, x1, y0, y1),
            cols if r == 0 else None,
            offsets,
            unit,
        )
    fig.suptitle(
        title + ("\n" if title else "") + "observed: black; predicted: colour; true pose: grey ghost",
        fontsize=9,
        y=0.995,
    )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out


def _suite_joints(prediction: np.ndarray) -> np.ndarray:
    """(H, 99) exp-map frames or (H, 32, 3) body-frame positions -> (H, 32, 3) suite-frame
    joints, root at the origin (what the stick figures draw)."""
    prediction = np.asarray(prediction, np.float64)
    if prediction.ndim == 3:
        return prediction[..., _SUITE_AXES]
    return forward_kinematics(prediction)


def _window_error(prediction: np.ndarray, truth: np.ndarray, metric: str) -> tuple[np.ndarray, str]:
    """One window's error per predicted frame and its unit: the Euler error of exp-map frames,
    or the MPJPE (mm) when asked or when the prediction holds positions."""
    prediction = np.asarray(prediction)
    if metric == "mpjpe" or prediction.ndim == 3:
        return mpjpe_mm(protocol_positions(prediction[None])[0], body_frame_positions(truth)), "mm"
    return euler_error(prediction.astype(np.float32)[None], truth[None])[0], ""


def plot_errors(
    per_frame: dict[str, dict[str, np.ndarray]],
    out: str | Path,
    *,
    title: str = "",
    dpi: int = 130,
    bands: dict[str, dict[str, np.ndarray]] | None = None,
    ylabel: str = "Euler error (mean of 8)",
) -> Path:
    """Error versus horizon: ``per_frame[panel][predictor]`` is the (25,) mean error; one panel
    per key (an action), one line per predictor, markers at the reported horizons.
    ``bands[panel][predictor]`` (25,) shades mean ± band (e.g. the standard error). A panel
    whose values go below zero (differences) gets a zero line instead of a zero floor."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    actions = list(per_frame)
    ncols = min(4, len(actions))
    nrows = -(-len(actions) // ncols)
    fig = Figure(figsize=(3.3 * ncols, 2.6 * nrows + 0.5), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True)
    length = len(next(iter(next(iter(per_frame.values())).values())))
    ms = (np.arange(length) + 1) * MS_PER_FRAME
    marks = [f for f in list(HORIZON_FRAMES) + [49, 74, 99] if f < length]
    ticks = (
        list(HORIZONS_MS) if length <= TARGET_LEN else [ms_ for ms_ in (400, 1000, 2000, 3000, 4000) if ms_ <= ms[-1]]
    )
    for i, action in enumerate(actions):
        ax = axes[i // ncols][i % ncols]
        for k, (name, err) in enumerate(per_frame[action].items()):
            color = PREDICTOR_COLORS[k % len(PREDICTOR_COLORS)]
            err = np.asarray(err)
            ax.plot(ms, err, color=color, lw=1.4, label=name)
            ax.plot(ms[marks], err[marks], "o", color=color, ms=3.5)
            band = (bands or {}).get(action, {}).get(name)
            if band is not None:
                ax.fill_between(ms, err - band, err + band, color=color, alpha=0.2, lw=0)
        ax.set_title(action, fontsize=9)
        ax.set_xticks(ticks)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if min(float(np.min(e)) for e in per_frame[action].values()) < 0:
            ax.axhline(0.0, color="black", lw=0.8)
        else:
            ax.set_ylim(bottom=0)
        if i % ncols == 0:
            ax.set_ylabel(ylabel, fontsize=8)
        if i // ncols == nrows - 1:
            ax.set_xlabel("horizon (ms)", fontsize=8)
    for j in range(len(actions), nrows * ncols):
        axes[j // ncols][j % ncols].set_axis_off()
    axes[0][0].legend(fontsize=7, loc="upper left")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out


def make_figures(
    predictors: dict[str, Any],
    data_dir,
    action: str,
    out: str | Path,
    *,
    subject: int = 11,
    window: int = 0,
    errors_out: str | Path | None = None,
    error_actions: Sequence[str] | str | None = None,
    view: str = "side",
    every: int | None = None,
    horizon_ms: int = 1000,
    metric: str = "euler",
) -> tuple[Path, Path | None]:
    """Both figures for ``predictors`` ({name: forecaster}) over ``horizon_ms`` (1000 to 4000);
    returns (stick-figure PNG, error PNG). ``metric``: the error plotted and shown in the row
    labels, "euler" (exp-map forecasters only) or "mpjpe" (mm, any forecaster)."""
    from .evaluate import report_horizons

    _, horizon = report_horizons(horizon_ms)
    if metric not in ERROR_METRICS:
        raise ValueError(f"unknown metric {metric!r}; known: {', '.join(ERROR_METRICS)}")
    positional = [n for n, p in predictors.items() if forecaster_space(p) == "positions"]
    if metric == "euler" and positional:
        raise ValueError(
            f"{', '.join(positional)} forecast joint positions, which have no Euler angles; plot with --metric mpjpe"
        )
    if not 0 <= int(window) < NUM_TEST_WINDOWS:
        raise ValueError(f"--window must be in 0..{NUM_TEST_WINDOWS - 1}, got {window}")
    (action,) = parse_actions([action])
    error_actions = [action] if error_actions is None else list(parse_actions(error_actions))
    dataset = _subject_dataset(data_dir, subject)
    per_frame: dict[str, dict[str, np.ndarray]] = {}
    figure_preds: dict[str, np.ndarray] = {}
    figure_window, start = None, None
    missing = []
    for a in dict.fromkeys([action] + error_actions):
        if not (dataset.has(subject, a, 1) and dataset.has(subject, a, 2)):
            missing.append(a)
            continue
        windows, starts = test_windows(dataset, subject, a, window_len=SOURCE_LEN + horizon)
        target = windows[:, SOURCE_LEN:]
        for name, predictor in predictors.items():
            pred = predict_windows(predictor, windows, a, subject, name, horizon=horizon)
            if a in error_actions:
                if metric == "mpjpe":
                    err = mpjpe_mm(protocol_positions(pred), body_frame_positions(target))
                else:
                    err = euler_error(pred.astype(np.float32), target)
                per_frame.setdefault(a, {})[name] = err.mean(axis=0)
            if a == action:
                figure_preds[name] = pred[int(window)]
        if a == action:
            figure_window, start = windows[int(window)], starts[int(window)]
    per_frame = {a: per_frame[a] for a in error_actions if a in per_frame}
    if figure_window is None or start is None:  # set together
        raise DataNotFoundError(f"S{subject}/{action}: a sub-action is absent, nothing to plot")
    sub = int(window) % 2 + 1
    stick = plot_window(
        figure_preds,
        figure_window,
        out,
        view=view,
        every=every,
        metric=metric,
        title=f"S{subject} {action}, test window {window} ({action}_{sub}, 25-fps frames "
        f"{start}..{start + SOURCE_LEN + horizon - 1})",
    )
    out = Path(out)
    errors_out = Path(errors_out) if errors_out else out.with_name(f"{out.stem}_errors{out.suffix or '.png'}")
    note = f" (missing: {', '.join(missing)})" if missing else ""
    name = "MPJPE (mm)" if metric == "mpjpe" else "Euler error"
    errs = (
        plot_errors(
            per_frame,
            errors_out,
            title=f"{name} vs horizon, subject {subject}{note}",
            ylabel=f"{name} (mean of {NUM_TEST_WINDOWS})",
        )
        if per_frame
        else None
    )
    return stick, errs


def _parse_checkpoints(names: list[str], checkpoints: list[str] | None) -> list[str | None]:
    checkpoints = checkpoints or []
    out: list[str | None] = [None] * len(names)
    positional = []
    for c in checkpoints:
        key, sep, path = c.partition("=")
        if sep and key in names:
            out[names.index(key)] = path
        else:
            positional.append(c)
    if len(positional) > len(names):
        raise ValueError(f"{len(positional)} --checkpoint values for {len(names)} --predictor")
    for i, c in enumerate(positional):
        if out[i] is None and c.lower() not in ("none", ""):
            out[i] = c
    return out


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m predictors.plot",
        description="Figure-3 stick figures and error-vs-horizon plots of forecasters.",
        formatter_class=HelpFormatter,
    )
    p.add_argument("--data-dir", default=None, help="Human3.6M root (default: $HRI_H36M_DIR)")
    p.add_argument("--predictor", action="append", required=True, help="a registered forecaster name (repeatable)")
    p.add_argument(
        "--checkpoint",
        action="append",
        default=None,
        help="one per --predictor in order ('none' to skip), or NAME=PATH",
    )
    p.add_argument("--action", required=True, help="the action of the stick-figure window")
    p.add_argument("--subject", type=int, default=11, help="subject")
    p.add_argument("--window", type=int, default=0, help="test window 0..7 of the seeded draw")
    p.add_argument("--out", required=True, help="stick-figure PNG")
    p.add_argument("--errors-out", default=None, help="error-vs-horizon PNG (default: <out>_errors.png)")
    p.add_argument(
        "--error-actions", default=None, help="actions of the error plot: comma list or 'all' (default: --action)"
    )
    p.add_argument("--view", default="side", choices=("front", "side"), help="side (the person faces right) or front")
    p.add_argument("--every", type=int, default=None, help="draw every K-th frame instead of the benchmark horizons")
    p.add_argument("--horizon-ms", type=int, default=1000, help="predict this far (1000 to 4000 ms)")
    p.add_argument(
        "--metric",
        default="euler",
        choices=ERROR_METRICS,
        help="the error plotted: euler (exp-map forecasters) or mpjpe (mm, either kind; position-space "
        "forecasters need it)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        try:
            resolve_data_dir(args.data_dir)
            parse_actions([args.action])
            if args.error_actions is not None:
                parse_actions(args.error_actions)
            checkpoints = _parse_checkpoints(args.predictor, args.checkpoint)
        except (ValueError, DataNotFoundError) as exc:
            raise _CliError(_one_line(exc)) from exc
        predictors: dict[str, Any] = {}
        for name, ckpt in zip(args.predictor, checkpoints):
            label = name if name not in predictors else f"{name} ({len(predictors)})"
            predictors[label] = build_predictor(name, ckpt)
        try:
            stick, errs = make_figures(
                predictors,
                args.data_dir,
                args.action,
                args.out,
                subject=args.subject,
                window=args.window,
                errors_out=args.errors_out,
                error_actions=args.error_actions,
                view=args.view,
                every=args.every,
                horizon_ms=args.horizon_ms,
                metric=args.metric,
            )
        except (ValueError, DataNotFoundError, OSError) as exc:
            raise _CliError(_one_line(exc)) from exc
    except _CliError as exc:
        print(f"predictors.plot: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {stick}" + (f" and {errs}" if errs else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())

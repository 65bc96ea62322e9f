"""Compare forecasters on many Human3.6M windows, paired, with standard errors.

The protocol's 8 windows per action make one action's mean move by a few hundredths between
two checkpoints of the same model, and checkpoints chosen on those 8 windows look better on
them than they are. This script evaluates every predictor on N windows per action (the
protocol's seeded draw continued, so the first 8 are the protocol's), prints the S<subject>
average with its standard error, the paired difference of each predictor against a reference
on the same windows (negative = better than the reference), and how much motion each keeps:
the mean distance of predicted frame k from the last observed frame, over the true one's
(1 = moves as much as the person; 0 = frozen, which is zero-velocity; the paper's claim is that
the discriminator keeps predictions from converging to a mean pose).

    python examples/compare_predictors.py --data-dir DIR --subject 11 --windows 256 \
        --predictors zero_velocity residual_sup motion_gan \
        --extra motion_gan_scratch=motion_gan:predictors/weights/motion_gan_scratch.pt \
        --reference residual_sup --out docs/results/predictor_comparison

``--no-labels`` does the same with the action withheld (``predict(..., actions=None)``), as the
envs' default, the camera path and a real robot call the predictors.

Writes OUT.md, OUT.json and OUT.png (error versus horizon with standard-error bands, and the
paired difference against the reference) when --out is given.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hri_envs.forecasting import make
from hri_envs.motion import HORIZON_FRAMES, HORIZONS_MS, H36MDataset, parse_actions, resolve_data_dir
from predictors.cli import HelpFormatter
from predictors.evaluate import action_average, evaluate, paired_difference, predict_windows
from predictors.plot import plot_errors
from predictors.windows import SOURCE_LEN, test_windows

SHORT_MS = (80, 160, 320, 400)

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
parser.add_argument("--data-dir", default=None, help="Human3.6M root (if not given: $HRI_H36M_DIR)")
parser.add_argument("--subject", type=int, default=11, help="the Human3.6M subject")
parser.add_argument("--windows", type=int, default=256, help="windows per action")
parser.add_argument("--actions", default="all", help="comma-separated actions, or all")
parser.add_argument(
    "--predictors", nargs="+", default=["zero_velocity", "residual_sup", "motion_gan"], help="the forecasters compared"
)
parser.add_argument(
    "--extra",
    nargs="*",
    default=[],
    metavar="LABEL=NAME:CHECKPOINT",
    help="more predictors built as make(NAME, checkpoint=CHECKPOINT), reported as LABEL",
)
parser.add_argument("--reference", default="residual_sup", help="the predictor the differences are taken against")
parser.add_argument(
    "--no-labels",
    action="store_true",
    help="do not tell the predictors the action (predict(..., actions=None)), as in the envs' default",
)
parser.add_argument("--out", default=None, help="write OUT.md, OUT.json and OUT.png")
args = parser.parse_args()
action_labels = not args.no_labels

# -- the predictors ------------------------------------------------------------------------------
builders = {name: (lambda n=name: make(n)) for name in args.predictors}
for spec in args.extra:
    label, _, rest = spec.partition("=")
    name, _, ckpt = rest.partition(":")
    if not (label and name and ckpt):
        parser.error(f"--extra {spec!r}: expected LABEL=NAME:CHECKPOINT")
    builders[label] = lambda n=name, c=ckpt: make(n, checkpoint=c)
if args.reference not in builders:
    parser.error(f"--reference {args.reference!r} is not among the predictors {list(builders)}")

# -- Euler error on N windows per action ------------------------------------------------------------
results = {}
for label, build in builders.items():
    results[label] = evaluate(
        build(),
        args.data_dir,
        subject=args.subject,
        actions=args.actions,
        name=label,
        num_windows=args.windows,
        action_labels=action_labels,
    )
    print(f"evaluated {label} on {args.windows} windows per action ({results[label].seconds:.1f} s)")
ref = results[args.reference]
actions = list(ref.window_errors)

# -- how much motion the forecasts keep ---------------------------------------------------------------
dataset = H36MDataset(
    resolve_data_dir(args.data_dir), subjects=[args.subject], actions=parse_actions(args.actions), warn_missing=False
)
# the joint-rotation columns that move (the protocol's std rule, root position/orientation excluded)
used = dataset.normalization_stats().used
used = used[used >= 6]
motion_kept = {}
for label, build in builders.items():
    predictor = build()
    ratios = []
    for action in actions:
        windows, _ = test_windows(dataset, args.subject, action, num_windows=args.windows)
        last = windows[:, SOURCE_LEN - 1, used]
        pred = predict_windows(predictor, windows, action, args.subject, label, action_labels)[:, :, used]
        true = windows[:, SOURCE_LEN:, used]
        moved_pred = np.linalg.norm(pred - last[:, None], axis=-1).mean(axis=0)
        moved_true = np.linalg.norm(true - last[:, None], axis=-1).mean(axis=0)
        ratios.append(moved_pred / moved_true)
    mean_ratio = np.mean(ratios, axis=0)
    motion_kept[label] = {ms: float(mean_ratio[f]) for ms, f in zip(HORIZONS_MS, HORIZON_FRAMES)}

# -- the tables ----------------------------------------------------------------------------------------
n_act = len(actions)
lines = [
    f"S{args.subject}, {n_act} actions, {args.windows} windows per action (the protocol's seeded draw "
    f"continued; the first 8 are the protocol's){', without action labels' if args.no_labels else ''}. "
    "Euler-angle error, mean ± standard error.",
    "",
    "| predictor | " + " | ".join(f"{ms} ms" for ms in HORIZONS_MS) + " | mean 80-400 |",
    "|---|" + "---|" * (len(HORIZONS_MS) + 1),
]
summary = {}
for label, res in results.items():
    se = res.standard_error()["average"]
    avg = res.average
    mean_short = float(np.mean([avg[ms] for ms in SHORT_MS]))
    lines.append(
        f"| {label} | " + " | ".join(f"{avg[ms]:.3f} ± {se[ms]:.3f}" for ms in HORIZONS_MS) + f" | {mean_short:.4f} |"
    )
    summary[label] = {
        "average": avg,
        "stderr": se,
        "mean_80_400": mean_short,
        "protocol_8": {
            ms: float(np.mean([e[:8, f].mean() for e in res.window_errors.values()]))
            for ms, f in zip(HORIZONS_MS, HORIZON_FRAMES)
        },
    }

lines += [
    "",
    f"Paired difference against {args.reference} on the same windows (negative = better than "
    f"{args.reference}), ± standard error:",
    "",
    "| predictor | " + " | ".join(f"{ms} ms" for ms in HORIZONS_MS) + " | mean 80-400 |",
    "|---|" + "---|" * (len(HORIZONS_MS) + 1),
]
for label, res in results.items():
    if label == args.reference:
        continue
    d = paired_difference(ref, res, HORIZONS_MS)
    d["mean"] = paired_difference(ref, res, SHORT_MS)["mean"]
    lines.append(
        f"| {label} | "
        + " | ".join(f"{d['per_horizon'][ms][0]:+.4f} ± {d['per_horizon'][ms][1]:.4f}" for ms in HORIZONS_MS)
        + f" | {d['mean'][0]:+.4f} ± {d['mean'][1]:.4f} |"
    )
    summary[label]["vs_reference"] = {
        "per_horizon": {str(k): v for k, v in d["per_horizon"].items()},
        "mean_80_400": d["mean"],
    }

lines += [
    "",
    "Motion kept: mean distance of predicted frame k from the last observed frame over the true "
    "one's (joint-rotation columns, mean over actions; 1 = moves as much as the person):",
    "",
    "| predictor | " + " | ".join(f"{ms} ms" for ms in HORIZONS_MS) + " |",
    "|---|" + "---|" * len(HORIZONS_MS),
]
for label, row in motion_kept.items():
    lines.append(f"| {label} | " + " | ".join(f"{row[ms]:.2f}" for ms in HORIZONS_MS) + " |")
    summary[label]["motion_kept"] = row

lines += [
    "",
    f"Per action ({args.windows} windows each), Euler-angle error:",
    "",
    "| action | predictor | " + " | ".join(f"{ms}" for ms in HORIZONS_MS) + " |",
    "|---|---|" + "---|" * len(HORIZONS_MS),
]
for act in next(iter(results.values())).results:
    for label, res in results.items():
        row = res.results[act]
        lines.append(f"| {act} | {label} | " + " | ".join(f"{row[ms]:.3f}" for ms in HORIZONS_MS) + " |")

table = "\n".join(lines)
print("\n" + table)
if args.out:
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text(table + "\n")
    average = {label: action_average(res.window_errors) for label, res in results.items()}
    diffs = {label: paired_difference(ref, res)["per_frame"] for label, res in results.items()}
    avg_panel, diff_panel = f"S{args.subject} average ({n_act} actions)", f"minus {args.reference}, paired"
    plot_errors(
        {avg_panel: {k: v[0] for k, v in average.items()}, diff_panel: {k: v[0] for k, v in diffs.items()}},
        out.with_suffix(".png"),
        bands={avg_panel: {k: v[1] for k, v in average.items()}, diff_panel: {k: v[1] for k, v in diffs.items()}},
        ylabel=f"Euler error ({args.windows} windows/action)",
        title=f"S{args.subject}: mean ± standard error over {args.windows} windows per action"
        + (", no action labels" if args.no_labels else ""),
    )
    out.with_suffix(".json").write_text(
        json.dumps(
            {
                "subject": args.subject,
                "windows": args.windows,
                "actions": actions,
                "reference": args.reference,
                "action_labels": action_labels,
                "predictors": summary,
            },
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {out.with_suffix('.md')}, {out.with_suffix('.json')} and {out.with_suffix('.png')}")

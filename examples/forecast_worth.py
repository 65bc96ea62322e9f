"""What a forecast is worth to a policy: each forecaster's offline errors beside what it buys a robot.

Reads what the benchmarks already wrote, runs nothing:

* the offline errors on S11 (the 14 actions' mean): Euler angle error and MPJPE at 400 ms
  (the horizon PepperAnticipate-v0 scores) and MPJPE at 1000 ms, from
  ``docs/results/mpjpe/NAME.json`` (``python -m predictors.evaluate --metric euler,mpjpe
  --json ...``; the windows per action are read from the files; a position forecaster has no
  Euler error);
* the task scores from ``examples/forecast_ablation.py``'s summaries: PepperAnticipate-v0's
  episode reward (the scripted ``forecast_retarget`` playing the forecast, and PPO) and
  PepperBlindMimic-v0's blind step reward.

::

    python examples/forecast_worth.py [--anticipate docs/results/forecast_ablation.json] \\
        [--blind docs/results/blind_mimic_ppo.json] [--errors docs/results/mpjpe] [--out docs/results/forecast_worth]

Writes OUT.md (the table) and OUT.png (each task's score against MPJPE: at 400 ms for
Anticipate, at 1000 ms, the longest benchmarked horizon, for the 4 blind seconds). The oracle (the
true future) has zero error; ``none`` (no forecast: the current pose) is placed at
zero-velocity's error, which is what it plays.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from predictors.cli import HelpFormatter

ROOT = Path(__file__).resolve().parent.parent
FORECASTERS = ("none", "zero_velocity", "motion_gan", "dct_mlp", "dct_mlp_3d", "oracle")


def offline_errors(directory: Path, name: str) -> dict:
    """Mean over the actions of the Euler error at 400 ms and MPJPE (mm) at 400 and 1000 ms."""
    if name == "oracle":
        return {"euler_400": 0.0, "mpjpe_400": 0.0, "mpjpe_1000": 0.0}
    path = directory / f"{'zero_velocity' if name == 'none' else name}.json"
    if not path.is_file():
        return {}
    data = json.loads(path.read_text())
    blocks = {"euler": data["euler"], "mpjpe": data["mpjpe"]} if "mpjpe" in data else {data["metric"]: data}
    out = {}
    for metric, block in blocks.items():
        out[f"{metric}_windows"] = block.get("num_windows")
        for ms in ("400", "1000"):
            if metric == "euler" and ms == "1000":
                continue
            out[f"{metric}_{ms}"] = float(np.mean([row[ms] for row in block["results"].values()]))
    return out


def task_scores(path: Path | None) -> dict:
    """name -> {"script": row, "ppo": row, "residual": row} from an ablation summary."""
    if path is None or not path.is_file():
        return {}
    summary = json.loads(path.read_text())
    scores: dict = {"_episodes": summary.get("eval_episodes")}
    for row in summary["rows"]:
        if row["kind"] == "ppo":
            scores.setdefault(row["arm"], {})["residual" if row.get("residual") else "ppo"] = row
        elif row["arm"] == "retarget":
            scores.setdefault("none", {})["script"] = row
        elif row["arm"].startswith("forecast_retarget_"):
            scores.setdefault(row["arm"][len("forecast_retarget_") :], {})["script"] = row
    return scores


def _cell(row: dict | None, digits: int) -> str:
    if row is None:
        return "-"
    spread = f" ± {row['std']:.{digits}f}" if row["kind"] == "ppo" else ""
    return f"{row['mean']:.{digits}f}{spread}"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    p.add_argument(
        "--anticipate",
        type=Path,
        default=ROOT / "docs/results/forecast_ablation.json",
        help="the Anticipate ablation's summary",
    )
    p.add_argument(
        "--blind",
        type=Path,
        default=ROOT / "docs/results/blind_mimic_ppo.json",
        help="the BlindMimic ablation's summary",
    )
    p.add_argument("--errors", type=Path, default=ROOT / "docs/results/mpjpe", help="the MPJPE results directory")
    p.add_argument(
        "--out",
        type=Path,
        default=ROOT / "docs/results/forecast_worth",
        help="output path, without suffix (.md, .json, .png)",
    )
    args = p.parse_args(argv)
    missing = [str(path) for path in (args.anticipate, args.blind) if not path.is_file()]
    if len(missing) == 2:
        p.error(
            f"no ablation summary at {' or '.join(missing)}: run examples/forecast_ablation.py "
            "(--copy-to docs/results) first, or name its results.json with --anticipate/--blind"
        )
    for path in missing:
        print(f"forecast_worth: {path} does not exist: its columns stay empty", file=sys.stderr)
    anticipate, blind = task_scores(args.anticipate), task_scores(args.blind)
    episodes = {"anticipate": anticipate.pop("_episodes", "?"), "blind": blind.pop("_episodes", "?")}
    rows = []
    for name in FORECASTERS:
        if name not in anticipate and name not in blind:
            continue
        rows.append(
            {
                "forecaster": name,
                **offline_errors(args.errors, name),
                "anticipate": anticipate.get(name, {}),
                "blind": blind.get(name, {}),
            }
        )

    def num(row, key, fmt):
        return format(row[key], fmt) if key in row else "-"

    windows = {m: next((r[f"{m}_windows"] for r in rows if r.get(f"{m}_windows")), "?") for m in ("euler", "mpjpe")}
    lines = [
        "# What a forecast is worth to a policy",
        "",
        f"Offline errors: S11, mean of the 14 actions (Euler: radians, {windows['euler']} windows per action, "
        f"the protocol's; MPJPE: mm, 32 body-frame joints, {windows['mpjpe']} windows per action). Anticipate: PepperAnticipate-v0 episode reward on {episodes['anticipate']} S11 "
        f"episodes (target 400 ms ahead); Blind: PepperBlindMimic-v0 mean step reward once the person is "
        f"hidden, {episodes['blind']} S11 episodes. PPO: mean ± std over seeds. `none` plays the current pose (zero-velocity's "
        "error); the oracle plays the true future.",
        "",
        "| forecaster | Euler 400 ms | MPJPE 400 ms | MPJPE 1000 ms | Anticipate: script | Anticipate: residual PPO "
        "| Blind: script | Blind: residual PPO | Blind: PPO |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        a, b = r["anticipate"], r["blind"]
        lines.append(
            f"| {r['forecaster']} | {num(r, 'euler_400', '.3f')} | {num(r, 'mpjpe_400', '.1f')} | "
            f"{num(r, 'mpjpe_1000', '.1f')} | {_cell(a.get('script'), 2)} | {_cell(a.get('residual'), 2)} | "
            f"{_cell(b.get('script'), 3)} | {_cell(b.get('residual'), 3)} | {_cell(b.get('ppo'), 3)} |"
        )
    lines += ["", f"Sources: `{_rel(args.anticipate)}`, `{_rel(args.blind)}`, `{_rel(args.errors)}/NAME.json`."]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    _plot(args.out.with_suffix(".png"), rows, episodes)
    print("\n".join(lines))


def _rel(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def _plot(path: Path, rows: list, episodes: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=110)
    # the horizon each task needs: 400 ms ahead; the 4 blind seconds (the longest benchmarked, 1 s)
    panels = (
        ("anticipate", "mpjpe_400", f"Anticipate-v0: episode reward ({episodes['anticipate']} S11 episodes)", 400),
        ("blind", "mpjpe_1000", f"BlindMimic-v0: blind step reward ({episodes['blind']} S11 episodes)", 1000),
    )
    rows = [r for r in rows if r["forecaster"] != "none"]  # the current pose: zero-velocity's point
    for ax, (task, key, title, ms) in zip(axes, panels):
        for kind, marker, label in (
            ("script", "o", "scripted forecast_retarget"),
            ("residual", "s", "residual PPO"),
            ("ppo", "^", "PPO"),
        ):
            pts = [(r[key], r[task][kind]) for r in rows if kind in r[task] and key in r]
            if not pts:
                continue
            x = np.array([p[0] for p in pts])
            y = np.array([p[1]["mean"] for p in pts])
            err = np.array([p[1]["std"] if p[1]["kind"] == "ppo" else 0.0 for p in pts])
            ax.errorbar(x, y, yerr=err, fmt=marker, capsize=3, label=label)
        for r in rows:
            if key in r and r[task].get("script"):
                ax.annotate(
                    r["forecaster"],
                    (r[key], r[task]["script"]["mean"]),
                    fontsize=7,
                    xytext=(4, -10),
                    textcoords="offset points",
                )
        ax.set_xlabel(f"MPJPE at {ms} ms on S11 (mm; lower is better)")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle("What a better forecast buys a robot", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    main()

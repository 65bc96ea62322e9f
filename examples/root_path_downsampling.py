"""What downsampling 50 Hz Human3.6M to the envs' 25 fps does to the root path and the actor.

For each action of one subject and subaction, the 50 Hz recording is integrated
(:func:`hri_envs.motion.integrate_root`) and compared with two 25 fps clips: the one the envs
replay (:meth:`hri_envs.motion.MotionClip.downsample`, which composes the root increments of
the dropped frames), and every second raw row (what the envs replayed before, dropping half of
the increments). Columns: the path's extent and mean horizontal speed at 50 Hz, then for each
25 fps clip its path's speed and the actor's joint error against the 50 Hz actor sampled at
the same frames (:func:`hri_envs.motion.in_place_joints`; mean and max over frames and joints,
mm).

    python examples/root_path_downsampling.py --data-dir DIR [--subject 11] [--subaction 1] [--out docs/results/root_path]

The last line is the worst action's mean actor error of both 25 fps clips:
``worst_action=<name> downsample_mm=<x> every_second_row_mm=<y>``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hri_envs.motion import MotionClip, in_place_joints, integrate_root
from hri_envs.motion.h36m import ACTIONS, H36MDataset
from predictors.cli import HelpFormatter


def path_stats(angles: np.ndarray, fps: float) -> tuple[float, float, float]:
    """(x extent m, y extent m, mean horizontal speed m/s) of a clip's integrated root path."""
    _, pos = integrate_root(angles)
    floor = pos[:, :2]
    extent = floor.max(axis=0) - floor.min(axis=0)
    speed = np.linalg.norm(np.diff(floor, axis=0), axis=1).sum() / ((len(floor) - 1) / fps)
    return float(extent[0]), float(extent[1]), float(speed)


def actor_error_mm(angles_25: np.ndarray, actor_50: np.ndarray) -> tuple[float, float]:
    """(mean, max) mm between a 25 fps clip's actor and the 50 Hz actor at the kept frames."""
    err = np.linalg.norm(in_place_joints(angles_25) - actor_50[::2][: len(angles_25)], axis=-1) * 1000.0
    return float(err.mean()), float(err.max())


def measure(data_dir: str | None, subject: int, subaction: int) -> list[dict]:
    dataset = H36MDataset(data_dir, subjects=(subject,), actions=ACTIONS, subactions=(subaction,))
    rows = []
    for _, action, sub in dataset.keys():
        raw = dataset.array(subject, action, sub)
        full = MotionClip(raw, fps=50, action=action)
        composed = full.downsample(2).angles
        every_second = raw[::2]
        actor_50 = in_place_joints(raw)
        x, y, speed_50 = path_stats(raw, 50)
        row = {"action": action, "extent_m": [round(x, 2), round(y, 2)], "speed_50hz": round(speed_50, 3)}
        for name, angles in (("downsample", composed), ("every_second_row", every_second)):
            mean, worst = actor_error_mm(angles, actor_50)
            row[name] = {
                "speed": round(path_stats(angles, 25)[2], 3),
                "actor_mean_mm": round(mean, 1),
                "actor_max_mm": round(worst, 1),
            }
        rows.append(row)
    return rows


def table(rows: list[dict]) -> str:
    lines = [
        "| action | extent at 50 Hz (m) | speed at 50 Hz (m/s) | speed, downsample | actor error, downsample (mean / max mm) | speed, every second row | actor error, every second row (mean / max mm) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        d, e = r["downsample"], r["every_second_row"]
        lines.append(
            f"| {r['action']} | {r['extent_m'][0]:.1f} x {r['extent_m'][1]:.1f} | {r['speed_50hz']:.2f} | {d['speed']:.2f} | "
            f"{d['actor_mean_mm']:.1f} / {d['actor_max_mm']:.0f} | {e['speed']:.2f} | {e['actor_mean_mm']:.1f} / {e['actor_max_mm']:.0f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--data-dir", default=None, help="Human3.6M root (default: $HRI_H36M_DIR)")
    parser.add_argument("--subject", type=int, default=11, help="the subject measured")
    parser.add_argument("--subaction", type=int, default=1, help="the subaction measured")
    parser.add_argument("--out", default=None, help="write OUT.json and OUT.md")
    args = parser.parse_args()
    rows = measure(args.data_dir, args.subject, args.subaction)
    text = table(rows)
    print(text)
    if args.out:
        Path(args.out).with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
        Path(args.out).with_suffix(".md").write_text(text + "\n")
    worst = max(rows, key=lambda r: r["every_second_row"]["actor_mean_mm"])
    print(
        f"worst_action={worst['action']} downsample_mm={worst['downsample']['actor_mean_mm']} "
        f"every_second_row_mm={worst['every_second_row']['actor_mean_mm']}"
    )


if __name__ == "__main__":
    main()

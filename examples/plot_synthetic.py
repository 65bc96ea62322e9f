"""Write a GIF (front and side views) and a strip of stick figures for each synthetic action.

    .venv/bin/python examples/plot_synthetic.py [--seed 0] [--duration 8] [--out outputs/synthetic]

The motion is procedural (hri_envs.motion.synthetic), not motion capture.
"""

from __future__ import annotations

import argparse
import os

from hri_envs.motion.draw import figure_row, save_clip_gif
from hri_envs.motion.synthetic import SYNTHETIC_ACTIONS, synthetic_clip
from predictors.cli import HelpFormatter


def save_strip(joints, path: str, every: int, title: str) -> str:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    frames = list(range(0, len(joints), every))
    fig = Figure(figsize=(0.6 * len(frames), 2.2), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 0.9))
    figure_row(joints, frames, ax, colors=None, labels=[f"{f / 25:.1f}s" for f in frames])
    fig.suptitle(title, fontsize=8)
    fig.savefig(path)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=HelpFormatter)
    parser.add_argument("--seed", type=int, default=0, help="the clips' seed")
    parser.add_argument("--duration", type=float, default=8.0, help="seconds per clip")
    parser.add_argument("--stride", type=int, default=2, help="keep every n-th frame in the GIF")
    parser.add_argument("--actions", nargs="*", default=list(SYNTHETIC_ACTIONS), help="the synthetic actions plotted")
    parser.add_argument("--out", default=os.path.join("outputs", "synthetic"), help="output directory")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for action in args.actions:
        clip = synthetic_clip(action, args.seed, duration=args.duration)
        joints = clip.positions()
        title = f"synthetic {action}, seed {args.seed}"
        gif = save_clip_gif(
            joints,
            os.path.join(args.out, f"{action}.gif"),
            fps=clip.fps,
            title=title,
            view=("front", "side"),
            stride=args.stride,
            color=None,
        )
        strip = save_strip(joints, os.path.join(args.out, f"{action}_strip.png"), every=10, title=title)
        print(gif, strip)


if __name__ == "__main__":
    main()

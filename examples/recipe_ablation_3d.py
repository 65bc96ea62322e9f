"""What each choice of the position-space recipe buys: short paired runs, one change each.

The shipped 3D forecaster (``python -m predictors.train --model dct_mlp --config positions``)
follows one recipe: per-joint L2 plus a velocity term, Adam 1e-3 with cosine decay to 1e-5,
time-reversed windows half the time, a 10-frame output rolled out in chunks to 25 frames with
the loss on the first 10. This script trains the recipe and one variant per choice from the
same seed (the same initial weights and the same windows, so a difference is the choice's),
each for ``--iterations`` at batch 128, and scores every final network on subject 11 with the
3D protocol (256 windows per action, MPJPE in mm)::

    python examples/recipe_ablation_3d.py --data-dir DIR --iterations 1500 --out docs/results/recipe_3d

Variants: ``recipe``; ``no_velocity`` (L2 only); ``step_lr`` (the exp-map model's Adam 3e-4,
x0.7 every 2000); ``no_reversal``; ``output_25`` (one 25-frame pass, the loss on all 25);
``rollout_loss`` (10-frame chunks, the loss through the 25-frame rollout). Short runs rank the
choices early in training, not at convergence; the table says at how many iterations.

Each variant's result is written to OUT.json as it finishes (atomically) and reused on the next
run, so a killed sweep continues with the variant it stopped in. Writes OUT.md and OUT.json;
the last line is the recipe's 14-action mean MPJPE at 80-400 ms and the iterations::

    recipe_mpjpe_80_400=<mm> iterations=<n>
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from predictors.cli import HelpFormatter

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

VARIANTS = {
    "recipe": ({}, "the shipped recipe"),
    "no_velocity": ({"velocity_weight": 0.0}, "no velocity term"),
    "step_lr": ({"lr_schedule": "step", "lr": 3e-4}, "Adam 3e-4, x0.7 every 2000 (the exp-map model's)"),
    "no_reversal": ({"time_reversal": 0.0}, "no time-reversed windows"),
    "output_25": ({"output_len": 25, "train_horizon": 25}, "one 25-frame pass, loss on 25"),
    "rollout_loss": ({"train_horizon": 25}, "10-frame chunks, loss through the 25-frame rollout"),
}
HORIZONS = (80, 160, 320, 400, 560, 1000)


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    p.add_argument("--data-dir", default=None, help="Human3.6M root (if not given: $HRI_H36M_DIR)")
    p.add_argument("--iterations", type=int, default=1500, help="training iterations per variant")
    p.add_argument("--seed", type=int, default=0, help="the seed of every variant")
    p.add_argument("--variants", default=",".join(VARIANTS), help=f"comma list of {', '.join(VARIANTS)}")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--out", default="docs/results/recipe_3d", help="writes OUT.md and OUT.json")
    args = p.parse_args(argv)
    unknown = [v for v in args.variants.split(",") if v not in VARIANTS]
    if unknown:
        p.error(f"--variants: unknown {', '.join(unknown)}; known: {', '.join(VARIANTS)}")
    if args.iterations < 1:
        p.error(f"--iterations must be >= 1, got {args.iterations}")
    return args


def train_variant(name: str, args, dataset) -> dict:
    import torch
    from tqdm import tqdm

    from predictors.dct_mlp.forecaster import PositionDCTMLPForecaster
    from predictors.dct_mlp.model import get_config
    from predictors.evaluate import evaluate
    from predictors.trainer import Trainer
    from predictors.windows import TrainingWindows, position_stats

    overrides, _ = VARIANTS[name]
    cfg = get_config("positions", lr_iterations=args.iterations, **overrides)
    windows = TrainingWindows(
        dataset, position_stats(), seed=args.seed, space="positions", time_reversal=cfg.time_reversal
    )
    trainer = Trainer("dct_mlp", cfg, 66, seed=args.seed)
    t0 = time.perf_counter()
    for _ in tqdm(range(args.iterations), desc=name, mininterval=10.0):
        trainer.step(windows.sample(cfg.batch_size, rng=trainer.rng))
    seconds = time.perf_counter() - t0
    torch.set_grad_enabled(False)
    forecaster = PositionDCTMLPForecaster(generator=trainer.generator)
    res = evaluate(forecaster, args.data_dir, subject=11, actions="all", metric="mpjpe")
    torch.set_grad_enabled(True)
    return {
        "variant": name,
        "overrides": overrides,
        "iterations": args.iterations,
        "ms_per_iteration": 1000 * seconds / args.iterations,
        "average": {str(ms): res.average[ms] for ms in HORIZONS},
        "results": {a: {str(ms): r[ms] for ms in HORIZONS} for a, r in res.results.items()},
    }


def write_json(path: Path, data: dict) -> None:
    from hri_envs.files import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def markdown(data: dict, command: str) -> str:
    rows = data["variants"]
    base = rows.get("recipe")
    lines = [
        "# What each choice of the 3D recipe buys (S11, MPJPE mm, 256 windows per action)",
        "",
        f"`{command}`",
        "",
        "Each row changes one choice of the recipe; the same seed, initial weights and windows. "
        f"{next(iter(rows.values()))['iterations']} iterations at batch 128 each: a ranking early in "
        "training, not converged numbers.",
        "",
        "| variant | change | " + " | ".join(str(ms) for ms in HORIZONS) + " | minus recipe, 80-400 | ms/it |",
        "|---|---|" + "---|" * len(HORIZONS) + "---|---|",
    ]
    for name, row in rows.items():
        avg = [row["average"][str(ms)] for ms in HORIZONS]
        delta = ""
        if base is not None and name != "recipe":
            mean = lambda r: np.mean([r["average"][str(ms)] for ms in (80, 160, 320, 400)])  # noqa: E731
            delta = f"{mean(row) - mean(base):+.1f}"
        lines.append(
            f"| {name} | {VARIANTS[name][1]} | "
            + " | ".join(f"{v:.1f}" for v in avg)
            + f" | {delta} | {row['ms_per_iteration']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    args = parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    import torch

    torch.set_num_threads(args.threads)
    from hri_envs.motion import ACTIONS, TRAIN_SUBJECTS, H36MDataset

    dataset = H36MDataset(args.data_dir, subjects=[s for s in TRAIN_SUBJECTS if s != 11], actions=ACTIONS)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    json_path = out.with_suffix(".json")
    data = json.loads(json_path.read_text()) if json_path.exists() else {"variants": {}}
    for name in args.variants.split(","):
        done = data["variants"].get(name)
        if done is not None and done["iterations"] == args.iterations:
            print(f"{name}: reused from {json_path}", file=sys.stderr)
            continue
        data["variants"][name] = train_variant(name, args, dataset)
        write_json(json_path, data)
    command = f"python examples/recipe_ablation_3d.py --data-dir DIR --iterations {args.iterations} --out {args.out}"
    out.with_suffix(".md").write_text(markdown(data, command))
    print(markdown(data, command))
    recipe = data["variants"].get("recipe")
    if recipe is not None:
        score = np.mean([recipe["average"][str(ms)] for ms in (80, 160, 320, 400)])
        print(f"recipe_mpjpe_80_400={score:.2f} iterations={recipe['iterations']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

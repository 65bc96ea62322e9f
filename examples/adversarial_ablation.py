"""Does the adversarial term help? The same L2 start, with and without it, over several seeds.

The motion GAN's claim is that the discriminator improves on the L2-trained generator
(residual_sup). One run of each cannot show that: two checkpoints of the same run differ by
about as much as the two models. This script runs the controlled version, per seed:

* residual_sup: ``--init INIT``, ``--lr LR``, ``--iterations N``, L2 alone;
* motion_gan: the same start, learning rate, iterations and batches (the same seed draws the
  same windows), plus a fresh discriminator and the adversarial term ``L_GAN / lambda``;

each keeping ``best.pt`` on ``--val-windows`` S11 windows per action. Then it evaluates both
``best.pt`` on ``--eval-windows`` windows per action and takes the paired difference (motion_gan
minus residual_sup, the same windows), per seed and over seeds, on all windows and on the
held-out ones: the evaluator's draw continues the validation draw, so windows
``--val-windows``.. were never used to choose a checkpoint::

    python examples/adversarial_ablation.py --data-dir DIR --init runs/residual_sup_small/best.pt \
        --seeds 0 1 2 3 --runs runs/adversarial_ablation --out docs/results/adversarial_ablation

Runs that finished are reused, runs that stopped are resumed (``--resume``), so a killed
sweep continues where it stopped. Two runs go side by side (``--parallel``), one thread each.
Writes OUT.md and OUT.json. The last line is the mean over seeds of the held-out paired
difference at 80-400 ms, its standard error over seeds and the seed count::

    adversarial_minus_l2=<d> seed_se=<s> seeds=<n>
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hri_envs.forecasting import make  # noqa: E402
from predictors.checkpoint import load_checkpoint  # noqa: E402
from predictors.evaluate import evaluate, paired_difference  # noqa: E402

MODELS = ("residual_sup", "motion_gan")
SHORT_MS = (80, 160, 320, 400)

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--data-dir", default=None, help="Human3.6M root (default: $HRI_H36M_DIR)")
parser.add_argument("--init", required=True, help="the L2-trained checkpoint both runs start from")
parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
parser.add_argument("--runs", default="runs/adversarial_ablation", help="run directories go here")
parser.add_argument("--config", default="small")
parser.add_argument("--iterations", type=int, default=4000)
parser.add_argument("--lr", type=float, default=1e-4)
parser.add_argument("--lambda", dest="lam", type=float, default=100.0)
parser.add_argument("--val-every", type=int, default=250)
parser.add_argument("--val-windows", type=int, default=64)
parser.add_argument("--eval-windows", type=int, default=256)
parser.add_argument("--subject", type=int, default=11, help="validation and evaluation subject")
parser.add_argument("--parallel", type=int, default=2, help="training runs side by side")
parser.add_argument("--threads", type=int, default=1, help="torch threads per run")
parser.add_argument("--out", default=None, help="write OUT.md and OUT.json")
args = parser.parse_args()
if not Path(args.init).is_file():
    parser.error(f"--init {args.init!r}: no such file")
if args.iterations < 1 or args.val_every < 1 or args.val_windows < 1:
    parser.error("--iterations, --val-every and --val-windows must be >= 1")
if args.eval_windows <= args.val_windows:
    parser.error(f"--eval-windows ({args.eval_windows}) must exceed --val-windows ({args.val_windows}), "
                 "so that some windows are held out from the checkpoint choice")

# -- the training runs ---------------------------------------------------------------------------
runs = Path(args.runs)


def run_dir(model: str, seed: int) -> Path:
    return runs / f"{model}_s{seed}"


def finished(model: str, seed: int) -> bool:
    ckpt = run_dir(model, seed) / "checkpoint.pt"
    return ckpt.exists() and int(load_checkpoint(ckpt, map_location="cpu")["iteration"]) >= args.iterations


def command(model: str, seed: int) -> list[str]:
    out = run_dir(model, seed)
    cmd = [sys.executable, "-m", "predictors.train", "--model", model, "--seed", str(seed), "--out", str(out),
           "--config", args.config, "--iterations", str(args.iterations), "--lr", str(args.lr),
           "--val-every", str(args.val_every), "--ckpt-every", str(args.val_every),
           "--val-windows", str(args.val_windows), "--val-subject", str(args.subject),
           "--threads", str(args.threads), "--device", "cpu", "--no-final-eval", "--init", args.init]
    if args.data_dir:
        cmd += ["--data-dir", args.data_dir]
    if model == "motion_gan":
        cmd += ["--lambda", str(args.lam)]
    if (out / "checkpoint.pt").exists():
        cmd.append("--resume")
    return cmd


todo = [(m, s) for s in args.seeds for m in MODELS if not finished(m, s)]
print(f"{len(todo)} of {2 * len(args.seeds)} runs to train ({args.iterations} iterations each)", flush=True)
runs.mkdir(parents=True, exist_ok=True)
while todo:
    group, todo = todo[:max(1, args.parallel)], todo[max(1, args.parallel):]
    procs = []
    for model, seed in group:
        log = open(runs / f"{model}_s{seed}.log", "a")
        procs.append(((model, seed), subprocess.Popen(command(model, seed), cwd=ROOT, stdout=log, stderr=log), log))
    for (model, seed), proc, log in procs:
        rc = proc.wait()
        log.close()
        if rc != 0:
            sys.exit(f"adversarial_ablation: {model} seed {seed} failed (exit {rc}); see {runs}/{model}_s{seed}.log")
        print(f"trained {model} seed {seed}", flush=True)

# -- the paired evaluation -----------------------------------------------------------------------
rows = []
for seed in args.seeds:
    result, best = {}, {}
    for model in MODELS:
        path = run_dir(model, seed) / "best.pt"
        best[model] = load_checkpoint(path, map_location="cpu")["best"]
        result[model] = evaluate(make(model, checkpoint=str(path)), args.data_dir, subject=args.subject,
                                 actions="all", num_windows=args.eval_windows)
    diff = paired_difference(result["residual_sup"], result["motion_gan"], SHORT_MS)
    held = paired_difference(result["residual_sup"], result["motion_gan"], SHORT_MS,
                             windows=slice(args.val_windows, None))
    mean = {m: float(np.mean([result[m].average[ms] for ms in SHORT_MS])) for m in MODELS}
    rows.append({"seed": seed, "best": best, "mean_80_400": mean, "difference": diff["mean"],
                 "difference_held_out": held["mean"],
                 "difference_per_horizon": {str(ms): v for ms, v in diff["per_horizon"].items()},
                 "difference_held_out_per_horizon": {str(ms): v for ms, v in held["per_horizon"].items()},
                 "average": {m: {str(ms): e for ms, e in result[m].average.items()} for m in MODELS}})
    print(f"seed {seed}: residual_sup {mean['residual_sup']:.4f} (best it {best['residual_sup']['iteration']}), "
          f"motion_gan {mean['motion_gan']:.4f} (best it {best['motion_gan']['iteration']}), "
          f"difference {diff['mean'][0]:+.4f} +- {diff['mean'][1]:.4f}, "
          f"held out {held['mean'][0]:+.4f} +- {held['mean'][1]:.4f}", flush=True)


def over_seeds(key: str) -> tuple[float, float]:
    v = np.array([r[key][0] for r in rows])
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")


d_all, d_held = over_seeds("difference"), over_seeds("difference_held_out")
# the rule for shipping: per model, the seed whose best.pt scored lowest on validation
chosen = {m: min(rows, key=lambda r: r["best"][m]["score"])["seed"] for m in MODELS}
summary = {"difference": d_all, "difference_held_out": d_held, "seeds": len(rows), "best_seed_on_validation": chosen}

if args.out:
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"S{args.subject}, 14 actions, {args.eval_windows} windows per action. Each seed: residual_sup and "
             f"motion_gan (lambda {args.lam:g}) from `{args.init}`, lr {args.lr:g}, {args.iterations} iterations, "
             f"`best.pt` chosen on {args.val_windows} windows per action every {args.val_every} iterations. "
             "Mean Euler error over 80-400 ms; difference = motion_gan minus residual_sup on the same windows "
             "(negative = the adversarial term helps), ± its standard error over windows.", "",
             f"Held out: windows {args.val_windows}-{args.eval_windows - 1} of each action, which no checkpoint "
             "choice saw.", "",
             "| seed | residual_sup: validation (iteration), all windows | motion_gan: validation (iteration), "
             "all windows | difference, all windows | difference, held out |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['best']['residual_sup']['score']:.4f} ({r['best']['residual_sup']['iteration']}),"
                     f" {r['mean_80_400']['residual_sup']:.4f} "
                     f"| {r['best']['motion_gan']['score']:.4f} ({r['best']['motion_gan']['iteration']}),"
                     f" {r['mean_80_400']['motion_gan']:.4f} "
                     f"| {r['difference'][0]:+.4f} ± {r['difference'][1]:.4f} "
                     f"| {r['difference_held_out'][0]:+.4f} ± {r['difference_held_out'][1]:.4f} |")
    lines += ["", f"Over {len(rows)} seeds (± standard error over seeds): difference {d_all[0]:+.4f} ± {d_all[1]:.4f} "
              f"on all windows, {d_held[0]:+.4f} ± {d_held[1]:.4f} held out. Best seed on validation: "
              f"residual_sup {chosen['residual_sup']}, motion_gan {chosen['motion_gan']}."]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps({"args": vars(args), "seeds": rows, "summary": summary},
                                                   indent=2) + "\n")
    print(f"wrote {out.with_suffix('.md')} and {out.with_suffix('.json')}")

print(f"adversarial_minus_l2={d_held[0]:+.4f} seed_se={d_held[1]:.4f} seeds={len(rows)}")

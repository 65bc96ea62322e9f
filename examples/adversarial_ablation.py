"""Does the adversarial term help? The same L2 start, with and without it, over several seeds.

The motion GAN's claim is that the discriminator improves on the L2-trained generator. One run
of each cannot show that: two checkpoints of the same run differ by about as much as the two
models. This script runs the controlled version, per seed, for one of two generators
(``--generator``):

* ``residual_sup`` (the paper's GRU): the L2 arm is residual_sup, the adversarial arm motion_gan
  with the seed paper's discriminator on the 25 predicted frames;
* ``dct_mlp`` (the trajectory-space forecaster): both arms train on windows with
  ``--adv-horizon`` future frames (default 100, 4 s) and the L2 loss on the first 25; the
  adversarial arm's generator feeds its chunks back to make all of them and a GRU discriminator
  judges them (every ``--adv-stride``-th frame).

Both arms of a seed start from ``--init`` with the same learning rate, iterations and batches
(the same seed draws the same windows); the adversarial arm adds a fresh discriminator and the
term ``L_GAN / lambda``. Each keeps ``best.pt`` on ``--val-windows`` S11 windows per action.
Then both ``best.pt`` are evaluated on ``--eval-windows`` windows per action: the paired Euler
difference (adversarial minus L2, the same windows) at 80-1000 ms, per seed and over seeds, on
all windows and on the held-out ones (the evaluator's draw continues the validation draw, so
windows ``--val-windows``.. never chose a checkpoint); with ``--realism-ms`` (default 4000 for
dct_mlp) also NPSS and the power-spectrum entropy / KL (:mod:`predictors.realism`) on the
held-out windows over 0-4 s and each second::

    python examples/adversarial_ablation.py --data-dir DIR --init runs/residual_sup_small/best.pt \
        --seeds 0 1 2 3 --runs runs/adversarial_ablation --out docs/results/adversarial_ablation
    python examples/adversarial_ablation.py --data-dir DIR --generator dct_mlp \
        --init predictors/weights/dct_mlp.pt --seeds 0 1 --lambda 30 --batch-size 64 --iterations 2000 \
        --runs runs/adversarial_dct_mlp --out docs/results/adversarial_ablation_dct_mlp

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
from hri_envs.motion import HORIZONS_MS  # noqa: E402
from predictors.checkpoint import load_checkpoint  # noqa: E402
from predictors.cli import HelpFormatter  # noqa: E402
from predictors.evaluate import evaluate, paired_difference, predict_windows  # noqa: E402

SHORT_MS = (80, 160, 320, 400)
#: per generator: (arm name, --model) of the L2 arm, then of the adversarial arm
ARMS = {
    "residual_sup": (("residual_sup", "residual_sup"), ("motion_gan", "motion_gan")),
    "dct_mlp": (("dct_mlp_l2", "dct_mlp"), ("dct_mlp_adv", "dct_mlp")),
}

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
parser.add_argument("--data-dir", default=None, help="Human3.6M root (if not given: $HRI_H36M_DIR)")
parser.add_argument("--init", required=True, help="the L2-trained checkpoint both runs start from")
parser.add_argument(
    "--generator",
    default="residual_sup",
    choices=tuple(ARMS),
    help="residual_sup: residual_sup vs motion_gan; dct_mlp: dct_mlp with and without the long-horizon discriminator",
)
parser.add_argument("--adv-horizon", type=int, default=100, help="dct_mlp: frames the discriminator judges")
parser.add_argument("--adv-stride", type=int, default=2, help="dct_mlp: the discriminator reads every K-th")
parser.add_argument("--batch-size", type=int, default=None, help="training batch (if not given: the config's)")
parser.add_argument(
    "--realism-ms",
    type=int,
    default=None,
    help="score NPSS and power-spectrum KL over this horizon on the held-out windows "
    "(default: 4000 for dct_mlp, none for residual_sup)",
)
parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3], help="seeds of the fine-tuning pairs")
parser.add_argument("--runs", default="runs/adversarial_ablation", help="run directories go here")
parser.add_argument("--config", default="small", help="the generator's configuration")
parser.add_argument("--iterations", type=int, default=4000, help="fine-tuning iterations per run")
parser.add_argument("--lr", type=float, default=1e-4, help="learning rate")
parser.add_argument(
    "--lambda", dest="lam", type=float, default=100.0, help="the paper's lambda (adversarial weight 1 / lambda)"
)
parser.add_argument("--val-every", type=int, default=250, help="iterations between validations")
parser.add_argument("--val-windows", type=int, default=64, help="validation windows per action (the checkpoint choice)")
parser.add_argument("--eval-windows", type=int, default=256, help="windows per action of the final evaluation")
parser.add_argument("--subject", type=int, default=11, help="validation and evaluation subject")
parser.add_argument("--parallel", type=int, default=2, help="training runs side by side")
parser.add_argument("--threads", type=int, default=1, help="torch threads per run")
parser.add_argument("--out", default=None, help="write OUT.md and OUT.json")
args = parser.parse_args()
L2_ARM, ADV_ARM = ARMS[args.generator]
MODELS = (L2_ARM[0], ADV_ARM[0])
KIND = dict(ARMS[args.generator])
REALISM_MS = args.realism_ms if args.realism_ms is not None else (4000 if args.generator == "dct_mlp" else 0)
if REALISM_MS and not 1000 <= REALISM_MS <= 4000:
    parser.error(f"--realism-ms must be in [1000, 4000], got {REALISM_MS}")
if not Path(args.init).is_file():
    parser.error(f"--init {args.init!r}: no such file")
if args.iterations < 1 or args.val_every < 1 or args.val_windows < 1:
    parser.error("--iterations, --val-every and --val-windows must be >= 1")
if args.eval_windows <= args.val_windows:
    parser.error(
        f"--eval-windows ({args.eval_windows}) must exceed --val-windows ({args.val_windows}), "
        "so that some windows are held out from the checkpoint choice"
    )

# -- the training runs ---------------------------------------------------------------------------
runs = Path(args.runs)


def run_dir(model: str, seed: int) -> Path:
    return runs / f"{model}_s{seed}"


def finished(model: str, seed: int) -> bool:
    ckpt = run_dir(model, seed) / "checkpoint.pt"
    return ckpt.exists() and int(load_checkpoint(ckpt, map_location="cpu")["iteration"]) >= args.iterations


def command(model: str, seed: int) -> list[str]:
    out = run_dir(model, seed)
    cmd = [
        sys.executable,
        "-m",
        "predictors.train",
        "--model",
        KIND[model],
        "--seed",
        str(seed),
        "--out",
        str(out),
        "--config",
        args.config,
        "--iterations",
        str(args.iterations),
        "--lr",
        str(args.lr),
        "--val-every",
        str(args.val_every),
        "--ckpt-every",
        str(args.val_every),
        "--val-windows",
        str(args.val_windows),
        "--val-subject",
        str(args.subject),
        "--threads",
        str(args.threads),
        "--device",
        "cpu",
        "--no-final-eval",
        "--init",
        args.init,
    ]
    if args.data_dir:
        cmd += ["--data-dir", args.data_dir]
    if args.batch_size:
        cmd += ["--batch-size", str(args.batch_size)]
    if model == ADV_ARM[0]:
        cmd += ["--lambda", str(args.lam)]
    if args.generator == "dct_mlp":
        cmd += ["--target-len", str(args.adv_horizon)]
        if model == ADV_ARM[0]:
            cmd += ["--adv-horizon", str(args.adv_horizon), "--adv-stride", str(args.adv_stride)]
    if (out / "checkpoint.pt").exists():
        cmd.append("--resume")
    return cmd


todo = [(m, s) for s in args.seeds for m in MODELS if not finished(m, s)]
print(f"{len(todo)} of {2 * len(args.seeds)} runs to train ({args.iterations} iterations each)", flush=True)
runs.mkdir(parents=True, exist_ok=True)
while todo:
    group, todo = todo[: max(1, args.parallel)], todo[max(1, args.parallel) :]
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
def held_out_realism(predictor, horizon_ms: int) -> dict[str, dict[str, float]]:
    """The realism metrics of ``predictor`` on the held-out windows of every action, averaged."""
    from hri_envs.motion import ACTIONS, H36MDataset
    from predictors.realism import realism_metrics
    from predictors.windows import SOURCE_LEN, test_windows

    frames = horizon_ms // 40
    dataset = H36MDataset(args.data_dir, subjects=[args.subject], warn_missing=False)
    per_action = []
    for action in ACTIONS:
        if not all(dataset.has(args.subject, action, sub) for sub in (1, 2)):
            continue
        windows, _ = test_windows(
            dataset, args.subject, action, num_windows=args.eval_windows, window_len=SOURCE_LEN + frames
        )
        windows = windows[args.val_windows :]
        prediction = predict_windows(predictor, windows, action, args.subject, horizon=frames)
        per_action.append(realism_metrics(prediction, windows[:, SOURCE_LEN:]))
    return {
        span: {m: float(np.mean([r[span][m] for r in per_action])) for m in per_action[0][span]}
        for span in per_action[0]
    }


rows = []
for seed in args.seeds:
    result, best, realism = {}, {}, {}
    for model in MODELS:
        path = run_dir(model, seed) / "best.pt"
        best[model] = load_checkpoint(path, map_location="cpu")["best"]
        predictor = make(KIND[model], checkpoint=str(path))
        result[model] = evaluate(
            predictor, args.data_dir, subject=args.subject, actions="all", num_windows=args.eval_windows
        )
        if REALISM_MS:
            realism[model] = held_out_realism(predictor, REALISM_MS)
    l2, adv = MODELS
    diff = paired_difference(result[l2], result[adv], SHORT_MS)
    held = paired_difference(result[l2], result[adv], SHORT_MS, windows=slice(args.val_windows, None))
    held_all = paired_difference(result[l2], result[adv], HORIZONS_MS, windows=slice(args.val_windows, None))
    mean = {m: float(np.mean([result[m].average[ms] for ms in SHORT_MS])) for m in MODELS}
    rows.append(
        {
            "seed": seed,
            "best": best,
            "mean_80_400": mean,
            "difference": diff["mean"],
            "difference_held_out": held["mean"],
            "difference_per_horizon": {str(ms): v for ms, v in diff["per_horizon"].items()},
            "difference_held_out_per_horizon": {str(ms): v for ms, v in held_all["per_horizon"].items()},
            "average": {m: {str(ms): e for ms, e in result[m].average.items()} for m in MODELS},
            "realism_held_out": realism,
        }
    )
    line = (
        f"seed {seed}: {l2} {mean[l2]:.4f} (best it {best[l2]['iteration']}), "
        f"{adv} {mean[adv]:.4f} (best it {best[adv]['iteration']}), "
        f"difference {diff['mean'][0]:+.4f} +- {diff['mean'][1]:.4f}, "
        f"held out {held['mean'][0]:+.4f} +- {held['mean'][1]:.4f}"
    )
    if realism:
        whole = next(iter(realism[l2]))
        line += (
            f"; held-out {whole} NPSS {realism[l2][whole]['npss']:.4f} -> {realism[adv][whole]['npss']:.4f}, "
            f"KL(pred||true) {realism[l2][whole]['kl_pred_true']:.4f} -> {realism[adv][whole]['kl_pred_true']:.4f}"
        )
    print(line, flush=True)


def over_seeds(key: str) -> tuple[float, float]:
    v = np.array([r[key][0] for r in rows])
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")


d_all, d_held = over_seeds("difference"), over_seeds("difference_held_out")
# the rule for shipping: per model, the seed whose best.pt scored lowest on validation
chosen = {m: min(rows, key=lambda r: r["best"][m]["score"])["seed"] for m in MODELS}
summary = {"difference": d_all, "difference_held_out": d_held, "seeds": len(rows), "best_seed_on_validation": chosen}


def realism_rows() -> list[str]:
    """Per span and metric: each arm's mean over seeds and the adversarial-minus-L2 difference
    with its standard error over seeds."""
    if not REALISM_MS:
        return []
    l2, adv = MODELS
    spans = list(rows[0]["realism_held_out"][l2])
    out = [
        "",
        f"Realism on the held-out windows, 0-{REALISM_MS / 1000:g} s (mean over actions, then over seeds; "
        "NPSS and the KL divergences: lower is closer to the real motion; entropy of the truth "
        f"{np.mean([r['realism_held_out'][l2][spans[0]]['entropy_true'] for r in rows]):.3f} over the whole span):",
        "",
        f"| span | metric | {l2} | {adv} | difference ± seed se |",
        "|---|---|---|---|---|",
    ]
    for span in spans:
        for metric in ("npss", "kl_pred_true", "kl_true_pred", "entropy_pred"):
            a = np.array([r["realism_held_out"][l2][span][metric] for r in rows])
            b = np.array([r["realism_held_out"][adv][span][metric] for r in rows])
            d = b - a
            se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
            out.append(f"| {span} | {metric} | {a.mean():.4f} | {b.mean():.4f} | {d.mean():+.4f} ± {se:.4f} |")
    return out


if args.out:
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    l2, adv = MODELS
    extra = (
        f", both on windows of {args.adv_horizon} future frames (L2 on the first 25), the adversarial arm's "
        f"discriminator judging {args.adv_horizon} frames at stride {args.adv_stride}"
        if args.generator == "dct_mlp"
        else ""
    )
    lines = [
        f"S{args.subject}, 14 actions, {args.eval_windows} windows per action. Each seed: {l2} and "
        f"{adv} (lambda {args.lam:g}) from `{args.init}`, lr {args.lr:g}, {args.iterations} iterations"
        f"{f', batch {args.batch_size}' if args.batch_size else ''}{extra}; "
        f"`best.pt` chosen on {args.val_windows} windows per action every {args.val_every} iterations. "
        f"Mean Euler error over 80-400 ms; difference = {adv} minus {l2} on the same windows "
        "(negative = the adversarial term helps), ± its standard error over windows.",
        "",
        f"Held out: windows {args.val_windows}-{args.eval_windows - 1} of each action, which no checkpoint choice saw.",
        "",
        f"| seed | {l2}: validation (iteration), all windows | {adv}: validation (iteration), "
        "all windows | difference, all windows | difference, held out |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['seed']} | {r['best'][l2]['score']:.4f} ({r['best'][l2]['iteration']}),"
            f" {r['mean_80_400'][l2]:.4f} "
            f"| {r['best'][adv]['score']:.4f} ({r['best'][adv]['iteration']}),"
            f" {r['mean_80_400'][adv]:.4f} "
            f"| {r['difference'][0]:+.4f} ± {r['difference'][1]:.4f} "
            f"| {r['difference_held_out'][0]:+.4f} ± {r['difference_held_out'][1]:.4f} |"
        )
    lines += [
        "",
        f"Over {len(rows)} seeds (± standard error over seeds): difference {d_all[0]:+.4f} ± {d_all[1]:.4f} "
        f"on all windows, {d_held[0]:+.4f} ± {d_held[1]:.4f} held out. Best seed on validation: "
        f"{l2} {chosen[l2]}, {adv} {chosen[adv]}.",
        "",
        "Held-out paired Euler difference per horizon (± standard error over windows):",
        "",
        "| seed | " + " | ".join(f"{ms} ms" for ms in HORIZONS_MS) + " |",
        "|---" * (len(HORIZONS_MS) + 1) + "|",
    ]
    for r in rows:
        cells = [
            f"{r['difference_held_out_per_horizon'][str(ms)][0]:+.4f} ± "
            f"{r['difference_held_out_per_horizon'][str(ms)][1]:.4f}"
            for ms in HORIZONS_MS
        ]
        lines.append(f"| {r['seed']} | " + " | ".join(cells) + " |")
    lines += realism_rows()
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(
        json.dumps({"args": vars(args), "seeds": rows, "summary": summary}, indent=2) + "\n"
    )
    print(f"wrote {out.with_suffix('.md')} and {out.with_suffix('.json')}")

print(f"adversarial_minus_l2={d_held[0]:+.4f} seed_se={d_held[1]:.4f} seeds={len(rows)}")

"""PepperBlindMimic-v0: how long does each forecaster carry the demonstration once blind?

The forecast_retarget agent plays the forecast; the reward is split into the observed and the
blind part of every episode (S11 clips, needs HRI_H36M_DIR or --data-dir). Each forecaster
runs on the same episodes (seeds 0..N-1), so its blind reward is compared with
zero_velocity's episode by episode (the paired difference and its standard error). Beside
the reward, the frames the robot believed while blind are compared with the person's true
frames by the power-spectrum KL divergence (true || believed, Euler columns; lower: the
believed motion has the person's frequencies) and NPSS.

    python examples/blind_mimic_forecasters.py [--data-dir DIR] [--episodes 50] \\
        [--predictors zero_velocity,dct_mlp] [--continuations rollout,feedback] [--out docs/results/blind_mimic]

The last line is the best forecaster's paired difference to zero_velocity:
``best=<name>/<continuation> blind_reward=<r> minus_zero_velocity=<d> se=<s> episodes=<n>``.
"""

import argparse
import json
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import hri_envs  # noqa: F401  (registers the envs)
from agents import ForecastRetargetAgent
from hri_envs.motion.positions import body_frame_positions
from predictors.cli import HelpFormatter
from predictors.realism import euler_features, npss, position_features, power_spectrum_stats

parser = argparse.ArgumentParser(
    description=__doc__,
    formatter_class=HelpFormatter,
)
parser.add_argument("--data-dir", default=os.environ.get("HRI_H36M_DIR"), help="Human3.6M root ($HRI_H36M_DIR)")
parser.add_argument("--episodes", type=int, default=50, help="S11 episodes per row")
parser.add_argument(
    "--predictors",
    default="zero_velocity,constant_velocity,residual_sup,motion_gan,dct_mlp",
    help="comma-separated forecasters",
)
parser.add_argument(
    "--continuations", default="rollout,rollout_1s_hold,feedback", help="comma-separated blind continuations"
)
parser.add_argument("--out", default=None, help="write OUT.json and OUT.md")
args = parser.parse_args()
if not args.data_dir:
    parser.error("no Human3.6M directory: pass --data-dir DIR or set HRI_H36M_DIR")


def run(predictor: str, continuation: str) -> dict:
    env = gym.make(
        "hri_envs/PepperBlindMimic-v0",
        predictor=predictor,
        motion="h36m",
        data_dir=args.data_dir,
        subjects=[11],
        blind_continuation=continuation,
    )
    agent = ForecastRetargetAgent(env)
    seen, blind, believed, truth = [], [], [], []
    start = time.time()
    for ep in tqdm(range(args.episodes), desc=f"{predictor}/{continuation}", leave=False):
        obs, _ = env.reset(seed=ep)
        done, rs, rb, frames = False, [], [], []
        while not done:
            a, _ = agent.predict(obs)
            obs, r, te, tr, info = env.step(a)
            (rs if info["observed"] else rb).append(r)
            if not info["observed"]:
                frames.append(env.unwrapped.belief.believed[0, -1].copy())  # what the robot believes now
                truth_t = info["frame"]
            done = te or tr
        believed.append(np.stack(frames))
        truth.append(env.unwrapped.clip.angles[truth_t - len(frames) + 1 : truth_t + 1])
        seen.append(np.mean(rs))
        blind.append(np.mean(rb))
    env.close()
    believed_frames, true_frames = np.stack(believed), np.stack(truth)
    # the joints' spectrum compares forecasters of both spaces; the Euler one only exp-map ones
    in_positions = believed_frames.ndim == 4
    pos_b = believed_frames if in_positions else body_frame_positions(believed_frames)
    pos_p, pos_t = position_features(pos_b, body_frame_positions(true_frames))
    joints_kl = power_spectrum_stats(pos_p, pos_t)["kl_true_pred"]
    row = {"predictor": predictor, "continuation": continuation, "observed": seen, "blind": blind}
    row["joints_kl_true_pred"] = joints_kl
    if in_positions:
        row.update(npss=float("nan"), kl_true_pred=float("nan"), kl_pred_true=float("nan"))
    else:
        pred_e, true_e = euler_features(believed_frames, true_frames)
        ps = power_spectrum_stats(pred_e, true_e)
        row.update(npss=npss(pred_e, true_e), **{k: ps[k] for k in ("kl_true_pred", "kl_pred_true")})
        row.update(entropy_pred=ps["entropy_pred"], entropy_true=ps["entropy_true"])
    row["wall_s"] = time.time() - start
    return row


rows = []
for pred in args.predictors.split(","):
    for cont in ["rollout"] if pred == "zero_velocity" else args.continuations.split(","):
        rows.append(run(pred, cont))
        r = rows[-1]
        print(
            f"{pred}/{cont}: mean step reward observed {np.mean(r['observed']):.3f}, blind {np.mean(r['blind']):.3f}; "
            f"spectrum KL(true||believed) {r['kl_true_pred']:.3f}, NPSS {r['npss']:.3f} ({r['wall_s']:.0f} s)",
            flush=True,
        )

base = next(r for r in rows if r["predictor"] == "zero_velocity")
for r in rows:
    d = np.asarray(r["blind"]) - np.asarray(base["blind"])
    r["minus_zero_velocity"] = float(d.mean())
    r["se"] = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")

lines = [
    f"# PepperBlindMimic-v0, {args.episodes} S11 episodes (seeds 0..{args.episodes - 1}), forecast_retarget agent",
    "",
    "Blind reward: mean step reward once the person is hidden (4 s of the 6 s episode). "
    "Difference: paired per episode against zero_velocity (± its standard error). Spectrum KL and NPSS: the "
    "frames the robot believed while blind against the true ones (Euler columns, exp-map forecasters only; "
    "the joints' KL compares body-frame joint coordinates, for both kinds; lower is closer).",
    "",
    "| forecaster | continuation | observed reward | blind reward | minus zero_velocity | spectrum KL (true‖believed) "
    "| joints' KL | NPSS |",
    "|---|---|---|---|---|---|---|---|",
]
for r in rows:
    lines.append(
        f"| {r['predictor']} | {r['continuation']} | {np.mean(r['observed']):.3f} | {np.mean(r['blind']):.3f} | "
        f"{r['minus_zero_velocity']:+.3f} ± {r['se']:.3f} | {r['kl_true_pred']:.3f} | "
        f"{r['joints_kl_true_pred']:.3f} | {r['npss']:.3f} |"
    )
lines += [
    "",
    "Command: `python examples/blind_mimic_forecasters.py --episodes "
    f"{args.episodes} --predictors {args.predictors} --continuations {args.continuations}`",
]
print("\n".join(lines))
if args.out:
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
best = max((r for r in rows if r["predictor"] != "zero_velocity"), key=lambda r: np.mean(r["blind"]), default=base)
print(
    f"best={best['predictor']}/{best['continuation']} blind_reward={np.mean(best['blind']):.4f} "
    f"minus_zero_velocity={best['minus_zero_velocity']:.4f} se={best['se']:.4f} episodes={args.episodes}"
)

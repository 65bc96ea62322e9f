"""PepperBlindMimic-v0: how long does each forecaster carry the demonstration once blind?

The forecast_retarget agent plays the forecast; the reward is split into the observed and the
blind part of the episodes (S11 clips, needs HRI_H36M_DIR or --data-dir).

    python examples/blind_mimic_forecasters.py [--data-dir DIR] [--episodes 3]
"""

import argparse
import os

import gymnasium as gym
import numpy as np

import hri_envs  # noqa: F401  (registers the envs)
from agents import ForecastRetargetAgent

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("--data-dir", default=os.environ.get("HRI_H36M_DIR"))
parser.add_argument("--episodes", type=int, default=3)
parser.add_argument("--predictors", default="zero_velocity,constant_velocity,motion_gan")
args = parser.parse_args()

for pred in args.predictors.split(","):
    env = gym.make("hri_envs/PepperBlindMimic-v0", predictor=pred, motion="h36m", data_dir=args.data_dir, subjects=[11])
    agent = ForecastRetargetAgent(env)
    seen, blind = [], []
    for ep in range(args.episodes):
        obs, _ = env.reset(seed=ep)
        done = False
        while not done:
            a, _ = agent.predict(obs)
            obs, r, te, tr, info = env.step(a)
            (seen if info["observed"] else blind).append(r)
            done = te or tr
    print(f"{pred}: mean step reward observed {np.mean(seen):.3f}, blind {np.mean(blind):.3f}", flush=True)
    env.close()

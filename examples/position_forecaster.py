"""Bring a position-space forecaster (the models of the 3D protocol) to the suite in a few lines.

The published models since 2019 (LTD, HisRep, MSR-GCN, PGBIG, siMLPe, EqMotion, ...) read the
last 50 frames of 22 body-frame joints (66 numbers a frame, metres) and predict the next ones.
Such a model needs no inverse kinematics here: wrap it with ``JointModelForecaster``, and the
evaluator scores it with the 3D protocol (MPJPE, mm) and every env uses it ("pepper"
observations retarget its joints onto Pepper, "positions" show them as they are)::

    python examples/position_forecaster.py [--data-dir DIR]

``released_model`` below stands for your network: a constant-velocity extrapolation of the 22
joints written as a torch module, so the script runs anywhere; replace it by loading your
checkpoint. With Human3.6M (``--data-dir`` or ``HRI_H36M_DIR``) the script also prints the
model's S11 MPJPE beside zero-velocity's. The last line is the model's reward on one
PepperAnticipate-v0 episode played by the forecast_retarget agent::

    episode_reward=<r>
"""

import argparse
import os

import gymnasium as gym
import numpy as np
import torch

import hri_envs  # noqa: F401  (registers the envs)
from agents import ForecastRetargetAgent
from hri_envs.forecasting import JointModelForecaster, register
from predictors.cli import HelpFormatter

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
parser.add_argument("--data-dir", default=os.environ.get("HRI_H36M_DIR"), help="Human3.6M root ($HRI_H36M_DIR)")
args = parser.parse_args()


# -- 1. the model, as its authors released it: (B, 50, 66) metres -> (B, 25, 66) -----------------
class ReleasedModel(torch.nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        velocity = x[:, -1:] - x[:, -2:-1]
        steps = torch.arange(1, 26, dtype=x.dtype)[None, :, None]
        return x[:, -1:] + 0.5 * steps * velocity  # a damped constant velocity


released_model = ReleasedModel().eval()


# -- 2. the wrapper: numpy in, numpy out ---------------------------------------------------------
def run(x: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return released_model(torch.as_tensor(x)).numpy()


forecaster = JointModelForecaster(run, input_len=50, name="released_model")
register("released_model", lambda: JointModelForecaster(run, input_len=50, name="released_model"))

# -- 3. the 3D benchmark on S11 (with the data) --------------------------------------------------
if args.data_dir:
    from predictors.evaluate import evaluate

    for name, fc in (("zero_velocity", "zero_velocity"), ("released_model", forecaster)):
        res = evaluate(fc, args.data_dir, subject=11, actions="all", metric="mpjpe", name=name)
        print(f"{name}: S11 MPJPE (mm) " + " / ".join(f"{res.average[ms]:.1f}" for ms in res.horizons_ms))

# -- 4. in the envs: by object or by its registered name ------------------------------------------
venv = gym.make_vec(
    "hri_envs/PepperAnticipate-v0",
    num_envs=8,
    vectorization_mode="vector_entry_point",
    predictor="released_model",
    robot_model="kinematic",
)
obs, _ = venv.reset(seed=0)
obs, rewards, *_ = venv.step(obs["forecast"][:, 9])  # the 400 ms forecast of each episode
print(f"vector env: one step of 8 episodes, rewards {np.round(rewards, 3)}")
venv.close()

env = gym.make("hri_envs/PepperAnticipate-v0", predictor=forecaster, robot_model="kinematic")
agent = ForecastRetargetAgent(env)
obs, _ = env.reset(seed=0)
total, done = 0.0, False
while not done:
    action, _ = agent.predict(obs)
    obs, reward, terminated, truncated, _ = env.step(action)
    total += reward
    done = terminated or truncated
env.close()
print(f"episode_reward={total:.3f}")

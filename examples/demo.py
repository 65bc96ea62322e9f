"""The main demo: one PepperMimic episode on the embedded generated motion.

Pepper retargets what it sees (the scripted ``retarget`` agent); the GIF shows the robot and
the person side by side, and the mean tracking reward is printed.

    python examples/demo.py [--action waving] [--seed 0] [--steps 150] [--out outputs/demo]
"""

import argparse
from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np
from tqdm import tqdm

import hri_envs  # noqa: F401  (registers the envs)
from agents import RetargetAgent
from predictors.cli import HelpFormatter

parser = argparse.ArgumentParser(
    description=__doc__,
    formatter_class=HelpFormatter,
)
parser.add_argument(
    "--action", default="dancing", help="a synthetic action (walking, waving, pointing, reaching, dancing, idle)"
)
parser.add_argument("--seed", type=int, default=0, help="the episode's seed")
parser.add_argument("--steps", type=int, default=150, help="env steps")
parser.add_argument("--out", default="outputs/demo", help="output directory")
args = parser.parse_args()

env = gym.make(
    "hri_envs/PepperMimic-v0",
    actions=[args.action],
    episode_steps=args.steps,
    render_mode="rgb_array",
    render_forecast=False,
)
agent = RetargetAgent(env)
obs, info = env.reset(seed=args.seed)
frames, rewards = [env.render()], []
for _ in tqdm(range(args.steps), desc="PepperMimic episode", unit="step"):
    action, _ = agent.predict(obs, deterministic=True)
    obs, reward, terminated, truncated, info = env.step(action)
    rewards.append(reward)
    if len(rewards) % 2 == 0:  # 12.5 fps is plenty for a GIF and halves its size
        frames.append(env.render())
    if terminated or truncated:
        break
env.close()

out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)
gif = out / "mimic.gif"
imageio.mimsave(gif, frames, duration=80, loop=0)
print(f"wrote {gif} ({len(frames)} frames, action={info['action']})")
print(f"mean tracking reward over {len(rewards)} steps: {np.mean(rewards):.3f}")

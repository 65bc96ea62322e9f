"""A GIF of PepperFollow-v0: the forecast follower beside a walking person, in PyBullet.

::

    python -m agents.follow_gif --out docs/media/follow.gif [--motion h36m --subjects 11]
        [--trajectory-forecaster root:dct_mlp] [--seed 3] [--steps 250] [--every 2] [--size 320 240]

The env renders its PyBullet scene (``render_mode="rgb_array"``, PyBullet's motors): the person
walks their recorded path, Pepper's base follows (the forecast follower's commands), the green
dots are the trajectory forecast (up to 1 s ahead). Every ``--every``-th frame is kept, at the
matching frame rate; the last line prints the file, its frames and its size.
"""

from __future__ import annotations

import argparse
import os


def main(argv=None) -> str:
    import gymnasium as gym
    import imageio.v2 as imageio

    from predictors.cli import HelpFormatter

    from .envs import ensure_registered
    from .follow import ForecastFollowAgent

    p = argparse.ArgumentParser(
        prog="python -m agents.follow_gif", description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter
    )
    p.add_argument("--out", required=True, help="the GIF to write")
    p.add_argument("--motion", default="synthetic", choices=("synthetic", "h36m"), help="the person's motion")
    p.add_argument("--subjects", type=int, nargs="+", default=[11], help="Human3.6M subjects (--motion h36m)")
    p.add_argument("--trajectory-forecaster", default="constant_velocity", help="the forecast follower's forecaster")
    p.add_argument("--seed", type=int, default=3, help="the episode's seed")
    p.add_argument("--steps", type=int, default=250, help="steps of the episode")
    p.add_argument("--every", type=int, default=2, help="keep every k-th frame")
    p.add_argument("--size", type=int, nargs=2, default=[320, 240], help="the frames' width and height")
    args = p.parse_args(argv)
    ensure_registered()
    kwargs = dict(motion=args.motion, trajectory_forecaster=args.trajectory_forecaster)
    if args.motion == "h36m":
        kwargs["subjects"] = args.subjects
    env = gym.make(
        "hri_envs/PepperFollow-v0",
        render_mode="rgb_array",
        render_size=tuple(args.size),
        episode_steps=args.steps,
        **kwargs,
    )
    agent = ForecastFollowAgent(env)
    obs, info = env.reset(seed=args.seed)
    frames: list = [env.render()]
    for step in range(args.steps):
        obs, _, terminated, truncated, info = env.step(agent.predict(obs)[0])
        if (step + 1) % args.every == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    env.close()
    imageio.mimsave(args.out, frames, duration=1000.0 * args.every / 25.0, loop=0)
    size = os.path.getsize(args.out)
    print(
        f"{args.out}: {len(frames)} frames, {size / 1e6:.2f} MB; following rate {info['following_rate']:.2f}, "
        f"collided {info['collided']}"
    )
    return args.out


if __name__ == "__main__":
    from agents.common import run_command

    run_command(main, "agents.follow_gif")

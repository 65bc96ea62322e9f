"""Env steps per second against a bare PyBullet loop on the same Pepper URDF.

    python benchmarks/env_step.py [--predictor NAME] [--steps N] [--profile]

Both loops run in this process. The bare loop is what the env cannot avoid: one
setJointMotorControlArray and 10 stepSimulation calls at 1/250 s per 25 Hz step, on the same
URDF, without the human. The last line is
``env_steps_per_s=<x> bare_steps_per_s=<y> ratio=<x/y>``.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from importlib import resources

import gymnasium as gym
import numpy as np
import pybullet as p

import hri_envs  # noqa: F401  (registers the envs)
from hri_envs.robots.base import CONTROLLED_JOINTS
from hri_envs.robots.pepper_sim import SUBSTEPS, setup_physics
from predictors.cli import HelpFormatter


def bare_loop(steps: int) -> float:
    client = p.connect(p.DIRECT)
    setup_physics(client)  # the env's physics settings (time step, solver iterations, gravity)
    urdf = str(resources.files("hri_envs") / "assets" / "pepper.urdf")
    robot = p.loadURDF(urdf, useFixedBase=True, physicsClientId=client)
    names = CONTROLLED_JOINTS
    index = {
        p.getJointInfo(robot, j, physicsClientId=client)[1].decode(): j
        for j in range(p.getNumJoints(robot, physicsClientId=client))
    }
    joints = [index[n] for n in names]
    rng = np.random.default_rng(0)
    targets = rng.uniform(-0.3, 0.3, size=(steps, len(joints)))
    start = time.perf_counter()
    for k in range(steps):
        p.setJointMotorControlArray(
            robot, joints, p.POSITION_CONTROL, targetPositions=targets[k].tolist(), physicsClientId=client
        )
        for _ in range(SUBSTEPS):
            p.stepSimulation(physicsClientId=client)
    elapsed = time.perf_counter() - start
    p.disconnect(physicsClientId=client)
    return steps / elapsed


def env_loop(steps: int, predictor: str) -> float:
    env = gym.make("hri_envs/PepperMimic-v0", predictor=predictor, episode_steps=200)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for k in range(steps):
        _, _, term, trunc, _ = env.step(actions[k])
        if term or trunc:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--predictor", default="zero_velocity", help="the forecaster the env runs")
    parser.add_argument("--steps", type=int, default=2000, help="env steps timed")
    parser.add_argument("--profile", action="store_true", help="print where the env's time goes")
    args = parser.parse_args()
    bare_loop(100), env_loop(100, args.predictor)  # warm up both
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        env_loop(args.steps, args.predictor)
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)
    bare = bare_loop(args.steps)
    env = env_loop(args.steps, args.predictor)
    print(f"env_steps_per_s={env:.1f} bare_steps_per_s={bare:.1f} ratio={env / bare:.3f}")


if __name__ == "__main__":
    main()

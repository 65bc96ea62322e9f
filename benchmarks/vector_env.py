"""Steps per second of the native vector env against the single env, in one process and thread.

    python benchmarks/vector_env.py [--env ID] [--sizes 1 8 64 256] [--steps-per-env 40]
        [--learned dct_mlp] [--fidelity --data-dir DIR]

The single env is ``gym.make(ID, predictor=...)`` as users run it (PyBullet motors); the vector
env is ``gym.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point", ...)`` with each
motor model. Every measurement steps random actions after a reset (the reset is not timed) for
``--steps-per-env`` steps per episode and counts env steps (N per vector step). A table of
N x motor model goes first (zero_velocity), then lines at N = 64 with the kinematic model:
``--learned`` without the forecast cache, with it cold (emptied before each measurement) and
warm (each measurement run once before it is timed, so every window is known), then
zero_velocity::

    forecaster=<name> cache=<off|cold|warm> single_steps_per_s=<x> vector_steps_per_s=<y> ratio=<y/x>

the zero_velocity line last. ``--fidelity`` (needs Human3.6M) first plays the scripted
``retarget`` and ``forecast_retarget`` agents on the forecast ablation's 20 fixed S11 episodes
of PepperAnticipate-v0 with both motor models and prints their mean rewards, the relative
difference and the RMS difference of the joint trajectories.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import hri_envs  # noqa: E402,F401  (registers the envs)
from predictors.cli import HelpFormatter

EVAL_SEED, EVAL_EPISODES = 12345, 20  # the forecast ablation's S11 evaluation episodes


def single_rate(env_id: str, steps: int, **kwargs) -> float:
    """Steps per second of ``gym.make(env_id, **kwargs)`` under random actions (in its action
    space's shape: any env of the suite)."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    shape = env.action_space.shape
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, *shape)).astype(np.float32)
    start = time.perf_counter()
    for a in actions:
        env.step(a)
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def vector_rate(env_id: str, n: int, steps: int, **kwargs) -> float:
    """Env steps per second (n per call) of the native vector env of ``env_id``."""
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    venv.reset(seed=0)
    shape = venv.action_space.shape
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, *shape)).astype(np.float32)
    start = time.perf_counter()
    for a in actions:
        venv.step(a)
    elapsed = time.perf_counter() - start
    venv.close()
    return n * steps / elapsed


def fidelity(data_dir: str | None, learned: str) -> None:
    """The scripted agents under both motor models on the 20 fixed S11 episodes."""
    from agents.scripted import make_agent

    kwargs = dict(motion="h36m", data_dir=data_dir, subjects=[11], action_labels=True)
    for agent_name, predictor in (
        ("retarget", "zero_velocity"),
        ("forecast_retarget", "zero_velocity"),
        ("forecast_retarget", learned),
    ):
        rewards, joints = {}, {}
        for model in ("pybullet", "kinematic"):
            env = gym.make("hri_envs/PepperAnticipate-v0", predictor=predictor, robot_model=model, **kwargs)
            agent = make_agent(agent_name, env)
            per_episode, trajectory = [], []
            obs, _ = env.reset(seed=EVAL_SEED)
            for _ in range(EVAL_EPISODES):
                total, done = 0.0, False
                while not done:
                    action, _ = agent.predict(obs)
                    obs, r, term, trunc, _ = env.step(action)
                    trajectory.append(env.unwrapped.engine.angles[0].copy())
                    total += r
                    done = term or trunc
                per_episode.append(total)
                obs, _ = env.reset()
            env.close()
            rewards[model], joints[model] = np.array(per_episode), np.array(trajectory)
        a, b = rewards["pybullet"].mean(), rewards["kinematic"].mean()
        rms = np.sqrt(np.mean((joints["pybullet"] - joints["kinematic"]) ** 2, axis=0))
        print(
            f"fidelity agent={agent_name} predictor={predictor} pybullet={a:.3f} kinematic={b:.3f} "
            f"relative_difference={(b - a) / a:+.4%} joint_rms_rad_max={rms.max():.4f} "
            f"joint_rms_rad_mean={rms.mean():.4f}",
            flush=True,
        )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    p.add_argument("--env", default="hri_envs/PepperMimic-v0", help="the env id")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 64, 256], help="vector env sizes N to time")
    p.add_argument("--steps-per-env", type=int, default=40, help="vector steps timed per measurement")
    p.add_argument("--single-steps", type=int, default=200, help="single-env steps timed")
    p.add_argument("--learned", default="dct_mlp", help="the learned forecaster of the last-but-one line")
    p.add_argument("--fidelity", action="store_true", help="also compare the motor models on S11 (Human3.6M)")
    p.add_argument("--data-dir", default=None, help="Human3.6M root for --fidelity (if not given: $HRI_H36M_DIR)")
    p.add_argument("--skip-table", action="store_true", help="leave out the speed table")
    args = p.parse_args()
    import torch

    torch.set_num_threads(1)
    try:
        import predictors  # noqa: F401  (registers the learned forecasters)
    except ImportError:
        pass
    if args.fidelity:
        fidelity(args.data_dir, args.learned)
    episode = dict(episode_steps=max(args.steps_per_env, args.single_steps) + 1)
    if not args.skip_table:
        single = single_rate(args.env, args.single_steps, predictor="zero_velocity", **episode)
        print(f"{args.env}, zero_velocity; single env (pybullet): {single:.0f} steps/s")
        print("| N | pybullet steps/s | kinematic steps/s | kinematic / single |")
        print("|---|---|---|---|")
        for n in args.sizes:
            rates = {
                m: vector_rate(args.env, n, args.steps_per_env, predictor="zero_velocity", robot_model=m, **episode)
                for m in ("pybullet", "kinematic")
            }
            print(
                f"| {n} | {rates['pybullet']:.0f} | {rates['kinematic']:.0f} | {rates['kinematic'] / single:.1f} |",
                flush=True,
            )
    from hri_envs.forecasting.cache import shared_cache

    # the learned forecaster without the forecast cache, then with it cold (emptied first) and
    # warm (the same episodes again: every window seen); zero_velocity (no cache) last
    runs = [(args.learned, "off"), (args.learned, "cold"), (args.learned, "warm"), ("zero_velocity", "off")]
    for predictor, cache in runs:
        kwargs = dict(episode, forecast_cache=cache != "off")
        rates = []
        for measure in (
            functools.partial(single_rate, args.env, args.single_steps, predictor=predictor, **kwargs),
            functools.partial(
                vector_rate, args.env, 64, args.steps_per_env, predictor=predictor, robot_model="kinematic", **kwargs
            ),
        ):
            if cache == "cold":
                shared_cache().clear()
            elif cache == "warm":
                measure()  # fills the cache with this measurement's windows
            rates.append(measure())
        single, vector = rates
        print(
            f"forecaster={predictor} cache={cache} single_steps_per_s={single:.1f} vector_steps_per_s={vector:.1f} "
            f"ratio={vector / single:.1f}",
            flush=True,
        )


if __name__ == "__main__":
    main()

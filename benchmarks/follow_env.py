"""Steps per second of PepperFollow-v0: the native vector env against the single env, in one
process and thread.

    python benchmarks/follow_env.py [--sizes 1 8 64] [--steps-per-env 200] [--repeats 3]
        [--trajectory-forecaster constant_velocity]

The single env is ``gym.make("hri_envs/PepperFollow-v0", robot_model=...)`` with each motor
model; the vector env ``gym.make_vec(..., num_envs=N, vectorization_mode="vector_entry_point",
robot_model="kinematic")``. Each measurement steps random actions after a reset (not timed) for
``--steps-per-env`` steps (within one episode) and counts env steps (N per vector step); the
best of ``--repeats`` runs is kept (the machine is shared). The last line is the figure::

    N=64 vector_kinematic_steps_per_s=<y> single_kinematic_steps_per_s=<x> ratio=<y/x>
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from vector_env import single_rate, vector_rate  # noqa: E402  (this folder: the same timing loops)

import hri_envs  # noqa: E402,F401  (registers the envs)
from predictors.cli import HelpFormatter  # noqa: E402

ID = "hri_envs/PepperFollow-v0"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 64], help="vector env sizes N")
    p.add_argument("--steps-per-env", type=int, default=200, help="steps timed per env (one episode)")
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats; the best is kept")
    p.add_argument("--trajectory-forecaster", default="constant_velocity", help="the env's trajectory forecaster")
    args = p.parse_args()
    kwargs = dict(trajectory_forecaster=args.trajectory_forecaster, episode_steps=args.steps_per_env)
    best: dict[str, float] = {}

    def measure(key, fn, *a, **kw):
        best[key] = max(best.get(key, 0.0), fn(*a, **kw))

    for _ in range(args.repeats):  # interleaved, so a busy spell of the machine hits every figure
        measure("single_pybullet", single_rate, ID, args.steps_per_env, robot_model="pybullet", **kwargs)
        measure("single_kinematic", single_rate, ID, args.steps_per_env, robot_model="kinematic", **kwargs)
        for n in args.sizes:
            measure(f"vector_{n}", vector_rate, ID, n, args.steps_per_env, robot_model="kinematic", **kwargs)
    print(
        f"single env: pybullet {best['single_pybullet']:.0f} steps/s, kinematic {best['single_kinematic']:.0f} steps/s"
    )
    print("| N | vector env, kinematic steps/s | / single kinematic | / single pybullet |")
    print("|---|---|---|---|")
    for n in args.sizes:
        v = best[f"vector_{n}"]
        print(f"| {n} | {v:.0f} | {v / best['single_kinematic']:.1f} | {v / best['single_pybullet']:.1f} |")
    n = max(args.sizes)
    v, s = best[f"vector_{n}"], best["single_kinematic"]
    print(f"N={n} vector_kinematic_steps_per_s={v:.1f} single_kinematic_steps_per_s={s:.1f} ratio={v / s:.1f}")


if __name__ == "__main__":
    main()

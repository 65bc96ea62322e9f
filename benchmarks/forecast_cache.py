"""How often a training run asks the forecast cache for a window it already holds.

A PPO run of the forecast ablation steps ``--n-envs`` episodes of PepperAnticipate-v0 on the
training subjects' recordings; episodes start at random frames of random recordings, so their
windows overlap. This script replays that draw with the native vector env for ``--steps`` env
steps (random actions: the person does not depend on them) and a forecaster that opts in to the
cache but costs nothing (the last frame held), and reports the share of forecasts the cache
answered, which is the share of a learned forecaster's passes a run saves::

    python benchmarks/forecast_cache.py --data-dir DIR [--steps 300000] [--n-envs 32]

The last line: ``hit_rate=<h> hits=<n> misses=<m> steps=<s>``.
"""

from __future__ import annotations

import argparse
import os
import sys

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import hri_envs  # noqa: E402,F401  (registers the envs)
from hri_envs.forecasting import ZeroVelocity  # noqa: E402
from hri_envs.forecasting.cache import shared_cache  # noqa: E402
from predictors.cli import HelpFormatter


class FreeCachedForecaster(ZeroVelocity):
    """Zero-velocity that opts in to the cache: the cache's hits and misses, at no cost."""

    def __init__(self):
        super().__init__()
        self.history_length = 50  # the window a learned forecaster reads

    def cache_fingerprint(self) -> str:
        return "free-zero-velocity"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    p.add_argument("--data-dir", default=os.environ.get("HRI_H36M_DIR"), help="Human3.6M root ($HRI_H36M_DIR)")
    p.add_argument("--steps", type=int, default=300_000, help="env steps (all envs together)")
    p.add_argument("--n-envs", type=int, default=32, help="training envs, as the ablation's PPO run")
    p.add_argument("--seed", type=int, default=0, help="the run's seed")
    args = p.parse_args()
    if not args.data_dir:
        p.error("no Human3.6M directory: pass --data-dir DIR or set HRI_H36M_DIR")
    venv = gym.make_vec(
        "hri_envs/PepperAnticipate-v0",
        num_envs=args.n_envs,
        vectorization_mode="vector_entry_point",
        predictor=FreeCachedForecaster(),
        robot_model="kinematic",
        motion="h36m",
        data_dir=args.data_dir,
        subjects=[1, 6, 7, 8, 9],
        action_labels=True,
    )
    cache = shared_cache()
    cache.clear()
    cache.hits = cache.misses = 0
    venv.reset(seed=args.seed)
    rng = np.random.default_rng(args.seed)
    for _ in range(args.steps // args.n_envs):
        venv.step(rng.uniform(-1, 1, (args.n_envs, 12)).astype(np.float32))
    venv.close()
    total = cache.hits + cache.misses
    print(f"hit_rate={cache.hits / max(1, total):.3f} hits={cache.hits} misses={cache.misses} steps={args.steps}")


if __name__ == "__main__":
    main()

"""The other way to plug a forecaster in: a register() call, no packaging needed.

    python examples/custom_predictor/register_example.py [--data-dir DIR --subject 11]

register() lasts for the running process only. Code that starts fresh processes (a
SubprocVecEnv's workers) must repeat it there, e.g. in the env factory it passes to the
workers, or ship the forecaster as a package with an "hri_envs.forecasters" entry point
(see pyproject.toml next to this script), which every process finds by itself.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hri_envs.forecasting import Forecaster, check_history, make, names, register
from predictors.cli import HelpFormatter

sys.path.insert(0, str(Path(__file__).resolve().parent))  # to import custom_predictor uninstalled


class Mean(Forecaster):
    """Predicts the mean of the observed joint angles (the root keeps its last increment)."""

    def predict(self, history, horizon, actions=None):
        history = check_history(history, horizon)
        frame = history[:, -1].copy()
        frame[:, 6:] = history[:, :, 6:].mean(axis=1)
        return np.repeat(frame[:, None], horizon, axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=HelpFormatter)
    parser.add_argument("--data-dir", default=None, help="Human3.6M root (if not given: $HRI_H36M_DIR)")
    parser.add_argument("--subject", type=int, default=11, help="the Human3.6M subject")
    args = parser.parse_args()

    # 1. A class defined right here.
    register("observed_mean", Mean, description="mean of the observed joint angles")
    # 2. A "module:attribute" string: imported lazily, on the first make().
    register(
        "damped_velocity_0.5",
        "custom_predictor.damped:DampedVelocity",
        description="damped velocity (pass damping=...)",
    )
    print("registered forecasters:", ", ".join(names()))

    history = np.zeros((2, 50, 99), np.float32)
    history[:, :, 10] = np.linspace(0.0, 1.0, 50)
    for name, kwargs in (("observed_mean", {}), ("damped_velocity_0.5", {"damping": 0.5})):
        forecaster = make(name, **kwargs)
        print(
            f"{name}: {forecaster!r} -> forecast of column 10:", np.round(forecaster.predict(history, 5)[0, :, 10], 3)
        )

    if args.data_dir:
        from predictors.evaluate import evaluate

        for name in ("observed_mean", "zero_velocity"):
            res = evaluate(name, args.data_dir, subject=args.subject, actions="walking,eating,smoking,discussion")
            print(f"\n{name}, subject {args.subject}\n{res.to_markdown()}")


if __name__ == "__main__":
    main()

"""The NAOqi bridge's achieved command rate against a local fake Pepper (libqi over TCP).

    python benchmarks/naoqi_rate.py [--commands N] [--speed-fraction F]

Two loops, both through :class:`hri_envs.robots.naoqi.NaoqiPepper` talking to
:class:`hri_envs.robots.fake_naoqi.FakePepper` on 127.0.0.1 (so the numbers are the bridge
and libqi, not a robot's network):

* paced: what ``agents.demonstrate`` does, at the envs' 25 Hz on the wall clock: per step
  one ``command`` (robotIsWakeUp + setAngles) and one ``joint_state`` (getAngles). Reports
  the achieved rate and the interval jitter.
* unpaced (``rate_hz=None``): commands back to back, the bridge's headroom.

Needs the ``qi`` package (the ``robot`` extra). The last line is ``command_hz=<paced rate>``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hri_envs.robots import pepper_model as pm
from hri_envs.robots.fake_naoqi import FakePepper
from hri_envs.robots.naoqi import NaoqiPepper
from predictors.cli import HelpFormatter


def paced(url: str, n: int, fraction: float) -> dict:
    robot = NaoqiPepper(url, speed_fraction=fraction)
    rng = np.random.default_rng(0)
    targets = pm.STAND_INIT + rng.uniform(-0.2, 0.2, size=(n, 12))
    busy = []
    try:
        for k in range(n):
            t0 = time.perf_counter()
            robot.command(targets[k])
            robot.joint_state()
            busy.append(time.perf_counter() - t0)
        times = np.array([c.time for c in robot.commands])
    finally:
        robot.close()
    gaps = np.diff(times)
    return {
        "hz": (len(times) - 1) / (times[-1] - times[0]),
        "gap_ms_mean": 1e3 * gaps.mean(),
        "gap_ms_std": 1e3 * gaps.std(),
        "gap_ms_max": 1e3 * gaps.max(),
    }


def unpaced(url: str, n: int, fraction: float) -> dict:
    robot = NaoqiPepper(url, speed_fraction=fraction, rate_hz=None)
    try:
        start = time.perf_counter()
        for _ in range(n):
            robot.command(pm.STAND_INIT)
        elapsed = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(n):
            robot.joint_state()
        state_elapsed = time.perf_counter() - start
    finally:
        robot.close()
    return {"hz": n / elapsed, "command_ms": 1e3 * elapsed / n, "state_ms": 1e3 * state_elapsed / n}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--commands", type=int, default=125, help="paced commands (125 = 5 s at 25 Hz)")
    parser.add_argument("--unpaced", type=int, default=500, help="back-to-back commands")
    parser.add_argument("--speed-fraction", type=float, default=0.2, help="joint speed as a fraction of the maximum")
    args = parser.parse_args()
    with FakePepper() as fake:
        free = unpaced(fake.url, args.unpaced, args.speed_fraction)
        print(
            f"unpaced: {free['hz']:.0f} commands/s ({free['command_ms']:.2f} ms per command incl. the awake "
            f"check, {free['state_ms']:.2f} ms per getAngles) against {fake.url}"
        )
        rate = paced(fake.url, args.commands, args.speed_fraction)
        print(
            f"paced at 25 Hz: {rate['hz']:.2f} commands/s over {args.commands} commands; intervals "
            f"{rate['gap_ms_mean']:.2f} +- {rate['gap_ms_std']:.2f} ms (max {rate['gap_ms_max']:.2f} ms)"
        )
    print(f"command_hz={rate['hz']:.2f}")


if __name__ == "__main__":
    main()

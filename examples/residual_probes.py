"""Is the scripted forecast_retarget agent easy to beat? Simple corrections, scored paired.

A residual policy starts at ``forecast_retarget``'s action and has to find a correction that
earns more. This script tries the corrections a policy would most easily find, each a fixed
rule of the observation, on the same S11 episodes as the script (episode seeds 0..N-1), and
prints the paired difference to the script (± the standard error over episodes):

PepperAnticipate-v0 (episode reward; the forecast frame at the 400 ms target is ``f``):

* ``lead k``: ``f + k (f - f_prev)``, extrapolating the forecast past the target (motor lag),
* ``gain k``: ``f + k (f - robot)``, a stronger pull from the robot's pose towards ``f``,
* ``blend a``: ``h + a (f - h)`` with ``h`` the last seen pose (a < 1 shrinks the forecast
  towards the present, a > 1 exaggerates it);

PepperBlindMimic-v0 (mean step reward once the person is hidden; ``f`` is the rollout's next
frame, ``h`` the last pose seen before the person was hidden, ``c`` the blind clock):

* ``frozen``: ``h`` (the zero-velocity robot),
* ``blend 0.5``: halfway between the rollout and ``h``,
* ``ramp``: ``(1 - c) f + c h``, from the rollout towards the last seen pose as the forecast ages,
* ``shrink 0.8``: ``0.8 f``, towards the middle of the joints' ranges.

::

    python examples/residual_probes.py [--data-dir DIR] [--episodes 30] [--predictor dct_mlp_3d]

The last line is the best probe's paired difference on each task.
"""

from __future__ import annotations

import argparse
import os

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import hri_envs  # noqa: F401  (registers the envs)
from predictors.cli import HelpFormatter


def episodes(env, policy, n: int, blind: bool) -> np.ndarray:
    """Each episode's score: the episode reward, or (``blind``) the blind part's mean step reward."""
    scores = []
    for seed in range(n):
        obs, _ = env.reset(seed=seed)
        done, rewards, seen = False, [], None
        while not done:
            if obs.get("observed", [1.0])[0] > 0.5:
                seen = obs["history"][-1].copy()
            obs, reward, terminated, truncated, info = env.step(np.clip(policy(obs, seen), -1.0, 1.0))
            done = terminated or truncated
            if not blind or not info["observed"]:
                rewards.append(reward)
        scores.append(np.mean(rewards) if blind else np.sum(rewards))
    return np.array(scores)


def anticipate_probes(horizon: int) -> dict:
    i = horizon - 1

    def lead(k):
        return lambda o, h: o["forecast"][i] + k * (o["forecast"][i] - o["forecast"][i - 1])

    def gain(k):
        return lambda o, h: o["forecast"][i] + k * (o["forecast"][i] - o["robot"][:12])

    def blend(a):
        return lambda o, h: o["history"][-1] + a * (o["forecast"][i] - o["history"][-1])

    return {
        "lead 1": lead(1.0),
        "lead 2": lead(2.0),
        "gain 0.3": gain(0.3),
        "gain 1": gain(1.0),
        "blend 0.7": blend(0.7),
        "blend 1.3": blend(1.3),
    }


BLIND_PROBES = {
    "frozen": lambda o, h: h,
    "blend 0.5": lambda o, h: 0.5 * (o["forecast"][0] + h),
    "ramp": lambda o, h: (1 - o["blind_clock"][0]) * o["forecast"][0] + o["blind_clock"][0] * h,
    "shrink 0.8": lambda o, h: 0.8 * o["forecast"][0],
}


def run(task: str, env_kwargs: dict, probes: dict, script, n: int, blind: bool) -> tuple[str, float]:
    env = gym.make(task, **env_kwargs)
    base = episodes(env, script, n, blind)
    digits = 3 if blind else 2
    print(f"{task}: scripted forecast_retarget {base.mean():.{digits}f} ({n} S11 episodes)", flush=True)
    best = ("", -np.inf)
    for name, probe in tqdm(probes.items(), desc=task.split("/")[-1], leave=False):
        diff = episodes(env, probe, n, blind) - base
        se = diff.std(ddof=1) / np.sqrt(n)
        tqdm.write(f"  {name:<11} minus script {diff.mean():+.{digits + 1}f} ± {se:.{digits + 1}f}")
        if diff.mean() > best[1]:
            best = (name, float(diff.mean()))
    env.close()
    return best


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    p.add_argument("--data-dir", default=os.environ.get("HRI_H36M_DIR"), help="Human3.6M root ($HRI_H36M_DIR)")
    p.add_argument("--episodes", type=int, default=30, help="S11 episodes per probe")
    p.add_argument("--predictor", default="dct_mlp_3d", help="the forecaster the script plays")
    args = p.parse_args(argv)
    if not args.data_dir:
        p.error("no Human3.6M directory: pass --data-dir DIR or set HRI_H36M_DIR")
    common = dict(predictor=args.predictor, motion="h36m", data_dir=args.data_dir, subjects=[11])
    horizon = 10  # PepperAnticipate-v0's 400 ms in 25 fps frames
    a = run(
        "hri_envs/PepperAnticipate-v0",
        common,
        anticipate_probes(horizon),
        lambda o, h: o["forecast"][horizon - 1],
        args.episodes,
        blind=False,
    )
    b = run(
        "hri_envs/PepperBlindMimic-v0",
        {**common, "blind_clock": True},
        BLIND_PROBES,
        lambda o, h: o["forecast"][0],
        args.episodes,
        blind=True,
    )
    print(
        f"best_anticipate={a[0].replace(' ', '_')} minus_script={a[1]:+.3f} "
        f"best_blind={b[0].replace(' ', '_')} minus_script={b[1]:+.4f} episodes={args.episodes}"
    )


if __name__ == "__main__":
    main()

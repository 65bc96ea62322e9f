"""Evaluate a trained model or a scripted agent: mean and std of the episode tracking reward.

::

    python -m agents.evaluate --env ID (--model DIR/model.zip | --agent {retarget,forecast_retarget,random}) \\
        --episodes N [--predictor NAME] [--env-kwargs JSON] [--seed S] [--gif OUT.gif]

With ``--model``, the env kwargs default to the ones the model was trained with (the
``config.json`` next to it), so the observation matches; ``--env-kwargs`` and
``--predictor`` are merged over them (e.g. ``--env-kwargs '{"subjects": [11]}'``). The
algorithm is read from that config too (``--algo`` to force it). Episodes are SB3's
``evaluate_policy`` on one env seeded ``--seed`` (the same seed gives every agent the same
episodes), deterministic actions. ``--gif`` renders the first episode (``rgb_array``).
``--json OUT`` also writes the numbers. The last line printed is::

    mean_reward=<m> std=<s> episodes=<n>
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from .common import env_kwargs_with_predictor, limit_threads, make_vec_env, parse_json, write_json
from .run_config import check_observation, load_model, model_file, read_config
from .scripted import AGENTS, make_agent


def _describe(env_kwargs: dict) -> str:
    shown = {k: v for k, v in env_kwargs.items() if k != "render_mode"}
    return "its default kwargs" if not shown else "kwargs " + json.dumps(shown, default=str)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m agents.evaluate",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--env", required=True)
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--model", help="a saved SB3 model (DIR/model.zip)")
    who.add_argument("--agent", choices=tuple(AGENTS), help="a scripted agent")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--predictor", default=None, help="forecaster name or 'none' (default: the model's / the env's)")
    p.add_argument("--predictor-kwargs", default=None)
    p.add_argument("--env-kwargs", default=None, help="JSON object of gym.make keywords")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gif", default=None, help="write the first episode's rgb_array frames to this GIF")
    p.add_argument("--gif-every", type=int, default=2, help="keep every k-th frame in the GIF")
    p.add_argument("--json", default=None, help="also write the results to this JSON file")
    p.add_argument("--algo", choices=("ppo", "sac"), default=None)
    p.add_argument("--stochastic", action="store_true", help="sample the policy's actions")
    p.add_argument("--threads", type=int, default=1)
    return p


def _write_gif(path: str, frames: list, every: int) -> str:
    import imageio.v2 as imageio

    from hri_envs.motion import FPS

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, [np.asarray(f)[..., :3] for f in frames], duration=1000.0 * max(every, 1) / FPS, loop=0)
    print(f"wrote {path} ({len(frames)} frames of the first episode)")
    return path


def evaluate(args: argparse.Namespace) -> dict:
    from stable_baselines3.common.evaluation import evaluate_policy

    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    limit_threads(args.threads)
    base_kwargs: dict = {}
    model = None
    if args.model:
        model_path = model_file(args.model)
        base_kwargs = dict(read_config(model_path.parent).get("env_kwargs", {}))
    env_kwargs = {**base_kwargs, **parse_json(args.env_kwargs, "--env-kwargs")}
    env_kwargs = env_kwargs_with_predictor(
        env_kwargs, args.predictor, parse_json(args.predictor_kwargs, "--predictor-kwargs")
    )
    frames: list[np.ndarray] = []
    if args.gif:
        env_kwargs["render_mode"] = "rgb_array"
    venv = make_vec_env(args.env, 1, args.seed, env_kwargs, vec="dummy")
    try:
        if args.model:
            model, _ = load_model(model_path, args.algo)
            check_observation(
                model.observation_space,
                venv.observation_space,
                str(model_path),
                f"{args.env} with {_describe(env_kwargs)}",
            )
            agent = model
        else:
            agent = make_agent(args.agent, venv.envs[0], **({"seed": args.seed} if args.agent == "random" else {}))

        def grab(locals_, globals_):
            if args.gif and locals_["episode_counts"][0] == 0 and locals_.get("i", 0) == 0:
                if locals_["current_lengths"][0] % max(args.gif_every, 1) == 0:
                    frames.append(venv.envs[0].render())

        start = time.time()
        rewards, lengths = evaluate_policy(
            agent,
            venv,
            n_eval_episodes=args.episodes,
            deterministic=not args.stochastic,
            return_episode_rewards=True,
            callback=grab if args.gif else None,
            warn=False,
        )
        wall = time.time() - start
    finally:
        venv.close()
    rewards = np.asarray(rewards, dtype=np.float64)
    lengths = np.asarray(lengths)
    result = {
        "env_id": args.env,
        "model": args.model,
        "agent": args.agent,
        "episodes": int(len(rewards)),
        "seed": args.seed,
        "env_kwargs": {k: v for k, v in env_kwargs.items() if k != "render_mode"},
        "mean_reward": float(rewards.mean()),
        "std_reward": float(rewards.std()),
        "mean_step_reward": float((rewards / np.maximum(lengths, 1)).mean()),
        "episode_rewards": rewards.tolist(),
        "episode_lengths": lengths.tolist(),
        "wall_s": round(wall, 2),
    }
    if args.gif and frames:
        result["gif"] = _write_gif(args.gif, frames, args.gif_every)
    if args.json:
        write_json(args.json, result)
    who = args.model or args.agent
    print(
        f"{who} on {args.env}: {len(rewards)} episodes, mean step reward {result['mean_step_reward']:.4f}, {wall:.1f} s"
    )
    print(f"mean_reward={result['mean_reward']:.4f} std={result['std_reward']:.4f} episodes={len(rewards)}")
    return result


def main(argv: list[str] | None = None) -> dict:
    return evaluate(build_parser().parse_args(argv))


if __name__ == "__main__":
    from agents.common import run_cli

    run_cli(main, "agents.evaluate")

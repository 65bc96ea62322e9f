"""Evaluate a trained model or a scripted agent: mean and std of the episode tracking reward.

::

    python -m agents.evaluate --env ID (--model DIR/model.zip | --agent {retarget,forecast_retarget,random}) \\
        --episodes N [--predictor NAME] [--env-kwargs JSON] [--seed S] [--gif OUT.gif]

With ``--model``, the env kwargs default to the run's held-out evaluation settings
(``eval_env_kwargs`` of the ``config.json`` next to it, e.g. subject 11 on PyBullet's motors;
``--run-kwargs train`` takes its training ``env_kwargs`` instead), so the observation matches;
the choice is printed and written to the JSON. ``--env-kwargs`` and ``--predictor`` are merged
over them. The algorithm is read from that config too (``--algo`` to force it). The model zip
is read without unpickling anything (the spaces come from the env, the schedules and policy
settings from config.json): a zip that would need it is refused unless ``--trust-model-file``
is given. A residual policy (trained with ``agents.train --residual AGENT``) is evaluated with
the same base agent, scale and observation, read from the run's ``config.json``
(``"residual"``). A progress bar counts the episodes on stderr. Episodes are SB3's
``evaluate_policy`` on one env seeded ``--seed`` (the same seed gives every agent the same
episodes), deterministic actions. ``--gif`` renders the first episode (``rgb_array``).
``--json OUT`` also writes the numbers. The last line printed is::

    mean_reward=<m> std=<s> episodes=<n>
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from .common import env_kwargs_with_predictor, limit_threads, make_vec_env, parse_json, write_json
from .residual import settings_from_config, wrap_vec_env
from .run_config import ALGOS, RunConfigError, check_observation, model_file, read_config
from .scripted import AGENTS, make_agent

#: ``--run-kwargs``: which of the run's env kwargs a model is evaluated on
RUN_KWARGS = {"eval": "eval_env_kwargs", "train": "env_kwargs"}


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
    p.add_argument(
        "--run-kwargs",
        choices=tuple(RUN_KWARGS),
        default="eval",
        help="--model: evaluate on the run's held-out evaluation settings (eval_env_kwargs of its "
        "config.json; default) or on its training settings (env_kwargs)",
    )
    p.add_argument(
        "--data-dir",
        default=None,
        help="Human3.6M root for motion='h36m' (the env keyword data_dir; default: $HRI_H36M_DIR)",
    )
    p.add_argument(
        "--trust-model-file",
        action="store_true",
        help="let Stable-Baselines3 unpickle the model's entries that cannot be replaced (unpickling can "
        "run code: only for files you made yourself)",
    )
    p.add_argument("--no-progress-bar", action="store_true")
    return p


def _model_space(config: dict, env_id: str):
    """The observation space the model was trained on, from its config.json (never from the
    pickled space in the zip): the recorded shapes, else the training env made again."""
    import gymnasium as gym

    shapes = config.get("observation_shapes")
    if isinstance(shapes, dict) and shapes:
        return gym.spaces.Dict({k: gym.spaces.Box(-np.inf, np.inf, tuple(v), np.float32) for k, v in shapes.items()})
    if "env_kwargs" in config:
        venv = make_vec_env(config.get("env_id", env_id), 1, None, dict(config["env_kwargs"]), vec="dummy")
        try:
            return venv.observation_space
        finally:
            venv.close()
    return None


def _load(model_path: Path, config: dict, algo: str | None, venv, trust: bool):
    from stable_baselines3 import PPO, SAC

    from .model_files import CorruptModelError, UntrustedModelError, load_model

    algo = algo or str(config.get("algo", "")).lower() or None
    if algo is not None and algo not in ALGOS:
        raise RunConfigError(f"{model_path.parent / 'config.json'}: algo {algo!r} is not one of {ALGOS}")
    classes = {"ppo": PPO, "sac": SAC}
    error: Exception | None = None
    for name in [algo] if algo else list(ALGOS):
        try:
            return load_model(classes[name], model_path, venv, config, trust=trust, device="cpu")
        except (CorruptModelError, UntrustedModelError, RunConfigError):
            raise
        except Exception as exc:  # not this algorithm: try the next
            error = exc
    raise RunConfigError(f"cannot load {model_path}: {' '.join(str(error).split())[:300]}")


def _write_gif(path: str, frames: list, every: int) -> str:
    import imageio.v2 as imageio

    from hri_envs.motion import FPS

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, [np.asarray(f)[..., :3] for f in frames], duration=1000.0 * max(every, 1) / FPS, loop=0)
    print(f"wrote {path} ({len(frames)} frames of the first episode)")
    return path


def evaluate(args: argparse.Namespace) -> dict:
    from stable_baselines3.common.evaluation import evaluate_policy
    from tqdm import tqdm

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    limit_threads(args.threads)
    base_kwargs: dict = {}
    config: dict = {}
    source = None
    model = None
    if args.model:
        model_path = model_file(args.model)
        config = read_config(model_path.parent)
        key = RUN_KWARGS[args.run_kwargs]
        if key in config:
            source = key
        elif "env_kwargs" in config:  # an older run without held-out settings
            source = "env_kwargs"
            print(f"{model_path.parent / 'config.json'} has no {key}: evaluating on its env_kwargs", flush=True)
        base_kwargs = dict(config.get(source, {})) if source else {}
    env_kwargs = {**base_kwargs, **parse_json(args.env_kwargs, "--env-kwargs")}
    env_kwargs = env_kwargs_with_predictor(
        env_kwargs, args.predictor, parse_json(args.predictor_kwargs, "--predictor-kwargs")
    )
    if args.data_dir and "data_dir" not in env_kwargs:
        env_kwargs["data_dir"] = args.data_dir
    if args.model:
        origin = f"the run's {source}" if source else "no config.json: the env's defaults"
        extra = " plus --env-kwargs/--predictor" if args.env_kwargs or args.predictor or args.predictor_kwargs else ""
        print(f"evaluating on {origin}{extra}: {_describe(env_kwargs)}", flush=True)
    frames: list[np.ndarray] = []
    if args.gif:
        env_kwargs["render_mode"] = "rgb_array"
    venv = make_vec_env(args.env, 1, args.seed, env_kwargs, vec="dummy")
    envs = venv.envs  # the single env, for the GIF's frames and the scripted agents
    residual = settings_from_config(config) if args.model else None
    try:
        if residual:
            venv = wrap_vec_env(venv, residual)
            print(
                f"residual policy over {residual['agent']} (scale {residual['scale']}"
                f"{', base action observed' if residual['base_in_obs'] else ''}), from the run's config.json",
                flush=True,
            )
        if args.model:
            trained_on = _model_space(config, args.env)
            if trained_on is not None:
                check_observation(
                    trained_on, venv.observation_space, str(model_path), f"{args.env} with {_describe(env_kwargs)}"
                )
            model = _load(model_path, config, args.algo, venv, args.trust_model_file)
            # SB3's load seeds the env it is given with the training seed; seeded again here, a
            # model is scored on the same episodes as every other agent evaluated with this --seed.
            venv.seed(args.seed)
            agent = model
        else:
            agent = make_agent(args.agent, envs[0], **({"seed": args.seed} if args.agent == "random" else {}))

        bar = tqdm(
            total=args.episodes,
            unit="episode",
            desc="evaluating",
            disable=args.no_progress_bar,
            dynamic_ncols=True,
            mininterval=1.0 if sys.stderr.isatty() else 30.0,
        )

        # the reward split by whether the person was seen (BlindMimic's blind part), per episode
        split: dict[str, list] = {"observed": [], "blind": []}
        running: dict[bool, list] = {True: [], False: []}

        def callback(locals_, globals_):
            if args.gif and locals_["episode_counts"][0] == 0 and locals_.get("i", 0) == 0:
                if locals_["current_lengths"][0] % max(args.gif_every, 1) == 0:
                    frames.append(envs[0].render())
            info = locals_["infos"][0]
            if "observed" in info:
                running[bool(info["observed"])].append(float(locals_["rewards"][0]))
            if locals_.get("done"):
                bar.update(1)
                for seen, name in ((True, "observed"), (False, "blind")):
                    split[name].append(float(np.mean(running[seen])) if running[seen] else None)
                    running[seen].clear()

        start = time.time()
        try:
            rewards, lengths = evaluate_policy(
                agent,
                venv,
                n_eval_episodes=args.episodes,
                deterministic=not args.stochastic,
                return_episode_rewards=True,
                callback=callback,
                warn=False,
            )
        finally:
            bar.close()
        wall = time.time() - start
    finally:
        venv.close()
    episode_rewards = np.asarray(rewards, dtype=np.float64)
    episode_lengths = np.asarray(lengths)
    result = {
        "env_id": args.env,
        "model": args.model,
        "agent": args.agent,
        "episodes": int(len(episode_rewards)),
        "seed": args.seed,
        # which of the run's settings the model was scored on (None: a scripted agent)
        "env_kwargs_source": source,
        # the base agent a residual model's corrections were added to (None: a plain policy)
        "residual": residual,
        "env_kwargs": {k: v for k, v in env_kwargs.items() if k != "render_mode"},
        "mean_reward": float(episode_rewards.mean()),
        "std_reward": float(episode_rewards.std()),
        "mean_step_reward": float((episode_rewards / np.maximum(episode_lengths, 1)).mean()),
        "episode_rewards": episode_rewards.tolist(),
        "episode_lengths": episode_lengths.tolist(),
        "wall_s": round(wall, 2),
    }
    if any(r is not None for r in split["blind"]):
        blind = [r for r in split["blind"] if r is not None]
        result["observed_step_rewards"] = split["observed"]
        result["blind_step_rewards"] = split["blind"]
        result["mean_blind_step_reward"] = float(np.mean(blind))
    if args.gif and frames:
        result["gif"] = _write_gif(args.gif, frames, args.gif_every)
    if args.json:
        write_json(args.json, result)
    who = args.model or args.agent
    print(
        f"{who} on {args.env}: {len(episode_rewards)} episodes, mean step reward {result['mean_step_reward']:.4f}, {wall:.1f} s"
    )
    if "mean_blind_step_reward" in result:
        print(f"mean step reward once the person is hidden: {result['mean_blind_step_reward']:.4f}")
    print(f"mean_reward={result['mean_reward']:.4f} std={result['std_reward']:.4f} episodes={len(episode_rewards)}")
    return result


def main(argv: list[str] | None = None) -> dict:
    return evaluate(build_parser().parse_args(argv))


if __name__ == "__main__":
    from agents.common import run_cli

    run_cli(main, "agents.evaluate")

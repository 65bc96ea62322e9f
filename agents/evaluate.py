"""Evaluate a trained model or a scripted agent: mean and std of the episode tracking reward.

::

    python -m agents.evaluate [--env ID] (--model RUN | --agent {retarget,forecast_retarget,random}) \\
        --episodes N [--predictor NAME] [--env-kwargs JSON] [--seed S] [--gif OUT.gif]

``--model`` takes any model path of a run (:func:`agents.run_dir.find_model`): the run
directory (its ``model.zip``; an interrupted run's latest checkpoint, said in a line), its
``model.zip``, ``best_model.zip`` or a checkpoint; every one is scored with the run's settings
and, for a residual policy, its base agent. ``--env`` defaults to the run's env id (its
config.json's ``env_id``); another one is said in a line before the episodes. With ``--model``, the env kwargs default to the run's held-out evaluation settings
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from predictors.cli import HelpFormatter, UsageError

from .algos import ALGOS
from .common import env_kwargs_with_predictor, limit_threads, make_vec_env, parse_json, run_command, write_json
from .residual import wrap_vec_env
from .run_dir import RunConfig, RunModel, check_observation, find_model
from .scripted import AGENTS, make_agent

#: ``--run-kwargs``: which of the run's env kwargs a model is evaluated on
RUN_KWARGS = {"eval": "eval_env_kwargs", "train": "env_kwargs"}


@dataclass(frozen=True)
class EvaluateArgs:
    """``agents.evaluate``'s arguments (the command line's defaults are these)."""

    env: str | None = None
    model: str | None = None
    agent: str | None = None
    episodes: int = 10
    predictor: str | None = None
    predictor_kwargs: str | None = None
    env_kwargs: str | None = None
    seed: int = 0
    gif: str | None = None
    gif_every: int = 2
    json: str | None = None
    algo: str | None = None
    stochastic: bool = False
    threads: int = 1
    run_kwargs: str = "eval"
    data_dir: str | None = None
    trust_model_file: bool = False
    no_progress_bar: bool = False


_D = EvaluateArgs()


def _describe(env_kwargs: dict) -> str:
    shown = {k: v for k, v in env_kwargs.items() if k != "render_mode"}
    return "its default kwargs" if not shown else "kwargs " + json.dumps(shown, default=str)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m agents.evaluate", description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter
    )
    p.add_argument("--env", default=None, help="env id (default with --model: the run's, from its config.json)")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--model", help="a run directory, its model.zip or best_model.zip, or a checkpoint")
    who.add_argument("--agent", choices=tuple(AGENTS), help="a scripted agent")
    p.add_argument("--episodes", type=int, default=_D.episodes, help="episodes to score")
    p.add_argument("--predictor", default=None, help="forecaster name or 'none' (default: the model's / the env's)")
    p.add_argument("--predictor-kwargs", default=None, help="JSON object passed to the forecaster")
    p.add_argument("--env-kwargs", default=None, help="JSON object of gym.make keywords")
    p.add_argument("--seed", type=int, default=_D.seed, help="the env's seed: the same episodes for every agent")
    p.add_argument("--gif", default=None, help="write the first episode's rgb_array frames to this GIF")
    p.add_argument("--gif-every", type=int, default=_D.gif_every, help="keep every k-th frame in the GIF")
    p.add_argument("--json", default=None, help="also write the results to this JSON file")
    p.add_argument("--algo", choices=ALGOS, default=None, help="the model's algorithm (default: the run's)")
    p.add_argument("--stochastic", action="store_true", help="sample the policy's actions")
    p.add_argument("--threads", type=int, default=_D.threads, help="torch threads")
    p.add_argument(
        "--run-kwargs",
        choices=tuple(RUN_KWARGS),
        default=_D.run_kwargs,
        help="--model: evaluate on the run's held-out evaluation settings (eval_env_kwargs of its "
        "config.json) or on its training settings (env_kwargs)",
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
    p.add_argument("--no-progress-bar", action="store_true", help="no progress bar (the episodes) on stderr")
    return p


def _model_space(config: RunConfig, env_id: str):
    """The observation space the model was trained on, from its config.json (never from the
    pickled space in the zip): the recorded shapes, else the training env made again."""
    import gymnasium as gym

    shapes = config.observation_shapes
    if shapes:
        return gym.spaces.Dict({k: gym.spaces.Box(-np.inf, np.inf, tuple(v), np.float32) for k, v in shapes.items()})
    if config.env_kwargs:
        venv = make_vec_env(config.env_id or env_id, 1, None, dict(config.env_kwargs), vec="dummy")
        try:
            return venv.observation_space
        finally:
            venv.close()
    return None


@dataclass(frozen=True)
class Target:
    """What is evaluated where: the env id and kwargs, which of the run's settings they come
    from, the model (None: a scripted agent) and a residual policy's base agent."""

    env_id: str
    env_kwargs: dict[str, Any]
    source: str | None = None
    model: RunModel | None = None
    residual: dict | None = None


def _run_kwargs(found: RunModel, which: str) -> tuple[dict, str | None]:
    """(the run's env kwargs ``--run-kwargs`` names, their key in config.json; None: no config)."""
    config = found.config
    if config is None or found.run is None:
        return {}, None
    key = RUN_KWARGS[which]
    if key == "eval_env_kwargs":
        if config.eval_env_kwargs is not None:
            return dict(config.eval_env_kwargs), key
        print(f"{found.run.config_path} has no eval_env_kwargs: evaluating on its env_kwargs", flush=True)
    return dict(config.env_kwargs), "env_kwargs"


def target(args: EvaluateArgs) -> Target:
    """The env and the model (with its run) ``args`` name; the choices made are printed."""
    found = find_model(args.model) if args.model else None
    if found is not None and found.note:
        print(found.note, flush=True)
    base, source = _run_kwargs(found, args.run_kwargs) if found else ({}, None)
    trained_on = found.config.env_id if found is not None and found.config is not None else None
    env_id = args.env or trained_on
    if env_id is None:
        raise UsageError(
            "--env is needed: "
            + ("the model has no run config.json naming its env" if found else "--agent plays the env it is given")
        )
    if args.env and trained_on and args.env != trained_on:
        print(
            f"note: {found.path if found else ''} was trained on {trained_on}; evaluating it on {args.env}", flush=True
        )
    env_kwargs = {**base, **parse_json(args.env_kwargs, "--env-kwargs")}
    env_kwargs = env_kwargs_with_predictor(
        env_kwargs, args.predictor, parse_json(args.predictor_kwargs, "--predictor-kwargs")
    )
    if args.data_dir and "data_dir" not in env_kwargs:
        env_kwargs["data_dir"] = args.data_dir
    if found is not None:
        origin = f"the run's {source}" if source else "no config.json: the env's defaults"
        extra = " plus --env-kwargs/--predictor" if args.env_kwargs or args.predictor or args.predictor_kwargs else ""
        print(f"evaluating on {origin}{extra}: {_describe(env_kwargs)}", flush=True)
    residual = found.config_or_empty.residual_settings() if found is not None else None
    return Target(env_id, env_kwargs, source, found, residual)


def _agent(args: EvaluateArgs, goal: Target, venv):
    """The model on ``venv`` (checked against its training observation), or the scripted agent."""
    from .model_files import load_policy

    found = goal.model
    if found is None:
        assert args.agent is not None
        return make_agent(args.agent, venv.envs[0], **({"seed": args.seed} if args.agent == "random" else {}))
    config = found.config_or_empty
    trained_on = _model_space(config, goal.env_id)
    if trained_on is not None:
        check_observation(
            trained_on, venv.observation_space, str(found.path), f"{goal.env_id} with {_describe(goal.env_kwargs)}"
        )
    model = load_policy(found.path, config, venv, args.algo, args.trust_model_file, device="cpu")
    # SB3's load seeds the env it is given with the training seed; seeded again here, a
    # model is scored on the same episodes as every other agent evaluated with this --seed.
    venv.seed(args.seed)
    return model


class _EpisodeLog:
    """evaluate_policy's callback: the progress bar, the GIF's frames and the reward split by
    whether the person was seen (BlindMimic's blind part), per episode."""

    def __init__(self, env, bar, gif_every: int | None):
        self.env, self.bar, self.gif_every = env, bar, gif_every
        self.frames: list[np.ndarray] = []
        self.split: dict[str, list] = {"observed": [], "blind": []}
        self.running: dict[bool, list] = {True: [], False: []}

    def __call__(self, locals_, globals_) -> None:
        if self.gif_every and locals_["episode_counts"][0] == 0 and locals_.get("i", 0) == 0:
            if locals_["current_lengths"][0] % self.gif_every == 0:
                self.frames.append(self.env.render())
        info = locals_["infos"][0]
        if "observed" in info:
            self.running[bool(info["observed"])].append(float(locals_["rewards"][0]))
        if locals_.get("done"):
            self.bar.update(1)
            for seen, name in ((True, "observed"), (False, "blind")):
                self.split[name].append(float(np.mean(self.running[seen])) if self.running[seen] else None)
                self.running[seen].clear()


def _play(args: EvaluateArgs, goal: Target, agent, venv) -> tuple[np.ndarray, np.ndarray, _EpisodeLog, float]:
    from stable_baselines3.common.evaluation import evaluate_policy
    from tqdm import tqdm

    bar = tqdm(
        total=args.episodes,
        unit="episode",
        desc="evaluating",
        disable=args.no_progress_bar,
        dynamic_ncols=True,
        mininterval=1.0 if sys.stderr.isatty() else 30.0,
    )
    log = _EpisodeLog(venv.envs[0], bar, max(args.gif_every, 1) if args.gif else None)
    start = time.time()
    try:
        rewards, lengths = evaluate_policy(
            agent,
            venv,
            n_eval_episodes=args.episodes,
            deterministic=not args.stochastic,
            return_episode_rewards=True,
            callback=log,
            warn=False,
        )
    finally:
        bar.close()
    return np.asarray(rewards, dtype=np.float64), np.asarray(lengths), log, time.time() - start


def _write_gif(path: str, frames: list, every: int) -> str:
    import imageio.v2 as imageio

    from hri_envs.motion import FPS

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, [np.asarray(f)[..., :3] for f in frames], duration=1000.0 * max(every, 1) / FPS, loop=0)
    print(f"wrote {path} ({len(frames)} frames of the first episode)")
    return path


def evaluate(args: EvaluateArgs | argparse.Namespace) -> dict:
    """Score the model or agent ``args`` name (see the module docstring); returns the results."""
    if isinstance(args, argparse.Namespace):
        args = EvaluateArgs(**vars(args))
    if args.episodes < 1:
        raise UsageError(f"--episodes must be >= 1, got {args.episodes}")
    limit_threads(args.threads)
    goal = target(args)
    env_kwargs = {**goal.env_kwargs, **({"render_mode": "rgb_array"} if args.gif else {})}
    venv = make_vec_env(goal.env_id, 1, args.seed, env_kwargs, vec="dummy")
    try:
        if goal.residual:
            venv = wrap_vec_env(venv, goal.residual)
            print(
                f"residual policy over {goal.residual['agent']} (scale {goal.residual['scale']}"
                f"{', base action observed' if goal.residual['base_in_obs'] else ''}), from the run's config.json",
                flush=True,
            )
        rewards, lengths, log, wall = _play(args, goal, _agent(args, goal, venv), venv)
    finally:
        venv.close()
    result = _result(args, goal, rewards, lengths, log, wall)
    _report(args, goal, result)
    return result


def _result(args: EvaluateArgs, goal: Target, rewards, lengths, log: _EpisodeLog, wall: float) -> dict:
    result = {
        "env_id": goal.env_id,
        "model": str(goal.model.path) if goal.model else None,
        "agent": args.agent,
        "episodes": int(len(rewards)),
        "seed": args.seed,
        # which of the run's settings the model was scored on (None: a scripted agent)
        "env_kwargs_source": goal.source,
        # the base agent a residual model's corrections were added to (None: a plain policy)
        "residual": goal.residual,
        "env_kwargs": {k: v for k, v in goal.env_kwargs.items() if k != "render_mode"},
        "mean_reward": float(rewards.mean()),
        "std_reward": float(rewards.std()),
        "mean_step_reward": float((rewards / np.maximum(lengths, 1)).mean()),
        "episode_rewards": rewards.tolist(),
        "episode_lengths": lengths.tolist(),
        "wall_s": round(wall, 2),
    }
    if any(r is not None for r in log.split["blind"]):
        blind = [r for r in log.split["blind"] if r is not None]
        result["observed_step_rewards"] = log.split["observed"]
        result["blind_step_rewards"] = log.split["blind"]
        result["mean_blind_step_reward"] = float(np.mean(blind))
    if args.gif and log.frames:
        result["gif"] = _write_gif(args.gif, log.frames, args.gif_every)
    return result


def _report(args: EvaluateArgs, goal: Target, result: dict) -> None:
    if args.json:
        write_json(args.json, result)
    who = args.model or args.agent
    n = result["episodes"]
    print(
        f"{who} on {goal.env_id}: {n} episodes, mean step reward {result['mean_step_reward']:.4f}, {result['wall_s']:.1f} s"
    )
    if "mean_blind_step_reward" in result:
        print(f"mean step reward once the person is hidden: {result['mean_blind_step_reward']:.4f}")
    print(f"mean_reward={result['mean_reward']:.4f} std={result['std_reward']:.4f} episodes={n}")


def parse_args(argv: list[str] | None = None) -> EvaluateArgs:
    return EvaluateArgs(**vars(build_parser().parse_args(argv)))


def main(argv: list[str] | None = None) -> dict:
    return evaluate(parse_args(argv))


if __name__ == "__main__":
    run_command(main, "agents.evaluate")

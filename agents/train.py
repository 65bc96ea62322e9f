"""Train an SB3 policy (PPO or SAC, ``MultiInputPolicy`` + :class:`agents.features.HRIFeaturesExtractor`).

::

    python -m agents.train --env ID --algo {ppo,sac} --timesteps N --out DIR [--predictor NAME|none] \\
        [--predictor-kwargs JSON] [--env-kwargs JSON] [--n-envs K] [--seed S]

Further options: ``--eval-env-kwargs JSON`` (merged over the env kwargs for the evaluation
env, e.g. ``{"subjects": [11]}``), ``--eval-freq``/``--eval-episodes``, ``--checkpoint-freq``,
``--encoder {conv,gru}``, ``--policy-kwargs JSON``, ``--algo-kwargs JSON`` (override the
defaults below), ``--vec {subproc,dummy}``, ``--no-progress-bar``.

Writes into DIR: ``model.zip`` (the final model), ``config.json`` (the exact configuration:
arguments, resolved env/policy/algorithm kwargs, versions, wall time, steps/s),
``best_model.zip`` and ``eval/evaluations.npz`` (the evaluation callback: every
``--eval-freq`` env steps, ``--eval-episodes`` episodes on the evaluation env, reseeded to the
same episodes every time, deterministic actions), ``checkpoints/``, and TensorBoard logs in
``tb/``. Env ``i`` of the ``--n-envs`` training envs is seeded ``seed + i``; the evaluation
env ``seed + 1000``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

from .common import env_kwargs_with_predictor, jsonable, limit_threads, make_vec_env, parse_json, write_json

ALGOS = ("ppo", "sac")
EVAL_SEED_OFFSET = 1000

#: Default hyper-parameters (``--algo-kwargs`` overrides any of them). Tracking is nearly
#: myopic (the reward scores the pose reached 40 ms after each action), hence gamma 0.95.
DEFAULT_ALGO_KWARGS = {
    "ppo": dict(n_steps=512, batch_size=256, n_epochs=10, learning_rate=3e-4, gamma=0.95, gae_lambda=0.9,
                clip_range=0.2, ent_coef=0.0),
    "sac": dict(buffer_size=100_000, learning_starts=1_000, batch_size=256, learning_rate=3e-4, gamma=0.95,
                train_freq=1, gradient_steps=1),
}
DEFAULT_POLICY_KWARGS = {
    "ppo": dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0),
    "sac": dict(net_arch=[128, 128]),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", required=True, help="env id, e.g. hri_envs/PepperAnticipate-v0")
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--timesteps", type=int, required=True, help="total env steps (all envs together)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--predictor", default=None, help="forecaster name, or 'none' for no forecast (default: the env's)")
    p.add_argument("--predictor-kwargs", default=None, help="JSON object passed to the forecaster")
    p.add_argument("--env-kwargs", default=None, help="JSON object of gym.make keywords")
    p.add_argument("--eval-env-kwargs", default=None, help="JSON merged over --env-kwargs for the evaluation env")
    p.add_argument("--n-envs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--vec", choices=("subproc", "dummy"), default="subproc")
    p.add_argument("--eval-freq", type=int, default=10_000, help="env steps between evaluations (0: none)")
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--checkpoint-freq", type=int, default=50_000, help="env steps between checkpoints (0: none)")
    p.add_argument("--encoder", choices=("conv", "gru"), default="conv")
    p.add_argument("--policy-kwargs", default=None, help="JSON merged over the default policy kwargs")
    p.add_argument("--algo-kwargs", default=None, help="JSON merged over the default algorithm kwargs")
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=1, help="torch threads in the learner process")
    p.add_argument("--no-progress-bar", action="store_true")
    p.add_argument("--verbose", type=int, default=0)
    return p


def _progress_callback(total: int):
    """SB3's progress bar (needs ``tqdm`` and ``rich``), else a plain tqdm bar."""
    try:
        import rich  # noqa: F401
        import tqdm  # noqa: F401

        return None, True
    except ImportError:
        pass
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    class TqdmProgress(BaseCallback):
        def _on_training_start(self):
            self.bar = tqdm(total=total, unit="step", dynamic_ncols=True)

        def _on_step(self):
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self):
            self.bar.close()

    return TqdmProgress(), False


def _eval_callback(eval_env, out: Path, eval_freq: int, n_envs: int, episodes: int, eval_seed: int):
    import warnings

    from stable_baselines3.common.callbacks import EvalCallback

    warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")

    class SameEpisodesEvalCallback(EvalCallback):
        """EvalCallback on the same episodes every time (the eval env is reseeded)."""

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.seed(eval_seed)
            return super()._on_step()

    return SameEpisodesEvalCallback(eval_env, n_eval_episodes=episodes, eval_freq=max(eval_freq // n_envs, 1),
                                    log_path=str(out / "eval"), best_model_save_path=str(out), deterministic=True,
                                    verbose=0)


def _versions() -> dict:
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    import hri_envs

    return {"python": platform.python_version(), "hri_envs": hri_envs.__version__, "gymnasium": gymnasium.__version__,
            "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__, "numpy": numpy.__version__}


def train(args: argparse.Namespace) -> Path:
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    from .features import HRIFeaturesExtractor

    if args.timesteps < 1:
        raise SystemExit("--timesteps must be >= 1")
    if args.n_envs < 1:
        raise SystemExit("--n-envs must be >= 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    limit_threads(args.threads)

    env_kwargs = env_kwargs_with_predictor(parse_json(args.env_kwargs, "--env-kwargs"), args.predictor,
                                           parse_json(args.predictor_kwargs, "--predictor-kwargs"))
    eval_env_kwargs = {**env_kwargs, **parse_json(args.eval_env_kwargs, "--eval-env-kwargs")}
    algo_kwargs = {**DEFAULT_ALGO_KWARGS[args.algo], **parse_json(args.algo_kwargs, "--algo-kwargs")}
    policy_kwargs = {**DEFAULT_POLICY_KWARGS[args.algo], **parse_json(args.policy_kwargs, "--policy-kwargs")}
    policy_kwargs.setdefault("features_extractor_class", HRIFeaturesExtractor)
    policy_kwargs.setdefault("features_extractor_kwargs", {})
    policy_kwargs["features_extractor_kwargs"] = {"encoder": args.encoder, **policy_kwargs["features_extractor_kwargs"]}

    config = {"command": " ".join([sys.executable, "-m", "agents.train", *sys.argv[1:]]) if sys.argv else None,
              "args": vars(args), "env_id": args.env, "algo": args.algo, "env_kwargs": env_kwargs,
              "eval_env_kwargs": eval_env_kwargs, "algo_kwargs": algo_kwargs, "policy_kwargs": policy_kwargs,
              "seeds": {"train_envs": [args.seed + i for i in range(args.n_envs)],
                        "eval_env": args.seed + EVAL_SEED_OFFSET, "algo": args.seed},
              "versions": _versions(), "status": "running"}
    write_json(out / "config.json", config)

    venv = make_vec_env(args.env, args.n_envs, args.seed, env_kwargs, vec=args.vec)
    eval_env = None
    try:
        callbacks = []
        if args.eval_freq > 0:
            eval_env = make_vec_env(args.env, 1, args.seed + EVAL_SEED_OFFSET, eval_env_kwargs, vec="dummy")
            callbacks.append(_eval_callback(eval_env, out, args.eval_freq, args.n_envs, args.eval_episodes,
                                            args.seed + EVAL_SEED_OFFSET))
        if args.checkpoint_freq > 0:
            callbacks.append(CheckpointCallback(save_freq=max(args.checkpoint_freq // args.n_envs, 1),
                                                save_path=str(out / "checkpoints"), name_prefix="model"))
        progress = False
        if not args.no_progress_bar:
            cb, progress = _progress_callback(args.timesteps)
            if cb is not None:
                callbacks.append(cb)
        cls = {"ppo": PPO, "sac": SAC}[args.algo]
        model = cls("MultiInputPolicy", venv, policy_kwargs=policy_kwargs, tensorboard_log=str(out / "tb"),
                    seed=args.seed, device=args.device, verbose=args.verbose, **algo_kwargs)
        start = time.time()
        model.learn(total_timesteps=args.timesteps, callback=CallbackList(callbacks), progress_bar=progress,
                    tb_log_name=args.algo)
        wall = time.time() - start
        model.save(out / "model.zip")
    finally:
        venv.close()
        if eval_env is not None:
            eval_env.close()
    config.update({"status": "done", "timesteps_done": int(model.num_timesteps), "wall_s": round(wall, 1),
                   "steps_per_s": round(model.num_timesteps / max(wall, 1e-9), 1)})
    write_json(out / "config.json", config)
    print(f"saved {out / 'model.zip'} after {model.num_timesteps} steps in {wall:.0f} s "
          f"({model.num_timesteps / max(wall, 1e-9):.0f} steps/s)")
    return out / "model.zip"


def main(argv: list[str] | None = None) -> Path:
    args = build_parser().parse_args(argv)
    return train(args)


if __name__ == "__main__":
    from agents.common import run_cli

    run_cli(main, "agents.train")

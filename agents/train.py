"""Train an SB3 policy (PPO or SAC, ``MultiInputPolicy`` + :class:`agents.features.HRIFeaturesExtractor`).

::

    python -m agents.train --env ID --algo {ppo,sac} --timesteps N --out DIR [--predictor NAME|none] \\
        [--predictor-kwargs JSON] [--env-kwargs JSON] [--n-envs K] [--seed S]

Further options: ``--eval-env-kwargs JSON`` (merged over the env kwargs for the evaluation
env, e.g. ``{"subjects": [11]}``), ``--eval-freq``/``--eval-episodes``, ``--checkpoint-freq``,
``--encoder {conv,gru}``, ``--policy-kwargs JSON``, ``--algo-kwargs JSON`` (override the
defaults below), ``--vec {native,subproc,dummy}`` (default ``native``: the ``--n-envs`` (32)
episodes in one native vector env, :mod:`agents.vec_env`), ``--robot-model {kinematic,pybullet}``
(the training envs' motors; default kinematic with ``--vec native``; the evaluation env always
uses PyBullet's), ``--no-progress-bar``.

Residual policies: ``--residual AGENT`` (``retarget`` or ``forecast_retarget``) trains the
policy on a correction to that scripted agent's action (:mod:`agents.residual`): the env gets
``clip(base + scale * clip(correction, -1, 1), -1, 1)`` with ``--residual-scale`` (default 0.5),
and the last layer of the policy's mean starts at zero, so the untrained deterministic policy
scores exactly what the script scores. ``--residual-base-obs`` also shows the policy the base
action (``obs["base_action"]``). config.json records it under ``"residual"``; the evaluation
callback, ``--resume`` and ``agents.evaluate --model`` apply the same base agent from there.

Writes into DIR: ``model.zip`` (the final model), ``config.json`` (the exact configuration:
arguments, resolved env/policy/algorithm kwargs, versions, wall time, steps/s),
``best_model.zip`` and ``eval/evaluations.npz`` (the evaluation callback: every
``--eval-freq`` env steps, ``--eval-episodes`` episodes on the evaluation env, reseeded to the
same episodes every time, deterministic actions), ``checkpoints/``, and TensorBoard logs in
``tb/``. Env ``i`` of the ``--n-envs`` training envs is seeded ``seed + i``; the evaluation
env ``seed + 1000``.

Faults: Ctrl-C or SIGTERM saves ``checkpoints/model_<steps>_steps.zip`` (and SAC's replay
buffer) and sets the config's status to ``"interrupted"``; a ``--workers`` process that dies
ends the run with one line naming it, a checkpoint of the learner and the status ``"failed"``.
``--resume`` continues the run in DIR from its latest whole checkpoint (a truncated one is
skipped) with the arguments saved in its config.json (``--timesteps`` may raise the total),
keeping the evaluation history and the best model's score; the model files are read without
unpickling (:mod:`agents.model_files`; ``--trust-model-file`` to allow it). Every model,
checkpoint and ``evaluations.npz`` is written to a temporary file and renamed. config.json is
written once the envs and the model are made, so a run that fails at its start leaves nothing
that blocks its corrected retry. A directory that already holds a run is refused unless
``--resume`` or ``--overwrite`` is given.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path
from typing import Any

from .callbacks import (
    AtomicCheckpointCallback,
    StopOnSignal,
    eval_callback,
    progress_callback,
    restore_evaluations,
)
from .common import VEC_KINDS, env_kwargs_with_predictor, limit_threads, make_vec_env, parse_json, write_json
from .model_files import CorruptModelError, remove_stale_temporaries, save_model, save_replay_buffer
from .residual import DEFAULT_SCALE, RESIDUAL_AGENTS, RULE, check_residual_agent, check_scale, wrap_vec_env
from .vec_env import WorkerDiedError

ALGOS = ("ppo", "sac")
EVAL_SEED_OFFSET = 1000

#: Default hyper-parameters (``--algo-kwargs`` overrides any of them), tuned on PepperMimic-v0
#: with 32 native vector envs (the README's "PPO that learns the task"). Tracking is nearly
#: myopic (the reward scores the pose reached 40 ms after each action): gamma 0.8 gives lower-
#: variance advantages than 0.95 and learned faster; 64 steps x 32 envs per rollout.
DEFAULT_ALGO_KWARGS: dict[str, dict[str, Any]] = {
    "ppo": dict(
        n_steps=64,
        batch_size=512,
        n_epochs=5,
        learning_rate=3e-4,
        gamma=0.8,
        gae_lambda=0.9,
        clip_range=0.2,
        ent_coef=0.0,
    ),
    "sac": dict(
        buffer_size=100_000,
        learning_starts=1_000,
        batch_size=256,
        learning_rate=3e-4,
        gamma=0.95,
        train_freq=1,
        gradient_steps=1,
    ),
}
#: PPO's defaults for a residual policy (``--residual``), over the ones above. The script it
#: corrects is near a local optimum, so the gain is a small signal in noisy returns: with the
#: settings above the correction drifted about zero; a shorter discount, a 4x larger rollout
#: and batch, a third of the step size and twice the epochs measured ahead of the script on
#: PepperAnticipate-v0 (the README's "Policies that start from the script").
RESIDUAL_PPO_KWARGS: dict[str, Any] = dict(gamma=0.5, learning_rate=1e-4, n_steps=128, batch_size=1024, n_epochs=10)


def default_algo_kwargs(algo: str, residual: bool = False) -> dict[str, Any]:
    """``agents.train``'s hyper-parameters for ``algo`` before ``--algo-kwargs``."""
    kwargs = dict(DEFAULT_ALGO_KWARGS[algo])
    if residual and algo == "ppo":
        kwargs.update(RESIDUAL_PPO_KWARGS)
    return kwargs


DEFAULT_POLICY_KWARGS: dict[str, dict[str, Any]] = {
    "ppo": dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.5),
    "sac": dict(net_arch=[128, 128]),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m agents.train",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--env", required=True, help="env id, e.g. hri_envs/PepperAnticipate-v0")
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--timesteps", type=int, required=True, help="total env steps (all envs together)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--predictor", default=None, help="forecaster name, or 'none' for no forecast (default: the env's)")
    p.add_argument("--predictor-kwargs", default=None, help="JSON object passed to the forecaster")
    p.add_argument("--env-kwargs", default=None, help="JSON object of gym.make keywords")
    p.add_argument("--eval-env-kwargs", default=None, help="JSON merged over --env-kwargs for the evaluation env")
    p.add_argument("--n-envs", type=int, default=32)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="--vec native: processes the --n-envs episodes are split over (each a native vector env)",
    )
    p.add_argument(
        "--robot-model",
        choices=("kinematic", "pybullet"),
        default=None,
        help="motor model of the training envs (default: kinematic with --vec native, else the "
        "env's); the evaluation env always uses PyBullet's, the reference",
    )
    p.add_argument(
        "--vec",
        choices=VEC_KINDS,
        default="native",
        help="subproc: one process per env; dummy: in turn in this process; native: the envs' "
        "own vector env (one batched forecaster call per step)",
    )
    p.add_argument(
        "--residual",
        default=None,
        metavar="AGENT",
        help=f"learn a correction to this scripted agent's action ({', '.join(RESIDUAL_AGENTS)}); "
        "the untrained policy plays the agent exactly",
    )
    p.add_argument(
        "--residual-scale",
        type=float,
        default=DEFAULT_SCALE,
        metavar="S",
        help=f"--residual: the env gets {RULE} (default %(default)s)",
    )
    p.add_argument(
        "--residual-base-obs",
        action="store_true",
        help="--residual: add the base action to the observation as 'base_action'",
    )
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
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its latest checkpoint")
    p.add_argument("--overwrite", action="store_true", help="replace a run already in --out")
    p.add_argument(
        "--data-dir",
        default=None,
        help="Human3.6M root for motion='h36m' (the env keyword data_dir; default: $HRI_H36M_DIR)",
    )
    p.add_argument(
        "--trust-model-file",
        action="store_true",
        help="--resume: let Stable-Baselines3 unpickle the checkpoint's entries that cannot be replaced "
        "(unpickling can run code: only for files you made yourself)",
    )
    return p


#: What a run writes into its directory (``--overwrite`` removes exactly these).
RUN_FILES = ("config.json", "model.zip", "best_model.zip", "eval", "checkpoints", "tb")


def checkpoints(out: Path) -> list[tuple[Path, int]]:
    """(path, steps) of every ``checkpoints/model_<steps>_steps.zip`` in ``out``, newest first."""
    import re

    found = []
    for path in (out / "checkpoints").glob("model_*_steps.zip"):
        m = re.fullmatch(r"model_(\d+)_steps\.zip", path.name)
        if m:
            found.append((int(m.group(1)), path))
    return [(path, steps) for steps, path in sorted(found, reverse=True)]


def latest_checkpoint(out: Path) -> tuple[Path, int] | None:
    """(path, steps) of the newest ``checkpoints/model_<steps>_steps.zip`` in ``out``."""
    found = checkpoints(out)
    return found[0] if found else None


def _prepare_directory(args: argparse.Namespace) -> tuple[argparse.Namespace, list[str]]:
    """Refuse a used directory, or reload the run's arguments (--resume); returns the arguments
    and the run files that ``--overwrite`` replaces (removed only once the new envs are made)."""
    from .run_config import read_config

    out = Path(args.out)
    config = read_config(out) if out.is_dir() else {}
    used = [n for n in RUN_FILES if (out / n).exists()]
    if args.resume and args.overwrite:
        raise ValueError("--resume and --overwrite exclude each other")
    if args.resume:
        if not config:
            raise ValueError(f"--resume: {out} holds no config.json of a run to continue")
        if latest_checkpoint(out) is None:
            raise ValueError(f"--resume: {out / 'checkpoints'} holds no model_<steps>_steps.zip to continue from")
        saved = dict(config.get("args") or {})
        keep = {
            "timesteps": max(int(args.timesteps), int(saved.get("timesteps", 0))),
            "resume": True,
            "overwrite": False,
            "no_progress_bar": args.no_progress_bar,
            "trust_model_file": args.trust_model_file,
            "out": args.out,
            # the model was trained on this base agent (or none): never the new command's
            "residual": saved.get("residual"),
            "residual_scale": saved.get("residual_scale", DEFAULT_SCALE),
            "residual_base_obs": saved.get("residual_base_obs", False),
        }
        merged = {**vars(args), **saved, **keep}
        return argparse.Namespace(**merged), []
    if used and not args.overwrite:
        raise ValueError(
            f"{out} already holds a run ({', '.join(used)}; status {config.get('status', 'unknown')!r}): "
            f"pass --resume to continue it, --overwrite to replace it, or choose another --out"
        )
    return args, used


def _remove(out: Path, names: list[str]) -> None:
    import shutil

    for name in names:
        path = out / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()


def _versions() -> dict:
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    import hri_envs

    return {
        "python": platform.python_version(),
        "hri_envs": hri_envs.__version__,
        "gymnasium": gymnasium.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": numpy.__version__,
    }


def residual_settings(args: argparse.Namespace) -> dict | None:
    """The run's residual settings from its arguments (None: a plain policy); a resumed run
    written before the flag existed has none."""
    name = getattr(args, "residual", None)
    if not name:
        return None
    return {
        "agent": check_residual_agent(name),
        "scale": check_scale(getattr(args, "residual_scale", DEFAULT_SCALE)),
        "base_in_obs": bool(getattr(args, "residual_base_obs", False)),
        "rule": RULE,
    }


def _run_config(args: argparse.Namespace, out: Path) -> tuple[dict, dict, dict, dict, dict]:
    """(config, env kwargs, eval env kwargs, algorithm kwargs, policy kwargs); the caller writes
    the config once the envs and the model are made."""
    from .features import HRIFeaturesExtractor

    env_kwargs = env_kwargs_with_predictor(
        parse_json(args.env_kwargs, "--env-kwargs"),
        args.predictor,
        parse_json(args.predictor_kwargs, "--predictor-kwargs"),
    )
    if getattr(args, "data_dir", None) and "data_dir" not in env_kwargs:
        env_kwargs["data_dir"] = args.data_dir
    robot_model = getattr(args, "robot_model", None) or ("kinematic" if args.vec == "native" else None)
    if robot_model is not None and "robot_model" not in env_kwargs:
        env_kwargs["robot_model"] = robot_model
    # the evaluation env is the reference: PyBullet's motors, whatever the training envs use
    eval_env_kwargs = {**env_kwargs, "robot_model": "pybullet", **parse_json(args.eval_env_kwargs, "--eval-env-kwargs")}
    algo_kwargs = {
        **default_algo_kwargs(args.algo, bool(args.residual)),
        **parse_json(args.algo_kwargs, "--algo-kwargs"),
    }
    policy_kwargs = {**DEFAULT_POLICY_KWARGS[args.algo], **parse_json(args.policy_kwargs, "--policy-kwargs")}
    policy_kwargs.setdefault("features_extractor_class", HRIFeaturesExtractor)
    policy_kwargs.setdefault("features_extractor_kwargs", {})
    policy_kwargs["features_extractor_kwargs"] = {"encoder": args.encoder, **policy_kwargs["features_extractor_kwargs"]}
    command = " ".join([sys.executable, "-m", "agents.train", *sys.argv[1:]]) if sys.argv else None
    config = {
        "command": command,
        "args": vars(args),
        "env_id": args.env,
        "algo": args.algo,
        "env_kwargs": env_kwargs,
        "eval_env_kwargs": eval_env_kwargs,
        "algo_kwargs": algo_kwargs,
        "policy_kwargs": policy_kwargs,
        "residual": residual_settings(args),
        "seeds": {
            "train_envs": [args.seed + i for i in range(args.n_envs)],
            "eval_env": args.seed + EVAL_SEED_OFFSET,
            "algo": args.seed,
        },
        "versions": _versions(),
        "status": "running",
    }
    if args.resume:
        from .run_config import read_config

        previous = read_config(out)
        config["command"] = previous.get("command", config["command"])
        config["resumed"] = list(previous.get("resumed", [])) + [command or "resume"]
        # the settings the run was made with, even where agents.train's defaults changed since
        algo_kwargs = dict(previous.get("algo_kwargs") or algo_kwargs)
        config["algo_kwargs"] = algo_kwargs
    return config, env_kwargs, eval_env_kwargs, algo_kwargs, policy_kwargs


def _callbacks(args: argparse.Namespace, out: Path, eval_env) -> tuple[list, bool]:
    """(the evaluation, checkpoint and progress callbacks, whether SB3 draws its own bar)."""
    callbacks = []
    if eval_env is not None:
        callbacks.append(
            eval_callback(eval_env, out, args.eval_freq, args.n_envs, args.eval_episodes, args.seed + EVAL_SEED_OFFSET)
        )
    if args.checkpoint_freq > 0:
        callbacks.append(
            AtomicCheckpointCallback(
                save_freq=max(args.checkpoint_freq // args.n_envs, 1),
                save_path=out / "checkpoints",
                save_replay_buffer=args.algo == "sac",
            )
        )
    progress = False
    if not args.no_progress_bar:
        cb, progress = progress_callback(args.timesteps)
        if cb is not None:
            callbacks.append(cb)
    return callbacks, progress


def _model(args: argparse.Namespace, out: Path, venv, callbacks: list, algo_kwargs: dict, policy_kwargs: dict):
    """A new model, or the run's latest checkpoint (``--resume``, with its evaluations and buffer)."""
    from stable_baselines3 import PPO, SAC

    cls = {"ppo": PPO, "sac": SAC}[args.algo]
    if not args.resume:
        model = cls(
            "MultiInputPolicy",
            venv,
            policy_kwargs=policy_kwargs,
            tensorboard_log=str(out / "tb"),
            seed=args.seed,
            device=args.device,
            verbose=args.verbose,
            **algo_kwargs,
        )
        if residual_settings(args):
            from .residual import zero_initial_correction

            zero_initial_correction(model)  # a deterministic correction of exactly 0: the script's score
        return model
    from .model_files import load_model, load_replay_buffer
    from .run_config import read_config

    config = read_config(out)
    model = None
    for ckpt, steps in checkpoints(out):
        try:
            model = load_model(
                cls,
                ckpt,
                venv,
                config,
                trust=args.trust_model_file,
                device=args.device,
                tensorboard_log=str(out / "tb"),
            )
        except CorruptModelError as exc:  # a kill while it was written by an older version: try the previous one
            print(f"skipping {ckpt}: {exc}", file=sys.stderr, flush=True)
            continue
        buffer = ckpt.with_name(f"model_replay_buffer_{steps}_steps.npz")
        break
    if model is None:
        raise ValueError(f"--resume: no whole checkpoint in {out / 'checkpoints'} to continue from")
    if args.algo == "sac" and buffer.is_file():
        load_replay_buffer(model, buffer)
    if args.eval_freq > 0:
        restore_evaluations(callbacks[0], out)
    print(f"resumed {ckpt} at {model.num_timesteps} steps", flush=True)
    return model


def _check_args(args: argparse.Namespace) -> None:
    """Flag errors as ValueErrors, so the command line prints them as ``agents.train: error:``
    lines with exit code 2."""
    if args.timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {args.timesteps}")
    if args.n_envs < 1:
        raise ValueError(f"--n-envs must be >= 1, got {args.n_envs}")
    workers = getattr(args, "workers", 1)
    if not 1 <= workers <= args.n_envs or (workers > 1 and args.vec != "native"):
        raise ValueError(f"--workers must be in [1, --n-envs={args.n_envs}] and needs --vec native, got {workers}")
    residual_settings(args)  # an unknown --residual agent or a bad --residual-scale


def _save_checkpoint(model, out: Path, algo: str) -> Path:
    ckpt = out / "checkpoints" / f"model_{model.num_timesteps}_steps.zip"
    save_model(model, ckpt)
    if algo == "sac":
        save_replay_buffer(model, ckpt.with_name(f"model_replay_buffer_{model.num_timesteps}_steps.npz"))
    return ckpt


def train(args: argparse.Namespace) -> Path:
    from stable_baselines3.common.callbacks import CallbackList

    _check_args(args)
    args, replaced = _prepare_directory(args)
    out = Path(args.out)
    limit_threads(args.threads)
    config, env_kwargs, eval_env_kwargs, algo_kwargs, policy_kwargs = _run_config(args, out)

    venv = make_vec_env(args.env, args.n_envs, args.seed, env_kwargs, vec=args.vec, workers=getattr(args, "workers", 1))
    eval_env = None
    failure = None
    try:
        # on top of every kind of VecEnv: the base actions of all envs in one batched call
        venv = wrap_vec_env(venv, config["residual"])
        if args.eval_freq > 0:
            eval_env = make_vec_env(args.env, 1, args.seed + EVAL_SEED_OFFSET, eval_env_kwargs, vec="dummy")
            eval_env = wrap_vec_env(eval_env, config["residual"])
        _remove(out, replaced)
        out.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(out, out / "eval", out / "checkpoints")
        callbacks, progress = _callbacks(args, out, eval_env)
        model = _model(args, out, venv, callbacks, algo_kwargs, policy_kwargs)
        # the run exists from here on: a bad flag, keyword or checkpoint above leaves no config.json
        # (a fresh run) or the previous one untouched (a resume)
        config["observation_shapes"] = {k: list(v.shape) for k, v in venv.observation_space.spaces.items()}
        write_json(out / "config.json", config)
        steps_at_start = int(model.num_timesteps)
        start = time.time()
        interrupted = False
        stop = StopOnSignal()
        try:
            with stop:
                model.learn(
                    total_timesteps=max(args.timesteps - model.num_timesteps, 0),
                    callback=CallbackList([stop.callback(), *callbacks]),
                    progress_bar=progress,
                    tb_log_name=args.algo,
                    reset_num_timesteps=not args.resume,
                )
            interrupted = stop.signum is not None
        except KeyboardInterrupt:  # a signal before the handlers were in place
            interrupted = True
        except WorkerDiedError as exc:
            failure = str(exc)
        except Exception as exc:  # a fault in the learner: the run is not "running" any more
            config.update(status="failed", error=f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}")
            write_json(out / "config.json", config)
            raise
        wall = time.time() - start
        if interrupted or failure:
            ckpt = _save_checkpoint(model, out, args.algo)
        else:
            save_model(model, out / "model.zip")
    finally:
        venv.close()
        if eval_env is not None:
            eval_env.close()
    steps_here = int(model.num_timesteps) - steps_at_start
    config.update(
        {
            "status": "failed" if failure else "interrupted" if interrupted else "done",
            "timesteps_done": int(model.num_timesteps),
            "timesteps_this_process": steps_here,
            "wall_s": round(wall, 1),
            # only the steps this process stepped: a resumed run's earlier steps took no time here
            "steps_per_s": round(steps_here / max(wall, 1e-9), 1),
        }
    )
    if failure:
        config["error"] = failure
    write_json(out / "config.json", config)
    if failure:
        raise SystemExit(
            f"agents.train: error: {failure}; saved {ckpt} at {model.num_timesteps} steps; continue with "
            f"python -m agents.train --out {out} --timesteps {args.timesteps} --env {args.env} --resume"
        )
    if interrupted:
        print(
            f"interrupted at {model.num_timesteps} steps: saved {ckpt}; continue with "
            f"python -m agents.train --out {out} --timesteps {args.timesteps} --env {args.env} --resume",
            flush=True,
        )
        raise SystemExit(130)
    print(
        f"saved {out / 'model.zip'} after {model.num_timesteps} steps in {wall:.0f} s "
        f"({steps_here / max(wall, 1e-9):.0f} steps/s over the {steps_here} steps of this process)"
    )
    return out / "model.zip"


def main(argv: list[str] | None = None) -> Path:
    args = build_parser().parse_args(argv)
    return train(args)


if __name__ == "__main__":
    from agents.common import run_cli

    run_cli(main, "agents.train")

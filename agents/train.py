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
uses PyBullet's), ``--reward-scale S`` (the training envs' rewards times S for the learner,
:class:`agents.vec_env.VecScaleReward`: with a long discount, ``1 - gamma`` keeps the value
targets near the per-step reward; the logged and evaluated returns stay the env's),
``--no-progress-bar``.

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
``--resume`` continues the run in DIR from its most trained whole model file (the newest
checkpoint, or a finished run's ``model.zip``; a truncated one is skipped) with the arguments
saved in its config.json, keeping the evaluation history and the best model's score;
``--timesteps`` may raise the total, or lower it to no fewer steps than are done (said in a
line); a run already at its total is left as it is. The model files are read without
unpickling (:mod:`agents.model_files`; ``--trust-model-file`` to allow it). Every model,
checkpoint and ``evaluations.npz`` is written to a temporary file and renamed, so a full disk
is one line (exit code 1) with every earlier file whole. config.json is written once the envs
and the model are made, and a directory holding no model or checkpoint (a run that failed at
its start) is no obstacle, so the corrected retry runs. A directory that holds a run is
refused unless ``--resume`` or ``--overwrite`` is given; one that another ``agents.train`` is
writing is refused (:meth:`agents.run_dir.RunDir.lock`). Human3.6M recordings the run will
read are all parsed before it starts (a bad one is named, with its line).

The run directory's files are :mod:`agents.run_dir`'s; the default hyper-parameters
:mod:`agents.algos`' (a PPO batch that ``--algo-kwargs`` does not give is a quarter of the
rollout, ``n_steps * --n-envs``).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from predictors.cli import HelpFormatter, Interrupted, RunError, StopOnSignal, UsageError

from .algos import (  # noqa: F401  (the defaults re-exported: the command's documented settings)
    ALGOS,
    DEFAULT_ALGO_KWARGS,
    DEFAULT_POLICY_KWARGS,
    RESIDUAL_PPO_KWARGS,
    algo_class,
    algo_kwargs_for,
    default_algo_kwargs,
)
from .common import VEC_KINDS, env_kwargs_with_predictor, limit_threads, make_vec_env, parse_json, run_command
from .residual import RESIDUAL_AGENTS, RULE, check_residual_agent, check_scale, wrap_vec_env
from .run_dir import RunConfig, RunDir, TrainArgs, env_settings

EVAL_SEED_OFFSET = 1000
_D = TrainArgs()  # the defaults


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m agents.train", description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter
    )
    _add_run_options(p)
    _add_env_options(p)
    _add_learning_options(p)
    return p


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", default=None, help="env id, e.g. hri_envs/PepperAnticipate-v0 (--resume: the run's)")
    p.add_argument("--algo", choices=ALGOS, default=_D.algo, help="the learning algorithm")
    p.add_argument(
        "--timesteps", type=int, default=None, help="total env steps, all envs together (--resume: the run's total)"
    )
    p.add_argument("--out", required=True, help="the run directory")
    p.add_argument("--seed", type=int, default=_D.seed, help="env i is seeded seed + i, the evaluation env seed + 1000")
    p.add_argument("--eval-freq", type=int, default=_D.eval_freq, help="env steps between evaluations (0: none)")
    p.add_argument("--eval-episodes", type=int, default=_D.eval_episodes, help="episodes per evaluation")
    p.add_argument(
        "--checkpoint-freq", type=int, default=_D.checkpoint_freq, help="env steps between checkpoints (0: none)"
    )
    p.add_argument("--device", default=_D.device, help="torch device of the learner")
    p.add_argument("--threads", type=int, default=_D.threads, help="torch threads in the learner process")
    p.add_argument("--no-progress-bar", action="store_true", help="no progress bar on stderr")
    p.add_argument("--verbose", type=int, default=_D.verbose, help="SB3's verbosity")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its most trained model")
    p.add_argument("--overwrite", action="store_true", help="replace a run already in --out")
    p.add_argument(
        "--trust-model-file",
        action="store_true",
        help="--resume: let Stable-Baselines3 unpickle the checkpoint's entries that cannot be replaced "
        "(unpickling can run code: only for files you made yourself)",
    )


def _add_env_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--predictor", default=None, help="forecaster name, or 'none' for no forecast (default: the env's)")
    p.add_argument("--predictor-kwargs", default=None, help="JSON object passed to the forecaster")
    p.add_argument("--env-kwargs", default=None, help="JSON object of gym.make keywords")
    p.add_argument("--eval-env-kwargs", default=None, help="JSON merged over --env-kwargs for the evaluation env")
    p.add_argument("--n-envs", type=int, default=_D.n_envs, help="training envs (episodes stepped together)")
    p.add_argument(
        "--workers",
        type=int,
        default=_D.workers,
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
        default=_D.vec,
        help="subproc: one process per env; dummy: in turn in this process; native: the envs' "
        "own vector env (one batched forecaster call per step)",
    )
    p.add_argument(
        "--data-dir",
        default=None,
        help="Human3.6M root for motion='h36m' (the env keyword data_dir; default: $HRI_H36M_DIR)",
    )


def _add_learning_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--residual",
        default=None,
        metavar="AGENT",
        help=f"learn a correction to this scripted agent's action ({', '.join(RESIDUAL_AGENTS)}); "
        "the untrained policy plays the agent exactly",
    )
    p.add_argument(
        "--residual-scale", type=float, default=_D.residual_scale, metavar="S", help=f"--residual: the env gets {RULE}"
    )
    p.add_argument(
        "--residual-base-obs",
        action="store_true",
        help="--residual: add the base action to the observation as 'base_action'",
    )
    p.add_argument(
        "--reward-scale",
        type=float,
        default=_D.reward_scale,
        metavar="S",
        help="the training envs' rewards times S for the learner (e.g. 1 - gamma: returns near the per-step "
        "reward); the logged and evaluated returns stay the env's",
    )
    p.add_argument("--encoder", choices=("conv", "gru"), default=_D.encoder, help="the temporal encoder of the streams")
    p.add_argument("--policy-kwargs", default=None, help="JSON merged over the default policy kwargs")
    p.add_argument("--algo-kwargs", default=None, help="JSON merged over the default algorithm kwargs")


def parse_args(argv: list[str] | None = None) -> TrainArgs:
    """The command line as :class:`agents.run_dir.TrainArgs`."""
    return TrainArgs(**vars(build_parser().parse_args(argv)))


def check_args(args: TrainArgs) -> None:
    """Usage errors (:class:`predictors.cli.UsageError`: one line, exit code 2) before anything is made."""
    if args.resume and args.overwrite:
        raise UsageError("--resume and --overwrite exclude each other")
    if not args.resume and (args.env is None or args.timesteps is None):
        raise UsageError("--env and --timesteps are needed to start a run (--resume takes them from the run)")
    if args.timesteps is not None and args.timesteps < 1:
        raise UsageError(f"--timesteps must be >= 1, got {args.timesteps}")
    if args.n_envs < 1:
        raise UsageError(f"--n-envs must be >= 1, got {args.n_envs}")
    if not 1 <= args.workers <= args.n_envs or (args.workers > 1 and args.vec != "native"):
        raise UsageError(f"--workers must be in [1, --n-envs={args.n_envs}] and needs --vec native, got {args.workers}")
    if not (math.isfinite(args.reward_scale) and args.reward_scale > 0):
        raise UsageError(f"--reward-scale must be a finite number > 0, got {args.reward_scale}")
    residual_settings(args)  # an unknown --residual agent or a bad --residual-scale


def residual_settings(args: TrainArgs) -> dict | None:
    """The run's residual settings from its arguments (None: a plain policy)."""
    if not args.residual:
        return None
    return {
        "agent": check_residual_agent(args.residual),
        "scale": check_scale(args.residual_scale),
        "base_in_obs": bool(args.residual_base_obs),
        "rule": RULE,
    }


@dataclass(frozen=True)
class Plan:
    """What a command does with its run directory."""

    args: TrainArgs
    #: the run files --overwrite (or a failed start's retry) replaces, once the new envs are made
    replaced: tuple[str, ...] = ()
    #: the run being resumed (None: a new run)
    previous: RunConfig | None = None
    #: the steps of the model a resumed run continues from
    done: int = 0


def plan(run: RunDir, args: TrainArgs) -> Plan:
    """Refuse a used directory, or take a resumed run's arguments from its config.json."""
    previous = run.read_config() if run.path.is_dir() else None
    if args.resume:
        return _resume_plan(run, args, previous)
    used = run.used()
    if used and not args.overwrite:
        if run.holds_results():
            status = previous.status if previous else "unknown"
            raise UsageError(
                f"{run.path} already holds a run ({', '.join(used)}; status {status!r}): "
                f"pass --resume to continue it, --overwrite to replace it, or choose another --out"
            )
        print(f"{run.path}: replacing {', '.join(used)} of a run that ended before its first model", flush=True)
    return Plan(args, tuple(used))


def _resume_plan(run: RunDir, args: TrainArgs, previous: RunConfig | None) -> Plan:
    if previous is None:
        raise UsageError(f"--resume: {run.path} holds no config.json of a run to continue")
    points = run.resume_points()
    if not points:
        raise UsageError(
            f"--resume: {run.checkpoint_dir} holds no model_<steps>_steps.zip and {run.path} no model.zip "
            "to continue from"
        )
    saved = previous.args or TrainArgs()
    total = int(saved.timesteps or previous.timesteps_done or 0)
    done = points[0][1]
    target = total if args.timesteps is None else int(args.timesteps)
    if target < done and target < total:  # lowering the total below what is done (PPO's last rollout may overshoot it)
        raise UsageError(
            f"--timesteps {target}: the run in {run.path} has trained {done} steps already; give at least that "
            f"(or leave --timesteps out to continue to the run's total, {total})"
        )
    elif target < total:
        print(f"--timesteps {target} lowers the run's total from {total} steps", flush=True)
    merged = saved.replace(
        out=args.out,
        env=saved.env or previous.env_id or args.env,
        timesteps=target,
        resume=True,
        overwrite=False,
        no_progress_bar=args.no_progress_bar,
        trust_model_file=args.trust_model_file,
    )
    if args.env is not None and merged.env != args.env:
        raise UsageError(f"--resume --env {args.env}: the run in {run.path} is of {merged.env} (leave --env out)")
    return Plan(merged, (), previous, done)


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


def run_config(args: TrainArgs, previous: RunConfig | None = None) -> RunConfig:
    """The run's config with status "running" (a resumed run keeps the kwargs it was made with,
    even where agents.train's defaults changed since); written once the envs and model are made."""
    from .features import HRIFeaturesExtractor

    assert args.env is not None
    env_kwargs = env_kwargs_with_predictor(
        parse_json(args.env_kwargs, "--env-kwargs"),
        args.predictor,
        parse_json(args.predictor_kwargs, "--predictor-kwargs"),
    )
    if args.data_dir and "data_dir" not in env_kwargs:
        env_kwargs["data_dir"] = args.data_dir
    robot_model = args.robot_model or ("kinematic" if args.vec == "native" else None)
    if robot_model is not None and "robot_model" not in env_kwargs:
        env_kwargs["robot_model"] = robot_model
    # the evaluation env is the reference: PyBullet's motors, whatever the training envs use
    eval_env_kwargs = {**env_kwargs, "robot_model": "pybullet", **parse_json(args.eval_env_kwargs, "--eval-env-kwargs")}
    algo_kwargs = algo_kwargs_for(
        args.algo, args.n_envs, parse_json(args.algo_kwargs, "--algo-kwargs"), bool(args.residual)
    )
    policy_kwargs = {**DEFAULT_POLICY_KWARGS[args.algo], **parse_json(args.policy_kwargs, "--policy-kwargs")}
    policy_kwargs.setdefault("features_extractor_class", HRIFeaturesExtractor)
    policy_kwargs["features_extractor_kwargs"] = {
        "encoder": args.encoder,
        **policy_kwargs.get("features_extractor_kwargs", {}),
    }
    command = " ".join([sys.executable, "-m", "agents.train", *sys.argv[1:]]) if sys.argv else "agents.train"
    config = RunConfig(
        env_id=args.env,
        algo=args.algo,
        env_kwargs=env_kwargs,
        eval_env_kwargs=eval_env_kwargs,
        algo_kwargs=algo_kwargs,
        policy_kwargs=policy_kwargs,
        residual=residual_settings(args),
        args=args,
        status="running",
        command=command,
        seeds={
            "train_envs": [args.seed + i for i in range(args.n_envs)],
            "eval_env": args.seed + EVAL_SEED_OFFSET,
            "algo": args.seed,
        },
        versions=_versions(),
    )
    if previous is None:
        return config
    return config.replace(
        command=previous.command or command,
        resumed=(*previous.resumed, command),
        algo_kwargs=previous.algo_kwargs or algo_kwargs,
        env_kwargs=previous.env_kwargs or env_kwargs,
        eval_env_kwargs=previous.eval_env_kwargs or eval_env_kwargs,
        # until this process saves more: what the run had done (a kill -9 leaves it as it is)
        timesteps_done=previous.timesteps_done,
        extra=previous.extra,
    )


def check_data(env_id: str, *kwargs_sets: dict[str, Any]) -> int:
    """Every Human3.6M recording the envs made with ``kwargs_sets`` will read, parsed now
    (:func:`hri_envs.motion.h36m.check_recordings`): a bad one is named (file, line) before the
    run starts, not at whichever episode first draws it. Returns how many were checked."""
    from hri_envs import ENVIRONMENTS
    from hri_envs.motion.h36m import check_recordings
    from hri_envs.motion.sources import H36MSource

    from .envs import check_env_id

    check_env_id(env_id)
    if env_id not in ENVIRONMENTS:  # another suite's env: its data are its own
        return 0
    checked: set[str] = set()
    for kwargs in kwargs_sets:
        settings = env_settings(env_id, kwargs)
        if settings.motion != "h36m":
            continue
        source = H36MSource(
            settings.data_dir, settings.subjects, settings.actions if settings.actions is not None else "all"
        )
        new = [str(p) for p in source.dataset.paths.values() if str(p) not in checked]
        check_recordings(new)
        checked.update(new)
    return len(checked)


def _callbacks(args: TrainArgs, run: RunDir, eval_env, stop: StopOnSignal) -> tuple[list, Any, bool]:
    """(the callbacks, the evaluation callback or None, whether SB3 draws its own bar)."""
    from .callbacks import AtomicCheckpointCallback, StopWhenSignalled, eval_callback, progress_callback

    assert args.timesteps is not None
    callbacks: list = [StopWhenSignalled(stop)]
    evaluation = None
    if eval_env is not None:
        evaluation = eval_callback(
            eval_env, run, args.eval_freq, args.n_envs, args.eval_episodes, args.seed + EVAL_SEED_OFFSET
        )
        callbacks.append(evaluation)
    if args.checkpoint_freq > 0:
        freq = max(args.checkpoint_freq // args.n_envs, 1)
        callbacks.append(AtomicCheckpointCallback(freq, run, save_replay_buffer=args.algo == "sac"))
    progress = False
    if not args.no_progress_bar:
        cb, progress = progress_callback(args.timesteps)
        if cb is not None:
            callbacks.append(cb)
    return callbacks, evaluation, progress


def new_model(args: TrainArgs, run: RunDir, venv, config: RunConfig):
    """A new model (a residual one starts with a correction of exactly 0: the script's score)."""
    model = algo_class(args.algo)(
        "MultiInputPolicy",
        venv,
        policy_kwargs=config.policy_kwargs,
        tensorboard_log=str(run.tb_dir),
        seed=args.seed,
        device=args.device,
        verbose=args.verbose,
        **config.algo_kwargs,
    )
    if config.residual:
        from .residual import zero_initial_correction

        zero_initial_correction(model)
    return model


def resumed_model(args: TrainArgs, run: RunDir, venv, config: RunConfig, evaluation):
    """The run's most trained whole model file (a truncated one is skipped, said on stderr), with
    its evaluation history and SAC's replay buffer."""
    from .model_files import CorruptModelError, load_model, load_replay_buffer

    for path, steps in run.resume_points():
        try:
            model = load_model(
                algo_class(args.algo),
                path,
                venv,
                config,
                trust=args.trust_model_file,
                device=args.device,
                tensorboard_log=str(run.tb_dir),
            )
        except CorruptModelError as exc:  # a kill while an older version wrote it: try the previous one
            print(f"skipping {path}: {exc}", file=sys.stderr, flush=True)
            continue
        buffer = run.replay_buffer_path(steps)
        if args.algo == "sac" and buffer.is_file():
            load_replay_buffer(model, buffer)
        elif args.algo == "sac":
            print(f"no replay buffer {buffer.name}: SAC goes on with an empty one", file=sys.stderr, flush=True)
        if evaluation is not None:
            evaluation.restore(run.evaluations_path)
        print(f"resumed {path} at {model.num_timesteps} steps", flush=True)
        return model
    raise UsageError(f"--resume: no whole model file in {run.path} to continue from")


def _save_checkpoint(model, run: RunDir, algo: str) -> Path:
    from .model_files import save_model, save_replay_buffer

    ckpt = run.checkpoint_path(model.num_timesteps)
    save_model(model, ckpt)
    if algo == "sac":
        save_replay_buffer(model, run.replay_buffer_path(model.num_timesteps))
    return ckpt


def _learn(model, args: TrainArgs, callbacks: list, progress: bool, stop: StopOnSignal) -> str | None:
    """``model.learn`` to ``--timesteps``; returns why it stopped early ("interrupted", a dead
    worker's message) or None."""
    from stable_baselines3.common.callbacks import CallbackList

    from .vec_env import WorkerDiedError

    assert args.timesteps is not None
    try:
        with stop:
            model.learn(
                total_timesteps=max(args.timesteps - model.num_timesteps, 0),
                callback=CallbackList(callbacks),
                progress_bar=progress,
                tb_log_name=args.algo,
                reset_num_timesteps=not args.resume,
            )
    except KeyboardInterrupt:  # a signal before the handlers were in place
        return "interrupted"
    except WorkerDiedError as exc:
        return str(exc)
    return "interrupted" if stop.stopped else None


def _continue_hint(run: RunDir) -> str:
    return f"continue with python -m agents.train --out {run.path} --resume"


def _failed(run: RunDir, config: RunConfig, message: str) -> None:
    """The status "failed" with its error, written when it can be (a full disk may refuse it too)."""
    try:
        run.write_config(config.replace(status="failed", error=message))
    except OSError:
        pass


def _train_in(run: RunDir, job: Plan) -> Path:
    args = job.args
    assert args.env is not None and args.timesteps is not None
    limit_threads(args.threads)
    config = run_config(args, job.previous)
    check_data(args.env, config.env_kwargs, config.eval_env_kwargs or {})
    venv = make_vec_env(args.env, args.n_envs, args.seed, config.env_kwargs, vec=args.vec, workers=args.workers)
    eval_env = None
    stop = StopOnSignal()
    try:
        # on top of every kind of VecEnv: the base actions of all envs in one batched call
        venv = wrap_vec_env(venv, config.residual_settings())
        if args.reward_scale != 1.0:
            from .vec_env import VecScaleReward

            venv = VecScaleReward(venv, args.reward_scale)
        if args.eval_freq > 0:
            eval_env = make_vec_env(args.env, 1, args.seed + EVAL_SEED_OFFSET, config.eval_env_kwargs, vec="dummy")
            eval_env = wrap_vec_env(eval_env, config.residual_settings())
        run.remove(list(job.replaced))
        run.path.mkdir(parents=True, exist_ok=True)
        from .model_files import remove_stale_temporaries

        remove_stale_temporaries(run.path, run.eval_dir, run.checkpoint_dir)
        callbacks, evaluation, progress = _callbacks(args, run, eval_env, stop)
        if job.previous is None:
            model = new_model(args, run, venv, config)
        else:
            model = resumed_model(args, run, venv, config, evaluation)
        # the run exists from here on: a bad flag, keyword or checkpoint above leaves no config.json
        # (a fresh run) or the previous one untouched (a resume)
        shapes = {k: list(v.shape) for k, v in venv.observation_space.spaces.items()}
        config = config.replace(observation_shapes=shapes)
        run.write_config(config)
        return _run(run, model, args, config, (callbacks, progress, stop))
    except OSError as exc:  # a full disk: every file written before is whole (atomic writes)
        message = f"{exc.strerror or exc} writing {exc.filename or run.path}"
        _failed(run, config, message)
        latest = run.latest_checkpoint()
        kept = f"the latest checkpoint, {latest[0]}, is whole" if latest else "the files written before are whole"
        raise RunError(f"{message}; {kept}: free some space and {_continue_hint(run)}") from None
    finally:
        venv.close()
        if eval_env is not None:
            eval_env.close()


def _run(run: RunDir, model, args: TrainArgs, config: RunConfig, learning: tuple) -> Path:
    """Learn, save (the final model, or a checkpoint when stopped) and write the final status."""
    from .model_files import save_model

    callbacks, progress, stop = learning
    steps_at_start, start = int(model.num_timesteps), time.time()
    try:
        stopped = _learn(model, args, callbacks, progress, stop)
    except OSError:
        raise
    except Exception as exc:  # a fault in the learner: the run is not "running" any more
        _failed(run, config, f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}")
        raise
    wall = time.time() - start
    if stopped:
        saved = _save_checkpoint(model, run, args.algo)
    else:
        saved = save_model(model, run.model_path)
        if args.algo == "sac":  # what a resume from model.zip goes on with
            from .model_files import save_replay_buffer

            save_replay_buffer(model, run.replay_buffer_path(model.num_timesteps))
    steps_here = int(model.num_timesteps) - steps_at_start
    failure = stopped if stopped not in (None, "interrupted") else None
    config = config.replace(
        status="failed" if failure else "interrupted" if stopped else "done",
        error=failure,
        timesteps_done=int(model.num_timesteps),
        timesteps_this_process=steps_here,
        wall_s=round(wall, 1),
        # only the steps this process stepped: a resumed run's earlier steps took no time here
        steps_per_s=round(steps_here / max(wall, 1e-9), 1),
    )
    run.write_config(config)
    if failure:
        raise RunError(f"{failure}; saved {saved} at {model.num_timesteps} steps; {_continue_hint(run)}")
    if stopped:
        print(f"interrupted at {model.num_timesteps} steps: saved {saved}; {_continue_hint(run)}", flush=True)
        raise Interrupted(str(saved))
    print(
        f"saved {saved} after {model.num_timesteps} steps in {wall:.0f} s "
        f"({steps_here / max(wall, 1e-9):.0f} steps/s over the {steps_here} steps of this process)"
    )
    return saved


def train(args: TrainArgs) -> Path:
    """Train (or resume) the run ``args`` describe; returns its ``model.zip``. Raises
    :class:`predictors.cli.UsageError` (bad arguments, a busy or used directory, bad data),
    :class:`predictors.cli.RunError` (a full disk, a dead worker: the files written before are
    whole) and :class:`predictors.cli.Interrupted` (Ctrl-C or SIGTERM, after a checkpoint)."""
    check_args(args)
    run = RunDir(args.out or ".")
    with run.lock("agents.train"):
        job = plan(run, args)
        target = job.args.timesteps
        if job.previous is not None and target is not None and job.done >= target:
            print(
                f"{run.path}: the run has trained {job.done} steps, which --timesteps {target} does not exceed: "
                "nothing to do (a larger --timesteps continues it)",
                flush=True,
            )
            return run.model_path if run.model_path.is_file() else run.resume_points()[0][0]
        return _train_in(run, job)


def main(argv: list[str] | None = None) -> Path:
    return train(parse_args(argv))


if __name__ == "__main__":
    run_command(main, "agents.train")

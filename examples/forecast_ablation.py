"""Do forecasts help an RL policy? The forecast ablation.

On ``hri_envs/PepperAnticipate-v0`` (target: the person's pose 400 ms ahead) with real
motion (``motion="h36m"``; training episodes from subjects 1, 6, 7, 8, 9, evaluation episodes
from S11; ``action_labels=True``), PPO with the same seeds and the same budget for each arm:

* ``none``: no forecast in the observation (``predictor=None``),
* ``zero_velocity``: the last observed pose repeated,
* ``motion_gan``: the trained motion-GAN generator (``predictors/weights/motion_gan.pt``),
* ``oracle``: the clip's true future (the upper bound);

plus the scripted agents ``retarget``, ``forecast_retarget`` (with each forecaster) and
``random``, evaluated on the same S11 episodes. PPO trains on ``--n-envs`` (32) episodes of one
native vector env (``--vec native``) with the kinematic motor model (``--robot-model``); every
evaluation uses PyBullet's motors, the reference.

::

    python examples/forecast_ablation.py [--timesteps 300000] [--seeds 0 1 2] \\
        [--arms none zero_velocity oracle motion_gan] [--out outputs/ablation] [--data-dir DIR]
    python examples/forecast_ablation.py --summarize-only      # table + plot from what is done

**Residual arms.** ``--residual forecast_retarget`` trains every arm as a correction of that
scripted agent (``agents.train --residual``; the arm ``none`` corrects ``retarget``), in
``OUT/residual_<arm>/`` beside the plain arms' ``OUT/ppo_<arm>/``, so one ``--out`` can hold
both. Every row is paired episode by episode against its *own script* (``forecast_retarget``
with the arm's forecaster, ``retarget`` without one) and against the frozen robot
(``forecast_retarget`` with zero_velocity), with the standard error over episodes.

**BlindMimic.** ``--env hri_envs/PepperBlindMimic-v0`` runs the same arms on the blinded task,
scored by the mean step reward once the person is hidden; ``--env-kwargs '{"blind_clock":
true}'`` gives every env (training, evaluation, the scripts) extra keywords, here the clock a
policy needs to tell a fresh forecast from an old one. ``--algo-kwargs`` and
``--policy-kwargs`` replace ``agents.train``'s PPO defaults for every arm (the table names the
settings that differ).

Every arm/seed is a separate job (``python -m agents.train`` then ``python -m
agents.evaluate``) with its own directory ``OUT/ppo_<arm>/seed<s>/`` holding ``model.zip``,
``config.json``, ``eval/evaluations.npz`` (the learning curve: 5 S11 episodes every 10k steps)
and ``eval_s11.json`` (the final model on ``--eval-episodes`` S11 episodes, seed 12345). A
job whose ``eval_s11.json`` exists is skipped, so the script is resumable and arms run
independently (``--arms motion_gan`` later, once its weights exist); a failing job is logged
and the next one runs. Every job launched is appended to ``OUT/jobs.jsonl`` (command, status,
wall time). After each job ``OUT/results.md``, ``OUT/results.json`` and
``OUT/learning_curves.png`` are rewritten; ``--copy-to DIR`` copies them there as
``forecast_ablation.{md,json,png}``.

``--motion synthetic`` replaces Human3.6M with the embedded generated motion (no subjects, no
``--data-dir``): a smoke test of the pipeline, not the ablation.

**On a Ray cluster** (the optional extra: ``pip install -e .[ray]``), ``--ray ADDRESS`` runs the
jobs as Ray tasks instead of one after another::

    python examples/forecast_ablation.py --ray auto --ray-cpus-per-job 3 --seeds 0 1 2 3 4
    python examples/forecast_ablation.py --ray ray://head:10001 --ray-cpus-per-job 3
    python examples/forecast_ablation.py --ray local --ray-num-cpus 4   # a cluster started in-process

``ADDRESS`` is what ``ray.init(address=...)`` takes (``auto``: the cluster this machine is a node
of; ``ray://HOST:10001``: Ray Client), or ``local`` to start a one-machine cluster in this process
(``--ray-num-cpus``: its CPUs, default all of them), whose servers listen on 127.0.0.1 only and
refuse any client without this run's token (a random one, in a private file removed at the end). A
remote cluster is as open as it was started: see the README. Every job not done yet is launched at
once, in the order above, each asking ``--ray-cpus-per-job`` CPUs (default 1; a PPO job runs
``--n-envs`` env processes besides its learner, so ``n_envs + 1`` keeps jobs from sharing cores). A
task runs the same commands, in the repository root with ``OMP_NUM_THREADS=1``, and returns its
records; this process appends them to ``OUT/jobs.jsonl`` as the tasks finish (each with a ``ray``
entry: node id, host, worker pid; and ``driver_pid``) and rewrites the summary files after each.
Done jobs are skipped before launch (with none left, no cluster is contacted); a failed job, or a
task that Ray could not run, is logged and the others go on. The tasks read and write ``--out`` and
run the code from the driver's paths, so on a cluster of several machines ``--out`` must be on
storage that every node mounts at the same path (e.g. NFS), and the repository, with a Python
environment holding its dependencies, must be at the same path on every node (e.g. the same image
on each).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import ipaddress
import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from predictors.cli import HelpFormatter

ROOT = Path(__file__).resolve().parent.parent
#: The envs the ablation runs on. BlindMimic is scored by its blind part: the mean step reward
#: once the person is hidden (``agents.evaluate``'s ``mean_blind_step_reward``).
ENVS = ("hri_envs/PepperAnticipate-v0", "hri_envs/PepperBlindMimic-v0")
BLIND_ENV = "hri_envs/PepperBlindMimic-v0"
TRAIN_SUBJECTS = [1, 6, 7, 8, 9]
EVAL_SUBJECTS = [11]
ARMS = ("none", "zero_velocity", "oracle", "motion_gan", "dct_mlp", "dct_mlp_3d")
SCRIPTED = (
    ("retarget", None),
    ("forecast_retarget", "zero_velocity"),
    ("forecast_retarget", "oracle"),
    ("forecast_retarget", "motion_gan"),
    ("forecast_retarget", "dct_mlp"),
    ("forecast_retarget", "dct_mlp_3d"),
    ("random", None),
)
#: The learned forecasters whose shipped weights file is recorded with their rows.
LEARNED = ("motion_gan", "residual_sup", "dct_mlp", "dct_mlp_3d")
EVAL_SEED = 12345


def log(msg: str) -> None:
    print(f"[{time.strftime('%Y-%m-%d %H:%M:%S')}] {msg}", flush=True)


def env_kwargs(args, subjects) -> dict:
    extra = dict(getattr(args, "extra_env_kwargs", None) or {})
    if args.motion == "synthetic":  # the generated motion has no subjects: train and evaluate on the same
        return {"motion": "synthetic", "action_labels": True, **extra}
    return {"motion": "h36m", "data_dir": args.data_dir, "subjects": list(subjects), "action_labels": True, **extra}


def run_prefix(args) -> str:
    """The directory prefix of a PPO arm: ``ppo`` for plain policies, ``residual`` for
    corrections of ``--residual``'s agent, so both kinds can share one ``--out``."""
    return "residual" if args.residual else "ppo"


def eval_overrides(args) -> dict:
    """What the evaluation env changes in a PPO run's training kwargs: S11 instead of the training
    subjects, and always the reference PyBullet motors (training may use the kinematic model)."""
    subjects = {} if args.motion == "synthetic" else {"subjects": EVAL_SUBJECTS}
    return {**subjects, "robot_model": "pybullet"}


def weights_info(arm: str | None) -> dict | None:
    if arm not in LEARNED:
        return None
    path = ROOT / "predictors" / "weights" / f"{arm}.pt"
    if not path.is_file():
        return {"path": str(path), "exists": False}
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    return {
        "path": str(path.relative_to(ROOT)),
        "sha256_16": digest,
        "mtime": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(path.stat().st_mtime)),
    }


def append_record(out: Path, record: dict) -> None:
    with open(out / "jobs.jsonl", "a") as fh:
        fh.write(json.dumps(record) + "\n")


def run_job(cmd: list[str], out: Path, record: dict, records: list | None = None) -> bool:
    """Run one command in the repository root and log it to ``OUT/jobs.jsonl``, or, given
    ``records`` (a Ray task, whose driver writes the log), append its record there instead."""
    log("$ " + " ".join(cmd))
    start = time.time()
    proc = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.time() - start
    tail = [line for line in proc.stdout.strip().splitlines() if not line.startswith("pybullet build time")][-15:]
    for line in tail[-3:] if proc.returncode == 0 else tail:
        log("  " + line)
    record = {
        **record,
        "cmd": cmd,
        "returncode": proc.returncode,
        "wall_s": round(wall, 1),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    if records is None:
        append_record(out, record)
    else:
        records.append(record)
    return proc.returncode == 0


def ppo_result(args, arm: str, seed: int) -> Path:
    return args.out / f"{run_prefix(args)}_{arm}" / f"seed{seed}" / "eval_s11.json"


def ppo_job(args, arm: str, seed: int, records: list | None = None) -> None:
    result = ppo_result(args, arm, seed)
    run_dir = result.parent
    if result.is_file():
        log(f"skip {run_prefix(args)}_{arm}/seed{seed}: {result} exists")
        curve_script_job(args, arm, run_dir, records)
        return
    py = sys.executable
    train_kwargs = {**env_kwargs(args, TRAIN_SUBJECTS), "robot_model": args.robot_model}
    if not (run_dir / "model.zip").is_file() or not _config_done(run_dir):
        if run_dir.exists():
            shutil.rmtree(run_dir)  # an interrupted run: start it again
        cmd = [
            py,
            "-m",
            "agents.train",
            "--env",
            args.env,
            "--algo",
            "ppo",
            "--timesteps",
            str(args.timesteps),
            "--out",
            str(run_dir),
            "--predictor",
            arm,
            "--env-kwargs",
            json.dumps(train_kwargs),
            "--eval-env-kwargs",
            json.dumps(eval_overrides(args)),
            "--n-envs",
            str(args.n_envs),
            "--seed",
            str(seed),
            "--eval-freq",
            str(args.eval_freq),
            "--eval-episodes",
            str(args.curve_episodes),
            "--checkpoint-freq",
            str(args.checkpoint_freq),
            "--vec",
            args.vec,
            "--no-progress-bar",
        ]
        if args.residual:
            cmd += ["--residual", residual_base(args.residual, arm)]
        if args.algo_kwargs:
            cmd += ["--algo-kwargs", args.algo_kwargs]
        if args.policy_kwargs:
            cmd += ["--policy-kwargs", args.policy_kwargs]
        if not run_job(
            cmd, args.out, {"job": "train", "arm": arm, "seed": seed, "weights": weights_info(arm)}, records
        ):
            log(f"FAILED training {run_prefix(args)}_{arm}/seed{seed}; going on")
            return
    cmd = [
        py,
        "-m",
        "agents.evaluate",
        "--env",
        args.env,
        "--model",
        str(run_dir / "model.zip"),
        "--episodes",
        str(args.eval_episodes),
        "--env-kwargs",
        json.dumps(eval_overrides(args)),
        "--seed",
        str(EVAL_SEED),
        "--json",
        str(run_dir / "eval_tmp.json"),
    ]
    if run_job(cmd, args.out, {"job": "evaluate", "arm": arm, "seed": seed}, records):
        data = json.loads((run_dir / "eval_tmp.json").read_text())
        data["weights"] = weights_info(arm)
        (run_dir / "eval_tmp.json").unlink()
        result.write_text(json.dumps(data, indent=2) + "\n")
        curve_script_job(args, arm, run_dir, records)
    else:
        log(f"FAILED evaluating {run_prefix(args)}_{arm}/seed{seed}; going on")


def curve_script_job(args, arm: str, run_dir: Path, records: list | None = None) -> None:
    """The arm's own script on the learning curve's episodes (the training run's evaluation
    callback replays the same ones at every point), so that the curve can be drawn as the
    policy's gain over its script: ``RUN/curve_script.json``."""
    out = run_dir / "curve_script.json"
    if out.is_file() or not (run_dir / "eval" / "evaluations.npz").is_file():
        return  # done, or the run has no learning curve (--eval-freq 0)
    try:
        config = json.loads((run_dir / "config.json").read_text())
        kwargs = {k: v for k, v in config["eval_env_kwargs"].items() if k != "predictor"}
        seed = int(config["seeds"]["eval_env"])
        episodes = int(config["args"]["eval_episodes"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log(f"no curve script for {run_dir}: its config.json is unreadable ({exc})")
        return
    agent = residual_base("forecast_retarget", arm)  # the arm's own script
    cmd = [sys.executable, "-m", "agents.evaluate", "--env", args.env, "--agent", agent]
    cmd += ["--predictor", "none" if arm == "none" else arm, "--episodes", str(episodes), "--seed", str(seed)]
    cmd += ["--env-kwargs", json.dumps(kwargs), "--json", str(out), "--no-progress-bar"]
    if not run_job(cmd, args.out, {"job": "curve_script", "arm": arm, "run": str(run_dir.name)}, records):
        log(f"FAILED the curve script of {run_dir}; going on")


def residual_base(agent: str, arm: str) -> str:
    """The scripted agent a residual arm corrects: ``agent``, except that the arm without a
    forecast cannot play one and corrects ``retarget`` (the current pose) instead."""
    return "retarget" if arm == "none" and agent == "forecast_retarget" else agent


def _config_done(run_dir: Path) -> bool:
    try:
        return json.loads((run_dir / "config.json").read_text()).get("status") == "done"
    except (OSError, ValueError):
        return False


def scripted_name(agent: str, predictor: str | None) -> str:
    return agent if predictor is None else f"{agent}_{predictor}"


def wanted_scripted(args):
    """The scripted (agent, predictor) pairs this run asks for, in the order of ``SCRIPTED``."""
    for agent, predictor in SCRIPTED:
        name = scripted_name(agent, predictor)
        wanted = (name in args.scripted) if args.scripted is not None else (predictor is None or predictor in args.arms)
        if wanted:
            yield agent, predictor


def scripted_job(args, agent: str, predictor: str | None, records: list | None = None) -> None:
    name = scripted_name(agent, predictor)
    out = args.out / "scripted" / f"{name}.json"
    if out.is_file():
        log(f"skip scripted {name}: exists")
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [
        sys.executable,
        "-m",
        "agents.evaluate",
        "--env",
        args.env,
        "--agent",
        agent,
        "--episodes",
        str(args.eval_episodes),
        "--env-kwargs",
        json.dumps(env_kwargs(args, EVAL_SUBJECTS)),
        "--seed",
        str(EVAL_SEED),
        "--predictor",
        predictor or "none",
        "--json",
        str(out),
    ]
    if agent == "random":  # the random agent ignores the observation; no forecaster needed
        pass
    if not run_job(
        cmd,
        args.out,
        {"job": "scripted", "agent": agent, "predictor": predictor, "weights": weights_info(predictor)},
        records,
    ):
        log(f"FAILED scripted {name}; going on")
    elif predictor in ("motion_gan",):
        data = json.loads(out.read_text())
        data["weights"] = weights_info(predictor)
        out.write_text(json.dumps(data, indent=2) + "\n")


# ----------------------------------------------------------------------------- summary
def _curve(run_dir: Path):
    """(steps, the policy's mean episode reward minus its own script's on the same episodes),
    or None before the run has both."""
    path, script = run_dir / "eval" / "evaluations.npz", run_dir / "curve_script.json"
    if not path.is_file() or not script.is_file():
        return None
    data = np.load(path)
    rewards = np.asarray(json.loads(script.read_text())["episode_rewards"], dtype=float)
    if data["results"].shape[1] != len(rewards):
        return None
    return data["timesteps"], (data["results"] - rewards).mean(axis=1)


def _score(data: dict, blind: bool, first: int | None = None) -> tuple[float, list | None]:
    """An evaluation's score and its per-episode scores: the blind part's mean step reward on
    BlindMimic, else the episode reward; ``first``: of its first episodes only (an evaluation
    seeded alike replays the same episodes in the same order, so the first 20 of 100 are the
    20 of a 20-episode evaluation)."""
    if blind:
        score, episodes = data.get("mean_blind_step_reward", float("nan")), data.get("blind_step_rewards")
    else:
        score, episodes = data["mean_reward"], data.get("episode_rewards")
    if first is not None and episodes is not None:
        episodes = episodes[:first]
        score = float(np.mean(episodes))
    return score, episodes


def own_script(arm: str) -> str:
    """The scripted agent that plays what a PPO arm observes: ``forecast_retarget`` with the
    arm's forecaster, or ``retarget`` (the current pose) for the arm without one."""
    return "retarget" if arm == "none" else scripted_name("forecast_retarget", arm)


#: The reference every row is also paired against: the robot that repeats the last pose seen.
ZERO_VELOCITY_SCRIPT = "forecast_retarget_zero_velocity"


def _paired(episodes: list | None, reference: dict | None) -> dict | None:
    """``episodes`` minus the reference row's per-episode scores (the same episodes): mean and
    standard error over episodes."""
    if episodes is None or reference is None or reference.get("episodes") is None:
        return None
    a, b = np.asarray(episodes, dtype=float), np.asarray(reference["episodes"], dtype=float)
    if a.shape != b.shape or len(a) < 2:
        return None
    diff = a - b
    return {"mean": float(diff.mean()), "se": float(diff.std(ddof=1) / np.sqrt(len(diff)))}


def _ppo_rows(args, blind: bool, curves: dict) -> list[dict]:
    rows = []
    for prefix in ("ppo", "residual"):
        for arm in ARMS:
            arm_dir = args.out / f"{prefix}_{arm}"
            per_seed, episodes, walls, steps, sps, weights, base = [], [], [], [], [], None, None
            overrides: dict = {}
            arm_curves = []
            for run_dir in sorted(arm_dir.glob("seed*")) if arm_dir.is_dir() else []:
                res = run_dir / "eval_s11.json"
                if not res.is_file():
                    continue
                data = json.loads(res.read_text())
                score, per_episode = _score(data, blind, args.summary_episodes)
                per_seed.append((int(run_dir.name[4:]), score))
                if per_episode is not None:
                    episodes.append(per_episode)
                weights = data.get("weights") or weights
                base = (data.get("residual") or {}).get("agent") or base
                try:
                    cfg = json.loads((run_dir / "config.json").read_text())
                    walls.append(cfg.get("wall_s", float("nan")))
                    steps.append(cfg.get("timesteps_done", 0))
                    sps.append(cfg.get("steps_per_s", float("nan")))
                    overrides = _algo_overrides(cfg)
                except (OSError, ValueError):
                    pass
                curve = _curve(run_dir)
                if curve is not None:
                    arm_curves.append(curve)
            if not per_seed:
                continue
            values = np.array([v for _, v in per_seed])
            label = f"residual PPO over {base}" if prefix == "residual" else "PPO"
            if overrides:
                label += " (" + ", ".join(f"{k} {v}" for k, v in overrides.items()) + ")"
            same_length = episodes and len({len(e) for e in episodes}) == 1 and len(episodes) == len(values)
            rows.append(
                {
                    "agent": f"{label}, forecast={arm}",
                    "kind": "ppo",
                    "run": f"{prefix}_{arm}",
                    "arm": arm,
                    "residual": base if prefix == "residual" else None,
                    "n": len(values),
                    "seeds": [s for s, _ in per_seed],
                    "per_seed": values.round(4).tolist(),
                    "mean": float(values.mean()),
                    "std": float(values.std(ddof=0)),
                    # each episode's score averaged over the seeds, for the paired differences
                    "episodes": np.mean(episodes, axis=0).tolist() if same_length else None,
                    "steps_per_run": int(np.mean(steps)) if steps else None,
                    "train_wall_s_per_run": round(float(np.mean(walls)), 1) if walls else None,
                    "train_wall_s_total": round(float(np.sum(walls)), 1) if walls else None,
                    "train_steps_per_s": round(float(np.mean(sps)), 1) if sps else None,
                    "weights": weights,
                    "algo_overrides": overrides,
                }
            )
            if arm_curves:
                curves[f"{prefix}_{arm}"] = arm_curves
    return rows


def _algo_overrides(config: dict) -> dict:
    """The PPO and policy settings of a run (its config.json) that differ from agents.train's
    defaults."""
    from agents.train import DEFAULT_POLICY_KWARGS, algo_kwargs_for

    # the defaults for the run's --n-envs (the PPO batch is a quarter of the rollout)
    n_envs = int((config.get("args") or {}).get("n_envs", 32))
    defaults = algo_kwargs_for("ppo", n_envs, {}, residual=bool(config.get("residual")))
    out = {k: v for k, v in (config.get("algo_kwargs") or {}).items() if k not in defaults or defaults[k] != v}
    policy = config.get("policy_kwargs") or {}
    out.update({k: policy[k] for k, v in DEFAULT_POLICY_KWARGS["ppo"].items() if k in policy and policy[k] != v})
    return out


def summarize(args) -> dict:
    blind = args.env == BLIND_ENV
    curves: dict = {}
    rows = _ppo_rows(args, blind, curves)
    scripted = {}
    for agent, predictor in SCRIPTED:
        name = scripted_name(agent, predictor)
        path = args.out / "scripted" / f"{name}.json"
        if not path.is_file():
            continue
        data = json.loads(path.read_text())
        score, per_episode = _score(data, blind, args.summary_episodes)
        label = agent if predictor is None else f"{agent} ({predictor})"
        scripted[name] = {
            "agent": f"scripted {label}",
            "kind": "scripted",
            "run": name,
            "arm": name,
            "n": len(per_episode) if per_episode is not None else data["episodes"],
            "mean": score,
            "std": float(np.std(per_episode)) if per_episode is not None else data["std_reward"],
            "episodes": per_episode,
            "weights": data.get("weights"),
            "episode_reward": data["mean_reward"],
        }
    for row in rows:  # PPO against the script that plays the same forecast, and the frozen robot
        script = scripted.get(own_script(row["arm"]))
        row["own_script"] = own_script(row["arm"])
        row["minus_own_script"] = _paired(row["episodes"], script)
        row["minus_zero_velocity_script"] = _paired(row["episodes"], scripted.get(ZERO_VELOCITY_SCRIPT))
        # the goal: above its own script by more than the spread of the seeds, and by more than
        # two standard errors of the paired difference (seeds that agree do not make a tie a win)
        paired = row["minus_own_script"]
        row["beats_own_script"] = (
            None
            if script is None or paired is None
            else bool(row["n"] > 1 and paired["mean"] > max(row["std"], 2 * paired["se"]))
        )
    for name, row in scripted.items():
        if name != ZERO_VELOCITY_SCRIPT:
            row["minus_zero_velocity_script"] = _paired(row["episodes"], scripted.get(ZERO_VELOCITY_SCRIPT))
    rows += list(scripted.values())
    summary = {
        "env_id": args.env,
        "score": "blind step reward" if blind else "episode reward",
        "motion": args.motion,
        "train_subjects": TRAIN_SUBJECTS,
        "eval_subjects": EVAL_SUBJECTS,
        # what the evaluations on disk hold (a --summarize-only is not told how many there were)
        "eval_episodes": max((r["n"] for r in scripted.values()), default=args.summary_episodes or args.eval_episodes),
        "eval_seed": EVAL_SEED,
        "timesteps": args.timesteps,
        "n_envs": args.n_envs,
        "vec": args.vec,
        "robot_model": args.robot_model,
        "env_kwargs": dict(getattr(args, "extra_env_kwargs", None) or {}),
        "rows": rows,
        "updated": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "commands": getattr(args, "commands", None) or [],
    }
    _write_table(args.out / "results.md", summary)
    (args.out / "results.json").write_text(json.dumps(summary, indent=2) + "\n")
    _plot(args.out / "learning_curves.png", curves, rows, args.env)
    if args.copy_to:
        dest = Path(args.copy_to)
        dest.mkdir(parents=True, exist_ok=True)
        stem = args.copy_name or ("blind_mimic_ppo" if blind else "forecast_ablation")
        for src, suffix in (("results.md", "md"), ("results.json", "json"), ("learning_curves.png", "png")):
            if (args.out / src).is_file():
                shutil.copy(args.out / src, dest / f"{stem}.{suffix}")
    return summary


def _signed(paired: dict | None, digits: int) -> str:
    return "-" if paired is None else f"{paired['mean']:+.{digits}f} ± {paired['se']:.{digits}f}"


def _write_table(path: Path, summary: dict) -> None:
    blind = summary.get("score") == "blind step reward"
    digits = 3 if blind else 2
    if summary.get("motion") == "synthetic":
        motion = "synthetic motion: a smoke test"
        episodes = f"Generated motion for training and evaluation, on {summary['eval_episodes']} episodes"
    else:
        motion = "Human3.6M"
        episodes = (
            f"Training episodes from subjects {summary['train_subjects']}, evaluation on "
            f"{summary['eval_episodes']} S{summary['eval_subjects'][0]} episodes"
        )
    score = (
        "the mean step reward (in [0, 1]) once the person is hidden"
        if blind
        else "episode tracking reward (sum over 200 steps of a reward in [0, 1])"
    )
    extra = summary.get("env_kwargs") or {}
    lines = [
        f"# Forecast ablation on {summary['env_id']} ({motion})",
        "",
        f"{episodes} (seed {summary['eval_seed']}, the same episodes for every agent); score: {score}"
        f"{'; env keywords ' + json.dumps(extra) if extra else ''}. PPO rows: mean ± std over seeds of each "
        "seed's mean; scripted rows: mean ± std over episodes. The paired columns subtract a scripted "
        "agent's score episode by episode (PPO: each episode averaged over the seeds), ± the standard "
        "error over episodes; *own script* is forecast_retarget with the arm's forecaster (retarget "
        "without one), and *beats it* means above it by more than the seeds' spread and more than two "
        "standard errors. "
        f"PPO trains on {summary.get('n_envs')} envs (`--vec {summary.get('vec', 'subproc')}`, "
        f"{summary.get('robot_model', 'pybullet')} motors); every evaluation uses PyBullet's motors.",
        "",
        "| agent | n | S11 score | per seed | minus own script | beats it | minus scripted zero_velocity "
        "| steps/run | train wall/run (s) | train steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary["rows"]:
        n = f"{r['n']} seeds" if r["kind"] == "ppo" else f"{r['n']} episodes"
        per_seed = ", ".join(f"{v:.{digits}f}" for v in r.get("per_seed", [])) or "-"
        beats = {True: "yes", False: "no", None: "-"}[r.get("beats_own_script")]
        lines.append(
            f"| {r['agent']} | {n} | {r['mean']:.{digits}f} ± {r['std']:.{digits}f} | {per_seed} | "
            f"{_signed(r.get('minus_own_script'), digits)} | {beats} | "
            f"{_signed(r.get('minus_zero_velocity_script'), digits)} | "
            f"{r.get('steps_per_run') or '-'} | {r.get('train_wall_s_per_run') or '-'} | "
            f"{r.get('train_steps_per_s') or '-'} |"
        )
    weights = {r["arm"]: r["weights"] for r in summary["rows"] if r.get("weights")}
    if weights:
        lines += ["", "Forecaster weights used: " + "; ".join(f"{k}: {v}" for k, v in weights.items())]
    commands = summary.get("commands") or ["python examples/forecast_ablation.py"]
    lines += [
        "",
        f"Updated {summary['updated']}. PPO: `agents/train.py`'s defaults ({_ppo_defaults()}). "
        "Commands (arms run independently and resumably):",
        "",
        *[f"    {command}" for command in commands],
    ]
    path.write_text("\n".join(lines) + "\n")


def _ppo_defaults() -> str:
    from agents.train import DEFAULT_ALGO_KWARGS, DEFAULT_POLICY_KWARGS, RESIDUAL_PPO_KWARGS

    algo, policy = DEFAULT_ALGO_KWARGS["ppo"], DEFAULT_POLICY_KWARGS["ppo"]
    residual = ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in RESIDUAL_PPO_KWARGS.items())
    return (
        f"n_steps {algo['n_steps']} per env, batch {algo['batch_size']}, {algo['n_epochs']} epochs, "
        f"lr {algo['learning_rate']:g}, gamma {algo['gamma']}, GAE {algo['gae_lambda']}, "
        f"log_std_init {policy['log_std_init']}, conv features extractor, pi/vf 128-128; "
        f"residual runs: {residual}"
    )


COLORS = {
    "none": "tab:gray",
    "zero_velocity": "tab:blue",
    "motion_gan": "tab:green",
    "oracle": "tab:red",
    "dct_mlp": "tab:purple",
    "dct_mlp_3d": "tab:orange",
}


def _plot(path: Path, curves: dict, rows: list, env_id: str) -> None:
    """The learning curves as each policy's gain over its own script on the curve's episodes
    (mean ± std over seeds; residual runs solid, plain ones dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    ax.axhline(0.0, color="k", linewidth=1, label="its own script (forecast_retarget; retarget for none)")
    for run, runs in curves.items():
        prefix, arm = run.split("_", 1)
        n = min(len(t) for t, _ in runs)
        steps = runs[0][0][:n]
        values = np.stack([v[:n] for _, v in runs])
        mean, std = values.mean(0), values.std(0)
        style = "-" if prefix == "residual" else "--"
        label = f"{'residual ' if prefix == 'residual' else ''}PPO {arm} ({len(runs)} seeds)"
        ax.plot(steps, mean, color=COLORS.get(arm), linestyle=style, marker=".", label=label)
        ax.fill_between(steps, mean - std, mean + std, color=COLORS.get(arm), alpha=0.15)
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode reward minus its own script\n(on the same S11 episodes, each seed's curve episodes)")
    ax.set_title(f"{env_id.split('/')[-1]}, Human3.6M: PPO on forecast features, against the script")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    p.add_argument("--env", choices=ENVS, default=ENVS[0], help="the task (BlindMimic: scored by its blind part)")
    p.add_argument(
        "--env-kwargs",
        default=None,
        metavar="JSON",
        help="extra env keywords for training, evaluation and the scripted agents (e.g. '{\"blind_clock\": true}')",
    )
    p.add_argument("--timesteps", type=int, default=300_000, help="PPO env steps per arm and seed")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds per arm")
    p.add_argument("--arms", nargs="+", default=list(ARMS), choices=ARMS, help="the forecaster arms")
    p.add_argument(
        "--scripted",
        nargs="*",
        default=None,
        help="scripted entries to run (names like retarget, forecast_retarget_oracle); default: all "
        "whose forecaster is among --arms or is none",
    )
    p.add_argument("--n-envs", type=int, default=32, help="training envs per PPO run")
    p.add_argument(
        "--residual",
        default=None,
        metavar="AGENT",
        help="train every arm as a residual policy over this scripted agent (agents.train --residual; "
        "the arm 'none' corrects retarget); give it its own --out",
    )
    p.add_argument(
        "--algo-kwargs",
        default=None,
        metavar="JSON",
        help="PPO settings that replace agents.train's defaults for every arm (agents.train --algo-kwargs)",
    )
    p.add_argument("--policy-kwargs", default=None, metavar="JSON", help="agents.train --policy-kwargs for every arm")
    p.add_argument(
        "--vec",
        choices=("native", "subproc", "dummy"),
        default="native",
        help="how the training envs run (agents.train --vec; native: one vector env in the job's process)",
    )
    p.add_argument(
        "--robot-model",
        choices=("kinematic", "pybullet"),
        default="kinematic",
        help="training envs' motor model (evaluation always uses PyBullet's)",
    )
    p.add_argument("--eval-episodes", type=int, default=20, help="S11 episodes of the final evaluation")
    p.add_argument("--eval-freq", type=int, default=10_000, help="env steps between learning-curve evaluations")
    p.add_argument("--curve-episodes", type=int, default=5, help="S11 episodes per learning-curve point")
    p.add_argument("--checkpoint-freq", type=int, default=50_000, help="env steps between checkpoints")
    p.add_argument(
        "--out",
        type=Path,
        default=ROOT / "outputs" / "ablation",
        help="output directory (finished jobs there are skipped)",
    )
    p.add_argument("--data-dir", default=os.environ.get("HRI_H36M_DIR"), help="Human3.6M root ($HRI_H36M_DIR)")
    p.add_argument(
        "--motion",
        choices=("h36m", "synthetic"),
        default="h36m",
        help="synthetic: the generated motion instead of Human3.6M (a smoke test, not the ablation)",
    )
    p.add_argument("--copy-to", default=None, help="copy results.md/json and the plot here (e.g. docs/results)")
    p.add_argument(
        "--copy-name",
        default=None,
        help="file stem of the copies (if not given: forecast_ablation, or blind_mimic_ppo for BlindMimic)",
    )
    p.add_argument("--summarize-only", action="store_true", help="only rewrite the summary from finished jobs")
    p.add_argument(
        "--summary-episodes",
        type=int,
        default=None,
        metavar="K",
        help="score every row on the first K evaluation episodes only (the first 20 of 100 are the 20 "
        "of a 20-episode run)",
    )
    group = p.add_argument_group("Ray (pip install -e .[ray])")
    group.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="run the jobs as tasks on this Ray cluster (auto, ray://HOST:10001, or local: one "
        "started in this process)",
    )
    group.add_argument("--ray-cpus-per-job", type=float, default=1, help="CPUs each job's task asks for")
    group.add_argument(
        "--ray-num-cpus",
        type=int,
        default=None,
        help="with --ray local: the CPUs of the cluster started here (if not given: all)",
    )
    return p


def main(argv=None) -> dict:
    p = build_parser()
    args = p.parse_args(argv)
    ray = import_ray(p, local=args.ray == "local") if args.ray and not args.summarize_only else None
    if args.motion == "h36m" and not args.data_dir and not args.summarize_only:
        p.error("no Human3.6M directory: pass --data-dir DIR or set HRI_H36M_DIR")
    if args.motion == "synthetic":
        args.data_dir = None  # the env refuses a data_dir with the generated motion
    try:
        args.extra_env_kwargs = json.loads(args.env_kwargs) if args.env_kwargs else {}
    except ValueError as exc:
        p.error(f"--env-kwargs is not JSON: {exc}")
    if not isinstance(args.extra_env_kwargs, dict):
        p.error(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    import shlex

    given = [a if a != args.data_dir else "DIR" for a in (sys.argv[1:] if argv is None else list(argv))]
    args.command = "python examples/forecast_ablation.py " + " ".join(shlex.quote(a) for a in given)
    if args.data_dir:  # results name the data as DIR, never by this machine's path
        args.command = args.command.replace(str(args.data_dir), "DIR")
    # Every command that added runs to this --out (plain and residual arms may share one).
    previous = args.out / "results.json"
    args.commands = []
    if previous.is_file():
        old = json.loads(previous.read_text())
        args.commands = old.get("commands") or ([old["command"]] if old.get("command") else [])
    if args.command not in args.commands and not (args.summarize_only and args.commands):
        args.commands.append(args.command)  # a summary of runs made elsewhere names its own command
    args.out = args.out.resolve()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.summarize_only:
        summary = summarize(args)
        print((args.out / "results.md").read_text())
        return summary

    start = time.time()
    log(f"ablation: arms {args.arms}, seeds {args.seeds}, {args.timesteps} steps each, out {args.out}")
    if ray is not None:
        run_on_ray(args, ray)
    else:
        run_locally(args)
    summary = summarize(args)
    log(f"ablation done in {time.time() - start:.0f} s")
    print((args.out / "results.md").read_text(), flush=True)
    return summary


def run_locally(args) -> None:
    # The scripted agents first (a few minutes), then PPO seed by seed so that every arm has
    # the same number of seeds whenever the run is stopped.
    for agent, predictor in wanted_scripted(args):
        scripted_job(args, agent, predictor)
    summarize(args)
    for seed in args.seeds:
        for arm in args.arms:
            ppo_job(args, arm, seed)
            summarize(args)


# ----------------------------------------------------------------------------- Ray
#: Read by Ray when it is imported. With it Ray takes 127.0.0.1 as this node's address (as it
#: does on macOS and Windows), and its servers bind there: the GCS, the raylet and its object
#: manager, the driver's and the workers' gRPC servers, the runtime-env agent. Without it they
#: listen on every interface, and ``_node_ip_address="127.0.0.1"`` alone is replaced by the
#: network address.
LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}


def import_ray(parser: argparse.ArgumentParser, local: bool = False):
    """The ``ray`` module, imported only with ``--ray``: it is an optional extra. ``local``: for
    a cluster started here, which must then listen on the loopback interface only."""
    if local:
        os.environ.update(LOOPBACK_ENV)  # inherited by the raylet, the GCS and the workers too
    try:
        import ray
    except ImportError:
        parser.error("--ray needs the ray package: pip install -e .[ray]")
    return ray


@contextlib.contextmanager
def ray_cluster(ray, address: str, num_cpus: int | None = None):
    """Connected to the cluster at ``address`` for the ``with`` body (its ``RayContext``), or,
    for ``local``, to one started here that only this run can use: its servers on 127.0.0.1
    (``import_ray(local=True)`` must have imported ray), and token authentication with a fresh
    random token, in a 0600 file of a private directory removed at shutdown, so that other users
    of this machine, who can reach the loopback ports too, cannot run code through it."""
    if address != "local":
        context = ray.init(address=address)
        try:
            yield context
        finally:
            ray.shutdown()
        return
    private = Path(tempfile.mkdtemp(prefix="forecast_ablation_ray_"))  # mode 0700
    token = private / "auth_token"
    fd = os.open(token, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(secrets.token_hex(32))
    # The path rather than the token itself, which would be in every Ray process's environment.
    auth = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token)}
    saved = {key: os.environ.get(key) for key in auth}
    os.environ.update(auth)
    try:
        context = ray.init(num_cpus=num_cpus, include_dashboard=False, _node_ip_address="127.0.0.1")
        try:
            host = context.address_info["node_ip_address"]
            if not ipaddress.ip_address(host).is_loopback:  # ray imported before LOOPBACK_ENV was set
                raise SystemExit(
                    f"forecast_ablation: error: the local Ray cluster took the address {host}, not "
                    "127.0.0.1, so it would listen on the network; run the script in a fresh "
                    "process (ray must not be imported before it)"
                )
            yield context
        finally:
            ray.shutdown()
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        shutil.rmtree(private, ignore_errors=True)


def _ray_task(kind: str, args, *params) -> list[dict]:
    """The body of one job's Ray task, on a worker: the local job, its records returned."""
    import ray

    records: list[dict] = []
    try:
        (ppo_job if kind == "ppo" else scripted_job)(args, *params, records=records)
    except Exception as exc:  # outside a command (e.g. its JSON unreadable): keep the records before it
        log(f"FAILED {kind} {params}: {type(exc).__name__}: {exc}; going on")
        records.append(
            {
                "job": kind,
                "params": list(params),
                "error": f"{type(exc).__name__}: {exc}"[:4000],
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
            }
        )
    where = {
        "node_id": ray.get_runtime_context().get_node_id(),
        "host": socket.gethostname(),
        "worker_pid": os.getpid(),
    }
    return [{**record, "ray": where} for record in records]


def pending_jobs(args) -> list[tuple[str, str, tuple]]:
    """The jobs not done yet, in the local order, as (label, kind, params); logs the skipped ones."""
    jobs = []
    for agent, predictor in wanted_scripted(args):
        name = scripted_name(agent, predictor)
        if (args.out / "scripted" / f"{name}.json").is_file():
            log(f"skip scripted {name}: exists")
        else:
            jobs.append((f"scripted {name}", "scripted", (agent, predictor)))
    for seed in args.seeds:
        for arm in args.arms:
            if ppo_result(args, arm, seed).is_file():
                log(f"skip {run_prefix(args)}_{arm}/seed{seed}: {ppo_result(args, arm, seed)} exists")
            else:
                jobs.append((f"{run_prefix(args)}_{arm}/seed{seed}", "ppo", (arm, seed)))
    return jobs


def run_on_ray(args, ray) -> None:
    jobs = pending_jobs(args)
    if not jobs:
        log("ray: every job is done; nothing to launch")
        return
    with ray_cluster(ray, args.ray, args.ray_num_cpus):
        if __name__ != "__main__" and __name__ in sys.modules:
            # Imported from a file path (a test, a notebook), this module is no package the workers
            # can import, so its functions travel by value as they do when it runs as a script.
            ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
        # The variable rather than the worker's inherited setting: the job's subprocesses (the
        # learner and its env processes) each get one thread, as in the local runs.
        task = ray.remote(_ray_task).options(
            num_cpus=args.ray_cpus_per_job, runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}}
        )
        pending = {task.remote(kind, args, *params): label for label, kind, params in jobs}
        log(
            f"ray: {len(pending)} jobs launched on {ray.cluster_resources().get('CPU', 0):g} CPUs, "
            f"{args.ray_cpus_per_job:g} per job"
        )
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            label = pending.pop(ref)
            try:
                records = ray.get(ref)
            except Exception as exc:  # Ray could not run the task (a worker or node lost, unpicklable)
                log(f"FAILED ray task {label}: {type(exc).__name__}: {exc}; going on")
                records = [
                    {
                        "job": "ray_task",
                        "label": label,
                        "error": f"{type(exc).__name__}: {exc}"[:4000],
                        "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
                    }
                ]
            for record in records:
                append_record(args.out, {**record, "driver_pid": os.getpid()})
            log(f"ray: {label} finished; {len(pending)} jobs left")
            summarize(args)


if __name__ == "__main__":
    main()

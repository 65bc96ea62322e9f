"""The run directory (:mod:`agents.run_dir`) and the commands that read it: any model path of a
run finds its run (a residual checkpoint scores with its base agent, in ``agents.evaluate`` and
``agents.demonstrate``), ``--env`` comes from the run, older config files read, one writer."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
import torch

import hri_envs  # noqa: F401
from agents import demonstrate, evaluate as evaluate_cli, train as train_cli
from agents.run_dir import RunBusyError, RunConfig, RunDir, TrainArgs, find_model

torch.set_num_threads(1)
ENV = "hri_envs/PepperMimic-v0"


def _restore_sigterm():
    import signal

    previous = signal.getsignal(signal.SIGTERM)
    return lambda: signal.signal(signal.SIGTERM, previous)


@pytest.fixture(scope="module")
def residual_run(tmp_path_factory) -> Path:
    """A residual run over retarget whose correction stays exactly 0 (learning rate 0): every
    model file of it plays the script."""
    out = tmp_path_factory.mktemp("runs") / "residual"
    algo = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "learning_rate": 0.0}
    train_cli.main(
        [
            "--env",
            ENV,
            "--timesteps",
            "128",
            "--out",
            str(out),
            "--predictor",
            "none",
            "--residual",
            "retarget",
            "--n-envs",
            "1",
            "--env-kwargs",
            json.dumps({"episode_steps": 20}),
            "--eval-freq",
            "0",
            "--checkpoint-freq",
            "64",
            "--algo-kwargs",
            json.dumps(algo),
            "--no-progress-bar",
        ]
    )
    return out


def _evaluate(*argv: str) -> dict:
    return evaluate_cli.main(["--episodes", "2", "--no-progress-bar", *argv])


@pytest.mark.slow
def test_a_residual_checkpoint_scores_with_its_base_agent(residual_run, capsys):
    ckpt = residual_run / "checkpoints" / "model_64_steps.zip"
    scored = _evaluate("--env", ENV, "--model", str(ckpt))
    assert "residual policy over retarget" in capsys.readouterr().out
    assert scored["residual"]["agent"] == "retarget" and scored["env_kwargs_source"] == "eval_env_kwargs"
    config = json.loads((residual_run / "config.json").read_text())
    script = _evaluate("--env", ENV, "--agent", "retarget", "--env-kwargs", json.dumps(config["eval_env_kwargs"]))
    assert scored["episode_rewards"] == pytest.approx(script["episode_rewards"], rel=1e-6)
    # the demonstration plays the same checkpoint over the same base agent
    restore = _restore_sigterm()
    try:
        result = demonstrate.main(
            ["--robot", "sim", "--model", str(ckpt), "--duration", "0.4", "--blind-after", "0.2", "--gif", "none"]
        )
    finally:
        restore()
    assert result["steps"] == 10 and "residual policy over retarget" in capsys.readouterr().out


@pytest.mark.slow
def test_evaluate_takes_the_env_from_the_run_and_says_when_another_is_given(residual_run, capsys):
    result = _evaluate("--model", str(residual_run))
    assert result["env_id"] == ENV and result["residual"]["agent"] == "retarget"
    capsys.readouterr()
    other = _evaluate("--model", str(residual_run), "--env", "hri_envs/PepperAnticipate-v0")
    printed = capsys.readouterr().out
    assert (
        f"note: {residual_run / 'model.zip'} was trained on {ENV}; evaluating it on hri_envs/PepperAnticipate-v0"
        in (printed)
    )
    assert other["env_id"] == "hri_envs/PepperAnticipate-v0"
    with pytest.raises(ValueError, match="--env is needed"):
        _evaluate("--agent", "retarget")


@pytest.mark.slow
def test_an_interrupted_runs_directory_gives_its_latest_checkpoint(residual_run, tmp_path, capsys):
    run = tmp_path / "interrupted"
    shutil.copytree(residual_run, run)
    (run / "model.zip").unlink()
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "status": "interrupted"}))
    result = _evaluate("--model", str(run))
    printed = capsys.readouterr().out
    assert f"{run} has no model.zip (status 'interrupted'): using its latest checkpoint" in printed
    assert "checkpoints/model_128_steps.zip (128 steps)" in printed
    assert result["residual"]["agent"] == "retarget"
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="holds no model.zip and no checkpoints"):
        _evaluate("--model", str(empty))


def test_find_model_takes_any_model_path_of_a_run_to_the_run(tmp_path):
    run = RunDir(tmp_path / "run")
    (run.checkpoint_dir).mkdir(parents=True)
    run.write_config(RunConfig(env_id=ENV, algo="ppo", residual={"agent": "retarget", "scale": 0.5}))
    for name in ("model.zip", "best_model.zip", "checkpoints/model_64_steps.zip"):
        (run.path / name).write_bytes(b"zip")
    for given, file in (
        (run.path, run.model_path),
        (run.path / "model", run.model_path),
        (run.best_path, run.best_path),
        (run.checkpoint_path(64), run.checkpoint_path(64)),
    ):
        found = find_model(given)
        assert found.path == file and found.run is not None and found.run.path == run.path
        assert found.config is not None and found.config.env_id == ENV
        assert found.config.residual_settings() == {"agent": "retarget", "scale": 0.5, "base_in_obs": False}
    lone = tmp_path / "lone.zip"
    lone.write_bytes(b"zip")
    assert find_model(lone).run is None and find_model(lone).config_or_empty == RunConfig()


def test_an_older_config_reads_and_keeps_what_this_version_does_not_know(tmp_path):
    older = {
        "command": "python -m agents.train ...",
        "args": {"env": ENV, "timesteps": 64, "out": "x", "n_envs": 2, "removed_flag": True},
        "env_id": ENV,
        "algo": "ppo",
        "env_kwargs": {"episode_steps": 40},
        "algo_kwargs": {"n_steps": 64},
        "policy_kwargs": {},
        "status": "done",
        "timesteps_done": 64,
        "a_future_key": [1, 2],
    }
    run = RunDir(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps(older))
    config = run.read_config()
    assert config is not None and config.residual is None and config.eval_env_kwargs is None
    assert config.args == TrainArgs(env=ENV, timesteps=64, out="x", n_envs=2)
    assert config.extra == {"a_future_key": [1, 2]} and config.resumed == ()
    run.write_config(config)
    again = json.loads((tmp_path / "config.json").read_text())
    assert again["a_future_key"] == [1, 2] and again["env_kwargs"] == {"episode_steps": 40}
    assert run.read_config() == config
    (tmp_path / "config.json").write_text(json.dumps({**older, "env_kwargs": [1]}))
    with pytest.raises(ValueError, match="'env_kwargs' must be a JSON object, got list"):
        run.read_config()


def test_one_writer_at_a_time(tmp_path):
    import subprocess
    import sys

    run = RunDir(tmp_path / "run")
    with run.lock("a test"):
        with pytest.raises(RunBusyError, match=r"is being written by a test \(pid \d+\)"):
            with RunDir(tmp_path / "run").lock():
                pass
        # another process is refused too (flock is per open file, so in-process is not the whole story)
        code = f"from agents.run_dir import RunDir\nwith RunDir({str(run.path)!r}).lock(): pass"
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
        assert proc.returncode != 0 and "is being written by a test" in proc.stderr
    with run.lock():  # released
        pass


def test_a_nan_reward_of_a_demonstration_is_explained(monkeypatch, capsys):
    live = {"steps": 5, "observed_steps": 3, "observed_reward": math.nan, "blind_reward": math.nan}
    live.update(command_hz=25.0, scored=False)
    assert "no recorded motion to score the robot against" in demonstrate.reward_note(live)
    never_blind = {**live, "scored": True, "observed_steps": 5, "observed_reward": 0.5}
    assert "never blinded" in demonstrate.reward_note(never_blind)
    assert demonstrate.reward_note({**live, "scored": True, "observed_reward": 0.5, "blind_reward": 0.4}) is None
    # the command prints the line and the reason under it
    monkeypatch.setattr(demonstrate, "policy_and_settings", lambda args: None)
    monkeypatch.setattr(demonstrate, "_run", lambda args, parts: (live, False))
    restore = _restore_sigterm()
    try:
        demonstrate.main(["--agent", "retarget", "--gif", "none"])
    finally:
        restore()
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-2].startswith("steps=5 observed_reward=nan blind_reward=nan")
    assert lines[-1].startswith("the rewards are nan: the person is live")

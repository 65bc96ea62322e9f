"""``agents.train`` runs you can trust: resuming a finished run, a smaller ``--timesteps``, a full
disk, a corrupt or unreadable data directory, a hostile checkpoint, a busy directory, the
default batch at any ``--n-envs``. Tiny runs (64-256 steps, 40-step episodes)."""

from __future__ import annotations

import errno
import json
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
import torch

import hri_envs  # noqa: F401
from agents import train as train_cli
from agents.common import run_command
from predictors.cli import UsageError

from hostile_models import plant_weights
from recordings import corrupt, make_unreadable, write_dataset

ROOT = Path(__file__).resolve().parent.parent
torch.set_num_threads(1)


def _args(out: Path, timesteps: int | None, *extra: str, env_kwargs: dict | None = None) -> list[str]:
    argv = [
        "--env",
        "hri_envs/PepperMimic-v0",
        "--out",
        str(out),
        "--predictor",
        "none",
        "--env-kwargs",
        json.dumps(env_kwargs or {"episode_steps": 40}),
        "--n-envs",
        "1",
        "--eval-freq",
        "64",
        "--eval-episodes",
        "1",
        "--checkpoint-freq",
        "64",
        "--algo-kwargs",
        json.dumps({"n_steps": 64, "batch_size": 64, "n_epochs": 1}),
        "--no-progress-bar",
        *extra,
    ]
    return argv + (["--timesteps", str(timesteps)] if timesteps is not None else [])


def _command(argv: list[str], capsys) -> tuple[int, list[str]]:
    """agents.train as its command line runs it, in this process: (exit code, stderr's lines)."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        run_command(lambda: train_cli.main(argv), "agents.train")
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    return int(stop.value.code or 0), err


def _resume_args(out: Path, *extra: str) -> list[str]:
    # --env may be left out (the run's); given here, the same tests run on versions that needed it
    return ["--env", "hri_envs/PepperMimic-v0", "--out", str(out), "--resume", "--no-progress-bar", *extra]


@pytest.mark.slow
def test_resuming_a_finished_run_leaves_it_as_it_is_and_a_larger_total_goes_on_from_its_last_update(tmp_path, capsys):
    out = tmp_path / "run"
    train_cli.main(_args(out, 100))  # PPO steps whole rollouts: 128 steps, one update after the last checkpoint
    config = json.loads((out / "config.json").read_text())
    assert config["status"] == "done" and config["timesteps_done"] == 128
    before = {p.name: p.read_bytes() for p in (out / "model.zip", out / "config.json")}
    capsys.readouterr()
    assert train_cli.main(_resume_args(out)) == out / "model.zip"
    printed = capsys.readouterr().out
    assert "has trained 128 steps, which --timesteps 100 does not exceed: nothing to do" in printed
    assert {p.name: p.read_bytes() for p in (out / "model.zip", out / "config.json")} == before
    # more steps: from model.zip (128 steps, the last update), not from the checkpoint at 64
    train_cli.main(_resume_args(out, "--timesteps", "192"))
    printed = capsys.readouterr().out
    assert f"resumed {out / 'model.zip'} at 128 steps" in printed
    assert json.loads((out / "config.json").read_text())["timesteps_done"] == 192


@pytest.mark.slow
def test_a_resume_below_the_steps_done_is_refused_and_a_lower_total_is_said(tmp_path, capsys):
    out = tmp_path / "run"
    train_cli.main(_args(out, 256, "--checkpoint-freq", "64"))
    (out / "model.zip").unlink()  # as if it had been stopped after its checkpoint at 256
    config_path = out / "config.json"
    config = json.loads(config_path.read_text())
    config.update(status="interrupted", timesteps_done=256)
    config["args"]["timesteps"] = 1024
    config_path.write_text(json.dumps(config))
    code, err = _command(_resume_args(out, "--timesteps", "128"), capsys)
    assert code == 2 and len(err) == 1, err
    assert "--timesteps 128: the run in" in err[0] and "has trained 256 steps already" in err[0]
    assert "continue to the run's total, 1024" in err[0]
    train_cli.main(_resume_args(out, "--timesteps", "320"))
    printed = capsys.readouterr().out
    assert "--timesteps 320 lowers the run's total from 1024 steps" in printed
    assert json.loads(config_path.read_text())["timesteps_done"] == 320


@pytest.mark.slow
def test_a_full_disk_is_one_line_leaves_every_earlier_file_whole_and_no_temporary(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    train_cli.main(_args(out, 128, "--eval-freq", "0"))
    kept = {p: p.read_bytes() for p in out.rglob("*.zip")}

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(zipfile.ZipFile, "writestr", full)  # every SB3 model save
    code, err = _command(_resume_args(out, "--timesteps", "256"), capsys)
    monkeypatch.undo()
    assert code == 1 and len(err) == 1, err
    assert err[0].startswith("agents.train: error: No space left on device writing ")
    assert "checkpoints/model_192_steps.zip" in err[0] and "--resume" in err[0]
    assert {p: p.read_bytes() for p in out.rglob("*.zip")} == kept  # nothing lost
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    assert json.loads((out / "config.json").read_text())["status"] == "failed"
    train_cli.main(_resume_args(out, "--timesteps", "256"))  # space again: the run goes on
    assert json.loads((out / "config.json").read_text())["status"] == "done"


@pytest.mark.slow
def test_a_hostile_policy_pth_under_resume_is_one_line_and_runs_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    train_cli.main(_args(out, 64, "--eval-freq", "0"))
    marker = tmp_path / "code_ran"
    for path in [out / "model.zip", *(out / "checkpoints").glob("*.zip")]:
        plant_weights(path, marker)
    code, err = _command(_resume_args(out, "--timesteps", "128"), capsys)
    assert code == 2 and len(err) == 1, err
    assert "refusing to load" in err[0] and "not tensors" in err[0]
    assert not marker.exists()


def _h36m_args(out: Path, data: Path) -> list[str]:
    kwargs = {"episode_steps": 20, "motion": "h36m", "data_dir": str(data), "subjects": [1, 6], "actions": ["walking"]}
    return _args(out, 64, "--eval-freq", "0", env_kwargs=kwargs)


@pytest.mark.slow
def test_a_corrupt_recording_is_found_before_training_and_the_corrected_retry_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HRI_CACHE_DIR", str(tmp_path / "cache"))
    data = tmp_path / "h36m"
    paths = write_dataset(data, subjects=(1, 6), actions=("walking",))
    for path in paths[1:]:  # 3 of the 4 recordings: most draws would still find a good one
        corrupt(path, line=7)
    out = tmp_path / "run"
    code, err = _command(_h36m_args(out, data), capsys)
    assert code == 2 and len(err) == 1, err
    assert f"{paths[1]}, line 7, column 4: 'oops' is not a number" in err[0]
    assert not (out / "config.json").exists()
    write_dataset(data, subjects=(1, 6), actions=("walking",))  # corrected
    train_cli.main(_h36m_args(out, data))
    assert json.loads((out / "config.json").read_text())["status"] == "done"


def test_a_run_that_failed_before_its_first_model_does_not_block_the_retry(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text(json.dumps({"status": "failed", "error": "ValueError: at the first reset"}))
    (out / "tb").mkdir()
    train_cli.main(_args(out, 64, "--eval-freq", "0"))
    assert json.loads((out / "config.json").read_text())["status"] == "done"


@pytest.mark.parametrize("denied", ["root", "subject"])
def test_an_unreadable_data_directory_is_one_line_for_gym_make(tmp_path, monkeypatch, denied):
    import gymnasium as gym

    from hri_envs.motion import DataNotFoundError

    monkeypatch.setenv("HRI_CACHE_DIR", str(tmp_path / "cache"))
    data = tmp_path / "h36m"
    write_dataset(data, subjects=(1,), actions=("walking",))
    folder = data if denied == "root" else data / "S1"
    make_unreadable(monkeypatch, folder)
    with pytest.raises(DataNotFoundError) as caught:
        gym.make("hri_envs/PepperMimic-v0", motion="h36m", data_dir=str(data), subjects=[1], predictor=None)
    message = str(caught.value)
    assert f"{str(folder)!r} exists but cannot be read (Permission denied)" in message and "\n" not in message


@pytest.mark.slow
def test_an_unreadable_data_directory_is_one_line_for_agents_train(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HRI_CACHE_DIR", str(tmp_path / "cache"))
    data = tmp_path / "h36m"
    write_dataset(data, subjects=(1,), actions=("walking",))
    make_unreadable(monkeypatch, data / "S1")
    kwargs = {"motion": "h36m", "data_dir": str(data), "subjects": [1], "actions": ["walking"]}
    argv = _args(tmp_path / "run", 64, env_kwargs=kwargs)
    code, err = _command(argv, capsys)
    assert code == 2 and len(err) == 1, err
    assert "S1' exists but cannot be read (Permission denied)" in err[0]


def test_the_default_ppo_batch_scales_with_n_envs_so_sb3_does_not_warn(tmp_path):
    import warnings

    from agents.common import make_vec_env

    for n_envs, batch in ((32, 512), (4, 64), (1, 16), (3, 48)):
        args = train_cli.parse_args(["--env", "hri_envs/PepperMimic-v0", "--timesteps", "64", "--out", "x"])
        config = train_cli.run_config(args.replace(n_envs=n_envs))
        assert config.algo_kwargs["batch_size"] == batch, n_envs
        assert (config.algo_kwargs["n_steps"] * n_envs) % batch == 0
    # the residual defaults keep their quarter of the rollout too
    residual = train_cli.parse_args(
        ["--env", "hri_envs/PepperMimic-v0", "--timesteps", "64", "--out", "x", "--residual", "retarget"]
    )
    assert train_cli.run_config(residual.replace(n_envs=4)).algo_kwargs["batch_size"] == 128
    assert train_cli.algo_kwargs_for("ppo", 4, {"batch_size": 8})["batch_size"] == 8  # a given batch is kept
    args = train_cli.parse_args(
        ["--env", "hri_envs/PepperMimic-v0", "--timesteps", "64", "--out", str(tmp_path), "--n-envs", "4"]
    )
    args = args.replace(env_kwargs=json.dumps({"episode_steps": 20}), predictor="none")
    config = train_cli.run_config(args)
    venv = make_vec_env(args.env, 4, 0, config.env_kwargs, vec="native")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            train_cli.new_model(args, train_cli.RunDir(tmp_path), venv, config)
    finally:
        venv.close()
    assert not [w for w in caught if "mini-batch" in str(w.message)], [str(w.message) for w in caught]


@pytest.mark.slow
def test_a_second_train_into_a_busy_out_is_refused_in_one_line(tmp_path):
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "agents.train", *_args(out, 10**6, "--eval-freq", "0", "--checkpoint-freq", "0")]
    runs = []
    try:
        for _ in range(2):  # the same command twice, 0.2 s apart
            runs.append(subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
            time.sleep(0.2)
        deadline = time.time() + 90
        while time.time() < deadline and all(run.poll() is None for run in runs):
            time.sleep(0.2)
        refused = [run for run in runs if run.poll() is not None]
        assert len(refused) == 1, "both runs went on training into one directory"
        writer = next(run for run in runs if run is not refused[0])
        while time.time() < deadline and not (out / "config.json").exists():
            time.sleep(0.2)
        time.sleep(1.0)  # stepping, with its signal handlers in place
    finally:
        for run in runs:
            if run.poll() is None:
                run.terminate()  # SIGTERM: it saves a checkpoint and ends
    errors = {run.pid: run.communicate(timeout=120)[1] for run in runs}
    lines = [line for line in errors[refused[0].pid].splitlines() if line.strip() and "Warning" not in line]
    assert refused[0].returncode == 2 and len(lines) == 1, lines
    assert f"agents.train: error: {out} is being written by agents.train (pid {writer.pid})" in lines[0]
    assert writer.returncode == 130, errors[writer.pid][-2000:]
    assert json.loads((out / "config.json").read_text())["status"] == "interrupted"


def test_the_training_arguments_are_needed_unless_resuming(tmp_path):
    with pytest.raises(UsageError, match="--env and --timesteps are needed to start a run"):
        train_cli.main(["--out", str(tmp_path / "r")])
    with pytest.raises(UsageError, match="holds no config.json"):
        train_cli.main(["--out", str(tmp_path / "r"), "--resume"])

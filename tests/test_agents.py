"""Agents: the Dict features extractor, train/evaluate CLIs end to end, the scripted agents.

All on the synthetic motion (no data needed) and short episodes, so the file runs in well
under a minute on two busy cores.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import hri_envs  # noqa: F401
from agents import HRIFeaturesExtractor, evaluate as evaluate_cli, make_agent, train as train_cli

from hostile_models import plant

ROOT = Path(__file__).resolve().parent.parent
torch.set_num_threads(1)  # two shared cores: oversubscribed threads only slow the tests down


def _space(env_id="hri_envs/PepperAnticipate-v0", **kwargs):
    env = gym.make(env_id, **kwargs)
    space = env.observation_space
    env.close()
    return space


@pytest.mark.parametrize("encoder", ["conv", "gru"])
@pytest.mark.parametrize(
    "env_id,kwargs,keys",
    [
        ("hri_envs/PepperAnticipate-v0", {}, {"history", "forecast", "robot"}),
        ("hri_envs/PepperAnticipate-v0", {"predictor": None}, {"history", "robot"}),
        ("hri_envs/PepperBlindMimic-v0", {}, {"history", "forecast", "robot", "observed"}),
    ],
)
@pytest.mark.slow
def test_features_extractor_batch_and_single(encoder, env_id, kwargs, keys):
    space = _space(env_id, **kwargs)
    assert set(space.spaces) == keys
    ext = HRIFeaturesExtractor(space, encoder=encoder)
    assert set(ext.keys) == keys
    space.seed(0)
    samples = [space.sample() for _ in range(5)]
    batch = {k: torch.as_tensor(np.stack([s[k] for s in samples])) for k in keys}
    out = ext(batch)
    assert out.shape == (5, ext.features_dim) and torch.isfinite(out).all()
    single = ext({k: torch.as_tensor(v) for k, v in samples[2].items()})
    assert single.shape == (ext.features_dim,)
    torch.testing.assert_close(single, out[2], rtol=1e-5, atol=1e-5)
    # numpy input works too
    assert ext(samples[0]).shape == (ext.features_dim,)
    with pytest.raises(KeyError):
        ext({k: v for k, v in batch.items() if k != "history"})


@pytest.mark.slow
def test_features_extractor_in_ppo_and_sac():
    from stable_baselines3 import PPO, SAC

    for kwargs in ({}, {"predictor": None}):
        env = gym.make("hri_envs/PepperAnticipate-v0", episode_steps=5, **kwargs)
        pk = dict(features_extractor_class=HRIFeaturesExtractor, features_extractor_kwargs=dict(encoder="gru"))
        for model in (
            PPO("MultiInputPolicy", env, policy_kwargs=pk, n_steps=8, batch_size=8, n_epochs=1),
            SAC("MultiInputPolicy", env, policy_kwargs=pk, buffer_size=100, learning_starts=4, batch_size=4),
        ):
            model.learn(8)
            obs, _ = env.reset(seed=0)
            action, _ = model.predict(obs, deterministic=True)
            assert action.shape == (12,) and np.all(np.abs(action) <= 1)
        env.close()


@pytest.mark.slow
def test_train_then_evaluate_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    env_kwargs = json.dumps({"episode_steps": 40})
    model_path = train_cli.main(
        [
            "--env",
            "hri_envs/PepperAnticipate-v0",
            "--algo",
            "ppo",
            "--timesteps",
            "256",
            "--out",
            str(out),
            "--predictor",
            "zero_velocity",
            "--env-kwargs",
            env_kwargs,
            "--n-envs",
            "2",
            "--seed",
            "3",
            "--eval-freq",
            "128",
            "--eval-episodes",
            "1",
            "--checkpoint-freq",
            "128",
            "--algo-kwargs",
            json.dumps({"n_steps": 64, "batch_size": 64, "n_epochs": 2}),
            "--no-progress-bar",
        ]
    )
    assert model_path == out / "model.zip" and model_path.is_file()
    config = json.loads((out / "config.json").read_text())
    assert config["status"] == "done" and config["timesteps_done"] >= 256
    # the defaults: one native vector env with the kinematic motors; the evaluation on PyBullet's
    assert config["env_kwargs"] == {"episode_steps": 40, "predictor": "zero_velocity", "robot_model": "kinematic"}
    assert config["eval_env_kwargs"]["robot_model"] == "pybullet" and config["args"]["vec"] == "native"
    assert config["algo_kwargs"]["n_steps"] == 64
    evals = np.load(out / "eval" / "evaluations.npz")
    assert len(evals["timesteps"]) >= 1
    assert any((out / "checkpoints").iterdir())
    assert any((out / "tb").rglob("events.out.tfevents*"))
    capsys.readouterr()

    gif = tmp_path / "ep.gif"
    result = evaluate_cli.main(
        [
            "--env",
            "hri_envs/PepperAnticipate-v0",
            "--model",
            str(model_path),
            "--episodes",
            "2",
            "--seed",
            "1",
            "--gif",
            str(gif),
            "--env-kwargs",
            json.dumps({"episode_steps": 10, "render_size": [96, 64]}),
        ]
    )
    printed = capsys.readouterr().out
    last = printed.strip().splitlines()[-1]
    assert f"wrote {gif} (" in printed  # says where the GIF went
    assert last == f"mean_reward={result['mean_reward']:.4f} std={result['std_reward']:.4f} episodes=2"
    assert result["episode_lengths"] == [10, 10]
    assert result["env_kwargs"]["predictor"] == "zero_velocity"  # taken from the model's config
    assert gif.is_file() and gif.stat().st_size > 0


@pytest.mark.slow
def test_evaluate_splits_blind_mimics_reward_into_the_seen_and_the_blind_part(tmp_path, capsys):
    """Every step's reward lands in exactly one part (here 19 seen steps, then 21 blind), and
    the frozen robot scores less once the person is hidden than while it is seen."""
    out = tmp_path / "blind.json"
    evaluate_cli.main(
        [
            "--env",
            "hri_envs/PepperBlindMimic-v0",
            "--agent",
            "forecast_retarget",
            "--predictor",
            "zero_velocity",
            "--episodes",
            "3",
            "--seed",
            "3",
            "--env-kwargs",
            json.dumps({"episode_steps": 40, "observed_s": 0.8}),
            "--json",
            str(out),
            "--no-progress-bar",
        ]
    )
    result = json.loads(out.read_text())
    seen, blind = np.array(result["observed_step_rewards"]), np.array(result["blind_step_rewards"])
    np.testing.assert_allclose(19 * seen + 21 * blind, result["episode_rewards"], rtol=1e-5)
    assert (blind < seen).all() and result["mean_blind_step_reward"] == pytest.approx(blind.mean())
    assert f"once the person is hidden: {blind.mean():.4f}" in capsys.readouterr().out
    mimic = tmp_path / "mimic.json"
    evaluate_cli.main(
        ["--env", "hri_envs/PepperMimic-v0", "--agent", "retarget", "--predictor", "none", "--episodes", "1"]
        + ["--env-kwargs", '{"episode_steps": 20}', "--json", str(mimic), "--no-progress-bar"]
    )
    assert "blind_step_rewards" not in json.loads(mimic.read_text())  # always seen: no split


def test_evaluate_cli_scripted_subprocess(tmp_path):
    out = tmp_path / "r.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "agents.evaluate",
            "--env",
            "hri_envs/PepperMimic-v0",
            "--agent",
            "retarget",
            "--episodes",
            "1",
            "--predictor",
            "none",
            "--env-kwargs",
            '{"episode_steps": 20}',
            "--json",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith("mean_reward=") and last.endswith("episodes=1")
    assert "evaluating: 100%" in proc.stderr and "1/1" in proc.stderr  # the progress bar, even off a terminal
    data = json.loads(out.read_text())
    assert abs(float(last.split()[0].split("=")[1]) - data["mean_reward"]) < 1e-3


def _score(env_id, agent, episodes=2, seed=0, agent_kwargs=None, **env_kwargs):
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make(env_id, episode_steps=50, **env_kwargs))
    env.reset(seed=seed)
    policy = make_agent(agent, env, **(agent_kwargs or {}))
    mean, _ = evaluate_policy(policy, env, n_eval_episodes=episodes, deterministic=True)
    env.close()
    return mean


@pytest.mark.slow
def test_retarget_beats_random_on_mimic():
    retarget = _score("hri_envs/PepperMimic-v0", "retarget")
    random = _score("hri_envs/PepperMimic-v0", "random", agent_kwargs={"seed": 0})
    assert retarget > random + 10, (retarget, random)  # per 50-step episode


@pytest.mark.slow
def test_forecast_retarget_with_oracle_beats_retarget_on_anticipate():
    oracle = _score("hri_envs/PepperAnticipate-v0", "forecast_retarget", predictor="oracle")
    retarget = _score("hri_envs/PepperAnticipate-v0", "retarget", predictor="oracle")
    assert oracle > retarget + 1.0, (oracle, retarget)


def test_scripted_agents_predict_batched_and_single():
    env = gym.make("hri_envs/PepperAnticipate-v0", episode_steps=5)
    obs, _ = env.reset(seed=0)
    batch = {k: np.stack([v, v]) for k, v in obs.items()}
    for name in ("retarget", "forecast_retarget", "random"):
        agent = make_agent(name, env)
        a, state = agent.predict(obs)
        assert a.shape == (12,) and state is None
        b, _ = agent.predict(batch, None, np.ones(2, bool), True)
        assert b.shape == (2, 12)
    assert make_agent("forecast_retarget", env).horizon == 10
    np.testing.assert_allclose(make_agent("forecast_retarget", env).predict(obs)[0], obs["forecast"][9])
    env.close()


def test_scripted_agents_accept_a_vec_env():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: gym.make("hri_envs/PepperAnticipate-v0", predictor="oracle", episode_steps=10)])
    agent = make_agent("forecast_retarget", venv)
    assert agent.horizon == 10
    mean, _ = evaluate_policy(agent, venv, n_eval_episodes=1, warn=False)
    assert 0 < mean <= 10
    venv.close()


def _train_args(out, timesteps=256, *extra):
    return [
        "--env",
        "hri_envs/PepperMimic-v0",
        "--algo",
        "ppo",
        "--timesteps",
        str(timesteps),
        "--out",
        str(out),
        "--predictor",
        "none",
        "--env-kwargs",
        json.dumps({"episode_steps": 40}),
        "--n-envs",
        "1",
        "--eval-freq",
        "128",
        "--eval-episodes",
        "1",
        "--checkpoint-freq",
        "128",
        "--algo-kwargs",
        json.dumps({"n_steps": 64, "batch_size": 64, "n_epochs": 1}),
        "--no-progress-bar",
        *extra,
    ]


@pytest.mark.slow
def test_train_refuses_a_used_directory_and_resumes_from_its_checkpoint(tmp_path):
    out = tmp_path / "run"
    train_cli.main(_train_args(out, 128))
    with pytest.raises(ValueError, match="already holds a run .*--resume .*--overwrite"):
        train_cli.main(_train_args(out, 128))
    with pytest.raises(ValueError, match="no config.json"):
        train_cli.main(_train_args(tmp_path / "empty", 128, "--resume"))
    evals_before = np.load(out / "eval" / "evaluations.npz")["timesteps"].tolist()
    # more steps for the same run: continues from checkpoints/model_128_steps.zip
    train_cli.main(_train_args(out, 256, "--resume"))
    config = json.loads((out / "config.json").read_text())
    assert config["status"] == "done" and config["timesteps_done"] == 256 and len(config["resumed"]) == 1
    evals_after = np.load(out / "eval" / "evaluations.npz")["timesteps"].tolist()
    assert evals_after[: len(evals_before)] == evals_before and evals_after[-1] == 256
    train_cli.main(_train_args(out, 128, "--overwrite"))
    assert json.loads((out / "config.json").read_text())["timesteps_done"] == 128


@pytest.mark.slow
def test_train_sigint_writes_a_checkpoint_and_the_status(tmp_path):
    import signal
    import time

    out = tmp_path / "run"
    args = _train_args(out, 100000)
    args[args.index("--checkpoint-freq") + 1] = "0"
    proc = subprocess.Popen(
        [sys.executable, "-m", "agents.train", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while time.time() < deadline and not (out / "eval" / "evaluations.npz").exists():
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr[-2000:]
    config = json.loads((out / "config.json").read_text())
    assert config["status"] == "interrupted" and 0 < config["timesteps_done"] < 100000
    ckpt = out / "checkpoints" / f"model_{config['timesteps_done']}_steps.zip"
    assert ckpt.is_file() and "--resume" in stdout


@pytest.mark.parametrize(
    "argv, words",
    [
        (
            ["--env", "hri_envs/PepperMimc-v0"],
            "unknown env id 'hri_envs/PepperMimc-v0'; did you mean 'hri_envs/PepperMimic-v0'",
        ),
        (["--env", "hri_envs/PepperMimic-v0", "--predictor", "nope"], "nope"),
        (["--env", "hri_envs/PepperMimic-v0", "--env-kwargs", '{"histroy_len": 3}'], "histroy_len"),
    ],
)
@pytest.mark.slow
def test_train_errors_while_making_subprocess_envs_are_one_line(tmp_path, argv, words):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "agents.train",
            *argv,
            "--timesteps",
            "64",
            "--n-envs",
            "2",
            "--out",
            str(tmp_path / "r"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = [
        line
        for line in proc.stderr.splitlines()
        if line.strip() and "Warning" not in line and not line.startswith("  ")
    ]
    assert len(lines) == 1 and words in lines[0], proc.stderr


@pytest.mark.slow
def test_evaluate_says_in_words_what_does_not_match(tmp_path):
    out = tmp_path / "run"
    train_cli.main(_train_args(out, 64, "--eval-freq", "0"))
    run = lambda *a: subprocess.run(
        [sys.executable, "-m", "agents.evaluate", "--episodes", "1", *a],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    proc = run("--env", "hri_envs/PepperBlindMimic-v0", "--model", str(out))  # a directory is accepted
    assert proc.returncode == 2 and "gives 'observed' (1,), which the model was not trained on" in proc.stderr
    proc = run("--env", "hri_envs/PepperMimic-v0", "--model", str(out), "--env-kwargs", '{"history_len": 5}')
    assert proc.returncode == 2 and "'history' is (5, 12) in hri_envs/PepperMimic-v0" in proc.stderr
    assert "but (10, 12) for the model" in proc.stderr
    (out / "config.json").write_text('{"algo": "ppo",\n  oops}')
    proc = run("--env", "hri_envs/PepperMimic-v0", "--model", str(out / "model.zip"))
    assert proc.returncode == 2 and f"{out / 'config.json'}: not valid JSON (line 2" in proc.stderr
    proc = run("--env", "hri_envs/NoSuch-v0", "--agent", "retarget")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_blind_mimic_without_a_forecaster_through_the_clis(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "agents.evaluate",
            "--env",
            "hri_envs/PepperBlindMimic-v0",
            "--agent",
            "retarget",
            "--predictor",
            "none",
            "--episodes",
            "1",
            "--env-kwargs",
            '{"episode_steps": 60}',
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1].endswith("episodes=1")


@pytest.mark.slow
def test_forecast_ablation_records_the_command_it_was_given(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "examples/forecast_ablation.py",
            "--summarize-only",
            "--timesteps",
            "777",
            "--out",
            str(tmp_path / "abl"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (
        "\n    python examples/forecast_ablation.py --summarize-only --timesteps 777 --out"
        in (tmp_path / "abl" / "results.md").read_text()
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "HRI_H36M_DIR"}
    proc = subprocess.run(
        [sys.executable, "examples/forecast_ablation.py", "--out", str(tmp_path / "abl")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 2 and "pass --data-dir DIR or set HRI_H36M_DIR" in proc.stderr


def test_no_tracked_file_names_a_machine_path():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    offenders = []
    for name in out.stdout.split():
        path = ROOT / name
        if (
            path.suffix in (".py", ".md", ".json", ".toml", ".txt")
            and path.is_file()
            and name != "tests/test_agents.py"
        ):
            text = path.read_text(errors="ignore")
            if "/work/shared" in text or "/work/main" in text or "/home/" in text:
                offenders.append(name)
    assert offenders == []


def test_native_vec_env_trains_ppo_and_matches_sb3s_vec_env_contract(tmp_path):
    """``--vec native``: the N envs are one native vector env behind SB3's VecEnv interface
    (same-step autoreset, terminal observations and episode statistics), trained with the
    kinematic motor model and evaluated on PyBullet's."""
    from stable_baselines3.common.evaluation import evaluate_policy

    from agents.common import make_vec_env
    from agents.vec_env import NativeVecEnv

    venv = make_vec_env("hri_envs/PepperMimic-v0", 4, 7, {"episode_steps": 6, "robot_model": "kinematic"}, vec="native")
    assert isinstance(venv.venv, NativeVecEnv) and venv.num_envs == 4
    obs = venv.reset()
    assert obs["history"].shape == (4, 10, 12)
    for _ in range(6):
        obs, rewards, dones, infos = venv.step(np.zeros((4, 12), np.float32))
    assert dones.all() and all(info["TimeLimit.truncated"] for info in infos)
    assert all(info["terminal_observation"]["history"].shape == (10, 12) for info in infos)
    assert all(info["episode"]["l"] == 6 for info in infos)
    assert [info["frame"] for info in infos] == [49] * 4  # the new episodes' first frames
    agent = make_agent("retarget", venv)  # the settings reach agents through get_attr
    mean, _ = evaluate_policy(agent, venv, n_eval_episodes=4, warn=False)
    assert 4.0 < mean <= 6.0
    venv.close()

    out = tmp_path / "native"
    train_cli.main(
        [
            "--env",
            "hri_envs/PepperMimic-v0",
            "--algo",
            "ppo",
            "--timesteps",
            "256",
            "--out",
            str(out),
            "--predictor",
            "zero_velocity",
            "--vec",
            "native",
            "--n-envs",
            "4",
            "--env-kwargs",
            json.dumps({"episode_steps": 20, "robot_model": "kinematic"}),
            "--eval-env-kwargs",
            json.dumps({"robot_model": "pybullet"}),
            "--eval-freq",
            "128",
            "--eval-episodes",
            "1",
            "--checkpoint-freq",
            "0",
            "--algo-kwargs",
            json.dumps({"n_steps": 32, "batch_size": 64, "n_epochs": 1}),
            "--no-progress-bar",
        ]
    )
    config = json.loads((out / "config.json").read_text())
    assert config["status"] == "done" and config["timesteps_done"] >= 256 and config["args"]["vec"] == "native"
    assert len(np.load(out / "eval" / "evaluations.npz")["timesteps"]) >= 1


@pytest.mark.slow
def test_native_vector_envs_split_over_worker_processes_replay_the_same_episodes():
    """Two worker processes of 2 episodes each step what one native vector env of 4 steps
    (episode i seeded seed + i wherever it runs), terminal observations included."""
    from agents.common import make_vec_env
    from agents.vec_env import SubprocNativeVecEnv

    kwargs = {"episode_steps": 4, "robot_model": "kinematic", "predictor": "constant_velocity"}
    one = make_vec_env("hri_envs/PepperAnticipate-v0", 4, 3, kwargs, vec="native")
    split = make_vec_env("hri_envs/PepperAnticipate-v0", 4, 3, kwargs, vec="native", workers=2)
    try:
        assert isinstance(split.venv, SubprocNativeVecEnv)
        a, b = one.reset(), split.reset()
        assert all(np.array_equal(a[k], b[k]) for k in a)
        rng = np.random.default_rng(0)
        for _ in range(6):  # across an autoreset
            actions = rng.uniform(-1, 1, (4, 12)).astype(np.float32)
            (oa, ra, da, ia), (ob, rb, db, ib) = one.step(actions), split.step(actions)
            assert all(np.array_equal(oa[k], ob[k]) for k in oa)
            assert np.array_equal(ra, rb) and np.array_equal(da, db)
            for x, y in zip(ia, ib):
                if "terminal_observation" in x:
                    assert np.array_equal(x["terminal_observation"]["history"], y["terminal_observation"]["history"])
        assert split.get_attr("horizon") == [10] * 4
    finally:
        one.close()
        split.close()
    with pytest.raises(ValueError, match="workers must be in"):
        SubprocNativeVecEnv("hri_envs/PepperMimic-v0", 2, 3)


def _descendants(pid: int) -> dict[int, int]:
    """{descendant pid: depth} of a process, from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, frontier, depth = {}, [pid], 0
    while frontier:
        depth += 1
        frontier = [c for p in frontier for c in children.get(p, [])]
        found.update({c: depth for c in frontier})
    return found


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the worker processes through /proc")
@pytest.mark.slow
def test_train_a_dead_worker_is_one_line_a_checkpoint_and_a_final_status(tmp_path):
    import os
    import signal
    import time

    out = tmp_path / "run"
    args = _train_args(out, 10**6, "--vec", "native", "--workers", "2")
    args[args.index("--n-envs") + 1] = "2"
    args[args.index("--checkpoint-freq") + 1] = "0"
    args[args.index("--eval-freq") + 1] = "0"
    proc = subprocess.Popen(
        [sys.executable, "-m", "agents.train", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (out / "config.json").exists():
            time.sleep(0.2)
        time.sleep(2)  # stepping by now
        # the workers are the forkserver's children: two levels below the trainer
        workers = sorted(p for p, depth in _descendants(proc.pid).items() if depth == 2)
        assert len(workers) >= 2, workers
        os.kill(workers[0], signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, stderr[-3000:]
    lines = [
        line for line in stderr.splitlines() if line.strip() and "Warning" not in line and not line.startswith(" ")
    ]
    assert len(lines) == 1 and "env worker" in lines[0] and "died (killed by signal 9)" in lines[0], stderr[-3000:]
    config = json.loads((out / "config.json").read_text())
    assert config["status"] == "failed" and "env worker" in config["error"]
    assert 0 < config["timesteps_done"] < 10**6
    assert (out / "checkpoints" / f"model_{config['timesteps_done']}_steps.zip").is_file()


def test_evaluate_a_model_on_the_runs_held_out_settings_by_default(tmp_path, capsys):
    out = tmp_path / "run"
    args = _train_args(out, 64, "--eval-freq", "0", "--eval-env-kwargs", json.dumps({"episode_steps": 7}))
    train_cli.main(args)
    capsys.readouterr()
    common = ["--env", "hri_envs/PepperMimic-v0", "--model", str(out), "--episodes", "1", "--no-progress-bar"]
    held_out = evaluate_cli.main(common + ["--json", str(tmp_path / "e.json")])
    printed = capsys.readouterr().out
    assert held_out["episode_lengths"] == [7] and held_out["env_kwargs"]["robot_model"] == "pybullet"
    assert "evaluating on the run's eval_env_kwargs" in printed and '"episode_steps": 7' in printed
    assert json.loads((tmp_path / "e.json").read_text())["env_kwargs_source"] == "eval_env_kwargs"
    training = evaluate_cli.main(common + ["--run-kwargs", "train"])
    assert training["episode_lengths"] == [40] and training["env_kwargs_source"] == "env_kwargs"
    assert training["env_kwargs"]["robot_model"] == "kinematic"


@pytest.mark.slow
def test_train_files_are_renamed_into_place_and_resume_skips_a_truncated_checkpoint(tmp_path, capsys, monkeypatch):
    import os

    out = tmp_path / "run"
    renamed: list[str] = []
    real_replace = os.replace

    def replace(src, dst, *a, **k):
        renamed.append(Path(dst).name)
        return real_replace(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", replace)
    train_cli.main(_train_args(out, 256))
    monkeypatch.undo()
    assert {"model_128_steps.zip", "model_256_steps.zip", "model.zip", "best_model.zip", "evaluations.npz"} <= set(
        renamed
    ), renamed
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    newest = out / "checkpoints" / "model_256_steps.zip"
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])  # a kill in the middle of a write
    (out / "model.zip").unlink()  # as if the run had been killed there, before its final model
    capsys.readouterr()
    train_cli.main(_train_args(out, 384, "--resume"))
    captured = capsys.readouterr()
    assert f"skipping {newest}" in captured.err and "truncated" in captured.err
    assert f"resumed {out / 'checkpoints' / 'model_128_steps.zip'} at 128 steps" in captured.out
    config = json.loads((out / "config.json").read_text())
    assert config["status"] == "done" and config["timesteps_done"] == 384
    # steps/s counts the 256 steps this process stepped, not the 128 of the first run
    assert config["timesteps_this_process"] == 256
    # the rate counts this process's 256 steps, not the run's 384: wall_s is rounded to 0.1 s, so
    # the steps it implies are known to within half that step's worth
    implied = config["steps_per_s"] * config["wall_s"]
    assert abs(implied - 256) <= 0.05 * config["steps_per_s"] + 1, (config["steps_per_s"], config["wall_s"])
    assert "over the 256 steps of this process" in captured.out


@pytest.mark.slow
def test_train_a_truncated_evaluation_history_is_one_line_and_keeps_the_status(tmp_path):
    out = tmp_path / "run"
    train_cli.main(_train_args(out, 128))
    before = (out / "config.json").read_text()
    evals = out / "eval" / "evaluations.npz"
    evals.write_bytes(evals.read_bytes()[:100])
    proc = subprocess.run(
        [sys.executable, "-m", "agents.train", *_train_args(out, 256, "--resume")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip() and "Warning" not in line]
    assert len(lines) == 1 and f"agents.train: error: {evals} is truncated" in lines[0], proc.stderr
    # the failed resume left the finished run's config as it was
    assert (out / "config.json").read_text() == before and json.loads(before)["status"] == "done"


def test_train_a_run_that_fails_at_its_start_does_not_block_its_retry(tmp_path):
    out = tmp_path / "run"
    args = _train_args(out, 64, "--eval-freq", "0")
    bad = list(args)
    bad[bad.index("--predictor") + 1] = "nope"
    with pytest.raises((ValueError, KeyError), match="nope"):
        train_cli.main(bad)
    assert not (out / "config.json").exists()
    train_cli.main(args)  # the corrected command
    assert json.loads((out / "config.json").read_text())["status"] == "done"


@pytest.mark.slow
def test_loading_a_model_never_unpickles_and_a_zip_that_needs_it_is_refused(tmp_path):
    out = tmp_path / "run"
    train_cli.main(_train_args(out, 128, "--eval-freq", "0"))
    marker = tmp_path / "code_ran"
    evaluate = lambda *a: subprocess.run(
        [sys.executable, "-m", "agents.evaluate", "--env", "hri_envs/PepperMimic-v0", "--episodes", "1", *a],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    # a schedule is replaced by the run's own: the planted code never runs, and the model still scores
    plant(out / "model.zip", "lr_schedule", marker)
    proc = evaluate("--model", str(out), "--run-kwargs", "train")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not marker.exists()
    # --resume reads its checkpoint the same way
    plant(out / "checkpoints" / "model_128_steps.zip", "lr_schedule", marker)
    train_cli.main(_train_args(out, 192, "--resume", "--eval-freq", "0"))
    assert not marker.exists()
    # an entry nothing can stand in for is refused in one sentence, unless the file is trusted
    plant(out / "model.zip", "something_else", marker)
    proc = evaluate("--model", str(out), "--run-kwargs", "train")
    assert proc.returncode == 2 and not marker.exists()
    assert "refusing to load" in proc.stderr and "something_else" in proc.stderr and "--trust-model-file" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    proc = evaluate("--model", str(out), "--run-kwargs", "train", "--trust-model-file")
    assert proc.returncode == 0 and marker.exists()


@pytest.mark.parametrize(
    "flag, value, words",
    [
        ("--workers", "0", "agents.train: error: --workers must be in [1, --n-envs=1]"),
        ("--timesteps", "0", "agents.train: error: --timesteps must be >= 1, got 0"),
    ],
)
@pytest.mark.slow
def test_train_bad_counts_exit_2_with_the_prefix(tmp_path, flag, value, words):
    args = _train_args(tmp_path / "r", 64)
    if flag in args:
        args[args.index(flag) + 1] = value
    else:
        args += [flag, value]
    proc = subprocess.run(
        [sys.executable, "-m", "agents.train", *args], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2 and words in proc.stderr, proc.stderr


@pytest.mark.slow
def test_train_accepts_the_data_dir_its_missing_data_hint_names(tmp_path):
    env = {k: v for k, v in __import__("os").environ.items() if k != "HRI_H36M_DIR"}
    args = _train_args(tmp_path / "r", 64)
    args[args.index("--env-kwargs") + 1] = json.dumps({"motion": "h36m", "episode_steps": 40})
    proc = subprocess.run(
        [sys.executable, "-m", "agents.train", *args], cwd=ROOT, capture_output=True, text=True, timeout=120, env=env
    )
    assert proc.returncode == 2 and "--data-dir DIR" in proc.stderr  # the hint names the flag ...
    missing = tmp_path / "no_such_h36m"
    proc = subprocess.run(
        [sys.executable, "-m", "agents.train", *args, "--data-dir", str(missing)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    # ... and the flag exists: the error is now about the directory it was given
    assert proc.returncode == 2 and "unrecognized arguments" not in proc.stderr and str(missing) in proc.stderr


def test_the_makefile_install_shows_pips_progress():
    """``make demo`` installs for about 90 s on a fresh machine: pip's own progress, not silence."""
    pip_lines = [line for line in (ROOT / "Makefile").read_text().splitlines() if "pip install" in line]
    assert len(pip_lines) >= 2 and not [line for line in pip_lines if " -q" in line or "--quiet" in line]

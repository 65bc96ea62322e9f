"""Residual policies (:mod:`agents.residual`, ``agents.train --residual AGENT``): the action rule,
the three wrappers on every kind of env agents.train makes, a zero correction reproducing the
base agent's score exactly, and a residual run that trains, resumes and is evaluated."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hri_envs  # noqa: F401
from agents import evaluate as evaluate_cli, make_agent, train as train_cli
from agents.common import make_vec_env
from agents.residual import (
    BASE_KEY,
    DEFAULT_SCALE,
    ResidualVectorWrapper,
    ResidualWrapper,
    VecResidual,
    residual_action,
    zero_initial_correction,
)
from agents.train import DEFAULT_ALGO_KWARGS, RESIDUAL_PPO_KWARGS

ROOT = Path(__file__).resolve().parents[1]
ENV = "hri_envs/PepperAnticipate-v0"
#: cheap, deterministic episodes: numpy motors and a forecaster without weights (whose forecast
#: differs from the last pose, so the two bases act differently)
KW = {"predictor": "constant_velocity", "robot_model": "kinematic", "episode_steps": 12}


def _motion() -> dict:
    """Real S11 episodes when the recordings are here, else the generated motion."""
    raw = os.environ.get("HRI_H36M_DIR")
    if raw and Path(raw).is_dir():
        return {"motion": "h36m", "subjects": [11], "data_dir": raw}
    return {}


def test_the_action_rule_clips_the_correction_and_the_sum():
    base = np.array([[0.9, -0.2, 0.0]], np.float32)
    out = residual_action(base, np.array([[1.0, 3.0, -0.5]]), 0.5)
    np.testing.assert_array_equal(out, np.array([[1.0, 0.3, -0.25]], np.float32))
    assert out.dtype == np.float32
    np.testing.assert_array_equal(residual_action(base, np.zeros((1, 3)), DEFAULT_SCALE), base)


def _twin_steps(wrapped_reset, wrapped_step, plain_reset, plain_step, base_of, n, steps=16, scale=DEFAULT_SCALE):
    """Step a residual env with random corrections and a plain twin (same seeds) with the
    actions the rule gives from the twin's own observations: they must stay identical."""
    rng = np.random.default_rng(1)
    a, b = wrapped_reset(), plain_reset()
    for _ in range(steps):  # past the end of the 12-step episodes: across an autoreset
        assert all(np.array_equal(a[k], b[k]) for k in b)
        correction = rng.uniform(-1.5, 1.5, (n, 12)).astype(np.float32)
        ra, a = wrapped_step(correction)
        rb, b = plain_step(residual_action(base_of(b), correction, scale))
        np.testing.assert_array_equal(ra, rb)


def test_the_gymnasium_wrapper_sends_the_rules_action():
    wrapped = ResidualWrapper(gym.make(ENV, **KW), "forecast_retarget")
    plain = gym.make(ENV, **KW)
    agent = make_agent("forecast_retarget", plain)

    def step(env):
        def go(action):
            obs, reward, terminated, truncated, _ = env.step(action[0])
            if terminated or truncated:
                obs, _ = env.reset()
            return np.array([reward]), obs

        return go

    _twin_steps(
        lambda: wrapped.reset(seed=3)[0],
        step(wrapped),
        lambda: plain.reset(seed=3)[0],
        step(plain),
        lambda obs: agent.predict(obs)[0][None],
        1,
    )
    wrapped.close()
    plain.close()


def test_the_vector_wrapper_batches_the_base_and_observes_it_on_request():
    def make():
        return gym.make_vec(ENV, num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode="same_step", **KW)

    wrapped, plain = ResidualVectorWrapper(make(), "forecast_retarget"), make()
    agent = make_agent("forecast_retarget", plain)
    assert agent.horizon == 10  # the settings reach the agent through the vector env

    def step(env):
        def go(actions):
            obs, rewards, *_ = env.step(actions)
            return rewards, obs

        return go

    _twin_steps(
        lambda: wrapped.reset(seed=5)[0],
        step(wrapped),
        lambda: plain.reset(seed=5)[0],
        step(plain),
        lambda obs: agent.predict(obs)[0],
        3,
    )
    wrapped.close()
    plain.close()

    seen = ResidualVectorWrapper(make(), "retarget", base_in_obs=True)
    assert seen.single_observation_space[BASE_KEY].shape == (12,)
    assert seen.observation_space[BASE_KEY].shape == (3, 12)
    obs, _ = seen.reset(seed=0)
    np.testing.assert_array_equal(obs[BASE_KEY], obs["history"][:, -1])
    for _ in range(KW["episode_steps"]):
        obs, _, _, truncated, infos = seen.step(np.zeros((3, 12), np.float32))
    assert truncated.all()
    for last in infos["final_obs"]:  # a finished episode's last observation in the policy's form
        np.testing.assert_array_equal(last[BASE_KEY], last["history"][-1])
    seen.close()


@pytest.mark.parametrize("vec, workers", [("dummy", 1), ("native", 1), ("native", 2), ("subproc", 1)])
@pytest.mark.slow
def test_the_vec_env_wrapper_on_every_kind_of_env_agents_train_makes(vec, workers):
    n = 2
    wrapped = VecResidual(make_vec_env(ENV, n, 4, KW, vec=vec, workers=workers), "forecast_retarget")
    plain = make_vec_env(ENV, n, 4, KW, vec=vec, workers=workers)
    agent = make_agent("forecast_retarget", plain)
    try:

        def step(venv):
            def go(actions):
                obs, rewards, _, _ = venv.step(actions)
                return rewards, obs

            return go

        _twin_steps(wrapped.reset, step(wrapped), plain.reset, step(plain), lambda obs: agent.predict(obs)[0], n)
    finally:
        wrapped.close()
        plain.close()


def test_the_vec_env_wrapper_shows_the_base_in_terminal_observations():
    venv = VecResidual(make_vec_env(ENV, 2, 0, KW, vec="native"), "forecast_retarget", base_in_obs=True)
    try:
        obs = venv.reset()
        np.testing.assert_array_equal(obs[BASE_KEY], obs["forecast"][:, 9])
        for _ in range(KW["episode_steps"]):
            obs, _, dones, infos = venv.step(np.zeros((2, 12), np.float32))
        assert dones.all()
        for info in infos:  # PPO bootstraps a truncated episode's value from this observation
            last = info["terminal_observation"]
            np.testing.assert_array_equal(last[BASE_KEY], last["forecast"][9])
    finally:
        venv.close()


def test_bad_bases_are_refused_with_the_known_ones():
    env = gym.make(ENV, **KW)
    with pytest.raises(ValueError, match="known: retarget, forecast_retarget"):
        ResidualWrapper(env, "nope")
    with pytest.raises(ValueError, match="not a function of the observation"):
        ResidualWrapper(env, "random")
    with pytest.raises(ValueError, match=r"\(0, 2\]"):
        ResidualWrapper(env, "retarget", scale=0.0)
    with pytest.raises(ValueError, match="needs an env with a predictor"):
        ResidualWrapper(gym.make(ENV, **{**KW, "predictor": None}), "forecast_retarget")
    env.close()


@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("base", ["retarget", "forecast_retarget"])
@pytest.mark.slow
def test_an_untrained_residual_policy_reproduces_its_base_agent_exactly(algo, base):
    """Same episodes (one env, seed 0), deterministic actions: the zero correction gives the
    script's episode rewards to the last bit."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.evaluation import evaluate_policy

    from agents.features import HRIFeaturesExtractor

    kwargs = {**KW, "episode_steps": 30, **_motion()}
    scripted_env = make_vec_env(ENV, 1, 0, kwargs, vec="dummy")
    script, _ = evaluate_policy(
        make_agent(base, scripted_env), scripted_env, n_eval_episodes=3, return_episode_rewards=True, warn=False
    )
    scripted_env.close()
    venv = VecResidual(make_vec_env(ENV, 1, 0, kwargs, vec="dummy"), base)
    cls = {"ppo": PPO, "sac": SAC}[algo]
    extra = {"buffer_size": 1000} if algo == "sac" else {}
    model = cls(
        "MultiInputPolicy",
        venv,
        policy_kwargs={"features_extractor_class": HRIFeaturesExtractor},
        seed=0,
        device="cpu",
        **extra,
    )
    zero_initial_correction(model)
    residual, _ = evaluate_policy(model, venv, n_eval_episodes=3, return_episode_rewards=True, warn=False)
    venv.close()
    assert residual == script, (residual, script)
    print(algo, base, "residual", residual, "script", script)
    assert all(r > 0 for r in script)


def _residual_args(out, timesteps, *extra):
    return [
        "--env",
        ENV,
        "--timesteps",
        str(timesteps),
        "--out",
        str(out),
        "--predictor",
        "constant_velocity",
        "--residual",
        "forecast_retarget",
        "--vec",
        "native",
        "--n-envs",
        "4",
        "--env-kwargs",
        json.dumps({"episode_steps": 20, **_motion()}),
        # kinematic motors in the evaluation env too: quick, and what evaluate is compared on
        "--eval-env-kwargs",
        json.dumps({"robot_model": "kinematic"}),
        "--eval-freq",
        "128",
        "--eval-episodes",
        "2",
        "--checkpoint-freq",
        "128",
        "--no-progress-bar",
        *extra,
    ]


def _evaluate(tmp_path, name, *argv) -> dict:
    out = tmp_path / f"{name}.json"
    evaluate_cli.main(["--env", ENV, "--episodes", "3", "--seed", "0", "--no-progress-bar", "--json", str(out), *argv])
    return json.loads(out.read_text())


@pytest.mark.slow
def test_a_zero_correction_through_the_clis_scores_what_the_script_scores(tmp_path):
    """A residual run whose learning rate is 0 keeps its zero correction; evaluated from its
    model file (the base agent re-applied from config.json), it gives the scripted agent's
    episode rewards exactly, in training's evaluations too."""
    run = tmp_path / "zero"
    train_cli.main(
        _residual_args(run, 256, "--algo-kwargs", json.dumps({"n_steps": 32, "batch_size": 64, "learning_rate": 0.0}))
    )
    config = json.loads((run / "config.json").read_text())
    assert config["residual"]["agent"] == "forecast_retarget" and config["residual"]["scale"] == DEFAULT_SCALE
    # an evaluation seed other than the training seed: loading a model must not re-seed the episodes
    model = _evaluate(tmp_path, "model", "--model", str(run / "model.zip"), "--seed", "5")
    script = _evaluate(
        tmp_path,
        "script",
        "--agent",
        "forecast_retarget",
        "--env-kwargs",
        json.dumps(config["eval_env_kwargs"]),
        "--seed",
        "5",
    )
    assert model["residual"]["agent"] == "forecast_retarget"
    assert model["env_kwargs"] == script["env_kwargs"]
    assert model["episode_rewards"] == script["episode_rewards"], (model, script)
    print("zero correction", model["episode_rewards"], "script", script["episode_rewards"])
    # the evaluation callback (seed + 1000, the same 2 episodes every time) saw the script's score
    evals = np.load(run / "eval" / "evaluations.npz")["results"]
    again = _evaluate(
        tmp_path,
        "script1000",
        "--agent",
        "forecast_retarget",
        "--episodes",
        "2",
        "--seed",
        "1000",
        "--env-kwargs",
        json.dumps(config["eval_env_kwargs"]),
    )
    assert all(row.tolist() == again["episode_rewards"] for row in evals)


@pytest.mark.slow
def test_residual_ppo_trains_resumes_and_evaluates(tmp_path):
    import torch
    from stable_baselines3 import PPO

    from agents.model_files import load_model

    run = tmp_path / "run"
    algo = ["--algo-kwargs", json.dumps({"n_steps": 32, "batch_size": 64, "n_epochs": 2})]
    train_cli.main(_residual_args(run, 256, *algo))
    config = json.loads((run / "config.json").read_text())
    assert config["status"] == "done" and config["args"]["residual"] == "forecast_retarget"
    # a residual run takes the residual PPO defaults where --algo-kwargs says nothing
    assert config["algo_kwargs"] == {
        **DEFAULT_ALGO_KWARGS["ppo"],
        **RESIDUAL_PPO_KWARGS,
        "n_steps": 32,
        "batch_size": 64,
        "n_epochs": 2,
    }
    assert config["algo_kwargs"]["gamma"] == 0.5 != DEFAULT_ALGO_KWARGS["ppo"]["gamma"]
    venv = VecResidual(make_vec_env(ENV, 1, 0, config["eval_env_kwargs"], vec="dummy"), "forecast_retarget")
    model = load_model(PPO, run / "model.zip", venv, config)  # no unpickling
    weight = model.policy.action_net.weight
    assert torch.count_nonzero(weight) > 0  # it learned a correction from zero
    venv.close()
    # --resume takes the base agent from the run's config.json, not from the command
    train_cli.main(["--env", ENV, "--timesteps", "384", "--out", str(run), "--resume", "--no-progress-bar"])
    config = json.loads((run / "config.json").read_text())
    assert (
        config["status"] == "done"
        and config["timesteps_done"] == 384
        and config["residual"]["agent"] == ("forecast_retarget")
    )
    result = _evaluate(tmp_path, "trained", "--model", str(run))
    assert result["residual"]["agent"] == "forecast_retarget" and len(result["episode_rewards"]) == 3
    assert all(0 < r <= 20 for r in result["episode_rewards"])


@pytest.mark.parametrize(
    "flags, words",
    [
        (["--residual", "nope"], "known: retarget, forecast_retarget"),
        (["--residual", "forecast_retarget", "--residual-scale", "3"], "--residual-scale must be in"),
        (["--residual", "forecast_retarget", "--predictor", "none"], "needs an env with a predictor"),
    ],
)
@pytest.mark.slow
def test_train_bad_residual_flags_are_one_line_exit_2(tmp_path, flags, words):
    out = tmp_path / "bad"
    argv = ["--env", ENV, "--timesteps", "64", "--out", str(out), "--n-envs", "1", "--eval-freq", "0", *flags]
    proc = subprocess.run(
        [sys.executable, "-m", "agents.train", *argv], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("agents.train: error: ") and words in lines[-1], proc.stderr
    assert not (out / "config.json").exists()  # nothing blocks the corrected retry

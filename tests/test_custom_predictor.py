"""A third-party predictor, as examples/custom_predictor ships it, used inside the envs."""

import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hri_envs  # noqa: F401
from hri_envs import forecasting

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "custom_predictor"


@pytest.fixture()
def installed_example(tmp_path, monkeypatch):
    """The example package made importable and its entry point visible, as `pip install`
    would leave them, for this process and for any child process (PYTHONPATH)."""
    site = tmp_path / "site"
    dist = site / "hri_custom_predictor-0.1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: hri-custom-predictor\nVersion: 0.1.0\n")
    # The same entry point line as the example's own pyproject.toml.
    line = next(l for l in (EXAMPLE / "pyproject.toml").read_text().splitlines() if l.startswith("damped_velocity"))
    (dist / "entry_points.txt").write_text(f"[hri_envs.forecasters]\n{line.replace(chr(34), '')}\n")
    paths = [str(site), str(EXAMPLE)]
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(paths + [os.environ.get("PYTHONPATH", "")]))
    for p in reversed(paths):
        monkeypatch.syspath_prepend(p)
    yield
    sys.modules.pop("custom_predictor.damped", None)
    sys.modules.pop("custom_predictor", None)


def test_entry_point_name_resolves_in_gym_make(installed_example):
    assert "damped_velocity" in forecasting.names()
    env = gym.make(
        "hri_envs/PepperAnticipate-v0", predictor="damped_velocity", predictor_kwargs={"damping": 0.5}, episode_steps=5
    )
    obs, _ = env.reset(seed=0)
    forecaster = env.unwrapped.forecaster
    assert type(forecaster).__name__ == "DampedVelocity" and forecaster.damping == 0.5
    assert obs["forecast"].shape == (10, 12)
    env.close()


def test_entry_point_name_resolves_in_subprocess_workers(installed_example):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # Fresh workers have not imported hri_envs: the "module:" prefix makes gym.make import it.
    venv = make_vec_env(
        "hri_envs:hri_envs/PepperMimic-v0",
        n_envs=2,
        vec_env_cls=SubprocVecEnv,
        env_kwargs=dict(predictor="damped_velocity", episode_steps=5),
    )
    try:
        names = [type(f).__name__ for f in venv.get_attr("forecaster")]
        assert names == ["DampedVelocity", "DampedVelocity"]
        obs = venv.reset()
        obs, rewards, dones, infos = venv.step(np.zeros((2, 12), np.float32))
        assert obs["forecast"].shape == (2, 10, 12) and np.all(rewards > 0)
    finally:
        venv.close()


def test_register_call_way(installed_example):
    forecasting.register("my_damped", "custom_predictor.damped:DampedVelocity", overwrite=True)
    try:
        env = gym.make("hri_envs/PepperMimic-v0", predictor="my_damped", episode_steps=5)
        env.reset(seed=0)
        assert type(env.unwrapped.forecaster).__name__ == "DampedVelocity"
        env.close()
    finally:
        forecasting.unregister("my_damped")


def test_unknown_predictor_lists_the_registered_names():
    with pytest.raises(KeyError, match="zero_velocity"):
        gym.make("hri_envs/PepperMimic-v0", predictor="no_such_forecaster")

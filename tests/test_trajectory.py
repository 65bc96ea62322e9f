"""Trajectory forecasters (hri_envs.forecasting.trajectory): the baselines' numbers, the oracle,
the root channels of an exp-map forecaster integrated onto the floor, and their use in the env."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

import hri_envs  # noqa: F401
from hri_envs.envs.follow_engine import PathTruth
from hri_envs.envs.follow_motion import with_root_path
from hri_envs.forecasting.trajectory import (
    ConstantVelocityTrajectory,
    OracleTrajectory,
    RootChannelTrajectory,
    RootState,
    ZeroVelocityTrajectory,
    make_trajectory_forecaster,
)
from hri_envs.motion import synthetic_clip


def _line(n=12, speed=0.04, turn=0.0):
    """(1, n, 2) a walk along a line (or a circle with ``turn`` rad per frame)."""
    heading = turn * np.arange(n)
    return np.stack([np.cumsum(speed * np.cos(heading)), np.cumsum(speed * np.sin(heading))], axis=1)[None]


def test_zero_and_constant_velocity():
    path = _line()
    assert np.array_equal(ZeroVelocityTrajectory().predict(path, 5), np.repeat(path[:, -1:], 5, axis=1))
    for window in (1, 3):
        forecast = ConstantVelocityTrajectory(window).predict(path, 25)
        truth = _line(12 + 25)[:, 12:]
        assert forecast.shape == (1, 25, 2) and np.allclose(forecast, truth, atol=1e-12)
    # on a circle the window's chord lags: a longer window errs more
    circle = _line(37, turn=0.05)
    err = [np.abs(ConstantVelocityTrajectory(w).predict(circle[:, :12], 25) - circle[:, 12:]).max() for w in (1, 5)]
    assert 0 < err[0] < err[1]
    with pytest.raises(ValueError, match="window must be a positive integer"):
        ConstantVelocityTrajectory(0)


def test_oracle_and_the_registry():
    future = np.random.default_rng(0).normal(size=(2, 25, 2))
    assert np.array_equal(OracleTrajectory().predict(np.zeros((2, 3, 2)), 10, future=future), future[:, :10])
    with pytest.raises(ValueError, match="needs the true future"):
        OracleTrajectory().predict(np.zeros((2, 3, 2)), 10)
    assert isinstance(make_trajectory_forecaster("constant_velocity", window=2), ConstantVelocityTrajectory)
    with pytest.raises(ValueError, match="unknown trajectory forecaster 'nope'"):
        make_trajectory_forecaster("nope")
    with pytest.raises(TypeError, match="an object with predict"):
        make_trajectory_forecaster(42)


class ClipFuture:
    """An exp-map 'forecaster' that knows the clip: it returns the true frames after the
    window's last frame (found by matching it), root columns included."""

    name = "clip_future"
    history_length = 50

    def __init__(self, angles):
        self.angles = np.asarray(angles, dtype=np.float32)

    def predict(self, history, horizon, actions=None):
        out = []
        for window in np.asarray(history, dtype=np.float32):
            t = int(np.flatnonzero(np.all(self.angles == window[-1], axis=1))[-1])
            out.append(self.angles[t + 1 : t + 1 + horizon])
        return np.stack(out)


def _walking_clip(seed=0, frames=200):
    from hri_envs.envs.follow_motion import walking_path

    clip = synthetic_clip("walking", seed, duration=frames / 25.0)
    return with_root_path(clip, *walking_path(np.random.default_rng(seed), len(clip)))


def test_root_channels_of_the_true_frames_give_the_true_path():
    """Integrating the clip's own next frames from the root's state lands on the env's path:
    the root state and the floor placement are exact."""
    clip = _walking_clip()
    truth = PathTruth.compute(clip.angles, start=49, distance=1.5, start_heading=0.3)
    trajectory = RootChannelTrajectory(ClipFuture(clip.angles))
    assert trajectory.name == "root:clip_future" and trajectory.frames_length == 50
    t = np.array([60, 120])
    root = RootState(
        truth.root_rotation[t], truth.root_position[t], np.stack([truth.to_world] * 2), np.stack([truth.offset] * 2)
    )
    frames = np.stack([clip.angles[k - 49 : k + 1] for k in t])
    forecast = trajectory.predict(np.stack([truth.path[k - 9 : k + 1] for k in t]), 25, frames=frames, root=root)
    expected = np.stack([truth.path[k + 1 : k + 26] for k in t])
    assert np.abs(forecast - expected).max() < 1e-9
    assert np.linalg.norm(expected[:, -1] - expected[:, 0], axis=1).max() > 0.3  # the person walked (or paused)


def test_a_position_space_forecaster_has_no_root_channels():
    class Positions:
        name, space, history_length = "joints3d", "positions", 50

        def predict(self, history, horizon, actions=None):
            raise AssertionError("not called")

    with pytest.raises(ValueError, match="forecasts joint positions, which have no root channels"):
        RootChannelTrajectory(Positions())


def test_env_forecast_with_root_channels_equals_the_oracle():
    """In the env, the root channels of a forecaster that returns the true frames give the
    oracle's forecast; a bad forecaster's output is refused naming it."""

    class Source:
        def sample(self, rng, min_frames):
            return _walking_clip(int(rng.integers(100)), min_frames)

    source = Source()
    clip = source.sample(np.random.default_rng(0), 400)
    envs = {}
    for name, forecaster in (("oracle", "oracle"), ("root", RootChannelTrajectory(ClipFuture(clip.angles)))):
        envs[name] = env = gym.make(
            "hri_envs/PepperFollow-v0", robot_model="kinematic", trajectory_forecaster=forecaster
        )
        env.unwrapped.engine.motion_source.source = _Fixed(clip)
    obs = {name: env.reset(seed=0)[0] for name, env in envs.items()}
    for _ in range(30):
        assert np.abs(obs["root"]["path_forecast"] - obs["oracle"]["path_forecast"]).max() < 1e-5
        obs = {name: env.step(np.array([0.5, 0.1, 0.2], np.float32))[0] for name, env in envs.items()}

    class Broken:
        name, frames_length, history_length = "broken", 0, 1

        def predict(self, path, horizon, frames=None, root=None, future=None):
            return np.full((len(path), horizon, 2), np.nan)

    env = gym.make("hri_envs/PepperFollow-v0", robot_model="kinematic", trajectory_forecaster=Broken())
    with pytest.raises(ValueError, match="trajectory forecaster 'broken' returned shape .* non-finite"):
        env.reset(seed=0)


class _Fixed:
    def __init__(self, clip):
        self.clip = clip

    def sample(self, rng, min_frames):
        return self.clip[:min_frames]


@pytest.mark.skipif(not os.environ.get("HRI_H36M_DIR"), reason="needs Human3.6M (HRI_H36M_DIR)")
def test_s11_trajectory_errors_rank_the_forecasters():
    from hri_envs.forecasting.trajectory_eval import errors, evaluate, windows

    data = windows(None, 11, ["walking"], stride=40)
    scores = {
        name: errors(evaluate(make_trajectory_forecaster(name), data), data["future"])
        for name in ("zero_velocity", "constant_velocity", "root:zero_velocity", "oracle")
    }
    assert scores["oracle"]["fde_1s"] == 0.0
    assert scores["zero_velocity"]["ade_1s"] > 0.3  # S11 walks at 0.9 m/s
    assert (
        scores["root:zero_velocity"]["fde_1s"]
        < scores["constant_velocity"]["fde_1s"]
        < scores["zero_velocity"]["fde_1s"]
    )

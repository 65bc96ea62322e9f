"""``gym.make_vec`` with no env at all says so in one line, whatever the vectorization mode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hri_envs  # noqa: F401


@pytest.mark.parametrize("mode", ["sync", "async", "vector_entry_point"])
@pytest.mark.parametrize("count", [0, -2])
def test_make_vec_without_envs_is_a_clear_error(mode, count):
    with pytest.raises(ValueError, match=f"^num_envs must be a positive integer, got {count}$"):
        gym.make_vec("hri_envs/PepperMimic-v0", num_envs=count, vectorization_mode=mode)


def test_make_vec_still_takes_a_numpy_count_and_make_is_unchanged():
    venv = gym.make_vec("hri_envs/PepperMimic-v0", num_envs=np.int64(2), vectorization_mode="sync")
    assert venv.num_envs == 2
    venv.close()
    env = gym.make("hri_envs/PepperMimic-v0", predictor=None, episode_steps=5)
    assert env.unwrapped.settings.episode_steps == 5 and dict(env.spec.kwargs) == {
        "predictor": None,
        "episode_steps": 5,
    }
    env.close()

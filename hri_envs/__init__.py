"""hri-envs: Gymnasium environments for robot-human interaction.

``import hri_envs`` registers the environments (by string entry point) and loads neither
pybullet nor torch; those come when an environment or a model is made.

    >>> import gymnasium as gym, hri_envs
    >>> env = gym.make("hri_envs/PepperMimic-v0", predictor="zero_velocity")
"""

import numbers

from gymnasium.envs.registration import register as _register

__version__ = "0.1.0"

#: id -> entry point. The one place environments are registered. No ``max_episode_steps``:
#: each env truncates itself after its ``episode_steps`` keyword (200, or 150 for the blind
#: env), so a longer episode asked for is the episode played, not cut by a TimeLimit wrapper.
ENVIRONMENTS = {
    "hri_envs/PepperMimic-v0": "hri_envs.envs.mimic:PepperMimicEnv",
    "hri_envs/PepperAnticipate-v0": "hri_envs.envs.anticipate:PepperAnticipateEnv",
    "hri_envs/PepperBlindMimic-v0": "hri_envs.envs.blind_mimic:PepperBlindMimicEnv",
    "hri_envs/PepperFollow-v0": "hri_envs.envs.follow:PepperFollowEnv",
}

#: id -> the native vector env (``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``):
#: N episodes in one process, one batched forecaster call per step.
VECTOR_ENVIRONMENTS = {
    "hri_envs/PepperMimic-v0": "hri_envs.envs.vector:PepperMimicVectorEnv",
    "hri_envs/PepperAnticipate-v0": "hri_envs.envs.vector:PepperAnticipateVectorEnv",
    "hri_envs/PepperBlindMimic-v0": "hri_envs.envs.vector:PepperBlindMimicVectorEnv",
    "hri_envs/PepperFollow-v0": "hri_envs.envs.follow:PepperFollowVectorEnv",
}


class _SpecKwargs(dict):
    """The registered specs' (empty) keyword dict. ``gym.make_vec`` takes ``num_envs`` out of it
    with ``pop`` before it builds any env: a count below 1 is then a ValueError saying so, for
    every vectorization mode ("sync" and "async" would otherwise fail inside Gymnasium with an
    IndexError on an empty list of envs)."""

    def pop(self, key, *default):
        value = super().pop(key, *default)
        if key == "num_envs" and (isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1):
            raise ValueError(f"num_envs must be a positive integer, got {value!r}")
        return value


for _id, _entry_point in ENVIRONMENTS.items():
    _register(id=_id, entry_point=_entry_point, vector_entry_point=VECTOR_ENVIRONMENTS[_id], kwargs=_SpecKwargs())

"""hri-envs: Gymnasium environments for robot-human interaction.

``import hri_envs`` registers the environments (by string entry point) and loads neither
pybullet nor torch; those come when an environment or a model is made.

    >>> import gymnasium as gym, hri_envs
    >>> env = gym.make("hri_envs/PepperMimic-v0", predictor="zero_velocity")
"""

from gymnasium.envs.registration import register as _register

__version__ = "0.1.0"

#: id -> (entry point, max_episode_steps). The one place environments are registered.
ENVIRONMENTS = {
    "hri_envs/PepperMimic-v0": ("hri_envs.envs.mimic:PepperMimicEnv", 200),
    "hri_envs/PepperAnticipate-v0": ("hri_envs.envs.anticipate:PepperAnticipateEnv", 200),
    "hri_envs/PepperBlindMimic-v0": ("hri_envs.envs.blind_mimic:PepperBlindMimicEnv", 150),
}

for _id, (_entry_point, _steps) in ENVIRONMENTS.items():
    _register(id=_id, entry_point=_entry_point, max_episode_steps=_steps)

"""``hri_envs/PepperBlindMimic-v0``: the person disappears; Pepper keeps demonstrating."""

from __future__ import annotations

from .base import PepperHRIEnv


class PepperBlindMimicEnv(PepperHRIEnv):
    """The scenario of the paper's Figure 5: mimic while the person is seen, then go on
    demonstrating the predicted motion once the robot is blinded.

    After an observed prefix (``observed_s``, default 2 s of the episode, on top of the
    ``warmup`` history seen before step 0, so never shorter than ``history_len``) the person is no longer observed: the
    observation's ``observed`` flag drops from 1 to 0, and from then on the env feeds the
    forecaster its own earlier predictions (the first forecast frame of the previous step)
    instead of observations, so the forecast keeps extending and ``history`` shows what the
    robot believes. The reward still scores the robot against the true current pose.
    Episodes default to 150 steps (6 s), so most of an episode is blind.
    """

    default_horizon_ms = 0.0
    default_observed_s = 2.0

    def __init__(self, episode_steps: int = 150, **kwargs):
        super().__init__(episode_steps=episode_steps, **kwargs)

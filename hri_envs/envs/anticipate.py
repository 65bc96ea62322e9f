"""``hri_envs/PepperAnticipate-v0``: Pepper shows where the person will be."""

from __future__ import annotations

from .base import PepperHRIEnv


class PepperAnticipateEnv(PepperHRIEnv):
    """As :class:`~hri_envs.envs.mimic.PepperMimicEnv`, but the target is the person's pose
    ``horizon_ms`` ahead (default 400 ms = 10 frames), so a policy gains from forecasts.

    The observation's ``forecast`` covers frames t+1..t+forecast_len (default 10, i.e. up to
    the horizon), so the forecast frame at the horizon is ``forecast[horizon - 1]``. The
    ``oracle`` forecaster (the clip's true future) is the upper bound; with the default
    ``zero_velocity`` forecaster the best a policy can do from the forecast alone is to copy
    the current pose.

    ## Version History

    * ``v0`` (hri-envs 0.1.0): the first version. Changes within v0 that alter what an episode
      replays: the frames seen before step 0 are 50 with or without a forecaster (they were 10
      without one, so a seed replayed another person than with one); ``robot_model``,
      ``forecast_cache`` and the native vector env (``gym.make_vec(...,
      vectorization_mode="vector_entry_point")``) were added, with PyBullet's motors and no
      change to the default episode.
    """

    default_horizon_ms = 400.0

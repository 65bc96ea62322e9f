"""``hri_envs/PepperBlindMimic-v0``: the person disappears; Pepper keeps demonstrating."""

from __future__ import annotations

from .base import PepperHRIEnv


class PepperBlindMimicEnv(PepperHRIEnv):
    """The scenario of the paper's Figure 5: mimic while the person is seen, then go on
    demonstrating the predicted motion once the robot is blinded.

    After an observed prefix (``observed_s``, default 2 s of the episode, on top of the
    ``warmup`` history seen before step 0, so never shorter than ``history_len``) the person is
    no longer observed: the observation's ``observed`` flag drops from 1 to 0, and from then on
    the robot believes its forecast instead of observations; ``history`` shows what it believes
    and ``forecast`` keeps extending. The reward still scores the robot against the true
    current pose.

    How the forecast continues (``blind_continuation``):

    * ``"rollout"`` (default): at the moment of blinding the forecaster is asked once for the
      rest of the episode (a long forecast from everything seen; ``dct_mlp`` makes it in
      chunks of its 25-frame horizon fed back), and every blind step plays the next frame of
      that forecast;
    * ``"rollout_1s_hold"``: the first second of that forecast (the horizon the forecasters are
      trained and benchmarked on), then its last frame held;
    * ``"feedback"``: every blind step feeds the forecaster the first frame of its previous
      forecast and forecasts again.

    The default was chosen by measurement (``examples/blind_mimic_forecasters.py``): see the
    results in ``docs/results/blind_mimic.md``.
    Episodes default to 150 steps (6 s), so most of an episode is blind.

    ``blind_clock=True`` adds a ``blind_clock`` (1,) key to the observation: 0 while the person
    is seen, then the fraction of the blind steps taken (1 at the last step). The forecast
    alone does not say how old it is; with the clock a policy can follow it early and hedge
    later.

    Without a forecaster (``predictor=None``) the robot holds the last pose it saw: its belief,
    ``history`` and the scripted agents stay on that frame for the rest of the episode.

    ## Version History

    * ``v0`` (hri-envs 0.1.0): the first version. Changes within v0 that alter what an episode
      replays: the frames seen before step 0 are 50 with or without a forecaster (they were 10
      without one, so a seed replayed another person than with one); ``robot_model``,
      ``forecast_cache`` and the native vector env (``gym.make_vec(...,
      vectorization_mode="vector_entry_point")``) were added, with PyBullet's motors and no
      change to the default episode.
      The blinded forecast's continuation became the ``blind_continuation`` keyword, with
      ``"rollout"`` as its default (the old behaviour, one forecaster step fed its own first
      frame every step, is ``"feedback"``), and ``blind_clock`` was added.
    """

    default_horizon_ms = 0.0
    default_observed_s = 2.0
    default_episode_steps = 150

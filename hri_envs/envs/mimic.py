"""``hri_envs/PepperMimic-v0``: Pepper mimics the person's current pose."""

from __future__ import annotations

from .base import PepperHRIEnv


class PepperMimicEnv(PepperHRIEnv):
    """Pepper faces a replayed person and copies the pose it sees.

    ## Description

    At every 40 ms step the target is the person's current pose (the newest frame in
    ``history``), retargeted onto Pepper with ``mirror`` (default on: facing the person, the
    robot's left arm copies the person's right, like a mirror).

    ## Observation Space

    ``Dict(history, forecast, robot)``, see :mod:`hri_envs.envs.base` (default representation
    ``"pepper"``: retargeted Pepper joint angles in action units). ``forecast`` comes from
    ``predictor`` (default ``"zero_velocity"``; any registered name, an object implementing
    :mod:`hri_envs.forecasting`'s protocol, or None to drop the key).

    ## Action Space

    ``Box(-1, 1, (12,))``: absolute position targets for HeadYaw, HeadPitch and, per arm,
    ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw, mapped linearly onto the joint
    limits (:func:`hri_envs.envs.representation.action_to_angles`).

    ## Rewards

    :func:`hri_envs.rewards.tracking_reward` in [0, 1]: weighted exp(-k error) terms on
    limb-direction agreement (from Pepper's own forward kinematics, against the person's
    mirrored upper-arm and forearm directions) and joint-angle error to the retargeted target;
    each weighted term is in ``info["reward_<name>"]``.

    ## Episode End

    A clip drawn by the seeded RNG from ``motion`` (``"synthetic"``, the embedded generated
    motion, or ``"h36m"`` with ``data_dir``/``subjects``/``actions``); truncated after
    ``episode_steps`` (default 200 = 8 s); never terminated.

    ## Arguments

    All keywords of ``gym.make`` (and of ``gym.make_vec(..., vectorization_mode="vector_entry_point")``,
    :mod:`hri_envs.envs.vector`): ``motion``, ``data_dir``, ``subjects``, ``actions``,
    ``predictor``, ``predictor_kwargs``, ``history_len`` (10), ``forecast_len`` (10),
    ``representation`` ("pepper" | "positions" | "expmap"), ``mirror`` (True), ``horizon_ms`` (0
    here), ``distance`` (2.0 m), ``episode_steps``, ``predictor_history_len`` (50 frames fed to the
    forecaster), ``action_labels`` (False: forecasters get no action label, as on a real robot),
    ``render_mode`` ("rgb_array" | "human"), ``render_forecast``, ``observation_source``
    ("mocap" | "camera": the history through the robot's camera, :mod:`hri_envs.perception`),
    ``robot_model`` ("pybullet" | "kinematic": PyBullet's motors, the reference, or their motor
    law in numpy, :mod:`hri_envs.robots.pepper_kinematic`), ``forecast_cache`` (True: the
    forecasts of a deterministic window forecaster that opts in are kept by their window's
    content, process-wide, :mod:`hri_envs.forecasting.cache`; mocap history only).

    ## Version History

    * ``v0`` (hri-envs 0.1.0): the first version. Changes within v0 that alter what an episode
      replays: the frames seen before step 0 are 50 with or without a forecaster (they were 10
      without one, so a seed replayed another person than with one); ``robot_model``,
      ``forecast_cache`` and the native vector env (``gym.make_vec(...,
      vectorization_mode="vector_entry_point")``) were added, with PyBullet's motors and no
      change to the default episode.
    """

    default_horizon_ms = 0.0

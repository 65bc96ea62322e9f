"""Scripted followers for ``hri_envs/PepperFollow-v0``: one controller, two targets.

:class:`FollowAgent` (``"follow"``, the reactive follower) steers the base towards the point at
the band's middle distance from the person's current position (``path[-1]``);
:class:`ForecastFollowAgent` (``"forecast_follow"``) steers towards the same point of the
forecast position ``horizon`` frames ahead (``path_forecast[horizon - 1]``), so the quality of
the trajectory forecaster decides how well it anticipates. Both turn the base to face the
person where they are now and back away from them when closer than the band's near edge.

The controller, in the robot's frame (x forward, y left), with ``p`` the target point and
``q`` the person's current position::

    v = gain * p * (1 - keep / |p|) + gain * q * min(0, |q| - near) / |q|    (planar, m/s)
    w = turn_gain * atan2(q_y, q_x)                                          (rad/s)

divided by the env's speed limits into actions (the planar part's norm capped at 1).
Observations may be batched (a VecEnv) or single; the actions are deterministic functions of
the observation, so a residual policy can start from them (:mod:`agents.residual`).
"""

from __future__ import annotations

import numpy as np

from .envs import env_attr


class FollowAgent:
    """The reactive follower (see the module docstring).

    Args:
        env: the env (its ``social_band`` and speed limits are read; defaults without one).
        gain: the planar gain (1/s).
        turn_gain: the turn gain (1/s).
    """

    #: 0: the person's current position; ForecastFollowAgent aims at a forecast frame.
    horizon = 0
    #: The actions it plays: the base's (forward, left, turn) velocity.
    action_shape = (3,)

    def __init__(self, env=None, gain: float = 1.5, turn_gain: float = 2.0):
        self.env = env
        near, far = env_attr(env, "social_band", (1.0, 2.0))
        self.near, self.keep = float(near), 0.5 * (float(near) + float(far))
        self.max_linear = float(env_attr(env, "max_linear_speed", 0.35))
        self.max_angular = float(env_attr(env, "max_angular_speed", 1.0))
        self.gain, self.turn_gain = float(gain), float(turn_gain)

    def target(self, obs: dict) -> np.ndarray:
        """(B, 2) the point the controller keeps its distance from."""
        return obs["path"][:, -1]

    def act(self, obs: dict) -> np.ndarray:
        """(B, 3) actions for the batched ``obs``."""
        person = np.asarray(obs["path"][:, -1], dtype=np.float64)
        target = np.asarray(self.target(obs), dtype=np.float64)
        reach = np.maximum(np.linalg.norm(target, axis=1, keepdims=True), 1e-6)
        near = np.maximum(np.linalg.norm(person, axis=1, keepdims=True), 1e-6)
        velocity = self.gain * target * (1.0 - self.keep / reach)
        velocity += self.gain * person * np.minimum(near - self.near, 0.0) / near
        planar = velocity / self.max_linear
        planar /= np.maximum(np.linalg.norm(planar, axis=1, keepdims=True), 1.0)
        turn = self.turn_gain * np.arctan2(person[:, 1], person[:, 0]) / self.max_angular
        return np.concatenate([planar, np.clip(turn, -1.0, 1.0)[:, None]], axis=1)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        single = np.asarray(observation["path"]).ndim == 2
        obs = {k: np.asarray(v)[None] for k, v in observation.items()} if single else observation
        action = np.clip(self.act(obs), -1.0, 1.0).astype(np.float32)
        return (action[0] if single else action), state


class ForecastFollowAgent(FollowAgent):
    """The forecast follower: the reactive follower's controller on the forecast position
    ``horizon`` frames ahead (default: the forecast's last frame, 1 s with the env's default
    ``path_forecast_len``)."""

    def __init__(self, env=None, horizon: int | None = None, gain: float = 1.5, turn_gain: float = 2.0):
        super().__init__(env, gain=gain, turn_gain=turn_gain)
        length = int(env_attr(env, "path_forecast_len", 25))
        self.horizon = length if horizon is None else int(horizon)
        if not 1 <= self.horizon <= length:
            raise ValueError(f"forecast_follow: horizon must be in [1, path_forecast_len={length}], got {horizon}")

    def target(self, obs: dict) -> np.ndarray:
        return obs["path_forecast"][:, self.horizon - 1]

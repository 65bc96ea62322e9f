"""``hri_envs/PepperFollow-v0``: Pepper's base walks beside a walking person."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from .base import PepperHRIEnv
from .engine import check_action
from .follow_engine import BASE_COMMANDS, DEFAULT_REWARD_WEIGHTS, PATH_BOUND, FollowEngine
from .follow_motion import FOLLOW_ACTIONS, SYNTHETIC_FOLLOW_ACTIONS
from .representation import BOUNDS, DIMENSIONS
from .settings import EnvSettings, _finite
from .vector import PepperHRIVectorEnv

#: Pepper's base limits (NAOqi's move configuration, ``../shared/reference/pepper_kinematics.md``):
#: the linear speed's allowed range (m/s).
LINEAR_SPEED_RANGE = (0.1, 0.55)


def _positive(value: Any, name: str) -> float:
    out = _finite(value, name)
    if out <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return out


def _count(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class FollowSettings(EnvSettings):
    """:class:`~hri_envs.envs.settings.EnvSettings` with the keywords of following (the env's
    docstring is the spec); ``predictor`` (the pose forecast) defaults to None and ``distance``
    (where the person starts, m ahead of the robot) to 1.5.

    Parameters
    ----------
    trajectory_forecaster : str or object
        The person's path forecast (``path_forecast``): ``"zero_velocity"``,
        ``"constant_velocity"``, ``"oracle"``, ``"root:<name>"`` (the root channels of an exp-map
        pose forecaster) or an object with ``predict``.
    trajectory_kwargs : dict or None
        Keywords of the trajectory forecaster.
    path_history_len : int
        Frames of the person's recent path in ``path``.
    path_forecast_len : int
        Frames of ``path_forecast`` (25 = 1 s).
    social_band : tuple of float
        The distances (m) that count as following.
    safety_radius : float
        Closer than this (m, between centres) is a collision, which ends the episode.
    collision_penalty : float
        What the step that collides costs.
    max_linear_speed : float
        The base's speed limit (m/s), within NAOqi's 0.1-0.55.
    max_angular_speed : float
        The base's turn rate limit (rad/s).
    linear_accel : float
        The base's acceleration limit (m/s^2).
    angular_accel : float
        The base's angular acceleration limit (rad/s^2).
    reward_weights : dict or None
        Weights of the ``band``, ``facing`` and ``smoothness`` terms over the defaults.
    """

    predictor: Any = None
    distance: float = 1.5
    trajectory_forecaster: Any = "constant_velocity"
    trajectory_kwargs: dict | None = None
    path_history_len: int = 10
    path_forecast_len: int = 25
    social_band: tuple[float, float] = (1.0, 2.0)
    safety_radius: float = 0.5
    collision_penalty: float = 10.0
    max_linear_speed: float = 0.35
    max_angular_speed: float = 1.0
    linear_accel: float = 0.3
    angular_accel: float = 0.3
    reward_weights: dict | None = None
    #: The reward's weights: :data:`~.follow_engine.DEFAULT_REWARD_WEIGHTS` updated with ``reward_weights``.
    weights: dict = field(init=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        if self.actions is None and isinstance(self.motion, str) and self.motion in ("h36m", "synthetic"):
            put(self, "actions", FOLLOW_ACTIONS if self.motion == "h36m" else SYNTHETIC_FOLLOW_ACTIONS)
        super().__post_init__()
        if self.observation_source != "mocap":
            raise ValueError("PepperFollow observes the replayed person's path: it needs observation_source='mocap'")
        if self.observed_s is not None:
            raise ValueError("PepperFollow's person is always observed: observed_s must be None")
        for name in ("path_history_len", "path_forecast_len"):
            put(self, name, _count(getattr(self, name), name))
        band = self.social_band
        if not (isinstance(band, (tuple, list)) and len(band) == 2):
            raise ValueError(f"social_band must be (near, far) metres, got {band!r}")
        near, far = _positive(band[0], "social_band[0]"), _positive(band[1], "social_band[1]")
        radius = _positive(self.safety_radius, "safety_radius")
        if not radius < near < far:
            raise ValueError(f"need safety_radius < social_band[0] < social_band[1], got {radius}, {near}, {far}")
        put(self, "social_band", (near, far))
        put(self, "safety_radius", radius)
        speed = _positive(self.max_linear_speed, "max_linear_speed")
        if not LINEAR_SPEED_RANGE[0] <= speed <= LINEAR_SPEED_RANGE[1]:
            raise ValueError(f"max_linear_speed must be in {LINEAR_SPEED_RANGE} m/s (Pepper's base), got {speed}")
        put(self, "max_linear_speed", speed)
        for name in ("max_angular_speed", "linear_accel", "angular_accel"):
            put(self, name, _positive(getattr(self, name), name))
        if _finite(self.collision_penalty, "collision_penalty") < 0:
            raise ValueError(f"collision_penalty must be >= 0, got {self.collision_penalty!r}")
        put(self, "collision_penalty", float(self.collision_penalty))
        for name in ("trajectory_kwargs", "reward_weights"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), dict):
                raise TypeError(f"{name} must be a dict, got {type(getattr(self, name)).__name__}")
        put(self, "trajectory_kwargs", dict(self.trajectory_kwargs or {}))
        weights = dict(self.reward_weights or {})
        unknown = sorted(set(weights) - set(DEFAULT_REWARD_WEIGHTS))
        if unknown:
            raise ValueError(
                f"reward_weights: unknown term {unknown[0]!r}; the terms are {list(DEFAULT_REWARD_WEIGHTS)}"
            )
        put(
            self,
            "weights",
            {k: _finite(weights.get(k, v), f"reward_weights[{k!r}]") for k, v in DEFAULT_REWARD_WEIGHTS.items()},
        )
        reach = max(self.forecast_len, self.horizon, self.path_forecast_len)
        put(self, "clip_frames", self.warmup + self.episode_steps + reach + 1)

    def action_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (len(BASE_COMMANDS),), np.float32)

    def observation_space(self, with_forecast: bool) -> spaces.Dict:
        dim, bound = DIMENSIONS[self.representation], BOUNDS[self.representation]
        obs: dict[str, spaces.Space] = {"history": spaces.Box(-bound, bound, (self.history_len, dim), np.float32)}
        if with_forecast:
            obs["forecast"] = spaces.Box(-bound, bound, (self.forecast_len, dim), np.float32)
        obs["path"] = spaces.Box(-PATH_BOUND, PATH_BOUND, (self.path_history_len, 2), np.float32)
        obs["path_forecast"] = spaces.Box(-PATH_BOUND, PATH_BOUND, (self.path_forecast_len, 2), np.float32)
        obs["base"] = spaces.Box(-1.0, 1.0, (3,), np.float32)
        return spaces.Dict(obs)


class PepperFollowEnv(PepperHRIEnv):
    """Pepper's holonomic base keeps a walking person within a social band, facing them.

    Social navigation in the spirit of Habitat 3.0's: the person replays a recorded walk with
    its path on the floor, the robot drives its base in velocity, and the reward and metrics
    are about distance, facing, safety and smoothness. Pepper's base is slower than a walker
    (0.35 m/s against 0.5-0.9 m/s), so it cannot chase: it has to anticipate.

    ## Description

    At step 0 the robot stands at the origin facing +x and the person ``distance`` (1.5 m)
    ahead, heading away from it within +-45 degrees (drawn from the seed). The person walks the
    clip's root path (:func:`hri_envs.motion.ground_path`, the integrated root columns stood
    upright). The replayed clips are those with motion: Human3.6M's ``walking``,
    ``walkingdog`` and ``walkingtogether`` (S11 mean speeds 0.93, 0.48 and 0.88 m/s; the other
    actions mostly stand, at 0.2-0.3 m/s), or, with the embedded generated motion, its
    ``walking`` clips, which walk on the spot and get a generated walking path (0.6-1.0 m/s,
    meandering, with pauses: :func:`~hri_envs.envs.follow_motion.walking_path`).

    Each 40 ms step: the base moves under the velocity command (:class:`~.follow_engine.HolonomicBase`:
    the planar speed capped at ``max_linear_speed``, the turn rate at ``max_angular_speed``,
    each changing at most ``linear_accel`` / ``angular_accel`` per second); the head turns to
    the person and the arms hold StandInit (the 12 joint motors, ``robot_model``); the person
    moves to the next frame; the reward scores the new distance and bearing.

    ## Observation Space

    ``Dict``, every entry a float32 Box, positions in metres in the robot's frame (x forward,
    y left), clipped to +-20 m:

    ==================  =========================  ====================================================
    key                 shape                      content
    ==================  =========================  ====================================================
    ``history``         (history_len, D)           the person's last poses, as in the other envs
                                                   (``representation``, default ``"pepper"``, D = 12)
    ``forecast``        (forecast_len, D)          the pose forecaster's poses (only with ``predictor``)
    ``path``            (path_history_len, 2)      the person's floor positions at t-9..t (default 10)
    ``path_forecast``   (path_forecast_len, 2)     the trajectory forecaster's positions at t+1..t+25
    ``base``            (3,)                       the base's velocity (forward, left, turn) over
                                                   its limits, in [-1, 1]
    ==================  =========================  ====================================================

    ``path_forecast`` comes from ``trajectory_forecaster`` (:mod:`hri_envs.forecasting.trajectory`):
    ``"zero_velocity"``, ``"constant_velocity"`` (default), ``"oracle"`` (the true path),
    ``"root:<name>"`` (the root channels of an exp-map pose forecaster, e.g. ``root:dct_mlp``)
    or an object with its ``predict``. A position-space pose forecaster (``dct_mlp_3d``) keeps
    forecasting the pose in ``forecast``; the path comes from the trajectory forecaster.

    ## Action Space

    ``Box(-1, 1, (3,))``: the wanted forward and leftward velocity (times ``max_linear_speed``;
    their norm is capped at it) and turn rate (times ``max_angular_speed``), in the robot's
    frame. A real Pepper gets them through ``ALMotion.moveToward``
    (:meth:`hri_envs.robots.naoqi.NaoqiPepper.move_toward`).

    ## Rewards

    Per step, with ``d`` the distance between the base and the person's root and ``gap`` how
    far ``d`` is outside ``social_band`` (0 inside); each weighted term is in
    ``info["reward_<name>"]``:

    ==============  =================================================  ================
    term            value                                              default weight
    ==============  =================================================  ================
    ``band``        ``exp(-(gap / 0.5 m)^2)``: 1 inside the band       1.0
    ``facing``      ``(1 + cos(bearing)) / 2``: 1 facing the person    0.2
    ``smoothness``  minus the mean squared change of the action        0.2
    ``collision``   ``-collision_penalty`` when ``d < safety_radius``  (10, unweighted)
    ==============  =================================================  ================

    ``reward_weights`` overrides the first three weights.

    ## Episode End

    Terminated by a collision (``d < safety_radius``, 0.5 m between centres): the step that
    enters the radius costs ``collision_penalty`` and ends the episode (Habitat 3.0 ends its
    episodes there too), so the steps it does not play are lost for the band term and for the
    following rate. Truncated after ``episode_steps`` (default 300 = 12 s).

    ``info`` at every step: ``distance``, ``bearing``, ``in_band``, ``collided``,
    ``following_rate`` (steps in the band so far over ``episode_steps``: at the episode's end,
    Habitat's following rate, a collision counting the unplayed steps as not following),
    ``person_xy``, ``robot_pose`` (x, y, heading), ``frame``, ``action`` (the clip's label),
    ``target_angles`` (the head and arm targets) and the reward terms. The collision rate is
    the share of episodes that end with ``collided``.

    ## Arguments

    ==========================  ======================  ==========================================
    keyword                     default                 meaning
    ==========================  ======================  ==========================================
    ``social_band``             (1.0, 2.0)              metres: the distances that count as following
    ``safety_radius``           0.5                     metres: closer is a collision
    ``collision_penalty``       10.0                    the collision's cost
    ``distance``                1.5                     metres: the person's start, ahead
    ``max_linear_speed``        0.35                    m/s, in [0.1, 0.55] (NAOqi's range)
    ``max_angular_speed``       1.0                     rad/s
    ``linear_accel``            0.3                     m/s^2
    ``angular_accel``           0.3                     rad/s^2 (qibullet's value)
    ``trajectory_forecaster``   "constant_velocity"     see above; ``trajectory_kwargs`` its keywords
    ``path_history_len``        10                      frames of ``path``
    ``path_forecast_len``       25                      frames of ``path_forecast`` (1 s)
    ``reward_weights``          None                    {"band", "facing", "smoothness"} weights
    ``episode_steps``           300                     steps (12 s)
    ``predictor``               None                    the pose forecaster (``forecast``)
    ==========================  ======================  ==========================================

    and the other envs' keywords (:class:`~hri_envs.envs.mimic.PepperMimicEnv`): ``motion``
    (``"synthetic"`` or ``"h36m"``; ``actions`` defaults to the walking ones above),
    ``data_dir``, ``subjects``, ``history_len``, ``forecast_len``, ``representation``,
    ``predictor_kwargs``, ``predictor_history_len``, ``robot_model`` (``"pybullet"``, the
    reference, or ``"kinematic"``: only the head and arms differ, the base model is the same
    numpy model in both), ``render_mode`` (``"rgb_array"``: a view from above and behind the
    robot, the path forecast as green dots with ``render_forecast``), ``render_size``.
    Refused: ``observation_source="camera"`` and ``observed_s`` (the person is always seen).

    ## Version History

    * v0: first version.
    """

    settings_class = FollowSettings
    engine_class = FollowEngine
    action_names = BASE_COMMANDS
    default_episode_steps = 300

    def step(self, action: Any):
        self.engine.check_steppable()
        action = check_action(action, (len(BASE_COMMANDS),), BASE_COMMANDS)
        rewards, terms = self.engine.step(action[None])
        self._show()
        terminated = bool(self.engine.terminated[0])
        truncated = bool(self.engine.belief.step_count[0] >= self.settings.episode_steps)
        info = self._info()
        info.update({f"reward_{name}": float(value[0]) for name, value in terms.items()})
        return self._observation(), float(rewards[0]), terminated, truncated, info

    @staticmethod
    def make_scene(settings: EnvSettings, gui: bool = False, ghost: bool = False) -> Any:
        from .follow_scene import FollowScene

        # the path forecast always exists (a trajectory forecaster), the pose forecast need not
        return FollowScene(gui=gui, ghost=settings.render_forecast)

    def _info(self) -> dict:
        info = {}
        for key, value in self.engine.info().items():
            item = value[0]
            info[key] = item.item() if isinstance(item, np.generic) else item
        return info


class PepperFollowVectorEnv(PepperHRIVectorEnv):
    """``hri_envs/PepperFollow-v0``, N at once (:class:`PepperFollowEnv`)."""

    single_env_class = PepperFollowEnv

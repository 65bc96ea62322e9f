"""Shared machinery of the Pepper-faces-a-person environments.

The concrete envs (:mod:`.mimic`, :mod:`.anticipate`, :mod:`.blind_mimic`) differ only in
which frame of the person is the target and in whether the person stays observed; their
docstrings are the specs. This module holds what they share: the scene, the observation,
the action mapping and the reward bookkeeping.

Time. The person's clip is at 25 fps and one env step is one clip frame (40 ms: 10 physics
sub-steps of 1/250 s). The first ``warmup = max(history_len, predictor_history_len)`` frames
of a clip (50 by default, with or without a forecaster, so a seed replays the same person
either way) are the history observed before
the episode starts, so ``history`` and the forecaster's input are full from step 0. At step
``k`` the current frame is ``t = warmup - 1 + k``; the observation holds frames up to ``t``;
the action is applied for 40 ms; the reward compares the robot with the target frame
``t + horizon``; then ``t`` advances.

Observation (a Dict of bounded float32 Boxes, scaled by fixed constants, not statistics):

* ``history`` (history_len, D): the last observed frames in the chosen representation,
* ``forecast`` (forecast_len, D): the forecaster's next frames t+1..t+forecast_len, same
  representation (absent when ``predictor=None``),
* ``robot`` (24,): the 12 joint positions mapped like actions onto [-1, 1], then the 12 joint
  velocities divided by their limits (clipped to [-1, 1]).

Representations (``representation=``, :mod:`.representation`): ``"pepper"`` (default, D = 12:
each frame retargeted onto Pepper in action units), ``"positions"`` (D = 96: joint positions
in the pelvis frame) or ``"expmap"`` (D = 99: the scaled exp-map frame).

Action: a Box in [-1, 1]^12, absolute position targets mapped linearly onto Pepper's limits
(:func:`action_to_angles`, :func:`angles_to_action`) in ``CONTROLLED_JOINTS`` order.

Motor model (``robot_model=``): ``"pybullet"`` (default, the reference) steps PyBullet's
position motors; ``"kinematic"`` (:class:`hri_envs.robots.pepper_kinematic.KinematicPepper`)
integrates the same motor law in numpy, and PyBullet is then only loaded to render.

The person's belief, history and forecasts are the episode core's
(:class:`hri_envs.envs.episode.ForecastBelief`, one episode here); this class adds the scene,
the clip, the motor and the reward.

Observation source (``observation_source=``): ``"mocap"`` (default) observes the clip's true
frames; ``"camera"`` observes what the robot's camera shows, through
:class:`hri_envs.perception.SimulatedPerception` (render the head camera at a fixed head pose,
detect BODY_25 keypoints, lift them with the depth image, convert them to exp-map frames):
every observed frame, the warmup frames before step 0 included (the actor is posed and
perceived frame by frame at reset), reaches ``history`` and the forecaster that way. The
target and the reward still come from the true frames.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .. import forecasting
from ..motion import ACTIONS, FPS
from ..motion.sources import make_motion_source
from ..rewards import tracking_reward
from ..robots.base import CONTROLLED_JOINTS
from .episode import BLIND_CONTINUATIONS, HOLD_AFTER_FRAMES, ClipTruth, ForecastBelief, blind_plan, ghost_joints
from .representation import (
    BOUNDS,
    DIMENSIONS,
    EXPMAP_BOUND,
    EXPMAP_TRANSLATION_SCALE,
    POSITION_BOUND,
    REPRESENTATIONS,
    action_to_angles,
    angles_to_action,
    encode,
)

__all__ = [
    "PepperHRIEnv",
    "action_to_angles",
    "angles_to_action",
    "blind_plan",
    "BLIND_CONTINUATIONS",
    "HOLD_AFTER_FRAMES",
    "REPRESENTATIONS",
    "OBSERVATION_SOURCES",
    "ROBOT_MODELS",
    "POSITION_BOUND",
    "EXPMAP_BOUND",
    "EXPMAP_TRANSLATION_SCALE",
]

OBSERVATION_SOURCES = ("mocap", "camera")
ROBOT_MODELS = ("pybullet", "kinematic")


def _finite(value: Any, name: str) -> float:
    """``value`` as a finite float, or a ValueError naming the keyword."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not np.isfinite(out):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return out


class EnvSettings:
    """The validated keywords every env (single or vector) takes; see :class:`PepperHRIEnv`."""

    def __init__(
        self,
        *,
        default_horizon_ms: float,
        default_observed_s: float | None,
        motion: Any = "synthetic",
        data_dir: str | None = None,
        subjects=None,
        actions=None,
        predictor: Any = "zero_velocity",
        predictor_kwargs: dict | None = None,
        history_len: int = 10,
        forecast_len: int = 10,
        representation: str = "pepper",
        mirror: bool = True,
        horizon_ms: float | None = None,
        distance: float = 2.0,
        episode_steps: int = 200,
        predictor_history_len: int = 50,
        action_labels: bool = False,
        observed_s: float | None = None,
        blind_continuation: str = "rollout",
        render_mode: str | None = None,
        render_forecast: bool = True,
        render_size: tuple[int, int] = (480, 320),
        observation_source: str = "mocap",
        robot_model: str = "pybullet",
        render_modes=("rgb_array", "human"),
    ):
        choices: tuple[tuple[str, Any, tuple[str, ...]], ...] = (
            ("representation", representation, REPRESENTATIONS),
            ("blind_continuation", blind_continuation, BLIND_CONTINUATIONS),
            ("observation_source", observation_source, OBSERVATION_SOURCES),
            ("robot_model", robot_model, ROBOT_MODELS),
        )
        for name, value, allowed in choices:
            if value not in allowed:
                raise ValueError(f"{name}={value!r}: expected one of {allowed}")
        if render_mode is not None and render_mode not in render_modes:
            raise ValueError(f"render_mode={render_mode!r}: expected one of {list(render_modes)} or None")
        if render_mode == "human":
            from ..sim.display import require_display

            require_display()  # PyBullet's GUI would end the interpreter instead
        counts: tuple[tuple[str, Any], ...] = (
            ("history_len", history_len),
            ("forecast_len", forecast_len),
            ("episode_steps", episode_steps),
            ("predictor_history_len", predictor_history_len),
        )
        for name, count in counts:
            if (
                isinstance(count, bool)
                or not isinstance(count, (int, np.integer, float))
                or int(count) != count
                or count < 1
            ):
                raise ValueError(f"{name} must be a positive integer, got {count!r}")
        flags: tuple[tuple[str, Any], ...] = (
            ("mirror", mirror),
            ("action_labels", action_labels),
            ("render_forecast", render_forecast),
        )
        for name, flag in flags:
            if not isinstance(flag, (bool, np.bool_)):
                raise TypeError(f"{name} must be True or False, got {flag!r}")
        distance = _finite(distance, "distance")
        if distance <= 0:
            raise ValueError(f"distance must be > 0 (metres between robot and person), got {distance!r}")
        if not (
            isinstance(render_size, (tuple, list))
            and len(render_size) == 2
            and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in render_size)
        ):
            raise ValueError(f"render_size must be (width, height) positive integers, got {render_size!r}")
        if predictor_kwargs is not None and not isinstance(predictor_kwargs, dict):
            raise TypeError(f"predictor_kwargs must be a dict, got {type(predictor_kwargs).__name__}")
        if data_dir is not None and motion != "h36m":
            raise ValueError(f"data_dir={str(data_dir)!r} is only read with motion='h36m' (motion={motion!r})")
        if observation_source == "camera" and robot_model != "pybullet":
            raise ValueError("observation_source='camera' renders the robot's camera: it needs robot_model='pybullet'")
        self.representation, self.mirror = representation, bool(mirror)
        self.blind_continuation, self.observation_source, self.robot_model = (
            blind_continuation,
            observation_source,
            robot_model,
        )
        self.history_len, self.forecast_len = int(history_len), int(forecast_len)
        self.episode_steps, self.distance, self.action_labels = int(episode_steps), distance, bool(action_labels)
        self.render_mode, self.render_forecast, self.render_size = render_mode, render_forecast, tuple(render_size)
        horizon_ms = default_horizon_ms if horizon_ms is None else _finite(horizon_ms, "horizon_ms")
        if horizon_ms < 0:
            raise ValueError(f"horizon_ms must be >= 0, got {horizon_ms}")
        self.horizon = int(round(horizon_ms * FPS / 1000.0))
        self.motion, self.data_dir, self.subjects, self.actions = motion, data_dir, subjects, actions
        self.predictor, self.predictor_kwargs = predictor, dict(predictor_kwargs or {})
        self.predictor_history_len = int(predictor_history_len)
        # The frames seen before step 0 do not depend on whether a forecaster is plugged in, so
        # the same seed replays the same person with and without one.
        self.warmup = max(self.history_len, self.predictor_history_len)
        observed_s = default_observed_s if observed_s is None else _finite(observed_s, "observed_s")
        if observed_s is not None and observed_s < 0:
            raise ValueError(f"observed_s must be >= 0, got {observed_s}")
        # Steps of the episode during which the person is seen; the warmup before step 0 is
        # always observed, so the observed prefix is never shorter than the history.
        self.observed_steps = None if observed_s is None else int(round(observed_s * FPS))
        self.clip_frames = self.warmup + self.episode_steps + max(self.forecast_len, self.horizon) + 1

    def make_forecaster(self):
        return forecasting.make(self.predictor, **self.predictor_kwargs) if self.predictor is not None else None

    def make_belief(self, forecaster, num_episodes: int = 1) -> ForecastBelief:
        return ForecastBelief(
            forecaster,
            num_episodes,
            representation=self.representation,
            mirror=self.mirror,
            history_len=self.history_len,
            forecast_len=self.forecast_len,
            predictor_history_len=self.predictor_history_len,
            warmup=self.warmup,
            episode_steps=self.episode_steps,
            observed_steps=self.observed_steps,
            blind_continuation=self.blind_continuation,
        )

    def observation_space(self, with_forecast: bool) -> spaces.Dict:
        dim, bound = DIMENSIONS[self.representation], BOUNDS[self.representation]
        obs: dict[str, spaces.Space] = {"history": spaces.Box(-bound, bound, (self.history_len, dim), np.float32)}
        if with_forecast:
            obs["forecast"] = spaces.Box(-bound, bound, (self.forecast_len, dim), np.float32)
        obs["robot"] = spaces.Box(-1.0, 1.0, (24,), np.float32)
        if self.observed_steps is not None:
            obs["observed"] = spaces.Box(0.0, 1.0, (1,), np.float32)
        return spaces.Dict(obs)

    def label(self, clip) -> str | None:
        """The action label the forecaster gets for ``clip`` (None without ``action_labels``)."""
        return clip.action if (self.action_labels and clip.action in ACTIONS) else None


def check_action(action, shape) -> np.ndarray:
    action = np.asarray(action, dtype=np.float64)
    if action.shape != tuple(shape):
        raise ValueError(f"action must have shape {tuple(shape)}, got {action.shape}")
    if not np.all(np.isfinite(action)):
        raise ValueError(f"action contains NaN or inf: {action}")
    return action


class SettingsAttributes:
    """The validated settings as attributes of an env (agents, wrappers and tests read them)."""

    representation: str
    mirror: bool
    blind_continuation: str
    observation_source: str
    robot_model: str
    history_len: int
    forecast_len: int
    episode_steps: int
    distance: float
    action_labels: bool
    render_forecast: bool
    render_size: tuple[int, int]
    horizon: int
    predictor_history_len: int
    warmup: int
    observed_steps: int | None
    clip_frames: int

    def _adopt(self, settings: EnvSettings) -> None:
        for name in SettingsAttributes.__annotations__:
            setattr(self, name, getattr(settings, name))


class PepperHRIEnv(SettingsAttributes, gym.Env):
    """Base class: a PyBullet Pepper faces a replayed person (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": FPS}

    #: Target frame offset in frames (0: the current pose); set by subclasses.
    default_horizon_ms: float = 0.0
    #: Seconds observed before the person is hidden; None = always observed.
    default_observed_s: float | None = None
    #: Steps before the episode is truncated, when ``episode_steps`` is not given.
    default_episode_steps: int = 200

    def __init__(self, **kwargs):
        kwargs.setdefault("episode_steps", self.default_episode_steps)
        self.settings = cfg = EnvSettings(
            default_horizon_ms=self.default_horizon_ms,
            default_observed_s=self.default_observed_s,
            render_modes=self.metadata["render_modes"],
            **kwargs,
        )
        self._adopt(cfg)
        self.render_mode = cfg.render_mode
        self.motion_source = make_motion_source(
            cfg.motion, data_dir=cfg.data_dir, subjects=cfg.subjects, actions=cfg.actions
        )
        self.forecaster = cfg.make_forecaster()
        self.belief = cfg.make_belief(self.forecaster)
        self.observation_space = cfg.observation_space(self.forecaster is not None)
        self.action_space = spaces.Box(-1.0, 1.0, (len(CONTROLLED_JOINTS),), np.float32)
        self.joint_names = CONTROLLED_JOINTS
        self._perception = None  # built with the scene (camera source only)
        self._scene = None  # built on first reset, so gym.make stays cheap
        self._motor: Any = None
        self.clip: Any = None
        self.truth: ClipTruth | None = None

    # ----------------------------------------------------------------- mapping helpers
    action_to_angles = staticmethod(action_to_angles)
    angles_to_action = staticmethod(angles_to_action)

    def encode(self, frames: np.ndarray) -> np.ndarray:
        """(T, 99) exp-map frames -> (T, D) observation rows in the env's representation."""
        return encode(frames, self.representation, self.mirror)

    @property
    def frame_index(self) -> int:
        """The clip index of the current (latest observed or believed) frame."""
        return int(self.belief.t[0])

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._build()
        clip = self.motion_source.sample(self.np_random, self.clip_frames)
        if len(clip) < self.clip_frames:
            raise ValueError(f"motion source gave a clip of {len(clip)} frames, need {self.clip_frames}")
        self.clip = clip
        self.truth = truth = ClipTruth.compute(clip.angles, self.representation, self.mirror)
        t = self.warmup - 1
        first_target = truth.targets[t + self.horizon]
        if self.observation_source == "camera":
            self._scene.robot.reset_pose(first_target)  # its arms may be in view
            seen, seen_encoded = self._perceive_warmup(), None
        else:
            seen, seen_encoded = clip.angles[: t + 1], truth.encoded[: t + 1]
        self.belief.begin(
            [0],
            seen[None],
            None if seen_encoded is None else seen_encoded[None],
            labels=[self.settings.label(clip)],
            clips=[clip],
        )
        self._motor.reset_pose(first_target)
        self._show()
        return self._observation(), self._info()

    def step(self, action):
        if self.clip is None:
            raise RuntimeError("call reset() before step()")
        if self.belief.step_count[0] >= self.episode_steps:
            raise RuntimeError(f"the episode is over (truncated after {self.episode_steps} steps): call reset()")
        action = check_action(action, self.action_space.shape)
        self._motor.command(action_to_angles(action))
        state = self._motor.joint_state()
        target = self.frame_index + self.horizon
        reward, terms = tracking_reward(state[0], self.truth.targets[target], self.truth.human_dirs[target])
        t = self.frame_index + 1
        observed = self.observed_steps is None or self.belief.step_count[0] + 1 < self.observed_steps
        if observed and self.observation_source == "camera":
            frame, encoded = self._perception(self.truth.actor_joints[t]).frame.astype(np.float32), None
        else:
            frame, encoded = self.clip.angles[t], self.truth.encoded[t][None]
        self.belief.advance(frame[None], encoded=encoded)
        self._show()
        truncated = bool(self.belief.step_count[0] >= self.episode_steps)
        info = self._info()
        info.update({f"reward_{name}": value for name, value in terms.items()})
        return self._observation(state), float(reward), False, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            if self._scene is None:
                raise RuntimeError("call reset() before render()")
            self._sync_scene_robot()
            return self._scene.render(*self.render_size)
        return None

    def close(self):
        if self._scene is not None:
            self._scene.close()
            self._scene = None
            self._perception = None
        self._motor = None
        self.clip = None

    # ----------------------------------------------------------------- internals
    def is_observed(self) -> bool:
        """Whether the person is seen at the current frame (always, except in the blind env)."""
        return bool(self.belief.is_observed()[0])

    def _clip_truth(self) -> ClipTruth:
        if self.truth is None:
            raise RuntimeError("call reset() first")
        return self.truth

    def _build(self) -> None:
        """The scene (PyBullet: for the motors, or only to render and to look through the
        camera) and the motor model, once."""
        needs_scene = self.robot_model == "pybullet" or self.render_mode is not None
        if self._scene is None and needs_scene:
            from ..sim.scene import Scene

            self._scene = Scene(
                distance=self.distance,
                gui=self.render_mode == "human",
                ghost=self.render_forecast and self.forecaster is not None and self.render_mode is not None,
            )
        if self._motor is None:
            if self.robot_model == "pybullet":
                self._motor = _SceneMotor(self._scene)
            else:
                from ..robots.pepper_kinematic import KinematicPepper

                self._motor = KinematicPepper(1)

    def _sync_scene_robot(self) -> None:
        """With the kinematic model, pose the rendered PyBullet robot where the model is."""
        if self.robot_model == "kinematic" and self._scene is not None and self._motor is not None:
            self._scene.robot.reset_pose(self._motor.joint_state()[0])

    def _perceive_warmup(self) -> np.ndarray:
        """Camera source: the warmup frames 0..t as the robot perceives them, (t + 1, 99)."""
        if self._perception is None:
            from ..perception import SimulatedPerception

            self._perception = SimulatedPerception(self._scene)
        # The detector's noise is drawn from the env's RNG, so reset(seed=...) fixes it too.
        self._perception.reset(seed=int(self.np_random.integers(2**31 - 1)))
        return np.stack(
            [self._perception(self._clip_truth().actor_joints[i]).frame for i in range(self.warmup)]
        ).astype(np.float32)

    def _observation(self, robot_state=None) -> dict:
        # The robot does not move between the reward and the observation: read it once a step.
        angles, velocities = robot_state if robot_state is not None else self._motor.joint_state()
        return {k: v[0] for k, v in self.belief.observation(angles[None], velocities[None]).items()}

    def _info(self) -> dict:
        t = self.frame_index
        return {
            "frame": t,
            "observed": self.is_observed(),
            "action": self.clip.action,
            "target_angles": self._clip_truth().targets[t + self.horizon].copy(),
        }

    def _show(self) -> None:
        """The replayed person and the forecast ghost (the furthest forecast frame: where the
        robot expects the person to be) in the scene."""
        if self._scene is None:
            return
        t, truth = self.frame_index, self._clip_truth()
        self._scene.set_person(truth.actor_joints[t])
        if self._scene.ghost is not None and self.belief.forecast is not None:
            self._scene.set_ghost(ghost_joints(self.belief.forecast[0, -1], truth.actor_rot[t], truth.actor_pos[t]))


class _SceneMotor:
    """PyBullet's position motors in the scene, behind the motor-model interface."""

    def __init__(self, scene):
        self.scene = scene

    def reset_pose(self, angles: np.ndarray) -> None:
        self.scene.robot.reset_pose(angles)

    def command(self, angles: np.ndarray) -> None:
        self.scene.robot.command(angles)
        self.scene.step_physics()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.scene.robot.joint_state()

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

from ..motion import FPS
from ..motion.sources import make_motion_source
from ..rewards import tracking_reward
from ..robots.base import CONTROLLED_JOINTS
from .episode import BLIND_CONTINUATIONS, HOLD_AFTER_FRAMES, ClipTruth, blind_plan, ghost_joints
from .settings import OBSERVATION_SOURCES, ROBOT_MODELS, EnvSettings, SettingsAttributes, check_action
from .representation import (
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

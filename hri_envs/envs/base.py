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

The episode itself (clip, truth, belief, motors, reward) is the engine's
(:class:`hri_envs.envs.engine.EpisodeEngine`, one episode here); this class adds Gymnasium's
seeding, the scene (for the PyBullet motors, rendering and the camera) and the camera source.

Observation source (``observation_source=``): ``"mocap"`` (default) observes the clip's true
frames; ``"camera"`` observes what the robot's camera shows, through
:class:`hri_envs.perception.SimulatedPerception` (render the head camera at a fixed head pose,
detect BODY_25 keypoints, lift them with the depth image, convert them to exp-map frames):
every observed frame, the warmup frames before step 0 included (the actor is posed and
perceived frame by frame at reset), reaches ``history`` and the forecaster that way. The
target and the reward still come from the true frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from ..motion import FPS
from ..motion.sources import make_motion_source
from ..robots.base import CONTROLLED_JOINTS
from .engine import EpisodeEngine, MocapSight, check_action, check_seed
from .episode import BLIND_CONTINUATIONS, HOLD_AFTER_FRAMES, ClipTruth, blind_plan
from .representation import (
    EXPMAP_BOUND,
    EXPMAP_TRANSLATION_SCALE,
    POSITION_BOUND,
    REPRESENTATIONS,
    action_to_angles,
    angles_to_action,
    encode,
)
from .settings import OBSERVATION_SOURCES, ROBOT_MODELS, EnvSettings, SettingsView

__all__ = [
    "PepperHRIEnv",
    "EnvSettings",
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


class PepperHRIEnv(SettingsView, gym.Env):
    """Base class: a PyBullet Pepper faces a replayed person (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": FPS}

    #: Target frame offset in frames (0: the current pose); set by subclasses.
    default_horizon_ms: float = 0.0
    #: Seconds observed before the person is hidden; None = always observed.
    default_observed_s: float | None = None
    #: Steps before the episode is truncated, when ``episode_steps`` is not given.
    default_episode_steps: int = 200
    #: The keywords' class, the episodes' engine and the action's components (an env with other
    #: keywords, episodes or actions subclasses them).
    settings_class: type[EnvSettings] = EnvSettings
    engine_class: type[EpisodeEngine] = EpisodeEngine
    action_names: tuple[str, ...] = CONTROLLED_JOINTS

    @classmethod
    def settings_from(cls, kwargs: dict[str, Any], render_modes: Sequence[str] | None = None) -> EnvSettings:
        """The settings of this env made with ``kwargs`` (the class's defaults where they say
        nothing; ``render_modes``: the modes allowed, by default the class's own)."""
        return cls.settings_class.from_keywords(
            kwargs,
            horizon_ms=cls.default_horizon_ms,
            observed_s=cls.default_observed_s,
            episode_steps=cls.default_episode_steps,
            render_modes=cls.metadata["render_modes"] if render_modes is None else render_modes,
        )

    def __init__(self, **kwargs: Any) -> None:
        self.settings = settings = self.settings_from(kwargs)
        self.render_mode = settings.render_mode
        motion = make_motion_source(
            settings.motion, data_dir=settings.data_dir, subjects=settings.subjects, actions=settings.actions
        )
        self.engine = self.engine_class(settings, 1, settings.make_forecaster(), motion)
        self.observation_space = settings.observation_space(self.forecaster is not None)
        self.action_space = settings.action_space()
        self.joint_names = CONTROLLED_JOINTS
        self._scene: Any = None  # built on first reset, so gym.make stays cheap

    # ----------------------------------------------------------------- the engine's episode
    @property
    def forecaster(self) -> Any:
        return self.engine.forecaster

    @property
    def motion_source(self) -> Any:
        return self.engine.motion_source

    @property
    def belief(self):
        """The episode's :class:`~hri_envs.envs.episode.ForecastBelief`."""
        return self.engine.belief

    @property
    def clip(self) -> Any:
        """The replayed clip (None before the first reset)."""
        return self.engine.clips[0]

    @property
    def truth(self) -> ClipTruth | None:
        return self.engine.truths[0]

    @property
    def frame_index(self) -> int:
        """The clip index of the current (latest observed or believed) frame."""
        return int(self.engine.belief.t[0])

    def is_observed(self) -> bool:
        """Whether the person is seen at the current frame (always, except in the blind env)."""
        return bool(self.engine.belief.is_observed()[0])

    # ----------------------------------------------------------------- mapping helpers
    action_to_angles = staticmethod(action_to_angles)
    angles_to_action = staticmethod(angles_to_action)

    def encode(self, frames: np.ndarray) -> np.ndarray:
        """(T, 99) exp-map frames -> (T, D) observation rows in the env's representation."""
        return encode(frames, self.settings.representation, self.settings.mirror)

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=check_seed(seed))
        self._build()
        self.engine.rngs[0] = self.np_random  # one generator: gym's, seeded above
        self.engine.reset()
        self._show()
        return self._observation(), self._info()

    def step(self, action: Any):
        self.engine.check_steppable()
        action = check_action(action, (len(CONTROLLED_JOINTS),), self.action_names)
        rewards, terms = self.engine.step(action[None])
        self._show()
        truncated = bool(self.engine.belief.step_count[0] >= self.settings.episode_steps)
        info = self._info()
        info.update({f"reward_{name}": float(value[0]) for name, value in terms.items()})
        return self._observation(), float(rewards[0]), False, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            if self._scene is None:
                raise RuntimeError("call reset() before render()")
            return self._scene.render(*self.settings.render_size)
        return None

    def close(self):
        self.engine.close()
        if self._scene is not None:
            self._scene.close()
            self._scene = None
            self.engine.sight = MocapSight()  # a camera sight looks through the scene just closed

    # ----------------------------------------------------------------- internals
    def _build(self) -> None:
        """The scene (PyBullet: for the motors, or only to render and to look through the
        camera) and the motors, once."""
        s = self.settings
        if self._scene is None and (s.robot_model == "pybullet" or s.render_mode is not None):
            self._scene = self.make_scene(
                s,
                gui=s.render_mode == "human",
                ghost=s.render_forecast and self.forecaster is not None and s.render_mode is not None,
            )
            if s.observation_source == "camera":
                from ..perception import SimulatedPerception

                self.engine.sight = CameraSight(SimulatedPerception(self._scene, detector=s.detector))
        if self.engine.motors is None:
            if s.robot_model == "pybullet":
                from ..robots.pepper_sim import PyBulletMotors

                self.engine.motors = PyBulletMotors([self._scene.robot])
            else:
                from ..robots.pepper_kinematic import KinematicPepper

                self.engine.motors = KinematicPepper(1)

    @staticmethod
    def make_scene(settings: EnvSettings, gui: bool = False, ghost: bool = False) -> Any:
        """The PyBullet scene of one episode (the vector env makes its scenes here too)."""
        from ..sim.scene import Scene

        return Scene(distance=settings.distance, gui=gui, ghost=ghost)

    def _show(self) -> None:
        """The person, the forecast ghost and (kinematic motors) the robot in the rendered scene."""
        if self._scene is not None and self.render_mode is not None:
            self.engine.show(self._scene, 0, robot=self.settings.robot_model == "kinematic")

    def _observation(self) -> dict:
        return {k: v[0] for k, v in self.engine.observation().items()}

    def _info(self) -> dict:
        info = self.engine.info()
        return {
            "frame": int(info["frame"][0]),
            "observed": bool(info["observed"][0]),
            "action": info["action"][0],
            "target_angles": info["target_angles"][0],
        }


class CameraSight(MocapSight):
    """The robot sees the person through its head camera (``observation_source="camera"``): the
    scene's actor posed at each true frame, perceived by
    :class:`~hri_envs.perception.SimulatedPerception`. One episode."""

    def __init__(self, perception):
        self.perception = perception

    def warmup(self, engine: EpisodeEngine, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        (row,) = rows
        # The detector's noise is drawn from the episode's generator, so reset(seed=...) fixes it too.
        self.perception.reset(seed=int(engine.rngs[row].integers(2**31 - 1)))
        truth = engine.truth(row)
        frames = [self.perception(truth.actor_joints[i]).frame for i in range(engine.settings.warmup)]
        return np.stack(frames).astype(np.float32)[None], None

    def next_frames(self, engine: EpisodeEngine) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        observed_steps = engine.settings.observed_steps
        if observed_steps is not None and engine.belief.step_count[0] + 1 >= observed_steps:
            return super().next_frames(engine)  # blind: the belief does not read the frame
        t = int(engine.belief.t[0]) + 1
        frame = self.perception(engine.truth(0).actor_joints[t]).frame.astype(np.float32)
        return frame[None], None, None

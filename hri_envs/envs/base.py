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

Representations (``representation=``):

* ``"pepper"`` (default, D = 12): each frame retargeted onto Pepper (:func:`hri_envs.retarget.retarget`)
  and mapped like an action onto [-1, 1]; a policy reads the person in its own action units.
* ``"positions"`` (D = 96): the 32 joints' 3D positions relative to the pelvis, in the
  pelvis frame, metres (bounded by +-2.5).
* ``"expmap"`` (D = 99): the raw exp-map frame, root translation increments / 100 mm, every
  other column / pi, clipped to +-3.

Action: a Box in [-1, 1]^12, absolute position targets mapped linearly onto Pepper's limits
(:func:`action_to_angles`, :func:`angles_to_action`) in ``CONTROLLED_JOINTS`` order.

Observation source (``observation_source=``): ``"mocap"`` (default) observes the clip's true
frames; ``"camera"`` observes what the robot's camera shows, through
:class:`hri_envs.perception.SimulatedPerception` (render the head camera at a fixed head pose,
detect BODY_25 keypoints, lift them with the depth image, convert them to exp-map frames):
every observed frame, the warmup frames before step 0 included (the actor is posed and
perceived frame by frame at reset), reaches ``history`` and the forecaster that way. The
target and the reward still come from the true frames.
"""

from __future__ import annotations

import inspect
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .. import forecasting
from ..motion import ACTIONS, FPS, forward_kinematics, in_place_joints, skeleton as sk
from ..motion.sources import make_motion_source
from ..retarget import human_limb_directions, retarget
from ..rewards import tracking_reward
from ..robots.base import CONTROLLED_JOINTS
from ..robots.pepper_model import limits as _pepper_limits

REPRESENTATIONS = ("pepper", "positions", "expmap")
OBSERVATION_SOURCES = ("mocap", "camera")
#: How a blinded forecaster continues: one long forecast made when the person disappears
#: ("rollout"); the first second of it, then its last frame held ("rollout_1s_hold": the
#: benchmark horizon the forecasters are trained for); or its own first forecast frame fed
#: back every step ("feedback").
BLIND_CONTINUATIONS = ("rollout", "rollout_1s_hold", "feedback")
HOLD_AFTER_FRAMES = 25
POSITION_BOUND = 2.5
EXPMAP_TRANSLATION_SCALE = 100.0  # mm per frame -> ~[-1, 1]
EXPMAP_BOUND = 3.0

_LOWER, _UPPER, _VMAX = (np.asarray(a, dtype=np.float64) for a in _pepper_limits())
_MID, _HALF = (_UPPER + _LOWER) / 2.0, (_UPPER - _LOWER) / 2.0


def _finite(value: Any, name: str) -> float:
    """``value`` as a finite float, or a ValueError naming the keyword."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not np.isfinite(out):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return out


def blind_plan(continuation: str, forecast, length: int) -> np.ndarray:
    """The ``length`` frames a robot blinded now plays, for the ``"rollout"`` and
    ``"rollout_1s_hold"`` continuations; ``forecast(horizon)`` gives the next (horizon, 99)
    frames from everything seen (the env and the demonstration loop pass their own)."""
    if continuation == "rollout_1s_hold":
        first = forecast(min(length, HOLD_AFTER_FRAMES))
        return np.concatenate([first, np.repeat(first[-1:], length - len(first), axis=0)])
    return forecast(length)


def action_to_angles(action: np.ndarray) -> np.ndarray:
    """[-1, 1]^12 actions -> joint angles (rad) on Pepper's limits (clipped), CONTROLLED_JOINTS order."""
    return _MID + _HALF * np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)


def angles_to_action(angles: np.ndarray) -> np.ndarray:
    """Joint angles (rad, ..., 12) -> actions in [-1, 1] (the inverse of :func:`action_to_angles`)."""
    return np.clip((np.asarray(angles, dtype=np.float64) - _MID) / _HALF, -1.0, 1.0)


class PepperHRIEnv(gym.Env):
    """Base class: a PyBullet Pepper faces a replayed person (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": FPS}

    #: Target frame offset in frames (0: the current pose); set by subclasses.
    default_horizon_ms: float = 0.0
    #: Seconds observed before the person is hidden; None = always observed.
    default_observed_s: float | None = None

    def __init__(self, motion: Any = "synthetic", data_dir: str | None = None, subjects=None, actions=None,
                 predictor: Any = "zero_velocity", predictor_kwargs: dict | None = None,
                 history_len: int = 10, forecast_len: int = 10, representation: str = "pepper",
                 mirror: bool = True, horizon_ms: float | None = None, distance: float = 2.0,
                 episode_steps: int = 200, predictor_history_len: int = 50, action_labels: bool = False,
                 observed_s: float | None = None, blind_continuation: str = "rollout",
                 render_mode: str | None = None, render_forecast: bool = True,
                 render_size: tuple[int, int] = (480, 320), observation_source: str = "mocap"):
        if representation not in REPRESENTATIONS:
            raise ValueError(f"representation={representation!r}: expected one of {REPRESENTATIONS}")
        if blind_continuation not in BLIND_CONTINUATIONS:
            raise ValueError(f"blind_continuation={blind_continuation!r}: expected one of {BLIND_CONTINUATIONS}")
        self.blind_continuation = blind_continuation
        if observation_source not in OBSERVATION_SOURCES:
            raise ValueError(f"observation_source={observation_source!r}: expected one of {OBSERVATION_SOURCES}")
        self.observation_source = observation_source
        self._perception = None  # built with the scene (camera source only)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: expected one of {self.metadata['render_modes']} or None")
        if render_mode == "human":
            from ..sim.display import require_display

            require_display()  # PyBullet's GUI would end the interpreter instead
        for name, value in (("history_len", history_len), ("forecast_len", forecast_len),
                            ("episode_steps", episode_steps), ("predictor_history_len", predictor_history_len)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer, float)) or int(value) != value \
                    or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        for name, value in (("mirror", mirror), ("action_labels", action_labels), ("render_forecast", render_forecast)):
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError(f"{name} must be True or False, got {value!r}")
        distance = _finite(distance, "distance")
        if distance <= 0:
            raise ValueError(f"distance must be > 0 (metres between robot and person), got {distance!r}")
        if not (isinstance(render_size, (tuple, list)) and len(render_size) == 2
                and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in render_size)):
            raise ValueError(f"render_size must be (width, height) positive integers, got {render_size!r}")
        if predictor_kwargs is not None and not isinstance(predictor_kwargs, dict):
            raise TypeError(f"predictor_kwargs must be a dict, got {type(predictor_kwargs).__name__}")
        if data_dir is not None and motion != "h36m":
            raise ValueError(f"data_dir={str(data_dir)!r} is only read with motion='h36m' (motion={motion!r})")
        self.representation = representation
        self.mirror = bool(mirror)
        self.history_len, self.forecast_len = int(history_len), int(forecast_len)
        self.episode_steps = int(episode_steps)
        self.distance = distance
        self.action_labels = bool(action_labels)
        self.render_mode, self.render_forecast, self.render_size = render_mode, render_forecast, tuple(render_size)
        horizon_ms = self.default_horizon_ms if horizon_ms is None else _finite(horizon_ms, "horizon_ms")
        if horizon_ms < 0:
            raise ValueError(f"horizon_ms must be >= 0, got {horizon_ms}")
        self.horizon = int(round(horizon_ms * FPS / 1000.0))
        self.motion_source = make_motion_source(motion, data_dir=data_dir, subjects=subjects, actions=actions)
        self.forecaster = forecasting.make(predictor, **(predictor_kwargs or {})) if predictor is not None else None
        # The streaming form (reset / observe / forecast) when the forecaster has it, else predict.
        self._streaming = self.forecaster is not None and all(
            callable(getattr(self.forecaster, m, None)) for m in ("reset", "observe", "forecast"))
        self.predictor_history_len = int(predictor_history_len)
        # The frames seen before step 0 do not depend on whether a forecaster is plugged in, so
        # the same seed replays the same person with and without one.
        self.warmup = max(self.history_len, self.predictor_history_len)
        observed_s = self.default_observed_s if observed_s is None else _finite(observed_s, "observed_s")
        if observed_s is not None and observed_s < 0:
            raise ValueError(f"observed_s must be >= 0, got {observed_s}")
        # Steps of the episode during which the person is seen; the warmup before step 0 is
        # always observed, so the observed prefix is never shorter than the history.
        self.observed_steps = None if observed_s is None else int(round(observed_s * FPS))
        self.clip_frames = self.warmup + self.episode_steps + max(self.forecast_len, self.horizon) + 1

        dim = {"pepper": 12, "positions": 96, "expmap": 99}[representation]
        bound = {"pepper": 1.0, "positions": POSITION_BOUND, "expmap": EXPMAP_BOUND}[representation]
        obs = {"history": spaces.Box(-bound, bound, (self.history_len, dim), np.float32)}
        if self.forecaster is not None:
            obs["forecast"] = spaces.Box(-bound, bound, (self.forecast_len, dim), np.float32)
        obs["robot"] = spaces.Box(-1.0, 1.0, (24,), np.float32)
        if self.observed_steps is not None:
            obs["observed"] = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.observation_space = spaces.Dict(obs)
        self.action_space = spaces.Box(-1.0, 1.0, (len(CONTROLLED_JOINTS),), np.float32)
        self.joint_names = CONTROLLED_JOINTS

        self._scene = None  # built on first reset, so gym.make stays cheap
        self._clip = None

    # ----------------------------------------------------------------- mapping helpers
    action_to_angles = staticmethod(action_to_angles)
    angles_to_action = staticmethod(angles_to_action)

    def encode(self, frames: np.ndarray) -> np.ndarray:
        """(T, 99) exp-map frames -> (T, D) observation rows in the env's representation."""
        frames = np.asarray(frames, dtype=np.float64)
        if self.representation == "expmap":
            out = frames / np.pi
            out[:, :3] = frames[:, :3] / EXPMAP_TRANSLATION_SCALE
            return np.clip(out, -EXPMAP_BOUND, EXPMAP_BOUND).astype(np.float32)
        pos, rots = forward_kinematics(frames, return_rotations=True)
        if self.representation == "positions":
            return np.clip(pos.reshape(len(frames), 96), -POSITION_BOUND, POSITION_BOUND).astype(np.float32)
        return angles_to_action(retarget(pos, head_rotation=rots[:, sk.HEAD], mirror=self.mirror)).astype(np.float32)

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self._scene is None:
            from ..sim.scene import Scene

            self._scene = Scene(distance=self.distance, gui=self.render_mode == "human",
                                ghost=self.render_forecast and self.forecaster is not None and self.render_mode is not None)
        clip = self.motion_source.sample(self.np_random, self.clip_frames)
        if len(clip) < self.clip_frames:
            raise ValueError(f"motion source gave a clip of {len(clip)} frames, need {self.clip_frames}")
        self._clip = clip
        self._prepare_clip(clip)
        self._step = 0
        self._t = self.warmup - 1
        self._label = [clip.action] if (self.action_labels and clip.action in ACTIONS) else None
        self._plan, self._plan_t = None, None  # the blind rollout, made when the person disappears
        seen, seen_repr = clip.angles, self._repr
        if self.observation_source == "camera":
            self._scene.robot.reset_pose(self._targets[self._t + self.horizon])  # its arms may be in view
            seen = self._perceive_warmup()
            seen_repr = self.encode(seen)
        # What the robot believes it has seen: observed frames while observed, its forecasts after.
        self._belief = deque((seen[i] for i in range(self._t + 1)), maxlen=max(self.warmup, 1))
        self._history = deque((seen_repr[i] for i in range(self._t - self.history_len + 1, self._t + 1)),
                              maxlen=self.history_len)
        if self._streaming:
            self._reset_forecaster()
            for frame in self._belief:
                self.forecaster.observe(np.asarray(frame, np.float32)[None])
        self._forecast_frames = self._run_forecaster()
        self._scene.robot.reset_pose(self._targets[self._t + self.horizon])
        self._scene.set_person(self._actor_joints[self._t])
        self._update_ghost()
        return self._observation(), self._info()

    def step(self, action):
        if self._clip is None:
            raise RuntimeError("call reset() before step()")
        if self._step >= self.episode_steps:
            raise RuntimeError(f"the episode is over (truncated after {self.episode_steps} steps): call reset()")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action contains NaN or inf: {action}")
        self._scene.robot.command(action_to_angles(action))
        self._scene.step_physics()
        state = self._scene.robot.joint_state()
        angles = state[0]
        target = self._t + self.horizon
        reward, terms = tracking_reward(angles, self._targets[target], self._human_dirs[target])
        self._step += 1
        self._t += 1
        observed = self.is_observed()
        mocap = observed and self.observation_source == "mocap"
        if mocap:
            new_frame = self._clip.angles[self._t]
        elif observed:  # through the camera
            new_frame = self._perception(self._actor_joints[self._t]).frame.astype(np.float32)
        elif self._forecast_frames is not None and self.blind_continuation != "feedback":
            if self._plan is None:  # blinded now: one forecast from everything seen, to the clip's end
                self._plan_t = self._t
                length = self.warmup + self.episode_steps + self.forecast_len - self._t
                t_seen = self._t - 1
                self._plan = blind_plan(self.blind_continuation,
                                        lambda h: self._run_forecaster(horizon=h, t=t_seen), length)
            new_frame = self._plan[self._t - self._plan_t]
        elif self._forecast_frames is not None:
            new_frame = self._forecast_frames[0]
        else:  # blind without a forecaster: the robot holds the last pose it saw
            new_frame = self._belief[-1]
        self._belief.append(new_frame)
        self._history.append(self._repr[self._t] if mocap else self.encode(new_frame[None])[0])
        if self._plan is not None and not observed:
            k = self._t - self._plan_t
            self._forecast_frames = self._plan[k + 1:k + 1 + self.forecast_len]
        else:
            if self._streaming:
                self.forecaster.observe(np.asarray(new_frame, np.float32)[None])
            self._forecast_frames = self._run_forecaster()
        self._scene.set_person(self._actor_joints[self._t])
        self._update_ghost()
        truncated = self._step >= self.episode_steps
        info = self._info()
        info.update({f"reward_{name}": value for name, value in terms.items()})
        return self._observation(state), float(reward), False, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            if self._scene is None:
                raise RuntimeError("call reset() before render()")
            return self._scene.render(*self.render_size)
        return None

    def close(self):
        if self._scene is not None:
            self._scene.close()
            self._scene = None
            self._perception = None
        self._clip = None

    # ----------------------------------------------------------------- internals
    def is_observed(self) -> bool:
        """Whether the person is seen at the current frame (always, except in the blind env)."""
        return self.observed_steps is None or self._step < self.observed_steps

    def _prepare_clip(self, clip) -> None:
        """Everything per-clip, once per reset: FK, retargeted targets, directions, actor poses."""
        pos, rots = forward_kinematics(clip.angles, return_rotations=True)
        self._targets = retarget(pos, head_rotation=rots[:, sk.HEAD], mirror=self.mirror)
        self._human_dirs = human_limb_directions(pos, mirror=self.mirror)
        actor, self._actor_rot, self._actor_pos = in_place_joints(clip.angles, return_root=True)
        self._actor_joints = actor
        self._repr = angles_to_action(self._targets).astype(np.float32) if self.representation == "pepper" \
            else self.encode(clip.angles)

    def _perceive_warmup(self) -> np.ndarray:
        """Camera source: the warmup frames 0..t as the robot perceives them, (t + 1, 99)."""
        if self._perception is None:
            from ..perception import SimulatedPerception

            self._perception = SimulatedPerception(self._scene)
        # The detector's noise is drawn from the env's RNG, so reset(seed=...) fixes it too.
        self._perception.reset(seed=int(self.np_random.integers(2**31 - 1)))
        return np.stack([self._perception(self._actor_joints[i]).frame for i in range(self._t + 1)]).astype(np.float32)

    def _reset_forecaster(self) -> None:
        """Start the forecaster's stream; with ``action_labels``, pass the clip's label to a
        streaming forecaster whose ``reset`` takes ``actions`` (the label of every stream)."""
        if self._label is not None and "actions" in inspect.signature(self.forecaster.reset).parameters:
            self.forecaster.reset(1, actions=self._label)
        else:
            self.forecaster.reset(1)

    def _run_forecaster(self, horizon: int | None = None, t: int | None = None) -> np.ndarray | None:
        """The next ``horizon`` (default ``forecast_len``) frames after frame ``t`` (default the
        current one) from the frames believed so far."""
        if self.forecaster is None:
            return None
        horizon = self.forecast_len if horizon is None else int(horizon)
        if hasattr(self.forecaster, "bind_episode"):
            self.forecaster.bind_episode(self._clip, self._t if t is None else t)
        if self._streaming:
            frames = self.forecaster.forecast(horizon)
        else:
            history = np.asarray(self._belief, dtype=np.float32)[-self.predictor_history_len:][None]
            frames = self.forecaster.predict(history, horizon, actions=self._label)
        frames = np.asarray(frames, dtype=np.float32)
        if frames.shape != (1, horizon, 99):
            raise ValueError(f"forecaster {self._forecaster_name()} returned shape {frames.shape}, "
                             f"expected (1, {horizon}, 99)")
        if not np.all(np.isfinite(frames)):
            bad = np.argwhere(~np.isfinite(frames[0]))[0]
            raise ValueError(f"forecaster {self._forecaster_name()} returned a non-finite forecast "
                             f"(first at frame {bad[0]}, column {bad[1]}: {frames[0][tuple(bad)]}) at frame {self._t}")
        return frames[0]

    def _forecaster_name(self) -> str:
        name = getattr(self.forecaster, "name", None)
        return repr(name) if isinstance(name, str) else type(self.forecaster).__name__

    def _observation(self, robot_state=None) -> dict:
        obs = {"history": np.asarray(self._history, dtype=np.float32)}
        if self.forecaster is not None:
            obs["forecast"] = self.encode(self._forecast_frames)
        # The robot does not move between the reward and the observation: read it once a step.
        angles, velocities = robot_state if robot_state is not None else self._scene.robot.joint_state()
        obs["robot"] = np.concatenate([angles_to_action(angles), np.clip(velocities / _VMAX, -1, 1)]).astype(np.float32)
        if self.observed_steps is not None:
            obs["observed"] = np.array([1.0 if self.is_observed() else 0.0], dtype=np.float32)
        return obs

    def _info(self) -> dict:
        return {"frame": self._t, "observed": self.is_observed(), "action": self._clip.action,
                "target_angles": self._targets[self._t + self.horizon].copy()}

    def _update_ghost(self) -> None:
        if self._scene.ghost is None or self._forecast_frames is None:
            return
        # The furthest forecast frame: where the robot expects the person to be.
        frame = self._forecast_frames[-1][None]
        local = forward_kinematics(frame)[0]
        placed = local @ self._actor_rot[self._t].T + self._actor_pos[self._t]
        self._scene.set_ghost(placed)

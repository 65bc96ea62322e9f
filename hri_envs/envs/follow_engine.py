"""The engine of ``hri_envs/PepperFollow-v0``: N episodes of Pepper's base following a walker.

:class:`FollowEngine` is the suite's :class:`~hri_envs.envs.engine.EpisodeEngine` (the clip, its
truth, the pose belief and history, the joint motors, the sight) with what following adds: the
person's floor path (:class:`PathTruth`), Pepper's holonomic base (:class:`HolonomicBase`), the
trajectory forecast, the social-navigation reward (:func:`follow_reward`) and a terminal
condition (a collision). The env's docstring (:mod:`hri_envs.envs.follow`) is the spec.

One step of every episode, in this order: the base moves for 40 ms under the velocity command;
the head is pointed at the person where they were last seen and the arms held neutral (the joint
motors); the sight gives frame ``t + 1``, the belief advances to it; the reward compares the
base with the person at ``t + 1``; the trajectory forecaster predicts the path after ``t + 1``.

Numpy only (the motors and the forecasters bring in what they need).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..forecasting.trajectory import RootState, make_trajectory_forecaster
from ..motion import FPS, ground_path, integrate_root
from ..robots import pepper_model as pm
from .engine import EpisodeEngine, MocapSight
from .follow_motion import FollowMotion
from .representation import DIMENSIONS

if TYPE_CHECKING:
    from .follow import FollowSettings

#: One env step, seconds.
DT = 1.0 / FPS
#: The action's components, each in [-1, 1]: forward and leftward velocity (times the linear
#: speed limit), turn rate (times the angular one), in the robot's frame.
BASE_COMMANDS = ("forward", "left", "turn")
#: Heights (m) of Pepper's head camera and of a standing person's eyes, for the head's pitch.
ROBOT_EYE_HEIGHT = 1.15
PERSON_EYE_HEIGHT = 1.55
#: The band term's fall-off outside the band: exp(-(gap / BAND_SOFTNESS)^2), gap in metres.
BAND_SOFTNESS = 0.5
#: The reward's terms in ``info`` (``reward_<name>``), weighted.
FOLLOW_REWARD_TERMS = ("band", "facing", "smoothness", "collision")
#: Default weights of the terms (the ``reward_weights`` keyword overrides any of them); the
#: collision term is minus ``collision_penalty``, unweighted.
DEFAULT_REWARD_WEIGHTS = {"band": 1.0, "facing": 0.2, "smoothness": 0.2}


def _rotate(x: np.ndarray, y: np.ndarray, angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) rotated by ``angle`` (broadcast), elementwise: the same numbers for any batch size."""
    c, s = np.cos(angle), np.sin(angle)
    return c * x - s * y, s * x + c * y


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class PathTruth:
    """Where one episode's person walks, on the env's floor (computed once per clip).

    Attributes:
        path: (T, 2) the root's floor positions (m), the robot starting at the origin facing +x.
        heading: (T,) the pelvis heading (rad about z).
        root_rotation, root_position: (T, 3, 3), (T, 3) the clip's integrated root
            (:func:`~hri_envs.motion.integrate_root`), for a root-channel trajectory forecaster.
        to_world, offset: (2, 3), (2,): ``path[t] = to_world @ root_position[t] + offset``.
    """

    path: np.ndarray
    heading: np.ndarray
    root_rotation: np.ndarray
    root_position: np.ndarray
    to_world: np.ndarray
    offset: np.ndarray

    @classmethod
    def compute(cls, frames: np.ndarray, start: int, distance: float, start_heading: float) -> PathTruth:
        """The clip's path placed so that at frame ``start`` the person is ``distance`` m ahead of
        the robot, heading ``start_heading`` (0: straight away from it)."""
        path3, heading, upright = ground_path(frames, return_frame=True)
        root_rotation, root_position = integrate_root(frames)
        turn = float(start_heading) - float(heading[start])
        c, s = np.cos(turn), np.sin(turn)
        to_world = np.array([[c, -s], [s, c]]) @ upright[:2]
        offset = np.array([distance, 0.0]) - to_world @ root_position[start]
        path = root_position @ to_world.T + offset
        return cls(path, wrap_angle(heading + turn), root_rotation, root_position, to_world, offset)


class HolonomicBase:
    """N holonomic bases under velocity commands, with speed and acceleration limits.

    A command (N, 3) is the wanted (forward, left, turn) velocity in the robot's frame; the
    planar speed is capped at ``max_linear`` (its norm), the turn rate at ``max_angular``; the
    velocity then moves towards the command by at most ``linear_accel * DT`` (the planar
    change's norm) and ``angular_accel * DT`` per step, and the pose integrates it over the
    step (the heading at the step's midpoint). Elementwise arithmetic only, so a row's numbers
    do not depend on N.
    """

    def __init__(self, n: int, max_linear: float, max_angular: float, linear_accel: float, angular_accel: float):
        self.num = int(n)
        self.max_linear, self.max_angular = float(max_linear), float(max_angular)
        self.linear_accel, self.angular_accel = float(linear_accel), float(angular_accel)
        #: (N, 3) x, y (m) and heading (rad) on the floor; (N, 3) velocity in the robot's frame.
        self.pose = np.zeros((self.num, 3))
        self.velocity = np.zeros((self.num, 3))

    def reset(self, rows: np.ndarray) -> None:
        self.pose[rows] = 0.0
        self.velocity[rows] = 0.0

    def command(self, wanted: np.ndarray, active: np.ndarray) -> None:
        """Move the ``active`` bases for one step towards the (N, 3) ``wanted`` velocities."""
        vx, vy, wz = (np.asarray(wanted, dtype=np.float64)[:, k] for k in range(3))
        speed = np.sqrt(vx * vx + vy * vy)
        cap = np.minimum(1.0, self.max_linear / np.maximum(speed, 1e-12))
        vx, vy, wz = vx * cap, vy * cap, np.clip(wz, -self.max_angular, self.max_angular)
        dx, dy = vx - self.velocity[:, 0], vy - self.velocity[:, 1]
        change = np.sqrt(dx * dx + dy * dy)
        step = np.minimum(1.0, self.linear_accel * DT / np.maximum(change, 1e-12))
        dw = np.clip(wz - self.velocity[:, 2], -self.angular_accel * DT, self.angular_accel * DT)
        velocity = np.stack(
            [self.velocity[:, 0] + step * dx, self.velocity[:, 1] + step * dy, self.velocity[:, 2] + dw], 1
        )
        mid = self.pose[:, 2] + 0.5 * DT * velocity[:, 2]
        gx, gy = _rotate(velocity[:, 0], velocity[:, 1], mid)
        pose = np.stack(
            [self.pose[:, 0] + DT * gx, self.pose[:, 1] + DT * gy, wrap_angle(self.pose[:, 2] + DT * velocity[:, 2])], 1
        )
        self.velocity[active] = velocity[active]
        self.pose[active] = pose[active]


def to_robot_frame(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(N, ..., 2) floor points in the frames of the N robots at ``pose`` (N, 3)."""
    extra = (slice(None),) + (None,) * (points.ndim - 2)
    x = points[..., 0] - pose[extra + (0,)]
    y = points[..., 1] - pose[extra + (1,)]
    rx, ry = _rotate(x, y, -pose[extra + (2,)])
    return np.stack([rx, ry], axis=-1)


def follow_reward(
    settings: FollowSettings, person: np.ndarray, pose: np.ndarray, action: np.ndarray, previous: np.ndarray
) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The (N,) rewards, their weighted terms and the step's measures (distance, in band,
    collision) of robots at ``pose`` (N, 3) beside the person at ``person`` (N, 2), after the
    (N, 3) ``action`` following ``previous``."""
    dx, dy = person[:, 0] - pose[:, 0], person[:, 1] - pose[:, 1]
    distance = np.sqrt(dx * dx + dy * dy)
    low, high = settings.social_band
    gap = np.maximum(low - distance, 0.0) + np.maximum(distance - high, 0.0)
    bearing = wrap_angle(np.arctan2(dy, dx) - pose[:, 2])
    collision = distance < settings.safety_radius
    change = np.asarray(action, dtype=np.float64) - previous
    weights = settings.weights
    terms = {
        "band": weights["band"] * np.exp(-((gap / BAND_SOFTNESS) ** 2)),
        "facing": weights["facing"] * 0.5 * (1.0 + np.cos(bearing)),
        "smoothness": -weights["smoothness"] * (change * change).mean(axis=1),
        "collision": np.where(collision, -settings.collision_penalty, 0.0),
    }
    total = terms["band"] + terms["facing"] + terms["smoothness"] + terms["collision"]
    measures = {"distance": distance, "bearing": bearing, "in_band": gap == 0.0, "collision": collision}
    return total, terms, measures


#: The person's heading at step 0 is drawn in [-START_HEADING_RANGE, START_HEADING_RANGE] (rad,
#: 0: walking straight away from the robot), from the episode's generator.
START_HEADING_RANGE = np.pi / 4
#: Path observations are clipped to this many metres from the robot.
PATH_BOUND = 20.0


class StackedMocapSight(MocapSight):
    """:class:`~hri_envs.envs.engine.MocapSight`'s frames, gathered from (N, clip_frames, ...)
    arrays filled when episodes begin (:meth:`fill`) instead of a loop over the episodes: the
    same numbers, for the vector env's every step."""

    def __init__(self, n: int, frames: int, dim: int):
        self.frames = np.zeros((n, frames, 99), dtype=np.float32)
        self.encoded = np.zeros((n, frames, dim), dtype=np.float32)

    def fill(self, engine: EpisodeEngine, rows: np.ndarray) -> None:
        length = self.frames.shape[1]
        for r in rows:
            self.frames[r] = engine.clip(r).angles[:length]
            self.encoded[r] = engine.truth(r).encoded[:length]

    def next_frames(self, engine: EpisodeEngine) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        rows, t = np.arange(len(self.frames)), engine.belief.t + 1
        return self.frames[rows, t], None, self.encoded[rows, t]


class FollowEngine(EpisodeEngine):
    """N episodes of ``hri_envs/PepperFollow-v0`` (see the module docstring); the arguments are
    :class:`~hri_envs.envs.engine.EpisodeEngine`'s, ``settings`` a
    :class:`~hri_envs.envs.follow.FollowSettings`. The motion source's clips get a walking path
    when they have none (:class:`~.follow_motion.FollowMotion`)."""

    settings: FollowSettings

    def __init__(
        self,
        settings: FollowSettings,
        num_episodes: int = 1,
        forecaster: Any = None,
        motion_source: Any = None,
        sight: Any = None,
    ):
        if sight is None:
            sight = StackedMocapSight(int(num_episodes), settings.clip_frames, DIMENSIONS[settings.representation])
        super().__init__(
            settings, num_episodes, forecaster, None if motion_source is None else FollowMotion(motion_source), sight
        )
        n, s = self.num_episodes, settings
        self.base = HolonomicBase(n, s.max_linear_speed, s.max_angular_speed, s.linear_accel, s.angular_accel)
        self.trajectory = make_trajectory_forecaster(s.trajectory_forecaster, **(s.trajectory_kwargs or {}))
        self._window = max(int(getattr(self.trajectory, "history_length", 1)), s.path_history_len)
        frames_length = int(getattr(self.trajectory, "frames_length", 0))
        if max(self._window, frames_length) > s.warmup:
            raise ValueError(
                f"trajectory forecaster {getattr(self.trajectory, 'name', self.trajectory)!r} reads "
                f"{max(self._window, frames_length)} frames, more than the {s.warmup} seen before step 0 "
                "(raise predictor_history_len)"
            )
        self._limits = np.array([s.max_linear_speed, s.max_linear_speed, s.max_angular_speed])
        self.paths: list[PathTruth | None] = [None] * n
        #: (N, clip_frames, 2) every episode's path, for gathers without a loop over episodes.
        self.path = np.zeros((n, s.clip_frames, 2))
        #: (N, path_forecast_len, 2) the trajectory forecast after the current frame (floor frame).
        self.path_forecast = np.zeros((n, s.path_forecast_len, 2))
        self.previous_action = np.zeros((n, 3))
        self.band_steps = np.zeros(n, dtype=np.int64)
        self.collided = np.zeros(n, dtype=bool)
        self.measures: dict[str, np.ndarray] = {}
        lower, upper, _ = pm.limits()
        self._head_lower, self._head_upper = lower[:2], upper[:2]
        self._neutral = np.clip(np.asarray(pm.STAND_INIT, dtype=np.float64), lower, upper)

    # ------------------------------------------------------------------------------ episodes
    def begin(self, rows: Sequence[int] | np.ndarray, clips: Sequence[Any]) -> None:
        """Start episodes ``rows`` on ``clips`` (replayed clips: a path is needed), the robots at
        the origin facing +x, at rest."""
        rows = self._rows(rows)
        s = self.settings
        with self._transaction("reset()"):
            for r, clip in zip(rows, clips, strict=True):
                if clip is None:
                    raise ValueError("PepperFollow needs a replayed clip: a live person has no path to follow")
                if len(clip) < s.clip_frames:
                    raise ValueError(f"motion source gave a clip of {len(clip)} frames, need {s.clip_frames}")
                heading = self.rngs[r].uniform(-START_HEADING_RANGE, START_HEADING_RANGE)
                self.paths[r] = truth = PathTruth.compute(clip.angles, s.warmup - 1, s.distance, heading)
                self.path[r] = truth.path[: s.clip_frames]
            self.base.reset(rows)
            self.previous_action[rows] = 0.0
            self.band_steps[rows] = 0
            self.collided[rows] = False
            self.terminated[rows] = False
        super().begin(rows, clips)
        with self._transaction("reset()"):
            if isinstance(self.sight, StackedMocapSight):
                self.sight.fill(self, rows)
            self.path_forecast[rows] = self._forecast_paths(rows)
            _, _, measures = follow_reward(
                s, self._person(), self.base.pose, self.previous_action, self.previous_action
            )
            for key, value in measures.items():
                self.measures.setdefault(key, np.zeros_like(value))[rows] = value[rows]

    def check_steppable(self, active: np.ndarray | None = None) -> None:
        super().check_steppable(active)
        over = self.collided if active is None else self.collided & active
        if over.any():
            where = f" in env(s) {np.flatnonzero(over).tolist()}" if self.num_episodes > 1 else ""
            raise RuntimeError(f"the episode is over (terminated by a collision{where}): call reset()")

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """One step of every episode (or of those of the (N,) bool mask ``active``): ``actions``
        (N, 3) in [-1, 1] (forward, left, turn). Returns the (N,) rewards and their terms."""
        self.check_steppable(active)
        assert self.motors is not None  # checked above
        act = np.ones(self.num_episodes, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_episodes, 3)
        with self._transaction("step()"):
            self.base.command(actions * self._limits, act)
            self.commanded = self.motors.command(self._targets(self.belief.t)[0], active)
            self.angles, self.velocities = self.motors.joint_state()
            frames, seen, encoded = self.sight.next_frames(self)
            self.belief.advance(frames, seen=seen, encoded=encoded)
            total, terms, measures = follow_reward(
                self.settings, self._person(), self.base.pose, actions, self.previous_action
            )
            for key, value in measures.items():
                self.measures[key] = np.where(act, value, self.measures[key])
            self.band_steps += measures["in_band"] & act
            self.terminated = act & measures["collision"]
            self.collided |= self.terminated
            self.previous_action[act] = actions[act]
            self.path_forecast = self._forecast_paths()
        return np.where(act, total, 0.0), {name: np.where(act, value, 0.0) for name, value in terms.items()}

    # ------------------------------------------------------------------------------ queries
    def _person(self, rows: np.ndarray | None = None, offset: int = 0) -> np.ndarray:
        """(n, 2) the person's floor position at the current frame (+ ``offset``)."""
        rows = np.arange(self.num_episodes) if rows is None else rows
        return self.path[rows, self.belief.t[rows] + offset]

    def _targets(self, frames: np.ndarray, rows=None) -> tuple[np.ndarray, np.ndarray]:
        """The joint targets (n, 12): the arms neutral (StandInit), the head towards the person
        at clip ``frames`` from where the base is; no limb directions (zeros (n, 4, 3))."""
        rows = np.arange(self.num_episodes) if rows is None else np.asarray(rows)
        person = self.path[rows, np.asarray(frames)]
        seen = to_robot_frame(person[:, None], self.base.pose[rows])[:, 0]
        targets = np.tile(self._neutral, (len(rows), 1))
        targets[:, 0] = np.clip(np.arctan2(seen[:, 1], seen[:, 0]), self._head_lower[0], self._head_upper[0])
        reach = np.sqrt(seen[:, 0] * seen[:, 0] + seen[:, 1] * seen[:, 1])
        pitch = np.arctan2(ROBOT_EYE_HEIGHT - PERSON_EYE_HEIGHT, np.maximum(reach, 0.3))
        targets[:, 1] = np.clip(pitch, self._head_lower[1], self._head_upper[1])
        return targets, np.zeros((len(rows), 4, 3))

    def _forecast_paths(self, rows: np.ndarray | None = None) -> np.ndarray:
        """(n, path_forecast_len, 2) the trajectory forecaster's path after the current frame."""
        rows = np.arange(self.num_episodes) if rows is None else np.asarray(rows)
        t, horizon = self.belief.t[rows], self.settings.path_forecast_len
        path = self.path[rows[:, None], t[:, None] + np.arange(1 - self._window, 1)[None]]
        frames = root = future = None
        frames_length = int(getattr(self.trajectory, "frames_length", 0))
        if frames_length:
            frames = self.belief.believed[rows, -frames_length:]
            truths = [self.paths[r] for r in rows]
            root = RootState(
                rotation=np.stack([tr.root_rotation[ti] for tr, ti in zip(truths, t)]),  # type: ignore[union-attr]
                position=np.stack([tr.root_position[ti] for tr, ti in zip(truths, t)]),  # type: ignore[union-attr]
                to_world=np.stack([tr.to_world for tr in truths]),  # type: ignore[union-attr]
                offset=np.stack([tr.offset for tr in truths]),  # type: ignore[union-attr]
            )
        if getattr(self.trajectory, "privileged", False):
            future = self.path[rows[:, None], t[:, None] + np.arange(1, horizon + 1)[None]]
        out = np.asarray(self.trajectory.predict(path, horizon, frames=frames, root=root, future=future))
        if out.shape != (len(rows), horizon, 2) or not np.all(np.isfinite(out)):
            name = getattr(self.trajectory, "name", type(self.trajectory).__name__)
            raise ValueError(
                f"trajectory forecaster {name!r} returned shape {out.shape} with "
                f"{'finite' if np.all(np.isfinite(out)) else 'non-finite'} values, expected {(len(rows), horizon, 2)} finite"
            )
        return out

    def observation(self) -> dict[str, np.ndarray]:
        """The observation dict of every episode, each value (N, ...) (the env's docstring)."""
        obs = self.belief.observation(self.angles, self.velocities)
        del obs["robot"]  # the arms are held: the base's velocity is the robot's state
        s, pose = self.settings, self.base.pose
        rows = np.arange(self.num_episodes)
        past = self.path[rows[:, None], self.belief.t[:, None] + np.arange(1 - s.path_history_len, 1)[None]]
        obs["path"] = np.clip(to_robot_frame(past, pose), -PATH_BOUND, PATH_BOUND).astype(np.float32)
        obs["path_forecast"] = np.clip(to_robot_frame(self.path_forecast, pose), -PATH_BOUND, PATH_BOUND).astype(
            np.float32
        )
        obs["base"] = np.clip(self.base.velocity / self._limits, -1.0, 1.0).astype(np.float32)
        return obs

    def info(self) -> dict[str, np.ndarray]:
        """The base engine's info and, per episode: the person's ``distance`` (m) and ``bearing``
        (rad, from the robot's heading), whether they are ``in_band``, whether the episode
        ``collided``, its ``following_rate`` so far (steps in the band / ``episode_steps``),
        the ``person_xy`` and the ``robot_pose`` (x, y, heading) on the floor."""
        info = super().info()
        info.update(
            distance=self.measures["distance"].copy(),
            bearing=self.measures["bearing"].copy(),
            in_band=self.measures["in_band"].copy(),
            collided=self.collided.copy(),
            following_rate=self.band_steps / float(self.settings.episode_steps),
            person_xy=self._person(),
            robot_pose=self.base.pose.copy(),
        )
        return info

    def show(self, scene, row: int = 0, robot: bool = False) -> None:
        """Place episode ``row``'s person, its path forecast and its robot (the base where it
        is; with ``robot``, the joints where the motors have them) in a
        :class:`~hri_envs.envs.follow_scene.FollowScene`."""
        scene.place_robot(self.base.pose[row], self.angles[row] if robot else None)
        truth, path = self.truths[row], self.paths[row]
        if truth is None or path is None:
            return
        t = int(self.belief.t[row])
        scene.place_person(truth.actor_joints[t], path.path[t], path.heading[t])
        scene.place_forecast(self.path_forecast[row])

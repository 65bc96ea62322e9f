"""The engine: N episodes of Pepper facing a person, reset and stepped over arrays.

:class:`EpisodeEngine` is the one implementation of an episode. Its adapters add only what
their API needs:

* :class:`hri_envs.envs.base.PepperHRIEnv`: N = 1, Gymnasium's ``Env`` (seeding, the scene
  and its rendering, the robot's camera as the observation source);
* :class:`hri_envs.envs.vector.PepperHRIVectorEnv`: N, Gymnasium's ``VectorEnv`` (per-env
  seeds, reset masks, autoreset, batched infos);
* :class:`agents.demonstrate.Demonstration`: N = 1 in real time, on a robot backend (the
  PyBullet scene or a NAOqi Pepper), watching a replayed clip or a live person.

Per episode the engine owns the clip and its :class:`~.episode.ClipTruth`, its row of the
:class:`~.episode.ForecastBelief`, its robot's row of the :class:`~hri_envs.robots.base.Motors`
and its reward. What the robot sees of the person comes from a :class:`Sight`
(:class:`MocapSight`, the replayed clip's true frames, by default).

One step of every episode, in this order: the motors move towards the actions' joint targets
for 40 ms; the reward compares the robots' joints with the target frame ``t + horizon``;
the sight gives frame ``t + 1`` and the belief advances to it (one forecaster call for all
N). A step that raises part way (a forecaster's error, a lost robot) leaves the episodes half
advanced: every later :meth:`EpisodeEngine.step` refuses, naming the error, until
:meth:`EpisodeEngine.reset` starts every episode again.

Numpy only; the motors and the sight bring in what they need.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from gymnasium.utils import seeding

from ..rewards import REWARD_TERMS, tracking_reward
from ..robots.base import CONTROLLED_JOINTS
from .episode import JOINTS, ClipTruth, ForecastBelief, encode_forecast, place_joints
from .representation import action_to_angles

if TYPE_CHECKING:
    from ..robots.base import Motors
    from .settings import EnvSettings


class Sight(Protocol):
    """What the robot sees of the person: the frames before step 0, then one frame a step."""

    def warmup(self, engine: EpisodeEngine, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Episodes ``rows``' frames seen before step 0, (len(rows), warmup, 99), and their
        representation (len(rows), warmup, D) where already known (else None)."""
        ...

    def next_frames(self, engine: EpisodeEngine) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Every episode's frame ``t + 1`` (N, 99), whether each arrived (N,) bool (None: all),
        and their representation (N, D) where already known (else None)."""
        ...


class MocapSight:
    """The robot sees the replayed clip's true frames (``observation_source="mocap"``)."""

    def warmup(self, engine: EpisodeEngine, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        w = engine.settings.warmup
        seen = np.stack([engine.clip(r).angles[:w] for r in rows])
        return seen, np.stack([engine.truth(r).encoded[:w] for r in rows])

    def next_frames(self, engine: EpisodeEngine) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        t = engine.belief.t + 1
        frames = np.stack([engine.clip(i).angles[ti] for i, ti in enumerate(t)])
        return frames, None, np.stack([engine.truth(i).encoded[ti] for i, ti in enumerate(t)])


class EpisodeEngine:
    """N episodes (see the module docstring).

    Args:
        settings: the env's :class:`~hri_envs.envs.settings.EnvSettings`.
        num_episodes: N.
        forecaster: a forecaster object, or None (no forecast).
        motion_source: where :meth:`reset` draws clips from (``sample(rng, min_frames)``); None
            when the clips are given to :meth:`begin`.
        sight: what the robot sees (:class:`MocapSight` by default).

    ``motors`` (:class:`~hri_envs.robots.base.Motors` of N robots) are set by the adapter before
    the first reset: they come with its scenes, which it builds lazily.
    """

    def __init__(
        self,
        settings: EnvSettings,
        num_episodes: int = 1,
        forecaster: Any = None,
        motion_source: Any = None,
        sight: Sight | None = None,
    ):
        self.settings = settings
        self.num_episodes = n = int(num_episodes)
        self.forecaster = forecaster
        self.motion_source = motion_source
        self.sight: Sight = MocapSight() if sight is None else sight
        self.belief = ForecastBelief(forecaster, settings, n)
        self.motors: Motors | None = None
        #: Each episode's random generator (clips, and a camera sight's detector noise).
        self.rngs = [seeding.np_random()[0] for _ in range(n)]
        self.clips: list[Any] = [None] * n
        self.truths: list[ClipTruth | None] = [None] * n
        #: Which episodes have begun since the engine was made (or closed).
        self.started = np.zeros(n, dtype=bool)
        #: The robots' joint state (N, 12), read once after every change (a real robot's
        #: velocities are finite differences of successive reads: reading twice would spoil them).
        self.angles = np.zeros((n, 12))
        self.velocities = np.zeros((n, 12))
        #: The (N, 12) joint targets the motors were sent in the last step (clamped).
        self.commanded = np.zeros((n, 12))
        #: Which episodes ended in their last step (none here: an engine with a terminal
        #: condition sets it in its step).
        self.terminated = np.zeros(n, dtype=bool)
        self.closed = False
        self._failure: str | None = None

    # ------------------------------------------------------------------------------ queries
    def clip(self, row: int) -> Any:
        if self.clips[row] is None:
            raise RuntimeError("call reset() first")
        return self.clips[row]

    def truth(self, row: int) -> ClipTruth:
        truth = self.truths[row]
        if truth is None:
            raise RuntimeError("call reset() first" if self.clips[row] is None else "a live person has no clip truth")
        return truth

    def observation(self) -> dict[str, np.ndarray]:
        """The observation dict of every episode, each value (N, ...)."""
        return self.belief.observation(self.angles, self.velocities)

    def info(self) -> dict[str, np.ndarray]:
        """Every episode's frame index, whether its person is observed, its clip's action label
        (None for a live person) and its target joint angles (NaN without a clip), (N, ...)."""
        t = self.belief.t
        return {
            "frame": t.copy(),
            "observed": self.belief.is_observed(),
            "action": np.array([None if c is None else c.action for c in self.clips], dtype=object),
            "target_angles": self._targets(t + self.settings.horizon)[0],
        }

    def show(self, scene, row: int = 0, robot: bool = False) -> None:
        """Place episode ``row``'s person and its forecast ghost (the furthest forecast frame:
        where the robot expects the person to be) in a :class:`~hri_envs.sim.scene.Scene`; with
        ``robot``, also its robot where the motors have it (motors that are not the scene's own)."""
        if robot:
            scene.robot.reset_pose(self.angles[row])
        truth = self.truths[row]
        if truth is None:
            return
        t = int(self.belief.t[row])
        scene.set_person(truth.actor_joints[t])
        if scene.ghost is not None and self.belief.forecast is not None:
            local = encode_forecast(self.belief.forecast[row : row + 1, -1:], JOINTS)[0, 0]
            scene.set_ghost(place_joints(local, truth.actor_rot[t], truth.actor_pos[t]))

    # ------------------------------------------------------------------------------ episodes
    def reset(self, rows: Sequence[int] | np.ndarray | None = None, seeds: Sequence[int | None] | None = None) -> None:
        """Start episodes ``rows`` (default all) on new clips from the motion source; ``seeds``
        (one int or None per row) re-seed their generators first."""
        rows = self._rows(rows)
        if self.motion_source is None:
            raise RuntimeError("this engine has no motion source: give begin() the clips")
        with self._transaction("reset()"):
            if seeds is not None:
                for r, s in zip(rows, seeds, strict=True):
                    if s is not None:
                        self.rngs[r] = seeding.np_random(int(s))[0]
            clips = [self.motion_source.sample(self.rngs[r], self.settings.clip_frames) for r in rows]
        self.begin(rows, clips)

    def begin(self, rows: Sequence[int] | np.ndarray, clips: Sequence[Any]) -> None:
        """Start episodes ``rows`` on ``clips`` (a clip's frames replay the person; None: a live
        person, whose frames come only from the sight): their truth, the robots on the first
        targets, the frames seen before step 0, the belief."""
        rows = self._rows(rows)
        if self.motors is None:
            raise RuntimeError("the engine has no motors (the env builds them on reset())")
        s = self.settings
        t0 = s.warmup - 1
        with self._transaction("reset()"):
            for r, clip in zip(rows, clips, strict=True):
                if clip is not None and len(clip) < s.clip_frames:
                    raise ValueError(f"motion source gave a clip of {len(clip)} frames, need {s.clip_frames}")
                self.clips[r] = clip
                self.truths[r] = None if clip is None else ClipTruth.compute(clip.angles, s.representation, s.mirror)
            replayed = all(self.truths[r] is not None for r in rows)
            if replayed:  # posed before the warmup is seen: a camera sight sees the robot's arms
                self.motors.reset_pose(self._targets(np.full(len(rows), t0 + s.horizon), rows)[0], rows)
            seen, seen_encoded = self.sight.warmup(self, rows)
            if not replayed:  # a live person: the robot starts on the pose seen last
                last = [ClipTruth.compute(frames[-1:], s.representation, s.mirror).targets[0] for frames in seen]
                self.motors.reset_pose(np.stack(last), rows)
            labels = [None if c is None else s.label(c) for c in clips]
            self.belief.begin(rows, seen, seen_encoded, labels=labels, clips=list(clips))
            self.angles, self.velocities = self.motors.joint_state()
            self.started[rows] = True
            self.closed = False
        if self.started.all() and len(rows) == self.num_episodes:
            self._failure = None

    def check_steppable(self, active: np.ndarray | None = None) -> None:
        """Raise a RuntimeError saying why a step cannot be taken now, if it cannot."""
        if self.closed:
            raise RuntimeError("step() after close(): call reset() to start again")
        if self._failure is not None:
            raise RuntimeError(
                f"the last {self._failure}; the episodes were left half advanced: call reset() before step()"
            )
        if self.motors is None or not self.started.all():
            raise RuntimeError("call reset() before step()")
        over = self.belief.step_count >= self.settings.episode_steps
        if active is not None:
            over &= active
        if over.any():
            where = f" in env(s) {np.flatnonzero(over).tolist()}" if self.num_episodes > 1 else ""
            raise RuntimeError(
                f"the episode is over (truncated after {self.settings.episode_steps} steps{where}): call reset()"
            )

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """One step of every episode (or of those of the (N,) bool mask ``active``; the others'
        robots hold and their reward is 0: they are about to start again). ``actions`` (N, 12)
        in [-1, 1], checked by :func:`check_action`. Returns the (N,) rewards (NaN for a live
        person) and their (N,) weighted terms by name."""
        self.check_steppable(active)
        assert self.motors is not None  # checked above
        with self._transaction("step()"):
            self.commanded = self.motors.command(action_to_angles(actions), active)
            self.angles, self.velocities = self.motors.joint_state()
            rewards, terms = self._reward(self.angles)
            if active is not None:
                rewards = np.where(active, rewards, 0.0)
                terms = {name: np.where(active, value, 0.0) for name, value in terms.items()}
            frames, seen, encoded = self.sight.next_frames(self)
            self.belief.advance(frames, seen=seen, encoded=encoded)
        return rewards, terms

    def close(self) -> None:
        """Release the motors (the adapter closes its scenes); :meth:`begin` opens it again."""
        if self.motors is not None:
            self.motors.close()
        self.motors = None
        self.closed = True

    # ------------------------------------------------------------------------------ internals
    def _rows(self, rows) -> np.ndarray:
        return np.arange(self.num_episodes) if rows is None else np.atleast_1d(np.asarray(rows, dtype=np.int64))

    @contextlib.contextmanager
    def _transaction(self, call: str):
        """Whatever raises inside marks the episodes as half advanced until the next full reset."""
        try:
            yield
        except BaseException as error:
            self._failure = f"{call} raised {type(error).__name__}: {error}"
            raise

    def _targets(self, frames: np.ndarray, rows=None) -> tuple[np.ndarray, np.ndarray]:
        """The target joint angles (n, 12) and limb directions (n, 4, 3) at clip ``frames`` of
        episodes ``rows`` (default all); NaN for a live person."""
        rows = range(self.num_episodes) if rows is None else rows
        truths = [self.truths[r] for r in rows]
        if all(tr is not None for tr in truths):
            return (
                np.stack([tr.targets[f] for tr, f in zip(truths, frames)]),  # type: ignore[union-attr]
                np.stack([tr.human_dirs[f] for tr, f in zip(truths, frames)]),  # type: ignore[union-attr]
            )
        targets, dirs = np.full((len(truths), 12), np.nan), np.full((len(truths), 4, 3), np.nan)
        for k, (tr, f) in enumerate(zip(truths, frames)):
            if tr is not None:
                targets[k], dirs[k] = tr.targets[f], tr.human_dirs[f]
        return targets, dirs

    def _reward(self, angles: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        targets, dirs = self._targets(self.belief.t + self.settings.horizon)
        scored = ~np.isnan(targets[:, 0])
        if scored.all():
            return tracking_reward(angles, targets, dirs)
        total = np.full(self.num_episodes, np.nan)
        terms = {name: np.full(self.num_episodes, np.nan) for name in REWARD_TERMS}
        if scored.any():
            part, part_terms = tracking_reward(angles[scored], targets[scored], dirs[scored])
            total[scored] = part
            for name, value in part_terms.items():
                terms[name][scored] = value
        return total, terms


def check_action(action: Any, shape: tuple[int, ...], names: Sequence[str] = CONTROLLED_JOINTS) -> np.ndarray:
    """``action`` as a float64 array of ``shape`` ((12,) or (N, 12)), or a ValueError saying what
    is wrong: the shape, or the first non-finite value's env row and joint (``names``: the
    action's components, when they are not the 12 joints)."""
    action = np.asarray(action, dtype=np.float64)
    if action.shape != tuple(shape):
        raise ValueError(f"action must have shape {tuple(shape)}, got {action.shape}")
    bad = ~np.isfinite(action)
    if bad.any():
        where = np.argwhere(bad)
        first = tuple(int(i) for i in where[0])
        label = "joint" if tuple(names) == CONTROLLED_JOINTS else "component"
        joint = f"{label} {first[-1]} ({names[first[-1]]})"
        place = joint if action.ndim == 1 else f"env {first[0]}, {joint}"
        more = ""
        if len(where) > 1:
            rows = sorted({int(i) for i in where[:, 0]}) if action.ndim > 1 else []
            more = f"; {len(where)} non-finite values" + (f" in envs {rows}" if rows else "")
        raise ValueError(f"action contains NaN or inf: {action[first]} at {place}{more}")
    return action


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``seed`` as a non-negative int or None, or an error naming ``name`` (a float or a string
    is refused, not truncated or parsed)."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name} must be an int or None, got {seed!r} ({type(seed).__name__})")
    if seed < 0:
        raise ValueError(f"{name} must be >= 0, got {seed}")
    return int(seed)

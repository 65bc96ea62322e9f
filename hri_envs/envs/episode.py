"""The episode core: what is known of the person, for N episodes at once.

Everything between "a frame of the person arrives" and "the policy's observation" lives here;
the engine (:class:`hri_envs.envs.engine.EpisodeEngine`, under the single env, the vector env
and the demonstration) holds one of each per set of N episodes:

* :class:`ClipTruth`: what is computed once per replayed clip: the retargeted targets, the
  person's limb directions (both for the reward), the actor's in-place poses and its placement
  (for the scene), and the clip in the observation's representation.
* :class:`ForecastBelief`: the frames the robot believes it has seen (observed frames while the
  person is observed, its own forecasts once it is blinded), the ``history`` window, the
  forecaster's stream and its forecast. One forecaster call per step serves all N episodes.
* :func:`encode_forecast`: the one conversion of a forecast into what the envs use of it (the
  observation's ``forecast`` entry, the scene's forecast ghost).

The belief's rules, per episode and step (the envs' docstrings are the spec):

* observed and seen: the true (or perceived) frame enters the belief;
* observed but not seen this step (a live camera without a new detection): the forecast's
  first frame, or without a forecaster the last believed frame;
* blinded, with ``blind_continuation`` ``"rollout"`` / ``"rollout_1s_hold"``: when the person
  disappears one long forecast is made from everything seen (:func:`blind_plan`) and played
  frame by frame; ``"feedback"``: the previous forecast's first frame, forecast again;
* blinded without a forecaster: the last frame seen, held.

The forecaster is used in its streaming form (``reset`` / ``observe`` / ``forecast``) when it
is a :class:`~hri_envs.forecasting.protocol.StreamingForecaster`, else through ``predict`` on
the last ``predictor_history_len`` believed frames; labels (when given) reach it the same way
in both. When only some of N streaming episodes start again, every stream is restarted and
re-fed its episode's believed frames (exact for forecasters that read a window of at most
``warmup`` frames, as :class:`~hri_envs.forecasting.Forecaster` does; a recurrent state carried
since the episode's start is then rebuilt from that window).

Numpy only.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..forecasting.cache import ForecastCache, cache_fingerprint, shared_cache
from ..forecasting.protocol import StreamingForecaster, forecaster_space
from ..motion import forward_kinematics, in_place_joints, skeleton as sk
from ..motion.positions import body_frame_positions
from ..retarget import human_limb_directions, retarget
from .representation import (
    DIMENSIONS,
    angles_to_action,
    encode,
    encode_positions,
    head_reference,
    robot_features,
    suite_joints,
)

if TYPE_CHECKING:
    from .settings import EnvSettings

#: How a blinded forecaster continues (see the module docstring).
BLIND_CONTINUATIONS = ("rollout", "rollout_1s_hold", "feedback")
#: ``"rollout_1s_hold"`` plays this many forecast frames (1 s), then holds the last.
HOLD_AFTER_FRAMES = 25


def blind_plan(continuation: str, forecast, length: int) -> np.ndarray:
    """The ``length`` frames a robot blinded now plays, for the ``"rollout"`` and
    ``"rollout_1s_hold"`` continuations; ``forecast(horizon)`` gives the next (n, horizon, ...)
    frames from everything seen (exp-map frames, or joint positions)."""
    if continuation == "rollout_1s_hold":
        first = forecast(min(length, HOLD_AFTER_FRAMES))
        hold = np.repeat(first[:, -1:], length - first.shape[1], axis=1)
        return np.concatenate([first, hold], axis=1)
    return forecast(length)


@dataclass(frozen=True)
class ClipTruth:
    """Per-clip quantities, computed once (all indexed by the clip's frame).

    Attributes:
        frames: (T, 99) float32 exp-map frames.
        targets: (T, 12) the person retargeted onto Pepper (rad), the reward's joint targets.
        human_dirs: (T, 4, 3) the person's limb directions, the reward's direction targets.
        actor_joints: (T, 32, 3) the person's joints in its own in-place frame (the scene's actor).
        actor_rot: (T, 3, 3) the rotation of that frame (to place a forecast ghost).
        actor_pos: (T, 3) the position of that frame.
        encoded: (T, D) float32, the clip in the observation's representation.
    """

    frames: np.ndarray
    targets: np.ndarray
    human_dirs: np.ndarray
    actor_joints: np.ndarray
    actor_rot: np.ndarray
    actor_pos: np.ndarray
    encoded: np.ndarray

    @classmethod
    def compute(cls, frames: np.ndarray, representation: str, mirror: bool = True) -> ClipTruth:
        frames = np.asarray(frames, dtype=np.float32)
        pos, rots = forward_kinematics(frames, return_rotations=True)
        targets = retarget(pos, head_rotation=rots[:, sk.HEAD], mirror=mirror)
        actor, actor_rot, actor_pos = in_place_joints(frames, return_root=True)
        encoded = (
            angles_to_action(targets).astype(np.float32)
            if representation == "pepper"
            else encode(frames, representation, mirror)
        )
        return cls(frames, targets, human_limb_directions(pos, mirror=mirror), actor, actor_rot, actor_pos, encoded)


def _push(window: np.ndarray, rows: np.ndarray, active: np.ndarray) -> None:
    """Append ``rows`` (N, D) to the (N, T, D) ``window`` of the active episodes, dropping their
    oldest frame (in place: the every-step path of a single env stays cheap)."""
    if active.all():
        window[:, :-1] = window[:, 1:]
        window[:, -1] = rows
    else:
        window[active] = np.concatenate([window[active, 1:], rows[active, None]], axis=1)


#: :func:`encode_forecast`'s output for the scene's forecast ghost: (..., 32, 3) joint positions
#: in the person's own frame (the frame of :func:`hri_envs.motion.forward_kinematics`).
JOINTS = "joints"


def encode_forecast(
    forecast: np.ndarray, representation: str, mirror: bool = True, head: np.ndarray | None = None
) -> np.ndarray:
    """The forecaster's output as the envs use it; the one place a forecast is converted.

    ``forecast``, as :class:`ForecastBelief` holds it: (n, h, 99) exp-map frames, or (n, h, 32,
    3) body-frame joint positions from a position-space forecaster. It becomes the observation's
    ``forecast`` entry in ``representation`` (n, h, D): in ``"pepper"`` the frames retargeted
    onto Pepper in action units, the targets a retargeting agent plays; or, with
    ``representation=JOINTS``, the (n, h, 32, 3) joints the scene draws as the forecast ghost.
    ``head`` (n, 2): the :func:`~.representation.head_reference` of each episode's last observed
    frame, which sets the head of position forecasts in ``"pepper"``.
    """
    forecast = np.asarray(forecast)
    n, h = forecast.shape[:2]
    if forecast.ndim == 4:  # joint positions
        if representation == JOINTS:
            return suite_joints(forecast)
        per_frame = None if head is None else np.repeat(np.asarray(head), h, axis=0)
        return encode_positions(forecast.reshape(n * h, 32, 3), representation, mirror, per_frame).reshape(n, h, -1)
    frames = forecast.reshape(n * h, 99)
    if representation == JOINTS:
        return forward_kinematics(np.asarray(frames, np.float64)).reshape(n, h, 32, 3)
    return encode(frames, representation, mirror).reshape(n, h, -1)


def place_joints(local_joints: np.ndarray, actor_rot: np.ndarray, actor_pos: np.ndarray) -> np.ndarray:
    """(32, 3) joints of the person's own frame placed where the person's in-place frame is now."""
    return np.asarray(local_joints) @ np.asarray(actor_rot).T + np.asarray(actor_pos)


class ForecastBelief:
    """The belief, history and forecasts of N episodes (see the module docstring).

    Args:
        forecaster: a forecaster object (or None: no forecast, the belief holds when blind).
        settings: the env's :class:`~hri_envs.envs.settings.EnvSettings`: the representation and
            ``mirror`` of ``history`` and ``forecast``, their lengths, the frames given to
            ``predict`` (``predictor_history_len``), the ``warmup`` seen before step 0, the
            episode's steps (a blind rollout covers the rest of it), the observed steps and the
            ``blind_continuation``.
        num_episodes: N.
    """

    def __init__(self, forecaster: Any, settings: EnvSettings, num_episodes: int = 1):
        self.forecaster = forecaster
        self.settings = settings
        self.num_episodes = n = int(num_episodes)
        self.streaming = forecaster is not None and isinstance(forecaster, StreamingForecaster)
        self._labelled_reset = self.streaming and "actions" in inspect.signature(forecaster.reset).parameters
        #: the forecaster's space: the believed frames and forecasts are exp-map frames (99,), or
        #: body-frame joint positions (32, 3) for a position-space forecaster
        self.space = "expmap" if forecaster is None else forecaster_space(forecaster)
        self.frame_shape: tuple[int, ...] = (32, 3) if self.space == "positions" else (99,)
        #: ``(N, warmup, *frame_shape)``: the frames each robot believes it has seen, oldest first
        self.believed = np.zeros((n, self.settings.warmup, *self.frame_shape), dtype=np.float32)
        #: (N, 2): the head of each episode's last observed frame (position forecasts' head)
        self.head = np.zeros((n, 2))
        self.history = np.zeros((n, settings.history_len, DIMENSIONS[settings.representation]), dtype=np.float32)
        self.forecast: np.ndarray | None = None  # (N, forecast_len, *frame_shape) or None without one
        #: the forecast cache and the forecaster's fingerprint, when it opts in (else None)
        cacheable = settings.forecast_cache and settings.observation_source == "mocap"  # a camera never repeats
        self.fingerprint = cache_fingerprint(forecaster) if cacheable else None
        if self.fingerprint is not None and int(forecaster.history_length) > settings.warmup:
            self.fingerprint = None  # its window reaches past the frames the belief keeps
        self.cache: ForecastCache | None = shared_cache() if self.fingerprint is not None else None
        self.step_count = np.zeros(n, dtype=np.int64)
        self.t = np.zeros(n, dtype=np.int64)  # the latest believed frame's index in the clip
        self.labels: list[str | None] = [None] * n
        self.clips: list[Any] = [None] * n
        self._plans: list[np.ndarray | None] = [None] * n
        self._plan_t = np.zeros(n, dtype=np.int64)

    # ------------------------------------------------------------------------------ queries
    def is_observed(self, rows=None) -> np.ndarray:
        """(N,) or (len(rows),) bool: whether each episode's person is seen at its current step."""
        steps = self.step_count if rows is None else self.step_count[rows]
        if self.settings.observed_steps is None:
            return np.ones(len(steps), dtype=bool)
        return steps < self.settings.observed_steps

    def observation(self, angles: np.ndarray, velocities: np.ndarray, rows=None) -> dict[str, np.ndarray]:
        """The observation dict of episodes ``rows`` (default all), each value (n, ...), from the
        robots' (n, 12) joint angles and velocities."""
        rows = np.arange(self.num_episodes) if rows is None else np.asarray(rows)
        obs = {"history": self.history[rows].copy()}
        if self.forecast is not None:
            obs["forecast"] = self._encoded_forecast(rows)
        obs["robot"] = robot_features(
            np.asarray(angles).reshape(len(rows), 12), np.asarray(velocities).reshape(len(rows), 12)
        )
        if self.settings.observed_steps is not None:
            obs["observed"] = self.is_observed(rows).astype(np.float32)[:, None]
            if self.settings.blind_clock:
                obs["blind_clock"] = self.blind_clock(rows)[:, None]
        return obs

    def _encoded_forecast(self, rows: np.ndarray) -> np.ndarray:
        """The forecast of episodes ``rows`` in the observation's representation. An exp-map
        forecast frame equal to the newest believed one (a zero-velocity forecast, a person
        forecast to hold still) takes that frame's history row, which is its encoding, instead
        of being retargeted again; the other frames are encoded."""
        forecast = self.forecast[rows]  # type: ignore[index]
        s = self.settings
        if self.space != "expmap":
            return encode_forecast(forecast, s.representation, s.mirror, self.head[rows])
        held = np.all(forecast == self.believed[rows, -1][:, None], axis=-1)  # (n, h)
        if not held.any():
            return encode_forecast(forecast, s.representation, s.mirror)
        out = np.empty(held.shape + (self.history.shape[-1],), dtype=np.float32)
        out[held] = np.broadcast_to(self.history[rows, -1][:, None], out.shape)[held]
        if not held.all():
            out[~held] = encode(forecast[~held], s.representation, s.mirror)
        return out

    def blind_clock(self, rows=None) -> np.ndarray:
        """(n,) float32: the fraction of each episode's blind steps taken (0 while observed)."""
        steps = self.step_count if rows is None else self.step_count[rows]
        observed = self.settings.observed_steps
        if observed is None:  # the settings refuse a clock for a person who is never hidden
            return np.zeros(len(steps), dtype=np.float32)
        blind_steps = max(self.settings.episode_steps - observed, 1)
        return np.clip((steps - observed + 1) / blind_steps, 0.0, 1.0).astype(np.float32)

    # ------------------------------------------------------------------------------ updates
    def begin(
        self,
        rows: Sequence[int] | np.ndarray,
        seen: np.ndarray,
        seen_encoded: np.ndarray | None = None,
        labels: Sequence[str | None] | None = None,
        clips: Sequence[Any] | None = None,
    ) -> None:
        """Start episodes ``rows``: ``seen`` (n, warmup, 99) are the frames observed before step 0
        (``seen_encoded`` (n, >= history_len, D) their representation, computed when None);
        ``labels`` the action label each forecaster call gets (None: none); ``clips`` the
        replayed clips (for privileged forecasters' ``bind_episode``; None for a live person)."""
        idx = np.atleast_1d(np.asarray(rows, dtype=np.int64))
        seen = np.asarray(seen, dtype=np.float32).reshape(len(idx), self.settings.warmup, 99)
        if seen_encoded is None:
            seen_encoded = np.stack(
                [
                    encode(s[-self.settings.history_len :], self.settings.representation, self.settings.mirror)
                    for s in seen
                ]
            )
        seen_encoded = np.asarray(seen_encoded, dtype=np.float32)[:, -self.settings.history_len :]
        self.believed[idx] = self._in_space(seen)
        self._observe_head(idx, seen[:, -1])
        self.history[idx] = seen_encoded
        self.step_count[idx] = 0
        self.t[idx] = self.settings.warmup - 1
        for k, r in enumerate(idx):
            self.labels[r] = None if labels is None else labels[k]
            self.clips[r] = None if clips is None else clips[k]
            self._plans[r] = None
        if self.forecaster is None:
            return
        if self.streaming:
            self._restart_streams()
        fresh = self._forecast_now(self.settings.forecast_len)
        if self.forecast is None:
            self.forecast = np.zeros(
                (self.num_episodes, self.settings.forecast_len, *self.frame_shape), dtype=np.float32
            )
        self.forecast[idx] = fresh[idx]

    def advance(
        self,
        frames: np.ndarray,
        seen: np.ndarray | None = None,
        encoded: np.ndarray | None = None,
        active: np.ndarray | None = None,
    ) -> np.ndarray:
        """One step of every episode: the clock moves on, and each episode's newest believed
        frame is chosen by the rules of the module docstring. ``frames`` (N, 99): the new true
        or perceived frame of every episode (rows not seen may hold anything); ``seen`` (N,)
        whether each arrived (default: all); ``encoded`` (N, D) their representation where
        already known (the replayed clip's), else computed; ``active`` (N,) the episodes that
        step (default: all; the others are left as they are). Returns the (N, 99) frames believed."""
        n = self.num_episodes
        frames = np.asarray(frames, dtype=np.float32).reshape(n, 99)
        seen = np.ones(n, dtype=bool) if seen is None else np.asarray(seen, dtype=bool).reshape(n)
        act = np.ones(n, dtype=bool) if active is None else np.asarray(active, dtype=bool).reshape(n)
        self.step_count[act] += 1
        self.t[act] += 1
        observed = self.is_observed()
        use_truth = observed & seen
        new = self.believed[:, -1].copy()
        if use_truth.any():
            new[use_truth] = self._in_space(frames[use_truth])
            self._observe_head(np.flatnonzero(use_truth & act), frames[use_truth & act])
        has_plan = np.array([p is not None for p in self._plans])
        forecast = self.forecast
        if forecast is not None:
            rollout = act & ~observed & (self.settings.blind_continuation != "feedback")
            self._make_plans(np.flatnonzero(rollout & ~has_plan))
            has_plan = np.array([p is not None for p in self._plans])
            for r in np.flatnonzero(rollout):
                plan = self._plans[r]
                assert plan is not None  # made above for every newly blind episode
                new[r] = plan[self.t[r] - self._plan_t[r]]
            feed = ~use_truth & ~rollout  # feedback, or observed without a new frame
            new[feed] = forecast[feed, 0]
        _push(self.believed, new, act)
        row_repr = np.empty((n, self.history.shape[-1]), dtype=np.float32)
        known = use_truth & act if encoded is not None else np.zeros(n, dtype=bool)
        if known.any():
            row_repr[known] = np.asarray(encoded, dtype=np.float32).reshape(n, -1)[known]
        unknown = act & ~known
        if unknown.any():
            row_repr[unknown] = self._encode_believed(new[unknown], unknown)
        _push(self.history, row_repr, act)
        if forecast is not None:
            if self.streaming:
                self.forecaster.observe(new)
            planned = has_plan & ~observed
            fresh_rows = act & ~planned
            if fresh_rows.any():
                fresh = self._forecast_now(self.settings.forecast_len)
                forecast[fresh_rows] = fresh[fresh_rows]
            for r in np.flatnonzero(planned & act):
                plan = self._plans[r]
                assert plan is not None  # a planned row holds its plan
                k = self.t[r] - self._plan_t[r]
                forecast[r] = plan[k + 1 : k + 1 + self.settings.forecast_len]
        return new

    # ------------------------------------------------------------------------------ spaces
    def _in_space(self, frames: np.ndarray) -> np.ndarray:
        """Observed exp-map frames (..., 99) in the forecaster's space."""
        if self.space == "positions":
            return body_frame_positions(frames).astype(np.float32)
        return np.asarray(frames, dtype=np.float32)

    def _observe_head(self, rows: np.ndarray, frames: np.ndarray) -> None:
        """Remember the head of the observed exp-map ``frames`` (len(rows), 99) of ``rows``."""
        if self.space == "positions" and len(rows):
            self.head[rows] = head_reference(frames, self.settings.mirror)

    def _encode_believed(self, frames: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Believed frames (in the forecaster's space) of the episodes ``mask`` as history rows."""
        if self.space == "positions":
            return encode_positions(frames, self.settings.representation, self.settings.mirror, self.head[mask])
        return encode(frames, self.settings.representation, self.settings.mirror)

    # ------------------------------------------------------------------------------ forecaster
    def _restart_streams(self) -> None:
        labels = self._labels()
        if self._labelled_reset and labels is not None:
            self.forecaster.reset(self.num_episodes, actions=labels)
        else:
            self.forecaster.reset(self.num_episodes)
        for i in range(self.settings.warmup):
            self.forecaster.observe(self.believed[:, i])

    def _labels(self, rows=None) -> list[str | None] | None:
        labels = self.labels if rows is None else [self.labels[r] for r in rows]
        return None if all(lab is None for lab in labels) else list(labels)

    def _bind(self, rows, t) -> None:
        if not hasattr(self.forecaster, "bind_episode"):
            return
        clips = [self.clips[r] for r in rows]
        if all(c is None for c in clips):
            return
        if self.num_episodes == 1:  # a single episode binds its clip itself (any privileged forecaster)
            self.forecaster.bind_episode(clips[0], int(t[0]))
        else:
            self.forecaster.bind_episode(clips, np.asarray(t, dtype=np.int64))

    def _forecast_now(self, horizon: int, rows=None, t=None) -> np.ndarray:
        """(N or len(rows), horizon, 99) from the frames believed so far (``t``: the latest
        believed frame's clip index per row, for binding)."""
        all_rows = np.arange(self.num_episodes)
        rows = all_rows if rows is None else np.asarray(rows)
        if self.cache is not None and self.fingerprint is not None:
            # the forecaster promised a pure function of its last history_length frames: the
            # believed ones, which its stream also holds (warmup >= history_length)
            window = self.believed[rows, -self.forecaster.history_length :]
            out = self.cache.forecasts(self.fingerprint, window, horizon, lambda w: self.forecaster.predict(w, horizon))
            self._check(out, len(rows), horizon)
            return out
        if self.streaming:
            self._bind(all_rows, self.t if t is None else self._merge_t(rows, t))
            out = self.forecaster.forecast(horizon)
            out = np.asarray(out, dtype=np.float32)
            self._check(out, self.num_episodes, horizon)
            return out[rows]
        self._bind(rows, self.t[rows] if t is None else t)
        history = self.believed[rows, -self.settings.predictor_history_len :]
        out = np.asarray(self.forecaster.predict(history, horizon, actions=self._labels(rows)), dtype=np.float32)
        self._check(out, len(rows), horizon)
        return out

    def _merge_t(self, rows, t) -> np.ndarray:
        merged = self.t.copy()
        merged[rows] = t
        return merged

    def _make_plans(self, rows: np.ndarray) -> None:
        """The blind rollouts of the episodes blinded at this step (one forecaster call)."""
        if len(rows) == 0:
            return
        t_seen = self.t[rows] - 1  # the belief ends at the frame before the first blind one
        length = int(
            self.settings.warmup + self.settings.episode_steps + self.settings.forecast_len - self.t[rows].min()
        )
        plans = blind_plan(self.settings.blind_continuation, lambda h: self._forecast_now(h, rows, t_seen), length)
        for k, r in enumerate(rows):
            self._plans[r] = plans[k]
            self._plan_t[r] = self.t[r]

    def _check(self, frames: np.ndarray, batch: int, horizon: int) -> None:
        expected = (batch, horizon, *self.frame_shape)
        if frames.shape != expected:
            what = "body-frame joint positions" if self.space == "positions" else "exp-map frames"
            raise ValueError(
                f"forecaster {self.forecaster_name()} returned shape {frames.shape}, expected {expected} ({what})"
            )
        if not np.all(np.isfinite(frames)):
            bad = np.argwhere(~np.isfinite(frames))[0]
            where = f"joint {bad[2]}" if self.space == "positions" else f"column {bad[2]}"
            raise ValueError(
                f"forecaster {self.forecaster_name()} returned a non-finite forecast "
                f"(first at frame {bad[1]}, {where}: {frames[tuple(bad)]}) at frame "
                f"{int(self.t[bad[0]])}"
            )

    def forecaster_name(self) -> str:
        name = getattr(self.forecaster, "name", None)
        return repr(name) if isinstance(name, str) else type(self.forecaster).__name__

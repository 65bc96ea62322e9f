"""The keywords every env takes, validated once: :class:`EnvSettings`.

The single envs (:mod:`.base`), the native vector envs (:mod:`.vector`) and the demonstration
loop (:mod:`agents.demonstrate`) build their settings here, so a keyword means the same in all
of them and a bad one is refused with an error naming it. :class:`SettingsAttributes` gives an
env the settings as attributes (agents, wrappers and tests read ``env.unwrapped.horizon``...).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from .. import forecasting
from ..motion import ACTIONS, FPS
from .episode import BLIND_CONTINUATIONS, ForecastBelief
from .representation import BOUNDS, DIMENSIONS, REPRESENTATIONS

OBSERVATION_SOURCES = ("mocap", "camera")
ROBOT_MODELS = ("pybullet", "kinematic")


def _refuse_unknown(unknown: dict[str, Any]) -> None:
    import difflib
    import inspect

    known = [
        n
        for n in inspect.signature(EnvSettings.__init__).parameters
        if n not in ("self", "unknown", "render_modes") and not n.startswith("default_")
    ]
    name = sorted(unknown)[0]
    close = difflib.get_close_matches(name, known, n=1)
    raise TypeError(
        f"unknown keyword {name!r}"
        + (f"; did you mean {close[0]!r}?" if close else "")
        + f" (the envs take: {', '.join(known)})"
    )


def _check_choices(kw: dict[str, Any]) -> None:
    for name, allowed in (
        ("representation", REPRESENTATIONS),
        ("blind_continuation", BLIND_CONTINUATIONS),
        ("observation_source", OBSERVATION_SOURCES),
        ("robot_model", ROBOT_MODELS),
    ):
        if kw[name] not in allowed:
            raise ValueError(f"{name}={kw[name]!r}: expected one of {allowed}")
    render_mode, render_modes = kw["render_mode"], kw["render_modes"]
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(f"render_mode={render_mode!r}: expected one of {list(render_modes)} or None")
    if render_mode == "human":
        from ..sim.display import require_display

        require_display()  # PyBullet's GUI would end the interpreter instead
    if kw["observation_source"] == "camera" and kw["robot_model"] != "pybullet":
        raise ValueError("observation_source='camera' renders the robot's camera: it needs robot_model='pybullet'")


def _check_types(kw: dict[str, Any]) -> None:
    for name in ("history_len", "forecast_len", "episode_steps", "predictor_history_len"):
        count = kw[name]
        if (
            isinstance(count, bool)
            or not isinstance(count, (int, np.integer, float))
            or int(count) != count
            or count < 1
        ):
            raise ValueError(f"{name} must be a positive integer, got {count!r}")
    for name in ("mirror", "action_labels", "render_forecast"):
        if not isinstance(kw[name], (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, got {kw[name]!r}")
    if _finite(kw["distance"], "distance") <= 0:
        raise ValueError(f"distance must be > 0 (metres between robot and person), got {kw['distance']!r}")
    size = kw["render_size"]
    if not (
        isinstance(size, (tuple, list))
        and len(size) == 2
        and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v > 0 for v in size)
    ):
        raise ValueError(f"render_size must be (width, height) positive integers, got {size!r}")
    if kw["predictor_kwargs"] is not None and not isinstance(kw["predictor_kwargs"], dict):
        raise TypeError(f"predictor_kwargs must be a dict, got {type(kw['predictor_kwargs']).__name__}")
    if kw["data_dir"] is not None and kw["motion"] != "h36m":
        raise ValueError(f"data_dir={str(kw['data_dir'])!r} is only read with motion='h36m' (motion={kw['motion']!r})")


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
        **unknown: Any,
    ):
        if unknown:
            _refuse_unknown(unknown)
        keywords = dict(locals())
        _check_choices(keywords)
        _check_types(keywords)
        distance = _finite(distance, "distance")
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

"""The keywords every env takes, validated once: the frozen :class:`EnvSettings`.

The single envs (:mod:`hri_envs.envs.base`), the native vector envs (:mod:`.vector`) and the demonstration
loop (:mod:`agents.demonstrate`) build their settings here, so a keyword means the same in all
of them and a bad one is refused with an error naming it. The engine (:mod:`.engine`) holds
the one instance; :class:`SettingsView` shows its fields as attributes of an env (agents,
wrappers and tests read ``env.unwrapped.horizon``...).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, cast

import numpy as np
from gymnasium import spaces

from .. import forecasting
from ..motion import ACTIONS, FPS
from .episode import BLIND_CONTINUATIONS
from .representation import BOUNDS, DIMENSIONS, REPRESENTATIONS

OBSERVATION_SOURCES = ("mocap", "camera")
ROBOT_MODELS = ("pybullet", "kinematic")
RENDER_MODES = ("rgb_array", "human")


def _refuse_unknown(unknown: dict[str, Any], cls: type | None = None) -> None:
    import difflib

    known = [f.name for f in fields(cls or EnvSettings) if f.init]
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
    _check_render_mode(kw["render_mode"], RENDER_MODES)
    if kw["render_mode"] == "human":
        from ..sim.display import require_display

        require_display()  # PyBullet's GUI would end the interpreter instead
    if kw["observation_source"] == "camera" and kw["robot_model"] != "pybullet":
        raise ValueError("observation_source='camera' renders the robot's camera: it needs robot_model='pybullet'")
    _check_detector(kw["detector"], kw["observation_source"])


def _check_detector(detector: Any, observation_source: str) -> None:
    """The camera source's 2D detector: a name (checked, and the extra a real one needs found
    now rather than at the first reset) or a detector object."""
    from ..perception.pipeline import DETECTORS

    if isinstance(detector, str) and detector not in DETECTORS:
        raise ValueError(f"detector={detector!r}: expected one of {DETECTORS} or a detector object")
    if detector != "simulated" and observation_source != "camera":
        raise ValueError(f"detector={detector!r} is only used with observation_source='camera'")
    if detector == "blazepose":
        from ..perception.blazepose import import_mediapipe

        import_mediapipe()  # one line naming the 'pose' extra when it is not installed


def _check_render_mode(render_mode: Any, render_modes) -> None:
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(f"render_mode={render_mode!r}: expected one of {list(render_modes)} or None")


#: The keywords that are True or False.
FLAGS = ("mirror", "action_labels", "render_forecast", "forecast_cache", "blind_clock")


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
    for name in FLAGS:
        if not isinstance(kw[name], (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, got {kw[name]!r}")
    for name in ("horizon_ms", "observed_s"):
        if kw[name] is not None and _finite(kw[name], name) < 0:
            raise ValueError(f"{name} must be >= 0, got {kw[name]!r}")
    if kw["distance"] is not None and _finite(kw["distance"], "distance") <= 0:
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
    if kw["data_dir"] is not None and kw["motion"] not in ("h36m", "video"):
        raise ValueError(
            f"data_dir={str(kw['data_dir'])!r} is only read with motion='h36m' or 'video' (motion={kw['motion']!r})"
        )


#: The distance (m) between the robot and the person in mocap mode.
MOCAP_DISTANCE = 2.0


def default_distance(observation_source: str, distance: float | None = None) -> float:
    """``distance``, or where the person stands by default: 2.0 m, or in the camera's framing
    (:data:`~hri_envs.perception.camera.PERCEPTION_DISTANCE`) with ``observation_source="camera"``."""
    if distance is not None:
        return distance
    if observation_source == "camera":
        from ..perception.camera import PERCEPTION_DISTANCE

        return PERCEPTION_DISTANCE
    return MOCAP_DISTANCE


def _finite(value: Any, name: str) -> float:
    """``value`` as a finite float, or a ValueError naming the keyword."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not np.isfinite(out):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return out


@dataclass(frozen=True)
class EnvSettings:
    """The validated keywords every env (single or vector) takes; see :class:`PepperHRIEnv`.

    Construct it with :meth:`from_keywords` (unknown keywords refused by name, the env's own
    defaults filled in) or directly; either way every field is checked. The last four fields
    are derived, in env steps and clip frames.

    Parameters
    ----------
    motion : str or object
        ``"synthetic"`` (embedded generated motion), ``"h36m"`` (with ``data_dir``, ``subjects``,
        ``actions``), ``"video"`` (``data_dir`` = a video file of a person; the ``pose`` extra), or an
        object with ``sample(rng, min_frames)``.
    data_dir : str or None
        The Human3.6M root for ``motion="h36m"`` (default ``$HRI_H36M_DIR``), or the video file.
    subjects : sequence of int or None
        Human3.6M subjects to draw clips from (None: the training subjects 1, 6, 7, 8, 9).
    actions : sequence of str or None
        Human3.6M actions to draw clips from (None: all).
    predictor : str, object or None
        A registered forecaster name, a ``"module:attr"`` string, an object implementing the
        protocol of :mod:`hri_envs.forecasting`, or None (no ``forecast`` key; the blind env then
        holds the last seen pose).
    predictor_kwargs : dict or None
        Keywords for the forecaster a name makes.
    history_len : int
        Frames in ``history``.
    forecast_len : int
        Frames in ``forecast``.
    representation : str
        ``"pepper"`` (retargeted Pepper angles in action units, 12), ``"positions"``
        (pelvis-relative 3D joints, 96) or ``"expmap"`` (scaled exp-map, 99).
    mirror : bool
        Facing the person, the robot's left arm copies the person's right.
    horizon_ms : float
        Target offset: the reward scores the pose this far ahead.
    distance : float
        Metres between robot and person.
    episode_steps : int
        Episode length in 40 ms steps (any length: the env truncates itself, no TimeLimit
        wrapper caps it).
    predictor_history_len : int
        Frames fed to the forecaster (and seen before step 0).
    action_labels : bool
        Give forecasters the clip's Human3.6M action label (a real robot does not know it).
    observed_s : float or None
        Seconds observed before the person is hidden (None: always observed).
    blind_continuation : str
        How a blinded forecast continues: ``"rollout"``, ``"rollout_1s_hold"`` or ``"feedback"``.
    blind_clock : bool
        Add ``blind_clock`` (1,): 0 while the person is seen, then the fraction of the blind steps
        taken (needs a hidden person).
    render_mode : str or None
        ``"rgb_array"`` (headless, both bodies, forecast ghost in green) or ``"human"`` (PyBullet
        GUI; needs a display).
    render_forecast : bool
        Draw the forecast ghost in the render.
    render_size : tuple of int
        (width, height) of ``rgb_array`` frames.
    observation_source : str
        ``"mocap"`` (the clip's true frames) or ``"camera"`` (the history through the robot's
        camera and :mod:`hri_envs.perception`).
    detector : str or object
        The camera source's 2D detector: ``"simulated"``, ``"blazepose"`` (the ``pose`` extra) or
        an object.
    robot_model : str
        ``"pybullet"`` (PyBullet's motors, the reference) or ``"kinematic"`` (their motor law in
        numpy, :mod:`hri_envs.robots.pepper_kinematic`).
    forecast_cache : bool
        Keep the forecasts of a forecaster that opts in by the content of their window
        (:mod:`hri_envs.forecasting.cache`; mocap only).
    """

    motion: Any = "synthetic"
    data_dir: str | None = None
    subjects: Any = None
    actions: Any = None
    predictor: Any = "zero_velocity"
    predictor_kwargs: dict | None = None
    history_len: int = 10
    forecast_len: int = 10
    representation: str = "pepper"
    mirror: bool = True
    horizon_ms: float = 0.0
    #: Metres between the robot and the person; None (default): 2.0, or with
    #: ``observation_source="camera"`` the framing the camera needs
    #: (:data:`hri_envs.perception.camera.PERCEPTION_DISTANCE`, 3.25 m: the whole body in view).
    # None until __post_init__ resolves it (the field is a float on every built settings)
    distance: float = cast(float, None)
    episode_steps: int = 200
    predictor_history_len: int = 50
    action_labels: bool = False
    observed_s: float | None = None
    blind_continuation: str = "rollout"
    #: Add ``blind_clock`` to the observation: how far into its blind part the episode is (0 while
    #: the person is seen, then k / blind steps at the k-th blind step), so that a policy can
    #: trust an old forecast less than a fresh one. Needs a hidden person (``observed_s``).
    blind_clock: bool = False
    render_mode: str | None = None
    render_forecast: bool = True
    render_size: tuple[int, int] = (480, 320)
    observation_source: str = "mocap"
    #: The camera source's 2D detector: "simulated" (the true joints projected, plus noise),
    #: "blazepose" (a real detector on the rendered pixels: the ``pose`` extra) or an object.
    detector: Any = "simulated"
    robot_model: str = "pybullet"
    #: Keep the forecasts of a forecaster that opts in (``cache_fingerprint``) by the content of
    #: their window, in one process-wide cache (:mod:`hri_envs.forecasting.cache`); mocap only.
    forecast_cache: bool = True
    #: Target frame offset in frames (``horizon_ms`` at 25 fps).
    horizon: int = field(init=False)
    #: Frames seen before step 0. They do not depend on whether a forecaster is plugged in, so
    #: the same seed replays the same person with and without one.
    warmup: int = field(init=False)
    #: Steps of the episode during which the person is seen (None: always). The warmup before
    #: step 0 is always observed, so the observed prefix is never shorter than the history.
    observed_steps: int | None = field(init=False)
    #: Frames a clip needs: the warmup, the episode, and the furthest frame a target or an
    #: oracle forecast reads.
    clip_frames: int = field(init=False)

    def __post_init__(self) -> None:
        keywords = dict(vars(self))
        _check_choices(keywords)
        _check_types(keywords)
        put = object.__setattr__  # a frozen dataclass normalises its own fields only here
        for name in ("history_len", "forecast_len", "episode_steps", "predictor_history_len"):
            put(self, name, int(getattr(self, name)))
        for name in FLAGS:
            put(self, name, bool(getattr(self, name)))
        put(self, "distance", _finite(default_distance(self.observation_source, self.distance), "distance"))
        put(self, "horizon_ms", _finite(self.horizon_ms, "horizon_ms"))
        if self.observed_s is not None:
            put(self, "observed_s", _finite(self.observed_s, "observed_s"))
        put(self, "render_size", tuple(int(v) for v in self.render_size))
        put(self, "predictor_kwargs", dict(self.predictor_kwargs or {}))
        put(self, "horizon", int(round(self.horizon_ms * FPS / 1000.0)))
        put(self, "warmup", max(self.history_len, self.predictor_history_len))
        put(self, "observed_steps", None if self.observed_s is None else int(round(self.observed_s * FPS)))
        if self.blind_clock and self.observed_steps is None:
            raise ValueError(
                "blind_clock=True times the blind part of an episode, and this person is never hidden: "
                "use hri_envs/PepperBlindMimic-v0 or give observed_s=SECONDS"
            )
        put(self, "clip_frames", self.warmup + self.episode_steps + max(self.forecast_len, self.horizon) + 1)

    @classmethod
    def from_keywords(
        cls,
        keywords: dict[str, Any],
        *,
        horizon_ms: float = 0.0,
        observed_s: float | None = None,
        episode_steps: int = 200,
        render_modes=RENDER_MODES,
    ) -> EnvSettings:
        """The settings of an env made with ``keywords``; ``horizon_ms``, ``observed_s`` and
        ``episode_steps`` are the env's defaults (a keyword given as None keeps the default
        too), ``render_modes`` the render modes it supports."""
        known = {f.name for f in fields(cls) if f.init}
        unknown = {k: v for k, v in keywords.items() if k not in known}
        if unknown:
            _refuse_unknown(unknown, cls)
        values: dict[str, Any] = dict(horizon_ms=horizon_ms, observed_s=observed_s, episode_steps=episode_steps)
        values.update({k: v for k, v in keywords.items() if not (k in values and v is None)})
        _check_render_mode(values.get("render_mode"), render_modes)
        return cls(**values)

    def make_forecaster(self):
        """The forecaster ``predictor`` names (or the object it is), None without one. A
        position-space forecaster with ``representation="expmap"`` is refused: its joint
        positions have no exp-maps to show."""
        if self.predictor is None:
            return None
        forecaster = forecasting.make(self.predictor, **self.predictor_kwargs)
        if forecasting.forecaster_space(forecaster) == "positions" and self.representation == "expmap":
            name = getattr(forecaster, "name", None) or type(forecaster).__name__
            raise ValueError(
                f"predictor {name!r} forecasts 3D joint positions, which representation='expmap' cannot show; "
                "use representation='pepper' (its forecast retargeted onto Pepper) or 'positions' (the joints)"
            )
        return forecaster

    def observation_space(self, with_forecast: bool) -> spaces.Dict:
        dim, bound = DIMENSIONS[self.representation], BOUNDS[self.representation]
        obs: dict[str, spaces.Space] = {"history": spaces.Box(-bound, bound, (self.history_len, dim), np.float32)}
        if with_forecast:
            obs["forecast"] = spaces.Box(-bound, bound, (self.forecast_len, dim), np.float32)
        obs["robot"] = spaces.Box(-1.0, 1.0, (24,), np.float32)
        if self.observed_steps is not None:
            obs["observed"] = spaces.Box(0.0, 1.0, (1,), np.float32)
            if self.blind_clock:
                obs["blind_clock"] = spaces.Box(0.0, 1.0, (1,), np.float32)
        return spaces.Dict(obs)

    def action_space(self) -> spaces.Box:
        """The env's action space: the 12 joints' targets in [-1, 1]."""
        return spaces.Box(-1.0, 1.0, (12,), np.float32)

    def label(self, clip) -> str | None:
        """The action label the forecaster gets for ``clip`` (None without ``action_labels``)."""
        return clip.action if (self.action_labels and clip.action in ACTIONS) else None


#: What an env shows of its settings as its own attributes (the fields, derived ones included).
SETTING_NAMES = frozenset(f.name for f in fields(EnvSettings))


_SUBCLASS_NAMES: dict[type, frozenset[str]] = {}


def _setting_names(cls: type) -> frozenset[str]:
    """The fields of a subclass of :class:`EnvSettings` (an env's own keywords included)."""
    names = _SUBCLASS_NAMES.get(cls)
    if names is None:
        names = _SUBCLASS_NAMES[cls] = frozenset(f.name for f in fields(cls))
    return names


class SettingsView:
    """The settings' fields as read-only attributes of the env that holds them in ``settings``
    (``env.unwrapped.horizon`` is ``env.unwrapped.settings.horizon``): one copy, in the settings."""

    settings: EnvSettings

    def __getattr__(self, name: str) -> Any:
        # Only reached for names the env itself lacks; ``settings`` may be missing while an
        # env is being unpickled or built, so it is looked up without recursing.
        settings = self.__dict__.get("settings")
        if settings is not None and (name in SETTING_NAMES or name in _setting_names(type(settings))):
            return getattr(settings, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

"""Trajectory forecasters: where a walking person's root will be on the floor.

A pose forecaster (:mod:`hri_envs.forecasting`) predicts the body's joints; a trajectory
forecaster predicts the floor path, which is what a robot walking beside the person needs.
The protocol::

    predict(path (B, n, 2), horizon, frames=None, root=None, future=None) -> (B, horizon, 2)

``path`` holds the last ``n >= history_length`` floor positions (metres, oldest first, 25 fps)
in any fixed frame (the env's world); the forecast is the next ``horizon`` positions in the same
frame. A forecaster that reads more declares it:

* ``frames_length > 0``: it reads the last ``frames_length`` exp-map frames ``frames`` (B, k, 99)
  and the root's state at the last of them, ``root`` (:class:`RootState`), to continue the
  path from the frames' root channels (:class:`RootChannelTrajectory`);
* ``privileged``: it reads the true future ``future`` (B, horizon, 2) (:class:`OracleTrajectory`;
  simulation only).

Built-ins (:func:`make_trajectory_forecaster`): ``zero_velocity`` (the person stays where they
are), ``constant_velocity`` (the mean velocity of the last ``window`` frames, default 1: on S11's
walks a longer window forecasts worse, 0.37 m final error at 1 s with 1 frame, 0.41 m with 5), ``oracle``, and ``root:<forecaster>``: the root channels
(columns 0-5, the frame-to-frame root increments) of an exp-map pose forecaster of the registry,
e.g. ``root:dct_mlp``, integrated from the root's state. A position-space forecaster
(``dct_mlp_3d``) has no root channels: it keeps forecasting the pose in the envs, and the path
comes from one of the others.

numpy only (a ``root:`` forecaster brings in what its pose model needs).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..motion.kinematics import integrate_root


@dataclass(frozen=True)
class RootState:
    """The root of B people at their last observed frame, and where their path lies.

    Attributes:
        rotation: (B, 3, 3) root rotations in the data frame's row convention (as
            :func:`~hri_envs.motion.integrate_root` gives them, integrated from the clip's start).
        position: (B, 3) root positions, metres, the suite frame of that integration.
        to_world: (B, 2, 3) and ``offset`` (B, 2): a root position ``T`` of that integration is
            at ``to_world @ T + offset`` on the floor of ``path``.
    """

    rotation: np.ndarray
    position: np.ndarray
    to_world: np.ndarray
    offset: np.ndarray


class TrajectoryForecaster:
    """Base class (see the module docstring): subclasses write :meth:`predict`."""

    name = "trajectory"
    #: Path frames :meth:`predict` reads.
    history_length = 2
    #: Exp-map frames :meth:`predict` reads (0: none).
    frames_length = 0
    #: Whether :meth:`predict` reads the true future.
    privileged = False

    def predict(
        self,
        path: np.ndarray,
        horizon: int,
        frames: np.ndarray | None = None,
        root: RootState | None = None,
        future: np.ndarray | None = None,
    ) -> np.ndarray:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class ZeroVelocityTrajectory(TrajectoryForecaster):
    """The person stays at their last position."""

    name = "zero_velocity"
    history_length = 1

    def predict(self, path, horizon, frames=None, root=None, future=None):
        path = np.asarray(path, dtype=np.float64)
        return np.repeat(path[:, -1:], int(horizon), axis=1)


class ConstantVelocityTrajectory(TrajectoryForecaster):
    """The person keeps the mean velocity of their last ``window`` frames (default 1)."""

    name = "constant_velocity"

    def __init__(self, window: int = 1):
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
            raise ValueError(f"constant_velocity: window must be a positive integer (frames), got {window!r}")
        self.window = int(window)
        self.history_length = self.window + 1

    def predict(self, path, horizon, frames=None, root=None, future=None):
        path = np.asarray(path, dtype=np.float64)
        velocity = (path[:, -1] - path[:, -1 - self.window]) / self.window
        steps = np.arange(1, int(horizon) + 1, dtype=np.float64)
        return path[:, -1:] + steps[None, :, None] * velocity[:, None]


class OracleTrajectory(TrajectoryForecaster):
    """The true future (privileged: simulation only)."""

    name = "oracle"
    history_length = 1
    privileged = True

    def predict(self, path, horizon, frames=None, root=None, future=None):
        if future is None:
            raise ValueError("the oracle trajectory forecaster needs the true future (future=...)")
        return np.asarray(future, dtype=np.float64)[:, : int(horizon)].copy()


class RootChannelTrajectory(TrajectoryForecaster):
    """The path an exp-map pose forecaster predicts in its root channels.

    Args:
        forecaster: a forecaster object of the exp-map protocol (``predict(history (B, k, 99),
            horizon) -> (B, horizon, 99)``), or a registry name (made with ``kwargs``).
    """

    def __init__(self, forecaster: Any, **kwargs: Any):
        from . import forecaster_space, make

        name = forecaster if isinstance(forecaster, str) else getattr(forecaster, "name", type(forecaster).__name__)
        forecaster = make(forecaster, **kwargs) if isinstance(forecaster, str) else forecaster
        if forecaster_space(forecaster) != "expmap":
            raise ValueError(
                f"trajectory forecaster 'root:{name}': {name!r} forecasts joint positions, which have no root "
                "channels; keep it as the pose predictor and take the path from zero_velocity, "
                "constant_velocity, oracle or root:<an exp-map forecaster>"
            )
        self.forecaster = forecaster
        self.name = f"root:{name}"
        self.frames_length = int(getattr(forecaster, "history_length", 50))
        self.history_length = 1

    def predict(self, path, horizon, frames=None, root=None, future=None):
        if frames is None or root is None:
            raise ValueError(f"trajectory forecaster {self.name!r} needs the exp-map frames and the root state")
        out = np.asarray(self.forecaster.predict(np.asarray(frames, dtype=np.float32), int(horizon)))
        if out.shape != (len(frames), int(horizon), 99) or not np.all(np.isfinite(out)):
            raise ValueError(
                f"trajectory forecaster {self.name!r}: its pose forecaster returned shape {out.shape} "
                f"(expected {(len(frames), int(horizon), 99)}) or non-finite values"
            )
        paths = np.empty((len(out), int(horizon), 2))
        for b in range(len(out)):
            _, positions = integrate_root(out[b], rotation=root.rotation[b], position=root.position[b])
            paths[b] = positions @ root.to_world[b].T + root.offset[b]
        return paths


#: name -> class of the built-in trajectory forecasters (``root:<name>`` is made on demand).
TRAJECTORY_FORECASTERS: dict[str, type[TrajectoryForecaster]] = {
    "zero_velocity": ZeroVelocityTrajectory,
    "constant_velocity": ConstantVelocityTrajectory,
    "oracle": OracleTrajectory,
}


def trajectory_names() -> list[str]:
    """The built-in names (any ``root:<exp-map forecaster>`` is accepted too)."""
    return list(TRAJECTORY_FORECASTERS)


def make_trajectory_forecaster(spec: Any, **kwargs: Any) -> Any:
    """A trajectory forecaster from a name (``zero_velocity``, ``constant_velocity``, ``oracle``,
    ``root:<forecaster>``; ``kwargs`` go to its constructor) or an object with ``predict``
    (returned as is)."""
    if not isinstance(spec, str):
        if not callable(getattr(spec, "predict", None)):
            raise TypeError(f"trajectory_forecaster must be a name or an object with predict(); got {spec!r}")
        return spec
    if spec.startswith("root:"):
        return RootChannelTrajectory(spec[len("root:") :], **kwargs)
    if spec not in TRAJECTORY_FORECASTERS:
        raise ValueError(
            f"unknown trajectory forecaster {spec!r}; known: {', '.join(TRAJECTORY_FORECASTERS)} "
            "or root:<an exp-map forecaster, e.g. dct_mlp>"
        )
    try:
        return TRAJECTORY_FORECASTERS[spec](**kwargs)
    except TypeError as error:
        raise TypeError(f"trajectory forecaster {spec!r}: {error}") from None

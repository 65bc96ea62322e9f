"""A damped-velocity forecaster: the last joint velocity, decaying geometrically."""

from __future__ import annotations

import numpy as np

from hri_envs.forecasting import Forecaster, check_history


class DampedVelocity(Forecaster):
    """Damped velocity: the last joint velocity, shrunk by ``damping`` every frame.

    ``damping=0`` is zero-velocity, ``damping=1`` constant velocity; the root columns
    (per-frame increments) repeat the last increment.

    Only ``predict`` is written here: the streaming form (reset / observe / forecast) comes
    from :class:`hri_envs.forecasting.Forecaster`.
    """

    def __init__(self, damping: float = 0.8, history_length: int = 2):
        super().__init__(history_length=history_length)
        if not 0.0 <= damping <= 1.0:
            raise ValueError(f"damping must be in [0, 1], got {damping}")
        self.damping = float(damping)

    def predict(self, history, horizon, actions=None):
        history = check_history(history, horizon)
        last = history[:, -1].astype(np.float64)
        out = np.repeat(last[:, None], horizon, axis=1)
        if history.shape[1] >= 2:
            velocity = last[:, 6:] - history[:, -2, 6:]
            # Displacement after k frames: v (d + d^2 + ... + d^k).
            gains = np.cumsum(self.damping ** np.arange(1, horizon + 1))
            out[:, :, 6:] += gains[None, :, None] * velocity[:, None, :]
        return out.astype(np.float32)

    def __repr__(self) -> str:
        return f"DampedVelocity(damping={self.damping})"

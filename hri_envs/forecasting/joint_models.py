"""Position-space forecasters from the published 22-joint models, in a few lines.

The models of the 3D protocol (LTD, HisRep, MSR-GCN, PGBIG, siMLPe, EqMotion, ...) read the
last ``input_len`` frames of the 22 predicted joints (66 numbers a frame, metres, body frame)
and return the next few frames of the same 66 numbers. :class:`JointModelForecaster` wraps any
such callable as a forecaster of the suite: it selects the 22 joints of the history, feeds the
model's output back until the horizon is covered (as those models make 1 s), and completes the
other 10 joints as the protocol does (:func:`hri_envs.motion.positions.complete_joints`)::

    from hri_envs.forecasting import JointModelForecaster, register

    net = load_my_model()                                   # (B, 50, 66) -> (B, 25, 66), metres
    def run(x):                                             # numpy in, numpy out
        with torch.no_grad():
            return net(torch.as_tensor(x)).numpy()
    forecaster = JointModelForecaster(run, input_len=50, name="my_model")

Numpy only (the callable may use anything).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hri_envs.motion.positions import PREDICTED_DIM, complete_joints, predicted_joints

from .protocol import Forecaster, action_names, check_position_history


class JointModelError(RuntimeError):
    """The wrapped model raised; the message names the forecaster and the call, the cause is
    the model's own exception."""


class JointModelForecaster(Forecaster):
    """A 22-joint position model as a position-space forecaster.

    Args:
        model: ``model(x) -> y`` with ``x`` (B, input_len, 66) float32, the 22 predicted joints of
            the latest frames (metres, body frame, the published joint order of
            :data:`hri_envs.motion.positions.PREDICTED_JOINTS`), and ``y`` (B, k, 66), the next
            k >= 1 frames.
        input_len: frames the model reads; a shorter history is padded at the front with its
            first frame.
        name: reported name.
    """

    space = "positions"

    def __init__(self, model: Callable[[np.ndarray], Any], input_len: int = 50, name: str | None = None):
        if not callable(model):
            raise TypeError(f"model must be callable (x (B, {input_len}, 66) -> (B, k, 66)), got {model!r}")
        if isinstance(input_len, bool) or int(input_len) != input_len or input_len < 1:
            raise ValueError(f"input_len must be a positive integer, got {input_len!r}")
        super().__init__(history_length=int(input_len))
        self.model, self.input_len = model, int(input_len)
        self.name = name or getattr(model, "__name__", type(model).__name__)

    def _fit(self, x: np.ndarray) -> np.ndarray:
        n = x.shape[1]
        if n >= self.input_len:
            return x[:, n - self.input_len :]
        return np.concatenate([np.repeat(x[:, :1], self.input_len - n, axis=1), x], axis=1)

    def predict(self, history: np.ndarray, horizon: int, actions: Sequence[Any] | None = None) -> np.ndarray:
        """(B, n, 32, 3) body-frame history -> (B, horizon, 32, 3) float32."""
        history = check_position_history(history, horizon)
        action_names(actions, history.shape[0])
        x = self._fit(predicted_joints(history).astype(np.float32))
        chunks: list[np.ndarray] = []
        made = 0
        while made < int(horizon):
            y = self._call(x, made)
            if y.ndim != 3 or y.shape[0] != len(x) or y.shape[1] < 1 or y.shape[2] != PREDICTED_DIM:
                raise ValueError(
                    f"{self.name}: the model returned shape {y.shape} for input {x.shape}; expected "
                    f"({len(x)}, k >= 1, {PREDICTED_DIM}): the next k frames of the 22 joints"
                )
            bad = np.argwhere(~np.isfinite(y))
            if len(bad):
                window, frame, value = (int(v) for v in bad[0])
                raise ValueError(
                    f"{self.name}: the model returned NaN or infinite positions ({len(bad)} values), the first at "
                    f"forecast frame {made + frame + 1} of {int(horizon)} (window {window}, joint {value // 3}, "
                    f"coordinate {'xyz'[value % 3]}), from call {len(chunks) + 1} of the model (input {x.shape})"
                )
            chunks.append(y)
            made += y.shape[1]
            x = np.concatenate([x, y], axis=1)[:, -self.input_len :]
        return complete_joints(np.concatenate(chunks, axis=1)[:, : int(horizon)])

    def _call(self, x: np.ndarray, made: int) -> np.ndarray:
        """The model on ``x``; an exception it raises becomes a :class:`JointModelError` naming
        this forecaster, the input and the forecast frames asked for (the original is its cause)."""
        try:
            return np.asarray(self.model(np.ascontiguousarray(x)), dtype=np.float32)
        except Exception as exc:
            raise JointModelError(
                f"{self.name}: the model raised {type(exc).__name__}: {' '.join(str(exc).split())[:300]} "
                f"(input {x.shape} float32, the 22 joints of the last {self.input_len} frames; asked for the "
                f"forecast from frame {made + 1})"
            ) from exc

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, input_len={self.input_len})"

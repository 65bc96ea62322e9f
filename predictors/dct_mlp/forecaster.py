"""``dct_mlp`` behind the forecaster protocol.

``DCTMLP()`` (what ``predictors.make("dct_mlp")`` builds) loads the shipped weights
``predictors/weights/dct_mlp.pt``; ``checkpoint=PATH`` loads a training checkpoint or an
exported weights file. The model takes no action label (``actions`` is accepted and ignored).
Streaming is the base class's rolling buffer of the last ``input_len`` frames: the network
reads a fixed window, so there is no state to carry.
"""

from __future__ import annotations

import os

from typing import Any, Sequence

import numpy as np
import torch

from hri_envs.forecasting import action_names
from hri_envs.forecasting.protocol import check_history

from ..motion_gan.forecaster import _Trained


class DCTMLPForecaster(_Trained):
    """A trained DCT-MLP network (``predictors.dct_mlp.model.DCTMLP``) as a forecaster."""

    model_name = "dct_mlp"

    def __init__(self, checkpoint: str | os.PathLike | None = None, *, device: str | torch.device = "cpu"):
        super().__init__(checkpoint, device=device, streaming="window", use_labels=False)
        self._core = self.generator.traced_core()

    def predict(self, history: np.ndarray, horizon: int, actions: Sequence[Any] | None = None) -> np.ndarray:
        """(B, n >= 1, 99) history -> (B, horizon, 99) float32 forecast of frames n..n+horizon-1;
        ``actions`` is validated and ignored. Beyond ``output_len`` frames the forecast is fed
        back in chunks of ``output_len``."""
        history = check_history(history, horizon)
        self._check_frames(history, "history")
        action_names(actions, history.shape[0])
        with torch.inference_mode():
            y = self.generator.rollout(self._normalize(history), int(horizon), core=self._core)
        return self._unnormalize(y)

    def __repr__(self) -> str:
        cfg = self.config
        return (
            f"{type(self).__name__}(blocks={cfg.blocks}, input_len={cfg.input_len}, "
            f"output_len={cfg.output_len}, attention={cfg.attention})"
        )


DCTMLP = DCTMLPForecaster

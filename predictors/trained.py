"""What every trained forecaster shares: its weights, its statistics and its input checks.

* :data:`WEIGHTS_DIR` / :func:`default_weights`: the shipped weights ``predictors/weights/<name>.pt``;
* :func:`load_generator`: (generator, config, stats, raw dict) from a training checkpoint or an
  exported weights file;
* :class:`TrainedForecaster`: the base of the package's trained models (``motion_gan``,
  ``residual_sup``, ``dct_mlp``, ``dct_mlp_3d``): a network, the normalisation statistics it
  was trained with, the checkpoint it came from (:meth:`TrainedForecaster.load` resolves
  ``checkpoint=None`` to the shipped weights) and the checks on the frames it is given.

Importing this module imports torch.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from hri_envs.forecasting import Forecaster
from hri_envs.motion import NormalizationStats

from .checkpoint import CheckpointError, load_checkpoint

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
NUM_COLUMNS = 99


def default_weights(model: str) -> Path:
    """The shipped weights file of ``model`` (which may be absent in a trimmed install)."""
    return WEIGHTS_DIR / f"{model}.pt"


def load_generator(
    path: str | os.PathLike, expect_model: str | None = None, map_location: str | torch.device = "cpu"
) -> tuple[torch.nn.Module, Any, NormalizationStats, dict]:
    """(generator, config, stats, raw dict) from a training checkpoint or an exported weights file.

    Raises :class:`CheckpointError` for a missing/corrupted file, a file holding another model
    (``expect_model``) or weights that do not fit the saved configuration."""
    data = load_checkpoint(path, map_location=map_location)
    for key in ("config", "stats", "generator", "model"):
        if key not in data:
            raise CheckpointError(f"checkpoint {str(path)!r} has no {key!r} entry (not a predictor checkpoint)")
    if expect_model is not None and data["model"] != expect_model:
        raise CheckpointError(f"checkpoint {str(path)!r} holds a {data['model']!r} generator, not {expect_model!r}")
    from .architectures import architecture

    try:
        arch = architecture(str(data["model"]))
        cfg = arch.config_from_dict(data["config"])
        stats = NormalizationStats.from_dict(data["stats"])
    except (TypeError, ValueError, KeyError) as exc:
        raise CheckpointError(f"checkpoint {str(path)!r}: unreadable model, config or statistics ({exc})") from exc
    gen = arch.build_generator(cfg, len(stats.used))
    try:
        gen.load_state_dict(data["generator"])
    except RuntimeError as exc:
        raise CheckpointError(
            f"checkpoint {str(path)!r}: the generator weights do not match its config "
            f"{cfg.name!r} ({cfg.architecture()}): {' '.join(str(exc).split())[:300]}"
        ) from exc
    gen.eval()
    return gen, cfg, stats, data


class TrainedForecaster(Forecaster):
    """A trained network behind the forecaster protocol; subclasses write ``predict``.

    Built from a network in memory (what training validates with); the package's models
    build themselves from ``checkpoint=PATH`` or the shipped weights through :meth:`load`.

    Args:
        generator: the network, moved to ``device`` and put in eval mode.
        stats: the normalisation statistics it was trained with (None for a network that reads
            raw frames; :meth:`_normalize` then refuses).
        config: its configuration (the checkpoint's config dataclass).
        device: torch device for inference.
        name: reported name (default :attr:`model_name`).
        history_length: the streaming buffer's length (the base class's rolling window).
        checkpoint: the file the network came from, if any (reported in errors).

    Attributes:
        model_name: the registry name; also the shipped weights' file name.
        checkpoint_model: the ``model`` entry its checkpoints hold (None: ``model_name``).
        train_args: what ``python -m predictors.train`` needs to make its weights (None:
            ``--model <checkpoint_model>``), named when the shipped weights are missing.
    """

    model_name: ClassVar[str] = "generator"
    checkpoint_model: ClassVar[str | None] = None
    train_args: ClassVar[str | None] = None

    def __init__(
        self,
        generator: torch.nn.Module,
        stats: NormalizationStats | None,
        *,
        config: Any = None,
        device: str | torch.device = "cpu",
        name: str | None = None,
        history_length: int | None = 50,
        checkpoint: str | None = None,
    ):
        super().__init__(history_length=history_length)
        self.device = torch.device(device)
        # the families' networks differ past nn.Module (encode/decode, rollout/traced_core)
        self.generator: Any = generator.to(self.device).eval()
        self.stats, self.config = stats, config
        self.name = name or self.model_name
        self.checkpoint = checkpoint
        self._mean: torch.Tensor | None = None
        self._std: torch.Tensor | None = None
        if stats is not None:
            self._mean = torch.as_tensor(stats.mean[stats.used], dtype=torch.float32, device=self.device)
            self._std = torch.as_tensor(stats.std[stats.used], dtype=torch.float32, device=self.device)

    # -- weights --------------------------------------------------------------------------
    @classmethod
    def load(
        cls, checkpoint: str | os.PathLike | None = None, device: str | torch.device = "cpu"
    ) -> tuple[torch.nn.Module, Any, NormalizationStats, str]:
        """(generator, config, stats, path) from ``checkpoint``, or from the shipped weights
        ``predictors/weights/<model_name>.pt`` when it is None. Raises :class:`CheckpointError`
        when the shipped weights are absent, with the training command that makes them."""
        path = Path(checkpoint) if checkpoint is not None else default_weights(cls.model_name)
        expect = cls.checkpoint_model or cls.model_name
        if checkpoint is None and not path.is_file():
            raise CheckpointError(
                f"no shipped weights for {cls.model_name!r} at {str(path)!r}; "
                f"train with python -m predictors.train {cls.train_args or f'--model {expect}'} and pass "
                f"checkpoint=RUN_DIR/best.pt"
            )
        gen, cfg, stats, _ = load_generator(path, expect_model=expect, map_location=device)
        return gen, cfg, stats, str(path)

    def weights_digest(self) -> str:
        """A digest of the network's weights, its configuration and statistics: what fixes its
        output (computed once)."""
        digest = getattr(self, "_weights_digest", None)
        if digest is None:
            import hashlib
            import json

            h = hashlib.blake2b(digest_size=16)
            for key, tensor in sorted(self.generator.state_dict().items()):
                h.update(key.encode())
                h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
            config = self.config.to_dict() if hasattr(self.config, "to_dict") else repr(self.config)
            h.update(json.dumps(config, sort_keys=True, default=str).encode())
            if self.stats is not None:
                h.update(json.dumps(self.stats.to_dict(), sort_keys=True).encode())
            digest = self._weights_digest = h.hexdigest()
        return digest

    # -- frames ---------------------------------------------------------------------------
    def _normalize(self, frames: np.ndarray) -> torch.Tensor:
        """(..., 99) exp-map frames -> (..., D) the network's normalised used columns."""
        if self.stats is None or self._mean is None or self._std is None:
            raise RuntimeError(f"{type(self).__name__} has no normalisation statistics")
        x = torch.as_tensor(np.ascontiguousarray(frames[..., self.stats.used]), dtype=torch.float32, device=self.device)
        return (x - self._mean) / self._std

    def _unnormalize(self, normed: torch.Tensor) -> np.ndarray:
        """(..., D) normalised used columns -> (..., 99) float32 frames (the unused columns at
        their training mean)."""
        if self.stats is None or self._mean is None or self._std is None:
            raise RuntimeError(f"{type(self).__name__} has no normalisation statistics")
        out = np.broadcast_to(self.stats.mean.astype(np.float32), tuple(normed.shape[:-1]) + (NUM_COLUMNS,)).copy()
        out[..., self.stats.used] = (normed * self._std + self._mean).cpu().numpy()
        return out

    @staticmethod
    def _check_frames(frames: np.ndarray, what: str) -> np.ndarray:
        if not np.all(np.isfinite(frames)):
            raise ValueError(f"{what} contains NaN or infinite values")
        return frames

    # -- streaming form: the base class's rolling buffer, refusing non-finite frames on arrival
    def observe(self, frames: np.ndarray) -> None:
        frames = self._check_frames(np.asarray(frames, dtype=np.float32), "observed frames")
        super().observe(frames)

    @property
    def observed_count(self) -> int:
        return self._count

"""The protocol wrappers of the trained generators: :class:`MotionGAN` and :class:`ResidualSup`.

``MotionGAN()`` / ``ResidualSup()`` (what ``predictors.make("motion_gan")`` builds) load the
shipped weights ``predictors/weights/<name>.pt``; ``checkpoint=PATH`` loads a training
checkpoint (``RUN_DIR/best.pt``, ``RUN_DIR/checkpoint.pt``) or an exported weights file.

* ``predict(history (B, n, 99), horizon, actions=None)``: the encoder reads frames 0..n-2,
  the decoder starts from frame n-1 (the evaluator passes n = 50: the protocol's window).
* streaming, ``streaming="carried"``: ``reset(B)``; ``observe(frames (B, 99))`` runs ONE
  encoder step (the previously latest frame) and keeps the GRU state since reset;
  ``forecast(horizon)`` runs only the decoder. It equals ``predict`` on every frame observed
  since reset. ``streaming="window"``: the base class's rolling 50-frame buffer + ``predict``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from hri_envs.forecasting import Forecaster, action_names
from hri_envs.motion import NormalizationStats

from ..checkpoint import CheckpointError, load_checkpoint
from ..windows import one_hot

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
NUM_COLUMNS = 99
STREAMING_MODES = ("carried", "window")


def default_weights(model: str) -> Path:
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
    from ..architectures import architecture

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


class GeneratorForecaster(Forecaster):
    """A trained :class:`Generator` behind the forecaster protocol (see the module docstring).

    Args:
        generator, stats: the network and its normalisation statistics.
        device: torch device for inference.
        streaming: "carried" (default; the GRU state since reset) or "window".
        use_labels: False ignores the ``actions`` argument (always "no label").
        name: reported name.
    """

    model_name = "generator"

    def __init__(
        self,
        generator: torch.nn.Module,
        stats: NormalizationStats,
        *,
        config: Any = None,
        device: str | torch.device = "cpu",
        streaming: str = "carried",
        use_labels: bool = True,
        name: str | None = None,
        history_length: int = 50,
    ):
        super().__init__(history_length=history_length)
        if streaming not in STREAMING_MODES:
            raise ValueError(f"streaming must be one of {STREAMING_MODES}, got {streaming!r}")
        self.device = torch.device(device)
        self.generator = generator.to(self.device).eval()
        self.stats, self.config = stats, config
        self.streaming, self.use_labels = streaming, bool(use_labels)
        self.name = name or self.model_name
        self._mean = torch.as_tensor(stats.mean[stats.used], dtype=torch.float32, device=self.device)
        self._std = torch.as_tensor(stats.std[stats.used], dtype=torch.float32, device=self.device)
        self._reset_stream()

    # -- helpers --------------------------------------------------------------------------
    def _labels(self, actions: Sequence[Any] | None, batch: int) -> torch.Tensor:
        names = action_names(actions, batch)  # validates (ValueError on bad labels)
        if not self.use_labels or names is None:
            lab = one_hot(None, batch)
        else:
            lab = one_hot(names, batch)
        return torch.as_tensor(lab, device=self.device)

    def _normalize(self, frames: np.ndarray) -> torch.Tensor:
        x = torch.as_tensor(np.ascontiguousarray(frames[..., self.stats.used]), dtype=torch.float32, device=self.device)
        return (x - self._mean) / self._std

    def _unnormalize(self, normed: torch.Tensor) -> np.ndarray:
        out = np.broadcast_to(self.stats.mean.astype(np.float32), tuple(normed.shape[:-1]) + (NUM_COLUMNS,)).copy()
        out[..., self.stats.used] = (normed * self._std + self._mean).cpu().numpy()
        return out

    @staticmethod
    def _check_frames(frames: np.ndarray, what: str) -> np.ndarray:
        if not np.all(np.isfinite(frames)):
            raise ValueError(f"{what} contains NaN or infinite values")
        return frames

    # -- batch form -----------------------------------------------------------------------
    def predict(self, history: np.ndarray, horizon: int, actions: Sequence[Any] | None = None) -> np.ndarray:
        """(B, n >= 2, 99) history -> (B, horizon, 99) float32 forecast of frames n..n+horizon-1."""
        history = np.asarray(history, dtype=np.float32)
        if history.ndim != 3 or history.shape[-1] != NUM_COLUMNS:
            raise ValueError(f"history must be (B, n, 99) exp-map frames, got shape {history.shape}")
        if history.shape[0] < 1 or history.shape[1] < 2:
            raise ValueError(
                f"history must hold at least 1 sequence of at least 2 frames (the protocol uses 50), "
                f"got shape {history.shape}"
            )
        if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
            raise ValueError(f"horizon must be a positive integer, got {horizon!r}")
        self._check_frames(history, "history")
        labels = self._labels(actions, history.shape[0])
        with torch.no_grad():
            x = self._normalize(history)
            y = self.generator(x[:, :-1], x[:, -1], labels, int(horizon))
        return self._unnormalize(y)

    # -- streaming form -------------------------------------------------------------------
    def _reset_stream(self) -> None:
        self._state = self._last = self._prev = self._labels_t = None
        self._batch = 0
        self._seen = 0

    def reset(self, batch_size: int = 1, actions: Sequence[Any] | None = None) -> None:
        if self.streaming == "window":
            return super().reset(batch_size, actions)
        batch_size = int(batch_size)
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self._reset_stream()
        self._batch = batch_size
        self._labels_t = self._labels(actions, batch_size)

    def observe(self, frames: np.ndarray) -> None:
        if self.streaming == "window":
            frames = self._check_frames(np.asarray(frames, dtype=np.float32), "observed frames")
            return super().observe(frames)
        if self._labels_t is None:
            raise RuntimeError(f"{type(self).__name__}.observe called before reset(batch_size)")
        frames = np.asarray(frames, dtype=np.float32)
        if frames.ndim == 2:
            frames = frames[:, None]
        if frames.ndim != 3 or frames.shape[0] != self._batch or frames.shape[2] != NUM_COLUMNS or frames.shape[1] < 1:
            raise ValueError(f"observe expects ({self._batch}, 99) frames, got shape {frames.shape}")
        self._check_frames(frames, "observed frames")
        with torch.no_grad():
            x = self._normalize(frames)
            if self._last is not None:  # the encoder reads every frame but the latest
                enc = torch.cat([self._last[:, None], x[:, :-1]], dim=1)
                self._state = self.generator.encode(enc, self._labels_t, self._state, previous=self._prev)
                self._prev = enc[:, -1]
            elif x.shape[1] > 1:
                self._state = self.generator.encode(x[:, :-1], self._labels_t, None, previous=None)
                self._prev = x[:, -2]
            self._last = x[:, -1]
        self._seen += frames.shape[1]

    def forecast(self, horizon: int) -> np.ndarray:
        if self.streaming == "window":
            return super().forecast(horizon)
        if self._last is None:
            raise RuntimeError(f"{type(self).__name__}.forecast needs at least one observe() after reset()")
        if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
            raise ValueError(f"horizon must be a positive integer, got {horizon!r}")
        with torch.no_grad():
            state = self._state if self._state is not None else self._last.new_zeros(self._batch, self.generator.hidden)
            y = self.generator.decode(state, self._last, self._labels_t, int(horizon))
        return self._unnormalize(y)

    @property
    def observed_count(self) -> int:
        return self._seen if self.streaming == "carried" else self._count

    def __repr__(self) -> str:
        hidden = self.generator.hidden
        return f"{type(self).__name__}(hidden={hidden}, streaming={self.streaming!r}, use_labels={self.use_labels})"


class _Trained(GeneratorForecaster):
    def __init__(
        self,
        checkpoint: str | os.PathLike | None = None,
        *,
        device: str | torch.device = "cpu",
        streaming: str = "carried",
        use_labels: bool = True,
    ):
        path = Path(checkpoint) if checkpoint is not None else default_weights(self.model_name)
        if checkpoint is None and not path.is_file():
            raise CheckpointError(
                f"no shipped weights for {self.model_name!r} at {str(path)!r}; "
                f"train with python -m predictors.train --model {self.model_name} and pass "
                f"checkpoint=RUN_DIR/best.pt"
            )
        gen, cfg, stats, _ = load_generator(path, expect_model=self.model_name, map_location=device)
        self.checkpoint = str(path)
        super().__init__(
            gen,
            stats,
            config=cfg,
            device=device,
            streaming=streaming,
            use_labels=use_labels,
            name=self.model_name,
            history_length=getattr(cfg, "input_len", 50),
        )


class MotionGAN(_Trained):
    """The seed paper's motion GAN generator (residual GRU encoder-decoder trained with L2 + GAN loss)."""

    model_name = "motion_gan"


class ResidualSup(_Trained):
    """Residual GRU encoder-decoder trained with the L2 loss alone (Martinez et al. 2017, 'Residual sup.')."""

    model_name = "residual_sup"


def evaluate_streaming(
    forecaster: GeneratorForecaster,
    data_dir=None,
    subject: int = 11,
    actions="all",
    warmup: int | None = None,
    use_labels: bool = True,
) -> dict[str, dict[int, float]]:
    """The evaluator's seeded windows scored with the carried-state streaming form.

    For each test window (start s in its 25-fps sub-action), the stream is reset at frame
    ``max(0, s - warmup)`` (``warmup`` None: the recording's first frame), observes every frame up
    to s + 49 one at a time and forecasts 25 frames, compared with s + 50 .. s + 74 by the
    protocol's error. ``warmup=0`` is the 50-frame window (equal to :func:`predictors.evaluate`).
    Returns ``{action: {ms: error}}`` plus ``"average"``.
    """
    from hri_envs.motion import HORIZON_FRAMES, HORIZONS_MS, H36MDataset, euler_error, parse_actions

    from ..windows import SOURCE_LEN, TARGET_LEN, WINDOW_LEN, test_windows

    if forecaster.streaming != "carried":
        raise ValueError("evaluate_streaming needs a forecaster with streaming='carried'")
    wanted = parse_actions(actions)
    ds = H36MDataset(data_dir, subjects=[int(subject)], actions=wanted, warn_missing=False)
    out: dict[str, dict[int, float]] = {}
    for action in wanted:
        if not (ds.has(subject, action, 1) and ds.has(subject, action, 2)):
            continue
        windows, starts = test_windows(ds, subject, action)
        clips = [np.asarray(ds.array(subject, action, sub)[::2], np.float32) for sub in (1, 2)]
        preds = []
        for i, s in enumerate(starts):
            clip = clips[i % 2]
            assert np.array_equal(clip[s : s + WINDOW_LEN], windows[i])
            first = 0 if warmup is None else max(0, s - int(warmup))
            forecaster.reset(1, actions=[action] if use_labels else None)
            frames = clip[first : s + SOURCE_LEN]
            for t in range(len(frames)):
                forecaster.observe(frames[t][None])
            preds.append(forecaster.forecast(TARGET_LEN)[0])
        err = euler_error(np.stack(preds), windows[:, SOURCE_LEN:]).mean(axis=0)
        out[action] = {ms: float(err[f]) for ms, f in zip(HORIZONS_MS, HORIZON_FRAMES)}
    out["average"] = {ms: float(np.mean([r[ms] for a, r in out.items()])) for ms in HORIZONS_MS}
    return out

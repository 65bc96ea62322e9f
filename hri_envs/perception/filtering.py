"""The One Euro filter (Casiez, Roussel and Vogel, CHI 2012) on 3D keypoints.

A first-order low-pass filter whose cut-off frequency rises with the signal's speed: a
still joint is smoothed hard (its jitter removed), a moving one barely (little lag). Per
value ``x`` at rate ``rate`` (Hz)::

    dx     = lowpass(rate (x - x_prev), cutoff=d_cutoff)       # the filtered speed
    cutoff = min_cutoff + beta |dx|                          # Hz
    x_hat  = lowpass(x, cutoff)

with ``lowpass(x, fc) = a x + (1 - a) x_hat_prev``, ``a = 1 / (1 + rate / (2 pi fc))``.

Here each keypoint's speed is the norm of its 3D velocity (one cut-off per keypoint, so
the three coordinates of a joint are filtered alike). A keypoint that is lost (NaN) keeps
its state and is reported lost; when it comes back after more than ``max_gap`` frames its
filter restarts at the new value rather than easing in from a stale one.

:class:`PerceptionPipeline <hri_envs.perception.pipeline.PerceptionPipeline>` applies it
once, to the 3D keypoints, before the conversion; ``benchmarks/perception.py`` measures its
error and lag.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Defaults chosen on the Human3.6M S11 closed loop's detections (``benchmarks/perception.py``,
#: refiltered offline; 25 Hz keypoints in metres): against no filter, 96 instead of 99 mm of
#: 3D error and less than half the frame-to-frame jitter (mean second difference 41 instead
#: of 87 mm); 1.5 Hz smooths more (34 mm) and lags more (the retarget agent's reward falls).
MIN_CUTOFF_HZ = 3.0
BETA = 2.0
D_CUTOFF_HZ = 1.0


def _alpha(rate: float, cutoff) -> np.ndarray:
    return 1.0 / (1.0 + rate / (2.0 * np.pi * np.asarray(cutoff, dtype=np.float64)))


@dataclass
class OneEuroFilter:
    """One Euro filter over (N, D) points at ``rate`` Hz (see the module doc).

    Args:
        rate: samples per second (the envs' 25 Hz).
        min_cutoff: the cut-off (Hz) of a still point: lower smooths more.
        beta: how fast the cut-off rises with speed (per m/s): higher lags less.
        d_cutoff: the cut-off (Hz) of the speed estimate.
        max_gap: frames a point may be lost and still be filtered on from its state.
    """

    rate: float = 25.0
    min_cutoff: float = MIN_CUTOFF_HZ
    beta: float = BETA
    d_cutoff: float = D_CUTOFF_HZ
    max_gap: int = 2

    def __post_init__(self):
        for name in ("rate", "min_cutoff", "d_cutoff"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"OneEuroFilter {name} must be a positive number, got {value!r}")
        if not np.isfinite(self.beta) or self.beta < 0:
            raise ValueError(f"OneEuroFilter beta must be >= 0, got {self.beta!r}")
        self.reset()

    def reset(self) -> None:
        """Forget every point's state (a new stream)."""
        self._x: np.ndarray | None = None
        self._dx: np.ndarray | None = None
        self._gap: np.ndarray | None = None

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """The filtered (N, D) points; NaN rows (lost points) stay NaN."""
        x = np.asarray(points, dtype=np.float64)
        seen = np.all(np.isfinite(x), axis=-1)
        if self._x is None or self._x.shape != x.shape:
            self._x, self._dx = np.where(seen[:, None], x, np.nan), np.zeros(x.shape)
            self._gap = np.where(seen, 0, self.max_gap + 1)
            return self._x.copy()
        assert self._dx is not None and self._gap is not None
        fresh = seen & (self._gap <= self.max_gap)
        step = 1 + self._gap  # frames since the point's last sample
        v = np.where(fresh[:, None], (x - np.nan_to_num(self._x)) * (self.rate / step[:, None]), 0.0)
        a_d = _alpha(self.rate, self.d_cutoff)
        dx = np.where(fresh[:, None], a_d * v + (1.0 - a_d) * self._dx, 0.0)
        cutoff = self.min_cutoff + self.beta * np.linalg.norm(dx, axis=-1)
        a = _alpha(self.rate, cutoff)[:, None]
        out = np.where(fresh[:, None], a * x + (1.0 - a) * np.nan_to_num(self._x), x)
        self._x = np.where(seen[:, None], out, self._x)
        self._dx = np.where(seen[:, None], dx, self._dx)
        self._gap = np.where(seen, 0, self._gap + 1)
        return np.where(seen[:, None], out, np.nan)


__all__ = ["BETA", "D_CUTOFF_HZ", "MIN_CUTOFF_HZ", "OneEuroFilter"]

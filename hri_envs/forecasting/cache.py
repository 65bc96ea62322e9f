"""A forecast cache: a deterministic window forecaster's output, kept by the content of its window.

A replayed person does not react to the robot, so on mocap history a deterministic forecaster
that reads a fixed window of frames is a pure function of that window: two episodes that pass
the same frames of a recording (every overlap of two clips, every seed of an ablation arm) ask
for the same forecast. :class:`ForecastCache` keeps forecasts keyed by the forecaster's
fingerprint, the horizon and a digest of the window's bytes, so a repeated window costs a hash
instead of a network pass, and the result is the same array as recomputing it.

A forecaster opts in with ``cache_fingerprint() -> str``: a string that changes whenever its
output could (weights, configuration), with the promise that ``predict`` is deterministic,
reads only the last ``history_length`` frames and ignores action labels and ``bind_episode``.

Numpy only.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

#: The default memory bound of one cache.
DEFAULT_MAX_BYTES = 256 * 1024 * 1024


def cache_fingerprint(forecaster: Any) -> str | None:
    """The forecaster's fingerprint, or None when it does not opt in to caching."""
    method = getattr(forecaster, "cache_fingerprint", None)
    if not callable(method) or getattr(forecaster, "history_length", None) is None:
        return None
    fingerprint = method()
    return str(fingerprint) if fingerprint else None


class ForecastCache:
    """Least-recently-used forecasts, at most ``max_bytes`` of them (see the module docstring).

    Attributes:
        hits: windows answered from the cache since construction.
        misses: windows computed since construction.
    """

    def __init__(self, max_bytes: int = DEFAULT_MAX_BYTES):
        if int(max_bytes) < 0:
            raise ValueError(f"max_bytes must be >= 0, got {max_bytes}")
        self.max_bytes = int(max_bytes)
        self.bytes = 0
        self.hits = self.misses = 0
        self._store: OrderedDict[tuple, np.ndarray] = OrderedDict()

    def __len__(self) -> int:
        return len(self._store)

    def forecasts(
        self,
        fingerprint: str,
        windows: np.ndarray,
        horizon: int,
        compute: Callable[[np.ndarray], np.ndarray],
    ) -> np.ndarray:
        """(B, L, ...) windows -> (B, horizon, ...) forecasts; ``compute(windows[missing])``
        makes the ones not kept (one call for all of them)."""
        windows = np.ascontiguousarray(windows, dtype=np.float32)
        keys = [
            (fingerprint, int(horizon), w.shape, hashlib.blake2b(w.tobytes(), digest_size=16).digest()) for w in windows
        ]
        found = [self._store.get(k) for k in keys]
        missing = [i for i, f in enumerate(found) if f is None]
        self.hits += len(keys) - len(missing)
        self.misses += len(missing)
        if missing:
            fresh = np.asarray(compute(windows[missing]), dtype=np.float32)
            for i, row in zip(missing, fresh):
                found[i] = row
                self._keep(keys[i], row.copy())
        for k in keys:
            if k in self._store:
                self._store.move_to_end(k)
        return np.stack(found)  # type: ignore[arg-type]

    def _keep(self, key: tuple, value: np.ndarray) -> None:
        if value.nbytes > self.max_bytes:
            return
        self._store[key] = value
        self.bytes += value.nbytes
        while self.bytes > self.max_bytes:
            _, old = self._store.popitem(last=False)
            self.bytes -= old.nbytes

    def clear(self) -> None:
        self._store.clear()
        self.bytes = 0


_SHARED: ForecastCache | None = None


def shared_cache() -> ForecastCache:
    """The process-wide cache the envs use (every env of a process shares it)."""
    global _SHARED
    if _SHARED is None:
        _SHARED = ForecastCache()
    return _SHARED

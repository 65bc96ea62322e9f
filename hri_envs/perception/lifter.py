"""A learned 2D -> 3D lifter: the body from one camera's image keypoints, without depth.

For a video or a webcam there is no depth image. :class:`VideoLifter` reads the 14 evaluated
BODY_25 keypoints (:data:`~.keypoints.EVALUATED`) of one frame as viewing rays, centred on
the mid-hip and scaled to unit size (:func:`lifter_inputs`), and a small multilayer
perceptron trained on Human3.6M's training subjects seen from random cameras
(``python -m predictors.lifter``, weights in ``hri_envs/assets/video_lifter.npz``) gives each
keypoint's metric position relative to the mid-hip in the camera's optical frame, as a
"simple baseline" lifter does. The body is then placed where the image puts it: the mid-hip
on its ray at the distance that makes the body's metric size match its size in the image
(:func:`place_on_rays`).

The forward pass is numpy (no torch at run time); the file holds the weights and the
network's shape. Its weights derive from Human3.6M: non-commercial research use only
(``hri_envs/assets/LICENSE-NOTICE.md``).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .camera import PinholeCamera
from .keypoints import EVALUATED, L_HIP, MID_HIP, NUM_KEYPOINTS, R_HIP, Keypoints2D, Keypoints3D

#: The lifter's keypoints (BODY_25 indices), in this order in its inputs and outputs.
LIFTER_KEYPOINTS: tuple[int, ...] = EVALUATED
#: Where the mid-hip and the hips are in :data:`LIFTER_KEYPOINTS`.
_ROOT, _HIPS = LIFTER_KEYPOINTS.index(MID_HIP), [LIFTER_KEYPOINTS.index(R_HIP), LIFTER_KEYPOINTS.index(L_HIP)]
#: The shipped weights.
DEFAULT_WEIGHTS = Path(__file__).resolve().parent.parent / "assets" / "video_lifter.npz"
#: The ``format`` field of a lifter file.
LIFTER_FORMAT = "hri_envs.video_lifter/1"


class LifterFileError(ValueError):
    """A lifter weights file is missing or not one."""


def _centre(rays: np.ndarray, found: np.ndarray) -> np.ndarray:
    """(..., 2) the body's image centre: the mid-hip, else the hips' midpoint, else the mean of
    what was found (zero when nothing was)."""
    weights = found.astype(np.float64)
    mean = (rays * weights[..., None]).sum(-2) / np.maximum(weights.sum(-1), 1.0)[..., None]
    hips = np.all(found[..., _HIPS], axis=-1)
    centre = np.where(hips[..., None], rays[..., _HIPS, :].mean(-2), mean)
    return np.where(found[..., _ROOT, None], rays[..., _ROOT, :], centre)


def lifter_inputs(rays: np.ndarray, found: np.ndarray) -> np.ndarray:
    """The lifter's input (..., 42) from the keypoints' rays (..., 14, 2) (optical x/z, y/z)
    and which were found (..., 14): each ray minus the body's centre, divided by the body's
    size (the root mean square distance to the centre), zero where missing; then the found
    flags. Training and inference both use this one function."""
    rays = np.asarray(rays, dtype=np.float64)
    found = np.asarray(found, dtype=bool) & np.all(np.isfinite(rays), axis=-1)
    rays = np.where(found[..., None], rays, 0.0)
    rel = rays - _centre(rays, found)[..., None, :]
    size = np.sqrt((np.sum(rel**2, axis=-1) * found).sum(-1) / np.maximum(found.sum(-1), 1))
    rel = np.where(found[..., None], rel / np.maximum(size, 1e-9)[..., None, None], 0.0)
    return np.concatenate([rel.reshape(rel.shape[:-2] + (-1,)), found.astype(np.float64)], axis=-1)


def place_on_rays(relative: np.ndarray, rays: np.ndarray, found: np.ndarray) -> np.ndarray:
    """(14, 3) optical-frame points: the lifted body ``relative`` (14, 3, metres from the
    mid-hip) moved along the centre's ray to the distance at which its keypoints project
    nearest their rays (14, 2) (least squares, to first order in depth over distance)."""
    centre = _centre(rays, found)
    delta = rays - centre
    a = relative[:, :2] - centre * relative[:, 2:3]
    ok = found & np.all(np.isfinite(delta), axis=1)
    num = float(np.sum(a[ok] * delta[ok]))
    den = float(np.sum(a[ok] * a[ok]))
    depth = den / num if num > 1e-12 else np.nan
    return relative + depth * np.append(centre, 1.0)


@dataclass(frozen=True)
class LifterWeights:
    """The multilayer perceptron: ``layers`` of (weight (out, in), bias (out,)); a ReLU after
    every layer but the last, and ``residual`` pairs of hidden layers with a skip around
    each pair."""

    layers: tuple[tuple[np.ndarray, np.ndarray], ...]
    residual: int
    meta: dict

    def forward(self, x: np.ndarray) -> np.ndarray:
        (w, b), *hidden, (w_out, b_out) = self.layers
        h = np.maximum(x @ w.T + b, 0.0)
        for i in range(self.residual):
            (w1, b1), (w2, b2) = hidden[2 * i], hidden[2 * i + 1]
            y = np.maximum(h @ w1.T + b1, 0.0)
            h = h + np.maximum(y @ w2.T + b2, 0.0)
        return h @ w_out.T + b_out


def save_lifter(path: str | Path, layers, residual: int, meta: dict) -> Path:
    """Write a lifter file atomically (float32 weights, the shape, ``meta`` as JSON)."""
    from ..files import atomic_write

    info = dict(meta, format=LIFTER_FORMAT, layers=len(layers), residual=int(residual))
    arrays: dict[str, np.ndarray] = {"meta": np.array(json.dumps(info))}
    for i, (w, b) in enumerate(layers):
        arrays[f"w{i}"], arrays[f"b{i}"] = np.asarray(w, np.float32), np.asarray(b, np.float32)
    return atomic_write(Path(path), lambda fh: np.savez_compressed(fh, allow_pickle=False, **arrays))


@functools.lru_cache(maxsize=4)
def load_lifter(path: str | Path = DEFAULT_WEIGHTS) -> LifterWeights:
    """A lifter file (:func:`save_lifter`); :class:`LifterFileError` names a missing or
    foreign one."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            if meta.get("format") != LIFTER_FORMAT:
                raise LifterFileError(f"{path}: not a lifter file (format {meta.get('format')!r})")
            layers = tuple(
                (f[f"w{i}"].astype(np.float64), f[f"b{i}"].astype(np.float64)) for i in range(meta["layers"])
            )
    except FileNotFoundError:
        raise LifterFileError(f"{path}: no such lifter file (train one: python -m predictors.lifter)") from None
    except (OSError, KeyError, ValueError) as exc:
        if isinstance(exc, LifterFileError):
            raise
        raise LifterFileError(f"{path}: not a readable lifter file ({exc})") from None
    return LifterWeights(layers, int(meta["residual"]), meta)


class VideoLifter:
    """Image keypoints -> 3D keypoints in the camera's world frame (see the module doc).

    ``min_found``: fewer evaluated keypoints found than this and nobody is placed.
    """

    def __init__(self, weights: str | Path | LifterWeights = DEFAULT_WEIGHTS, min_found: int = 8):
        self.weights = weights if isinstance(weights, LifterWeights) else load_lifter(weights)
        self.min_found = int(min_found)

    def relative(self, rays: np.ndarray, found: np.ndarray) -> np.ndarray:
        """(..., 14, 3) metres from the mid-hip, optical frame, for rays (..., 14, 2)."""
        out = self.weights.forward(lifter_inputs(rays, found))
        return out.reshape(out.shape[:-1] + (len(LIFTER_KEYPOINTS), 3))

    def __call__(self, keypoints: Keypoints2D, camera: PinholeCamera) -> Keypoints3D:
        idx = list(LIFTER_KEYPOINTS)
        conf = np.where(keypoints.person, keypoints.confidence, 0.0)
        found = conf[idx] > 0
        points = np.full((NUM_KEYPOINTS, 3), np.nan)
        out_conf = np.zeros(NUM_KEYPOINTS)
        if found.sum() < self.min_found:
            return Keypoints3D(points, out_conf, person=False, name=keypoints.name)
        rays = camera.rays(keypoints.xy[idx])[:, :2]
        optical = place_on_rays(self.relative(rays, found), rays, found)
        if not np.all(np.isfinite(optical)):
            return Keypoints3D(points, out_conf, person=False, name=keypoints.name)
        # every evaluated keypoint is placed (a missing one from the rest of the body, as a
        # lifter does), with the confidence of what was seen and half the mean for the others
        points[idx] = optical @ camera.optical_rotation.T + camera.position
        out_conf[idx] = np.where(found, conf[idx], 0.5 * conf[idx][found].mean())
        return Keypoints3D(points, out_conf, person=True, name=keypoints.name)


__all__ = [
    "DEFAULT_WEIGHTS",
    "LIFTER_KEYPOINTS",
    "LifterFileError",
    "LifterWeights",
    "VideoLifter",
    "lifter_inputs",
    "load_lifter",
    "place_on_rays",
    "save_lifter",
]

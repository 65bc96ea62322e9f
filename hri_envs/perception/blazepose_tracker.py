"""BlazePose's landmark model run directly on the tracked region: the video mode's fast path.

In a stream, BlazePose finds the person once (its person detector, then its landmark model)
and from then on reads each frame only inside the region its previous landmarks give: the
landmark model alone. mediapipe's graph does that too, but around one inference (12-15 ms on
one core) it spends as long again on its own machinery. :class:`LandmarkTracker` runs the
same model file (``pose_landmark_full.tflite`` from the mediapipe wheel) with LiteRT
(``ai-edge-litert``, the ``pose`` extra) and does the region's steps itself, as the graph's
calculators do:

* the region: centred on the landmark model's hip-centre point (landmark 33), as large as
  twice its distance to the full-body point (34) times 1.25, turned so that 33 -> 34 points
  up; the image cut to it, 256 x 256, RGB in [0, 1], zero outside the image;
* the outputs: 39 landmarks (the 33 body ones and the alignment points) in the crop,
  refined by the model's heatmaps (the mean position over a 7 x 7 window of a landmark's
  heatmap where it is confident), visibility and presence as sigmoids of their logits, the
  pose flag (a probability: under ``min_tracking_confidence`` the person is lost), and the
  metric world landmarks turned back by the region's angle;
* everything mapped back to image pixels (OpenPose's convention: the top-left pixel's centre
  at 0).

:class:`~.blazepose.BlazePoseDetector` uses it between detections (``fast=True``): the first
frame of a stream and every frame after a loss go through mediapipe's own graph, whose
landmarks seed the region. The landmarks it gives are within about a pixel of the graph's
(``tests/test_blazepose.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The crop's side (pixels) and the region's scale around the alignment points.
INPUT_SIZE = 256
ROI_SCALE = 1.25
#: Heatmap refinement: the window's side (heatmap cells) and the confidence it needs.
REFINE_KERNEL = 7
REFINE_MIN_CONFIDENCE = 0.5
#: The landmark model's hip-centre and full-body alignment points.
CENTRE, FULL_BODY = 33, 34


class LiteRTMissing(ImportError):
    """ai-edge-litert (the ``pose`` extra) is not installed."""


def landmark_model_path() -> Path:
    """The full landmark model inside the mediapipe wheel."""
    import mediapipe

    return Path(mediapipe.__file__).resolve().parent / "modules" / "pose_landmark" / "pose_landmark_full.tflite"


@dataclass(frozen=True)
class Region:
    """A square image region: ``centre`` (2,) pixels, ``size`` pixels, ``angle`` radians."""

    centre: np.ndarray
    size: float
    angle: float

    @classmethod
    def from_alignment(cls, centre: np.ndarray, full_body: np.ndarray) -> Region:
        d = np.asarray(full_body, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
        angle = np.pi / 2 - np.arctan2(-d[1], d[0])
        angle = (angle + np.pi) % (2 * np.pi) - np.pi
        return cls(np.asarray(centre, dtype=np.float64), 2.0 * float(np.hypot(*d)) * ROI_SCALE, float(angle))

    @classmethod
    def around(cls, image_xy: np.ndarray) -> Region:
        """An upright region around 33 body landmarks (pixels): centred on the hips, as
        large as their farthest landmark from there allows (a seed; the model's own
        alignment points then give the region)."""
        centre = 0.5 * (image_xy[23] + image_xy[24])
        reach = float(np.max(np.linalg.norm(image_xy - centre, axis=1)))
        return cls.from_alignment(centre, centre + np.array([0.0, -0.8 * reach]))

    def affine(self) -> np.ndarray:
        """(2, 3): crop pixel -> image pixel."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        scale = self.size / INPUT_SIZE
        a = np.array([[c * scale, -s * scale, 0.0], [s * scale, c * scale, 0.0]])
        a[:, 2] = self.centre - a[:, :2] @ np.full(2, (INPUT_SIZE - 1) / 2.0)
        return a


@dataclass
class TrackedLandmarks:
    """One frame: ``image`` (39, 2) pixels, ``visibility`` (39,), ``world`` (39, 3) metres
    (BlazePose's axes: x right, y down, z away), the pose ``flag`` and the next ``region``."""

    image: np.ndarray
    visibility: np.ndarray
    world: np.ndarray
    flag: float
    region: Region


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def refine_with_heatmap(xy: np.ndarray, heatmap: np.ndarray) -> np.ndarray:
    """(39, 2) crop pixels moved to their heatmap's confident mean (see the module doc)."""
    cells = heatmap.shape[0]
    out = xy.copy()
    half = REFINE_KERNEL // 2
    for k in range(len(xy)):
        col, row = int(xy[k, 0] / INPUT_SIZE * cells), int(xy[k, 1] / INPUT_SIZE * cells)
        r0, r1, c0, c1 = max(row - half, 0), min(row + half + 1, cells), max(col - half, 0), min(col + half + 1, cells)
        if r0 >= r1 or c0 >= c1:
            continue
        w = _sigmoid(heatmap[r0:r1, c0:c1, k])
        if w.max() < REFINE_MIN_CONFIDENCE:
            continue
        rows, cols = np.mgrid[r0:r1, c0:c1]
        total = w.sum()
        out[k] = ((cols * w).sum() / total * INPUT_SIZE / cells, (rows * w).sum() / total * INPUT_SIZE / cells)
    return out


class LandmarkTracker:
    """BlazePose's full landmark model on a region of an image (see the module doc)."""

    def __init__(self, model: str | Path | None = None):
        try:
            from ai_edge_litert.interpreter import Interpreter
        except ImportError as exc:
            raise LiteRTMissing(
                'BlazePose\'s fast tracking needs ai-edge-litert: pip install -e ".[pose]" (the pose extra)'
            ) from exc
        import cv2

        self._cv2 = cv2
        self._interpreter = Interpreter(model_path=str(model or landmark_model_path()), num_threads=1)
        self._interpreter.allocate_tensors()
        self._input = self._interpreter.get_input_details()[0]["index"]
        by_shape = {tuple(o["shape"][1:]): o["index"] for o in self._interpreter.get_output_details()}
        self._landmarks, self._flag = by_shape[(195,)], by_shape[(1,)]
        self._world, self._heatmap = by_shape[(117,)], by_shape[(64, 64, 39)]

    def __call__(self, rgb: np.ndarray, region: Region) -> TrackedLandmarks:
        a = region.affine()
        crop = self._cv2.warpAffine(
            rgb,
            a,
            (INPUT_SIZE, INPUT_SIZE),
            flags=self._cv2.INTER_LINEAR | self._cv2.WARP_INVERSE_MAP,
            borderMode=self._cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        it = self._interpreter
        it.set_tensor(self._input, (crop.astype(np.float32) / 255.0)[None])
        it.invoke()
        raw = it.get_tensor(self._landmarks).reshape(39, 5)
        xy = refine_with_heatmap(raw[:, :2], it.get_tensor(self._heatmap)[0])
        image = (xy - 0.5) @ a[:, :2].T + a[:, 2]  # crop corners -> pixel centres
        c, s = np.cos(region.angle), np.sin(region.angle)
        world = it.get_tensor(self._world).reshape(39, 3).astype(np.float64)
        world[:, :2] = world[:, :2] @ np.array([[c, s], [-s, c]])
        return TrackedLandmarks(
            image,
            _sigmoid(raw[:, 3].astype(np.float64)),
            world,
            float(it.get_tensor(self._flag).reshape(-1)[0]),
            Region.from_alignment(image[CENTRE], image[FULL_BODY]),
        )


__all__ = [
    "LandmarkTracker",
    "LiteRTMissing",
    "Region",
    "TrackedLandmarks",
    "landmark_model_path",
    "refine_with_heatmap",
]

"""Draw BODY_25 keypoints on an image (numpy only, OpenPose's colours)."""

from __future__ import annotations

import numpy as np

from .keypoints import BODY25_COLOURS, BODY25_LIMBS, Keypoints2D


def _disk(img: np.ndarray, x: float, y: float, radius: float, colour) -> None:
    h, w = img.shape[:2]
    r = int(np.ceil(radius))
    x0, y0 = int(round(x)), int(round(y))
    ys, xs = np.mgrid[max(y0 - r, 0) : min(y0 + r + 1, h), max(x0 - r, 0) : min(x0 + r + 1, w)]
    mask = (xs - x) ** 2 + (ys - y) ** 2 <= radius**2
    img[ys[mask], xs[mask]] = colour


def draw_keypoints(
    rgb: np.ndarray,
    keypoints: Keypoints2D,
    threshold: float = 0.05,
    radius: float = 2.5,
    thickness: float = 1.5,
    truth_uv: np.ndarray | None = None,
) -> np.ndarray:
    """A copy of ``rgb`` (H, W, 3) uint8 with the limbs and keypoints above ``threshold``
    drawn as OpenPose renders them; low-confidence keypoints (< 0.3) as hollow grey rings.
    ``truth_uv`` (N, 2): optional reference pixels, drawn as small white crosses."""
    img = np.array(rgb, dtype=np.uint8, copy=True)
    xy, c = keypoints.xy, keypoints.confidence
    for a, b in BODY25_LIMBS:
        if c[a] > threshold and c[b] > threshold:
            n = int(np.ceil(np.hypot(*(xy[b] - xy[a])))) + 1
            for t in np.linspace(0.0, 1.0, n):
                p = xy[a] + t * (xy[b] - xy[a])
                _disk(img, p[0], p[1], thickness, BODY25_COLOURS[b])
    for k in np.nonzero(c > threshold)[0]:
        if c[k] < 0.3:
            _disk(img, xy[k, 0], xy[k, 1], radius + 1, (128, 128, 128))
            _disk(
                img,
                xy[k, 0],
                xy[k, 1],
                radius - 1,
                tuple(
                    int(v)
                    for v in rgb[
                        int(np.clip(round(xy[k, 1]), 0, img.shape[0] - 1)),
                        int(np.clip(round(xy[k, 0]), 0, img.shape[1] - 1)),
                    ]
                ),
            )
        else:
            _disk(img, xy[k, 0], xy[k, 1], radius, BODY25_COLOURS[k])
    if truth_uv is not None:
        for u, v in np.asarray(truth_uv).reshape(-1, 2):
            if np.isfinite(u) and np.isfinite(v):
                for du in range(-2, 3):
                    for x, y in ((u + du, v), (u, v + du)):
                        xi, yi = int(round(x)), int(round(y))
                        if 0 <= xi < img.shape[1] and 0 <= yi < img.shape[0]:
                            img[yi, xi] = 255
    return img

"""Small numpy helpers of the retargeting, tuned for many calls on tiny arrays.

The per-step inputs are one to ten frames, so the cost is the number of numpy calls, not
their size: these helpers avoid the Python overhead of ``np.clip`` / ``np.cross`` /
``np.linalg.norm`` while keeping their arithmetic, and vectors are stored component-major
((3, ..., n), the component axis first).  The scalars are 0-d arrays, which numpy's ufuncs
take without converting a Python float on every call.
"""

from __future__ import annotations

import numpy as np

ZERO, ONE, TWO, THREE = np.array(0.0), np.array(1.0), np.array(2.0), np.array(3.0)
PI, TWO_PI = np.array(np.pi), np.array(2.0 * np.pi)
#: A norm at or below TINY counts as zero (the vector has no direction).
TINY = np.array(1e-9)
#: A length at or below SMALL counts as missing (coincident joints, a collapsed line).
SMALL = np.array(1e-6)

EX, EY, EZ = np.eye(3)
DOWN = np.array([0.0, 0.0, -1.0])


def wrap(angle):
    """``angle`` wrapped to [-pi, pi)."""
    return (angle + PI) % TWO_PI - PI


def clip(x, lo, hi, out=None):
    """``np.clip`` without its Python overhead."""
    return np.minimum(np.maximum(x, lo), hi, out=out)


def ramp(x, width):
    """C1 ramp from 0 at x = 0 to 1 for x >= ``width``: 1 - (1 - x / width)^2."""
    t = clip(x / width, ZERO, ONE)
    return ONE - (ONE - t) ** 2


def norm0(v):
    """|v| over the leading (component) axis, as ``np.linalg.norm`` computes it."""
    return np.sqrt(np.add.reduce(v * v, axis=0))


def cross0(a, b, out):
    """``out`` = a x b over the leading (component) axis, with the arithmetic of ``np.cross``."""
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= a[1] * b[0]
    return out

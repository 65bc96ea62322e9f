"""Rotation maths of the motion-prediction literature, vectorised over leading axes (numpy).

Conventions (those of the Human3.6M motion-prediction protocol, which :mod:`.metrics` and
the benchmark follow):

* exp-map ``r`` (axis * angle) -> rotation matrix by Rodrigues with the literature's
  epsilon: ``theta = |r|``, ``k = r / (theta + eps32)``,
  ``R = I + sin(theta) [k]x + (1 - cos(theta)) [k]x^2``.
* rotation matrix -> Euler angles ``(E1, E2, E3)`` with ``E2 = -asin(R[0, 2])``,
  ``E1 = atan2(R[1, 2], R[2, 2])``, ``E3 = atan2(R[0, 1], R[0, 0])`` (the gimbal cases as
  the protocol states them). The inverse is ``R = Rx(-E1) Ry(-E2) Rz(-E3)``.

The torch twin, for predictors that need gradients or a GPU, is
:mod:`hri_envs.motion.rotations_torch`; both are tested against each other.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

#: float32 machine epsilon, the literature's Rodrigues epsilon.
EPS32 = float(np.finfo(np.float32).eps)


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrices ``[v]x``."""
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def expmap_to_rotmat(r: np.ndarray) -> np.ndarray:
    """Exp-maps (..., 3) -> rotation matrices (..., 3, 3), Rodrigues with the eps32 rule."""
    r = np.asarray(r, dtype=np.float64)
    theta = np.linalg.norm(r, axis=-1)[..., None, None]
    k = skew(r / (theta[..., 0] + EPS32))
    return np.eye(3) + np.sin(theta) * k + (1.0 - np.cos(theta)) * (k @ k)


def rotmat_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) as (w, x, y, z), w >= 0.

    Shepperd's method: use the largest of the four squared components, so it is
    accurate everywhere including rotations near pi.
    """
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    candidates = np.stack([tr, m00, m11, m22], axis=-1)
    choice = np.argmax(candidates, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))
    # Each branch computes the quaternion from the biggest component to avoid cancellation.
    s0 = np.sqrt(np.maximum(1.0 + tr, 1e-300)) * 2.0
    b0 = np.stack(
        [
            0.25 * s0,
            (R[..., 2, 1] - R[..., 1, 2]) / s0,
            (R[..., 0, 2] - R[..., 2, 0]) / s0,
            (R[..., 1, 0] - R[..., 0, 1]) / s0,
        ],
        -1,
    )
    s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2.0
    b1 = np.stack(
        [
            (R[..., 2, 1] - R[..., 1, 2]) / s1,
            0.25 * s1,
            (R[..., 0, 1] + R[..., 1, 0]) / s1,
            (R[..., 0, 2] + R[..., 2, 0]) / s1,
        ],
        -1,
    )
    s2 = np.sqrt(np.maximum(1.0 + m11 - m00 - m22, 1e-300)) * 2.0
    b2 = np.stack(
        [
            (R[..., 0, 2] - R[..., 2, 0]) / s2,
            (R[..., 0, 1] + R[..., 1, 0]) / s2,
            0.25 * s2,
            (R[..., 1, 2] + R[..., 2, 1]) / s2,
        ],
        -1,
    )
    s3 = np.sqrt(np.maximum(1.0 + m22 - m00 - m11, 1e-300)) * 2.0
    b3 = np.stack(
        [
            (R[..., 1, 0] - R[..., 0, 1]) / s3,
            (R[..., 0, 2] + R[..., 2, 0]) / s3,
            (R[..., 1, 2] + R[..., 2, 1]) / s3,
            0.25 * s3,
        ],
        -1,
    )
    for i, b in enumerate((b0, b1, b2, b3)):
        sel = choice == i
        q[sel] = b[sel]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def rotmat_to_expmap(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> exp-maps (..., 3) with angle in [0, pi]."""
    q = rotmat_to_quat(R)
    w, v = q[..., 0], q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, w)
    # angle / s -> 2 / w as s -> 0 (small rotations): avoids 0/0.
    factor = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0 / np.maximum(w, 1e-12))
    return v * factor[..., None]


def rotmat_to_euler(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> Euler angles (..., 3), the protocol's convention."""
    R = np.asarray(R, dtype=np.float64)
    r02 = R[..., 0, 2]
    e = np.empty(R.shape[:-2] + (3,))
    gimbal_neg = r02 == -1.0
    gimbal_pos = r02 == 1.0
    regular = ~(gimbal_neg | gimbal_pos)
    e2 = -np.arcsin(np.clip(r02, -1.0, 1.0))
    c = np.cos(e2)
    with np.errstate(divide="ignore", invalid="ignore"):
        e1 = np.arctan2(R[..., 1, 2] / c, R[..., 2, 2] / c)
        e3 = np.arctan2(R[..., 0, 1] / c, R[..., 0, 0] / c)
    d = np.arctan2(R[..., 0, 1], R[..., 0, 2])
    e[..., 0] = np.where(regular, e1, np.where(gimbal_neg, d, d))
    e[..., 1] = np.where(regular, e2, np.where(gimbal_neg, np.pi / 2, -np.pi / 2))
    e[..., 2] = np.where(regular, e3, 0.0)
    return e


def _axis_rotation(angle: np.ndarray, axis: int) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i], out[..., j, j] = c, c
    out[..., i, j], out[..., j, i] = -s, s
    return out


def euler_to_rotmat(e: np.ndarray) -> np.ndarray:
    """Euler angles (..., 3) in the protocol's convention -> rotation matrices (..., 3, 3)."""
    e = np.asarray(e, dtype=np.float64)
    return _axis_rotation(-e[..., 0], 0) @ _axis_rotation(-e[..., 1], 1) @ _axis_rotation(-e[..., 2], 2)


def expmap_to_euler(r: np.ndarray) -> np.ndarray:
    """Exp-maps (..., 3) -> protocol Euler angles (..., 3)."""
    return rotmat_to_euler(expmap_to_rotmat(r))


def axis_angle_rotmat(axis: ArrayLike, angle: ArrayLike) -> np.ndarray:
    """Rotation by ``angle`` (...,) about ``axis`` (..., 3; normalised here), broadcast.

    Exact Rodrigues on the unit axis (no eps32 dilution, unlike :func:`expmap_to_rotmat`,
    which follows the literature): what robot kinematics and generators want.
    """
    axis = np.asarray(axis, dtype=np.float64)
    K = skew(axis / np.linalg.norm(axis, axis=-1, keepdims=True))
    angle = np.asarray(angle, dtype=np.float64)[..., None, None]
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking direction ``a`` onto direction ``b``."""
    a = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    b = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # Opposite directions: half-turn about any axis orthogonal to a.
        ortho = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(ortho) < 1e-6:
            ortho = np.cross(a, [0.0, 1.0, 0.0])
        return axis_angle_rotmat(ortho, np.pi)
    return axis_angle_rotmat(axis, np.arctan2(s, c))

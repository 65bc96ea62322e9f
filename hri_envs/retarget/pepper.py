"""Pepper's 12 controlled joint targets from a person's pose or from limb directions.

The entry points of the package: :func:`retarget` (Human3.6M joints -> angles) and
:func:`retarget_from_directions` (target directions -> angles), which combine the
person's side (:mod:`.human`) with the arm solver (:mod:`.arm_solver`) and clamp the
result to Pepper's limits (non-finite angles become the middle of their range), plus
:func:`mirror_angles` and :func:`joint_limits`.
"""

from __future__ import annotations

import numpy as np

from ..robots import pepper_model as _pm
from ._ops import clip
from .arm_solver import fill_arm_angles
from .human import HumanVectors

# mirror_angles: CONTROLLED_JOINTS order is (HeadYaw, HeadPitch, 5 left arm, 5 right arm)
# with each arm (ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw)
_MIRROR_SIGN = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0, -1.0])
_MIRROR_PERM = np.array([0, 1, 7, 8, 9, 10, 11, 2, 3, 4, 5, 6])


def joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """Pepper's joint limits.

    Returns:
        (lower, upper) float64 (12,) arrays in CONTROLLED_JOINTS order.
    """
    lo, hi, _ = _pm.limits()
    return lo, hi


def mirror_angles(angles12: np.ndarray) -> np.ndarray:
    """Left-right mirror of a Pepper posture.

    Args:
        angles12: (..., 12) angles in CONTROLLED_JOINTS order.

    Returns:
        (..., 12) with the arms swapped and the yaw/roll joints (HeadYaw, ShoulderRoll,
        ElbowYaw, ElbowRoll, WristYaw) negated; pitches unchanged.
    """
    angles = np.asarray(angles12, dtype=np.float64)
    return angles[..., _MIRROR_PERM] * _MIRROR_SIGN


_LIMITS: list[np.ndarray] = []  # lower, upper, middle; filled on first use (reads the URDF)


def _finish(angles: np.ndarray) -> np.ndarray:
    if not _LIMITS:
        lo, hi = joint_limits()
        _LIMITS.extend([lo, hi, 0.5 * (lo + hi)])
    lo, hi, mid = _LIMITS
    angles = np.where(np.isfinite(angles), angles, mid)
    return clip(angles, lo, hi)


def retarget_from_directions(
    limb_dirs: np.ndarray, thumb_dirs: np.ndarray | None = None, head: np.ndarray | None = None
) -> np.ndarray:
    """Core solver: Pepper angles from target limb directions.

    Args:
        limb_dirs: (..., 4, 3) [L upper arm, L forearm, R upper arm, R forearm] unit
            vectors in Pepper's Torso frame (e.g. from :func:`.human_limb_directions`).
        thumb_dirs: optional (..., 2, 3) [L, R] wrist->thumb directions (zero = none);
            broadcast against ``limb_dirs``.
        head: optional (..., 2) (HeadYaw, HeadPitch) before clamping (default 0).

    Returns:
        (..., 12) angles in CONTROLLED_JOINTS order, within Pepper's limits.
    """
    limbs = np.asarray(limb_dirs, dtype=np.float64)
    shape = limbs.shape[:-2]
    thumbs = None
    if thumb_dirs is not None:
        thumbs = np.asarray(thumb_dirs, dtype=np.float64)
        if thumbs.shape[:-2] != shape:
            shape = np.broadcast_shapes(shape, thumbs.shape[:-2])
            thumbs = np.broadcast_to(thumbs, shape + (2, 3))
            limbs = np.broadcast_to(limbs, shape + (4, 3))
    out: np.ndarray = np.empty(shape + (12,))
    n = out.size // 12
    out[..., :2] = 0.0 if head is None else head
    out = out.reshape(n, 12)
    fill_arm_angles(
        out,
        limbs.reshape(n, 4, 3).transpose(2, 1, 0),
        None if thumbs is None else thumbs.reshape(n, 2, 3).transpose(2, 1, 0),
    )
    return _finish(out).reshape(shape + (12,))


def retarget(joints: np.ndarray, head_rotation: np.ndarray | None = None, mirror: bool = True) -> np.ndarray:
    """Pepper joint targets from Human3.6M joint positions.

    Args:
        joints: (..., 32, 3) joint positions in metres, suite frame.
        head_rotation: optional (..., 3, 3) global rotation of the head joint (14) in the
            suite frame (column 0 = face forward).
        mirror: the robot faces the person like a mirror image (see the package docstring).

    Returns:
        (..., 12) angles in CONTROLLED_JOINTS order, within Pepper's limits.
    """
    human = HumanVectors(joints, mirror)
    out = np.empty((human.n, 12))
    out[:, 0], out[:, 1] = human.head(head_rotation, mirror)
    fill_arm_angles(out, human.limb_directions(), human.thumbs())
    return _finish(out).reshape(human.lead_shape + (12,))

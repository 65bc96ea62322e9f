"""The person's side of the retargeting: torso frame, limb directions and head angles.

Input frames:

``joints`` (..., 32, 3) are Human3.6M joint positions in metres in the *suite frame*
(x = the person's forward, y = the person's left, z up).  Joints used (indices from
:mod:`hri_envs.motion.skeleton`): 0 pelvis, 1 right hip, 6 left hip, 13 thorax (neck
base), 14 head (neck/head base), 15 head top, 17/18/19 left shoulder/elbow/wrist, 20/21
left thumb base/tip, 25/26/27 right shoulder/elbow/wrist, 28/29 right thumb base/tip.
Non-finite coordinates are read as 0.

Human torso frame (the frame every direction is compared in):

* z = unit(thorax(13) - pelvis(0))           (spine up)
* y = unit(left hip(6) - right hip(1)), made orthogonal to z (Gram-Schmidt)
* x = y x z                                   (the chest's forward direction)

It plays the role of Pepper's Torso frame (x forward, y left, z up): a limb direction
d (suite frame) becomes ``R.T @ d`` with ``R = [x y z]``.  Degenerate inputs fall back to
the shoulder line for y and to the suite axes, so garbage never yields NaN.

Mirroring:

With ``mirror=True`` the robot-L entries are the person's RIGHT arm and thumb reflected
left-right (y -> -y in the human torso frame) and vice versa, and HeadYaw is negated;
``mirror=False`` keeps the sides.

Thumbs:

The wrist->thumb vector is the thumb tip (21/29), or the thumb base (20/28) where the tip
coincides with the wrist; it is left unnormalised, and zero means "no thumb".

Head:

With ``head_rotation`` (..., 3, 3) (global rotation of joint 14 in the suite frame, first
column = the face's forward direction), the forward direction F is expressed in the
human torso frame: HeadYaw = atan2(F_y, F_x), HeadPitch = atan2(-F_z, ``|F_xy|``) (positive
= look down, as on Pepper).  Without it, HeadYaw = 0 and HeadPitch = the forward tilt
of the neck-base->head-top line (13 -> 15) in the torso frame, atan2(n_x, n_z).

Layout:

All joint differences are taken in one subtraction and stored component-major,
(vector, xyz, frame), so that each later step is one small ufunc call over all frames.
"""

from __future__ import annotations

import numpy as np

from ..motion.skeleton import (
    HEAD,
    HEAD_TOP,
    L_ELBOW,
    L_HIP,
    L_SHOULDER,
    L_THUMB,
    L_THUMB_TIP,
    L_WRIST,
    NUM_JOINTS,
    PELVIS,
    R_ELBOW,
    R_HIP,
    R_SHOULDER,
    R_THUMB,
    R_THUMB_TIP,
    R_WRIST,
    THORAX,
)
from ._ops import EX, EY, EZ, SMALL, TINY, cross0, norm0

# Rows of HumanVectors.vectors (joint differences head - tail): the first _N_LOCAL are
# also expressed in the torso frame, the last three define it.
_LIMBS = slice(0, 4)  # robot-L upper arm, forearm, robot-R upper arm, forearm
_THUMB_TIPS = slice(4, 6)  # wrist -> thumb tip, robot-L, robot-R
_THUMB_BASES = slice(6, 8)  # wrist -> thumb base, robot-L, robot-R
_NECK, _SPINE, _HIPS, _SHOULDERS = 8, 9, 10, 11
_N_LOCAL = 9
#: The human joints retargeting reads (positions; plus the head joint's rotation when given): a
#: caller that only retargets may compute just these (``forward_kinematics(..., joints=...)``).
RETARGET_JOINTS = (
    PELVIS,
    L_HIP,
    R_HIP,
    THORAX,
    HEAD,
    HEAD_TOP,
    L_SHOULDER,
    L_ELBOW,
    L_WRIST,
    L_THUMB,
    L_THUMB_TIP,
    R_SHOULDER,
    R_ELBOW,
    R_WRIST,
    R_THUMB,
    R_THUMB_TIP,
)


def _vector_pairs(mirror: bool) -> tuple[np.ndarray, np.ndarray]:
    """(heads, tails) joint indices of the rows of HumanVectors.vectors."""
    left = [(L_SHOULDER, L_ELBOW), (L_ELBOW, L_WRIST)]
    right = [(R_SHOULDER, R_ELBOW), (R_ELBOW, R_WRIST)]
    tips = [(L_WRIST, L_THUMB_TIP), (R_WRIST, R_THUMB_TIP)]
    bases = [(L_WRIST, L_THUMB), (R_WRIST, R_THUMB)]
    if mirror:  # the robot's left arm follows the person's right one
        limbs, tips, bases = right + left, tips[::-1], bases[::-1]
    else:
        limbs = left + right
    pairs = limbs + tips + bases + [(THORAX, HEAD_TOP), (PELVIS, THORAX), (R_HIP, L_HIP), (R_SHOULDER, L_SHOULDER)]
    return np.array([head for _, head in pairs]), np.array([tail for tail, _ in pairs])


_PAIRS = {True: _vector_pairs(True), False: _vector_pairs(False)}


def _sanitize(joints) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f"joints must have shape (..., {NUM_JOINTS}, 3), got {joints.shape}")
    return np.where(np.isfinite(joints), joints, 0.0)


def torso_axes(vectors: np.ndarray) -> np.ndarray:
    """Torso frame axes (axis x/y/z, xyz, n) from the spine, hip and shoulder rows of
    ``vectors`` (see the module docstring).

    Args:
        vectors: (12, 3, n) the rows of :attr:`!HumanVectors.vectors`.

    Returns:
        (3, 3, n): row i is axis i in suite coordinates, i.e. ``R.T`` per frame.
    """
    spine = vectors[_SPINE]
    spine_norm = norm0(spine)
    z = spine / np.maximum(spine_norm, TINY)
    if not (spine_norm > TINY).all():
        z = np.where(spine_norm > TINY, z, EZ[:, None])
    # y candidates in order of preference: hips, shoulders, suite y (all made orthogonal
    # to z), then z x (suite -x made orthogonal to z)
    candidates = np.empty((3,) + spine.shape)
    candidates[:2] = vectors[_HIPS : _SHOULDERS + 1]
    candidates[2] = EY[:, None]
    candidates -= np.add.reduce(candidates * z, axis=1)[:, None] * z
    candidate_norm = np.sqrt(np.add.reduce(candidates * candidates, axis=1))
    ok = candidate_norm > SMALL
    if ok[0].all():  # the hips (the usual case): |y| > 1e-6 needs no fallback
        y = candidates[0] / np.maximum(candidate_norm[0], TINY)
    else:
        y = candidates[2]
        if not ok[2].all():
            minus_x = -EX[:, None]
            x_fallback = minus_x - np.add.reduce(minus_x * z, axis=0) * z
            y = np.where(ok[2], y, cross0(z, x_fallback, np.empty_like(z)))
        y = np.where(ok[0], candidates[0], np.where(ok[1], candidates[1], y))
        y_norm = norm0(y)
        y = np.where(y_norm > TINY, y / np.maximum(y_norm, TINY), EY[:, None])
    axes = np.empty((3,) + spine.shape)
    cross0(y, z, axes[0])
    axes[1] = y
    axes[2] = z
    return axes


class HumanVectors:
    """The person's vectors for n frames, component-major.

    Attributes:
        lead_shape: the leading shape of ``joints`` (all but the last two axes).
        n: the number of frames.
        vectors: (12, 3, n) joint differences in the suite frame (rows: limbs, thumb
            tips, thumb bases, neck, spine, hips, shoulders; robot sides when mirrored).
        axes: (3, 3, n) the torso frame, ``R.T`` per frame (see :func:`torso_axes`).
        local: (3, 9, n) the limb, thumb and neck rows in the torso frame (xyz, row,
            frame), reflected (y negated) when mirrored.
    """

    def __init__(self, joints: np.ndarray, mirror: bool):
        joints = _sanitize(joints)
        self.lead_shape = joints.shape[:-2]
        n = self.n = joints.size // (3 * NUM_JOINTS)
        by_joint = np.ascontiguousarray(joints.reshape(n, NUM_JOINTS, 3).transpose(1, 2, 0))  # (joint, xyz, frame)
        heads, tails = _PAIRS[bool(mirror)]
        self.vectors = vectors = by_joint[heads] - by_joint[tails]
        self.axes = axes = torso_axes(vectors)
        local = np.add.reduce(axes[:, None] * vectors[None, :_N_LOCAL], axis=2)  # R.T @ v
        if mirror:
            np.negative(local[1], out=local[1])  # y -> -y; neither |v| nor the neck's x, z change
        self.local = local

    def limb_directions(self) -> np.ndarray:
        """(3, 4, n) unit limb directions in the torso frame (zero stays zero)."""
        limbs = self.local[:, _LIMBS]
        return limbs / np.maximum(norm0(limbs), TINY)

    def thumbs(self) -> np.ndarray:
        """(3, 2, n) wrist->thumb vectors in the torso frame, not normalised (zero = none)."""
        tips = self.vectors[_THUMB_TIPS]
        has_tip = np.sqrt(np.add.reduce(tips * tips, axis=1)) > SMALL
        return np.where(has_tip, self.local[:, _THUMB_TIPS], self.local[:, _THUMB_BASES])

    def head(self, head_rotation: np.ndarray | None, mirror: bool) -> tuple[np.ndarray, np.ndarray]:
        """(HeadYaw, HeadPitch), each (n,), unclamped (see the module docstring)."""
        if head_rotation is None:
            neck = self.local[:, _NECK]
            yaw = np.zeros(self.n)
            pitch = np.where(norm0(neck) > TINY, np.arctan2(neck[0], neck[2]), 0.0)
        else:
            rot = np.asarray(head_rotation, dtype=np.float64)
            rot = np.where(np.isfinite(rot), rot, 0.0)
            if rot.shape[:-2] != self.lead_shape:
                rot = np.broadcast_to(rot, self.lead_shape + (3, 3))
            face = rot.reshape(self.n, 3, 3)[:, :, 0].T  # forward direction, (xyz, frame)
            forward = np.add.reduce(self.axes * face, axis=1)  # R.T @ forward
            forward_xy = np.hypot(forward[0], forward[1])
            yaw = np.arctan2(forward[1], forward[0])
            ok = forward_xy > TINY
            if not ok.all():
                yaw = np.where(ok, yaw, 0.0)
            pitch = np.arctan2(-forward[2], forward_xy)
        return (-yaw if mirror else yaw), pitch


def _frames_last_to_first(a: np.ndarray, lead_shape: tuple, tail: tuple) -> np.ndarray:
    """(..., n) component-major -> (*lead_shape, *tail) frame-major."""
    return np.ascontiguousarray(a.transpose(2, 1, 0)).reshape(lead_shape + tail)


def human_torso_frame(joints: np.ndarray) -> np.ndarray:
    """The human torso frame (see the module docstring).

    Args:
        joints: (..., 32, 3) Human3.6M joint positions, suite frame.

    Returns:
        (..., 3, 3) rotation whose columns are the torso axes x, y, z in suite-frame
        coordinates: z pelvis->thorax, y right hip->left hip orthogonalised, x = y cross z.
    """
    human = HumanVectors(joints, True)
    return _frames_last_to_first(human.axes, human.lead_shape, (3, 3))


def human_limb_directions(joints: np.ndarray, mirror: bool = True) -> np.ndarray:
    """The person's limb directions in the human torso frame.

    Laid out like :func:`hri_envs.robots.pepper_model.limb_directions`.

    Args:
        joints: (..., 32, 3) Human3.6M joint positions, suite frame.
        mirror: if True the robot-L entries are the person's RIGHT arm reflected (y
            negated), else the person's left arm.

    Returns:
        (..., 4, 3) unit vectors [robot-L upper arm, robot-L forearm, robot-R upper arm,
        robot-R forearm] (zero where a limb has no length).
    """
    human = HumanVectors(joints, mirror)
    return _frames_last_to_first(human.limb_directions(), human.lead_shape, (4, 3))


def head_angles(joints: np.ndarray, head_rotation: np.ndarray | None = None, mirror: bool = True) -> np.ndarray:
    """Pepper's head angles from the person's head (see the module docstring).

    Args:
        joints: (..., 32, 3) Human3.6M joint positions, suite frame.
        head_rotation: optional (..., 3, 3) global rotation of the head joint (14), suite
            frame (column 0 = face forward); broadcast over the leading axes of ``joints``.
        mirror: negate HeadYaw (the robot faces the person like a mirror image).

    Returns:
        (..., 2) (HeadYaw, HeadPitch), unclamped.
    """
    human = HumanVectors(joints, False)
    yaw, pitch = human.head(head_rotation, mirror)
    out = np.empty((human.n, 2))
    out[:, 0] = yaw
    out[:, 1] = pitch
    return out.reshape(human.lead_shape + (2,))

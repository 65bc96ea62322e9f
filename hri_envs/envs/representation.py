"""How the envs show a person to a policy, and how a policy's actions map onto Pepper.

Representations (the envs' ``representation=`` keyword), each a function of exp-map frames:

* ``"pepper"`` (D = 12): each frame retargeted onto Pepper (:func:`hri_envs.retarget.retarget`)
  and mapped like an action onto [-1, 1]; a policy reads the person in its own action units.
* ``"positions"`` (D = 96): the 32 joints' 3D positions relative to the pelvis, in the pelvis
  frame, metres (clipped to +-2.5).
* ``"expmap"`` (D = 99): the raw exp-map frame, root translation increments / 100 mm, every
  other column / pi, clipped to +-3.

Actions are absolute position targets in [-1, 1]^12, mapped linearly onto Pepper's joint limits
in ``CONTROLLED_JOINTS`` order (:func:`action_to_angles`, :func:`angles_to_action`).

Numpy only.
"""

from __future__ import annotations

import numpy as np

from ..motion import forward_kinematics, skeleton as sk
from ..retarget import RETARGET_JOINTS, retarget
from ..robots.pepper_model import limits as _pepper_limits

REPRESENTATIONS = ("pepper", "positions", "expmap")
#: Columns per frame of each representation.
DIMENSIONS = {"pepper": 12, "positions": 96, "expmap": 99}
POSITION_BOUND = 2.5
EXPMAP_TRANSLATION_SCALE = 100.0  # mm per frame -> ~[-1, 1]
EXPMAP_BOUND = 3.0
#: The bound of each representation's observation Box.
BOUNDS = {"pepper": 1.0, "positions": POSITION_BOUND, "expmap": EXPMAP_BOUND}

LOWER, UPPER, VELOCITY_LIMITS = (np.asarray(a, dtype=np.float64) for a in _pepper_limits())
_MID, _HALF = (UPPER + LOWER) / 2.0, (UPPER - LOWER) / 2.0


def action_to_angles(action: np.ndarray) -> np.ndarray:
    """[-1, 1]^12 actions -> joint angles (rad) on Pepper's limits (clipped), CONTROLLED_JOINTS order."""
    return _MID + _HALF * np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)


def angles_to_action(angles: np.ndarray) -> np.ndarray:
    """Joint angles (rad, ..., 12) -> actions in [-1, 1] (the inverse of :func:`action_to_angles`)."""
    return np.clip((np.asarray(angles, dtype=np.float64) - _MID) / _HALF, -1.0, 1.0)


def robot_features(angles: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """(..., 12) joint angles and velocities -> the (..., 24) ``robot`` observation: the angles
    mapped like actions, then the velocities over their limits, clipped to [-1, 1]."""
    return np.concatenate(
        [angles_to_action(angles), np.clip(np.asarray(velocities) / VELOCITY_LIMITS, -1, 1)], axis=-1
    ).astype(np.float32)


def encode(frames: np.ndarray, representation: str, mirror: bool = True) -> np.ndarray:
    """(T, 99) exp-map frames -> (T, D) float32 rows in ``representation``."""
    frames = np.asarray(frames, dtype=np.float64)
    if representation == "expmap":
        out = frames / np.pi
        out[:, :3] = frames[:, :3] / EXPMAP_TRANSLATION_SCALE
        return np.clip(out, -EXPMAP_BOUND, EXPMAP_BOUND).astype(np.float32)
    if representation not in REPRESENTATIONS:
        raise ValueError(f"representation={representation!r}: expected one of {REPRESENTATIONS}")
    if representation == "positions":
        pos = forward_kinematics(frames)
        return np.clip(pos.reshape(len(frames), 96), -POSITION_BOUND, POSITION_BOUND).astype(np.float32)
    pos, rots = forward_kinematics(frames, return_rotations=True, joints=RETARGET_JOINTS)
    return angles_to_action(retarget(pos, head_rotation=rots[:, sk.HEAD], mirror=mirror)).astype(np.float32)

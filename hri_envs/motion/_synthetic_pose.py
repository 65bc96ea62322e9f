"""The synthetic person's pose model: anatomical parameters -> Human3.6M exp-map frames.

Part of :mod:`hri_envs.motion.synthetic` (whose docstring states what the generator does):
the neutral standing pose (:data:`NEUTRAL`, :func:`neutral_pose`) and :func:`_frames`, which
turns the per-frame pose parameters the actions move into (T, 99) exp-map frames.
"""

from __future__ import annotations

import numpy as np

from .rotations import axis_angle_rotmat, expmap_to_rotmat, rotmat_to_expmap
from .skeleton import NUM_COLUMNS

# ----------------------------------------------------------------------------------------
# Neutral pose: the few hand-written constants (rounded from looking at real frames) that
# turn the all-zero pose (arms straight up) into a person standing with arms at the sides.

_CLAVICLE_Z = 1.9  # clavicles rotated about the forward axis: the arms come down (real ~1.9)
_NECK_X = -0.65  # the neck leans forward ...
_HEAD_X = 0.70  # ... and the head tips back over it, so the face looks ahead
_FOOT_PITCH = -0.25  # ankle-to-ball bone slopes down to the floor ...
_TOE_X = 0.30  # ... and the toes bend back up, flat on the floor

#: Neutral values of the pose parameters (radians). Per side, "l_"/"r_" prefixes.
NEUTRAL: dict[str, float] = {
    "trunk_flex": 0.0,
    "trunk_side": 0.0,
    "trunk_twist": 0.0,
    "neck_flex": 0.0,
    "head_turn": 0.0,
    "head_tilt": 0.0,
}
for _s in ("l_", "r_"):
    NEUTRAL.update(
        {
            _s + "shrug": 0.0,
            _s + "protract": 0.0,
            _s + "arm_flex": 0.05,
            _s + "arm_abd": 0.25,
            _s + "arm_twist": -0.4,
            _s + "elbow": 0.3,
            _s + "wrist_flex": 0.0,
            _s + "wrist_dev": 0.2,
            _s + "hip_flex": 0.02,
            _s + "hip_abd": 0.03,
            _s + "hip_rot": 0.08,
            _s + "knee": 0.04,
            _s + "ankle": 0.0,
            _s + "toe": 0.0,
        }
    )
del _s

_SIGN = {"l_": 1.0, "r_": -1.0}  # +1 for the subject's left (data +x), -1 for the right
_ARM_JOINTS = {"l_": (16, 17, 18, 19), "r_": (24, 25, 26, 27)}
_LEG_JOINTS = {"l_": (6, 7, 8, 9), "r_": (1, 2, 3, 4)}
_SPINE, _SPINE1, _NECK, _HEAD = 11, 12, 13, 14
# The upper arm's frame at neutral twist hanging straight down, columns = local axes in the
# thorax frame: bone (+y local) down, elbow flexing toward +z local = forward.
_ARM_REST = np.diag([-1.0, -1.0, 1.0])


def _swing_direction(flex: np.ndarray, abd: np.ndarray, sign: float) -> np.ndarray:
    """Rotation vectors (T, 3) swinging a hanging arm: ``flex`` forward, ``abd`` outward."""
    return np.stack([-flex, np.zeros_like(flex), sign * abd], axis=-1)


def _shoulder_rhythm(elevation: np.ndarray) -> np.ndarray:
    """Clavicle elevation accompanying an arm raised past ~75 degrees (0.45 rad per rad).

    As in people, the shoulder girdle takes part of a high arm raise, which also keeps
    the upper arm's rotation below the clavicle inside :data:`HUMAN_RANGES`. Smooth
    (softplus), and below 1e-3 rad for an arm within 0.3 rad of hanging.
    """
    return 0.45 * 0.15 * np.logaddexp(0.0, (elevation - 1.3) / 0.15)


def _hinge(flexion: np.ndarray) -> np.ndarray:
    """Knees and elbows only flex: a smooth floor (softplus, 0.035 rad at 0, exact above 0.3)."""
    return 0.05 * np.logaddexp(0.0, np.asarray(flexion) / 0.05)


def _frames(p: dict[str, np.ndarray]) -> np.ndarray:
    """Pose parameters (each (T,)) -> (T, 99) exp-map frames (float64)."""
    T = len(p["trunk_flex"])
    out = np.zeros((T, NUM_COLUMNS))

    def put(joint: int, x, y, z) -> None:
        out[:, 3 + 3 * joint] = x
        out[:, 4 + 3 * joint] = y
        out[:, 5 + 3 * joint] = z

    # Trunk, split evenly over the two spine joints. Data frame: -x is a forward bend,
    # -y a turn to the left, +z a bend to the left.
    for j in (_SPINE, _SPINE1):
        put(j, -0.5 * p["trunk_flex"], -0.5 * p["trunk_twist"], 0.5 * p["trunk_side"])
    put(_NECK, _NECK_X - 0.5 * p["neck_flex"], -0.5 * p["head_turn"], 0.5 * p["head_tilt"])
    put(_HEAD, _HEAD_X - 0.5 * p["neck_flex"], -0.5 * p["head_turn"], 0.5 * p["head_tilt"])

    for s, sign in _SIGN.items():
        # Legs: hip (flexion, rotation, abduction); hinge knee; the ankle keeps the foot's
        # pitch at _FOOT_PITCH + ankle whatever the hip and knee do.
        hip, knee, ankle, toe = _LEG_JOINTS[s]
        hf, kf = p[s + "hip_flex"], p[s + "knee"]
        put(hip, hf, -sign * p[s + "hip_rot"], -sign * p[s + "hip_abd"])
        put(knee, -_hinge(kf), 0.0, 0.0)
        put(ankle, _FOOT_PITCH - hf + _hinge(kf) + p[s + "ankle"], 0.0, 0.0)
        put(toe, _TOE_X + p[s + "toe"], 0.0, 0.0)

        # Arms: clavicle, then the upper arm's frame in the thorax, converted to a local
        # rotation below the clavicle (row convention: R_arm = M^T R_clav^T).
        clav, arm, elbow, hand = _ARM_JOINTS[s]
        elevation = np.hypot(p[s + "arm_flex"], p[s + "arm_abd"])
        shrug = p[s + "shrug"] + _shoulder_rhythm(elevation)
        r_clav = np.stack([np.zeros(T), sign * p[s + "protract"], sign * (_CLAVICLE_Z - shrug)], axis=-1)
        put(clav, *r_clav.T)
        swing = expmap_to_rotmat(_swing_direction(p[s + "arm_flex"], p[s + "arm_abd"], sign))
        m = swing @ _ARM_REST
        bone = m[:, :, 1]
        twist = axis_angle_rotmat(bone, -sign * p[s + "arm_twist"])
        m = twist @ m
        r_arm = rotmat_to_expmap(np.swapaxes(m, 1, 2) @ np.swapaxes(expmap_to_rotmat(r_clav), 1, 2))
        put(arm, *r_arm.T)
        put(elbow, -_hinge(p[s + "elbow"]), 0.0, 0.0)
        put(hand, -p[s + "wrist_flex"], 0.0, -sign * p[s + "wrist_dev"])
    return out


def neutral_pose() -> np.ndarray:
    """The generator's neutral standing pose as one (99,) float32 frame (arms at the sides)."""
    return _frames({k: np.array([v]) for k, v in NEUTRAL.items()})[0].astype(np.float32)

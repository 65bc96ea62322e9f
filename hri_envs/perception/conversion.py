"""BODY_25 3D keypoints -> the 99-column Human3.6M exp-map frame the forecasters read.

Targets. :func:`body25_to_h36m` turns the keypoints into Human3.6M joint positions: the
14 evaluated joints by the correspondence of :mod:`.keypoints`, with two corrections:

* Pelvis: MidHip, or the midpoint of the hips when MidHip is missing (OpenPose defines
  MidHip so).
* Thorax (13): OpenPose's Neck is the shoulder midpoint; Human3.6M's thorax is where both
  clavicles start, ``L`` = 0.151 m (the clavicle bone) from each shoulder joint. With both
  shoulders seen, ``w`` half their distance, the thorax is placed ``sqrt(L^2 - w^2)`` above
  the Neck, "above" being MidHip -> Neck made perpendicular to the shoulder line (the
  clavicles assumed in the body's frontal plane); with only the Neck,
  :data:`NECK_TO_THORAX_M` (0.051 m, the median gap over the training subjects) above it.

Rotations, down the kinematic tree (suite frame, column convention: ``Q_child = Q_parent
L_child`` with ``Q_parent @ OFFSETS_M[c]`` the bone to child ``c``; a local ``L`` is the
exp-map ``r`` of the data through ``L = expmap(-P r)``, ``P`` = ``DATA_TO_SUITE``):

* Root (0): y along RHip -> LHip, z along pelvis -> thorax made perpendicular, x = y x z.
* Spine (11, 12): the trunk is a rigid chain from the pelvis to the thorax; Spine1 keeps
  the standing bend of :data:`NEUTRAL_FRAME` and carries the trunk's twist about its axis,
  read from the shoulder line; Spine takes the minimal rotation that puts the thorax on
  the observed pelvis -> thorax direction.
* Clavicles (16, 24): minimal rotations (``rotation_between``) from the parent's frame
  onto thorax -> shoulder: the twist the keypoints cannot see stays neutral.
* Knees and elbows are hinges in the data (only their first exp-map component ever moves,
  a rotation about the limb's local y). So the upper limb's frame (hips 1/6, arms 17/25) is
  chosen with its y axis along ``upper x lower`` and the hinge turns by the bend angle: FK
  then reproduces both limb directions exactly and the hinge columns look like the
  training data's. A limb bent less than :data:`HINGE_BLEND_DEG` has no reliable bend plane
  (keypoint noise alone bends a straight arm by a few degrees), so its axis is blended
  towards a reference: the limb's previous rotation (or the neutral pose's) swung onto the
  new upper direction with the minimal rotation, so that the twist the keypoints cannot
  see stays where it was instead of following the noise; a bend under
  :data:`HYPEREXTENSION_DEG` against that reference axis is read as a slight
  hyperextension (negative hinge angle) rather than a half-turn of the upper limb.
* Joints no keypoint determines (neck, head, hands, feet, toes, thumbs) are held at
  :data:`NEUTRAL_FRAME`, a standing pose; a determinable joint whose keypoints are missing
  in a frame keeps its last value for up to ``max_hold`` frames, then returns to neutral;
  a knee or elbow whose foot or hand is not seen keeps its hinge angle while the upper limb
  (seen) takes its last rotation swung onto the new direction (twist kept).

Root columns (0-5) hold the frame-to-frame increments the data format uses (translation in
mm in the previous root frame, data axes; rotation increment as an exp-map), from the
estimated pelvis pose; the first frame after :meth:`ExpmapConverter.reset` holds zeros.

Accuracy (tested): FK of the result reproduces every observed bone direction to 1e-6 rad
(the 0.1 mm pelvis -> Spine offset aside, which bends the pelvis -> thorax line by < 1e-3 rad)
except on knees and elbows bent less than :data:`HINGE_BLEND_DEG`, whose lower bone is off
by less than the bend angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import skeleton as sk
from ..motion.rotations import axis_angle_rotmat, expmap_to_rotmat, rotation_between, rotmat_to_expmap
from .keypoints import BODY25_TO_H36M, L_SHOULDER, MID_HIP, NECK, NUM_KEYPOINTS, R_SHOULDER, Keypoints3D

_P = sk.DATA_TO_SUITE
_UNIT_OFFSETS = sk.OFFSETS_M / np.maximum(sk.BONE_LENGTHS_M[:, None], 1e-12)
CLAVICLE_M = float(sk.BONE_LENGTHS_M[sk.L_SHOULDER])
NECK_TO_THORAX_M = 0.051
HINGE_BLEND_DEG = 20.0
HYPEREXTENSION_DEG = 20.0

#: A standing pose (data convention exp-maps, joints 1..31): the per-component medians over
#: every 5th frame of the standing actions (waiting, directions, discussion, greeting,
#: phoning) of training subjects 1, 6, 7, 8, 9, rounded to 0.01 rad.
_NEUTRAL_JOINTS = np.array(
    [
        [0.16, -0.09, -0.10],
        [-0.29, 0.0, 0.0],
        [-0.10, 0.17, -0.19],
        [0.32, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.16, -0.05, -0.06],
        [-0.27, 0.0, 0.0],
        [-0.01, -0.14, 0.06],
        [0.22, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.21, -0.01, -0.07],
        [-0.25, 0.0, 0.02],
        [-0.75, 0.01, -0.14],
        [1.15, -0.06, 0.03],
        [0.0, 0.0, 0.0],
        [-0.05, -0.07, 1.89],
        [-0.40, -0.23, 0.58],
        [-1.32, 0.0, 0.0],
        [0.15, -0.04, -0.37],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [-0.04, 0.09, -1.92],
        [-0.47, -0.07, -0.55],
        [-1.52, 0.0, 0.0],
        [0.01, -0.05, 0.35],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
    ]
)
NEUTRAL_FRAME = np.zeros(99)
NEUTRAL_FRAME[6:] = _NEUTRAL_JOINTS.reshape(-1)

#: (upper joint, lower joint, the three Human3.6M joints of the limb) of the four hinged limbs.
HINGED_LIMBS = (
    (sk.R_HIP, sk.R_KNEE, (sk.R_HIP, sk.R_KNEE, sk.R_ANKLE)),
    (sk.L_HIP, sk.L_KNEE, (sk.L_HIP, sk.L_KNEE, sk.L_ANKLE)),
    (sk.L_SHOULDER, sk.L_ELBOW, (sk.L_SHOULDER, sk.L_ELBOW, sk.L_WRIST)),
    (sk.R_SHOULDER, sk.R_ELBOW, (sk.R_SHOULDER, sk.R_ELBOW, sk.R_WRIST)),
)
CLAVICLES = ((16, sk.L_SHOULDER), (24, sk.R_SHOULDER))
SPINE, SPINE1 = 11, 12
#: Joints whose local rotation the keypoints can determine.
DETERMINABLE = (0, SPINE, SPINE1, 16, 24) + tuple(j for u, l, _ in HINGED_LIMBS for j in (u, l))


def local_from_expmap(r: np.ndarray) -> np.ndarray:
    """Data-convention exp-maps (..., 3) -> suite-frame local rotations L (..., 3, 3)."""
    return expmap_to_rotmat(-(np.asarray(r, dtype=np.float64) @ _P.T))


def expmap_from_local(L: np.ndarray) -> np.ndarray:
    """Suite-frame local rotations (..., 3, 3) -> data-convention exp-maps (..., 3)."""
    return -(rotmat_to_expmap(L) @ _P)


def root_rotation_data(Q0: np.ndarray) -> np.ndarray:
    """Suite column-convention root rotation -> the data row convention ``G_0`` that
    :func:`~hri_envs.motion.forward_kinematics` takes as ``root_rotation``."""
    return _P.T @ Q0.T @ _P


_Y_AXIS, _Z_AXIS = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
_NEUTRAL_LOCAL = local_from_expmap(NEUTRAL_FRAME[3:].reshape(32, 3))
_NEUTRAL_LOCAL[0] = np.eye(3)


def _cross(a, b) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else None


BODY25_TO_H36M_INV = {joint: kp for kp, joint in BODY25_TO_H36M.items()}


def body25_to_h36m(
    points: np.ndarray, confidence: np.ndarray | None = None, min_confidence: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """BODY_25 3D keypoints (25, 3) -> Human3.6M joint targets (32, 3) (NaN where unknown)
    and the (32,) mask of joints set (see the module doc for the pelvis and thorax)."""
    pts = np.asarray(points, dtype=np.float64).reshape(NUM_KEYPOINTS, 3)
    ok = np.all(np.isfinite(pts), axis=1)
    if confidence is not None:
        ok &= np.asarray(confidence).reshape(NUM_KEYPOINTS) > min_confidence
    X = np.full((sk.NUM_JOINTS, 3), np.nan)
    for kp, joint in BODY25_TO_H36M.items():
        if ok[kp]:
            X[joint] = pts[kp]
    if not ok[MID_HIP] and ok[BODY25_TO_H36M_INV[sk.R_HIP]] and ok[BODY25_TO_H36M_INV[sk.L_HIP]]:
        X[sk.PELVIS] = 0.5 * (X[sk.R_HIP] + X[sk.L_HIP])
    X[sk.THORAX] = thorax_from_neck(
        pts[NECK] if ok[NECK] else None,
        pts[L_SHOULDER] if ok[L_SHOULDER] else None,
        pts[R_SHOULDER] if ok[R_SHOULDER] else None,
        X[sk.PELVIS] if np.all(np.isfinite(X[sk.PELVIS])) else None,
    )
    return X, np.all(np.isfinite(X), axis=1)


def thorax_from_neck(neck, l_shoulder=None, r_shoulder=None, pelvis=None) -> np.ndarray:
    """Human3.6M thorax (3,) from OpenPose's Neck (NaN without a Neck); see the module doc."""
    if neck is None:
        return np.full(3, np.nan)
    neck = np.asarray(neck, dtype=np.float64)
    if pelvis is None:
        return neck.copy()
    up = neck - np.asarray(pelvis, dtype=np.float64)
    if l_shoulder is not None and r_shoulder is not None:
        across = np.asarray(l_shoulder, dtype=np.float64) - np.asarray(r_shoulder, dtype=np.float64)
        half = 0.5 * float(np.linalg.norm(across))
        a = _unit(across)
        if a is not None:
            up = up - np.dot(up, a) * a
        lift = np.sqrt(max(CLAVICLE_M**2 - half**2, 0.0))
    else:
        lift = NECK_TO_THORAX_M
    u = _unit(up)
    return neck.copy() if u is None else neck + lift * u


def _swing(Q_parent: np.ndarray, L_ref: np.ndarray, rest: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Global rotation of a bone: its reference local ``L_ref`` under ``Q_parent``, swung by
    the minimal rotation that puts its rest direction onto ``u`` (the twist of ``L_ref`` kept)."""
    Q_ref = Q_parent @ L_ref
    return rotation_between(Q_ref @ rest, u) @ Q_ref


def _hinge(
    Q_parent: np.ndarray, rest: np.ndarray, u: np.ndarray, f: np.ndarray, L_ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Locals (L_upper, L_lower) of a hinged limb with unit upper/lower directions ``u``,
    ``f`` (world) under a parent of global rotation ``Q_parent``; ``rest`` = +-z; the
    reference twist (for a nearly straight limb) is that of ``L_ref`` swung onto ``u``."""
    sign = 1.0 if rest[2] > 0 else -1.0
    h_neutral = _swing(Q_parent, L_ref, rest, u)[:, 1]
    c = _cross(u, f)
    s = float(np.linalg.norm(c))
    h = h_neutral
    if s > 1e-9:
        hc = c / s
        bend = np.arctan2(s, float(np.dot(u, f)))
        if np.dot(hc, h_neutral) < 0.0 and bend < np.radians(HYPEREXTENSION_DEG):
            hc = -hc  # a slight hyperextension (or noise): negative hinge angle, neutral twist side
        w = min(s / np.sin(np.radians(HINGE_BLEND_DEG)), 1.0)
        blend = w * hc + (1.0 - w) * h_neutral
        blend = blend - np.dot(blend, u) * u
        n = np.linalg.norm(blend)
        if n > 1e-6:
            h = blend / n
    z = sign * u
    Q_upper = np.column_stack([_cross(h, z), h, z])
    theta = float(np.arctan2(np.dot(c, h), np.dot(u, f)))
    return Q_parent.T @ Q_upper, axis_angle_rotmat(_Y_AXIS, theta)


def solve_rotations(X: np.ndarray, observed: np.ndarray, fallback: np.ndarray):
    """Local rotations of the skeleton from Human3.6M joint targets (see the module doc).

    Args:
        X: (32, 3) joint targets.
        observed: (32,) bool mask of the targets that are set.
        fallback: (32, 3, 3) what the joints the targets do not determine keep.

    Returns:
        ``(L, solved, root_position)``: the local rotations (32, 3, 3) (entry 0: the root's
        global rotation), the (32,) bool mask of the joints solved from ``X``, and the
        pelvis position (None when it is not observed).
    """
    L = np.array(fallback, dtype=np.float64, copy=True)
    solved = np.zeros(sk.NUM_JOINTS, dtype=bool)
    o = observed

    def d(a, b):  # unit direction a -> b, or None
        return _unit(X[b] - X[a]) if (o[a] and o[b]) else None

    pelvis = X[sk.PELVIS] if o[sk.PELVIS] else None
    left = d(sk.R_HIP, sk.L_HIP)
    if left is None:
        left = d(sk.R_SHOULDER, sk.L_SHOULDER)
    up = d(sk.PELVIS, sk.THORAX)
    if left is not None and up is not None:
        z = _unit(up - np.dot(up, left) * left)
        if z is not None:
            L[0] = np.column_stack([_cross(left, z), left, z])
            solved[0] = True
    Q0 = L[0]
    # Trunk: Spine1 keeps its standing bend and takes the twist; Spine aims the chain.
    bend = _NEUTRAL_LOCAL[SPINE1]
    if up is not None:
        chord = sk.OFFSETS_M[SPINE1] + bend @ sk.OFFSETS_M[sk.THORAX]
        L[SPINE] = rotation_between(chord, Q0.T @ up)
        solved[SPINE] = True
    Q11 = Q0 @ L[SPINE]
    across = d(sk.R_SHOULDER, sk.L_SHOULDER)
    if across is not None:
        s = (Q11 @ bend).T @ across
        if np.hypot(s[0], s[1]) > 1e-6:
            L[SPINE1] = bend @ axis_angle_rotmat(_Z_AXIS, np.arctan2(-s[0], s[1]))
            solved[SPINE1] = True
    Q12 = Q11 @ L[SPINE1]
    Q = {SPINE1: Q12, sk.PELVIS: Q0}
    for clav, shoulder in CLAVICLES:
        v = d(sk.THORAX, shoulder)
        if v is not None:
            L[clav] = rotation_between(_UNIT_OFFSETS[shoulder], Q12.T @ v)
            solved[clav] = True
        Q[clav] = Q12 @ L[clav]
    for upper, lower, (a, b, c) in HINGED_LIMBS:
        Q_parent = Q[sk.PARENTS[upper]]
        u, f = d(a, b), d(b, c)
        rest = _UNIT_OFFSETS[lower]
        if u is not None and f is not None:
            L[upper], L[lower] = _hinge(Q_parent, rest, u, f, L[upper])
            solved[upper] = solved[lower] = True
        elif u is not None:  # the hand or foot is not seen: swing the last pose onto u, keep its twist
            L[upper] = Q_parent.T @ _swing(Q_parent, L[upper], rest, u)
            solved[upper] = True
    return L, solved, pelvis


@dataclass
class ConversionResult:
    frame: np.ndarray  # (99,) exp-map frame, data format
    targets: np.ndarray  # (32, 3) Human3.6M joint targets from the keypoints (NaN: unknown)
    observed: np.ndarray  # (32,) bool: joints with a target
    solved: np.ndarray  # (32,) bool: local rotations determined by this frame's keypoints
    root_rotation: np.ndarray  # (3, 3) estimated pelvis frame (suite, column convention)
    root_position: np.ndarray  # (3,) estimated pelvis position (world)


class ExpmapConverter:
    """Stateful BODY_25 3D -> exp-map converter for a stream (one person).

    ``max_hold``: frames a determinable joint keeps its last value when its keypoints go
    missing, before it returns to :data:`NEUTRAL_FRAME` (default 25 = 1 s at 25 fps: an arm
    raised out of the image is better guessed where it was last seen).
    """

    def __init__(self, max_hold: int = 25, min_confidence: float = 0.0):
        self.max_hold = int(max_hold)
        self.min_confidence = float(min_confidence)
        self.reset()

    def reset(self) -> None:
        self._held = _NEUTRAL_LOCAL.copy()
        self._held_r = NEUTRAL_FRAME[3:].reshape(32, 3).copy()  # the same, as exp-maps (exact)
        self._age = np.full(sk.NUM_JOINTS, 10**9)
        self._root_R = np.eye(3)
        self._root_p = np.zeros(3)
        self._have_root = False

    def __call__(self, keypoints: Keypoints3D) -> ConversionResult:
        X, observed = body25_to_h36m(keypoints.points, keypoints.confidence, self.min_confidence)
        return self.convert_targets(X, observed)

    def convert_targets(self, X: np.ndarray, observed: np.ndarray) -> ConversionResult:
        """The same from Human3.6M joint targets (32, 3) with their mask (32,)."""
        fresh = self._age < self.max_hold  # this frame is the (age + 1)-th without the joint
        fallback = np.where(fresh[:, None, None], self._held, _NEUTRAL_LOCAL)
        if self._have_root:
            fallback[0] = self._root_R
        L, solved, pelvis = solve_rotations(X, observed, fallback)
        r = np.where(fresh[:, None], self._held_r, NEUTRAL_FRAME[3:].reshape(32, 3))
        r[solved] = expmap_from_local(L[solved])
        self._held = np.where(solved[:, None, None], L, self._held)
        self._held_r = np.where(solved[:, None], r, self._held_r)
        self._age = np.where(solved, 0, self._age + 1)
        frame = np.zeros(99)
        frame[6:] = r[1:].reshape(-1)
        frame[[3 + 3 * j + k for j in sk.END_SITES for k in range(3)]] = 0.0
        R_new = L[0]
        p_new = self._root_p if pelvis is None else pelvis
        if self._have_root:
            G_prev, G_new = root_rotation_data(self._root_R), root_rotation_data(R_new)
            frame[0:3] = G_prev @ (_P.T @ (p_new - self._root_p)) * 1000.0
            frame[3:6] = rotmat_to_expmap(G_new @ G_prev.T)
        if solved[0] and pelvis is not None:
            self._have_root = True
        if self._have_root:
            self._root_R, self._root_p = R_new, np.array(p_new, dtype=np.float64)
        return ConversionResult(frame, X, observed, solved, R_new.copy(), np.array(p_new, dtype=np.float64))

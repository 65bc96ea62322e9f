"""Pepper kinematic model from the shipped URDF (numpy only, no pybullet).

The URDF ``hri_envs/assets/pepper.urdf`` is parsed once (``xml.etree``, cached) and
gives joint limits and a vectorised forward kinematics of the head and both arms in
the NAOqi **Torso frame** (URDF link ``torso``: x forward, y left, z up, 0.82 m above
the floor at the zero posture).  All functions broadcast over leading dimensions:
``angles12`` has shape (..., 12) in :data:`CONTROLLED_JOINTS` order.

Keypoints (link-frame origins, i.e. points on the joint axes, as in NAOqi):

========== ===================== =============================================
key        URDF link              meaning
========== ===================== =============================================
LShoulder  LShoulder              ShoulderPitch = ShoulderRoll point
LElbow     LElbow                 ElbowYaw = ElbowRoll point
LWrist     l_wrist                WristYaw point
LHand      l_gripper              hand actuator frame (0.025 m past the wrist)
LThumb     LThumb1_link           thumb base (used to retarget WristYaw)
Neck       Neck                   HeadYaw = HeadPitch point
HeadTop    HeadTouchMiddle_frame  top of the head
========== ===================== =============================================
(and the same with R).

Head cameras (:data:`CAMERAS`, :func:`camera_intrinsics`): the frame link of each camera
in the URDF, its field of view and depth ranges, and the pinhole intrinsics of an image of
any size. The simulator (:mod:`.pepper_sim`) renders with them and the real robot's camera
path (:mod:`.naoqi_camera`, :mod:`hri_envs.perception.camera`) models its images with them,
so both share one table without the real-robot path importing pybullet.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..motion.rotations import axis_angle_rotmat
from .base import CONTROLLED_JOINTS

URDF_PATH = Path(__file__).resolve().parents[1] / "assets" / "pepper.urdf"

#: StandInit posture (qibullet / NAOqi, robot read-back values) in CONTROLLED_JOINTS order.
STAND_INIT = np.array([
    -0.0077, -0.2117,                           # HeadYaw, HeadPitch
    1.58, 0.1166, -1.218, -0.5185, -0.0307,     # LShoulderPitch..LWristYaw
    1.58, -0.115, 1.2257, 0.5185, 0.0276,       # RShoulderPitch..RWristYaw
])
#: StandInit leg angles (HipRoll, HipPitch, KneePitch).
STAND_INIT_LEGS = np.array([-0.0046, -0.0261, 0.0])
LEG_JOINTS: tuple[str, ...] = ("HipRoll", "HipPitch", "KneePitch")

KEYPOINT_LINKS = {
    "LShoulder": "LShoulder", "LElbow": "LElbow", "LWrist": "l_wrist", "LHand": "l_gripper",
    "LThumb": "LThumb1_link",
    "RShoulder": "RShoulder", "RElbow": "RElbow", "RWrist": "r_wrist", "RHand": "r_gripper",
    "RThumb": "RThumb1_link",
    "Neck": "Neck", "HeadTop": "HeadTouchMiddle_frame",
}


#: Head cameras: frame link, field of view (deg), z-buffer near/far planes (m), and the
#: real sensor's valid depth range (m) for masking.  The camera frame is the robot
#: convention one (x = optical axis, y left, z up); images are rendered looking along +x
#: with +z up.
CAMERAS = {
    "CameraTop": dict(link="CameraTop_frame", hfov_deg=56.3, vfov_deg=43.7, near=0.1, far=8.0,
                      valid_range=(0.1, 8.0)),
    "CameraBottom": dict(link="CameraBottom_frame", hfov_deg=56.3, vfov_deg=43.7, near=0.1, far=8.0,
                         valid_range=(0.1, 8.0)),
    "CameraDepth": dict(link="CameraDepth_frame", hfov_deg=58.0, vfov_deg=45.0, near=0.1, far=8.0,
                        valid_range=(0.4, 8.0)),
}


def camera_intrinsics(camera: str = "CameraTop", width: int = 320,
                      height: int = 240) -> tuple[float, float, float, float]:
    """Pinhole intrinsics of a ``width`` x ``height`` image of a head camera.

    Pixel centres are at integer coordinates (OpenCV convention: pixel (0, 0) is centred
    at u = v = 0), so the principal point is ((W-1)/2, (H-1)/2).  A point (x, y, z) in the
    optical frame (z forward, x right, y down) projects to u = fx x / z + cx,
    v = fy y / z + cy.

    Args:
        camera: a key of :data:`CAMERAS`.
        width: image width in pixels.
        height: image height in pixels.

    Returns:
        ``(fx, fy, cx, cy)`` in pixels.
    """
    c = CAMERAS[camera]
    fx = 0.5 * width / math.tan(math.radians(c["hfov_deg"]) / 2.0)
    fy = 0.5 * height / math.tan(math.radians(c["vfov_deg"]) / 2.0)
    return fx, fy, 0.5 * (width - 1), 0.5 * (height - 1)


@dataclass(frozen=True)
class JointSpec:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray      # origin translation in the parent frame
    rot: np.ndarray      # origin rotation (3, 3) from rpy
    axis: np.ndarray     # unit axis in the child frame
    lower: float
    upper: float
    velocity: float
    effort: float


def rpy_matrix(rpy) -> np.ndarray:
    """URDF rpy -> rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def axis_angle_matrix(axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation about a fixed unit ``axis`` by angles ``q`` (...,) -> (..., 3, 3)."""
    return axis_angle_rotmat(axis, q)


class PepperModel:
    """Parsed URDF: joint table and tree FK."""

    def __init__(self, path: str | Path = URDF_PATH):
        self.path = Path(path)
        root = ET.parse(self.path).getroot()
        self.joints: dict[str, JointSpec] = {}
        self.parent_joint: dict[str, JointSpec] = {}  # child link -> joint
        for j in root.findall("joint"):
            origin = j.find("origin")
            xyz = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()])
            rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
            ax = j.find("axis")
            axis = np.array([float(v) for v in ax.get("xyz").split()]) if ax is not None else np.array([1.0, 0, 0])
            axis = axis / np.linalg.norm(axis)
            lim = j.find("limit")
            spec = JointSpec(
                name=j.get("name"), type=j.get("type"),
                parent=j.find("parent").get("link"), child=j.find("child").get("link"),
                xyz=xyz, rot=rpy_matrix(rpy), axis=axis,
                lower=float(lim.get("lower", "nan")) if lim is not None else float("nan"),
                upper=float(lim.get("upper", "nan")) if lim is not None else float("nan"),
                velocity=float(lim.get("velocity", "nan")) if lim is not None else float("nan"),
                effort=float(lim.get("effort", "nan")) if lim is not None else float("nan"),
            )
            self.joints[spec.name] = spec
            self.parent_joint[spec.child] = spec
        self.links = {l.get("name") for l in root.findall("link")}

    # ------------------------------------------------------------------ tree helpers
    def chain(self, base: str, tip: str) -> list[JointSpec]:
        """Joints from ``base`` (an ancestor) down to ``tip``."""
        out = []
        link = tip
        while link != base:
            if link not in self.parent_joint:
                raise KeyError(f"{base!r} is not an ancestor of {tip!r}")
            j = self.parent_joint[link]
            out.append(j)
            link = j.parent
        return out[::-1]

    def limits(self, names=CONTROLLED_JOINTS):
        """(lower, upper, velocity, effort) float64 arrays for ``names``."""
        js = [self.joints[n] for n in names]
        return (np.array([j.lower for j in js]), np.array([j.upper for j in js]),
                np.array([j.velocity for j in js]), np.array([j.effort for j in js]))

    def fk(self, angles: dict, links, base: str = "torso"):
        """Poses of ``links`` relative to ``base``.

        Generic recursive tree walk (per call, per joint); the compiled FK behind
        :func:`link_poses` and friends is tested against it.
        ``angles``: joint name -> array (...,) (missing movable joints are 0).
        Returns dict link -> (R (..., 3, 3), p (..., 3)).
        """
        shape = np.broadcast_shapes(*[np.shape(a) for a in angles.values()]) if angles else ()
        cache: dict[str, tuple[np.ndarray, np.ndarray]] = {
            base: (np.broadcast_to(np.eye(3), shape + (3, 3)), np.zeros(shape + (3,)))}

        def pose(link):
            if link in cache:
                return cache[link]
            j = self.parent_joint[link]
            Rp, pp = pose(j.parent)
            p = pp + np.einsum("...ij,j->...i", Rp, j.xyz)
            R = Rp @ j.rot
            if j.type in ("revolute", "continuous", "prismatic"):
                q = angles.get(j.name)
                if q is not None:
                    if j.type == "prismatic":
                        p = p + np.einsum("...ij,j->...i", R, j.axis) * np.asarray(q)[..., None]
                    else:
                        R = R @ axis_angle_matrix(j.axis, q)
            cache[link] = (R, p)
            return cache[link]

        for l in links:
            self.chain(base, l)  # validates ancestry
            pose(l)
        return {l: cache[l] for l in links}


class _FKProgram:
    """Forward kinematics of a fixed set of links, compiled once from the joint table.

    The joints of the chains ``base -> link`` are grouped by depth (level ``k`` = the
    joints whose child link is ``k`` joints below ``base``), every level is evaluated
    for all its joints at once, and the joint rotations of all levels are computed in
    one go (a fixed joint, or a movable one without an angle, is a rotation by 0 about a
    zero axis, i.e. the identity).  Same formulas as :meth:`PepperModel.fk` (the slow,
    generic reference), equal to it up to rounding; no per-call dict or tree walk.
    """

    def __init__(self, model: "PepperModel", links, base: str = "torso", names=CONTROLLED_JOINTS,
                 rotations: bool = True):
        index = {n: i for i, n in enumerate(names)}
        self.links, self.base = tuple(links), base
        by_level: list[list[JointSpec]] = []
        seen: set[str] = set()
        for l in self.links:
            for d, j in enumerate(model.chain(base, l)):  # validates ancestry
                if j.child in seen:
                    continue
                if j.type == "prismatic" and j.name in index:
                    raise NotImplementedError("prismatic joints are not compiled")
                seen.add(j.child)
                while len(by_level) <= d:
                    by_level.append([])
                by_level[d].append(j)
        # order each level by the slot of the parent (keeps the parent gathers simple)
        slot = {base: (-1, 0)}
        joints: list[JointSpec] = []
        self.levels = []
        for d, level in enumerate(by_level):
            level = sorted(level, key=lambda j: slot[j.parent][1])
            for k, j in enumerate(level):
                slot[j.child] = (d, k)
            parents = np.array([slot[j.parent][1] for j in level])
            n_prev = len(by_level[d - 1]) if d else 1
            if d == 0:
                gather = None
            elif len(parents) == n_prev and np.array_equal(parents, np.arange(n_prev)):
                gather = Ellipsis  # the whole previous level, in order
            elif np.array_equal(parents, np.arange(parents[0], parents[0] + len(parents))):
                gather = slice(int(parents[0]), int(parents[0]) + len(parents))
            else:
                gather = parents
            start = len(joints)
            joints.extend(level)
            xyz = np.array([j.xyz for j in level])  # (n, 3)
            self.levels.append((slice(start, len(joints)), gather, xyz,
                                None if not xyz.any() else xyz[:, :, None]))  # (n, 3, 1); None: at the parent
        wanted = {slot[l][0] for l in self.links if l != base} if rotations else set()
        self.need_rot = [(d + 1 < len(self.levels)) or (d in wanted) for d in range(len(self.levels))]
        self.slot = {l: slot[l] for l in self.links}
        movable = [j.type in ("revolute", "continuous") and j.name in index for j in joints]
        self.qidx = np.array([index[j.name] if m else 0 for j, m in zip(joints, movable)], dtype=np.intp)
        self.fixed = np.array([not m for m in movable])
        if not self.fixed.any():
            self.fixed = None
        K = np.zeros((len(joints), 3, 3))
        for i, (j, m) in enumerate(zip(joints, movable)):
            if m:
                k = j.axis
                K[i] = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]]
        self.K, self.KK = K, K @ K
        rot = np.array([j.rot for j in joints]).reshape(len(joints), 3, 3)
        self.rot = None if np.array_equal(rot, np.broadcast_to(np.eye(3), rot.shape)) else rot
        self.eye = np.eye(3)

    def run(self, a: np.ndarray):
        """Level arrays for angles ``a`` (..., len(names)): lists of R (..., n, 3, 3)
        (None where not needed) and p (..., n, 3), one entry per level."""
        shape = a.shape[:-1]
        q = a[..., self.qidx]
        if self.fixed is not None:
            q[..., self.fixed] = 0.0
        s = np.sin(q)[..., None, None]
        c = np.cos(q)[..., None, None]
        L = self.eye + s * self.K + (1.0 - c) * self.KK  # axis_angle_matrix of every joint
        if self.rot is not None:
            L = self.rot @ L
        Rs, ps = [], []
        R = p = None
        for (sl, gather, xyz, xyz_col), need in zip(self.levels, self.need_rot):
            if gather is None:  # children of the base (identity pose)
                p = np.broadcast_to(xyz, shape + xyz.shape)
                R = L[..., sl, :, :] if need else None
            else:
                Rp, pp = (R, p) if gather is Ellipsis else (R[..., gather, :, :], p[..., gather, :])
                p = pp if xyz_col is None else pp + (Rp @ xyz_col)[..., 0]
                R = Rp @ L[..., sl, :, :] if need else None
            Rs.append(R)
            ps.append(p)
        return Rs, ps

    def poses(self, a: np.ndarray) -> dict:
        """{link: (R (..., 3, 3), p (..., 3))} like :meth:`PepperModel.fk`."""
        Rs, ps = self.run(a)
        shape = a.shape[:-1]
        out = {}
        for l in self.links:
            d, k = self.slot[l]
            if d < 0:
                out[l] = (np.broadcast_to(np.eye(3), shape + (3, 3)), np.zeros(shape + (3,)))
            else:
                out[l] = (Rs[d][..., k, :, :] if Rs[d] is not None else None, np.array(ps[d][..., k, :]))
        return out


@functools.lru_cache(maxsize=4)
def load_model(path: str | None = None) -> PepperModel:
    """Parse the URDF once (cached)."""
    return PepperModel(URDF_PATH if path is None else path)


def limits() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, vmax) float64 (12,) arrays for CONTROLLED_JOINTS."""
    lo, hi, v, _ = load_model().limits(CONTROLLED_JOINTS)
    return lo.copy(), hi.copy(), v.copy()


def efforts() -> np.ndarray:
    return load_model().limits(CONTROLLED_JOINTS)[3].copy()


def _angles12(angles12) -> np.ndarray:
    a = np.asarray(angles12, dtype=np.float64)
    if a.shape[-1:] != (len(CONTROLLED_JOINTS),):
        raise ValueError(f"angles12 must have a last dimension of 12, got {a.shape}")
    return a


def _angle_dict(angles12) -> dict:
    a = _angles12(angles12)
    return {n: a[..., i] for i, n in enumerate(CONTROLLED_JOINTS)}


@functools.lru_cache(maxsize=64)
def _program(links: tuple, rotations: bool = True) -> _FKProgram:
    return _FKProgram(load_model(), links, base="torso", rotations=rotations)


def link_poses(angles12, links) -> dict:
    """Torso-frame poses {link: (R (...,3,3), p (...,3))} for the given URDF links."""
    links = tuple(links)
    a = _angles12(angles12)
    try:
        prog = _program(links)
    except NotImplementedError:  # not compilable: generic tree walk
        return load_model().fk(_angle_dict(a), list(links), base="torso")
    return prog.poses(a)


def arm_keypoints(angles12) -> dict:
    """Torso-frame positions (..., 3) of the keypoints in :data:`KEYPOINT_LINKS`:
    L/R Shoulder, Elbow, Wrist, Hand, Thumb, plus Neck and HeadTop."""
    prog = _program(tuple(KEYPOINT_LINKS.values()), rotations=False)
    _, ps = prog.run(_angles12(angles12))
    out = {}
    for k, l in KEYPOINT_LINKS.items():
        d, i = prog.slot[l]
        out[k] = np.array(ps[d][..., i, :])
    return out


_LIMB_LINKS = ("LShoulder", "RShoulder", "LElbow", "RElbow", "l_wrist", "r_wrist")


@functools.lru_cache(maxsize=1)
def _limb_program():
    """FK program of the shoulders, elbows and wrists with, per level used, the slots of
    (L, R) as a slice (or index array)."""
    prog = _program(_LIMB_LINKS, rotations=False)
    out = []
    for l, r in zip(_LIMB_LINKS[0::2], _LIMB_LINKS[1::2]):
        (dl, kl), (dr, kr) = prog.slot[l], prog.slot[r]
        assert dl == dr, "L/R chains of different depth"
        out.append((dl, slice(kl, kl + 2) if kr == kl + 1 else np.array([kl, kr])))
    return prog, out


def limb_directions(angles12) -> np.ndarray:
    """Unit vectors (..., 4, 3) in the Torso frame: [L upper arm (shoulder->elbow),
    L forearm (elbow->wrist), R upper arm, R forearm]."""
    a = _angles12(angles12)
    prog, ((ds, ks), (de, ke), (dw, kw)) = _limb_program()
    _, ps = prog.run(a)
    sh, el, wr = ps[ds][..., ks, :], ps[de][..., ke, :], ps[dw][..., kw, :]  # (..., 2 (L, R), 3)
    v = np.empty(a.shape[:-1] + (2, 2, 3))
    np.subtract(el, sh, out=v[..., 0, :])
    np.subtract(wr, el, out=v[..., 1, :])
    n = np.sqrt(np.add.reduce(v * v, axis=-1, keepdims=True))
    return (v / np.maximum(n, 1e-12)).reshape(a.shape[:-1] + (4, 3))


def head_rotation(angles12) -> np.ndarray:
    """Rotation (..., 3, 3) of the ``Head`` link in the Torso frame (column 0 = face forward)."""
    return link_poses(angles12, ["Head"])["Head"][0]


def head_direction(angles12) -> np.ndarray:
    """Unit face-forward direction (..., 3) of the head in the Torso frame."""
    return head_rotation(angles12)[..., :, 0]


def torso_in_floor(leg_angles=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Pose (R, p) of the Torso frame in the floor frame ``base_footprint`` for leg
    angles (HipRoll, HipPitch, KneePitch) (..., 3)."""
    la = np.asarray(leg_angles, dtype=np.float64)
    ang = {n: la[..., i] for i, n in enumerate(LEG_JOINTS)}
    return load_model().fk(ang, ["torso"], base="base_footprint")["torso"]


@dataclass(frozen=True)
class ArmGeometry:
    """Constants of one arm used by the analytic retargeting."""
    side: int                  # +1 left, -1 right
    shoulder: np.ndarray       # shoulder point in Torso
    upper_arm: np.ndarray      # shoulder -> elbow vector in the LBicep frame (zero roll)
    elbow_rot: np.ndarray      # ElbowYaw origin rotation (the -9 deg pitch)
    forearm: np.ndarray        # elbow -> wrist vector in the LForeArm frame
    thumb: np.ndarray          # wrist -> thumb base in the l_wrist frame
    hand: np.ndarray           # wrist -> hand actuator frame
    lower: np.ndarray          # (5,) SP, SR, EY, ER, WY
    upper: np.ndarray


@functools.lru_cache(maxsize=2)
def arm_geometry(side: str) -> ArmGeometry:
    """Arm constants read from the URDF; ``side`` is "L" or "R"."""
    m = load_model()
    s = side.upper()
    names = [f"{s}ShoulderPitch", f"{s}ShoulderRoll", f"{s}ElbowYaw", f"{s}ElbowRoll", f"{s}WristYaw"]
    lo, hi, _, _ = m.limits(names)
    return ArmGeometry(
        side=1 if s == "L" else -1,
        shoulder=m.joints[f"{s}ShoulderPitch"].xyz.copy(),
        upper_arm=m.joints[f"{s}ElbowYaw"].xyz.copy(),
        elbow_rot=m.joints[f"{s}ElbowYaw"].rot.copy(),
        forearm=m.joints[f"{s}WristYaw"].xyz.copy(),
        thumb=m.joints[f"{s}Thumb1_fixedjoint"].xyz.copy(),
        hand=m.joints[f"{s}Hand"].xyz.copy(),
        lower=lo, upper=hi,
    )

"""Pepper kinematic model from the shipped URDF (numpy only, no pybullet).

The URDF ``hri_envs/assets/pepper.urdf`` is parsed once (``xml.etree``, cached) and
gives joint limits and a vectorised forward kinematics of the head and both arms in
the NAOqi **Torso frame** (URDF link ``torso``: x forward, y left, z up, 0.82 m above
the floor at the zero posture).  All functions broadcast over leading dimensions:
``angles12`` has shape (..., 12) in :data:`CONTROLLED_JOINTS` order.

Keypoints (:data:`KEYPOINT_LINKS`: key -> URDF link; link-frame origins, i.e. points on
the joint axes, as in NAOqi), and the same with R:

    LShoulder (``LShoulder``): the ShoulderPitch = ShoulderRoll point.
    LElbow (``LElbow``): the ElbowYaw = ElbowRoll point.
    LWrist (``l_wrist``): the WristYaw point.
    LHand (``l_gripper``): the hand actuator frame (0.025 m past the wrist).
    LThumb (``LThumb1_link``): the thumb base (used to retarget WristYaw).
    Neck (``Neck``): the HeadYaw = HeadPitch point.
    HeadTop (``HeadTouchMiddle_frame``): the top of the head.

Head cameras (:data:`CAMERAS`, :func:`camera_intrinsics`): the frame link of each camera
in the URDF, its field of view and depth ranges, and the pinhole intrinsics of an image of
any size. The simulator (:mod:`.pepper_sim`) renders with them and the real robot's camera
path (:mod:`.naoqi_camera`, :mod:`hri_envs.perception.camera`) models its images with them,
so both share one table without the real-robot path importing pybullet.

The URDF parser and the compiled forward kinematics behind these functions are in
:mod:`.pepper_urdf` (re-exported here: :class:`PepperModel`, :class:`JointSpec`,
:func:`rpy_matrix`, :func:`axis_angle_matrix`, :data:`URDF_PATH`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TypedDict

import numpy as np

from .base import CONTROLLED_JOINTS
from .pepper_urdf import URDF_PATH, JointSpec, PepperModel, _FKProgram, axis_angle_matrix, rpy_matrix

__all__ = [
    "URDF_PATH",
    "STAND_INIT",
    "STAND_INIT_LEGS",
    "LEG_JOINTS",
    "KEYPOINT_LINKS",
    "CAMERAS",
    "CameraSpec",
    "camera_intrinsics",
    "JointSpec",
    "PepperModel",
    "rpy_matrix",
    "axis_angle_matrix",
    "load_model",
    "limits",
    "efforts",
    "link_poses",
    "arm_keypoints",
    "limb_directions",
    "head_rotation",
    "head_direction",
    "torso_in_floor",
    "ArmGeometry",
    "arm_geometry",
]

#: StandInit posture (qibullet / NAOqi, robot read-back values) in CONTROLLED_JOINTS order.
STAND_INIT = np.array(
    [
        -0.0077,
        -0.2117,  # HeadYaw, HeadPitch
        1.58,
        0.1166,
        -1.218,
        -0.5185,
        -0.0307,  # LShoulderPitch..LWristYaw
        1.58,
        -0.115,
        1.2257,
        0.5185,
        0.0276,  # RShoulderPitch..RWristYaw
    ]
)
#: StandInit leg angles (HipRoll, HipPitch, KneePitch).
STAND_INIT_LEGS = np.array([-0.0046, -0.0261, 0.0])
LEG_JOINTS: tuple[str, ...] = ("HipRoll", "HipPitch", "KneePitch")

KEYPOINT_LINKS = {
    "LShoulder": "LShoulder",
    "LElbow": "LElbow",
    "LWrist": "l_wrist",
    "LHand": "l_gripper",
    "LThumb": "LThumb1_link",
    "RShoulder": "RShoulder",
    "RElbow": "RElbow",
    "RWrist": "r_wrist",
    "RHand": "r_gripper",
    "RThumb": "RThumb1_link",
    "Neck": "Neck",
    "HeadTop": "HeadTouchMiddle_frame",
}


class CameraSpec(TypedDict):
    """One entry of :data:`CAMERAS` (a plain dict at run time).

    Attributes:
        link: the URDF link of the camera frame.
        hfov_deg: horizontal field of view in degrees.
        vfov_deg: vertical field of view in degrees.
        near: z-buffer near plane (m).
        far: z-buffer far plane (m).
        valid_range: the real sensor's valid depth range (m), for masking.
    """

    link: str
    hfov_deg: float
    vfov_deg: float
    near: float
    far: float
    valid_range: tuple[float, float]


#: Head cameras: frame link, field of view (deg), z-buffer near/far planes (m), and the
#: real sensor's valid depth range (m) for masking.  The camera frame is the robot
#: convention one (x = optical axis, y left, z up); images are rendered looking along +x
#: with +z up.
CAMERAS: dict[str, CameraSpec] = {
    "CameraTop": CameraSpec(
        link="CameraTop_frame", hfov_deg=56.3, vfov_deg=43.7, near=0.1, far=8.0, valid_range=(0.1, 8.0)
    ),
    "CameraBottom": CameraSpec(
        link="CameraBottom_frame", hfov_deg=56.3, vfov_deg=43.7, near=0.1, far=8.0, valid_range=(0.1, 8.0)
    ),
    "CameraDepth": CameraSpec(
        link="CameraDepth_frame", hfov_deg=58.0, vfov_deg=45.0, near=0.1, far=8.0, valid_range=(0.4, 8.0)
    ),
}


def camera_intrinsics(
    camera: str = "CameraTop", width: int = 320, height: int = 240
) -> tuple[float, float, float, float]:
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

    side: int  # +1 left, -1 right
    shoulder: np.ndarray  # shoulder point in Torso
    upper_arm: np.ndarray  # shoulder -> elbow vector in the LBicep frame (zero roll)
    elbow_rot: np.ndarray  # ElbowYaw origin rotation (the -9 deg pitch)
    forearm: np.ndarray  # elbow -> wrist vector in the LForeArm frame
    thumb: np.ndarray  # wrist -> thumb base in the l_wrist frame
    hand: np.ndarray  # wrist -> hand actuator frame
    lower: np.ndarray  # (5,) SP, SR, EY, ER, WY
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
        lower=lo,
        upper=hi,
    )

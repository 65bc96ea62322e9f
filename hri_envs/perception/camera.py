"""Pinhole model of Pepper's head cameras: intrinsics, extrinsics, projection, back-projection.

Frames. ``rotation`` is the camera frame in the world in the robot convention of
:meth:`hri_envs.robots.pepper_sim.PyBulletPepper.camera_pose` (column 0 = optical axis,
1 = left, 2 = up). Pixel maths use the optical frame (x right, y down, z forward):
``optical = rotation @ OPTICAL_AXES``. A world point ``P`` has optical coordinates
``(x, y, z) = optical.T @ (P - position)`` and projects to ``u = fx x / z + cx``,
``v = fy y / z + cy`` (pixel centres at integer coordinates, the convention of
:func:`hri_envs.robots.pepper_model.camera_intrinsics`); depth is planar,
``z``, as the simulated depth image and a depth sensor report it.

The envs' perception camera (:meth:`~hri_envs.perception.PinholeCamera.from_pepper`) is a head camera at a
*fixed* head pose (:data:`PERCEPTION_HEAD`), computed from the URDF without pybullet:
the policy commands HeadYaw/HeadPitch for mimicry, and a camera that followed them would
lose the person's feet whenever the head mirrored a person looking straight ahead (at
HeadPitch 0 every frame of the generated motion has an ankle below the image at 2 m).
Framing (:data:`PERCEPTION_DISTANCE`, :data:`PERCEPTION_HEAD`), chosen by measurement
over every frame of 100-frame segments of subject 11's 14 actions (``docs/results/perception.md``):
a detector of the whole body (BlazePose) needs the whole body in view, head and feet
included. At 2.0 m no head pitch keeps it in CameraDepth's 45 deg vertical view (the
person spans 240 px of a 240-px image); at 3.25 m and HeadPitch 0.10 rad (5.7 deg down,
inside the real head's -0.71 .. 0.45 rad) all 32 joints of every frame stay 12 px (5 %)
inside a 320 x 240 image, the person about 138 px tall (tested in
``tests/test_perception_framing.py``). CameraTop (44 deg vertical) keeps fewer frames
whole up to 3.25 m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

#: Columns: the optical frame's x (right), y (down), z (forward) in the robot camera frame.
OPTICAL_AXES = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: The envs' perception camera and its fixed (HeadYaw, HeadPitch) in radians.
PERCEPTION_CAMERA = "CameraDepth"
PERCEPTION_HEAD = (0.0, 0.10)
#: Where the person stands in front of the robot when the robot perceives them through its
#: camera (m, base to the person's pelvis): the envs' camera mode and the demonstrations.
PERCEPTION_DISTANCE = 3.25
DEFAULT_SIZE = (320, 240)


def _range(values) -> tuple[float, float]:
    """A camera table's ``valid_range`` as the (low, high) tuple a :class:`PinholeCamera` holds."""
    return cast("tuple[float, float]", tuple(values))


def _yaw(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class PinholeCamera:
    """A calibrated camera (see the module docstring for the frames).

    Attributes:
        fx: focal length along the image columns (pixels).
        fy: focal length along the image rows (pixels).
        cx: principal point column (pixels; pixel centres at integer coordinates).
        cy: principal point row (pixels).
        width: image width in pixels.
        height: image height in pixels.
        position: (3,) world position of the camera frame.
        rotation: (3, 3) world rotation of the camera frame (robot convention).
        name: the Pepper camera (a key of ``pepper_model.CAMERAS``), or empty.
        near: near plane of the renders (m).
        far: far plane of the renders (m); the background's depth.
        valid_range: depth values outside this range (m) are invalid (sensor range).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    position: np.ndarray
    rotation: np.ndarray
    name: str = ""
    near: float = 0.1
    far: float = 8.0
    valid_range: tuple[float, float] = (0.1, 8.0)

    def __post_init__(self):
        object.__setattr__(self, "position", np.asarray(self.position, dtype=np.float64).reshape(3))
        object.__setattr__(self, "rotation", np.asarray(self.rotation, dtype=np.float64).reshape(3, 3))

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_pepper(
        cls,
        camera: str = PERCEPTION_CAMERA,
        width: int = DEFAULT_SIZE[0],
        height: int = DEFAULT_SIZE[1],
        head_yaw: float = PERCEPTION_HEAD[0],
        head_pitch: float = PERCEPTION_HEAD[1],
        base_position=(0.0, 0.0, 0.0),
        base_yaw: float = 0.0,
    ) -> PinholeCamera:
        """Pepper's ``camera`` (a key of ``pepper_model.CAMERAS``) at the given head angles, the
        legs at zero and the base at ``base_position``/``base_yaw`` (the scene's robot
        stands at the origin facing +x), from the URDF's kinematics (no pybullet)."""
        from ..robots import pepper_model as pm

        spec = pm.CAMERAS[camera]
        angles = np.zeros(12)
        angles[0], angles[1] = head_yaw, head_pitch
        R_cam, p_cam = pm.link_poses(angles, [spec["link"]])[spec["link"]]
        R_torso, p_torso = pm.torso_in_floor((0.0, 0.0, 0.0))
        R_base = _yaw(base_yaw)
        position = np.asarray(base_position, dtype=np.float64) + R_base @ (p_torso + R_torso @ p_cam)
        rotation = R_base @ R_torso @ R_cam
        return cls._at(camera, width, height, position, rotation, pm.camera_intrinsics(camera, width, height))

    @classmethod
    def from_robot(
        cls, robot, camera: str = PERCEPTION_CAMERA, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]
    ) -> PinholeCamera:
        """The camera where a :class:`~hri_envs.robots.pepper_sim.PyBulletPepper`'s head is now."""
        position, rotation = robot.camera_pose(camera)
        return cls._at(camera, width, height, position, rotation, robot.camera_intrinsics(camera, width, height))

    @classmethod
    def _at(cls, camera: str, width: int, height: int, position, rotation, intrinsics) -> PinholeCamera:
        """One of Pepper's head cameras (its clipping planes and valid depth range from the
        camera table) at a pose, with the given (fx, fy, cx, cy)."""
        from ..robots.pepper_model import CAMERAS

        spec = CAMERAS[camera]
        fx, fy, cx, cy = intrinsics
        return cls(
            fx,
            fy,
            cx,
            cy,
            int(width),
            int(height),
            position,
            rotation,
            name=camera,
            near=spec["near"],
            far=spec["far"],
            valid_range=_range(spec["valid_range"]),
        )

    # ----------------------------------------------------------------- geometry
    @property
    def optical_rotation(self) -> np.ndarray:
        """World rotation of the optical frame (columns x right, y down, z forward)."""
        return self.rotation @ OPTICAL_AXES

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_optical(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> optical-frame coordinates (..., 3)."""
        return (np.asarray(points, dtype=np.float64) - self.position) @ self.optical_rotation

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (..., 3) -> pixels ``uv`` (..., 2) and planar depth ``z`` (...,).
        Points at or behind the camera plane get NaN pixels."""
        o = self.to_optical(points)
        z = o[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            zs = np.where(z > 1e-9, z, np.nan)
            uv = np.stack([self.fx * o[..., 0] / zs + self.cx, self.fy * o[..., 1] / zs + self.cy], axis=-1)
        return uv, z

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) -> optical-frame ray directions (..., 3) with z = 1."""
        uv = np.asarray(uv, dtype=np.float64)
        return np.stack(
            [(uv[..., 0] - self.cx) / self.fx, (uv[..., 1] - self.cy) / self.fy, np.ones(uv.shape[:-1])], axis=-1
        )

    def back_project(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) and planar depths (...,) -> world points (..., 3)."""
        o = self.rays(uv) * np.asarray(depth, dtype=np.float64)[..., None]
        return o @ self.optical_rotation.T + self.position

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(...,) bool: pixel inside the image (centres 0..W-1, 0..H-1), ``margin`` px in."""
        uv = np.asarray(uv, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            return (
                (uv[..., 0] >= margin)
                & (uv[..., 0] <= self.width - 1 - margin)
                & (uv[..., 1] >= margin)
                & (uv[..., 1] <= self.height - 1 - margin)
            )

    def view_matrix(self) -> list:
        """The OpenGL view matrix (column-major 16-list) that pybullet renders this camera with."""
        eye, fwd, up = self.position, self.rotation[:, 0], self.rotation[:, 2]
        s = np.cross(fwd, up)
        s = s / np.linalg.norm(s)
        u = np.cross(s, fwd)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -fwd
        m[:3, 3] = -m[:3, :3] @ eye
        return m.T.reshape(-1).tolist()


def _sub_projection(full: list, camera: PinholeCamera, roi: tuple[int, int, int, int]) -> list:
    """The projection of the full image cropped to ``roi`` = (column, row, width, height):
    the same pixel grid (the sub-frustum's pixel centres are the full image's)."""
    c0, r0, w, h = roi
    W, H = camera.width, camera.height
    m = list(full)
    bx, by = w / W, h / H
    xc = (c0 + 0.5 * w) / W * 2.0 - 1.0
    yc = 1.0 - (r0 + 0.5 * h) / H * 2.0
    m[0], m[8] = m[0] / bx, (m[8] + xc) / bx
    m[5], m[9] = m[5] / by, (m[9] + yc) / by
    return m


def render_rgbd(
    client: int, camera: PinholeCamera, segmentation: bool = False, roi: tuple[int, int, int, int] | None = None
):
    """Render ``camera`` (a Pepper camera by name, at any pose) in a pybullet client.

    The images are the ones
    :meth:`~hri_envs.robots.pepper_sim.PyBulletPepper.camera_image` gives at that pose
    (TinyRenderer, half-pixel corrected projection).

    Args:
        client: the pybullet client id.
        camera: the camera to render (its ``name`` picks the field of view).
        segmentation: also return the segmentation mask.
        roi: (column, row, width, height): render only that window (its pixels are the
            full render's; rendering costs about in proportion to the pixels) and leave the
            rest of the image black, at the far plane and -1.

    Returns:
        ``(rgb, depth)``: uint8 (H, W, 3) and float32 (H, W) metric planar depth
        (background = ``camera.far``); ``(rgb, depth, seg)`` with the int32 (H, W)
        segmentation mask when ``segmentation=True``.
    """
    import pybullet as p

    from ..robots.pepper_sim import PyBulletPepper

    n, f = camera.near, camera.far
    W, H = camera.width, camera.height
    proj = PyBulletPepper.projection_matrix(camera.name, W, H, n, f, tiny_renderer_fix=True)
    if roi is not None:
        c0, r0, w, h = (int(v) for v in roi)
        c0, r0 = max(c0, 0), max(r0, 0)
        w, h = min(w, W - c0), min(h, H - r0)
        if (c0, r0, w, h) == (0, 0, W, H):
            roi = None
        else:
            rgb, depth = np.zeros((H, W, 3), np.uint8), np.full((H, W), f, np.float32)
            seg = np.full((H, W), -1, np.int32)
            if w <= 0 or h <= 0:
                return (rgb, depth, seg) if segmentation else (rgb, depth)
            proj = _sub_projection(proj, camera, (c0, r0, w, h))
    else:
        c0, r0, w, h = 0, 0, W, H
    flags = 0 if segmentation else p.ER_NO_SEGMENTATION_MASK
    out = p.getCameraImage(
        w,
        h,
        camera.view_matrix(),
        proj,
        renderer=p.ER_TINY_RENDERER,
        flags=flags,
        shadow=0,
        lightDirection=[1.0, 0.5, 2.0],
        physicsClientId=client,
    )
    zbuf = np.asarray(out[3], dtype=np.float32).reshape(h, w)
    d = (f * n / (f - (f - n) * zbuf)).astype(np.float32)
    c = np.asarray(out[2], dtype=np.uint8).reshape(h, w, 4)[..., :3]
    sg = np.asarray(out[4], dtype=np.int32).reshape(h, w) if segmentation else None
    if roi is None:
        return (c, d, sg) if segmentation else (c, d)
    rgb[r0 : r0 + h, c0 : c0 + w], depth[r0 : r0 + h, c0 : c0 + w] = c, d
    if segmentation:
        assert sg is not None  # rendered with the mask
        seg[r0 : r0 + h, c0 : c0 + w] = sg
        return rgb, depth, seg
    return rgb, depth


def person_roi(camera: PinholeCamera, joints_world: np.ndarray, margin: int) -> tuple[int, int, int, int]:
    """The image window (column, row, width, height) holding the projections of
    ``joints_world`` (N, 3) with ``margin`` pixels around them (empty when none is in front)."""
    uv, z = camera.project(np.asarray(joints_world, dtype=np.float64))
    ok = (z > camera.near) & np.all(np.isfinite(uv), axis=-1)
    if not ok.any():
        return (0, 0, 0, 0)
    lo = np.floor(uv[ok].min(axis=0) - margin).astype(int)
    hi = np.ceil(uv[ok].max(axis=0) + margin).astype(int)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [camera.width - 1, camera.height - 1])
    if np.any(hi < lo):
        return (0, 0, 0, 0)
    return (int(lo[0]), int(lo[1]), int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1))

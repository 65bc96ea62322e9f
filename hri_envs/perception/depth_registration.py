"""Depth registration: Pepper's depth image re-projected into the top camera's pixels.

On the real robot OpenPose reads the forehead RGB camera (CameraTop) while depth comes from
the depth camera between the eyes (CameraDepth), a few centimetres away with a wider view.
Lifting a keypoint needs the depth *at its pixel*, so each depth image is re-projected into
the top camera (:func:`register_depth`): every valid depth pixel is back-projected to the
world and projected into the top camera, the nearest point winning where several land on
one pixel. Afterwards keypoints and depth share one pixel grid and one
:class:`~.camera.PinholeCamera`, which is what :class:`~.pipeline.PerceptionPipeline` takes.

Both cameras are placed by the URDF at the head angles measured when the images were taken
(:func:`pepper_camera`, robot at the origin facing +x, as in the simulated scene); the focal
lengths come from the fields of view the robot reports in each image's metadata when it
does, else from :data:`hri_envs.robots.pepper_model.CAMERAS`.

:func:`register_rgbd` does one frame: it takes the two decoded images (anything with
``data``, ``width``, ``height``, ``timestamp`` and ``fov``, such as
:class:`hri_envs.robots.naoqi_camera.CameraImage`) and the head angles, and returns an
:class:`RGBDFrame`::

    frame = register_rgbd(top_image, depth_image, head=(yaw, pitch))
    result = PerceptionPipeline(frame.camera).process(keypoints, frame.depth)

numpy only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .camera import PinholeCamera


@dataclass(frozen=True)
class RGBDFrame:
    """A top-camera image with the depth registered into its pixels.

    Attributes:
        rgb: the top-camera image, (H, W, 3) uint8.
        depth: planar depth of the top camera, (H, W) float32 metres, NaN where no depth
            pixel landed.
        camera: the top camera's :class:`~.camera.PinholeCamera` at capture time.
        timestamp: the robot's timestamp of the top-camera image (seconds).
        head: the (HeadYaw, HeadPitch) the images were taken at (rad).
    """

    rgb: np.ndarray
    depth: np.ndarray
    camera: PinholeCamera
    timestamp: float
    head: tuple[float, float]


def pepper_camera(name: str, width: int, height: int, head_yaw: float, head_pitch: float, fov=None) -> PinholeCamera:
    """The pinhole model of one of Pepper's head cameras at the given head angles.

    Args:
        name: a key of :data:`hri_envs.robots.pepper_model.CAMERAS` (``CameraTop``,
            ``CameraDepth``).
        width: image width in pixels.
        height: image height in pixels.
        head_yaw: HeadYaw (rad); the robot stands at the origin facing +x.
        head_pitch: HeadPitch (rad).
        fov: (horizontal, vertical) field of view in radians, e.g. the ``fov`` of a
            :class:`~hri_envs.robots.naoqi_camera.CameraImage`; replaces the model's focal
            lengths when both values are plausible (0.1 to 3 rad), else is ignored.

    Returns:
        The camera's :class:`~.camera.PinholeCamera`.
    """
    cam = PinholeCamera.from_pepper(name, width, height, head_yaw=float(head_yaw), head_pitch=float(head_pitch))
    if fov is not None and all(math.isfinite(f) and 0.1 < f < 3.0 for f in fov):
        cam = dataclasses.replace(cam, fx=0.5 * width / math.tan(fov[0] / 2), fy=0.5 * height / math.tan(fov[1] / 2))
    return cam


def register_depth(depth: np.ndarray, source: PinholeCamera, target: PinholeCamera, splat: bool = True) -> np.ndarray:
    """Re-project a planar metric depth image of camera ``source`` into camera ``target``.

    Every valid depth pixel (finite, inside ``source.valid_range``) is back-projected to the
    world and projected into ``target``; where several land on one pixel the nearest wins
    (a z-buffer).

    Args:
        depth: (H, W) planar depths of ``source`` in metres (NaN or out of range: none).
        source: the camera that took ``depth`` (world pose and intrinsics).
        target: the camera to register into.
        splat: let each point also cover the pixels around its sub-pixel position
            (floor/ceil), which fills the gaps the change of view opens; without it each
            point lands on its nearest pixel only.

    Returns:
        (target.height, target.width) float32 planar depths of ``target``, NaN where
        nothing landed.
    """
    d = np.asarray(depth, dtype=np.float64)
    lo, hi = source.valid_range
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(d) & (d > lo) & (d < hi - 1e-3)
    rows, cols = np.nonzero(ok)
    out = np.full(target.height * target.width, np.inf)
    if len(rows):
        # Source optical frame -> target optical frame in one rigid transform, written out
        # elementwise: a BLAS call on ~77k points is the slow part on a busy machine.
        Rs, Rt = source.optical_rotation, target.optical_rotation
        M = Rt.T @ Rs
        t = Rt.T @ (source.position - target.position)
        zs = d[rows, cols]
        xs = (cols - source.cx) / source.fx * zs
        ys = (rows - source.cy) / source.fy * zs
        X = M[0, 0] * xs + M[0, 1] * ys + M[0, 2] * zs + t[0]
        Y = M[1, 0] * xs + M[1, 1] * ys + M[1, 2] * zs + t[1]
        Z = M[2, 0] * xs + M[2, 1] * ys + M[2, 2] * zs + t[2]
        front = Z > 1e-6
        X, Y, z = X[front], Y[front], Z[front]
        uu = target.fx * X / z + target.cx
        vv = target.fy * Y / z + target.cy
        offsets: tuple[tuple[int, int], ...]
        if splat:
            bu, bv = np.floor(uu).astype(np.int64), np.floor(vv).astype(np.int64)
            offsets = ((0, 0), (1, 0), (0, 1), (1, 1))
        else:
            bu, bv = np.rint(uu).astype(np.int64), np.rint(vv).astype(np.int64)
            offsets = ((0, 0),)
        for du, dv in offsets:
            u, v = bu + du, bv + dv
            inside = (u >= 0) & (u < target.width) & (v >= 0) & (v < target.height)
            np.minimum.at(out, v[inside] * target.width + u[inside], z[inside])
    out[~np.isfinite(out)] = np.nan
    return out.reshape(target.height, target.width).astype(np.float32)


def register_rgbd(
    rgb, depth, head, rgb_camera: str = "CameraTop", depth_camera: str = "CameraDepth", splat: bool = True
) -> RGBDFrame:
    """Register one depth image into the top camera's pixels (see the module doc).

    Args:
        rgb: the top-camera image: an object with ``data`` ((H, W, 3) uint8), ``width``,
            ``height``, ``timestamp`` and ``fov`` (a
            :class:`~hri_envs.robots.naoqi_camera.CameraImage`).
        depth: the depth image, the same kind of object with ``data`` (H, W) float32 metres.
        head: the (HeadYaw, HeadPitch) both images were taken at (rad).
        rgb_camera: the camera ``rgb`` comes from (a key of ``pepper_model.CAMERAS``).
        depth_camera: the camera ``depth`` comes from.
        splat: see :func:`register_depth`.

    Returns:
        The :class:`RGBDFrame`: ``rgb.data``, the registered depth, the top camera's model.
    """
    yaw, pitch = float(head[0]), float(head[1])
    cam_rgb = pepper_camera(rgb_camera, rgb.width, rgb.height, yaw, pitch, rgb.fov)
    cam_depth = pepper_camera(depth_camera, depth.width, depth.height, yaw, pitch, depth.fov)
    registered = register_depth(depth.data, cam_depth, cam_rgb, splat=splat)
    return RGBDFrame(rgb.data, registered, cam_rgb, float(rgb.timestamp), (yaw, pitch))

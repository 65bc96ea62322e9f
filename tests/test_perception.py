"""hri_envs.perception: camera model, detector, OpenPose JSON, lifting, conversion, camera-sourced envs.

Rendering tests use one shared PyBullet scene and a handful of frames; the env tests use short
warmups (``history_len=predictor_history_len=4``) because a camera-sourced reset renders every
warmup frame (50 by default).
"""

import json
import os
import time

import gymnasium as gym
import numpy as np
import pytest

import hri_envs  # noqa: F401
from hri_envs.motion import forward_kinematics, in_place_joints, integrate_root, skeleton as sk, synthetic_clip
from hri_envs.perception import (
    EVALUATED,
    EVALUATED_H36M,
    NEUTRAL_FRAME,
    PERCEPTION_CAMERA,
    PERCEPTION_DISTANCE,
    PERCEPTION_HEAD,
    ExpmapConverter,
    Keypoints2D,
    OpenPoseDirectory,
    OpenPoseFormatError,
    PinholeCamera,
    RGBDFrame,
    SimulatedDetector,
    draw_keypoints,
    h36m_to_body25,
    lift,
    pepper_camera,
    read_openpose_json,
    reconstruction_errors,
    register_depth,
    register_rgbd,
)
from hri_envs.perception.conversion import HINGE_BLEND_DEG, HINGED_LIMBS, root_rotation_data
from hri_envs.perception.keypoints import BODY25_TO_H36M, NUM_KEYPOINTS
from hri_envs.perception.lifting import hips_on_thighs, off_trunk_shape


def _default_distance() -> float:
    """Where the camera-sourced envs place the person by default (their settings decide)."""
    from hri_envs.envs.settings import EnvSettings

    return EnvSettings(observation_source="camera").distance


DEFAULT_DISTANCE = _default_distance()
FACE_ROBOT = np.diag([-1.0, -1.0, 1.0])


def to_world(joints_actor, distance=DEFAULT_DISTANCE):
    """The scene's placement of the actor (facing the robot at ``distance``), without pybullet."""
    return joints_actor @ FACE_ROBOT.T + np.array([distance, 0.0, 0.0])


def standing_poses():
    """A person standing at ease, arms hanging: every frame of a generated idle clip."""
    return in_place_joints(synthetic_clip("idle", seed=0).angles)


@pytest.fixture(scope="module")
def scene():
    from hri_envs.sim.scene import Scene

    s = Scene(distance=DEFAULT_DISTANCE)
    yield s
    s.close()


# --------------------------------------------------------------------------- camera model
def test_projection_then_lifting_is_exact_with_perfect_depth():
    cam = PinholeCamera.from_pepper()
    rng = np.random.default_rng(0)
    joints = to_world(standing_poses()[0])
    points = h36m_to_body25(joints)
    found = np.all(np.isfinite(points), axis=1)
    uv, z = cam.project(np.where(found[:, None], points, 0.0))
    np.testing.assert_allclose(cam.back_project(uv, z)[found], points[found], atol=1e-12)
    offset = rng.uniform(0.02, 0.08, NUM_KEYPOINTS)
    # A depth image that is perfect at the keypoints: the surface r in front of each joint
    # along its ray (planar depth z - r / |ray|), the far plane elsewhere.
    depth = np.full((cam.height, cam.width), cam.far, np.float32)
    ray = np.linalg.norm(cam.rays(np.nan_to_num(uv)), axis=-1)
    for k in np.nonzero(found)[0]:
        u, v = np.rint(uv[k]).astype(int)
        depth[v - 1 : v + 2, u - 1 : u + 2] = z[k] - offset[k] / ray[k]
    kp = Keypoints2D(np.where(found[:, None], uv, 0.0), found * 0.9)
    k3 = lift(kp, depth, cam, surface_offset=offset)
    assert np.array_equal(k3.found(), found)
    np.testing.assert_allclose(k3.points[found], points[found], atol=2e-6)  # float32 depth
    # With offsets 0 and depth at the joint centres it is the same, to the float32 depth.
    depth0 = np.full_like(depth, cam.far)
    for k in np.nonzero(found)[0]:
        u, v = np.rint(uv[k]).astype(int)
        depth0[v - 2 : v + 3, u - 2 : u + 3] = z[k]
    np.testing.assert_allclose(lift(kp, depth0, cam, surface_offset=0.0).points[found], points[found], atol=2e-6)


def test_lifting_is_robust_to_holes_and_background():
    cam = PinholeCamera.from_pepper()
    kp = Keypoints2D(np.tile([160.0, 120.0], (NUM_KEYPOINTS, 1)), np.r_[0.9, np.zeros(NUM_KEYPOINTS - 1)])
    depth = np.full((cam.height, cam.width), 4.0, np.float32)  # the wall
    depth[118:123, 158:163] = 2.0  # the limb
    depth[118:120, 158:163] = np.nan  # sensor holes
    depth[122, 158:161] = 0.0
    k3 = lift(kp, depth, cam, surface_offset=0.0)
    assert k3.found()[0] and not k3.found()[1:].any()
    assert cam.to_optical(k3.points[0])[2] == pytest.approx(2.0, abs=1e-6)
    assert 0.0 < k3.confidence[0] < 0.9  # carried through, reduced by the patch's support
    hole = np.full_like(depth, np.nan)
    assert not lift(kp, hole, cam).found().any()


def _standing_person_depth(nearer=(), by: float = 0.0):
    """A standing person's BODY_25 keypoints in Pepper's camera (those in ``nearer`` moved
    ``by`` metres towards it) and a depth image holding each keypoint's true depth in a 5 x 5
    patch (the wall at 4 m elsewhere): (camera, points, found, pixels, depths, depth image)."""
    cam = PinholeCamera.from_pepper()
    points = h36m_to_body25(to_world(standing_poses()[10]))
    points[list(nearer)] -= by * cam.optical_rotation[:, 2]
    found = np.all(np.isfinite(points), axis=1)
    uv, z = cam.project(np.where(found[:, None], points, 0.0))
    depth = np.full((cam.height, cam.width), 4.0, np.float32)
    for k in np.nonzero(found)[0]:
        u, v = np.rint(uv[k]).astype(int)
        depth[v - 2 : v + 3, u - 2 : u + 3] = z[k]
    return cam, points, found, uv, z, depth


def test_lifting_puts_implausible_and_hidden_limb_keypoints_at_the_bone_length():
    cam, points, found, uv, z, depth = _standing_person_depth()
    conf = found * 0.9
    lw, le = 7, 6  # LWrist, LElbow
    u, v = np.rint(uv[lw]).astype(int)
    depth[v - 2 : v + 3, u - 2 : u + 3] = 4.0  # the wrist's patch misses the thin limb
    u, v = np.rint(uv[le]).astype(int)
    depth[v - 2 : v + 3, u - 2 : u + 3] = z[le] - 0.3  # something in front of the elbow ...
    conf[le] = 0.1  # ... so the detector's confidence is low
    k3 = lift(Keypoints2D(np.where(found[:, None], uv, 0.0), conf), depth, cam, surface_offset=0.0)
    ok = [k for k in np.nonzero(found)[0] if k not in (lw, le)]
    np.testing.assert_allclose(k3.points[ok], points[ok], atol=2e-6)
    assert np.linalg.norm(k3.points[le] - points[5]) == pytest.approx(0.279, abs=1e-3)  # upper arm
    assert np.linalg.norm(k3.points[lw] - k3.points[le]) == pytest.approx(0.252, abs=1e-3)  # forearm
    assert np.linalg.norm(k3.points[[le, lw]] - points[[le, lw]], axis=1).max() < 0.05
    assert k3.confidence[le] == pytest.approx(0.05) and k3.confidence[lw] == pytest.approx(0.45)
    assert not lift(Keypoints2D(uv * 0, conf * 0), depth, cam).person


def test_lifting_places_a_hidden_shoulder_at_the_trunk_depth_and_keeps_its_arm():
    """A forearm pointing at the camera hides its shoulder: the shoulder goes to its nearest
    trunk neighbour's depth (the neck's, else the other shoulder's) on its own ray, and its
    elbow and wrist are lifted from it (not lost)."""
    cam, points, found, uv, z, depth = _standing_person_depth()
    ls, le, lw = 5, 6, 7  # LShoulder, LElbow, LWrist
    u, v = np.rint(uv[ls]).astype(int)
    depth[v - 2 : v + 3, u - 2 : u + 3] = z[ls] - 0.4  # the forearm in front of it
    conf = found * 0.9
    conf[ls] = 0.1  # the detector sees it only faintly
    k3 = lift(Keypoints2D(np.where(found[:, None], uv, 0.0), conf), depth, cam, surface_offset=0.0)
    assert cam.to_optical(k3.points[ls])[2] == pytest.approx(z[1], abs=1e-6)  # the neck's depth
    # without the neck, the other shoulder's
    no_neck = conf.copy()
    no_neck[1] = 0.0
    k3b = lift(Keypoints2D(np.where(found[:, None], uv, 0.0), no_neck), depth, cam, surface_offset=0.0)
    assert cam.to_optical(k3b.points[ls])[2] == pytest.approx(z[2], abs=1e-6)
    assert np.linalg.norm(k3.points[ls] - points[ls]) < 0.05
    assert k3.confidence[ls] == pytest.approx(0.05)
    assert k3.found()[[le, lw]].all()
    assert np.linalg.norm(k3.points[[le, lw]] - points[[le, lw]], axis=1).max() < 0.05
    # With fewer than three trunk keypoints trusted there is no trunk depth to place it at.
    few = conf.copy()
    few[[1, 2, 8, 9]] = 0.0
    assert not lift(Keypoints2D(np.where(found[:, None], uv, 0.0), few), depth, cam, surface_offset=0.0).found()[ls]


def test_lifting_places_hidden_hips_at_the_mid_hip_s_depth_when_the_person_bends_over():
    """A person bent over towards the camera (shoulders 0.3 m nearer than the hips) with both
    hips hidden: each hip goes to the mid-hip's depth, its trusted neighbour, not to the
    trunk's median (which the shoulders pull 0.15-0.3 m forward)."""
    upper = [1, 2, 3, 4, 5, 6, 7]  # Neck, shoulders and arms
    cam, points, found, uv, z, depth = _standing_person_depth(nearer=upper, by=0.3)
    conf = found * 0.9
    rh, lh, mid = 9, 12, 8
    conf[[rh, lh]] = 0.1  # hidden (behind the hands)
    k3 = lift(Keypoints2D(np.where(found[:, None], uv, 0.0), conf), depth, cam, surface_offset=0.0)
    for hip in (rh, lh):
        assert cam.to_optical(k3.points[hip])[2] == pytest.approx(z[mid], abs=1e-6)
        assert np.linalg.norm(k3.points[hip] - points[hip]) < 0.02
    trunk_median = np.median(z[[1, 2, 5, 8]])
    assert z[mid] - trunk_median > 0.1  # where the trunk's median would have put them


def test_lifting_reads_a_shoulder_behind_its_own_hand_at_the_trunk_depth():
    """A detector confident of a shoulder its hand covers (the arm pointing at the camera):
    the shoulder's patch reads the hand, 0.35 m in front. With the wrist beside it in the
    image the shoulder goes to the neck's depth and the arm is lifted from there; the same
    depth with no forearm near it (nothing to have covered it) is kept."""
    cam, points, found, uv, z, depth = _standing_person_depth()
    ls, lw = 5, 7  # LShoulder, LWrist
    u, v = np.rint(uv[ls]).astype(int)
    depth[v - 2 : v + 3, u - 2 : u + 3] = z[ls] - 0.35
    conf = found * 0.9
    xy = np.where(found[:, None], uv, 0.0)
    covered = xy.copy()
    covered[lw] = xy[ls] + (2.0, 1.0)  # the hand, seen over the shoulder
    k3 = lift(Keypoints2D(covered, conf), depth, cam, surface_offset=0.0)
    assert cam.to_optical(k3.points[ls])[2] == pytest.approx(z[1], abs=1e-6)  # the neck's depth
    assert np.linalg.norm(k3.points[ls] - points[ls]) < 0.05
    assert k3.confidence[ls] == pytest.approx(0.45)
    # Nothing over the shoulder in the image: a depth in front that the trunk's shape allows
    # (0.12 m: the shoulder 0.18 m from the neck, not 0.14) is its own.
    depth[v - 2 : v + 3, u - 2 : u + 3] = z[ls] - 0.12
    alone = lift(Keypoints2D(xy, conf), depth, cam, surface_offset=0.0)
    assert cam.to_optical(alone.points[ls])[2] == pytest.approx(z[ls] - 0.12, abs=1e-6)


def test_lifting_drops_a_trunk_keypoint_that_breaks_the_trunk_s_shape():
    """A hip whose depth patch read something 0.3 m in front, with no forearm over it: within
    the trunk's depth spread (0.4 m), but 0.35 m from the mid-hip (0.13 m on the body) and
    0.4 m from the other hip (0.27). The trunk's largest self-consistent set leaves it out and
    it takes the mid-hip's depth; the rest of the trunk keeps its own."""
    cam, points, found, uv, z, depth = _standing_person_depth()
    rh, mid = 9, 8
    u, v = np.rint(uv[rh]).astype(int)
    depth[v - 2 : v + 3, u - 2 : u + 3] = z[rh] - 0.3
    conf = found * 0.9
    k3 = lift(Keypoints2D(np.where(found[:, None], uv, 0.0), conf), depth, cam, surface_offset=0.0)
    assert cam.to_optical(k3.points[rh])[2] == pytest.approx(z[mid], abs=1e-6)
    assert np.linalg.norm(k3.points[rh] - points[rh]) < 0.02
    assert k3.confidence[rh] == pytest.approx(0.45)
    trunk = [1, 2, 5, 8, 12]
    np.testing.assert_allclose(k3.points[trunk], points[trunk], atol=2e-6)


def test_trunk_shape_keeps_the_larger_then_the_farther_consistent_set():
    """Of the trunk's keypoints, those outside its largest set keeping every pair's length
    are returned; between two sets of one size the nearer loses (an occluder is in front)."""
    cam, points, _, _, _, _ = _standing_person_depth()
    rh, lh = 9, 12
    conf = np.zeros(25)
    conf[[1, 2, 5, 8, rh, lh]] = 0.9
    assert off_trunk_shape(points, conf, cam) == []
    moved = points.copy()
    moved[rh] -= 0.3 * cam.optical_rotation[:, 2]
    assert off_trunk_shape(moved, conf, cam) == [rh]
    # only the two hips seen, 0.4 m apart: either alone is consistent; the nearer goes
    only_hips = np.zeros(25)
    only_hips[[rh, lh]] = 0.9
    assert off_trunk_shape(moved, only_hips, cam) == [rh]
    behind = points.copy()
    behind[rh] += 0.3 * cam.optical_rotation[:, 2]
    assert off_trunk_shape(behind, only_hips, cam) == [lh]


def test_lifting_puts_a_hip_under_its_thigh_back_at_the_trunk_depth():
    """A seated person's thigh points at the camera: the knee, seen just below the hip in the
    image, is 0.4 m in front, and the hip's patch reads the thigh's front, as near as the
    knee. The thigh comes out 5 cm long against its 0.45 m bone, so the hip is taken for
    hidden and placed at the mid-hip's depth: the hip line, which the torso frame is read
    from, stays level."""
    cam, points, found, uv, z, depth = _standing_person_depth()
    rh, rk, mid = 9, 10, 8
    knee_uv = uv[rh] + (0.0, 4.0)
    for at, zz in ((uv[rh], z[rh] - 0.38), (knee_uv, z[rh] - 0.40)):  # the thigh's front, the knee
        u, v = np.rint(at).astype(int)
        depth[v - 2 : v + 3, u - 2 : u + 3] = zz
    xy = np.where(found[:, None], uv, 0.0)
    xy[rk] = knee_uv
    conf = found * 0.9
    conf[[11, 22, 23, 24]] = 0.0  # the right ankle and foot: not part of this scene
    raw = lift(Keypoints2D(xy, conf), depth, cam, surface_offset=0.0, check=False)
    assert np.linalg.norm(raw.points[rh] - raw.points[rk]) < 0.1  # the thigh as read
    assert hips_on_thighs(raw.points, raw.confidence) == [rh]
    k3 = lift(Keypoints2D(xy, conf), depth, cam, surface_offset=0.0)
    assert cam.to_optical(k3.points[rh])[2] == pytest.approx(z[mid], abs=1e-6)
    assert np.linalg.norm(k3.points[rh] - points[rh]) < 0.02
    hip_line = k3.points[12] - k3.points[rh]
    true_line = points[12] - points[rh]
    angle = np.degrees(np.arccos(hip_line @ true_line / np.linalg.norm(hip_line) / np.linalg.norm(true_line)))
    assert angle < 3.0


# --------------------------------------------------------------------------- depth registration
def test_depth_registration_matches_the_camera_models():
    top = pepper_camera("CameraTop", 320, 240, 0.1, 0.17)
    depth_cam = pepper_camera("CameraDepth", 320, 240, 0.1, 0.17)
    depth = np.random.default_rng(3).uniform(0.8, 4.0, (240, 320)).astype(np.float32)
    depth[:20, :20] = np.nan
    rows, cols = np.nonzero(np.isfinite(depth))
    points = depth_cam.back_project(np.stack([cols, rows], -1).astype(float), depth[rows, cols].astype(float))
    uv, z = top.project(points)
    u, v = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    inside = (u >= 0) & (u < 320) & (v >= 0) & (v < 240)
    ref = np.full(320 * 240, np.inf)
    np.minimum.at(ref, v[inside] * 320 + u[inside], z[inside])
    ref = np.where(np.isfinite(ref), ref, np.nan).reshape(240, 320)
    exact = register_depth(depth, depth_cam, top, splat=False)
    np.testing.assert_allclose(exact, ref, atol=1e-5, equal_nan=True)
    splat = register_depth(depth, depth_cam, top)
    assert np.isnan(splat).mean() < np.isnan(exact).mean()  # the splat fills holes


def test_register_rgbd_places_both_cameras_at_the_head_angles_and_uses_the_reported_fov():
    """One frame: the cameras follow the measured head angles, the images' own fields of view
    replace the model's focal lengths, and a flat wall seen by the depth camera comes out
    at the top camera's planar depth of that wall."""
    from types import SimpleNamespace

    head, fov = (0.1, 0.17), (1.0, 0.75)
    depth_cam = pepper_camera("CameraDepth", 320, 240, *head)
    # A wall facing the depth camera 2.5 m away: a planar depth of 2.5 m at every pixel.
    normal = depth_cam.optical_rotation[:, 2]
    wall = depth_cam.position + 2.5 * normal
    rgb = SimpleNamespace(data=np.zeros((240, 320, 3), np.uint8), width=320, height=240, timestamp=12.5, fov=fov)
    depth = SimpleNamespace(data=np.full((240, 320), 2.5, np.float32), width=320, height=240, timestamp=12.5, fov=None)
    frame = register_rgbd(rgb, depth, head)
    assert isinstance(frame, RGBDFrame) and frame.head == head and frame.timestamp == 12.5
    assert frame.camera.fx == pytest.approx(160 / np.tan(0.5)) and frame.camera.fy == pytest.approx(120 / np.tan(0.375))
    expected = pepper_camera("CameraTop", 320, 240, *head, fov=fov)
    np.testing.assert_allclose(frame.camera.position, expected.position)
    np.testing.assert_allclose(frame.camera.rotation, expected.rotation)
    rows, cols = np.nonzero(np.isfinite(frame.depth))
    assert len(rows) > 0.8 * 320 * 240
    points = frame.camera.back_project(np.stack([cols, rows], -1).astype(float), frame.depth[rows, cols])
    np.testing.assert_allclose((points - wall) @ normal, 0.0, atol=0.02)  # every registered pixel on the wall
    assert pepper_camera("CameraTop", 320, 240, *head, fov=(float("nan"), 0.7)).fx == pytest.approx(
        PinholeCamera.from_pepper("CameraTop", 320, 240, *head).fx
    )  # implausible fov: the model's


def test_perception_camera_is_the_head_camera_at_the_fixed_pose(scene):
    import pybullet as p

    robot = scene.robot
    angles = np.zeros(12)
    angles[:2] = PERCEPTION_HEAD
    robot.reset_pose(angles)
    sim_cam = PinholeCamera.from_robot(robot, PERCEPTION_CAMERA)
    cam = PinholeCamera.from_pepper(PERCEPTION_CAMERA)
    np.testing.assert_allclose(cam.position, sim_cam.position, atol=1e-6)
    np.testing.assert_allclose(cam.rotation, sim_cam.rotation, atol=1e-6)
    view = p.computeViewMatrix(
        cam.position.tolist(),
        (cam.position + cam.rotation[:, 0]).tolist(),
        cam.rotation[:, 2].tolist(),
        physicsClientId=scene.client,
    )
    np.testing.assert_allclose(cam.view_matrix(), view, atol=1e-5)


def test_the_robots_head_never_blocks_the_fixed_camera(scene):
    """The camera stays at PERCEPTION_HEAD whatever the policy does with the head (the
    head mesh, turned or pitched, never enters the view)."""
    from hri_envs.perception import render_rgbd
    from hri_envs.robots.pepper_model import STAND_INIT

    cam = PinholeCamera.from_pepper()
    scene.set_person(standing_poses()[5])
    images = []
    for yaw, pitch in ((0.0, PERCEPTION_HEAD[1]), (0.9, -0.6), (-0.9, 0.6)):
        a = STAND_INIT.copy()
        a[:2] = yaw, pitch
        scene.robot.reset_pose(a)
        images.append(render_rgbd(scene.client, cam)[1])
    for img in images[1:]:
        np.testing.assert_allclose(img, images[0], atol=1e-4)


def test_rendering_the_persons_window_only_changes_nothing_the_pipeline_sees(scene):
    from hri_envs.perception import SimulatedPerception, render_rgbd
    from hri_envs.perception.camera import person_roi

    cam = PinholeCamera.from_pepper()
    pose = in_place_joints(synthetic_clip("waving", seed=0).angles)[45]
    scene.set_person(pose)
    roi = person_roi(cam, to_world(pose), 24)
    c0, r0, w, h = roi
    assert 0 < w < cam.width and h > 0
    rgb, depth, seg = render_rgbd(scene.client, cam, segmentation=True)
    rgb_w, depth_w, seg_w = render_rgbd(scene.client, cam, segmentation=True, roi=roi)
    win = (slice(r0, r0 + h), slice(c0, c0 + w))
    np.testing.assert_array_equal(rgb_w[win], rgb[win])
    # float32 z-buffer resolution at the backdrop (about 5 m away at the camera framing)
    np.testing.assert_allclose(depth_w[win], depth[win], atol=5e-5)
    np.testing.assert_array_equal(seg_w[win], seg[win])
    assert np.all(depth_w[:, :c0] == cam.far) and np.all(rgb_w[:, :c0] == 0)
    frames = [SimulatedPerception(scene, seed=3, roi_margin=m)(pose).frame for m in (24, None)]
    np.testing.assert_allclose(frames[0], frames[1], atol=1e-9)


def test_the_actors_surface_table_matches_a_fresh_measurement(scene):
    from hri_envs.perception import ACTOR_SURFACE_TO_CENTRE_M, SimulatedPerception
    from hri_envs.perception.pipeline import measure_surface_offsets

    poses = np.concatenate([in_place_joints(synthetic_clip(a, seed=0).angles)[::25] for a in ("idle", "pointing")])
    measured = measure_surface_offsets(SimulatedPerception(scene), poses)
    ev = list(EVALUATED)
    np.testing.assert_allclose(measured[ev], ACTOR_SURFACE_TO_CENTRE_M[ev], atol=0.012)


def test_every_evaluated_joint_is_in_view_at_the_defaults(scene):
    cam = PinholeCamera.from_pepper()
    poses = standing_poses()
    np.testing.assert_allclose(to_world(poses[0]), scene.to_world(poses[0]), atol=1e-12)
    uv, z = cam.project(to_world(poses)[:, list(EVALUATED_H36M)])
    assert DEFAULT_DISTANCE == PERCEPTION_DISTANCE == 3.25
    assert np.all(z > 1.0)
    assert cam.in_image(uv, margin=10).all(), "a standing person's joints must be 10 px inside the image"
    # ... and the rendered, detected, lifted reconstruction finds all 14, within 30 mm.
    from hri_envs.perception import SimulatedPerception

    per = SimulatedPerception(scene, detector=SimulatedDetector.clean(), seed=0)
    errors = []
    for joints in poses[::40]:
        res = per(joints)
        assert res.keypoints2d.found(0.3)[list(EVALUATED)].all()
        errors.append(reconstruction_errors(res))
    errors = np.array(errors)
    assert np.isfinite(errors).all() and errors.mean() < 0.030, errors.mean(axis=0)


# --------------------------------------------------------------------------- detector
def test_simulated_detector_projects_degrades_and_judges_occlusion():
    cam = PinholeCamera.from_pepper()
    joints = to_world(standing_poses()[0])
    src = h36m_to_body25(joints)
    uv, z = cam.project(np.nan_to_num(src))
    clean = SimulatedDetector.clean().detect(joints, cam, rng=np.random.default_rng(0))
    ev = list(EVALUATED)
    np.testing.assert_allclose(clean.xy[ev], uv[ev], atol=1e-9)
    assert np.all(clean.confidence[ev] == 0.9)
    no_source = [k for k in range(NUM_KEYPOINTS) if k not in BODY25_TO_H36M]
    assert np.all(clean.confidence[no_source] == 0) and np.all(clean.xy[no_source] == 0)
    noisy = SimulatedDetector(noise_px=3.0).detect(joints, cam, rng=np.random.default_rng(1))
    d = np.linalg.norm(noisy.xy[ev] - uv[ev], axis=1)[noisy.found()[ev]]
    assert 0.5 < d.mean() < 8.0
    assert not SimulatedDetector(dropout=1.0).detect(joints, cam).person
    # Occlusion from the depth image: something 0.3 m in front of the right wrist.
    depth = np.full((cam.height, cam.width), cam.far, np.float32)
    u, v = np.rint(uv[4]).astype(int)
    depth[v, u] = z[4] - 0.3
    occl = SimulatedDetector.clean().detect(joints, cam, depth, rng=np.random.default_rng(0))
    assert occl.confidence[4] == pytest.approx(0.1) and occl.confidence[7] == pytest.approx(0.9)
    far_away = to_world(standing_poses()[0]) + [0.0, 5.0, 0.0]  # out of the image
    assert not SimulatedDetector.clean().detect(far_away, cam).person


# --------------------------------------------------------------------------- OpenPose JSON
def _person(points: dict, conf=0.8):
    flat = [0.0] * 75
    for k, (x, y) in points.items():
        flat[3 * k : 3 * k + 3] = [x, y, conf]
    return {
        "person_id": [-1],
        "pose_keypoints_2d": flat,
        "face_keypoints_2d": [],
        "hand_left_keypoints_2d": [],
        "hand_right_keypoints_2d": [],
        "pose_keypoints_3d": [],
        "face_keypoints_3d": [],
        "hand_left_keypoints_3d": [],
        "hand_right_keypoints_3d": [],
    }


def _write(path, obj_or_text):
    text = obj_or_text if isinstance(obj_or_text, str) else json.dumps(obj_or_text, separators=(",", ":"))
    path.write_text(text)
    return path


def test_openpose_reader_on_hand_written_json(tmp_path):
    full = {k: (100.0 + 3 * k, 50.0 + 7 * k) for k in range(25)}
    partial = {1: (300.0, 60.0), 2: (280.0, 62.0), 5: (320.0, 61.0)}  # a second, cut-off person
    f = _write(
        tmp_path / "000000000000_keypoints.json",
        {"version": 1.3, "people": [_person(partial, 0.9), _person(full, 0.7)]},
    )
    kp = read_openpose_json(f)
    assert kp.person and kp.meta["people"] == 2 and kp.meta["person_index"] == 1  # the whole body wins
    np.testing.assert_allclose(kp.xy[3], full[3])
    np.testing.assert_allclose(kp.confidence, 0.7)
    # a keypoint not found is 0,0,0: confidence 0 (test c, not x)
    half = dict(full)
    del half[4]
    kp = read_openpose_json(_write(tmp_path / "b_keypoints.json", {"version": 1.1, "people": [_person(half)]}))
    assert kp.confidence[4] == 0 and kp.confidence[3] == pytest.approx(0.8)
    # nobody: an explicit "no person" frame
    nobody = read_openpose_json(_write(tmp_path / "c_keypoints.json", '{"version":1.3,"people":[]}'))
    assert not nobody.person and nobody.error is None and not nobody.found().any()
    # truncated: a clear error naming the file
    bad = _write(tmp_path / "000000000007_keypoints.json", '{"version":1.3,"people":[{"person_id":[-1],"pose_ke')
    with pytest.raises(OpenPoseFormatError, match="000000000007_keypoints.json.*truncated"):
        read_openpose_json(bad)
    coco = _write(tmp_path / "coco_keypoints.json", {"version": 1.3, "people": [{"pose_keypoints_2d": [1.0] * 54}]})
    with pytest.raises(OpenPoseFormatError, match="coco_keypoints.json.*54 numbers, expected 75"):
        read_openpose_json(coco)
    for text in ("", "[]", '{"people": 3}', '{"people":[{"pose_keypoints_2d":["a"]}]}'):
        with pytest.raises(OpenPoseFormatError, match="d_keypoints.json"):
            read_openpose_json(_write(tmp_path / "d_keypoints.json", text))
    # normalised coordinates (OpenPose --keypoint_scale 3): every keypoint at (0.5, 0.5) is no skeleton
    centred = _write(
        tmp_path / "n_keypoints.json", {"version": 1.3, "people": [_person({k: (0.5, 0.5) for k in range(25)})]}
    )
    with pytest.raises(OpenPoseFormatError, match="n_keypoints.json: every detected keypoint lies in .*normalised"):
        read_openpose_json(centred)


def test_openpose_directory_source_live(tmp_path):
    src = OpenPoseDirectory(tmp_path, settle_s=0.5)
    assert src.poll() == []
    one = {"version": 1.3, "people": [_person({1: (10.0, 10.0), 8: (10.0, 60.0)})]}
    _write(tmp_path / "000000000001_keypoints.json", one)
    _write(tmp_path / "000000000000_keypoints.json", one)
    _write(tmp_path / "000000000002_keypoints.json", '{"version":1.3,"people":[]}')
    _write(tmp_path / "notes.txt", "not a frame")
    got = src.poll()
    assert [f.name for f in got] == [f"00000000000{i}_keypoints.json" for i in range(3)]
    assert got[0].person and not got[2].person
    assert src.poll() == []
    # a file still being written is retried, then picked up whole, in order
    partial = tmp_path / "000000000003_keypoints.json"
    _write(partial, '{"version":1.3,"peo')
    _write(tmp_path / "000000000004_keypoints.json", one)
    assert src.poll() == []
    _write(partial, one)
    assert [f.name for f in src.poll()] == ["000000000003_keypoints.json", "000000000004_keypoints.json"]
    # a file that stays broken becomes an explicit "no person" frame with the error, never a crash
    broken = _write(tmp_path / "000000000005_keypoints.json", "{")
    old = time.time() - 10
    os.utime(broken, (old, old))
    (frame,) = src.poll()
    assert not frame.person and "000000000005_keypoints.json" in frame.error
    # natural order without padding, and the whole directory at once
    d2 = tmp_path / "imgs"
    d2.mkdir()
    for name in ("photo_10", "photo_9", "photo_100"):
        _write(d2 / f"{name}_keypoints.json", one)
    assert [f.name for f in OpenPoseDirectory(d2).frames()] == [
        "photo_9_keypoints.json",
        "photo_10_keypoints.json",
        "photo_100_keypoints.json",
    ]
    assert list(OpenPoseDirectory(tmp_path / "missing").stream(timeout=0.05)) == []


# --------------------------------------------------------------------------- conversion
def _angle(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


BONES = (
    [(sk.R_HIP, sk.L_HIP), (sk.THORAX, sk.L_SHOULDER), (sk.THORAX, sk.R_SHOULDER)]
    + [(a, b) for _, _, (a, b, c) in HINGED_LIMBS]
    + [(b, c) for _, _, (a, b, c) in HINGED_LIMBS]
)


def _convert_sequence(poses):
    conv = ExpmapConverter()
    observed = np.zeros(32, bool)
    observed[list(EVALUATED_H36M)] = True
    out = []
    for joints in poses:
        X = np.where(observed[:, None], joints, np.nan)
        out.append(conv.convert_targets(X, observed))
    return out


def test_conversion_then_fk_reproduces_the_observed_bone_directions():
    """Tolerance: 1e-6 rad on every observed bone, 1e-3 rad on pelvis -> thorax (the 0.1 mm
    pelvis -> Spine offset), except the lower bone of a knee or elbow bent less than
    HINGE_BLEND_DEG (20 deg), which is off by at most its bend angle."""
    rng = np.random.default_rng(0)
    clips = [synthetic_clip(a, seed=1).angles[::7] for a in ("walking", "waving", "dancing", "reaching")]
    frames = np.concatenate(clips).astype(np.float64)
    wild = frames[:20].copy()
    wild[:, 6:] += rng.normal(0.0, 0.6, wild[:, 6:].shape)  # odd poses: twists, hyperextension
    frames = np.concatenate([frames, wild])
    rot, pos = integrate_root(frames)
    poses = forward_kinematics(frames, root_rotation=rot, root_position=pos)
    results = _convert_sequence(poses)
    worst = 0.0
    for joints, res in zip(poses, results):
        fk = forward_kinematics(
            res.frame, root_rotation=root_rotation_data(res.root_rotation), root_position=res.root_position
        )
        assert _angle(fk[sk.THORAX] - fk[sk.PELVIS], joints[sk.THORAX] - joints[sk.PELVIS]) < 1e-3
        for a, b in BONES:
            err = _angle(fk[b] - fk[a], joints[b] - joints[a])
            tol = 1e-6
            if (a, b) in [(b_, c_) for _, _, (a_, b_, c_) in HINGED_LIMBS]:
                up = [p for p in HINGED_LIMBS if p[2][1] == a][0][2][0]
                bend = _angle(joints[a] - joints[up], joints[b] - joints[a])
                if bend < np.radians(HINGE_BLEND_DEG):
                    tol = max(tol, bend + 1e-6)
            assert err <= tol, (a, b, err, tol)
            worst = max(worst, err)
        # the knees and elbows are one-DOF hinges, as in the data
        for _, lower, _ in HINGED_LIMBS:
            np.testing.assert_allclose(res.frame[3 + 3 * lower + 1 : 6 + 3 * lower], 0.0, atol=1e-9)
    assert worst < np.radians(HINGE_BLEND_DEG)


def test_conversion_root_increments_integrate_to_the_observed_root():
    frames = synthetic_clip("walking", seed=0).angles[:40].astype(np.float64)
    rot, pos = integrate_root(frames)
    poses = forward_kinematics(frames, root_rotation=rot, root_position=pos)
    results = _convert_sequence(poses)
    out = np.stack([r.frame for r in results])
    assert np.all(out[0, :6] == 0)
    R_int, T_int = integrate_root(out)
    G = [root_rotation_data(r.root_rotation) for r in results]
    P = sk.DATA_TO_SUITE
    for t in (1, 17, 39):
        # 1e-5: the literature's Rodrigues, theta / (theta + eps32), shortens every increment
        # by ~1e-7 rad inside integrate_root, and that adds up over the frames
        np.testing.assert_allclose(R_int[t], G[t] @ G[0].T, atol=1e-5)
        expected = P @ (G[0] @ (P.T @ (results[t].root_position - results[0].root_position)))
        np.testing.assert_allclose(T_int[t], expected, atol=1e-5)


def test_unobserved_joints_hold_then_go_neutral():
    conv = ExpmapConverter(max_hold=2)
    nothing = conv.convert_targets(np.full((32, 3), np.nan), np.zeros(32, bool))
    np.testing.assert_allclose(nothing.frame[6:], NEUTRAL_FRAME[6:], atol=1e-9)
    assert np.all(nothing.frame[:6] == 0) and not nothing.solved.any()
    pose = standing_poses()[30]
    observed = np.zeros(32, bool)
    observed[list(EVALUATED_H36M)] = True
    seen = conv.convert_targets(np.where(observed[:, None], pose, np.nan), observed)
    cols = slice(3 + 3 * sk.L_ELBOW, 6 + 3 * sk.L_ELBOW)
    observed[sk.L_WRIST] = False  # the left wrist drops out
    for k in range(4):
        res = conv.convert_targets(np.where(observed[:, None], pose, np.nan), observed)
        held = seen.frame[cols] if k < 2 else NEUTRAL_FRAME[cols]
        np.testing.assert_allclose(res.frame[cols], held, atol=1e-9)
        assert not res.solved[sk.L_ELBOW] and res.solved[sk.R_ELBOW]
    assert not np.allclose(seen.frame[cols], NEUTRAL_FRAME[cols])
    # never-observable joints (head, hands, feet) are always neutral
    for j in (sk.HEAD, sk.THORAX, sk.L_WRIST, sk.R_ANKLE):
        np.testing.assert_allclose(seen.frame[3 + 3 * j : 6 + 3 * j], NEUTRAL_FRAME[3 + 3 * j : 6 + 3 * j])


# --------------------------------------------------------------------------- envs
CAMERA_ENV = dict(observation_source="camera", episode_steps=20, history_len=4, predictor_history_len=4)


def test_camera_sourced_env_passes_check_env():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("hri_envs/PepperMimic-v0", **CAMERA_ENV).unwrapped
    check_env(env, skip_render_check=True)
    env.close()
    with pytest.raises(ValueError, match="observation_source"):
        gym.make("hri_envs/PepperMimic-v0", observation_source="kinect")


@pytest.mark.parametrize("env_id", ["hri_envs/PepperAnticipate-v0", "hri_envs/PepperBlindMimic-v0"])
def test_camera_source_in_every_env_sees_what_mocap_sees_and_scores_the_truth(env_id):
    kw = dict(CAMERA_ENV, observed_s=0.12) if "Blind" in env_id else dict(CAMERA_ENV)
    envs = {
        src: gym.make(env_id, actions=["walking"], **dict(kw, observation_source=src)) for src in ("camera", "mocap")
    }
    obs = {src: e.reset(seed=5)[0] for src, e in envs.items()}
    for _ in range(5):
        a = obs["mocap"]["history"][-1]
        steps = {src: e.step(a) for src, e in envs.items()}
        obs = {src: s[0] for src, s in steps.items()}
        np.testing.assert_array_equal(steps["camera"][4]["target_angles"], steps["mocap"][4]["target_angles"])
        assert steps["camera"][1] == pytest.approx(steps["mocap"][1])  # same action, same truth, same reward
    # The arms' pitch, roll and elbow roll agree (the head and the wrist twist are not seen:
    # they come from the converter's neutral pose).
    arms = [2, 3, 5, 7, 8, 10]
    diff = np.abs(obs["camera"]["history"][:, arms] - obs["mocap"]["history"][:, arms])
    assert 0.0 < diff.mean() < 0.15, diff.mean()  # ~0.1 rad: the default detector has 2 px noise
    for e in envs.values():
        e.close()


def test_camera_sourced_env_is_deterministic_per_seed():
    def rollout(seed):
        env = gym.make("hri_envs/PepperMimic-v0", **CAMERA_ENV)
        obs, _ = env.reset(seed=seed)
        trace = [obs["history"].copy()]
        for _ in range(3):
            obs, *_ = env.step(obs["history"][-1])
            trace.append(obs["history"].copy())
        env.close()
        return np.array(trace)

    assert np.array_equal(rollout(1), rollout(1))


def test_draw_keypoints_marks_the_image():
    kp = Keypoints2D(np.tile([[20.0, 30.0], [40.0, 60.0]], (13, 1))[:25], np.r_[0.9, 0.9, np.zeros(23)])
    img = np.zeros((80, 100, 3), np.uint8)
    out = draw_keypoints(img, kp)
    assert out.shape == img.shape and out[30, 20].any() and out[45, 30].any() and not img.any()


@pytest.mark.slow
def test_openpose_live_demo_leaves_no_temporary_folder(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, "examples/openpose_live.py", "--demo", "--demo-frames", "3", "--timeout", "2"],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "14/14 joints in 3D" in proc.stdout
    assert list(tmp_path.iterdir()) == []

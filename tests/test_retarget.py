"""Human3.6M -> Pepper retargeting."""

from __future__ import annotations

import numpy as np
import pytest

from hri_envs import retarget as rt
from hri_envs.robots import pepper_model as pm
from hri_envs.robots.base import CONTROLLED_JOINTS

LO, HI, _ = pm.limits()
J = {n: i for i, n in enumerate(CONTROLLED_JOINTS)}
UPPER, FORE = 0.28, 0.25


def upright_body(n=()):
    """Human3.6M (…, 32, 3) array of an upright person at the origin (suite frame)."""
    j = np.zeros(tuple(n) + (32, 3))
    j[..., 0, :] = [0.0, 0.0, 0.0]
    j[..., 1, :] = [0.0, -0.13, 0.0]
    j[..., 6, :] = [0.0, 0.13, 0.0]
    j[..., 13, :] = [0.0, 0.0, 0.49]
    j[..., 14, :] = [0.0, 0.0, 0.61]
    j[..., 15, :] = [0.0, 0.0, 0.73]
    j[..., 17, :] = [0.0, 0.15, 0.45]
    j[..., 25, :] = [0.0, -0.15, 0.45]
    return j


def human_pose(l_up, l_fore, r_up, r_fore):
    """Person with the given (suite-frame) upper-arm / forearm directions."""
    j = upright_body()
    for (sh, el, wr, th, tt, hd), up, fo in (
        ((17, 18, 19, 20, 21, 22), l_up, l_fore),
        ((25, 26, 27, 28, 29, 30), r_up, r_fore),
    ):
        up = np.asarray(up, float) / np.linalg.norm(up)
        fo = np.asarray(fo, float) / np.linalg.norm(fo)
        j[el] = j[sh] + UPPER * up
        j[wr] = j[el] + FORE * fo
        j[th] = j[tt] = j[wr]  # no thumb information
        j[hd] = j[wr] + 0.1 * fo
    return j


def pepper_to_human(angles):
    """Human3.6M arrays whose torso frame is the identity and whose arm keypoints are
    Pepper's own FK keypoints (thumb tip = Pepper's thumb base)."""
    angles = np.asarray(angles)
    k = pm.arm_keypoints(angles)
    j = upright_body(angles.shape[:-1])
    for side, (sh, el, wr, th, tt, hd) in (("L", (17, 18, 19, 20, 21, 22)), ("R", (25, 26, 27, 28, 29, 30))):
        j[..., sh, :] = k[side + "Shoulder"]
        j[..., el, :] = k[side + "Elbow"]
        j[..., wr, :] = k[side + "Wrist"]
        j[..., th, :] = k[side + "Wrist"]  # as in the exp-map skeleton: thumb base == wrist
        j[..., tt, :] = k[side + "Thumb"]
        j[..., hd, :] = k[side + "Hand"]
    return j


def random_regular_poses(rng, n):
    """Random poses within the limits, roll joints >= 10 deg from 0 and from their limits."""
    a = rng.uniform(LO, HI, size=(n, 12))
    m = np.deg2rad(10.0)
    for name in ("LShoulderRoll", "LElbowRoll", "RShoulderRoll", "RElbowRoll"):
        i = J[name]
        a[:, i] = rng.uniform(LO[i] + m, HI[i] - m, n)
    return a


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


# ----------------------------------------------------------------------------------


def test_round_trip_of_pepper_poses():
    """Pepper FK -> human array -> retarget(mirror=False) recovers every angle."""
    rng = np.random.default_rng(0)
    a = random_regular_poses(rng, 400)
    human = pepper_to_human(a)
    out = rt.retarget(human, head_rotation=pm.head_rotation(a), mirror=False)
    assert out.shape == (400, 12)
    np.testing.assert_allclose(out, a, atol=1e-6)
    # without a head rotation: yaw 0, arms unchanged
    out2 = rt.retarget(human, mirror=False)
    np.testing.assert_allclose(out2[:, 0], 0.0)
    np.testing.assert_allclose(out2[:, 2:], a[:, 2:], atol=1e-6)


def test_invariant_to_global_pose_of_the_person():
    rng = np.random.default_rng(1)
    a = random_regular_poses(rng, 50)
    human = pepper_to_human(a)
    head = pm.head_rotation(a)
    R = random_rotation(rng)
    moved = human @ R.T + np.array([1.0, -2.0, 0.3])
    out = rt.retarget(moved, head_rotation=R @ head, mirror=False)
    np.testing.assert_allclose(out, a, atol=1e-6)


def test_limb_directions_match_after_retarget():
    rng = np.random.default_rng(2)
    a = random_regular_poses(rng, 100)
    human = pepper_to_human(a)
    for mirror in (False, True):
        dirs = rt.human_limb_directions(human, mirror=mirror)
        out = rt.retarget(human, mirror=mirror)
        np.testing.assert_allclose(pm.limb_directions(out), dirs, atol=1e-6)
    # mirror layout: robot-L entries are the person's right arm reflected
    d_m = rt.human_limb_directions(human, mirror=True)
    d_s = rt.human_limb_directions(human, mirror=False)
    np.testing.assert_allclose(d_m[:, 0:2], d_s[:, 2:4] * [1, -1, 1])
    np.testing.assert_allclose(d_m[:, 2:4], d_s[:, 0:2] * [1, -1, 1])


def test_right_arm_sideways_mirrors_to_left_shoulder_roll():
    down = [0, 0, -1]
    pose = human_pose(down, down, [0, -1, 0], [0, -1, 0])  # person's right arm out to the side
    a = rt.retarget(pose)  # mirror=True
    # the 0.015 m elbow offset turns Pepper's shoulder->elbow line 4.7 deg ahead of the bicep
    # axis, so a sideways upper arm is LShoulderRoll = pi/2 - 0.0825 = 1.489 (limit 1.562)
    assert a[J["LShoulderRoll"]] == pytest.approx(1.4883, abs=0.01)
    assert a[J["LShoulderRoll"]] > HI[J["LShoulderRoll"]] - 0.1
    assert abs(a[J["LShoulderPitch"]]) < 0.1  # singular pose: neutral pitch (forward)
    d = pm.limb_directions(a)
    np.testing.assert_allclose(d[0], [0, 1, 0], atol=2e-3)
    np.testing.assert_allclose(d[1], [0, 1, 0], atol=2e-3)
    # the right arm hangs: RShoulderRoll at its adducted limit, not raised
    assert a[J["RShoulderRoll"]] > -0.05
    # same side without mirroring: Pepper's RIGHT arm goes out
    b = rt.retarget(pose, mirror=False)
    assert b[J["RShoulderRoll"]] == pytest.approx(-1.4883, abs=0.01)
    assert b[J["LShoulderRoll"]] < 0.05


@pytest.mark.parametrize("direction,pitch", [([0, 0, -1], np.pi / 2), ([1, 0, 0], 0.0), ([0, 0, 1], -np.pi / 2)])
def test_shoulder_pitch_of_straight_arms(direction, pitch):
    pose = human_pose(direction, direction, direction, direction)
    for mirror in (True, False):
        a = rt.retarget(pose, mirror=mirror)
        assert a[J["LShoulderPitch"]] == pytest.approx(pitch, abs=0.05)
        assert a[J["RShoulderPitch"]] == pytest.approx(pitch, abs=0.05)
        # ShoulderRoll at (or next to) its adducted limit
        assert abs(a[J["LShoulderRoll"]]) < 0.05 and abs(a[J["RShoulderRoll"]]) < 0.05
        # forearm exactly in line with the person's straight arm (the kink is compensated)
        d = pm.limb_directions(a)
        for k in (1, 3):
            assert np.degrees(np.arccos(np.clip(d[k] @ direction, -1, 1))) < 0.5


def test_elbow_bent_90_degrees():
    pose = human_pose([0, 0, -1], [1, 0, 0], [0, 0, -1], [1, 0, 0])  # forearms forward
    a = rt.retarget(pose)
    # |ElbowRoll| = pi/2 - 9 deg: the ElbowYaw frame is pitched -9 deg
    assert abs(a[J["LElbowRoll"]]) == pytest.approx(np.pi / 2 - np.radians(9.0), abs=0.02)
    assert abs(a[J["RElbowRoll"]]) == pytest.approx(np.pi / 2 - np.radians(9.0), abs=0.02)
    assert abs(a[J["LElbowRoll"]]) > 1.35
    assert a[J["LElbowRoll"]] < 0 < a[J["RElbowRoll"]]  # flexion signs
    d = pm.limb_directions(a)
    np.testing.assert_allclose(d[1], [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(d[3], [1, 0, 0], atol=1e-6)
    # forearm across the chest (medial) with the upper arm forward: ElbowRoll ~ limit
    pose = human_pose([1, 0, 0], [0, -1, 0], [1, 0, 0], [0, 1, 0])
    b = rt.retarget(pose, mirror=False)
    assert b[J["LElbowRoll"]] < -1.45 and b[J["RElbowRoll"]] > 1.45


def test_mirror_swaps_sides_and_signs():
    rng = np.random.default_rng(3)
    human = pepper_to_human(rng.uniform(LO, HI, size=(200, 12)))
    human += rng.normal(scale=0.03, size=human.shape)  # not exactly Pepper-shaped
    heads = np.stack([random_rotation(rng) for _ in range(200)])
    a = rt.retarget(human, head_rotation=heads, mirror=True)
    b = rt.retarget(human, head_rotation=heads, mirror=False)
    np.testing.assert_allclose(a, rt.mirror_angles(b), atol=1e-9)
    np.testing.assert_allclose(rt.mirror_angles(rt.mirror_angles(b)), b)
    # explicit: mirror negates ShoulderRoll/ElbowYaw/ElbowRoll/WristYaw/HeadYaw, keeps pitches
    assert a[0, J["LShoulderPitch"]] == pytest.approx(b[0, J["RShoulderPitch"]])
    assert a[0, J["LShoulderRoll"]] == pytest.approx(-b[0, J["RShoulderRoll"]])
    assert a[0, J["HeadYaw"]] == pytest.approx(-b[0, J["HeadYaw"]])


def test_head_angles():
    pose = human_pose([0, 0, -1], [0, 0, -1], [0, 0, -1], [0, 0, -1])
    look_left_down = rot_z(0.5) @ rot_y(0.3)  # face x axis: 0.5 rad to the left, 0.3 rad down
    a = rt.retarget(pose, head_rotation=look_left_down, mirror=False)
    assert a[J["HeadYaw"]] == pytest.approx(0.5, abs=1e-9)
    assert a[J["HeadPitch"]] == pytest.approx(0.3, abs=1e-9)
    m = rt.retarget(pose, head_rotation=look_left_down)
    assert m[J["HeadYaw"]] == pytest.approx(-0.5, abs=1e-9)  # mirrored: Pepper looks to its right
    # clamped to the limits
    c = rt.retarget(pose, head_rotation=rot_z(2.9) @ rot_y(1.0), mirror=False)
    assert c[J["HeadYaw"]] == pytest.approx(HI[0]) and c[J["HeadPitch"]] == pytest.approx(HI[1])
    # no head rotation: pitch from the neck tilt (head top forward = looking down)
    tilted = pose.copy()
    tilted[15] = tilted[13] + 0.24 * np.array([np.sin(0.25), 0.0, np.cos(0.25)])
    t = rt.retarget(tilted)
    assert t[J["HeadYaw"]] == 0.0
    assert t[J["HeadPitch"]] == pytest.approx(0.25, abs=1e-9)


def test_hanging_arm_flexion_sweep_is_continuous():
    """A hanging arm flexing 0..90 deg: the targets move smoothly and the directions
    stay within a few degrees (the straight arm is where Pepper's elbow kink matters)."""
    th = np.radians(np.linspace(0.0, 90.0, 361))
    up = np.array([0.0, 0.0, -1.0])
    poses = np.stack([human_pose(up, [np.sin(t), 0.0, -np.cos(t)], up, [np.sin(t), 0.0, -np.cos(t)]) for t in th])
    a = rt.retarget(poses)
    step = np.abs(np.diff(a, axis=0)).max()
    assert step < 0.15  # per 0.25 deg of human motion
    err = np.degrees(np.arccos(np.clip(np.sum(pm.limb_directions(a) * rt.human_limb_directions(poses), -1), -1, 1)))
    assert err[:, [1, 3]].max() < 3.0
    assert err[:, [0, 2]].max() < 5.5  # a vertical upper arm is 5.2 deg out of reach
    np.testing.assert_allclose(err[th > np.radians(25.0)][:, [1, 3]], 0.0, atol=1e-5)


def test_sideways_arm_sweep_through_the_singular_direction():
    """Upper arm swept through the shoulder-pitch axis (+-y) with the elbow bent forward:
    continuous targets, small direction errors."""
    ang = np.radians(np.linspace(-20.0, 20.0, 161))  # elevation of the upper arm
    poses = []
    for e in ang:
        up = np.array([0.0, -np.cos(e), np.sin(e)])  # person's right arm, sideways
        poses.append(human_pose([0, 0, -1], [0, 0, -1], up, [1.0, 0.0, 0.0]))
    poses = np.stack(poses)
    a = rt.retarget(poses)
    assert np.abs(np.diff(a, axis=0)).max() < 0.15  # per 0.25 deg of human motion
    err = np.degrees(np.arccos(np.clip(np.sum(pm.limb_directions(a) * rt.human_limb_directions(poses), -1), -1, 1)))
    below = ang < -np.radians(6.0)
    np.testing.assert_allclose(err[below][:, :2], 0.0, atol=1e-5)  # exact below the singular cone
    assert err[:, 0].max() < 3.0
    # above horizontal the forearm needs ElbowRoll beyond -89.5 deg (the -9 deg elbow pitch):
    # ~9.5 deg forearm error rather than a jump to the other shoulder branch
    assert err[:, 1].max() < 10.0


def test_garbage_is_finite_and_within_limits():
    rng = np.random.default_rng(4)
    garbage = rng.normal(scale=0.5, size=(500, 32, 3))
    garbage[:10] = 0.0  # fully degenerate
    garbage[10:20, 13] = garbage[10:20, 0]  # zero-length spine
    garbage[20:30, 1] = garbage[20:30, 6]  # coincident hips
    garbage[30:35, 18] = np.nan
    heads = rng.normal(size=(500, 3, 3))
    for head in (None, heads):
        for mirror in (True, False):
            a = rt.retarget(garbage, head_rotation=head, mirror=mirror)
            assert a.shape == (500, 12)
            assert np.all(np.isfinite(a))
            assert np.all(a >= LO) and np.all(a <= HI)


def test_vectorised_over_leading_dimensions():
    rng = np.random.default_rng(5)
    human = pepper_to_human(random_regular_poses(rng, 6)).reshape(2, 3, 32, 3)
    a = rt.retarget(human)
    assert a.shape == (2, 3, 12)
    single = np.stack([rt.retarget(h) for h in human.reshape(6, 32, 3)]).reshape(2, 3, 12)
    np.testing.assert_allclose(a, single, atol=1e-12)
    assert rt.human_limb_directions(human).shape == (2, 3, 4, 3)
    assert rt.human_torso_frame(human).shape == (2, 3, 3, 3)


def test_batched_solver_equals_per_frame_and_per_arm():
    """The vectorised solver (all frames, both arms and both ShoulderRoll branches at once)
    equals frame-by-frame calls and the single-arm solve_arm, also on singular, sideways,
    degenerate and garbage inputs."""
    rng = np.random.default_rng(8)
    n = 40
    human = pepper_to_human(random_regular_poses(rng, n)) + rng.normal(scale=0.03, size=(n, 32, 3))
    human[:4] = rng.normal(scale=0.5, size=(4, 32, 3))  # garbage
    human[4] = 0.0  # fully degenerate
    human[5, 13] = human[5, 0]  # zero-length spine
    human[6, 1] = human[6, 6]  # coincident hips
    human[7] = human_pose([0, 1, 0], [0, 1, 0.05], [0, -1, 0.02], [1, 0, 0])  # sideways (singular)
    human[8] = human_pose([0, 0, -1], [0, 0, -1], [1, 0, 0], [1, 0, 0])  # straight arms
    heads = np.stack([random_rotation(rng) for _ in range(n)])
    for head in (None, heads):
        for mirror in (True, False):
            batch = rt.retarget(human, head_rotation=head, mirror=mirror)
            single = np.stack(
                [rt.retarget(human[k], None if head is None else head[k], mirror=mirror) for k in range(n)]
            )
            np.testing.assert_allclose(batch, single, atol=1e-12)

    def unit(v):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)

    dirs = unit(rng.normal(size=(n, 4, 3)))
    dirs[:10, 0] = unit([0.0, 1.0, 0.0] + rng.normal(scale=0.05, size=(10, 3)))  # near the pitch axis
    dirs[10:20, 2] = unit([0.0, -1.0, 0.0] + rng.normal(scale=0.05, size=(10, 3)))
    dirs[20, 1] = 0.0
    thumbs = rng.normal(size=(n, 2, 3))
    thumbs[::5] = 0.0
    full = rt.retarget_from_directions(dirs, thumbs)
    left = rt.solve_arm("L", dirs[:, 0], dirs[:, 1], thumbs[:, 0])
    right = rt.solve_arm("R", dirs[:, 2], dirs[:, 3], thumbs[:, 1])
    np.testing.assert_allclose(full[:, 2:7], left, atol=1e-12)
    np.testing.assert_allclose(full[:, 7:], right, atol=1e-12)
    for k in range(0, n, 7):
        np.testing.assert_allclose(rt.solve_arm("L", dirs[k, 0], dirs[k, 1], thumbs[k, 0]), left[k], atol=1e-12)
    np.testing.assert_allclose(
        rt.retarget_from_directions(dirs)[:, 2:7], rt.solve_arm("L", dirs[:, 0], dirs[:, 1]), atol=1e-12
    )


def test_solver_constants_are_frozen_dataclasses():
    import dataclasses

    from hri_envs.retarget import solver_constants as sc

    assert dataclasses.is_dataclass(sc.SolverThresholds) and dataclasses.is_dataclass(sc.ArmConstants)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rt.THRESHOLDS.shoulder_singular = 0.2
    k = sc.arm_constants("LR", 3)
    assert k is sc.arm_constants("LR", 3)  # cached
    with pytest.raises(dataclasses.FrozenInstanceError):
        k.bicep_x = k.bicep_y
    assert k.bicep_x.shape == (2 * 2 * 3,) and not k.bicep_x.flags.writeable  # shared: read-only
    # (branch, arm, frame) layout: the left arm's constants first in each branch, then the right's
    assert np.all(k.flexion_sign.reshape(2, 2, 3) == np.array([-1.0, 1.0])[None, :, None])
    lo, hi = rt.joint_limits()
    np.testing.assert_array_equal(
        k.shoulder_roll_hi.reshape(2, 2, 3)[0, :, 0], hi[[J["LShoulderRoll"], J["RShoulderRoll"]]]
    )


def test_human_joints_are_the_skeleton_joints():
    """The retargeting reads the Human3.6M joints it documents, by the skeleton's names."""
    from hri_envs.motion import skeleton as sk

    names = {
        sk.L_SHOULDER: "LeftArm",
        sk.L_ELBOW: "LeftForeArm",
        sk.L_WRIST: "LeftHand",
        sk.L_THUMB: "LeftHandThumb",
        sk.L_THUMB_TIP: "LeftThumbSite",
        sk.R_SHOULDER: "RightArm",
        sk.R_ELBOW: "RightForeArm",
        sk.R_WRIST: "RightHand",
        sk.R_THUMB: "RightHandThumb",
        sk.R_THUMB_TIP: "RightThumbSite",
        sk.PELVIS: "Hips",
        sk.R_HIP: "RightUpLeg",
        sk.L_HIP: "LeftUpLeg",
        sk.THORAX: "Neck",
        sk.HEAD_TOP: "HeadSite",
    }
    for index, name in names.items():
        assert sk.JOINT_NAMES[index] == name
    # the thumb tip (not the base) gives WristYaw when it is away from the wrist
    rng = np.random.default_rng(9)
    a = random_regular_poses(rng, 20)
    human = pepper_to_human(a)
    moved_base = human.copy()
    moved_base[:, [sk.L_THUMB, sk.R_THUMB]] += 0.05
    np.testing.assert_array_equal(rt.retarget(moved_base, mirror=False), rt.retarget(human, mirror=False))

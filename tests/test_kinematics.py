import numpy as np

from hri_envs.motion import forward_kinematics, in_place_joints, skeleton as sk


def test_bone_lengths_equal_offsets_in_every_frame():
    rng = np.random.default_rng(0)
    angles = rng.normal(scale=1.0, size=(64, 99))
    pos = forward_kinematics(angles)
    assert pos.shape == (64, 32, 3)
    for i, p in enumerate(sk.PARENTS):
        if p < 0:
            continue
        lengths = np.linalg.norm(pos[:, i] - pos[:, p], axis=-1)
        assert np.allclose(lengths, sk.BONE_LENGTHS_M[i], atol=1e-9), sk.JOINT_NAMES[i]


def test_rest_pose_geometry():
    pos = forward_kinematics(np.zeros(99))
    assert pos.shape == (32, 3)
    assert pos[sk.L_HIP, 1] > 0 > pos[sk.R_HIP, 1]  # left leg at +y
    assert pos[sk.L_TOE, 0] > pos[sk.L_ANKLE, 0]  # toes ahead of the ankles
    assert pos[sk.R_TOE, 0] > pos[sk.R_ANKLE, 0]
    assert pos[sk.HEAD, 2] > pos[sk.PELVIS, 2] + 0.5  # head above the pelvis
    assert np.isclose(pos[sk.HEAD_TOP, 2] - pos[sk.L_ANKLE, 2] + 0, 0.7267 + 0.8971, atol=1e-3)


def test_rotations_returned_are_identity_at_rest_and_orthonormal():
    pos, rots = forward_kinematics(np.zeros((2, 99)), return_rotations=True)
    assert rots.shape == (2, 32, 3, 3)
    assert np.allclose(rots, np.eye(3))
    rng = np.random.default_rng(1)
    _, rots = forward_kinematics(rng.normal(size=(5, 99)), return_rotations=True)
    assert np.allclose(rots @ np.swapaxes(rots, -1, -2), np.eye(3), atol=1e-6)


def test_rotations_agree_with_positions():
    # Q_parent @ offset_child == p_child - p_parent: the returned rotations are the ones FK used.
    rng = np.random.default_rng(4)
    pos, rots = forward_kinematics(rng.normal(size=(6, 99)), return_rotations=True)
    for i, p in enumerate(sk.PARENTS):
        if p >= 0:
            assert np.allclose(np.einsum("tij,j->ti", rots[:, p], sk.OFFSETS_M[i]), pos[:, i] - pos[:, p], atol=1e-9)
    # Row-vector convention: a positive exp-map about the data frame's up axis (y_data) turns
    # the head to the subject's RIGHT; column 0 of the head's Q is where the face points.
    angles = np.zeros(99)
    angles[sk.exp_map_columns(sk.HEAD)] = [0.0, np.pi / 2, 0.0]
    _, rots = forward_kinematics(angles, return_rotations=True)
    assert np.allclose(rots[sk.HEAD][:, 0], [0.0, -1.0, 0.0], atol=1e-6)


def test_real_frame_left_right_and_upright(h36m_dir):
    from hri_envs.motion import H36MDataset

    ds = H36MDataset(h36m_dir, subjects=[1], actions=["walking"], warn_missing=False)
    raw = ds.array(1, "walking", 1)
    pos = forward_kinematics(raw[0])
    # The skeleton JSON's check values (frame 0 of S1/walking_1).
    assert np.allclose(pos[sk.L_WRIST], [0.0408, 0.2418, -0.0819], atol=1e-3)
    assert np.allclose(pos[sk.R_SHOULDER], [-0.1987, -0.1598, 0.3587], atol=1e-3)
    for left, right in [(17, 25), (19, 27), (6, 1)]:
        assert pos[left, 1] > pos[right, 1]
    # Real frames lean with the root at identity (10-27 deg); in_place_joints stands them up.
    clip = ds.clip(1, "walking", 1)
    joints = in_place_joints(clip.angles)
    spine = joints[:, sk.THORAX] - joints[:, sk.PELVIS]
    lean = np.degrees(np.arccos(spine[:, 2] / np.linalg.norm(spine, axis=1)))
    assert lean.mean() < 10.0
    height = joints[:, sk.HEAD_TOP, 2]
    assert 1.4 < np.median(height) < 1.8  # a plausible standing height, feet on the floor
    assert np.allclose(joints[:, list(sk.FOOT_JOINTS), 2].min(axis=1), 0.0)

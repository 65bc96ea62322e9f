"""The One Euro filter (lag on a step, jitter removed), lost joints, and one detector per env."""

import numpy as np
import pytest

from hri_envs.motion import in_place_joints, synthetic_clip
from hri_envs.perception import OneEuroFilter, PerceptionPipeline, PinholeCamera
from hri_envs.perception.keypoints import NUM_KEYPOINTS, Keypoints2D, Keypoints3D, h36m_to_body25


def _run(f, signal):
    return np.array([f(x)[:, 0] for x in signal])


def test_the_filter_follows_a_step_within_a_bounded_lag():
    f = OneEuroFilter()
    step = np.zeros((50, 1, 3))
    step[10:, :, 0] = 0.3  # a 30 cm jump at frame 10 (a fast arm)
    out = _run(f, step)
    assert np.all(out[:10] == 0.0)
    reached = np.argmax(out[10:] >= 0.9 * 0.3)
    assert 1 <= reached <= 3, reached  # 90 % of the step within 3 frames (120 ms at 25 Hz)
    assert abs(out[-1] - 0.3) < 1e-3  # and no offset left
    assert np.all(np.diff(out[10:]) >= -1e-12)  # no overshoot back


def test_the_filter_removes_most_of_the_jitter_of_a_still_joint():
    rng = np.random.default_rng(0)
    noisy = 1.0 + rng.normal(0.0, 0.01, (400, 1, 3))  # 1 cm keypoint jitter
    out = _run(OneEuroFilter(), noisy)[50:]
    ratio = np.std(out) / np.std(noisy[50:, :, 0])
    assert ratio < 0.6, ratio  # measured: 0.55 at the defaults
    # a stiffer setting smooths more; min_cutoff is the knob
    assert np.std(_run(OneEuroFilter(min_cutoff=0.5), noisy)[50:]) < np.std(out)


def test_a_lost_point_stays_lost_and_restarts_after_a_gap():
    f = OneEuroFilter(max_gap=2)
    pts = np.zeros((2, 3))
    f(pts)
    lost = pts.copy()
    lost[1] = np.nan
    out = f(lost)
    assert np.all(np.isnan(out[1])) and np.all(np.isfinite(out[0]))
    for _ in range(5):
        f(lost)
    back = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    np.testing.assert_allclose(f(back)[1], 1.0)  # a long gap: starts at the new value


def test_bad_filter_settings_are_refused():
    with pytest.raises(ValueError, match="min_cutoff"):
        OneEuroFilter(min_cutoff=0.0)
    with pytest.raises(ValueError, match="beta"):
        OneEuroFilter(beta=-1.0)
    with pytest.raises(TypeError, match="one_euro"):
        PerceptionPipeline(PinholeCamera.from_pepper(), one_euro=0.5)


def test_lost_joints_never_give_a_non_finite_or_out_of_range_frame():
    from hri_envs.envs.representation import EXPMAP_BOUND

    cam = PinholeCamera.from_pepper()
    pipe = PerceptionPipeline(cam)
    rng = np.random.default_rng(1)
    joints = in_place_joints(synthetic_clip("waving", seed=0).angles)
    world = joints @ np.diag([-1.0, -1.0, 1.0]).T + np.array([3.25, 0.0, 0.0])
    for t, frame_joints in enumerate(world[:120]):
        pts = h36m_to_body25(frame_joints)
        conf = np.where(np.isfinite(pts).all(1), 0.9, 0.0)
        lost = rng.random(NUM_KEYPOINTS) < (0.9 if 40 <= t < 60 else 0.3)  # whole stretches lost
        conf[lost] = 0.0
        if t % 17 == 0:
            conf[:] = 0.0  # nobody at all
        pts = np.where(conf[:, None] > 0, pts, np.nan)
        frame = pipe.converter(pipe._smooth(Keypoints3D(pts, conf, person=bool(conf.any())))).frame
        assert np.all(np.isfinite(frame)), t
        assert np.all(np.abs(frame[6:]) <= EXPMAP_BOUND), t


def test_the_detector_is_built_once_per_env():
    pytest.importorskip("mediapipe")
    import gymnasium as gym

    import hri_envs  # noqa: F401

    env = gym.make(
        "hri_envs/PepperMimic-v0",
        observation_source="camera",
        detector="blazepose",
        episode_steps=2,
        history_len=2,
        predictor_history_len=2,
    )
    try:
        env.reset(seed=0)
        detector = env.unwrapped.engine.sight.perception.detector
        for seed in (1, 2):
            env.reset(seed=seed)
            assert env.unwrapped.engine.sight.perception.detector is detector
        assert detector.builds == 1  # mediapipe's graph was never restarted
    finally:
        env.close()


def test_a_keypoint_that_jumps_is_held_and_a_moved_one_is_accepted_later():
    from hri_envs.perception.pipeline import JUMP_MEMORY, MAX_JUMP

    cam = PinholeCamera.from_pepper()
    pipe = PerceptionPipeline(cam)
    xy = np.full((NUM_KEYPOINTS, 2), 100.0)
    conf = np.full(NUM_KEYPOINTS, 0.9)
    limit = MAX_JUMP * cam.width  # 25 px at 320
    assert pipe._gate_jumps(Keypoints2D(xy, conf)).confidence[4] == 0.9
    moved = xy.copy()
    moved[4] += (0.8 * limit, 0.0)  # fast but plausible: kept
    assert pipe._gate_jumps(Keypoints2D(moved, conf)).confidence[4] == 0.9
    glitch = moved.copy()
    glitch[4] += (10.0 * limit, 0.0)  # a wrist put on the other arm: not found this frame
    out = pipe._gate_jumps(Keypoints2D(glitch, conf))
    assert out.confidence[4] == 0.0 and np.all(out.confidence[:4] == 0.9)
    for _ in range(JUMP_MEMORY - 1):  # it stays there: still refused while its last place is fresh
        assert pipe._gate_jumps(Keypoints2D(glitch, conf)).confidence[4] == 0.0
    assert pipe._gate_jumps(Keypoints2D(glitch, conf)).confidence[4] == 0.9  # then accepted
    assert PerceptionPipeline(cam, max_jump=None)._gate_jumps(Keypoints2D(glitch, conf)) is not None
    with pytest.raises(ValueError, match="max_jump"):
        PerceptionPipeline(cam, max_jump=0.0)

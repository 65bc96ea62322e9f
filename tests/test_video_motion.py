"""A video as the person (``VideoMotion``, ``motion="video"``): a rendered Human3.6M clip
written as a video, read back through BlazePose, compared with the clip's truth; and the
errors for what cannot be read."""

from __future__ import annotations

import numpy as np
import pytest

from hri_envs.motion import skeleton as sk

cv2 = pytest.importorskip("cv2", reason="OpenCV (the 'pose' extra) is not installed")
pytest.importorskip("mediapipe", reason="the 'pose' extra (mediapipe) is not installed")

FRAMES = 40
#: Joints compared: hips, knees, ankles, thorax, shoulders, elbows, wrists.
COMPARED = [1, 2, 3, 6, 7, 8, 13, 17, 18, 19, 25, 26, 27]


def _aligned_error(est: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(T, J) errors (m) after the best rotation about the pelvis, per frame (a video has no
    world frame: only the pose is compared)."""
    out = []
    for e, t in zip(est, truth):
        a, b = e[COMPARED] - e[0], t[COMPARED] - t[0]
        u, _, vt = np.linalg.svd(a.T @ b)
        d = np.sign(np.linalg.det(u @ vt))
        R = u @ np.diag([1.0, 1.0, d]) @ vt
        out.append(np.linalg.norm(a @ R - b, axis=1))
    return np.array(out)


def _write_video(path, poses, width=320, height=360) -> None:
    from hri_envs.perception.video import VideoWriter
    from hri_envs.sim.scene import Scene

    scene = Scene(distance=2.0)
    writer = VideoWriter(path)
    try:
        for joints in poses:
            scene.set_person(joints)
            writer.write(scene.render(2 * width, height)[:, width:])  # the person, seen from the robot
    finally:
        writer.close()
        scene.close()


@pytest.fixture(scope="module")
def h36m_video(tmp_path_factory):
    import os
    from pathlib import Path

    raw = os.environ.get("HRI_H36M_DIR")
    if not raw or not Path(raw).is_dir():
        pytest.skip("HRI_H36M_DIR is not set: the real Human3.6M recordings are not available here")
    from hri_envs.motion import H36MDataset, in_place_joints

    clip = H36MDataset(raw, subjects=[11], actions=["directions"]).clip(11, "directions", 1)[200 : 200 + FRAMES]
    path = tmp_path_factory.mktemp("video") / "s11_directions.mp4"
    truth = in_place_joints(clip.angles)
    _write_video(path, truth)
    return path, truth


@pytest.mark.slow
def test_a_rendered_h36m_clip_read_back_from_video(h36m_video):
    from hri_envs.motion import in_place_joints
    from hri_envs.perception.conversion import NEUTRAL_FRAME
    from hri_envs.perception.video import VideoMotion

    path, truth = h36m_video
    motion = VideoMotion(path)
    clip = motion.clip
    assert len(clip) == FRAMES and motion.found.all()
    assert clip.source == f"video:{path}"
    est = in_place_joints(clip.angles)
    err = _aligned_error(est, truth) * 1000.0
    # standing still (the converter's neutral pose) as the baseline the video must beat
    neutral = in_place_joints(np.repeat(NEUTRAL_FRAME[None], FRAMES, 0))
    base = _aligned_error(neutral, truth) * 1000.0
    body = [COMPARED.index(j) for j in (1, 2, 3, 6, 7, 8, 13, 17, 25)]  # legs, thorax, shoulders
    print(
        f"video -> clip: {err.mean():.0f} mm aligned (legs and trunk {err[:, body].mean():.0f}); neutral {base.mean():.0f}"
    )
    # Measured with the learned lifter (the default) 74 mm (legs and trunk 39, neutral 139);
    # on this one clip from a camera looking down BlazePose's world landmarks give 60 (legs
    # and trunk 53) and the bone lengths 122.
    assert err.mean() < 100.0 and err.mean() < 0.75 * base.mean()
    assert err[:, body].mean() < 55.0
    # left and right the right way round: the left wrist is on the person's left
    left = lambda J: np.einsum("tj,tj->t", J[:, sk.L_WRIST] - J[:, sk.R_WRIST], J[:, sk.L_HIP] - J[:, sk.R_HIP])
    assert np.mean(np.sign(left(est)) == np.sign(left(truth))) > 0.9
    # held to an episode's length: the last pose, still
    longer = motion.sample(np.random.default_rng(0), FRAMES + 10)
    assert len(longer) == FRAMES + 10
    np.testing.assert_array_equal(longer.angles[-1, 6:], clip.angles[-1, 6:])
    assert not longer.angles[FRAMES:, :6].any()
    with pytest.raises(ValueError, match="hold=True"):
        VideoMotion(path, hold=False).sample(np.random.default_rng(0), FRAMES + 1)


@pytest.mark.slow
def test_a_video_drives_pepper_in_an_env(h36m_video):
    import gymnasium as gym

    import hri_envs  # noqa: F401
    from agents import RetargetAgent

    path, _ = h36m_video
    env = gym.make("hri_envs/PepperMimic-v0", motion="video", data_dir=str(path), episode_steps=20)
    try:
        obs, _ = env.reset(seed=0)
        agent = RetargetAgent(env)
        rewards = []
        for _ in range(20):
            obs, r, *_ = env.step(agent.predict(obs)[0])
            rewards.append(r)
    finally:
        env.close()
    assert env.unwrapped.engine.clips[0].source.startswith("video:")
    assert np.mean(rewards) > 0.8  # the robot follows the person from the video


def test_unreadable_sources_are_one_line_errors(tmp_path):
    import gymnasium as gym

    import hri_envs  # noqa: F401
    from hri_envs.perception.video import NoPersonError, VideoMotion, VideoSourceError, VideoWriter, open_video

    with pytest.raises(FileNotFoundError, match="video '.*nope.mp4' does not exist"):
        VideoMotion(tmp_path / "nope.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video at all" * 100)
    with pytest.raises(VideoSourceError, match="junk.mp4"):
        open_video(junk)
    with pytest.raises(VideoSourceError, match="no webcam at index 97"):
        open_video(97)
    with pytest.raises(ValueError, match="needs max_frames"):
        VideoMotion(0)
    empty = tmp_path / "empty_room.mp4"
    writer = VideoWriter(empty)
    for i in range(10):
        writer.write(np.full((240, 320, 3), 90 + i, np.uint8))
    writer.close()
    with pytest.raises(NoPersonError, match="no person found in any of the 10 frames of video '.*empty_room.mp4'"):
        _ = VideoMotion(empty).clip  # the property reads the video
    with pytest.raises(ValueError, match="motion='video' needs data_dir"):
        gym.make("hri_envs/PepperMimic-v0", motion="video")
    with pytest.raises(FileNotFoundError, match="missing.mp4"):
        gym.make("hri_envs/PepperMimic-v0", motion="video", data_dir=str(tmp_path / "missing.mp4"))


def test_a_directory_and_an_empty_file_each_have_their_own_message(tmp_path):
    from hri_envs.perception.video import VideoMotion, VideoSourceError, open_video

    folder = tmp_path / "clips"
    folder.mkdir()
    with pytest.raises(VideoSourceError, match=r"^video '.*clips' is a directory, not a video file$"):
        VideoMotion(folder)
    with pytest.raises(VideoSourceError, match="is a directory"):
        open_video(folder)
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    with pytest.raises(VideoSourceError, match=r"^video '.*empty.mp4' is an empty file \(0 bytes\)$"):
        VideoMotion(empty)
    with pytest.raises(VideoSourceError, match="empty file"):
        open_video(empty)


def test_a_missing_webcam_prints_only_the_projects_line():
    import subprocess
    import sys

    code = (
        "from hri_envs.perception.video import open_video, VideoSourceError\n"
        "try:\n    open_video(7)\nexcept VideoSourceError as e:\n    print(e)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    lines = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    assert lines == ["no webcam at index 7 (OpenCV could not open /dev/video7)"], lines

import numpy as np
import pytest

from hri_envs.motion import MotionClip, in_place_joints, integrate_root


def test_downsample_keeps_even_frames_of_the_joints():
    angles = np.arange(11 * 99, dtype=np.float64).reshape(11, 99) * 1e-3
    clip = MotionClip(angles, fps=50, action="walking")
    half = clip.downsample()
    assert half.fps == 25 and len(half) == 6
    assert np.array_equal(half.angles[:, 6:], angles[[0, 2, 4, 6, 8, 10], 6:].astype(np.float32))
    assert half.angles.dtype == np.float32


def _walking_increments(n: int, seed: int = 0) -> np.ndarray:
    """A 50 Hz clip that walks and turns: about 18 mm forward and a few mrad of turn a frame."""
    rng = np.random.default_rng(seed)
    # Joints: a fixed pose swinging slowly (real joints are smooth at 50 Hz).
    phase = 2 * np.pi * np.arange(n)[:, None] / 50.0
    angles = rng.normal(scale=0.2, size=(1, 99)) * (1.0 + 0.3 * np.sin(phase + rng.uniform(0, 6, size=(1, 99))))
    angles[:, 0:3] = [0.0, 0.0, 18.0] + rng.normal(scale=4.0, size=(n, 3))
    angles[:, 3:6] = [0.0, 0.006, 0.0] + rng.normal(scale=0.01, size=(n, 3))
    return angles


@pytest.mark.parametrize("factor", [2, 3])
def test_downsample_keeps_the_root_path(factor):
    angles = _walking_increments(101)
    full = MotionClip(angles, fps=50)
    rot_full, pos_full = integrate_root(full.angles)
    rot_half, pos_half = integrate_root(full.downsample(factor).angles)
    # The path and heading at the kept frames equal the full-rate integration's ...
    np.testing.assert_allclose(pos_half, pos_full[::factor], atol=2e-5)
    np.testing.assert_allclose(rot_half, rot_full[::factor], atol=1e-5)
    # ... where taking every factor-th row alone walks a 1/factor of the distance.
    _, pos_rows = integrate_root(full.angles[::factor])
    walked = np.linalg.norm(pos_full[-1] - pos_full[0])
    assert walked > 1.5 and np.linalg.norm(pos_rows[-1] - pos_rows[0]) < walked / factor * 1.2


def test_downsampled_actor_equals_the_full_rate_actor_at_kept_frames():
    angles = _walking_increments(81, seed=1)
    full = MotionClip(angles, fps=50)
    # Within 3 mm: the upright direction is estimated from the kept frames only.
    assert np.abs(full.downsample().positions() - full.positions()[::2]).max() < 3e-3
    # Dropping the rows between (the old downsampling) moved the actor by up to 14 cm here.
    assert np.abs(in_place_joints(full.angles[::2]) - full.positions()[::2]).max() > 0.05


def test_downsample_keeps_the_h36m_path(h36m_dir):
    from hri_envs.motion import H36MDataset

    ds = H36MDataset(h36m_dir, subjects=[11], actions=["walking"], subactions=[1])
    raw = ds.array(11, "walking", 1)
    _, pos_full = integrate_root(raw)
    _, pos_clip = integrate_root(ds.clip(11, "walking", 1).angles)
    np.testing.assert_allclose(pos_clip, pos_full[::2], atol=1e-3)
    speed = np.linalg.norm(np.diff(pos_clip[:, :2], axis=0), axis=1).mean() * 25
    assert 0.85 < speed < 1.0  # S11 walking: 0.93 m/s (the row-dropping path read 0.46)


def test_slicing_is_cheap_and_keeps_metadata():
    clip = MotionClip(np.zeros((100, 99), np.float32), fps=25, action="eating", subject=11, subaction=2, source="x")
    part = clip[10:60]
    assert len(part) == 50 and part.action == "eating" and part.subject == 11 and part.subaction == 2
    assert np.shares_memory(part.angles, clip.angles)
    assert part.duration == pytest.approx(2.0)


def test_bad_shape_names_the_clip():
    with pytest.raises(ValueError, match="bad.*\\(T, 99\\)"):
        MotionClip(np.zeros((10, 98)), fps=25, source="bad")

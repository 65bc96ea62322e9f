import numpy as np
import pytest

from hri_envs.motion import MotionClip


def test_downsample_keeps_even_frames():
    angles = np.arange(11 * 99, dtype=np.float64).reshape(11, 99)
    clip = MotionClip(angles, fps=50, action="walking")
    half = clip.downsample()
    assert half.fps == 25 and len(half) == 6
    assert np.array_equal(half.angles[:, 0], angles[[0, 2, 4, 6, 8, 10], 0].astype(np.float32))
    assert half.angles.dtype == np.float32


def test_slicing_is_cheap_and_keeps_metadata():
    clip = MotionClip(np.zeros((100, 99), np.float32), fps=25, action="eating", subject=11, subaction=2, source="x")
    part = clip[10:60]
    assert len(part) == 50 and part.action == "eating" and part.subject == 11 and part.subaction == 2
    assert np.shares_memory(part.angles, clip.angles)
    assert part.duration == pytest.approx(2.0)


def test_bad_shape_names_the_clip():
    with pytest.raises(ValueError, match="bad.*\\(T, 99\\)"):
        MotionClip(np.zeros((10, 98)), fps=25, source="bad")

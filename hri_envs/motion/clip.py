"""``MotionClip``: one recording (or generated sequence) of 99-value exp-map frames."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

#: The frame rate of the envs' clips and of every forecaster (Human3.6M's 50 Hz, halved).
FPS = 25


@dataclass(frozen=True)
class MotionClip:
    """A motion sequence in the Human3.6M exp-map format.

    Attributes:
        angles: (T, 99) float32; columns 0-2 root translation increments (mm), 3-5 root
            rotation increments (exp-map), 6-98 the 31 other joints' local exp-maps.
        fps: frames per second (50 for raw Human3.6M, 25 after :meth:`downsample`).
        action: action name ("walking", ...; generated clips use their own names).
        subject: Human3.6M subject number, or None for generated motion.
        subaction: 1 or 2 for Human3.6M, a clip index for generated motion.
        source: where it came from ("h36m:/path/S1/walking_1.txt.gz", "synthetic:seed=3", ...).
    """

    angles: np.ndarray
    fps: float
    action: str = "unknown"
    subject: int | None = None
    subaction: int | None = None
    source: str = ""
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        angles = np.asarray(self.angles)
        if angles.ndim != 2 or angles.shape[1] != 99:
            raise ValueError(f"MotionClip {self.source or self.action!r}: angles must be (T, 99), got {angles.shape}")
        if angles.dtype != np.float32:
            angles = angles.astype(np.float32)
        object.__setattr__(self, "angles", angles)

    def __len__(self) -> int:
        return len(self.angles)

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return len(self) / self.fps

    def __getitem__(self, index: slice) -> MotionClip:
        """Slice frames (a view, no copy): ``clip[10:60]``."""
        if not isinstance(index, slice):
            raise TypeError("MotionClip supports slicing only; use clip.angles[i] for one frame")
        return replace(self, angles=self.angles[index])

    def downsample(self, factor: int = 2) -> MotionClip:
        """Keep frames 0, factor, 2*factor, ..., composing the root increments in between.

        The joints' columns (6-98) are those of the kept frames, as in the benchmark
        protocol. The root columns (0-5) are frame-to-frame increments, so taking every
        ``factor``-th frame alone would drop the motion of the frames in between (half the
        walked path at 50 -> 25 Hz): each kept frame's root columns become the increment
        from the previous kept frame instead, so that :func:`integrate_root` of the result
        equals the full-rate integration sampled at the kept frames. (The protocol's
        windows in :mod:`predictors.windows` keep the raw rows, as the benchmark specifies.)
        """
        from .kinematics import compose_root_increments

        angles = self.angles[::factor].copy()
        angles[:, :6] = compose_root_increments(self.angles, factor)
        return replace(self, angles=angles, fps=self.fps / factor)

    def positions(self):
        """(T, 32, 3) joint positions in the actor's in-place, upright frame (metres)."""
        from .kinematics import in_place_joints

        return in_place_joints(self.angles)

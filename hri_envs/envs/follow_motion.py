"""The walking person of ``hri_envs/PepperFollow-v0``: clips that travel, and their floor path.

Human3.6M's walking-type recordings (:data:`FOLLOW_ACTIONS`) carry their path in the root
columns; the generated motion walks on the spot (its root columns are zero), so
:class:`FollowMotion` gives each generated clip a walking path (:func:`walking_path`) written
into those columns, and every clip then goes through the same :func:`~hri_envs.motion.ground_path`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..motion import FPS, MotionClip
from ..motion.kinematics import root_increments
from ..motion.skeleton import DATA_TO_SUITE

#: The Human3.6M actions replayed by default: the ones in which the subject walks (S11 mean
#: speeds 0.93, 0.48 and 0.88 m/s). The others cross the same 3 x 2 m area at 0.2-0.3 m/s,
#: mostly standing.
FOLLOW_ACTIONS = ("walking", "walkingdog", "walkingtogether")
#: The generated action replayed by default (the only one that walks).
SYNTHETIC_FOLLOW_ACTIONS = ("walking",)


#: The generated walker keeps within about this radius (m) of a point 1.5 m ahead of its start,
#: as the recordings' subjects walk back and forth in their capture area.
AREA_RADIUS = 1.6


def walking_path(rng: np.random.Generator, num_frames: int, fps: float = FPS) -> tuple[np.ndarray, np.ndarray]:
    """A generated walk: (T, 2) floor positions (m, starting at the origin heading +x) and (T,)
    headings (rad).

    The speed is a per-clip 0.6-1.0 m/s (Human3.6M's walkers: 0.9) modulated by +-20 %, with
    now and then a pause of 1-2 s (speed eased to 0 and back over 0.5 s). The turn rate is a
    sum of three sinusoids of 0.03-0.2 Hz (up to 0.6 rad/s), plus, once the walker is more than
    :data:`AREA_RADIUS` from the area's centre (1.5 m ahead of the start), a turn back towards
    it (up to 1.2 rad/s): the walk meanders, turns back and crosses its area, as the
    recordings' subjects do in their 3 x 2 m capture area.
    """
    t = np.arange(num_frames) / fps
    speed = rng.uniform(0.6, 1.0) * (1.0 + 0.2 * np.sin(2 * np.pi * rng.uniform(0.05, 0.15) * t + rng.uniform(0, 6.3)))
    gate = np.ones(num_frames)
    start = rng.uniform(2.0, 6.0)
    while start < t[-1]:
        stop = rng.uniform(1.0, 2.0)
        ease = np.clip(np.minimum(t - start, start + stop + 0.5 - t) / 0.5, 0.0, 1.0)
        gate = np.minimum(gate, 1.0 - ease)
        start += stop + rng.uniform(4.0, 9.0)
    meander = np.sum(
        [
            rng.uniform(0.1, 0.3) * np.sin(2 * np.pi * rng.uniform(0.03, 0.2) * t + rng.uniform(0, 6.3))
            for _ in range(3)
        ],
        axis=0,
    )
    step = speed * gate / fps
    xy, heading = np.zeros((num_frames, 2)), np.zeros(num_frames)
    centre = np.array([1.5, 0.0])
    for k in range(1, num_frames):
        away = xy[k - 1] - centre
        bearing = np.arctan2(-away[1], -away[0])
        pull = np.clip(np.hypot(*away) - AREA_RADIUS, 0.0, 1.0)
        turn = meander[k - 1] + 1.2 * pull * np.clip(np.angle(np.exp(1j * (bearing - heading[k - 1]))), -1.0, 1.0)
        heading[k] = heading[k - 1] + turn / fps
        xy[k] = xy[k - 1] + step[k - 1] * np.array([np.cos(heading[k - 1]), np.sin(heading[k - 1])])
    return xy, heading


def with_root_path(clip: MotionClip, xy: np.ndarray, heading: np.ndarray) -> MotionClip:
    """``clip`` with root columns that walk the floor path ``xy`` (T, 2) at ``heading`` (T,)."""
    c, s = np.cos(heading), np.sin(heading)
    yaw = np.zeros((len(heading), 3, 3))  # Rz(heading), column convention in the suite frame
    yaw[:, 0, 0], yaw[:, 0, 1], yaw[:, 1, 0], yaw[:, 1, 1], yaw[:, 2, 2] = c, -s, s, c, 1.0
    # The root rotation G of the data frame's row convention with P G^T P^T = Rz (P = DATA_TO_SUITE)
    rot = np.einsum("ji,tkj,kl->til", DATA_TO_SUITE, yaw, DATA_TO_SUITE)
    positions = np.concatenate([np.asarray(xy, dtype=np.float64), np.zeros((len(xy), 1))], axis=1)
    angles = clip.angles.copy()
    angles[:, :6] = root_increments(rot, positions)
    return replace(clip, angles=angles, source=f"{clip.source} + generated walking path")


class FollowMotion:
    """A motion source whose clips travel: ``source``'s clips, a walking path added to those
    without one (root columns all zero: the generated motion)."""

    def __init__(self, source):
        self.source = source

    def sample(self, rng: np.random.Generator, min_frames: int) -> MotionClip:
        clip = self.source.sample(rng, min_frames)
        if np.any(clip.angles[:, :6]):
            return clip
        return with_root_path(clip, *walking_path(rng, len(clip)))

    def __repr__(self) -> str:
        return f"FollowMotion({self.source!r})"

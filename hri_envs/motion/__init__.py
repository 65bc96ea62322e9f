"""The human motion layer: skeleton, rotations, forward kinematics, clips, data and metrics.

Everything here is numpy-only (the torch twin of the rotations lives in
:mod:`hri_envs.motion.rotations_torch` and is imported only on demand). Predictors and
agents import these functions; they never re-implement them.
"""

from . import skeleton
from .clip import FPS, MotionClip
from .h36m import (
    ACTIONS,
    TEST_SUBJECT,
    TRAIN_SUBJECTS,
    VALIDATION_SUBJECT,
    DataNotFoundError,
    H36MDataset,
    MalformedRecordingError,
    MissingRecordingWarning,
    NormalizationStats,
    normalization_stats,
    parse_actions,
    parse_recording,
    resolve_data_dir,
)
from .kinematics import forward_kinematics, ground_path, in_place_joints, integrate_root
from .metrics import HORIZON_FRAMES, HORIZONS_MS, euler_error, to_euler_columns
from .rotations import euler_to_rotmat, expmap_to_euler, expmap_to_rotmat, rotmat_to_euler, rotmat_to_expmap

__all__ = [
    "FPS",
    "ACTIONS",
    "TEST_SUBJECT",
    "TRAIN_SUBJECTS",
    "VALIDATION_SUBJECT",
    "DataNotFoundError",
    "H36MDataset",
    "MalformedRecordingError",
    "MissingRecordingWarning",
    "MotionClip",
    "NormalizationStats",
    "normalization_stats",
    "parse_actions",
    "parse_recording",
    "resolve_data_dir",
    "forward_kinematics",
    "in_place_joints",
    "ground_path",
    "integrate_root",
    "HORIZON_FRAMES",
    "HORIZONS_MS",
    "euler_error",
    "to_euler_columns",
    "euler_to_rotmat",
    "expmap_to_euler",
    "expmap_to_rotmat",
    "rotmat_to_euler",
    "rotmat_to_expmap",
    "skeleton",
    "synthetic_clip",
    "SYNTHETIC_ACTIONS",
    "SyntheticMotion",
]


def __getattr__(name):
    # The generator (with its pose model and actions) is imported on first use: it is the
    # largest part of this package.
    if name in ("synthetic_clip", "SYNTHETIC_ACTIONS", "SyntheticMotion"):
        from . import synthetic

        return getattr(synthetic, name)
    raise AttributeError(name)

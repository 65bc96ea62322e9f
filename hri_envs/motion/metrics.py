"""The protocol's Euler-angle error: one function that the evaluator and training both call.

The error of a predicted window against the true one, as the motion-prediction literature
computes it:

1. every exp-map triplet (columns 3-98) becomes Euler angles (:func:`~.rotations.expmap_to_euler`);
2. columns 0-5 (the global translation and rotation) are set to zero;
3. only the columns whose standard deviation over the window's target frames is above a
   threshold are kept;
4. a frame's error is the Euclidean norm of (target - prediction) over the kept columns.
"""

from __future__ import annotations

import numpy as np

from .rotations import expmap_to_euler as _expmap_to_euler_triplets

#: Report frames (0-based) and their horizons in milliseconds at 25 fps.
HORIZON_FRAMES = (1, 3, 7, 9, 13, 24)
HORIZONS_MS = (80, 160, 320, 400, 560, 1000)


def to_euler_columns(angles: np.ndarray) -> np.ndarray:
    """(..., 99) exp-map vectors -> (..., 99) with every joint triplet as Euler angles and
    columns 0..5 (global translation and rotation) set to zero (steps 1-2 above)."""
    angles = np.asarray(angles, dtype=np.float64)
    joints = angles[..., 3:].reshape(angles.shape[:-1] + (32, 3))
    euler = _expmap_to_euler_triplets(joints).reshape(angles.shape[:-1] + (96,))
    out = np.concatenate([np.zeros(angles.shape[:-1] + (3,)), euler], axis=-1)
    out[..., :6] = 0.0
    return out


def euler_error(prediction: np.ndarray, target: np.ndarray, std_threshold: float = 1e-4) -> np.ndarray:
    """Per-frame Euler-angle error of the Human3.6M protocol.

    Args:
        prediction: (..., T, 99) un-normalised exp-map frames of one or more windows (T is
            the predicted horizon, 25 in the benchmark).
        target: the true frames, the same shape.
        std_threshold: a column is kept when its standard deviation over the T target frames
            of that window (after conversion and zeroing) is above this (step 3 of the
            module docstring).

    Returns:
        (..., T): the Euclidean norm of (target - prediction) over the kept columns, per frame.
        Average over windows yourself (the protocol takes the mean over an action's 8).
    """
    prediction, target = np.asarray(prediction), np.asarray(target)
    if prediction.shape != target.shape or prediction.shape[-1] != 99 or prediction.ndim < 2:
        raise ValueError(
            f"euler_error: expected two equal (..., T, 99) arrays, got {prediction.shape} and {target.shape}"
        )
    pred_e, gt_e = to_euler_columns(prediction), to_euler_columns(target)
    keep = gt_e.std(axis=-2, keepdims=True) > std_threshold
    return np.sqrt((((gt_e - pred_e) * keep) ** 2).sum(axis=-1))

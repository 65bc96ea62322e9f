"""DeepMimic-style tracking reward for Pepper mimicking a person (numpy only).

reward = sum_i  w_i * exp(-k_i * e_i)      in [0, 1]   (the weights sum to 1)

Terms (:data:`REWARD_TERMS`, name -> (weight w, scale k)); errors e are in radians^2:

* ``upper_arm_direction`` (w 0.30, k 2.0): mean over both arms of the squared angle between
  Pepper's upper-arm direction (its own FK) and the person's (mirrored) upper-arm direction.
* ``forearm_direction`` (w 0.30, k 2.0): the same for the forearms.
* ``arm_joints`` (w 0.30, k 1.0): mean squared error of the 10 arm joints to the retargeted
  target angles.
* ``head_joints`` (w 0.10, k 2.0): mean squared error of HeadYaw, HeadPitch to target.

60 % of the weight is on limb-direction agreement (Pepper's own forward kinematics
against the person's directions in the human torso frame, see
:func:`hri_envs.retarget.human_limb_directions`), 40 % on joint angles.

Scales: with k = 2 rad^-2 a direction term keeps 0.78 of its weight at 20 deg error on
every limb, 0.54 at 32 deg and 0.29 at 45 deg; with k = 1 the arm-joint term keeps 0.91
at 0.3 rad RMS error and 0.37 at 1 rad.  A perfect retarget scores 1 (minus the
direction error of unreachable human poses); uniformly random Pepper poses score far
below it, and Gaussian joint noise around the target lowers the score the more the
larger it is (the measured scores are in docs/results/; ``tests/test_rewards.py``
checks their bounds).
"""

from __future__ import annotations

import numpy as np

from .robots import pepper_model as _pm

#: name -> (weight, scale).  Weights sum to 1.
REWARD_TERMS: dict[str, tuple[float, float]] = {
    "upper_arm_direction": (0.30, 2.0),
    "forearm_direction": (0.30, 2.0),
    "arm_joints": (0.30, 1.0),
    "head_joints": (0.10, 2.0),
}

_ARM = slice(2, 12)  # the 10 arm joints
_HEAD = slice(0, 2)  # HeadYaw, HeadPitch
_NAMES = tuple(REWARD_TERMS)
_COL = {name: i for i, name in enumerate(_NAMES)}
_W = np.array([w for w, _ in REWARD_TERMS.values()])
_NEG_K = np.array([-k for _, k in REWARD_TERMS.values()])


def _angle_sq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared angle (rad^2) between unit vectors along the last axis."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    c0 = a1 * b2 - a2 * b1  # the cross product, as np.cross computes it
    c1 = a2 * b0 - a0 * b2
    c2 = a0 * b1 - a1 * b0
    cross = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    dot = a0 * b0 + a1 * b1 + a2 * b2
    return np.arctan2(cross, dot) ** 2


def _errors(robot_angles12, target_angles12, human_dirs) -> np.ndarray:
    """Raw errors (..., 4), columns in :data:`REWARD_TERMS` order."""
    q = np.asarray(robot_angles12, dtype=np.float64)
    qt = np.asarray(target_angles12, dtype=np.float64)
    hd = np.asarray(human_dirs, dtype=np.float64)
    rd = _pm.limb_directions(q)
    e = _angle_sq(rd, hd)  # (..., 4): L upper, L fore, R upper, R fore
    dq = q - qt
    d2 = dq * dq
    out = np.empty(np.broadcast_shapes(e.shape[:-1], dq.shape[:-1]) + (4,))
    out[..., _COL["upper_arm_direction"]] = 0.5 * (e[..., 0] + e[..., 2])
    out[..., _COL["forearm_direction"]] = 0.5 * (e[..., 1] + e[..., 3])
    out[..., _COL["arm_joints"]] = np.add.reduce(d2[..., _ARM], axis=-1) / 10.0  # == np.mean
    out[..., _COL["head_joints"]] = np.add.reduce(d2[..., _HEAD], axis=-1) / 2.0
    return out


def tracking_errors(robot_angles12, target_angles12, human_dirs) -> dict[str, np.ndarray]:
    """Raw errors (rad^2) per term, vectorised over leading dimensions."""
    e = _errors(robot_angles12, target_angles12, human_dirs)
    return {name: e[..., i] for i, name in enumerate(_NAMES)}


def tracking_terms(robot_angles12, target_angles12, human_dirs) -> dict[str, np.ndarray]:
    """Weighted terms w * exp(-k * e), vectorised; they add up to the reward."""
    t = _W * np.exp(_NEG_K * _errors(robot_angles12, target_angles12, human_dirs))
    return {name: t[..., i] for i, name in enumerate(_NAMES)}


def tracking_reward(robot_angles12, target_angles12, human_dirs):
    """Tracking reward in [0, 1] and its weighted terms.

    Leading batch dimensions are supported (then arrays instead of floats).

    Args:
        robot_angles12: Pepper's joint angles (12,) in CONTROLLED_JOINTS order.
        target_angles12: retargeted targets (12,).
        human_dirs: (4, 3) the person's limb directions, laid out like
            ``pepper_model.limb_directions``.

    Returns:
        ``(reward: float, terms: dict name -> float)`` with ``sum(terms) == reward``.
    """
    t = _W * np.exp(_NEG_K * _errors(robot_angles12, target_angles12, human_dirs))
    if t.ndim == 1:
        vals = t.tolist()
        return float(sum(vals)), dict(zip(_NAMES, vals))
    terms = {name: t[..., i] for i, name in enumerate(_NAMES)}
    return sum(terms.values()), terms

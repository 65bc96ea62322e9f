"""Geometric retargeting of a Human3.6M pose to Pepper's 12 controlled joints (numpy only).

:func:`retarget` maps Human3.6M joint positions (..., 32, 3) in the suite frame (x = the
person's forward, y = the person's left, z up) to Pepper joint targets (..., 12) in
CONTROLLED_JOINTS order: HeadYaw, HeadPitch, then per arm (L, R) ShoulderPitch,
ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw.  The arms copy the person's limb
DIRECTIONS, compared in the human torso frame, which plays the role of Pepper's Torso
frame; the head copies the face's forward direction (or the neck's tilt).

Modules:

* :mod:`.human`: the person's side: input conventions, the human torso frame, limb and
  thumb directions, head angles.
* :mod:`.arm_solver`: the analytic arm solution and its singular and unreachable poses.
* :mod:`.solver_constants`: the solver's thresholds (:class:`SolverThresholds`) and
  Pepper's arm constants in the solver's layout (:class:`ArmConstants`).
* :mod:`.pepper`: the entry points that put both together and clamp to Pepper's limits.

Mirroring:

``mirror=True`` (default; the robot faces the person like a mirror image): Pepper's
LEFT arm copies the person's RIGHT arm reflected left-right (y -> -y in the human torso
frame) and vice versa, and HeadYaw is negated.  ``mirror=False`` copies the same side.
By Pepper's left/right symmetry ``retarget(x, mirror=True) == mirror_angles(retarget(x,
mirror=False))`` (swap the arms, negate ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw and
HeadYaw).

Output:

Everything out of range (pitch beyond +-119.5 deg, roll below 0.5 deg, wrist yaw beyond
+-104.5 deg, head) is clamped; the output is always within Pepper's limits and finite,
also for degenerate or non-finite input.
"""

from __future__ import annotations

from ..robots.base import CONTROLLED_JOINTS
from .arm_solver import solve_arm
from .human import RETARGET_JOINTS, head_angles, human_limb_directions, human_torso_frame
from .pepper import joint_limits, mirror_angles, retarget, retarget_from_directions
from .solver_constants import THRESHOLDS, ArmConstants, SolverThresholds

__all__ = [
    "RETARGET_JOINTS",
    "CONTROLLED_JOINTS",
    "retarget",
    "retarget_from_directions",
    "human_limb_directions",
    "human_torso_frame",
    "head_angles",
    "solve_arm",
    "mirror_angles",
    "joint_limits",
    "SolverThresholds",
    "THRESHOLDS",
    "ArmConstants",
]

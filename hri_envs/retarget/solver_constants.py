"""The arm solver's constants: its thresholds and Pepper's arm geometry, as frozen dataclasses.

:class:`SolverThresholds` holds where the singular-pose blends and the branch choice of
:mod:`.arm_solver` set in (their meaning is in that module's docstring);
:data:`THRESHOLDS` is the instance the solver uses.  :class:`ArmConstants` holds the
geometry and limits of the arms solved together (read from Pepper's URDF by
:func:`hri_envs.robots.pepper_model.arm_geometry`) and those thresholds, each tiled to
the solver's flat (ShoulderRoll branch, arm, frame) layout, so that every step of the
solver is one ufunc call over same-shape arrays.  :func:`!arm_constants` builds and
caches them per (arms, frame count).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robots import pepper_model as _pm


@dataclass(frozen=True)
class SolverThresholds:
    """Where the singular-pose blends and the branch choice set in (see :mod:`.arm_solver`)."""

    #: ``|u_xz|`` below which ShoulderPitch is blended (5.7 deg from the pitch axis).
    shoulder_singular: float = 0.10
    #: ``|f_xz|`` below which the forearm cannot steer the blended pitch.
    forearm_pitch_singular: float = 0.08
    #: ``|f_yz|`` below which ElbowYaw is blended towards 0.
    elbow_singular: float = 0.15
    #: ``|f_yz|`` range over which ElbowYaw goes from the continuous wedge map to the clamp.
    elbow_wedge: tuple[float, float] = (0.25, 0.45)
    #: Summed (1 - cos) limb error of branch 1 above which branch 2 may be taken (~18 deg).
    branch_switch_error: float = 0.05
    #: ``|thumb perpendicular to the forearm|`` (unit thumb) below which WristYaw -> 0.
    thumb_singular: float = 0.2


THRESHOLDS = SolverThresholds()


@dataclass(frozen=True, eq=False)
class ArmConstants:
    """Constants of the arms solved together, tiled to flat (2 * n_arms * n,) arrays over
    (ShoulderRoll branch, arm, frame) unless noted; built by :func:`!arm_constants`.

    "bicep" is the unit shoulder->elbow vector a^ (see :mod:`.arm_solver`) in the bicep
    frame; the limits are in (ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw).
    """

    n_arms: int
    n_frames: int
    symmetric_elbow_yaw: bool  # ElbowYaw limits are -+ elbow_yaw_limit
    elbow_rot_about_y: bool  # the ElbowYaw origin rotation only pitches (about y)
    bicep_x: np.ndarray
    bicep_y: np.ndarray
    bicep_z: np.ndarray
    minus_bicep_z: np.ndarray
    bicep_xy_norm: np.ndarray  # rho
    bicep_xy_angle: np.ndarray  # atan2(a_y, a_x)
    flexion_sign: np.ndarray  # -1 left, +1 right: the sign of a flexed ElbowRoll
    elbow_yaw_limit: np.ndarray
    minus_elbow_yaw_limit: np.ndarray
    wedge_slope: np.ndarray  # 1 + lim / (pi - lim): maps the unreachable wedge through 0
    thumb_y: np.ndarray  # Pepper's thumb base in the wrist frame, x part dropped, unit
    thumb_z: np.ndarray
    shoulder_pitch_lo: np.ndarray
    shoulder_pitch_hi: np.ndarray
    shoulder_roll_lo: np.ndarray
    shoulder_roll_hi: np.ndarray
    elbow_yaw_lo: np.ndarray
    elbow_yaw_hi: np.ndarray
    elbow_roll_lo: np.ndarray
    elbow_roll_hi: np.ndarray
    wrist_yaw_lo: np.ndarray
    wrist_yaw_hi: np.ndarray
    elbow_rot: tuple[tuple[np.ndarray, ...], ...]  # [i][j]: entry (i, j) of the ElbowYaw origin rotation
    # ShoulderRoll of branch b = roll_sign * asin(u_y / rho) + roll_offset - bicep_xy_angle
    roll_sign: np.ndarray  # +1, -1
    roll_offset: np.ndarray  # 0, pi
    pole_pitch_offset: np.ndarray  # 0, -pi: x-z angle of Rz(roll) a^ at the pitch axis
    pitch_ramp_widths: np.ndarray  # (2, 2 * n_arms * n): rows (upper arm, forearm)
    elbow_singular: np.ndarray  # 0-d, as the remaining fields
    elbow_wedge_start: np.ndarray
    elbow_wedge_width: np.ndarray
    thumb_singular: np.ndarray
    branch_switch_error: np.ndarray


def _build_constants(sides: str, n: int, th: SolverThresholds) -> ArmConstants:
    geoms = [_pm.arm_geometry(s) for s in sides]
    m = len(geoms) * n
    bicep = np.array([g.upper_arm / np.linalg.norm(g.upper_arm) for g in geoms])
    lo, hi = np.array([g.lower for g in geoms]), np.array([g.upper for g in geoms])
    yaw_limit = hi[:, 2]
    thumb = np.array([[0.0, g.thumb[1], g.thumb[2]] for g in geoms])
    thumb = thumb / np.linalg.norm(thumb, axis=-1, keepdims=True)
    rot = np.array([g.elbow_rot for g in geoms])

    def tile(per_arm):  # (arm,) -> (branch, arm, frame), read-only: the result is cached
        out = np.tile(np.repeat(per_arm, n), 2)
        out.flags.writeable = False
        return out

    def per_branch(first, second):  # (branch, arm, frame)
        out = np.repeat([first, second], m)
        out.flags.writeable = False
        return out

    def per_row(upper_arm, forearm):  # (row, (branch, arm, frame))
        out = np.repeat([[upper_arm], [forearm]], 2 * m, axis=1)
        out.flags.writeable = False
        return out

    return ArmConstants(
        n_arms=len(geoms),
        n_frames=n,
        symmetric_elbow_yaw=bool(np.array_equal(lo[:, 2], -yaw_limit)),
        # only the x-z block of a rotation about y enters; otherwise the full 3x3 product
        elbow_rot_about_y=bool(np.all(rot[:, [0, 1, 1, 2], [1, 0, 2, 1]] == 0.0) and np.all(rot[:, 1, 1] == 1.0)),
        bicep_x=tile(bicep[:, 0]),
        bicep_y=tile(bicep[:, 1]),
        bicep_z=tile(bicep[:, 2]),
        minus_bicep_z=tile(-bicep[:, 2]),
        bicep_xy_norm=tile(np.array([np.hypot(v[0], v[1]) for v in bicep])),
        bicep_xy_angle=tile(np.array([np.arctan2(v[1], v[0]) for v in bicep])),
        flexion_sign=tile(np.array([-float(g.side) for g in geoms])),
        elbow_yaw_limit=tile(yaw_limit),
        minus_elbow_yaw_limit=tile(-yaw_limit),
        wedge_slope=tile(1.0 + yaw_limit / (np.pi - yaw_limit)),
        thumb_y=tile(thumb[:, 1]),
        thumb_z=tile(thumb[:, 2]),
        shoulder_pitch_lo=tile(lo[:, 0]),
        shoulder_pitch_hi=tile(hi[:, 0]),
        shoulder_roll_lo=tile(lo[:, 1]),
        shoulder_roll_hi=tile(hi[:, 1]),
        elbow_yaw_lo=tile(lo[:, 2]),
        elbow_yaw_hi=tile(hi[:, 2]),
        elbow_roll_lo=tile(lo[:, 3]),
        elbow_roll_hi=tile(hi[:, 3]),
        wrist_yaw_lo=tile(lo[:, 4]),
        wrist_yaw_hi=tile(hi[:, 4]),
        elbow_rot=tuple(tuple(tile(rot[:, i, j]) for j in range(3)) for i in range(3)),
        roll_sign=per_branch(1.0, -1.0),
        roll_offset=per_branch(0.0, np.pi),
        pole_pitch_offset=per_branch(0.0, -np.pi),
        pitch_ramp_widths=per_row(th.shoulder_singular, th.forearm_pitch_singular),
        elbow_singular=np.array(th.elbow_singular),
        elbow_wedge_start=np.array(th.elbow_wedge[0]),
        elbow_wedge_width=np.array(th.elbow_wedge[1] - th.elbow_wedge[0]),
        thumb_singular=np.array(th.thumb_singular),
        branch_switch_error=np.array(th.branch_switch_error),
    )


_CONSTANTS: dict[tuple[str, int], ArmConstants] = {}


def arm_constants(sides: str, n: int) -> ArmConstants:
    """The (cached) :class:`ArmConstants` of the arms ``sides`` ("L", "R" or "LR") for n frames."""
    key = (sides, n)
    constants = _CONSTANTS.get(key)
    if constants is None:
        if len(_CONSTANTS) > 128:  # callers use a few batch sizes; bound odd ones
            _CONSTANTS.clear()
        constants = _CONSTANTS[key] = _build_constants(sides, n, THRESHOLDS)
    return constants

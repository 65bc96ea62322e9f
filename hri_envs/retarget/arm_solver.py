"""Analytic solver for Pepper's arm angles from target limb directions (numpy only).

Arm solution (per arm, analytic, exact wherever the pose is reachable):

The target is that Pepper's upper-arm (shoulder->elbow) and forearm (elbow->wrist)
DIRECTIONS equal the person's.  Pepper's shoulder->elbow vector in the LBicep frame is
a = (0.1812, +-0.015, 0.00013): the 0.015 m elbow offset turns the shoulder->elbow line
by 4.7 deg from the bicep x axis, and that *does* matter for directions (it is not a
length effect), so it is solved for exactly: with u the upper-arm direction,

* ShoulderRoll  r:  (Rz(r) a^)_y = u_y  ->  r = asin(u_y / rho) - atan2(a_y, a_x)
* ShoulderPitch p:  Ry(p) rotates (Rz(r) a^) onto u in the x-z plane.

Consequences: the arm straight sideways (u = +y) gives LShoulderRoll = 1.489 rad (not
the 1.562 limit), and a vertically hanging arm is 5.2 deg out of reach (roll clamps at
the 0.5 deg limit).  The forearm direction f is expressed in the ElbowYaw frame (upper
arm frame pitched by the -9 deg origin), where f = (cos er, sin er cos ey, sin er sin ey),
giving ElbowRoll = -/+acos(f_x) (left/right) and ElbowYaw = atan2.  WristYaw turns the
thumb base of Pepper's hand (wrist-frame vector (0.0482, -+0.0357, -0.0199) without its
forearm component) onto the person's wrist->thumb direction about the forearm axis
(zero thumb vector: WristYaw 0).

Singular and unreachable poses (smooth, deterministic choices):

* Upper arm along the shoulder-pitch axis (``|u_xz|`` < 0.1, within 5.7 deg of +-y, e.g. a
  T-pose): pitch is ill-defined, so the pitch reference direction is blended towards
  the forearm's x-z direction (which makes ElbowYaw ~ 0 there) and, if the forearm is
  also along y, towards "forward" (pitch 0).  Exact outside that cone.  Within 4.2 deg
  of sideways the upper arm can also be reached with the roll "behind" its plane
  (second ShoulderRoll branch, pitch turned by ~180 deg); that branch is only taken
  where the first needs a pitch beyond +-119.5 deg or misses the limbs by more than
  ~18 deg, so that the targets stay continuous through sideways poses.  The price is a
  few degrees of error in such poses (e.g. arm sideways and raised with the forearm
  forward: ~9.5 deg forearm error, as ElbowRoll would need to exceed its limit).
* Forearm along the ElbowYaw axis (``|f_yz|`` < 0.15, ElbowRoll within 8.6 deg of 0):
  ElbowYaw is blended towards 0.  Exact outside.  NB: because of the -9 deg elbow pitch
  and the 4.7 deg offset, a *straight* human arm is not singular for Pepper: it needs
  ``|ElbowRoll|`` ~ 9-10 deg with an ElbowYaw that turns the kink away (+-1.52 rad with
  the roll at its 0.5 deg limit, e.g. arm forward or hanging; +-2.06 rad sideways).
* ElbowYaw beyond its +-119.5 deg range: for a well bent elbow (``|f_yz|`` > 0.45) it is
  clamped to the nearer limit; for a nearly straight one (``|f_yz|`` < 0.25, where the
  required yaw jumps through +-180 deg for slightly bent human arms) the unreachable
  wedge is mapped continuously through 0, which keeps the target continuous at the
  cost of a few degrees of forearm error; smooth blend in between.
* Everything else out of range (pitch beyond +-119.5 deg, roll below 0.5 deg, wrist yaw
  beyond +-104.5 deg) is clamped.

The thresholds are the fields of :data:`.solver_constants.THRESHOLDS`
(:class:`.solver_constants.SolverThresholds`).

Layout:

The per-step inputs are tiny (one to ten frames), so the cost is the number of numpy
calls, not their size, and tiny same-shape contiguous ufunc calls are the cheapest.  The
solver therefore works on flat "structure of arrays": every quantity is one contiguous
(2 * arms * n,) array over (ShoulderRoll branch, arm, frame), both branches and all arms
evaluated at once, with the per-arm constants tiled to the same length
(:class:`.solver_constants.ArmConstants`).  Vectors are stored as rows (component-major).
"""

from __future__ import annotations

import numpy as np

from ._ops import DOWN, ONE, SMALL, THREE, TINY, TWO, ZERO, clip, ramp, wrap
from .solver_constants import ArmConstants, arm_constants

# Rows of an input pack (see new_pack).
_FOREARM, _UPPER_ARM, _THUMB = 0, 1, 2


def new_pack(thumb: bool, n_arms: int, n: int) -> np.ndarray:
    """Empty input pack (rows forearm, upper arm[, thumb]; 3 components; 2 branches;
    arms; n frames): the caller fills [:, :, 0] with finite values, :func:`solve` the rest."""
    return np.empty((3 if thumb else 2, 3, 2, n_arms, n))


def _unit_rows(vecs: np.ndarray) -> np.ndarray:
    """The pack's rows made unit; a zero forearm / upper arm points down, a zero thumb stays zero."""
    sq = vecs * vecs
    norm = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2])  # (rows, 2m), == np.linalg.norm
    vecs = vecs / np.maximum(norm, TINY)[:, None, :]
    ok = norm[:2] > TINY
    if not ok.all():
        vecs[:2] = np.where(ok[:, None, :], vecs[:2], DOWN[:, None])
    return vecs


def _pitch_reference(vecs: np.ndarray, k: ArmConstants):
    """(x-z angle the pitch turns the upper arm to, upper-arm singular weight, 1 - weight).

    Outside the singular cone the reference is the upper arm's own x-z direction (exact);
    inside, it is blended towards the forearm's x-z direction (then ElbowYaw ~ 0) or
    "forward".
    """
    xz_x, xz_z = vecs[_UPPER_ARM::-1, 0], vecs[_UPPER_ARM::-1, 2]  # rows upper arm, forearm
    xz_norm = np.sqrt(xz_x * xz_x + xz_z * xz_z)
    den = np.maximum(xz_norm, TINY)
    xz_x, xz_z = xz_x / den, xz_z / den
    ok = xz_norm > TINY
    if not ok.all():
        xz_x, xz_z = np.where(ok, xz_x, ONE), np.where(ok, xz_z, ZERO)
    singular = ONE - ramp(xz_norm, k.pitch_ramp_widths)
    upper_singular, forearm_singular = singular[0], singular[1]
    upper_regular = ONE - upper_singular
    if upper_singular.any():
        # the forearm's x-z direction, itself blended towards forward where it is singular too
        forearm_regular = ONE - forearm_singular
        fallback_x = forearm_regular * xz_x[1] + forearm_singular * ONE
        fallback_z = forearm_regular * xz_z[1] + forearm_singular * ZERO
        fallback_norm = np.sqrt(fallback_x * fallback_x + fallback_z * fallback_z)
        den = np.maximum(fallback_norm, TINY)
        nonzero = fallback_norm > TINY
        fallback_x, fallback_z = np.where(nonzero, fallback_x / den, ONE), np.where(nonzero, fallback_z / den, ZERO)
        ref_x = upper_regular * xz_x[0] + upper_singular * fallback_x
        ref_z = upper_regular * xz_z[0] + upper_singular * fallback_z
    else:
        ref_x, ref_z = xz_x[0], xz_z[0]
    return np.arctan2(-ref_z, ref_x), upper_singular, upper_regular


def _shoulder(upper_y, pitch_ref, upper_singular, upper_regular, k: ArmConstants):
    """(pitch, roll, cos roll, sin roll, pitch_out_of_range) of both branches; the last
    flags where branch 1 needed a pitch beyond the limits (branch 1 entries only)."""
    # ShoulderRoll: (Rz(roll) a^)_y = u_y, branch 1 asin(.), branch 2 pi - asin(.)
    roll_asin = np.arcsin(np.minimum(np.maximum(upper_y / k.bicep_xy_norm, -ONE), ONE))
    roll = wrap(roll_asin * k.roll_sign + k.roll_offset - k.bicep_xy_angle)
    roll = np.minimum(np.maximum(roll, k.shoulder_roll_lo), k.shoulder_roll_hi)
    # ShoulderPitch: turns Rz(roll) a^ onto the reference direction in the x-z plane
    cos_roll, sin_roll = np.cos(roll), np.sin(roll)
    bicep_angle = np.arctan2(k.minus_bicep_z, cos_roll * k.bicep_x - sin_roll * k.bicep_y)
    bicep_angle = upper_regular * bicep_angle + upper_singular * k.pole_pitch_offset  # ignore a's 0.13 mm z at the pole
    pitch_raw = wrap(pitch_ref - bicep_angle)
    pitch = np.minimum(np.maximum(pitch_raw, k.shoulder_pitch_lo), k.shoulder_pitch_hi)
    m = k.n_arms * k.n_frames
    out_of_range = (pitch_raw[:m] < k.shoulder_pitch_lo[:m]) | (pitch_raw[:m] > k.shoulder_pitch_hi[:m])
    return pitch, roll, cos_roll, sin_roll, out_of_range


def _in_elbow_frame(vecs, pitch, cos_roll, sin_roll, k: ArmConstants):
    """The pack's rows in the ElbowYaw frame E0 = Ry(pitch) Rz(roll) elbow_rot, and
    cos(upper-arm error) = (Ry Rz a^) . u.

    E0.T v = elbow_rot.T Rz(roll).T Ry(pitch).T v.
    """
    cos_pitch, sin_pitch = np.cos(pitch), np.sin(pitch)
    vx, vy, vz = vecs[:, 0], vecs[:, 1], vecs[:, 2]
    pitched_x = cos_pitch * vx - sin_pitch * vz
    pitched_z = sin_pitch * vx + cos_pitch * vz
    rolled_x = cos_roll * pitched_x + sin_roll * vy
    rolled_y = cos_roll * vy - sin_roll * pitched_x
    upper_cos = k.bicep_x * rolled_x[_UPPER_ARM] + k.bicep_y * rolled_y[_UPPER_ARM] + k.bicep_z * pitched_z[_UPPER_ARM]
    rot = k.elbow_rot
    if k.elbow_rot_about_y:
        e0_x = rot[0][0] * rolled_x + rot[2][0] * pitched_z
        e0_y = rolled_y
        e0_z = rot[0][2] * rolled_x + rot[2][2] * pitched_z
    else:
        e0_x = rot[0][0] * rolled_x + rot[1][0] * rolled_y + rot[2][0] * pitched_z
        e0_y = rot[0][1] * rolled_x + rot[1][1] * rolled_y + rot[2][1] * pitched_z
        e0_z = rot[0][2] * rolled_x + rot[1][2] * rolled_y + rot[2][2] * pitched_z
    return upper_cos, e0_x, e0_y, e0_z


def _elbow_yaw(fore_y, fore_z, k: ArmConstants):
    """Unclamped ElbowYaw from the forearm (cos er, sin er cos ey, sin er sin ey) in E0."""
    fore_yz = np.hypot(fore_y, fore_z)
    exact = np.arctan2(k.flexion_sign * fore_z, k.flexion_sign * fore_y)
    clamped = np.minimum(np.maximum(exact, k.minus_elbow_yaw_limit), k.elbow_yaw_limit)
    wedge = exact - k.wedge_slope * (exact - clamped)  # beyond +-lim: lim - (exact - lim) * lim / (pi - lim)
    if not k.symmetric_elbow_yaw:
        clamped = np.minimum(np.maximum(exact, k.elbow_yaw_lo), k.elbow_yaw_hi)
    wedge_pos = np.minimum(np.maximum((fore_yz - k.elbow_wedge_start) / k.elbow_wedge_width, ZERO), ONE)
    blend = wedge_pos * wedge_pos * (THREE - TWO * wedge_pos)  # smoothstep: wedge map -> clamp
    yaw = (ONE - blend) * wedge + blend * clamped
    return ramp(fore_yz, k.elbow_singular) * yaw  # neutral ElbowYaw = 0 near the straight (singular) elbow


def _wrist_yaw(thumb_x, thumb_y, thumb_z, cos_ey, sin_ey, cos_er, sin_er, k: ArmConstants, out):
    """WristYaw into ``out``: the thumb in the wrist frame E0 Rx(ey) Rz(er), where the
    forearm is x and Pepper's thumb base (without its x part) is (0, thumb_y, thumb_z)."""
    wrist_y = cos_er * (thumb_y * cos_ey + thumb_z * sin_ey) - sin_er * thumb_x
    wrist_z = cos_ey * thumb_z - sin_ey * thumb_y
    yaw = np.arctan2(k.thumb_y * wrist_z - k.thumb_z * wrist_y, k.thumb_y * wrist_y + k.thumb_z * wrist_z)
    yaw = ramp(np.hypot(wrist_y, wrist_z), k.thumb_singular) * yaw
    np.minimum(np.maximum(yaw, k.wrist_yaw_lo), k.wrist_yaw_hi, out=out)


def _pick_branch(angles, error, pitch_out_of_range, k: ArmConstants):
    """Per (arm, frame) the angles of one ShoulderRoll branch, (5, n_arms * n).

    Branch 1 keeps the arm in front of its roll plane; branch 2 (behind it) is only
    reachable within 4.2 deg of sideways.  Branch 2 is used only where branch 1 needs a
    ShoulderPitch beyond its limits (arm sideways and slightly behind) or misses the limbs
    grossly, and gives a smaller error: choosing on error alone would make the targets
    jump between the two branches near sideways poses.
    """
    m = k.n_arms * k.n_frames
    error1, error2 = error[:m], error[m:]
    use2 = (pitch_out_of_range | (error1 > k.branch_switch_error)) & (error2 < error1 - SMALL)
    return np.where(use2, angles[:, m:], angles[:, :m])


def solve(sides: str, pack: np.ndarray) -> np.ndarray:
    """Arm angles of the arms ``sides`` for the filled input ``pack`` (see :func:`new_pack`).

    Args:
        sides: "L", "R" or "LR", the arms along the pack's arm axis.
        pack: from :func:`new_pack`, [:, :, 0] filled with finite values; overwritten.

    Returns:
        (5, n_arms * n): (ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw) over
        (arm, frame).
    """
    n_rows, n_arms, n = pack.shape[0], pack.shape[3], pack.shape[4]
    k = arm_constants(sides, n)
    pack[:, :, 1] = pack[:, :, 0]  # both ShoulderRoll branches start from the same vectors
    vecs = _unit_rows(pack.reshape(n_rows, 3, 2 * n_arms * n))
    pitch_ref, upper_singular, upper_regular = _pitch_reference(vecs, k)
    pitch, roll, cos_roll, sin_roll, pitch_out = _shoulder(
        vecs[_UPPER_ARM, 1], pitch_ref, upper_singular, upper_regular, k
    )
    upper_cos, e0_x, e0_y, e0_z = _in_elbow_frame(vecs, pitch, cos_roll, sin_roll, k)
    fore_x, fore_y, fore_z = e0_x[_FOREARM], e0_y[_FOREARM], e0_z[_FOREARM]

    angles = np.empty((5, 2 * n_arms * n))
    angles[0] = pitch
    angles[1] = roll
    elbow_yaw = clip(_elbow_yaw(fore_y, fore_z, k), k.elbow_yaw_lo, k.elbow_yaw_hi, out=angles[2])
    cos_ey, sin_ey = np.cos(elbow_yaw), np.sin(elbow_yaw)
    fore_in_roll_plane = fore_y * cos_ey + fore_z * sin_ey
    elbow_roll = clip(np.arctan2(fore_in_roll_plane, fore_x), k.elbow_roll_lo, k.elbow_roll_hi, out=angles[3])
    cos_er, sin_er = np.cos(elbow_roll), np.sin(elbow_roll)
    error = (ONE - upper_cos) + (ONE - (cos_er * fore_x + sin_er * fore_in_roll_plane))  # 1 - cos, both limbs

    if n_rows == 2:
        angles[4] = 0.0
    else:
        _wrist_yaw(e0_x[_THUMB], e0_y[_THUMB], e0_z[_THUMB], cos_ey, sin_ey, cos_er, sin_er, k, out=angles[4])
    return _pick_branch(angles, error, pitch_out, k)


def solve_arm(side: str, u: np.ndarray, f: np.ndarray, thumb: np.ndarray | None = None) -> np.ndarray:
    """Analytic angles of one of Pepper's arms for target limb directions.

    Args:
        side: "L" or "R" (either case).
        u: (..., 3) unit upper-arm direction in Pepper's Torso frame.
        f: (..., 3) unit forearm direction in Pepper's Torso frame.
        thumb: optional (..., 3) desired wrist->thumb direction (any length; zero = none).

    Returns:
        (..., 5) (ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw) that turn
        the arm's upper arm and forearm onto ``u`` and ``f``, within the arm's limits.
    """
    rows = [np.asarray(f, dtype=np.float64), np.asarray(u, dtype=np.float64)]  # pack row order
    if thumb is not None:
        rows.append(np.asarray(thumb, dtype=np.float64))
    shape = np.broadcast_shapes(*[v.shape[:-1] for v in rows])
    n = int(np.prod(shape, dtype=np.int64))
    pack = new_pack(thumb is not None, 1, n)
    for row, vec in enumerate(rows):
        pack[row, :, 0, 0, :] = np.broadcast_to(vec, shape + (3,)).reshape(n, 3).T
    if thumb is not None:
        pack[_THUMB, :, 0] = np.where(np.isfinite(pack[_THUMB, :, 0]), pack[_THUMB, :, 0], 0.0)
    return np.ascontiguousarray(solve(side.upper(), pack).T).reshape(shape + (5,))


def fill_arm_angles(out: np.ndarray, dirs: np.ndarray, thumbs: np.ndarray | None) -> None:
    """Both arms' angles into a frame-major Pepper posture.

    Args:
        out: (n, 12) CONTROLLED_JOINTS-ordered postures; columns 2-11 are written.
        dirs: (3, 4, n) [L upper arm, L forearm, R upper arm, R forearm], component-major;
            non-finite entries are read as 0.
        thumbs: optional (3, 2, n) [L, R] wrist->thumb vectors (zero = none).
    """
    n = out.shape[0]
    pack = new_pack(thumbs is not None, 2, n)
    limbs = np.where(np.isfinite(dirs), dirs, 0.0).reshape(3, 2, 2, n)  # (xyz, arm, (upper, fore), frame)
    pack[_FOREARM, :, 0] = limbs[:, :, 1]
    pack[_UPPER_ARM, :, 0] = limbs[:, :, 0]
    if thumbs is not None:
        np.copyto(pack[_THUMB, :, 0], np.where(np.isfinite(thumbs), thumbs, 0.0))
    arms = solve("LR", pack)  # (5, 2 * n), (arm, frame)
    out[:, 2:].reshape(n, 2, 5)[...] = arms.reshape(5, 2, n).transpose(2, 1, 0)

"""Geometric retargeting of a Human3.6M pose to Pepper's 12 controlled joints (numpy only).

Input frames
------------
``joints`` (..., 32, 3) are Human3.6M joint positions in metres in the *suite frame*
(x = the person's forward, y = the person's left, z up).  Indices used: 0 pelvis,
1 right hip, 6 left hip, 13 thorax (neck base), 14 head (neck/head base), 15 head top,
17/18/19 left shoulder/elbow/wrist, 20/21 left thumb base/tip, 25/26/27 right
shoulder/elbow/wrist, 28/29 right thumb base/tip.

Human torso frame (the frame every direction is compared in)
-------------------------------------------------------------
* z = unit(thorax(13) - pelvis(0))           (spine up)
* y = unit(left hip(6) - right hip(1)), made orthogonal to z (Gram-Schmidt)
* x = y x z                                   (the chest's forward direction)

It plays the role of Pepper's Torso frame (x forward, y left, z up): a limb direction
d (suite frame) becomes ``R.T @ d`` with ``R = [x y z]``.  Degenerate inputs fall back to
the shoulder line for y and to the suite axes, so garbage never yields NaN.

Mirroring
---------
``mirror=True`` (default; the robot faces the person like a mirror image): Pepper's
LEFT arm copies the person's RIGHT arm reflected left-right (y -> -y in the human torso
frame) and vice versa, and HeadYaw is negated.  ``mirror=False`` copies the same side.
By Pepper's left/right symmetry ``retarget(x, mirror=True) == mirror_angles(retarget(x,
mirror=False))`` (swap the arms, negate ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw and
HeadYaw).

Arm solution (per arm, analytic, exact wherever the pose is reachable)
----------------------------------------------------------------------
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
(thumb tip 21/29, or base 20/28 if the tip coincides with the wrist; 0 without thumb).

Singular and unreachable poses (smooth, deterministic choices)
--------------------------------------------------------------
* Upper arm along the shoulder-pitch axis (|u_xz| < 0.1, within 5.7 deg of +-y, e.g. a
  T-pose): pitch is ill-defined, so the pitch reference direction is blended towards
  the forearm's x-z direction (which makes ElbowYaw ~ 0 there) and, if the forearm is
  also along y, towards "forward" (pitch 0).  Exact outside that cone.  Within 4.2 deg
  of sideways the upper arm can also be reached with the roll "behind" its plane
  (second ShoulderRoll branch, pitch turned by ~180 deg); that branch is only taken
  where the first needs a pitch beyond +-119.5 deg or misses the limbs by more than
  ~18 deg, so that the targets stay continuous through sideways poses.  The price is a
  few degrees of error in such poses (e.g. arm sideways and raised with the forearm
  forward: ~9.5 deg forearm error, as ElbowRoll would need to exceed its limit).
* Forearm along the ElbowYaw axis (|f_yz| < 0.15, ElbowRoll within 8.6 deg of 0):
  ElbowYaw is blended towards 0.  Exact outside.  NB: because of the -9 deg elbow pitch
  and the 4.7 deg offset, a *straight* human arm is not singular for Pepper: it needs
  |ElbowRoll| ~ 9-10 deg with an ElbowYaw that turns the kink away (+-1.52 rad with
  the roll at its 0.5 deg limit, e.g. arm forward or hanging; +-2.06 rad sideways).
* ElbowYaw beyond its +-119.5 deg range: for a well bent elbow (|f_yz| > 0.45) it is
  clamped to the nearer limit; for a nearly straight one (|f_yz| < 0.25, where the
  required yaw jumps through +-180 deg for slightly bent human arms) the unreachable
  wedge is mapped continuously through 0, which keeps the target continuous at the
  cost of a few degrees of forearm error; smooth blend in between.
* Everything else out of range (pitch beyond +-119.5 deg, roll below 0.5 deg, wrist yaw
  beyond +-104.5 deg, head) is clamped; the output is always within Pepper's limits and
  finite.

Head
----
With ``head_rotation`` (..., 3, 3) (global rotation of joint 14 in the suite frame, first
column = the face's forward direction), the forward direction F is expressed in the
human torso frame: HeadYaw = atan2(F_y, F_x), HeadPitch = atan2(-F_z, |F_xy|) (positive
= look down, as on Pepper).  Without it, HeadYaw = 0 and HeadPitch = the forward tilt
of the neck-base->head-top line (13 -> 15) in the torso frame, atan2(n_x, n_z).
"""

from __future__ import annotations

import numpy as np

from .robots.base import CONTROLLED_JOINTS
from .robots import pepper_model as _pm

# Human3.6M indices (32-joint skeleton)
PELVIS, R_HIP, L_HIP, THORAX, HEAD, HEAD_TOP = 0, 1, 6, 13, 14, 15
L_SHOULDER, L_ELBOW, L_WRIST, L_THUMB, L_THUMB_TIP = 17, 18, 19, 20, 21
R_SHOULDER, R_ELBOW, R_WRIST, R_THUMB, R_THUMB_TIP = 25, 26, 27, 28, 29

#: Singular-pose thresholds (see module docstring).
SHOULDER_SINGULAR = 0.10   # |u_xz| below which ShoulderPitch is blended (5.7 deg)
FOREARM_PITCH_SINGULAR = 0.08  # |f_xz| below which the forearm cannot steer the pitch
ELBOW_SINGULAR = 0.15      # |f_yz| below which ElbowYaw is blended towards 0
ELBOW_WEDGE = (0.25, 0.45)  # |f_yz| range: continuous wedge map -> clamp
BRANCH_SWITCH_ERROR = 0.05  # see solve_arm
THUMB_SINGULAR = 0.2       # |thumb perpendicular| (unit vector) below which WristYaw -> 0

_MIRROR_SIGN = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0, -1.0])
_MIRROR_PERM = np.array([0, 1, 7, 8, 9, 10, 11, 2, 3, 4, 5, 6])
_REFLECT = np.array([1.0, -1.0, 1.0])


def joint_limits():
    """(lower, upper) float64 (12,) arrays, CONTROLLED_JOINTS order."""
    lo, hi, _ = _pm.limits()
    return lo, hi


def mirror_angles(angles12: np.ndarray) -> np.ndarray:
    """Left-right mirror of a Pepper posture: swap arms and negate the yaw/roll joints
    (HeadYaw, ShoulderRoll, ElbowYaw, ElbowRoll, WristYaw); pitches unchanged."""
    a = np.asarray(angles12, dtype=np.float64)
    return a[..., _MIRROR_PERM] * _MIRROR_SIGN


# ------------------------------------------------------------------------- helpers

def _norm(v):
    return np.linalg.norm(v, axis=-1, keepdims=True)


def _unit(v, fallback=None, eps=1e-9):
    n = _norm(v)
    u = v / np.maximum(n, eps)
    if fallback is not None:
        u = np.where(n > eps, u, np.broadcast_to(fallback, u.shape))
    return u


def _ramp(x, tau):
    """0 at x=0 -> 1 for x>=tau, C1 (1 - (1 - x/tau)^2)."""
    t = np.clip(np.asarray(x) / tau, 0.0, 1.0)
    return 1.0 - (1.0 - t) ** 2


def _smoothstep(x, a, b):
    t = np.clip((np.asarray(x) - a) / (b - a), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _sanitize(joints):
    j = np.asarray(joints, dtype=np.float64)
    if j.shape[-2:] != (32, 3):
        raise ValueError(f"joints must have shape (..., 32, 3), got {j.shape}")
    return np.where(np.isfinite(j), j, 0.0)


def human_torso_frame(joints: np.ndarray) -> np.ndarray:
    """Rotation (..., 3, 3) whose columns are the human torso frame axes x, y, z
    (suite-frame coordinates): z pelvis->thorax, y right hip->left hip orthogonalised,
    x = y cross z."""
    j = _sanitize(joints)
    z = _unit(j[..., THORAX, :] - j[..., PELVIS, :], fallback=np.array([0.0, 0.0, 1.0]))

    def perp(v):
        return v - np.sum(v * z, axis=-1, keepdims=True) * z

    y_hip = perp(j[..., L_HIP, :] - j[..., R_HIP, :])
    y_sho = perp(j[..., L_SHOULDER, :] - j[..., R_SHOULDER, :])
    y_fb = perp(np.broadcast_to(np.array([0.0, 1.0, 0.0]), z.shape))
    x_fb = perp(np.broadcast_to(np.array([-1.0, 0.0, 0.0]), z.shape))  # y = z x x if y_fb ~ 0
    y_fb2 = np.cross(z, x_fb)
    y = y_hip
    for alt in (y_sho, y_fb, y_fb2):
        y = np.where(_norm(y) > 1e-6, y, alt)
    y = _unit(y, fallback=np.array([0.0, 1.0, 0.0]))
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def _to_local(R, v):
    return np.einsum("...ji,...j->...i", R, v)


def human_limb_directions(joints: np.ndarray, mirror: bool = True) -> np.ndarray:
    """Person's limb directions (..., 4, 3) in the human torso frame, laid out like
    :func:`hri_envs.robots.pepper_model.limb_directions`: [robot-L upper arm, robot-L
    forearm, robot-R upper arm, robot-R forearm].  With ``mirror`` the robot-L entries
    are the person's RIGHT arm reflected (y negated), else the person's left arm."""
    dirs, _ = _human_arm_vectors(joints, mirror)
    return dirs


def _human_arm_vectors(joints, mirror):
    j = _sanitize(joints)
    R = human_torso_frame(j)

    def d(a, b):
        return _unit(_to_local(R, j[..., b, :] - j[..., a, :]))

    def thumb(w, base, tip):
        v_tip = j[..., tip, :] - j[..., w, :]
        v_base = j[..., base, :] - j[..., w, :]
        v = np.where(_norm(v_tip) > 1e-6, v_tip, v_base)
        return _to_local(R, v)  # not normalised: zero means "no thumb"

    left = [d(L_SHOULDER, L_ELBOW), d(L_ELBOW, L_WRIST)]
    right = [d(R_SHOULDER, R_ELBOW), d(R_ELBOW, R_WRIST)]
    t_left = thumb(L_WRIST, L_THUMB, L_THUMB_TIP)
    t_right = thumb(R_WRIST, R_THUMB, R_THUMB_TIP)
    if mirror:
        dirs = np.stack([v * _REFLECT for v in right + left], axis=-2)
        thumbs = np.stack([t_right * _REFLECT, t_left * _REFLECT], axis=-2)
    else:
        dirs = np.stack(left + right, axis=-2)
        thumbs = np.stack([t_left, t_right], axis=-2)
    return dirs, thumbs


def head_angles(joints: np.ndarray, head_rotation: np.ndarray | None = None, mirror: bool = True) -> np.ndarray:
    """(HeadYaw, HeadPitch) (..., 2), unclamped, from the person's head (see module doc)."""
    j = _sanitize(joints)
    R = human_torso_frame(j)
    if head_rotation is not None:
        H = np.asarray(head_rotation, dtype=np.float64)
        H = np.where(np.isfinite(H), H, 0.0)
        F = _to_local(R, H[..., :, 0])
        yaw = np.arctan2(F[..., 1], F[..., 0])
        pitch = np.arctan2(-F[..., 2], np.hypot(F[..., 0], F[..., 1]))
        yaw = np.where(np.hypot(F[..., 0], F[..., 1]) > 1e-9, yaw, 0.0)
    else:
        n = _to_local(R, j[..., HEAD_TOP, :] - j[..., THORAX, :])
        yaw = np.zeros(n.shape[:-1])
        pitch = np.where(_norm(n)[..., 0] > 1e-9, np.arctan2(n[..., 0], n[..., 2]), 0.0)
    if mirror:
        yaw = -yaw
    return np.stack([yaw, pitch], axis=-1)


# ----------------------------------------------------------------------- arm solver

def _rot_y(q):
    c, s = np.cos(q), np.sin(q)
    o, z = np.ones_like(q), np.zeros_like(q)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def _rot_z(q):
    c, s = np.cos(q), np.sin(q)
    o, z = np.ones_like(q), np.zeros_like(q)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _rot_x(q):
    c, s = np.cos(q), np.sin(q)
    o, z = np.ones_like(q), np.zeros_like(q)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _mv(R, v):
    return np.einsum("...ij,...j->...i", R, v)


def _xz_angle(v):
    """Angle of the x-z components of v such that Ry(theta) adds to it (atan2(-z, x))."""
    return np.arctan2(-v[..., 2], v[..., 0])


def solve_arm(side: str, u: np.ndarray, f: np.ndarray, thumb: np.ndarray | None = None) -> np.ndarray:
    """Analytic arm angles (..., 5) = (ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll,
    WristYaw) of Pepper's ``side`` ("L"/"R") arm so that its upper-arm and forearm
    directions equal the unit vectors ``u`` and ``f`` (Torso frame).  ``thumb`` (..., 3)
    is the desired wrist->thumb direction (any length; zero = none)."""
    g = _pm.arm_geometry(side)
    s = float(g.side)
    lo, hi = g.lower, g.upper
    u = _unit(np.asarray(u, dtype=np.float64), fallback=np.array([0.0, 0.0, -1.0]))
    f = _unit(np.asarray(f, dtype=np.float64), fallback=np.array([0.0, 0.0, -1.0]))

    a = g.upper_arm / np.linalg.norm(g.upper_arm)
    rho = np.hypot(a[0], a[1])
    alpha = np.arctan2(a[1], a[0])

    # --- pitch reference direction in the x-z plane (atan2(-z, x) convention).  Outside
    # the singular cone it is the upper arm's own x-z direction (exact); inside, it is
    # blended towards the forearm's x-z direction (then ElbowYaw ~ 0) or "forward".
    u_xz = np.stack([u[..., 0], u[..., 2]], -1)
    f_xz = np.stack([f[..., 0], f[..., 2]], -1)
    fwd = np.array([1.0, 0.0])
    nf = np.linalg.norm(f_xz, axis=-1, keepdims=True)
    wf = 1.0 - _ramp(nf, FOREARM_PITCH_SINGULAR)
    q = _unit((1.0 - wf) * _unit(f_xz, fallback=fwd) + wf * fwd, fallback=fwd)
    su = np.linalg.norm(u_xz, axis=-1, keepdims=True)
    w_sing = 1.0 - _ramp(su, SHOULDER_SINGULAR)  # 1 on the shoulder-pitch axis, 0 outside the cone
    p2 = (1.0 - w_sing) * _unit(u_xz, fallback=fwd) + w_sing * q
    ref = np.arctan2(-p2[..., 1], p2[..., 0])
    ws = w_sing[..., 0]

    def candidate(theta, natural_offset):
        sr = np.clip(_wrap(theta - alpha), lo[1], hi[1])
        v = _mv(_rot_z(sr), np.broadcast_to(a, sr.shape + (3,)))
        off = _xz_angle(v)
        off = (1.0 - ws) * off + ws * natural_offset  # ignore the 0.13 mm z-offset at the pole
        sp_raw = _wrap(ref - off)
        sp = np.clip(sp_raw, lo[0], hi[0])
        err_u = 1.0 - np.sum(_mv(_rot_y(sp), v) * u, axis=-1)
        ey, er, E0 = _elbow(sp, sr)
        f_hat = _mv(E0 @ _rot_x(ey), np.stack([np.cos(er), np.sin(er), np.zeros_like(er)], -1))
        err_f = 1.0 - np.sum(f_hat * f, axis=-1)
        return (sp, sr, ey, er), err_u + err_f, (sp_raw < lo[0]) | (sp_raw > hi[0])

    def _elbow(sp, sr):
        # forearm in the ElbowYaw frame E0 = R1 * Ry(-9 deg): f = (cos er, sin er cos ey, sin er sin ey)
        E0 = _rot_y(sp) @ _rot_z(sr) @ g.elbow_rot
        fl = _to_local(E0, f)
        m = np.hypot(fl[..., 1], fl[..., 2])
        psi = np.arctan2(-s * fl[..., 2], -s * fl[..., 1])
        lim = hi[2]
        k = lim / (np.pi - lim)
        wedge = np.where(psi > lim, lim - (psi - lim) * k, np.where(psi < -lim, -lim + (-lim - psi) * k, psi))
        clamp = np.clip(psi, lo[2], hi[2])
        lam = _smoothstep(m, *ELBOW_WEDGE)
        ey = (1.0 - lam) * wedge + lam * clamp
        ey = _ramp(m, ELBOW_SINGULAR) * ey  # neutral ElbowYaw = 0 near the straight (singular) elbow
        ey = np.clip(ey, lo[2], hi[2])
        er = np.arctan2(fl[..., 1] * np.cos(ey) + fl[..., 2] * np.sin(ey), fl[..., 0])
        er = np.clip(er, lo[3], hi[3])
        return ey, er, E0

    # ShoulderRoll: (Rz(r) a^)_y = u_y.  Branch 1 keeps the arm in front of its roll plane;
    # branch 2 (behind it) is only reachable within 4.2 deg of sideways.  Branch 2 is used
    # only where branch 1 needs a ShoulderPitch beyond its limits (arm sideways and
    # slightly behind) or misses the limbs grossly (1-cos errors summed > 0.05, ~18 deg),
    # and gives a smaller error: choosing on error alone would make the targets jump
    # between the two branches near sideways poses.
    th1 = np.arcsin(np.clip(u[..., 1] / rho, -1.0, 1.0))
    sol1, e1, out1 = candidate(th1, 0.0)
    sol2, e2, _ = candidate(np.pi - th1, -np.pi)
    use2 = (out1 | (e1 > BRANCH_SWITCH_ERROR)) & (e2 < e1 - 1e-6)
    sp, sr, ey, er = (np.where(use2, b, a_) for a_, b in zip(sol1, sol2))
    E0 = _rot_y(sp) @ _rot_z(sr) @ g.elbow_rot

    # --- wrist yaw from the thumb
    if thumb is None:
        wy = np.zeros_like(sp)
    else:
        t = np.asarray(thumb, dtype=np.float64)
        t = np.where(np.isfinite(t), t, 0.0)
        R2 = E0 @ _rot_x(ey) @ _rot_z(er)
        xf = R2[..., :, 0]
        t_loc = np.array([0.0, g.thumb[1], g.thumb[2]])
        t0 = _mv(R2, np.broadcast_to(t_loc / np.linalg.norm(t_loc), xf.shape))
        tu = _unit(t)
        tp = tu - np.sum(tu * xf, axis=-1, keepdims=True) * xf
        wy = np.arctan2(np.sum(xf * np.cross(t0, tp), axis=-1), np.sum(t0 * tp, axis=-1))
        wy = _ramp(np.linalg.norm(tp, axis=-1), THUMB_SINGULAR) * wy
        wy = np.clip(wy, lo[4], hi[4])
    return np.stack([sp, sr, ey, er, wy], axis=-1)


def _finish(angles):
    lo, hi = joint_limits()
    mid = 0.5 * (lo + hi)
    angles = np.where(np.isfinite(angles), angles, mid)
    return np.clip(angles, lo, hi)


def retarget_from_directions(limb_dirs: np.ndarray, thumb_dirs: np.ndarray | None = None,
                             head: np.ndarray | None = None) -> np.ndarray:
    """Core solver: Pepper angles (..., 12) from target limb directions.

    ``limb_dirs`` (..., 4, 3): [L upper arm, L forearm, R upper arm, R forearm] unit
    vectors in Pepper's Torso frame (e.g. :func:`human_limb_directions`);
    ``thumb_dirs`` (..., 2, 3) optional [L, R] wrist->thumb directions (zero = none);
    ``head`` (..., 2) optional (HeadYaw, HeadPitch) before clamping (default 0).
    """
    d = np.asarray(limb_dirs, dtype=np.float64)
    d = np.where(np.isfinite(d), d, 0.0)
    tl = tr = None
    if thumb_dirs is not None:
        t = np.asarray(thumb_dirs, dtype=np.float64)
        tl, tr = t[..., 0, :], t[..., 1, :]
    left = solve_arm("L", d[..., 0, :], d[..., 1, :], tl)
    right = solve_arm("R", d[..., 2, :], d[..., 3, :], tr)
    h = np.zeros(d.shape[:-2] + (2,)) if head is None else np.broadcast_to(
        np.asarray(head, dtype=np.float64), d.shape[:-2] + (2,))
    return _finish(np.concatenate([h, left, right], axis=-1))


def retarget(joints: np.ndarray, head_rotation: np.ndarray | None = None, mirror: bool = True) -> np.ndarray:
    """Pepper joint targets (..., 12) in CONTROLLED_JOINTS order, within Pepper's limits,
    from Human3.6M joint positions ``joints`` (..., 32, 3) in the suite frame.

    ``head_rotation`` (..., 3, 3): optional global rotation of the head joint (14) in the
    suite frame (column 0 = face forward).  ``mirror``: see the module docstring.
    """
    dirs, thumbs = _human_arm_vectors(joints, mirror)
    head = head_angles(joints, head_rotation, mirror)
    return retarget_from_directions(dirs, thumbs, head)


__all__ = [
    "CONTROLLED_JOINTS", "retarget", "retarget_from_directions", "human_limb_directions",
    "human_torso_frame", "head_angles", "solve_arm", "mirror_angles", "joint_limits",
]

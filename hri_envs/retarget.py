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
#
# The per-step inputs are tiny (one to ten frames), so the cost is the number of numpy
# calls, not their size, and tiny same-shape contiguous ufunc calls are the cheapest.
# Everything below therefore works on "structure of arrays": vectors are stored
# component-major, (3, ..., n) with the frames last, and the arm solver evaluates both
# arms and both ShoulderRoll branches at once on flat (2 * 2 * n,) arrays.  The
# formulas are those of the original per-frame / per-arm / per-branch implementation
# (results equal to it to ~1e-14); degenerate-input fallbacks run only where needed.

_EX, _EY, _EZ = np.eye(3)
_DOWN = np.array([0.0, 0.0, -1.0])
_ZERO, _ONE, _TWO, _THREE = np.array(0.0), np.array(1.0), np.array(2.0), np.array(3.0)
_PI0, _TWO_PI0 = np.array(np.pi), np.array(2.0 * np.pi)
_EPS9, _EPS6 = np.array(1e-9), np.array(1e-6)


def _wrap(a):
    return (a + _PI0) % _TWO_PI0 - _PI0


def _clip(x, lo, hi, out=None):
    return np.minimum(np.maximum(x, lo), hi, out=out)  # np.clip without its Python overhead


def _ramp(x, tau):
    """0 at x=0 -> 1 for x>=tau, C1 (1 - (1 - x/tau)^2)."""
    t = _clip(x / tau, _ZERO, _ONE)
    return _ONE - (_ONE - t) ** 2


def _sanitize(joints):
    j = np.asarray(joints, dtype=np.float64)
    if j.shape[-2:] != (32, 3):
        raise ValueError(f"joints must have shape (..., 32, 3), got {j.shape}")
    return np.where(np.isfinite(j), j, 0.0)


def _norm0(v):
    """|v| over the leading (component) axis, as np.linalg.norm computes it."""
    return np.sqrt(np.add.reduce(v * v, axis=0))


def _cross0(a, b, out):
    """out = a x b over the leading (component) axis, with the arithmetic of np.cross."""
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= a[1] * b[0]
    return out


# Vectors j[b] - j[a] taken at once: 0-3 the limbs (robot-L upper arm, forearm, robot-R
# upper arm, forearm), 4-5 wrist->thumb tip and 6-7 wrist->thumb base (robot-L,
# robot-R), 8 the neck line (13 -> 15), 9 spine, 10 hips, 11 shoulders (torso frame).
def _pairs(mirror):
    left = [(L_SHOULDER, L_ELBOW), (L_ELBOW, L_WRIST)]
    right = [(R_SHOULDER, R_ELBOW), (R_ELBOW, R_WRIST)]
    tips = [(L_WRIST, L_THUMB_TIP), (R_WRIST, R_THUMB_TIP)]
    bases = [(L_WRIST, L_THUMB), (R_WRIST, R_THUMB)]
    if mirror:
        limbs, tips, bases = right + left, tips[::-1], bases[::-1]
    else:
        limbs = left + right
    pairs = limbs + tips + bases + [(THORAX, HEAD_TOP), (PELVIS, THORAX), (R_HIP, L_HIP),
                                    (R_SHOULDER, L_SHOULDER)]
    return np.array([b for _, b in pairs]), np.array([a for a, _ in pairs])


_PAIRS = {True: _pairs(True), False: _pairs(False)}


class _Human:
    """The person's vectors for n frames (component-major)."""

    def __init__(self, joints, mirror):
        j = _sanitize(joints)
        self.lead = j.shape[:-2]
        n = self.n = j.size // 96
        jt = np.ascontiguousarray(j.reshape(n, 32, 3).transpose(1, 2, 0))  # (joint, xyz, frame)
        b, a = _PAIRS[bool(mirror)]
        self.D = D = jt[b] - jt[a]  # (vector, xyz, frame)
        self.Rt = Rt = _frame(D)  # (axis, xyz, frame)
        L = np.add.reduce(Rt[:, None] * D[None, :9], axis=2)  # (axis, vector, frame): R.T @ v
        if mirror:
            np.negative(L[1], out=L[1])  # y -> -y; neither |v| nor the neck's x, z change
        self.L = L

    def arm_vectors(self):
        """dirs (3, 4, n) (unit) and thumbs (3, 2, n) (not normalised: zero = no thumb)."""
        dirs = self.L[:, :4]
        dirs = dirs / np.maximum(_norm0(dirs), _EPS9)
        T = self.D[4:6]
        has_tip = np.sqrt(np.add.reduce(T * T, axis=1)) > _EPS6
        return dirs, np.where(has_tip, self.L[:, 4:6], self.L[:, 6:8])

    def head(self, head_rotation, mirror):
        """(HeadYaw, HeadPitch), each (n,)."""
        if head_rotation is not None:
            H = np.asarray(head_rotation, dtype=np.float64)
            H = np.where(np.isfinite(H), H, 0.0)
            if H.shape[:-2] != self.lead:
                H = np.broadcast_to(H, self.lead + (3, 3))
            F = np.add.reduce(self.Rt * H.reshape(self.n, 3, 3)[:, :, 0].T, axis=1)  # R.T @ forward
            hxy = np.hypot(F[0], F[1])
            yaw = np.arctan2(F[1], F[0])
            ok = hxy > _EPS9
            if not ok.all():
                yaw = np.where(ok, yaw, 0.0)
            pitch = np.arctan2(-F[2], hxy)
        else:
            neck = self.L[:, 8]
            yaw = np.zeros(self.n)
            pitch = np.where(_norm0(neck) > _EPS9, np.arctan2(neck[0], neck[2]), 0.0)
        return (-yaw if mirror else yaw), pitch


def _frame(D):
    """Torso frame axes (axis x/y/z, xyz, n) from the spine / hip / shoulder lines
    D[9:12] (see :func:`human_torso_frame`)."""
    zr = D[9]
    nz = _norm0(zr)
    z = zr / np.maximum(nz, _EPS9)
    if not (nz > _EPS9).all():
        z = np.where(nz > _EPS9, z, _EZ[:, None])
    # y candidates in order of preference: hips, shoulders, suite y (all made orthogonal
    # to z), then z x (suite -x made orthogonal to z)
    W = np.empty((3,) + zr.shape)
    W[:2] = D[10:12]
    W[2] = _EY[:, None]
    W -= np.add.reduce(W * z, axis=1)[:, None] * z
    nW = np.sqrt(np.add.reduce(W * W, axis=1))
    ok = nW > _EPS6
    if ok[0].all():  # the hips (the usual case): |y| > 1e-6 needs no fallback
        y = W[0] / np.maximum(nW[0], _EPS9)
    else:
        y = W[2]
        if not ok[2].all():
            mx = -_EX[:, None]
            x_fb = mx - np.add.reduce(mx * z, axis=0) * z
            y = np.where(ok[2], y, _cross0(z, x_fb, np.empty_like(z)))
        y = np.where(ok[0], W[0], np.where(ok[1], W[1], y))
        ny = _norm0(y)
        y = np.where(ny > _EPS9, y / np.maximum(ny, _EPS9), _EY[:, None])
    Rt = np.empty((3,) + zr.shape)
    _cross0(y, z, Rt[0])
    Rt[1] = y
    Rt[2] = z
    return Rt


def human_torso_frame(joints: np.ndarray) -> np.ndarray:
    """Rotation (..., 3, 3) whose columns are the human torso frame axes x, y, z
    (suite-frame coordinates): z pelvis->thorax, y right hip->left hip orthogonalised,
    x = y cross z."""
    h = _Human(joints, True)
    return np.ascontiguousarray(h.Rt.transpose(2, 1, 0)).reshape(h.lead + (3, 3))


def human_limb_directions(joints: np.ndarray, mirror: bool = True) -> np.ndarray:
    """Person's limb directions (..., 4, 3) in the human torso frame, laid out like
    :func:`hri_envs.robots.pepper_model.limb_directions`: [robot-L upper arm, robot-L
    forearm, robot-R upper arm, robot-R forearm].  With ``mirror`` the robot-L entries
    are the person's RIGHT arm reflected (y negated), else the person's left arm."""
    dirs, _ = _human_arm_vectors(joints, mirror)
    return dirs


def _human_arm_vectors(joints, mirror):
    h = _Human(joints, mirror)
    dirs, thumbs = h.arm_vectors()
    return (np.ascontiguousarray(dirs.transpose(2, 1, 0)).reshape(h.lead + (4, 3)),
            np.ascontiguousarray(thumbs.transpose(2, 1, 0)).reshape(h.lead + (2, 3)))


def head_angles(joints: np.ndarray, head_rotation: np.ndarray | None = None, mirror: bool = True) -> np.ndarray:
    """(HeadYaw, HeadPitch) (..., 2), unclamped, from the person's head (see module doc)."""
    h = _Human(joints, False)
    yaw, pitch = h.head(head_rotation, mirror)
    out = np.empty((h.n, 2))
    out[:, 0] = yaw
    out[:, 1] = pitch
    return out.reshape(h.lead + (2,))


# ----------------------------------------------------------------------- arm solver
#
# The solver works on flat "structure of arrays": every quantity is one contiguous
# (2 * arms * n,) array over (ShoulderRoll branch, arm, frame), both branches evaluated
# at once, with the per-arm constants tiled to the same length (tiny same-shape ufunc
# calls are what is cheapest in numpy).  Vectors are rows (component-major).

_EW0, _EWD = np.array(ELBOW_WEDGE[0]), np.array(ELBOW_WEDGE[1] - ELBOW_WEDGE[0])
_ESING, _TSING, _BRANCH = np.array(ELBOW_SINGULAR), np.array(THUMB_SINGULAR), np.array(BRANCH_SWITCH_ERROR)


class _Arms:
    """Constants of the arms solved together (``sides`` e.g. "LR"), and their tiles."""

    def __init__(self, sides: str):
        gs = [_pm.arm_geometry(s) for s in sides]
        self.n_arms = len(gs)
        a = np.array([g.upper_arm / np.linalg.norm(g.upper_arm) for g in gs])
        lo, hi = np.array([g.lower for g in gs]), np.array([g.upper for g in gs])
        lim = hi[:, 2]
        t = np.array([[0.0, g.thumb[1], g.thumb[2]] for g in gs])
        t = t / np.linalg.norm(t, axis=-1, keepdims=True)
        G = np.array([g.elbow_rot for g in gs])
        self.sym_elbow_yaw = bool(np.array_equal(lo[:, 2], -lim))
        # elbow_rot is a pure rotation about y (the -9 deg ElbowYaw origin pitch): only
        # its x-z block enters; otherwise the full 3x3 product is used
        self.g_about_y = bool(np.all(G[:, [0, 1, 1, 2], [1, 0, 2, 1]] == 0.0) and np.all(G[:, 1, 1] == 1.0))
        self.per_arm = {
            "rho": np.array([np.hypot(v[0], v[1]) for v in a]),
            "alpha": np.array([np.arctan2(v[1], v[0]) for v in a]),
            "ax": a[:, 0], "ay": a[:, 1], "az": a[:, 2], "naz": -a[:, 2],
            "ns": np.array([-float(g.side) for g in gs]),
            "lim": lim, "nlim": -lim, "k1": 1.0 + lim / (np.pi - lim),
            "ty": t[:, 1], "tz": t[:, 2],
            **{f"lo{i}": lo[:, i] for i in range(5)}, **{f"hi{i}": hi[:, i] for i in range(5)},
            **{f"g{i}{j}": G[:, i, j] for i in range(3) for j in range(3)},
        }
        self._tiles: dict[int, dict] = {}

    def tiles(self, n: int) -> dict:
        """Constants tiled to (2 * n_arms * n,) (branch, arm, frame) for n frames."""
        tl = self._tiles.get(n)
        if tl is None:
            if len(self._tiles) > 64:
                self._tiles.clear()
            m = n * self.n_arms
            tl = {k: np.tile(np.repeat(v, n), 2) for k, v in self.per_arm.items()}
            tl["sgn"] = np.repeat([1.0, -1.0], m)        # theta = sgn * th1 + off
            tl["off"] = np.repeat([0.0, np.pi], m)
            tl["nat"] = np.repeat([0.0, -np.pi], m)      # natural pitch offset at the pole
            tl["tau"] = np.repeat([[SHOULDER_SINGULAR], [FOREARM_PITCH_SINGULAR]], 2 * m, axis=1)
            self._tiles[n] = tl
        return tl


_ARMS: dict[str, _Arms] = {}


def _arms(sides: str) -> _Arms:
    if sides not in _ARMS:
        _ARMS[sides] = _Arms(sides)
    return _ARMS[sides]


def _new_pack(thumb: bool, n_arms: int, n: int) -> np.ndarray:
    """Input pack (rows f, u[, thumb], 3 components, 2 branches, arms, n frames): the
    caller fills [:, :, 0] (finite values), :func:`_solve` the rest."""
    return np.empty((3 if thumb else 2, 3, 2, n_arms, n))


def _solve(arms: _Arms, V: np.ndarray) -> np.ndarray:
    """Arm angles (5 (SP, SR, EY, ER, WY), arms * n) for the pack ``V`` (see _new_pack)."""
    nv, na, n = V.shape[0], V.shape[3], V.shape[4]
    m = n * na
    c = arms.tiles(n)
    V[:, :, 1] = V[:, :, 0]
    V = V.reshape(nv, 3, 2 * m)

    # --- unit u, f (fallback: down) and thumb (zero stays zero)
    S = V * V
    nrm = np.sqrt(S[:, 0] + S[:, 1] + S[:, 2])  # (nv, 2m), == np.linalg.norm
    V = V / np.maximum(nrm, _EPS9)[:, None, :]
    ok = nrm[:2] > _EPS9
    if not ok.all():
        V[:2] = np.where(ok[:, None, :], V[:2], _DOWN[:, None])

    # --- pitch reference direction in the x-z plane (module docstring).  Outside the
    # singular cone it is the upper arm's own x-z direction (exact); inside, it is
    # blended towards the forearm's x-z direction (then ElbowYaw ~ 0) or "forward".
    X, Zc = V[1::-1, 0], V[1::-1, 2]  # rows u, f
    nxz = np.sqrt(X * X + Zc * Zc)
    den = np.maximum(nxz, _EPS9)
    X, Zc = X / den, Zc / den
    ok = nxz > _EPS9
    if not ok.all():
        X, Zc = np.where(ok, X, _ONE), np.where(ok, Zc, _ZERO)
    w = _ONE - _ramp(nxz, c["tau"])
    ws, wf = w[0], w[1]
    omws = _ONE - ws
    if ws.any():
        omwf = _ONE - wf
        qx, qz = omwf * X[1] + wf * _ONE, omwf * Zc[1] + wf * _ZERO
        nq = np.sqrt(qx * qx + qz * qz)
        dq = np.maximum(nq, _EPS9)
        qx, qz = np.where(nq > _EPS9, qx / dq, _ONE), np.where(nq > _EPS9, qz / dq, _ZERO)
        px, pz = omws * X[0] + ws * qx, omws * Zc[0] + ws * qz
    else:
        px, pz = X[0], Zc[0]
    ref = np.arctan2(-pz, px)

    # --- ShoulderRoll: (Rz(r) a^)_y = u_y: branch 1 th1, branch 2 pi - th1; then the
    # ShoulderPitch that turns Rz(sr) a onto u in the x-z plane
    th1 = np.arcsin(np.minimum(np.maximum(V[1, 1] / c["rho"], -_ONE), _ONE))
    sr = _wrap(th1 * c["sgn"] + c["off"] - c["alpha"])
    sr = np.minimum(np.maximum(sr, c["lo1"]), c["hi1"])
    csr, ssr = np.cos(sr), np.sin(sr)
    off = np.arctan2(c["naz"], csr * c["ax"] - ssr * c["ay"])  # x-z angle of Rz(sr) a
    off = omws * off + ws * c["nat"]  # ignore the 0.13 mm z-offset at the pole
    sp_raw = _wrap(ref - off)
    sp = np.minimum(np.maximum(sp_raw, c["lo0"]), c["hi0"])
    out1 = (sp_raw[:m] < c["lo0"][:m]) | (sp_raw[:m] > c["hi0"][:m])
    csp, ssp = np.cos(sp), np.sin(sp)

    # --- f, u (and the thumb) in the ElbowYaw frame E0 = Ry(sp) Rz(sr) elbow_rot:
    # E0.T v = elbow_rot.T Rz(sr).T Ry(sp).T v
    v0, v1, v2 = V[:, 0], V[:, 1], V[:, 2]
    g0 = csp * v0 - ssp * v2
    g2 = ssp * v0 + csp * v2
    w0 = csr * g0 + ssr * v1
    w1 = csr * v1 - ssr * g0
    du = c["ax"] * w0[1] + c["ay"] * w1[1] + c["az"] * g2[1]  # (Ry Rz a) . u
    if arms.g_about_y:
        l0 = c["g00"] * w0 + c["g20"] * g2
        l1 = w1
        l2 = c["g02"] * w0 + c["g22"] * g2
    else:
        l0 = c["g00"] * w0 + c["g10"] * w1 + c["g20"] * g2
        l1 = c["g01"] * w0 + c["g11"] * w1 + c["g21"] * g2
        l2 = c["g02"] * w0 + c["g12"] * w1 + c["g22"] * g2
    fl0, fl1, fl2 = l0[0], l1[0], l2[0]

    # --- elbow: forearm in E0 is (cos er, sin er cos ey, sin er sin ey)
    mag = np.hypot(fl1, fl2)
    psi = np.arctan2(c["ns"] * fl2, c["ns"] * fl1)
    clamp = np.minimum(np.maximum(psi, c["nlim"]), c["lim"])
    wedge = psi - c["k1"] * (psi - clamp)  # beyond +-lim: lim - (psi - lim) * lim / (pi - lim)
    if not arms.sym_elbow_yaw:
        clamp = np.minimum(np.maximum(psi, c["lo2"]), c["hi2"])
    t = np.minimum(np.maximum((mag - _EW0) / _EWD, _ZERO), _ONE)
    lam = t * t * (_THREE - _TWO * t)
    ey = (_ONE - lam) * wedge + lam * clamp
    ey = _ramp(mag, _ESING) * ey  # neutral ElbowYaw = 0 near the straight (singular) elbow

    sol = np.empty((5, 2 * m))
    sol[0] = sp
    sol[1] = sr
    ey = np.minimum(np.maximum(ey, c["lo2"]), c["hi2"], out=sol[2])
    cey, sey = np.cos(ey), np.sin(ey)
    h = fl1 * cey + fl2 * sey
    er = np.minimum(np.maximum(np.arctan2(h, fl0), c["lo3"]), c["hi3"], out=sol[3])
    cer, ser = np.cos(er), np.sin(er)
    err = (_ONE - du) + (_ONE - (cer * fl0 + ser * h))  # 1 - cos, upper arm + forearm

    if nv == 2:
        sol[4] = 0.0
    else:
        # --- wrist yaw: the thumb in the wrist frame E0 Rx(ey) Rz(er), where the forearm
        # is x and Pepper's thumb base (without its x part) is (0, ty, tz)
        tl0, tl1, tl2 = l0[2], l1[2], l2[2]
        py = cer * (tl1 * cey + tl2 * sey) - ser * tl0
        pz = cey * tl2 - sey * tl1
        wy = np.arctan2(c["ty"] * pz - c["tz"] * py, c["ty"] * py + c["tz"] * pz)
        wy = _ramp(np.hypot(py, pz), _TSING) * wy
        np.minimum(np.maximum(wy, c["lo4"]), c["hi4"], out=sol[4])

    # Branch 1 keeps the arm in front of its roll plane; branch 2 (behind it) is only
    # reachable within 4.2 deg of sideways.  Branch 2 is used only where branch 1 needs a
    # ShoulderPitch beyond its limits (arm sideways and slightly behind) or misses the
    # limbs grossly (1-cos errors summed > 0.05, ~18 deg), and gives a smaller error:
    # choosing on error alone would make the targets jump between the two branches near
    # sideways poses.
    e1, e2 = err[:m], err[m:]
    use2 = (out1 | (e1 > _BRANCH)) & (e2 < e1 - _EPS6)
    return np.where(use2, sol[:, m:], sol[:, :m])


def solve_arm(side: str, u: np.ndarray, f: np.ndarray, thumb: np.ndarray | None = None) -> np.ndarray:
    """Analytic arm angles (..., 5) = (ShoulderPitch, ShoulderRoll, ElbowYaw, ElbowRoll,
    WristYaw) of Pepper's ``side`` ("L"/"R") arm so that its upper-arm and forearm
    directions equal the unit vectors ``u`` and ``f`` (Torso frame).  ``thumb`` (..., 3)
    is the desired wrist->thumb direction (any length; zero = none)."""
    vs = [np.asarray(f, dtype=np.float64), np.asarray(u, dtype=np.float64)]
    if thumb is not None:
        vs.append(np.asarray(thumb, dtype=np.float64))
    shape = np.broadcast_shapes(*[v.shape[:-1] for v in vs])
    n = int(np.prod(shape, dtype=np.int64))
    V = _new_pack(thumb is not None, 1, n)
    for i, v in enumerate(vs):
        V[i, :, 0, 0, :] = np.broadcast_to(v, shape + (3,)).reshape(n, 3).T
    if thumb is not None:
        V[2, :, 0] = np.where(np.isfinite(V[2, :, 0]), V[2, :, 0], 0.0)
    return np.ascontiguousarray(_solve(_arms(side.upper()), V).T).reshape(shape + (5,))


def _fill_arms(out, dirs, thumbs):
    """out[:, 2:12] (out: (n, 12)) from dirs (3, 4, n) and thumbs (3, 2, n) or None."""
    n = out.shape[0]
    V = _new_pack(thumbs is not None, 2, n)
    d = np.where(np.isfinite(dirs), dirs, 0.0).reshape(3, 2, 2, n)  # (xyz, arm, (u, f), frame)
    V[0, :, 0] = d[:, :, 1]
    V[1, :, 0] = d[:, :, 0]
    if thumbs is not None:
        np.copyto(V[2, :, 0], np.where(np.isfinite(thumbs), thumbs, 0.0))
    arms = _solve(_arms("LR"), V)  # (5, 2 * n), (arm, frame)
    out[:, 2:].reshape(n, 2, 5)[...] = arms.reshape(5, 2, n).transpose(2, 1, 0)


_LIMITS = []


def _limits12():
    if not _LIMITS:
        lo, hi = joint_limits()
        _LIMITS.extend([lo, hi, 0.5 * (lo + hi)])
    return _LIMITS


def _finish(angles):
    lo, hi, mid = _limits12()
    angles = np.where(np.isfinite(angles), angles, mid)
    return _clip(angles, lo, hi)


def retarget_from_directions(limb_dirs: np.ndarray, thumb_dirs: np.ndarray | None = None,
                             head: np.ndarray | None = None) -> np.ndarray:
    """Core solver: Pepper angles (..., 12) from target limb directions.

    ``limb_dirs`` (..., 4, 3): [L upper arm, L forearm, R upper arm, R forearm] unit
    vectors in Pepper's Torso frame (e.g. :func:`human_limb_directions`);
    ``thumb_dirs`` (..., 2, 3) optional [L, R] wrist->thumb directions (zero = none);
    ``head`` (..., 2) optional (HeadYaw, HeadPitch) before clamping (default 0).
    """
    d = np.asarray(limb_dirs, dtype=np.float64)
    shape = d.shape[:-2]
    t = None
    if thumb_dirs is not None:
        t = np.asarray(thumb_dirs, dtype=np.float64)
        if t.shape[:-2] != shape:
            shape = np.broadcast_shapes(shape, t.shape[:-2])
            t = np.broadcast_to(t, shape + (2, 3))
            d = np.broadcast_to(d, shape + (4, 3))
    out = np.empty(shape + (12,))
    n = out.size // 12
    out[..., :2] = 0.0 if head is None else head
    out = out.reshape(n, 12)
    _fill_arms(out, d.reshape(n, 4, 3).transpose(2, 1, 0),
               None if t is None else t.reshape(n, 2, 3).transpose(2, 1, 0))
    return _finish(out).reshape(shape + (12,))


def retarget(joints: np.ndarray, head_rotation: np.ndarray | None = None, mirror: bool = True) -> np.ndarray:
    """Pepper joint targets (..., 12) in CONTROLLED_JOINTS order, within Pepper's limits,
    from Human3.6M joint positions ``joints`` (..., 32, 3) in the suite frame.

    ``head_rotation`` (..., 3, 3): optional global rotation of the head joint (14) in the
    suite frame (column 0 = face forward).  ``mirror``: see the module docstring.
    """
    h = _Human(joints, mirror)
    dirs, thumbs = h.arm_vectors()
    out = np.empty((h.n, 12))
    out[:, 0], out[:, 1] = h.head(head_rotation, mirror)
    _fill_arms(out, dirs, thumbs)
    return _finish(out).reshape(h.lead + (12,))


__all__ = [
    "CONTROLLED_JOINTS", "retarget", "retarget_from_directions", "human_limb_directions",
    "human_torso_frame", "head_angles", "solve_arm", "mirror_angles", "joint_limits",
]

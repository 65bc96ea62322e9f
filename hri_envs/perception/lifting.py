"""2D keypoints + a metric depth image -> 3D keypoints in the world (robot) frame.

For each keypoint found with at least ``min_confidence`` (those below it, but found, only
take part in step 4):

1. Depth, robust to holes. The depths in a ``window`` x ``window`` patch around the
   keypoint's pixel are gathered; values outside the camera's valid range (holes, NaN, the
   far-plane background) are dropped; the rest are split into depth clusters (sorted
   depths, cut where consecutive ones are more than ``band`` apart) and the median of the
   *largest* cluster is the keypoint's surface depth, clusters starting more than
   ``BACKGROUND_GAP`` behind the nearest one (the background) left out: a keypoint near a
   limb's edge also sees the wall behind it, one near a hand passing in front of the body
   also sees the hand, and the body surface under most of the patch is the keypoint's. A
   keypoint whose patch holds no valid depth is missing (NaN, confidence 0).
2. Surface -> joint centre. The depth image measures the body's visible surface, which
   lies in front of the joint centre by about the limb's radius ``r``. The point is pushed
   back along the viewing ray by ``r`` (the ray's length grows by ``r``: planar depth
   ``z -> z + r / |(x/z, y/z, 1)|``). ``surface_offset`` gives ``r`` per keypoint:
   :data:`SURFACE_TO_CENTRE_M` (adult half-thicknesses, for a real person) by default; the
   simulated pipeline uses the replayed actor's, measured
   (:data:`hri_envs.perception.pipeline.ACTOR_SURFACE_TO_CENTRE_M`).
3. Back-projection through the pinhole model to the world frame.
4. Plausibility (``check=True``). A trunk keypoint (Neck, shoulders, MidHip, hips) more
   than ``TRUNK_DEPTH_SPREAD`` off the trunk's median depth is dropped; one with a forearm
   across it in the image and its depth well in front of the uncovered trunk read the
   forearm (:func:`arm_in_front`); a hip whose thigh comes out far shorter than its bone read
   the thigh pointing at the camera (:func:`hips_on_thighs`); of the rest, those outside the
   trunk's largest self-consistent set (its widths, sides and spine at their lengths,
   :func:`off_trunk_shape`) read something else. These and those seen in 2D but under
   ``min_confidence`` (hidden) are placed at the depth of their nearest trusted trunk neighbour
   (:func:`complete_trunk`: a shoulder hidden by its own arm would lose the arm). Down each limb
   (shoulder -> elbow -> wrist, hip -> knee -> ankle) a keypoint whose distance to the
   previous one is off the Human3.6M bone length by more than ``BONE_TOLERANCE`` (its
   depth came from something else: the wall behind a thin limb, an occluder in front), or
   that was seen in 2D but not trusted in depth (confidence under ``min_confidence``: the
   detector's "hidden" keypoints), is placed on its viewing ray at the bone length from the
   previous keypoint, with half its 2D confidence. Of the two such points, a hidden keypoint
   takes the far one when what hides it is the trunk (the surface its patch saw is within
   ``TRUNK_SURFACE_M`` of the trunk keypoints' depth), else the nearer one that is not in
   front of that surface (the occluder), a
   seen one the one nearer the depth it measured unless that was behind both (the
   background), any other the one nearer the camera (limbs are more often in front of the
   body than behind it).

Confidence is carried through: the 3D confidence is the 2D one times the share of the
patch that supported the depth (an edge keypoint, half on the background, gets half).

Without a depth image (a video, a webcam), :func:`lift_with_bones` lifts the image keypoints
with known bone lengths instead: the trunk's distance from its size in the image (its
keypoints at that one depth), each keypoint on its own viewing ray, a limb's keypoint at the
bone's length from the previous one, and which of the two such points (nearer or farther) from a detector's relative depths
(BlazePose's world landmarks), which order the joints in depth well even where their
metric shape is off.
"""

from __future__ import annotations

import functools

import numpy as np

from ..motion.skeleton import BONE_LENGTHS_M
from .camera import PinholeCamera
from .keypoints import (
    BODY25_TO_H36M,
    KP,
    L_ANKLE,
    L_ELBOW,
    L_HIP,
    L_KNEE,
    L_SHOULDER,
    L_WRIST,
    MID_HIP,
    NECK,
    NUM_KEYPOINTS,
    R_ANKLE,
    R_ELBOW,
    R_HIP,
    R_KNEE,
    R_SHOULDER,
    R_WRIST,
    Keypoints2D,
    Keypoints3D,
)

#: Approximate depth of an adult's joint centre behind the skin facing the camera (m), per
#: BODY_25 keypoint (frontal view): half the limb's thickness at the joint.
SURFACE_TO_CENTRE_M = np.zeros(NUM_KEYPOINTS)
for _names, _r in (
    (("MidHip",), 0.10),
    (("Neck",), 0.07),
    (("RHip", "LHip"), 0.09),
    (("RShoulder", "LShoulder"), 0.05),
    (("RElbow", "LElbow"), 0.035),
    (("RWrist", "LWrist"), 0.025),
    (("RKnee", "LKnee"), 0.05),
    (("RAnkle", "LAnkle"), 0.035),
    (("Nose",), 0.0),
    (("REye", "LEye", "REar", "LEar"), 0.0),
    (("LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel"), 0.02),
):
    for _n in _names:
        SURFACE_TO_CENTRE_M[KP[_n]] = _r

DEFAULT_WINDOW = 5
DEFAULT_BAND = 0.15
DEFAULT_MIN_CONFIDENCE = 0.3
#: A depth cluster starting this far (m) behind the patch's nearest is background.
BACKGROUND_GAP = 0.5
TRUNK = (NECK, R_SHOULDER, L_SHOULDER, MID_HIP, R_HIP, L_HIP)
TRUNK_DEPTH_SPREAD = 0.4
#: How far in front of the trunk keypoints' median depth the trunk's surface may be (m).
TRUNK_SURFACE_M = 0.2
LIMBS = (
    (R_SHOULDER, R_ELBOW, R_WRIST),
    (L_SHOULDER, L_ELBOW, L_WRIST),
    (R_HIP, R_KNEE, R_ANKLE),
    (L_HIP, L_KNEE, L_ANKLE),
)
BONE_TOLERANCE = 0.3
#: Human3.6M length (m) of the bone ending at each limb keypoint.
LIMB_BONE_M = {kp: float(BONE_LENGTHS_M[BODY25_TO_H36M[kp]]) for chain in LIMBS for kp in chain[1:]}
COMPLETED_CONFIDENCE_SCALE = 0.5


def sample_depth(
    depth: np.ndarray,
    uv: np.ndarray,
    valid_range: tuple[float, float],
    window: int = DEFAULT_WINDOW,
    band: float = DEFAULT_BAND,
) -> tuple[np.ndarray, np.ndarray]:
    """Robust surface depth at pixels ``uv`` (N, 2): (N,) depths (NaN where none) and the
    (N,) share of the patch that supported each (see the module doc)."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    h, w = depth.shape
    r = window // 2
    offs = np.arange(-r, r + 1)
    centre = np.rint(np.nan_to_num(uv, nan=-1e6)).astype(np.int64)
    cols = centre[:, 0, None, None] + offs[None, None, :]
    rows = centre[:, 1, None, None] + offs[None, :, None]
    inside = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
    patch = depth[np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1)].astype(np.float64)
    lo, hi = valid_range
    ok = inside & np.isfinite(patch) & (patch > lo) & (patch < hi - 1e-3)
    vals = np.sort(np.where(ok, patch, np.inf).reshape(len(uv), -1), axis=1)  # invalid last
    n = ok.reshape(len(uv), -1).sum(axis=1)
    out = np.full(len(uv), np.nan)
    support = np.zeros(len(uv))
    for i in np.nonzero(n)[0]:
        v = vals[i, : n[i]]
        # clusters: runs of the sorted depths without a gap wider than ``band``
        starts = np.r_[0, np.nonzero(np.diff(v) > band)[0] + 1]
        sizes = np.diff(np.r_[starts, len(v)])
        sizes = np.where(v[starts] <= v[0] + BACKGROUND_GAP, sizes, 0)  # not the background
        k = int(np.argmax(sizes))  # the largest; on a tie, the nearest
        c = v[starts[k] : starts[k] + sizes[k]]
        out[i] = c[len(c) // 2] if len(c) % 2 else 0.5 * (c[len(c) // 2 - 1] + c[len(c) // 2])
        support[i] = len(c) / vals.shape[1]
    return out, support


def _ray_roots(camera: PinholeCamera, uv: np.ndarray, anchor: np.ndarray, length: float):
    """The unit world direction of pixel ``uv``'s viewing ray and the two ranges along it at
    ``length`` from ``anchor`` (both the closest approach when the ray passes further away)."""
    d = camera.rays(uv) @ camera.optical_rotation.T
    d = d / np.linalg.norm(d)
    a = anchor - camera.position
    b = float(d @ a)
    disc = b * b - (float(a @ a) - length * length)
    return d, ((b - np.sqrt(disc), b + np.sqrt(disc)) if disc > 0 else (b, b))


def _on_ray_at(
    camera: PinholeCamera,
    uv: np.ndarray,
    anchor: np.ndarray,
    length: float,
    measured: float = np.nan,
    hidden: bool = False,
    behind_trunk: bool = False,
) -> np.ndarray:
    """The point on the viewing ray of pixel ``uv`` at ``length`` from ``anchor`` (the ray's
    closest point to ``anchor`` when it passes further away). Of the two such points: for a
    ``hidden`` keypoint, the far one if it is ``behind_trunk``, else the nearest one not in
    front of the ``measured`` range along the ray (the occluder's surface); for a seen one whose depth was implausible, the one nearest the
    measured range unless that lies behind both (the background); else the one nearer the
    camera."""
    d, roots = _ray_roots(camera, uv, anchor, length)
    t = roots[0]
    if np.isfinite(measured):
        if hidden:
            t = roots[1] if behind_trunk or roots[0] < measured else roots[0]
        elif measured <= roots[1]:  # (behind both, the patch saw the background: keep the near one)
            t = min(roots, key=lambda r: abs(r - measured))
    return camera.position + max(t, camera.near) * d


#: Trunk keypoints (of :data:`TRUNK`) with a trusted depth needed to place a hidden one.
MIN_TRUNK_SEEN = 3


#: The trunk keypoints nearest each trunk keypoint on the body, nearest first: a hidden one
#: takes their depth (a person bent over shows shoulders 0.3 m nearer than hips).
TRUNK_NEIGHBOURS = {
    R_HIP: (MID_HIP, L_HIP),
    L_HIP: (MID_HIP, R_HIP),
    MID_HIP: (R_HIP, L_HIP),
    R_SHOULDER: (NECK, L_SHOULDER),
    L_SHOULDER: (NECK, R_SHOULDER),
    NECK: (R_SHOULDER, L_SHOULDER),
}


def complete_trunk(
    points: np.ndarray,
    conf: np.ndarray,
    keypoints: Keypoints2D,
    camera: PinholeCamera,
    trunk_z: float,
    hidden: np.ndarray,
) -> None:
    """In place: a ``hidden`` trunk keypoint (seen in 2D, under the confidence threshold:
    e.g. a shoulder behind its own forearm pointing at the camera, hips behind hands folded
    before the belly) is placed on its viewing ray at the depth of its nearest trusted
    neighbours on the trunk (:data:`TRUNK_NEIGHBOURS`: the mid-hip for a hip, the neck for a
    shoulder, else the other side's), or at the trunk's median depth ``trunk_z`` without
    them, with half its 2D confidence, when :data:`MIN_TRUNK_SEEN` trunk keypoints were
    trusted: without its shoulder a whole arm would be lost. (One dropped as off the trunk's
    depth stays dropped: its 2D position is as doubtful.)"""
    trusted = [k for k in TRUNK if conf[k] > 0]
    if not np.isfinite(trunk_z) or len(trusted) < MIN_TRUNK_SEEN:
        return
    depth = dict(zip(trusted, camera.to_optical(points[trusted])[:, 2]))
    for k in TRUNK:
        if conf[k] <= 0 and hidden[k]:
            near = next((depth[n] for n in TRUNK_NEIGHBOURS[k] if n in depth), trunk_z)
            points[k] = camera.back_project(keypoints.xy[k], np.asarray(near))
            conf[k] = COMPLETED_CONFIDENCE_SCALE * keypoints.confidence[k]


#: A forearm's radius (m) with a margin: how far from its axis in the image it may cover.
FOREARM_RADIUS_M = 0.06
#: How far (m) in front of the uncovered trunk a trunk keypoint with a forearm beside it in the
#: image may be before its depth is taken for the forearm's (a hand held before the belly is
#: 0.15-0.3 m in front of it).
COVERED_SURFACE_M = 0.1


def _to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """The image distance from ``p`` to the segment ``a``-``b``."""
    d = b - a
    t = float(np.clip(np.dot(p - a, d) / max(float(np.dot(d, d)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * d)))


def arm_in_front(keypoints: Keypoints2D, camera: PinholeCamera, trunk: list[int], z: np.ndarray) -> list[int]:
    """The trunk keypoints (of ``trunk``, at planar depths ``z``) whose depth patch saw an arm:
    with a forearm (elbow to wrist) across them in the image (within the patch and its width)
    and more than :data:`COVERED_SURFACE_M` in front of the median depth of the trunk
    keypoints no forearm covers (of all of them when fewer than two are uncovered). A hand
    pointing at the camera covers its own shoulder so, and hands folded before the belly the
    hips; the keypoint, read on the hand, would take its limb forward with it, so it is
    completed at the trunk's depth (:func:`complete_trunk`) instead."""
    found = keypoints.confidence > 0
    # each forearm as the image segment from its elbow to its wrist (a point when one is lost)
    segments = [
        (keypoints.xy[e if found[e] else w], keypoints.xy[w if found[w] else e])
        for e, w in ((R_ELBOW, R_WRIST), (L_ELBOW, L_WRIST))
        if found[e] or found[w]
    ]
    if not segments:
        return []
    covered = []
    for k, zk in zip(trunk, z):
        reach = DEFAULT_WINDOW / 2 + camera.fx * FOREARM_RADIUS_M / max(float(zk), 1e-3)
        covered.append(min(_to_segment(keypoints.xy[k], a, b) for a, b in segments) <= reach)
    clear = [zk for zk, c in zip(z, covered) if not c]
    reference = float(np.median(clear if len(clear) >= 2 else z))
    return [k for k, zk, c in zip(trunk, z, covered) if c and zk < reference - COVERED_SURFACE_M]


#: Trunk keypoint pairs whose distance is one of the body's dimensions, nearly rigid (the hip
#: and shoulder widths, the half widths from the mid-hip and the neck, the two sides, the
#: spine from the mid-hip to the neck).
TRUNK_PAIRS = (
    (R_HIP, L_HIP),
    (MID_HIP, R_HIP),
    (MID_HIP, L_HIP),
    (R_SHOULDER, L_SHOULDER),
    (NECK, R_SHOULDER),
    (NECK, L_SHOULDER),
    (R_SHOULDER, R_HIP),
    (L_SHOULDER, L_HIP),
    (NECK, MID_HIP),
)
#: How far (m) a trunk pair's distance may be off its length, at least (depth noise and where a
#: detector puts a hip make the short half widths, 0.13 m, uncertain by a few centimetres).
TRUNK_PAIR_TOLERANCE_M = 0.08


@functools.cache
def standing_lengths(pairs: tuple[tuple[int, int], ...]) -> np.ndarray:
    """(len(pairs),) distances (m) between BODY_25 keypoint pairs on the dataset's skeleton,
    standing (the keypoints where a perfect detector puts them,
    :func:`~.keypoints.h36m_to_body25`)."""
    from ..motion.kinematics import forward_kinematics
    from .conversion import NEUTRAL_FRAME
    from .keypoints import h36m_to_body25

    k = h36m_to_body25(forward_kinematics(NEUTRAL_FRAME[None])[0])
    return np.array([np.linalg.norm(k[a] - k[b]) for a, b in pairs])


def off_trunk_shape(points: np.ndarray, conf: np.ndarray, camera: PinholeCamera) -> list[int]:
    """The trunk keypoints (of :data:`TRUNK`, with ``conf`` > 0) whose depth broke the trunk's
    shape. The trunk is nearly rigid: the largest set of its keypoints whose pairwise distances
    (:data:`TRUNK_PAIRS`) all keep their lengths (within ``BONE_TOLERANCE`` of the length or
    :data:`TRUNK_PAIR_TOLERANCE_M`) is kept, the rest returned. Of two such sets the farther
    one is kept: an occluder is in front of what it hides, never behind. (A hip under a
    thigh that points at the camera reads 0.3-0.4 m in front of the hip joint, within the
    trunk's depth spread; read there, it turned the whole torso frame by 35 deg.)"""
    seen = [k for k in TRUNK if conf[k] > 0]
    index = {k: i for i, k in enumerate(seen)}
    broken = []  # the pairs off their length, as bit masks over ``seen``
    for (a, b), length in zip(TRUNK_PAIRS, standing_lengths(TRUNK_PAIRS)):
        if a in index and b in index:
            off = abs(float(np.linalg.norm(points[a] - points[b])) - length)
            if off > max(BONE_TOLERANCE * length, TRUNK_PAIR_TOLERANCE_M):
                broken.append((1 << index[a]) | (1 << index[b]))
    if not broken:
        return []
    z = camera.to_optical(points[seen])[:, 2]
    best, best_key = 0, (-1, -np.inf)
    for mask in range(1, 1 << len(seen)):
        if any(mask & pair == pair for pair in broken):
            continue
        members = [i for i in range(len(seen)) if mask >> i & 1]
        key = (len(members), float(np.mean(z[members])))
        if key > best_key:
            best, best_key = mask, key
    return [k for i, k in enumerate(seen) if not best >> i & 1]


def hips_on_thighs(points: np.ndarray, conf: np.ndarray) -> list[int]:
    """The hips read on their own thighs. With the thigh pointing at the camera (a person
    seated, a knee raised) the thigh covers its hip in the image and the hip's depth patch
    sees the thigh's front, as near as the knee: the thigh comes out far shorter than its
    bone (under ``1 - BONE_TOLERANCE`` of it)."""
    return [
        hip
        for hip, knee in ((R_HIP, R_KNEE), (L_HIP, L_KNEE))
        if conf[hip] > 0
        and conf[knee] > 0
        and np.linalg.norm(points[hip] - points[knee]) < (1 - BONE_TOLERANCE) * LIMB_BONE_M[knee]
    ]


def check_plausibility(
    points: np.ndarray,
    conf: np.ndarray,
    keypoints: Keypoints2D,
    camera: PinholeCamera,
    measured: np.ndarray,
    hidden: np.ndarray,
) -> None:
    """Step 4 of the module doc, in place on ``points`` (25, 3) and ``conf`` (25,);
    ``measured`` (25,): the range along each keypoint's ray of the surface its depth patch
    saw (NaN: none), ``hidden`` (25,): seen in 2D but under the confidence threshold."""
    trunk = [k for k in TRUNK if conf[k] > 0]
    trunk_z = np.nan
    if trunk:
        z = camera.to_optical(points[trunk])[:, 2]
        trunk_z = float(np.median(z))
        far = np.abs(z - trunk_z) > TRUNK_DEPTH_SPREAD
        for k in np.asarray(trunk)[far]:
            points[k], conf[k] = np.nan, 0.0
        misread = np.zeros(NUM_KEYPOINTS, dtype=bool)
        misread[arm_in_front(keypoints, camera, trunk, z)] = True
        misread[hips_on_thighs(points, conf)] = True
        misread[off_trunk_shape(points, np.where(misread, 0.0, conf), camera)] = True
        points[misread], conf[misread] = np.nan, 0.0
        if misread.any():  # the trunk's depth from what it really showed
            rest = [k for k in trunk if conf[k] > 0]
            if rest:
                trunk_z = float(np.median(camera.to_optical(points[rest])[:, 2]))
        complete_trunk(points, conf, keypoints, camera, trunk_z, hidden | misread)
    for chain in LIMBS:
        for parent, kp in zip(chain[:-1], chain[1:]):
            if conf[parent] <= 0:
                continue
            length = LIMB_BONE_M[kp]
            if conf[kp] > 0 and abs(np.linalg.norm(points[kp] - points[parent]) - length) <= BONE_TOLERANCE * length:
                continue
            if keypoints.confidence[kp] > 0:
                ray = np.linalg.norm(camera.rays(keypoints.xy[kp]))
                # hidden by the trunk itself (its surface is what the patch saw): behind it
                behind = bool(hidden[kp] and measured[kp] / ray > trunk_z - TRUNK_SURFACE_M)
                points[kp] = _on_ray_at(
                    camera, keypoints.xy[kp], points[parent], length, measured[kp], hidden[kp], behind
                )
                conf[kp] = COMPLETED_CONFIDENCE_SCALE * keypoints.confidence[kp]
            else:
                points[kp], conf[kp] = np.nan, 0.0


#: The trunk's segments (keypoint pairs) whose image size gives its distance, and their
#: Human3.6M lengths (m): the shoulder and hip widths and the two sides.
TRUNK_SEGMENTS = ((L_SHOULDER, R_SHOULDER), (L_HIP, R_HIP), (L_SHOULDER, L_HIP), (R_SHOULDER, R_HIP))


def lift_with_bones(keypoints: Keypoints2D, relative_depth: np.ndarray, camera: PinholeCamera) -> Keypoints3D:
    """BODY_25 image keypoints + (25,) relative depths (m along the optical axis, any origin;
    NaN unknown) -> 3D keypoints in ``camera``'s world frame, from bone lengths (see the
    module doc). Needs both shoulders and both hips; without them nobody is placed."""
    conf = np.where(keypoints.person, keypoints.confidence, 0.0)
    rel = np.asarray(relative_depth, dtype=np.float64)
    points = np.full((NUM_KEYPOINTS, 3), np.nan)
    out_conf = np.zeros(NUM_KEYPOINTS)
    trunk = [L_SHOULDER, R_SHOULDER, L_HIP, R_HIP]
    if not (np.all(conf[trunk] > 0) and np.all(np.isfinite(rel[trunk]))):
        return Keypoints3D(points, out_conf, person=False, name=keypoints.name)
    rays = camera.rays(keypoints.xy)  # optical, z = 1
    # distance of the trunk: its segments' image lengths against their metric lengths,
    # each corrected for how much of it points along the optical axis (relative depths)
    f = 0.5 * (camera.fx + camera.fy)
    px = np.array([np.linalg.norm(keypoints.xy[a] - keypoints.xy[b]) for a, b in TRUNK_SEGMENTS])
    dz = np.array([rel[a] - rel[b] for a, b in TRUNK_SEGMENTS])
    metric = standing_lengths(TRUNK_SEGMENTS)
    across = np.sqrt(np.maximum(metric**2 - dz**2, (0.3 * metric) ** 2))
    z_trunk = f * across.sum() / max(px.sum(), 1e-6)
    z_ref = float(np.mean(rel[[L_HIP, R_HIP]]))
    # The trunk keypoints at one depth (a person facing the camera): on the S11 video row the
    # world landmarks' trunk depths tilted the trunk by 15-20 deg, and that flat trunk halves
    # the error of the neck and shoulders.
    for k in (*trunk, NECK, MID_HIP):
        if conf[k] > 0:
            o = rays[k] * z_trunk
            points[k] = o @ camera.optical_rotation.T + camera.position
            out_conf[k] = conf[k]
    for chain in LIMBS:
        for parent, kp in zip(chain[:-1], chain[1:]):
            if out_conf[parent] <= 0 or conf[kp] <= 0:
                continue
            guess = z_trunk + (rel[kp] if np.isfinite(rel[kp]) else rel[parent]) - z_ref
            d, roots = _ray_roots(camera, keypoints.xy[kp], points[parent], LIMB_BONE_M[kp])
            t = min(roots, key=lambda r: abs(r - guess * float(np.linalg.norm(rays[kp]))))
            points[kp] = camera.position + max(t, camera.near) * d
            out_conf[kp] = conf[kp]
    return Keypoints3D(points, out_conf, person=bool(np.any(out_conf > 0)), name=keypoints.name)


def lift(
    keypoints: Keypoints2D,
    depth: np.ndarray,
    camera: PinholeCamera,
    surface_offset=None,
    window: int = DEFAULT_WINDOW,
    band: float = DEFAULT_BAND,
    min_confidence: float = DEFAULT_MIN_CONFIDENCE,
    check: bool = True,
) -> Keypoints3D:
    """BODY_25 image keypoints + a planar metric depth image (H, W) of ``camera`` -> 3D
    keypoints in the world frame (see the module doc). ``surface_offset``: None (the
    adult table :data:`SURFACE_TO_CENTRE_M`), a scalar, or (25,) metres."""
    offset = (
        SURFACE_TO_CENTRE_M
        if surface_offset is None
        else np.broadcast_to(np.asarray(surface_offset, dtype=np.float64), (NUM_KEYPOINTS,))
    )
    found = keypoints.confidence > 0
    use = keypoints.confidence >= min_confidence
    points = np.full((NUM_KEYPOINTS, 3), np.nan)
    conf = np.zeros(NUM_KEYPOINTS)
    measured = np.full(NUM_KEYPOINTS, np.nan)
    if keypoints.person and found.any():
        idx = np.nonzero(found)[0]
        uv = keypoints.xy[idx]
        z, support = sample_depth(depth, uv, camera.valid_range, window, band)
        ray_len = np.linalg.norm(camera.rays(uv), axis=-1)
        measured[idx] = z * ray_len
        z = z + offset[idx] / ray_len
        good = np.isfinite(z) & use[idx]
        points[idx[good]] = camera.back_project(uv[good], z[good])
        conf[idx[good]] = keypoints.confidence[idx[good]] * support[good]
        if check:
            check_plausibility(points, conf, keypoints, camera, measured, found & ~use)
    return Keypoints3D(points, conf, person=bool(np.any(conf > 0)), name=keypoints.name)

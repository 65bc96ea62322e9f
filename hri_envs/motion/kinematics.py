"""Forward kinematics of the Human3.6M skeleton, vectorised over frames.

Convention (that of the exp-map release's forward-kinematics code, whose parents and bone
offsets are :mod:`.skeleton`'s): in the data frame, with row vectors, ``p_i = o_i . G_parent + p_parent`` and ``G_i = R_i . G_parent``, ``R_i`` the
Rodrigues matrix of joint i's exp-map and ``G_0`` the root rotation. Results are returned in
the suite frame (x forward, y the subject's left, z up; metres). Rotations are returned as
column-convention matrices in the suite frame: ``Q_i @ v`` maps a joint-local vector (suite
axes at rest) to the world, so at rest every ``Q_i`` is the identity and column 0 of the
head's ``Q`` is the face's forward direction.

Root columns 0-5 are frame-to-frame increments. :func:`forward_kinematics` ignores them by
default (root at the origin with identity rotation, as the literature draws poses);
:func:`integrate_root` turns them into a trajectory, and :func:`in_place_joints` gives the
actor the env replays: upright, heading removed, pelvis above the floor.
"""

from __future__ import annotations

import numpy as np

from .rotations import EPS32, expmap_to_rotmat, rotation_between, rotmat_to_expmap
from .skeleton import DATA_TO_SUITE, FOOT_JOINTS, NUM_JOINTS, OFFSETS_MM_DATA, PARENTS, PELVIS, THORAX


def _tree_levels(needed: tuple[int, ...] | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Joints grouped by depth in the tree: (joints, their parents) per level.

    FK then takes ~8 vectorised steps instead of 31 (the per-step forecasts are short,
    overhead-bound). With ``needed``, only those joints and their ancestors.
    """
    depth = [0] * NUM_JOINTS
    for i in range(1, NUM_JOINTS):
        depth[i] = depth[PARENTS[i]] + 1
    keep = set(range(NUM_JOINTS))
    if needed is not None:
        keep = set()
        for j in needed:
            while j > 0 and j not in keep:
                keep.add(j)
                j = PARENTS[j]
    levels = []
    for d in range(1, max(depth) + 1):
        joints = np.array([i for i in range(NUM_JOINTS) if depth[i] == d and i in keep], dtype=np.int64)
        if len(joints):
            levels.append((joints, np.array([PARENTS[i] for i in joints])))
    return levels


_LEVELS = _tree_levels()
#: DATA_TO_SUITE is an axis permutation: suite axis a is data axis _SUITE_AXES[a] (FK applies it by indexing).
_SUITE_AXES = np.argmax(DATA_TO_SUITE, axis=1)
assert np.array_equal(DATA_TO_SUITE, np.eye(3)[_SUITE_AXES])
_SUBSET_LEVELS: dict[tuple[int, ...], list[tuple[np.ndarray, np.ndarray]]] = {}
_COMPUTED: dict[tuple[int, ...], np.ndarray] = {}
#: From this many frames on, the tree is walked on whole-array planes (:func:`_tree_planes`);
#: below, stacked 3x3 products cost less (:func:`_tree_matmul`). Both give the same numbers to
#: about 1e-15.
PLANES_MIN_FRAMES = 64


def _rodrigues_planes(r: np.ndarray) -> np.ndarray:
    """Exp-maps (..., 3) -> rotation matrices laid out (3, 3, ...): entry (i, k) is one array
    over all joints and frames, so the tree's 3x3 products are 27 whole-array multiply-adds
    instead of a loop over tiny matrices (:func:`~.rotations.expmap_to_rotmat`'s numbers)."""
    x0, y0, z0 = r[..., 0], r[..., 1], r[..., 2]
    theta = np.sqrt(x0 * x0 + y0 * y0 + z0 * z0)
    inv = 1.0 / (theta + EPS32)
    x, y, z = x0 * inv, y0 * inv, z0 * inv
    s, c1 = np.sin(theta), 1.0 - np.cos(theta)
    kk = x * x + y * y + z * z
    out = np.empty((3, 3) + r.shape[:-1])
    out[0, 0], out[0, 1], out[0, 2] = 1.0 + c1 * (x * x - kk), c1 * x * y - s * z, c1 * x * z + s * y
    out[1, 0], out[1, 1], out[1, 2] = c1 * x * y + s * z, 1.0 + c1 * (y * y - kk), c1 * y * z - s * x
    out[2, 0], out[2, 1], out[2, 2] = c1 * x * z - s * y, c1 * y * z + s * x, 1.0 + c1 * (z * z - kk)
    return out


def _as_frames(angles: np.ndarray) -> tuple[np.ndarray, bool]:
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[-1] != 99:
        raise ValueError(f"expected (..., 99) exp-map frames, got shape {angles.shape}")
    single = angles.ndim == 1
    return (angles[None] if single else angles.reshape(-1, 99)), single


def integrate_root(
    angles: np.ndarray, rotation: np.ndarray | None = None, position: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the differential root columns of a clip.

    ``T_t = T_{t-1} + R_{t-1}^T d_t``, ``R_t = exp(c_t) R_{t-1}``, starting from the identity
    (or from ``rotation`` (3, 3), row convention, and ``position`` (3,), metres in the suite
    frame: the root just before the first frame, to continue a path with forecast frames).

    Returns:
        ``(R, T)``: per-frame root rotations (T, 3, 3) in the data frame's row convention
        (``G_0`` of the FK) and root positions (T, 3) in metres, suite frame.
    """
    frames, _ = _as_frames(angles)
    n = len(frames)
    start = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    # R_t = exp(c_t) ... exp(c_0) R_start as an inclusive scan (log2(T) batched products, not
    # T sequential ones); each round's right-hand side is read before it is written.
    rot = expmap_to_rotmat(frames[:, 3:6])
    shift = 1
    while shift < n:
        rot[shift:] = rot[shift:] @ rot[:-shift]
        shift *= 2
    if rotation is not None:
        rot = rot @ start
    prev = np.empty_like(rot)  # R_{t-1}: the start before frame 0
    prev[:1] = start
    prev[1:] = rot[:-1]
    pos = np.cumsum(np.einsum("tji,tj->ti", prev, frames[:, 0:3]), axis=0)
    if position is not None:
        pos += np.asarray(position, dtype=np.float64).reshape(3) * 1000.0 @ DATA_TO_SUITE
    return rot, (pos @ DATA_TO_SUITE.T) / 1000.0


def compose_root_increments(angles: np.ndarray, factor: int) -> np.ndarray:
    """Root columns (0-5) of frames 0, factor, 2*factor, ... as increments between them.

    Inverts :func:`integrate_root` at the kept frames: with ``(R, T)`` the full-rate
    integration, kept frame ``k > 0`` gets ``d = R_prev (T_k - T_prev)`` (mm, data frame)
    and ``c = log(R_k R_prev^T)``, ``prev`` the previous kept frame; frame 0 keeps its own
    increment (the integration starts from the identity before it).

    Returns:
        (ceil(T / factor), 6) float32.
    """
    if int(factor) != factor or factor < 1:
        raise ValueError(f"factor must be a positive integer, got {factor!r}")
    frames, _ = _as_frames(angles)
    rot, pos = integrate_root(frames)
    kept = np.arange(0, len(frames), int(factor))
    out = root_increments(rot[kept], pos[kept])
    out[0] = frames[0, :6]
    return out


def root_increments(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The root columns (0-5) whose :func:`integrate_root` is the path given: the inverse of
    :func:`integrate_root`, for a generated path, say.

    ``rotations`` (T, 3, 3) in the data frame's row convention and ``positions`` (T, 3) in
    metres, suite frame; frame 0 is the increment from the identity at the origin. Frame ``k >
    0`` gets ``d = R_{k-1} (T_k - T_{k-1})`` (mm, data frame) and ``c = log(R_k R_{k-1}^T)``.

    Returns:
        (T, 6) float32.
    """
    rot = np.asarray(rotations, dtype=np.float64)
    pos_data = np.asarray(positions, dtype=np.float64) * 1000.0 @ DATA_TO_SUITE  # data axes, mm
    rot_prev = np.concatenate([np.eye(3)[None], rot[:-1]])
    pos_prev = np.concatenate([np.zeros((1, 3)), pos_data[:-1]])
    out = np.empty((len(rot), 6), dtype=np.float64)
    out[:, 0:3] = np.einsum("tij,tj->ti", rot_prev, pos_data - pos_prev)
    out[:, 3:6] = rotmat_to_expmap(np.einsum("tij,tkj->tik", rot, rot_prev))
    return out.astype(np.float32)


def forward_kinematics(
    angles: np.ndarray,
    root_rotation: np.ndarray | None = None,
    root_position: np.ndarray | None = None,
    return_rotations: bool = False,
    joints=None,
):
    """Exp-map frames (..., 99) -> joint positions (..., 32, 3), metres, suite frame.

    Args:
        angles: exp-map frames; columns 0-5 (the root increments) are not used here.
        root_rotation: optional (..., 3, 3) root rotations ``G_0`` in the data frame's row
            convention (from :func:`integrate_root`); identity when None.
        root_position: optional (..., 3) root positions in metres, suite frame; zero when None.
        return_rotations: also return (..., 32, 3, 3) global joint rotations (suite frame,
            column convention, identity at rest).
        joints: compute only these joints (and their ancestors); the others are NaN. The envs
            retarget every forecast frame with the joints the retargeting reads.
    """
    frames, single = _as_frames(angles)
    lead = np.asarray(angles).shape[:-1]
    n = len(frames)
    levels = _LEVELS
    computed: np.ndarray | None = None
    if joints is not None:
        key = tuple(sorted(int(j) for j in joints))
        levels = _SUBSET_LEVELS.get(key) or _SUBSET_LEVELS.setdefault(key, _tree_levels(key))
        computed = _COMPUTED.get(key)
        if computed is None:
            computed = _COMPUTED.setdefault(key, np.unique(np.concatenate([[0]] + [lv for lv, _ in levels])))
    root = None if root_rotation is None else np.asarray(root_rotation, dtype=np.float64).reshape(n, 3, 3)
    tree = _tree_planes if n >= PLANES_MIN_FRAMES else _tree_matmul
    pos, glob = tree(frames, levels, computed, root)  # (n, J, 3) mm and (n, J, 3, 3), data frame
    pos = pos[..., _SUITE_AXES] / 1000.0
    if root_position is not None:
        pos = pos + np.asarray(root_position, dtype=np.float64).reshape(n, 1, 3)
    out_shape = () if single else lead
    pos = pos.reshape(out_shape + (NUM_JOINTS, 3))
    if not return_rotations:
        return pos
    # Row-convention G (data frame) -> column-convention Q in the suite frame: Q = P G^T P^T,
    # i.e. Q[a, b] = G[axis(b), axis(a)] for the axis permutation P.
    q = np.swapaxes(glob[:, :, _SUITE_AXES][:, :, :, _SUITE_AXES], -1, -2)
    return pos, q.reshape(out_shape + (NUM_JOINTS, 3, 3))


def _tree_matmul(frames, levels, computed, root):
    """The tree walk as stacked 3x3 products: the cheaper form for a few frames. Joint-major
    arrays, so that a level's parents are gathered along the first axis, and the local
    rotations only of the joints the walk reaches."""
    n = len(frames)
    exp = frames[:, 3:].reshape(n, NUM_JOINTS, 3)
    if computed is None:
        local = np.swapaxes(expmap_to_rotmat(exp), 0, 1)
        glob, pos = np.empty((NUM_JOINTS, n, 3, 3)), np.empty((NUM_JOINTS, n, 3))
    else:
        local = np.empty((NUM_JOINTS, n, 3, 3))
        local[computed] = np.swapaxes(expmap_to_rotmat(exp[:, computed]), 0, 1)
        glob, pos = np.full((NUM_JOINTS, n, 3, 3), np.nan), np.full((NUM_JOINTS, n, 3), np.nan)
    glob[0] = np.eye(3) if root is None else root
    pos[0] = 0.0
    for level, parents in levels:
        parent_glob = glob[parents]
        pos[level] = np.einsum("jk,jtkl->jtl", OFFSETS_MM_DATA[level], parent_glob) + pos[parents]
        glob[level] = local[level] @ parent_glob
    return np.swapaxes(pos, 0, 1), np.swapaxes(glob, 0, 1)


def _tree_planes(frames, levels, computed, root):
    """The tree walk on (3, 3, J, n) planes: a level's joints are whole rows and each 3x3
    product is 27 whole-array multiply-adds, the cheaper form for many frames (a vector env's
    forecasts)."""
    n = len(frames)
    exp = np.ascontiguousarray(np.swapaxes(frames[:, 3:].reshape(n, NUM_JOINTS, 3), 0, 1))  # (J, n, 3)
    if computed is None:
        local = _rodrigues_planes(exp)
        glob, pos = np.empty((3, 3, NUM_JOINTS, n)), np.empty((3, NUM_JOINTS, n))
    else:
        local = np.full((3, 3, NUM_JOINTS, n), np.nan)
        local[:, :, computed] = _rodrigues_planes(exp[computed])
        glob, pos = np.full((3, 3, NUM_JOINTS, n), np.nan), np.full((3, NUM_JOINTS, n), np.nan)
    glob[:, :, 0] = np.eye(3)[:, :, None] if root is None else np.moveaxis(root, 0, -1)
    pos[:, 0] = 0.0
    for level, parents in levels:
        parent_glob = glob[:, :, parents]  # (3, 3, j, n)
        offsets = OFFSETS_MM_DATA[level][:, :, None]  # (j, 3, 1)
        for col in range(3):  # p_i = o_i . G_parent + p_parent (row vectors)
            pos[col, level] = (
                offsets[:, 0] * parent_glob[0, col]
                + offsets[:, 1] * parent_glob[1, col]
                + offsets[:, 2] * parent_glob[2, col]
                + pos[col, parents]
            )
        rot = local[:, :, level]
        for i in range(3):  # G_i = R_i . G_parent
            for k in range(3):
                glob[i, k, level] = (
                    rot[i, 0] * parent_glob[0, k] + rot[i, 1] * parent_glob[1, k] + rot[i, 2] * parent_glob[2, k]
                )
    return np.transpose(pos, (2, 1, 0)), np.transpose(glob, (3, 2, 0, 1))


def _heading_free(rot_suite: np.ndarray) -> np.ndarray:
    """Per-frame rotations about z that undo the pelvis heading of (T, 3, 3) suite rotations."""
    fwd = rot_suite[:, :, 0]
    yaw = np.arctan2(fwd[:, 1], fwd[:, 0])
    c, s = np.cos(-yaw), np.sin(-yaw)
    out = np.zeros((len(yaw), 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -s, s, c, 1.0
    return out


def _integrated_upright(frames: np.ndarray):
    """The clip's joints (T, 32, 3) and rotations with the integrated root rotation (root at the
    origin), the rotation (3, 3) that stands the clip upright, and the root positions (T, 3)."""
    root_rot, root_pos = integrate_root(frames)
    pos, rots = forward_kinematics(frames, root_rotation=root_rot, return_rotations=True)
    # In the integrated frame the true vertical is the axis the subject turns about, and the
    # mean pelvis->thorax direction estimates it.
    up = (pos[:, THORAX] - pos[:, PELVIS]).mean(axis=0)
    return pos, rots, rotation_between(up, np.array([0.0, 0.0, 1.0])), root_pos


def ground_path(angles: np.ndarray, return_frame: bool = False):
    """Where the person walks: the root's path on the floor and the pelvis heading.

    The integrated root path (:func:`integrate_root`) stood upright as :func:`in_place_joints`
    stands the actor, in metres: x and y on the floor, z the height of the root above where
    it started.

    Returns:
        ``(path, heading)``: (T, 3) positions and (T,) pelvis headings (rad about z, 0 = +x).
        With ``return_frame``, also the (3, 3) upright rotation, so that a root position ``T``
        of :func:`integrate_root` (continued with forecast frames, say) lands at ``upright @ T``.
    """
    frames, _ = _as_frames(angles)
    _, rots, upright, root_pos = _integrated_upright(frames)
    forward = rots[:, PELVIS, :, 0] @ upright.T
    out = (root_pos @ upright.T, np.arctan2(forward[:, 1], forward[:, 0]))
    return out + (upright,) if return_frame else out


def in_place_joints(angles: np.ndarray, return_rotations: bool = False, return_root: bool = False):
    """The clip as the env's actor performs it: (T, 32, 3) positions in the actor's frame.

    The root trajectory's translation and heading are removed (the actor stays in place and
    faces +x), the clip is stood upright (its mean pelvis->thorax direction rotated onto +z,
    since the data holds no absolute orientation and frames lean 10-27 degrees), and each
    frame is lifted so that its lowest foot joint touches the floor (z = 0).

    With ``return_root``, also returns the per-frame root rotation (T, 3, 3) and position
    (T, 3) of the actor, so that a pose computed with the root at identity (a forecast, say)
    can be placed where the actor stands: ``p_actor = R_t @ p_local + T_t``.
    """
    frames, _ = _as_frames(angles)
    pos, rots, upright, _ = _integrated_upright(frames)
    pos = pos @ upright.T
    rots = np.einsum("ij,tkjl->tkil", upright, rots)
    # Then take out the heading, frame by frame, so the actor always faces +x.
    unhead = _heading_free(rots[:, PELVIS])
    pos = np.einsum("tij,tkj->tki", unhead, pos)
    rots = np.einsum("tij,tkjl->tkil", unhead, rots)
    pos[:, :, 2] -= pos[:, list(FOOT_JOINTS), 2].min(axis=1, keepdims=True)
    out: tuple[np.ndarray, ...] = (pos,)
    if return_rotations:
        out += (rots,)
    if return_root:
        out += (rots[:, PELVIS], pos[:, PELVIS].copy())
    return out if len(out) > 1 else pos

"""Forward kinematics of the Human3.6M skeleton, vectorised over frames.

Convention (``h36m_skeleton.json``, ``forward_kinematics``): in the data frame, with row
vectors, ``p_i = o_i . G_parent + p_parent`` and ``G_i = R_i . G_parent``, ``R_i`` the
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

from .rotations import expmap_to_rotmat, rotation_between
from .skeleton import DATA_TO_SUITE, FOOT_JOINTS, NUM_JOINTS, OFFSETS_MM_DATA, PARENTS, PELVIS, THORAX


def _tree_levels() -> list[tuple[np.ndarray, np.ndarray]]:
    """Joints grouped by depth in the tree, (joints, their parents) per level, so FK takes
    ~8 vectorised steps instead of 31 (the per-step forecasts are short, overhead-bound)."""
    depth = [0] * NUM_JOINTS
    for i in range(1, NUM_JOINTS):
        depth[i] = depth[PARENTS[i]] + 1
    levels = []
    for d in range(1, max(depth) + 1):
        joints = np.array([i for i in range(NUM_JOINTS) if depth[i] == d])
        levels.append((joints, np.array([PARENTS[i] for i in joints])))
    return levels


_LEVELS = _tree_levels()


def _as_frames(angles: np.ndarray) -> tuple[np.ndarray, bool]:
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[-1] != 99:
        raise ValueError(f"expected (..., 99) exp-map frames, got shape {angles.shape}")
    single = angles.ndim == 1
    return (angles[None] if single else angles.reshape(-1, 99)), single


def integrate_root(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the differential root columns of a clip.

    Returns ``(R, T)``: per-frame root rotations (T, 3, 3) in the data frame's row
    convention (``G_0`` of the FK) and root positions (T, 3) in metres, suite frame.
    ``T_t = T_{t-1} + R_{t-1}^T d_t``, ``R_t = exp(c_t) R_{t-1}``, starting from the identity.
    """
    frames, _ = _as_frames(angles)
    incs = expmap_to_rotmat(frames[:, 3:6])
    rot = np.empty((len(frames), 3, 3))
    pos = np.empty((len(frames), 3))
    r_prev, t_prev = np.eye(3), np.zeros(3)
    for t in range(len(frames)):
        t_prev = t_prev + r_prev.T @ frames[t, 0:3]
        r_prev = incs[t] @ r_prev
        rot[t], pos[t] = r_prev, t_prev
    return rot, (pos @ DATA_TO_SUITE.T) / 1000.0


def forward_kinematics(angles: np.ndarray, root_rotation: np.ndarray | None = None,
                       root_position: np.ndarray | None = None, return_rotations: bool = False):
    """Exp-map frames (..., 99) -> joint positions (..., 32, 3), metres, suite frame.

    Args:
        angles: exp-map frames; columns 0-5 (the root increments) are not used here.
        root_rotation: optional (..., 3, 3) root rotations ``G_0`` in the data frame's row
            convention (from :func:`integrate_root`); identity when None.
        root_position: optional (..., 3) root positions in metres, suite frame; zero when None.
        return_rotations: also return (..., 32, 3, 3) global joint rotations (suite frame,
            column convention, identity at rest).
    """
    frames, single = _as_frames(angles)
    lead = np.asarray(angles).shape[:-1]
    n = len(frames)
    local = expmap_to_rotmat(frames[:, 3:].reshape(n, NUM_JOINTS, 3))
    glob = np.empty((n, NUM_JOINTS, 3, 3))
    pos = np.zeros((n, NUM_JOINTS, 3))
    # The root's own columns are increments, not an orientation: identity unless given.
    glob[:, 0] = np.eye(3) if root_rotation is None else np.asarray(root_rotation).reshape(n, 3, 3)
    for joints, parents in _LEVELS:
        parent_glob = glob[:, parents]
        pos[:, joints] = np.einsum("jk,tjkl->tjl", OFFSETS_MM_DATA[joints], parent_glob) + pos[:, parents]
        glob[:, joints] = local[:, joints] @ parent_glob
    pos = pos @ DATA_TO_SUITE.T / 1000.0
    if root_position is not None:
        pos = pos + np.asarray(root_position, dtype=np.float64).reshape(n, 1, 3)
    out_shape = () if single else lead
    pos = pos.reshape(out_shape + (NUM_JOINTS, 3))
    if not return_rotations:
        return pos
    # Row-convention G (data frame) -> column-convention Q in the suite frame: Q = P G^T P^T.
    q = DATA_TO_SUITE @ np.swapaxes(glob, -1, -2) @ DATA_TO_SUITE.T
    return pos, q.reshape(out_shape + (NUM_JOINTS, 3, 3))


def _heading_free(rot_suite: np.ndarray) -> np.ndarray:
    """Per-frame rotations about z that undo the pelvis heading of (T, 3, 3) suite rotations."""
    fwd = rot_suite[:, :, 0]
    yaw = np.arctan2(fwd[:, 1], fwd[:, 0])
    c, s = np.cos(-yaw), np.sin(-yaw)
    out = np.zeros((len(yaw), 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -s, s, c, 1.0
    return out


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
    root_rot, _ = integrate_root(frames)
    pos, rots = forward_kinematics(frames, root_rotation=root_rot, return_rotations=True)
    # Stand the clip upright first: in the integrated frame the true vertical is the axis the
    # subject turns about, and the mean pelvis->thorax direction estimates it.
    up = (pos[:, THORAX] - pos[:, PELVIS]).mean(axis=0)
    upright = rotation_between(up, np.array([0.0, 0.0, 1.0]))
    pos = pos @ upright.T
    rots = np.einsum("ij,tkjl->tkil", upright, rots)
    # Then take out the heading, frame by frame, so the actor always faces +x.
    unhead = _heading_free(rots[:, PELVIS])
    pos = np.einsum("tij,tkj->tki", unhead, pos)
    rots = np.einsum("tij,tkjl->tkil", unhead, rots)
    pos[:, :, 2] -= pos[:, list(FOOT_JOINTS), 2].min(axis=1, keepdims=True)
    out = (pos,)
    if return_rotations:
        out += (rots,)
    if return_root:
        out += (rots[:, PELVIS], pos[:, PELVIS].copy())
    return out if len(out) > 1 else pos

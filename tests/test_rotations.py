import numpy as np
import pytest

from hri_envs.motion import rotations as rot
from hri_envs.motion.metrics import euler_error


def random_rotvecs(rng, n, angles):
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * angles[:, None]


@pytest.mark.parametrize("kind", ["generic", "near_zero", "near_pi"])
def test_expmap_rotmat_round_trip(kind):
    rng = np.random.default_rng(0)
    n = 500
    angles = {
        "generic": rng.uniform(0, np.pi, n),
        "near_zero": rng.uniform(0, 1e-6, n),
        "near_pi": np.pi - rng.uniform(0, 1e-6, n),
    }[kind]
    r = random_rotvecs(rng, n, angles)
    R = rot.expmap_to_rotmat(r)
    # Proper rotations, up to the literature's eps32 in k = r / (theta + eps).
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-6)
    assert np.allclose(np.linalg.det(R), 1.0, atol=1e-6)
    back = rot.rotmat_to_expmap(R)
    # Near pi, r and -r are the same rotation: compare matrices, and angles.
    assert np.allclose(rot.expmap_to_rotmat(back), R, atol=1e-6)
    assert np.allclose(np.linalg.norm(back, axis=1), angles, atol=1e-5)
    if kind != "near_pi":
        assert np.allclose(back, r, atol=1e-5)


def test_rodrigues_known_rotation():
    R = rot.expmap_to_rotmat(np.array([0.0, 0.0, np.pi / 2]))
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-6)
    # The literature's eps: a zero vector gives exactly the identity.
    assert np.array_equal(rot.expmap_to_rotmat(np.zeros(3)), np.eye(3))


def test_euler_on_hand_built_matrices():
    # R = Rx(-E1) Ry(-E2) Rz(-E3): a pure rotation about x by -a has E1 = a.
    a = 0.3
    Rx = rot._axis_rotation(np.array(-a), 0)
    assert np.allclose(rot.rotmat_to_euler(Rx), [a, 0, 0])
    Rz = rot._axis_rotation(np.array(-0.7), 2)
    assert np.allclose(rot.rotmat_to_euler(Rz), [0, 0, 0.7])
    # Protocol formulas directly on a hand-written matrix.
    M = np.array([[0.36, 0.48, -0.8], [-0.8, 0.6, 0.0], [0.48, 0.64, 0.6]])
    e = rot.rotmat_to_euler(M)
    assert np.isclose(e[1], -np.arcsin(-0.8))
    c = np.cos(e[1])
    assert np.isclose(e[0], np.arctan2(0.0 / c, 0.6 / c))
    assert np.isclose(e[2], np.arctan2(0.48 / c, 0.36 / c))
    # Gimbal cases as the protocol states them.
    G = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    assert np.allclose(rot.rotmat_to_euler(G), [np.arctan2(0.0, 1.0), -np.pi / 2, 0.0])
    G2 = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    assert np.allclose(rot.rotmat_to_euler(G2), [np.arctan2(0.0, -1.0), np.pi / 2, 0.0])


def test_euler_round_trip_random():
    rng = np.random.default_rng(1)
    e = np.stack([rng.uniform(-np.pi, np.pi, 300), rng.uniform(-1.5, 1.5, 300), rng.uniform(-np.pi, np.pi, 300)], 1)
    assert np.allclose(rot.rotmat_to_euler(rot.euler_to_rotmat(e)), e, atol=1e-9)


def test_torch_twin_matches_numpy():
    torch = pytest.importorskip("torch")
    from hri_envs.motion import rotations_torch as rt

    rng = np.random.default_rng(2)
    r = random_rotvecs(rng, 200, rng.uniform(0, np.pi, 200))
    R_np = rot.expmap_to_rotmat(r)
    R_t = rt.expmap_to_rotmat(torch.tensor(r))
    assert np.allclose(R_t.numpy(), R_np, atol=1e-12)
    assert np.allclose(rt.rotmat_to_euler(R_t).numpy(), rot.rotmat_to_euler(R_np), atol=1e-9)
    pred = rng.normal(scale=0.5, size=(4, 25, 99))
    gt = rng.normal(scale=0.5, size=(4, 25, 99))
    assert np.allclose(rt.euler_error(torch.tensor(pred), torch.tensor(gt)).numpy(), euler_error(pred, gt), atol=1e-9)
    # Gradients flow.
    x = torch.tensor(pred, requires_grad=True)
    rt.euler_error(x, torch.tensor(gt)).sum().backward()
    assert torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0


def test_euler_error_rules():
    rng = np.random.default_rng(3)
    gt = np.zeros((25, 99))
    # One joint (columns 9..11, joint 2) moves about x: its Euler E1 column varies, the rest are constant.
    gt[:, 9] = np.linspace(0.0, 0.5, 25)
    pred = gt.copy()
    assert np.allclose(euler_error(pred, gt), 0.0)
    # An error in a constant column is ignored (std rule); in the moving column it counts.
    pred_const = gt.copy()
    pred_const[:, 15] = 0.3
    assert np.allclose(euler_error(pred_const, gt), 0.0)
    pred_move = gt.copy()
    pred_move[:, 9] += 0.1
    # Exp-map about x by a: Euler E1 = -(-a)... check magnitude 0.1 in the kept column.
    assert np.allclose(euler_error(pred_move, gt), 0.1, atol=1e-6)
    # Global columns 0..5 are zeroed: errors there never count.
    pred_root = gt.copy()
    pred_root[:, :6] = rng.normal(size=(25, 6))
    assert np.allclose(euler_error(pred_root, gt), 0.0)
    with pytest.raises(ValueError, match="99"):
        euler_error(np.zeros((25, 98)), np.zeros((25, 98)))

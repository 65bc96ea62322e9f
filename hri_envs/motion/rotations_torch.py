"""Torch twin of :mod:`hri_envs.motion.rotations` and of the protocol's Euler error.

Same formulas, differentiable and device-agnostic, for predictors that train on a GPU or
need gradients through rotations. Importing this module imports torch; nothing in
``import hri_envs`` does.
"""

from __future__ import annotations

import torch

from .rotations import EPS32


def skew(v: torch.Tensor) -> torch.Tensor:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    zero = torch.zeros_like(v[..., 0])
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(v.shape[:-1] + (3, 3))


def expmap_to_rotmat(r: torch.Tensor) -> torch.Tensor:
    """Exp-maps (..., 3) -> rotation matrices (..., 3, 3), Rodrigues with the eps32 rule."""
    theta = torch.linalg.norm(r, dim=-1, keepdim=True)
    k = skew(r / (theta + EPS32))
    theta = theta[..., None]
    eye = torch.eye(3, dtype=r.dtype, device=r.device)
    return eye + torch.sin(theta) * k + (1.0 - torch.cos(theta)) * (k @ k)


def rotmat_to_euler(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) -> protocol Euler angles (..., 3)."""
    r02 = R[..., 0, 2]
    gimbal = (r02 == 1.0) | (r02 == -1.0)
    e2 = -torch.asin(r02.clamp(-1.0, 1.0))
    c = torch.where(gimbal, torch.ones_like(e2), torch.cos(e2))
    e1 = torch.atan2(R[..., 1, 2] / c, R[..., 2, 2] / c)
    e3 = torch.atan2(R[..., 0, 1] / c, R[..., 0, 0] / c)
    d = torch.atan2(R[..., 0, 1], R[..., 0, 2])
    e1 = torch.where(gimbal, d, e1)
    e2 = torch.where(
        r02 == -1.0, torch.full_like(e2, torch.pi / 2), torch.where(r02 == 1.0, torch.full_like(e2, -torch.pi / 2), e2)
    )
    e3 = torch.where(gimbal, torch.zeros_like(e3), e3)
    return torch.stack([e1, e2, e3], dim=-1)


def expmap_to_euler(angles: torch.Tensor) -> torch.Tensor:
    """(..., 99) exp-map vectors -> (..., 99) with joints as Euler angles, root zeroed."""
    joints = angles[..., 3:].reshape(angles.shape[:-1] + (32, 3))
    euler = rotmat_to_euler(expmap_to_rotmat(joints)).reshape(angles.shape[:-1] + (96,))
    return torch.cat([torch.zeros_like(angles[..., :6]), euler[..., 3:]], dim=-1)


def euler_error(prediction: torch.Tensor, target: torch.Tensor, std_threshold: float = 1e-4) -> torch.Tensor:
    """Torch twin of :func:`hri_envs.motion.metrics.euler_error`: (..., T, 99) -> (..., T)."""
    pred_e, gt_e = expmap_to_euler(prediction), expmap_to_euler(target)
    keep = (gt_e.std(dim=-2, unbiased=False, keepdim=True) > std_threshold).to(gt_e.dtype)
    return torch.sqrt((((gt_e - pred_e) * keep) ** 2).sum(dim=-1))

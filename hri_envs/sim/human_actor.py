"""The replayed person: a kinematic stick body of capsules, one per bone.

The bodies are created once per scene (visual shapes only, no collision, no mass) and moved
every control step with ``resetBasePositionAndOrientation``; nothing is created per step.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from ..motion import skeleton as sk

# Limbs thicker than the spine line so the silhouette reads as a person in a render.
_RADIUS = {"centre": 0.06, "left": 0.045, "right": 0.045}
_COLOURS = {"centre": (0.85, 0.65, 0.5, 1.0), "left": (0.25, 0.45, 0.85, 1.0), "right": (0.85, 0.3, 0.25, 1.0)}


def quats_from_z(directions: np.ndarray) -> np.ndarray:
    """(N, 3) directions -> (N, 4) quaternions (x, y, z, w) rotating +z onto each (a capsule's
    axis is z). Vectorised: the actor calls it once per step for all bones."""
    d = directions / np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-9)
    # Half-way vector trick: q = (z x d, 1 + z.d) normalised; z x d = (-d_y, d_x, 0).
    q = np.stack([-d[:, 1], d[:, 0], np.zeros(len(d)), 1.0 + d[:, 2]], axis=1)
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    flipped = norm[:, 0] < 1e-9  # d = -z: a half-turn about x
    q[flipped] = (1.0, 0.0, 0.0, 0.0)
    norm[flipped] = 1.0
    return q / norm


class HumanActor:
    """Capsule bodies for ``skeleton.BONES`` plus a head sphere, in one pybullet client."""

    def __init__(self, client: int, alpha: float = 1.0, colour: tuple | None = None, thickness: float = 1.0):
        self.client = client
        self.bones = sk.BONES
        self._parents = np.array([b[0] for b in self.bones])
        self._children = np.array([b[1] for b in self.bones])
        self.body_ids: list[int] = []
        for parent, child in self.bones:
            side = sk.SIDES[child] if sk.SIDES[child] != "centre" else sk.SIDES[parent]
            rgba = (colour[:3] + (alpha,)) if colour else _COLOURS[side][:3] + (alpha,)
            radius = thickness * (_RADIUS[side] if child not in (sk.HEAD_TOP,) else 0.05)
            length = max(float(sk.BONE_LENGTHS_M[child]) - radius, 0.01)
            vis = p.createVisualShape(
                p.GEOM_CAPSULE, radius=radius, length=length, rgbaColor=rgba, physicsClientId=client
            )
            self.body_ids.append(
                p.createMultiBody(
                    baseMass=0.0,
                    baseCollisionShapeIndex=-1,
                    baseVisualShapeIndex=vis,
                    basePosition=[0, 0, -10],
                    physicsClientId=client,
                )
            )
        head_rgba = (colour[:3] + (alpha,)) if colour else _COLOURS["centre"][:3] + (alpha,)
        head_vis = p.createVisualShape(
            p.GEOM_SPHERE, radius=0.1 * thickness, rgbaColor=head_rgba, physicsClientId=client
        )
        self.head_id = p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=head_vis,
            basePosition=[0, 0, -10],
            physicsClientId=client,
        )

    def set_pose(self, joints_world: np.ndarray) -> None:
        """Place the capsules along the bones of a (32, 3) pose in world coordinates."""
        a, b = joints_world[self._parents], joints_world[self._children]
        centres = ((a + b) / 2).tolist()
        quats = quats_from_z(b - a).tolist()
        for body, centre, quat in zip(self.body_ids, centres, quats):
            p.resetBasePositionAndOrientation(body, centre, quat, physicsClientId=self.client)
        head = (0.5 * (joints_world[sk.HEAD] + joints_world[sk.HEAD_TOP])).tolist()
        p.resetBasePositionAndOrientation(self.head_id, head, (0, 0, 0, 1), physicsClientId=self.client)

    def hide(self) -> None:
        for body in self.body_ids + [self.head_id]:
            p.resetBasePositionAndOrientation(body, [0, 0, -10], (0, 0, 0, 1), physicsClientId=self.client)

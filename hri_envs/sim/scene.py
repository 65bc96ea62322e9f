"""One PyBullet world: the floor, Pepper at the origin facing +x, the person facing it.

The person's poses arrive in the actor's own frame (:func:`hri_envs.motion.in_place_joints`:
facing +x, feet on the floor); the scene turns them to face the robot at ``distance``.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from ..robots.pepper_sim import SUBSTEPS, PyBulletPepper, setup_physics
from .display import require_display
from .human_actor import HumanActor

# Facing the robot: the actor's +x (its forward) becomes the world's -x.
_FACE_ROBOT = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])


class Scene:
    def __init__(self, distance: float = 2.0, gui: bool = False, ghost: bool = False):
        if gui:
            require_display("the PyBullet GUI", "run without it (rgb_array rendering works headless)")
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        self.distance = float(distance)
        setup_physics(self.client)
        floor_vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[4, 4, 0.01], rgbaColor=[0.82, 0.82, 0.78, 1], physicsClientId=self.client
        )
        # Visual only: the base is fixed and the actor kinematic, so nothing needs to touch it.
        self.floor = p.createMultiBody(0, -1, floor_vis, basePosition=[0, 0, -0.01], physicsClientId=self.client)
        # Backdrops behind each body, so a white robot stands out in renders (visual only).
        wall = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[0.02, 4, 1.5], rgbaColor=[0.55, 0.63, 0.72, 1], physicsClientId=self.client
        )
        for x in (-2.0, self.distance + 2.0):
            p.createMultiBody(0, -1, wall, basePosition=[x, 0, 1.5], physicsClientId=self.client)
        self.robot = PyBulletPepper(self.client)
        self.person = HumanActor(self.client)
        # The forecast as a thin green skeleton: the headless renderer has no transparency, so a
        # thinner body shows where the forecast leaves the person and hides where they agree.
        self.ghost = HumanActor(self.client, colour=(0.1, 0.85, 0.2), thickness=0.45) if ghost else None
        self._offset = np.array([self.distance, 0.0, 0.0])

    def to_world(self, joints_actor: np.ndarray) -> np.ndarray:
        return joints_actor @ _FACE_ROBOT.T + self._offset

    def set_person(self, joints_actor: np.ndarray) -> None:
        self.person.set_pose(self.to_world(joints_actor))

    def set_ghost(self, joints_actor: np.ndarray) -> None:
        if self.ghost is not None:
            self._ghost_world = self.to_world(joints_actor)
            self.ghost.set_pose(self._ghost_world)

    def step_physics(self) -> None:
        for _ in range(SUBSTEPS):
            p.stepSimulation(physicsClientId=self.client)

    def _camera(self, eye, target, fov, width, height) -> tuple[np.ndarray, np.ndarray]:
        view = p.computeViewMatrix(
            cameraEyePosition=eye, cameraTargetPosition=target, cameraUpVector=[0, 0, 1], physicsClientId=self.client
        )
        proj = p.computeProjectionMatrixFOV(
            fov=fov, aspect=width / height, nearVal=0.05, farVal=20.0, physicsClientId=self.client
        )
        _, _, rgba, _, seg = p.getCameraImage(
            width, height, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=self.client
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
        return rgb, np.asarray(seg, dtype=np.int64).reshape(height, width) & ((1 << 24) - 1)

    def render(self, width: int = 480, height: int = 320, segmentation: bool = False):
        """An RGB frame (H, W, 3) uint8: Pepper seen from the person's side on the left, the
        person (and the forecast ghost) seen from the robot's side on the right. With
        ``segmentation``, also the (H, W) body id of every pixel (-1 for none)."""
        half = width // 2
        d = self.distance
        # The robot's view is taken from just in front of the person: a forecast ghost that
        # reaches towards the robot would pass through that camera, so it sits out this view.
        ghost = self.ghost
        ghost_pose = getattr(self, "_ghost_world", None) if ghost is not None else None
        if ghost is not None and ghost_pose is not None:
            ghost.set_pose(ghost_pose + np.array([0.0, 0.0, -50.0]))
        (robot_view, robot_seg) = self._camera([min(1.7, d - 0.25), -0.35, 1.05], [0.0, 0.0, 0.72], 50.0, half, height)
        if ghost is not None and ghost_pose is not None:
            ghost.set_pose(ghost_pose)
        # Over the robot's head, so the robot never blocks the view of the person.
        (person_view, person_seg) = self._camera([-0.5, 0.0, 1.75], [d, 0.0, 0.95], 54.0, width - half, height)
        frame = np.concatenate([robot_view, person_view], axis=1)
        frame[:, half - 1 : half + 1] = 40  # a divider between the two views
        if not segmentation:
            return frame
        seg = np.concatenate([robot_seg, person_seg], axis=1)
        seg[seg == (1 << 24) - 1] = -1
        return frame, seg

    def close(self) -> None:
        try:
            p.disconnect(physicsClientId=self.client)
        except p.error:
            pass  # already gone

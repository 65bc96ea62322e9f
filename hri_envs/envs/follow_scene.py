"""The PyBullet world of ``hri_envs/PepperFollow-v0``: a floor with a 1 m grid, Pepper's base
where the engine has it, the person walking their path and the path forecast as green dots.

Rendered from above and behind the robot, looking at the point between robot and person, so
both stay in view however far they walk; the grid shows the floor moving under them.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from ..robots.pepper_sim import PyBulletPepper, setup_physics
from ..sim.display import require_display
from ..sim.human_actor import HumanActor
from ..sim.scene import Scene

#: The grid's half extent (m) and the number of forecast dots drawn.
FLOOR_HALF = 12.0
FORECAST_DOTS = 5


class FollowScene(Scene):
    """One PyBullet client holding Pepper, the person and the forecast dots (see the module
    docstring); ``ghost`` adds the dots."""

    def __init__(self, gui: bool = False, ghost: bool = False):
        if gui:
            require_display("the PyBullet GUI", "run without it (rgb_array rendering works headless)")
        self.client = cid = p.connect(p.GUI if gui else p.DIRECT)
        self.distance = 1.5
        setup_physics(cid)
        floor = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[FLOOR_HALF, FLOOR_HALF, 0.01], rgbaColor=[0.82, 0.82, 0.78, 1], physicsClientId=cid
        )
        p.createMultiBody(0, -1, floor, basePosition=[0, 0, -0.01], physicsClientId=cid)
        line = [0.55, 0.55, 0.52, 1]
        along_x = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[FLOOR_HALF, 0.01, 0.002], rgbaColor=line, physicsClientId=cid
        )
        along_y = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[0.01, FLOOR_HALF, 0.002], rgbaColor=line, physicsClientId=cid
        )
        for k in np.arange(-FLOOR_HALF, FLOOR_HALF + 0.5):
            p.createMultiBody(0, -1, along_x, basePosition=[0, float(k), 0.0], physicsClientId=cid)
            p.createMultiBody(0, -1, along_y, basePosition=[float(k), 0, 0.0], physicsClientId=cid)
        self.robot = PyBulletPepper(cid)
        self.person = HumanActor(cid)
        self.ghost = None  # the pose ghost of the facing envs: here the path forecast's dots
        self._dots: list[int] = []
        if ghost:
            dot = p.createVisualShape(p.GEOM_SPHERE, radius=0.06, rgbaColor=[0.1, 0.8, 0.2, 1], physicsClientId=cid)
            self._dots = [
                p.createMultiBody(0, -1, dot, basePosition=[0, 0, -5], physicsClientId=cid)
                for _ in range(FORECAST_DOTS)
            ]
        self._robot_xy = np.zeros(2)
        self._person_xy = np.array([self.distance, 0.0])

    def place_robot(self, pose: np.ndarray, angles: np.ndarray | None = None) -> None:
        """The base at ``pose`` (x, y, heading); with ``angles`` (12,), the joints there too."""
        self.robot.set_base_pose((float(pose[0]), float(pose[1]), 0.0), float(pose[2]))
        if angles is not None:
            self.robot.reset_pose(angles)
        self._robot_xy = np.asarray(pose[:2], dtype=np.float64)

    def place_person(self, joints_actor: np.ndarray, xy: np.ndarray, heading: float) -> None:
        """The actor's (32, 3) in-place pose (facing +x, pelvis above the origin) walked to
        ``xy`` facing ``heading``."""
        c, s = np.cos(heading), np.sin(heading)
        turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self.person.set_pose(np.asarray(joints_actor) @ turn.T + np.array([xy[0], xy[1], 0.0]))
        self._person_xy = np.asarray(xy, dtype=np.float64)

    def place_forecast(self, path: np.ndarray) -> None:
        """Dots along the (F, 2) forecast path, evenly spaced to its end."""
        if not self._dots:
            return
        picks = np.linspace(0, len(path) - 1, len(self._dots)).round().astype(int)
        for body, k in zip(self._dots, picks):
            xy = path[k]
            p.resetBasePositionAndOrientation(
                body, [float(xy[0]), float(xy[1]), 0.05], (0, 0, 0, 1), physicsClientId=self.client
            )

    def render(self, width: int = 480, height: int = 320, segmentation: bool = False):
        """An RGB frame (H, W, 3) uint8 from above and behind the robot, looking at the point
        between robot and person (with ``segmentation``, also the body id of every pixel)."""
        mid = 0.5 * (self._robot_xy + self._person_xy)
        gap = float(np.linalg.norm(self._person_xy - self._robot_xy))
        back = 2.6 + 0.6 * gap
        eye = [float(mid[0] - back), float(mid[1] - 0.6 * back), 2.2 + 0.4 * gap]
        rgb, seg = self._camera(eye, [float(mid[0]), float(mid[1]), 0.6], 55.0, width, height)
        if not segmentation:
            return rgb
        seg[seg == (1 << 24) - 1] = -1
        return rgb, seg

"""Abstract robot interface shared by the simulated Pepper and a real-robot bridge.

Everything the environments need from a robot is here: the ordered joint names,
limits, position commands and the joint state.  Angles are radians in SoftBank's
(NAOqi) conventions, so a vector of targets means the same on the simulator and on a
real Pepper.  numpy only.
"""

from __future__ import annotations

import abc

import numpy as np

#: The 12 joints the environments control, in this order everywhere (actions,
#: observations, retargeted targets, rewards).
CONTROLLED_JOINTS: tuple[str, ...] = (
    "HeadYaw",
    "HeadPitch",
    "LShoulderPitch",
    "LShoulderRoll",
    "LElbowYaw",
    "LElbowRoll",
    "LWristYaw",
    "RShoulderPitch",
    "RShoulderRoll",
    "RElbowYaw",
    "RElbowRoll",
    "RWristYaw",
)


class Robot(abc.ABC):
    """Minimal position-controlled robot.

    Subclasses set ``joint_names`` and the float64 arrays ``lower``, ``upper`` and
    ``velocity_limits`` (all in ``joint_names`` order) and implement ``_send``,
    ``joint_state`` and ``close``.
    """

    joint_names: tuple[str, ...] = CONTROLLED_JOINTS
    lower: np.ndarray
    upper: np.ndarray
    velocity_limits: np.ndarray

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def clamp(self, targets: np.ndarray) -> np.ndarray:
        """Clamp a (n,) target vector to the joint limits (NaN -> current-safe midpoint)."""
        t = np.asarray(targets, dtype=np.float64).reshape(-1)
        if t.shape[0] != self.num_joints:
            raise ValueError(f"expected {self.num_joints} targets, got shape {np.shape(targets)}")
        mid = 0.5 * (self.lower + self.upper)
        t = np.where(np.isfinite(t), t, mid)
        return np.clip(t, self.lower, self.upper)

    def command(self, targets: np.ndarray) -> np.ndarray:
        """Send position targets (radians, ``joint_names`` order), clamped to the limits first.

        Returns:
            The clamped targets actually sent.
        """
        t = self.clamp(targets)
        self._send(t)
        return t

    @abc.abstractmethod
    def _send(self, targets: np.ndarray) -> None:
        """Send already clamped targets to the robot."""

    @abc.abstractmethod
    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (positions, velocities), float64 (n,) arrays in ``joint_names`` order."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the robot (remove the body / disconnect the bridge)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

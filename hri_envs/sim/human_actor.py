"""The replayed person: a kinematic body of capsules and spheres that a detector trained on
real people reads as one.

Two looks share the machinery. The person (the default) is dressed: skin-coloured head,
neck, forearms and hands, a shirt over a torso as wide and deep as an adult's, trousers and
shoes, hair and eyes on the head so that a face shows which way the person faces, and the
same colours on both sides of the body, as a real person's. The forecast ghost (``colour``
given) is a thin stick figure, one capsule per bone.

The bodies are created once per scene (visual shapes only, no collision, no mass) and moved
every control step with ``resetBasePositionAndOrientation``; nothing is created per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from ..motion import skeleton as sk

SKIN = (0.87, 0.68, 0.55)
SHIRT = (0.72, 0.22, 0.2)
TROUSERS = (0.2, 0.3, 0.55)
SHOES = (0.12, 0.1, 0.1)
HAIR = (0.2, 0.13, 0.08)
EYES = (0.08, 0.06, 0.06)
#: The head sphere's radius (m); the eyes sit on its surface.
HEAD_RADIUS = 0.1


@dataclass(frozen=True)
class Part:
    """One capsule between two points, each a weighted sum of joints ({joint: weight})."""

    start: dict[int, float]
    end: dict[int, float]
    radius: float
    rgb: tuple[float, float, float]


def _at(joint: int) -> dict[int, float]:
    return {joint: 1.0}


def _between(a: int, b: int, t: float) -> dict[int, float]:
    return {a: 1.0 - t, b: t}


def _dressed_parts() -> list[Part]:
    parts = [
        Part(_at(sk.R_HIP), _at(sk.L_HIP), 0.085, TROUSERS),  # the pelvis
        Part(_between(sk.PELVIS, 12, 0.3), _at(12), 0.11, SHIRT),  # the belly
        Part(_at(sk.R_SHOULDER), _at(sk.L_SHOULDER), 0.075, SHIRT),  # across the chest
        Part(_at(sk.THORAX), _at(sk.HEAD), 0.05, SKIN),  # the neck
    ]
    for hip, shoulder, elbow, wrist, hand, knee, ankle, toe, toe_end in (
        (sk.R_HIP, sk.R_SHOULDER, sk.R_ELBOW, sk.R_WRIST, sk.R_HAND, sk.R_KNEE, sk.R_ANKLE, sk.R_TOE, 5),
        (sk.L_HIP, sk.L_SHOULDER, sk.L_ELBOW, sk.L_WRIST, sk.L_HAND, sk.L_KNEE, sk.L_ANKLE, sk.L_TOE, 10),
    ):
        parts += [
            Part(_between(hip, shoulder, 0.25), _between(hip, shoulder, 0.92), 0.08, SHIRT),  # a flank
            Part(_at(shoulder), _at(elbow), 0.05, SHIRT),  # a sleeve
            Part(_at(elbow), _at(wrist), 0.038, SKIN),
            Part(_at(wrist), _at(hand), 0.035, SKIN),
            Part(_at(hip), _at(knee), 0.075, TROUSERS),
            Part(_at(knee), _at(ankle), 0.055, TROUSERS),
            Part(_at(ankle), _at(toe), 0.045, SHOES),
            Part(_at(toe), _at(toe_end), 0.04, SHOES),
        ]
    return parts


def _stick_parts(rgb: tuple[float, float, float], thickness: float) -> list[Part]:
    return [
        Part(_at(a), _at(b), thickness * (0.06 if sk.SIDES[b] == "centre" else 0.045), rgb)
        for a, b in sk.BONES
        if b != sk.HEAD_TOP
    ]


def _standing_pose() -> np.ndarray:
    """Joint positions of an upright person, arms and legs hanging, from the skeleton's bone
    lengths: the capsules' lengths for the parts that do not follow one bone (a part along a
    bone has the bone's length in any pose)."""
    out = np.zeros((sk.NUM_JOINTS, 3))
    lateral = {sk.R_HIP: -1.0, sk.L_HIP: 1.0, sk.R_SHOULDER: -1.0, sk.L_SHOULDER: 1.0}
    for j, parent in enumerate(sk.PARENTS):
        if parent < 0:
            continue
        length = float(np.linalg.norm(sk.OFFSETS_M[j]))
        if j in lateral:
            step = (0.0, lateral[j] * length, 0.0)
        elif sk.SIDES[j] == "centre" or parent == 12:  # the spine and the collar bones go up
            step = (0.0, 0.0, length)
        else:
            step = (0.0, 0.0, -length)
        out[j] = out[parent] + np.array(step)
    return out


def _weights(points: list[dict[int, float]]) -> np.ndarray:
    w = np.zeros((len(points), sk.NUM_JOINTS))
    for i, point in enumerate(points):
        for joint, weight in point.items():
            w[i, joint] = weight
    return w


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


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-9)


class HumanActor:
    """The person's bodies in one pybullet client: the dressed look by default, a stick figure
    of ``colour`` (and ``thickness``, a scale of its radii) when ``colour`` is given.

    ``body_ids`` are the capsules and the head's details, ``head_id`` the head sphere.
    """

    def __init__(self, client: int, alpha: float = 1.0, colour: tuple | None = None, thickness: float = 1.0):
        self.client = client
        self.dressed = colour is None
        stick_rgb = (0.0, 0.0, 0.0) if colour is None else (float(colour[0]), float(colour[1]), float(colour[2]))
        parts = _dressed_parts() if self.dressed else _stick_parts(stick_rgb, thickness)
        self._start = _weights([part.start for part in parts])
        self._end = _weights([part.end for part in parts])
        rest = _standing_pose()
        rest_lengths = np.linalg.norm(self._end @ rest - self._start @ rest, axis=1)
        self._capsules = [
            self._body(
                p.GEOM_CAPSULE, part.rgb, alpha, radius=part.radius, length=max(float(length) - part.radius, 0.01)
            )
            for part, length in zip(parts, rest_lengths)
        ]
        skin = SKIN if self.dressed else stick_rgb
        self.head_id = self._body(p.GEOM_SPHERE, skin, alpha, radius=HEAD_RADIUS * (1.0 if self.dressed else thickness))
        self._details: list[int] = []
        if self.dressed:
            hair = self._body(p.GEOM_SPHERE, HAIR, alpha, radius=HEAD_RADIUS * 1.02)
            eyes = [self._body(p.GEOM_SPHERE, EYES, alpha, radius=0.014) for _ in range(2)]
            self._details = [hair, *eyes]
        self.body_ids: list[int] = self._capsules + self._details

    def _body(self, shape: int, rgb: tuple, alpha: float, **size: float) -> int:
        vis = p.createVisualShape(shape, rgbaColor=tuple(rgb) + (alpha,), physicsClientId=self.client, **size)
        return p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=vis,
            basePosition=[0, 0, -10],
            physicsClientId=self.client,
        )

    def _head_details(self, joints: np.ndarray, centre: np.ndarray) -> list[np.ndarray]:
        """Where the hair and the eyes go: the face looks along the body's left-to-right line
        crossed with the head's axis (the person's forward)."""
        up = _unit(joints[sk.HEAD_TOP] - joints[sk.HEAD])
        left = joints[sk.L_SHOULDER] - joints[sk.R_SHOULDER]
        left = _unit(left - up * float(left @ up))
        forward = np.cross(left, up)
        hair = centre - 0.03 * forward + 0.012 * up
        eye = centre + 0.92 * HEAD_RADIUS * forward + 0.02 * up
        return [hair, eye + 0.035 * left, eye - 0.035 * left]

    def set_pose(self, joints_world: np.ndarray) -> None:
        """Place the bodies on a (32, 3) pose in world coordinates."""
        joints = np.asarray(joints_world, dtype=np.float64)
        a, b = self._start @ joints, self._end @ joints
        centres = ((a + b) / 2).tolist()
        quats = quats_from_z(b - a).tolist()
        for body, centre, quat in zip(self._capsules, centres, quats):
            p.resetBasePositionAndOrientation(body, centre, quat, physicsClientId=self.client)
        head = 0.5 * (joints[sk.HEAD] + joints[sk.HEAD_TOP])
        p.resetBasePositionAndOrientation(self.head_id, head.tolist(), (0, 0, 0, 1), physicsClientId=self.client)
        if self._details:
            for body, at in zip(self._details, self._head_details(joints, head)):
                p.resetBasePositionAndOrientation(body, at.tolist(), (0, 0, 0, 1), physicsClientId=self.client)

    def hide(self) -> None:
        for body in self.body_ids + [self.head_id]:
            p.resetBasePositionAndOrientation(body, [0, 0, -10], (0, 0, 0, 1), physicsClientId=self.client)

"""The replayed person's look: dressed like a real person (one colour scheme on both sides,
a face on the front of the head), and the forecast ghost a thin stick figure."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from hri_envs.motion import in_place_joints, skeleton as sk, synthetic_clip
from hri_envs.sim.human_actor import HEAD_RADIUS, SKIN, HumanActor
from hri_envs.sim.scene import Scene


@pytest.fixture(scope="module")
def scene():
    s = Scene(distance=3.25, ghost=True)
    yield s
    s.close()


def _colour(client: int, body: int) -> tuple[float, ...]:
    return tuple(round(c, 3) for c in p.getVisualShapeData(body, physicsClientId=client)[0][7][:3])


def _mirror(joint: int) -> int:
    name = sk.JOINT_NAMES[joint]
    other = name.replace("Left", "#").replace("Right", "Left").replace("#", "Right")
    return sk.JOINT_NAMES.index(other)


def test_the_person_wears_the_same_colours_on_both_sides(scene):
    """A real person has no left/right colour code: every part has a mirror part of the same
    colour and radius (the stick actor's blue left and red right limbs pulled BlazePose's
    left arm towards the body)."""
    actor = scene.person
    colours = [_colour(scene.client, b) for b in actor.body_ids[: len(actor._start)]]
    ends = [(tuple(np.nonzero(s)[0]), tuple(np.nonzero(e)[0])) for s, e in zip(actor._start, actor._end)]
    for i, (start, end) in enumerate(ends):
        mirrored = (tuple(sorted(_mirror(j) for j in start)), tuple(sorted(_mirror(j) for j in end)))
        twins = [k for k, (s, e) in enumerate(ends) if {s, e} == set(mirrored)]
        assert twins, f"part {i} ({start} -> {end}) has no mirror part"
        assert all(colours[k] == colours[i] for k in twins)
    assert len(set(colours)) >= 4  # skin, shirt, trousers, shoes
    assert _colour(scene.client, actor.head_id) == tuple(round(c, 3) for c in SKIN)


def test_the_face_looks_where_the_person_faces(scene):
    """The eyes sit on the head's front, either side of its centre line: towards the robot
    while the person faces it, away from it when the person turns round."""
    pose = in_place_joints(synthetic_clip("waving", seed=0).angles[:1])[0]
    for turn, towards_robot in ((0.0, True), (np.pi, False)):
        c, s = np.cos(turn), np.sin(turn)
        turned = pose @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T
        scene.set_person(turned)
        world = scene.to_world(turned)
        head = 0.5 * (world[sk.HEAD] + world[sk.HEAD_TOP])
        hair, *eyes = (
            np.array(p.getBasePositionAndOrientation(b, physicsClientId=scene.client)[0]) for b in scene.person._details
        )
        for eye in eyes:
            ahead = head[0] - eye[0]  # the robot is at the origin, the person at +x
            assert (ahead > 0.8 * HEAD_RADIUS) == towards_robot and abs(ahead) > 0.8 * HEAD_RADIUS
        assert abs(eyes[0][1] - eyes[1][1]) == pytest.approx(0.07, abs=0.01)
        assert (hair[0] - head[0] > 0) == towards_robot  # the hair sits behind the face


def test_the_person_is_as_wide_as_an_adult_in_the_robot_s_camera(scene):
    """The dressed torso spans an adult's shoulder width (0.4-0.55 m with the arms at the
    sides) in Pepper's camera image; the ghost's stick figure is thin and one colour."""
    from hri_envs.perception import SimulatedPerception

    per = SimulatedPerception(scene, keep_images=False, roi_margin=None)
    pose = in_place_joints(synthetic_clip("walking", seed=0).angles[:1])[0]
    scene.set_person(pose)
    scene.set_ghost(pose + np.array([0.0, 0.0, -50.0]))  # out of view
    rgb, depth, seg = __import__("hri_envs.perception.camera", fromlist=["x"]).render_rgbd(
        scene.client, per.camera, segmentation=True
    )
    world = scene.to_world(pose)
    uv, z = per.camera.project(world[[sk.R_SHOULDER, sk.L_SHOULDER, sk.PELVIS]])
    row = int(round(0.5 * (uv[0, 1] + uv[2, 1])))  # the chest, between shoulders and pelvis
    person = np.isin(seg[row], scene.person.body_ids)
    width_m = person.sum() * float(z.mean()) / per.camera.fx
    assert 0.35 < width_m < 0.6, width_m
    ghost = HumanActor(scene.client, colour=(0.1, 0.85, 0.2), thickness=0.45)
    assert not ghost.dressed and not ghost._details
    assert {_colour(scene.client, b) for b in ghost.body_ids} == {(0.1, 0.85, 0.2)}

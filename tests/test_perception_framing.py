"""The camera framing (placement, head pitch, camera) keeps the whole person in view.

The S11 test reads Human3.6M (``HRI_H36M_DIR``) and skips without it; the others use the
generated motion. No rendering: the joints are projected through the camera model.
"""

import os

import numpy as np
import pytest

from hri_envs.motion import SYNTHETIC_ACTIONS, in_place_joints, synthetic_clip
from hri_envs.perception import PERCEPTION_CAMERA, PERCEPTION_DISTANCE, PERCEPTION_HEAD, PinholeCamera
from hri_envs.perception.keypoints import EVALUATED_H36M

FACE_ROBOT = np.diag([-1.0, -1.0, 1.0])
#: 5 % of the image height: BlazePose needs the whole body in view, with a margin.
MARGIN_PX = 12


def _in_view(joints_actor, distance=PERCEPTION_DISTANCE, head=PERCEPTION_HEAD, camera=PERCEPTION_CAMERA):
    cam = PinholeCamera.from_pepper(camera, 320, 240, head_yaw=head[0], head_pitch=head[1])
    world = np.asarray(joints_actor) @ FACE_ROBOT.T + np.array([distance, 0.0, 0.0])
    uv, z = cam.project(world)
    assert np.all(z > 1.0)
    return cam.in_image(uv, margin=MARGIN_PX)


@pytest.mark.skipif(not os.environ.get("HRI_H36M_DIR"), reason="needs Human3.6M (HRI_H36M_DIR)")
def test_every_evaluated_joint_stays_in_view_over_s11_segments():
    from hri_envs.motion.h36m import H36MDataset

    ds = H36MDataset(None, subjects=[11])
    keys = sorted(k for k in ds.keys() if k[2] == 1)
    assert len(keys) >= 10
    for key in keys:
        joints = in_place_joints(ds.clip(*key).angles[:400])
        view = _in_view(joints)
        assert view[:, list(EVALUATED_H36M)].all(), f"{key}: an evaluated joint leaves the image"
        assert view.mean() > 0.999, f"{key}: {view.mean():.4f} of all 32 joints in view"
    # the old framing (2 m, HeadPitch 0.17) loses the head or the feet of most frames
    joints = in_place_joints(ds.clip(*keys[0]).angles[:400])
    assert _in_view(joints, 2.0, (0.0, 0.17)).all(axis=1).mean() < 0.5


def test_the_generated_motion_stays_in_view_and_the_head_pitch_is_a_real_peppers():
    for action in SYNTHETIC_ACTIONS:
        view = _in_view(in_place_joints(synthetic_clip(action, seed=0).angles))
        assert view[:, list(EVALUATED_H36M)].all(), action
    # NAOqi's documented HeadPitch range (rad): what a real robot can hold
    assert -0.7068 <= PERCEPTION_HEAD[1] <= 0.4451 and PERCEPTION_HEAD[0] == 0.0


def test_the_camera_envs_and_the_demonstrations_place_the_person_alike():
    from agents.demo_backends import SimRobot
    from hri_envs.envs.settings import EnvSettings

    assert EnvSettings(observation_source="camera").distance == PERCEPTION_DISTANCE
    assert EnvSettings().distance == 2.0  # mocap: unchanged
    assert EnvSettings(observation_source="camera", distance=2.5).distance == 2.5
    import inspect

    assert inspect.signature(SimRobot.__init__).parameters["distance"].default == PERCEPTION_DISTANCE

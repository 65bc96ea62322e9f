"""The person as Pepper's camera sees them: BlazePose on the rendered camera, four S11 actions.

    HRI_H36M_DIR=DIR python examples/perception_framing.py --out docs/results/perception_framing.png

Subject 11's actor (the dressed look the envs render) stands at the camera mode's framing
(``PERCEPTION_DISTANCE`` ahead, Pepper's head at ``PERCEPTION_HEAD``) and is read by BlazePose
through the same :class:`~hri_envs.perception.SimulatedPerception` the envs use; each panel is
one frame with the detected BODY_25 skeleton drawn over it and the true keypoints as white
crosses. Needs the ``pose`` extra (mediapipe) and Human3.6M.
"""

from __future__ import annotations

import argparse

import numpy as np
from PIL import Image

from hri_envs.motion import in_place_joints
from hri_envs.motion.h36m import H36MDataset
from hri_envs.perception import PERCEPTION_DISTANCE, SimulatedPerception
from hri_envs.perception.draw import draw_keypoints
from hri_envs.perception.keypoints import EVALUATED, h36m_to_body25
from hri_envs.sim.scene import Scene

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--out", default="perception_framing.png")
parser.add_argument("--actions", nargs="+", default=["directions", "greeting", "smoking", "walkingtogether"])
parser.add_argument("--frame", type=int, default=15, help="which frame of each 30-frame segment is drawn")
parser.add_argument("--start", type=int, default=300, help="the segments' first frame (25 fps)")
args = parser.parse_args()

dataset = H36MDataset(None, subjects=[11], actions=args.actions)
scene = Scene(distance=PERCEPTION_DISTANCE)
perception = SimulatedPerception(scene, detector="blazepose")
panels = []
for action in args.actions:
    joints = in_place_joints(dataset.clip(11, action, 1).angles[args.start : args.start + 30])
    perception.reset()
    for pose in joints[: args.frame + 1]:
        result = perception(pose)  # a stream: the tracker follows the person up to the drawn frame
    uv, _ = perception.camera.project(h36m_to_body25(result.truth_world)[list(EVALUATED)])
    drawn = draw_keypoints(result.rgb, result.keypoints2d, truth_uv=uv)
    # the tracker renders only its window: the rest of the frame, the full render behind it
    full = perception.render()[0] if perception.track_window else result.rgb
    outside = result.rgb.sum(axis=2) == 0
    drawn[outside] = full[outside]
    panels.append(np.asarray(Image.fromarray(drawn).resize((2 * drawn.shape[1], 2 * drawn.shape[0]), Image.NEAREST)))
scene.close()
Image.fromarray(np.concatenate(panels, axis=1)).save(args.out)
print(f"saved {args.out} ({len(panels)} panels, {PERCEPTION_DISTANCE} m, BlazePose)")

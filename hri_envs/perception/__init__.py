"""Perception: the paper's deployment path from the robot's camera to the forecaster.

    camera image -> BODY_25 keypoints (OpenPose, or the simulated detector)
                 -> + depth -> 3D keypoints (lifting)
                 -> the 32-joint exp-map frame of the dataset (conversion) -> forecaster

Modules: :mod:`.keypoints` (BODY_25 and its correspondence to Human3.6M, written down once),
:mod:`.camera` (pinhole model of Pepper's head cameras), :mod:`.depth_registration` (the
real robot's depth image re-projected into its top camera's pixels), :mod:`.detector`
(simulated 2D detector), :mod:`.openpose_json` (OpenPose JSON files and a live directory source),
:mod:`.lifting` (2D + depth -> 3D), :mod:`.conversion` (3D -> exp-map), :mod:`.pipeline`
(all of it in one object; what ``observation_source="camera"`` envs run), :mod:`.draw`.

numpy only; pybullet is imported inside the functions that render.

    >>> import numpy as np
    >>> from hri_envs.perception import PerceptionPipeline, PinholeCamera, parse_openpose
    >>> camera = PinholeCamera(300.0, 300.0, 160.0, 120.0, 320, 240, np.zeros(3), np.eye(3))
    >>> pipe = PerceptionPipeline(camera)
    >>> keypoints = parse_openpose({"people": []})  # or read_openpose_json("..._keypoints.json")
    >>> result = pipe.process(keypoints, np.full((240, 320), 2.0))  # depth in metres
    >>> result.frame.shape  # the exp-map frame for a forecaster
    (99,)
    >>> result.keypoints2d.person  # nobody in this frame: the pipeline says so
    False
"""

from .camera import PERCEPTION_CAMERA, PERCEPTION_DISTANCE, PERCEPTION_HEAD, PinholeCamera, render_rgbd
from .conversion import NEUTRAL_FRAME, ConversionResult, ExpmapConverter, body25_to_h36m
from .depth_registration import RGBDFrame, pepper_camera, register_depth, register_rgbd
from .detector import SimulatedDetector
from .draw import draw_keypoints
from .filtering import OneEuroFilter
from .keypoints import (
    BODY25_LIMBS,
    BODY25_NAMES,
    BODY25_TO_H36M,
    EVALUATED,
    EVALUATED_H36M,
    EVALUATED_NAMES,
    Keypoints2D,
    Keypoints3D,
    h36m_to_body25,
)
from .lifting import SURFACE_TO_CENTRE_M, lift
from .openpose_json import OpenPoseDirectory, OpenPoseFormatError, dumps_openpose, parse_openpose, read_openpose_json
from .pipeline import (
    ACTOR_SURFACE_TO_CENTRE_M,
    PerceptionPipeline,
    PerceptionResult,
    SimulatedPerception,
    reconstruction_errors,
)

__all__ = [
    "ACTOR_SURFACE_TO_CENTRE_M",
    "BODY25_LIMBS",
    "BODY25_NAMES",
    "BODY25_TO_H36M",
    "ConversionResult",
    "EVALUATED",
    "EVALUATED_H36M",
    "EVALUATED_NAMES",
    "ExpmapConverter",
    "Keypoints2D",
    "Keypoints3D",
    "NEUTRAL_FRAME",
    "OpenPoseDirectory",
    "OneEuroFilter",
    "OpenPoseFormatError",
    "PERCEPTION_CAMERA",
    "PERCEPTION_DISTANCE",
    "PERCEPTION_HEAD",
    "PerceptionPipeline",
    "PerceptionResult",
    "PinholeCamera",
    "RGBDFrame",
    "SURFACE_TO_CENTRE_M",
    "SimulatedDetector",
    "SimulatedPerception",
    "body25_to_h36m",
    "draw_keypoints",
    "dumps_openpose",
    "h36m_to_body25",
    "lift",
    "parse_openpose",
    "pepper_camera",
    "read_openpose_json",
    "reconstruction_errors",
    "register_depth",
    "register_rgbd",
    "render_rgbd",
]

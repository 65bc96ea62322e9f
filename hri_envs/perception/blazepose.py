"""A real 2D/3D pose detector on CPU: MediaPipe's BlazePose, mapped to BODY_25.

``detector="blazepose"`` in the perception pipeline. It needs the ``pose`` extra
(``pip install -e ".[pose]"``: mediapipe 0.10.14, whose wheel includes BlazePose's
person detector and its *full* landmark model, so nothing is downloaded; the lite and
heavy models are not in the wheel, hence only ``model_complexity=1``). mediapipe is
imported when a :class:`BlazePoseDetector` is built, never by ``import hri_envs``.

BlazePose gives 33 landmarks per image (one person, the most prominent), each with a
``visibility`` in [0, 1] (how likely the landmark is in view and not occluded), and the
same 33 as "world" landmarks: metres, origin at the hips' midpoint, axes along the
camera's (x right, y down, z away from the camera).

BlazePose 33 -> BODY_25 (:data:`BODY25_FROM_BLAZEPOSE`; R and L are the person's own on
both sides, as in OpenPose, so R maps to R by name):

=============  ==========================  =============  ==========================
BODY_25        BlazePose                   BODY_25        BlazePose
=============  ==========================  =============  ==========================
0 Nose         0 nose                      13 LKnee       25 left_knee
1 Neck         mid(11, 12) the shoulders   14 LAnkle      27 left_ankle
2 RShoulder    12 right_shoulder           15 REye        5 right_eye
3 RElbow       14 right_elbow              16 LEye        2 left_eye
4 RWrist       16 right_wrist              17 REar        8 right_ear
5 LShoulder    11 left_shoulder            18 LEar        7 left_ear
6 LElbow       13 left_elbow               19 LBigToe     31 left_foot_index
7 LWrist       15 left_wrist               20 LSmallToe   (none)
8 MidHip       mid(23, 24) the hips        21 LHeel       29 left_heel
9 RHip         24 right_hip                22 RBigToe     32 right_foot_index
10 RKnee       26 right_knee               23 RSmallToe   (none)
11 RAnkle      28 right_ankle              24 RHeel       30 right_heel
12 LHip        23 left_hip
=============  ==========================  =============  ==========================

* Neck and MidHip are derived as OpenPose defines them (it trains them as the midpoints of
  COCO's shoulders and hips), with the smaller of the two visibilities: a midpoint is only
  as sure as its less sure end.
* Confidence is the visibility. A landmark BlazePose places outside the image (it
  extrapolates the whole body) is "not found", confidence 0, as OpenPose would report it;
  the small toes, which BlazePose lacks, are never found.
* The pixel position is ``(x W - 0.5, y H - 0.5)`` for BlazePose's normalised ``(x, y)``:
  mediapipe measures from the image's top-left corner, OpenPose from the top-left pixel's
  centre.
* Facing (``facing="camera"``). BlazePose reads a person facing the camera as seen from
  behind now and then (on the simulated actor, about one frame in ten), which swaps every
  left and right label. A person mimicking the robot faces it, so with ``facing="camera"``
  a frame whose trunk has the person's left on the image's left (shoulders and hips summed)
  has its labels swapped back and its world landmarks mirrored front to back
  (:func:`face_camera`). Off (None) for videos of people who may turn away
  (:mod:`.video`).

Speed. In a stream (``tracking=True``) the detector runs BlazePose's landmark model itself on
the region its previous landmarks give (:mod:`.blazepose_tracker`, LiteRT), and mediapipe's
graph only finds the person, on a stream's first frame and after a loss: the same landmarks
within about a pixel, in about half the time a frame.

Logs. mediapipe's C++ side (TensorFlow Lite, absl) writes to the process's stderr when a
graph starts and at its first images, beneath Python. Those writes are sent to
``/dev/null`` while a :class:`BlazePoseDetector` builds or runs its graph
(:func:`quiet_native_stderr`), unless the environment variable :data:`LOGS_ENV`
(``HRI_ENVS_DETECTOR_LOGS=1``) asks for them.
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from dataclasses import dataclass

import numpy as np

from .blazepose_tracker import LandmarkTracker, LiteRTMissing, Region
from .keypoints import NUM_KEYPOINTS, Keypoints2D

#: The extra that installs mediapipe.
EXTRA = "pose"
#: The person detector's threshold: low, since the actor (and a person crouching) is found
#: with confidences of 0.1 to 0.5; a frame without anyone still finds nobody.
DETECTION_CONFIDENCE = 0.1
#: Landmarks less visible than this are not found (see :class:`BlazePoseDetector`).
MIN_VISIBILITY = 0.5
#: Under this landmark confidence the tracker hands back to the person detector.
TRACKING_CONFIDENCE = 0.5
_BLANK = np.zeros((64, 64, 3), np.uint8)
BLAZEPOSE_NAMES: tuple[str, ...] = (
    "nose",
    "left_eye_inner",
    "left_eye",
    "left_eye_outer",
    "right_eye_inner",
    "right_eye",
    "right_eye_outer",
    "left_ear",
    "right_ear",
    "mouth_left",
    "mouth_right",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_pinky",
    "right_pinky",
    "left_index",
    "right_index",
    "left_thumb",
    "right_thumb",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_heel",
    "right_heel",
    "left_foot_index",
    "right_foot_index",
)
NUM_LANDMARKS = 33
#: BODY_25 keypoint -> the BlazePose landmark it is (one landmark) or the midpoint of (two).
BODY25_FROM_BLAZEPOSE: dict[int, tuple[int, ...]] = {
    0: (0,),
    1: (11, 12),
    2: (12,),
    3: (14,),
    4: (16,),
    5: (11,),
    6: (13,),
    7: (15,),
    8: (23, 24),
    9: (24,),
    10: (26,),
    11: (28,),
    12: (23,),
    13: (25,),
    14: (27,),
    15: (5,),
    16: (2,),
    17: (8,),
    18: (7,),
    19: (31,),
    21: (29,),
    22: (32,),
    24: (30,),
}


#: The landmark pairs (left, right) that :func:`face_camera` swaps.
MIRROR_PAIRS: tuple[tuple[int, int], ...] = tuple(
    (i, BLAZEPOSE_NAMES.index(n.replace("left", "right"))) for i, n in enumerate(BLAZEPOSE_NAMES) if "left" in n
)
_MIRROR = np.arange(33)
for _l, _r in MIRROR_PAIRS:
    _MIRROR[_l], _MIRROR[_r] = _r, _l
#: The environment variable that lets mediapipe's and OpenCV's own log lines through ("1").
LOGS_ENV = "HRI_ENVS_DETECTOR_LOGS"


def native_logs_wanted() -> bool:
    """Whether :data:`LOGS_ENV` asks for the third-party log lines."""
    return os.environ.get(LOGS_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def _flush_c_streams() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask (not a POSIX system)
        pass


@contextlib.contextmanager
def quiet_native_stderr():
    """File descriptor 2 sent to /dev/null for the block (what C++ libraries write there),
    unless ``native_logs_wanted()``; Python's own ``sys.stderr`` is flushed first."""
    if native_logs_wanted():
        yield
        return
    try:
        sys.stderr.flush()
    except (AttributeError, ValueError):
        pass
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        _flush_c_streams()  # what C++ buffered during the block goes to /dev/null too
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def blazepose_to_body25(points: np.ndarray, visibility: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """BlazePose landmarks (..., 33, D) with their visibilities (..., 33) -> BODY_25 points
    (..., 25, D) (NaN where BlazePose has no landmark) and confidences (..., 25) (see the
    module doc)."""
    p = np.asarray(points, dtype=np.float64)
    v = np.asarray(visibility, dtype=np.float64)
    if p.shape[-2] != NUM_LANDMARKS or v.shape != p.shape[:-1]:
        raise ValueError(f"expected (..., 33, D) landmarks and (..., 33) visibilities, got {p.shape} and {v.shape}")
    out = np.full(p.shape[:-2] + (NUM_KEYPOINTS, p.shape[-1]), np.nan)
    conf = np.zeros(p.shape[:-2] + (NUM_KEYPOINTS,))
    for kp, src in BODY25_FROM_BLAZEPOSE.items():
        idx = list(src)
        out[..., kp, :] = p[..., idx, :].mean(axis=-2)
        conf[..., kp] = v[..., idx].min(axis=-1)
    return out, conf


def face_camera(landmarks: BlazePoseLandmarks) -> tuple[BlazePoseLandmarks, bool]:
    """The landmarks of a person facing the camera (see the module doc): unchanged when the
    trunk's person-left is on the image's right (as it is for a person facing the camera),
    else with left and right swapped and the world landmarks mirrored in depth; and whether
    they were swapped."""
    img = landmarks.image
    side = (img[11, 0] - img[12, 0]) + (img[23, 0] - img[24, 0])  # left minus right: > 0 facing
    if not np.isfinite(side) or side >= 0:
        return landmarks, False
    world = landmarks.world[_MIRROR].copy()
    world[:, 2] *= -1.0
    return BlazePoseLandmarks(img[_MIRROR].copy(), landmarks.visibility[_MIRROR].copy(), world), True


class PoseExtraMissing(ImportError):
    """mediapipe is not installed (the ``pose`` extra)."""


def import_mediapipe():
    """mediapipe's pose solution, or a one-line :class:`PoseExtraMissing` naming the extra."""
    # mediapipe's C++ logging (glog) would print a few lines per graph start.
    os.environ.setdefault("GLOG_minloglevel", "2")
    # mediapipe 0.10.14 calls an API protobuf 4.25 deprecates, once per processed image.
    warnings.filterwarnings("ignore", message=r"SymbolDatabase\.GetPrototype", category=UserWarning)
    try:
        with warnings.catch_warnings(), quiet_native_stderr():
            warnings.simplefilter("ignore")
            from mediapipe.python.solutions import pose as mp_pose
    except ImportError as e:
        raise PoseExtraMissing(
            f"detector='blazepose' needs mediapipe, which the {EXTRA!r} extra installs: "
            f"pip install -e '.[{EXTRA}]' ({e})"
        ) from None
    return mp_pose


@dataclass
class BlazePoseLandmarks:
    """One image's BlazePose output: ``image`` (33, 2) pixels (OpenPose's convention,
    outside the image where BlazePose extrapolates), ``visibility`` (33,), ``world`` (33, 3)
    metres (hips' midpoint at the origin; x right, y down, z away from the camera)."""

    image: np.ndarray
    visibility: np.ndarray
    world: np.ndarray


class BlazePoseDetector:
    """BODY_25 keypoints from an RGB image with BlazePose (see the module doc).

    Args:
        tracking: video mode: after the first detection the landmarks of one frame give the
            next frame's region (mediapipe's ``static_image_mode=False``; faster, and the
            landmarks are smoothed over frames). False: every image on its own (photos).
        min_detection_confidence: of the person detector.
        min_tracking_confidence: under it, tracking is lost and the person detector runs.
        smooth: mediapipe's own landmark filter across frames (tracking only). Off by
            default: the pipeline filters the 3D keypoints once
            (:class:`~.filtering.OneEuroFilter`).
        facing: ``"camera"`` (default: the robot's camera, which the person faces): see
            :func:`face_camera`; None: any (videos, :mod:`.video`).
        fast: while tracking, run the landmark model directly on the tracked region
            (:class:`~.blazepose_tracker.LandmarkTracker`, about twice as fast as mediapipe's
            graph), mediapipe's graph finding the person on a stream's first frame and after
            a loss. None (default): when ai-edge-litert (the ``pose`` extra) is installed.
        min_visibility: a landmark BlazePose is less sure of is "not found" (confidence 0):
            its position is a guess (on the S11 closed loop the keypoints under 0.5 are
            off by 0.7 m on average, those over it by 0.1 m), and the pipeline holds the
            joint instead.

    :meth:`reset` starts a new stream without restarting mediapipe's graph: the graph (and
    its models) is built once per detector.
    """

    name = "blazepose"
    #: It reads the camera image (the simulated detector reads the true joints).
    reads_pixels = True

    def __init__(
        self,
        tracking: bool = True,
        min_detection_confidence: float = DETECTION_CONFIDENCE,
        min_tracking_confidence: float = TRACKING_CONFIDENCE,
        smooth: bool = False,
        facing: str | None = "camera",
        min_visibility: float = MIN_VISIBILITY,
        fast: bool | None = None,
    ):
        if not 0.0 <= min_visibility <= 1.0:
            raise ValueError(f"min_visibility must be in [0, 1], got {min_visibility!r}")
        self.min_visibility = float(min_visibility)
        if facing not in (None, "camera"):
            raise ValueError(f"facing={facing!r}: expected None or 'camera'")
        mp_pose = import_mediapipe()
        self.tracking, self.smooth, self.facing = bool(tracking), bool(smooth), facing
        self.min_tracking_confidence = float(min_tracking_confidence)
        self._tracker = self._fast_tracker(fast) if self.tracking and not smooth else None
        self._region: Region | None = None
        #: how many frames :func:`face_camera` swapped
        self.swapped = 0
        #: how many times mediapipe's graph was built (once per detector)
        self.builds = 1
        with quiet_native_stderr():
            self._pose = mp_pose.Pose(
                # with the fast tracker the graph only finds people: every image on its own
                static_image_mode=not self.tracking or self._tracker is not None,
                model_complexity=1,  # the only landmark model inside the wheel
                smooth_landmarks=bool(smooth),
                enable_segmentation=False,
                min_detection_confidence=float(min_detection_confidence),
                min_tracking_confidence=float(min_tracking_confidence),
            )
            # The graph opens its models on worker threads, which log as they do: one image
            # now waits for them inside the silenced block.
            self._pose.process(_BLANK)
        self.last: BlazePoseLandmarks | None = None

    @staticmethod
    def _fast_tracker(fast: bool | None) -> LandmarkTracker | None:
        if fast is False:
            return None
        try:
            with quiet_native_stderr():
                return LandmarkTracker()
        except LiteRTMissing:
            if fast:
                raise
            return None

    @property
    def fast(self) -> bool:
        """Whether the landmark model runs directly on the tracked region."""
        return self._tracker is not None

    def reset(self) -> None:
        """A new stream: forget the tracked region (one blank image: the tracker loses the
        person, and the next image runs the person detector afresh) and, with ``smooth``,
        mediapipe's landmark filter (only a graph restart clears it)."""
        self.last = None
        self._region = None
        if self._pose is None or self._tracker is not None:
            return
        with quiet_native_stderr():
            if self.smooth:
                self._pose.reset()
                self.builds += 1
            elif self.tracking:
                self._pose.process(_BLANK)

    def close(self) -> None:
        # Explicit only: closing mediapipe's graph from a finaliser (garbage collection,
        # interpreter exit) can block forever on the graph's worker threads.
        if self._pose is not None:
            with quiet_native_stderr():
                self._pose.close()
            self._pose = None

    def landmarks(self, rgb: np.ndarray) -> BlazePoseLandmarks | None:
        """BlazePose's 33 landmarks in an RGB uint8 image (H, W, 3), or None (no person)."""
        img = np.asarray(rgb)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise ValueError(f"BlazePose takes an RGB uint8 image (H, W, 3), got {img.dtype} {img.shape}")
        if self._pose is None:
            raise RuntimeError("the BlazePose detector was closed")
        img = np.ascontiguousarray(img)
        if self._tracker is not None and self._region is not None:
            tracked = self._tracker(img, self._region)
            if tracked.flag >= self.min_tracking_confidence:
                self._region = tracked.region
                found = BlazePoseLandmarks(
                    tracked.image[:33], np.clip(tracked.visibility[:33], 0.0, 1.0), tracked.world[:33]
                )
                return self._facing(found)
            self._region = None  # lost: the graph looks for the person in this frame
        with quiet_native_stderr():
            out = self._pose.process(img)
        if out.pose_landmarks is None:
            self.last = None
            return None
        h, w = img.shape[:2]
        lm = out.pose_landmarks.landmark
        image = np.array([(p.x * w - 0.5, p.y * h - 0.5) for p in lm], dtype=np.float64)
        vis = np.array([p.visibility for p in lm], dtype=np.float64)
        wl = out.pose_world_landmarks.landmark
        world = np.array([(p.x, p.y, p.z) for p in wl], dtype=np.float64)
        if self._tracker is not None:  # the model's own alignment points on this frame seed the region
            self._region = self._tracker(img, Region.around(image)).region
        return self._facing(BlazePoseLandmarks(image, np.clip(vis, 0.0, 1.0), world))

    def _facing(self, found: BlazePoseLandmarks) -> BlazePoseLandmarks:
        self.last = found
        if self.facing == "camera":
            self.last, swapped = face_camera(self.last)
            self.swapped += swapped
        return self.last

    def detect_image(self, rgb: np.ndarray, name: str = "") -> Keypoints2D:
        """BODY_25 keypoints of the person in ``rgb`` (an explicit "no person" frame when
        BlazePose finds none); the landmarks ride along in ``meta["blazepose"]``."""
        found = self.landmarks(rgb)
        if found is None:
            return Keypoints2D.no_person(name=name)
        xy, conf = blazepose_to_body25(found.image, found.visibility)
        h, w = np.asarray(rgb).shape[:2]
        inside = (xy[:, 0] >= 0) & (xy[:, 0] <= w - 1) & (xy[:, 1] >= 0) & (xy[:, 1] <= h - 1)
        conf = np.where(inside & (conf >= self.min_visibility), conf, 0.0)
        xy = np.where(conf[:, None] > 0, xy, 0.0)
        return Keypoints2D(xy, conf, person=bool(np.any(conf > 0)), name=name, meta={"blazepose": found})


__all__ = [
    "BLAZEPOSE_NAMES",
    "BODY25_FROM_BLAZEPOSE",
    "BlazePoseDetector",
    "BlazePoseLandmarks",
    "PoseExtraMissing",
    "blazepose_to_body25",
    "face_camera",
    "import_mediapipe",
    "quiet_native_stderr",
]

"""Any video or webcam as the person: BlazePose's keypoints -> 3D -> exp-map frames.

:class:`VideoMotion` is a motion source (``motion="video"`` in every env, or the object
itself): it reads a video file (or a webcam), runs :class:`~.blazepose.BlazePoseDetector`
on each frame, lifts the person to 3D without a depth camera and turns them into the
99-column exp-map frames of the dataset through the perception pipeline's own conversion
(:class:`~.conversion.ExpmapConverter`), so forecasters and agents read a recorded person
as they read Human3.6M (the depth lifting of the camera path is for the robot's own camera,
where depth places the person in the room).

* Lifting (:data:`LIFTINGS`). By default the image keypoints are lifted by
  :class:`~.lifter.VideoLifter`, a network trained on Human3.6M's training subjects seen
  from random cameras; BlazePose's own metric world landmarks (``"world"``) and a
  bone-length lifting (``"bones"``) are the alternatives, measured against it on S11.
* Frames. The video's camera is taken to be at the origin looking along +x, level
  (:func:`video_camera`); the world landmarks' axes are the camera's (x right, y down, z
  away) and are turned into the suite's (x towards the camera, y the image's left, z up)
  with :data:`~.camera.OPTICAL_AXES`. The root's rotation increments follow the hips and the
  trunk.
* Time. Clips are at 25 fps: a video at another rate is resampled to the nearest source
  frame (a 50 fps video keeps every second frame); a webcam is read as it comes.
* Missing people. A frame without a person leaves the joints at their last value (the
  converter's hold, 1 s), then neutral; so does a landmark under ``min_visibility`` for the
  joints it determines, except with the learned lifting, which places it from the rest of the
  body. A video with no person in any frame is an error (:class:`NoPersonError`).
* Short videos. An env needs clips of its episode's length (about 10 s); a shorter video is
  extended by holding its last pose (``hold=True``, the default) or refused (``False``).

:func:`open_video` gives the one-line errors for a file that does not exist or cannot be
decoded and for an absent webcam. :class:`VideoPerson` is the same conversion frame by
frame, for live loops (:mod:`agents.demonstrate`), with :func:`side_by_side` for the video
of the input (its detected skeleton drawn) next to Pepper.

OpenCV (``cv2``, which mediapipe installs) reads and writes the videos.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..motion.clip import FPS, MotionClip
from .blazepose import BlazePoseDetector, BlazePoseLandmarks, blazepose_to_body25, quiet_native_stderr
from .camera import OPTICAL_AXES, PinholeCamera
from .conversion import ExpmapConverter
from .filtering import OneEuroFilter
from .keypoints import Keypoints2D, Keypoints3D
from .lifter import VideoLifter
from .lifting import TRUNK_SEGMENTS, lift_with_bones, standing_lengths
from .pipeline import make_filter

#: Landmarks BlazePose is less sure of than this are left out of the conversion.
MIN_VISIBILITY = 0.5


class VideoSourceError(ValueError):
    """A video that cannot be opened or read, or a webcam that is absent."""


class NoPersonError(ValueError):
    """No person was found in a video."""


def _cv2():
    # OpenCV's own logging (a missing webcam, a codec it lacks) would print its lines before
    # the project's one-line error; it reads these when it loads.
    from .blazepose import native_logs_wanted

    if not native_logs_wanted():
        os.environ.setdefault("OPENCV_LOG_LEVEL", "OFF")
        os.environ.setdefault("OPENCV_VIDEOIO_DEBUG", "0")
        os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    try:
        import cv2
    except ImportError:
        from .blazepose import EXTRA

        raise ImportError(
            f"reading videos needs OpenCV, which the {EXTRA!r} extra installs (with mediapipe): "
            f"pip install -e '.[{EXTRA}]'"
        ) from None
    return cv2


def describe_source(source) -> str:
    return f"webcam {source}" if isinstance(source, int) else f"video {str(source)!r}"


def check_video_path(source) -> Path:
    """``source`` as the path of a video file, or a one-line error saying what it is instead:
    missing (:class:`FileNotFoundError`), a directory or an empty file (:class:`VideoSourceError`)."""
    path = Path(source)
    if path.is_dir():
        raise VideoSourceError(f"video {str(source)!r} is a directory, not a video file")
    if not path.exists():
        raise FileNotFoundError(f"video {str(source)!r} does not exist")
    if path.is_file() and path.stat().st_size == 0:
        raise VideoSourceError(f"video {str(source)!r} is an empty file (0 bytes)")
    return path


def _capture(cv2, target):
    """``cv2.VideoCapture(target)`` with OpenCV's native stderr silenced (see :func:`_cv2`)."""
    with quiet_native_stderr():
        return cv2.VideoCapture(target)


def open_video(source):
    """An opened ``cv2.VideoCapture`` for a video file path or a webcam index (int, or a
    string of digits), or a one-line error: :class:`FileNotFoundError` for a missing file,
    :class:`VideoSourceError` for a directory, an empty file, one OpenCV cannot decode, or an
    absent webcam."""
    cv2 = _cv2()
    if isinstance(source, str) and source.isdigit():
        source = int(source)
    if isinstance(source, bool) or not isinstance(source, (int, str, Path)):
        raise TypeError(f"a video source is a file path or a webcam index, got {source!r}")
    if isinstance(source, int):
        cap = _capture(cv2, source)
        if not cap.isOpened():
            cap.release()
            raise VideoSourceError(f"no webcam at index {source} (OpenCV could not open /dev/video{source})")
    else:
        path = check_video_path(source)
        cap = _capture(cv2, str(path))
        if not cap.isOpened():
            cap.release()
            raise VideoSourceError(f"cannot open video {str(source)!r}: not a video OpenCV can decode")
    with quiet_native_stderr():
        ok, frame = cap.read()
    if not ok or frame is None:  # opened, but nothing decodes (a truncated file, a busy webcam)
        cap.release()
        raise VideoSourceError(f"{describe_source(source)} gives no frames")
    if not isinstance(source, int):  # start again at the first frame
        cap.release()
        cap = _capture(cv2, str(source))
    return cap


def read_frames(source, max_frames: int | None = None, fps: float = FPS):
    """RGB uint8 frames (H, W, 3) of a video file at ``fps`` (resampled to the nearest source
    frame), or of a webcam as they come; at most ``max_frames``."""
    cv2 = _cv2()
    cap = open_video(source)
    try:
        webcam = isinstance(source, int) or (isinstance(source, str) and source.isdigit())
        src_fps = 0.0 if webcam else cap.get(cv2.CAP_PROP_FPS)
        step = src_fps / fps if src_fps and src_fps > 0 else 1.0
        i, n, want = 0, 0, 0.0
        while max_frames is None or n < max_frames:
            ok, bgr = cap.read()
            if not ok:
                break
            if i >= round(want):
                yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
                n += 1
                want += step
            i += 1
    finally:
        cap.release()


#: The horizontal field of view (deg) assumed for a video's camera: a webcam's or a phone's
#: main camera is 55-70 deg; the root-relative pose depends on it only weakly.
VIDEO_HFOV_DEG = 56.3
#: How :class:`VideoPerson` places the body: ``"learned"`` (default: the image keypoints
#: lifted by the network trained on Human3.6M's training subjects seen from random cameras,
#: :class:`~.lifter.VideoLifter`), ``"world"`` (BlazePose's world landmarks as they are) or
#: ``"bones"`` (the image keypoints lifted with bone lengths, the world landmarks ordering
#: each limb in depth: :func:`~.lifting.lift_with_bones`, which assumes a level camera facing
#: the person). Measured root-relative on S11 (``benchmarks/perception.py`` and
#: ``tests/test_video_motion.py``): from a level camera over the 14 actions the replayed clip
#: is 77 mm off with "learned", 109 with "world" and 115 with "bones"; on the test's one clip
#: from a camera looking down, 74, 60 and 122. "learned", the best over the actions, is the
#: default.
LIFTINGS = ("learned", "bones", "world")


def video_camera(width: int, height: int, hfov_deg: float = VIDEO_HFOV_DEG) -> PinholeCamera:
    """A video's camera: at the origin looking along +x (the suite's frame), square pixels."""
    fx = 0.5 * width / np.tan(np.radians(hfov_deg) / 2.0)
    return PinholeCamera(fx, fx, 0.5 * (width - 1), 0.5 * (height - 1), width, height, np.zeros(3), np.eye(3))


def bone_keypoints(keypoints: Keypoints2D, landmarks: BlazePoseLandmarks, camera: PinholeCamera) -> Keypoints3D:
    """3D keypoints from the image keypoints and bone lengths (:func:`~.lifting.lift_with_bones`),
    the world landmarks' depths (scaled to the dataset's trunk) ordering each limb."""
    world, _ = blazepose_to_body25(landmarks.world, landmarks.visibility)
    sizes = [np.linalg.norm(world[a] - world[b]) for a, b in TRUNK_SEGMENTS]
    scale = standing_lengths(TRUNK_SEGMENTS).sum() / max(float(np.sum(sizes)), 1e-6)
    return lift_with_bones(keypoints, world[:, 2] * scale, camera)


def world_keypoints(landmarks: BlazePoseLandmarks, min_visibility: float = MIN_VISIBILITY) -> Keypoints3D:
    """BODY_25 3D keypoints in the suite's frame (see the module doc) from BlazePose's world
    landmarks; landmarks under ``min_visibility`` are not found."""
    points, conf = blazepose_to_body25(landmarks.world @ OPTICAL_AXES.T, landmarks.visibility)
    ok = (conf >= min_visibility) & np.all(np.isfinite(points), axis=1)
    return Keypoints3D(np.where(ok[:, None], points, np.nan), np.where(ok, conf, 0.0))


@dataclass
class PersonFrame:
    """One frame of :class:`VideoPerson`: the exp-map ``frame`` (99,), the BODY_25
    ``keypoints`` in the image (for drawing), BlazePose's ``landmarks`` (None: no person) and
    the Human3.6M joint ``targets`` (32, 3) the frame was solved from, in the video camera's
    world frame (:func:`video_camera`; NaN where unknown)."""

    frame: np.ndarray
    keypoints: Keypoints2D
    landmarks: BlazePoseLandmarks | None
    rgb: np.ndarray | None = None
    targets: np.ndarray | None = None


class VideoPerson:
    """Images of a person -> exp-map frames, one at a time (a stream: :meth:`reset` between
    people). ``detector``: a :class:`~.blazepose.BlazePoseDetector` (default: tracking, any
    facing); ``one_euro``: the 3D keypoints' temporal filter, as in
    :class:`~.pipeline.PerceptionPipeline` (the same filter, applied once)."""

    def __init__(
        self,
        detector: BlazePoseDetector | None = None,
        min_visibility: float = MIN_VISIBILITY,
        one_euro: bool | OneEuroFilter = True,
        lifting: str = "learned",
        hfov_deg: float = VIDEO_HFOV_DEG,
    ):
        if not 0.0 <= min_visibility <= 1.0:
            raise ValueError(f"min_visibility must be in [0, 1], got {min_visibility!r}")
        self.detector = BlazePoseDetector(facing=None) if detector is None else detector
        self.min_visibility = float(min_visibility)
        if lifting not in LIFTINGS:
            raise ValueError(f"lifting={lifting!r}: expected one of {LIFTINGS}")
        self.lifting, self.hfov_deg = lifting, float(hfov_deg)
        self.filter = make_filter(one_euro)
        self.converter = ExpmapConverter()
        self._camera: PinholeCamera | None = None
        self._lifter: VideoLifter | None = None

    def reset(self) -> None:
        self.detector.reset()
        self.converter.reset()
        if self.filter is not None:
            self.filter.reset()

    def __call__(self, rgb: np.ndarray, keep_image: bool = False) -> PersonFrame:
        k2 = self.detector.detect_image(rgb)
        landmarks = k2.meta.get("blazepose")
        if landmarks is None:  # nobody: the converter holds what it last saw
            k3 = Keypoints3D(np.full((25, 3), np.nan), np.zeros(25), person=False)
        else:
            k3 = self._lift(k2, landmarks, np.asarray(rgb).shape)
            if self.filter is not None:
                k3 = Keypoints3D(self.filter(k3.points), k3.confidence, k3.person)
        conversion = self.converter(k3)
        return PersonFrame(conversion.frame, k2, landmarks, rgb if keep_image else None, conversion.targets)

    def _lift(self, k2: Keypoints2D, landmarks: BlazePoseLandmarks, shape) -> Keypoints3D:
        if self.lifting == "world":
            return world_keypoints(landmarks, self.min_visibility)
        h, w = shape[:2]
        if self._camera is None or (self._camera.width, self._camera.height) != (w, h):
            self._camera = video_camera(w, h, self.hfov_deg)
        gated = Keypoints2D(k2.xy, np.where(k2.confidence >= self.min_visibility, k2.confidence, 0.0), k2.person)
        if self.lifting == "learned":
            if self._lifter is None:
                self._lifter = VideoLifter()
            return self._lifter(gated, self._camera)
        return bone_keypoints(gated, landmarks, self._camera)

    def close(self) -> None:
        self.detector.close()


@dataclass
class VideoMotion:
    """A video of a person as a motion source (see the module doc).

    Args:
        source: a video file path, or a webcam index (int).
        max_frames: read at most this many frames (at 25 fps); a webcam needs it.
        min_visibility: landmarks under it are left out (:data:`MIN_VISIBILITY`).
        hold: extend a video shorter than a requested clip by holding its last pose.
        action: the clip's action label.
        lifting: how the body is placed (:data:`LIFTINGS`).

    The video is read and converted once, on first use (:attr:`clip`); ``found`` then holds
    the per-frame "person seen" flags, ``keypoints`` the image keypoints and ``targets`` the
    (T, 32, 3) joint targets each frame was solved from (:class:`PersonFrame`).
    """

    source: str | int | Path
    max_frames: int | None = None
    min_visibility: float = MIN_VISIBILITY
    hold: bool = True
    action: str = "video"
    lifting: str = "learned"
    found: np.ndarray | None = field(default=None, init=False, repr=False)
    keypoints: list = field(default_factory=list, init=False, repr=False)
    targets: np.ndarray | None = field(default=None, init=False, repr=False)
    _clip: MotionClip | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        if isinstance(self.source, int) and self.max_frames is None:
            raise ValueError(f"VideoMotion of webcam {self.source} needs max_frames (a webcam does not end)")
        if self.max_frames is not None and (isinstance(self.max_frames, bool) or int(self.max_frames) < 1):
            raise ValueError(f"max_frames must be a positive integer, got {self.max_frames!r}")
        if isinstance(self.source, (str, Path)) and not str(self.source).isdigit():
            check_video_path(self.source)

    @property
    def clip(self) -> MotionClip:
        if self._clip is None:
            self._clip = self._read()
        return self._clip

    def _read(self) -> MotionClip:
        person = VideoPerson(BlazePoseDetector(tracking=True, facing=None), self.min_visibility, lifting=self.lifting)
        frames, found, kps, targets = [], [], [], []
        try:
            for rgb in read_frames(self.source, self.max_frames):
                out = person(rgb)
                frames.append(out.frame)
                found.append(out.landmarks is not None)
                kps.append(out.keypoints)
                targets.append(out.targets)
        finally:
            person.close()
        name = describe_source(self.source)
        if not frames:
            raise VideoSourceError(f"{name} gives no frames")
        self.found, self.keypoints, self.targets = np.asarray(found), kps, np.asarray(targets)
        if not self.found.any():
            raise NoPersonError(f"no person found in any of the {len(frames)} frames of {name}")
        first = int(np.argmax(self.found))  # start where the person is first seen
        angles = np.asarray(frames[first:], dtype=np.float32)
        angles[0, :6] = 0.0  # no increment into the first kept frame
        return MotionClip(angles, float(FPS), action=self.action, source=f"video:{self.source}")

    def sample(self, rng: np.random.Generator, min_frames: int) -> MotionClip:
        """A clip of ``min_frames`` frames: a random segment, or the whole video with its last
        pose held (``hold``) when it is shorter."""
        clip = self.clip
        n = len(clip)
        if n >= min_frames:
            start = int(rng.integers(n - min_frames + 1))
            return clip[start : start + min_frames]
        if not self.hold:
            raise ValueError(
                f"{describe_source(self.source)} gives {n} frames at {FPS} fps, the env needs {min_frames} "
                "(hold=True extends it with its last pose)"
            )
        last = clip.angles[-1].copy()
        last[:6] = 0.0  # held still: no root motion
        pad = np.repeat(last[None], min_frames - n, axis=0)
        return MotionClip(np.concatenate([clip.angles, pad]), clip.fps, clip.action, source=clip.source)


def side_by_side(left: np.ndarray, right: np.ndarray, height: int | None = None) -> np.ndarray:
    """Two RGB images next to each other, both scaled to ``height`` (default: the left's)."""
    cv2 = _cv2()
    h = int(height or left.shape[0])

    def fit(img):
        img = np.asarray(img, dtype=np.uint8)
        if img.shape[0] == h:
            return img
        w = max(1, int(round(img.shape[1] * h / img.shape[0])))
        return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)

    out = np.concatenate([fit(left), fit(right)], axis=1)
    return out[:, : out.shape[1] // 2 * 2]  # even width: what most video codecs want


class VideoWriter:
    """An MP4 (``.mp4``, MPEG-4 part 2) or any OpenCV-writable video, RGB frames in; the size is
    set by the first frame."""

    def __init__(self, path, fps: float = FPS):
        self.path, self.fps = Path(path), float(fps)
        self._writer: Any = None
        self._size = (0, 0)
        self.frames = 0

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the video's frames, (0, 0) before the first."""
        return self._size

    def write(self, rgb: np.ndarray) -> None:
        cv2 = _cv2()
        rgb = np.asarray(rgb, dtype=np.uint8)
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            h, w = rgb.shape[:2]
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self._writer.isOpened():
                raise VideoSourceError(f"cannot write video {str(self.path)!r}")
            self._size = (w, h)
        if (rgb.shape[1], rgb.shape[0]) != self._size:
            rgb = cv2.resize(rgb, self._size)
        self._writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None


__all__ = [
    "MIN_VISIBILITY",
    "NoPersonError",
    "PersonFrame",
    "VideoMotion",
    "VideoPerson",
    "VideoSourceError",
    "VideoWriter",
    "bone_keypoints",
    "check_video_path",
    "video_camera",
    "open_video",
    "read_frames",
    "side_by_side",
    "world_keypoints",
]

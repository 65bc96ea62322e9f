"""The deployment path in one object: image keypoints + depth -> 3D -> exp-map frame.

:class:`PerceptionPipeline` is the part a real robot runs: it takes BODY_25 keypoints (from
OpenPose's JSON, :mod:`.openpose_json`, or any detector) and the registered metric depth
image, lifts them (:func:`.lifting.lift`) and converts them (:class:`.conversion.ExpmapConverter`)
into the 99-column frame a forecaster reads.

:class:`SimulatedPerception` is what the envs call once per observed frame with
``observation_source="camera"``: it poses the replayed person, renders the robot's camera,
runs a detector on it and then the pipeline above. The detector (``detector=``,
:func:`!make_detector`) is ``"simulated"`` (:class:`.detector.SimulatedDetector`: the true
joints projected, plus noise; the default) or ``"blazepose"``
(:class:`.blazepose.BlazePoseDetector`: a real detector reading the rendered pixels; the
``pose`` extra).

Camera choice. One RGB-D frame is rendered from **CameraDepth** (Pepper's 3D sensor, in the
eyes, 58 x 45 deg) at the fixed head pose :data:`.camera.PERCEPTION_HEAD`: colour and
depth on one pixel grid, as a depth sensor's colour stream registered to its depth (OpenNI
"depth registration") delivers them. CameraTop (the forehead RGB camera OpenPose usually
runs on) has a narrower 44 deg vertical view, which keeps fewer whole frames of a person in
view at the framing's distance (:data:`.camera.PERCEPTION_DISTANCE`; the measured shares
are in docs/results/perception.md); registering CameraDepth into CameraTop would also cost
a second render.

Stages, each once: the detector (built once per pipeline; a tracking detector's
:meth:`~.blazepose.BlazePoseDetector.reset` keeps its graph), the lifting (the depth camera
places each keypoint), the One Euro filter (:mod:`.filtering`, on the 3D keypoints), the
conversion (which holds a lost joint's last value, then the neutral pose). On a real Pepper, run OpenPose
on the image the depth is registered to and pass that camera's
:class:`~.camera.PinholeCamera`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .camera import DEFAULT_SIZE, PERCEPTION_CAMERA, PERCEPTION_HEAD, PinholeCamera, person_roi, render_rgbd
from .conversion import ConversionResult, ExpmapConverter
from .detector import SimulatedDetector
from .filtering import OneEuroFilter
from .keypoints import NUM_KEYPOINTS, Keypoints2D, Keypoints3D, h36m_to_body25
from .lifting import DEFAULT_BAND, DEFAULT_MIN_CONFIDENCE, DEFAULT_WINDOW, lift

#: The furthest a keypoint may move in one frame, as a fraction of the image width (25 px of
#: 320: 0.27 m a frame, 6.7 m/s, at the framing's 3.25 m), before it is taken for a glitch.
MAX_JUMP = 0.078
#: Frames after which a keypoint not accepted since is accepted wherever it is.
JUMP_MEMORY = 3


def make_filter(one_euro) -> OneEuroFilter | None:
    """The pipeline's temporal filter from its ``one_euro`` argument (see
    :class:`PerceptionPipeline`)."""
    if isinstance(one_euro, OneEuroFilter):
        return one_euro
    if isinstance(one_euro, (bool, np.bool_)):
        return OneEuroFilter() if one_euro else None
    raise TypeError(f"one_euro must be True, False or a OneEuroFilter, got {one_euro!r}")


#: The detectors :func:`!make_detector` builds by name.
DETECTORS = ("simulated", "blazepose")


def make_detector(detector="simulated"):
    """A detector by name (:data:`DETECTORS`), or ``detector`` itself when it is one already:
    an object with ``detect(joints_world, camera, depth, rng)`` (as
    :class:`~.detector.SimulatedDetector`) or, with ``reads_pixels = True``,
    ``detect_image(rgb)`` (as :class:`~.blazepose.BlazePoseDetector`)."""
    if detector is None or (isinstance(detector, str) and detector == "simulated"):
        return SimulatedDetector()
    if isinstance(detector, str):
        if detector == "blazepose":
            from .blazepose import BlazePoseDetector

            return BlazePoseDetector()
        raise ValueError(f"detector={detector!r}: expected one of {DETECTORS} or a detector object")
    if not (callable(getattr(detector, "detect", None)) or callable(getattr(detector, "detect_image", None))):
        raise TypeError(
            f"detector={detector!r} has neither detect(joints_world, camera, depth, rng) nor detect_image(rgb)"
        )
    return detector


def reads_pixels(detector) -> bool:
    """Whether ``detector`` looks at the image (else it projects the true joints)."""
    return bool(getattr(detector, "reads_pixels", False))


@dataclass
class PerceptionResult:
    """One perceived frame: the exp-map ``frame`` (99,) and everything on the way."""

    frame: np.ndarray
    keypoints2d: Keypoints2D
    keypoints3d: Keypoints3D
    conversion: ConversionResult
    timings_ms: dict = field(default_factory=dict)
    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None
    truth_world: np.ndarray | None = None  # (32, 3) the true joints (simulation only)


class PerceptionPipeline:
    """BODY_25 keypoints + registered depth -> exp-map frames, for one ``camera``.

    Per-frame keypoint noise becomes exp-map noise that velocity-based forecasters amplify:
    the 3D keypoints go through a One Euro filter (``one_euro``) once, between the lifting
    and the conversion; a keypoint lost for a frame is reported lost (never a guess) and the
    converter holds its joints.

    Args:
        camera: the camera the keypoints and the depth image are in.
        surface_offset: surface -> joint-centre depth per keypoint (see :mod:`.lifting`).
        window: the lifting's depth patch size.
        band: the lifting's depth-cluster gap.
        min_confidence: the lifting's confidence threshold.
        max_hold: the converter's (:class:`~.conversion.ExpmapConverter`).
        one_euro: the temporal filter of the 3D keypoints: True (default:
            :class:`~.filtering.OneEuroFilter` with its defaults, at 25 Hz), a
            :class:`~.filtering.OneEuroFilter` (tuned: ``min_cutoff``, ``beta``), or
            False (off: no lag, all the jitter).
        max_jump: the jump gate (:meth:`_gate_jumps`; :data:`MAX_JUMP`), None: off.
    """

    def __init__(
        self,
        camera: PinholeCamera,
        surface_offset=None,
        window: int = DEFAULT_WINDOW,
        band: float = DEFAULT_BAND,
        min_confidence: float = DEFAULT_MIN_CONFIDENCE,
        max_hold: int = 25,
        one_euro: bool | OneEuroFilter = True,
        max_jump: float | None = MAX_JUMP,
    ):
        self.camera = camera
        self.surface_offset = surface_offset
        self.window, self.band, self.min_confidence = int(window), float(band), float(min_confidence)
        self.filter = make_filter(one_euro)
        if max_jump is not None and not (np.isfinite(max_jump) and max_jump > 0):
            raise ValueError(f"max_jump must be a positive fraction of the image width or None, got {max_jump!r}")
        self.max_jump = max_jump
        self._seen_xy: np.ndarray | None = None
        self._seen_age = np.zeros(NUM_KEYPOINTS, dtype=np.int64)
        self.converter = ExpmapConverter(max_hold=max_hold)
        self.last: PerceptionResult | None = None

    def reset(self) -> None:
        """Start a new stream (a new person or episode): forget held joints and the root."""
        self.converter.reset()
        self.last = None
        self._seen_xy = None
        if self.filter is not None:
            self.filter.reset()

    def _gate_jumps(self, k2: Keypoints2D) -> Keypoints2D:
        """``k2`` with the keypoints that jumped further than ``max_jump`` (times the image
        width, per frame since the keypoint was last accepted) from where they were last
        accepted marked not found: a detector's glitch (a limb put on the other one, a
        swapped label) is held, not followed. A keypoint unseen for more than
        :data:`JUMP_MEMORY` frames is accepted wherever it comes back."""
        found = k2.confidence > 0
        if self.max_jump is None or not k2.person:
            return k2
        if self._seen_xy is None:
            self._seen_xy, self._seen_age = np.where(found[:, None], k2.xy, np.nan), np.zeros(NUM_KEYPOINTS, int)
            return k2
        step = np.linalg.norm(k2.xy - self._seen_xy, axis=1)
        limit = self.max_jump * self.camera.width * (1 + self._seen_age)
        with np.errstate(invalid="ignore"):
            jumped = found & (self._seen_age < JUMP_MEMORY) & (step > limit)
        keep = found & ~jumped
        self._seen_xy = np.where(keep[:, None], k2.xy, self._seen_xy)
        self._seen_age = np.where(keep, 0, self._seen_age + 1)
        if not jumped.any():
            return k2
        return Keypoints2D(k2.xy, np.where(jumped, 0.0, k2.confidence), k2.person, k2.name, k2.error, k2.meta)

    def _smooth(self, k3: Keypoints3D) -> Keypoints3D:
        if self.filter is None:
            return k3
        found = k3.found()
        points = self.filter(np.where(found[:, None], k3.points, np.nan))
        return Keypoints3D(points, np.where(found, k3.confidence, 0.0), k3.person, k3.name)

    def process(self, keypoints: Keypoints2D, depth: np.ndarray) -> PerceptionResult:
        t0 = time.perf_counter()
        keypoints = self._gate_jumps(keypoints)
        k3 = self._smooth(
            lift(keypoints, depth, self.camera, self.surface_offset, self.window, self.band, self.min_confidence)
        )
        t1 = time.perf_counter()
        conv = self.converter(k3)
        t2 = time.perf_counter()
        self.last = PerceptionResult(
            conv.frame, keypoints, k3, conv, {"lift": 1e3 * (t1 - t0), "convert": 1e3 * (t2 - t1)}
        )
        return self.last


#: Surface -> joint-centre depth (m) of the simulated actor per BODY_25 keypoint: the median
#: of (joint depth - lifted surface depth, the lifting's own window median) over every 5th
#: frame of the six generated actions (seeds 0 and 1) at 3.25 m, measured with
#: :func:`measure_surface_offsets` (a calibration, as one would calibrate against mocap).
#: The dressed actor is about as thick as an adult (``lifting.SURFACE_TO_CENTRE_M``) at the
#: neck, shoulders, elbows, wrists and knees; its shoes stand in front of the ankles and its
#: hips read thinner. Keypoints with no Human3.6M source keep 0.
ACTOR_SURFACE_TO_CENTRE_M = np.zeros(NUM_KEYPOINTS)
ACTOR_SURFACE_TO_CENTRE_M[:15] = (
    0.0,
    0.074,
    0.050,
    0.044,
    0.029,
    0.050,
    0.044,
    0.029,
    0.083,
    0.052,
    0.042,
    0.076,
    0.052,
    0.042,
    0.076,
)


def measure_surface_offsets(perception: SimulatedPerception, frames_actor) -> np.ndarray:
    """(25,) median surface -> joint-centre depths of the actor over ``frames_actor``
    (T, 32, 3), the keypoints placed exactly (NaN for keypoints never seen)."""
    from .lifting import sample_depth

    cam = perception.camera
    samples = []
    for joints in frames_actor:
        perception.scene.set_person(joints)
        _, depth = perception.render()
        src = h36m_to_body25(perception.scene.to_world(np.asarray(joints, dtype=np.float64)))
        ok = np.all(np.isfinite(src), axis=1)
        uv, z = cam.project(np.where(ok[:, None], src, 0.0))
        ok &= cam.in_image(uv)
        d, _ = sample_depth(depth, np.where(ok[:, None], uv, 0.0), cam.valid_range, perception.window, perception.band)
        # the lifting adds r / |ray| to the planar depth: report r
        ray = np.linalg.norm(cam.rays(np.where(ok[:, None], uv, 0.0)), axis=-1)
        samples.append(np.where(ok, (z - d) * ray, np.nan))
    table = np.array(samples)
    out = np.full(NUM_KEYPOINTS, np.nan)
    seen = np.isfinite(table).any(axis=0)
    out[seen] = np.nanmedian(table[:, seen], axis=0)
    return out


#: Pixels around the person's projected joints that :class:`SimulatedPerception` renders.
ROI_MARGIN = 24
#: The square window rendered for a tracking detector: this many times the longer side of its
#: last landmarks' box, plus :data:`ROI_MARGIN` (BlazePose's tracker crops about 1.25 times
#: the box around the same landmarks, so the pixels it reads are rendered).
TRACK_WINDOW_SCALE = 1.6


class SimulatedPerception(PerceptionPipeline):
    """The robot's perception in a :class:`hri_envs.sim.scene.Scene`: render, detect, lift,
    convert (see the module doc for the camera).

    Args:
        scene: the scene holding the robot and the replayed person.
        camera: the Pepper camera to render (a key of ``pepper_model.CAMERAS``).
        width: image width in pixels.
        height: image height in pixels.
        head: the fixed (HeadYaw, HeadPitch) the camera is placed at.
        detector: ``"simulated"`` (default: :class:`~.detector.SimulatedDetector`'s noisy
            defaults), ``"blazepose"`` or a detector object (:func:`!make_detector`).
        seed: of the detector's noise (re-seeded by :meth:`reset` with a seed).
        keep_images: keep the last RGB-D frame on the result (for drawing).
        roi_margin: render only the window around the person's projected joints, this many
            pixels wider on every side (:data:`ROI_MARGIN`: wider than the actor's
            limbs and the lifting's window at any distance the envs use); its pixels are
            those of the full render, at a fraction of the cost (``benchmarks/perception.py``
            measures it), and the rest of the image stays black and at the far plane, where
            neither the simulated detector nor the lifting looks. None renders full frames.
            ``"auto"`` (default): :data:`ROI_MARGIN` for a detector that does not read
            pixels; for one that does, a window cut around the true joints would tell it
            where the person is, so it gets full frames, except that a tracking detector
            (BlazePose's video mode), which looks only around its own last landmarks, gets
            the window around those (:data:`TRACK_WINDOW_SCALE`; full frames while it tracks
            nobody).
        **kwargs: passed on to :class:`PerceptionPipeline` (``surface_offset`` defaults to
            :data:`ACTOR_SURFACE_TO_CENTRE_M`).
    """

    def __init__(
        self,
        scene,
        camera: str = PERCEPTION_CAMERA,
        width: int = DEFAULT_SIZE[0],
        height: int = DEFAULT_SIZE[1],
        head=PERCEPTION_HEAD,
        detector=None,
        seed: int | None = None,
        keep_images: bool = True,
        roi_margin: int | str | None = "auto",
        **kwargs,
    ):
        cam = PinholeCamera.from_pepper(camera, width, height, head_yaw=head[0], head_pitch=head[1])
        kwargs.setdefault("surface_offset", ACTOR_SURFACE_TO_CENTRE_M)
        super().__init__(cam, **kwargs)
        self.scene = scene
        self.detector = make_detector(detector)
        self.rng = np.random.default_rng(seed)
        self.keep_images = bool(keep_images)
        #: render only the window the tracking detector looks at next (see ``roi_margin``)
        self.track_window = roi_margin == "auto" and reads_pixels(self.detector)
        if roi_margin == "auto":
            roi_margin = None if reads_pixels(self.detector) else ROI_MARGIN
        if roi_margin is not None and (isinstance(roi_margin, (str, bool)) or int(roi_margin) != roi_margin):
            raise ValueError(f"roi_margin must be a number of pixels, None or 'auto', got {roi_margin!r}")
        self.roi_margin: int | None = None if roi_margin is None else int(roi_margin)

    def reset(self, seed: int | None = None) -> None:
        super().reset()
        if callable(getattr(self.detector, "reset", None)):
            self.detector.reset()  # a tracking detector starts the new stream afresh
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def render(self, segmentation: bool = False, joints_world: np.ndarray | None = None):
        """The camera's RGB-D frame; with ``joints_world`` and a ``roi_margin``, only around them."""
        roi = None
        if joints_world is not None and self.roi_margin is not None:
            roi = person_roi(self.camera, joints_world, self.roi_margin)
        elif joints_world is not None and self.track_window:
            roi = self._tracked_window()
        return render_rgbd(self.scene.client, self.camera, segmentation=segmentation, roi=roi)

    def _tracked_window(self) -> tuple[int, int, int, int] | None:
        """The window around the tracking detector's last landmarks (its own output, not the
        truth), :data:`TRACK_WINDOW_SCALE` times their box; None (full frame) while it tracks
        nobody."""
        last = getattr(self.detector, "last", None)
        if last is None or not getattr(self.detector, "tracking", False):
            return None
        lo, hi = np.nanmin(last.image, axis=0), np.nanmax(last.image, axis=0)
        half = 0.5 * TRACK_WINDOW_SCALE * np.max(hi - lo) + ROI_MARGIN
        centre = 0.5 * (lo + hi)
        a, b = np.floor(centre - half).astype(int), np.ceil(centre + half).astype(int)
        return (int(a[0]), int(a[1]), int(b[0] - a[0]), int(b[1] - a[1]))

    def __call__(self, joints_actor: np.ndarray) -> PerceptionResult:
        """Pose the person at ``joints_actor`` (32, 3) (the actor's frame), perceive it."""
        t0 = time.perf_counter()
        self.scene.set_person(joints_actor)
        truth = self.scene.to_world(np.asarray(joints_actor, dtype=np.float64))
        rgb, depth = self.render(joints_world=truth)
        t1 = time.perf_counter()
        if reads_pixels(self.detector):
            k2 = self.detector.detect_image(rgb)
        else:
            k2 = self.detector.detect(truth, self.camera, depth, self.rng)
        t2 = time.perf_counter()
        res = self.process(k2, depth)
        res.timings_ms = {"render": 1e3 * (t1 - t0), "detect": 1e3 * (t2 - t1), **res.timings_ms}
        res.truth_world = truth
        if self.keep_images:
            res.rgb, res.depth = rgb, depth
        return res


def reconstruction_errors(result: PerceptionResult) -> np.ndarray:
    """(14,) per-joint 3D errors (m) of the reconstructed Human3.6M joints against the truth
    (simulation only), NaN where a joint was not reconstructed; in ``EVALUATED`` order."""
    from .keypoints import EVALUATED_H36M

    assert result.truth_world is not None, "reconstruction_errors needs a simulated result (with the truth)"
    idx = list(EVALUATED_H36M)
    return np.linalg.norm(result.conversion.targets[idx] - result.truth_world[idx], axis=1)


__all__ = [
    "PerceptionPipeline",
    "PerceptionResult",
    "SimulatedPerception",
    "ACTOR_SURFACE_TO_CENTRE_M",
    "DETECTORS",
    "make_detector",
    "measure_surface_offsets",
    "reconstruction_errors",
    "h36m_to_body25",
]

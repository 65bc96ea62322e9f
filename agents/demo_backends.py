"""What the demonstration loop (:mod:`agents.demonstrate`) runs on: the person it watches and the
robot it drives.

* people: :class:`ClipPerson` (a replayed motion clip, one frame per tick),
  :class:`CameraPerson` (OpenPose's keypoints, or BlazePose's on the robot's images, plus the
  robot's depth camera through the perception pipeline, for a real robot) and
  :class:`VideoSourcePerson` (a video file or a webcam through BlazePose's world landmarks: no
  depth camera);
* robots: :class:`SimRobot` (the PyBullet scene: Pepper, the replayed person and the forecast
  ghost) and :class:`RealRobot` (a Pepper, or a fake, at a NAOqi URL).

Each person is a :class:`Person`: ``read() -> (99,) frame | None``, ``live``, ``realtime``,
``clip``, ``ended``, ``image()`` (the last input frame with its detected skeleton, for the
side-by-side video) and ``close()``, and through them the engine's sight (:class:`hri_envs.envs.engine.Sight`: the frames
before step 0, then one a tick). Each robot has ``motors(settle_s)`` (the engine's
:class:`~hri_envs.robots.base.Motors`), ``scene`` (the PyBullet scene, or None), ``render()``,
``command_hz()`` and ``close()``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hri_envs.motion import FPS
from hri_envs.perception.camera import PERCEPTION_DISTANCE
from hri_envs.robots.base import Motors
from predictors.cli import RunError, UsageError

if TYPE_CHECKING:
    from hri_envs.motion import MotionClip
    from hri_envs.perception import Keypoints2D, PerceptionPipeline, PerceptionResult

#: Seconds the demonstration waits for a live person to be perceived before it gives up.
WAIT_FOR_PERSON_S = 120.0


# ----------------------------------------------------------------------------- the person
class Person:
    """The person the robot watches, as the engine's sight (one episode): ``read()`` gives the
    newest frame seen, or None (nothing new this tick)."""

    #: No clip behind it: its future is unknown (a privileged forecaster cannot run).
    live: bool = False
    #: It comes at the world's pace (a camera): the warmup waits 40 ms a frame for it.
    realtime: bool = False
    clip: MotionClip | None = None

    def read(self) -> np.ndarray | None:
        raise NotImplementedError

    @property
    def ended(self) -> bool:
        """Nothing more will come (the end of a video): the demonstration stops there."""
        return False

    def image(self) -> np.ndarray | None:
        """The last input image with the detected skeleton drawn (None: no image)."""
        return None

    def close(self) -> None:
        pass

    def warmup(self, engine, rows) -> tuple[np.ndarray, np.ndarray | None]:
        """The frames seen before step 0 (the envs' warmup): instant for a clip, 25 Hz live."""
        frames: list[np.ndarray] = []
        frame: np.ndarray | None = None
        count = engine.settings.warmup
        for i in range(count):
            latest = self._wait_for_person() if (i == 0 or not self.live) else self.read()
            frame = latest if latest is not None else frame
            assert frame is not None  # the first frame is waited for
            frames.append(frame)
            if self.realtime and i + 1 < count:
                time.sleep(1.0 / FPS)
        truth = engine.truths[0]
        return np.stack(frames).astype(np.float32)[None], None if truth is None else truth.encoded[None, :count]

    def next_frames(self, engine) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        frame = self.read()
        if frame is None:  # nothing new: the belief plays its forecast
            return np.zeros((1, 99), np.float32), np.zeros(1, dtype=bool), None
        t, truth = int(engine.belief.t[0]) + 1, engine.truths[0]
        encoded = truth.encoded[t][None] if (truth is not None and t < len(truth.encoded)) else None
        return frame[None], None, encoded

    def _wait_for_person(self, timeout_s: float = WAIT_FOR_PERSON_S) -> np.ndarray:
        start = time.monotonic()
        while True:
            frame = self.read()
            if frame is not None:
                return frame
            if not self.live:
                raise UsageError("the motion clip is too short for the demonstration")
            if time.monotonic() - start > timeout_s:
                raise RunError(
                    f"nobody perceived in {timeout_s:.0f} s: is OpenPose reading the stream and writing "
                    "JSON into the keypoints dir, and is someone standing 2 m in front of the robot?"
                )
            time.sleep(1.0 / FPS)


class ClipPerson(Person):
    """A motion clip replayed as the observed person, one frame per tick."""

    live = False
    clip: MotionClip

    def __init__(self, clip: MotionClip):
        self.clip = clip
        self.index = 0

    def read(self) -> np.ndarray | None:
        if self.index >= len(self.clip):
            return None
        frame = np.asarray(self.clip.angles[self.index], dtype=np.float32)
        self.index += 1
        return frame


class CameraPerson(Person):
    """The person in front of a real robot: OpenPose keypoints + the robot's depth camera,
    through the perception pipeline, as exp-map frames.

    A :class:`~agents.camera_stream.CameraFeed` grabs the top RGB camera (served as an
    MJPEG stream for OpenPose: ``--ip_camera <stream url>``) and the depth camera (registered
    into the top camera's pixels); :class:`~hri_envs.perception.OpenPoseDirectory` picks up
    the JSON files OpenPose writes into ``keypoints_dir``; each new keypoint frame is paired
    with the latest registered depth and the top camera's model at the head pose of that image,
    and :class:`~hri_envs.perception.PerceptionPipeline` lifts and converts it. ``read`` gives
    the newest perceived frame, or None when there is no new one (OpenPose runs slower than
    25 Hz; the loop then carries on with the forecast) or nobody is seen."""

    live = True
    realtime = True
    clip = None

    def __init__(
        self,
        keypoints_dir: str | Path | None,
        robot,
        stream_port: int | None = 8090,
        stream_host: str = "127.0.0.1",
        fps: float = 15.0,
        detector=None,
        **pipeline_kwargs,
    ):
        from agents.camera_stream import CameraFeed
        from hri_envs.perception import OpenPoseDirectory, PerceptionPipeline

        #: a detector of the robot's images (``detect_image(rgb)``, BlazePose's) instead of
        #: OpenPose's files: it runs here, on each new top-camera image
        self.detector = detector
        self.directory = None if keypoints_dir is None else Path(keypoints_dir)
        self.source = None
        if detector is None:
            if self.directory is None:
                raise ValueError("CameraPerson needs keypoints_dir (OpenPose's JSON) or a detector")
            self.directory.mkdir(parents=True, exist_ok=True)
            self.source = OpenPoseDirectory(self.directory)
            for _ in self.source.frames():  # files of an earlier run: not this person, now
                pass
        else:
            stream_port = None  # nobody else reads the images
        self.feed = CameraFeed(robot, fps=fps, stream_port=stream_port, stream_host=stream_host)
        self._last_rgbd: Any = None
        self._last_keypoints: Keypoints2D | None = None
        self.pipeline: PerceptionPipeline | None = None
        self._pipeline_kwargs = pipeline_kwargs
        self._make_pipeline = PerceptionPipeline
        self.perceived = 0
        self.last_result: PerceptionResult | None = None
        self._pending: Keypoints2D | None = None
        self._last_seen = time.monotonic()
        self._warned = False

    @property
    def stream_url(self) -> str | None:
        return None if self.feed.stream is None else self.feed.stream.url

    def _detect(self, rgbd) -> None:
        """BlazePose on a top-camera image not looked at yet: its keypoints become pending."""
        if rgbd is None or rgbd is self._last_rgbd:
            return
        self._last_rgbd = rgbd
        keypoints = self.detector.detect_image(rgbd.rgb)
        self._last_keypoints = keypoints
        if keypoints.person:
            self._pending = keypoints

    def image(self) -> np.ndarray | None:
        if self._last_rgbd is None:
            return None
        from hri_envs.perception.draw import draw_keypoints

        rgb = np.asarray(self._last_rgbd.rgb, dtype=np.uint8)
        return rgb if self._last_keypoints is None else draw_keypoints(rgb, self._last_keypoints)

    def read(self) -> np.ndarray | None:
        rgbd = self.feed.latest()  # re-raises a camera/connection error
        if self.source is None:
            self._detect(rgbd)
        else:
            new = [k for k in self.source.poll() if k.person]
            if new:
                self._pending = new[-1]  # the newest keypoints; older unprocessed ones are stale
                self._last_keypoints = new[-1]
            if rgbd is not None:
                self._last_rgbd = rgbd
        if self._pending is None or rgbd is None:
            if time.monotonic() - self._last_seen > 3.0 and not self._warned:
                print(
                    "warning: nobody seen in the robot's camera for 3 s"
                    if self.detector is not None
                    else f"warning: no person in new OpenPose files in {self.directory} for 3 s "
                    "(is OpenPose running with --write_json there?)",
                    flush=True,
                )
                self._warned = True
            return None
        keypoints, self._pending = self._pending, None
        if self.pipeline is None:
            self.pipeline = self._make_pipeline(rgbd.camera, **self._pipeline_kwargs)
        self.pipeline.camera = rgbd.camera  # the head (hence the camera) moves
        result = self.pipeline.process(keypoints, rgbd.depth)
        self.last_result = result
        self._last_seen, self._warned = time.monotonic(), False
        if not result.keypoints3d.person:
            return None
        self.perceived += 1
        return np.asarray(result.frame, dtype=np.float32).reshape(99)

    def close(self) -> None:
        self.feed.close()
        if self.detector is not None:
            self.detector.close()


class VideoSourcePerson(Person):
    """The person in a video file or before a webcam: BlazePose on each image, its metric world
    landmarks through the perception pipeline's conversion
    (:class:`hri_envs.perception.video.VideoPerson`; no depth camera is needed). A video is read
    at 25 frames/s (resampled to the nearest source frame), one frame a tick, as fast as the
    loop goes; a webcam as its frames come. ``read`` gives None for an image without a person
    (the engine's "not seen this step"); the warmup waits for the first one, and a video that
    ends before anyone is seen is a :class:`~hri_envs.perception.video.NoPersonError`."""

    live = True
    clip = None

    def __init__(self, source: str | int | Path, detector=None, wait_s: float = WAIT_FOR_PERSON_S):
        from hri_envs.perception.video import VideoPerson, describe_source, read_frames

        self.source, self.name = source, describe_source(source)
        self.realtime = isinstance(source, int)
        self.wait_s = float(wait_s)
        self.frames = read_frames(source)
        # the first image now: a file that cannot be read, or an absent webcam, fails before
        # the robot moves
        self._next: np.ndarray | None = next(self.frames, None)
        self._ended = self._next is None
        self.person = VideoPerson(detector)
        self.read_count = self.seen = 0
        self._last: tuple[np.ndarray, Keypoints2D] | None = None
        #: the last perceived frame (99,), for the scene to show the person as perceived
        self.last_frame: np.ndarray | None = None

    @property
    def ended(self) -> bool:
        return self._ended

    def _image(self) -> np.ndarray | None:
        if self._ended:
            return None
        rgb, self._next = self._next, None
        if rgb is None:  # a webcam's, read when wanted (read one ahead, it would be a tick old)
            rgb = next(self.frames, None)
        elif not self.realtime:  # a video's next, read now: its end is known at its last frame
            self._next = next(self.frames, None)
        self._ended = rgb is None or (not self.realtime and self._next is None)
        return rgb

    def read(self) -> np.ndarray | None:
        rgb = self._image()
        if rgb is None:
            return None
        self.read_count += 1
        out = self.person(rgb)
        self._last = (rgb, out.keypoints)
        if out.landmarks is None:
            return None
        self.seen += 1
        self.last_frame = np.asarray(out.frame, dtype=np.float32).reshape(99)
        return self.last_frame

    def _wait_for_person(self, timeout_s: float | None = None) -> np.ndarray:
        from hri_envs.perception.video import NoPersonError

        timeout_s = self.wait_s if timeout_s is None else timeout_s
        start = time.monotonic()
        while True:
            frame = self.read()
            if frame is not None:
                return frame
            if self.ended:
                raise NoPersonError(f"no person found in any of the {self.read_count} frames of {self.name}")
            if time.monotonic() - start > timeout_s:
                raise NoPersonError(f"nobody seen by {self.name} in {timeout_s:.0f} s")

    def image(self) -> np.ndarray | None:
        if self._last is None:
            return None
        from hri_envs.perception.draw import draw_keypoints

        rgb, keypoints = self._last
        return draw_keypoints(rgb, keypoints, radius=3.5, thickness=2.0)

    def close(self) -> None:
        self.frames.close()  # releases the capture
        self.person.close()


def show_perceived(scene, engine, person) -> None:
    """A live person in ``scene`` as it was last perceived (a replayed clip is placed by the
    engine itself, from its truth)."""
    frame = getattr(person, "last_frame", None)
    if frame is None or engine.truths[0] is not None:
        return
    from hri_envs.motion import in_place_joints

    scene.set_person(in_place_joints(np.asarray(frame)[None])[0])


# ----------------------------------------------------------------------------- the robots
class HeldHead(Motors):
    """Motors whose head (HeadYaw, HeadPitch) holds ``head`` whatever they are sent: the pose
    the camera perceives the person from."""

    def __init__(self, motors: Motors, head):
        self.motors = motors
        self.num_robots = motors.num_robots
        self.head = np.asarray(head, dtype=np.float64).reshape(2)

    def _held(self, angles: np.ndarray) -> np.ndarray:
        out = np.array(angles, dtype=np.float64).reshape(-1, 12)
        out[:, :2] = self.head
        return out

    def reset_pose(self, angles: np.ndarray, rows: np.ndarray) -> None:
        self.motors.reset_pose(self._held(angles), rows)

    def command(self, targets: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        return self.motors.command(self._held(targets), active)

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.motors.joint_state()

    def close(self) -> None:
        self.motors.close()


class SimRobot:
    """The PyBullet scene: Pepper, the replayed person (at the camera framing's distance, as in the
    camera-sourced envs) and the forecast ghost. With ``realtime``
    (default: with the GUI) the demonstration runs at the real 25 Hz."""

    kind = "sim"

    def __init__(
        self, gui: bool = False, ghost: bool = True, distance: float = PERCEPTION_DISTANCE, realtime: bool | None = None
    ):
        from hri_envs.sim.scene import Scene

        self.scene = Scene(distance=distance, gui=gui, ghost=ghost)
        self.robot = self.scene.robot
        self.realtime = gui if realtime is None else realtime

    def motors(self, settle_s: float = 0.0) -> Motors:
        """The scene's Pepper motors (a reset pose is teleported to: ``settle_s`` is not needed)."""
        from hri_envs.robots.pepper_sim import PyBulletMotors

        return PyBulletMotors([self.robot])

    def render(self) -> np.ndarray:
        return self.scene.render(480, 320)

    def command_hz(self) -> float:
        return float(FPS)

    def close(self) -> None:
        self.scene.close()


class PepperView:
    """A PyBullet Pepper posed where a real one's motors are, rendered for the side-by-side
    video (a real robot has no render of its own)."""

    def __init__(self, distance: float = 2.0):
        from hri_envs.sim.scene import Scene

        self.scene = Scene(distance=distance, ghost=False)

    def render(self, engine, person=None) -> np.ndarray:
        engine.show(self.scene, robot=True)
        show_perceived(self.scene, engine, person)
        return self.scene.render(480, 320)

    def close(self) -> None:
        self.scene.close()


class RealRobot:
    """A Pepper (or a fake) at a NAOqi URL, through :class:`~hri_envs.robots.naoqi.NaoqiPepper`."""

    kind = "naoqi"
    scene = None

    def __init__(self, url: str, speed_fraction: float, dry_run: bool, connect_timeout: float = 5.0, clock=None):
        from hri_envs.robots.naoqi import NaoqiPepper

        self.robot = NaoqiPepper(
            url, speed_fraction=speed_fraction, dry_run=dry_run, connect_timeout=connect_timeout, clock=clock
        )

    def motors(self, settle_s: float = 1.0) -> Motors:
        """The robot's motors; a reset pose is reached in ``settle_s`` seconds at the speed fraction."""
        from hri_envs.robots.naoqi import NaoqiMotors

        return NaoqiMotors(self.robot, settle_s)

    def render(self):
        return None

    def command_hz(self) -> float:
        times = [c.time for c in self.robot.commands]
        if len(times) < 2:
            return float("nan")
        return (len(times) - 1) / max(times[-1] - times[0], 1e-9)

    def close(self) -> None:
        self.robot.close()  # rest (unless dry run), then disconnect

"""What the demonstration loop (:mod:`agents.demonstrate`) runs on: the person it watches and the
robot it drives.

* people: :class:`ClipPerson` (a replayed motion clip, one frame per tick) and
  :class:`CameraPerson` (OpenPose keypoints plus the robot's depth camera through the perception
  pipeline, for a real robot);
* robots: :class:`SimRobot` (the PyBullet scene: Pepper, the replayed person and the forecast
  ghost) and :class:`RealRobot` (a Pepper, or a fake, at a NAOqi URL).

Each person has ``read() -> (99,) frame | None``, ``live``, ``clip`` and ``close()``; each robot
``start(target, settle_s)``, ``command(angles) -> sent``, ``joint_state()``, ``show(person,
ghost)``, ``render()``, ``command_hz()`` and ``close()``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hri_envs.motion import FPS


# ----------------------------------------------------------------------------- the person
class ClipPerson:
    """A motion clip replayed as the observed person, one frame per tick."""

    live = False

    def __init__(self, clip):
        self.clip = clip
        self.index = 0

    def read(self) -> np.ndarray | None:
        if self.index >= len(self.clip):
            return None
        frame = np.asarray(self.clip.angles[self.index], dtype=np.float32)
        self.index += 1
        return frame

    def close(self) -> None:
        pass


class CameraPerson:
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
    clip = None

    def __init__(
        self,
        keypoints_dir: str | Path,
        robot,
        stream_port: int | None = 8090,
        stream_host: str = "127.0.0.1",
        fps: float = 15.0,
        **pipeline_kwargs,
    ):
        from hri_envs.perception import OpenPoseDirectory, PerceptionPipeline
        from agents.camera_stream import CameraFeed

        self.directory = Path(keypoints_dir)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.source = OpenPoseDirectory(self.directory)
        for _ in self.source.frames():  # files of an earlier run: not this person, now
            pass
        self.feed = CameraFeed(robot, fps=fps, stream_port=stream_port, stream_host=stream_host)
        self.pipeline = None
        self._pipeline_kwargs = pipeline_kwargs
        self._make_pipeline = PerceptionPipeline
        self.perceived = 0
        self.last_result = None
        self._pending = None
        self._last_seen = time.monotonic()
        self._warned = False

    @property
    def stream_url(self) -> str | None:
        return None if self.feed.stream is None else self.feed.stream.url

    def read(self) -> np.ndarray | None:
        new = [k for k in self.source.poll() if k.person]
        if new:
            self._pending = new[-1]  # the newest keypoints; older unprocessed ones are stale
        rgbd = self.feed.latest()  # re-raises a camera/connection error
        if self._pending is None or rgbd is None:
            if time.monotonic() - self._last_seen > 3.0 and not self._warned:
                print(
                    f"warning: no person in new OpenPose files in {self.directory} for 3 s "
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


# ----------------------------------------------------------------------------- the robots
class SimRobot:
    """The PyBullet scene: Pepper, the replayed person and the forecast ghost."""

    kind = "sim"

    def __init__(self, gui: bool = False, ghost: bool = True, distance: float = 2.0, realtime: bool | None = None):
        from hri_envs.sim.scene import Scene

        self.scene = Scene(distance=distance, gui=gui, ghost=ghost)
        self.robot = self.scene.robot
        self.realtime = gui if realtime is None else realtime
        self._next = None

    def start(self, target: np.ndarray, settle_s: float = 0.0) -> None:
        self.robot.reset_pose(target)  # as the env's reset: the robot starts on the first target

    def command(self, angles: np.ndarray) -> np.ndarray:
        sent = self.robot.command(angles)
        self.scene.step_physics()
        if self.realtime:  # the GUI at the real 25 Hz
            now = time.monotonic()
            self._next = now if self._next is None else self._next
            if self._next > now:
                time.sleep(self._next - now)
            self._next = max(self._next + 1.0 / FPS, time.monotonic() - 1.0 / FPS)
        return sent

    def joint_state(self):
        return self.robot.joint_state()

    def show(self, person_joints: np.ndarray | None, ghost_joints: np.ndarray | None) -> None:
        if person_joints is not None:
            self.scene.set_person(person_joints)
        if ghost_joints is not None:
            self.scene.set_ghost(ghost_joints)

    def render(self) -> np.ndarray:
        return self.scene.render(480, 320)

    def command_hz(self) -> float:
        return float(FPS)

    def close(self) -> None:
        self.scene.close()


class RealRobot:
    """A Pepper (or a fake) at a NAOqi URL, through :class:`NaoqiPepper`."""

    kind = "naoqi"

    def __init__(self, url: str, speed_fraction: float, dry_run: bool, connect_timeout: float = 5.0, clock=None):
        from hri_envs.robots.naoqi import NaoqiPepper

        self.robot = NaoqiPepper(
            url, speed_fraction=speed_fraction, dry_run=dry_run, connect_timeout=connect_timeout, clock=clock
        )

    def start(self, target: np.ndarray, settle_s: float = 1.0) -> None:
        # Move to the first pose at the speed fraction before the clip starts.
        for _ in range(max(0, int(round(settle_s * FPS)))):
            self.robot.command(target)

    def command(self, angles: np.ndarray) -> np.ndarray:
        return self.robot.command(angles)  # paced at 25 Hz by the bridge

    def joint_state(self):
        return self.robot.joint_state()

    def show(self, person_joints, ghost_joints) -> None:
        pass

    def render(self):
        return None

    def command_hz(self) -> float:
        times = [c.time for c in self.robot.commands]
        if len(times) < 2:
            return float("nan")
        return (len(times) - 1) / max(times[-1] - times[0], 1e-9)

    def close(self) -> None:
        self.robot.close()  # rest (unless dry run), then disconnect

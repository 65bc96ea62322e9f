"""A fake Pepper served with libqi: ALMotion and ALVideoDevice on a standalone ``qi.Session``.

It speaks the real NAOqi protocol (it *is* libqi, listening on TCP), so the bridge
(:class:`hri_envs.robots.naoqi.NaoqiPepper`), the camera (:mod:`.naoqi_camera`) and
``python -m agents.demonstrate --robot tcp://127.0.0.1:PORT`` run against it exactly as
against a robot. The tests use it; so can a user rehearsing the demonstration before
meeting the real robot::

    python -m hri_envs.robots.fake_naoqi --port 9559      # serves until Ctrl-C
    python -m agents.demonstrate --robot tcp://127.0.0.1:9559 --agent forecast_retarget

In Python::

    with FakePepper() as fake:                 # tcp://127.0.0.1:<a free port>
        robot = NaoqiPepper(fake.url)
        ...
        fake.calls                             # every call, in order: Call(time, service, method, args)
        fake.commands()                        # just the setAngles calls
        fake.drop()                            # close the server session: the link drops

What it simulates: ``wakeUp`` / ``rest`` / ``robotIsWakeUp`` (an awake flag), stiffness, and
joints that move toward the ``setAngles`` targets at ``fractionMaxSpeed`` times their URDF
velocity limits (only while awake), read back by ``getAngles``. Its camera serves the
images set with :meth:`FakePepper.set_image` (defaults: a colour test pattern, and a depth
image of a wall at 2.5 m with a box at 1.5 m), in the NAOqi image container
``[width, height, layers, colour space, seconds, microseconds, bytes, camera, 4 angles]``.
libqi needs the package ``qi`` (the ``robot`` extra); it is imported when a fake is made.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import pepper_model as pm
from .base import CONTROLLED_JOINTS
from .naoqi_camera import K_BGR as _BGR, K_DEPTH as _DEPTH, K_RAW_DEPTH as _RAW_DEPTH, RESOLUTIONS as _RESOLUTIONS

#: Horizontal / vertical fields of view (rad) reported in the container's angles, per camera
#: index: the model's, so that the fake's images and the camera models agree.
_FOV = {
    index: (math.radians(pm.CAMERAS[name]["hfov_deg"]), math.radians(pm.CAMERAS[name]["vfov_deg"]))
    for index, name in enumerate(("CameraTop", "CameraBottom", "CameraDepth"))
}
#: The image container's signature: 6 ints, the raw buffer, the camera index, 4 angles.
IMAGE_SIGNATURE = "(iiiiiiriffff)"


@dataclass(frozen=True)
class Call:
    time: float  # the fake's clock when the call arrived
    service: str
    method: str
    args: tuple


class _Log:
    def __init__(self, clock: Callable[[], float]):
        self.clock = clock
        self.lock = threading.Lock()
        self.calls: list[Call] = []

    def add(self, service: str, method: str, *args) -> None:
        with self.lock:
            self.calls.append(Call(self.clock(), service, method, args))


def _as_list(value) -> list:
    return list(value) if isinstance(value, (list, tuple)) else [value]


class FakeMotion:
    """The ALMotion subset the bridge uses (registered as ``ALMotion``)."""

    def __init__(self, log: _Log, awake: bool = False, lock: threading.Lock | None = None):
        self._log = log
        self._lock = lock or threading.Lock()
        lo, hi, vmax = pm.limits()
        self._index = {n: i for i, n in enumerate(CONTROLLED_JOINTS)}
        self._lo, self._hi, self._vmax = lo, hi, vmax
        self._rest_pose = np.clip(
            np.array([0.0, -0.7, 1.56, 0.12, -1.2, -0.52, 0.0, 1.56, -0.12, 1.2, 0.52, 0.0]), lo, hi
        )
        self._q = (np.clip(pm.STAND_INIT, lo, hi) if awake else self._rest_pose).copy()
        self._target = self._q.copy()
        self._fraction = 0.0
        self._awake = bool(awake)
        self._stiffness = np.full(len(CONTROLLED_JOINTS), 1.0 if awake else 0.0)
        self._t = log.clock()
        self._fail_next: str | None = None
        #: The base: its pose (x, y, theta) on the floor since start and its velocity in its frame.
        self._base = np.zeros(3)
        self._base_velocity = np.zeros(3)

    def _advance(self) -> None:
        now = self._log.clock()
        dt, self._t = max(0.0, now - self._t), now
        vx, vy, w = self._base_velocity
        if self._awake and w == 0.0:
            c, s = math.cos(self._base[2]), math.sin(self._base[2])
            self._base += dt * np.array([c * vx - s * vy, s * vx + c * vy, 0.0])
        elif self._awake:  # an arc: exact for a constant velocity in the robot's frame
            th0, th1 = self._base[2], self._base[2] + w * dt
            dx = (vx * (math.sin(th1) - math.sin(th0)) + vy * (math.cos(th1) - math.cos(th0))) / w
            dy = (-vx * (math.cos(th1) - math.cos(th0)) + vy * (math.sin(th1) - math.sin(th0))) / w
            self._base += np.array([dx, dy, w * dt])
        if not self._awake or self._fraction <= 0:
            return
        step = self._fraction * self._vmax * dt * (self._stiffness > 0)
        self._q = self._q + np.clip(self._target - self._q, -step, step)

    def _names(self, names) -> list[int]:
        out: list[int] = []
        for n in _as_list(names):
            if n in ("Body", "JointActuators", "Joints"):
                out.extend(range(len(CONTROLLED_JOINTS)))
            elif n in ("Head", "LArm", "RArm"):
                out.extend(i for j, i in self._index.items() if j.startswith(n[0] if n != "Head" else "Head"))
            elif n in self._index:
                out.append(self._index[n])
            else:
                raise RuntimeError(f"ALMotion: unknown joint or chain {n!r}")
        return out

    # --- the API ---------------------------------------------------------------------------
    def wakeUp(self):
        self._log.add("ALMotion", "wakeUp")
        with self._lock:
            self._advance()
            self._awake = True
            self._stiffness[:] = 1.0
            self._q = np.clip(pm.STAND_INIT, self._lo, self._hi).copy()
            self._target = self._q.copy()

    def rest(self):
        self._log.add("ALMotion", "rest")
        with self._lock:
            self._advance()
            self._awake = False
            self._q = self._rest_pose.copy()
            self._target = self._q.copy()
            self._stiffness[:] = 0.0
            self._base_velocity[:] = 0.0

    def robotIsWakeUp(self):
        self._log.add("ALMotion", "robotIsWakeUp")
        return bool(self._awake)

    def setStiffnesses(self, names, stiffnesses):
        self._log.add("ALMotion", "setStiffnesses", _as_list(names), stiffnesses)
        with self._lock:
            idx = self._names(names)
            values = np.broadcast_to(np.asarray(stiffnesses, dtype=np.float64), (len(idx),))
            self._stiffness[idx] = values

    def getStiffnesses(self, names):
        self._log.add("ALMotion", "getStiffnesses", _as_list(names))
        return [float(self._stiffness[i]) for i in self._names(names)]

    def setAngles(self, names, angles, fractionMaxSpeed):
        names, angles = _as_list(names), [float(a) for a in _as_list(angles)]
        self._log.add("ALMotion", "setAngles", names, angles, float(fractionMaxSpeed))
        if len(names) != len(angles):
            raise RuntimeError(f"ALMotion.setAngles: {len(names)} names but {len(angles)} angles")
        with self._lock:
            self._advance()
            if self._awake:  # a resting robot has no stiffness: the command does nothing
                idx = self._names(names)
                self._target[idx] = np.clip(angles, self._lo[idx], self._hi[idx])
                self._fraction = min(max(float(fractionMaxSpeed), 0.0), 1.0)

    def moveToward(self, x, y, theta, config):
        self._log.add("ALMotion", "moveToward", float(x), float(y), float(theta), [list(c) for c in config])
        limits = {str(k): float(v) for k, v in config}
        if max(abs(float(x)), abs(float(y)), abs(float(theta))) > 1.0:
            raise RuntimeError("ALMotion.moveToward: x, y and theta must be in [-1, 1]")
        with self._lock:
            self._advance()
            if self._awake:  # a resting robot does not drive
                linear, angular = limits.get("MaxVelXY", 0.35), limits.get("MaxVelTheta", 1.0)
                self._base_velocity = np.array([float(x) * linear, float(y) * linear, float(theta) * angular])

    def stopMove(self):
        self._log.add("ALMotion", "stopMove")
        with self._lock:
            self._advance()
            self._base_velocity[:] = 0.0

    def getRobotPosition(self, useSensors):
        self._log.add("ALMotion", "getRobotPosition", bool(useSensors))
        with self._lock:
            self._advance()
            return [float(v) for v in self._base]

    def getAngles(self, names, useSensors):
        self._log.add("ALMotion", "getAngles", _as_list(names), bool(useSensors))
        with self._lock:
            self._advance()
            return [float((self._q if useSensors else self._target)[i]) for i in self._names(names)]


class FakeVideoDevice:
    """The ALVideoDevice subset the camera uses (registered as ``ALVideoDevice``)."""

    def __init__(self, log: _Log, images: dict):
        self._log = log
        self._images = images  # camera index -> array or callable(width, height) -> array
        self._subs: dict[str, tuple[int, int, int, int]] = {}
        self._count = 0
        self._lock = threading.Lock()

    def subscribeCamera(self, name, cameraIndex, resolution, colorSpace, fps):
        self._log.add("ALVideoDevice", "subscribeCamera", name, cameraIndex, resolution, colorSpace, fps)
        if int(cameraIndex) not in (0, 1, 2):
            raise RuntimeError(f"ALVideoDevice: no camera {cameraIndex}")
        if int(resolution) not in _RESOLUTIONS:
            raise RuntimeError(f"ALVideoDevice: bad resolution {resolution}")
        depth = int(cameraIndex) == 2
        if depth != (int(colorSpace) in (_DEPTH, _RAW_DEPTH)):
            raise RuntimeError(f"ALVideoDevice: colour space {colorSpace} does not suit camera {cameraIndex}")
        with self._lock:
            self._count += 1
            handle = f"{name}_{self._count}"
            self._subs[handle] = (int(cameraIndex), int(resolution), int(colorSpace), int(fps))
        return handle

    def unsubscribe(self, handle):
        self._log.add("ALVideoDevice", "unsubscribe", handle)
        with self._lock:
            return self._subs.pop(handle, None) is not None

    def getImageRemote(self, handle):
        self._log.add("ALVideoDevice", "getImageRemote", handle)
        with self._lock:
            if handle not in self._subs:
                raise RuntimeError(f"ALVideoDevice: unknown subscriber {handle!r}")
            camera, resolution, colorspace, _ = self._subs[handle]
        width, height = _RESOLUTIONS[resolution]
        image = self._images.get(camera)
        image = image(width, height) if callable(image) else image
        image = np.asarray(image)
        if colorspace in (_DEPTH, _RAW_DEPTH):
            expected, dtype = (height, width), np.dtype("<u2")
        else:
            expected, dtype = (height, width, 3), np.uint8
            if colorspace == _BGR:
                image = image[..., ::-1]
        if image.shape != expected:
            raise RuntimeError(f"fake camera {camera}: image {image.shape} does not match resolution {expected}")
        raw = np.ascontiguousarray(image.astype(dtype)).tobytes()
        layers = 2 if colorspace in (_DEPTH, _RAW_DEPTH) else 3
        now = time.time()
        hfov, vfov = _FOV[camera]
        return (
            width,
            height,
            layers,
            colorspace,
            int(now),
            int((now % 1) * 1e6),
            raw,
            camera,
            -hfov / 2,
            -vfov / 2,
            hfov / 2,
            vfov / 2,
        )

    # Return the container typed, so its bytes travel as a raw buffer (what NAOqi sends).
    # libqi reads these attributes off the function; Python's typing knows no such fields.
    getImageRemote.__qi_signature__ = None  # type: ignore[attr-defined]
    getImageRemote.__qi_return_signature__ = IMAGE_SIGNATURE  # type: ignore[attr-defined]
    getImageRemote.__qi_name__ = None  # type: ignore[attr-defined]


class FakeBasicAwareness:
    """Records pauseAwareness / resumeAwareness (registered as ``ALBasicAwareness``)."""

    def __init__(self, log: _Log):
        self._log = log

    def pauseAwareness(self):
        self._log.add("ALBasicAwareness", "pauseAwareness")

    def resumeAwareness(self):
        self._log.add("ALBasicAwareness", "resumeAwareness")


def colour_pattern(width: int, height: int) -> np.ndarray:
    """A deterministic RGB test image (H, W, 3) uint8: red ramps along x, green along y, blue bars."""
    x = np.arange(width)[None, :].repeat(height, 0)
    y = np.arange(height)[:, None].repeat(width, 1)
    return np.stack(
        [(255 * x // max(width - 1, 1)), (255 * y // max(height - 1, 1)), ((x // 16) % 2) * 200], axis=-1
    ).astype(np.uint8)


def wall_and_box(width: int, height: int) -> np.ndarray:
    """A depth image (H, W) uint16 mm: a wall at 2.5 m, a box at 1.5 m in the middle, 0 (no
    reading) in the top-left corner."""
    d = np.full((height, width), 2500, dtype=np.uint16)
    d[height // 3 : 2 * height // 3, width // 3 : 2 * width // 3] = 1500
    d[: height // 10, : width // 10] = 0
    return d


class FakePepper:
    """A standalone ``qi.Session`` on ``tcp://HOST:PORT`` serving ALMotion, ALVideoDevice and
    (with ``awareness=True``) ALBasicAwareness.

    ``port=0`` picks a free port; :attr:`!url` is the address to give the bridge. ``awake``:
    whether the robot starts awake. ``clock``: the fake's time source for the call log and
    the joint motion (``time.monotonic`` by default).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        awake: bool = False,
        awareness: bool = True,
        clock: Callable[[], float] | None = None,
    ):
        from .naoqi import import_qi

        qi = import_qi()
        self.log = _Log(clock or time.monotonic)
        self.images: dict[int, Any] = {0: colour_pattern, 1: colour_pattern, 2: wall_and_box}
        self.motion = FakeMotion(self.log, awake=awake)
        self.video = FakeVideoDevice(self.log, self.images)
        self.session = qi.Session()
        self.session.listenStandalone(f"tcp://{host}:{int(port)}")
        self._service_ids = [
            self.session.registerService("ALMotion", self.motion),
            self.session.registerService("ALVideoDevice", self.video),
        ]
        if awareness:
            self._service_ids.append(self.session.registerService("ALBasicAwareness", FakeBasicAwareness(self.log)))
        endpoints = [e for e in self.session.endpoints() if e.startswith("tcp://")]
        self.url = endpoints[0]
        self.port = int(self.url.rsplit(":", 1)[1])
        self._closed = False

    # ------------------------------------------------------------------ inspection
    @property
    def calls(self) -> list[Call]:
        with self.log.lock:
            return list(self.log.calls)

    def commands(self) -> list[Call]:
        """The ``setAngles`` calls received, in order."""
        return [c for c in self.calls if c.method == "setAngles"]

    def methods(self) -> list[str]:
        """``service.method`` of every call received, in order."""
        return [f"{c.service}.{c.method}" for c in self.calls]

    @property
    def awake(self) -> bool:
        return self.motion._awake

    def angles(self) -> np.ndarray:
        """The simulated joint positions (CONTROLLED_JOINTS order)."""
        with self.motion._lock:
            self.motion._advance()
            return self.motion._q.copy()

    def set_joint(self, name: str, value: float) -> None:
        """Put a joint of the simulated robot at ``value`` (rad), e.g. the head for a camera test."""
        with self.motion._lock:
            i = self.motion._index[name]
            self.motion._q[i] = self.motion._target[i] = float(value)

    def set_image(self, camera: int, image) -> None:
        """What camera 0 (top), 1 (bottom) or 2 (depth) serves: an array ((H, W, 3) uint8 RGB,
        or (H, W) uint16 mm for the depth camera) or a callable (width, height) -> array."""
        self.images[int(camera)] = image

    # ------------------------------------------------------------------ lifetime
    def drop(self) -> None:
        """Close the server session: every client is disconnected (a dropped link)."""
        self.close()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            for sid in self._service_ids:  # synchronously, so libqi lets go of the Python objects now
                with contextlib.suppress(Exception):
                    self.session.unregisterService(sid)
            self.session.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description="Serve a fake Pepper (ALMotion, ALVideoDevice) with libqi until Ctrl-C."
    )
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=9559)
    parser.add_argument("--awake", action="store_true", help="start awake (the bridge wakes it up anyway)")
    args = parser.parse_args(argv)

    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    try:
        fake = FakePepper(args.host, args.port, awake=args.awake)
    except RuntimeError as exc:  # libqi: the address is taken or cannot be bound
        parser.exit(
            2,
            f"fake_naoqi: error: cannot listen on tcp://{args.host}:{args.port} "
            f"({' '.join(str(exc).split())[:200]}); is another fake or NAOqi running? try --port 0\n",
        )
    print(f"fake Pepper listening on {fake.url} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        n = len(fake.commands())
        fake.close()
        print(f"fake Pepper stopped after {n} setAngles commands", flush=True)


if __name__ == "__main__":
    main()

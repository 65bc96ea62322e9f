"""Pepper's cameras over NAOqi: ALVideoDevice subscriptions and image-container decoding.

:class:`NaoqiCamera` subscribes to the top RGB camera and the depth camera at 320 x 240
(``kQVGA``) and returns numpy arrays, the ones the perception pipeline takes:

* RGB: ``(H, W, 3) uint8`` (``kRGBColorSpace``; ``kBGRColorSpace`` is converted),
* depth: ``(H, W) float32`` metres (``kDepthColorSpace``: uint16 millimetres on the wire;
  0, "no reading", becomes ``invalid_depth``: NaN by default).

::

    with NaoqiPepper("tcp://192.168.1.10:9559") as robot, NaoqiCamera(robot) as camera:
        rgb = camera.rgb()          # CameraImage: .data (240, 320, 3) uint8, .timestamp, ...
        depth = camera.depth()      # CameraImage: .data (240, 320) float32 metres

For the perception pipeline on a real robot, :class:`CameraFeed` runs the grabbing in a
background thread: each top-camera image goes out as an MJPEG stream (:class:`MJPEGStream`,
what an external OpenPose reads with ``--ip_camera http://127.0.0.1:8090/top.mjpg``), and
each depth image is registered into the top camera's pixels (:func:`register_depth`, with
both cameras placed by the URDF at the head angles measured when the images were taken),
so that OpenPose's keypoints and the depth share one pixel grid and one
:class:`~hri_envs.perception.camera.PinholeCamera`.

A NAOqi image container (``ALVideoDevice.getImageRemote``) is ``[width, height, layers,
colour space, timestamp seconds, timestamp microseconds, bytes, camera index, left angle,
top angle, right angle, bottom angle]``; :func:`decode_image` reads it (only the first seven
entries are required). ``qi`` is imported only when a camera connects by URL.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import logging
import math
import os
import threading
import time
from dataclasses import dataclass

import numpy as np

# Camera indices, resolutions and colour spaces (NAOqi's alvisiondefinitions.h).
TOP_CAMERA, BOTTOM_CAMERA, DEPTH_CAMERA = 0, 1, 2
K_QQVGA, K_QVGA, K_VGA, K_4VGA = 0, 1, 2, 3
RESOLUTIONS = {K_QQVGA: (160, 120), K_QVGA: (320, 240), K_VGA: (640, 480), K_4VGA: (1280, 960)}
K_YUV422, K_RGB, K_BGR, K_DEPTH, K_RAW_DEPTH = 9, 11, 13, 17, 23
COLOUR_LAYERS = {K_YUV422: 2, K_RGB: 3, K_BGR: 3, K_DEPTH: 2, K_RAW_DEPTH: 2}
DEPTH_SPACES = (K_DEPTH, K_RAW_DEPTH)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CameraImage:
    """A decoded image: ``data`` (RGB (H, W, 3) uint8, or depth (H, W) float32 metres),
    the robot's timestamp (seconds), the colour space and, when the container has them, the
    camera index and the angles of the image borders (rad: left, top, right, bottom)."""

    data: np.ndarray
    timestamp: float
    colorspace: int
    camera: int | None = None
    angles: tuple[float, float, float, float] | None = None

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def fov(self) -> tuple[float, float] | None:
        """(horizontal, vertical) field of view in radians, from the container's angles."""
        if self.angles is None:
            return None
        left, top, right, bottom = self.angles
        return abs(right - left), abs(bottom - top)


def _buffer(raw) -> memoryview:
    if isinstance(raw, (bytes, bytearray, memoryview)):
        return memoryview(raw).cast("B")
    if isinstance(raw, np.ndarray):
        return memoryview(np.ascontiguousarray(raw).view(np.uint8).reshape(-1))
    raise TypeError(f"image container entry 6 (the pixels) must be bytes-like, got {type(raw).__name__}"
                    + (" (libqi turned the buffer into text: the server did not send a raw buffer)"
                       if isinstance(raw, str) else ""))


def decode_image(container, invalid_depth: float = float("nan")) -> CameraImage:
    """Decode a NAOqi image container into a :class:`CameraImage`.

    RGB / BGR -> (H, W, 3) uint8 RGB; depth (kDepth / kRawDepth, 2 layers, little-endian
    uint16 millimetres) -> (H, W) float32 metres with 0 mapped to ``invalid_depth``."""
    if container is None:
        raise ValueError("no image (ALVideoDevice returned nothing: is the camera subscribed and running?)")
    if not isinstance(container, (list, tuple)) or len(container) < 7:
        raise ValueError(f"not a NAOqi image container: expected [width, height, layers, colour space, "
                         f"seconds, microseconds, bytes, ...], got {type(container).__name__}"
                         + (f" of length {len(container)}" if isinstance(container, (list, tuple)) else ""))
    width, height, layers, colorspace = (int(v) for v in container[:4])
    timestamp = float(container[4]) + 1e-6 * float(container[5])
    buf = _buffer(container[6])
    if width <= 0 or height <= 0 or layers <= 0:
        raise ValueError(f"bad image size {width} x {height} x {layers}")
    if len(buf) != width * height * layers:
        raise ValueError(f"image buffer has {len(buf)} bytes, expected {width} x {height} x {layers} = "
                         f"{width * height * layers}")
    camera = int(container[7]) if len(container) > 7 else None
    angles = tuple(float(a) for a in container[8:12]) if len(container) >= 12 else None
    if colorspace in (K_RGB, K_BGR):
        if layers != 3:
            raise ValueError(f"colour space {colorspace} needs 3 layers, the image has {layers}")
        data = np.frombuffer(buf, dtype=np.uint8).reshape(height, width, 3)
        data = (data[..., ::-1] if colorspace == K_BGR else data).copy()
    elif colorspace in DEPTH_SPACES:
        if layers != 2:
            raise ValueError(f"depth colour space {colorspace} needs 2 layers (uint16), the image has {layers}")
        mm = np.frombuffer(buf, dtype="<u2").reshape(height, width)
        data = mm.astype(np.float32) / np.float32(1000.0)
        data[mm == 0] = np.float32(invalid_depth)
    else:
        raise ValueError(f"unsupported colour space {colorspace} (supported: kRGB {K_RGB}, kBGR {K_BGR}, "
                         f"kDepth {K_DEPTH}, kRawDepth {K_RAW_DEPTH})")
    return CameraImage(data=data, timestamp=timestamp, colorspace=colorspace, camera=camera, angles=angles)


def encode_image(data: np.ndarray, colorspace: int | None = None, timestamp: float = 0.0,
                 camera: int | None = None) -> list:
    """The inverse of :func:`decode_image` (for fakes and tests): RGB (H, W, 3) uint8, or
    depth (H, W) metres (float) / millimetres (uint16) -> a NAOqi image container."""
    a = np.asarray(data)
    if a.ndim == 3:
        cs = K_RGB if colorspace is None else colorspace
        pix = (a[..., ::-1] if cs == K_BGR else a).astype(np.uint8)
        layers = 3
    else:
        cs = K_DEPTH if colorspace is None else colorspace
        mm = a if a.dtype == np.uint16 else np.round(np.nan_to_num(a, nan=0.0) * 1000.0).clip(0, 65535)
        pix = mm.astype("<u2")
        layers = 2
    h, w = a.shape[:2]
    return [w, h, layers, cs, int(timestamp), int(round((timestamp % 1) * 1e6)),
            np.ascontiguousarray(pix).tobytes()] + ([camera] if camera is not None else [])


class NaoqiCamera:
    """ALVideoDevice subscriptions to Pepper's top RGB camera and its depth camera.

    Parameters
    ----------
    robot: a :class:`~hri_envs.robots.naoqi.NaoqiPepper` (its session is shared, and its
        connection-loss handling used), a connected ``qi.Session``, or a URL.
    resolution: NAOqi resolution index (``K_QVGA``: 320 x 240).
    fps: requested frame rate.
    rgb, depth: which streams to subscribe to.
    name: subscriber name prefix (NAOqi makes it unique).
    invalid_depth: the value of depth pixels without a reading (NaN by default).
    """

    def __init__(self, robot, resolution: int = K_QVGA, fps: int = 15, rgb: bool = True, depth: bool = True,
                 name: str = "hri_envs", invalid_depth: float = float("nan"), timeout: float = 5.0):
        if resolution not in RESOLUTIONS:
            raise ValueError(f"resolution must be one of {sorted(RESOLUTIONS)}, got {resolution!r}")
        self.resolution, self.fps, self.invalid_depth = int(resolution), int(fps), float(invalid_depth)
        self.size = RESOLUTIONS[self.resolution]
        self._robot = None
        self._own_session = False
        from .naoqi import NaoqiPepper

        if isinstance(robot, NaoqiPepper):
            self._robot = robot
            session = robot.session
            if session is None:
                raise ValueError("the robot bridge has no session (an offline dry run): no camera to read")
        elif isinstance(robot, str):
            from .naoqi import connect_session

            session = connect_session(robot, timeout)
            self._own_session = True
        else:
            session = robot
        self._session = session
        self._video = session.service("ALVideoDevice")
        self._handles: dict[str, str] = {}
        tag = f"{name}_{os.getpid()}"
        try:
            if rgb:
                self._handles["rgb"] = self._call("subscribeCamera", f"{tag}_rgb", TOP_CAMERA, self.resolution,
                                                  K_RGB, self.fps)
            if depth:
                self._handles["depth"] = self._call("subscribeCamera", f"{tag}_depth", DEPTH_CAMERA, self.resolution,
                                                    K_DEPTH, self.fps)
        except BaseException:
            self.close()
            raise

    def _call(self, method: str, *args):
        if self._video is None:
            raise RuntimeError("the camera is closed")
        if self._robot is not None:
            return self._robot.call(self._video, method, *args)
        return getattr(self._video, method)(*args)

    def _grab(self, stream: str) -> CameraImage:
        if stream not in self._handles:
            raise RuntimeError(f"the {stream} stream is not subscribed")
        container = self._call("getImageRemote", self._handles[stream])
        image = decode_image(container, invalid_depth=self.invalid_depth)
        if (image.width, image.height) != self.size:
            raise ValueError(f"the robot sent a {image.width} x {image.height} image, subscribed to "
                             f"{self.size[0]} x {self.size[1]}")
        return image

    def rgb(self) -> CameraImage:
        """The latest top-camera image: ``data`` (H, W, 3) uint8 RGB."""
        return self._grab("rgb")

    def depth(self) -> CameraImage:
        """The latest depth image: ``data`` (H, W) float32 metres (no reading: ``invalid_depth``)."""
        return self._grab("depth")

    def read(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(rgb array or None, depth array or None) for the subscribed streams."""
        return (self.rgb().data if "rgb" in self._handles else None,
                self.depth().data if "depth" in self._handles else None)

    def close(self) -> None:
        """Unsubscribe (best effort) and close the session if the camera opened it."""
        for handle in list(self._handles.values()):
            with contextlib.suppress(Exception):
                self._call("unsubscribe", handle)
        self._handles.clear()
        self._video = None  # let go of the proxy before the session goes
        if self._own_session:
            with contextlib.suppress(Exception):
                self._session.close()
            self._own_session = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


# ----------------------------------------------------------------------------- registration
def register_depth(depth: np.ndarray, source, target, splat: bool = True) -> np.ndarray:
    """Re-project a planar metric depth image of camera ``source`` into camera ``target``.

    ``source``, ``target``: :class:`hri_envs.perception.camera.PinholeCamera` (world poses
    and intrinsics). Every valid depth pixel (finite, inside ``source.valid_range``) is
    back-projected to the world and projected into ``target``; where several land on one
    pixel the nearest wins (a z-buffer). With ``splat`` each point also covers the pixels
    around its sub-pixel position (floor/ceil), which fills the gaps the change of view
    opens. Returns (target.height, target.width) float32 planar depths of ``target``, NaN
    where nothing landed."""
    d = np.asarray(depth, dtype=np.float64)
    h, w = d.shape
    lo, hi = source.valid_range
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(d) & (d > lo) & (d < hi - 1e-3)
    rows, cols = np.nonzero(ok)
    out = np.full(target.height * target.width, np.inf)
    if len(rows):
        # source optical frame -> target optical frame in one rigid transform, elementwise
        # (no BLAS call on 77k points: it is the slow part on a busy machine)
        Rs, Rt = source.optical_rotation, target.optical_rotation
        M = Rt.T @ Rs
        t = Rt.T @ (source.position - target.position)
        zs = d[rows, cols]
        xs = (cols - source.cx) / source.fx * zs
        ys = (rows - source.cy) / source.fy * zs
        X = M[0, 0] * xs + M[0, 1] * ys + M[0, 2] * zs + t[0]
        Y = M[1, 0] * xs + M[1, 1] * ys + M[1, 2] * zs + t[1]
        Z = M[2, 0] * xs + M[2, 1] * ys + M[2, 2] * zs + t[2]
        front = Z > 1e-6
        X, Y, z = X[front], Y[front], Z[front]
        uu = target.fx * X / z + target.cx
        vv = target.fy * Y / z + target.cy
        if splat:
            bu, bv = np.floor(uu).astype(np.int64), np.floor(vv).astype(np.int64)
            offsets = ((0, 0), (1, 0), (0, 1), (1, 1))
        else:
            bu, bv = np.rint(uu).astype(np.int64), np.rint(vv).astype(np.int64)
            offsets = ((0, 0),)
        for du, dv in offsets:
            u, v = bu + du, bv + dv
            inside = (u >= 0) & (u < target.width) & (v >= 0) & (v < target.height)
            np.minimum.at(out, v[inside] * target.width + u[inside], z[inside])
    out[~np.isfinite(out)] = np.nan
    return out.reshape(target.height, target.width).astype(np.float32)


def pepper_camera(name: str, width: int, height: int, head_yaw: float, head_pitch: float, fov=None):
    """The :class:`~hri_envs.perception.camera.PinholeCamera` of Pepper's ``name`` camera
    (``CameraTop``, ``CameraDepth``) at the given head angles, robot at the origin facing +x;
    ``fov`` (horizontal, vertical; rad), e.g. :attr:`CameraImage.fov` from the robot, replaces
    the focal lengths of the model."""
    from ..perception.camera import PinholeCamera

    cam = PinholeCamera.from_pepper(name, width, height, head_yaw=float(head_yaw), head_pitch=float(head_pitch))
    if fov is not None and all(math.isfinite(f) and 0.1 < f < 3.0 for f in fov):
        cam = dataclasses.replace(cam, fx=0.5 * width / math.tan(fov[0] / 2), fy=0.5 * height / math.tan(fov[1] / 2))
    return cam


# ----------------------------------------------------------------------------- MJPEG
class MJPEGStream:
    """The latest RGB frame as an HTTP MJPEG stream (``multipart/x-mixed-replace``).

    ``GET /top.mjpg`` (or ``/``) streams every published frame; ``GET /top.jpg`` is the
    latest one. Binds ``host`` (127.0.0.1: this machine only; 0.0.0.0 for an OpenPose on
    another machine) and ``port`` (0: a free one, see :attr:`url`). JPEG encoding needs
    Pillow (installed with matplotlib)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8090, quality: int = 90):
        from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

        self.quality = int(quality)
        self._cond = threading.Condition()
        self._jpeg: bytes | None = None
        self._seq = 0
        self._stopped = False
        stream = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet
                pass

            def do_GET(self):
                path = self.path.split("?")[0]
                if path == "/top.jpg":
                    with stream._cond:
                        stream._cond.wait_for(lambda: stream._jpeg is not None or stream._stopped, timeout=5.0)
                        jpeg = stream._jpeg
                    if jpeg is None:
                        self.send_error(503, "no frame yet")
                        return
                    self.send_response(200)
                    self.send_header("Content-Type", "image/jpeg")
                    self.send_header("Content-Length", str(len(jpeg)))
                    self.end_headers()
                    self.wfile.write(jpeg)
                    return
                if path not in ("/", "/top.mjpg"):
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                seen = -1
                try:
                    while True:
                        with stream._cond:
                            stream._cond.wait_for(lambda: stream._seq != seen or stream._stopped, timeout=1.0)
                            if stream._stopped:
                                return
                            if stream._seq == seen or stream._jpeg is None:
                                continue
                            seen, jpeg = stream._seq, stream._jpeg
                        self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: "
                                         + str(len(jpeg)).encode() + b"\r\n\r\n" + jpeg + b"\r\n")
                        self.wfile.flush()
                except (BrokenPipeError, ConnectionResetError):
                    return

        self._server = ThreadingHTTPServer((host, int(port)), Handler)
        self._server.daemon_threads = True
        self.host, self.port = host, int(self._server.server_address[1])
        self._thread = threading.Thread(target=self._server.serve_forever, name="mjpeg", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/top.mjpg"

    def publish(self, rgb: np.ndarray) -> None:
        """Encode ``rgb`` (H, W, 3) uint8 as JPEG and hand it to every client."""
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8)).save(buf, format="JPEG", quality=self.quality)
        with self._cond:
            self._jpeg = buf.getvalue()
            self._seq += 1
            self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify_all()
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=2.0)


# ----------------------------------------------------------------------------- feed
@dataclass(frozen=True)
class RGBDFrame:
    """One frame of :class:`CameraFeed`: the top-camera image, the depth registered into its
    pixels (float32 metres, NaN: none), its camera model at capture time, the robot's
    timestamp and the head angles (HeadYaw, HeadPitch) it was taken at."""

    rgb: np.ndarray | None
    depth: np.ndarray
    camera: object
    timestamp: float
    head: tuple[float, float]


class CameraFeed:
    """Grab top RGB + depth from the robot in a background thread (see the module doc).

    ``robot``: a connected :class:`~hri_envs.robots.naoqi.NaoqiPepper`; ``fps``: grab rate;
    ``stream_port``: serve the RGB images as MJPEG on it (None: no stream);
    ``stream_host``: the address the stream binds. :meth:`latest` gives the newest
    :class:`RGBDFrame` (None before the first), and re-raises an error of the thread
    (e.g. :class:`~hri_envs.robots.naoqi.ConnectionLostError`)."""

    def __init__(self, robot, fps: float = 15.0, stream_port: int | None = 8090, stream_host: str = "127.0.0.1",
                 resolution: int = K_QVGA, rgb_camera: str = "CameraTop", depth_camera: str = "CameraDepth"):
        self.robot = robot
        self.period = 1.0 / float(fps)
        self.rgb_camera, self.depth_camera = rgb_camera, depth_camera
        self.camera = NaoqiCamera(robot, resolution=resolution, fps=int(round(fps)))
        self.stream = None
        try:
            self.stream = MJPEGStream(stream_host, stream_port) if stream_port is not None else None
        except BaseException:
            self.camera.close()
            raise
        self.frames = 0
        self._latest: RGBDFrame | None = None
        self._error: BaseException | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="pepper-camera", daemon=True)
        self._thread.start()

    def grab(self) -> RGBDFrame:
        """Grab and register one frame now (what the thread does in a loop)."""
        top = self.camera.rgb()
        depth = self.camera.depth()
        head = self.robot.get_angles(["HeadYaw", "HeadPitch"])
        w, h = top.width, top.height
        cam_rgb = pepper_camera(self.rgb_camera, w, h, head[0], head[1], top.fov)
        cam_depth = pepper_camera(self.depth_camera, depth.width, depth.height, head[0], head[1], depth.fov)
        registered = register_depth(depth.data, cam_depth, cam_rgb)
        return RGBDFrame(top.data, registered, cam_rgb, top.timestamp, (float(head[0]), float(head[1])))

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                frame = self.grab()
            except BaseException as e:  # noqa: BLE001 - handed to the reader
                self._error = e
                return
            with self._lock:
                self._latest = frame
                self.frames += 1
            if self.stream is not None:
                self.stream.publish(frame.rgb)
            next_t = max(next_t + self.period, time.monotonic())
            self._stop.wait(max(0.0, next_t - time.monotonic()))

    def latest(self) -> RGBDFrame | None:
        if self._error is not None:
            raise self._error
        with self._lock:
            return self._latest

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3.0)
        if self.stream is not None:
            self.stream.close()
        self.camera.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

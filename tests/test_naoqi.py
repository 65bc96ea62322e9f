"""The NAOqi bridge over the real protocol: a fake Pepper served with libqi on 127.0.0.1.

The fake (:mod:`hri_envs.robots.fake_naoqi`) registers Python objects as ``ALMotion``,
``ALVideoDevice`` and ``ALBasicAwareness`` on a standalone ``qi.Session``; the bridge
connects to it over TCP like to a robot. Tests that need libqi skip when ``qi`` is not
installed (the ``robot`` extra); the sim-side tests of ``agents.demonstrate`` always run.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hri_envs.robots import pepper_model as pm
from hri_envs.robots.base import CONTROLLED_JOINTS
from hri_envs.robots.naoqi_camera import K_BGR, K_DEPTH, K_RGB, decode_image, encode_image
from predictors.cli import RunError, UsageError

ROOT = Path(__file__).resolve().parents[1]
from markers import HAVE_QI, needs_qi  # noqa: E402,F401

LOWER, UPPER, _ = pm.limits()


class FakeClock:
    """Virtual time: ``sleep`` advances ``now``; nothing waits on the wall clock."""

    def __init__(self, start: float = 1000.0):
        self.t = float(start)
        self.slept: list[float] = []

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.t += max(0.0, seconds)


@pytest.fixture
def fake():
    from hri_envs.robots.fake_naoqi import FakePepper

    server = FakePepper()
    yield server
    server.close()


def _bridge(url, **kwargs):
    from hri_envs.robots.naoqi import NaoqiPepper

    kwargs.setdefault("clock", FakeClock())
    kwargs.setdefault("connect_timeout", 3.0)
    return NaoqiPepper(url, **kwargs)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ----------------------------------------------------------------------------- light imports
def test_bridge_modules_import_without_qi():
    code = (
        "import sys, hri_envs, hri_envs.robots, hri_envs.robots.naoqi, hri_envs.robots.naoqi_camera, "
        "hri_envs.robots.fake_naoqi; print('qi' in sys.modules, 'pybullet' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False"]


#: PyBulletPepper.camera_intrinsics before the camera table moved to pepper_model:
#: camera -> {(width, height): (fx, fy, cx, cy)}.
OLD_INTRINSICS = {
    "CameraTop": {
        (320, 240): (299.0250324796905, 299.263744733179, 159.5, 119.5),
        (640, 480): (598.050064959381, 598.527489466358, 319.5, 239.5),
    },
    "CameraBottom": {
        (320, 240): (299.0250324796905, 299.263744733179, 159.5, 119.5),
        (640, 480): (598.050064959381, 598.527489466358, 319.5, 239.5),
    },
    "CameraDepth": {
        (320, 240): (288.6476408434278, 289.7056274847714, 159.5, 119.5),
        (640, 480): (577.2952816868556, 579.4112549695428, 319.5, 239.5),
    },
}


def test_real_robot_path_runs_without_pybullet():
    """With pybullet unimportable, the real-robot modules import, the camera models and the
    depth registration work, and the intrinsics are the ones the simulator had."""
    code = textwrap.dedent("""
        import json, sys
        sys.modules["pybullet"] = None  # every "import pybullet" now raises ImportError
        import numpy as np
        import hri_envs.robots.naoqi, hri_envs.robots.naoqi_camera, hri_envs.robots.fake_naoqi
        robots_import_perception = "hri_envs.perception" in sys.modules
        import agents.camera_stream
        from hri_envs.perception import register_rgbd
        from hri_envs.robots import pepper_model as pm
        from hri_envs.robots.naoqi_camera import decode_image, encode_image

        top = decode_image(encode_image(np.zeros((240, 320, 3), np.uint8), camera=0))
        depth = decode_image(encode_image(np.full((240, 320), 2.0, np.float32), camera=2))
        frame = register_rgbd(top, depth, (0.1, 0.17))
        print(json.dumps({
            "intrinsics": {c: {f"{w}x{h}": pm.camera_intrinsics(c, w, h) for w, h in ((320, 240), (640, 480))}
                           for c in pm.CAMERAS},
            "robots_import_perception": robots_import_perception,
            "registered": float(np.isfinite(frame.depth).mean()),
            "fx": frame.camera.fx,
        }))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    import json

    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert not got["robots_import_perception"]
    assert set(got["intrinsics"]) == set(OLD_INTRINSICS)
    for camera, sizes in OLD_INTRINSICS.items():
        for (w, h), old in sizes.items():
            assert got["intrinsics"][camera][f"{w}x{h}"] == pytest.approx(old, rel=1e-12), (camera, w, h)
    assert got["fx"] == pytest.approx(OLD_INTRINSICS["CameraTop"][(320, 240)][0])
    assert got["registered"] > 0.8  # a wall at 2 m fills most of the top camera's view


def test_robots_do_not_import_perception():
    """Layering: perception builds on robots (pepper_model), never the other way round,
    not even inside a function."""
    import ast

    offenders = []
    for path in sorted((ROOT / "hri_envs" / "robots").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                names = [("." * node.level) + (node.module or "")]
            elif isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            else:
                continue
            offenders += [
                f"{path.name}:{node.lineno}: {n}"
                for n in names
                if n.startswith(("..perception", "hri_envs.perception"))
            ]
    assert not offenders, offenders


def test_url_normalisation():
    from hri_envs.robots.naoqi import normalize_url

    assert normalize_url("192.168.1.10") == "tcp://192.168.1.10:9559"
    assert normalize_url("pepper.local:9503") == "tcp://pepper.local:9503"
    assert normalize_url("tcp://10.0.0.2:9559") == "tcp://10.0.0.2:9559"
    for bad in ("http://10.0.0.2", "tcp://", "a b", "tcp://h:99999"):
        with pytest.raises(ValueError):
            normalize_url(bad)


def test_link_errors_are_told_from_method_errors():
    """libqi's messages for a dropped link (seen from the fake robot: "Service removed" when the
    link drops under an in-flight call) mark the connection lost; a method's own error does not."""
    from hri_envs.robots.naoqi import _transport_error

    for text in ("Service removed", "Socket is not connected", "the session is disconnected"):
        assert _transport_error(RuntimeError(text)), text
    for text in ("ALMotion::setAngles: unknown joint name 'Knee'", "stiffness must be in [0, 1]"):
        assert not _transport_error(RuntimeError(text)), text


# ----------------------------------------------------------------------------- commands
@needs_qi
def test_start_commands_and_rest_in_order(fake):
    robot = _bridge(fake.url, speed_fraction=0.35)
    rng = np.random.default_rng(0)
    sent = []
    for k in range(8):
        targets = rng.uniform(LOWER - 0.5, UPPER + 0.5)  # some beyond the limits on purpose
        targets[k % 12] = np.nan if k == 5 else targets[k % 12]
        sent.append(robot.command(targets))
    q, v = robot.joint_state()
    robot.close()
    robot.close()  # idempotent

    methods = fake.methods()
    assert methods[:4] == [
        "ALMotion.wakeUp",
        "ALMotion.setStiffnesses",
        "ALMotion.robotIsWakeUp",
        "ALBasicAwareness.pauseAwareness",
    ]
    assert methods[-2:] == ["ALBasicAwareness.resumeAwareness", "ALMotion.rest"]
    stiff = fake.calls[1]
    assert stiff.args == (list(CONTROLLED_JOINTS), 1.0)
    # every command is preceded by the awake check
    body = methods[4:-3]
    assert body == ["ALMotion.robotIsWakeUp", "ALMotion.setAngles"] * 8

    commands = fake.commands()
    assert len(commands) == 8
    for call, ours in zip(commands, sent):
        names, angles, fraction = call.args
        assert names == list(CONTROLLED_JOINTS)
        assert fraction == pytest.approx(0.35)
        np.testing.assert_allclose(angles, ours, rtol=0, atol=1e-12)  # in order, as sent
        assert np.all(np.asarray(angles) >= LOWER - 1e-12) and np.all(np.asarray(angles) <= UPPER + 1e-12)
    # a NaN entry holds the previous target
    assert commands[5].args[1][5] == pytest.approx(commands[4].args[1][5])
    assert q.shape == v.shape == (12,)
    assert fake.calls[-3].method == "getAngles" and fake.calls[-3].args == (list(CONTROLLED_JOINTS), True)


@needs_qi
def test_speed_fraction_is_validated_and_configurable(fake):
    from hri_envs.robots.naoqi import NaoqiPepper

    for bad in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(ValueError):
            NaoqiPepper(fake.url, speed_fraction=bad)
    robot = _bridge(fake.url, speed_fraction=0.1)
    robot.command(pm.STAND_INIT)
    robot.speed_fraction = 0.6
    robot.command(pm.STAND_INIT)
    with pytest.raises(ValueError):
        robot.speed_fraction = 2.0
    robot.close()
    assert [c.args[2] for c in fake.commands()] == pytest.approx([0.1, 0.6])


@needs_qi
def test_pacing_on_the_injected_clock(fake):
    clock = FakeClock()
    robot = _bridge(fake.url, clock=clock)
    wall = time.monotonic()
    for _ in range(50):
        robot.command(pm.STAND_INIT)
    times = np.array([c.time for c in robot.commands]) - 1000.0
    np.testing.assert_allclose(times, np.arange(50) / 25.0, atol=1e-9)  # exactly on the 25 Hz grid
    assert sum(clock.slept) == pytest.approx(49 / 25.0)
    assert time.monotonic() - wall < 1.5  # virtual sleeps: 2 s of commands without waiting 2 s

    # A stalled loop (0.1 s of work between commands) gets no burst of catch-up commands.
    robot.commands.clear()
    for _ in range(5):
        clock.t += 0.1
        robot.command(pm.STAND_INIT)
    gaps = np.diff([c.time for c in robot.commands])
    assert np.all(gaps >= 1 / 25.0 - 1e-9)
    # Back to a fast loop: the grid resumes at 25 Hz.
    robot.commands.clear()
    for _ in range(5):
        robot.command(pm.STAND_INIT)
    np.testing.assert_allclose(np.diff([c.time for c in robot.commands]), 1 / 25.0, atol=1e-9)
    robot.close()


@needs_qi
def test_velocities_come_from_the_clock(fake):
    clock = FakeClock()
    robot = _bridge(fake.url, clock=clock, speed_fraction=1.0)
    q0, v0 = robot.joint_state()
    assert np.all(v0 == 0)
    target = q0.copy()
    target[2] -= 1.0
    robot.command(target)
    time.sleep(0.05)  # the fake robot moves in real time ...
    clock.t += 0.5  # ... and the bridge's clock says 0.5 s passed
    q1, v1 = robot.joint_state()
    np.testing.assert_allclose(v1, (q1 - q0) / 0.5, atol=1e-9)
    assert v1[2] < 0
    robot.close()


# ----------------------------------------------------------------------------- safety
@needs_qi
def test_refuses_a_robot_that_is_not_awake(fake):
    from hri_envs.robots.naoqi import RobotNotAwakeError

    with pytest.raises(RobotNotAwakeError, match="not awake"):
        _bridge(fake.url, wake_up=False)
    assert "ALMotion.setAngles" not in fake.methods()
    assert "ALMotion.wakeUp" not in fake.methods()

    # Awake at start, then it goes to rest by itself (chest button, fall manager ...).
    robot = _bridge(fake.url)
    robot.command(pm.STAND_INIT)
    fake.motion.rest()
    n = len(fake.commands())
    with pytest.raises(RobotNotAwakeError, match="no longer awake"):
        robot.command(pm.STAND_INIT)
    assert len(fake.commands()) == n
    robot.close()


@needs_qi
def test_unreachable_robot_gives_a_clear_error_quickly():
    from hri_envs.robots.naoqi import NaoqiPepper, RobotUnreachableError

    port = _free_port()  # nothing listens there
    start = time.monotonic()
    with pytest.raises(RobotUnreachableError, match=f"tcp://127.0.0.1:{port}"):
        NaoqiPepper(f"tcp://127.0.0.1:{port}", connect_timeout=2.0)
    assert time.monotonic() - start < 2.5

    # Something that accepts TCP but never speaks NAOqi: the timeout applies.
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        url = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        start = time.monotonic()
        with pytest.raises(RobotUnreachableError, match="within 0.5 s"):
            NaoqiPepper(url, connect_timeout=0.5)
        assert time.monotonic() - start < 3.0


@needs_qi
def test_a_method_error_is_not_a_lost_connection(fake):
    """The robot's method raising (here the fake's setAngles with mismatched lists) gives a
    NaoqiError naming the method and the robot's message; the link stays up and usable."""
    from hri_envs.robots.naoqi import LINK_GRACE, ConnectionLostError, NaoqiError

    robot = _bridge(fake.url)
    start = time.monotonic()
    with pytest.raises(NaoqiError, match="setAngles failed on the robot: .*1 names but 2 angles") as info:
        robot.call(robot._motion, "setAngles", ["HeadYaw"], [0.1, 0.2], 0.1)
    assert not isinstance(info.value, ConnectionLostError)
    assert LINK_GRACE * 0.9 <= time.monotonic() - start < LINK_GRACE + 3.0  # it waited for a drop to show
    assert robot.connected
    robot.command(pm.STAND_INIT)
    assert fake.methods()[-1] == "ALMotion.setAngles"
    robot.close()


@needs_qi
def test_dropped_connection_raises_and_sends_nothing_more(fake, caplog):
    from hri_envs.robots.fake_naoqi import FakePepper
    from hri_envs.robots.naoqi import ConnectionLostError

    robot = _bridge(fake.url)
    for _ in range(3):
        robot.command(pm.STAND_INIT)
    port = fake.port
    fake.drop()
    with pytest.raises(ConnectionLostError, match="lost the connection"):
        for _ in range(50):  # the drop is noticed at the latest on the next call
            robot.command(pm.STAND_INIT)
            time.sleep(0.02)
    # A robot coming back at the same address hears nothing from this bridge.
    with FakePepper(port=port, awake=True) as again:
        for _ in range(3):
            with pytest.raises(ConnectionLostError):
                robot.command(pm.STAND_INIT)
        with pytest.raises(ConnectionLostError):
            robot.joint_state()
        with caplog.at_level(logging.ERROR, logger="hri_envs.robots.naoqi"):
            robot.close()  # no exception; says the robot could not be rested
        assert again.calls == []
    assert "could not be put to rest" in caplog.text


@needs_qi
def test_sigint_in_a_loop_ends_in_rest(fake):
    from hri_envs.robots.naoqi import NaoqiPepper

    with pytest.raises(KeyboardInterrupt):
        with NaoqiPepper(fake.url, clock=FakeClock()) as robot:
            for k in range(100):
                robot.command(pm.STAND_INIT)
                if k == 3:
                    signal.raise_signal(signal.SIGINT)  # Ctrl-C, through the default handler
    methods = fake.methods()
    assert methods[-1] == "ALMotion.rest"
    assert len(fake.commands()) == 4
    assert not fake.awake


@needs_qi
def test_dry_run_logs_instead_of_sending(fake, caplog):
    with caplog.at_level(logging.INFO, logger="hri_envs.robots.naoqi"):
        robot = _bridge(fake.url, dry_run=True)
        out = robot.command(UPPER + 1.0)
        q, _ = robot.joint_state()
        robot.close()
    np.testing.assert_allclose(out, UPPER)
    assert [c.sent for c in robot.commands] == [False]
    assert "dry run: setAngles" in caplog.text
    # Read-only on the robot: no wake-up, no stiffness, no command, no rest.
    assert set(fake.methods()) <= {"ALMotion.robotIsWakeUp", "ALMotion.getAngles"}

    offline = _bridge(None, dry_run=True)  # nothing contacted at all
    offline.command(pm.STAND_INIT + 0.1)
    np.testing.assert_allclose(offline.joint_state()[0], offline.clamp(pm.STAND_INIT + 0.1))
    offline.close()


# ----------------------------------------------------------------------------- camera
def test_image_containers_decode():
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    img = decode_image(encode_image(rgb, timestamp=12.5))
    assert img.data.dtype == np.uint8 and img.data.shape == (240, 320, 3)
    np.testing.assert_array_equal(img.data, rgb)
    assert img.timestamp == pytest.approx(12.5)
    np.testing.assert_array_equal(decode_image(encode_image(rgb, colorspace=K_BGR)).data, rgb)

    mm = rng.integers(1, 8000, (240, 320)).astype(np.uint16)
    mm[0, :5] = 0
    depth = decode_image(encode_image(mm, colorspace=K_DEPTH)).data
    assert depth.dtype == np.float32 and depth.shape == (240, 320)
    assert np.all(np.isnan(depth[0, :5]))
    np.testing.assert_allclose(depth[1:], mm[1:] / 1000.0, rtol=1e-6)

    bad = encode_image(rgb)
    bad[6] = bad[6][:-1]
    with pytest.raises(ValueError, match="bytes"):
        decode_image(bad)
    with pytest.raises(TypeError, match="bytes-like"):
        decode_image(bad[:6] + ["b'\\x00'"])
    with pytest.raises(ValueError, match="colour space"):
        decode_image([2, 2, 3, 99, 0, 0, bytes(12)])
    with pytest.raises(ValueError, match="no image"):
        decode_image(None)
    assert K_RGB == 11 and K_DEPTH == 17


@needs_qi
def test_fake_camera_images_come_out_as_arrays(fake):
    from hri_envs.robots.naoqi_camera import DEPTH_CAMERA, TOP_CAMERA, NaoqiCamera

    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    mm = rng.integers(400, 6000, (240, 320)).astype(np.uint16)
    mm[10:20, 30:40] = 0
    fake.set_image(TOP_CAMERA, rgb)
    fake.set_image(DEPTH_CAMERA, mm)
    robot = _bridge(fake.url, dry_run=True)
    with NaoqiCamera(robot) as camera:
        top, depth = camera.rgb(), camera.depth()
        both = camera.read()
    robot.close()
    np.testing.assert_array_equal(top.data, rgb)
    np.testing.assert_array_equal(both[0], rgb)
    assert depth.data.dtype == np.float32 and depth.data.shape == (240, 320)
    assert np.isnan(depth.data[10:20, 30:40]).all()
    ok = mm > 0
    np.testing.assert_allclose(depth.data[ok], mm[ok] / 1000.0, rtol=1e-6)
    assert top.camera == TOP_CAMERA and depth.camera == DEPTH_CAMERA
    assert top.fov[0] == pytest.approx(math.radians(56.3), abs=1e-3)
    subs = [c for c in fake.calls if c.method == "subscribeCamera"]
    assert [(c.args[1], c.args[2], c.args[3]) for c in subs] == [(0, 1, 11), (2, 1, 17)]  # top RGB, depth, kQVGA
    assert [c.method for c in fake.calls].count("unsubscribe") == 2


@needs_qi
def test_camera_grabber_processes_in_its_thread_and_hands_errors_over(fake):
    from hri_envs.robots.naoqi_camera import CameraGrab, CameraGrabber

    fake.set_joint("HeadYaw", 0.2)
    fake.set_joint("HeadPitch", -0.1)
    robot = _bridge(fake.url, dry_run=True)
    threads = []

    def process(grab):
        threads.append(threading.current_thread().name)
        return ("processed", grab)

    try:
        with CameraGrabber(robot, fps=30, process=process) as grabber:
            deadline = time.monotonic() + 10
            while grabber.latest() is None and time.monotonic() < deadline:
                time.sleep(0.01)
            tag, grab = grabber.latest()
            assert tag == "processed" and isinstance(grab, CameraGrab) and grabber.frames >= 1
            assert grab.rgb.data.shape == (240, 320, 3) and grab.depth.data.shape == (240, 320)
            assert grab.head == pytest.approx((0.2, -0.1))
            assert set(threads) == {"pepper-camera"}
            assert isinstance(grabber.grab(), CameraGrab)

        def broken(grab):
            raise RuntimeError("no registration today")

        with CameraGrabber(robot, fps=30, rgb=False, process=broken) as grabber:
            deadline = time.monotonic() + 10
            with pytest.raises(RuntimeError, match="no registration today"):
                while time.monotonic() < deadline:
                    grabber.latest()
                    time.sleep(0.01)
    finally:
        robot.close()
    assert [c.method for c in fake.calls].count("unsubscribe") == 3


@needs_qi
def test_fake_camera_depth_runs_through_the_perception_pipeline(fake):
    """Keypoints of a person at 2 m + the robot's depth image (served over NAOqi, uint16 mm)
    -> the perception pipeline's lifting -> the person's 3D joints -> an exp-map frame."""
    from hri_envs.motion import in_place_joints, synthetic_clip
    from hri_envs.perception.camera import PinholeCamera
    from hri_envs.perception.conversion import ExpmapConverter
    from hri_envs.perception.keypoints import EVALUATED, Keypoints2D, h36m_to_body25
    from hri_envs.perception.lifting import lift
    from hri_envs.robots.naoqi_camera import DEPTH_CAMERA, NaoqiCamera

    camera = PinholeCamera.from_pepper()
    actor = in_place_joints(synthetic_clip("waving", 0, duration=1.0).angles)[10]
    joints = actor @ np.diag([-1.0, -1.0, 1.0]) + np.array([2.0, 0.0, 0.0])  # facing the robot at 2 m
    body = h36m_to_body25(joints)
    uv, z = camera.project(np.nan_to_num(body))
    # What a depth sensor sees: the wall at 4 m, and a small patch of the body's depth at each joint.
    mm = np.full((240, 320), 4000, dtype=np.uint16)
    for i in EVALUATED:
        c, r = np.rint(uv[i]).astype(int)
        mm[r - 3 : r + 4, c - 3 : c + 4] = np.uint16(round(z[i] * 1000))
    fake.set_image(DEPTH_CAMERA, mm)
    robot = _bridge(fake.url, dry_run=True)
    with NaoqiCamera(robot, rgb=False) as cam:
        depth = cam.depth().data
    robot.close()
    conf = np.zeros(25)
    conf[list(EVALUATED)] = 0.9
    kp = Keypoints2D(np.where(conf[:, None] > 0, uv, 0.0), conf)
    lifted = lift(kp, depth, camera, surface_offset=0.0)
    err = np.linalg.norm(lifted.points[list(EVALUATED)] - body[list(EVALUATED)], axis=1)
    assert np.all(err < 0.003), err  # 1 mm depth quantisation on the wire
    converted = ExpmapConverter()(lifted)
    assert converted.frame.shape == (99,) and np.all(np.isfinite(converted.frame))
    # the keypoints the depth gave determine the pelvis and the limbs' rotations
    assert converted.solved[0] and converted.solved.sum() >= 12, converted.solved
    # ... with the pelvis where the person stands (BODY_25 MidHip), within 3 mm
    np.testing.assert_allclose(converted.root_position, body[8], atol=0.003)


perception_pipeline = importlib.util.find_spec("hri_envs.perception.pipeline") is not None
needs_perception = pytest.mark.skipif(
    not perception_pipeline, reason="the perception pipeline (hri_envs.perception) is not there yet"
)


def _person_scene(head=(0.0, 0.17)):
    """A rendered person at 2 m: (top RGB, depth-camera depth (m), truth BODY_25 (25, 3), the
    top camera, the depth camera), both cameras at ``head`` with the fake's fields of view."""
    from hri_envs.motion import in_place_joints, synthetic_clip
    from hri_envs.perception import h36m_to_body25, pepper_camera, render_rgbd
    from hri_envs.sim.scene import Scene

    scene = Scene()
    try:
        actor = in_place_joints(synthetic_clip("waving", 0, duration=1.0).angles)[12]
        scene.set_person(actor)
        scene.robot.reset_pose(np.r_[head, np.zeros(10)])
        top = pepper_camera("CameraTop", 320, 240, *head, fov=(0.9826, 0.7627))
        depth_cam = pepper_camera("CameraDepth", 320, 240, *head, fov=(1.0123, 0.7854))
        rgb, _ = render_rgbd(scene.client, top)
        _, depth = render_rgbd(scene.client, depth_cam)
        body = h36m_to_body25(scene.to_world(actor))
    finally:
        scene.close()
    return rgb, depth, body, top, depth_cam


def _openpose_json(path: Path, camera, body) -> None:
    """What a perfect OpenPose writes for ``body`` seen by ``camera``."""
    import json

    from hri_envs.perception import EVALUATED

    uv, _ = camera.project(np.nan_to_num(body))
    conf = np.zeros(25)
    conf[list(EVALUATED)] = 0.9
    flat = np.concatenate([np.where(conf[:, None] > 0, uv, 0.0), conf[:, None]], axis=1).reshape(-1)
    path.write_text(json.dumps({"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": flat.tolist()}]}))


@needs_qi
@needs_perception
def test_camera_source_through_the_pipeline(fake, tmp_path):
    """Rendered RGB-D served by the fake's ALVideoDevice + OpenPose JSON in a directory ->
    CameraFeed (MJPEG stream, registered depth) -> PerceptionPipeline -> an exp-map frame."""
    import io
    import urllib.request

    from PIL import Image

    from agents.demonstrate import CameraPerson
    from hri_envs.perception import ACTOR_SURFACE_TO_CENTRE_M, EVALUATED

    rgb, depth, body, top, _ = _person_scene()
    fake.set_joint("HeadPitch", 0.17)
    fake.set_joint("HeadYaw", 0.0)
    fake.set_image(0, rgb)
    fake.set_image(2, np.round(depth * 1000).clip(0, 65535).astype(np.uint16))
    robot = _bridge(fake.url, dry_run=True)
    (tmp_path / "000000000007_keypoints.json").write_text('{"people": []}')  # an earlier run's file: skipped
    person = CameraPerson(tmp_path, robot, stream_port=0, surface_offset=ACTOR_SURFACE_TO_CENTRE_M)
    try:
        _openpose_json(tmp_path / "000000000008_keypoints.json", top, body)
        frame, deadline = None, time.monotonic() + 10
        while frame is None and time.monotonic() < deadline:
            frame = person.read()
            time.sleep(0.02)
        assert frame is not None and frame.shape == (99,) and np.all(np.isfinite(frame))
        lifted = person.last_result.keypoints3d.points[list(EVALUATED)]
        err = np.linalg.norm(lifted - body[list(EVALUATED)], axis=1)
        assert np.all(err < 0.03), err
        assert person.read() is None  # no new keypoints: nothing new perceived
        jpeg = urllib.request.urlopen(person.stream_url.replace("top.mjpg", "top.jpg"), timeout=5).read()
        served = np.asarray(Image.open(io.BytesIO(jpeg)).convert("RGB"), dtype=np.int64)
        assert served.shape == rgb.shape and np.abs(served - rgb).mean() < 5  # JPEG, lossy
        with urllib.request.urlopen(person.stream_url, timeout=5) as stream:
            assert stream.headers["Content-Type"].startswith("multipart/x-mixed-replace")
            assert stream.read(7) == b"--frame"
    finally:
        person.close()
        robot.close()


@needs_qi
@needs_perception
@pytest.mark.slow
def test_demonstrate_camera_source_against_the_fake(fake, tmp_path):
    """``--source camera`` end to end: OpenPose files keep coming, the robot mimics with its
    head held at the perception pose, then rests."""
    import threading

    from agents import demonstrate
    from hri_envs.perception import PERCEPTION_HEAD

    rgb, depth, body, top, _ = _person_scene()
    fake.set_image(0, rgb)
    fake.set_image(2, np.round(depth * 1000).clip(0, 65535).astype(np.uint16))
    stop = threading.Event()

    def openpose():
        k = 0
        while not stop.is_set():
            _openpose_json(tmp_path / f"{k:012d}_keypoints.json", top, body)
            k += 1
            stop.wait(0.06)

    writer = threading.Thread(target=openpose, daemon=True)
    writer.start()
    restore = _restore_sigterm()
    try:
        result = demonstrate.main(
            [
                "--robot",
                fake.url,
                "--agent",
                "forecast_retarget",
                "--predictor",
                "constant_velocity",
                "--source",
                "camera",
                "--keypoints-dir",
                str(tmp_path),
                "--stream-port",
                "0",
                "--duration",
                "0.6",
                "--blind-after",
                "0.3",
                "--countdown",
                "0",
                "--settle",
                "0",
            ]
        )
    finally:
        stop.set()
        writer.join()
        restore()
    commands = fake.commands()
    assert len(commands) == 15 and result["steps"] == 15
    heads = np.array([c.args[1][:2] for c in commands])
    np.testing.assert_allclose(heads, np.broadcast_to(PERCEPTION_HEAD, heads.shape), atol=1e-9)
    arms = np.array([c.args[1][2:] for c in commands])
    assert np.all(np.isfinite(arms))
    assert fake.methods()[-1] == "ALMotion.rest"


# ----------------------------------------------------------------------------- demonstrate
def _restore_sigterm():
    previous = signal.getsignal(signal.SIGTERM)
    return lambda: signal.signal(signal.SIGTERM, previous)


@needs_qi
@pytest.mark.slow
def test_demonstrate_against_the_fake_robot(fake, capsys):
    from agents import demonstrate

    restore = _restore_sigterm()
    try:
        result = demonstrate.main(
            [
                "--robot",
                fake.url,
                "--agent",
                "forecast_retarget",
                "--predictor",
                "constant_velocity",
                "--duration",
                "1.0",
                "--blind-after",
                "0.6",
                "--countdown",
                "0",
                "--settle",
                "0.2",
                "--speed-fraction",
                "0.3",
            ]
        )
    finally:
        restore()
    methods = fake.methods()
    assert methods[0] == "ALMotion.wakeUp" and methods[-1] == "ALMotion.rest"
    commands = fake.commands()
    assert len(commands) == 5 + 25  # settle + 1 s at 25 Hz
    assert all(c.args[0] == list(CONTROLLED_JOINTS) and c.args[2] == pytest.approx(0.3) for c in commands)
    assert result["steps"] == 25 and result["observed_steps"] == 15
    assert 0.0 <= result["observed_reward"] <= 1.0 and 0.0 <= result["blind_reward"] <= 1.0
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("steps=25 observed_reward=")
    span = commands[-1].time - commands[0].time
    assert span > 0.5 * 29 / 25.0  # paced (loosely: this is not a rate test)


@needs_qi
@pytest.mark.slow
def test_demonstrate_sigint_ends_in_rest(fake):
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    cmd = [
        sys.executable,
        "-m",
        "agents.demonstrate",
        "--robot",
        fake.url,
        "--agent",
        "forecast_retarget",
        "--predictor",
        "constant_velocity",
        "--duration",
        "60",
        "--countdown",
        "0",
        "--settle",
        "0",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 40
        while len(fake.commands()) < 10:
            assert proc.poll() is None, proc.stdout.read()
            assert time.monotonic() < deadline, "the demonstration never started commanding"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, out
    methods = fake.methods()
    assert methods[-1] == "ALMotion.rest", methods[-5:]
    assert "interrupted" in out
    assert not fake.awake


@needs_qi
def test_demonstrate_stops_on_a_dropped_connection(fake):
    import threading

    from agents import demonstrate

    at_drop = []

    def drop_after(n):
        deadline = time.monotonic() + 30
        while len(fake.commands()) < n and time.monotonic() < deadline:
            time.sleep(0.01)
        fake.drop()
        at_drop.append(len(fake.commands()))

    dropper = threading.Thread(target=drop_after, args=(8,), daemon=True)
    dropper.start()
    restore = _restore_sigterm()
    try:
        with pytest.raises(RunError, match="lost the connection"):
            demonstrate.main(
                [
                    "--robot",
                    fake.url,
                    "--agent",
                    "forecast_retarget",
                    "--predictor",
                    "constant_velocity",
                    "--duration",
                    "20",
                    "--countdown",
                    "0",
                    "--settle",
                    "0",
                ]
            )
    finally:
        restore()
        dropper.join()
    assert len(fake.commands()) == at_drop[0] >= 8


@needs_qi
def test_interrupted_wake_up_goes_back_to_rest(fake, monkeypatch):
    from hri_envs.robots.naoqi import NaoqiPepper

    def interrupted(self, *args, **kwargs):
        raise KeyboardInterrupt  # Ctrl-C right after wakeUp, before the bridge is built

    monkeypatch.setattr(NaoqiPepper, "_pause_awareness", interrupted)
    with pytest.raises(KeyboardInterrupt):
        NaoqiPepper(fake.url, clock=FakeClock())
    assert fake.methods()[0] == "ALMotion.wakeUp" and fake.methods()[-1] == "ALMotion.rest"
    assert "ALMotion.setAngles" not in fake.methods()


@needs_qi
def test_demonstrate_refuses_random_agent_on_a_robot(fake):
    from agents import demonstrate

    with pytest.raises(UsageError, match="random"):
        demonstrate.main(["--robot", fake.url, "--agent", "random", "--countdown", "0"])
    assert fake.calls == []


def test_demonstration_runs_the_envs_episode_core():
    """The demonstration loop holds the envs' ForecastBelief (no loop of its own): on the sim it
    scores the observed and the blind phase, and the blind belief is the forecaster's rollout."""
    from agents.demonstrate import ClipPerson, Demonstration, SimRobot, build_settings
    from agents.scripted import RetargetAgent
    from hri_envs.envs.episode import ForecastBelief
    from hri_envs.motion import synthetic_clip

    steps, blind = 30, 0.4
    settings = build_settings("constant_velocity", blind, steps)
    clip = synthetic_clip("pointing", 2, duration=settings.clip_frames / 25)
    robot = SimRobot(ghost=False)
    try:
        demo = Demonstration(
            settings, settings.make_forecaster(), RetargetAgent(settings), robot, ClipPerson(clip), steps, settle_s=0
        )
        result = demo.run()
    finally:
        robot.close()
    assert isinstance(demo.belief, ForecastBelief)
    assert result["steps"] == steps and result["observed_steps"] == 10
    assert 0.5 < result["observed_reward"] <= 1.0 and 0.0 < result["blind_reward"] <= 1.0
    # once blind, the believed frames are not the clip's any more
    assert not np.allclose(demo.belief.believed[0, -1], clip.angles[int(demo.belief.t[0])], atol=1e-3)


@needs_qi
def test_fake_naoqi_on_a_busy_port_is_one_line():
    from hri_envs.robots.fake_naoqi import FakePepper

    with FakePepper() as fake:
        proc = subprocess.run(
            [sys.executable, "-m", "hri_envs.robots.fake_naoqi", "--port", str(fake.port)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert f"cannot listen on tcp://127.0.0.1:{fake.port}" in proc.stderr

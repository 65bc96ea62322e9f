"""A real Pepper behind the envs' :class:`~hri_envs.robots.base.Robot` interface, over NAOqi.

:class:`NaoqiPepper` talks to the robot's ALMotion service through libqi (the PyPI package
``qi``, the optional extra ``robot``; imported only when a bridge is made, so ``import
hri_envs`` never needs it). A scripted agent or an SB3 policy that drives the PyBullet Pepper
drives this one unchanged: the same 12 joints (:data:`CONTROLLED_JOINTS`), the same limits
(from the shipped URDF, :func:`hri_envs.robots.pepper_model.limits`), ``command(targets)`` and
``joint_state()``::

    with NaoqiPepper("tcp://192.168.1.10:9559", speed_fraction=0.2) as robot:
        for targets in plan:               # radians, CONTROLLED_JOINTS order
            robot.command(targets)          # paced at 25 Hz, clamped, ALMotion.setAngles
        positions, velocities = robot.joint_state()
    # leaving the block (also on Ctrl-C or an error) puts the robot to rest

What happens, in order:

* Connect to ``tcp://HOST:9559`` within ``connect_timeout`` seconds, or raise
  :class:`RobotUnreachableError` saying what to check.
* Start: ``ALMotion.wakeUp()``, then ``setStiffnesses(<the 12 joints>, 1.0)``; then
  ``robotIsWakeUp()`` must be true or :class:`RobotNotAwakeError` is raised. With
  ``wake_up=False`` the robot is not woken (someone else did it), but it is still checked.
  If the robot has ALBasicAwareness, it is paused (its head tracking would fight the head
  commands) and resumed on close (``pause_awareness``).
* Command: every target vector is clamped to the joint limits (non-finite entries hold
  the previous target), then sent as ``ALMotion.setAngles(names, angles,
  fractionMaxSpeed)`` with the configured ``speed_fraction`` (the robot's own velocity cap:
  each joint moves at most that fraction of its maximum speed). Before each command the
  bridge asks ``robotIsWakeUp()`` and refuses to move a robot that is not awake (it may have
  gone to rest by itself: a double press on the chest button, a fall, a hot motor).
  ``command`` is paced: it sleeps (on the injected clock) until the next tick of
  ``rate_hz`` (25 Hz, the envs' step), so a loop that is faster than 25 Hz is slowed down to
  it and a slow one is never answered with a burst of catch-up commands.
* State: ``ALMotion.getAngles(names, True)`` (sensor values); the velocities are the
  finite difference of successive reads on the clock (NAOqi gives no joint velocities).
* Close (``close()``, leaving a ``with`` block, Ctrl-C there, or interpreter exit):
  ``ALMotion.rest()`` (unless ``rest_on_close=False``), then the session is closed. A
  Ctrl-C that arrives while closing is held back until the rest command has gone out.
* A dropped connection (the session's ``disconnected`` signal, a transport error, a call
  failing while the session goes down within ``LINK_GRACE`` s, or no answer within
  ``call_timeout``) raises :class:`ConnectionLostError`; a method's own error on a link that
  stays up raises :class:`NaoqiError`. From then on the
  bridge sends nothing more (every later call raises the same error at once, it never
  reconnects by itself).
* Dry run (``dry_run=True``): commands are clamped, paced and logged
  (logger ``hri_envs.robots.naoqi``, and :attr:`NaoqiPepper.commands`) but not sent; the
  robot is neither woken nor put to rest. With a URL the joint state is read from the robot
  (nothing moves); with ``url=None`` nothing is contacted and the state is the last command.

Time comes from an injectable clock (any object with ``now() -> seconds`` and
``sleep(seconds)``; :class:`MonotonicClock` by default), so pacing and velocities can be
tested without the wall clock.

This module is long (over 400 lines) because the list above is one state machine, kept in
one class next to the connection helpers it needs, so that every path that can move or stop
the robot is read in one place.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import math
import os
import re
import signal
import threading
import time
import weakref
from collections import deque
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from . import pepper_model as pm
from .base import CONTROLLED_JOINTS, Motors, Robot

log = logging.getLogger(__name__)

DEFAULT_PORT = 9559
#: The envs' control rate (one env step = 40 ms).
CONTROL_HZ = 25.0
#: Default fraction of each joint's maximum speed given to ALMotion.setAngles.
DEFAULT_SPEED_FRACTION = 0.2
#: Seconds allowed for wakeUp / rest (they block on the robot until the posture is reached).
POSTURE_TIMEOUT = 30.0
#: Seconds a failed call waits for the session to report a drop before calling it the method's
#: own error (a drop can fail the call in flight a moment before the session notices).
LINK_GRACE = 0.5

INSTALL_HINT = (
    "the NAOqi bridge needs libqi's Python bindings: pip install 'hri-envs[robot]' (or pip install qi==3.1.5)"
)


class NaoqiError(RuntimeError):
    """Something went wrong talking to the robot."""


class RobotUnreachableError(NaoqiError):
    """No NAOqi answered at the URL within the connect timeout."""


class ConnectionLostError(NaoqiError):
    """The connection dropped (or the robot stopped answering); nothing more is sent."""


class RobotNotAwakeError(NaoqiError):
    """ALMotion.robotIsWakeUp() is false: the bridge does not move a resting robot."""


class Clock(Protocol):
    def now(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...


class MonotonicClock:
    """The default clock: ``time.monotonic`` and ``time.sleep``."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


@dataclass(frozen=True)
class Command:
    """One command as the bridge issued it (sent, or only logged in a dry run)."""

    time: float  # clock time it was issued
    names: tuple[str, ...]
    angles: tuple[float, ...]  # clamped, radians
    speed_fraction: float
    sent: bool  # False in a dry run


_QI_QUIET = False


def import_qi():
    """Import libqi's Python module, or raise ImportError saying how to install it.

    libqi's own log goes to stderr; it is turned down to warnings (and its "No Application
    was created" notice dropped) unless ``HRI_QI_VERBOSE=1``."""
    global _QI_QUIET
    try:
        import qi  # noqa: PLC0415
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(INSTALL_HINT) from e
    if not _QI_QUIET and os.environ.get("HRI_QI_VERBOSE", "") in ("", "0"):
        with contextlib.suppress(Exception):
            qi.logging.setLevel(qi.logging.WARNING)
            qi.logging.setFilters("-qi.path.sdklayout")
        _QI_QUIET = True
    return qi


_URL = re.compile(r"^(?:(?P<scheme>[a-z]+)://)?(?P<host>\[[^\]]+\]|[^:/\s]+)(?::(?P<port>\d+))?/?$")


def normalize_url(url: str) -> str:
    """``HOST``, ``HOST:PORT`` or ``tcp://HOST[:PORT]`` -> ``tcp://HOST:PORT`` (port 9559 by default)."""
    m = _URL.match(str(url).strip())
    if not m or (m.group("scheme") not in (None, "tcp", "tcps")):
        raise ValueError(f"not a NAOqi URL: {url!r} (expected tcp://HOST:9559)")
    port = int(m.group("port") or DEFAULT_PORT)
    if not 0 < port < 65536:
        raise ValueError(f"bad port in {url!r}")
    return f"{m.group('scheme') or 'tcp'}://{m.group('host')}:{port}"


def check_speed_fraction(value: float) -> float:
    f = float(value)
    if not (math.isfinite(f) and 0.0 < f <= 1.0):
        raise ValueError(f"speed_fraction must be in (0, 1], got {value!r}")
    return f


@contextlib.contextmanager
def _sigint_deferred():
    """Hold a Ctrl-C back while the block runs (main thread only); re-raise it afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending = []
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))
    except ValueError:  # not the main interpreter thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if pending:
            raise KeyboardInterrupt


def _transport_error(error: BaseException) -> bool:
    """Whether a libqi error is about the link rather than the called method. ("Service
    removed": the service went away under an in-flight call, which is how a dropped link
    can reach a call before the session's ``disconnected`` signal does.)"""
    text = str(error).lower()
    return any(k in text for k in ("not connected", "disconnected", "connection", "socket", "service removed"))


def connect_session(url: str, timeout: float = 5.0):
    """A ``qi.Session`` connected to ``url`` within ``timeout`` s, or :class:`RobotUnreachableError`."""
    qi = import_qi()
    url = normalize_url(url)
    session = qi.Session()
    future = session.connect(url, _async=True)
    try:
        future.value(max(1, int(round(timeout * 1000))))
    except RuntimeError as e:
        with contextlib.suppress(Exception):
            future.cancel()
        with contextlib.suppress(Exception):
            session.close()
        reason = "no answer" if "timeout" in str(e).lower() else str(e)
        raise RobotUnreachableError(
            f"cannot reach NAOqi at {url} within {timeout:g} s ({reason}). Is the robot on and on this "
            f"network (press its chest button once: it says its IP address), and is {url} that address "
            f"and port (NAOqi listens on {DEFAULT_PORT})?"
        ) from None
    if not session.isConnected():  # pragma: no cover - defensive
        raise RobotUnreachableError(f"cannot reach NAOqi at {url}: the session did not connect")
    return session


class NaoqiPepper(Robot):
    """A real Pepper (or anything that serves ALMotion) as a :class:`Robot`.

    Args:
        url: ``tcp://HOST:9559`` (``HOST`` or ``HOST:PORT`` also accepted); ``None`` only with
            ``dry_run=True`` (nothing is contacted).
        speed_fraction: ``fractionMaxSpeed`` of every ``setAngles``, in (0, 1]; 0.2 by default.
            Can be changed later through the attribute (validated).
        rate_hz: command pacing (25 Hz, the envs' step); ``None`` sends as soon as asked.
        connect_timeout: seconds to wait for the connection.
        call_timeout: seconds to wait for the answer of each call before the connection is
            declared lost (wakeUp and rest get :data:`POSTURE_TIMEOUT`).
        dry_run: log commands instead of sending them; never wake up, stiffen or rest the robot.
        wake_up: wake the robot up (and stiffen the 12 joints) on start.
        rest_on_close: ``ALMotion.rest()`` on close.
        pause_awareness: pause ALBasicAwareness (if the robot has it) while the bridge runs.
        check_awake: ask ``robotIsWakeUp()`` before each command (refuse to move a resting robot).
        clock: ``now()`` / ``sleep(s)``; :class:`MonotonicClock` by default.
        session: an already connected ``qi.Session`` to use instead of connecting to ``url``
            (it is closed with the bridge).
        history: how many of the latest commands :attr:`commands` keeps.
    """

    joint_names = CONTROLLED_JOINTS

    def __init__(
        self,
        url: str | None = "tcp://127.0.0.1:9559",
        *,
        speed_fraction: float = DEFAULT_SPEED_FRACTION,
        rate_hz: float | None = CONTROL_HZ,
        connect_timeout: float = 5.0,
        call_timeout: float = 2.0,
        dry_run: bool = False,
        wake_up: bool = True,
        rest_on_close: bool = True,
        pause_awareness: bool = True,
        check_awake: bool = True,
        clock: Clock | None = None,
        session: Any = None,
        history: int = 10000,
    ):
        lo, hi, vmax = pm.limits()
        self.lower, self.upper, self.velocity_limits = lo, hi, vmax
        self.speed_fraction = speed_fraction  # validated by the property
        if rate_hz is not None and not (float(rate_hz) > 0):
            raise ValueError(f"rate_hz must be positive or None, got {rate_hz!r}")
        self.period = None if rate_hz is None else 1.0 / float(rate_hz)
        self.call_timeout = float(call_timeout)
        self.dry_run = bool(dry_run)
        self.rest_on_close = bool(rest_on_close)
        self.check_awake = bool(check_awake)
        self.clock: Clock = clock if clock is not None else MonotonicClock()
        self.url = normalize_url(url) if url is not None else None
        #: The last ``history`` commands issued (sent, or logged in a dry run), oldest first.
        self.commands: deque[Command] = deque(maxlen=int(history))
        self._names = list(self.joint_names)
        self._next_tick: float | None = None
        self._last_target: np.ndarray | None = None
        self._last_state: tuple[float, np.ndarray] | None = None
        self._velocity = np.zeros(self.num_joints)
        self._lost: str | None = None
        self._closed = False
        self._awareness_paused = False
        #: Whether the base was last sent a non-zero velocity (stopped again on close).
        self._base_moving = False
        #: The last ``history`` base commands (time, (x, y, theta) fractions, sent), oldest first.
        self.base_commands: deque[tuple[float, tuple[float, float, float], bool]] = deque(maxlen=int(history))
        self._session = None
        self._motion = None
        self._disconnect_link = None
        self._woke = False
        if self.url is None:
            if not self.dry_run:
                raise ValueError("url=None is only allowed with dry_run=True")
        else:
            self._session = session if session is not None else connect_session(self.url, connect_timeout)
            try:
                self._disconnect_link = self._session.disconnected.connect(self._on_disconnected)
                self._motion = self._service("ALMotion")
                self._start(wake_up=bool(wake_up), pause_awareness=bool(pause_awareness))
            except BaseException:
                # e.g. Ctrl-C while it stands up: a robot this bridge woke up goes back to rest
                if self._woke and self._lost is None:
                    with _sigint_deferred(), contextlib.suppress(Exception):
                        self._motion_call("rest", timeout=POSTURE_TIMEOUT)
                self._shutdown_session()
                raise
        # Rest at interpreter exit too (e.g. an uncaught Ctrl-C outside a ``with`` block).
        ref = weakref.ref(self)

        def close_at_exit() -> None:
            robot = ref()
            if robot is not None:
                robot.close()

        self._atexit = close_at_exit
        atexit.register(self._atexit)

    # ----------------------------------------------------------------- properties
    @property
    def speed_fraction(self) -> float:
        return self._speed_fraction

    @speed_fraction.setter
    def speed_fraction(self, value: float) -> None:
        self._speed_fraction = check_speed_fraction(value)

    @property
    def session(self):
        """The ``qi.Session`` (``None`` in an offline dry run); :mod:`.naoqi_camera` shares it."""
        return self._session

    @property
    def connected(self) -> bool:
        return self._session is not None and self._lost is None and not self._closed

    @property
    def closed(self) -> bool:
        return self._closed

    # ----------------------------------------------------------------- calls
    def _on_disconnected(self, reason=None) -> None:  # runs on a libqi thread
        if self._lost is None and not self._closed:
            self._lost = f"the session reported a disconnection ({reason or 'no reason given'})"

    def _lost_error(self) -> ConnectionLostError:
        return ConnectionLostError(
            f"lost the connection to Pepper at {self.url}: {self._lost}; "
            "no further command is sent (make a new NaoqiPepper to reconnect)"
        )

    def _service(self, name: str):
        session = self._session
        assert session is not None  # only called with a connected session
        try:
            return session.service(name)
        except RuntimeError as e:
            if not session.isConnected():
                self._lost = f"disconnected while looking up {name} ({e})"
                raise self._lost_error() from None
            raise NaoqiError(f"{self.url} has no {name} service ({e}): is it a NAOqi robot?") from None

    def call(self, service, method: str, *args, timeout: float | None = None):
        """Call ``service.method(*args)`` and wait at most ``timeout`` s (``call_timeout``).

        A transport error or a timeout marks the connection lost and raises
        :class:`ConnectionLostError`; an error raised by the robot's method raises
        :class:`NaoqiError`. Nothing is called once the connection is lost or closed."""
        if self._lost is not None:
            raise self._lost_error()
        if self._session is None or self._closed:
            raise NaoqiError("the bridge is closed" if self._closed else "no robot connected (offline dry run)")
        timeout = self.call_timeout if timeout is None else float(timeout)
        name = f"{method}"
        try:
            future = getattr(service, method)(*args, _async=True)
        except RuntimeError as e:
            self._lost = self._lost or f"{name} could not be sent ({e})"
            raise self._lost_error() from None
        try:
            return future.value(max(1, int(round(timeout * 1000))))
        except RuntimeError as e:
            if not future.isFinished():
                with contextlib.suppress(Exception):
                    future.cancel()
                self._lost = self._lost or f"no answer to {name} within {timeout:g} s"
                raise self._lost_error() from None
            if _transport_error(e) or self._link_went_down():
                # (a service whose socket is gone while the session still stands, e.g. NAOqi
                # restarting on the robot, is as lost as the session itself)
                self._lost = self._lost or f"disconnected during {name} ({e})"
                raise self._lost_error() from None
            raise NaoqiError(f"{name} failed on the robot: {e}") from None

    def _link_went_down(self, grace: float = LINK_GRACE) -> bool:
        """After a failed call: whether the link is down, or goes down within ``grace`` s. A drop
        can fail an in-flight call (with messages like "The call request could not be handled.")
        a moment before the session notices; a method's own error leaves the session up."""
        session = self._session
        assert session is not None  # only called after a call went out on it
        deadline = time.monotonic() + grace
        while True:
            if self._lost is not None or not session.isConnected():
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)

    def _motion_call(self, method: str, *args, timeout: float | None = None):
        return self.call(self._motion, method, *args, timeout=timeout)

    # ----------------------------------------------------------------- start / stop
    def _start(self, wake_up: bool, pause_awareness: bool) -> None:
        if self.dry_run:
            awake = self.is_awake()
            log.info("dry run on %s: the robot is %s; nothing will be sent", self.url, "awake" if awake else "at rest")
            return
        if wake_up:
            log.info("waking up Pepper at %s", self.url)
            self._woke = True
            self._motion_call("wakeUp", timeout=POSTURE_TIMEOUT)
            self._motion_call("setStiffnesses", list(self._names), 1.0)
        if not self.is_awake():
            raise RobotNotAwakeError(
                f"Pepper at {self.url} is not awake (ALMotion.robotIsWakeUp() is false"
                + ("" if wake_up else ", and wake_up=False")
                + "): refusing to move it"
            )
        if pause_awareness:
            self._pause_awareness()

    def _pause_awareness(self) -> None:
        session = self._session
        assert session is not None  # only called while starting on a connected session
        try:
            awareness = session.service("ALBasicAwareness")
        except RuntimeError:
            return  # not on this robot (or a fake): nothing to pause
        try:
            self.call(awareness, "pauseAwareness")
            self._awareness_paused = True
            log.info("paused ALBasicAwareness (resumed on close)")
        except NaoqiError as e:
            if isinstance(e, ConnectionLostError):
                raise
            log.warning("could not pause ALBasicAwareness: %s", e)

    def is_awake(self) -> bool:
        """``ALMotion.robotIsWakeUp()`` (an offline dry run is never awake)."""
        if self._motion is None:
            return False
        return bool(self._motion_call("robotIsWakeUp"))

    def rest(self) -> None:
        """``ALMotion.rest()`` now (not in a dry run); the bridge refuses to move afterwards
        until the robot is woken up again (:meth:`wake_up`)."""
        if self.dry_run or self._motion is None:
            log.info("dry run: rest() not sent")
            return
        self._motion_call("rest", timeout=POSTURE_TIMEOUT)

    def wake_up(self) -> None:
        """``ALMotion.wakeUp()`` and stiffen the 12 joints (not in a dry run)."""
        if self.dry_run or self._motion is None:
            log.info("dry run: wakeUp() not sent")
            return
        self._motion_call("wakeUp", timeout=POSTURE_TIMEOUT)
        self._motion_call("setStiffnesses", list(self._names), 1.0)

    def close(self) -> None:
        """Rest the robot (unless dry run / ``rest_on_close=False`` / the link is gone) and
        close the session. Idempotent; a Ctrl-C during it is re-raised once it is done."""
        if self._closed:
            return
        with _sigint_deferred():
            try:
                if self._session is not None and self._lost is None:
                    if self._base_moving and not self.dry_run:
                        try:
                            self._motion_call("stopMove")
                        except NaoqiError as e:
                            log.error("could not stop Pepper's base: %s", e)
                    if self._awareness_paused:
                        with contextlib.suppress(NaoqiError, RuntimeError):
                            self.call(self._session.service("ALBasicAwareness"), "resumeAwareness")
                    if self.rest_on_close and not self.dry_run:
                        try:
                            log.info("putting Pepper at %s to rest", self.url)
                            self._motion_call("rest", timeout=POSTURE_TIMEOUT)
                        except NaoqiError as e:
                            log.error("could not put Pepper to rest: %s", e)
                elif self._lost is not None and not self.dry_run:
                    log.error(
                        "the connection to %s is lost: the robot could not be put to rest from here (it "
                        "keeps its last posture: rest it from its own controls, or use the emergency stop "
                        "behind its neck)",
                        self.url,
                    )
            finally:
                self._closed = True
                self._shutdown_session()
                with contextlib.suppress(Exception):
                    atexit.unregister(self._atexit)

    def _shutdown_session(self) -> None:
        if self._session is not None:
            # Drop libqi's hold on Python objects (the signal callback, the service proxy)
            # before closing, so that no libqi thread touches them at interpreter exit.
            if self._disconnect_link is not None:
                with contextlib.suppress(Exception):
                    self._session.disconnected.disconnect(self._disconnect_link)
                self._disconnect_link = None
            self._motion = None
            with contextlib.suppress(Exception):
                self._session.close()

    # ----------------------------------------------------------------- control
    def command(self, targets: np.ndarray) -> np.ndarray:
        """Clamp ``targets``, wait for the next tick and send them with ``setAngles``.

        Args:
            targets: radians, ``joint_names`` order; non-finite entries keep the previous
                target, or the current position for the first command.

        Returns:
            The clamped targets.

        Raises:
            ValueError: not one target per joint.
            ConnectionLostError: the link is (or goes) down; nothing more is sent.
            RobotNotAwakeError: the robot is not awake (with ``check_awake``).
            NaoqiError: the bridge is closed, or ``setAngles`` failed on the robot.
        """
        if self._closed:
            raise NaoqiError("the bridge is closed")
        if self._lost is not None:
            raise self._lost_error()
        t = np.asarray(targets, dtype=np.float64).reshape(-1)
        if t.shape[0] != self.num_joints:
            raise ValueError(f"expected {self.num_joints} targets, got shape {np.shape(targets)}")
        if not np.all(np.isfinite(t)):
            hold = self._last_target if self._last_target is not None else self.joint_state()[0]
            t = np.where(np.isfinite(t), t, hold)
        t = self.clamp(t)
        self._send(t)
        return t

    def _wait_for_tick(self) -> float:
        now = self.clock.now()
        if self.period is None:
            return now
        if self._next_tick is None:
            self._next_tick = now
        if now < self._next_tick:
            self.clock.sleep(self._next_tick - now)
            now = self.clock.now()
        # On time or less than a period late: keep the grid; later than that: restart it
        # from now (no burst of catch-up commands after a stall).
        self._next_tick = self._next_tick + self.period if now < self._next_tick + self.period else now + self.period
        return now

    def _send(self, targets: np.ndarray) -> None:
        if self._lost is not None:
            raise self._lost_error()
        now = self._wait_for_tick()
        angles = [float(a) for a in targets]
        fraction = float(self._speed_fraction)
        if self.dry_run:
            log.info("dry run: setAngles(%s, [%s], %.3f)", self._names, ", ".join(f"{a:.4f}" for a in angles), fraction)
            self.commands.append(Command(now, tuple(self._names), tuple(angles), fraction, False))
            self._last_target = targets.copy()
            return
        if self.check_awake and not self.is_awake():
            raise RobotNotAwakeError(
                f"Pepper at {self.url} is no longer awake (ALMotion.robotIsWakeUp() is "
                "false): refusing to move it; wake it up and start again"
            )
        self._motion_call("setAngles", list(self._names), angles, fraction)
        self.commands.append(Command(now, tuple(self._names), tuple(angles), fraction, True))
        self._last_target = targets.copy()

    def move_toward(
        self, forward: float, left: float, turn: float, max_linear: float = 0.35, max_angular: float = 1.0
    ) -> tuple[float, float, float]:
        """Drive the base: ``ALMotion.moveToward(x, y, theta, config)``, the velocity as fractions
        of ``max_linear`` (m/s, NAOqi's ``MaxVelXY``, 0.1-0.55) and ``max_angular`` (rad/s,
        ``MaxVelTheta``): PepperFollow-v0's action (forward, left, turn) as it is.

        The planar part's norm is capped at 1 and the turn clipped to [-1, 1]; a non-finite
        component is sent as 0 (that part stops). ``(0, 0, 0)`` stops the base (as
        :meth:`stop_move`); a base that moves is stopped on :meth:`close`. The robot must be
        awake, as for :meth:`command`; in a dry run the command is logged, not sent. The call
        is not paced: it goes out with the step's joint command.

        Returns:
            The (x, y, theta) fractions sent.
        """
        if self._closed:
            raise NaoqiError("the bridge is closed")
        if self._lost is not None:
            raise self._lost_error()
        if not 0.1 <= float(max_linear) <= 0.55 or not 0.0 < float(max_angular) <= 2.0:
            raise ValueError(
                f"max_linear must be in [0.1, 0.55] m/s and max_angular in (0, 2] rad/s, got {max_linear}, {max_angular}"
            )
        v = np.asarray([forward, left, turn], dtype=np.float64).reshape(3)
        v = np.where(np.isfinite(v), v, 0.0)
        planar = math.hypot(v[0], v[1])
        if planar > 1.0:
            v[:2] /= planar
        x, y, theta = float(v[0]), float(v[1]), float(np.clip(v[2], -1.0, 1.0))
        now = self.clock.now()
        if self.dry_run or self._motion is None:
            log.info("dry run: moveToward(%.3f, %.3f, %.3f) not sent", x, y, theta)
            self.base_commands.append((now, (x, y, theta), False))
            return x, y, theta
        if self.check_awake and not self.is_awake():
            raise RobotNotAwakeError(f"Pepper at {self.url} is not awake: refusing to move its base")
        config = [["MaxVelXY", float(max_linear)], ["MaxVelTheta", float(max_angular)]]
        self._motion_call("moveToward", x, y, theta, config)
        self._base_moving = (x, y, theta) != (0.0, 0.0, 0.0)
        self.base_commands.append((now, (x, y, theta), True))
        return x, y, theta

    def stop_move(self) -> None:
        """``ALMotion.stopMove()``: the base stops (not in a dry run)."""
        if self.dry_run or self._motion is None:
            log.info("dry run: stopMove() not sent")
            return
        self._motion_call("stopMove")
        self._base_moving = False

    def get_angles(self, names=None, use_sensors: bool = True) -> np.ndarray:
        """``ALMotion.getAngles(names, use_sensors)`` (default: the 12 joints) as float64, without
        touching :meth:`joint_state`'s velocity estimate (safe from another thread, e.g. a
        camera feed reading the head pose)."""
        names = list(self._names if names is None else ([names] if isinstance(names, str) else names))
        if self._motion is None:
            q = self._last_target if self._last_target is not None else self.clamp(pm.STAND_INIT)
            index = {n: i for i, n in enumerate(self._names)}
            return np.array([q[index[n]] for n in names], dtype=np.float64)
        return np.asarray(self._motion_call("getAngles", names, bool(use_sensors)), dtype=np.float64).reshape(-1)

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions from ``getAngles(names, True)``, finite-difference velocities), float64 (12,).

        In an offline dry run the positions are the last command (StandInit before any)."""
        now = self.clock.now()
        if self._motion is None:
            q = self._last_target.copy() if self._last_target is not None else self.clamp(pm.STAND_INIT)
        else:
            values = self._motion_call("getAngles", list(self._names), True)
            q = np.asarray(values, dtype=np.float64).reshape(-1)
            if q.shape[0] != self.num_joints:
                raise NaoqiError(f"getAngles returned {q.shape[0]} values for {self.num_joints} joints")
        if self._last_state is not None:
            t0, q0 = self._last_state
            if now - t0 > 1e-6:
                self._velocity = (q - q0) / (now - t0)
        self._last_state = (now, q.copy())
        return q, self._velocity.copy()

    def __repr__(self) -> str:
        mode = "dry run" if self.dry_run else "live"
        state = "closed" if self._closed else ("lost" if self._lost else "open")
        return f"NaoqiPepper({self.url!r}, speed_fraction={self._speed_fraction}, {mode}, {state})"


class NaoqiMotors(Motors):
    """One :class:`NaoqiPepper` behind the :class:`~hri_envs.robots.base.Motors` interface, for
    the envs' engine (every array (1, 12)).

    A real robot cannot be teleported: :meth:`reset_pose` sends the pose for ``settle_s``
    seconds of the bridge's 25 Hz ticks, so the robot reaches it at its speed fraction before
    the episode starts. The bridge paces :meth:`command` to 25 Hz itself.
    """

    num_robots = 1

    def __init__(self, robot: NaoqiPepper, settle_s: float = 1.0):
        self.robot = robot
        self.settle_s = float(settle_s)

    def reset_pose(self, angles: np.ndarray, rows: np.ndarray | None = None) -> None:
        target = np.asarray(angles, dtype=np.float64).reshape(12)
        for _ in range(max(0, int(round(self.settle_s * CONTROL_HZ)))):
            self.robot.command(target)

    def command(self, targets: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        targets = np.asarray(targets, dtype=np.float64).reshape(1, 12)
        if active is not None and not np.asarray(active).reshape(1)[0]:
            return targets.copy()
        return self.robot.command(targets[0])[None]

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        angles, velocities = self.robot.joint_state()
        return angles[None], velocities[None]

    def close(self) -> None:
        self.robot.close()  # rest (unless a dry run), then disconnect

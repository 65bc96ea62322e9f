"""PepperFollow-v0's base command on a real Pepper: ``NaoqiPepper.move_toward`` reaches
``ALMotion.moveToward`` of the fake Pepper over libqi (skipped without the ``robot`` extra)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hri_envs  # noqa: F401

from markers import needs_qi


class FakeClock:
    """Virtual time for the bridge: ``sleep`` advances ``now``."""

    def __init__(self, start: float = 1000.0):
        self.t = float(start)

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += max(0.0, seconds)


@pytest.fixture
def robot():
    """A fake Pepper on its own virtual clock (``robot.tick(s)`` moves it on) and a bridge to it."""
    from hri_envs.robots.fake_naoqi import FakePepper
    from hri_envs.robots.naoqi import NaoqiPepper

    now = [0.0]
    server = FakePepper(clock=lambda: now[0])
    bridge = NaoqiPepper(server.url, clock=FakeClock(), connect_timeout=3.0)
    server.tick = lambda s: now.__setitem__(0, now[0] + s)
    yield server, bridge
    bridge.close()
    server.close()


@needs_qi
def test_follower_action_reaches_move_toward_and_drives_the_base(robot):
    from agents.scripted import make_agent

    server, bridge = robot
    env = gym.make("hri_envs/PepperFollow-v0", robot_model="kinematic")
    obs, _ = env.reset(seed=0)
    obs["path"][-1] = obs["path_forecast"][-1] = [2.6, 0.3]  # the person well ahead, a little left
    action = make_agent("follow", env).predict(obs)[0]
    assert action[0] > 0.9 and abs(action[1]) < 0.5 and action[2] > 0.1
    sent = bridge.move_toward(*action, max_linear=env.unwrapped.max_linear_speed)
    env.close()
    (call,) = [c for c in server.calls if c.method == "moveToward"]
    assert np.allclose(call.args[:3], sent, atol=1e-6) and np.hypot(*sent[:2]) <= 1.0 + 1e-9
    assert call.args[3] == [["MaxVelXY", 0.35], ["MaxVelTheta", 1.0]]
    server.tick(1.0)
    x, y, theta = server.motion.getRobotPosition(True)
    # one second at (0.35 x, 0.35 y) m/s turning at theta rad/s
    assert theta == pytest.approx(sent[2] * 1.0, abs=1e-6)
    assert np.hypot(x, y) == pytest.approx(0.35 * np.hypot(*sent[:2]), rel=0.02) and x > 0.3
    bridge.close()
    methods = [c.method for c in server.calls]
    assert methods.index("stopMove") < methods.index("rest")  # the base stops before the robot rests
    stopped = server.motion.getRobotPosition(True)
    server.tick(1.0)
    assert server.motion.getRobotPosition(True) == stopped


@needs_qi
def test_move_toward_caps_cleans_and_refuses(robot):
    from hri_envs.robots.naoqi import RobotNotAwakeError

    server, bridge = robot
    assert bridge.move_toward(3.0, 4.0, -5.0) == pytest.approx((0.6, 0.8, -1.0))
    assert bridge.move_toward(np.nan, 0.5, np.inf) == (0.0, 0.5, 0.0)
    with pytest.raises(ValueError, match="max_linear must be in"):
        bridge.move_toward(1.0, 0.0, 0.0, max_linear=0.9)
    bridge.stop_move()
    server.tick(0.5)
    before = server.motion.getRobotPosition(True)
    server.tick(1.0)
    assert server.motion.getRobotPosition(True) == before  # stopped
    server.motion.rest()
    with pytest.raises(RobotNotAwakeError, match="refusing to move its base"):
        bridge.move_toward(0.5, 0.0, 0.0)


def test_dry_run_logs_base_commands_without_a_robot():
    from hri_envs.robots.naoqi import NaoqiPepper

    bridge = NaoqiPepper(None, dry_run=True, clock=FakeClock())
    assert bridge.move_toward(0.5, 0.0, 0.2) == (0.5, 0.0, 0.2)
    assert [sent for _, _, sent in bridge.base_commands] == [False]
    bridge.close()

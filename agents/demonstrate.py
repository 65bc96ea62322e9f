"""The paper's demonstration (Figure 5): Pepper mimics a person, then, blinded, plays the
forecaster's prediction. On the PyBullet Pepper or on a real one, with the same loop.

::

    python -m agents.demonstrate --robot {sim,tcp://HOST:9559} (--agent forecast_retarget | --model DIR/model.zip) \\
        [--predictor motion_gan] [--source clip|camera] [--keypoints-dir DIR] [--blind-after SECONDS] \\
        [--duration SECONDS] [--speed-fraction F] [--dry-run] [--gif PATH] [--gui] [--seed N]

The loop is PepperBlindMimic-v0's, step for step, at 25 Hz: the robot observes the person
(the history window, in the env's representation) and the forecaster's next frames, the
agent picks the 12 joint targets, the robot moves for 40 ms. Until ``--blind-after``
seconds the forecaster is fed what the robot sees; after it, its own first predicted frame
(the env's belief), so it keeps extending the motion the robot demonstrates.

* ``--robot sim`` (default): the PyBullet Pepper facing the replayed person; a GIF of the
  run in ``outputs/demonstrate/`` (``--gif PATH``, ``--gif none``), or the GUI (``--gui``).
* ``--robot tcp://HOST:9559``: the same loop on a real Pepper through
  :class:`hri_envs.robots.naoqi.NaoqiPepper` (wake up, commands clamped and capped at
  ``--speed-fraction`` of the joints' maximum speed, rest at the end or on Ctrl-C).
  ``--dry-run`` logs the commands instead of sending them. Read ``docs/real_robot.md`` first.
* ``--source clip`` (default): the observed person is a replayed motion clip, generated
  (``--action``, ``--seed``): the safe way to try the robot first. The run is scored
  against the clip (the env's tracking reward, observed and blind phases).
* ``--source camera`` (a real robot only): the person in front of the robot. The top camera
  is served as MJPEG (``--stream-port`` 8090) for an OpenPose run separately
  (``--ip_camera http://127.0.0.1:8090/top.mjpg --write_json DIR``); its JSON files in
  ``--keypoints-dir`` plus the robot's depth camera go through the perception pipeline
  (:mod:`hri_envs.perception`). The head is held at the perception pose (``--move-head``
  to let the agent move it).
* ``--agent NAME`` (a scripted agent of :mod:`agents.scripted`; ``random`` only in sim or a
  dry run) or ``--model DIR/model.zip`` (an SB3 PPO/SAC model; its ``config.json`` gives
  the env settings it was trained with, so the observation matches).

The last line printed is ``steps=<n> observed_reward=<r|nan> blind_reward=<r|nan> command_hz=<x>``.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np

from hri_envs.envs.base import blind_plan
from hri_envs.motion import FPS

from .common import NONE_WORDS
from .run_config import load_model as load_run_model

DEFAULT_GIF = Path("outputs/demonstrate/demonstrate.gif")
NEVER_BLIND_S = 1e7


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

    A :class:`~hri_envs.robots.naoqi_camera.CameraFeed` grabs the top RGB camera (served as an
    MJPEG stream for OpenPose: ``--ip_camera <stream url>``) and the depth camera (registered
    into the top camera's pixels); :class:`~hri_envs.perception.OpenPoseDirectory` picks up
    the JSON files OpenPose writes into ``keypoints_dir``; each new keypoint frame is paired
    with the latest registered depth and the top camera's model at the head pose of that image,
    and :class:`~hri_envs.perception.PerceptionPipeline` lifts and converts it. ``read`` gives
    the newest perceived frame, or None when there is no new one (OpenPose runs slower than
    25 Hz; the loop then carries on with the forecast) or nobody is seen."""

    live = True
    clip = None

    def __init__(self, keypoints_dir: str | Path, robot, stream_port: int | None = 8090,
                 stream_host: str = "127.0.0.1", fps: float = 15.0, **pipeline_kwargs):
        from hri_envs.perception import OpenPoseDirectory, PerceptionPipeline
        from hri_envs.robots.naoqi_camera import CameraFeed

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
                print(f"warning: no person in new OpenPose files in {self.directory} for 3 s "
                      "(is OpenPose running with --write_json there?)", flush=True)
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

        self.robot = NaoqiPepper(url, speed_fraction=speed_fraction, dry_run=dry_run,
                                 connect_timeout=connect_timeout, clock=clock)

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


# ----------------------------------------------------------------------------- agent / model
def load_model(path: str):
    """An SB3 model and the env kwargs it was trained with ({} without a config.json)."""
    model, config = load_run_model(path)
    return model, dict(config.get("env_kwargs") or {})


#: env kwargs that shape the observation or the blind belief (the rest of a training config
#: does not matter here).
_OBS_KWARGS = ("history_len", "forecast_len", "representation", "mirror", "horizon_ms", "predictor_history_len",
               "predictor_kwargs", "action_labels", "blind_continuation")


def _space_summary(space) -> dict:
    return {k: tuple(v.shape) for k, v in space.spaces.items()}


def build_env(predictor: str | None, blind_after: float | None, env_kwargs: dict | None = None,
              observed_key: bool = True, model_space=None):
    """The env object whose machinery the loop uses (encode, forecaster, spaces); no scene is
    built (that happens on reset, which the loop never calls)."""
    from hri_envs.envs.base import PepperHRIEnv

    kwargs = {k: v for k, v in (env_kwargs or {}).items() if k in _OBS_KWARGS}
    kwargs["predictor"] = predictor
    if observed_key:
        # "never blind" is an observed prefix longer than any run (the env wants a finite one)
        kwargs["observed_s"] = NEVER_BLIND_S if blind_after is None or not math.isfinite(blind_after) else blind_after
    if model_space is not None:
        # Infer what the model's observation needs when no config says it.
        spaces = model_space.spaces
        if "history" in spaces and "history_len" not in kwargs:
            n, d = spaces["history"].shape
            kwargs["history_len"] = int(n)
            kwargs.setdefault("representation", {12: "pepper", 96: "positions", 99: "expmap"}.get(int(d), "pepper"))
        if "forecast" in spaces and "forecast_len" not in kwargs:
            kwargs["forecast_len"] = int(spaces["forecast"].shape[0])
    return PepperHRIEnv(**kwargs)


# ----------------------------------------------------------------------------- the loop
class Demonstration:
    """PepperBlindMimic-v0's loop on any robot backend and any person source.

    ``env`` provides the representation (``encode``), the forecaster and the window sizes;
    ``policy`` has SB3's ``predict(obs, deterministic=True)``; ``policy_keys`` are the
    observation keys it takes. ``blind_after`` seconds (None: never blind)."""

    def __init__(self, env, policy, robot, person, blind_after: float | None, steps: int,
                 policy_keys=None, settle_s: float = 1.0, gif_every: int = 2, render: bool = False,
                 head=None):
        from hri_envs.envs.base import angles_to_action
        from hri_envs.robots.pepper_model import limits

        self.env, self.policy, self.robot, self.person = env, policy, robot, person
        self.steps = int(steps)
        self.observed_steps = None if blind_after is None or not math.isfinite(blind_after) \
            else int(round(blind_after * FPS))
        self.policy_keys = tuple(policy_keys) if policy_keys is not None else None
        self.settle_s, self.gif_every, self.render = float(settle_s), int(gif_every), bool(render)
        #: (HeadYaw, HeadPitch) held whatever the policy says (the camera's pose), or None.
        self.head = None if head is None else np.asarray(head, dtype=np.float64).reshape(2)
        self._vmax, self._to_action = limits()[2], angles_to_action  # as the env's observation
        self.forecaster = env.forecaster
        self.frames: list[np.ndarray] = []
        self.log: dict[str, list] = {"observed": [], "commanded": [], "measured": [], "reward": [], "time": []}
        clip = getattr(person, "clip", None)
        self._truth = None
        if clip is not None:
            self._truth = self._score_targets(np.asarray(clip.angles, dtype=np.float64))
        if person.live and self.forecaster is not None and getattr(self.forecaster, "privileged", False):
            raise SystemExit(f"the forecaster {type(self.forecaster).__name__} is privileged (it reads the replayed "
                             "clip's future): it cannot forecast a live person")

    # -- per-clip truth (for the reward and the sim's person) --------------------------------
    def _score_targets(self, frames: np.ndarray) -> dict:
        from hri_envs.motion import forward_kinematics, in_place_joints, skeleton as sk
        from hri_envs.retarget import human_limb_directions, retarget

        pos, rots = forward_kinematics(frames, return_rotations=True)
        actor, actor_rot, actor_pos = in_place_joints(frames, return_root=True)
        return {"targets": retarget(pos, head_rotation=rots[:, sk.HEAD], mirror=self.env.mirror),
                "dirs": human_limb_directions(pos, mirror=self.env.mirror),
                "actor": actor, "actor_rot": actor_rot, "actor_pos": actor_pos}

    def _retarget(self, frame: np.ndarray) -> np.ndarray:
        from hri_envs.motion import forward_kinematics, skeleton as sk
        from hri_envs.retarget import retarget

        pos, rots = forward_kinematics(np.asarray(frame, np.float64)[None], return_rotations=True)
        return retarget(pos, head_rotation=rots[:, sk.HEAD], mirror=self.env.mirror)[0]

    def _hold_head(self, angles: np.ndarray) -> np.ndarray:
        if self.head is None:
            return angles
        out = np.array(angles, dtype=np.float64)
        out[:2] = self.head
        return out

    def is_observed(self, step: int) -> bool:
        return self.observed_steps is None or step < self.observed_steps

    def _forecast(self, t: int, horizon: int | None = None) -> np.ndarray | None:
        f = self.forecaster
        if f is None:
            return None
        horizon = self.env.forecast_len if horizon is None else int(horizon)
        if self.person.clip is not None and hasattr(f, "bind_episode"):
            f.bind_episode(self.person.clip, t)
        if hasattr(f, "forecast") and hasattr(f, "observe"):
            frames = f.forecast(horizon)
        else:
            history = np.asarray(self._belief, dtype=np.float32)[-self.env.predictor_history_len:][None]
            frames = f.predict(history, horizon, actions=None)
        frames = np.asarray(frames, dtype=np.float32)
        if frames.shape != (1, horizon, 99):
            raise ValueError(f"forecaster returned shape {frames.shape}, expected (1, {self.env.forecast_len}, 99)")
        return frames[0]

    def _observe(self, frame: np.ndarray) -> None:
        self._belief.append(frame)
        self._history.append(self.env.encode(np.asarray(frame, dtype=np.float64)[None])[0])
        if self.forecaster is not None and hasattr(self.forecaster, "observe"):
            self.forecaster.observe(np.asarray(frame, np.float32)[None])

    def _observation(self, step: int, angles: np.ndarray, velocities: np.ndarray) -> dict:
        obs = {"history": np.asarray(self._history, dtype=np.float32)}
        if self._forecast_frames is not None:
            obs["forecast"] = self.env.encode(self._forecast_frames)
        obs["robot"] = np.concatenate([self._to_action(angles),
                                       np.clip(velocities / self._vmax, -1, 1)]).astype(np.float32)
        obs["observed"] = np.array([1.0 if self.is_observed(step) else 0.0], dtype=np.float32)
        if self.policy_keys is not None:
            obs = {k: obs[k] for k in self.policy_keys}
        return obs

    def _wait_for_person(self, timeout_s: float = 120.0) -> np.ndarray:
        start = time.monotonic()
        while True:
            frame = self.person.read()
            if frame is not None:
                return frame
            if not self.person.live:
                raise SystemExit("the motion clip is too short for the demonstration")
            if time.monotonic() - start > timeout_s:
                raise SystemExit(f"nobody perceived in {timeout_s:.0f} s: is OpenPose reading the stream and writing "
                                 "JSON into the keypoints dir, and is someone standing 2 m in front of the robot?")
            time.sleep(1.0 / FPS)

    def _show(self, t: int, truth_frame: np.ndarray | None) -> None:
        from hri_envs.motion import forward_kinematics, in_place_joints

        if not hasattr(self.robot, "scene"):
            return
        if self._truth is not None:
            person, rot, pos = self._truth["actor"][t], self._truth["actor_rot"][t], self._truth["actor_pos"][t]
        elif truth_frame is not None:
            actor, r, p = in_place_joints(np.asarray(truth_frame, np.float64)[None], return_root=True)
            person, rot, pos = actor[0], r[0], p[0]
            self._last_place = (rot, pos)
        else:
            person = None
            rot, pos = getattr(self, "_last_place", (np.eye(3), np.zeros(3)))
        ghost = None
        if self._forecast_frames is not None and self.robot.scene.ghost is not None:
            local = forward_kinematics(np.asarray(self._forecast_frames[-1], np.float64)[None])[0]
            ghost = local @ rot.T + pos
        self.robot.show(person, ghost)

    def run(self) -> dict:
        from hri_envs.envs.base import action_to_angles
        from hri_envs.rewards import tracking_reward

        env = self.env
        warmup = env.warmup
        self._belief = deque(maxlen=max(warmup, 1))
        self._history = deque(maxlen=env.history_len)
        self._plan, self._plan_t = None, None
        if self.forecaster is not None and hasattr(self.forecaster, "reset") and hasattr(self.forecaster, "observe"):
            self.forecaster.reset(1)
        # The history seen before step 0 (the env's warmup): instant for a clip, 25 Hz live.
        frame = None
        for i in range(warmup):
            latest = self._wait_for_person() if (i == 0 or not self.person.live) else self.person.read()
            frame = latest if latest is not None else frame
            self._observe(frame)
            if self.person.live and i + 1 < warmup:
                time.sleep(1.0 / FPS)
        t = warmup - 1
        self._forecast_frames = self._forecast(t)
        horizon = env.horizon
        if self._truth is not None:
            first_target = self._truth["targets"][t + horizon]
        else:
            first_target = self._retarget(frame)
        self.robot.start(self._hold_head(first_target), settle_s=self.settle_s)
        self._show(t, frame)
        if self.render:
            self.frames.append(self.robot.render())
        angles, velocities = self.robot.joint_state()
        start = time.monotonic()
        for step in range(self.steps):
            obs = self._observation(step, angles, velocities)
            action, _ = self.policy.predict(obs, deterministic=True)
            action = np.asarray(action, dtype=np.float64).reshape(-1)
            sent = self.robot.command(self._hold_head(action_to_angles(action)))
            angles, velocities = self.robot.joint_state()
            reward = float("nan")
            if self._truth is not None and t + horizon < len(self._truth["targets"]):
                target = t + horizon
                reward, _ = tracking_reward(angles, self._truth["targets"][target], self._truth["dirs"][target])
            self.log["observed"].append(self.is_observed(step))
            self.log["commanded"].append(sent)
            self.log["measured"].append(angles)
            self.log["reward"].append(float(reward))
            self.log["time"].append(time.monotonic() - start)
            t += 1
            truth = self.person.read()
            observed = self.is_observed(step + 1)
            if not observed and self._forecast_frames is not None and env.blind_continuation != "feedback":
                # the env's continuation: one forecast made when the person disappears, then played
                if self._plan is None:
                    self._plan_t = t
                    length = self.steps - step + env.forecast_len
                    t_seen = t - 1
                    self._plan = blind_plan(env.blind_continuation, lambda h: self._forecast(t_seen, h), length)
                k = t - self._plan_t
                self._belief.append(self._plan[k])
                self._history.append(self.env.encode(self._plan[k][None])[0])
                self._forecast_frames = self._plan[k + 1:k + 1 + env.forecast_len]
            else:
                new = truth if (observed and truth is not None) else self._forecast_frames[0] \
                    if self._forecast_frames is not None else self._belief[-1]
                self._observe(new)
                self._forecast_frames = self._forecast(t)
            self._show(t, truth)
            if self.render and (step + 1) % self.gif_every == 0:
                self.frames.append(self.robot.render())
        return self.summary()

    def summary(self) -> dict:
        obs = np.asarray(self.log["observed"], dtype=bool)
        rew = np.asarray(self.log["reward"], dtype=np.float64)

        def mean(mask):
            vals = rew[mask]
            vals = vals[np.isfinite(vals)]
            return float(vals.mean()) if len(vals) else float("nan")

        return {"steps": int(len(rew)), "observed_steps": int(obs.sum()), "observed_reward": mean(obs),
                "blind_reward": mean(~obs), "command_hz": float(self.robot.command_hz())}


# ----------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    from agents.scripted import AGENTS

    p = argparse.ArgumentParser(prog="python -m agents.demonstrate", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", default="sim", help="'sim' (PyBullet) or a NAOqi URL tcp://HOST:9559 (default sim)")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--agent", choices=tuple(AGENTS), help="a scripted agent (forecast_retarget: the paper's)")
    who.add_argument("--model", help="an SB3 model (DIR/model.zip, or DIR)")
    p.add_argument("--predictor", default=None,
                   help="forecaster name, or 'none' (default: the model's, else motion_gan)")
    p.add_argument("--source", choices=("clip", "camera"), default="clip",
                   help="clip: a generated motion replayed as the person (default); camera: OpenPose keypoints")
    p.add_argument("--keypoints-dir", default=None, help="--source camera: the directory OpenPose --write_json writes")
    p.add_argument("--stream-port", type=int, default=8090,
                   help="--source camera: port of the MJPEG stream of the top camera for OpenPose (default 8090)")
    p.add_argument("--stream-host", default="127.0.0.1",
                   help="--source camera: address the stream binds (0.0.0.0 for an OpenPose on another machine)")
    p.add_argument("--move-head", action="store_true",
                   help="--source camera: let the agent move the head (default: held at the perception pose)")
    p.add_argument("--action", default="waving", help="--source clip: the synthetic action (default waving)")
    p.add_argument("--blind-after", type=float, default=2.0,
                   help="seconds of observation before the robot is blinded "
                        "(default 2, as PepperBlindMimic-v0; inf: never)")
    p.add_argument("--duration", type=float, default=6.0, help="seconds of demonstration (default 6)")
    p.add_argument("--speed-fraction", type=float, default=0.2,
                   help="real robot: fraction of each joint's maximum speed, in (0, 1] (default 0.2)")
    p.add_argument("--dry-run", action="store_true", help="real robot: log the commands instead of sending them")
    p.add_argument("--connect-timeout", type=float, default=5.0, help="real robot: seconds to wait for the connection")
    p.add_argument("--countdown", type=float, default=3.0,
                   help="real robot: seconds of warning before the robot starts moving (default 3)")
    p.add_argument("--settle", type=float, default=1.0,
                   help="real robot: seconds to move to the first pose before the clip starts (default 1)")
    p.add_argument("--gif", default=None, help=f"sim: the GIF to write (default {DEFAULT_GIF}; 'none' for no GIF)")
    p.add_argument("--gui", action="store_true", help="sim: the PyBullet GUI, at real time")
    p.add_argument("--record", default=None, help="also save the run (commanded/measured angles, rewards) to this .npz")
    p.add_argument("--seed", type=int, default=0, help="--source clip: the clip's seed")
    return p


def _stop_on_sigterm() -> None:
    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        pass


def main(argv: list[str] | None = None) -> dict:
    args = build_parser().parse_args(argv)
    real = args.robot != "sim"
    if not real and args.dry_run:
        raise SystemExit("--dry-run is for a real robot (--robot tcp://HOST:9559); the sim moves nothing real")
    if args.duration <= 0:
        raise SystemExit("--duration must be positive")
    if args.blind_after is not None and args.blind_after < 0:
        raise SystemExit("--blind-after must be >= 0")
    if real and args.agent == "random" and not args.dry_run:
        raise SystemExit("--agent random on a real robot is refused (uniform random targets); "
                         "use --dry-run or --robot sim")
    if not 0 < args.speed_fraction <= 1:
        raise SystemExit("--speed-fraction must be in (0, 1]")
    if args.source == "camera" and not args.keypoints_dir:
        raise SystemExit("--source camera needs --keypoints-dir (the directory OpenPose writes its JSON into)")
    if args.source == "camera" and not real:
        raise SystemExit("--source camera needs a real robot (its depth camera): --robot tcp://HOST:9559. In "
                         "simulation the perception pipeline runs in the envs (observation_source='camera')")
    if args.gui:
        from hri_envs.sim.display import NoDisplayError, require_display

        try:
            require_display("--gui", "drop --gui (the run writes a GIF instead)")
        except NoDisplayError as exc:
            raise ValueError(str(exc)) from None  # one line and exit code 2 (run_cli)
    _stop_on_sigterm()
    if real:  # the bridge's log: connection, wake-up, rest (and every command in a dry run)
        import logging

        logging.basicConfig(level=logging.INFO, format="%(message)s")
        logging.getLogger("hri_envs.robots.naoqi").setLevel(logging.INFO)
    import hri_envs  # noqa: F401

    try:
        import predictors  # noqa: F401  (registers motion_gan, residual_sup)
    except ImportError:  # pragma: no cover
        pass

    model, model_kwargs = (load_model(args.model) if args.model else (None, {}))
    predictor = args.predictor
    if predictor is None:
        predictor = model_kwargs.get("predictor", "motion_gan") if args.model else "motion_gan"
    elif predictor.lower() in NONE_WORDS:
        predictor = None
    if "torch" in sys.modules:  # one small GRU step per tick: extra threads only contend (2 cores: x8 slower)
        import torch

        torch.set_num_threads(1)
    if args.agent == "forecast_retarget" and predictor is None:
        raise SystemExit("--agent forecast_retarget plays the forecast: it needs a --predictor")
    model_space = model.observation_space if model is not None else None
    observed_key = model_space is None or "observed" in model_space.spaces
    env = build_env(predictor, args.blind_after, model_kwargs, observed_key=observed_key, model_space=model_space)
    if model is not None:
        # The policy's keys must be there with its shapes; extra streams (a forecast the policy does
        # not read, still used for the blind belief) are left out of its observation.
        want, have = _space_summary(model_space), _space_summary(env.observation_space)
        if any(have.get(k) != shape for k, shape in want.items()):
            raise SystemExit(f"the model's observation {want} does not match this set-up's {have} "
                             "(check --predictor and the model's config.json)")
        policy, keys = model, tuple(model_space.spaces)
    else:
        from agents.scripted import make_agent

        policy, keys = make_agent(args.agent, env), None
    steps = int(round(args.duration * FPS))

    robot = person = None
    interrupted = False
    result: dict = {}
    try:
        if real:
            robot = RealRobot(args.robot, args.speed_fraction, args.dry_run, args.connect_timeout)
            mode = "DRY RUN: nothing is sent" if args.dry_run else f"speed fraction {args.speed_fraction:g}"
            print(f"connected to {args.robot} ({mode}). Pepper will move its head and arms: keep 1 m clear "
                  "around it. Ctrl-C stops and puts it to rest.", flush=True)
            if args.countdown > 0 and not args.dry_run:
                for s in range(int(math.ceil(args.countdown)), 0, -1):
                    print(f"  moving in {s} ...", flush=True)
                    time.sleep(min(1.0, args.countdown))
        else:
            robot = SimRobot(gui=args.gui, ghost=env.forecaster is not None)
        if args.source == "clip":
            from hri_envs.motion import synthetic_clip

            frames = env.warmup + steps + max(env.forecast_len, env.horizon) + 1
            person = ClipPerson(synthetic_clip(args.action, args.seed, duration=frames / FPS))
        else:
            person = CameraPerson(args.keypoints_dir, robot.robot, stream_port=args.stream_port,
                                  stream_host=args.stream_host)
            print(f"camera: run OpenPose on {person.stream_url} with --write_json {args.keypoints_dir} "
                  "(see docs/real_robot.md); waiting for a person ...", flush=True)
        gif = None if real else (DEFAULT_GIF if args.gif is None else (None if args.gif.lower() in NONE_WORDS
                                                                         else Path(args.gif)))
        head = None
        if args.source == "camera" and not args.move_head:
            from hri_envs.perception import PERCEPTION_HEAD

            head = PERCEPTION_HEAD
        demo = Demonstration(env, policy, robot, person, args.blind_after, steps, policy_keys=keys,
                             settle_s=args.settle if real else 0.0, render=gif is not None and not args.gui, head=head)
        try:
            result = demo.run()
        except KeyboardInterrupt:
            interrupted = True
            print("\ninterrupted: stopping" + (" and putting the robot to rest" if real and not args.dry_run else ""),
                  flush=True)
            result = demo.summary()
        if gif is not None and demo.frames:
            import imageio.v2 as imageio

            gif.parent.mkdir(parents=True, exist_ok=True)
            imageio.mimsave(gif, demo.frames, duration=1000 * demo.gif_every / FPS, loop=0)
            print(f"wrote {gif} ({len(demo.frames)} frames)")
        if args.record:
            rec = Path(args.record)
            rec.parent.mkdir(parents=True, exist_ok=True)
            np.savez(rec, **{k: np.asarray(v) for k, v in demo.log.items()})
            print(f"wrote {rec}")
    except KeyboardInterrupt:
        interrupted = True
        print("\ninterrupted", flush=True)
    except ImportError as e:
        raise SystemExit(f"error: {e}")
    except Exception as e:
        from hri_envs.robots.naoqi import NaoqiError

        if isinstance(e, NaoqiError):  # unreachable, not awake, connection lost: say it plainly
            raise SystemExit(f"error: {e}")
        raise
    finally:
        if person is not None:
            person.close()
        if robot is not None:
            robot.close()
    if result:
        print(f"steps={result['steps']} observed_reward={result['observed_reward']:.3f} "
              f"blind_reward={result['blind_reward']:.3f} command_hz={result['command_hz']:.1f}", flush=True)
    if interrupted:
        raise SystemExit(130)
    return result


if __name__ == "__main__":
    from agents.common import run_cli

    run_cli(lambda: main(sys.argv[1:]), "agents.demonstrate")

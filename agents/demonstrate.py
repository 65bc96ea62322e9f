"""The paper's demonstration (Figure 5): Pepper mimics a person, then, blinded, plays the
forecaster's prediction. On the PyBullet Pepper or on a real one, with the same loop.

::

    python -m agents.demonstrate --robot {sim,tcp://HOST:9559} (--agent forecast_retarget | --model DIR/model.zip) \\
        [--predictor motion_gan] [--source clip|camera|VIDEO|WEBCAM_INDEX] [--detector openpose|blazepose] \\
        [--keypoints-dir DIR] [--out-video PATH.mp4] [--blind-after SECONDS] [--duration SECONDS] \\
        [--speed-fraction F] [--dry-run] [--gif PATH] [--gui] [--seed N] [--trust-model-file]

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
* ``--source camera`` (a real robot only): the person in front of the robot. With
  ``--detector openpose`` (default) the top camera is served as MJPEG (``--stream-port`` 8090)
  for an OpenPose run separately (``--ip_camera http://127.0.0.1:8090/top.mjpg --write_json
  DIR``), and its JSON files in ``--keypoints-dir`` are read; with ``--detector blazepose``
  BlazePose runs here on the top camera's images (the ``pose`` extra). Either way the
  keypoints plus the robot's depth camera go through the perception pipeline
  (:mod:`hri_envs.perception`). The head is held at the perception pose (``--move-head``
  to let the agent move it).
* ``--source VIDEO`` (a file) or ``--source N`` (webcam N): BlazePose on each image, its
  metric world landmarks through the pipeline's conversion (no depth camera is needed), on
  the sim or a real robot. A video is read at 25 frames/s, one frame a tick, and the run ends
  with it; the first 2 s (the forecasters' window) are seen before the robot's first step. An
  image without a person is "not seen this step" (the robot plays its forecast); a video
  without anyone, a file that cannot be decoded and an absent webcam are one-line errors,
  before the robot moves.
* ``--out-video PATH.mp4`` (a camera, video or webcam source): one frame a step, the input
  image with the detected skeleton beside Pepper (the sim's render, the person as perceived
  next to it; for a real robot a PyBullet Pepper at its measured angles).
* ``--agent NAME`` (a scripted agent of :mod:`agents.scripted`; ``random`` only in sim or a
  dry run) or ``--model RUN`` (an SB3 PPO/SAC model: any model path of a run, as
  :func:`agents.run_dir.find_model` reads it; its ``config.json`` gives the env settings it
  was trained with, so the observation matches). The zip is read without
  unpickling anything, as ``agents.evaluate`` reads it (a zip that would need it is refused
  unless ``--trust-model-file``); a residual model (``agents.train --residual AGENT``) plays
  its correction added to the same base agent, as it was trained.

The result line printed is ``steps=<n> observed_reward=<r|nan> blind_reward=<r|nan> command_hz=<x>``;
a nan is explained on the line after it (a live person has no recorded motion to score the
robot against; a phase that never came). Every refusal is one line with exit code 2.

The loop and the policy it plays are :mod:`agents.demonstration`'s, the person sources and
robot backends :mod:`agents.demo_backends`'; this module is the command line, whose
real-robot checks guard them.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hri_envs.motion import FPS
from predictors.cli import HelpFormatter, Interrupted, RunError, UsageError

from .common import NONE_WORDS, run_command
from .demo_backends import (
    CameraPerson,
    ClipPerson,
    PepperView,
    RealRobot,
    SimRobot,
    VideoSourcePerson,
)
from .demonstration import (
    Demonstration,
    ResidualPolicy,
    build_settings,
    load_model,
    reward_note,
    trained_settings,
)
from .residual import BASE_KEY
from .run_dir import RunConfig, space_shapes

__all__ = [
    "CameraPerson",
    "ClipPerson",
    "Demonstration",
    "PepperView",
    "RealRobot",
    "SimRobot",
    "VideoSourcePerson",
    "build_settings",
    "main",
]

DEFAULT_GIF = Path("outputs/demonstrate/demonstrate.gif")
#: ``--detector``: OpenPose run separately (its JSON files), or BlazePose run here.
DETECTORS = ("openpose", "blazepose")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")


def source_kind(source: str) -> str:
    """'clip', 'camera', 'webcam' (an index) or 'video' (a file) for ``--source``."""
    if source in ("clip", "camera"):
        return source
    return "webcam" if source.isdigit() else "video"


# ----------------------------------------------------------------------------- CLI
@dataclass(frozen=True)
class DemoArgs:
    """``agents.demonstrate``'s arguments (the command line's defaults are these)."""

    robot: str = "sim"
    agent: str | None = None
    model: str | None = None
    predictor: str | None = None
    source: str = "clip"
    detector: str | None = None
    out_video: str | None = None
    keypoints_dir: str | None = None
    stream_port: int = 8090
    stream_host: str = "127.0.0.1"
    move_head: bool = False
    action: str = "waving"
    blind_after: float = 2.0
    duration: float = 6.0
    speed_fraction: float = 0.2
    dry_run: bool = False
    connect_timeout: float = 5.0
    countdown: float = 3.0
    settle: float = 1.0
    gif: str | None = None
    gui: bool = False
    record: str | None = None
    seed: int = 0
    trust_model_file: bool = False

    @property
    def real(self) -> bool:
        return self.robot != "sim"

    @property
    def kind(self) -> str:
        return source_kind(self.source)


_D = DemoArgs()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m agents.demonstrate", description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter
    )
    _add_who_options(p)
    _add_source_options(p)
    _add_robot_options(p)
    return p


def _add_who_options(p: argparse.ArgumentParser) -> None:
    from agents.scripted import AGENTS

    p.add_argument("--robot", default=_D.robot, help="'sim' (PyBullet) or a NAOqi URL tcp://HOST:9559")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--agent", choices=tuple(AGENTS), help="a scripted agent (forecast_retarget: the paper's)")
    who.add_argument("--model", help="an SB3 model: a run directory, its model.zip or best_model.zip, a checkpoint")
    p.add_argument(
        "--predictor", default=None, help="forecaster name, or 'none' (default: the model's, else motion_gan)"
    )
    p.add_argument(
        "--trust-model-file",
        action="store_true",
        help="--model: let Stable-Baselines3 unpickle what the zip holds (it can run code: only for your own files)",
    )
    p.add_argument(
        "--blind-after",
        type=float,
        default=_D.blind_after,
        help="seconds of observation before the robot is blinded (2: PepperBlindMimic-v0's; inf: never)",
    )
    p.add_argument("--duration", type=float, default=_D.duration, help="seconds of demonstration")
    p.add_argument("--record", default=None, help="also save the run (commanded/measured angles, rewards) to this .npz")


def _add_source_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--source",
        default=_D.source,
        help="the person: 'clip' (a generated motion replayed), 'camera' (the robot's), "
        "a video file, or a webcam index (0, 1, ...)",
    )
    p.add_argument(
        "--detector",
        choices=DETECTORS,
        default=None,
        help="the 2D detector, where the source allows a choice: --source camera: openpose (its JSON in "
        "--keypoints-dir, the default) or blazepose (run here on the robot's images); a video or a webcam: "
        "blazepose (the only one)",
    )
    p.add_argument(
        "--out-video",
        default=None,
        help="write the side-by-side video (.mp4): the input image with the detected skeleton, and Pepper "
        "(needs --source camera, a video or a webcam)",
    )
    p.add_argument("--keypoints-dir", default=None, help="--source camera: the directory OpenPose --write_json writes")
    p.add_argument(
        "--stream-port",
        type=int,
        default=_D.stream_port,
        help="--source camera: port of the MJPEG stream of the top camera for OpenPose",
    )
    p.add_argument(
        "--stream-host",
        default=_D.stream_host,
        help="--source camera: address the stream binds (0.0.0.0 for an OpenPose on another machine)",
    )
    p.add_argument(
        "--move-head",
        action="store_true",
        help="--source camera: let the agent move the head (default: held at the perception pose)",
    )
    p.add_argument("--action", default=_D.action, help="--source clip: the synthetic action")
    p.add_argument("--seed", type=int, default=_D.seed, help="--source clip: the clip's seed")


def _add_robot_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--speed-fraction",
        type=float,
        default=_D.speed_fraction,
        help="real robot: fraction of each joint's maximum speed, in (0, 1]",
    )
    p.add_argument("--dry-run", action="store_true", help="real robot: log the commands instead of sending them")
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=_D.connect_timeout,
        help="real robot: seconds to wait for the connection",
    )
    p.add_argument(
        "--countdown", type=float, default=_D.countdown, help="real robot: seconds of warning before the robot moves"
    )
    p.add_argument(
        "--settle", type=float, default=_D.settle, help="real robot: seconds to move to the first pose before the clip"
    )
    p.add_argument("--gif", default=None, help=f"sim: the GIF to write (default {DEFAULT_GIF}; 'none' for no GIF)")
    p.add_argument("--gui", action="store_true", help="sim: the PyBullet GUI, at real time")


def _stop_on_sigterm() -> None:
    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        pass


def _source_refusal(args: DemoArgs) -> str | None:
    """What is wrong with ``--source`` as a file or a webcam index (None: nothing)."""
    if args.source.lstrip("-").isdigit() and args.source.startswith("-"):
        return f"--source {args.source}: a webcam index is 0, 1, ... (or give 'clip', 'camera' or a video file)"
    if args.kind != "video":
        return None
    path = Path(args.source)
    if path.is_dir():
        return f"--source {args.source}: a directory, not a video file"
    if not path.is_file():
        return f"--source {args.source}: no such video file (or 'clip', 'camera', a webcam index)"
    return None


def _refusals(args: DemoArgs) -> list[tuple[bool, str]]:
    kind, real = args.kind, args.real
    detector = args.detector or ("openpose" if kind == "camera" else "blazepose")
    source = _source_refusal(args)
    return [
        (
            not real and args.dry_run,
            "--dry-run is for a real robot (--robot tcp://HOST:9559); the sim moves nothing real",
        ),
        (args.duration <= 0, "--duration must be positive"),
        (args.blind_after is not None and args.blind_after < 0, "--blind-after must be >= 0"),
        (
            real and args.agent == "random" and not args.dry_run,
            "--agent random on a real robot is refused (uniform random targets); use --dry-run or --robot sim",
        ),
        (not 0 < args.speed_fraction <= 1, "--speed-fraction must be in (0, 1]"),
        (
            kind == "camera" and detector == "openpose" and not args.keypoints_dir,
            "--source camera needs --keypoints-dir (the directory OpenPose writes its JSON into), or --detector "
            "blazepose",
        ),
        (
            kind == "camera" and not real,
            "--source camera needs a real robot (its depth camera): --robot tcp://HOST:9559. In simulation the "
            "perception pipeline runs in the envs (observation_source='camera'); a video or a webcam runs here",
        ),
        (
            kind == "clip" and args.detector is not None,
            "--detector chooses how a camera, a video or a webcam is seen; --source clip replays a motion: drop it",
        ),
        (
            kind in ("video", "webcam") and detector == "openpose",
            f"--source {args.source}: a video or a webcam is seen by --detector blazepose here (OpenPose's JSON "
            "files are for --source camera)",
        ),
        (source is not None, source or ""),
        (
            args.out_video is not None and kind == "clip",
            "--out-video shows the input image beside Pepper: it needs --source camera, a video or a webcam "
            "(for a replayed clip, --gif)",
        ),
        (
            args.out_video is not None and Path(args.out_video).suffix.lower() not in VIDEO_SUFFIXES,
            f"--out-video {args.out_video}: expected a video file name ({', '.join(VIDEO_SUFFIXES)})",
        ),
    ]


def check_args(args: DemoArgs) -> None:
    """Refuse what cannot or must not run, before anything connects or moves (a
    :class:`predictors.cli.UsageError`: one line, exit code 2)."""
    for refused, message in _refusals(args):
        if refused:
            raise UsageError(message)
    detector = args.detector or ("openpose" if args.kind == "camera" else "blazepose")
    if args.kind != "clip" and detector == "blazepose":
        from hri_envs.perception.blazepose import import_mediapipe

        try:
            import_mediapipe()  # the extra's one-line error now, not after the robot has woken up
        except ImportError as exc:
            raise UsageError(str(exc)) from None
    if args.gui:
        from hri_envs.sim.display import NoDisplayError, require_display

        try:
            require_display("--gui", "drop --gui (the run writes a GIF instead)")
        except NoDisplayError as exc:
            raise UsageError(str(exc)) from None


def _predictor(args: DemoArgs, config: RunConfig) -> str | None:
    predictor = args.predictor
    if predictor is None:
        return config.env_kwargs.get("predictor", "motion_gan") if args.model else "motion_gan"
    return None if predictor.lower() in NONE_WORDS else predictor


def policy_and_settings(args: DemoArgs):
    """(settings, forecaster, policy, its observation keys or None) for the model or the agent."""
    from .envs import ensure_registered, limit_threads

    ensure_registered()
    model, config = load_model(args.model, args.trust_model_file) if args.model else (None, RunConfig())
    predictor = _predictor(args, config)
    if "torch" in sys.modules:  # one small forecast per tick: extra threads only contend (2 cores: x8 slower)
        limit_threads(1)
    if args.agent == "forecast_retarget" and predictor is None:
        raise UsageError("--agent forecast_retarget plays the forecast: it needs a --predictor")
    model_space = model.observation_space if model is not None else None
    observed_key = model_space is None or "observed" in model_space.spaces
    steps = int(round(args.duration * FPS))
    settings = build_settings(predictor, args.blind_after, steps, config.env_kwargs, observed_key, model_space)
    forecaster = settings.make_forecaster()
    from agents.scripted import make_agent

    if model is None:
        assert args.agent is not None  # --agent or --model: the parser asks for one
        return settings, forecaster, make_agent(args.agent, settings), None
    return (settings, forecaster, *_model_policy(args, model, config, settings, forecaster))


def _model_policy(args: DemoArgs, model, config: RunConfig, settings, forecaster) -> tuple[Any, Any]:
    """(the model's policy, its observation keys or None): a residual model over its base agent."""
    from agents.scripted import make_agent

    # The policy's keys must be there with its shapes (the base action a residual policy may
    # observe is made here); extra streams (a forecast the policy does not read, still used for
    # the blind belief) are left out of its observation.
    want = {k: v for k, v in space_shapes(model.observation_space).items() if k != BASE_KEY}
    have = space_shapes(settings.observation_space(forecaster is not None))
    if any(have.get(k) != shape for k, shape in want.items()):
        raise UsageError(
            f"the model's observation {want} does not match this set-up's {have} "
            "(check --predictor and the model's config.json)"
        )
    keys = tuple(model.observation_space.spaces)
    residual = config.residual_settings()
    if residual is None:
        return model, keys
    # a residual model outputs corrections, played alone they would be raw actions; its base
    # agent is the one it was trained over (the training env's horizon, not the loop's)
    if residual["agent"] == "forecast_retarget" and forecaster is None:
        raise UsageError(f"{args.model} is a residual policy over forecast_retarget: it needs a --predictor")
    print(
        f"residual policy over {residual['agent']} (scale {residual['scale']}"
        f"{', base action observed' if residual['base_in_obs'] else ''}), from the run's config.json",
        flush=True,
    )
    return ResidualPolicy(model, make_agent(residual["agent"], trained_settings(config)), residual, keys), None


def _connect(args: DemoArgs, forecaster):
    """The robot backend: a real Pepper (after the warning and countdown) or the sim."""
    if not args.real:
        return SimRobot(gui=args.gui, ghost=forecaster is not None)
    robot = RealRobot(args.robot, args.speed_fraction, args.dry_run, args.connect_timeout)
    mode = "DRY RUN: nothing is sent" if args.dry_run else f"speed fraction {args.speed_fraction:g}"
    print(
        f"connected to {args.robot} ({mode}). Pepper will move its head and arms: keep 1 m clear "
        "around it. Ctrl-C stops and puts it to rest.",
        flush=True,
    )
    if args.countdown > 0 and not args.dry_run:
        for s in range(int(math.ceil(args.countdown)), 0, -1):
            print(f"  moving in {s} ...", flush=True)
            time.sleep(min(1.0, args.countdown))
    return robot


def _person(args: DemoArgs, settings, robot):
    kind = args.kind
    if kind == "clip":
        from hri_envs.motion import synthetic_clip

        return ClipPerson(synthetic_clip(args.action, args.seed, duration=settings.clip_frames / FPS))
    if kind in ("video", "webcam"):
        source: str | int = int(args.source) if kind == "webcam" else args.source
        video = VideoSourcePerson(source)
        print(f"{video.name}: BlazePose on each frame; waiting for a person ...", flush=True)
        return video
    if args.detector == "blazepose":
        from hri_envs.perception.blazepose import BlazePoseDetector

        seen = CameraPerson(None, robot.robot, detector=BlazePoseDetector(tracking=True))
        print("camera: BlazePose on the robot's top camera; waiting for a person ...", flush=True)
        return seen
    person = CameraPerson(args.keypoints_dir, robot.robot, stream_port=args.stream_port, stream_host=args.stream_host)
    print(
        f"camera: run OpenPose on {person.stream_url} with --write_json {args.keypoints_dir} "
        "(see docs/real_robot.md); waiting for a person ...",
        flush=True,
    )
    return person


def _gif(args: DemoArgs) -> Path | None:
    """The GIF to write: none for a real robot; the side-by-side video takes the GIF's place
    unless a GIF is asked for too."""
    if args.real:
        return None
    if args.gif is None:
        return None if args.out_video else DEFAULT_GIF
    return None if args.gif.lower() in NONE_WORDS else Path(args.gif)


def _save(args: DemoArgs, demo: Demonstration, gif: Path | None) -> None:
    if gif is not None and demo.frames:
        import imageio.v2 as imageio

        gif.parent.mkdir(parents=True, exist_ok=True)
        # imageio's stub asks for List[ArrayLike] (invariant) where any sequence of images works
        imageio.mimsave(gif, demo.frames, duration=1000 * demo.gif_every / FPS, loop=0)  # type: ignore[arg-type]
        print(f"wrote {gif} ({len(demo.frames)} frames)")
    if args.record:
        rec = Path(args.record)
        rec.parent.mkdir(parents=True, exist_ok=True)
        np.savez(rec, allow_pickle=False, **{k: np.asarray(v) for k, v in demo.log.items()})  # numeric arrays
        print(f"wrote {rec}")


class _Backends:
    """The person, the robot and the video of one demonstration, closed whatever stops it."""

    def __init__(self) -> None:
        self.person: Any = None
        self.robot: Any = None
        self.video: Any = None
        self.view: Any = None

    def close(self) -> None:
        if self.video is not None:  # what was written stays a playable video, whatever stopped the run
            self.video.close()
            if self.video.frames:
                w, h = self.video.size
                print(f"wrote {self.video.path} ({self.video.frames} frames, {w}x{h})", flush=True)
        for backend in (self.person, self.view, self.robot):
            if backend is not None:
                backend.close()


def _demonstration(args: DemoArgs, parts: tuple, backends: _Backends, gif: Path | None) -> Demonstration:
    """Connect the robot and the person (a video or webcam that fails, fails before the robot
    wakes up) and set up the loop."""
    settings, forecaster, policy, keys = parts
    if args.kind in ("video", "webcam"):
        backends.person = _person(args, settings, None)
    backends.robot = _connect(args, forecaster)
    if backends.person is None:
        backends.person = _person(args, settings, backends.robot)
    if args.out_video:
        from hri_envs.perception.video import VideoWriter

        backends.video = VideoWriter(args.out_video)
        backends.view = PepperView() if args.real else None
    head = None
    if args.source == "camera" and not args.move_head:
        from hri_envs.perception import PERCEPTION_HEAD

        head = PERCEPTION_HEAD
    return Demonstration(
        settings,
        forecaster,
        policy,
        backends.robot,
        backends.person,
        settings.episode_steps,
        policy_keys=keys,
        settle_s=args.settle if args.real else 0.0,
        render=gif is not None and not args.gui,
        head=head,
        video=backends.video,
        view=backends.view,
    )


def _run(args: DemoArgs, parts: tuple) -> tuple[dict, bool]:
    """(the summary, whether Ctrl-C or SIGTERM stopped it)."""
    from hri_envs.robots.naoqi import NaoqiError

    backends, gif, result = _Backends(), _gif(args), {}
    try:
        demo = _demonstration(args, parts, backends, gif)
        try:
            result = demo.run()
        except KeyboardInterrupt:
            rest = " and putting the robot to rest" if args.real and not args.dry_run else ""
            print(f"\ninterrupted: stopping{rest}", flush=True)
            _save(args, demo, gif)
            return demo.summary(), True
        _save(args, demo, gif)
    except KeyboardInterrupt:
        print("\ninterrupted", flush=True)
        return result, True
    except ImportError as exc:
        raise UsageError(str(exc)) from None
    except NaoqiError as exc:  # unreachable, not awake, connection lost: said plainly
        raise RunError(str(exc)) from None
    finally:
        backends.close()
    return result, False


def demonstrate(args: DemoArgs) -> dict:
    """Run the demonstration ``args`` describe; returns its summary (see :meth:`Demonstration.summary`).
    Raises :class:`predictors.cli.Interrupted` after Ctrl-C or SIGTERM (the summary printed)."""
    check_args(args)
    _stop_on_sigterm()
    if args.real:  # the bridge's log: connection, wake-up, rest (and every command in a dry run)
        import logging

        logging.basicConfig(level=logging.INFO, format="%(message)s")
        logging.getLogger("hri_envs.robots.naoqi").setLevel(logging.INFO)
    result, interrupted = _run(args, policy_and_settings(args))
    if result:
        print(
            f"steps={result['steps']} observed_reward={result['observed_reward']:.3f} "
            f"blind_reward={result['blind_reward']:.3f} command_hz={result['command_hz']:.1f}",
            flush=True,
        )
        note = reward_note(result)
        if note:
            print(note, flush=True)
    if interrupted:
        raise Interrupted("the demonstration was stopped")
    return result


def parse_args(argv: list[str] | None = None) -> DemoArgs:
    return DemoArgs(**vars(build_parser().parse_args(argv)))


def main(argv: list[str] | None = None) -> dict:
    return demonstrate(parse_args(argv))


if __name__ == "__main__":
    run_command(main, "agents.demonstrate")

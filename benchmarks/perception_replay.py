"""Where the camera path's reward goes: the retarget agent's episodes replayed offline.

    HRI_H36M_DIR=DIR python benchmarks/perception_replay.py [--subject 11] [--episodes 3]
        [--episode-steps 100] [--detector blazepose]

The retarget agent runs ``--episodes`` episodes of ``hri_envs/PepperMimic-v0`` through
Pepper's camera (``observation_source="camera"``, ``detector``; the episodes
``benchmarks/perception.py`` scores: seeds 0.., Human3.6M ``--subject`` or, with
``--subject 0``, the generated motion), and every frame the perception sees is recorded: the
detector's BODY_25 keypoints, the depth image and the truth. The frames are then lifted and
converted again (a fresh :class:`~hri_envs.perception.PerceptionPipeline` per episode, the
envs' settings) and the retargeted angles scored against the truth with
:func:`hri_envs.rewards.tracking_terms`, as if the robot played them exactly (the env's own
reward also has the motors' lag; the two agree within about 0.01). Replayed so, one piece at
a time can be made perfect:

* ``as detected``: the detector's keypoints;
* ``true 2D``: the true keypoints' pixels (every keypoint the skeleton has, hidden ones too),
  through the same depth lifting: what a perfect 2D detector would give;
* each with the true head angles (HeadYaw, HeadPitch), and with the true wrist yaws too
  (the forearm's twist, which no BODY_25 keypoint shows);
* ``mocap``: the truth retargeted (the score's own ceiling: poses Pepper cannot reach).

Last line: ``replay_detected=<a> replay_true_2d=<b> replay_mocap=<c> env=<d>`` (``d``: the
env's own mean reward over the same episodes).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

import numpy as np  # noqa: E402

from predictors.cli import HelpFormatter, check_subject, run_cli  # noqa: E402

#: CONTROLLED_JOINTS columns: HeadYaw, HeadPitch; LWristYaw, RWristYaw.
HEAD, WRIST_YAW = [0, 1], [6, 11]


@dataclass
class Episode:
    """One recorded episode: what the perception saw, frame by frame, and the truth."""

    action: str
    camera: object
    keypoints: list = field(default_factory=list)  # Keypoints2D per perceived frame
    depths: list = field(default_factory=list)  # (H, W) float32 per perceived frame
    truth_world: list = field(default_factory=list)  # (32, 3) per perceived frame
    warmup: int = 0  # frames perceived before the first step
    frames: np.ndarray | None = None  # (steps,) the clip frame each step is scored on
    targets: np.ndarray | None = None  # (T, 12) the clip's retargeted truth
    human_dirs: np.ndarray | None = None  # (T, 4, 3)
    env_reward: float = float("nan")


@contextlib.contextmanager
def recording(into: list):
    """Record every :meth:`PerceptionPipeline.process` call's keypoints and depth into ``into``."""
    from hri_envs.perception import PerceptionPipeline

    original = PerceptionPipeline.process

    def process(self, keypoints, depth):
        into.append((keypoints, np.array(depth, dtype=np.float32, copy=True)))
        return original(self, keypoints, depth)

    PerceptionPipeline.process = process
    try:
        yield
    finally:
        PerceptionPipeline.process = original


def record(args) -> list[Episode]:
    import gymnasium as gym
    from tqdm import tqdm

    from agents import RetargetAgent

    motion = {"motion": "h36m", "subjects": [args.subject]} if args.subject else {}
    env = gym.make(
        "hri_envs/PepperMimic-v0",
        observation_source="camera",
        detector=args.detector,
        episode_steps=args.episode_steps,
        **motion,
    )
    agent = RetargetAgent(env)
    episodes = []
    for seed in tqdm(range(args.episodes), desc="recording", unit="episode"):
        calls: list = []
        with recording(calls):
            obs, _ = env.reset(seed=seed)
            engine = env.unwrapped.engine
            warmup = len(calls)
            frames, rewards, done = [], [], False
            while not done:
                action, _ = agent.predict(obs)
                obs, reward, terminated, truncated, info = env.step(action)
                frames.append(info["frame"])
                rewards.append(reward)
                done = terminated or truncated
        perception = engine.sight.perception
        truth = engine.truths[0]
        seen = list(range(warmup)) + frames  # the clip frame of every perceived frame
        episodes.append(
            Episode(
                action=engine.clips[0].action,
                camera=perception.camera,
                keypoints=[k for k, _ in calls],
                depths=[d for _, d in calls],
                truth_world=[perception.scene.to_world(np.asarray(truth.actor_joints[f], np.float64)) for f in seen],
                warmup=warmup,
                frames=np.asarray(frames),
                targets=truth.targets,
                human_dirs=truth.human_dirs,
                env_reward=float(np.mean(rewards)),
            )
        )
    env.close()
    return episodes


def true_keypoints(episode: Episode, i: int, detected):
    """The true BODY_25 pixels of perceived frame ``i`` (every keypoint the skeleton has)."""
    from hri_envs.perception import Keypoints2D, h36m_to_body25

    points = h36m_to_body25(episode.truth_world[i])
    known = np.all(np.isfinite(points), axis=1)
    uv, _ = episode.camera.project(np.where(known[:, None], points, 0.0))
    xy = np.where(known[:, None], uv, detected.xy)
    return Keypoints2D(xy, np.where(known, 1.0, 0.0), True, detected.name)


def replayed_angles(episode: Episode, perfect_2d: bool) -> np.ndarray:
    """(steps, 12) the retargeted angles of the replayed perception at each step."""
    from hri_envs.envs.episode import ClipTruth
    from hri_envs.perception import PerceptionPipeline
    from hri_envs.perception.pipeline import ACTOR_SURFACE_TO_CENTRE_M

    pipeline = PerceptionPipeline(episode.camera, ACTOR_SURFACE_TO_CENTRE_M)
    frames = []
    for i, (keypoints, depth) in enumerate(zip(episode.keypoints, episode.depths)):
        if perfect_2d:
            keypoints = true_keypoints(episode, i, keypoints)
        frames.append(pipeline.process(keypoints, depth).frame)
    return ClipTruth.compute(np.asarray(frames[episode.warmup :]), "pepper").targets


def score(episode: Episode, angles: np.ndarray, true_joints=()) -> float:
    """The mean tracking reward of playing ``angles`` exactly, ``true_joints`` set to the truth."""
    from hri_envs.rewards import tracking_terms

    target = episode.targets[episode.frames]
    played = np.array(angles, dtype=np.float64, copy=True)
    played[:, list(true_joints)] = target[:, list(true_joints)]
    return float(sum(tracking_terms(played, target, episode.human_dirs[episode.frames]).values()).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--subject", type=int, default=11, help="Human3.6M subject (0: the generated motion)")
    parser.add_argument("--episodes", type=int, default=3, help="episodes (seeds 0..)")
    parser.add_argument("--episode-steps", type=int, default=100)
    parser.add_argument(
        "--detector", default="blazepose", choices=("blazepose", "simulated"), help="the env's detector"
    )
    args = parser.parse_args()
    if args.episodes < 1 or args.episode_steps < 1:
        parser.error("--episodes and --episode-steps must be at least 1")
    if args.subject:
        check_subject(parser, args.subject)

    episodes = record(args)
    rows = {}
    for name, perfect in (("as detected", False), ("true 2D", True)):
        angles = [replayed_angles(e, perfect) for e in episodes]
        rows[name] = [
            np.mean([score(e, a, joints) for e, a in zip(episodes, angles)]) for joints in ((), HEAD, HEAD + WRIST_YAW)
        ]
    mocap = [score(e, e.targets[e.frames]) for e in episodes]  # the truth played exactly
    env = float(np.mean([e.env_reward for e in episodes]))
    source = f"Human3.6M S{args.subject}" if args.subject else "the generated motion"
    print(
        f"retarget agent through the camera ({args.detector}), {source}, {args.episodes} episodes x "
        f"{args.episode_steps} steps ({', '.join(e.action for e in episodes)}); the env's reward {env:.3f}"
    )
    print("| keypoints | as perceived | + the true head angles | + the true wrist yaw too |")
    print("|---|---|---|---|")
    for name, values in rows.items():
        print(f"| {name} | " + " | ".join(f"{v:.3f}" for v in values) + " |")
    print(f"| mocap | {np.mean(mocap):.3f} | | |")
    print(
        f"replay_detected={rows['as detected'][0]:.3f} replay_true_2d={rows['true 2D'][0]:.3f} "
        f"replay_mocap={np.mean(mocap):.3f} env={env:.3f}"
    )


if __name__ == "__main__":
    run_cli(main, "perception_replay.py")  # Ctrl-C: exit 130, no traceback (nothing is written)

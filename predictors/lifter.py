"""Train the video path's 2D -> 3D lifter (:mod:`hri_envs.perception.lifter`) on Human3.6M.

``python -m predictors.lifter --run-dir runs/lifter`` (``HRI_H36M_DIR=DIR``) trains on the
training subjects (1, 6, 7, 8, 9) and validates on subject 11:

* every ``--every``-th frame of every recording, the 14 evaluated keypoints where a perfect
  detector puts them (:func:`hri_envs.perception.keypoints.h36m_to_body25`), the person
  standing in place (:func:`hri_envs.motion.in_place_joints`);
* each epoch sees every pose from a new random camera: the person turned to any heading,
  the camera 2-5 m away, 0.5-2 m high, aimed near the pelvis; the keypoints' viewing rays
  get Gaussian noise of up to 3 % of the body's image size and 5 % of them are dropped, as
  a detector does;
* the target is each keypoint's position relative to the mid-hip in the camera's optical
  frame, in metres; the loss is their mean distance (MPJPE).

Each epoch ends with an atomic checkpoint in ``--run-dir`` (``--resume`` goes on from it)
and TensorBoard scalars (``train/mpjpe_mm``, ``val/mpjpe_mm``); the last writes the lifter
file ``--out`` (default: the shipped ``hri_envs/assets/video_lifter.npz``). Weights derived
from Human3.6M are for non-commercial research only.
"""

from __future__ import annotations

import argparse
import datetime
from pathlib import Path

import numpy as np

from hri_envs.perception.camera import OPTICAL_AXES
from hri_envs.perception.keypoints import MID_HIP
from hri_envs.perception.lifter import DEFAULT_WEIGHTS, LIFTER_KEYPOINTS, lifter_inputs, save_lifter

from .cli import HelpFormatter, RunError, UsageError, run_cli

TRAIN = (1, 6, 7, 8, 9)
VALIDATION = (11,)
ROOT = LIFTER_KEYPOINTS.index(MID_HIP)


def joint_poses(subjects, every: int, data_dir=None) -> np.ndarray:
    """(N, 32, 3) joints of every ``every``-th 25 fps frame of ``subjects``, in the actor's
    frame (facing +x, feet on the floor)."""
    from hri_envs.motion import in_place_joints
    from hri_envs.motion.h36m import H36MDataset

    ds = H36MDataset(data_dir, subjects=subjects)
    out = [in_place_joints(ds.clip(*key).angles[::every]) for key in sorted(ds.keys())]
    if not out:
        raise UsageError(f"no recordings of subjects {list(subjects)} in {ds.root}")
    return np.concatenate(out).astype(np.float64)


def keypoint_poses(joints: np.ndarray) -> np.ndarray:
    """(N, 14, 3) the evaluated keypoints of (N, 32, 3) joints."""
    from hri_envs.perception.keypoints import h36m_to_body25

    return h36m_to_body25(joints)[:, list(LIFTER_KEYPOINTS)]


def random_views(poses: np.ndarray, rng: np.random.Generator, noise: bool = True):
    """Each pose from a random camera (see the module doc): the lifter's inputs (N, 42) and
    targets (N, 14, 3)."""
    n = len(poses)
    yaw = rng.uniform(-np.pi, np.pi, n)
    c, s = np.cos(yaw), np.sin(yaw)
    turned = np.stack(
        [
            c[:, None] * poses[..., 0] - s[:, None] * poses[..., 1],
            s[:, None] * poses[..., 0] + c[:, None] * poses[..., 1],
            poses[..., 2],
        ],
        axis=-1,
    )
    eye = np.stack([rng.uniform(2.0, 5.0, n), np.zeros(n), rng.uniform(0.5, 2.0, n)], axis=-1)
    target = np.stack([np.zeros(n), rng.uniform(-0.5, 0.5, n), rng.uniform(0.6, 1.2, n)], axis=-1)
    optical = to_optical(turned, eye, target)
    rays = optical[..., :2] / optical[..., 2:3]
    found = np.ones(rays.shape[:-1], bool)
    if noise:
        centred = rays - rays[:, ROOT : ROOT + 1]
        size = np.sqrt(np.mean(np.sum(centred**2, axis=-1), axis=-1))
        sigma = size * rng.uniform(0.0, 0.03, n)
        rays = rays + rng.normal(size=rays.shape) * sigma[:, None, None]
        found = rng.random(found.shape) >= 0.05
    return lifter_inputs(rays, found), optical - optical[:, ROOT : ROOT + 1]


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(..., 3, 3) level cameras at ``eye`` looking at ``target`` (..., 3): columns forward,
    left, up (the robot convention of :class:`~hri_envs.perception.PinholeCamera`)."""
    forward = target - eye
    forward = forward / np.linalg.norm(forward, axis=-1, keepdims=True)
    left = np.cross(np.array([0.0, 0.0, 1.0]), forward)
    left = left / np.linalg.norm(left, axis=-1, keepdims=True)
    return np.stack([forward, left, np.cross(forward, left)], axis=-1)


def to_optical(points: np.ndarray, eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(N, K, 3) world points in the optical frame (x right, y down, z forward) of the cameras
    :func:`look_at` gives for ``eye`` and ``target`` (N, 3)."""
    rotation = look_at(eye, target) @ OPTICAL_AXES  # optical axes as world columns
    return np.einsum("nkd,nde->nke", points - eye[:, None], rotation)


def camera_looking_at(eye: np.ndarray, target: np.ndarray, width: int, height: int):
    """Pepper's CameraTop (its field of view, the video path's default) at ``eye``, level,
    looking at ``target``: a :class:`~hri_envs.perception.PinholeCamera` that renders."""
    from hri_envs.perception import PinholeCamera
    from hri_envs.robots.pepper_model import camera_intrinsics

    rotation = look_at(np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64))
    return PinholeCamera._at("CameraTop", width, height, eye, rotation, camera_intrinsics("CameraTop", width, height))


def blazepose_views(poses: np.ndarray, count: int, seed: int, progress: bool = True):
    """BlazePose's own keypoints of ``count`` random training poses (the dressed actor
    rendered at 640 x 480 from random cameras, as :func:`random_views` places them, 2-3.8 m
    away): the
    lifter's inputs (count, 42) and targets (count, 14, 3) (frames without a person left
    out). A lifter trained on these learns where the detector's keypoints sit on a body."""
    from tqdm import tqdm

    from hri_envs.perception import render_rgbd
    from hri_envs.perception.blazepose import BlazePoseDetector
    from hri_envs.perception.keypoints import h36m_to_body25
    from hri_envs.perception.video import MIN_VISIBILITY
    from hri_envs.sim.scene import Scene

    rng = np.random.default_rng(seed)
    # the person 3.9 m ahead of the robot, facing it, on the scene's floor and before its
    # backdrop: a camera 2-3.8 m in front of them has the robot behind it
    scene = Scene(distance=3.9)
    detector = BlazePoseDetector(tracking=False, facing=None)
    inputs, targets = [], []
    try:
        for i in tqdm(rng.choice(len(poses), count, replace=False), desc="BlazePose views", disable=not progress):
            yaw = rng.uniform(-np.pi, np.pi)
            c, s = np.cos(yaw), np.sin(yaw)
            joints = scene.to_world(poses[i] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T)
            scene.person.set_pose(joints)
            eye = np.array([rng.uniform(2.0, 3.8), 0.0, rng.uniform(0.5, 2.0)])
            target = np.array([0.0, rng.uniform(-0.5, 0.5), rng.uniform(0.6, 1.2)])
            eye_world, target_world = scene.to_world(np.stack([eye, target]))
            cam = camera_looking_at(eye_world, target_world, 640, 480)
            k2 = detector.detect_image(render_rgbd(scene.client, cam)[0])
            if not k2.person:
                continue
            idx = list(LIFTER_KEYPOINTS)
            found = k2.confidence[idx] >= MIN_VISIBILITY
            inputs.append(lifter_inputs(cam.rays(k2.xy[idx])[:, :2], found))
            optical = cam.to_optical(h36m_to_body25(joints)[idx])
            targets.append(optical - optical[ROOT])
    finally:
        detector.close()
        scene.close()
    return np.array(inputs), np.array(targets)


def build_model(hidden: int, residual: int, dropout: float):
    import torch.nn as nn

    class Lifter(nn.Module):
        def __init__(self):
            super().__init__()
            k = len(LIFTER_KEYPOINTS)
            self.inp = nn.Linear(3 * k, hidden)
            self.blocks = nn.ModuleList(
                nn.ModuleList([nn.Linear(hidden, hidden), nn.Linear(hidden, hidden)]) for _ in range(residual)
            )
            self.out = nn.Linear(hidden, 3 * k)
            self.drop = nn.Dropout(dropout)

        def forward(self, x):
            h = self.inp(x).relu()
            for first, second in self.blocks:
                h = h + self.drop(second(self.drop(first(h).relu())).relu())
            return self.out(h)

        def layers(self):
            mods = [self.inp] + [m for pair in self.blocks for m in pair] + [self.out]
            return [(m.weight.detach().numpy(), m.bias.detach().numpy()) for m in mods]

    return Lifter()


def mpjpe_mm(model, inputs: np.ndarray, targets: np.ndarray) -> float:
    import torch

    model.eval()
    with torch.no_grad():
        out = model(torch.as_tensor(inputs, dtype=torch.float32)).numpy().reshape(targets.shape)
    model.train()
    return float(np.linalg.norm(out - targets, axis=-1).mean() * 1000.0)


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m predictors.lifter", description=__doc__, formatter_class=HelpFormatter
    )
    parser.add_argument("--data-dir", default=None, help="Human3.6M directory (default: $HRI_H36M_DIR)")
    parser.add_argument("--run-dir", required=True, help="checkpoint and TensorBoard scalars")
    parser.add_argument("--out", default=str(DEFAULT_WEIGHTS), help="the lifter file written at the end")
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--every", type=int, default=2, help="every n-th 25 fps frame of the training recordings")
    parser.add_argument("--hidden", type=int, default=512)
    parser.add_argument("--residual", type=int, default=2, help="residual blocks of two hidden layers")
    parser.add_argument("--batch", type=int, default=512)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--blazepose-views", type=int, default=0, help="training poses rendered and read by BlazePose (the pose extra)"
    )
    parser.add_argument("--blazepose-repeat", type=int, default=10, help="how often each epoch sees each such view")
    parser.add_argument("--resume", action="store_true", help="go on from --run-dir's checkpoint")
    parser.add_argument(
        "--init", default=None, help="start from another run's checkpoint.pt (its network only: fine-tuning)"
    )
    parser.add_argument("--no-progress-bar", action="store_true")
    args = parser.parse_args(argv)
    if args.blazepose_views < 0 or args.blazepose_repeat < 1:
        raise UsageError(
            f"--blazepose-views must be >= 0 and --blazepose-repeat >= 1, got {args.blazepose_views} and {args.blazepose_repeat}"
        )
    for name in ("epochs", "every", "hidden", "batch"):
        if getattr(args, name) < 1:
            raise UsageError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.residual < 0 or not args.lr > 0:
        raise UsageError(f"--residual must be >= 0 and --lr > 0, got {args.residual} and {args.lr}")
    return args


def detections(run: Path, joints: np.ndarray, args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray]:
    """:func:`blazepose_views` of ``--blazepose-views`` training poses, cached in the run
    directory (written atomically: a run stopped while harvesting starts it again)."""
    from hri_envs.files import atomic_write

    if args.blazepose_views == 0:
        return np.zeros((0, 3 * len(LIFTER_KEYPOINTS))), np.zeros((0, len(LIFTER_KEYPOINTS), 3))
    cache = run / f"blazepose_views_{args.blazepose_views}.npz"
    if cache.exists():
        with np.load(cache) as f:
            return f["inputs"], f["targets"]
    inputs, targets = blazepose_views(joints, args.blazepose_views, args.seed, not args.no_progress_bar)
    atomic_write(cache, lambda fh: np.savez_compressed(fh, inputs=inputs, targets=targets))
    print(f"BlazePose found the person in {len(inputs)} of {args.blazepose_views} views ({cache})")
    return inputs, targets


def train(args: argparse.Namespace) -> Path:
    import torch
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    from .checkpoint import load_checkpoint, save_checkpoint

    torch.manual_seed(args.seed)
    run = Path(args.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    ckpt = run / "checkpoint.pt"
    joints = joint_poses(TRAIN, args.every, args.data_dir)
    poses = keypoint_poses(joints)
    val_in, val_target = random_views(
        keypoint_poses(joint_poses(VALIDATION, 8, args.data_dir)), np.random.default_rng(12345)
    )
    detected = detections(run, joints, args)
    model = build_model(args.hidden, args.residual, 0.1)
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=0.9)
    start = 0
    if args.resume:
        state = load_checkpoint(ckpt)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        start = int(state["epoch"]) + 1
        print(f"resumed from {ckpt} after epoch {start}")
    elif ckpt.exists():
        raise UsageError(f"{ckpt} exists: pass --resume to go on from it, or another --run-dir")
    elif args.init is not None:
        model.load_state_dict(load_checkpoint(args.init)["model"])
        print(f"started from the network of {args.init}")
    writer = SummaryWriter(str(run / "tb"))
    val = float("nan")
    for epoch in range(start, args.epochs):
        rng = np.random.default_rng([args.seed, epoch])
        inputs, targets = random_views(poses, rng)
        if len(detected[0]):  # the detector's views, each epoch, repeated beside the synthetic ones
            reps = args.blazepose_repeat
            inputs = np.concatenate([inputs, np.repeat(detected[0], reps, axis=0)])
            targets = np.concatenate([targets, np.repeat(detected[1], reps, axis=0)])
        x = torch.as_tensor(inputs, dtype=torch.float32)
        y = torch.as_tensor(targets.reshape(len(targets), -1), dtype=torch.float32)
        order = torch.as_tensor(rng.permutation(len(x)))
        total, count = 0.0, 0
        bar = tqdm(range(0, len(x), args.batch), desc=f"epoch {epoch + 1}/{args.epochs}", disable=args.no_progress_bar)
        for i in bar:
            batch = order[i : i + args.batch]
            loss = (model(x[batch]) - y[batch]).reshape(len(batch), -1, 3).norm(dim=-1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total, count = total + loss.item() * len(batch), count + len(batch)
        sched.step()
        val = mpjpe_mm(model, val_in, val_target)
        writer.add_scalar("train/mpjpe_mm", 1000.0 * total / count, epoch)
        writer.add_scalar("val/mpjpe_mm", val, epoch)
        writer.flush()
        print(f"epoch {epoch + 1}: train {1000.0 * total / count:.1f} mm, validation (S11) {val:.1f} mm", flush=True)
        state = dict(model=model.state_dict(), optimizer=opt.state_dict(), scheduler=sched.state_dict(), epoch=epoch)
        save_checkpoint(ckpt, state)
    writer.close()
    meta = dict(
        trained_on=f"Human3.6M subjects {list(TRAIN)}, validated on {list(VALIDATION)}",
        validation_mpjpe_mm=round(val, 1),
        epochs=args.epochs,
        init=None if args.init is None else "fine-tuned from a run of the same script",
        every=args.every,
        blazepose_views=args.blazepose_views,
        blazepose_repeat=args.blazepose_repeat,
        hidden=args.hidden,
        date=datetime.date.today().isoformat(),
        licence="derived from Human3.6M: non-commercial research use only",
    )
    try:
        return save_lifter(args.out, model.layers(), args.residual, meta)
    except OSError as exc:
        raise RunError(f"cannot write {args.out}: {exc.strerror or exc}") from None


def main(argv=None) -> int:
    args = parse_args(argv)
    out = train(args)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    from hri_envs.motion.h36m import DataNotFoundError

    from .checkpoint import CheckpointError

    run_cli(main, "python -m predictors.lifter", usage_errors=(DataNotFoundError, CheckpointError))

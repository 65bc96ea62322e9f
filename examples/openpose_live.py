"""Live OpenPose JSON -> 3D skeleton -> forecast, as on the real robot.

    python examples/openpose_live.py DIR [--depth-dir DIR] [--predictor constant_velocity] [--timeout 5]
    python examples/openpose_live.py --demo          # a simulated "OpenPose" writes DIR while we read it

Point it at the directory an OpenPose (``--write_json DIR``, BODY_25) or any detector writing
the same format fills, and at the registered metric depth images: ``<frame name>_depth.npy``
(float32 metres, H x W, next to the JSON by default), ``<frame name>`` being the JSON file
name without ``_keypoints.json``. New files are picked up as they appear; every frame is
lifted to 3D, converted to the dataset's exp-map format and fed to the forecaster. The
camera is Pepper's CameraDepth at the perception head pose by default; pass your own
intrinsics and pose with ``--intrinsics fx fy cx cy`` and ``--size W H`` (the camera frame's
pose is then the robot's, see :class:`hri_envs.perception.PinholeCamera`).

``--demo`` runs the simulated scene in a background thread that writes, at 25 fps, what
OpenPose and the depth sensor would write for the robot's camera (and one empty and one
truncated file, which the source reports without stopping).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from predictors.cli import HelpFormatter


def demo_writer(directory: Path, frames: int, stop: threading.Event) -> None:
    """Write ``frames`` frames of simulated OpenPose JSON + depth into ``directory``."""
    from hri_envs.motion import in_place_joints, synthetic_clip
    from hri_envs.perception import SimulatedPerception, dumps_openpose
    from hri_envs.sim.scene import Scene

    scene = Scene(distance=2.0)
    per = SimulatedPerception(scene, seed=0)
    poses = in_place_joints(synthetic_clip("waving", seed=1).angles)
    for i in range(frames):
        if stop.is_set():
            break
        t0 = time.perf_counter()
        name = f"{i:012d}"
        if i == 7:  # what an interrupted writer leaves behind
            (directory / f"{name}_keypoints.json").write_text('{"version":1.3,"people":[{"person_id":[-1],"po')
            continue
        scene.set_person(poses[i % len(poses)])
        _, depth = per.render()
        truth = scene.to_world(poses[i % len(poses)])
        kp = per.detector.detect(truth, per.camera, depth, per.rng)
        np.save(directory / f"{name}_depth.npy", depth)
        text = '{"version":1.3,"people":[]}' if i == 12 else dumps_openpose([kp])
        (directory / f"{name}_keypoints.json").write_text(text)
        time.sleep(max(0.0, 0.04 - (time.perf_counter() - t0)))
    scene.close()


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    parser.add_argument("directory", nargs="?", help="the OpenPose --write_json directory")
    parser.add_argument("--depth-dir", default=None, help="where <frame>_depth.npy are (if not given: the same)")
    parser.add_argument("--predictor", default="constant_velocity", help="a registered forecaster name")
    parser.add_argument("--horizon", type=int, default=10, help="forecast frames (10 = 400 ms)")
    parser.add_argument("--timeout", type=float, default=5.0, help="stop after this long without a new file")
    parser.add_argument(
        "--min-cutoff", type=float, default=3.0, help="the One Euro filter's cut-off (Hz) of a still keypoint"
    )
    parser.add_argument(
        "--intrinsics",
        type=float,
        nargs=4,
        metavar=("FX", "FY", "CX", "CY"),
        default=None,
        help="camera intrinsics in pixels (if not given: Pepper's depth camera)",
    )
    parser.add_argument("--size", type=int, nargs=2, metavar=("W", "H"), default=(320, 240), help="image size")
    parser.add_argument("--demo", action="store_true", help="simulate the OpenPose side too")
    parser.add_argument("--demo-frames", type=int, default=40, help="frames of the demonstration")
    args = parser.parse_args()

    from hri_envs import forecasting
    from hri_envs.motion import forward_kinematics, skeleton as sk
    from hri_envs.perception import EVALUATED_H36M, OneEuroFilter, OpenPoseDirectory, PerceptionPipeline, PinholeCamera
    from hri_envs.perception.pipeline import ACTOR_SURFACE_TO_CENTRE_M

    stop = threading.Event()
    writer = None
    if args.demo:
        directory = Path(tempfile.mkdtemp(prefix="openpose_live_"))
        writer = threading.Thread(target=demo_writer, args=(directory, args.demo_frames, stop), daemon=True)
        writer.start()
        print(f"demo: simulated OpenPose writing to {directory}")
    elif args.directory:
        directory = Path(args.directory)
    else:
        parser.error("give the OpenPose JSON directory, or --demo")
    depth_dir = Path(args.depth_dir) if args.depth_dir else directory

    camera = PinholeCamera.from_pepper(width=args.size[0], height=args.size[1])
    if args.intrinsics:
        fx, fy, cx, cy = args.intrinsics
        camera = PinholeCamera(fx, fy, cx, cy, args.size[0], args.size[1], camera.position, camera.rotation)
    # The demo's person is the simulated stick actor, whose surface offsets were measured;
    # a real person gets the default adult table.
    pipeline = PerceptionPipeline(
        camera,
        surface_offset=ACTOR_SURFACE_TO_CENTRE_M if args.demo else None,
        one_euro=OneEuroFilter(min_cutoff=args.min_cutoff),
    )
    forecaster = forecasting.make(args.predictor)
    forecaster.reset(1)
    names = [sk.JOINT_NAMES[j] for j in EVALUATED_H36M]

    try:
        for kp in OpenPoseDirectory(directory).stream(timeout=args.timeout):
            stem = kp.name[: -len("_keypoints.json")]
            if kp.error:
                print(f"{stem}: skipped ({kp.error})")
                continue
            depth_file = depth_dir / f"{stem}_depth.npy"
            if not depth_file.exists():
                print(f"{stem}: no depth image {depth_file.name}: {int(kp.found(0.3).sum())} keypoints in 2D only")
                continue
            res = pipeline.process(kp, np.load(depth_file))
            forecaster.observe(res.frame[None].astype(np.float32))
            if not kp.person:
                print(f"{stem}: no person (holding the last pose)")
                continue
            X = res.conversion.targets
            seen = [
                f"{n} ({X[j, 0]:+.2f} {X[j, 1]:+.2f} {X[j, 2]:+.2f})"
                for n, j in zip(names, EVALUATED_H36M)
                if np.isfinite(X[j]).all()
            ]
            future = forecaster.forecast(args.horizon)[0, -1]
            wrists = forward_kinematics(future)[[sk.L_WRIST, sk.R_WRIST]]
            print(f"{stem}: {len(seen)}/14 joints in 3D (world, m): " + ", ".join(seen[:4]) + ", ...")
            print(
                f"    forecast +{args.horizon * 40} ms, wrists relative to the pelvis: "
                f"L ({wrists[0, 0]:+.2f} {wrists[0, 1]:+.2f} {wrists[0, 2]:+.2f}) "
                f"R ({wrists[1, 0]:+.2f} {wrists[1, 1]:+.2f} {wrists[1, 2]:+.2f})"
            )
    except KeyboardInterrupt:
        pass
    finally:
        stop.set()
        if writer is not None:
            writer.join(timeout=5)
            shutil.rmtree(directory, ignore_errors=True)  # the demo's simulated OpenPose output


if __name__ == "__main__":
    main()

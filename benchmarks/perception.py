"""The perception path (hri_envs.perception): latency, 3D error, and what it costs the retarget agent.

    python benchmarks/perception.py [--stride N] [--episodes E] [--episode-steps S] [--png PATH] [--profile]
        [--detectors simulated,blazepose] [--h36m-frames F] [--video-frames V]

Runs on one core (the process is pinned to one CPU and numpy's thread pools are set to
one thread before numpy loads). For every 5th frame of the six generated actions (seeds
0 and 1: 6 x 2 x 200 / 5 = 480 frames by default) the replayed person is posed in the scene
at the camera framing (``PERCEPTION_DISTANCE``, 3.25 m; HeadPitch ``PERCEPTION_HEAD``),
CameraDepth is rendered at 320 x 240 (TinyRenderer) and the frame goes through the
simulated detector, the lifting and the conversion (:class:`SimulatedPerception`, no
temporal filter and no jump gate: the frames are not a stream):

* latency per frame, wall clock and CPU, without the render (detect + lift + convert) and
  with it (full 320 x 240 frames; and, on half the frames, rendering only the person's
  window as the envs do, which gives the same frames);
* the 3D reconstruction error: the mean per-joint position error (mm) of the 14 evaluated
  joints (the Human3.6M joints the BODY_25 keypoints stand for, thorax corrected) against
  the mocap truth, over the joints that were reconstructed (their share is printed as
  coverage), with the clean detector (no pixel noise, no dropouts) and the noisy one (the
  env's default: 2 px noise, 2 % dropouts); also the error of the converted exp-map frame's
  FK (bone lengths of the dataset's skeleton, placed at the estimated pelvis).

With Human3.6M (``$HRI_H36M_DIR``), the closed loop with each of ``--detectors``
(``blazepose``: the real detector on the rendered pixels, the ``pose`` extra): an
``--h36m-frames``-frame segment (default 100, consecutive frames: a tracking detector sees
a video) of subaction 1 of each of ``--subject``'s actions (default 11, the validation subject), rendered from Pepper's camera
as the envs render it (BlazePose: the window its own tracker looks at, full frames while it
tracks nobody), through the detector, the lifting, the One Euro filter and the conversion:

* the 3D joint error (mm) per joint group (trunk: MidHip, hips, Neck, shoulders; arms:
  elbows, wrists; legs: knees, ankles) and per action, over the joints reconstructed;
* the fraction of frames with a person found and of the 14 evaluated joints reconstructed;
* frames per second of the whole camera path on one core, with the render (the simulated
  camera) and without it (what a robot runs on its camera's frames: detect, lift, convert),
  each on its own line (``fps with render:``, ``fps without render:``);
* with BlazePose, the video row: each segment rendered to an MP4 by a camera person
  (:data:`VIDEO_CAMERA_BACK_M` in front, :data:`VIDEO_CAMERA_HEIGHT_M` up, level, 640 x
  480), replayed by ``motion="video"``'s source with each of its liftings, and scored
  root-relative against the truth over the same 14 joints: the recovered 3D (the joint
  targets each frame was solved from, against the rendered truth) and the replayed clip;
* then the retarget agent's reward on PepperMimic-v0 (generated motion and Human3.6M
  ``--subject``; ``--episodes`` x ``--episode-steps``, default 3 x 100) from mocap and through
  the camera with each detector.

The last line is ``frame_ms=<a> mpjpe_mm_clean=<b> mpjpe_mm_noisy=<c>`` (``a``: the mean
wall-clock latency per frame *including* the render), followed, with Human3.6M, by
``<detector>_mpjpe_mm=<e> <detector>_fps=<f> <detector>_fps_no_render=<g>`` per detector
and ``video_mpjpe_mm=<h>`` (the default lifting's).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from predictors.cli import HelpFormatter, check_subject  # noqa: E402


def pin_to_one_core() -> str:
    try:
        cpu = sorted(os.sched_getaffinity(0))[-1]
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    except (AttributeError, OSError):
        return "not pinned (no sched_setaffinity)"


def frames(per_clip_stride: int, seeds=(0, 1)):
    from hri_envs.motion import SYNTHETIC_ACTIONS, in_place_joints, synthetic_clip

    return np.concatenate(
        [in_place_joints(synthetic_clip(a, seed=s).angles)[::per_clip_stride] for a in SYNTHETIC_ACTIONS for s in seeds]
    )


def run_pipeline(scene, poses, detector, seed=0, roi_margin=None):
    from hri_envs.motion import forward_kinematics
    from hri_envs.perception import SimulatedPerception, reconstruction_errors
    from hri_envs.perception.conversion import root_rotation_data
    from hri_envs.perception.keypoints import EVALUATED_H36M

    # the frames are every n-th of many clips, not a stream: no temporal filter, no jump gate
    per = SimulatedPerception(
        scene, detector=detector, seed=seed, keep_images=False, roi_margin=roi_margin, one_euro=False, max_jump=None
    )
    idx = list(EVALUATED_H36M)
    errors, fk_errors, wall, cpu, parts, in_view = [], [], [], [], [], []
    for joints in poses:
        w0, c0 = time.perf_counter(), time.process_time()
        res = per(joints)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
        parts.append(res.timings_ms)
        errors.append(reconstruction_errors(res))
        conv = res.conversion
        fk = forward_kinematics(
            res.frame, root_rotation=root_rotation_data(conv.root_rotation), root_position=conv.root_position
        )
        fk_errors.append(np.linalg.norm(fk[idx] - res.truth_world[idx], axis=1))
        uv, _ = per.camera.project(res.truth_world[idx])
        in_view.append(per.camera.in_image(uv))
    render = np.array([p["render"] for p in parts])
    rest = np.array([p["detect"] + p["lift"] + p["convert"] for p in parts])
    return dict(
        errors=np.array(errors) * 1000.0,
        fk_errors=np.array(fk_errors) * 1000.0,
        wall_ms=np.array(wall) * 1000.0,
        cpu_ms=np.array(cpu) * 1000.0,
        render_ms=render,
        rest_ms=rest,
        parts={k: np.mean([p[k] for p in parts]) for k in parts[0]},
        in_view=np.array(in_view),
    )


GROUPS = {
    "trunk": ("MidHip", "RHip", "LHip", "Neck", "RShoulder", "LShoulder"),
    "arms": ("RElbow", "RWrist", "LElbow", "LWrist"),
    "legs": ("RKnee", "RAnkle", "LKnee", "LAnkle"),
}


def h36m_segments(frames: int, seed: int = 0, subject: int = 11):
    """(action, (frames, 32, 3) in-place joints, (frames, 99) exp-map frames) for subaction 1 of
    each of ``subject``'s actions."""
    from hri_envs.motion import in_place_joints
    from hri_envs.motion.h36m import H36MDataset

    ds = H36MDataset(None, subjects=[subject])
    rng = np.random.default_rng(seed)
    out = []
    for key in sorted(k for k in ds.keys() if k[2] == 1):
        angles = ds.clip(*key).angles
        start = int(rng.integers(0, len(angles) - frames + 1))
        segment = angles[start : start + frames]
        out.append((key[1], in_place_joints(segment), segment))
    return out


def closed_loop(scene, segments, detector: str, roi_margin="auto") -> dict:
    """Each segment through :class:`SimulatedPerception` with ``detector``, rendered as the envs
    do (``roi_margin="auto"``: for BlazePose, the window its tracker looks at; None: full frames)."""
    from hri_envs.perception import SimulatedPerception, reconstruction_errors

    per = SimulatedPerception(scene, detector=detector, seed=0, keep_images=False, roi_margin=roi_margin)
    errors, person, wall, cpu, render = [], [], [], [], []
    per_action = {}
    for action, poses, _ in segments:
        per.reset(seed=0)
        first = len(errors)
        for joints in poses:
            w0, c0 = time.perf_counter(), time.process_time()
            res = per(joints)
            wall.append(time.perf_counter() - w0)
            cpu.append(time.process_time() - c0)
            render.append(res.timings_ms["render"])
            errors.append(reconstruction_errors(res))
            person.append(res.keypoints2d.person)
        per_action[action] = np.array(errors[first:]) * 1000.0
    return dict(
        errors=np.array(errors) * 1000.0,
        person=np.array(person),
        wall_ms=np.array(wall) * 1000.0,
        cpu_ms=np.array(cpu) * 1000.0,
        render_ms=np.array(render),
        per_action=per_action,
    )


def report_closed_loop(name: str, r: dict) -> dict:
    from hri_envs.perception.keypoints import EVALUATED_NAMES

    e = r["errors"]
    groups = {g: np.nanmean(e[:, [EVALUATED_NAMES.index(n) for n in names]]) for g, names in GROUPS.items()}
    no_render = r["wall_ms"] - r["render_ms"]
    fps, fps_nr = 1000.0 / r["wall_ms"].mean(), 1000.0 / no_render.mean()
    print(
        f"[h36m {name}] 3D error {np.nanmean(e):.1f} mm (median {np.nanmedian(e):.1f}); "
        + ", ".join(f"{g} {v:.1f}" for g, v in groups.items())
        + f"; frames with a person {r['person'].mean():.3f}, joints reconstructed {np.isfinite(e).mean():.3f}"
    )
    print(
        f"[h36m {name}] per joint (mm): " + ", ".join(f"{n} {v:.0f}" for n, v in zip(EVALUATED_NAMES, np.nanmean(e, 0)))
    )
    print(
        f"[h36m {name}] per action (mm, joints reconstructed): "
        + ", ".join(
            f"{a} {np.nanmean(v) if np.isfinite(v).any() else float('nan'):.0f} ({np.isfinite(v).mean():.2f})"
            for a, v in r["per_action"].items()
        )
    )
    print(
        f"[h36m {name}] whole camera path, one core: {r['wall_ms'].mean():.1f} ms a frame wall "
        f"(CPU {r['cpu_ms'].mean():.1f} ms) with the 320 x 240 render ({r['render_ms'].mean():.1f} ms); "
        f"{no_render.mean():.1f} ms without it"
    )
    print(f"[h36m {name}] fps with render: {fps:.1f}")
    print(f"[h36m {name}] fps without render: {fps_nr:.1f}")
    return {"mpjpe_mm": float(np.nanmean(e)), "fps": fps, "fps_no_render": fps_nr}


#: The camera person's framing of the video row: 3 m in front of the person, 1.0 m up, level,
#: CameraTop's 56 x 44 deg lens at 640 x 480 (the whole body in view with a margin).
VIDEO_CAMERA_BACK_M, VIDEO_CAMERA_HEIGHT_M, VIDEO_SIZE = 3.0, 1.0, (640, 480)


def video_camera(scene):
    """The camera person's :class:`PinholeCamera`, facing the scene's person."""
    from hri_envs.perception import PinholeCamera
    from hri_envs.robots.pepper_model import camera_intrinsics

    w, h = VIDEO_SIZE
    position = (scene.distance - VIDEO_CAMERA_BACK_M, 0.0, VIDEO_CAMERA_HEIGHT_M)
    return PinholeCamera._at("CameraTop", w, h, position, np.eye(3), camera_intrinsics("CameraTop", w, h))


def video_row(scene, segments, folder, liftings=("learned", "world", "bones")) -> dict[str, dict]:
    """Each segment rendered to an MP4 at the camera person's framing and replayed with
    ``motion="video"``'s source (:class:`VideoMotion`). Two root-relative scores (pelvis at
    the origin) over the 14 evaluated joints: ``errors``, the recovered 3D (the joint targets
    each frame was solved from, in the video camera's frame, against the rendered truth: the
    camera path's metric), and ``clip_errors``, the replayed clip (both clips through
    :func:`in_place_joints`, which stands a clip upright at its first frame and takes out its
    heading)."""
    from hri_envs.motion import in_place_joints, skeleton as sk
    from hri_envs.perception import render_rgbd
    from hri_envs.perception.keypoints import EVALUATED_H36M
    from hri_envs.perception.video import NoPersonError, VideoMotion, VideoWriter

    cam = video_camera(scene)
    idx = list(EVALUATED_H36M)
    out: dict[str, dict] = {
        k: dict(errors=[], clip_errors=[], found=[], per_action={}, per_action_clip={}) for k in liftings
    }

    def root_relative(joints):
        return joints[:, idx] - joints[:, sk.PELVIS : sk.PELVIS + 1]

    for action, poses, angles in segments:
        path = os.path.join(folder, f"s11_{action}.mp4")
        writer = VideoWriter(path)
        for joints in poses:
            scene.set_person(joints)
            writer.write(render_rgbd(scene.client, cam)[0])
        writer.close()
        truth_world = np.array([scene.to_world(j) for j in poses])
        for lifting in liftings:
            source = VideoMotion(path, lifting=lifting)
            try:
                clip = source.clip
            except NoPersonError:  # nobody in any frame: no error to score, no frame found
                out[lifting]["found"].append(np.zeros(len(poses), bool))
                continue
            assert source.targets is not None  # read with the clip
            e3d = np.linalg.norm(root_relative(source.targets) - root_relative(truth_world), axis=-1) * 1000.0
            e3d = e3d[source.found & np.all(np.isfinite(e3d), axis=1)]
            first = int(np.argmax(source.found))  # the clip starts where the person is first seen
            got = in_place_joints(clip.angles)
            truth = in_place_joints(angles[first : first + len(clip)])
            e_clip = np.linalg.norm(root_relative(got) - root_relative(truth), axis=-1) * 1000.0
            out[lifting]["errors"].append(e3d)
            out[lifting]["clip_errors"].append(e_clip)
            out[lifting]["found"].append(source.found)
            out[lifting]["per_action"][action] = e3d
            out[lifting]["per_action_clip"][action] = e_clip
    for r in out.values():
        for key in ("errors", "clip_errors", "found"):
            r[key] = np.concatenate(r[key])
    return out


def report_video_row(r: dict, lifting: str) -> float:
    from hri_envs.perception.keypoints import EVALUATED_NAMES

    print(f"[video blazepose] lifting={lifting!r}:")
    for name, e in (("recovered 3D", r["errors"]), ("replayed clip", r["clip_errors"])):
        groups = {g: np.mean(e[:, [EVALUATED_NAMES.index(n) for n in names]]) for g, names in GROUPS.items()}
        print(
            f"[video blazepose] {name}, root-relative 3D error {e.mean():.1f} mm (median {np.median(e):.1f}); "
            + ", ".join(f"{g} {v:.1f}" for g, v in groups.items())
        )
    print(f"[video blazepose] frames with a person {r['found'].mean():.3f} (a frame without one holds the last pose)")
    for name, key in (("replayed clip", "per_action_clip"), ("recovered 3D", "per_action")):
        print(
            f"[video blazepose] {name} per action (mm; an action whose video shows nobody is left out): "
            + ", ".join(f"{a} {v.mean():.0f}" if v.size else f"{a} -" for a, v in r[key].items())
        )
    return float(r["clip_errors"].mean())


def tracking_reward(source: str, episodes: int, steps: int, **env_kwargs) -> tuple[float, float]:
    import gymnasium as gym

    from agents import RetargetAgent

    env = gym.make("hri_envs/PepperMimic-v0", observation_source=source, episode_steps=steps, **env_kwargs)
    agent = RetargetAgent(env)
    per_episode = []
    t0 = time.perf_counter()
    for ep in range(episodes):
        obs, _ = env.reset(seed=ep)
        rewards, done = [], False
        while not done:
            action, _ = agent.predict(obs)
            obs, r, term, trunc, _ = env.step(action)
            rewards.append(r)
            done = term or trunc
        per_episode.append(np.mean(rewards))
    env.close()
    return float(np.mean(per_episode)), time.perf_counter() - t0


def h36m_rows(scene, detectors, args) -> dict[str, dict]:
    """The Human3.6M closed loop per detector and, with BlazePose, the video row."""
    import tempfile

    from hri_envs.perception import PERCEPTION_DISTANCE

    segments = h36m_segments(args.h36m_frames, subject=args.subject)
    print(
        f"Human3.6M closed loop: subject {args.subject}, {len(segments)} actions x {args.h36m_frames} consecutive frames, "
        f"320 x 240 at {PERCEPTION_DISTANCE} m (BlazePose: the window its tracker looks at, full frames when lost)"
    )
    out: dict[str, dict] = {}
    for det in detectors:
        closed_loop(scene, segments[:1], det)  # warm up (graph start, first detection)
        out[det] = report_closed_loop(det, closed_loop(scene, segments, det))
        if args.profile and det == "blazepose":
            prof = cProfile.Profile()
            prof.enable()
            closed_loop(scene, segments[:3], det)
            prof.disable()
            pstats.Stats(prof).sort_stats("tottime").print_stats(12)
    if "blazepose" in detectors:
        n = args.video_frames or args.h36m_frames
        print(
            f"video row: the same S{args.subject} segments ({n} frames) as MP4s, {VIDEO_SIZE[0]} x {VIDEO_SIZE[1]}, camera "
            f"{VIDEO_CAMERA_BACK_M} m in front of the person at {VIDEO_CAMERA_HEIGHT_M} m, level; motion='video'"
        )
        with tempfile.TemporaryDirectory() as folder:
            rows = video_row(scene, h36m_segments(n, subject=args.subject), folder)
        for lifting, row in rows.items():
            mm = report_video_row(row, lifting)
            if lifting == "learned":  # the default
                out["blazepose"]["video_mm"] = mm
    return out


def simulated_rows(scene, poses) -> dict[str, dict]:
    """The generated frames through the clean and the noisy simulated detector."""
    from hri_envs.perception import SimulatedDetector
    from hri_envs.perception.keypoints import EVALUATED_NAMES

    results = {}
    for name, det in (("clean", SimulatedDetector.clean()), ("noisy", SimulatedDetector())):
        results[name] = r = run_pipeline(scene, poses, det)
        e = r["errors"]
        print(
            f"[{name}] MPJPE {np.nanmean(e):.1f} mm over the reconstructed joints (coverage "
            f"{np.isfinite(e).mean():.3f}; median {np.nanmedian(e):.1f}, 90th pct {np.nanpercentile(e, 90):.1f}); "
            f"the converted frame's FK: {np.nanmean(np.where(np.isfinite(e), r['fk_errors'], np.nan)):.1f} mm "
            f"over the same joints, {np.mean(r['fk_errors']):.1f} mm over all 14 (unseen ones held)"
        )
        print(
            f"[{name}] per joint (mm): " + ", ".join(f"{n} {v:.0f}" for n, v in zip(EVALUATED_NAMES, np.nanmean(e, 0)))
        )
    return results


def extras(scene, poses, args) -> None:
    """``--png``: one camera image with the detected keypoints; ``--profile``: the simulated path's cProfile."""
    from hri_envs.perception import SimulatedDetector

    if args.png:
        import imageio.v3 as iio

        from hri_envs.motion import in_place_joints, synthetic_clip
        from hri_envs.perception import SimulatedPerception, draw_keypoints, h36m_to_body25

        per = SimulatedPerception(scene, seed=0, roi_margin=None)
        res = per(in_place_joints(synthetic_clip("reaching", seed=0).angles)[60])
        uv, _ = per.camera.project(h36m_to_body25(res.truth_world))
        img = draw_keypoints(res.rgb, res.keypoints2d, truth_uv=uv)
        iio.imwrite(args.png, np.kron(img, np.ones((2, 2, 1), np.uint8)))
        print(f"saved {args.png} (keypoints of the noisy detector; white crosses: the true keypoints)")
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        run_pipeline(scene, poses[:60], SimulatedDetector())
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(15)


def reward_detector(name: str):
    """The env's ``detector`` keyword for a benchmark detector name: ``"clean"`` is the
    simulated detector without noise or dropouts (the camera path's ceiling)."""
    from hri_envs.perception import SimulatedDetector

    return SimulatedDetector.clean() if name == "clean" else name


def rewards(detectors, have_h36m: bool, args) -> None:
    """The retarget agent's reward on PepperMimic-v0 from mocap and through each detector
    (with ``--ceiling``, also through the clean simulated detector)."""
    names = list(detectors) + (["clean"] if args.ceiling else [])
    settings: list[tuple[str, dict, str]] = [("mocap", {}, "")] + [
        ("camera", {} if d == "simulated" else {"detector": reward_detector(d)}, d) for d in names
    ]
    h36m = (f"h36m S{args.subject}", {"motion": "h36m", "subjects": [args.subject]})
    motions = [("generated", {})] + ([h36m] if have_h36m else [])
    if args.episodes < 1:
        motions = []  # --episodes 0: no rewards
    for motion, mkw in motions:
        for source, kw, label in settings:
            reward, took = tracking_reward(source, args.episodes, args.episode_steps, **mkw, **kw)
            print(
                f"retarget agent on PepperMimic-v0 ({motion} motion), observation_source={source!r}"
                + (f" detector={label!r}" if source == "camera" else "")
                + f": mean reward {reward:.3f} ({args.episodes} episodes x {args.episode_steps} steps, "
                f"seeds 0..{args.episodes - 1}; {took:.1f} s)"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--stride", type=int, default=5, help="every n-th frame of each generated clip (200 frames)")
    parser.add_argument("--episodes", type=int, default=3, help="episodes per observation source for the reward")
    parser.add_argument("--episode-steps", type=int, default=100)
    parser.add_argument(
        "--video-frames", type=int, default=None, help="frames per action of the video row (default: --h36m-frames)"
    )
    parser.add_argument("--png", default=None, help="save one camera image with the detected keypoints drawn")
    parser.add_argument("--profile", action="store_true", help="print where a frame's time goes")
    parser.add_argument(
        "--detectors",
        default="simulated,blazepose",
        help="detectors for the Human3.6M closed loop and the rewards (comma-separated; 'none' skips it)",
    )
    parser.add_argument("--h36m-frames", type=int, default=100, help="frames per Human3.6M action segment")
    parser.add_argument(
        "--subject",
        type=int,
        default=11,
        help="the Human3.6M subject of the closed loop, the video row and the rewards (11: the validation subject; "
        "5, the test subject, for those who have it)",
    )
    parser.add_argument(
        "--ceiling", action="store_true", help="also the rewards through the simulated detector without noise"
    )
    args = parser.parse_args()
    detectors = [d for d in args.detectors.split(",") if d and d != "none"]
    have_h36m = bool(os.environ.get("HRI_H36M_DIR")) and os.path.isdir(os.environ.get("HRI_H36M_DIR", ""))
    check_subject(parser, args.subject, need_data=have_h36m)

    print(pin_to_one_core(), "| load average", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    from hri_envs.perception import PERCEPTION_CAMERA, PERCEPTION_DISTANCE, PERCEPTION_HEAD, SimulatedDetector
    from hri_envs.perception.pipeline import ROI_MARGIN
    from hri_envs.sim.scene import Scene

    scene = Scene(distance=PERCEPTION_DISTANCE)
    poses = frames(args.stride)
    run_pipeline(scene, poses[:5], SimulatedDetector.clean())  # warm up
    print(
        f"{len(poses)} frames, {PERCEPTION_CAMERA} at HeadPitch {PERCEPTION_HEAD[1]} rad, 320 x 240, "
        f"distance {PERCEPTION_DISTANCE} m"
    )
    results = simulated_rows(scene, poses)
    r = results["clean"]
    print(
        f"evaluated joints inside the image: {r['in_view'].mean():.3f} of joints, {r['in_view'].all(1).mean():.3f} "
        "of frames"
    )
    wall, cpu, rest, render = r["wall_ms"], r["cpu_ms"], r["rest_ms"], r["render_ms"]
    print(
        "latency per frame (ms), mean / median: "
        f"without render {rest.mean():.2f} / {np.median(rest):.2f} "
        f"(detect {r['parts']['detect']:.2f}, lift {r['parts']['lift']:.2f}, convert {r['parts']['convert']:.2f}); "
        f"render {render.mean():.2f} / {np.median(render):.2f}; "
        f"total wall {wall.mean():.2f} / {np.median(wall):.2f} = {1000.0 / wall.mean():.1f} frames/s; "
        f"total CPU {cpu.mean():.2f} = {1000.0 / cpu.mean():.1f} frames/s"
    )
    roi = run_pipeline(scene, poses[::2], SimulatedDetector.clean(), roi_margin=ROI_MARGIN)
    print(
        f"  rendering only the person's window (+{ROI_MARGIN} px, what the envs do; same frames): render "
        f"{roi['render_ms'].mean():.2f}, total wall {roi['wall_ms'].mean():.2f} = "
        f"{1000.0 / roi['wall_ms'].mean():.1f} frames/s, CPU {roi['cpu_ms'].mean():.2f} = "
        f"{1000.0 / roi['cpu_ms'].mean():.1f} frames/s"
    )
    extras(scene, poses, args)
    h36m: dict[str, dict] = {}
    if detectors and not have_h36m:
        print("HRI_H36M_DIR is not set: the Human3.6M closed loop is skipped")
    elif detectors:
        h36m = h36m_rows(scene, detectors, args)
    scene.close()
    rewards(detectors, have_h36m, args)
    print(
        f"frame_ms={wall.mean():.2f} mpjpe_mm_clean={np.nanmean(results['clean']['errors']):.1f} "
        f"mpjpe_mm_noisy={np.nanmean(results['noisy']['errors']):.1f}"
        + "".join(
            f" {d}_mpjpe_mm={v['mpjpe_mm']:.1f} {d}_fps={v['fps']:.1f} {d}_fps_no_render={v['fps_no_render']:.1f}"
            + (f" video_mpjpe_mm={v['video_mm']:.1f}" if "video_mm" in v else "")
            for d, v in h36m.items()
        )
    )


if __name__ == "__main__":
    main()

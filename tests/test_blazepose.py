"""The real detector (BlazePose, the ``pose`` extra): its BODY_25 mapping, a real photograph,
and the camera path on the rendered actor."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from hri_envs.perception.blazepose import (
    BLAZEPOSE_NAMES,
    BODY25_FROM_BLAZEPOSE,
    PoseExtraMissing,
    blazepose_to_body25,
    import_mediapipe,
)
from hri_envs.perception.keypoints import BODY25_NAMES, KP


def _needs_mediapipe():
    pytest.importorskip("mediapipe", reason="the 'pose' extra (mediapipe) is not installed")


def test_mapping_names_match_and_midpoints_are_openpose_s():
    rng = np.random.default_rng(0)
    pts, vis = rng.normal(size=(33, 3)), rng.uniform(0.2, 1.0, 33)
    out, conf = blazepose_to_body25(pts, vis)
    bp = {n: i for i, n in enumerate(BLAZEPOSE_NAMES)}
    # R -> R, L -> L by name, for every single-landmark keypoint
    side = {"R": "right_", "L": "left_"}
    renames = {"BigToe": "foot_index"}
    for kp, src in BODY25_FROM_BLAZEPOSE.items():
        name = BODY25_NAMES[kp]
        if len(src) == 1 and name[0] in side and name[1].isupper():
            part = renames.get(name[1:], name[1:].lower())
            assert src[0] == bp[side[name[0]] + part], name
            np.testing.assert_array_equal(out[kp], pts[src[0]])
    np.testing.assert_allclose(out[KP["Neck"]], 0.5 * (pts[11] + pts[12]))
    np.testing.assert_allclose(out[KP["MidHip"]], 0.5 * (pts[23] + pts[24]))
    assert conf[KP["Neck"]] == min(vis[11], vis[12]) and conf[KP["MidHip"]] == min(vis[23], vis[24])
    for name in ("LSmallToe", "RSmallToe"):  # BlazePose has none
        assert conf[KP[name]] == 0 and np.isnan(out[KP[name]]).all()
    assert np.count_nonzero(conf) == 23
    with pytest.raises(ValueError, match=r"\(\.\.\., 33, D\)"):
        blazepose_to_body25(pts[:25], vis[:25])


def test_without_the_extra_the_error_is_one_line_naming_it(monkeypatch):
    for name in [m for m in sys.modules if m == "mediapipe" or m.startswith("mediapipe.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "mediapipe", None)  # import mediapipe -> ImportError
    with pytest.raises(PoseExtraMissing) as err:
        import_mediapipe()
    msg = str(err.value)
    assert "\n" not in msg and "'pose'" in msg and ".[pose]" in msg
    from hri_envs.perception.pipeline import make_detector

    with pytest.raises(ImportError, match="pose"):
        make_detector("blazepose")


def test_unknown_detector_is_refused_by_name():
    from hri_envs.perception.pipeline import make_detector

    with pytest.raises(ValueError, match="detector='openpose'"):
        make_detector("openpose")
    with pytest.raises(TypeError, match="detect_image"):
        make_detector(object())


def test_a_real_photograph_the_astronaut():
    _needs_mediapipe()
    skdata = pytest.importorskip("skimage.data", reason="scikit-image (the 'pose' extra) is not installed")
    from hri_envs.perception.blazepose import BlazePoseDetector

    img = skdata.astronaut()  # 512 x 512, a woman facing the camera, cut off at the waist
    det = BlazePoseDetector(tracking=False)
    try:
        k = det.detect_image(img)
    finally:
        det.close()
    assert k.person
    lm = k.meta["blazepose"]
    y = lm.image[:, 1]
    shoulders, hips = y[[11, 12]], y[[23, 24]]
    # head above shoulders above hips (image rows grow downwards)
    assert y[0] < shoulders.min() - 50 and shoulders.max() < hips.min() - 100
    # she faces the camera: her left shoulder is on the image's right
    assert lm.image[11, 0] > lm.image[12, 0] + 100
    assert lm.world[11, 0] > lm.world[12, 0] + 0.2  # metres, x to the image's right
    assert lm.world[0, 1] < lm.world[11, 1] < lm.world[23, 1]  # world y points down
    # BODY_25 keypoints: nose and shoulders confidently found, R/L by the person's side
    for name in ("Nose", "Neck", "RShoulder", "LShoulder"):
        assert k.confidence[KP[name]] > 0.9, name
    assert k.xy[KP["LShoulder"], 0] > k.xy[KP["Neck"], 0] > k.xy[KP["RShoulder"], 0]


@pytest.mark.slow
def test_the_camera_path_with_blazepose_on_the_rendered_actor():
    """Closed loop: the actor rendered from Pepper's camera, BlazePose on the pixels, then
    the depth lifting and the conversion: the person is found and the trunk placed."""
    _needs_mediapipe()
    from hri_envs.motion import in_place_joints, synthetic_clip
    from hri_envs.perception import SimulatedPerception, reconstruction_errors
    from hri_envs.perception.keypoints import EVALUATED_NAMES
    from hri_envs.sim.scene import Scene

    scene = Scene(distance=2.0)
    try:
        per = SimulatedPerception(scene, detector="blazepose")
        assert per.roi_margin is None  # a real detector sees the whole frame
        poses = in_place_joints(synthetic_clip("waving", seed=0).angles[:40])
        per.reset()
        results = [per(j) for j in poses]
    finally:
        scene.close()
    assert np.mean([r.keypoints2d.person for r in results]) >= 0.9
    err = np.array([reconstruction_errors(r) for r in results]) * 1000.0
    trunk = [EVALUATED_NAMES.index(n) for n in ("MidHip", "Neck", "RShoulder", "LShoulder")]
    assert np.isfinite(err[:, trunk]).mean() > 0.8
    assert np.nanmedian(err[:, trunk]) < 100.0  # mm
    # the real detector's keypoints sit on the drawn person: within 20 px median of the truth
    from hri_envs.perception.keypoints import EVALUATED, h36m_to_body25

    r = results[-1]
    uv, _ = per.camera.project(h36m_to_body25(r.truth_world))
    idx = [i for i in EVALUATED if r.keypoints2d.confidence[i] > 0.3]
    assert len(idx) >= 8
    assert np.median(np.linalg.norm(r.keypoints2d.xy[idx] - uv[idx], axis=1)) < 20.0


@pytest.mark.slow
def test_blazepose_reads_the_dressed_actor_in_subject_11s_hardest_poses(h36m_dir):
    """Subject 11 bowing and crouching (the 30 frames of greeting, posing and purchases where
    the head is lowest) at the camera mode's framing: through the dressed actor the person is
    found in every frame and the arms are within 80 mm (31 when measured). The stick actor
    in its place was found in 0.87 of the frames and its arms were 150 mm off."""
    _needs_mediapipe()
    from hri_envs.motion import in_place_joints, skeleton as sk
    from hri_envs.motion.h36m import H36MDataset
    from hri_envs.perception import PERCEPTION_DISTANCE, SimulatedPerception, reconstruction_errors
    from hri_envs.perception.keypoints import EVALUATED_NAMES
    from hri_envs.sim.scene import Scene

    ds = H36MDataset(h36m_dir, subjects=[11], actions=["greeting", "posing", "purchases"])
    scene = Scene(distance=PERCEPTION_DISTANCE)
    try:
        per = SimulatedPerception(scene, detector="blazepose")
        results = []
        for key in sorted(k for k in ds.keys() if k[2] == 1):
            joints = in_place_joints(ds.clip(*key).angles)
            # the 30 frames where the head is lowest: the crouch of purchases, a bow in the others
            start = int(np.argmin(np.convolve(joints[:, sk.HEAD, 2], np.ones(30), mode="valid")))
            per.reset()
            results += [per(j) for j in joints[start : start + 30]]
    finally:
        scene.close()
    assert len(results) == 90
    assert np.mean([r.keypoints2d.person for r in results]) >= 0.98
    err = np.array([reconstruction_errors(r) for r in results]) * 1000.0
    arms = [EVALUATED_NAMES.index(n) for n in ("RElbow", "RWrist", "LElbow", "LWrist")]
    assert np.isfinite(err[:, arms]).mean() > 0.85
    assert np.nanmean(err[:, arms]) < 80.0, np.nanmean(err[:, arms])


@pytest.mark.slow
def test_the_fast_tracker_reads_what_mediapipe_s_graph_reads_in_less_time():
    """The landmark model run directly on the tracked region (LiteRT) against mediapipe's
    graph on the same rendered stream: the same person, landmarks within a couple of pixels
    (their regions drift apart a little frame to frame), visibilities alike, and at most
    0.8 of the graph's CPU time a frame (measured 0.4-0.55 on a quiet core)."""
    _needs_mediapipe()
    pytest.importorskip("ai_edge_litert", reason="ai-edge-litert (the 'pose' extra) is not installed")
    import time

    from hri_envs.motion import in_place_joints, synthetic_clip
    from hri_envs.perception import PERCEPTION_DISTANCE, SimulatedPerception
    from hri_envs.perception.blazepose import BlazePoseDetector
    from hri_envs.sim.scene import Scene

    scene = Scene(distance=PERCEPTION_DISTANCE)
    try:
        per = SimulatedPerception(scene, detector="simulated", roi_margin=None)
        images = [per(j).rgb for j in in_place_joints(synthetic_clip("waving", seed=0).angles[:40])]
    finally:
        scene.close()
    detectors = {fast: BlazePoseDetector(facing=None, fast=fast) for fast in (True, False)}
    out: dict[bool, list] = {True: [], False: []}
    cpu = {True: 0.0, False: 0.0}
    try:
        for fast, det in detectors.items():
            assert det.fast == fast
            det.landmarks(images[0])  # the stream's first frame: the graph finds the person
        for img in images[1:]:  # interleaved, so that whatever else runs weighs on both alike
            for fast, det in detectors.items():
                t0 = time.process_time()
                out[fast].append(det.landmarks(img))
                cpu[fast] += time.process_time() - t0
    finally:
        for det in detectors.values():
            det.close()
    assert all(lm is not None for lm in out[True] + out[False])
    px = np.array([np.linalg.norm(a.image - b.image, axis=1).mean() for a, b in zip(out[True], out[False])])
    vis = np.array([np.abs(a.visibility - b.visibility).mean() for a, b in zip(out[True], out[False])])
    assert px.mean() < 2.5, px.mean()
    assert vis.mean() < 0.05
    assert cpu[True] < 0.8 * cpu[False], (cpu[True], cpu[False])


def test_the_tracked_region_follows_the_alignment_points():
    """BlazePose's region from its hip-centre and full-body points: centred on the first, 2.5
    times their distance across, turned so the second is straight up in the crop."""
    from hri_envs.perception.blazepose_tracker import INPUT_SIZE, Region

    upright = Region.from_alignment(np.array([100.0, 200.0]), np.array([100.0, 120.0]))
    assert upright.size == pytest.approx(200.0) and upright.angle == pytest.approx(0.0)
    a = upright.affine()
    centre = a[:, :2] @ np.full(2, (INPUT_SIZE - 1) / 2) + a[:, 2]
    np.testing.assert_allclose(centre, (100.0, 200.0))
    top = a[:, :2] @ np.array([(INPUT_SIZE - 1) / 2, 0.0]) + a[:, 2]
    assert top[0] == pytest.approx(100.0) and top[1] < 200.0 - 99.0  # the crop's top is above
    lying = Region.from_alignment(np.array([100.0, 200.0]), np.array([180.0, 200.0]))  # head to the right
    assert abs(lying.angle) == pytest.approx(np.pi / 2)
    a = lying.affine()
    top = a[:, :2] @ np.array([(INPUT_SIZE - 1) / 2, 0.0]) + a[:, 2]
    assert top[0] > 199.0 and top[1] == pytest.approx(200.0)  # the crop's top is the body's head end

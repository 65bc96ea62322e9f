"""The video path's learned 2D -> 3D lifter: its inputs, its placement on the rays, the
shipped weights on subject 11, the numpy forward against torch's, and its training CLI."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from hri_envs.motion import in_place_joints, synthetic_clip
from hri_envs.perception.keypoints import NUM_KEYPOINTS, Keypoints2D, h36m_to_body25
from hri_envs.perception.lifter import (
    DEFAULT_WEIGHTS,
    LIFTER_KEYPOINTS,
    LifterFileError,
    VideoLifter,
    lifter_inputs,
    load_lifter,
    place_on_rays,
)

IDX = list(LIFTER_KEYPOINTS)


def _level_camera(distance: float = 3.0, height: float = 1.0, width: int = 640, height_px: int = 480):
    from hri_envs.perception.video import video_camera

    cam = video_camera(width, height_px)
    return cam, np.array([distance, 0.0, -height])  # the person's offset from the camera (suite frame)


def _facing_camera(joints_actor: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Actor-frame joints (facing +x) turned to face a camera at the origin looking along +x."""
    face = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    return joints_actor @ face.T + offset


def test_the_inputs_do_not_depend_on_where_or_how_large_the_body_is_in_the_image():
    rng = np.random.default_rng(0)
    rays = rng.normal(size=(14, 2)) * 0.1
    found = np.ones(14, bool)
    base = lifter_inputs(rays, found)
    np.testing.assert_allclose(lifter_inputs(rays * 2.5 + (0.3, -0.2), found), base, atol=1e-12)
    assert base.shape == (42,) and np.all(base[28:] == 1.0)
    rel = base[:28].reshape(14, 2)
    assert np.allclose(rel[LIFTER_KEYPOINTS.index(8)], 0.0)  # centred on the mid-hip
    assert np.sqrt(np.mean(np.sum(rel**2, axis=1))) == pytest.approx(1.0)  # unit size
    lost = found.copy()
    lost[[3, 9]] = False
    missing = lifter_inputs(np.where(lost[:, None], rays, np.nan), lost)
    assert np.all(missing[[6, 7, 18, 19]] == 0.0) and missing[28 + 3] == 0.0 and missing[28 + 9] == 0.0
    assert np.isfinite(lifter_inputs(np.full((14, 2), np.nan), np.zeros(14, bool))).all()  # nobody: zeros, no NaN


def test_placement_puts_a_known_body_where_its_rays_say():
    cam, offset = _level_camera()
    joints = _facing_camera(in_place_joints(synthetic_clip("waving", seed=0).angles[:1])[0], offset)
    points = h36m_to_body25(joints)[IDX]
    optical = cam.to_optical(points)
    rays = optical[:, :2] / optical[:, 2:]
    placed = place_on_rays(optical - optical[LIFTER_KEYPOINTS.index(8)], rays, np.ones(14, bool))
    assert np.abs(placed - optical).max() < 0.03  # first order in depth over distance (0.3 / 3 m)


def test_the_numpy_forward_is_the_trained_torch_network():
    torch = pytest.importorskip("torch")
    from predictors.lifter import build_model

    torch.manual_seed(0)
    model = build_model(hidden=32, residual=2, dropout=0.1).eval()
    from hri_envs.perception.lifter import LifterWeights

    weights = LifterWeights(tuple(model.layers()), 2, {})
    x = np.random.default_rng(1).normal(size=(5, 42))
    with torch.no_grad():
        expected = model(torch.as_tensor(x, dtype=torch.float32)).numpy()
    np.testing.assert_allclose(weights.forward(x), expected, atol=1e-5)


def test_the_shipped_lifter_on_subject_11_from_a_level_camera(h36m_dir):
    """Subject 11 (never trained on), a perfect detector, the video row's framing (3 m, 1 m
    high, level): the root-relative keypoints within 65 mm (the lifter file records its
    validation error over random cameras)."""
    from hri_envs.motion.h36m import H36MDataset

    lifter = VideoLifter()
    assert "Human3.6M" in lifter.weights.meta["licence"] and lifter.weights.meta["validation_mpjpe_mm"] < 70
    cam, offset = _level_camera()
    ds = H36MDataset(h36m_dir, subjects=[11], actions=["walking", "greeting", "sitting"])
    errors = []
    for key in sorted(k for k in ds.keys() if k[2] == 1):
        for joints_actor in in_place_joints(ds.clip(*key).angles[::20]):
            joints = _facing_camera(joints_actor, offset)
            uv, _ = cam.project(h36m_to_body25(joints))
            conf = np.zeros(NUM_KEYPOINTS)
            conf[IDX] = 0.9
            k3 = lifter(Keypoints2D(np.where(conf[:, None] > 0, uv, 0.0), conf), cam)
            truth = h36m_to_body25(joints)[IDX]
            got = k3.points[IDX]
            errors.append(
                np.linalg.norm(
                    (got - got[LIFTER_KEYPOINTS.index(8)]) - (truth - truth[LIFTER_KEYPOINTS.index(8)]), axis=1
                )
            )
    err = np.array(errors) * 1000.0
    assert len(err) > 50
    assert err.mean() < 65.0, err.mean()


def test_a_missing_or_foreign_lifter_file_is_one_line_naming_it(tmp_path):
    with pytest.raises(LifterFileError, match="no such lifter file") as exc:
        load_lifter(tmp_path / "none.npz")
    assert "\n" not in str(exc.value) and "none.npz" in str(exc.value)
    np.savez(tmp_path / "other.npz", meta=np.array('{"format": "something/1"}'))
    with pytest.raises(LifterFileError, match="not a lifter file"):
        load_lifter(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(LifterFileError, match="not a readable lifter file"):
        load_lifter(tmp_path / "junk.npz")
    assert DEFAULT_WEIGHTS.is_file()


def _cli(*args, env=None):
    return subprocess.run(
        [sys.executable, "-m", "predictors.lifter", *args], capture_output=True, text=True, timeout=300, env=env
    )


def test_the_training_cli_refuses_bad_arguments_in_one_line(tmp_path):
    out = _cli("--run-dir", str(tmp_path), "--epochs", "0")
    assert out.returncode == 2 and out.stderr.strip().count("\n") == 0
    assert "--epochs must be >= 1" in out.stderr and out.stderr.startswith("python -m predictors.lifter: error:")


@pytest.mark.slow
def test_training_writes_a_lifter_and_resumes(tmp_path, h36m_dir):
    import os

    env = dict(os.environ, HRI_H36M_DIR=str(h36m_dir), OMP_NUM_THREADS="1")
    run, out = tmp_path / "run", tmp_path / "lifter.npz"
    common = ["--run-dir", str(run), "--out", str(out), "--every", "40", "--hidden", "32", "--no-progress-bar"]
    first = _cli(*common, "--epochs", "1", env=env)
    assert first.returncode == 0, first.stderr
    assert out.is_file() and (run / "checkpoint.pt").is_file() and list((run / "tb").iterdir())
    again = _cli(*common, "--epochs", "2", env=env)
    assert again.returncode == 2 and "pass --resume" in again.stderr
    resumed = _cli(*common, "--epochs", "2", "--resume", env=env)
    assert resumed.returncode == 0, resumed.stderr
    assert "resumed from" in resumed.stdout and "epoch 2:" in resumed.stdout and "epoch 1:" not in resumed.stdout
    lifter = load_lifter(out)
    assert lifter.meta["epochs"] == 2 and lifter.meta["hidden"] == 32

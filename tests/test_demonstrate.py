"""``agents.demonstrate`` on the sim: trained models (read without unpickling, residual ones
with their base agent) and a video as the person (BlazePose, the side-by-side video, the
errors for what cannot be read)."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import numpy as np
import pytest

from agents import demonstrate, train as train_cli
from predictors.cli import UsageError

from hostile_models import plant

#: A tiny run of agents.train: a forecaster without weights, numpy motors, a few updates.
PREDICTOR = "constant_velocity"


def _restore_sigterm():
    previous = signal.getsignal(signal.SIGTERM)
    return lambda: signal.signal(signal.SIGTERM, previous)


def _demonstrate(argv: list[str]) -> dict:
    restore = _restore_sigterm()  # the demonstration turns SIGTERM into Ctrl-C
    try:
        return demonstrate.main(argv)
    finally:
        restore()


def _train(out: Path, *extra: str, learning_rate: float | None = None) -> Path:
    algo = {"n_steps": 32, "batch_size": 64, "n_epochs": 1}
    if learning_rate is not None:
        algo["learning_rate"] = learning_rate
    train_cli.main(
        [
            "--env",
            "hri_envs/PepperBlindMimic-v0",
            "--timesteps",
            "64",
            "--out",
            str(out),
            "--predictor",
            PREDICTOR,
            "--vec",
            "native",
            "--n-envs",
            "2",
            "--env-kwargs",
            json.dumps({"episode_steps": 20}),
            "--eval-freq",
            "0",
            "--checkpoint-freq",
            "0",
            "--no-progress-bar",
            "--algo-kwargs",
            json.dumps(algo),
            *extra,
        ]
    )
    return out


@pytest.fixture(scope="module")
def plain_run(tmp_path_factory):
    return _train(tmp_path_factory.mktemp("runs") / "plain")


@pytest.mark.slow
def test_a_trained_model_is_demonstrated_and_a_config_that_does_not_fit_is_one_line(plain_run, tmp_path, capsys):
    gif = tmp_path / "demo.gif"
    base = ["--robot", "sim", "--model", str(plain_run), "--duration", "0.4", "--blind-after", "0.2"]
    result = _demonstrate([*base, "--gif", str(gif)])
    assert result["steps"] == 10 and gif.is_file() and gif.stat().st_size > 0
    assert "steps=10" in capsys.readouterr().out
    # a config.json describing another observation than the weights': named, with the shapes
    other = tmp_path / "other"
    other.mkdir()
    (other / "model.zip").write_bytes((plain_run / "model.zip").read_bytes())
    config = json.loads((plain_run / "config.json").read_text())
    config["env_kwargs"]["history_len"] = 7
    (other / "config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match=r"config.json describes.*'history': \(7, "):
        _demonstrate(["--robot", "sim", "--model", str(other), "--duration", "0.4", "--gif", "none"])


def test_demonstrate_never_unpickles_a_model_file(plain_run, tmp_path):
    """--model reads the zip as agents.evaluate does: a pickled schedule is replaced by the
    run's own, any other pickled entry is refused in a sentence unless --trust-model-file."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text((plain_run / "config.json").read_text())
    (run / "model.zip").write_bytes((plain_run / "model.zip").read_bytes())
    marker = tmp_path / "code_ran"
    argv = ["--robot", "sim", "--model", str(run), "--duration", "0.2", "--blind-after", "0.1", "--gif", "none"]
    plant(run / "model.zip", "lr_schedule", marker)
    assert _demonstrate(argv)["steps"] == 5
    assert not marker.exists()
    plant(run / "model.zip", "something_else", marker)
    with pytest.raises(ValueError, match="refusing to load .*something_else.*--trust-model-file"):
        _demonstrate(argv)
    assert not marker.exists()
    _demonstrate([*argv, "--trust-model-file"])
    assert marker.exists()  # trusted: SB3 unpickled it, as it was told to


def test_a_residual_model_with_no_correction_plays_its_base_agent_exactly(tmp_path, capsys):
    """An untrained residual run (learning rate 0: the zero correction it starts with) gives
    the base agent's commands to the last bit, not its raw (zero) corrections."""
    run = _train(tmp_path / "zero", "--residual", "forecast_retarget", learning_rate=0.0)
    common = ["--robot", "sim", "--predictor", PREDICTOR, "--duration", "0.6", "--blind-after", "0.3", "--gif", "none"]
    _demonstrate([*common, "--model", str(run), "--record", str(tmp_path / "residual.npz")])
    assert "residual policy over forecast_retarget" in capsys.readouterr().out
    _demonstrate([*common, "--agent", "forecast_retarget", "--record", str(tmp_path / "script.npz")])
    residual, script = np.load(tmp_path / "residual.npz"), np.load(tmp_path / "script.npz")
    np.testing.assert_array_equal(residual["commanded"], script["commanded"])
    np.testing.assert_array_equal(residual["reward"], script["reward"])
    # and the corrections alone would have commanded something else (the zero action's pose)
    from hri_envs.envs.representation import action_to_angles

    zero = np.asarray(action_to_angles(np.zeros((1, 12)))).reshape(12)
    assert np.abs(script["commanded"] - zero).max() > 0.1


# ----------------------------------------------------------------------------- a video as the person
WARMUP = 50  # frames seen before step 0 (the forecasters' 50-frame window)
STEPS = 12


def _needs_pose():
    pytest.importorskip("cv2", reason="OpenCV (the 'pose' extra) is not installed")
    pytest.importorskip("mediapipe", reason="the 'pose' extra (mediapipe) is not installed")


def _write_video(path: Path, frames: int, blank=(), width=240, height=270) -> Path:
    """The generated 'waving' person rendered from the robot's side (no recording needed);
    frames in ``blank`` show the empty room."""
    from hri_envs.motion import in_place_joints, synthetic_clip
    from hri_envs.perception.video import VideoWriter
    from hri_envs.sim.scene import Scene

    joints = in_place_joints(synthetic_clip("waving", 0, duration=frames / 25 + 0.2).angles)
    scene = Scene(distance=2.0)
    writer = VideoWriter(path)
    try:
        for i in range(frames):
            scene.set_person(joints[i] if i not in blank else joints[i] + np.array([0.0, 0.0, -50.0]))
            writer.write(scene.render(2 * width, height)[:, width:])
    finally:
        writer.close()
        scene.close()
    return path


@pytest.fixture(scope="module")
def person_video(tmp_path_factory):
    _needs_pose()
    return _write_video(tmp_path_factory.mktemp("video") / "waving.mp4", WARMUP + STEPS, blank=(55, 56))


def _frames(path: Path) -> tuple[int, tuple[int, int]]:
    import cv2

    cap = cv2.VideoCapture(str(path))
    n, size = 0, (0, 0)
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        n, size = n + 1, (frame.shape[1], frame.shape[0])
    cap.release()
    return n, size


@pytest.mark.slow
def test_a_video_drives_pepper_and_the_side_by_side_video_is_written(person_video, tmp_path, capsys):
    out, rec = tmp_path / "side_by_side.mp4", tmp_path / "run.npz"
    argv = ["--robot", "sim", "--source", str(person_video), "--agent", "retarget", "--predictor", "none"]
    result = _demonstrate(
        [*argv, "--duration", "4", "--blind-after", "inf", "--out-video", str(out), "--record", str(rec)]
    )
    # the run ends with the video: one step a frame after the warmup, the two blank frames included
    assert result["steps"] == STEPS
    text = capsys.readouterr().out
    assert "waiting for a person" in text and f"wrote {out} ({STEPS} frames, 644x270)" in text
    # the input (240 x 270) beside Pepper's 480 x 320 render scaled to its height (405 x 270),
    # cut to an even width for the codec: 644 x 270
    assert _frames(out) == (STEPS, (644, 270))
    log = np.load(rec)
    commanded = log["commanded"]
    assert commanded.shape == (STEPS, 12)
    assert np.ptp(commanded, axis=0).max() > 0.05  # the robot moved with the waving arm
    assert not (tmp_path / "demonstrate.gif").exists()


@pytest.mark.slow
def test_a_frame_without_a_person_is_not_seen_and_a_video_without_anyone_is_an_error(person_video, tmp_path):
    from agents.demo_backends import VideoSourcePerson
    from hri_envs.perception.video import NoPersonError

    person = VideoSourcePerson(person_video)
    try:
        seen = [person.read() is not None for _ in range(WARMUP + STEPS)]
        assert person.ended and person.read() is None
    finally:
        person.close()
    assert not seen[55] and not seen[56] and sum(seen) == WARMUP + STEPS - 2
    empty = _write_video(tmp_path / "empty.mp4", 6, blank=range(6))
    with pytest.raises(NoPersonError, match=r"no person found in any of the 6 frames of video '.*empty.mp4'"):
        _demonstrate(["--robot", "sim", "--source", str(empty), "--agent", "retarget", "--gif", "none"])


@pytest.mark.slow
def test_sources_that_cannot_be_read_are_one_line_errors(tmp_path):
    import subprocess
    import sys

    from hri_envs.perception.video import VideoSourceError

    _needs_pose()
    base = ["--robot", "sim", "--agent", "retarget", "--predictor", "none", "--gif", "none"]
    with pytest.raises(UsageError, match="--source .*nothere.mp4: no such video file"):
        _demonstrate([*base, "--source", str(tmp_path / "nothere.mp4")])
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"not a video at all" * 100)
    with pytest.raises(VideoSourceError, match="cannot open video .*garbage.mp4"):
        _demonstrate([*base, "--source", str(garbage)])
    with pytest.raises(VideoSourceError, match="no webcam at index 97"):
        _demonstrate([*base, "--source", "97"])
    with pytest.raises(UsageError, match="--out-video shows the input image"):
        _demonstrate([*base, "--out-video", str(tmp_path / "x.mp4")])
    with pytest.raises(UsageError, match="seen by --detector blazepose"):
        _demonstrate([*base, "--source", str(garbage), "--detector", "openpose"])
    # through the command line: one line on stderr, exit code 2
    proc = subprocess.run(
        [sys.executable, "-m", "agents.demonstrate", *base, "--source", str(garbage)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("agents.demonstrate: error: cannot open video")
    assert "Traceback" not in proc.stderr

"""The trajectory-space forecaster dct_mlp: DCT, network, training CLI, shipped weights, envs."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from hri_envs.motion import normalization_stats  # noqa: E402
from predictors.architectures import architecture, frame_velocity_loss  # noqa: E402
from predictors.checkpoint import load_checkpoint  # noqa: E402
from predictors.cli import UsageError  # noqa: E402
from predictors.dct_mlp.model import DCTMLPNetwork, MotionAttention, dct_matrix  # noqa: E402
from predictors.motion_gan.forecaster import GeneratorForecaster  # noqa: E402
from predictors.train import Trainer  # noqa: E402
from predictors.trained import WEIGHTS_DIR, default_weights  # noqa: E402
from predictors.windows import make_batch  # noqa: E402

torch.set_num_threads(1)
ARCH = architecture("dct_mlp")


def _windows(n=4, seed=0, length=75):
    rng = np.random.default_rng(seed)
    t = np.arange(length)[None, :, None] / 25.0
    w = 0.3 * np.sin(2 * np.pi * rng.uniform(0.3, 1.5, (n, 1, 99)) * t + rng.uniform(0, 6.3, (n, 1, 99)))
    w[..., [0, 1, 2, 10, 20]] = 0.0
    return w.astype(np.float32)


@pytest.fixture(scope="module")
def stats():
    return normalization_stats([_windows(8, 1).reshape(-1, 99)])


def _tiny(**kw):
    return ARCH.get_config("small", **{"blocks": 4, "batch_size": 8, **kw})


def test_dct_matrix_is_orthonormal_and_a_constant_has_one_coefficient():
    c = dct_matrix(50).double()
    assert torch.allclose(c @ c.T, torch.eye(50, dtype=torch.float64), atol=1e-6)
    coeff = c @ torch.full((50,), 2.0, dtype=torch.float64)
    assert coeff[0].item() == pytest.approx(2.0 * np.sqrt(50), rel=1e-6)
    assert coeff[1:].abs().max().item() < 1e-5


@pytest.mark.parametrize("attention", [False, True])
def test_untrained_network_predicts_the_last_frame(attention):
    net = DCTMLPNetwork(12, _tiny(attention=attention))
    x = torch.randn(3, 50, 12)
    y = net(x[:, :-1], x[:, -1], None, 25)
    assert y.shape == (3, 25, 12)
    assert (y - x[:, -1:]).abs().max().item() < 1e-4


def test_short_history_is_padded_with_its_first_frame():
    net = DCTMLPNetwork(6, _tiny())
    for p in net.parameters():
        p.data.normal_(0, 0.1)
    x = torch.randn(2, 20, 6)
    padded = torch.cat([x[:, :1].expand(-1, 30, -1), x], dim=1)
    assert torch.allclose(net.step(x), net.step(padded), atol=1e-6)


def test_long_horizon_feeds_back_chunks_of_the_native_horizon():
    net = DCTMLPNetwork(6, _tiny(output_len=10))
    for p in net.parameters():
        p.data.normal_(0, 0.05)
    x = torch.randn(2, 50, 6)
    with torch.no_grad():
        long = net.rollout(x, 25)
        first = net.step(x)
        second = net.step(torch.cat([x, first], 1))
    assert long.shape == (2, 25, 6)
    assert torch.allclose(long[:, :10], first, atol=1e-6)
    assert torch.allclose(long[:, 10:20], second, atol=1e-6)


def test_motion_attention_returns_the_common_continuation_of_a_ramp():
    # x_t = t * v: every sub-sequence continues by the same displacements, whatever the weights
    att = MotionAttention(4, key_len=5, output_len=7, attention_dim=16)
    v = torch.tensor([0.1, -0.2, 0.3, 0.05])
    x = (torch.arange(30, dtype=torch.float32)[:, None] * v)[None]
    out = att(x)
    expected = torch.arange(1, 8, dtype=torch.float32)[:, None] * v
    assert out.shape == (1, 7, 4)
    assert torch.allclose(out[0], expected, atol=1e-5)


@pytest.mark.parametrize("attention", [False, True])
def test_traced_core_equals_the_network(stats, attention):
    net = DCTMLPNetwork(len(stats.used), _tiny(attention=attention))
    for p in net.parameters():
        p.data.normal_(0, 0.05)
    traced = net.traced_core()
    for batch in (1, 5):
        x = torch.randn(batch, 50, len(stats.used))
        assert torch.allclose(traced(x), net.core(x), atol=1e-5)


def test_loss_is_per_frame_norms_plus_velocity():
    last = torch.zeros(1, 2)
    target = torch.zeros(1, 2, 2)
    pred = torch.tensor([[[3.0, 4.0], [3.0, 4.0]]])  # error norm 5 at both frames; velocity error 5 then 0
    assert frame_velocity_loss(pred, target, last, _tiny()).item() == pytest.approx(5.0 + 2.5)
    assert frame_velocity_loss(pred, target, last, _tiny(velocity_weight=0.0)).item() == pytest.approx(5.0)


def test_training_steps_fit_a_batch(stats):
    trainer = Trainer("dct_mlp", _tiny(lr=3e-3), len(stats.used), seed=0)
    assert trainer.discriminator is None
    batch = make_batch(_windows(8, 2), stats)
    first = trainer.step(batch)["l2"]
    for _ in range(150):
        last = trainer.step(batch)["l2"]
    assert last < 0.5 * first, (first, last)


def test_adversarial_option_builds_a_discriminator(stats):
    trainer = Trainer("dct_mlp", _tiny(adv_weight=0.01, adv_horizon=10), len(stats.used), seed=0)
    assert trainer.discriminator is not None
    seen = []
    trainer.discriminator.register_forward_hook(lambda mod, inp, out: seen.append(inp[0].shape[1]))
    out = trainer.step(make_batch(_windows(8, 2), stats))
    assert np.isfinite(out["d_loss"]) and np.isfinite(out["adv"])
    assert seen and set(seen) == {10}  # it judges the first adv_horizon predicted frames
    with pytest.raises(ValueError, match="adv_horizon must be in"):
        _tiny(adv_horizon=40)


def test_long_horizon_discriminator_judges_the_fed_back_rollout(stats):
    """With 4-s training windows the generator rolls out 100 frames (its 25-frame chunks fed
    back), the discriminator reads every second one, and the supervised loss stays on the first
    25: the L2 twin (no adversarial term) on the same windows has the same loss."""

    cfg = dict(adv_horizon=100, target_len=100, adv_stride=2)
    adv = Trainer("dct_mlp", _tiny(adv_weight=0.5, **cfg), len(stats.used), seed=0)
    twin = Trainer("dct_mlp", _tiny(target_len=100), len(stats.used), seed=0)
    twin.generator.load_state_dict(adv.generator.state_dict())
    seen, horizons = [], []
    adv.discriminator.register_forward_hook(lambda mod, inp, out: seen.append(inp[0].shape[1]))
    forward = adv.generator.forward
    adv.generator.forward = lambda *a: horizons.append(a[3]) or forward(*a)
    batch = make_batch(_windows(8, 3, length=150), stats)
    assert batch.targets.shape[1] == 100
    out_adv, out_twin = adv.step(batch), twin.step(batch)
    assert horizons == [100] and set(seen) == {50}
    assert out_adv["l2"] == pytest.approx(out_twin["l2"], rel=1e-6)  # the same 25-frame loss before the step
    assert np.isfinite(out_adv["adv"]) and out_adv["g_loss"] > out_adv["l2"]
    # the adversarial gradient reaches the generator: after one step the two generators differ
    diff = max(float((a - b).abs().max()) for a, b in zip(adv.generator.parameters(), twin.generator.parameters()))
    assert diff > 0
    for bad, match in (
        (dict(target_len=101), "target_len must be in"),
        (dict(adv_horizon=60), "adv_horizon must be in"),
        (dict(adv_horizon=20, adv_stride=21), "adv_stride must be in"),
    ):
        with pytest.raises(ValueError, match=match):
            _tiny(**bad)


def test_cli_long_windows_only_for_dct_mlp(tmp_path):
    from predictors.train import main

    with pytest.raises(UsageError, match="--adv-horizon: only --model dct_mlp"):
        main(["--model", "motion_gan", "--out", str(tmp_path / "x"), "--adv-horizon", "100"])


@pytest.mark.slow
def test_cli_trains_resumes_and_the_checkpoint_loads_as_a_forecaster(h36m_dir, tmp_path):
    import predictors
    from predictors.train import main

    common = [
        "--model",
        "dct_mlp",
        "--data-dir",
        str(h36m_dir),
        "--val-every",
        "2",
        "--ckpt-every",
        "2",
        "--no-final-eval",
        "--device",
        "cpu",
        "--threads",
        "1",
    ]
    assert main(common + ["--out", str(tmp_path / "a"), "--iterations", "4"]) == 0
    assert main(common + ["--out", str(tmp_path / "b"), "--iterations", "2"]) == 0
    assert main(common + ["--out", str(tmp_path / "b"), "--iterations", "4", "--resume"]) == 0
    a, b = (load_checkpoint(tmp_path / d / "checkpoint.pt") for d in "ab")
    assert a["model"] == "dct_mlp" and a["iteration"] == b["iteration"] == 4
    for k in a["generator"]:
        assert torch.equal(a["generator"][k], b["generator"][k]), k
    with pytest.raises(UsageError, match="--config"):
        main(common + ["--out", str(tmp_path / "c"), "--iterations", "2", "--config", "paper"])
    records = [json.loads(line) for line in (tmp_path / "b" / "val.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in records] == [2, 4]
    fc = predictors.make("dct_mlp", checkpoint=tmp_path / "b" / "best.pt")
    hist = _windows(2, 5)[:, :50]
    out = fc.predict(hist, 100, actions=["walking", None])
    assert out.shape == (2, 100, 99) and np.all(np.isfinite(out))
    eager = GeneratorForecaster(fc.generator, fc.stats, streaming="window", use_labels=False).predict(hist, 100)
    np.testing.assert_allclose(out, eager, atol=1e-5)
    fc.reset(2)
    fc.observe(hist)
    np.testing.assert_allclose(fc.forecast(25), out[:, :25], atol=1e-5)


def _shipped():
    # the weights are tracked files of the package: their absence is a packaging break, not a skip
    path = WEIGHTS_DIR / "dct_mlp.pt"
    assert path.is_file(), f"{path} is missing: the shipped dct_mlp weights did not make it into the package"
    return path


@pytest.mark.slow
def test_shipped_weights_load_by_name_and_entry_point():
    import subprocess
    import sys

    path = _shipped()
    assert path.stat().st_size < 10 * 2**20
    data = load_checkpoint(path)
    assert data["model"] == "dct_mlp" and "opt_g" not in data
    notice = (WEIGHTS_DIR / "LICENSE-NOTICE.md").read_text()
    assert "dct_mlp.pt" in notice and "non-commercial" in notice
    # a fresh interpreter that never imports predictors resolves the name through the entry point
    code = (
        "import numpy as np; from hri_envs.forecasting import make; f = make('dct_mlp'); "
        "print(f.predict(np.zeros((1, 50, 99), np.float32), 25).shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "(1, 25, 99)" in out.stdout


@pytest.mark.parametrize(
    "env_id", ["hri_envs/PepperMimic-v0", "hri_envs/PepperAnticipate-v0", "hri_envs/PepperBlindMimic-v0"]
)
def test_envs_run_with_the_shipped_forecaster(env_id):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    _shipped()
    env = gym.make(env_id, predictor="dct_mlp", episode_steps=20)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        if term or trunc:
            break
    env.close()


@pytest.mark.slow
def test_shipped_weights_beat_residual_sup_and_zero_velocity_on_s11(h36m_dir):
    from predictors.evaluate import evaluate, paired_difference

    _shipped()
    horizons = (80, 160, 320, 400, 560, 1000)
    # 64 windows per action: on the protocol's 8 one action's mean moves by a few hundredths
    ours = evaluate("dct_mlp", h36m_dir, subject=11, actions="all", num_windows=64)
    for reference in ("zero_velocity", "residual_sup"):
        ref = evaluate(reference, h36m_dir, subject=11, actions="all", num_windows=64)
        d = paired_difference(ref, ours, horizons)["per_horizon"]
        for ms in horizons:
            diff, se = d[ms]
            assert diff + 2 * se < 0, (reference, ms, diff, se)


def _train_cmd(h36m_dir, out, iterations, *extra):
    import sys

    return [
        sys.executable,
        "-m",
        "predictors.train",
        "--model",
        "dct_mlp",
        "--data-dir",
        str(h36m_dir),
        "--out",
        str(out),
        "--iterations",
        str(iterations),
        "--threads",
        "1",
        "--no-final-eval",
        "--val-windows",
        "1",
        *extra,
    ]


@pytest.mark.slow
def test_cli_sigint_writes_a_checkpoint_and_resume_never_restarts_silently(h36m_dir, tmp_path):
    import signal
    import subprocess
    import time

    from predictors.train import main

    out = tmp_path / "run"
    proc = subprocess.Popen(
        _train_cmd(h36m_dir, out, 100000, "--ckpt-every", "0", "--val-every", "5"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while time.time() < deadline and not (out / "val.jsonl").exists():
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr[-2000:]
    assert "stopped by signal" in stderr and "--resume" in stderr
    ckpt = load_checkpoint(out / "checkpoint.pt")
    assert 5 <= ckpt["iteration"] < 100000
    assert not list(out.glob("*.tmp*"))
    # a leftover temporary file of a killed writer is cleaned; records past the checkpoint are dropped
    (out / "checkpoint.pt.tmp12345").write_bytes(b"partial")
    with open(out / "val.jsonl", "a") as fh:
        fh.write(json.dumps({"iteration": ckpt["iteration"] + 1000, "score_80_400": 0.0}) + "\n")
    best_before = load_checkpoint(out / "best.pt")["best"]
    common = [
        "--model",
        "dct_mlp",
        "--data-dir",
        str(h36m_dir),
        "--out",
        str(out),
        "--threads",
        "1",
        "--no-final-eval",
        "--val-windows",
        "1",
        "--val-every",
        "5",
        "--ckpt-every",
        "0",
    ]
    assert main(common + ["--iterations", str(ckpt["iteration"] + 2), "--resume"]) == 0
    assert not (out / "checkpoint.pt.tmp12345").exists()
    iterations = [json.loads(line)["iteration"] for line in (out / "val.jsonl").read_text().splitlines()]
    assert iterations == sorted(set(iterations)) and max(iterations) == ckpt["iteration"] + 2
    assert load_checkpoint(out / "best.pt")["best"]["score"] <= best_before["score"]
    assert load_checkpoint(out / "checkpoint.pt")["iteration"] == ckpt["iteration"] + 2  # --ckpt-every 0: at the end
    # without its checkpoint, --resume is an error, and a fresh run refuses the directory
    (out / "checkpoint.pt").unlink()
    with pytest.raises(UsageError, match="--resume: no checkpoint at .*not restarting over them"):
        main(common + ["--iterations", "10", "--resume"])
    with pytest.raises(UsageError, match="already holds a run \\(best.pt, val.jsonl\\)"):
        main(common + ["--iterations", "10"])


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--iterations", "0"], "--iterations must be >= 1, got 0"),
        (["--iterations", "-3"], "--iterations must be >= 1, got -3"),
        (["--lr", "-1"], "--lr must be a positive number, got -1.0"),
        (["--ckpt-every", "-1"], "--ckpt-every must be >= 0"),
        (["--val-subject", "5"], "--val-subject 5: .*validate on another subject, e.g. --val-subject 11"),
    ],
)
def test_cli_bad_arguments_are_one_line(h36m_dir, tmp_path, extra, words):
    from predictors.train import main

    args = ["--model", "dct_mlp", "--data-dir", str(h36m_dir), "--out", str(tmp_path / "r"), "--iterations", "2"]
    with pytest.raises(UsageError, match=words):
        main(args + extra)


def test_cli_resume_with_another_model_or_config_is_one_line(h36m_dir, tmp_path):
    from predictors.train import main

    common = [
        "--data-dir",
        str(h36m_dir),
        "--out",
        str(tmp_path / "r"),
        "--val-every",
        "0",
        "--no-final-eval",
        "--threads",
        "1",
    ]
    assert main(["--model", "dct_mlp", "--iterations", "1"] + common) == 0
    with pytest.raises(UsageError, match="holds a 'dct_mlp' run, not --model residual_sup"):
        main(["--model", "residual_sup", "--iterations", "2", "--resume"] + common)
    with pytest.raises(UsageError, match="another configuration .*attention"):
        main(["--model", "dct_mlp", "--config", "attention", "--iterations", "2", "--resume"] + common)


def _run_with_a_signal_at_the_end(h36m_dir, out, patch: str, *extra, timeout=240):
    """``predictors.train`` in a subprocess whose own code sends it a signal at a chosen point of
    the run's end (``patch``: Python run before ``main``), so the signal lands exactly there."""
    import subprocess
    import sys

    argv = _train_cmd(h36m_dir, out, 3, "--val-every", "0", "--ckpt-every", "0", *extra)[3:]
    code = (
        "import os, signal, sys\n"
        "import torch\n"
        "import predictors.training_run as tr\n"
        f"{patch}\n"
        "from predictors.train import main\n"
        f"sys.exit(main({argv!r}))\n"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_cli_ctrl_c_during_the_final_validation_writes_the_checkpoint_and_resume_finishes(h36m_dir, tmp_path):
    out = tmp_path / "run"
    patch = (
        "real = tr.TrainingRun.validate\n"
        "def validate(self):\n"
        "    os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C at 3/3, as the final validation starts\n"
        "    real(self)\n"
        "tr.TrainingRun.validate = validate\n"
    )
    proc = _run_with_a_signal_at_the_end(h36m_dir, out, patch)
    assert proc.returncode == 130, proc.stderr[-3000:]
    assert "stopped by signal 2 at iteration 3" in proc.stderr and "Traceback" not in proc.stderr
    assert load_checkpoint(out / "checkpoint.pt")["iteration"] == 3
    assert not list(out.glob("*.tmp*"))
    # the resumed run has nothing left to train: it keeps the validation and runs the final evaluation
    from predictors.train import main

    argv = _train_cmd(h36m_dir, out, 3, "--val-every", "0", "--ckpt-every", "0", "--resume")[3:]
    argv.remove("--no-final-eval")
    assert main(argv) == 0
    records = [json.loads(line) for line in (out / "val.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in records] == [3]
    final = json.loads((out / "final_eval.json").read_text())
    # dct_mlp reads no action label: one table, not two identical ones
    assert "no_labels" in final and "labels" not in final and final["iterations"] == 3


@pytest.mark.slow
def test_cli_sigterm_during_the_final_save_leaves_a_whole_checkpoint_and_no_temporary(h36m_dir, tmp_path):
    out = tmp_path / "run"
    patch = (
        "real_fsync = os.fsync\n"
        "def fsync(fd):\n"
        "    real_fsync(fd)\n"
        "    if 'checkpoint.pt.tmp' in os.readlink(f'/proc/self/fd/{fd}'):\n"
        "        os.kill(os.getpid(), signal.SIGTERM)  # between the temporary's write and its rename\n"
        "os.fsync = fsync\n"
    )
    proc = _run_with_a_signal_at_the_end(h36m_dir, out, patch)
    assert proc.returncode == 130, (proc.returncode, proc.stderr[-3000:])
    assert "stopped by signal 15 at iteration 3" in proc.stderr
    assert load_checkpoint(out / "checkpoint.pt")["iteration"] == 3
    assert sorted(p.name for p in out.iterdir() if ".tmp" in p.name) == []


@pytest.mark.slow
def test_cli_overwrite_replaces_a_run_and_excludes_resume(h36m_dir, tmp_path):
    from predictors.train import main

    out = tmp_path / "run"
    argv = _train_cmd(h36m_dir, out, 2, "--val-every", "0", "--ckpt-every", "0")[3:]
    assert main(argv) == 0
    (out / "checkpoint.pt.tmp999").write_bytes(b"partial")
    with pytest.raises(UsageError, match="exists; pass --resume to continue it, --overwrite to replace it"):
        main(argv)
    with pytest.raises(UsageError, match="--resume and --overwrite exclude each other"):
        main(argv + ["--resume", "--overwrite"])
    (out / "checkpoint.pt").unlink()
    with pytest.raises(UsageError, match="already holds a run .*pass --overwrite"):
        main(argv)
    argv[argv.index("--iterations") + 1] = "1"
    assert main(argv + ["--overwrite"]) == 0
    assert load_checkpoint(out / "checkpoint.pt")["iteration"] == 1
    assert [json.loads(line)["iteration"] for line in (out / "val.jsonl").read_text().splitlines()] == [1]
    assert not list(out.glob("*.tmp*"))


@pytest.mark.slow
def test_position_space_training_and_forecaster(h36m_dir, tmp_path):
    """--config positions trains on the 66 body-frame coordinates, validates by MPJPE, and its
    checkpoint is a position-space forecaster (dct_mlp_3d), refused by the exp-map loader."""
    import predictors
    from hri_envs.forecasting import forecaster_space
    from hri_envs.motion import H36MDataset
    from hri_envs.motion.positions import body_frame_positions
    from predictors.checkpoint import CheckpointError
    from predictors.train import main

    out = tmp_path / "pos"
    args = ["--model", "dct_mlp", "--config", "positions", "--data-dir", str(h36m_dir), "--out", str(out)]
    args += ["--iterations", "3", "--val-every", "3", "--val-windows", "4", "--no-final-eval", "--threads", "1"]
    args += ["--lr", "1e-6"]  # three small steps from the zero-velocity start
    assert main(args) == 0
    record = json.loads((out / "val.jsonl").read_text().splitlines()[-1])
    assert record["metric"] == "mpjpe" and record["val_windows"] == 4
    assert 5.0 < record["score_80_400"] < 500.0  # millimetres, not radians
    assert "score_nolabel_80_400" in record  # one table: the model reads no label
    ckpt = load_checkpoint(out / "checkpoint.pt")
    assert ckpt["config"]["space"] == "positions" and ckpt["config"]["lr_schedule"] == "cosine"
    assert len(ckpt["stats"]["used"]) == 66
    fc = predictors.make("dct_mlp_3d", checkpoint=out / "best.pt")
    assert forecaster_space(fc) == "positions"
    clip = H36MDataset(h36m_dir, subjects=[11], actions=["walking"]).array(11, "walking", 1)[::2][:60]
    history = body_frame_positions(clip[None, :50]).astype(np.float32)
    pred = fc.predict(history, 25)
    assert pred.shape == (1, 25, 32, 3) and np.all(np.isfinite(pred))
    # three small steps from a zero-velocity start: still within a few cm of the last frame
    assert np.abs(pred[0, 0] - history[0, -1]).max() < 0.1
    with pytest.raises(CheckpointError, match="dct_mlp_3d"):
        predictors.make("dct_mlp", checkpoint=out / "best.pt")
    with pytest.raises(CheckpointError, match="space 'expmap'"):
        predictors.make("dct_mlp_3d", checkpoint=default_weights("dct_mlp"))


def test_cosine_schedule_and_time_reversal():
    from predictors.dct_mlp.model import get_config
    from predictors.trainer import Trainer

    cfg = get_config("positions", lr_iterations=100, blocks=2)
    tr = Trainer("dct_mlp", cfg, 66)
    lrs = []
    for it in (0, 50, 100, 200):
        tr.iteration = it
        lrs.append(tr.lr())
    np.testing.assert_allclose(lrs, [1e-3, 0.5 * (1e-3 + 1e-5), 1e-5, 1e-5])
    with pytest.raises(ValueError, match="lr_schedule"):
        get_config("positions", lr_schedule="linear")
    with pytest.raises(ValueError, match="time_reversal"):
        get_config("positions", time_reversal=1.5)


def test_cli_trains_on_one_thread_unless_told(h36m_dir, tmp_path):
    from predictors.train import main

    before = torch.get_num_threads()
    torch.set_num_threads(2)  # what torch picks by itself on a 2-core machine
    try:
        argv = _train_cmd(h36m_dir, tmp_path / "r", 1, "--val-every", "0")[3:]
        i = argv.index("--threads")
        del argv[i : i + 2]
        assert main(argv) == 0
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_a_missing_weights_file_fails_the_test_instead_of_skipping_it(monkeypatch, tmp_path):
    import sys

    monkeypatch.setattr(sys.modules[__name__], "WEIGHTS_DIR", tmp_path)
    with pytest.raises(AssertionError, match="dct_mlp.pt is missing"):
        _shipped()


@pytest.mark.slow
def test_shipped_3d_weights_beat_dct_mlp_and_zero_velocity_in_mpjpe(h36m_dir):
    """The shipped position-space model against the exp-map dct_mlp and zero-velocity, paired on
    the 3D protocol's first 64 windows per action, at every horizon."""
    import predictors
    from hri_envs.forecasting import forecaster_space
    from predictors.evaluate import evaluate, paired_difference
    from predictors.trained import default_weights

    assert default_weights("dct_mlp_3d").is_file(), "the tracked dct_mlp_3d weights are missing"
    fc = predictors.make("dct_mlp_3d")
    assert forecaster_space(fc) == "positions" and fc.config.space == "positions"
    horizons = (80, 160, 320, 400, 560, 1000)
    ours = evaluate(fc, h36m_dir, subject=11, actions="all", num_windows=64, metric="mpjpe")
    for reference, beaten in (("zero_velocity", horizons), ("dct_mlp", (80, 160, 320, 400, 560))):
        ref = evaluate(reference, h36m_dir, subject=11, actions="all", num_windows=64, metric="mpjpe")
        d = paired_difference(ref, ours, horizons)["per_horizon"]
        for ms in beaten:
            diff, se = d[ms]
            assert diff + 2 * se < 0, (reference, ms, diff, se)

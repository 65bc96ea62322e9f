"""The motion-GAN predictor: training step, checkpoints, streaming, shipped weights, bad input."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from hri_envs.motion import normalization_stats  # noqa: E402
from predictors.checkpoint import CheckpointError, load_checkpoint, save_checkpoint  # noqa: E402
from predictors.cli import UsageError  # noqa: E402
from predictors.motion_gan.forecaster import GeneratorForecaster, MotionGAN  # noqa: E402
from predictors.motion_gan.model import build_generator, get_config  # noqa: E402
from predictors.train import Trainer  # noqa: E402
from predictors.trained import WEIGHTS_DIR, load_generator  # noqa: E402
from predictors.windows import make_batch  # noqa: E402

torch.set_num_threads(1)


def _windows(n=4, seed=0):
    """Smooth random (n, 75, 99) exp-map windows with a few constant columns."""
    rng = np.random.default_rng(seed)
    t = np.arange(75)[None, :, None] / 25.0
    freq = rng.uniform(0.3, 1.5, (n, 1, 99))
    phase = rng.uniform(0, 2 * np.pi, (n, 1, 99))
    w = 0.3 * np.sin(2 * np.pi * freq * t + phase) + rng.normal(0, 0.01, (n, 75, 99))
    w[..., [0, 1, 2, 10, 20]] = 0.0
    return w.astype(np.float32)


@pytest.fixture(scope="module")
def stats():
    return normalization_stats([_windows(8, 1).reshape(-1, 99)])


def _tiny(model="motion_gan", **kw):
    return get_config("small", model, **{"hidden": 32, "disc_hidden": 16, **kw})


def _batch(stats, n=4, seed=0):
    return make_batch(_windows(n, seed), stats, ["walking", "eating", None, "smoking"][:n])


@pytest.mark.slow
def test_overfits_one_batch(stats):
    cfg = _tiny("residual_sup", label_dropout=0.0, lr=0.01)
    tr = Trainer("residual_sup", cfg, len(stats.used), seed=0)
    batch = _batch(stats)
    first = tr.step(batch)["l2"]
    for _ in range(300):
        last = tr.step(batch)["l2"]
    assert last < first / 10, (first, last)


def test_gan_step_changes_both_networks(stats):
    tr = Trainer("motion_gan", _tiny(), len(stats.used), seed=0)
    g0 = [p.detach().clone() for p in tr.generator.parameters()]
    d0 = [p.detach().clone() for p in tr.discriminator.parameters()]
    out = tr.step(_batch(stats))
    assert all(np.isfinite(out[k]) for k in ("l2", "adv", "d_loss", "d_acc"))
    assert any(not torch.equal(a, b) for a, b in zip(g0, tr.generator.parameters()))
    assert any(not torch.equal(a, b) for a, b in zip(d0, tr.discriminator.parameters()))


def test_adversarial_weight_zero_is_residual_sup(stats):
    gan = Trainer("motion_gan", _tiny(adv_weight=0.0), len(stats.used), seed=3)
    sup = Trainer("residual_sup", _tiny("residual_sup"), len(stats.used), seed=3)
    for i in range(4):
        batch = _batch(stats, seed=i)
        a, b = gan.step(batch), sup.step(batch)
        assert a["l2"] == pytest.approx(b["l2"], rel=1e-6, abs=1e-7)
        assert a["g_loss"] == pytest.approx(b["l2"], rel=1e-6, abs=1e-7)
        assert np.isfinite(a["d_loss"])  # the discriminator still trains


def test_checkpoint_round_trip_and_resume_equality(stats, tmp_path):
    cfg = _tiny()
    straight = Trainer("motion_gan", cfg, len(stats.used), seed=5)
    losses = [straight.step(_batch(stats, seed=i))["g_loss"] for i in range(6)]

    first = Trainer("motion_gan", cfg, len(stats.used), seed=5)
    resumed_losses = [first.step(_batch(stats, seed=i))["g_loss"] for i in range(3)]
    path = save_checkpoint(tmp_path / "ck.pt", {**first.state_dict(), "stats": stats.to_dict()})
    second = Trainer("motion_gan", cfg, len(stats.used), seed=99)  # other seed: everything must come from the file
    second.load_state_dict(load_checkpoint(path), str(path))
    assert second.iteration == 3
    resumed_losses += [second.step(_batch(stats, seed=i))["g_loss"] for i in range(3, 6)]
    assert resumed_losses == losses
    for a, b in zip(straight.generator.parameters(), second.generator.parameters()):
        assert torch.equal(a, b)
    # the forecaster loads the same file
    gen, cfg2, st2, _ = load_generator(path)
    assert cfg2 == cfg and np.array_equal(st2.used, stats.used)


def test_wrong_config_and_corrupted_checkpoint(stats, tmp_path):
    tr = Trainer("motion_gan", _tiny(), len(stats.used), seed=0)
    path = save_checkpoint(tmp_path / "ck.pt", {**tr.state_dict(), "stats": stats.to_dict()})
    other = Trainer("motion_gan", _tiny(hidden=48), len(stats.used), seed=0)
    with pytest.raises(CheckpointError, match="another configuration.*hidden"):
        other.load_state_dict(load_checkpoint(path), str(path))
    with pytest.raises(CheckpointError, match="residual_sup"):
        Trainer("residual_sup", _tiny("residual_sup"), len(stats.used)).load_state_dict(
            load_checkpoint(path), str(path)
        )
    bad = tmp_path / "bad.pt"
    bad.write_bytes(path.read_bytes()[:200])
    with pytest.raises(CheckpointError, match="corrupted"):
        load_checkpoint(bad)
    with pytest.raises(CheckpointError, match="residual_sup|motion_gan"):
        from predictors.motion_gan.forecaster import ResidualSup

        ResidualSup(checkpoint=path)


def _forecaster(stats, **kw):
    torch.manual_seed(0)
    return GeneratorForecaster(build_generator(_tiny(), len(stats.used)), stats, **kw)


def test_streaming_equals_naive_over_the_same_history(stats):
    fc = _forecaster(stats)
    frames = _windows(2, 7)[:, :60]
    fc.reset(2, actions=["walking", None])
    fc.observe(frames[:, 0])
    fc.observe(frames[:, 1:5])  # chunks are allowed too
    for t in range(5, 60):
        fc.observe(frames[:, t])
        if t in (5, 30, 59):
            stream = fc.forecast(10)
            naive = fc.predict(frames[:, : t + 1], 10, actions=["walking", None])
            np.testing.assert_allclose(stream, naive, atol=1e-5)
    assert stream.shape == (2, 10, 99) and stream.dtype == np.float32
    # ignored columns come back as the training mean
    np.testing.assert_allclose(
        stream[..., stats.ignored], np.broadcast_to(stats.mean[stats.ignored], (2, 10, len(stats.ignored))), atol=1e-6
    )
    win = _forecaster(stats, streaming="window")
    win.reset(2)
    for t in range(60):
        win.observe(frames[:, t])
    np.testing.assert_allclose(win.forecast(5), win.predict(frames[:, 10:60], 5), atol=1e-6)


def test_bad_input_raises_value_error(stats):
    fc = _forecaster(stats)
    h = _windows(2, 0)[:, :50]
    with pytest.raises(ValueError, match="99"):
        fc.predict(h[..., :98], 25)
    with pytest.raises(ValueError, match="shape"):
        fc.predict(h[0], 25)
    with pytest.raises(ValueError, match="at least 2 frames"):
        fc.predict(h[:, :1], 25)
    nan = h.copy()
    nan[1, 3, 7] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fc.predict(nan, 25)
    with pytest.raises(ValueError, match="horizon"):
        fc.predict(h, 0)
    with pytest.raises(ValueError, match="unknown action"):
        fc.predict(h, 25, actions=["dancing", None])
    fc.reset(2)
    with pytest.raises(ValueError, match="NaN"):
        fc.observe(nan[:, 3])
    with pytest.raises(ValueError, match="observe expects"):
        fc.observe(h[:1, 0])


def _shipped(name):
    # the weights are tracked files of the package: their absence is a packaging break, not a skip
    path = WEIGHTS_DIR / f"{name}.pt"
    assert path.is_file(), f"{path} is missing: the shipped {name} weights did not make it into the package"
    return path


@pytest.mark.parametrize("name", ["motion_gan", "residual_sup"])
def test_shipped_weights_load(name):
    import predictors

    path = _shipped(name)
    assert path.stat().st_size < 10 * 2**20
    data = load_checkpoint(path)
    assert "opt_g" not in data and "discriminator" not in data
    fc = predictors.make(name)
    out = fc.predict(_windows(1, 3)[:, :50], 25, actions=None)
    assert out.shape == (1, 25, 99) and np.all(np.isfinite(out))


@pytest.mark.parametrize("name", ["motion_gan", "residual_sup"])
def test_shipped_weights_beat_zero_velocity_on_s11(name, h36m_dir):
    from predictors.evaluate import evaluate

    _shipped(name)
    zero = evaluate("zero_velocity", h36m_dir, subject=11, actions="all").average
    model = evaluate(name, h36m_dir, subject=11, actions="all").average
    assert model[400] < zero[400], (model, zero)


def test_motion_gan_is_the_default_class():
    assert MotionGAN.model_name == "motion_gan"


@pytest.mark.slow
def test_cli_resume_reproduces_the_straight_run(h36m_dir, tmp_path):
    from predictors.train import main

    common = [
        "--model",
        "motion_gan",
        "--data-dir",
        str(h36m_dir),
        "--val-every",
        "0",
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
    with pytest.raises(UsageError, match="--resume"):
        main(common + ["--out", str(tmp_path / "b"), "--iterations", "4"])
    with pytest.raises(UsageError, match="--val-windows"):
        main(common + ["--out", str(tmp_path / "b"), "--iterations", "4", "--resume", "--val-windows", "0"])
    # validation (here on 16 windows per action) draws nothing from the training RNG
    assert main(common + ["--out", str(tmp_path / "b"), "--iterations", "4", "--resume", "--val-windows", "16"]) == 0
    a, b = (load_checkpoint(tmp_path / d / "checkpoint.pt") for d in "ab")
    assert a["iteration"] == b["iteration"] == 4
    for k in a["generator"]:
        assert torch.equal(a["generator"][k], b["generator"][k]), k
    for k in a["discriminator"]:
        assert torch.equal(a["discriminator"][k], b["discriminator"][k]), k
    assert (tmp_path / "b" / "best.pt").is_file() and (tmp_path / "b" / "val.jsonl").is_file()
    records = [json.loads(line) for line in (tmp_path / "b" / "val.jsonl").read_text().splitlines()]
    assert [r["val_windows"] for r in records] == [8, 16] and records[-1]["iteration"] == 4


@pytest.mark.slow
def test_cli_init_starts_the_adversarial_phase_from_an_l2_generator(h36m_dir, tmp_path):
    from predictors.train import main

    common = ["--data-dir", str(h36m_dir), "--val-every", "0", "--no-final-eval", "--device", "cpu", "--threads", "1"]
    assert main(["--model", "residual_sup", "--out", str(tmp_path / "l2"), "--iterations", "2"] + common) == 0
    l2 = load_checkpoint(tmp_path / "l2" / "checkpoint.pt")
    assert (
        main(
            [
                "--model",
                "motion_gan",
                "--out",
                str(tmp_path / "gan"),
                "--iterations",
                "1",
                "--init",
                str(tmp_path / "l2" / "checkpoint.pt"),
            ]
            + common
        )
        == 0
    )
    gan = load_checkpoint(tmp_path / "gan" / "checkpoint.pt")
    assert gan["iteration"] == 1 and gan["model"] == "motion_gan"
    assert gan["stats"] == l2["stats"]  # the L2 run's statistics travel with its generator
    # started from the L2 weights and took one Adam step (at most lr = 1e-3 per weight), not a fresh init
    steps = [float((l2["generator"][k] - gan["generator"][k]).abs().max()) for k in l2["generator"]]
    assert 0 < max(steps) <= 1.1e-3, steps
    with pytest.raises(UsageError, match="another configuration .*hidden"):  # paper layout, small weights
        main(
            [
                "--model",
                "motion_gan",
                "--config",
                "paper",
                "--out",
                str(tmp_path / "paper"),
                "--iterations",
                "1",
                "--init",
                str(tmp_path / "l2" / "checkpoint.pt"),
            ]
            + common
        )


@pytest.mark.slow
def test_torchrun_two_processes_on_cpu(h36m_dir, tmp_path):
    """DistributedDataParallel with gloo: 2 CPU processes train a few iterations and write
    one checkpoint (rank 0), with the iteration count of the run."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node=2",
        "-m",
        "predictors.train",
        "--model",
        "motion_gan",
        "--data-dir",
        str(h36m_dir),
        "--out",
        str(tmp_path / "ddp"),
        "--iterations",
        "3",
        "--val-every",
        "0",
        "--ckpt-every",
        "3",
        "--no-final-eval",
        "--device",
        "cpu",
        "--threads",
        "1",
    ]
    out = subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
    )
    assert out.returncode == 0, out.stderr[-3000:]
    ckpt = load_checkpoint(tmp_path / "ddp" / "checkpoint.pt")
    assert ckpt["iteration"] == 3
    args = (tmp_path / "ddp" / "args.json").read_text()
    assert '"world_size": 2' in args


@pytest.mark.slow
def test_adversarial_ablation_pairs_the_runs(h36m_dir, tmp_path):
    """examples/adversarial_ablation.py: with the adversarial weight vanishing (lambda 1e12) the
    motion_gan run follows the residual_sup run (same start, seed and batches), so the paired
    difference is zero; a second call reuses the finished runs instead of training again."""
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = tmp_path / "ablation"
    cmd = [
        sys.executable,
        os.path.join(root, "examples", "adversarial_ablation.py"),
        "--data-dir",
        str(h36m_dir),
        "--init",
        str(WEIGHTS_DIR / "residual_sup.pt"),
        "--seeds",
        "0",
        "1",
        "--iterations",
        "2",
        "--val-every",
        "1",
        "--val-windows",
        "1",
        "--eval-windows",
        "2",
        "--lambda",
        "1e12",
        "--runs",
        str(tmp_path / "runs"),
        "--out",
        str(out),
    ]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=root)
    assert first.returncode == 0, first.stderr[-3000:]
    assert "4 of 4 runs to train" in first.stdout
    data = json.loads(out.with_suffix(".json").read_text())
    assert [r["seed"] for r in data["seeds"]] == [0, 1]
    for r in data["seeds"]:
        assert abs(r["difference"][0]) < 1e-5 and abs(r["difference_held_out"][0]) < 1e-5, r
        assert r["mean_80_400"]["residual_sup"] == pytest.approx(r["mean_80_400"]["motion_gan"], abs=1e-5)
        assert 0.1 < r["mean_80_400"]["residual_sup"] < 2.0
    assert first.stdout.strip().splitlines()[-1].startswith("adversarial_minus_l2=")
    assert "seeds=2" in first.stdout.strip().splitlines()[-1]
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=root)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "0 of 4 runs to train" in again.stdout
    bad = subprocess.run(
        cmd[:2] + ["--init", str(tmp_path / "missing.pt")],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
        cwd=root,
    )
    assert bad.returncode == 2 and "missing.pt" in bad.stderr
    no_held_out = subprocess.run(
        cmd + ["--eval-windows", "1"], capture_output=True, text=True, timeout=60, env=env, cwd=root
    )
    assert no_held_out.returncode == 2 and "--eval-windows (1) must exceed --val-windows (1)" in no_held_out.stderr


def test_a_missing_weights_file_fails_the_test_instead_of_skipping_it(monkeypatch, tmp_path):
    monkeypatch.setattr(sys.modules[__name__], "WEIGHTS_DIR", tmp_path)
    with pytest.raises(AssertionError, match="motion_gan.pt is missing"):
        _shipped("motion_gan")

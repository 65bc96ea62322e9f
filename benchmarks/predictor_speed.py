"""Speed of the learned predictors: a training iteration, naive and streaming forecasts.

::

    python benchmarks/predictor_speed.py [--device cpu|cuda] [--threads N] [--repeats R]

For the paper configuration (GRU 1024) and the shipped one (``small``, GRU 256), in one
process, on random weights and synthetic frames (speed does not depend on the values):

* ``train_iter_ms``: one training iteration, batch 16, 50 observed / 25 predicted frames,
  discriminator step + generator step (the training code's :class:`predictors.train.Trainer`);
* ``naive_forecast_ms``: ``predict`` on a 50-frame history (the fused ``nn.GRU`` encoder over
  frames 0..48, then the 25-step decoder), batch 1 and batch 16;
* ``streaming_forecast_ms``: ``observe`` of one new frame (one encoder step on the carried
  state) + ``forecast(25)``, batch 1 and batch 16.

For ``dct_mlp`` (the shipped configuration, 48 blocks, random weights, 54 moving columns as
in Human3.6M): one training
iteration at its batch (128), and ``predict`` of 25 frames from a 50-frame history at batch 1
and batch 64 (the cost of the whole call, and per forecast).

Timings are medians over ``--repeats`` calls after warm-up, through the forecaster's public
methods (normalisation included). The last line is the GRU paper configuration at batch 1,
then dct_mlp::

    train_iter_ms=<a> naive_forecast_ms=<b> streaming_forecast_ms=<c> streaming_speedup=<b/c> \
        dct_mlp_b1_ms=<d> dct_mlp_b64_ms_per_forecast=<e>
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hri_envs.motion import normalization_stats  # noqa: E402
from predictors.cli import HelpFormatter
from predictors.motion_gan.forecaster import GeneratorForecaster  # noqa: E402
from predictors.motion_gan.model import build_generator, get_config  # noqa: E402
from predictors.train import Trainer  # noqa: E402
from predictors.windows import make_batch  # noqa: E402


def _frames(n: int, length: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(length)[None, :, None] / 25.0
    w = 0.3 * np.sin(2 * np.pi * rng.uniform(0.3, 1.5, (n, 1, 99)) * t + rng.uniform(0, 6.3, (n, 1, 99)))
    w[..., :3] = 0.0
    return w.astype(np.float32)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _median_ms(fn, repeats: int, device: torch.device, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    _sync(device)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        _sync(device)
        times.append(1000 * (time.perf_counter() - t0))
    return statistics.median(times)


def bench(config: str, device: torch.device, repeats: int, train_repeats: int) -> dict[str, float]:
    stats = normalization_stats([_frames(8, 75, 1).reshape(-1, 99)])
    dim = len(stats.used)
    cfg = get_config(config, "motion_gan")
    trainer = Trainer("motion_gan", cfg, dim, device, seed=0)
    batch = make_batch(_frames(16, 75, 2), stats, ["walking"] * 16)
    out = {"train_iter_ms": _median_ms(lambda: trainer.step(batch), train_repeats, device, warmup=2)}
    torch.manual_seed(0)
    fc = GeneratorForecaster(build_generator(cfg, dim), stats, device=device)
    for b in (1, 16):
        hist = _frames(b, 50, 3)
        acts = ["walking"] * b
        out[f"naive_b{b}"] = _median_ms(functools.partial(fc.predict, hist, 25, acts), repeats, device)
        stream = _frames(b, 50 + 3 + repeats + 10, 4)
        fc.reset(b, actions=acts)
        fc.observe(stream[:, :50])
        pos = [50]

        def step(stream=stream, pos=pos):
            fc.observe(stream[:, pos[0]])
            pos[0] += 1
            return fc.forecast(25)

        out[f"stream_b{b}"] = _median_ms(step, repeats, device)
        # same numbers, same frames: streaming over the history since reset equals predict on it
        np.testing.assert_allclose(fc.forecast(25), fc.predict(stream[:, : pos[0]], 25, acts), atol=1e-3)
    return out


def bench_dct_mlp(device: torch.device, repeats: int, train_repeats: int) -> dict[str, float]:
    from predictors.architectures import architecture
    from predictors.dct_mlp.forecaster import DCTMLPForecaster
    from predictors.trained import TrainedForecaster

    frames = _frames(8, 75, 1)
    frames[..., 54 + 3 :] = 0.0  # 54 moving columns, as in Human3.6M (the cost grows with them)
    stats = normalization_stats([frames.reshape(-1, 99)])
    dim = len(stats.used)
    arch = architecture("dct_mlp")
    cfg = arch.get_config("small")
    trainer = Trainer("dct_mlp", cfg, dim, device, seed=0)
    batch = make_batch(_frames(cfg.batch_size, 75, 2), stats)
    out = {
        "train_iter_ms": _median_ms(lambda: trainer.step(batch), train_repeats, device, warmup=2),
        "batch_size": cfg.batch_size,
        "blocks": cfg.blocks,
    }
    fc = DCTMLPForecaster.__new__(DCTMLPForecaster)  # random weights: no checkpoint needed for timing
    TrainedForecaster.__init__(
        fc,
        arch.build_generator(cfg, dim),
        stats,
        config=cfg,
        device=device,
        name="dct_mlp",
        history_length=cfg.input_len,
    )
    fc._core = fc.generator.traced_core()
    for b in (1, 64):
        hist = _frames(b, 50, 3)
        out[f"b{b}"] = _median_ms(functools.partial(fc.predict, hist, 25), repeats, device)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    p.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="torch device")
    p.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (if not given: torch's)")
    p.add_argument("--repeats", type=int, default=30, help="timed forecasts per measurement")
    p.add_argument("--train-repeats", type=int, default=10, help="timed training iterations")
    p.add_argument(
        "--only-dct-mlp", action="store_true", help="skip the GRU configurations (their line is then absent)"
    )
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    print(f"device={device} torch={torch.__version__} threads={torch.get_num_threads()}", flush=True)
    results = {}
    for config in () if args.only_dct_mlp else ("small", "paper"):
        r = bench(config, device, args.repeats, args.train_repeats)
        results[config] = r
        cfg = get_config(config)
        print(
            f"[{config}: GRU {cfg.hidden}, discriminator {cfg.disc_hidden}] train_iter_ms={r['train_iter_ms']:.2f} | "
            f"batch 1: naive {r['naive_b1']:.3f} ms, streaming {r['stream_b1']:.3f} ms "
            f"({r['naive_b1'] / r['stream_b1']:.2f}x) | batch 16: naive {r['naive_b16']:.3f} ms, "
            f"streaming {r['stream_b16']:.3f} ms ({r['naive_b16'] / r['stream_b16']:.2f}x)",
            flush=True,
        )
    d = bench_dct_mlp(device, args.repeats, args.train_repeats)
    print(
        f"[dct_mlp: {d['blocks']} blocks] train_iter_ms={d['train_iter_ms']:.2f} (batch {d['batch_size']}) | "
        f"predict 25 frames: batch 1 {d['b1']:.3f} ms, batch 64 {d['b64']:.3f} ms "
        f"({d['b64'] / 64:.3f} ms per forecast)",
        flush=True,
    )
    if args.only_dct_mlp:
        print(f"dct_mlp_b1_ms={d['b1']:.3f} dct_mlp_b64_ms_per_forecast={d['b64'] / 64:.3f}")
        return 0
    r = results["paper"]
    print(
        f"train_iter_ms={r['train_iter_ms']:.2f} naive_forecast_ms={r['naive_b1']:.3f} "
        f"streaming_forecast_ms={r['stream_b1']:.3f} streaming_speedup={r['naive_b1'] / r['stream_b1']:.2f} "
        f"dct_mlp_b1_ms={d['b1']:.3f} dct_mlp_b64_ms_per_forecast={d['b64'] / 64:.3f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

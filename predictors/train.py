"""Train the motion GAN or residual_sup on Human3.6M.

::

    python -m predictors.train --model {motion_gan,residual_sup} --data-dir DIR --out RUN_DIR \
        [--config paper|small] [--iterations N] [--val-subject 11] [--resume] [--device auto|cpu|cuda]

Train subjects are the protocol's (1, 6, 7, 8, 9, 11) minus the validation subject; the
normalisation statistics are computed from them. Every ``--val-every`` iterations the
shared evaluator (:func:`predictors.evaluate.evaluate`) scores the generator on the
validation subject (all its actions, with labels; also without labels); the checkpoint with
the lowest mean error over 80/160/320/400 ms is kept as ``RUN_DIR/best.pt``.
``RUN_DIR/checkpoint.pt`` (written atomically every ``--ckpt-every`` iterations and at the
end) holds the networks, optimisers, RNG states, config, statistics and iteration, so
``--resume`` continues where it stopped and, on CPU with the same seed, reproduces the same
losses. TensorBoard scalars go to ``RUN_DIR/tb``; validations to ``RUN_DIR/val.jsonl``; at
the end ``RUN_DIR/final_eval.json`` holds the best generator's full tables.

Under ``torchrun --nproc_per_node=N`` it trains with DistributedDataParallel (gloo on CPU,
nccl on CUDA): each rank draws its own batches, rank 0 validates and writes.

Export the best generator for shipping: ``python -m predictors.checkpoint export RUN_DIR/best.pt
predictors/weights/motion_gan.pt``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from hri_envs.motion import ACTIONS, TRAIN_SUBJECTS, H36MDataset, NormalizationStats

from .checkpoint import CheckpointError, check_config, load_checkpoint, save_checkpoint
from .motion_gan.model import (
    CONFIGS, MODEL_KINDS, ModelConfig, build_discriminator, build_generator, get_config,
)
from .windows import Batch, TrainingWindows, training_stats

VAL_ACTIONS_MAIN = ("walking", "eating", "smoking", "discussion")
SCORE_MS = (80, 160, 320, 400)


# ---------------------------------------------------------------------------------------------
# The training step


class Trainer:
    """Generator (+ discriminator for motion_gan), optimisers and one training step.

    ``step(batch)`` returns ``{"l2", "adv", "d_loss", "d_acc", "g_loss"}`` (floats; the
    adversarial entries are NaN for residual_sup). ``state_dict`` / ``load_state_dict`` cover
    networks, optimisers, the numpy RNG and the iteration.
    """

    def __init__(self, model: str, cfg: ModelConfig, dim: int, device: str | torch.device = "cpu",
                 seed: int = 0, rank: int = 0, world_size: int = 1):
        if model not in MODEL_KINDS:
            raise ValueError(f"unknown model {model!r}; known: {', '.join(MODEL_KINDS)}")
        self.model, self.cfg, self.dim = model, cfg, int(dim)
        self.device = torch.device(device)
        self.seed, self.rank, self.world_size = int(seed), int(rank), int(world_size)
        torch.manual_seed(self.seed)
        self.generator = build_generator(cfg, dim).to(self.device)
        self.discriminator = build_discriminator(cfg, dim).to(self.device) if model == "motion_gan" else None
        self.G, self.D = self.generator, self.discriminator  # DDP wrappers when distributed
        if world_size > 1:
            from torch.nn.parallel import DistributedDataParallel as DDP

            ids = [self.device.index] if self.device.type == "cuda" else None
            self.G = DDP(self.generator, device_ids=ids)
            if self.discriminator is not None:
                self.D = DDP(self.discriminator, device_ids=ids)
        self.opt_g = self._optimizer(self.generator.parameters())
        self.opt_d = self._optimizer(self.discriminator.parameters()) if self.discriminator is not None else None
        self.rng = np.random.default_rng([self.seed, self.rank])
        self.iteration = 0

    def _optimizer(self, params):
        if self.cfg.optimizer == "sgd":
            return torch.optim.SGD(params, lr=self.cfg.lr)
        if self.cfg.optimizer == "adam":
            return torch.optim.Adam(params, lr=self.cfg.lr, betas=(0.5, 0.999))
        raise ValueError(f"unknown optimizer {self.cfg.optimizer!r} (sgd or adam)")

    def lr(self) -> float:
        return self.cfg.lr * self.cfg.lr_decay ** (self.iteration // max(1, self.cfg.lr_decay_every))

    def _tensors(self, batch: Batch, drop_labels: bool = True):
        labels = batch.labels.copy()
        if drop_labels and self.cfg.label_dropout > 0:
            labels[self.rng.random(len(labels)) < self.cfg.label_dropout] = 0.0
        t = lambda a: torch.as_tensor(np.ascontiguousarray(a), dtype=torch.float32, device=self.device)
        return t(batch.encoder_inputs), t(batch.decoder_input), t(batch.targets), t(labels)

    def _disc_input(self, enc: torch.Tensor, dec: torch.Tensor, seq: torch.Tensor) -> torch.Tensor:
        if self.cfg.conditional:
            return torch.cat([enc, dec[:, None], seq], dim=1)
        return seq

    def step(self, batch: Batch) -> dict[str, float]:
        """One iteration: the discriminator step (motion_gan), then the generator step."""
        lr = self.lr()
        for opt in (self.opt_g, self.opt_d):
            if opt is not None:
                for group in opt.param_groups:
                    group["lr"] = lr
        enc, dec, target, labels = self._tensors(batch)
        self.G.train()
        fake = self.G(enc, dec, labels, target.shape[1])
        out = {"l2": math.nan, "adv": math.nan, "d_loss": math.nan, "d_acc": math.nan, "g_loss": math.nan}
        if self.discriminator is not None:
            self.D.train()
            both = torch.cat([self._disc_input(enc, dec, target), self._disc_input(enc, dec, fake.detach())], dim=0)
            logits = self.D(both)
            truth = torch.cat([torch.ones(len(target)), torch.zeros(len(target))]).to(self.device)
            d_loss = F.binary_cross_entropy_with_logits(logits, truth)
            self.opt_d.zero_grad(set_to_none=True)
            d_loss.backward()
            torch.nn.utils.clip_grad_norm_(self.discriminator.parameters(), self.cfg.clip)
            self.opt_d.step()
            out["d_loss"] = float(d_loss.detach())
            out["d_acc"] = float(((logits.detach() > 0).float() == truth).float().mean())
        l2 = F.mse_loss(fake, target)
        g_loss = l2
        if self.discriminator is not None:
            # non-saturating generator term of equation 2 (log D(P(X)) maximised); the local
            # module, so the adversarial backward does not all-reduce the discriminator.
            adv = F.binary_cross_entropy_with_logits(self.discriminator(self._disc_input(enc, dec, fake)),
                                                     torch.ones(len(fake), device=self.device))
            g_loss = l2 + self.cfg.adv_weight * adv
            out["adv"] = float(adv.detach())
        self.opt_g.zero_grad(set_to_none=True)
        g_loss.backward()
        torch.nn.utils.clip_grad_norm_(self.generator.parameters(), self.cfg.clip)
        self.opt_g.step()
        if self.opt_d is not None:
            self.opt_d.zero_grad(set_to_none=True)  # drop the adversarial term's gradients on D
        out["l2"], out["g_loss"] = float(l2.detach()), float(g_loss.detach())
        self.iteration += 1
        return out

    # -- state ------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "config": self.cfg.to_dict(),
            "iteration": self.iteration,
            "generator": self.generator.state_dict(),
            "discriminator": self.discriminator.state_dict() if self.discriminator is not None else None,
            "opt_g": self.opt_g.state_dict(),
            "opt_d": self.opt_d.state_dict() if self.opt_d is not None else None,
            "rng": {"numpy": _np_state_to_saveable(self.rng.bit_generator.state), "torch": torch.get_rng_state(),
                    "seed": self.seed, "rank": self.rank, "world_size": self.world_size},
        }

    def load_state_dict(self, data: dict[str, Any], path: str = "<checkpoint>") -> None:
        if data.get("model") != self.model:
            raise CheckpointError(f"checkpoint {path!r} was written by a {data.get('model')!r} run, not {self.model!r}")
        try:
            saved = ModelConfig.from_dict(dict(data.get("config", {}))).to_dict()
        except (TypeError, ValueError) as exc:
            raise CheckpointError(f"checkpoint {path!r}: unreadable config ({exc})") from exc
        check_config(path, saved, self.cfg.to_dict())
        try:
            self.generator.load_state_dict(data["generator"])
            if self.discriminator is not None:
                self.discriminator.load_state_dict(data["discriminator"])
            self.opt_g.load_state_dict(data["opt_g"])
            if self.opt_d is not None:
                self.opt_d.load_state_dict(data["opt_d"])
        except (RuntimeError, KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"checkpoint {path!r} does not fit this run: {' '.join(str(exc).split())[:300]}") from exc
        self.iteration = int(data["iteration"])
        rng = data.get("rng", {})
        if rng.get("rank") == self.rank and rng.get("world_size") == self.world_size:
            self.rng.bit_generator.state = _np_state_from_saved(rng["numpy"])
            torch.set_rng_state(rng["torch"])
        else:  # another rank of a distributed run: a fresh stream per (seed, rank, iteration)
            self.rng = np.random.default_rng([self.seed, self.rank, self.iteration])


def _np_state_to_saveable(state: dict) -> dict:
    # PCG64 states hold 128-bit integers: store them as strings (weights_only-safe).
    inner = state["state"]
    return {"bit_generator": state["bit_generator"], "state": {k: str(v) for k, v in inner.items()},
            "has_uint32": int(state["has_uint32"]), "uinteger": str(state["uinteger"])}


def _np_state_from_saved(saved: dict) -> dict:
    return {"bit_generator": saved["bit_generator"], "state": {k: int(v) for k, v in saved["state"].items()},
            "has_uint32": int(saved["has_uint32"]), "uinteger": int(saved["uinteger"])}


# ---------------------------------------------------------------------------------------------
# Validation


def validate(generator, stats: NormalizationStats, data_dir, subject: int, actions="all", use_labels: bool = True,
             device="cpu", num_windows: int = 8):
    """The shared evaluator on ``generator``; returns the :class:`EvaluationResult`."""
    from .evaluate import evaluate
    from .motion_gan.forecaster import GeneratorForecaster

    was_training = generator.training
    fc = GeneratorForecaster(generator, stats, device=device, use_labels=use_labels, name="generator")
    try:
        return evaluate(fc, data_dir, subject=subject, actions=actions, num_windows=num_windows)
    finally:
        generator.train(was_training)


def score(result, actions: Sequence[str] | None = None) -> float:
    rows = [r for a, r in result.results.items() if actions is None or a in actions]
    return float(np.mean([[r[ms] for ms in SCORE_MS] for r in rows]))


# ---------------------------------------------------------------------------------------------
# CLI


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m predictors.train", description=__doc__.split("\n\n")[0])
    p.add_argument("--model", required=True, choices=MODEL_KINDS)
    p.add_argument("--data-dir", default=None, help="Human3.6M root (default: $HRI_H36M_DIR)")
    p.add_argument("--out", required=True, help="run directory (checkpoints, TensorBoard, validation logs)")
    p.add_argument("--config", default="small", choices=tuple(CONFIGS))
    p.add_argument("--iterations", type=int, default=40000)
    p.add_argument("--val-subject", type=int, default=11)
    p.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    # extras (defaults are the issue's)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--val-every", type=int, default=1000, help="validate every K iterations (0: only at the end)")
    p.add_argument("--val-windows", type=int, default=8, metavar="N",
                   help="validation windows per action (default 8, the protocol's; the score of 8 moves by "
                        "about 0.01 between neighbouring checkpoints, a few hundred give a steadier choice of best.pt)")
    p.add_argument("--ckpt-every", type=int, default=500, help="write RUN_DIR/checkpoint.pt every K iterations")
    p.add_argument("--lambda", dest="lam", type=float, default=None,
                   help="lambda of equation 3 (the generator loss is L2 + L_GAN / lambda); default: the config's")
    p.add_argument("--conditional", action="store_true", help="the discriminator also sees the observed frames")
    p.add_argument("--optimizer", default=None, choices=("sgd", "adam"))
    p.add_argument("--lr", type=float, default=None)
    p.add_argument("--label-dropout", type=float, default=None)
    p.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (CPU)")
    p.add_argument("--init", default=None, metavar="CHECKPOINT",
                   help="start a new run from this checkpoint's networks (fresh optimisers, iteration 0; "
                        "e.g. a lower-lr fine-tuning phase from RUN_DIR/best.pt)")
    p.add_argument("--no-final-eval", action="store_true", help="skip the full evaluation of best.pt at the end")
    return p


def _device(name: str, local_rank: int) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        if not torch.cuda.is_available():
            raise SystemExit("predictors.train: error: --device cuda but CUDA is not available")
        return torch.device("cuda", local_rank)
    return torch.device("cpu")


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    device = _device(args.device, local_rank)
    if world_size > 1:
        import torch.distributed as dist

        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
        if device.type == "cuda":
            torch.cuda.set_device(device)
    main_rank = rank == 0
    if args.val_windows < 1:
        raise SystemExit(f"predictors.train: error: --val-windows must be >= 1, got {args.val_windows}")
    overrides: dict[str, Any] = {}
    if args.lam is not None:
        if args.lam <= 0:
            raise SystemExit("predictors.train: error: --lambda must be > 0")
        overrides["adv_weight"] = 0.0 if args.model == "residual_sup" else 1.0 / args.lam
    if args.conditional:
        overrides["conditional"] = True
    if args.optimizer:
        overrides["optimizer"] = args.optimizer
    if args.lr is not None:
        overrides["lr"] = args.lr
    if args.label_dropout is not None:
        overrides["label_dropout"] = args.label_dropout
    cfg = get_config(args.config, args.model, **overrides)

    out = Path(args.out)
    ckpt_path, best_path = out / "checkpoint.pt", out / "best.pt"
    if ckpt_path.exists() and not args.resume:
        raise SystemExit(f"predictors.train: error: {ckpt_path} exists; pass --resume to continue it "
                         f"or choose another --out")
    train_subjects = [s for s in TRAIN_SUBJECTS if s != args.val_subject]
    try:
        dataset = H36MDataset(args.data_dir, subjects=train_subjects, actions=ACTIONS, warn_missing=False)
    except FileNotFoundError as exc:
        raise SystemExit(f"predictors.train: error: {exc}")
    resumed = init = None
    if args.resume and ckpt_path.exists():
        resumed = load_checkpoint(ckpt_path, map_location="cpu")
        stats = NormalizationStats.from_dict(resumed["stats"])
    elif args.init:
        init = load_checkpoint(args.init, map_location="cpu")
        stats = NormalizationStats.from_dict(init["stats"])
    else:
        stats = training_stats(dataset)
    windows = TrainingWindows(dataset, stats, seed=args.seed)
    trainer = Trainer(args.model, cfg, len(stats.used), device, seed=args.seed, rank=rank, world_size=world_size)
    best = {"score": math.inf, "iteration": -1}
    train_seconds = 0.0
    if resumed is not None:
        trainer.load_state_dict(resumed, str(ckpt_path))
        best = dict(resumed.get("best", best))
        train_seconds = float(resumed.get("train_seconds", 0.0))
        if main_rank:
            _log(f"resumed {ckpt_path} at iteration {trainer.iteration}")
    elif init is not None:
        # a motion_gan run may start from an L2-trained (residual_sup) generator: L2 pre-training,
        # then the adversarial phase with a fresh discriminator
        if init.get("model") != args.model and (init.get("model"), args.model) != ("residual_sup", "motion_gan"):
            raise CheckpointError(f"--init {args.init!r} holds a {init.get('model')!r} run, not {args.model!r}")
        keys = ("hidden", "encoder_velocity") if init.get("model") != args.model else (
            "hidden", "disc_hidden", "encoder_velocity", "conditional")
        # through the dataclass, so that fields added since the file was written read as their defaults
        saved = ModelConfig.from_dict(dict(init["config"])).to_dict()
        check_config(args.init, saved, {k: getattr(cfg, k) for k in keys})
        trainer.generator.load_state_dict(init["generator"])
        if trainer.discriminator is not None and init.get("discriminator") is not None:
            trainer.discriminator.load_state_dict(init["discriminator"])
        if main_rank:
            _log(f"initialised from {args.init} (its iteration {init.get('iteration')})")
    if main_rank:
        out.mkdir(parents=True, exist_ok=True)
        (out / "args.json").write_text(json.dumps({"argv": list(sys.argv if argv is None else argv),
                                                   "config": cfg.to_dict(), "train_subjects": train_subjects,
                                                   "world_size": world_size}, indent=2) + "\n")
    writer = None
    if main_rank:
        try:
            from torch.utils.tensorboard import SummaryWriter

            writer = SummaryWriter(str(out / "tb"), purge_step=trainer.iteration if resumed is not None else None)
        except Exception as exc:  # tensorboard missing: keep training
            _log(f"TensorBoard disabled ({exc})")

    def payload() -> dict[str, Any]:
        d = trainer.state_dict()
        d.update(stats=stats.to_dict(), best=best, train_seconds=train_seconds, train_subjects=train_subjects,
                 val_subject=args.val_subject)
        return d

    def run_validation() -> None:
        nonlocal best
        it = trainer.iteration
        res = validate(trainer.generator, stats, args.data_dir, args.val_subject, "all", True, device, args.val_windows)
        res_nl = validate(trainer.generator, stats, args.data_dir, args.val_subject, "all", False, device,
                          args.val_windows)
        s, s_nl = score(res), score(res_nl)
        s4 = score(res, VAL_ACTIONS_MAIN)
        if writer is not None:
            for ms, e in (res.average or {}).items():
                writer.add_scalar(f"val/euler_{ms}ms", e, it)
            for ms, e in (res_nl.average or {}).items():
                writer.add_scalar(f"val_nolabel/euler_{ms}ms", e, it)
            writer.add_scalar("val/score_80_400", s, it)
            writer.add_scalar("val/score4_80_400", s4, it)
            writer.add_scalar("val_nolabel/score_80_400", s_nl, it)
        improved = s < best["score"]
        if improved:
            best = {"score": s, "iteration": it}
            save_checkpoint(best_path, payload())
        rec = {"iteration": it, "val_windows": args.val_windows, "score_80_400": s, "score4_80_400": s4,
               "score_nolabel_80_400": s_nl,
               "average": res.average, "average_nolabel": res_nl.average, "train_seconds": train_seconds,
               "best": improved}
        with open(out / "val.jsonl", "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        _log(f"[val it {it}] S{args.val_subject} mean 80-400 ms: {s:.4f} (4 actions {s4:.4f}, no label {s_nl:.4f})"
             f"{' *best*' if improved else ''}")

    from tqdm import tqdm

    remaining = max(0, args.iterations - trainer.iteration)
    bar = tqdm(total=args.iterations, initial=trainer.iteration, disable=not main_rank, dynamic_ncols=True,
               mininterval=1.0 if sys.stderr.isatty() else 30.0, desc=f"{args.model}/{args.config}")
    sums: dict[str, float] = {}
    count = 0
    t_last = time.perf_counter()
    for _ in range(remaining):
        batch = windows.sample(cfg.batch_size, rng=trainer.rng)
        losses = trainer.step(batch)
        for k, v in losses.items():
            if not math.isnan(v):
                sums[k] = sums.get(k, 0.0) + v
        count += 1
        it = trainer.iteration
        now = time.perf_counter()
        train_seconds += now - t_last
        t_last = now
        if main_rank:
            bar.update(1)
            if it % 50 == 0 or it == args.iterations:
                means = {k: v / count for k, v in sums.items()}
                bar.set_postfix({k: f"{v:.4f}" for k, v in means.items()}, refresh=False)
                if writer is not None:
                    for k, v in means.items():
                        writer.add_scalar(f"train/{k}", v, it)
                    writer.add_scalar("train/lr", trainer.lr(), it)
                    writer.add_scalar("train/ms_per_iter", 1000 * train_seconds / max(1, it), it)
                sums, count = {}, 0
            if args.val_every and it % args.val_every == 0:
                run_validation()
            if it % args.ckpt_every == 0 or it == args.iterations:
                save_checkpoint(ckpt_path, payload())
            t_last = time.perf_counter()  # validation and checkpoint time is not training time
    bar.close()
    if main_rank:
        if remaining and (not args.val_every or trainer.iteration % args.val_every):
            run_validation()
        save_checkpoint(ckpt_path, payload())
        _log(f"done: {trainer.iteration} iterations, {train_seconds:.0f} s of training "
             f"({1000 * train_seconds / max(1, trainer.iteration):.1f} ms/iteration); best {best}")
        if not args.no_final_eval and best_path.exists():
            from .motion_gan.forecaster import load_generator

            gen, _, bstats, _ = load_generator(best_path)
            final = {}
            for tag, labels in (("labels", True), ("no_labels", False)):
                res = validate(gen, bstats, args.data_dir, args.val_subject, "all", labels, "cpu")
                final[tag] = {"results": res.to_json_dict()["results"], "average": res.average,
                              "markdown": res.to_markdown()}
                _log(f"best.pt (iteration {best['iteration']}) on S{args.val_subject}, {tag}:\n{res.to_markdown()}")
            final.update(best=best, train_seconds=train_seconds, iterations=trainer.iteration)
            (out / "final_eval.json").write_text(json.dumps(final, indent=2) + "\n")
        if writer is not None:
            writer.close()
    if world_size > 1:
        import torch.distributed as dist

        dist.barrier()
        dist.destroy_process_group()
    return 0


if __name__ == "__main__":
    sys.exit(main())

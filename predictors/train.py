"""Train a forecaster (dct_mlp, residual_sup or the motion GAN) on Human3.6M.

::

    python -m predictors.train --model {dct_mlp,residual_sup,motion_gan} --data-dir DIR --out RUN_DIR \
        [--config small|paper|attention] [--iterations N] [--val-subject 11] [--resume] [--device auto|cpu|cuda]

Train subjects are the protocol's (1, 6, 7, 8, 9, 11) minus the validation subject; the
normalisation statistics are computed from them. Every ``--val-every`` iterations the
shared evaluator (:func:`predictors.evaluate.evaluate`) scores the generator on the
validation subject (all its actions, with labels; also without labels); the checkpoint with
the lowest mean error over 80/160/320/400 ms is kept as ``RUN_DIR/best.pt``.
``RUN_DIR/checkpoint.pt`` (written atomically every ``--ckpt-every`` iterations and at the
end) holds the networks, optimisers, RNG states, config, statistics and iteration, so
``--resume`` continues where it stopped and, on CPU with the same seed, reproduces the same
losses. Ctrl-C or SIGTERM writes the checkpoint at the current iteration and exits with code
130; ``--resume`` without a checkpoint is an error (never a silent restart), a fresh run
refuses a directory that already holds a run, a resumed run drops the validation records past
its checkpoint before writing them again, and ``best.pt`` is only replaced by a better score. TensorBoard scalars go to ``RUN_DIR/tb``; validations to ``RUN_DIR/val.jsonl``; at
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
from .architectures import MODEL_KINDS, architecture, build_discriminator
from .windows import SOURCE_LEN, TARGET_LEN, Batch, TrainingWindows, training_stats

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

    def __init__(self, model: str, cfg: Any, dim: int, device: str | torch.device = "cpu",
                 seed: int = 0, rank: int = 0, world_size: int = 1):
        self.arch = architecture(model)
        self.model, self.cfg, self.dim = model, cfg, int(dim)
        self.device = torch.device(device)
        self.seed, self.rank, self.world_size = int(seed), int(rank), int(world_size)
        torch.manual_seed(self.seed)
        self.generator = self.arch.build_generator(cfg, dim).to(self.device)
        self.discriminator = build_discriminator(cfg, dim).to(self.device) if self.arch.adversarial(cfg) else None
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
            return torch.optim.Adam(params, lr=self.cfg.lr, betas=self.arch.adam_betas,
                                    weight_decay=getattr(self.cfg, "weight_decay", 0.0))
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
        seq = seq[:, :getattr(self.cfg, "adv_horizon", seq.shape[1])]
        stride = getattr(self.cfg, "adv_stride", 1)
        if stride > 1:
            seq = seq[:, stride - 1::stride]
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
        # the supervised loss is on the protocol's 25 frames; a discriminator may judge more
        horizon = TARGET_LEN
        if self.discriminator is not None:
            horizon = max(horizon, min(target.shape[1], getattr(self.cfg, "adv_horizon", TARGET_LEN)))
        fake = self.G(enc, dec, labels, horizon)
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
        l2 = self.arch.loss(fake[:, :TARGET_LEN], target[:, :TARGET_LEN], dec, self.cfg)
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
            saved = self.arch.config_from_dict(dict(data.get("config", {}))).to_dict()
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
    p.add_argument("--config", default="small",
                   help="preset of the model's configuration (residual_sup/motion_gan: small, paper; "
                        "dct_mlp: small, attention)")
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
    p.add_argument("--ckpt-every", type=int, default=500,
                   help="write RUN_DIR/checkpoint.pt every K iterations (0: only at the end; always on Ctrl-C "
                        "or SIGTERM)")
    p.add_argument("--lambda", dest="lam", type=float, default=None,
                   help="lambda of equation 3 (the generator loss is L2 + L_GAN / lambda); default: the config's")
    p.add_argument("--conditional", action="store_true", help="the discriminator also sees the observed frames")
    p.add_argument("--adv-horizon", type=int, default=None, metavar="FRAMES",
                   help="dct_mlp: predicted frames the discriminator judges (up to 100 = 4 s; the training "
                        "windows grow to hold them)")
    p.add_argument("--adv-stride", type=int, default=None, metavar="K",
                   help="dct_mlp: the discriminator reads every K-th judged frame")
    p.add_argument("--target-len", type=int, default=None, metavar="FRAMES",
                   help="dct_mlp: future frames per training window (25-100; the loss stays on the first 25). "
                        "Give an L2 twin the adversarial run's value so both draw the same windows")
    p.add_argument("--optimizer", default=None, choices=("sgd", "adam"))
    p.add_argument("--lr", type=float, default=None)
    p.add_argument("--batch-size", type=int, default=None, help="windows per iteration (default: the config's)")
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
            raise UsageError("--device cuda but CUDA is not available")
        return torch.device("cuda", local_rank)
    return torch.device("cpu")


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class UsageError(Exception):
    """A bad argument or a run directory that does not fit: one line, exit code 2."""


def _check_args(args: argparse.Namespace) -> None:
    checks = [
        ("--iterations", args.iterations >= 1, "must be >= 1"),
        ("--val-every", args.val_every >= 0, "must be >= 0 (0: validate only at the end)"),
        ("--val-windows", args.val_windows >= 1, "must be >= 1"),
        ("--ckpt-every", args.ckpt_every >= 0, "must be >= 0 (0: a checkpoint only at the end and on interrupt)"),
        ("--lr", args.lr is None or (math.isfinite(args.lr) and args.lr > 0), "must be a positive number"),
        ("--lambda", args.lam is None or (math.isfinite(args.lam) and args.lam > 0), "must be > 0"),
        ("--label-dropout", args.label_dropout is None or 0 <= args.label_dropout <= 1, "must be in [0, 1]"),
        ("--threads", args.threads is None or args.threads >= 1, "must be >= 1"),
        ("--batch-size", args.batch_size is None or args.batch_size >= 1, "must be >= 1"),
    ]
    for flag, ok, rule in checks:
        if not ok:
            value = {"--lambda": args.lam}.get(flag, getattr(args, flag[2:].replace("-", "_"), None))
            raise UsageError(f"{flag} {rule}, got {value}")


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    overrides: dict[str, Any] = {}
    if args.lam is not None:
        overrides["adv_weight"] = 0.0 if args.model == "residual_sup" else 1.0 / args.lam
    if args.conditional:
        overrides["conditional"] = True
    long_window = {"adv_horizon": args.adv_horizon, "adv_stride": args.adv_stride, "target_len": args.target_len}
    if any(v is not None for v in long_window.values()) and args.model != "dct_mlp":
        given = ", ".join(f"--{k.replace('_', '-')}" for k, v in long_window.items() if v is not None)
        raise UsageError(f"{given}: only --model dct_mlp trains on long windows")
    overrides.update({k: v for k, v in long_window.items() if v is not None})
    if args.adv_horizon is not None and args.target_len is None:
        overrides["target_len"] = max(TARGET_LEN, args.adv_horizon)
    if args.optimizer:
        overrides["optimizer"] = args.optimizer
    if args.lr is not None:
        overrides["lr"] = args.lr
    if args.batch_size is not None:
        overrides["batch_size"] = args.batch_size
    if args.label_dropout is not None:
        overrides["label_dropout"] = args.label_dropout
    return overrides


class _StopFlag:
    """SIGINT / SIGTERM set a flag; the loop checks it between iterations, writes a checkpoint
    and leaves cleanly (a second Ctrl-C while saving is ignored: the checkpoint comes first)."""

    def __init__(self):
        import signal

        self.signum: int | None = None
        self._previous = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread (e.g. called from a test thread): no handler
                pass

    def _handle(self, signum, frame) -> None:
        self.signum = signum

    def restore(self) -> None:
        import signal

        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


class TrainingRun:
    """One ``predictors.train`` run: the data, the :class:`Trainer`, the run directory.

    ``start()`` resumes (``--resume``), initialises (``--init``) or begins; ``run()`` is the
    loop with its callbacks (logging, validation, checkpoint) and the stop flag; ``finish()``
    the last validation, checkpoint and full evaluation of ``best.pt``.
    """

    def __init__(self, args: argparse.Namespace, argv: Sequence[str] | None, rank: int, world_size: int,
                 device: torch.device):
        self.args, self.rank, self.world_size, self.device = args, rank, world_size, device
        self.main_rank = rank == 0
        self.argv = list(sys.argv if argv is None else argv)
        arch = architecture(args.model)
        if args.config not in arch.configs:
            raise UsageError(f"--config {args.config!r}: unknown for {args.model}; known: {', '.join(arch.configs)}")
        try:
            self.cfg = arch.get_config(args.config, **_overrides(args))
        except ValueError as exc:  # an override out of range, e.g. --adv-horizon above --target-len
            raise UsageError(f"configuration: {exc}") from None
        self.out = Path(args.out)
        self.ckpt_path, self.best_path, self.val_path = (self.out / n for n in ("checkpoint.pt", "best.pt", "val.jsonl"))
        self.train_subjects = [s for s in TRAIN_SUBJECTS if s != args.val_subject]
        self.best: dict[str, Any] = {"score": math.inf, "iteration": -1}
        self.train_seconds = 0.0
        self.writer = None
        self.resumed = False

    # -- set-up -------------------------------------------------------------------------------
    def _check_directory(self) -> None:
        args = self.args
        if args.resume:
            if not self.ckpt_path.exists():
                held = [p.name for p in (self.best_path, self.val_path) if p.exists()]
                raise UsageError(f"--resume: no checkpoint at {self.ckpt_path}" +
                                 (f" (the directory holds {', '.join(held)}: not restarting over them)" if held else
                                  "; start the run without --resume"))
            return
        if self.ckpt_path.exists():
            raise UsageError(f"{self.ckpt_path} exists; pass --resume to continue it or choose another --out")
        held = [p.name for p in (self.best_path, self.val_path) if p.exists()]
        if held:
            raise UsageError(f"{self.out} already holds a run ({', '.join(held)}) but no checkpoint.pt; "
                             "choose another --out (nothing is overwritten)")

    def _load_data(self) -> None:
        from hri_envs.motion import DataNotFoundError

        try:
            H36MDataset(self.args.data_dir, subjects=[self.args.val_subject], actions=ACTIONS, warn_missing=False)
        except (DataNotFoundError, ValueError) as exc:
            hint = (" (Human3.6M's test subject S5 is not in every copy; validate on another subject, "
                    "e.g. --val-subject 11)") if self.args.val_subject == 5 else ""
            raise UsageError(f"--val-subject {self.args.val_subject}: {exc}{hint}") from None
        try:
            self.dataset = H36MDataset(self.args.data_dir, subjects=self.train_subjects, actions=ACTIONS,
                                       warn_missing=False)
        except FileNotFoundError as exc:
            raise UsageError(str(exc)) from None

    def start(self) -> None:
        args = self.args
        self._check_directory()
        self._load_data()
        resumed = init = None
        if args.resume:
            resumed = load_checkpoint(self.ckpt_path, map_location="cpu")
            if resumed.get("model") != args.model:
                raise UsageError(f"--resume: {self.ckpt_path} holds a {resumed.get('model')!r} run, not --model "
                                 f"{args.model}")
            stats = NormalizationStats.from_dict(resumed["stats"])
        elif args.init:
            init = load_checkpoint(args.init, map_location="cpu")
            stats = NormalizationStats.from_dict(init["stats"])
        else:
            stats = training_stats(self.dataset)
        self.stats = stats
        self.windows = TrainingWindows(self.dataset, stats, seed=args.seed,
                                       window_len=SOURCE_LEN + getattr(self.cfg, "target_len", TARGET_LEN))
        self.trainer = Trainer(args.model, self.cfg, len(stats.used), self.device, seed=args.seed, rank=self.rank,
                               world_size=self.world_size)
        if resumed is not None:
            self._resume(resumed)
        elif init is not None:
            self._init(init)
        if self.main_rank:
            self.out.mkdir(parents=True, exist_ok=True)
            for stale in self.out.glob("*.tmp*"):  # left by a process killed while writing
                stale.unlink()
            (self.out / "args.json").write_text(json.dumps(
                {"argv": self.argv, "config": self.cfg.to_dict(), "train_subjects": self.train_subjects,
                 "world_size": self.world_size}, indent=2) + "\n")
            self._open_tensorboard()

    def _resume(self, data: dict[str, Any]) -> None:
        self.trainer.load_state_dict(data, str(self.ckpt_path))
        self.best = dict(data.get("best", self.best))
        if self.best_path.exists():  # best.pt may be newer than the checkpoint: never replace it by a worse one
            kept = load_checkpoint(self.best_path).get("best", {})
            if float(kept.get("score", math.inf)) < float(self.best.get("score", math.inf)):
                self.best = dict(kept)
        self.train_seconds = float(data.get("train_seconds", 0.0))
        self.resumed = True
        if self.main_rank:
            self._truncate_validation_log(self.trainer.iteration)
            _log(f"resumed {self.ckpt_path} at iteration {self.trainer.iteration}")

    def _truncate_validation_log(self, iteration: int) -> None:
        """Drop validation records past the checkpoint: the resumed run writes them again."""
        if not self.val_path.exists():
            return
        lines = self.val_path.read_text().splitlines()
        keep = [line for line in lines if line.strip() and json.loads(line).get("iteration", 0) <= iteration]
        if len(keep) != len(lines):
            tmp = self.val_path.with_name(self.val_path.name + f".tmp{os.getpid()}")
            tmp.write_text("".join(line + "\n" for line in keep))
            os.replace(tmp, self.val_path)

    def _init(self, init: dict[str, Any]) -> None:
        args, trainer = self.args, self.trainer
        # a motion_gan run may start from an L2-trained (residual_sup) generator: L2 pre-training,
        # then the adversarial phase with a fresh discriminator
        if init.get("model") != args.model and (init.get("model"), args.model) != ("residual_sup", "motion_gan"):
            raise UsageError(f"--init {args.init!r} holds a {init.get('model')!r} run, not {args.model!r}")
        keys = tuple(self.cfg.architecture())
        if init.get("model") == args.model and trainer.discriminator is not None and init.get("discriminator") is not None:
            keys += ("disc_hidden", "conditional")
        # through the dataclass, so that fields added since the file was written read as their defaults
        saved = architecture(str(init.get("model"))).config_from_dict(init["config"]).to_dict()
        check_config(args.init, saved, {k: getattr(self.cfg, k) for k in keys})
        trainer.generator.load_state_dict(init["generator"])
        if trainer.discriminator is not None and init.get("discriminator") is not None:
            trainer.discriminator.load_state_dict(init["discriminator"])
        if self.main_rank:
            _log(f"initialised from {args.init} (its iteration {init.get('iteration')})")

    def _open_tensorboard(self) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(str(self.out / "tb"), purge_step=self.trainer.iteration if self.resumed else None)
        except Exception as exc:  # tensorboard missing: keep training
            _log(f"TensorBoard disabled ({exc})")

    # -- callbacks ----------------------------------------------------------------------------
    def payload(self) -> dict[str, Any]:
        d = self.trainer.state_dict()
        d.update(stats=self.stats.to_dict(), best=self.best, train_seconds=self.train_seconds,
                 train_subjects=self.train_subjects, val_subject=self.args.val_subject)
        return d

    def save(self) -> None:
        save_checkpoint(self.ckpt_path, self.payload())

    def log_losses(self, means: dict[str, float]) -> None:
        it = self.trainer.iteration
        if self.writer is not None:
            for k, v in means.items():
                self.writer.add_scalar(f"train/{k}", v, it)
            self.writer.add_scalar("train/lr", self.trainer.lr(), it)
            self.writer.add_scalar("train/ms_per_iter", 1000 * self.train_seconds / max(1, it), it)

    def validate(self) -> None:
        args, it = self.args, self.trainer.iteration
        gen = self.trainer.generator
        res = validate(gen, self.stats, args.data_dir, args.val_subject, "all", True, self.device, args.val_windows)
        res_nl = validate(gen, self.stats, args.data_dir, args.val_subject, "all", False, self.device, args.val_windows)
        s, s_nl, s4 = score(res), score(res_nl), score(res, VAL_ACTIONS_MAIN)
        if self.writer is not None:
            for ms, e in (res.average or {}).items():
                self.writer.add_scalar(f"val/euler_{ms}ms", e, it)
            for ms, e in (res_nl.average or {}).items():
                self.writer.add_scalar(f"val_nolabel/euler_{ms}ms", e, it)
            self.writer.add_scalar("val/score_80_400", s, it)
            self.writer.add_scalar("val/score4_80_400", s4, it)
            self.writer.add_scalar("val_nolabel/score_80_400", s_nl, it)
        improved = s < self.best["score"]
        if improved:
            self.best = {"score": s, "iteration": it}
            save_checkpoint(self.best_path, self.payload())
        rec = {"iteration": it, "val_windows": args.val_windows, "score_80_400": s, "score4_80_400": s4,
               "score_nolabel_80_400": s_nl, "average": res.average, "average_nolabel": res_nl.average,
               "train_seconds": self.train_seconds, "best": improved}
        with open(self.val_path, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        _log(f"[val it {it}] S{args.val_subject} mean 80-400 ms: {s:.4f} (4 actions {s4:.4f}, no label {s_nl:.4f})"
             f"{' *best*' if improved else ''}")

    # -- the loop -----------------------------------------------------------------------------
    def _stop_everywhere(self, stop: _StopFlag) -> bool:
        local = stop.signum is not None
        if self.world_size == 1:
            return local
        import torch.distributed as dist

        flag = torch.tensor([1.0 if local else 0.0])
        dist.all_reduce(flag)  # every rank stops at the same iteration, so none waits in a collective
        return bool(flag.item() > 0)

    def run(self) -> bool:
        """Train to ``--iterations``; returns False when stopped by a signal (checkpoint written)."""
        from tqdm import tqdm

        args, trainer = self.args, self.trainer
        remaining = max(0, args.iterations - trainer.iteration)
        bar = tqdm(total=args.iterations, initial=trainer.iteration, disable=not self.main_rank, dynamic_ncols=True,
                   mininterval=1.0 if sys.stderr.isatty() else 30.0, desc=f"{args.model}/{args.config}")
        sums: dict[str, float] = {}
        count = 0
        stop = _StopFlag()
        self.trained = remaining
        try:
            t_last = time.perf_counter()
            for _ in range(remaining):
                losses = trainer.step(self.windows.sample(self.cfg.batch_size, rng=trainer.rng))
                for k, v in losses.items():
                    if not math.isnan(v):
                        sums[k] = sums.get(k, 0.0) + v
                count += 1
                it = trainer.iteration
                now = time.perf_counter()
                self.train_seconds += now - t_last
                if self.main_rank:
                    bar.update(1)
                    if it % 50 == 0 or it == args.iterations:
                        means = {k: v / count for k, v in sums.items()}
                        bar.set_postfix({k: f"{v:.4f}" for k, v in means.items()}, refresh=False)
                        self.log_losses(means)
                        sums, count = {}, 0
                    if args.val_every and it % args.val_every == 0:
                        self.validate()
                    if args.ckpt_every and it % args.ckpt_every == 0:
                        self.save()
                t_last = time.perf_counter()  # validation and checkpoint time is not training time
                if self._stop_everywhere(stop):
                    if self.main_rank:
                        self.save()
                        bar.close()
                        _log(f"stopped by signal {stop.signum} at iteration {it}: {self.ckpt_path} written; "
                             f"continue with the same command and --resume")
                    return False
        finally:
            stop.restore()
            bar.close()
        return True

    def finish(self) -> None:
        args, trainer = self.args, self.trainer
        if self.trained and (not args.val_every or trainer.iteration % args.val_every):
            self.validate()
        self.save()
        _log(f"done: {trainer.iteration} iterations, {self.train_seconds:.0f} s of training "
             f"({1000 * self.train_seconds / max(1, trainer.iteration):.1f} ms/iteration); best {self.best}")
        if not args.no_final_eval and self.best_path.exists():
            from .motion_gan.forecaster import load_generator

            gen, _, bstats, _ = load_generator(self.best_path)
            final = {}
            for tag, labels in (("labels", True), ("no_labels", False)):
                res = validate(gen, bstats, args.data_dir, args.val_subject, "all", labels, "cpu")
                final[tag] = {"results": res.to_json_dict()["results"], "average": res.average,
                              "markdown": res.to_markdown()}
                _log(f"best.pt (iteration {self.best['iteration']}) on S{args.val_subject}, {tag}:\n{res.to_markdown()}")
            final.update(best=self.best, train_seconds=self.train_seconds, iterations=trainer.iteration)
            (self.out / "final_eval.json").write_text(json.dumps(final, indent=2) + "\n")

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    try:
        _check_args(args)
        if args.threads:
            torch.set_num_threads(args.threads)
        device = _device(args.device, int(os.environ.get("LOCAL_RANK", "0")))
        run = TrainingRun(args, argv, rank, world_size, device)
        if world_size > 1:
            import torch.distributed as dist

            dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
            if device.type == "cuda":
                torch.cuda.set_device(device)
        run.start()
    except (UsageError, CheckpointError) as exc:
        raise SystemExit(f"predictors.train: error: {exc}") from None
    try:
        finished = run.run()
        if finished and run.main_rank:
            run.finish()
    finally:
        if run.main_rank:
            run.close()
    if world_size > 1:
        import torch.distributed as dist

        dist.barrier()
        dist.destroy_process_group()
    return 0 if finished else 130


if __name__ == "__main__":
    sys.exit(main())

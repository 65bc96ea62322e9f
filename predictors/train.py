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
130, also when it comes during the final validation, checkpoint or evaluation (``--resume``
then does what is left); ``--resume`` without a checkpoint is an error (never a silent
restart), a fresh run refuses a directory that already holds a run (``--overwrite`` replaces
it), a resumed run drops the validation records past its checkpoint before writing them again,
and ``best.pt`` is only replaced by a better score. TensorBoard scalars go to ``RUN_DIR/tb``;
validations to ``RUN_DIR/val.jsonl``; at the end ``RUN_DIR/final_eval.json`` holds the best
generator's full tables.

Under ``torchrun --nproc_per_node=N`` it trains with DistributedDataParallel (gloo on CPU,
nccl on CUDA): each rank draws its own batches, rank 0 validates and writes.

Export the best generator for shipping: ``python -m predictors.checkpoint export RUN_DIR/best.pt
predictors/weights/motion_gan.pt``.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence

import torch

from .architectures import MODEL_KINDS
from .checkpoint import CheckpointError
from .cli import HelpFormatter, RunError, UsageError, run_cli
from .trainer import Trainer
from .training_run import (  # noqa: F401  (re-exported: the run's pieces are part of this CLI's API)
    SCORE_MS,
    VAL_ACTIONS_MAIN,
    TrainingRun,
    score,
    validate,
)

__all__ = ["Trainer", "TrainingRun", "main", "score", "validate"]


# ---------------------------------------------------------------------------------------------
# CLI


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m predictors.train", description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter
    )
    _add_run_options(p)
    _add_model_options(p)
    return p


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """The run: what, where, how long, seeds, validation and checkpoints."""
    p.add_argument("--model", required=True, choices=MODEL_KINDS, help="the forecaster to train")
    p.add_argument("--data-dir", default=None, help="Human3.6M root (default: $HRI_H36M_DIR)")
    p.add_argument("--out", required=True, help="run directory (checkpoints, TensorBoard, validation logs)")
    p.add_argument(
        "--config",
        default="small",
        help="preset of the model's configuration (residual_sup/motion_gan: small, paper; dct_mlp: small, "
        "attention, positions: the 3D model of the MPJPE protocol)",
    )
    p.add_argument("--iterations", type=int, default=40000, help="training iterations in all")
    p.add_argument("--val-subject", type=int, default=11, help="the validation subject (left out of training)")
    p.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    p.add_argument(
        "--overwrite", action="store_true", help="replace a run already in RUN_DIR (its checkpoints, logs, best.pt)"
    )
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"), help="where to train")
    p.add_argument("--seed", type=int, default=0, help="seed of the networks and of the batches")
    p.add_argument("--val-every", type=int, default=1000, help="validate every K iterations (0: only at the end)")
    p.add_argument(
        "--val-windows",
        type=int,
        default=None,
        metavar="N",
        help="validation windows per action (default: the protocol's, 8 for exp-map models and 256 for "
        "position-space ones; the Euler score of 8 moves by about 0.01 between neighbouring checkpoints, "
        "a few hundred give a steadier choice of best.pt)",
    )
    p.add_argument(
        "--ckpt-every",
        type=int,
        default=500,
        help="write RUN_DIR/checkpoint.pt every K iterations (0: only at the end; always on Ctrl-C or SIGTERM)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch.set_num_threads (CPU; on a machine whose cores are busy, 2 threads measured "
        "about 5x slower per iteration than 1; more help only where each thread has an idle core of its own)",
    )
    p.add_argument(
        "--init",
        default=None,
        metavar="CHECKPOINT",
        help="start a new run from this checkpoint's networks (fresh optimisers, iteration 0; "
        "e.g. a lower-lr fine-tuning phase from RUN_DIR/best.pt)",
    )
    p.add_argument("--no-final-eval", action="store_true", help="skip the full evaluation of best.pt at the end")


def _add_model_options(p: argparse.ArgumentParser) -> None:
    """Overrides of the configuration: the adversarial term, long windows, the optimiser."""
    p.add_argument(
        "--lambda",
        dest="lam",
        type=float,
        default=None,
        help="lambda of equation 3 (the generator loss is L2 + L_GAN / lambda); default: the config's",
    )
    p.add_argument("--conditional", action="store_true", help="the discriminator also sees the observed frames")
    p.add_argument(
        "--adv-horizon",
        type=int,
        default=None,
        metavar="FRAMES",
        help="dct_mlp: predicted frames the discriminator judges (up to 100 = 4 s; the training "
        "windows grow to hold them)",
    )
    p.add_argument(
        "--adv-stride",
        type=int,
        default=None,
        metavar="K",
        help="dct_mlp: the discriminator reads every K-th judged frame",
    )
    p.add_argument(
        "--target-len",
        type=int,
        default=None,
        metavar="FRAMES",
        help="dct_mlp: future frames per training window (25-100; the loss stays on the first 25). "
        "Give an L2 twin the adversarial run's value so both draw the same windows",
    )
    p.add_argument("--optimizer", default=None, choices=("sgd", "adam"), help="default: the config's")
    p.add_argument("--lr", type=float, default=None, help="learning rate (default: the config's)")
    p.add_argument("--batch-size", type=int, default=None, help="windows per iteration (default: the config's)")
    p.add_argument("--label-dropout", type=float, default=None, help="default: the config's")


def _device(name: str, local_rank: int) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        if not torch.cuda.is_available():
            raise UsageError("--device cuda but CUDA is not available")
        return torch.device("cuda", local_rank)
    return torch.device("cpu")


def _check_args(args: argparse.Namespace) -> None:
    checks = [
        ("--iterations", args.iterations >= 1, "must be >= 1"),
        ("--val-every", args.val_every >= 0, "must be >= 0 (0: validate only at the end)"),
        ("--val-windows", args.val_windows is None or args.val_windows >= 1, "must be >= 1"),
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
    except CheckpointError as exc:
        raise UsageError(str(exc)) from None
    try:
        finished = run.run()
        if finished and run.main_rank:
            finished = run.finish()
    except OSError as exc:  # a full disk: the files written before are whole (atomic writes)
        raise RunError(
            f"{exc.strerror or exc} writing {exc.filename or args.out}; the files written before are whole: "
            "free some space and continue with the same command and --resume"
        ) from None
    finally:
        if run.main_rank:
            run.close()
    if world_size > 1:
        import gc

        import torch.distributed as dist

        # the DDP wrappers hold gloo work with Python references: dropped while the interpreter
        # is whole, or a rank can abort in its own teardown after a finished run
        del run.trainer
        gc.collect()
        dist.barrier()
        dist.destroy_process_group()
    return 0 if finished else 130


if __name__ == "__main__":
    run_cli(main, "predictors.train")

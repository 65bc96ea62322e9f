"""One ``predictors.train`` run: the data, the :class:`~predictors.trainer.Trainer`, the run
directory and the loop's callbacks (logging, validation with the shared evaluator, atomic
checkpoints, ``best.pt``), stopped cleanly by Ctrl-C or SIGTERM. :mod:`predictors.train` is its
command line. One run's whole life (start, loop, callbacks, finish) stays in one class here,
hence about 460 lines.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from hri_envs.files import atomic_write_text
from hri_envs.motion import ACTIONS, TRAIN_SUBJECTS, H36MDataset, NormalizationStats

from .architectures import architecture
from .checkpoint import check_config, load_checkpoint, save_checkpoint
from .cli import StopOnSignal, UsageError
from .trainer import Trainer
from .windows import SOURCE_LEN, TARGET_LEN, TrainingWindows, position_stats, training_stats

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter

VAL_ACTIONS_MAIN = ("walking", "eating", "smoking", "discussion")
SCORE_MS = (80, 160, 320, 400)


# ---------------------------------------------------------------------------------------------
# Validation


def validate(
    generator,
    stats: NormalizationStats,
    data_dir,
    subject: int,
    actions="all",
    use_labels: bool = True,
    device="cpu",
    num_windows: int | None = None,
):
    """The shared evaluator on ``generator``; returns the :class:`~predictors.results.EvaluationResult`: the Euler
    protocol for exp-map models, the 3D protocol (MPJPE, mm) for position-space ones."""
    from .evaluate import evaluate
    from .motion_gan.forecaster import GeneratorForecaster

    was_training = generator.training
    try:
        if model_space(generator) == "positions":
            from .dct_mlp.forecaster import PositionDCTMLPForecaster

            pos = PositionDCTMLPForecaster(generator=generator, device=device)
            return evaluate(pos, data_dir, subject=subject, actions=actions, num_windows=num_windows, metric="mpjpe")
        fc = GeneratorForecaster(generator, stats, device=device, use_labels=use_labels, name="generator")
        return evaluate(fc, data_dir, subject=subject, actions=actions, num_windows=num_windows)
    finally:
        generator.train(was_training)


def model_space(generator) -> str:
    """The space a generator was trained in ("expmap" unless its config says "positions")."""
    return getattr(getattr(generator, "config", None), "space", "expmap")


def takes_labels(generator) -> bool:
    """Whether the generator reads action labels (the GRU models do; dct_mlp does not)."""
    return hasattr(generator, "encode")


def score(result, actions: Sequence[str] | None = None) -> float:
    rows = [r for a, r in result.results.items() if actions is None or a in actions]
    return float(np.mean([[r[ms] for ms in SCORE_MS] for r in rows]))


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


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


#: What a run writes into its directory (``--overwrite`` removes exactly these).
RUN_FILES = ("checkpoint.pt", "best.pt", "val.jsonl", "args.json", "final_eval.json", "tb")


class TrainingRun:
    """One ``predictors.train`` run: the data, the :class:`Trainer`, the run directory.

    ``start()`` resumes (``--resume``), initialises (``--init``) or begins; ``run()`` is the
    loop with its callbacks (logging, validation, checkpoint) and the stop flag; ``finish()``
    the last validation, checkpoint and full evaluation of ``best.pt``.
    """

    def __init__(
        self, args: argparse.Namespace, argv: Sequence[str] | None, rank: int, world_size: int, device: torch.device
    ):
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
        if getattr(self.cfg, "lr_schedule", "step") == "cosine":
            # the cosine schedule spans the run: a resumed run keeps the --iterations it began with
            self.cfg = self.cfg.replace(lr_iterations=int(args.iterations))
        self.out = Path(args.out)
        self.ckpt_path, self.best_path, self.val_path = (
            self.out / n for n in ("checkpoint.pt", "best.pt", "val.jsonl")
        )
        self.train_subjects = [s for s in TRAIN_SUBJECTS if s != args.val_subject]
        self.best: dict[str, Any] = {"score": math.inf, "iteration": -1}
        self.train_seconds = 0.0
        self.writer: SummaryWriter | None = None
        self.resumed = False
        self.stop: StopOnSignal | None = None
        #: the iteration of the latest validation record (the final one is skipped when it is there)
        self.last_validated = -1
        self.space = getattr(self.cfg, "space", "expmap")
        #: the validation error: MPJPE (mm) for position-space models, the Euler error otherwise
        self.metric = "mpjpe" if self.space == "positions" else "euler"

    # -- set-up -------------------------------------------------------------------------------
    def _check_directory(self) -> None:
        args = self.args
        if args.resume and args.overwrite:
            raise UsageError("--resume and --overwrite exclude each other")
        if args.overwrite:
            return
        if args.resume:
            if not self.ckpt_path.exists():
                held = [p.name for p in (self.best_path, self.val_path) if p.exists()]
                raise UsageError(
                    f"--resume: no checkpoint at {self.ckpt_path}"
                    + (
                        f" (the directory holds {', '.join(held)}: not restarting over them)"
                        if held
                        else "; start the run without --resume"
                    )
                )
            return
        if self.ckpt_path.exists():
            raise UsageError(
                f"{self.ckpt_path} exists; pass --resume to continue it, --overwrite to replace it, "
                "or choose another --out"
            )
        held = [p.name for p in (self.best_path, self.val_path) if p.exists()]
        if held:
            raise UsageError(
                f"{self.out} already holds a run ({', '.join(held)}) but no checkpoint.pt; "
                "pass --overwrite to replace it or choose another --out"
            )

    def _load_data(self) -> None:
        from hri_envs.motion import DataNotFoundError

        try:
            H36MDataset(self.args.data_dir, subjects=[self.args.val_subject], actions=ACTIONS, warn_missing=False)
        except (DataNotFoundError, ValueError) as exc:
            hint = (
                (
                    " (Human3.6M's test subject S5 is not in every copy; validate on another subject, "
                    "e.g. --val-subject 11)"
                )
                if self.args.val_subject == 5
                else ""
            )
            raise UsageError(f"--val-subject {self.args.val_subject}: {exc}{hint}") from None
        try:
            self.dataset = H36MDataset(
                self.args.data_dir, subjects=self.train_subjects, actions=ACTIONS, warn_missing=False
            )
            # every recording the run reads, parsed now: a bad file is named (file, line) before the
            # first iteration, not at whichever batch first draws it
            self.dataset.check()
            H36MDataset(
                self.args.data_dir, subjects=[self.args.val_subject], actions=ACTIONS, warn_missing=False
            ).check()
        except (FileNotFoundError, ValueError) as exc:
            raise UsageError(str(exc)) from None

    def start(self) -> None:
        args = self.args
        self._check_directory()
        self._load_data()
        resumed = init = None
        if args.resume:
            resumed = load_checkpoint(self.ckpt_path, map_location="cpu")
            if resumed.get("model") != args.model:
                raise UsageError(
                    f"--resume: {self.ckpt_path} holds a {resumed.get('model')!r} run, not --model {args.model}"
                )
            stats = NormalizationStats.from_dict(resumed["stats"])
        elif args.init:
            init = load_checkpoint(args.init, map_location="cpu")
            stats = NormalizationStats.from_dict(init["stats"])
        else:
            stats = position_stats() if self.space == "positions" else training_stats(self.dataset)
        self.stats = stats
        self.windows = TrainingWindows(
            self.dataset,
            stats,
            seed=args.seed,
            window_len=SOURCE_LEN + getattr(self.cfg, "target_len", TARGET_LEN),
            space=self.space,
            time_reversal=getattr(self.cfg, "time_reversal", 0.0),
        )
        self.trainer = Trainer(
            args.model,
            self.cfg,
            len(stats.used),
            self.device,
            seed=args.seed,
            rank=self.rank,
            world_size=self.world_size,
        )
        if resumed is not None:
            self._resume(resumed)
        elif init is not None:
            self._init(init)
        if self.main_rank:
            self.out.mkdir(parents=True, exist_ok=True)
            if args.overwrite:  # only now: a bad argument or missing data above leaves the old run intact
                import shutil

                for name in RUN_FILES:
                    path = self.out / name
                    if path.is_dir():
                        shutil.rmtree(path)
                    elif path.exists():
                        path.unlink()
            for stale in self.out.glob("*.tmp*"):  # left by a process killed while writing
                stale.unlink()
            (self.out / "args.json").write_text(
                json.dumps(
                    {
                        "argv": self.argv,
                        "config": self.cfg.to_dict(),
                        "train_subjects": self.train_subjects,
                        "world_size": self.world_size,
                    },
                    indent=2,
                )
                + "\n"
            )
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
        self.last_validated = max((int(json.loads(line).get("iteration", -1)) for line in keep), default=-1)
        if len(keep) != len(lines):
            atomic_write_text(self.val_path, "".join(line + "\n" for line in keep))

    def _init(self, init: dict[str, Any]) -> None:
        args, trainer = self.args, self.trainer
        # a motion_gan run may start from an L2-trained (residual_sup) generator: L2 pre-training,
        # then the adversarial phase with a fresh discriminator
        if init.get("model") != args.model and (init.get("model"), args.model) != ("residual_sup", "motion_gan"):
            raise UsageError(f"--init {args.init!r} holds a {init.get('model')!r} run, not {args.model!r}")
        keys = tuple(self.cfg.architecture())
        if (
            init.get("model") == args.model
            and trainer.discriminator is not None
            and init.get("discriminator") is not None
        ):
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

            self.writer = SummaryWriter(
                str(self.out / "tb"), purge_step=self.trainer.iteration if self.resumed else None
            )
        except Exception as exc:  # tensorboard missing: keep training
            _log(f"TensorBoard disabled ({exc})")

    # -- callbacks ----------------------------------------------------------------------------
    def payload(self) -> dict[str, Any]:
        d = self.trainer.state_dict()
        d.update(
            stats=self.stats.to_dict(),
            best=self.best,
            train_seconds=self.train_seconds,
            train_subjects=self.train_subjects,
            val_subject=self.args.val_subject,
        )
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
        # a model that reads no label gives the same table without one: scored once
        res_nl = (
            validate(gen, self.stats, args.data_dir, args.val_subject, "all", False, self.device, args.val_windows)
            if takes_labels(gen)
            else res
        )
        s, s_nl, s4 = score(res), score(res_nl), score(res, VAL_ACTIONS_MAIN)
        if self.writer is not None:
            for ms, e in (res.average or {}).items():
                self.writer.add_scalar(f"val/{self.metric}_{ms}ms", e, it)
            if res_nl is not res:
                for ms, e in (res_nl.average or {}).items():
                    self.writer.add_scalar(f"val_nolabel/{self.metric}_{ms}ms", e, it)
                self.writer.add_scalar("val_nolabel/score_80_400", s_nl, it)
            self.writer.add_scalar("val/score_80_400", s, it)
            self.writer.add_scalar("val/score4_80_400", s4, it)
        improved = s < self.best["score"]
        if improved:
            self.best = {"score": s, "iteration": it}
            save_checkpoint(self.best_path, self.payload())
        rec = {
            "iteration": it,
            "metric": self.metric,
            "val_windows": res.num_windows,
            "score_80_400": s,
            "score4_80_400": s4,
            "score_nolabel_80_400": s_nl,
            "average": res.average,
            "average_nolabel": res_nl.average,
            "train_seconds": self.train_seconds,
            "best": improved,
        }
        with open(self.val_path, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        self.last_validated = it
        unit = " mm" if self.metric == "mpjpe" else ""
        no_label = f", no label {s_nl:.4f}" if res_nl is not res else ""
        _log(
            f"[val it {it}] S{args.val_subject} {self.metric} mean 80-400 ms: {s:.4f}{unit} (4 actions {s4:.4f}"
            f"{no_label}){' *best*' if improved else ''}"
        )

    # -- the loop -----------------------------------------------------------------------------
    def _stop_everywhere(self, stop: StopOnSignal) -> bool:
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
        bar = tqdm(
            total=args.iterations,
            initial=trainer.iteration,
            disable=not self.main_rank,
            dynamic_ncols=True,
            mininterval=1.0 if sys.stderr.isatty() else 30.0,
            desc=f"{args.model}/{args.config}",
        )
        sums: dict[str, float] = {}
        count = 0
        if self.stop is None:
            self.stop = StopOnSignal().install()
        stop = self.stop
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
                        self._log_stopped()
                    return False
        finally:
            bar.close()
        return True

    def _stopped(self) -> bool:
        return self.stop is not None and self.stop.signum is not None

    def _log_stopped(self) -> None:
        assert self.stop is not None
        _log(
            f"stopped by signal {self.stop.signum} at iteration {self.trainer.iteration}: {self.ckpt_path} "
            "written; continue with the same command and --resume"
        )

    def finish(self) -> bool:
        """The last validation, checkpoint and full evaluation of ``best.pt``; False when a
        signal came first (the checkpoint is written all the same, and ``--resume`` redoes
        what is missing)."""
        args, trainer = self.args, self.trainer
        if self.stop is None:
            self.stop = StopOnSignal().install()
        if self.last_validated != trainer.iteration and not self._stopped():
            self.validate()
        self.save()
        if self._stopped():
            self._log_stopped()
            return False
        _log(
            f"done: {trainer.iteration} iterations, {self.train_seconds:.0f} s of training "
            f"({1000 * self.train_seconds / max(1, trainer.iteration):.1f} ms/iteration); best {self.best}"
        )
        if not args.no_final_eval and self.best_path.exists():
            from .trained import load_generator

            gen, _, bstats, _ = load_generator(self.best_path)
            final: dict[str, Any] = {"metric": self.metric}
            tags = (("labels", True), ("no_labels", False)) if takes_labels(gen) else (("no_labels", False),)
            for tag, labels in tags:
                res = validate(gen, bstats, args.data_dir, args.val_subject, "all", labels, "cpu")
                final[tag] = {
                    "results": res.to_json_dict()["results"],
                    "average": res.average,
                    "markdown": res.to_markdown(),
                }
                _log(
                    f"best.pt (iteration {self.best['iteration']}) on S{args.val_subject}, {tag}:\n{res.to_markdown()}"
                )
                if self._stopped():
                    self._log_stopped()
                    return False
            final.update(best=self.best, train_seconds=self.train_seconds, iterations=trainer.iteration)
            atomic_write_text(self.out / "final_eval.json", json.dumps(final, indent=2) + "\n")
        return True

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self.stop is not None:
            self.stop.restore()
            self.stop = None

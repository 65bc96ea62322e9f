"""The training callbacks of :mod:`agents.train`: stop on a signal at the next step, a plain
progress bar, checkpoints and the evaluation on the same episodes every time (every file
written whole: a temporary file, then a rename), and a resumed run's earlier evaluations.
"""

from __future__ import annotations

import os
import warnings
import zipfile
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from predictors.cli import StopOnSignal

from .common import named_os_error
from .model_files import save_model, save_replay_buffer
from .run_dir import RunConfigError, RunDir


class StopWhenSignalled(BaseCallback):
    """Ends ``learn`` at the first env step after ``flag`` (a :class:`predictors.cli.StopOnSignal`)
    caught Ctrl-C or SIGTERM."""

    def __init__(self, flag: StopOnSignal):
        super().__init__()
        self.flag = flag

    def _on_step(self) -> bool:
        return not self.flag.stopped


class TqdmProgress(BaseCallback):
    """A tqdm bar of the env steps, from the steps already done (a resumed run) to ``total``
    (SB3's own bar needs ``rich`` too)."""

    def __init__(self, total: int):
        super().__init__()
        self.total = int(total)
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, initial=self.num_timesteps, unit="step", dynamic_ncols=True)

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


class AtomicCheckpointCallback(BaseCallback):
    """SB3's CheckpointCallback, written whole: ``model_<steps>_steps.zip`` (and SAC's replay
    buffer, as ``.npz``) through a temporary file and a rename, so a kill or a full disk while
    saving leaves the previous checkpoints as they were."""

    def __init__(self, save_freq: int, run: RunDir, save_replay_buffer: bool = False):
        super().__init__()
        self.save_freq, self.run, self.save_buffer = int(save_freq), run, bool(save_replay_buffer)

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            save_model(self.model, self.run.checkpoint_path(self.num_timesteps))
            if self.save_buffer:
                save_replay_buffer(self.model, self.run.replay_buffer_path(self.num_timesteps))
        return True


class SaveBest(BaseCallback):
    """``best_model.zip``, written whole, each time the evaluation finds a better mean."""

    def __init__(self, path: Path):
        super().__init__()
        self.path = path

    def _on_step(self) -> bool:
        save_model(self.model, self.path)
        return True


class SameEpisodesEvalCallback(EvalCallback):
    """EvalCallback on the same episodes every time (the eval env is reseeded with ``eval_seed``);
    it writes evaluations.npz to a temporary file that is then renamed (and removed if the
    write fails), and best_model.zip whole."""

    def __init__(self, eval_env, run: RunDir, eval_freq: int, episodes: int, eval_seed: int):
        super().__init__(
            eval_env,
            n_eval_episodes=episodes,
            eval_freq=eval_freq,
            log_path=str(run.eval_dir),
            best_model_save_path=None,
            callback_on_new_best=SaveBest(run.best_path),
            deterministic=True,
            verbose=0,
        )
        self.eval_seed = int(eval_seed)
        self.final = run.evaluations_path
        # np.savez appends ".npz" to a name without it: the temporary keeps the suffix
        self.tmp = run.eval_dir / f"evaluations.tmp{os.getpid()}.npz"
        self.log_path = str(self.tmp)

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        try:
            result = super()._on_step()
        except OSError as exc:
            self.tmp.unlink(missing_ok=True)
            raise named_os_error(exc, self.final) if exc.filename is None else exc from None
        if self.tmp.exists():
            os.replace(self.tmp, self.final)
        return result

    def restore(self, path: Path) -> None:
        """The earlier evaluations of a resumed run, so evaluations.npz keeps them and
        best_model.zip is only replaced by a better score."""
        if not path.is_file():
            return
        try:
            with np.load(path, allow_pickle=False) as data:
                timesteps, results, lengths = data["timesteps"], data["results"], data["ep_lengths"]
        except (zipfile.BadZipFile, EOFError, OSError, KeyError, ValueError) as exc:
            raise RunConfigError(
                f"{path} is truncated or not an evaluation history ({type(exc).__name__}: {exc}); remove it to "
                "resume without the earlier evaluations (best_model.zip may then be replaced by a worse one)"
            ) from None
        self.evaluations_timesteps = list(timesteps)
        self.evaluations_results = [list(r) for r in results]
        self.evaluations_length = [list(r) for r in lengths]
        if len(results):
            self.best_mean_reward = float(np.max(np.mean(results, axis=1)))


def eval_callback(eval_env, run: RunDir, eval_freq: int, n_envs: int, episodes: int, eval_seed: int):
    """The evaluation every ``eval_freq`` env steps (all ``n_envs`` together)."""
    warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
    return SameEpisodesEvalCallback(eval_env, run, max(eval_freq // n_envs, 1), episodes, eval_seed)


def progress_callback(total: int) -> tuple[BaseCallback | None, bool]:
    """(a callback, whether SB3 draws its own bar): SB3's bar with ``tqdm`` and ``rich``, else
    :class:`TqdmProgress`."""
    try:
        import rich  # noqa: F401
        import tqdm  # noqa: F401

        return None, True
    except ImportError:
        return TqdmProgress(total), False

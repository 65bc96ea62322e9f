"""The training callbacks of :mod:`agents.train`: stop on a signal at the next step, SB3's
progress bar, the evaluation on the same episodes every time, and a resumed run's earlier
evaluations.
"""

from __future__ import annotations

from pathlib import Path


class StopOnSignal:
    """Ctrl-C and SIGTERM set a flag instead of raising wherever the learner happens to be (in
    the middle of writing best_model.zip, say); a callback reads it at the next env step and
    ends ``learn`` there, so the checkpoint written after it is whole."""

    def __init__(self):
        self.signum: int | None = None
        self.previous: dict = {}

    def __enter__(self):
        import signal

        def handler(signum, frame):
            self.signum = signum

        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self.previous[sig] = signal.signal(sig, handler)
            except ValueError:  # not the main thread: signals stay as they are
                pass
        return self

    def __exit__(self, *exc):
        import signal

        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        return False

    def callback(self):
        from stable_baselines3.common.callbacks import BaseCallback

        flag = self

        class StopWhenSignalled(BaseCallback):
            def _on_step(self) -> bool:
                return flag.signum is None

        return StopWhenSignalled()


def progress_callback(total: int):
    """SB3's progress bar (needs ``tqdm`` and ``rich``), else a plain tqdm bar."""
    try:
        import rich  # noqa: F401
        import tqdm  # noqa: F401

        return None, True
    except ImportError:
        pass
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    class TqdmProgress(BaseCallback):
        def _on_training_start(self):
            self.bar = tqdm(total=total, unit="step", dynamic_ncols=True)

        def _on_step(self):
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self):
            self.bar.close()

    return TqdmProgress(), False


def eval_callback(eval_env, out: Path, eval_freq: int, n_envs: int, episodes: int, eval_seed: int):
    import warnings

    from stable_baselines3.common.callbacks import EvalCallback

    warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")

    class SameEpisodesEvalCallback(EvalCallback):
        """EvalCallback on the same episodes every time (the eval env is reseeded)."""

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.seed(eval_seed)
            return super()._on_step()

    return SameEpisodesEvalCallback(
        eval_env,
        n_eval_episodes=episodes,
        eval_freq=max(eval_freq // n_envs, 1),
        log_path=str(out / "eval"),
        best_model_save_path=str(out),
        deterministic=True,
        verbose=0,
    )


def restore_evaluations(callback, out: Path) -> None:
    """Give a resumed run's EvalCallback the earlier evaluations, so evaluations.npz keeps
    them and best_model.zip is only replaced by a better score."""
    import numpy as np

    path = out / "eval" / "evaluations.npz"
    if not path.is_file():
        return
    data = np.load(path)
    callback.evaluations_timesteps = list(data["timesteps"])
    callback.evaluations_results = [list(r) for r in data["results"]]
    callback.evaluations_length = [list(r) for r in data["ep_lengths"]]
    if len(data["results"]):
        callback.best_mean_reward = float(np.max(np.mean(data["results"], axis=1)))

"""Env construction shared by :mod:`agents.train` and :mod:`agents.evaluate`.

Env factories import ``hri_envs`` (which registers the ids) and ``predictors`` (which registers
the trained forecasters) themselves, so they work in fresh SubprocVecEnv workers, and pin
torch to one thread per process (a forecaster's GRU otherwise oversubscribes the cores).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from typing import Any

from hri_envs.files import atomic_write_text
from predictors.cli import UsageError

from .envs import check_env_id, limit_threads

NONE_WORDS = ("none", "null", "")
#: How ``make_vec_env`` runs several envs.
VEC_KINDS = ("subproc", "dummy", "native")


def parse_json(text: str | None, what: str) -> dict:
    """``--x-kwargs JSON`` -> dict (None/empty -> {})."""
    if text is None or text.strip() == "":
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{what}: not valid JSON ({exc}): {text!r}") from None
    if not isinstance(value, dict):
        raise UsageError(f"{what}: expected a JSON object, got {type(value).__name__}")
    return value


def env_kwargs_with_predictor(
    env_kwargs: dict, predictor: str | None = None, predictor_kwargs: dict | None = None
) -> dict:
    """Merge ``--predictor NAME|none`` and ``--predictor-kwargs`` into the env kwargs
    (``predictor=None`` in the result means no forecasts; an absent key the env's default)."""
    kwargs = dict(env_kwargs)
    if predictor is not None:
        kwargs["predictor"] = None if predictor.lower() in NONE_WORDS else predictor
    if predictor_kwargs:
        kwargs["predictor_kwargs"] = dict(predictor_kwargs)
    return kwargs


def make_env(
    env_id: str, env_kwargs: dict | None = None, seed: int | None = None, monitor: bool = True, threads: int | None = 1
):
    """One env (registered ids resolve in any process), Monitor-wrapped, seeded on first reset."""
    import gymnasium as gym

    check_env_id(env_id)
    if threads:
        limit_threads(threads)
    env = gym.make(env_id, **(env_kwargs or {}))
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env)
    if seed is not None:
        env.action_space.seed(seed)
    return env


class EnvFactory:
    """A picklable ``() -> env`` for SubprocVecEnv (a module-level class, so cloudpickle sends
    it by reference and the worker imports this module, hence ``hri_envs``)."""

    def __init__(self, env_id: str, env_kwargs: dict | None, seed: int | None, threads: int | None = 1):
        self.env_id, self.env_kwargs, self.seed, self.threads = env_id, dict(env_kwargs or {}), seed, threads

    def __call__(self):
        return make_env(self.env_id, self.env_kwargs, self.seed, monitor=True, threads=self.threads)


def make_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
    env_kwargs: dict | None = None,
    vec: str = "subproc",
    workers: int = 1,
):
    """``n_envs`` copies (env ``i`` seeded ``seed + i``) in a SubprocVecEnv (``vec="subproc"``),
    a DummyVecEnv (``vec="dummy"``, or whenever ``n_envs == 1``), or ``n_envs`` episodes of one
    native vector env in this process (``vec="native"``, :mod:`agents.vec_env`), or in ``workers``
    processes that each hold a native vector env of their share."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

    if vec not in VEC_KINDS:
        raise ValueError(f"vec={vec!r}: expected one of {', '.join(VEC_KINDS)}")
    if vec == "native":
        from .vec_env import make_native_vec_env

        return make_native_vec_env(env_id, n_envs, seed, env_kwargs, workers=workers)
    fns: list[Callable[[], Any]] = [
        EnvFactory(env_id, env_kwargs, None if seed is None else seed + i) for i in range(n_envs)
    ]
    venv: VecEnv
    if vec == "subproc" and n_envs > 1:
        # One env made here first: a bad id, keyword, predictor or data directory is then one
        # line from this process instead of every worker's traceback.
        make_env(env_id, env_kwargs, None, monitor=False).close()
        venv = SubprocVecEnv(fns)
    else:
        venv = DummyVecEnv(fns)
    if seed is not None:
        venv.seed(seed)
    return venv


def jsonable(value: Any) -> Any:
    """Best-effort conversion for config files (classes by dotted name, numpy to lists)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, type):
        return f"{value.__module__}:{value.__qualname__}"
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return repr(value)


def write_json(path: str | os.PathLike, data: Any) -> None:
    """``data`` as JSON, written whole; a failed write (a full disk) is an OSError naming ``path``."""
    try:
        atomic_write_text(path, json.dumps(jsonable(data), indent=2, sort_keys=False) + "\n")
    except OSError as exc:
        raise named_os_error(exc, path) from None


def named_os_error(exc: OSError, path: str | os.PathLike) -> OSError:
    """``exc`` naming ``path`` (a write into a temporary file names no file of its own)."""
    return OSError(exc.errno, exc.strerror or str(exc), str(path))


def usage_errors() -> tuple[type[BaseException], ...]:
    """The error types the commands of :mod:`agents` report as usage errors (one line, exit
    code 2) besides :class:`predictors.cli.UsageError`: a bad env keyword, an unknown name, a
    missing file."""
    import gymnasium

    return (ValueError, KeyError, TypeError, FileNotFoundError, gymnasium.error.Error)


def run_command(main: Callable[[], Any], prog: str) -> None:
    """A command's ``__main__`` guard: :func:`predictors.cli.run_cli` with :func:`usage_errors`."""
    from predictors.cli import run_cli

    run_cli(main, prog, usage_errors())

"""A training run's directory, read and written one way by ``agents.train``, ``agents.evaluate``,
``--resume`` and ``agents.demonstrate``.

Layout (:class:`RunDir`)::

    DIR/config.json                      the run (RunConfig): arguments, resolved kwargs, status
    DIR/model.zip                        the final model (a finished run)
    DIR/best_model.zip                   the best evaluation so far
    DIR/checkpoints/model_<N>_steps.zip  checkpoints (SAC: model_replay_buffer_<N>_steps.npz)
    DIR/eval/evaluations.npz             the evaluation history
    DIR/tb/                              TensorBoard logs
    DIR/.lock                            held by the one process writing the run

* The configuration is a frozen :class:`RunConfig` (with the command's arguments as a
  :class:`TrainArgs`), read by :meth:`RunConfig.from_dict` and written by
  :meth:`RunDir.write_config` only. Files of older versions read: a key they lack takes its
  default, a key this version does not know is kept and written back as it was.
* :func:`find_model` takes any model path inside a run (the directory, ``model.zip``,
  ``best_model.zip``, a checkpoint) to the model file and its run, hence the env id, the
  settings and a residual policy's base agent; an interrupted run's directory gives its latest
  checkpoint.
* :meth:`RunDir.lock` lets one process write a run at a time (an advisory ``flock``, released
  by the kernel when the holder dies, even by ``kill -9``); a second one is refused with
  :class:`RunBusyError`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import re
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from predictors.cli import UsageError

CONFIG_NAME = "config.json"
MODEL_NAME = "model.zip"
BEST_NAME = "best_model.zip"
LOCK_NAME = ".lock"
#: What a run writes into its directory (``--overwrite`` removes exactly these).
RUN_FILES = (CONFIG_NAME, MODEL_NAME, BEST_NAME, "eval", "checkpoints", "tb")
#: Of those, the ones that hold training: a directory with none of them holds no run worth keeping.
RESULT_FILES = (MODEL_NAME, BEST_NAME, "checkpoints")
_CHECKPOINT = re.compile(r"model_(\d+)_steps\.zip")


class RunConfigError(UsageError):
    """A model file or run configuration is missing, unreadable or does not fit."""


class RunBusyError(UsageError):
    """Another process is writing the run directory."""


@dataclass(frozen=True)
class TrainArgs:
    """``agents.train``'s arguments (the command line's defaults are these), as config.json's
    ``"args"`` records them."""

    env: str | None = None
    out: str | None = None
    timesteps: int | None = None
    algo: str = "ppo"
    predictor: str | None = None
    predictor_kwargs: str | None = None
    env_kwargs: str | None = None
    eval_env_kwargs: str | None = None
    n_envs: int = 32
    seed: int = 0
    workers: int = 1
    robot_model: str | None = None
    vec: str = "native"
    residual: str | None = None
    residual_scale: float = 0.5
    residual_base_obs: bool = False
    reward_scale: float = 1.0
    eval_freq: int = 10_000
    eval_episodes: int = 5
    checkpoint_freq: int = 50_000
    encoder: str = "conv"
    policy_kwargs: str | None = None
    algo_kwargs: str | None = None
    device: str = "cpu"
    threads: int = 1
    no_progress_bar: bool = False
    verbose: int = 0
    resume: bool = False
    overwrite: bool = False
    data_dir: str | None = None
    trust_model_file: bool = False

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainArgs:
        """The known keys of ``data`` (an older file's missing ones take their defaults)."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> TrainArgs:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class RunConfig:
    """A run's ``config.json`` (see the module docstring)."""

    env_id: str | None = None
    algo: str | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_env_kwargs: dict[str, Any] | None = None
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    #: a residual policy's base agent, scale and observation (None: a plain policy)
    residual: dict[str, Any] | None = None
    args: TrainArgs | None = None
    status: str = "unknown"
    command: str | None = None
    resumed: tuple[str, ...] = ()
    seeds: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, Any] = field(default_factory=dict)
    observation_shapes: dict[str, list[int]] | None = None
    timesteps_done: int | None = None
    timesteps_this_process: int | None = None
    wall_s: float | None = None
    steps_per_s: float | None = None
    error: str | None = None
    #: keys this version does not know, written back as they were
    extra: dict[str, Any] = field(default_factory=dict)

    _DICTS = ("env_kwargs", "algo_kwargs", "policy_kwargs", "seeds", "versions")

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = CONFIG_NAME) -> RunConfig:
        """A config from its JSON object; a value of the wrong kind is a :class:`RunConfigError`
        naming ``where`` and the key."""
        names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        values: dict[str, Any] = {k: v for k, v in data.items() if k in names}
        for key in (*cls._DICTS, "eval_env_kwargs", "observation_shapes", "args"):
            if values.get(key) is not None and not isinstance(values[key], dict):
                raise RunConfigError(f"{where}: {key!r} must be a JSON object, got {type(values[key]).__name__}")
        for key in cls._DICTS:
            values[key] = dict(values.get(key) or {})
        if values.get("args") is not None:
            values["args"] = TrainArgs.from_dict(values["args"])
        values["resumed"] = tuple(values.get("resumed") or ())
        return cls(**values, extra={k: v for k, v in data.items() if k not in names})

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "extra"}
        out["args"] = None if self.args is None else self.args.to_dict()
        out["resumed"] = list(self.resumed)
        return {**out, **self.extra}

    def replace(self, **changes: Any) -> RunConfig:
        return dataclasses.replace(self, **changes)

    def residual_settings(self) -> dict[str, Any] | None:
        """The residual base agent's settings, checked (None: a plain policy)."""
        from .residual import settings_from_config

        return settings_from_config({"residual": self.residual})


def model_steps(path: str | os.PathLike) -> int | None:
    """The env steps an SB3 model file was trained for (its ``num_timesteps``), None when the
    file is not a readable SB3 zip."""
    try:
        with zipfile.ZipFile(path) as archive:
            value = json.loads(archive.read("data").decode()).get("num_timesteps")
    except (zipfile.BadZipFile, EOFError, KeyError, OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return int(value) if isinstance(value, (int, float)) else None


class RunDir:
    """One run directory (see the module docstring)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.config_path = self.path / CONFIG_NAME
        self.model_path = self.path / MODEL_NAME
        self.best_path = self.path / BEST_NAME
        self.checkpoint_dir = self.path / "checkpoints"
        self.eval_dir = self.path / "eval"
        self.evaluations_path = self.eval_dir / "evaluations.npz"
        self.tb_dir = self.path / "tb"

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    # -- the configuration ---------------------------------------------------------------------
    def read_config(self) -> RunConfig | None:
        """The run's config (None when there is no config.json); a corrupt file is a
        :class:`RunConfigError` naming it and the line."""
        if not self.config_path.is_file():
            return None
        try:
            data = json.loads(self.config_path.read_text())
        except json.JSONDecodeError as exc:
            raise RunConfigError(
                f"{self.config_path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
            ) from None
        except OSError as exc:
            raise RunConfigError(f"{self.config_path}: cannot be read ({exc.strerror or exc})") from None
        if not isinstance(data, dict):
            raise RunConfigError(f"{self.config_path}: expected a JSON object, got {type(data).__name__}")
        return RunConfig.from_dict(data, str(self.config_path))

    def write_config(self, config: RunConfig) -> None:
        """``config.json``, written whole (a temporary file, then a rename)."""
        from .common import write_json

        write_json(self.config_path, config.to_dict())

    @property
    def status(self) -> str | None:
        config = self.read_config()
        return None if config is None else config.status

    # -- the model files -----------------------------------------------------------------------
    def checkpoints(self) -> list[tuple[Path, int]]:
        """(path, steps) of every ``checkpoints/model_<steps>_steps.zip``, newest first."""
        found = []
        if self.checkpoint_dir.is_dir():
            for path in self.checkpoint_dir.iterdir():
                m = _CHECKPOINT.fullmatch(path.name)
                if m and path.is_file():
                    found.append((int(m.group(1)), path))
        return [(path, steps) for steps, path in sorted(found, reverse=True)]

    def latest_checkpoint(self) -> tuple[Path, int] | None:
        found = self.checkpoints()
        return found[0] if found else None

    def checkpoint_path(self, steps: int) -> Path:
        return self.checkpoint_dir / f"model_{int(steps)}_steps.zip"

    def replay_buffer_path(self, steps: int) -> Path:
        return self.checkpoint_dir / f"model_replay_buffer_{int(steps)}_steps.npz"

    def resume_points(self) -> list[tuple[Path, int]]:
        """The model files a resumed run may continue from, the most trained first: the
        checkpoints and the final ``model.zip`` (so a finished run goes on from its last update,
        not from an older checkpoint)."""
        points = self.checkpoints()
        steps = model_steps(self.model_path) if self.model_path.is_file() else None
        if steps is not None:
            points.append((self.model_path, steps))
        # model.zip before a checkpoint of the same steps: it is the run's own final file
        return sorted(points, key=lambda p: (p[1], p[0] == self.model_path), reverse=True)

    def used(self) -> list[str]:
        """The run files present."""
        return [n for n in RUN_FILES if (self.path / n).exists()]

    def holds_results(self) -> bool:
        """Whether a model or a checkpoint is here (a run that failed before its first one holds
        nothing to keep, and does not block its corrected retry)."""
        return any((self.path / n).is_file() for n in (MODEL_NAME, BEST_NAME)) or bool(self.checkpoints())

    def remove(self, names: list[str]) -> None:
        import shutil

        for name in names:
            path = self.path / name
            if path.is_dir():
                shutil.rmtree(path)
            elif path.exists():
                path.unlink()

    # -- one writer at a time ------------------------------------------------------------------
    @contextlib.contextmanager
    def lock(self, what: str = "agents.train") -> Iterator[None]:
        """Hold the run's lock while the block runs; :class:`RunBusyError` when another process
        holds it. (Where ``fcntl`` is missing, on Windows, there is no lock.)"""
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            yield
            return
        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 200).decode(errors="replace").strip() or "another process"
                raise RunBusyError(
                    f"{self.path} is being written by {holder}: one run writes a directory at a time; "
                    "wait for it to end, or choose another --out"
                ) from None
            os.ftruncate(fd, 0)
            os.write(fd, f"{what} (pid {os.getpid()})\n".encode())
            yield
        finally:
            os.close(fd)  # releases the lock


@dataclass(frozen=True)
class RunModel:
    """A model file and the run it belongs to (None: a lone file)."""

    path: Path
    run: RunDir | None
    config: RunConfig | None
    #: how the file was chosen when the path was not a file (printed by the commands)
    note: str | None = None

    @property
    def config_or_empty(self) -> RunConfig:
        return self.config if self.config is not None else RunConfig()


def _run_of(path: Path) -> RunDir | None:
    """The run a model file lies in: the nearest directory above it holding a config.json (its
    own, or the one above ``checkpoints/``)."""
    for folder in list(path.parents)[:2]:
        if (folder / CONFIG_NAME).is_file():
            return RunDir(folder)
    return None


def find_model(path: str | os.PathLike, flag: str = "--model") -> RunModel:
    """The model at ``path`` (a run directory, ``model.zip``, ``best_model.zip``, a checkpoint,
    or such a path without ``.zip``) with its run (see the module docstring)."""
    p = Path(path)
    note = None
    if p.is_dir():
        run = RunDir(p)
        if run.model_path.is_file():
            p = run.model_path
        else:
            latest = run.latest_checkpoint()
            if latest is None:
                raise RunConfigError(
                    f"{flag} {path}: the directory holds no {MODEL_NAME} and no checkpoints/model_<steps>_steps.zip "
                    f"(status {run.status or 'unknown'!r}): is it a run of agents.train?"
                )
            p = latest[0]
            note = (
                f"{run.path} has no {MODEL_NAME} (status {run.status or 'unknown'!r}): "
                f"using its latest checkpoint, {p.relative_to(run.path)} ({latest[1]} steps)"
            )
    elif not p.is_file() and p.with_suffix(".zip").is_file():
        p = p.with_suffix(".zip")
    if not p.is_file():
        raise RunConfigError(
            f"{flag} {path}: no such model file (expected a run directory, its {MODEL_NAME} or {BEST_NAME}, "
            "or one of its checkpoints)"
        )
    owner = _run_of(p)
    return RunModel(p, owner, None if owner is None else owner.read_config(), note)


def space_shapes(space) -> dict[str, tuple[int, ...]]:
    return {k: tuple(v.shape) for k, v in space.spaces.items()}


def check_observation(model_space, env_space, model_name: str, env_desc: str) -> None:
    """Raise :class:`RunConfigError` saying, in words, how the env's observation differs from
    the one the model was trained on."""
    want, have = space_shapes(model_space), space_shapes(env_space)
    if want == have:
        return
    parts = []
    for key in sorted(set(want) | set(have)):
        if key not in have:
            parts.append(f"the model reads {key!r} {want[key]}, which {env_desc} does not give")
        elif key not in want:
            parts.append(f"{env_desc} gives {key!r} {have[key]}, which the model was not trained on")
        elif want[key] != have[key]:
            parts.append(f"{key!r} is {have[key]} in {env_desc} but {want[key]} for the model")
    raise RunConfigError(
        f"{model_name} does not fit this env's observation: "
        + "; ".join(parts)
        + " (evaluate on the env and kwargs it was trained with: see its config.json)"
    )


def env_settings(env_id: str, env_kwargs: dict[str, Any]):
    """The :class:`~hri_envs.envs.settings.EnvSettings` ``gym.make(env_id, **env_kwargs)``
    would have (the env class's defaults where the kwargs say nothing), without making it."""
    from gymnasium.envs.registration import load_env_creator

    from hri_envs import ENVIRONMENTS

    from .envs import check_env_id

    check_env_id(env_id)  # a misspelt id: the registered ones, and the closest
    if env_id not in ENVIRONMENTS:
        raise RunConfigError(f"env id {env_id!r} is not one of {', '.join(ENVIRONMENTS)}")
    cls: Any = load_env_creator(ENVIRONMENTS[env_id])
    return cls.settings_from({k: v for k, v in env_kwargs.items() if k != "render_mode"})

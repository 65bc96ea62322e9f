"""Stable-Baselines3 files written whole and read without running code.

Writing: :func:`save_model` and :func:`save_replay_buffer` write a temporary file in the same
directory and rename it, so a kill leaves the previous file intact, never a truncated one.

Reading: an SB3 zip holds weights (``*.pth``, read with ``torch.load(weights_only=True)``) and a
JSON ``data`` entry in which every value that is not plain JSON (the policy class, the spaces,
the schedules, the last observation, ...) is a cloudpickled blob that SB3 would unpickle, and
unpickling can run any code. :func:`load_model` hands SB3 a replacement for every such entry
(``custom_objects``): the spaces from the env, the schedules and policy kwargs from the run's
``config.json`` (classes only from an allow-list), the training state (last observation,
episode buffers) empty. An entry it cannot replace is refused with :class:`UntrustedModelError`
unless the caller passes ``trust=True`` (the CLIs' ``--trust-model-file``). The replay buffer
is written as a plain ``.npz`` (no pickle) for the same reason.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from hri_envs.files import atomic_write

from .algos import ALGOS, DEFAULT_POLICY_KWARGS, algo_class, default_algo_kwargs
from .common import named_os_error
from .run_dir import RunConfig, RunConfigError


class UntrustedModelError(RunConfigError):
    """A model file needs unpickling, which the caller did not allow."""


class CorruptModelError(RunConfigError):
    """A model file is truncated or not an SB3 zip."""


def save_model(model, path: str | os.PathLike) -> Path:
    """``model.save`` to ``path`` through a temporary file and a rename; a failed write (a full
    disk) is an OSError naming ``path``, and the previous file stays as it was."""
    try:
        return atomic_write(Path(path), model.save)
    except OSError as exc:
        raise named_os_error(exc, path) from None


def remove_stale_temporaries(*folders: str | os.PathLike) -> None:
    """Temporary files left by a process killed while writing."""
    for folder in folders:
        folder = Path(folder)
        if folder.is_dir():
            for stale in folder.glob("*.tmp*"):
                if stale.is_file():
                    stale.unlink()


_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save_replay_buffer(model, path: str | os.PathLike) -> Path:
    """The replay buffer's arrays as a plain ``.npz`` (atomic)."""
    buffer = model.replay_buffer
    arrays: dict[str, np.ndarray] = {"pos": np.asarray(buffer.pos), "full": np.asarray(buffer.full)}
    for name in _BUFFER_ARRAYS:
        value = getattr(buffer, name, None)
        if isinstance(value, dict):
            arrays.update({f"{name}/{k}": v for k, v in value.items()})
        elif isinstance(value, np.ndarray):
            arrays[name] = value
    # numeric arrays, read back without pickle
    try:
        return atomic_write(Path(path), lambda fh: np.savez(fh, allow_pickle=False, **arrays))
    except OSError as exc:
        raise named_os_error(exc, path) from None


def load_replay_buffer(model, path: str | os.PathLike) -> None:
    """Fill ``model.replay_buffer`` from :func:`save_replay_buffer`'s file (no pickle)."""
    buffer = model.replay_buffer
    try:
        with np.load(path, allow_pickle=False) as data:
            for key in data.files:
                if key in ("pos", "full"):
                    continue
                name, _, sub = key.partition("/")
                target = getattr(buffer, name)
                current = target[sub] if sub else target
                if current.shape != data[key].shape:
                    raise CorruptModelError(
                        f"replay buffer {path}: {key} is {data[key].shape}, the model's buffer {current.shape}"
                    )
                current[...] = data[key]
            buffer.pos, buffer.full = int(data["pos"]), bool(data["full"])
    except (zipfile.BadZipFile, EOFError, OSError, KeyError) as exc:
        raise CorruptModelError(f"replay buffer {path} is truncated or not an .npz file ({exc})") from None


def serialized_entries(path: str | os.PathLike) -> tuple[dict[str, Any], list[str]]:
    """(the zip's ``data`` JSON, the keys SB3 would unpickle); :class:`CorruptModelError`
    when the file is not a whole SB3 zip."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data").decode())
            archive.testzip()
    except (zipfile.BadZipFile, EOFError, KeyError, OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptModelError(f"{path} is truncated or not a Stable-Baselines3 model zip ({exc})") from None
    keys = [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]
    return data, keys


def _allowed_classes() -> dict[str, type]:
    import torch.nn as nn

    from .features import HRIFeaturesExtractor

    classes: dict[str, type] = {"agents.features:HRIFeaturesExtractor": HRIFeaturesExtractor}
    for name in ("ReLU", "Tanh", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Identity"):
        cls = getattr(nn, name)
        classes[f"{cls.__module__}:{cls.__qualname__}"] = cls
    return classes


def _policy_kwargs(value: dict, where: str) -> dict:
    """JSON policy kwargs (classes written as ``module:name``) with the classes resolved from an
    allow-list: a name outside it is refused, it would be an import of arbitrary code."""
    allowed = _allowed_classes()
    out = {}
    for key, item in value.items():
        if key.endswith("_class") or key == "activation_fn":
            if isinstance(item, str):
                if item not in allowed:
                    raise UntrustedModelError(
                        f"{where}: policy_kwargs {key}={item!r} is not one of the known classes "
                        f"({', '.join(sorted(allowed))}); pass --trust-model-file to load it anyway"
                    )
                item = allowed[item]
        out[key] = item
    return out


def _replacements(algo: str, env, config: RunConfig, where: str) -> dict[str, Any]:
    from stable_baselines3.common.utils import FloatSchedule as get_schedule_fn

    cls = algo_class(algo)
    algo_kwargs = {**default_algo_kwargs(algo), **config.algo_kwargs}
    policy_kwargs = dict(config.policy_kwargs or DEFAULT_POLICY_KWARGS[algo])
    if "features_extractor_class" not in policy_kwargs:
        policy_kwargs["features_extractor_class"] = "agents.features:HRIFeaturesExtractor"
    import gymnasium as gym

    policy = "MultiInputPolicy" if isinstance(env.observation_space, gym.spaces.Dict) else "MlpPolicy"
    lr = algo_kwargs.get("learning_rate", 3e-4)
    out: dict[str, Any] = {
        "policy_class": cls.policy_aliases[policy],
        "policy_kwargs": _policy_kwargs(policy_kwargs, where),
        "observation_space": env.observation_space,
        "action_space": env.action_space,
        "learning_rate": lr,
        "lr_schedule": get_schedule_fn(lr),
        # training state: SB3 resets the env and starts empty episode buffers when these are None
        "_last_obs": None,
        "_last_episode_starts": None,
        "_last_original_obs": None,
        "ep_info_buffer": None,
        "ep_success_buffer": None,
        # SB3 picks the buffer class from the observation space when this is None
        "rollout_buffer_class": None,
        "replay_buffer_class": None,
        "action_noise": None,
        "train_freq": algo_kwargs.get("train_freq", 1),
    }
    if algo == "ppo":
        out["clip_range"] = get_schedule_fn(algo_kwargs.get("clip_range", 0.2))
        vf = algo_kwargs.get("clip_range_vf")
        out["clip_range_vf"] = None if vf is None else get_schedule_fn(vf)
    return out


def load_model(
    cls,
    path: str | os.PathLike,
    env,
    config: RunConfig | dict | None = None,
    trust: bool = False,
    **kwargs,
):
    """``cls.load(path, env=env, ...)`` without unpickling anything (see the module docstring);
    ``trust=True`` lets SB3 unpickle the entries that cannot be replaced. Weights that are not
    plain tensors (a ``policy.pth`` holding pickled objects) are an :class:`UntrustedModelError`."""
    import pickle

    path = Path(path)
    algo = cls.__name__.lower()
    data, keys = serialized_entries(path)
    where = str(path)
    if not isinstance(config, RunConfig):
        config = RunConfig.from_dict(dict(config or {}), where)
    replacements = _replacements(algo, env, config, where)
    unknown = [k for k in keys if k not in replacements]
    if unknown and not trust:
        raise UntrustedModelError(
            f"refusing to load {path}: its entries {', '.join(unknown)} are pickled Python objects, and "
            "unpickling a file can run any code in it; pass --trust-model-file only for a file you made yourself"
        )
    custom = {k: replacements[k] for k in keys if k in replacements}
    try:
        return cls.load(path, env=env, custom_objects=custom, **kwargs)
    except pickle.UnpicklingError as exc:  # torch.load(weights_only=True) refused what the weights hold
        raise UntrustedModelError(
            f"refusing to load {path}: its weights hold Python objects that are not tensors, and loading them "
            f"could run code ({' '.join(str(exc).split())[:160]})"
        ) from None


def load_policy(path: Path, config: RunConfig, venv, algo: str | None = None, trust: bool = False, **kwargs):
    """A run's model on ``venv``: the algorithm ``algo``, else the run's, else PPO then SAC (the
    one whose weights load). Errors are one-line :class:`RunConfigError` s."""
    algo = algo or (config.algo or "").lower() or None
    if algo is not None and algo not in ALGOS:
        raise RunConfigError(f"{path.parent / 'config.json'}: algo {algo!r} is not one of {ALGOS}")
    error: Exception | None = None
    for name in [algo] if algo else list(ALGOS):
        try:
            return load_model(algo_class(name), path, venv, config, trust=trust, **kwargs)
        except RunConfigError:
            raise
        except Exception as exc:  # not this algorithm: try the next
            error = exc
    raise RunConfigError(f"cannot load {path}: {' '.join(str(error).split())[:300]}")

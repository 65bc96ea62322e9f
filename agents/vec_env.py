"""The native vector envs as a Stable-Baselines3 ``VecEnv`` (``agents.train --vec native``).

:class:`NativeVecEnv` wraps ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point",
autoreset_mode="same_step")`` (:mod:`hri_envs.envs.vector`): SB3 resets finished episodes
itself in the same step and wants the last observation of an episode in
``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``, which is what
Gymnasium's same-step autoreset gives (``final_obs``) once the batched infos are split per env.
Episode statistics for SB3's logger and evaluation (``infos[i]["episode"]``) come from
``VecMonitor``, which :func:`make_native_vec_env` adds.

Many cores: :class:`SubprocNativeVecEnv` runs K worker processes, each holding a native vector
env of its share of the N episodes (one batched forecaster call per worker and step), behind
one SB3 ``VecEnv`` (``agents.train --vec native --workers K``). Episode ``i`` is seeded
``seed + i`` whichever worker holds it, so K workers replay what one vector env of N replays.
A worker that dies (killed, out of memory) is a :class:`WorkerDiedError` naming it, its process
id, its episodes and its exit code; the others are then stopped.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvWrapper


class WorkerDiedError(RuntimeError):
    """A worker process of :class:`SubprocNativeVecEnv` is gone."""


class NativeVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over one :class:`hri_envs.envs.vector.PepperHRIVectorEnv` (same-step autoreset)."""

    def __init__(self, vector_env: Any) -> None:
        from gymnasium.vector import AutoresetMode

        if vector_env.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ValueError("NativeVecEnv needs a vector env made with autoreset_mode='same_step'")
        self.vector_env = vector_env
        super().__init__(vector_env.num_envs, vector_env.single_observation_space, vector_env.single_action_space)
        self._actions: np.ndarray | None = None
        self._seeds: list[int | None] = [None] * self.num_envs
        self.render_mode = vector_env.render_mode

    # -- the VecEnv interface ----------------------------------------------------------------
    def reset(self):
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, _ = self.vector_env.reset(seed=seeds)
        self._seeds = [None] * self.num_envs
        self._reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.vector_env.step(self._actions)
        dones = terminated | truncated
        per_env = _split_infos(infos, self.num_envs)
        final = infos.get("final_obs")
        for i in np.flatnonzero(dones):
            per_env[i]["terminal_observation"] = final[i]
            per_env[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, per_env

    def close(self) -> None:
        self.vector_env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.vector_env.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        if seed is None:
            return [None] * self.num_envs
        self._seeds = [int(seed) + i for i in range(self.num_envs)]
        return list(self._seeds)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The vector env's attribute (the same for every episode: its settings)."""
        return [getattr(self.vector_env.unwrapped, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.vector_env.unwrapped, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        method = getattr(self.vector_env.unwrapped, method_name)
        return [method(*method_args, **method_kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


def _worker(remote, parent_remote, env_id: str, n: int, env_kwargs: dict) -> None:
    """A worker process: one native vector env of ``n`` episodes, driven over a pipe."""
    import signal

    import gymnasium as gym

    parent_remote.close()
    # Ctrl-C reaches the whole process group: the parent stops at the next step and closes the
    # workers, so a worker must not die under it mid-step
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    from .envs import ensure_registered, limit_threads

    ensure_registered()
    limit_threads(1)
    venv = NativeVecEnv(
        gym.make_vec(
            env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode="same_step", **env_kwargs
        )
    )
    try:
        while True:
            command, data = remote.recv()
            if command == "step":
                venv.step_async(data)
                remote.send(venv.step_wait())
            elif command == "reset":
                if data is not None:
                    venv._seeds = list(data)
                remote.send(venv.reset())
            elif command == "get_attr":
                remote.send(venv.get_attr(data))
            elif command == "render":
                remote.send(venv.get_images())
            elif command == "close":
                break
    except EOFError:  # the parent is gone
        pass
    finally:
        venv.close()
        remote.close()


class SubprocNativeVecEnv(VecEnv):
    """K worker processes, each a native vector env of its share of ``n_envs`` episodes, as one
    SB3 ``VecEnv`` (see the module docstring)."""

    def __init__(self, env_id: str, n_envs: int, workers: int, env_kwargs: dict | None = None):
        import multiprocessing as mp

        import gymnasium as gym

        if not 1 <= workers <= n_envs:
            raise ValueError(f"workers must be in [1, n_envs={n_envs}], got {workers}")
        sizes = [n_envs // workers + (1 if k < n_envs % workers else 0) for k in range(workers)]
        self._bounds = np.cumsum([0] + sizes)
        ctx = mp.get_context("forkserver") if "forkserver" in mp.get_all_start_methods() else mp.get_context("spawn")
        self._remotes, self._processes = [], []
        for size in sizes:
            remote, work_remote = ctx.Pipe()
            proc = ctx.Process(
                target=_worker, args=(work_remote, remote, env_id, size, dict(env_kwargs or {})), daemon=True
            )
            proc.start()
            work_remote.close()
            self._remotes.append(remote)
            self._processes.append(proc)
        probe = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", **(env_kwargs or {}))
        super().__init__(n_envs, probe.single_observation_space, probe.single_action_space)
        probe.close()
        self._seeds: list[int | None] = [None] * n_envs
        self._closed = False
        self._broken = False

    def _chunks(self, values):
        return [values[a:b] for a, b in zip(self._bounds[:-1], self._bounds[1:])]

    @staticmethod
    def _join_obs(parts: list[dict]) -> dict:
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def _died(self, k: int) -> WorkerDiedError:
        proc = self._processes[k]
        proc.join(timeout=2)
        code = proc.exitcode
        how = "still running" if code is None else f"killed by signal {-code}" if code < 0 else f"exit code {code}"
        first, last = int(self._bounds[k]), int(self._bounds[k + 1]) - 1
        self._broken = True
        return WorkerDiedError(
            f"env worker {k} of {len(self._processes)} (pid {proc.pid}, episodes {first}-{last}) died ({how})"
        )

    def _send(self, k: int, message) -> None:
        try:
            self._remotes[k].send(message)
        except (BrokenPipeError, ConnectionResetError, EOFError, OSError):
            raise self._died(k) from None

    def _recv(self, k: int):
        try:
            return self._remotes[k].recv()
        except (BrokenPipeError, ConnectionResetError, EOFError, OSError):
            raise self._died(k) from None

    def reset(self):
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        for k, chunk in enumerate(self._chunks(seeds) if seeds else [None] * len(self._remotes)):
            self._send(k, ("reset", chunk))
        self._seeds = [None] * self.num_envs
        return self._join_obs([self._recv(k) for k in range(len(self._remotes))])

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        for k, chunk in enumerate(self._chunks(actions)):
            self._send(k, ("step", chunk))

    def step_wait(self):
        results = [self._recv(k) for k in range(len(self._remotes))]
        obs = self._join_obs([r[0] for r in results])
        rewards = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos = [info for r in results for info in r[3]]
        return obs, rewards, dones, infos

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        if seed is None:
            return [None] * self.num_envs
        self._seeds = [int(seed) + i for i in range(self.num_envs)]
        return list(self._seeds)

    def close(self) -> None:
        if self._closed:
            return
        for remote in self._remotes:
            try:
                remote.send(("close", None))
            except (BrokenPipeError, ConnectionResetError, EOFError, OSError):
                pass
        for proc in self._processes:
            # after a death the others may be blocked sending a step's result nobody reads
            proc.join(timeout=1 if self._broken else 10)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
        for remote in self._remotes:
            remote.close()
        self._closed = True

    def get_images(self) -> Sequence[np.ndarray | None]:
        for k in range(len(self._remotes)):
            self._send(k, ("render", None))
        return [image for k in range(len(self._remotes)) for image in self._recv(k)]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        self._send(0, ("get_attr", attr_name))
        value = self._recv(0)[0]
        count = self.num_envs if indices is None else len([indices] if isinstance(indices, int) else list(indices))
        return [value] * count

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError("SubprocNativeVecEnv: the workers' settings are fixed when they start")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise AttributeError("SubprocNativeVecEnv: no env methods across the workers")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        count = self.num_envs if indices is None else len([indices] if isinstance(indices, int) else list(indices))
        return [False] * count


class VecScaleReward(VecEnvWrapper):
    """The rewards of ``venv`` times ``scale``, for the learner only (``agents.train
    --reward-scale``): the episode statistics (``infos[i]["episode"]``, from the
    ``VecMonitor`` underneath) and the evaluation env keep the env's own rewards.

    PPO's value targets grow as ``reward / (1 - gamma)``. With a long discount (PepperFollow's
    0.98: returns near 50) the value head needs tens of thousands of steps to reach them, its
    advantages meanwhile mostly noise, and the value loss's gradient is some 60 times the
    policy's in the features extractor they share and in the one gradient-norm clip SB3
    applies to both; a scale of about ``1 - gamma`` brings the returns near the per-step reward.
    """

    def __init__(self, venv: VecEnv, scale: float) -> None:
        super().__init__(venv)
        self.scale = float(scale)

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, (rewards * self.scale).astype(np.float32), dones, infos


def _split_infos(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's batched infos (``key`` arrays with ``_key`` masks) -> one dict per env."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        mask = infos.get(f"_{key}", np.ones(n, dtype=bool))
        for i in np.flatnonzero(mask):
            out[i][key] = value[i]
    return out


def make_native_vec_env(env_id: str, n_envs: int, seed: int | None, env_kwargs: dict | None = None, workers: int = 1):
    """A Monitor-ed SB3 VecEnv of ``n_envs`` episodes of ``env_id`` in one native vector env, or
    split over ``workers`` processes (episode ``i`` seeded ``seed + i`` on the first reset, as
    ``make_vec_env`` seeds its envs)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    from .envs import check_env_id, limit_threads

    check_env_id(env_id)
    limit_threads(1)
    kwargs = dict(env_kwargs or {})
    if workers > 1:
        # one vector env made here first: a bad keyword is one line from this process
        gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", **kwargs).close()
        inner: VecEnv = SubprocNativeVecEnv(env_id, n_envs, workers, kwargs)
    else:
        vector_env = gym.make_vec(
            env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", autoreset_mode="same_step", **kwargs
        )
        inner = NativeVecEnv(vector_env)
    venv = VecMonitor(inner)
    if seed is not None:
        venv.seed(seed)
    return venv

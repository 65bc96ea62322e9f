"""The native vector envs as a Stable-Baselines3 ``VecEnv`` (``agents.train --vec native``).

:class:`NativeVecEnv` wraps ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point",
autoreset_mode="same_step")`` (:mod:`hri_envs.envs.vector`): SB3 resets finished episodes
itself in the same step and wants the last observation of an episode in
``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``, which is what
Gymnasium's same-step autoreset gives (``final_obs``) once the batched infos are split per env.
Episode statistics for SB3's logger and evaluation (``infos[i]["episode"]``) come from
``VecMonitor``, which :func:`make_native_vec_env` adds.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv


class NativeVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over one :class:`hri_envs.envs.vector.PepperHRIVectorEnv` (same-step autoreset)."""

    def __init__(self, vector_env):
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


def make_native_vec_env(env_id: str, n_envs: int, seed: int | None, env_kwargs: dict | None = None):
    """A Monitor-ed SB3 VecEnv of ``n_envs`` episodes of ``env_id`` in one native vector env
    (episode ``i`` seeded ``seed + i`` on the first reset, as ``make_vec_env`` seeds its envs)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    from .common import check_env_id, limit_threads

    check_env_id(env_id)
    limit_threads(1)
    vector_env = gym.make_vec(
        env_id,
        num_envs=n_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode="same_step",
        **(env_kwargs or {}),
    )
    venv = VecMonitor(NativeVecEnv(vector_env))
    if seed is not None:
        venv.seed(seed)
    return venv

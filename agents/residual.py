"""Residual policies: a learned correction added to a scripted agent's action.

The env receives ``clip(base + scale * clip(correction, -1, 1), -1, 1)``, where ``base`` is the
scripted agent's action for the very observation the policy is shown and ``correction`` is
the policy's action in ``[-1, 1]^12``. With the last layer of the policy's mean set to zero
(:func:`zero_initial_correction`) the deterministic policy plays the script exactly, so
training starts at the script's score and exploration noise starts around it.

``scale`` (default :data:`DEFAULT_SCALE` = 0.5, half the action range) bounds how far the
policy can move from the script. Measured on Human3.6M (PepperAnticipate-v0, training subjects,
16 x 400 steps): the gap between the pose 400 ms ahead and the last seen pose, i.e. the
correction a zero-velocity base would need, is at most 0.25 for 84.6 % of joint-steps, 0.5 for
94.2 % and 1.0 for 98.5 %. A bound of 0.5 therefore reaches nearly every useful correction
while PPO's initial noise (``log_std_init`` -1.5, std 0.22 in correction units) is 0.11 in
action units, half that of a plain policy.

The policy sees the env's observation unchanged by default: both bases are a frame of a stream
the policy already reads (``forecast`` at the horizon, the last ``history`` frame) and
:class:`agents.features.HRIFeaturesExtractor` passes each window's raw frames through a linear
skip. ``base_in_obs=True`` adds the base action as a ``"base_action"`` (12,) entry.

Three forms, one rule (:func:`residual_action`)::

    from agents.residual import ResidualWrapper, ResidualVectorWrapper, VecResidual, zero_initial_correction

    env = ResidualWrapper(gym.make("hri_envs/PepperAnticipate-v0"), "forecast_retarget")  # one env
    venv = ResidualVectorWrapper(gym.make_vec(ID, num_envs=32, vectorization_mode="vector_entry_point"),
                                 "forecast_retarget")  # a Gymnasium vector env, batched
    venv = VecResidual(sb3_vec_env, "forecast_retarget")  # any SB3 VecEnv (agents.train's)
    model = zero_initial_correction(PPO("MultiInputPolicy", venv, ...))

``agent`` is a name of :data:`RESIDUAL_AGENTS` or any object with SB3's ``predict`` (a
scripted agent, a frozen model) or a callable ``obs -> action``; it must give the same action
for the same observation, or a zero correction would not reproduce it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

from predictors.cli import UsageError

#: Scripted agents a residual policy can start from: deterministic functions of the observation
#: (``random`` is not, so a zero correction would not reproduce its score).
RESIDUAL_AGENTS = ("retarget", "forecast_retarget", "follow", "forecast_follow")
DEFAULT_SCALE = 0.5
BASE_KEY = "base_action"
#: How the env's action is made, as config.json records it.
RULE = "clip(base + scale * clip(correction, -1, 1), -1, 1)"


def check_residual_agent(name: str) -> str:
    """``name`` if it is one of :data:`RESIDUAL_AGENTS`, else a ValueError listing them."""
    if name not in RESIDUAL_AGENTS:
        why = " (random is not a function of the observation)" if name == "random" else ""
        raise UsageError(f"--residual {name!r}: unknown base agent{why}; known: {', '.join(RESIDUAL_AGENTS)}")
    return name


def check_scale(scale: float) -> float:
    scale = float(scale)
    if not 0.0 < scale <= 2.0:
        raise UsageError(f"--residual-scale must be in (0, 2] (the action range is 2 wide), got {scale}")
    return scale


def residual_action(base: np.ndarray, correction: np.ndarray, scale: float) -> np.ndarray:
    """The action the env receives (:data:`RULE`), float32."""
    correction = np.clip(np.asarray(correction, dtype=np.float32), -1.0, 1.0)
    base = np.asarray(base, dtype=np.float32)
    return np.clip(base + np.float32(scale) * correction.reshape(base.shape), -1.0, 1.0).astype(np.float32)


def _base_fn(agent: Any, env, observation_space: spaces.Space) -> tuple[Callable[[dict], np.ndarray], str]:
    """(observation -> base action, the agent's name) for a name, a ``predict`` object or a callable."""
    if isinstance(agent, str):
        from .scripted import make_agent

        check_residual_agent(agent)
        if agent == "forecast_retarget" and "forecast" not in getattr(observation_space, "spaces", {}):
            raise ValueError(
                "--residual forecast_retarget needs an env with a predictor (the observation has no 'forecast')"
            )
        agent_obj, name = make_agent(agent, env), agent
    else:
        agent_obj, name = agent, getattr(type(agent), "__name__", "custom")
    if hasattr(agent_obj, "predict"):
        return (lambda obs: np.asarray(agent_obj.predict(obs, deterministic=True)[0], dtype=np.float32)), name
    if callable(agent_obj):
        return (lambda obs: np.asarray(agent_obj(obs), dtype=np.float32)), name
    raise TypeError(f"agent {agent!r}: expected a name, an object with predict(obs) or a callable obs -> action")


def _with_base_space(space: spaces.Space, width: int) -> spaces.Dict:
    if not isinstance(space, spaces.Dict):
        raise TypeError(f"base_in_obs needs a Dict observation space, got {space}")
    if BASE_KEY in space.spaces:
        raise ValueError(f"the observation already has a {BASE_KEY!r} entry")
    return spaces.Dict({**space.spaces, BASE_KEY: spaces.Box(-1.0, 1.0, (width,), np.float32)})


def _with_base(obs: dict, base: np.ndarray) -> dict:
    return {**obs, BASE_KEY: base}


def _check_scale_and_space(scale: float, action_space: spaces.Space) -> tuple[float, int]:
    scale = check_scale(scale)
    if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1:
        raise TypeError(f"a residual needs a flat Box action space, got {action_space}")
    if not (np.all(action_space.low == -1.0) and np.all(action_space.high == 1.0)):
        raise ValueError("a residual needs the action space [-1, 1]^n (the rule clips to it)")
    return scale, int(action_space.shape[0])


class _ResidualSteps:
    """What the Gymnasium wrappers share: the base action of the latest observation, the
    observation the policy sees, and the corrected action the env is given."""

    env: Any
    scale: float
    base_in_obs: bool
    _base_of: Any
    base_action: np.ndarray | None
    agent_name: str

    def _configure(self, agent, scale, base_in_obs, action_space, observation_space) -> spaces.Dict | None:
        """Set the scale, the base agent and whether the base is observed; returns the observation
        space with the base in it when it is (else None)."""
        self.scale, width = _check_scale_and_space(scale, action_space)
        self.base_in_obs = bool(base_in_obs)
        self._base_of, self.agent_name = _base_fn(agent, self.env, observation_space)
        self.base_action = None
        return _with_base_space(observation_space, width) if self.base_in_obs else None

    def _observe(self, obs: dict) -> dict:
        self.base_action = self._base_of(obs)
        return _with_base(obs, self.base_action) if self.base_in_obs else obs

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._observe(obs), info

    def _corrected(self, correction) -> np.ndarray:
        if self.base_action is None:
            raise gym.error.ResetNeeded("call reset before step")
        return residual_action(self.base_action, correction, self.scale)


class ResidualWrapper(_ResidualSteps, gym.Wrapper):
    """One Gymnasium env whose action is a correction to ``agent``'s (see the module docstring)."""

    def __init__(self, env: gym.Env, agent: Any = "forecast_retarget", scale: float = DEFAULT_SCALE, base_in_obs=False):
        super().__init__(env)
        space = self._configure(agent, scale, base_in_obs, env.action_space, env.observation_space)
        if space is not None:
            self.observation_space = space

    def step(self, correction):
        obs, reward, terminated, truncated, info = self.env.step(self._corrected(correction))
        return self._observe(obs), reward, terminated, truncated, info


class ResidualVectorWrapper(_ResidualSteps, gym.vector.VectorWrapper):
    """A Gymnasium vector env (e.g. ``gym.make_vec(..., vectorization_mode="vector_entry_point")``)
    whose actions are corrections; the base actions of all envs in one batched call."""

    def __init__(self, env, agent: Any = "forecast_retarget", scale: float = DEFAULT_SCALE, base_in_obs=False):
        super().__init__(env)
        space = self._configure(agent, scale, base_in_obs, env.single_action_space, env.single_observation_space)
        if space is not None:
            self.single_observation_space = space
            self.observation_space = gym.vector.utils.batch_space(space, env.num_envs)

    def step(self, corrections):
        obs, rewards, terminated, truncated, infos = self.env.step(self._corrected(corrections))
        if self.base_in_obs and infos.get("final_obs") is not None:
            # same-step autoreset: a finished episode's last observation, in the policy's form
            final = np.array(infos["final_obs"], dtype=object, copy=True)
            for i, last in enumerate(final):
                if last is not None:
                    final[i] = _with_base(last, self._base_of(last))
            infos = {**infos, "final_obs": final}
        return self._observe(obs), rewards, terminated, truncated, infos


class VecResidual(VecEnvWrapper):
    """Any SB3 ``VecEnv`` (native, native workers, subproc, dummy) whose actions are
    corrections; the base actions of all envs in one batched call, from the observations
    the policy is given (after an autoreset: the new episode's first)."""

    def __init__(self, venv, agent: Any = "forecast_retarget", scale: float = DEFAULT_SCALE, base_in_obs=False):
        scale, width = _check_scale_and_space(scale, venv.action_space)
        base_of, name = _base_fn(agent, venv, venv.observation_space)
        obs_space = _with_base_space(venv.observation_space, width) if base_in_obs else None
        super().__init__(venv, observation_space=obs_space)
        self.scale, self.base_in_obs, self.agent_name = scale, bool(base_in_obs), name
        self._base_of = base_of
        self.base_action: np.ndarray | None = None

    def _observe(self, obs: dict) -> dict:
        self.base_action = self._base_of(obs).reshape(self.num_envs, -1)
        return _with_base(obs, self.base_action) if self.base_in_obs else obs

    def reset(self):
        return self._observe(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        if self.base_action is None:
            raise RuntimeError("VecResidual: reset before step")
        self.venv.step_async(residual_action(self.base_action, actions, self.scale))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        if self.base_in_obs:
            for info in infos:
                last = info.get("terminal_observation")
                if last is not None:  # PPO bootstraps a truncated episode's value from it
                    info["terminal_observation"] = _with_base(last, self._base_of(last))
        return self._observe(obs), rewards, dones, infos


def zero_initial_correction(model):
    """Zero the layer that outputs the policy's mean action (weights and bias), so the
    deterministic correction is exactly 0 until training moves it: PPO/A2C's ``action_net``,
    SAC's ``actor.mu`` (tanh(0) = 0). Returns the model."""
    import torch

    policy = model.policy
    layer = getattr(policy, "action_net", None)
    if layer is None and hasattr(policy, "actor"):
        layer = getattr(policy.actor, "mu", None)
    if not isinstance(layer, torch.nn.Linear):
        raise TypeError(f"zero_initial_correction: no linear mean-action layer in {type(policy).__name__}")
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()
    return model


def settings_from_config(config: dict) -> dict | None:
    """A run's residual settings (``config.json``'s ``"residual"``), None for a plain policy."""
    residual = config.get("residual")
    if not residual:
        return None
    if not isinstance(residual, dict) or "agent" not in residual:
        raise ValueError(f"config.json: 'residual' must be an object naming its 'agent', got {residual!r}")
    return {
        "agent": check_residual_agent(str(residual["agent"])),
        "scale": check_scale(residual.get("scale", DEFAULT_SCALE)),
        "base_in_obs": bool(residual.get("base_in_obs", False)),
    }


def wrap_vec_env(venv, settings: dict | None):
    """``venv`` in a :class:`VecResidual` of ``settings`` (unchanged when None)."""
    if not settings:
        return venv
    return VecResidual(venv, settings["agent"], settings["scale"], settings["base_in_obs"])


__all__ = [
    "BASE_KEY",
    "DEFAULT_SCALE",
    "RESIDUAL_AGENTS",
    "RULE",
    "ResidualVectorWrapper",
    "ResidualWrapper",
    "VecResidual",
    "check_residual_agent",
    "residual_action",
    "settings_from_config",
    "wrap_vec_env",
    "zero_initial_correction",
]

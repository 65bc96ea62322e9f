"""Scripted agents: the paper's retargeting demonstration and the random floor.

They read the env's default ``"pepper"`` representation, where every frame of ``history``
and ``forecast`` is already the person retargeted onto Pepper in action units, so acting is
choosing a frame. Observations may be batched (a VecEnv) or single.
"""

from __future__ import annotations

import numpy as np

from .envs import env_attr
from .follow import FollowAgent, ForecastFollowAgent


def _batched(obs: dict) -> tuple[dict, bool]:
    single = obs["history"].ndim == 2
    return ({k: v[None] for k, v in obs.items()} if single else obs), single


class _ScriptedAgent:
    #: The actions it plays: Pepper's 12 head and arm targets (None: any env's own action space).
    action_shape: tuple[int, ...] | None = (12,)

    def __init__(self, env=None):
        self.env = env
        if env is not None:
            rep = env_attr(env, "representation", "pepper")
            if rep != "pepper":
                raise ValueError(f"{type(self).__name__} needs representation='pepper', the env has {rep!r}")

    def act(self, obs: dict) -> np.ndarray:  # (B, ...) -> (B, 12)
        raise NotImplementedError

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs, single = _batched(observation)
        action = np.clip(self.act(obs), -1.0, 1.0).astype(np.float32)
        return (action[0] if single else action), state


class RetargetAgent(_ScriptedAgent):
    """Retargets the latest observed pose (what the paper's robot does while it can see)."""

    def act(self, obs):
        return obs["history"][:, -1]


class ForecastRetargetAgent(_ScriptedAgent):
    """Retargets the forecaster's pose at the target horizon (the paper's demonstration of
    the predicted motion, and what it keeps doing once blinded).

    ``horizon`` is the 1-based forecast frame to play; by default the env's target horizon
    (``env.unwrapped.horizon``; 1 when the target is the current pose, i.e. the next frame).
    """

    def __init__(self, env=None, horizon: int | None = None):
        super().__init__(env)
        if horizon is None:
            horizon = max(int(env_attr(env, "horizon", 1)), 1)
        self.horizon = int(horizon)

    def act(self, obs):
        if "forecast" not in obs:
            raise ValueError("forecast_retarget needs an env with a predictor (the observation has no 'forecast')")
        forecast = obs["forecast"]
        return forecast[:, min(self.horizon, forecast.shape[1]) - 1]


class RandomAgent(_ScriptedAgent):
    """Uniform random actions: the floor."""

    action_shape = None

    def __init__(self, env=None, seed: int | None = None):
        self.env = env
        self.rng = np.random.default_rng(seed)
        self.shape = _action_shape(env) or (12,)

    def act(self, obs):
        return self.rng.uniform(-1.0, 1.0, size=(obs["history"].shape[0], *self.shape))


AGENTS = {"retarget": RetargetAgent, "forecast_retarget": ForecastRetargetAgent, "random": RandomAgent}
AGENTS.update(follow=FollowAgent, forecast_follow=ForecastFollowAgent)  # PepperFollow-v0's (agents.follow)


def _action_shape(env) -> tuple[int, ...] | None:
    """One env's action shape (a vector env's single one), or None when ``env`` shows no space
    (None, or an object that only carries the env's settings)."""
    space = getattr(env, "single_action_space", getattr(env, "action_space", None))
    shape = getattr(space, "shape", None)
    return tuple(shape) if isinstance(shape, tuple) else None


def make_agent(name: str, env=None, **kwargs):
    """The scripted agent ``name`` for ``env``; a ValueError names the agents that fit when its
    actions are not the env's (a mimicry agent on the follow env, say)."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; known: {', '.join(AGENTS)}")
    wanted = getattr(AGENTS[name], "action_shape", None)
    shape = _action_shape(env)
    if wanted is not None and shape is not None and shape != tuple(wanted):
        fits = [n for n, c in AGENTS.items() if getattr(c, "action_shape", None) in (None, shape)]
        raise ValueError(
            f"agent {name!r} plays actions of shape {tuple(wanted)}, the env's are {shape}: use one of {', '.join(fits)}"
        )
    return AGENTS[name](env, **kwargs)

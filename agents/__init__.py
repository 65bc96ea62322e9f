"""Agents for the hri_envs environments: scripted baselines and (later) SB3 policies.

Scripted agents follow Stable-Baselines3's ``predict(obs, state, episode_start,
deterministic) -> (action, state)`` shape, so ``evaluate_policy`` runs them unchanged.
"""

from .scripted import AGENTS, ForecastRetargetAgent, RandomAgent, RetargetAgent, make_agent

__all__ = ["AGENTS", "ForecastRetargetAgent", "RandomAgent", "RetargetAgent", "make_agent"]

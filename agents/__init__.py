"""Agents for the hri_envs environments: scripted baselines and SB3 policies.

Scripted agents follow Stable-Baselines3's ``predict(obs, state, episode_start,
deterministic) -> (action, state)`` shape, so ``evaluate_policy`` runs them unchanged.
:class:`HRIFeaturesExtractor` (:mod:`agents.features`) encodes the Dict observation for SB3's
``MultiInputPolicy``; ``python -m agents.train`` and ``python -m agents.evaluate`` are the CLIs.
"""

from .scripted import AGENTS, ForecastRetargetAgent, RandomAgent, RetargetAgent, make_agent


def __getattr__(name):  # the extractor imports torch/SB3: only when asked for
    if name == "HRIFeaturesExtractor":
        from .features import HRIFeaturesExtractor

        return HRIFeaturesExtractor
    raise AttributeError(f"module 'agents' has no attribute {name!r}")


__all__ = ["AGENTS", "ForecastRetargetAgent", "HRIFeaturesExtractor", "RandomAgent", "RetargetAgent", "make_agent"]

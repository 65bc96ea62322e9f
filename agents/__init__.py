"""Agents for the hri_envs environments: scripted baselines and SB3 policies.

Scripted agents follow Stable-Baselines3's ``predict(obs, state, episode_start,
deterministic) -> (action, state)`` shape, so ``evaluate_policy`` runs them unchanged.
:class:`HRIFeaturesExtractor` (:mod:`agents.features`) encodes the Dict observation for SB3's
``MultiInputPolicy``.

The library: :mod:`agents.run_dir` (a run directory: its config, model files, checkpoints,
lock and status), :mod:`agents.algos` (the algorithms and their defaults),
:mod:`agents.model_files` (model files written whole and read without unpickling),
:mod:`agents.common` (envs), :mod:`agents.residual`, :mod:`agents.demonstration` (the
demonstration loop). The command lines over it, thin: ``python -m agents.train``,
``python -m agents.evaluate`` and ``python -m agents.demonstrate``; their errors end through
:func:`predictors.cli.run_cli` (a usage error: one line, exit code 2).
"""

from .scripted import AGENTS, ForecastRetargetAgent, RandomAgent, RetargetAgent, make_agent


def __getattr__(name):  # the extractor imports torch/SB3: only when asked for
    if name == "HRIFeaturesExtractor":
        from .features import HRIFeaturesExtractor

        return HRIFeaturesExtractor
    raise AttributeError(f"module 'agents' has no attribute {name!r}")


__all__ = ["AGENTS", "ForecastRetargetAgent", "HRIFeaturesExtractor", "RandomAgent", "RetargetAgent", "make_agent"]

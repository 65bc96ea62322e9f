"""The learning algorithms ``agents.train`` offers and their default settings: the one table of
each, read by training, resuming and loading alike.

The SB3 classes are looked up by name (:func:`algo_class`) so that importing this module
imports neither torch nor Stable-Baselines3.
"""

from __future__ import annotations

from typing import Any

#: ``--algo`` choices.
ALGOS = ("ppo", "sac")

#: Default hyper-parameters (``--algo-kwargs`` overrides any of them), tuned on PepperMimic-v0
#: with 32 native vector envs (the README's "PPO that learns the task"). Tracking is nearly
#: myopic (the reward scores the pose reached 40 ms after each action): gamma 0.8 gives lower-
#: variance advantages than 0.95 and learned faster; 64 steps x 32 envs per rollout.
DEFAULT_ALGO_KWARGS: dict[str, dict[str, Any]] = {
    "ppo": dict(
        n_steps=64,
        batch_size=512,
        n_epochs=5,
        learning_rate=3e-4,
        gamma=0.8,
        gae_lambda=0.9,
        clip_range=0.2,
        ent_coef=0.0,
    ),
    "sac": dict(
        buffer_size=100_000,
        learning_starts=1_000,
        batch_size=256,
        learning_rate=3e-4,
        gamma=0.95,
        train_freq=1,
        gradient_steps=1,
    ),
}
#: PPO's defaults for a residual policy (``--residual``), over the ones above. The script it
#: corrects is near a local optimum, so the gain is a small signal in noisy returns: with the
#: settings above the correction drifted about zero; a shorter discount, a 4x larger rollout
#: and batch, a third of the step size and twice the epochs measured ahead of the script on
#: PepperAnticipate-v0 (the README's "Policies that start from the script").
RESIDUAL_PPO_KWARGS: dict[str, Any] = dict(gamma=0.5, learning_rate=1e-4, n_steps=128, batch_size=1024, n_epochs=10)

DEFAULT_POLICY_KWARGS: dict[str, dict[str, Any]] = {
    "ppo": dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.5),
    "sac": dict(net_arch=[128, 128]),
}

#: The number of envs the PPO defaults were tuned with: their batch is a quarter of the rollout.
TUNED_N_ENVS = 32


def algo_class(name: str) -> Any:
    """The Stable-Baselines3 class of ``--algo NAME``."""
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    if name not in classes:
        raise ValueError(f"algo {name!r} is not one of {', '.join(ALGOS)}")
    return classes[name]


def default_algo_kwargs(algo: str, residual: bool = False) -> dict[str, Any]:
    """``agents.train``'s hyper-parameters for ``algo`` before ``--algo-kwargs``, for the
    :data:`TUNED_N_ENVS` envs they were tuned with (:func:`algo_kwargs_for` scales them)."""
    kwargs = dict(DEFAULT_ALGO_KWARGS[algo])
    if residual and algo == "ppo":
        kwargs.update(RESIDUAL_PPO_KWARGS)
    return kwargs


def algo_kwargs_for(algo: str, n_envs: int, given: dict[str, Any], residual: bool = False) -> dict[str, Any]:
    """The defaults with ``given`` (``--algo-kwargs``) over them, for ``n_envs`` envs: a PPO
    batch that was not given keeps the defaults' share of the rollout (a quarter of
    ``n_steps * n_envs``, 512 with the 32 envs they were tuned with), so that every mini-batch is
    whole (SB3 warns of a truncated one otherwise) and an epoch takes four gradient steps at
    any ``--n-envs``."""
    kwargs = {**default_algo_kwargs(algo, residual), **given}
    if algo == "ppo" and "batch_size" not in given:
        rollout = int(kwargs["n_steps"]) * int(n_envs)
        tuned = int(default_algo_kwargs(algo, residual)["n_steps"]) * TUNED_N_ENVS
        share = max(rollout * int(kwargs["batch_size"]) // tuned, 1)
        # the largest batch up to that share that divides the rollout (the share itself, usually)
        kwargs["batch_size"] = next(b for b in range(min(share, rollout), 0, -1) if rollout % b == 0)
    return kwargs

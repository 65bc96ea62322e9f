"""``agents.train --reward-scale``: the learner's rewards are scaled, the logged episodes are not,
and on PepperFollow-v0 with its long discount the scale is what lets the policy's gradient count."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import hri_envs  # noqa: F401  (registers the ids)
from agents import train as train_cli
from predictors.cli import UsageError

torch.set_num_threads(1)
FOLLOW = "hri_envs/PepperFollow-v0"
SHORT = {"episode_steps": 20, "robot_model": "kinematic"}


def _follow_venv(n: int, seed: int, scale: float | None = None):
    from agents.common import make_vec_env
    from agents.vec_env import VecScaleReward

    venv = make_vec_env(FOLLOW, n, seed, dict(SHORT), vec="native")
    return venv if scale is None else VecScaleReward(venv, scale)


def test_the_learner_gets_the_rewards_times_the_scale_and_the_episodes_keep_the_envs():
    plain, scaled = _follow_venv(3, 5), _follow_venv(3, 5, scale=0.02)
    try:
        assert np.array_equal(plain.reset()["path"], scaled.reset()["path"])
        rng = np.random.default_rng(0)
        returns, episodes = np.zeros((2, 3)), []
        for _ in range(20):  # one whole episode each (20 steps, no collision this close to the start)
            action = rng.uniform(-1, 1, (3, 3)).astype(np.float32)
            _, r_plain, d_plain, i_plain = plain.step(action)
            _, r_scaled, d_scaled, i_scaled = scaled.step(action)
            assert r_scaled.dtype == np.float32
            np.testing.assert_allclose(r_scaled, 0.02 * r_plain, rtol=1e-6)
            assert np.array_equal(d_plain, d_scaled)
            returns += [r_plain, r_scaled]
            episodes += [(a["episode"]["r"], b["episode"]["r"]) for a, b in zip(i_plain, i_scaled) if "episode" in a]
        assert len(episodes) == 3 and all(a == b for a, b in episodes)  # VecMonitor's returns: the env's own
        np.testing.assert_allclose([a for a, _ in episodes], returns[0], rtol=1e-5)
        assert 0.5 < returns[0].mean() / 20 < 1.3  # per step: the band and facing terms, about 1
    finally:
        plain.close()
        scaled.close()


def _gradient_norms(scale: float) -> tuple[float, float]:
    """(policy loss, value loss) gradient norms of a new PepperFollow PPO after one rollout
    with gamma 0.98, over every parameter (SB3 clips their sum's norm at once)."""
    from stable_baselines3 import PPO

    from agents.algos import DEFAULT_POLICY_KWARGS
    from agents.features import HRIFeaturesExtractor

    torch.manual_seed(0)
    venv = _follow_venv(8, 0, scale=scale)
    policy_kwargs = dict(DEFAULT_POLICY_KWARGS["ppo"], features_extractor_class=HRIFeaturesExtractor)
    model = PPO("MultiInputPolicy", venv, n_steps=128, batch_size=1024, gamma=0.98, seed=0, policy_kwargs=policy_kwargs)
    _, callback = model._setup_learn(1024, None)
    callback.on_training_start(locals(), globals())
    model.collect_rollouts(venv, callback, model.rollout_buffer, n_rollout_steps=128)
    data = next(model.rollout_buffer.get(1024))
    values, log_prob, _ = model.policy.evaluate_actions(data.observations, data.actions)
    advantages = (data.advantages - data.advantages.mean()) / (data.advantages.std() + 1e-8)
    losses = (
        -(advantages * torch.exp(log_prob - data.old_log_prob)).mean(),
        0.5 * ((data.returns - values[:, 0]) ** 2).mean(),
    )
    norms = []
    for loss in losses:
        model.policy.zero_grad()
        loss.backward(retain_graph=True)
        norms.append(float(torch.sqrt(sum((p.grad**2).sum() for p in model.policy.parameters() if p.grad is not None))))
    venv.close()
    return norms[0], norms[1]


@pytest.mark.slow
def test_with_the_long_discount_the_value_gradient_dwarfs_the_policys_unless_the_rewards_are_scaled():
    policy, value = _gradient_norms(1.0)
    assert value > 10 * policy, (policy, value)
    policy, value = _gradient_norms(0.02)  # 1 - gamma: returns about the per-step reward
    assert value < 3 * policy, (policy, value)


def test_a_bad_reward_scale_is_a_usage_error_and_a_run_records_its_scale(tmp_path):
    base = ["--env", FOLLOW, "--timesteps", "64", "--out", str(tmp_path / "r")]
    for bad in ("0", "-1", "nan", "inf"):
        with pytest.raises(UsageError, match=f"--reward-scale must be a finite number > 0, got {float(bad)}"):
            train_cli.main([*base, "--reward-scale", bad])
    args = train_cli.parse_args([*base, "--reward-scale", "0.02"])
    assert args.reward_scale == 0.02 and train_cli.parse_args(base).reward_scale == 1.0
    config = train_cli.run_config(args)
    assert json.loads(json.dumps(config.to_dict(), default=str))["args"]["reward_scale"] == 0.02

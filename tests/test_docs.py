"""The site's generated pages: one per registered env id, each with its keyword table (every
keyword of EnvSettings, with a meaning), spaces, reward terms and version history. (``make docs``
builds the whole site with warnings as errors; this checks the generator without Sphinx's build.)"""

from __future__ import annotations

import sys
from dataclasses import fields
from pathlib import Path

import gymnasium as gym
import pytest

import hri_envs
from hri_envs.envs.settings import EnvSettings

pytest.importorskip("sphinx", reason="the docs extra of `dev` (Sphinx) is not installed")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_ext"))
import hri_docs  # noqa: E402


def test_every_keyword_has_a_type_and_a_meaning():
    docs = hri_docs._keyword_docs()
    for f in fields(EnvSettings):
        if f.init:
            kind, meaning = docs.get(f.name, ("", ""))
            assert kind and len(meaning) > 10, f"EnvSettings's Parameters section lacks {f.name!r}"


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(hri_envs.ENVIRONMENTS))
def test_env_page(env_id):
    page = hri_docs._env_page(env_id, hri_envs.ENVIRONMENTS[env_id])
    assert page.startswith(f"{env_id}\n{'=' * len(env_id)}\n")
    for section in ("Keywords", "Spaces", "Reward terms", "Version history"):
        assert f"\n{section}\n{'-' * len(section)}\n" in page
    env = gym.make(env_id)
    env.reset(seed=0)
    *_, info = env.step(env.action_space.sample())
    settings_class, obs_space = type(env.unwrapped.settings), env.observation_space
    env.close()
    for f in fields(settings_class):
        if f.init:
            assert f"* - ``{f.name}``" in page
    terms = [key for key in info if key.startswith("reward_")]
    assert len(terms) >= 3  # every env scores with named terms, and the page lists each
    for key in terms:
        assert f'``info["{key}"]``' in page
    for key, space in obs_space.spaces.items():  # every observation key with its shape
        assert f"* - ``{key}``" in page and f"``{space.shape}``" in page
    assert page.count("\n## ") == 0  # the docstring's headings became sections

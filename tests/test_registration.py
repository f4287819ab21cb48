"""Registered ids: ``max_episode_steps`` equals the environment's own episode length."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import grasp_env
from grasp_env.config import EnvConfig


@pytest.mark.parametrize("env_id", grasp_env.VARIANT_IDS)
def test_registered_time_limit_is_the_environment_episode_length(env_id):
    spec = gym.spec(env_id)
    assert spec.max_episode_steps == EnvConfig.from_kwargs(**spec.kwargs).episode_steps
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == env.unwrapped.config.episode_steps


def test_the_environment_truncates_itself_at_episode_steps():
    env = gym.make(grasp_env.ENV_ID, episode_steps=4, max_episode_steps=-1)  # -1: no TimeLimit
    assert env.spec.max_episode_steps is None
    env.reset(seed=0)
    hold = np.zeros(env.action_space.shape, np.float32)
    flags = [env.step(hold)[2:4] for _ in range(4)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])

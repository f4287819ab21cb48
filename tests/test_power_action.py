"""PowerActionSACPolicy (agents/learn/power.py): SAC acting in a power-law action space."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import SAC

from agents.evaluate import load_certificate
from agents.learn import single_threaded_torch
from agents.learn.hold import HoldStillSAC
from agents.learn.hyperparams import parse_entry
from agents.learn.power import PowerActionSACPolicy, power_map
from agents.learn.ppo import PPOConfig, SB3Agent, sb3_policy
from agents.learn.train import env_factory

STEPS = 200
POWER = 3.0
KW = {"learning_starts": 100, "batch_size": 32, "train_freq": 4, "buffer_size": 1000, "seed": 3,
      "device": "cpu"}


@functools.cache
def _make_env():
    single_threaded_torch()  # as in training; torch's thread pool is slow on the shared cores
    return env_factory("square", load_certificate("square", None, "largest"), "sparse", 15)


class _Record(gym.Wrapper):
    """Records the actions the environment executes."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.executed: list[np.ndarray] = []

    def step(self, action):
        self.executed.append(np.asarray(action, float).ravel().copy())
        return self.env.step(action)


def _model(cls=SAC, **kw) -> tuple[SAC, _Record]:
    env = _Record(_make_env()())
    policy_kwargs = {"net_arch": [8], "action_power": POWER}
    return cls(PowerActionSACPolicy, env, policy_kwargs=policy_kwargs, **KW, **kw).learn(STEPS), env


def test_power_map_is_odd_monotone_and_keeps_the_box():
    a = np.linspace(-1.0, 1.0, 41)
    m = power_map(a, POWER)
    np.testing.assert_allclose(m, -power_map(-a, POWER))
    assert np.all(np.diff(m) > 0) and m[0] == -1.0 and m[-1] == 1.0
    np.testing.assert_allclose(power_map(m, 1.0 / POWER), a, atol=1e-12)
    assert power_map(np.array([0.5]), 1.0)[0] == 0.5


def test_the_buffer_holds_agent_actions_and_the_environment_gets_their_power():
    model, env = _model()
    buf = model.replay_buffer
    stored = buf.actions[: buf.pos].reshape(buf.pos, -1)
    executed = np.array(env.executed)
    assert np.all(np.abs(stored) <= 1.0) and len(executed) == len(stored)
    np.testing.assert_allclose(power_map(stored, POWER), executed, atol=1e-5)
    # the warm-up's uniform environment actions are stored as their cube roots: larger than they are
    assert np.mean(np.abs(stored[:100])) > np.mean(np.abs(executed[:100])) + 0.1


def test_predict_and_a_loaded_model_give_the_power_of_the_actors_output(tmp_path):
    model, _ = _model()
    obs = _make_env()().reset(seed=0)[0]
    with torch.no_grad():
        raw = model.actor(torch.as_tensor(obs[None]), deterministic=True).numpy()[0]
    expected = power_map(raw, POWER)
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0].ravel(), expected, atol=1e-6)
    model.save(tmp_path / "m.zip")
    loaded = SB3Agent.load(tmp_path / "m.zip", 4, 1, "sac", "sac")
    assert isinstance(loaded.model.policy, PowerActionSACPolicy)
    assert loaded.model.policy.action_power == POWER
    np.testing.assert_allclose(loaded.act(obs).ravel(), expected, atol=1e-6)


def test_holds_stay_holds():
    model, env = _model(HoldStillSAC, hold_prob=0.5)
    buf = model.replay_buffer
    held = np.all(buf.actions[: buf.pos].reshape(buf.pos, -1) == 0.0, axis=1)
    assert held.any()
    assert np.all(np.array(env.executed)[held] == 0.0)


def test_bad_power_settings_are_refused():
    with pytest.raises(ValueError, match="action_power"):
        SAC(PowerActionSACPolicy, _make_env()(), policy_kwargs={"action_power": 0.5}, **KW)
    hp = parse_entry({"n_timesteps": 10, "policy_kwargs": "dict(net_arch=[8], action_power=3.0)"})
    assert sb3_policy(PPOConfig(hp, algo="sac"))[0] is PowerActionSACPolicy
    with pytest.raises(ValueError, match="action_power needs SAC"):
        sb3_policy(PPOConfig(hp, algo="ppo"))

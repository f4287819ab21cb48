"""The asymmetric actor-critic (agents.learn.asymmetric): the actor never reads the privileged
entries, the critic does, and a trained model runs on proprio observations."""

from __future__ import annotations

import json
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from agents.evaluate import load_certificate
from agents.learn.asymmetric import (
    ActorMask,
    AsymmetricActorCriticPolicy,
    PadPrivileged,
    pad_privileged,
)
from agents.learn.ppo import SB3Agent
from agents.learn.train import TrainSpec, env_factory, rl_env_factories, train_agent
from scripts import learning

PROPRIO, PRIVILEGED = 9, 4  # four fingers: 2 x 4 positions + time; the object's x, y, cos, sin


def _state_space() -> gym.spaces.Box:
    return gym.spaces.Box(-1.0, 1.0, (PROPRIO + PRIVILEGED,), np.float32)


def test_the_actor_mask_zeroes_the_privileged_entries_even_when_they_are_nan():
    mask = ActorMask(_state_space(), PRIVILEGED)
    obs = th.arange(2 * (PROPRIO + PRIVILEGED), dtype=th.float32).reshape(2, -1)
    obs[:, PROPRIO:] = float("nan")
    out = mask(obs)
    assert out.shape == obs.shape and th.isfinite(out).all()
    assert th.equal(out[:, :PROPRIO], obs[:, :PROPRIO]) and not out[:, PROPRIO:].any()
    with pytest.raises(ValueError, match="privileged_dims"):
        ActorMask(_state_space(), PROPRIO + PRIVILEGED)


def _model(tmp_path) -> PPO:
    env = env_factory("I-beam", load_certificate("I-beam", None, "largest"), episode_steps=4,
                      obs_type="state")()
    return PPO(AsymmetricActorCriticPolicy, env, n_steps=8, batch_size=8, seed=0, device="cpu",
               policy_kwargs={"privileged_dims": PRIVILEGED, "log_std_init": -1.0})


def test_actions_ignore_the_privileged_entries_and_values_read_them(tmp_path):
    policy = _model(tmp_path).policy
    rng = np.random.default_rng(0)
    base = th.as_tensor(rng.uniform(-1, 1, (5, PROPRIO + PRIVILEGED)), dtype=th.float32)
    other = base.clone()
    other[:, PROPRIO:] = th.as_tensor(rng.uniform(-1, 1, (5, PRIVILEGED)), dtype=th.float32)
    with th.no_grad():
        a0 = policy.get_distribution(base).distribution.mean
        a1 = policy.get_distribution(other).distribution.mean
        v0, v1 = policy.predict_values(base), policy.predict_values(other)
    assert th.equal(a0, a1)
    assert not th.allclose(v0, v1)
    assert policy.pi_features_extractor is not policy.vf_features_extractor


def test_a_saved_model_acts_on_proprio_observations_as_on_the_state(tmp_path):
    model = _model(tmp_path)
    model.save(tmp_path / "m.zip")
    agent = SB3Agent.load(tmp_path / "m.zip", 4, 1)
    assert agent.privileged_dims == PRIVILEGED
    state = np.random.default_rng(1).uniform(-1, 1, PROPRIO + PRIVILEGED).astype(np.float32)
    agent.reset()
    a = agent.act(state[:PROPRIO])  # padded with NaN, which the actor masks
    expected, _ = model.predict(state, deterministic=True)
    assert np.all(np.isfinite(a)) and np.allclose(a, expected.reshape(4, 2), atol=1e-6)


def test_the_padding_wrapper_keeps_the_proprio_entries_and_appends_nan():
    cert = load_certificate("I-beam", None, "largest")
    env = PadPrivileged(env_factory("I-beam", cert, episode_steps=4)(), _state_space())
    obs, _ = env.reset(seed=3)
    raw, _ = env.env.reset(seed=3)
    assert env.observation_space == _state_space() and obs.shape == (PROPRIO + PRIVILEGED,)
    assert np.array_equal(obs[:PROPRIO], raw) and np.isnan(obs[PROPRIO:]).all()
    assert np.isnan(pad_privileged(np.zeros((2, PROPRIO)), 3)[:, PROPRIO:]).all()
    with pytest.raises(ValueError, match="larger"):
        PadPrivileged(env_factory("I-beam", cert, episode_steps=4)(), env.env.observation_space)


def test_train_spec_accepts_a_privileged_critic_for_proprio_ppo_only():
    spec = TrainSpec("ppo", "I-beam", critic_obs="state")
    assert spec.name == "ppo-sparse-asym" and spec.env_kwargs == {}
    with pytest.raises(ValueError, match="unknown critic_obs"):
        TrainSpec("ppo", critic_obs="pixels")
    for bad in ({"algo": "sac"}, {"obs_type": "state"}, {"history": 2}, {"residual": 0.1}):
        with pytest.raises(ValueError, match="asymmetric"):
            replace(spec, **bad)
    make_train, make_eval = rl_env_factories(spec, load_certificate("I-beam", None, "largest"))
    assert make_train().observation_space.shape == (PROPRIO + PRIVILEGED,)
    obs, _ = make_eval().reset(seed=0)
    assert np.isnan(obs[PROPRIO:]).all() and np.isfinite(obs[:PROPRIO]).all()


def test_the_asymmetric_variants_are_the_goal_grasp_variants_with_a_state_critic():
    for shape in learning.ASYM_SHAPES:
        spec = learning.VARIANTS[f"ppo-asym-{shape}"][1]
        assert spec.critic_obs == "state" and spec.obs_type == "proprio"
        assert f"ppo-asym-{shape}" in learning.PLAIN
        settings = learning.load_shape_settings(learning.ASYM_SHAPE_SETTINGS).get(shape, {})
        assert replace(spec, critic_obs=None, **{k: getattr(learning.VARIANTS[f"ppo-goal-{shape}"][1], k)
                                                  for k in settings}) == \
            learning.VARIANTS[f"ppo-goal-{shape}"][1]


def test_a_tiny_asymmetric_run_trains_and_is_evaluated_on_proprio(tmp_path):
    spec = replace(learning.VARIANTS["ppo-asym-I-beam"][1], steps=1024, eval_freq=1024, eval_episodes=2)
    s = train_agent(spec, load_certificate("I-beam", None, "largest"), tmp_path, progress=False)
    assert s["config"]["privileged_dims"] == PRIVILEGED and s["env_steps"] >= 1024
    meta = json.loads((tmp_path / "I-beam" / spec.name / "train.json").read_text())
    assert meta["spec"]["obs_type"] == "proprio" and meta["spec"]["critic_obs"] == "state"
    assert np.load(tmp_path / "I-beam" / spec.name / "evaluations.npz")["timesteps"].size >= 1

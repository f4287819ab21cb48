"""Learned agents on tiny budgets: history stacking, BC, DAgger, PPO (every reward mode), save/load."""

import json

import numpy as np
import pytest
from fake_certificates import square_pinwheel

from agents.baselines import CentroidAgent
from agents.learn.bc import BCConfig, episode_arrays, train_bc
from agents.learn.dagger import DaggerConfig, train_dagger
from agents.learn.history import HistoryBuffer, history_stack, stack_episode
from agents.learn.policy import TorchPolicyAgent
from agents.learn.ppo import PPOConfig, SB3Agent, train_ppo
from agents.learn.rollout import rollout
from agents.learn.train import TrainSpec, env_factory, train_agent
from grasp_env.env import SensorlessGraspEnv

TINY_PPO = dict(n_envs=2, n_steps=64, batch_size=64, n_epochs=1, eval_episodes=1)


def test_history_buffer_and_episode_stacking_agree():
    obs = np.arange(12, dtype=np.float32).reshape(4, 3)
    buf = HistoryBuffer(3)
    first = buf.reset(obs[0])
    assert np.array_equal(first, np.tile(obs[0], 3))
    buf.push(obs[1])
    third = buf.push(obs[2])
    assert np.array_equal(third, obs[:3].ravel())
    assert np.array_equal(stack_episode(obs, 3)[3], obs[1:4].ravel())
    with pytest.raises(ValueError):
        HistoryBuffer(0)


def test_history_stack_wrapper_matches_history_buffer():
    env = history_stack(SensorlessGraspEnv(shape="T", n_fingers=3, episode_steps=5), 4)
    raw = SensorlessGraspEnv(shape="T", n_fingers=3, episode_steps=5)
    obs, _ = env.reset(seed=0)
    buf = HistoryBuffer(4)
    assert obs.shape == (4 * 7,) and env.observation_space.contains(obs)
    assert np.array_equal(obs, buf.reset(raw.reset(seed=0)[0]))
    rng = np.random.default_rng(0)
    for _ in range(4):  # the window fills up and then slides, oldest observation first
        a = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        obs2, *_ = env.step(a)
        assert np.array_equal(obs2[:-7], obs[7:])
        assert np.array_equal(obs2, buf.push(raw.step(a)[0]))
        obs = obs2
    with pytest.raises(ValueError):
        history_stack(SensorlessGraspEnv(shape="T", n_fingers=3, obs_type="pixels"), 2)


def _teacher_episodes(n=3, steps=40):
    env = SensorlessGraspEnv(shape="T", n_fingers=3, episode_steps=steps)
    teacher = CentroidAgent(env.shape, env.config)
    return env, teacher, [rollout(env, teacher, s) for s in range(n)]


def test_bc_fits_teacher_and_round_trips(tmp_path):
    env, teacher, eps = _teacher_episodes()
    data = [(e.observations, e.actions) for e in eps]
    x, y = episode_arrays(data, 2)
    assert x.shape == (sum(len(e.actions) for e in eps), 2 * 7) and y.shape[1] == 6
    agent, losses = train_bc(data, 3, BCConfig(history=2, epochs=40, hidden=(32,)))
    assert losses[-1] < 0.5 * losses[0]
    agent.save(tmp_path / "p.pt")
    back = TorchPolicyAgent.load(tmp_path / "p.pt")
    obs, _ = env.reset(seed=9)
    agent.reset()
    back.reset()
    assert np.allclose(agent.act(obs), back.act(obs))
    with pytest.raises(ValueError):
        episode_arrays([(np.zeros((3, 7)), np.zeros((3, 3, 2)))], 1)


def test_dagger_aggregates_labelled_data():
    make = lambda: SensorlessGraspEnv(shape="T", n_fingers=3, episode_steps=30)  # noqa: E731
    env = make()
    teacher = CentroidAgent(env.shape, env.config)
    agent, log = train_dagger(
        make,
        teacher,
        3,
        DaggerConfig(
            iterations=3, episodes_per_iteration=2, bc=BCConfig(epochs=2, hidden=(16,), min_updates=50)
        ),
        progress=False,
    )
    assert log.beta == [1.0, 0.5, 0.25]
    assert log.samples == sorted(log.samples) and log.samples[0] > 0 and log.env_steps == log.samples[-1]
    assert agent.act(env.reset(seed=0)[0]).shape == (3, 2)


@pytest.mark.parametrize("reward", ["sparse", "dense", "certificate", "tracking"])
def test_ppo_tiny_budget_every_reward_mode(tmp_path, reward):
    cert = square_pinwheel()
    make = env_factory("square", cert, reward, episode_steps=30)
    cfg = PPOConfig(total_steps=256, eval_every=128, history=2 if reward == "sparse" else 1, **TINY_PPO)
    agent, curve, summary = train_ppo(make, 4, cfg, tmp_path, progress=False)
    assert summary["env_steps"] >= 256
    assert [c["timesteps"] for c in curve][0] == 0 and curve[-1]["timesteps"] >= 256
    assert (tmp_path / "model.zip").is_file() and (tmp_path / "learning_curve.csv").is_file()
    back = SB3Agent.load(tmp_path / "model.zip", 4, cfg.history)
    obs, _ = make().reset(seed=1)
    assert np.allclose(back.act(obs), agent.act(obs), atol=1e-6)


def test_train_agent_bc_writes_summary(tmp_path):
    cert = square_pinwheel()
    spec = TrainSpec(algo="bc", shape="square", episodes=2, epochs=2, eval_episodes=2, episode_steps=40)
    s = train_agent(spec, cert, tmp_path, progress=False)
    meta = json.loads((tmp_path / "square" / "bc" / "train.json").read_text())
    assert meta["env_steps"] == s["env_steps"] > 0 and 0.0 <= meta["final_eval_success"] <= 1.0
    assert (tmp_path / "square" / "bc" / "policy.pt").is_file()
    with pytest.raises(ValueError):
        _ = TrainSpec(algo="sac").name

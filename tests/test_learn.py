"""Learned agents on tiny budgets: history stacking, BC, DAgger, PPO (every reward mode), save/load."""

import json

import numpy as np
import pytest
from fake_certificates import square_pinwheel

from agents.baselines import CentroidAgent
from agents.learn.bc import BCConfig, episode_arrays, train_bc
from agents.learn.dagger import DaggerConfig, train_dagger
from agents.learn.history import HistoryBuffer, history_stack, stack_episode
from agents.learn.hyperparams import load_hyperparams, load_imitation_hyperparams, parse_entry
from agents.learn.policy import (
    MIN_STD,
    MLPPolicy,
    TorchPolicyAgent,
    commanded_targets,
    speed_clip,
    step_scale_of,
)
from agents.learn.ppo import PPOConfig, SB3Agent, train_ppo
from agents.learn.rollout import rollout
from agents.learn.train import TrainSpec, env_factory, train_agent
from grasp_env.env import SensorlessGraspEnv

TINY_HP = parse_entry(
    {"n_timesteps": 256, "policy": "MlpPolicy", "n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1}
)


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


@pytest.mark.parametrize("action,normalize", [("target", True), ("delta", True), ("delta", False)])
def test_bc_fits_teacher_and_round_trips(tmp_path, action, normalize):
    env, teacher, eps = _teacher_episodes()
    data = [(e.observations, e.actions) for e in eps]
    scale = step_scale_of(env.config)
    x, y = episode_arrays(data, 2, action, scale)
    assert x.shape == (sum(len(e.actions) for e in eps), 2 * 7) and y.shape[1] == 6
    cfg = BCConfig(history=2, epochs=40, hidden=(32,), min_updates=500, action=action, normalize=normalize)
    agent, losses = train_bc(data, 3, cfg, step_scale=scale)
    assert losses[-1] < 0.5 * losses[0]
    assert agent.policy.squash == (action == "delta" and not normalize)
    agent.save(tmp_path / "p.pt")
    back = TorchPolicyAgent.load(tmp_path / "p.pt")
    assert (back.action, back.policy.normalize) == (action, normalize)
    obs, _ = env.reset(seed=9)
    agent.reset()
    back.reset()
    a = agent.act(obs)
    assert np.allclose(a, back.act(obs)) and np.linalg.norm(a, axis=1).max() <= 1 + 1e-6
    with pytest.raises(ValueError):
        episode_arrays([(np.zeros((3, 7)), np.zeros((3, 3, 2)))], 1)


def test_target_labels_are_the_commanded_finger_positions():
    env = SensorlessGraspEnv(shape="T", n_fingers=3, episode_steps=5)
    obs, info = env.reset(seed=0)
    action = np.array([[0.5, 0.0], [2.0, 2.0], [-0.3, 0.4]], np.float32)  # the second beyond the limit
    target = commanded_targets(obs[None], action[None], step_scale_of(env.config))[0].reshape(3, 2)
    _, _, _, _, info = env.step(action)
    # the fingers move to the commanded positions (none touches the object yet)
    assert np.allclose(target * env.config.workspace_half_width, info["fingers"], atol=1e-6)
    assert np.allclose(speed_clip(action)[1], [2**-0.5, 2**-0.5])
    with pytest.raises(ValueError, match="step_scale"):
        episode_arrays([(np.zeros((4, 7)), np.zeros((3, 3, 2)))], 1, "target", None)
    with pytest.raises(ValueError, match="unknown action"):
        BCConfig(action="absolute")


def test_target_agent_turns_a_predicted_position_into_the_delta_action():
    """A policy that predicts where the fingers should be commands the displacement to get there."""
    import torch

    policy = MLPPolicy(7, 6, (4,), squash=False)
    goal = np.array([0.1, 0.0, -0.1, 0.0, 0.0, 0.05], np.float32)
    with torch.no_grad():
        for p in policy.parameters():
            p.zero_()
        policy.net[-1].bias.copy_(torch.as_tensor(goal))
    scale = 0.01
    agent = TorchPolicyAgent(policy, 3, 1, "bc", "target", scale)
    obs = np.array([0.1, 0.005, -0.2, 0.0, 0.0, 0.05, 0.0], np.float32)
    a = agent.act(obs)
    assert np.allclose(a, [[0.0, -0.5], [1.0, 0.0], [0.0, 0.0]], atol=1e-5)  # 0.1 away: clipped to 1
    with pytest.raises(ValueError, match="step_scale"):
        TorchPolicyAgent(policy, 3, 1, "bc", "target", None)


def test_normalization_uses_the_data_and_a_floor_on_the_deviation():
    import torch

    policy = MLPPolicy(2, 1, (4,), squash=False, normalize=True)
    x = np.array([[0.0, 5.0], [2.0, 5.0]], np.float32)  # the second feature is constant
    policy.set_normalization(x, np.array([[1.0], [3.0]], np.float32))
    assert np.allclose(policy.in_mean.numpy(), [1.0, 5.0])
    assert np.allclose(policy.in_std.numpy(), [1.0, MIN_STD])
    assert np.allclose(policy.normalize_targets(torch.tensor([[3.0]])).numpy(), [[1.0]])
    with pytest.raises(ValueError):
        MLPPolicy(2, 1).set_normalization(x, x[:, :1])


def test_legacy_policy_files_load_as_tanh_deltas(tmp_path):
    """Models saved before the normalisation and target options load unchanged."""
    import json

    import torch

    policy = MLPPolicy(7, 6, (8,))
    torch.save(policy.state_dict(), tmp_path / "p.pt")
    meta = {"obs_dim": 7, "act_dim": 6, "hidden": [8], "n_fingers": 3, "history": 1, "name": "bc"}
    (tmp_path / "p.json").write_text(json.dumps(meta))
    back = TorchPolicyAgent.load(tmp_path / "p.pt")
    assert back.policy.squash and not back.policy.normalize and back.action == "delta"
    obs = np.linspace(-0.5, 0.5, 7).astype(np.float32)
    with torch.no_grad():
        expect = policy(torch.as_tensor(obs[None])).numpy()[0].reshape(3, 2)
    assert np.allclose(back.act(obs), expect)


def test_imitation_hyperparameter_files():
    from grasp_env import ENV_ID

    bc = load_imitation_hyperparams("bc", ENV_ID)
    dagger = load_imitation_hyperparams("dagger", ENV_ID)
    assert BCConfig(**bc).action in ("target", "delta") and 0 < dagger.pop("beta") <= 1
    assert BCConfig(**dagger).hidden == tuple(dagger["hidden"])
    with pytest.raises(ValueError, match="no hyperparameters"):
        load_imitation_hyperparams("bc", "nope-v0")
    with pytest.raises(ValueError):
        load_imitation_hyperparams("ppo", ENV_ID)


def test_imitation_hyperparameters_refuse_unknown_keys(tmp_path):
    path = tmp_path / "bc.yml"
    path.write_text("env-v0:\n  history: 2\n  beta: 0.5\n")
    with pytest.raises(ValueError, match="unknown key"):
        load_imitation_hyperparams("bc", "env-v0", path)  # beta is DAgger's
    assert load_imitation_hyperparams("dagger", "env-v0", path) == {"history": 2, "beta": 0.5}
    path.write_text("env-v0:\n  hidden: 64\n")
    with pytest.raises(ValueError, match="hidden"):
        load_imitation_hyperparams("bc", "env-v0", path)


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
    cfg = PPOConfig(TINY_HP, eval_every=128, eval_episodes=1, history=2 if reward == "sparse" else 1)
    agent, curve, summary = train_ppo(make, 4, cfg, tmp_path, progress=False)
    assert summary["env_steps"] >= 256
    assert [c["timesteps"] for c in curve] == [128, 256]  # EvalCallback, every 128 steps
    for name in ("model.zip", "best_model.zip", "evaluations.npz", "progress.csv", "learning_curve.csv"):
        assert (tmp_path / name).is_file(), name
    assert list(tmp_path.glob("events.out.tfevents.*")) and list((tmp_path / "checkpoints").glob("*.zip"))
    back = SB3Agent.load(tmp_path / "model.zip", 4, cfg.history)
    obs, _ = make().reset(seed=1)
    assert np.allclose(back.act(obs), agent.act(obs), atol=1e-6)


def test_ppo_normalize_saves_and_applies_the_statistics(tmp_path):
    hp = parse_entry({"n_timesteps": 128, "n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1,
                      "normalize": "dict(norm_obs=True, norm_reward=False)"})
    make = env_factory("square", square_pinwheel(), "sparse", episode_steps=30)
    agent, _, _ = train_ppo(make, 4, PPOConfig(hp, eval_every=64, eval_episodes=1), tmp_path, progress=False)
    assert (tmp_path / "vecnormalize.pkl").is_file() and agent.normalizer is not None
    back = SB3Agent.load(tmp_path / "best_model.zip", 4, 1)
    obs, _ = make().reset(seed=2)
    assert back.normalizer is not None and back.act(obs).shape == (4, 2)
    assert not np.allclose(back.normalizer.normalize_obs(obs), obs)


def test_every_periodic_evaluation_replays_the_same_episodes(tmp_path):
    make = env_factory("square", square_pinwheel(), "sparse", episode_steps=10)
    cfg = PPOConfig(TINY_HP, total_steps=384, eval_every=128, eval_episodes=3)
    train_ppo(make, 4, cfg, tmp_path, progress=False)
    data = np.load(tmp_path / "evaluations.npz")
    assert data["timesteps"].tolist() == [128, 256, 384] and data["results"].shape == (3, 3)
    from stable_baselines3.common.env_util import make_vec_env

    from agents.learn.ppo import ReseedEvalEnv

    venv = make_vec_env(make, n_envs=1)
    reseed = ReseedEvalEnv(venv, 123)
    first = venv.reset()
    for _ in range(12):  # past an episode end: the vector env auto-resets with its own generator
        venv.step(np.zeros((1, 4, 2), np.float32))
    reseed._on_step()  # what EvalCallback calls after each evaluation
    assert np.array_equal(venv.reset(), first)


def test_shipped_hyperparameters_are_a_zoo_entry_per_env_id():
    import yaml

    import grasp_env
    from agents.learn.hyperparams import hyperparams_path

    doc = yaml.safe_load(hyperparams_path("ppo").read_text())
    assert set(doc) == set(grasp_env.VARIANTS)
    hp = load_hyperparams("ppo", grasp_env.ENV_ID)
    assert hp.n_timesteps == 1_000_000 and hp.policy == "MlpPolicy" and hp.n_envs >= 1
    assert {"n_steps", "batch_size", "learning_rate"} <= set(hp.algo_kwargs)


def test_hyperparameter_errors_are_clear(tmp_path):
    bad = tmp_path / "ppo.yml"
    bad.write_text("grasp_env/SensorlessGrasp-v0:\n  n_timesteps: 10\n  env_wrapper: [x]\n")
    with pytest.raises(ValueError, match="not supported"):
        load_hyperparams("ppo", "grasp_env/SensorlessGrasp-v0", bad)
    with pytest.raises(ValueError, match="no hyperparameters for 'other-v0'"):
        load_hyperparams("ppo", "other-v0", bad)
    with pytest.raises(ValueError, match="policy_kwargs"):
        parse_entry({"n_timesteps": 5, "policy_kwargs": "dict(activation_fn=nn.ReLU)"})
    assert parse_entry({"n_timesteps": 5, "policy_kwargs": "dict(net_arch=[8, 8])"}).policy_kwargs == {
        "net_arch": [8, 8]
    }


def test_train_agent_bc_writes_summary(tmp_path):
    cert = square_pinwheel()
    spec = TrainSpec(algo="bc", shape="square", episodes=2, epochs=2, eval_episodes=2, episode_steps=40)
    s = train_agent(spec, cert, tmp_path, progress=False)
    meta = json.loads((tmp_path / "square" / "bc" / "train.json").read_text())
    assert meta["env_steps"] == s["env_steps"] > 0 and 0.0 <= meta["final_eval_success"] <= 1.0
    assert (tmp_path / "square" / "bc" / "policy.pt").is_file()
    with pytest.raises(ValueError):
        _ = TrainSpec(algo="a2c").name


def test_train_spec_rejects_unknown_and_untrainable_observation_types():
    with pytest.raises(ValueError, match="unknown obs_type 'sonar'"):
        TrainSpec("ppo", obs_type="sonar")
    with pytest.raises(ValueError, match="needs an SB3 algorithm"):
        TrainSpec("dagger", obs_type="pixels_proprio")
    with pytest.raises(ValueError, match="history must be 1"):
        TrainSpec("ppo", obs_type="pixels", history=4)
    spec = TrainSpec("ppo", obs_type="pixels_proprio", obs_size=36)
    assert spec.name == "ppo-sparse-pixels_proprio"
    assert spec.env_kwargs == {"obs_type": "pixels_proprio", "obs_size": 36, "render_initial_set": False}
    assert TrainSpec("ppo").env_kwargs == {} and TrainSpec("ppo").name == "ppo-sparse"


def test_pixel_observations_train_save_and_run_through_the_zoo(tmp_path):
    """A MultiInputPolicy on pixels_proprio trains (images transposed alike for training and the
    periodic evaluation, VecNormalize on the proprio key only), saves, and runs from the zoo in an
    environment with the observation it was trained on."""
    from agents.learn.train import trained_obs_kwargs
    from agents.zoo import AgentContext, build_agent, trained_env_options
    from certifier.geometry import get_shape

    hp = tmp_path / "pixels.yml"
    hp.write_text("grasp_env/SensorlessGrasp-v0:\n  n_timesteps: 32\n  policy: MultiInputPolicy\n"
                  "  n_envs: 2\n  n_steps: 16\n  batch_size: 16\n  n_epochs: 1\n"
                  "  normalize: \"dict(norm_obs_keys=['agent_pos'])\"\n")
    cert = square_pinwheel()
    spec = TrainSpec("ppo", "square", steps=32, eval_freq=32, eval_episodes=1, episode_steps=8,
                     hyperparams=str(hp), obs_type="pixels_proprio", obs_size=36)
    s = train_agent(spec, cert, tmp_path, progress=False)
    assert s["env_steps"] >= 32 and 0.0 <= s["final_eval_success"] <= 1.0
    meta = json.loads((tmp_path / "square" / spec.name / "train.json").read_text())
    env = env_factory("square", cert, "sparse", 8, **trained_obs_kwargs(meta))()
    ctx = AgentContext(get_shape("square"), "square", cert, env.config, env.config, 0.1, tmp_path)
    assert trained_env_options(spec.name, ctx) == spec.env_kwargs
    agent = build_agent(spec.name, ctx)
    obs, _ = env.reset(seed=0)
    assert obs["pixels"].shape == (36, 36, 3)
    agent.reset(0)
    a = agent.act(obs)
    assert a.shape == (4, 2) and np.all(np.isfinite(a))

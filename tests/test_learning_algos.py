"""SAC and RecurrentPPO on the goal-grasp task (``scripts.learning``'s ``sac-goal*`` and
``recurrentppo-goal*`` variants): their settings, and one tiny ``run`` of each that writes a loadable
model and its records."""

from __future__ import annotations

import json
from dataclasses import replace

from agents.evaluate import load_certificate
from agents.learn.ppo import SB3Agent
from scripts import learning
from scripts.learning_records import read_rows


def test_the_other_algorithms_share_the_goal_grasp_task_of_ppo_goal():
    goal = learning.VARIANTS["ppo-goal"][1]
    prefixes = {f"{algo}-goal": algo for algo in learning.OTHER_ALGOS}
    prefixes |= {name: algo for name, (algo, _, _) in learning.RETUNED_ALGOS.items()}
    for prefix, algo in prefixes.items():
        for shape in learning.OTHER_ALGO_SHAPES:
            name = prefix + ("" if shape == "square" else f"-{shape}")
            spec = learning.VARIANTS[name][1]
            assert spec.algo == algo and spec.shape == shape and name in learning.PLAIN
            assert (learning.HYPERPARAMS_DIR.parent / spec.hyperparams).is_file()
            assert replace(spec, algo="ppo", shape="square", steps=goal.steps, eval_freq=goal.eval_freq,
                           hyperparams=goal.hyperparams) == goal
    assert learning.VARIANTS["ppo-goal-1M"][1].steps == 1_000_000
    assert learning.VARIANTS["ppo-goal"][1].steps == 300_000


def test_a_tiny_run_of_sac_and_recurrentppo_writes_loadable_models(tmp_path):
    tiny = {"steps": 1024, "eval_freq": 1024, "eval_episodes": 2}
    learning.run(["sac-goal", "recurrentppo-goal-T"], [0], tmp_path, overrides=tiny)
    rows = read_rows(tmp_path / "runs.jsonl")
    assert [(r["variant"], r["agent"]) for r in rows] == [
        ("sac-goal", "sac-sparse-shaped-goalcost"),
        ("recurrentppo-goal-T", "recurrentppo-sparse-shaped-goalcost"),
    ]
    assert all(r["env_steps"] >= 1024 and r["episodes"] == 2 and r["overrides"] == tiny for r in rows)
    assert [r["variant"] for r in read_rows(tmp_path / "expert.jsonl")] == ["sac-goal", "recurrentppo-goal-T"]
    for r in rows:
        spec = learning.VARIANTS[r["variant"]][1]
        d = tmp_path / "models" / r["variant"] / "seed0" / spec.shape / r["agent"]
        assert json.loads((d / "train.json").read_text())["spec"]["algo"] == spec.algo
        assert (d / "evaluations.npz").is_file()
        fingers = int(load_certificate(spec.shape, None, "largest").n_fingers)
        agent = SB3Agent.load(d / "model.zip", fingers, 1, r["variant"], spec.algo)
        assert agent.model.__class__.__name__ == {"sac": "SAC", "recurrentppo": "RecurrentPPO"}[spec.algo]


def test_a_recurrent_agent_carries_its_lstm_state_within_an_episode_and_resets_it():
    """SB3Agent on a RecurrentPPO model feeds ``predict`` the previous state and ``episode_start``
    True only at an episode's first step: its actions equal a hand-written rollout that does so, and
    differ from one that restarts the state every step (so the state is not ignored)."""
    import numpy as np
    from sb3_contrib import RecurrentPPO

    from agents.learn.train import env_factory

    spec = learning.VARIANTS["recurrentppo-goal"][1]
    cert = load_certificate(spec.shape, None, "largest")
    env = env_factory(spec.shape, cert, "sparse", 6)()
    model = RecurrentPPO("MlpLstmPolicy", env, seed=0, device="cpu", n_steps=8, batch_size=8,
                         policy_kwargs={"lstm_hidden_size": 8, "net_arch": [8]})
    agent = SB3Agent(model, int(cert.n_fingers), 1, "recurrentppo")
    # large observations make the LSTM's state matter for the untrained policy's output
    obs_seq = [np.full(env.observation_space.shape, v, np.float32) for v in (1.0, -1.0, 1.0, -1.0)]

    def by_hand(restart_every_step: bool) -> list[np.ndarray]:
        state, acts = None, []
        for k, obs in enumerate(obs_seq):
            start = restart_every_step or k == 0
            a, state = model.predict(obs, state=None if start else state,
                                     episode_start=np.array([start]), deterministic=True)
            acts.append(np.asarray(a).reshape(-1))
        return acts

    for _ in range(2):  # the second episode starts from a cleared state, as the first
        agent.reset(0)
        got = [agent.act(obs).reshape(-1) for obs in obs_seq]
        np.testing.assert_allclose(got, by_hand(False), atol=1e-6)
    assert not np.allclose(got[1:], by_hand(True)[1:], atol=1e-4)


def test_entropy_sets_the_untrained_sac_bonus_beside_the_task_rewards(tmp_path):
    """``entropy`` writes one untrained row per SAC variant whose bonus is α × −log π, with α the
    initial coefficient of its hyperparameters (SB3's 'auto' starts at 1), and renders its table."""
    rows = learning.sac_entropy(tmp_path)
    assert [r["variant"] for r in rows] == ["sac-goal", "sac-goal-lowent", "sac-goal-norm", "sac-goal-hold"]
    assert [r["ent_coef"] for r in rows] == [1.0, 0.01, 0.01, 0.01]
    assert {r["model"] for r in rows} == {"untrained"}
    for r in rows:
        assert r["neg_log_prob"] > 0 and abs(r["bonus"] - r["ent_coef"] * r["neg_log_prob"]) < 0.01
        assert r["reward_straight"] > 0 > r["reward_still"]
    assert read_rows(tmp_path / "entropy.jsonl") == rows
    assert "| sac-goal-lowent | untrained | 0.01 |" in learning._entropy_table(tmp_path)


def test_critic_sets_sacs_values_beside_the_returns_of_its_action_and_of_stopping(tmp_path):
    """``critic`` writes one row per saved SAC model with finite critic values and returns, counts
    within its episodes and a table row; its "stop" replay repeats an episode exactly when the
    prefix is the whole episode (the measurement relies on the environment being deterministic)."""
    import math

    import numpy as np
    from stable_baselines3 import SAC

    from agents.learn.rollout import rollout
    from agents.learn.train import EVAL_SEED0, rl_env_factories
    from scripts import learning_critic

    spec = learning.VARIANTS["sac-goal-lowent"][1]
    cert = load_certificate(spec.shape, None, "largest")
    env = rl_env_factories(spec, cert)[0]()
    d = tmp_path / "models" / "sac-goal-lowent" / "seed0" / spec.shape / spec.name
    SAC("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [8, 8]}).save(d / "model.zip")
    rows = learning_critic.critic(tmp_path, {"sac-goal-lowent": spec})
    assert [(r["variant"], r["model"], r["episodes"]) for r in rows] == [
        ("sac-goal-lowent", "seed0", learning_critic.CRITIC_EPISODES)]
    r = rows[0]
    assert all(math.isfinite(r[k]) for k in ("q_policy", "q_stop", "return_policy", "return_stop"))
    assert 0 <= r["reached_success"] <= r["episodes"] and 0 <= r["stop_success"] <= r["episodes"]
    assert read_rows(tmp_path / learning_critic.CRITIC_FILE) == rows
    assert "| sac-goal-lowent | seed0 |" in learning_critic.critic_table(rows)
    agent = SB3Agent.load(d / "model.zip", int(cert.n_fingers), 1, "sac", "sac")
    ep = rollout(env, agent, EVAL_SEED0)
    replay = rollout(env, learning_critic._Replay(ep.actions, 4), EVAL_SEED0)
    assert np.array_equal(replay.rewards, ep.rewards) and np.array_equal(replay.step_success, ep.step_success)


def test_noise_counts_crushes_and_successes_of_one_noisy_step_at_the_goal_grasp(tmp_path):
    """``noise`` writes one row per standard deviation and renders its table; a crushed step is
    never a success."""
    from scripts import learning_critic

    spec = learning.VARIANTS["ppo-goal"][1]
    rows = learning_critic.goal_noise(tmp_path, spec)
    steps = learning_critic.NOISE_EPISODES * learning_critic.NOISE_REPEATS
    assert [r["std"] for r in rows] == list(learning_critic.NOISE_STDS)
    assert all(r["steps"] == steps and r["crushed"] + r["success"] <= steps for r in rows)
    assert read_rows(tmp_path / learning_critic.NOISE_FILE) == rows
    assert "| square | 0.37 | 200 |" in learning_critic.noise_table(rows)



def test_repeated_set_flags_add_up(monkeypatch, tmp_path):
    """``--set A=1 --set B=2`` passes both settings to ``run`` (argparse's default kept only the last)."""
    seen = {}
    monkeypatch.setattr(learning, "run", lambda variants, seeds, out, plan, overrides: seen.update(overrides))
    assert learning.main(["run", "--variants", "sac-goal-hold", "--out", str(tmp_path),
                          "--set", "steps=500", "--set", "eval_freq=100", "hyperparams=x.yml"]) == 0
    assert seen == {"steps": 500, "eval_freq": 100, "hyperparams": "x.yml"}

"""scripts/learning_sacprobe.py: SAC's critic over step sizes at the goal grasp and its behaviour."""

from __future__ import annotations

import json
import math
from dataclasses import asdict

import numpy as np
import pytest
from stable_baselines3 import SAC

from agents.evaluate import load_certificate
from agents.learn import single_threaded_torch
from agents.learn.power import PowerActionSACPolicy
from agents.learn.rollout import rollout
from agents.learn.train import EVAL_SEED0, rl_env_factories
from scripts import learning, learning_sacprobe
from scripts.learning_critic import _discounted
from scripts.learning_records import RECORD_KEYS

SPEC = learning.VARIANTS["sac-goal-hold"][1]


def _env_and_model():
    single_threaded_torch()
    cert = load_certificate(SPEC.shape, None, "largest")
    env = rl_env_factories(SPEC, cert)[0]()
    model = SAC(PowerActionSACPolicy, env, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8], "action_power": 3.0})
    return cert, env, model


class _Straight:
    """The straight-to-goal policy with an SB3 model beside it (the probe reads its critic)."""

    name = "straight"

    def __init__(self, cert, env, model) -> None:
        self.policy, self.model = learning.StraightToGoalGrasp(cert, env.unwrapped.config), model

    def reset(self, seed=None) -> None:
        self.policy.reset(seed)

    def act(self, obs):
        return self.policy.act(obs)


def test_the_probe_replays_the_policy_at_scale_one_and_the_stop_ends_a_success():
    cert, env, model = _env_and_model()
    agent = _Straight(cert, env, model)
    seeds = [EVAL_SEED0, EVAL_SEED0 + 1]
    got = learning_sacprobe._critic_over_steps(env, agent, seeds)
    assert got["reached_success"] == 2 and all(math.isfinite(q) for q in got["q"])
    own = []
    for s in seeds:
        ep = rollout(env, agent, s)
        k = int(np.argmax(ep.step_success)) + 1
        own.append(_discounted(ep.rewards[k:], model.gamma))
    assert learning_sacprobe.STEP_SCALES[-1] == 1.0 and learning_sacprobe.STEP_SCALES[0] == 0.0
    assert abs(got["returns"][-1] - round(float(np.mean(own)), 3)) < 1e-9
    assert got["returns"][0] > 0.9  # stopping at a success state ends the episode a success at rest


def test_probe_rows_count_consistently_and_render(tmp_path, monkeypatch):
    monkeypatch.setattr(learning_sacprobe, "BEHAVIOUR_EPISODES", 4)
    monkeypatch.setattr(learning_sacprobe, "PROBE_EPISODES", 2)
    cert, env, model = _env_and_model()
    d = tmp_path / "trial" / "models" / "sac-goal-hold" / "seed0" / SPEC.shape / SPEC.name
    d.mkdir(parents=True)
    model.save(d / "model.zip")
    meta = {"spec": asdict(SPEC), "env_steps": 0, "certificate_digest": cert.digest(),
            "config": {"hyperparams": {"algo_kwargs": {"hold_prob": 0.5}}}}
    (d / "train.json").write_text(json.dumps(meta))
    rows = learning_sacprobe.probe_rows(tmp_path / "trial" / "models")
    assert len(rows) == 1
    r = rows[0]
    assert (r["run"], r["variant"], r["model"], r["hold_prob"]) == ("trial", "sac-goal-hold", "seed0", 0.5)
    assert r["behaviour_episodes"] == 4 and r["episodes"] == 2
    assert 0 <= r["holds_at_rest_success"] <= r["holds_from_success"] <= r["steps_from_success"]
    assert r["steps_from_success"] < r["behaviour_steps"] <= 4 * SPEC.episode_steps
    assert 0 <= r["behaviour_successes"] <= 4
    assert len(r["q"]) == len(r["returns"]) == len(learning_sacprobe.STEP_SCALES)
    assert "| trial | seed0 |" in learning_sacprobe.probe_table(rows)
    assert learning_sacprobe.PROBE_FILE in RECORD_KEYS and learning_sacprobe.probe_table([]) == ""


def test_sacs_replay_buffer_bootstraps_time_outs_and_ends_crushes():
    """On the goal-grasp training environment SB3 stores a 15-step time-out as a time-out (its
    target bootstraps) and a crush as a termination carrying the failure penalty: the stop's value
    is not wrong by the handling of episode ends."""
    from agents.learn.ppo import _vec_env

    single_threaded_torch()
    cert = load_certificate(SPEC.shape, None, "largest")
    env = _vec_env(rl_env_factories(SPEC, cert)[0], 1, 1, 0)
    model = SAC("MlpPolicy", env, learning_starts=10_000, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8]}).learn(600)  # warm-up only: uniform random actions
    buf = model.replay_buffer
    done, timeout, reward = buf.dones[: buf.pos, 0], buf.timeouts[: buf.pos, 0], buf.rewards[: buf.pos, 0]
    ends = np.flatnonzero(done)
    lengths = np.diff(np.concatenate([[-1], ends]))
    assert timeout.sum() > 0 and np.all(done[timeout > 0] == 1)
    assert np.all(lengths[timeout[ends] > 0] == SPEC.episode_steps)  # a crush at the last step is a crush
    terminal = (done > 0) & (timeout == 0)
    assert terminal.sum() > 0 and np.all(reward[terminal] < -SPEC.failure_penalty + 1.0)


def test_probe_refuses_a_model_of_another_certificate(tmp_path):
    d = tmp_path / "trial" / "models" / "sac-goal-hold" / "seed0" / SPEC.shape / SPEC.name
    d.mkdir(parents=True)
    (d / "model.zip").write_bytes(b"never loaded")
    (d / "train.json").write_text(json.dumps({"spec": asdict(SPEC), "certificate_digest": "ab" * 32}))
    with pytest.raises(ValueError, match="abababababab"):
        learning_sacprobe.probe_rows(tmp_path / "trial" / "models")

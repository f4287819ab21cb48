"""HoldStillSAC (agents/learn/hold.py): SAC whose exploration sometimes holds still."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from stable_baselines3 import SAC

from agents.evaluate import load_certificate
from agents.learn import single_threaded_torch
from agents.learn.hold import HoldStillSAC
from agents.learn.hyperparams import parse_entry
from agents.learn.ppo import model_class
from agents.learn.train import env_factory

STEPS = 200
KW = {"learning_starts": 100, "batch_size": 32, "train_freq": 4, "buffer_size": 1000,
      "policy_kwargs": {"net_arch": [8]}, "seed": 3, "device": "cpu"}


@functools.cache
def _make_env():
    single_threaded_torch()  # as in training; torch's thread pool is slow on the shared cores
    return env_factory("square", load_certificate("square", None, "largest"), "sparse", 15)


def _env():
    return _make_env()()


def _stored_actions(model: SAC) -> np.ndarray:
    buf = model.replay_buffer
    return buf.actions[: buf.pos].reshape(buf.pos, -1)


def test_holds_replace_about_hold_prob_of_the_stored_actions_and_are_seeded():
    model = HoldStillSAC("MlpPolicy", _env(), hold_prob=0.5, **KW).learn(STEPS)
    held = np.all(_stored_actions(model) == 0.0, axis=1)
    assert 0.35 < held.mean() < 0.65  # 200 draws at p = 0.5
    again = HoldStillSAC("MlpPolicy", _env(), hold_prob=0.5, **KW).learn(STEPS)
    np.testing.assert_array_equal(_stored_actions(again), _stored_actions(model))


def test_hold_prob_zero_is_plain_sac():
    plain = SAC("MlpPolicy", _env(), **KW).learn(STEPS)
    hold0 = HoldStillSAC("MlpPolicy", _env(), hold_prob=0.0, **KW).learn(STEPS)
    assert not np.any(np.all(_stored_actions(plain) == 0.0, axis=1))
    np.testing.assert_array_equal(_stored_actions(hold0), _stored_actions(plain))


def test_a_hold_still_model_loads_as_plain_sac(tmp_path):
    model = HoldStillSAC("MlpPolicy", _env(), hold_prob=0.2, **KW).learn(STEPS)
    model.save(tmp_path / "m.zip")
    loaded = SAC.load(tmp_path / "m.zip", device="cpu")
    obs = _env().reset(seed=0)[0]
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0],
                               model.predict(obs, deterministic=True)[0], atol=1e-6)


def test_bad_hold_settings_are_refused():
    with pytest.raises(ValueError, match="hold_prob"):
        HoldStillSAC("MlpPolicy", _env(), hold_prob=1.0, **KW)
    hp = parse_entry({"n_timesteps": 10, "hold_prob": 0.1})
    assert model_class("sac", hp) is HoldStillSAC
    with pytest.raises(ValueError, match="SAC exploration"):
        model_class("ppo", hp)
    assert model_class("sac", parse_entry({"n_timesteps": 10})) is SAC

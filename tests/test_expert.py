"""The certified expert: synchronous timing at the speed limit, exact tracking, success, clear refusals."""

from __future__ import annotations

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from helpers_certificates import certificate_env

import grasp_env  # noqa: F401
from agents.expert import CertifiedExpert, ExpertConfig
from grasp_env.reference import DEFAULT_SPEED_FRACTION, timed_plan

ENV = "grasp_env/SensorlessGrasp-v0"



make_env = certificate_env


def test_segments_take_whole_steps_set_by_the_slowest_finger(cert):
    plan = timed_plan(cert.waypoints, 0.005, DEFAULT_SPEED_FRACTION)
    moves = np.linalg.norm(np.diff(cert.waypoints, axis=0), axis=2).max(axis=1)
    assert plan.steps_per_segment == tuple(math.ceil(m / (0.005 * DEFAULT_SPEED_FRACTION)) for m in moves)
    b = plan.boundaries
    for t in range(cert.n_steps):
        for k in range(b[t], b[t + 1] + 1):
            d = plan.position(k) - cert.waypoints[t]
            seg = cert.waypoints[t + 1] - cert.waypoints[t]
            s = float(np.sum(d * seg) / np.sum(seg * seg))
            np.testing.assert_allclose(d, s * seg, atol=1e-12)  # one common s for all fingers
            assert s == pytest.approx((k - b[t]) / plan.steps_per_segment[t])
    np.testing.assert_array_equal(plan.position(plan.n_steps + 5), cert.waypoints[-1])


def test_expert_tracks_the_reference_within_the_speed_limit_and_succeeds(cert):
    env = make_env(cert)
    expert = CertifiedExpert(cert, env)
    rng = np.random.default_rng(0)
    for pose in cert.initial_set.sample(rng, 5):
        obs, info = env.reset(seed=1, options={"initial_pose": pose.tolist()})
        step, done = 0, False
        while not done:
            action = expert.act(obs)
            assert action.dtype == np.float32 and action.shape == (4, 2)
            assert np.all(np.linalg.norm(action, axis=1) <= 1.0 + 1e-6)
            obs, _, term, trunc, info = env.step(action)
            step += 1
            np.testing.assert_allclose(info["fingers"], expert.plan.position(step), atol=1e-6)
            done = term or trunc
        assert info["is_success"], info
        assert step <= expert.n_steps + 1


def test_batch_predict_matches_single_observations(cert):
    env = make_env(cert)
    expert = CertifiedExpert(cert, env)
    obs, _ = env.reset(seed=0)
    obs2, *_ = env.step(expert.act(obs))
    batch, state = expert.predict(np.stack([obs, obs2]), deterministic=True)
    assert state is None
    np.testing.assert_array_equal(batch[0], expert.act(obs))
    np.testing.assert_array_equal(batch[1], expert.act(obs2))


def test_absolute_action_mode_follows_the_same_reference(cert):
    env = make_env(cert, action_mode="absolute")
    expert = CertifiedExpert(cert, env)
    obs, _ = env.reset(seed=2)
    for step in range(1, expert.n_steps + 1):
        obs, _, term, _, info = env.step(expert.act(obs))
        np.testing.assert_allclose(info["fingers"], expert.plan.position(step), atol=1e-6)
        if term:
            break


def test_refusals_are_clear(cert):
    env = make_env(cert)
    with pytest.raises(ValueError, match="not certified"):
        CertifiedExpert(replace(cert, verdicts={**cert.verdicts, "convergence": {"verdict": "UNKNOWN"}}), env)
    with pytest.raises(ValueError, match="fingers"):
        CertifiedExpert(cert, make_env(cert).unwrapped.config.__class__(n_fingers=3))
    with pytest.raises(ValueError, match="episode_steps"):
        CertifiedExpert(cert, make_env(cert, episode_steps=2))
    with pytest.raises(ValueError, match="finger positions"):
        CertifiedExpert(cert, make_env(cert, obs_type="pixels"))
    with pytest.raises(ValueError, match="EnvConfig"):
        CertifiedExpert(cert, object())
    expert = CertifiedExpert(cert, env, ExpertConfig(speed_fraction=0.5))
    other, _ = gym.make("grasp_env/SensorlessGraspEasy-v0").reset(
        seed=0
    )  # open hand, not the first waypoints
    with pytest.raises(ValueError, match="first waypoints"):
        expert.act(other)

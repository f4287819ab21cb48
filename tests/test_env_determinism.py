"""Seeding: bit-identical replays, seed sensitivity, and the initial-pose distribution."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from scipy import stats

import grasp_env

IDS = list(grasp_env.VARIANTS)


def _rollout(env_id: str, seed: int, steps: int = 200, **kwargs) -> list:
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for _ in range(steps):
        step = env.step(env.action_space.sample())
        out.append(step)
        if step[2] or step[3]:
            out.append(env.reset())
    return out


def _bitwise_equal(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_bitwise_equal(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(_bitwise_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("table_model", ["quasi_static", "coulomb"])
def test_same_seed_is_bit_identical_over_200_steps(env_id: str, table_model: str) -> None:
    a = _rollout(env_id, 7, obs_type="state", table_model=table_model, reward_mode="dense")
    b = _rollout(env_id, 7, obs_type="state", table_model=table_model, reward_mode="dense")
    assert _bitwise_equal(a, b)
    # the rollout actually pushed the object (otherwise the test would be vacuous)
    poses = np.array([s[-1]["object_pose"] for s in a])
    assert np.ptp(poses, axis=0).max() > 1e-3 or max(s[-1]["n_contacts"] for s in a) > 0


def test_different_seeds_give_different_initial_poses() -> None:
    env = gym.make(IDS[0])
    poses = {tuple(env.reset(seed=s)[1]["object_pose"]) for s in range(20)}
    assert len(poses) == 20


def test_info_keys_identical_at_reset_and_step() -> None:
    env = gym.make(IDS[0], reward_mode="dense")
    _, info0 = env.reset(seed=0)
    *_, info1 = env.step(env.action_space.sample())
    assert info0.keys() == info1.keys()
    assert info0["reward_terms"].keys() == info1["reward_terms"].keys()
    assert data_equivalence(info0["goal_pose"], info1["goal_pose"])


def test_initial_poses_are_uniform_on_the_requested_box() -> None:
    half = [0.02, 0.01, 0.2]
    centre = [0.01, -0.005, 0.1]
    env = gym.make(IDS[0], init_pose_set={"kind": "box", "half_widths": half, "center": centre}).unwrapped
    env.reset(seed=123)
    poses = np.array([env.reset()[1]["object_pose"] for _ in range(600)])
    for k in range(3):
        lo = centre[k] - half[k]
        res = stats.kstest(poses[:, k], stats.uniform(loc=lo, scale=2 * half[k]).cdf)
        assert res.pvalue > 1e-3, (k, res)
    # a clearly different distribution is rejected by the same test (the test has power)
    wrong = stats.kstest(poses[:, 0], stats.uniform(loc=centre[0] - half[0], scale=half[0]).cdf)
    assert wrong.pvalue < 1e-6


def test_explicit_initial_pose_is_the_observed_pose() -> None:
    env = gym.make(IDS[0], obs_type="state")
    pose = [0.004, -0.003, 0.05]
    obs, info = env.reset(seed=0, options={"initial_pose": pose})
    np.testing.assert_allclose(info["object_pose"], pose, atol=1e-15)
    w = env.unwrapped.config.workspace_half_width
    n = 2 * env.unwrapped.config.n_fingers + 1
    np.testing.assert_allclose(obs[n:], [pose[0] / w, pose[1] / w, np.cos(0.05), np.sin(0.05)], atol=1e-7)
    *_, info = env.step(np.zeros(env.action_space.shape, np.float32))
    np.testing.assert_allclose(info["object_pose"], pose, atol=1e-15)


def test_pixel_observations_replay_bit_identically() -> None:
    a = _rollout(IDS[1], 3, steps=30, obs_type="pixels_proprio")
    b = _rollout(IDS[1], 3, steps=30, obs_type="pixels_proprio")
    assert _bitwise_equal(a, b)

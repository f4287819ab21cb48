"""Bad input: actions, options, shapes, reward modes and reset options fail clearly and early."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401
from certifier.errors import FormatError, ShapeError
from grasp_env.rewards import OracleUnavailableError

MAIN = "grasp_env/SensorlessGrasp-v0"


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_are_rejected_without_touching_the_simulation(bad: float) -> None:
    env = gym.make(MAIN, obs_type="state")
    env.reset(seed=0)
    good = np.full(env.action_space.shape, 0.3, np.float32)
    action = good.copy()
    action[1, 0] = bad
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(action)
    after = env.step(good)
    ref = gym.make(MAIN, obs_type="state")
    ref.reset(seed=0)
    expected = ref.step(good)
    np.testing.assert_array_equal(after[0], expected[0])


def test_out_of_range_actions_are_clipped() -> None:
    a, b = gym.make(MAIN, n_fingers=3), gym.make(MAIN, n_fingers=3)
    a.reset(seed=0)
    b.reset(seed=0)
    big = np.array([[5.0, -7.0], [0.2, 3.0], [-2.0, -0.5]], np.float32)
    o1, *_ = a.step(big)
    o2, *_ = b.step(np.clip(big, -1, 1))
    np.testing.assert_array_equal(o1, o2)


def test_wrong_action_shape_and_type() -> None:
    env = gym.make(MAIN).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(6, np.float32))
    with pytest.raises(ValueError, match="numeric"):
        env.step("left")


def test_step_before_reset() -> None:
    with pytest.raises(RuntimeError, match="reset"):
        gym.make(MAIN, n_fingers=3, disable_env_checker=True).unwrapped.step(np.zeros((3, 2), np.float32))


@pytest.mark.parametrize("kwargs, error, match", [
    ({"shape": "dodecahedron"}, ShapeError, "unknown shape"),
    ({"obs_type": "rgb"}, ValueError, "obs_type"),
    ({"reward_mode": "shaped"}, ValueError, "reward_mode"),
    ({"action_mode": "velocity"}, ValueError, "action_mode"),
    ({"table_model": "ice"}, ValueError, "table_model"),
    ({"n_fingers": 0}, ValueError, "n_fingers"),
    ({"finger_radius": -0.001}, ValueError, "finger_radius"),
    ({"speed_limit": float("nan")}, ValueError, "speed_limit"),
    ({"speed_limit": 5.0}, ValueError, "tunnel"),
    ({"substeps": 0}, ValueError, "substeps"),
    ({"max_substep_travel": 0.004}, ValueError, "tunnel"),
    ({"crush_penetration": 0.005}, ValueError, "crush_penetration"),
    ({"crush_penetration": 0.0}, ValueError, "crush_penetration"),
    ({"crush_prediction_margin": 0.001}, ValueError, "crush_prediction_margin"),
    ({"max_substep_split": 0}, ValueError, "max_substep_split"),
    ({"init_pose_set": {"kind": "box", "half_widths": [0.07, 0.07, 0.1]}}, ValueError, "open hand"),
    ({"init_pose_set": {"kind": "blob"}}, FormatError, "pose set"),
    ({"goal_pose": [0.5, 0.0, 0.0]}, ValueError, "goal_pose"),
    ({"fingers": 3}, ValueError, "unknown environment option"),
    ({"reward_mode": "tracking"}, OracleUnavailableError, "not available"),
])
def test_invalid_options_raise_at_construction(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        gym.make(MAIN, **kwargs)


def test_invalid_render_mode() -> None:
    with pytest.raises(ValueError, match="render_mode"):
        grasp_env.SensorlessGraspEnv(render_mode="ansi")


def test_bad_reset_options() -> None:
    env = gym.make(MAIN)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"pose": [0, 0, 0]})
    with pytest.raises(ValueError, match="overlaps a finger"):
        env.reset(options={"initial_pose": [0.0, 0.06, 0.0]})
    with pytest.raises(ValueError, match="finite"):
        env.reset(options={"initial_pose": [0.0, np.nan, 0.0]})
    with pytest.raises(ValueError, match="three numbers"):
        env.reset(options={"initial_pose": [0.0, 0.0]})


class ConstantOracle:
    """A minimal RewardOracle: reward = -distance of the object centre to the origin."""

    def __init__(self) -> None:
        self.resets = 0

    def reset(self, certificate, shape, config) -> None:
        self.resets += 1

    def reward(self, object_pose, fingers, step):
        d = float(np.hypot(object_pose[0], object_pose[1]))
        return -d, {"distance": d, "step": float(step)}


def test_oracle_reward_hook() -> None:
    oracle = ConstantOracle()
    env = gym.make(MAIN, n_fingers=3, reward_mode="tracking", reward_oracle=oracle)
    _, info = env.reset(seed=0)
    assert oracle.resets == 1 and set(info["reward_terms"]) == {"distance", "step"}
    _, reward, *_, info = env.step(np.zeros((3, 2), np.float32))
    assert reward == -info["reward_terms"]["distance"] and info["reward_terms"]["step"] == 1.0
    with pytest.raises(ValueError, match="reward_oracle must implement"):
        gym.make(MAIN, reward_mode="certificate", reward_oracle=object())

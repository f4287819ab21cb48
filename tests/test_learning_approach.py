"""``scripts.learning approach``: how a goal-grasp agent arrives at the goal grasp
(:mod:`scripts.learning_approach`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from scripts import learning
from scripts.learning_approach import ApproachConfig, approach_rows, approach_table, inward_mm, summarise

GOAL = np.array([[0.02, 0.02], [-0.02, 0.02]])


def test_inward_is_positive_past_the_goal_position_towards_the_centre():
    past = GOAL * (1 - 0.3e-3 / np.linalg.norm(GOAL, axis=1, keepdims=True))  # 0.3 mm inwards
    assert inward_mm(past, GOAL) == pytest.approx([0.3, 0.3])
    assert inward_mm(GOAL + [[0.001, 0.0], [0.0, 0.0]], GOAL)[0] == pytest.approx(-1 / np.sqrt(2))
    tangential = GOAL + [[0.001, -0.001], [0.0, 0.0]]  # along the goal position's normal: not inwards
    assert inward_mm(tangential, GOAL)[0] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="origin"):
        inward_mm(GOAL, [[0.0, 0.0], [0.02, 0.0]])


def _step(speed, inward, success=False, crushed=False, reward=0.0, cost=0.01):
    return {"speed": np.array(speed, float), "inward": np.array(inward, float), "goal_cost": cost,
            "reward": reward, "success": success, "crushed": crushed}


def test_a_crush_after_the_goal_grasp_names_the_deepest_finger_and_the_stop_speed():
    crushed = {"steps": [_step([1, 1], [-5, -5]), _step([0.8, 0.6], [0.0, -0.1], success=True),
                         _step([0.5, 0.3], [0.1, 0.45], crushed=True, reward=-2.0, cost=0.007)]}
    held = {"steps": [_step([1, 1], [-5, -5]), _step([0.5, 0.5], [-0.1, 0.0], success=True),
                      _step([0.0, 0.1], [-0.1, 0.0], success=True)]}
    row = summarise([crushed, held])
    assert row["episodes"] == 2 and row["reached"] == 2 and row["first_success_step"] == 2
    assert row["stop_speed"] == pytest.approx(np.median([0.4, 0.05]), abs=1e-3)
    assert row["crushed"] == 1 and row["crush_step"] == 3 and row["deepest_finger"] == 1
    assert row["deepest_mm"] == 0.45 and row["crush_reward"] == -2.0 and row["crush_goal_cost"] == 0.007
    assert row["successes"] == 1
    text = approach_table([row | {"variant": "ppo-goal-cross", "seed": 0, "settings": "x"}])
    assert "| ppo-goal-cross | x | 0 | 2/2 | 2 | 0.23 | 1/2 | 3 | 1, +0.45 | 0.0070, -2.00 | 1/2 |" in text
    never = summarise([{"steps": [_step([1, 1], [-5, -5])]}])
    assert never["reached"] == 0 and never["first_success_step"] is None and never["deepest_finger"] is None
    assert approach_table([]) == ""


def test_approach_refuses_a_model_of_another_certificate(tmp_path):
    spec = learning.VARIANTS["ppo-goal"][1]
    d = tmp_path / "ppo-goal" / "seed0" / spec.shape / spec.name
    d.mkdir(parents=True)
    (d / "model.zip").write_bytes(b"never loaded")
    (d / "train.json").write_text(json.dumps({"certificate_digest": "ab" * 32, "spec": {}}))
    with pytest.raises(ValueError, match="abababababab"):
        approach_rows(tmp_path, {"ppo-goal": spec})


def test_approach_traces_a_tiny_model(tmp_path):
    tiny = {"steps": 512, "eval_freq": 512, "eval_episodes": 3}
    learning.run(["ppo-goal"], [0], tmp_path, overrides=tiny)
    spec = learning.VARIANTS["ppo-goal"][1]
    (row,) = approach_rows(tmp_path / "models", {"ppo-goal": spec}, config=ApproachConfig(episodes=3))
    assert row["variant"] == "ppo-goal" and row["seed"] == 0 and "steps 512" in row["settings"]
    assert 0 <= row["successes"] <= row["reached"] <= row["episodes"] == 3
    assert row["crushed"] + row["successes"] <= row["episodes"]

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
    for algo in learning.OTHER_ALGOS:
        for shape in learning.OTHER_ALGO_SHAPES:
            name = f"{algo}-goal" + ("" if shape == "square" else f"-{shape}")
            spec = learning.VARIANTS[name][1]
            assert spec.algo == algo and spec.shape == shape and name in learning.PLAIN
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

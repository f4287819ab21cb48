"""docs/learning.md's honesty about what a figure was measured on: runs on an older plan of their
shape are marked and pooled apart, every run states its physics version, and ``physics`` measures a
model on both versions (:mod:`scripts.learning_physics`)."""

from __future__ import annotations

import json

import pytest

from scripts import learning
from scripts.learning_physics import physics_rows, physics_table
from scripts.learning_records import read_rows

SQUARE = learning.shipped_digests()["square"]


def _runs(out, digests):
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "runs.jsonl", "a") as fh:
        for seed, digest in enumerate(digests):
            fh.write(json.dumps({"variant": "ppo-goal", "seed": seed, "agent": "ppo-sparse-shaped-goalcost",
                                 "env_steps": 300_032, "train_seconds": 9.0, "final_success": 1.0,
                                 "episodes": 100, "certificate_digest": digest}) + "\n")


def test_a_run_on_an_older_plan_is_marked_and_pooled_apart(tmp_path):
    _runs(tmp_path, [SQUARE, SQUARE, "ab" * 32])
    pooled, table = learning.results_tables(tmp_path, learning.shipped_digests())
    assert "| ppo-goal | 2 | 200/200 = 100% [98, 100] | 100% | – | v0 |" in pooled
    assert "| ppo-goal (older plan `abababababab`) | 1 | 100/100 = 100% [96, 100] | 100% | – | v0 |" in pooled
    assert "| `abababababab` (older plan) | v0 |" in table
    assert f"| `{SQUARE[:12]}` | v0 |" in table
    pooled, _ = learning.results_tables(tmp_path)  # without the shipped digests: nothing to compare
    assert "| ppo-goal | 3 | 300/300" in pooled and "older plan" not in pooled


def test_a_run_states_the_physics_it_was_measured_on(tmp_path):
    _runs(tmp_path, [SQUARE])
    with open(tmp_path / "runs.jsonl", "a") as fh:
        fh.write(json.dumps({"variant": "ppo-goal", "seed": 1, "agent": "ppo-sparse-shaped-goalcost",
                             "env_steps": 300_032, "train_seconds": 9.0, "final_success": 0.5,
                             "episodes": 100, "certificate_digest": SQUARE, "env_version": "v1"}) + "\n")
    pooled, _ = learning.results_tables(tmp_path, learning.shipped_digests())
    assert "| ppo-goal | 1 | 100/100 = 100% [96, 100] | 100% | – | v0 |" in pooled
    assert "| ppo-goal | 1 | 50/100 = 50% [40, 60] | 50% | – | v1 |" in pooled


def _row(seed, version, k, recorded=None, crushed=0):
    return {"variant": "ppo-goal", "seed": seed, "trained_on": "v0", "evaluated_on": version,
            "successes": k, "crushed": crushed, "timed_out": 100 - k - crushed, "escaped": 0,
            "episodes": 100, "expert_successes": 100, "recorded_success": k if recorded is None else recorded,
            "episode_steps": 15, "certificate_digest": SQUARE}


def test_the_physics_table_says_whether_the_other_version_stays_inside_the_interval():
    rows = [_row(0, "v0", 99), _row(0, "v1", 98), _row(1, "v0", 100), _row(1, "v1", 99)]
    archived = {"ppo-goal/0": {"final_success": 0.99, "episodes": 100},
                "ppo-goal/1": {"final_success": 0.97, "episodes": 100}}
    text = physics_table(rows, archived)
    assert ("| ppo-goal | v0 | 2 | 199/200 = 100% [97, 100] | 197/200 = 98% [96, 99] | v1: yes | "
            "v1: 98, 99/100; 0, 3 | 100/100, 100/100 | 0: yes (yes), 1: yes (no) |") in text
    worse = [_row(0, "v0", 99), _row(0, "v1", 40, crushed=60), _row(1, "v0", 100, recorded=90)]
    text = physics_table(worse)
    assert "| v1: no | v1: 40/100; 60, 0 |" in text and "0: yes (–), 1: no (–) |" in text
    assert physics_table([]) == ""


def test_physics_refuses_a_model_of_another_certificate(tmp_path):
    spec = learning.VARIANTS["ppo-goal"][1]
    d = tmp_path / "ppo-goal" / "seed0" / spec.shape / spec.name
    d.mkdir(parents=True)
    (d / "model.zip").write_bytes(b"never loaded")
    meta = {"certificate_digest": "ab" * 32, "spec": {"episode_steps": 15}}
    (d / "train.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="abababababab"):
        physics_rows(tmp_path, {"ppo-goal": spec})


def test_physics_measures_a_tiny_model_on_both_versions(tmp_path):
    tiny = {"steps": 512, "eval_freq": 512, "eval_episodes": 3}
    learning.run(["ppo-goal"], [0], tmp_path, overrides=tiny)
    assert read_rows(tmp_path / "runs.jsonl")[0]["env_version"] == "v0"
    assert learning.main(["physics", "--variants", "ppo-goal", "--out", str(tmp_path)]) == 0
    rows = read_rows(tmp_path / "physics.jsonl")
    versions = [(r["seed"], r["trained_on"], r["evaluated_on"]) for r in rows]
    assert versions == [(0, "v0", "v0"), (0, "v0", "v1")]
    for r in rows:
        assert r["successes"] + r["crushed"] + r["timed_out"] + r["escaped"] == r["episodes"] == 3
        assert 0 <= r["expert_successes"] <= 3 and r["certificate_digest"] == SQUARE
    assert rows[0]["successes"] == rows[0]["recorded_success"]  # its run's final evaluation, re-measured

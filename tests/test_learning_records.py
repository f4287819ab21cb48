"""The run records behind docs/learning.md: archived without models, the page regenerated from the
archive alone; per-shape settings as data; the harness comparison's tables."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from agents.learn.hyperparams import load_shape_settings, parse_settings
from scripts import learning
from scripts.learning_compare import compare_table, where_they_differ
from scripts.learning_records import archive_records, merge_rows, read_rows

SQUARE_DIGEST = learning.shipped_digests()["square"]


def _run_dir(out, variant, seed, shape="square", agent="ppo-sparse-shaped-goalcost", wins=20,
             digest=SQUARE_DIGEST):
    d = out / "models" / variant / f"seed{seed}" / shape / agent
    d.mkdir(parents=True)
    np.savez(d / "evaluations.npz", timesteps=np.array([25_000, 50_000]),
             successes=np.array([[0.0] * 20, [1.0] * wins + [0.0] * (20 - wins)]),
             results=np.zeros((2, 20)), ep_lengths=np.full((2, 20), 15))
    (d / "train.json").write_text(json.dumps({"spec": {"episode_steps": 15}}))
    (d / "model.zip").write_bytes(b"not archived")
    row = {"variant": variant, "seed": seed, "agent": agent, "env_steps": 50_000, "train_seconds": 9.0,
           "final_success": wins / 20, "episodes": 100, "certificate_digest": digest}
    with open(out / "runs.jsonl", "a") as fh:
        fh.write(json.dumps(row) + "\n")


def _logs(out):
    for seed in (0, 1, 2):
        _run_dir(out, "ppo-goal", seed)
    _run_dir(out / "stale", "ppo-goal", 3)  # not named by out/runs.jsonl
    (out / "expert.jsonl").write_text(json.dumps({"variant": "ppo-goal", "successes": 100, "episodes": 100}))
    (out / "plain.jsonl").write_text(json.dumps(
        {"variant": "ppo-goal", "seed": 0, "finger_goal_mm": [0.1, 0.2, 0.3, 0.4], "object_error_mm": 0.05,
         "successes": 97, "success_at_limit": 90, "crushed": 2, "timed_out": 1, "escaped": 0,
         "episodes": 100}) + "\n")


def test_report_writes_the_page_from_the_archive_alone(tmp_path):
    out, archive, doc = tmp_path / "out", tmp_path / "archive", tmp_path / "learning.md"
    out.mkdir()
    _logs(out)
    argv = ["report", "--out", str(out), "--archive", str(archive), "--doc", str(doc),
            "--figure", str(tmp_path / "c.png"), "--trials", str(tmp_path / "no-trials")]
    assert learning.main(argv) == 0
    first = doc.read_text()
    assert "| ppo-goal | 3 | 300/300 = 100% [99, 100] | 100% | 100/100 [96, 100] |" in first
    assert "| 97/100 | 90/100 | 2/100 | 1/100 |" in first
    kept = sorted(p.relative_to(archive).as_posix() for p in archive.rglob("*") if p.is_file())
    assert "models/ppo-goal/seed0/square/ppo-sparse-shaped-goalcost/evaluations.npz" in kept
    assert not [p for p in kept if p.endswith(".zip")] and not [p for p in kept if "seed3" in p]
    for p in out.rglob("*"):  # the runs are gone: the archive alone regenerates the same page
        if p.is_file():
            p.unlink()
    doc.unlink()
    assert learning.main(argv) == 0
    assert doc.read_text() == first


def test_a_rerun_replaces_its_archived_rows_and_curves(tmp_path):
    out, archive = tmp_path / "out", tmp_path / "archive"
    out.mkdir()
    _logs(out)
    archive_records(out, archive)
    new = tmp_path / "new"
    new.mkdir()
    _run_dir(new, "ppo-goal", 1, agent="ppo-sparse-goalcost", wins=10)
    archive_records(new, archive)
    rows = read_rows(archive / "runs.jsonl")
    assert [(r["seed"], r["final_success"]) for r in rows] == [(0, 1.0), (1, 0.5), (2, 1.0)]
    t, s = learning.curves(archive, "ppo-goal")
    assert s.shape == (3, 2) and s[1, 1] == 0.5  # seed 1's old run directory is gone
    with pytest.raises(ValueError, match="same"):
        archive_records(archive, archive)


def test_merge_rows_keeps_one_row_per_key_in_place():
    old = [{"v": "a", "x": 1}, {"v": "b", "x": 2}]
    assert merge_rows(old, [{"v": "a", "x": 3}, {"v": "c", "x": 4}], ("v",)) == [
        {"v": "a", "x": 3}, {"v": "b", "x": 2}, {"v": "c", "x": 4}]


def test_shape_settings_are_checked_data(tmp_path):
    good = tmp_path / "s.yml"
    good.write_text("hourglass:\n  episode_steps: 25\n  failure_penalty: 10\nU: {}\n")
    assert load_shape_settings(good) == {"hourglass": {"episode_steps": 25, "failure_penalty": 10.0}, "U": {}}
    for text, msg in (("U:\n  gamma: 0.9\n", "unknown setting"), ("U:\n  episode_steps: 2.5\n", "positive"),
                      ("U:\n  goal_cost: -1\n", ">= 0"), ("- U\n", "mapping")):
        good.write_text(text)
        with pytest.raises(ValueError, match=msg):
            load_shape_settings(good)
    assert parse_settings(["episode_steps=30", "goal_cost=0.3"]) == {"episode_steps": 30, "goal_cost": 0.3}
    # the physics version as a run setting; an unknown one is refused by the TrainSpec it builds
    assert parse_settings(["env_version=v1"]) == {"env_version": "v1"}
    with pytest.raises(ValueError, match="v9"):
        replace(learning.VARIANTS["ppo-goal"][1], **parse_settings(["env_version=v9"]))
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_settings(["episode_steps"])


def test_the_shipped_shape_settings_reach_the_variants():
    settings = load_shape_settings(learning.GOAL_SHAPE_SETTINGS)
    assert set(settings) <= set(learning.GOAL_SHAPES)
    for shape in learning.GOAL_SHAPES:
        spec = learning.VARIANTS[f"ppo-goal-{shape}"][1]
        assert spec.shape == shape
        for key, value in settings.get(shape, {}).items():
            assert getattr(spec, key) == value


def _cell(agent, pose_set, k, n=20, lo=0.0, hi=1.0, **extra):
    return {"variant": "ppo-goal-U", "seed": 0, "shape": "U", "pose_set": pose_set, "agent": agent,
            "episode_steps": 15, "episodes": n, "success_rate": k / n, "success_lo": lo, "success_hi": hi,
            "l1_median": 1e-3, "crushed_rate": 0.1, "cage_violation_rate": 0.0, "cage_unproven_rate": 0.5,
            "certified_share": float("nan"), "certified_checked": 0, **extra}


def test_the_comparison_table_and_where_ppo_differs():
    rows = [_cell("ppo", "box2", 18, lo=0.7, hi=0.97), _cell("expert", "box2", 4, lo=0.08, hi=0.42),
            _cell("ppo", "box5", 2, lo=0.03, hi=0.3), _cell("expert", "box5", 3, lo=0.05, hi=0.36),
            _cell("ppo", "certified", 0, skipped="no trained model"), _cell("expert", "certified", 20)]
    table = compare_table(rows)
    assert "| U | box2 | 20 | 15 | 18/20 [70, 97] | 15 | 4/20 [8, 42] | 10% | 0% / 50% |" in table
    assert "| U | certified | – | 15 | not run: no trained model |" in table
    text = where_they_differ(rows)
    assert "U box2 (18 vs 4 of 20)" in text and "Below it: nowhere" in text and "other 1 cells" in text


def test_the_straight_to_goal_table(tmp_path):
    (tmp_path / "straight.jsonl").write_text(json.dumps(
        {"variant": "ppo-goal-hourglass", "shape": "hourglass", "episode_steps": 20,
         "farthest_straight_steps": 19.8, "plan_steps": 35, "successes": 30, "crushed": 0, "timed_out": 0,
         "escaped": 0, "episodes": 30}) + "\n")
    row = "| hourglass | 20 | 19.8 | 35 | 30/30 | 0/30 | 0/30 | – | – | – | – | – |"
    assert row in learning._straight_table(tmp_path)
    assert learning._straight_table(tmp_path / "none") == ""
    (tmp_path / "straight.jsonl").write_text(json.dumps(
        {"variant": "ppo-goal-U", "shape": "U", "episode_steps": 15, "farthest_straight_steps": 12.0,
         "plan_steps": 36, "successes": 0, "crushed": 20, "timed_out": 10, "escaped": 0, "episodes": 30,
         "route_steps": 28, "route_episode_steps": 28,
         "route": {"successes": 30, "crushed": 0, "timed_out": 0, "escaped": 0},
         "route_noise": [{"std": 0.1, "successes": 4, "crushed": 26, "timed_out": 0, "escaped": 0}]}) + "\n")
    row = ("| U | 15 | 12.0 | 36 | 0/30 | 20/30 | 10/30 | 28 (28) | 30/30 | 0/30 | 0/30 | "
           "std 0.1: 4/30, 26/30 |")
    assert row in learning._straight_table(tmp_path)


def test_the_shipped_page_is_the_report_of_the_shipped_archive(tmp_path):
    archive = learning.ARCHIVE
    runs = read_rows(archive / "runs.jsonl")
    assert {f"ppo-goal-{s}" for s in learning.GOAL_SHAPES} | {"ppo-goal"} <= {r["variant"] for r in runs}
    assert not list(archive.rglob("*.zip")) and not list(archive.rglob("*.pkl"))
    for r in runs:
        if "certificate_digest" in r:  # a run of this archive (not a transcribed row): its records are kept
            assert list((archive / "models" / r["variant"] / f"seed{r['seed']}").glob("*/*/evaluations.npz"))

    def body(text):
        return [line for line in text.strip().splitlines() if not line.startswith("![learning curves](")]

    text = learning.report(archive, learning.DOC, tmp_path / "c.png")
    page = learning.DOC.read_text().split(learning.GENERATED)[1]
    assert body(text) == body(page)


def test_emit_rows_prints_the_rows_and_replaces_those_with_the_same_key(tmp_path, capsys):
    def row(seed: int, value: int) -> dict:
        return {"variant": "a", "seed": seed, "settings": "s", "v": value}

    learning.emit_rows(tmp_path / "new", "approach.jsonl", [row(0, 1), row(1, 2)])
    learning.emit_rows(tmp_path / "new", "approach.jsonl", [row(1, 3)])
    rows = read_rows(tmp_path / "new" / "approach.jsonl")
    assert [r["v"] for r in rows] == [1, 3]  # the seed-1 row replaced in place
    assert [json.loads(line)["v"] for line in capsys.readouterr().out.splitlines()] == [1, 2, 3]

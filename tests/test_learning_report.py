"""scripts.learning report: Wilson-interval tables and the learning-curve figure from training logs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from scripts import learning


def _fake_logs(out):
    for seed, wins in ((0, 100), (1, 90), (2, 95)):
        d = out / "models" / "residual" / f"seed{seed}" / "square" / "ppo-dense-residual"
        d.mkdir(parents=True)
        succ = np.array([[1.0] * 20, [1.0] * 19 + [0.0]])
        np.savez(d / "evaluations.npz", timesteps=np.array([4000, 8000]), successes=succ,
                 results=np.zeros((2, 20)), ep_lengths=np.full((2, 20), 20))
        row = {"variant": "residual", "seed": seed, "agent": "ppo-dense-residual", "env_steps": 8192,
               "train_seconds": 10.0, "total_seconds": 12.0, "final_success": wins / 100, "episodes": 100}
        with open(out / "runs.jsonl", "a") as fh:
            fh.write(json.dumps(row) + "\n")
    (out / "expert.jsonl").write_text(json.dumps({"variant": "residual", "successes": 100, "episodes": 100}))


def test_report_pools_seeds_with_wilson_intervals_and_draws_the_curves(tmp_path):
    _fake_logs(tmp_path)
    t, s = learning.curves(tmp_path, "residual")
    assert list(t) == [4000, 8000] and s.shape == (3, 2) and s[0, 1] == 0.95
    fig = tmp_path / "curves.png"
    text = learning.report(tmp_path, tmp_path / "learning.md", fig)
    assert "| residual | 3 | 285/300 = 95% [92, 97] | 95% | 100/100 [96, 100] |" in text
    row = "| residual | 1 | ppo-dense-residual | 8192 | 10 | 90/100 [83, 94] | 100/100 [96, 100] | – |"
    assert row in text
    assert fig.is_file() and fig.stat().st_size > 1000


def test_report_appends_the_archived_runs_and_the_plain_outcomes(tmp_path):
    _fake_logs(tmp_path)
    archive = tmp_path / "archive"
    archive.mkdir()
    (archive / "runs.jsonl").write_text(json.dumps(
        {"variant": "ppo-curriculum", "seed": 0, "agent": "ppo-dense-curriculum-shaped", "env_steps": 150528,
         "train_seconds": 238.0, "final_success": 0.0, "episodes": 100}) + "\n")
    (archive / "plain.jsonl").write_text(json.dumps(
        {"variant": "ppo-curriculum", "seed": 0, "finger_goal_mm": [1.0, 2.0, 3.0, 4.0],
         "object_error_mm": 1.5, "crushed": 0, "successes": 0, "episodes": 100}) + "\n")
    (tmp_path / "plain.jsonl").write_text(json.dumps(
        {"variant": "ppo-goal", "seed": 1, "finger_goal_mm": [0.1, 0.2, 0.3, 0.4], "object_error_mm": 0.05,
         "successes": 97, "crushed": 2, "timed_out": 1, "escaped": 0, "episodes": 100}) + "\n")
    text = learning.report(tmp_path, tmp_path / "learning.md", tmp_path / "c.png", archive)
    main, earlier = text.split("## Earlier runs on the square's MIP plan")
    assert "| residual | 3 | 285/300 = 95% [92, 97]" in main and "| ppo-curriculum |" not in main
    assert "| ppo-goal | 1 | 0.10, 0.20, 0.30, 0.40 | 0.05 | 97/100 | – | 2/100 | 1/100 |" in main
    assert "| ppo-curriculum | 1 | 0/100 = 0% [0, 4] | 0% | – |" in earlier
    assert "| ppo-curriculum | 0 | 1.00, 2.00, 3.00, 4.00 | 1.50 | 0/100 | – | 0/100 | – |" in earlier
    assert "| residual |" not in earlier
    alone = learning.report(tmp_path, tmp_path / "learning.md", tmp_path / "c.png", tmp_path / "none")
    assert alone.strip() == main.strip()  # no archive: no section


def test_the_shipped_archive_matches_the_variants():
    rows = [json.loads(line) for line in (learning.MIP_ARCHIVE / "runs.jsonl").read_text().splitlines()]
    assert {r["variant"] for r in rows} <= set(learning.VARIANTS) and len(rows) == 9
    assert learning.MIP_FIGURE.is_file()


def test_straight_to_goal_grasp_must_stop_on_the_goal_grasp():
    from agents.evaluate import load_certificate
    from agents.learn.train import env_factory

    cert = load_certificate("square", None, "largest")
    env = env_factory("square", cert, "sparse", 15)()
    outcomes = []
    for offset in (0.0, -0.6e-3, 2e-3):  # on the goal grasp, pressed 0.6 mm inwards, 2 mm short
        agent = learning.StraightToGoalGrasp(cert, env.config, offset)
        obs, info = env.reset(seed=1)
        done = False
        while not done:
            obs, _, te, tr, info = env.step(agent.act(obs))
            done = te or tr
        outcomes.append((info["is_success"], info["crushed"]))
    assert outcomes == [(True, False), (False, True), (False, False)]


def test_on_the_u_the_per_finger_routes_go_round_where_the_straight_way_crushes():
    from agents.evaluate import load_certificate
    from agents.learn.rollout import episode_ends
    from agents.learn.train import EVAL_SEED0, env_factory

    cert = load_certificate("U", None, "largest")
    route = learning.RouteTracking(cert, env_factory("U", cert, "sparse", 15)().config)
    env = env_factory("U", cert, "sparse", route.n_steps)()
    seeds = range(EVAL_SEED0, EVAL_SEED0 + 3)  # the first three: two crush on the straight way
    straight = episode_ends(env, learning.StraightToGoalGrasp(cert, env.config), seeds)
    assert straight["crushed"] == 2 and straight["successes"] == 0
    assert episode_ends(env, route, seeds)["successes"] == 3
    noisy = learning.NoisyActions(route, 0.25, 0)  # the routes graze the object: noise crushes
    assert episode_ends(env, noisy, seeds)["crushed"] >= 2
    with pytest.raises(ValueError, match="noise std"):
        learning.NoisyActions(route, -0.1, 0)


def test_privileged_table_sets_each_state_run_beside_its_proprio_variant(tmp_path):
    def run(variant, seed, wins):
        return {"variant": variant, "seed": seed, "final_success": wins / 100, "episodes": 100}

    rows = [run("ppo-goal-U", 0, 26), run("ppo-goal-U", 1, 58), run("ppo-goal-state-U", 0, 90),
            run("ppo-goal-T", 0, 100)]
    (tmp_path / "runs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (tmp_path / "plain.jsonl").write_text(json.dumps(
        {"variant": "ppo-goal-state-U", "seed": 0, "finger_goal_mm": [0.1, 0.2, 0.3, 0.4],
         "object_error_mm": 0.25, "successes": 90, "crushed": 6, "timed_out": 4, "episodes": 100}) + "\n")
    text = learning._privileged_table(tmp_path)
    assert "| U | proprio | ppo-goal-U | 2 | 84/200 = 42% [35, 49] | – | – | – | – |" in text
    assert ("| U | state | ppo-goal-state-U | 1 | 90/100 = 90% [83, 94] | 6/100 | 4/100 | 0.25 | "
            "0.10, 0.20, 0.30, 0.40 |") in text
    assert "| T |" not in text  # no privileged run on the T
    (tmp_path / "runs.jsonl").write_text(json.dumps(run("ppo-goal-T", 0, 100)) + "\n")
    assert learning._privileged_table(tmp_path) == ""

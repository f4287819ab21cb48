"""Simulation validation: pose sets, collision-free sampling, outcomes, the table and the command."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from agents.simulate import parse_pose_set, sample_initial_poses, simulate, summarise, write_table
from certifier.pose_set import PoseBox
from certifier.verify import finger_clearances
from grasp_env.config import EnvConfig


def test_pose_set_specs(cert):
    assert parse_pose_set("certified", cert) is cert.initial_set
    box = parse_pose_set("box:2,3,10", cert)
    assert isinstance(box, PoseBox) and box.half_widths == pytest.approx((0.002, 0.003, math.radians(10)))
    for bad in ("box:1,2", "box:a,b,c", "box:-1,1,1", "ball:1"):
        with pytest.raises(ValueError, match="pose set"):
            parse_pose_set(bad, cert)


def test_sampled_poses_clear_the_fingers_and_are_reproducible(cert):
    box = parse_pose_set("box:6,6,30", cert)
    a = sample_initial_poses(
        box, np.random.default_rng(1), 40, cert.shape, cert.waypoints[0], cert.finger_radius
    )
    b = sample_initial_poses(
        box, np.random.default_rng(1), 40, cert.shape, cert.waypoints[0], cert.finger_radius
    )
    np.testing.assert_array_equal(a, b)
    assert all(box.contains(p) for p in a)
    assert finger_clearances(cert.shape, cert.waypoints[0], cert.finger_radius, a).min() >= 0


def test_expert_succeeds_from_the_certified_set_and_writes_a_table(cert, tmp_path):
    outcomes, summary = simulate(cert, 12, seed=3)
    assert summary.episodes == 12 and summary.successes == 12 and summary.in_set_fraction == 1.0
    lo, hi = summary.interval
    assert 0.7 < lo < 1.0 == hi
    tol = EnvConfig()
    assert summary.max_error_mm < 1e3 * tol.success_translation_tol
    assert summary.max_error_deg < math.degrees(tol.success_rotation_tol)
    path = write_table(outcomes, tmp_path / "t.csv")
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 12 and rows[0]["success"] == "True"
    assert summarise(outcomes[:4]).episodes == 4
    with pytest.raises(ValueError, match="episodes"):
        simulate(cert, 0, seed=0)


def test_simulate_command(capsys, tmp_path):
    from scripts.cli import main

    assert (
        main(["simulate", "square", "--episodes", "3", "--seed", "0", "--out", str(tmp_path / "s.csv")]) == 0
    )
    out = capsys.readouterr().out
    assert "success 3/3" in out and (tmp_path / "s.csv").is_file()
    assert main(["simulate", "square", "--episodes", "2", "--pose-set", "box:bad"]) == 2


def test_to_completion_runs_the_whole_plan_and_compares_with_the_certified_bound(cert):
    outcomes, summary = simulate(cert, 4, seed=5, to_completion=True)
    bound_mm, bound_rad = cert.final_error_bound
    assert len({o.steps for o in outcomes}) == 1                 # nobody stopped early on success
    for o in outcomes:
        assert o.success == (o.error_mm <= 1e3 * bound_mm and o.error_deg <= math.degrees(bound_rad))
    assert summary.successes == 4

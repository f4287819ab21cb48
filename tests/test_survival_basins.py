"""The survival screen of every-orientation closings and the offset closing of ray rings (issue #13)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.plan_library import largest_plan
from certifier.geometry import get_shape
from certifier.planners import PlanRequest
from certifier.planners.basins import ScreenGrid, survival_basins
from certifier.planners.ring import RingOptions, RingPlanner, offset_radii, ray_ring_plan
from certifier.verify.exact import finger_clearances

R = 5e-3
COARSE = ScreenGrid(xy=20e-3, xy_step=2e-3, thetas=120)


def test_survival_screen_passes_the_square_ring_certified_from_every_orientation() -> None:
    plan = largest_plan("square")  # the ring the verifier certifies from every orientation
    res = survival_basins(get_shape("square"), np.asarray(plan.waypoints), plan.finger_radius, COARSE)
    assert res.pockets == ()
    assert len(res.births) == 4 and all(b.goal for b in res.births)  # the goal's four quarter turns
    assert res.summary().startswith("no pocket")


def test_survival_screen_finds_pockets_of_a_five_finger_ring_on_the_square() -> None:
    # five evenly spaced fingers on a four-fold shape: the verifier certifies none of these rings
    sq = get_shape("square")
    w, _ = ray_ring_plan(sq, 5, R, 0.0, 3, 1, RingOptions(), 1e-3)
    res = survival_basins(sq, w, R, COARSE)
    assert len(res.pockets) >= 4
    # the pockets come in the square's quarter-turn copies, born at the same instant
    first = max(res.pockets, key=lambda b: b.size)
    copies = [b for b in res.pockets if b.level == first.level and b.size == first.size]
    turns = sorted(round(math.degrees(b.pose[2] - first.pose[2])) % 360 for b in copies)
    assert turns == [0, 90, 180, 270]


@pytest.mark.slow
def test_survival_screen_finds_the_T_pocket_the_verifier_crushes() -> None:
    # the verifier refutes this ring: a component near 168° is crushed at segment 2, s = 0.94
    t = get_shape("T")
    w, _ = ray_ring_plan(t, 6, R, 0.0, 3, 1, RingOptions(), 1e-3)
    res = survival_basins(t, w, R, ScreenGrid(xy=30e-3, xy_step=2e-3, thetas=120))
    flipped = [b for b in res.pockets
               if abs(abs(b.pose[2]) - math.pi) < math.radians(25) and 2 < b.level < 3.2]
    assert flipped and max(b.size for b in flipped) > 100
    assert "pocket(s)" in res.summary()


def test_survival_screen_rejects_bad_input() -> None:
    sq = get_shape("square")
    w = np.asarray(largest_plan("square").waypoints)
    with pytest.raises(ValueError, match="waypoints"):
        survival_basins(sq, w[:1], R, COARSE)
    with pytest.raises(ValueError, match="screen grid"):
        survival_basins(sq, w, R, ScreenGrid(xy=0.0))
    with pytest.raises(ValueError, match="nominal pose is blocked"):
        survival_basins(sq, np.zeros((2, 1, 2)), R, COARSE)


def test_offset_closing_follows_the_offset_contour_from_the_start_circle() -> None:
    t = get_shape("T")
    angles = [2 * math.pi * i / 8 for i in range(8)]
    start = t.circumradius + R + 1e-3
    radii = np.array(offset_radii(t, angles, R, start, [2e-3] * 8, 4))
    assert radii.shape == (5, 8)
    assert np.allclose(radii[0], start) and np.all(np.diff(radii, axis=0) <= 1e-9)  # closing only
    dirs = np.column_stack([np.cos(angles), np.sin(angles)])
    gap = finger_clearances(t, radii[-1][:, None] * dirs, R, np.zeros(3))[0]
    assert np.allclose(gap, 2e-3, atol=2e-6)
    # the offset closing keeps the ray ring's approach and goal rows and its contacts
    w0, c0 = ray_ring_plan(t, 8, R, 0.0, 4, 1, RingOptions(), 1e-3)
    w1, c1 = ray_ring_plan(t, 8, R, 0.0, 4, 1, RingOptions(), 1e-3, offset=True)
    assert w1.shape == w0.shape and np.allclose(w1[-2:], w0[-2:]) and np.allclose(w1[0], w0[0])
    assert np.allclose(w1[4], w0[4], atol=2e-6) and c0 == c1
    assert not np.allclose(w1[1:4], w0[1:4])  # the stages differ: not equal radial steps


def test_ring_planner_proposes_offset_closings_only_when_asked() -> None:
    t, req = get_shape("T"), PlanRequest(n_fingers=6)
    base = RingOptions(ray_phases=(0.0,), ray_start_clearances=(1e-3,), ray_contact_every=(1,))
    plain = list(RingPlanner([], base).propose(t, req))
    both_opts = RingOptions(**{**base.__dict__, "ray_offset": (False, True)})
    both = list(RingPlanner([], both_opts).propose(t, req))
    assert len(plain) == 1 and "closing" not in plain[0].params
    assert [c.params.get("closing") for c in both] == [None, "offset"]


def test_orient_report_adds_the_survival_column_only_when_screened() -> None:
    from scripts.bench.orient import ScreenOptions, closings, report

    labels = [(c.shape, c.label) for c in closings()]
    assert ("T", "offset ring N=6, phase 30°, every 1, start +1 mm, 6 stages") in labels
    assert {"T", "L", "U"} <= {s for s, _ in labels}
    row = {"shape": "T", "candidate": "x", "fingers": 6, "poses": 3, "jammed": 0, "at_goal": 1, "other": 2,
           "jam_segments": []}
    plain = report([row], [], ScreenOptions())
    assert "survival screen" not in plain
    screened = {**row, "pockets": 2, "pocket_poses": 40, "largest_pocket": "175° at t=2.90 (30 poses)",
                "near_turn": 0.75}
    text = report([screened], ["--basins"], ScreenOptions())
    col = "survival screen: pockets (grid poses), largest; share within 10° of a turn by k·360°/N"
    assert f"| {col} |" in text
    assert "| T | x | 6 | 0 / 1 / 2 of 3 | – | 2 (40), 175° at t=2.90 (30 poses); 75% |" in text

"""Staged (held) and grouped ray rings, and the every-orientation pushing screen (issue #13)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from certifier.geometry import get_shape
from certifier.planners import PlanRequest
from certifier.planners.ring import (
    RingOptions,
    RingPlanner,
    grouped_angles,
    held_ray_plan,
    ray_ring_plan,
)
from certifier.verify.exact import finger_clearances
from scripts.bench.orient import ScreenOptions, push_screen, report

R = 5e-3


def test_grouped_angles_repeat_the_offsets_once_per_symmetric_turn() -> None:
    a = grouped_angles(0.1, 3, (0.0, 0.5))
    assert len(a) == 6
    assert a[2] - a[0] == pytest.approx(2 * math.pi / 3) and a[3] - a[2] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="grouped ring"):
        grouped_angles(0.0, 0, (0.0,))
    with pytest.raises(ValueError, match="grouped ring"):
        grouped_angles(0.0, 3, ())


def test_ray_ring_takes_explicit_angles() -> None:
    tri = get_shape("triangle")
    even = [math.radians(-90) + 2 * math.pi * i / 6 for i in range(6)]
    w0, c0 = ray_ring_plan(tri, 6, R, math.radians(-90), 3)
    w1, c1 = ray_ring_plan(tri, 6, R, 0.0, 3, angles=even)
    assert np.allclose(w0, w1) and c0 == c1
    with pytest.raises(ValueError, match="angles"):
        ray_ring_plan(tri, 6, R, 0.0, 3, angles=even[:5])


def test_held_ray_ring_closes_the_contacts_first_and_ends_on_an_immobilising_goal() -> None:
    tri = get_shape("triangle")
    hold, stages = 10e-3, 3
    w, contacts = held_ray_plan(tri, 6, R, math.radians(-90), stages, 2, RingOptions(), 1e-3, hold)
    assert w.shape == (stages + 4, 6, 2)
    start = tri.circumradius + R + 1e-3
    radii = np.linalg.norm(w, axis=2)
    contact, holder = [0, 2, 4], [1, 3, 5]
    assert np.allclose(radii[0, contact], start) and np.allclose(radii[: stages + 1, holder], start + hold)
    # every orientation at the nominal position is free at the start
    thetas = np.linspace(-math.pi, math.pi, 181)
    poses = np.column_stack([np.zeros_like(thetas), np.zeros_like(thetas), thetas])
    assert finger_clearances(tri, w[0], R, poses).min() > 0
    # the contact fingers end their squeeze 0.3 mm off the object, every finger ends touching it
    gap = finger_clearances(tri, w[stages], R, np.zeros(3))[0]
    assert np.allclose(gap[contact], RingOptions().ray_hold_squeeze_gap, atol=2e-6)
    final = finger_clearances(tri, w[-1], R, np.zeros(3))[0]
    assert np.abs(final).max() < 1e-6 and all(c is not None for c in contacts)
    # the holders' moves onto their edges stay clear of the object at the nominal pose
    for row in (stages + 1, stages + 2):
        assert finger_clearances(tri, w[row], R, np.zeros(3))[0][holder].min() > 1e-3
    with pytest.raises(ValueError, match="contact_every >= 2"):
        held_ray_plan(tri, 6, R, 0.0, 3, 1)
    with pytest.raises(ValueError, match="hold_clearance"):
        held_ray_plan(tri, 6, R, 0.0, 3, 2, hold_clearance=-1e-3)


def test_ring_planner_proposes_held_rings_only_when_asked() -> None:
    tri, req = get_shape("triangle"), PlanRequest(n_fingers=6)
    base = RingOptions(ray_phases=(math.radians(-90),), ray_start_clearances=(1e-3,), ray_contact_every=(2,))
    plain = list(RingPlanner([], base).propose(tri, req))
    held = list(RingPlanner([], RingOptions(**{**base.__dict__, "ray_hold_clearances": (0.0, 5e-3)}))
                .propose(tri, req))
    assert len(plain) == 1 and "hold_clear_mm" not in plain[0].params
    assert [c.params.get("hold_clear_mm") for c in held] == [None, 0.0, 5.0]


def test_push_screen_passes_the_held_triangle_ring_and_jams_the_cross_tip_pinch() -> None:
    opts = ScreenOptions(poses=12)
    tri = get_shape("triangle")
    w, _ = held_ray_plan(tri, 6, R, math.radians(-90), 3, 2, RingOptions(), 1e-3, 10e-3)
    out = push_screen(tri, w, R, opts)
    assert out["poses"] == 12 and out["at_goal"] == 12 and out["jammed"] == 0
    cross = get_shape("cross")
    w, _ = ray_ring_plan(cross, 4, R, math.radians(45), 3, 1, RingOptions(), 1e-3)
    out = push_screen(cross, w, R, opts)
    assert out["jammed"] > 0 and out["jam_segments"] == [0]  # the arm tips pinched by opposite fingers
    text = report([{"shape": "cross", "candidate": "x", "fingers": 4, **out}], ["--poses", "12"], opts)
    counts = f"{out['jammed']} / {out['at_goal']} / {out['other']} of {out['poses']}"
    assert f"| cross | x | 4 | {counts} | 0 |" in text
    with pytest.raises(ValueError, match="waypoints"):
        push_screen(cross, w[:1], R, opts)


def test_orient_benchmark_runs_at_tiny_size(tmp_path) -> None:
    from scripts.bench.orient import main

    doc = tmp_path / "orient.md"
    assert main(["--shapes", "triangle", "--poses", "4", "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert "| triangle | held ray ring N=6" in text and "| triangle | cage first: 4-finger ring" in text
    assert "| cross |" not in text  # only the shapes asked for

"""Per-component crush refutation: an exactly checked entry path, then an instant with no free pose.

The held ray ring of the triangle (holders 10 mm out) was UNKNOWN ("no exactly collision-free pose
found in a reachable component ... segment 4"): the triangle slid out toward a holder is pinched
when the holders approach. The verifier now shows a real motion into that component and an instant
at which no pose of it is free: REFUTED. Every path it returns is re-checked here by dense sampling.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from certifier.geometry import get_shape
from certifier.verify import Verdict, VerifierConfig, finger_clearances, verify_plan
from certifier.verify.cage import PENETRATION_TOL
from certifier.verify.crush import plan_time_point
from certifier.verify.crush_entry import EntryConfig, EntryPath, entry_path

SQUARE = get_shape("square")  # sides at +-3 cm
GRASP = np.array([[0.03, 0.01], [-0.03, -0.01], [0.01, 0.03], [-0.01, -0.03]])
CLOSING = np.stack([GRASP * s for s in (1.3, 1.15, 1.05, 1.0)])


def _dense_clearance(shape, w, r, path: EntryPath, samples: int = 400) -> float:
    """Smallest finger clearance along the motion, sampled densely (an independent check)."""
    best = math.inf
    f0 = plan_time_point(w, 0.0)
    for a, b in zip(path.start_path[:-1], path.start_path[1:], strict=True):
        poses = a + np.linspace(0.0, 1.0, samples)[:, None] * (b - a)
        best = min(best, float(finger_clearances(shape, f0, r, poses).min()))
    for i in range(len(path.times) - 1):
        ta, tb, q = path.times[i], path.times[i + 1], path.poses[i]
        for t in np.linspace(ta, tb, samples):  # at rest while the fingers move
            best = min(best, float(finger_clearances(shape, plan_time_point(w, t), r, q[None])[0].min()))
        moved = q + np.linspace(0.0, 1.0, samples)[:, None] * (path.poses[i + 1] - q)
        best = min(best, float(finger_clearances(shape, plan_time_point(w, tb), r, moved).min()))
    return best


def test_entry_path_is_a_collision_free_motion_to_the_target():
    target, t_end = np.array([0.0005, -0.0003, 0.01]), 2.5
    assert finger_clearances(SQUARE, plan_time_point(CLOSING, t_end), 0.0, target[None]).min() > 0
    path = entry_path(SQUARE, CLOSING, 0.0, (0.0, 0.0, 0.0), target, t_end)
    assert path is not None
    np.testing.assert_allclose(path.start_path[0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(path.start_path[-1][:2], path.poses[0][:2])
    assert path.times[0] == 0.0 and path.times[-1] == t_end and np.all(np.diff(path.times) > 0)
    np.testing.assert_allclose(path.poses[-1], target)
    assert _dense_clearance(SQUARE, CLOSING, 0.0, path) >= -PENETRATION_TOL
    data = path.to_dict()
    assert len(data["times"]) == len(data["poses"]) == len(path.times)


def test_no_entry_path_into_a_colliding_or_unconnected_pose():
    # in collision at the end instant
    assert entry_path(SQUARE, CLOSING, 0.0, (0.0, 0.0, 0.0), (0.02, 0.0, 0.0), 3.0) is None
    # free all along, but outside the cage: the object cannot get there from the nominal pose
    assert entry_path(SQUARE, CLOSING, 0.0, (0.0, 0.0, 0.0), (0.08, 0.0, 0.0), 2.0) is None
    # no search at all
    off = EntryConfig(steps=0)
    assert entry_path(SQUARE, CLOSING, 0.0, (0.0, 0.0, 0.0), (0.0005, -0.0003, 0.01), 2.5, off) is None


def test_verifier_config_rejects_a_bad_entry_budget():
    with pytest.raises(ValueError, match="crush_entry"):
        VerifierConfig(crush_entry_steps=-1)
    with pytest.raises(ValueError, match="crush_entry"):
        VerifierConfig(crush_entry_evaluations=0)


def _held_ring() -> np.ndarray:
    from certifier.planners.ring import RingOptions, held_ray_plan

    tri = get_shape("triangle")
    return held_ray_plan(tri, 6, 0.005, math.radians(-90), 3, 2, RingOptions(), 1e-3, 10e-3)[0]


#: Coarse enough for a few seconds per run, fine enough to reach the same window as the default.
COARSE = VerifierConfig(plan_theta_intervals=128, observability_theta_cells=16)


@pytest.mark.slow
def test_held_ring_crush_was_unknown_and_is_now_refuted_with_a_real_entry():
    tri, w = get_shape("triangle"), _held_ring()
    from dataclasses import replace

    before = verify_plan(tri, w, 0.005, config=replace(COARSE, crush_entry_steps=0))
    assert before.invariance.verdict is Verdict.UNKNOWN, before.invariance.reason
    assert "no exactly collision-free pose found" in before.invariance.reason
    res = verify_plan(tri, w, 0.005, config=COARSE)
    inv = res.invariance
    assert inv.verdict is Verdict.REFUTED and res.convergence.verdict is Verdict.REFUTED, inv.reason
    assert not res.is_certified and "exactly checked motion" in inv.reason
    entry = inv.witness["entry"]
    path = EntryPath(*(np.asarray(entry[k]) for k in ("start_path", "times", "poses")))
    assert _dense_clearance(tri, w, 0.005, path) >= -PENETRATION_TOL
    # the crush: near the pose it was carried to, every pose collides at the refuting instant
    t_star = inv.witness["segment"] + inv.witness["s"]
    assert path.times[-1] <= t_star
    q = path.poses[-1]
    grid = np.array(np.meshgrid(*(np.linspace(-d, d, 21) for d in (5e-4, 5e-4, 0.02)), indexing="ij"))
    poses = q + grid.reshape(3, -1).T
    assert finger_clearances(tri, plan_time_point(w, t_star), 0.005, poses).min(axis=1).max() < 0


def _only_per_component(monkeypatch):
    """Turn off the whole-set crush refutation, keeping the per-component one."""
    import sys

    import certifier.verify.crush as crush

    real = crush.refute_crush

    def refute(ctx, reach, n, t):
        if sys._getframe(1).f_code.co_name != "refute_component":
            return False
        return real(ctx, reach, n, t)

    monkeypatch.setattr(crush, "refute_crush", refute)
    return crush


def test_square_crush_is_refuted_per_component_with_a_checked_entry(monkeypatch):
    from tests.test_crush import FAST, crush_plan

    _only_per_component(monkeypatch)
    w = crush_plan(0.97)
    res = verify_plan(SQUARE, w, config=FAST)
    inv = res.invariance
    assert inv.verdict is Verdict.REFUTED and not res.is_certified, inv.reason
    assert "exactly checked motion" in inv.reason
    entry = inv.witness["entry"]
    path = EntryPath(*(np.asarray(entry[k]) for k in ("start_path", "times", "poses")))
    assert _dense_clearance(SQUARE, w, 0.0, path) >= -PENETRATION_TOL
    assert path.times[-1] <= inv.witness["segment"] + inv.witness["s"]


def test_crushed_component_without_an_entry_stays_unknown(monkeypatch):
    from tests.test_crush import FAST, crush_plan

    crush = _only_per_component(monkeypatch)
    monkeypatch.setattr(crush, "entry_path", lambda *args, **kw: None)
    res = verify_plan(SQUARE, crush_plan(0.97), config=FAST)
    assert res.invariance.verdict is Verdict.UNKNOWN and not res.is_certified, res.invariance.reason
    assert "no exactly collision-free pose found" in res.invariance.reason


def test_orient_benchmark_summarises_an_entry_motion():
    from scripts.bench.orient import entry_summary

    assert entry_summary(SQUARE, CLOSING, 0.0, None) == "–"
    assert entry_summary(SQUARE, CLOSING, 0.0, {"segment": 1, "s": 0.5}) == "–"
    path = entry_path(SQUARE, CLOSING, 0.0, (0.0, 0.0, 0.0), (0.0005, -0.0003, 0.01), 2.5)
    assert path is not None
    text = entry_summary(SQUARE, CLOSING, 0.0, {"segment": 2, "s": 0.75, "entry": path.to_dict()})
    assert text.startswith(f"{len(path.times)} rests; clearance ") and "at the crush instant" in text


@pytest.mark.slow
def test_cross_tip_pinch_wedge_is_refuted_with_a_checked_entry():
    # four fingers closing into the cross's pockets pinch the arm tips of a cross turned about 37°:
    # the reachable part there vanishes between two motion windows (UNKNOWN "may wedge" before)
    from dataclasses import replace

    from certifier.planners.ring import RingOptions, ray_ring_plan

    cross = get_shape("cross")
    w = ray_ring_plan(cross, 4, 0.005, math.radians(45), 3, 1, RingOptions(), 1e-3)[0]
    cfg = VerifierConfig(observability_theta_cells=16)
    before = verify_plan(cross, w, 0.005, config=replace(cfg, crush_entry_steps=0))
    assert before.invariance.verdict is Verdict.UNKNOWN and "may wedge" in before.invariance.reason
    res = verify_plan(cross, w, 0.005, config=cfg)
    inv = res.invariance
    assert inv.verdict is Verdict.REFUTED and res.convergence.verdict is Verdict.REFUTED, inv.reason
    assert "exactly checked motion" in inv.reason
    entry = inv.witness["entry"]
    path = EntryPath(*(np.asarray(entry[k]) for k in ("start_path", "times", "poses")))
    assert _dense_clearance(cross, w, 0.005, path) >= -PENETRATION_TOL


@pytest.mark.slow
def test_triangle_ray_ring_wedge_is_refuted_where_the_part_vanishes():
    # the evenly spaced 6-finger ring: a reachable part vanishes between two windows of segment 3
    from dataclasses import replace

    from certifier.planners.ring import RingOptions, ray_ring_plan

    tri = get_shape("triangle")
    w = ray_ring_plan(tri, 6, 0.005, math.radians(-90), 3, 2, RingOptions(), 1e-3)[0]
    cfg = VerifierConfig(observability_theta_cells=16)
    before = verify_plan(tri, w, 0.005, config=replace(cfg, crush_entry_steps=0))
    assert before.invariance.verdict is Verdict.UNKNOWN and "may wedge" in before.invariance.reason
    res = verify_plan(tri, w, 0.005, config=cfg)
    inv = res.invariance
    assert inv.verdict is Verdict.REFUTED, inv.reason
    assert "vanishes" in inv.reason and "exactly checked motion" in inv.reason
    entry = inv.witness["entry"]
    path = EntryPath(*(np.asarray(entry[k]) for k in ("start_path", "times", "poses")))
    assert _dense_clearance(tri, w, 0.005, path) >= -PENETRATION_TOL

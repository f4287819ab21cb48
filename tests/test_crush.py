"""Crush freedom: plans whose real free space vanishes mid-plan are never certified.

The crush plans close four fingers on the square's form-closure grasp G, overshoot to k·G (k < 1:
no collision-free pose exists there) and open back to G. Before the crush proof the verifier
certified them (the erosion of a motion window hides a crush shallower than about 0.5 mm).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.plan_library import PLANS_DIR, shipped_path
from certifier.certificate import Certificate, unverified_verdicts
from certifier.errors import FormatError
from certifier.geometry import get_shape
from certifier.trajectory import certify_trajectory
from certifier.verify import Verdict, VerifierConfig, finger_clearances, verify_plan
from certifier.verify.cage import PENETRATION_TOL
from certifier.verify.crush import finger_pieces, span_clearance
from certifier.verify.cspace import FloodResult
from certifier.verify.plan import plan_point

SQUARE = get_shape("square")  # sides at +-3 cm
GRASP = np.array([[0.03, 0.01], [-0.03, -0.01], [0.01, 0.03], [-0.01, -0.03]])
NORMALS = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
RADIUS = 0.005
#: A crush plan verifies in about a second at the default resolution; these are small enough.
FAST = VerifierConfig(plan_theta_intervals=128)


def crush_plan(k: float, contacts: np.ndarray = GRASP) -> np.ndarray:
    """Close onto ``contacts``, overshoot to ``k`` times them, and open back."""
    return np.stack([contacts * s for s in (1.15, 1.08, 1.03, k, 1.0)])


def recording(waypoints: np.ndarray, per_segment: int = 9) -> np.ndarray:
    """The plan sampled finely, as an environment records fingers once per control step."""
    out = [waypoints[0]]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        out.extend(a + u * (b - a) for u in np.linspace(0.0, 1.0, per_segment + 1)[1:])
    return np.stack(out)


@pytest.fixture(scope="module")
def crushed() -> dict[float, object]:
    """Default-config verification of the point-finger crush plans."""
    return {k: verify_plan(SQUARE, crush_plan(k), config=VerifierConfig()) for k in (0.995, 0.98, 0.97)}


@pytest.mark.parametrize("k", [0.995, 0.98, 0.97])
def test_point_finger_crush_is_not_certified(crushed, k):
    res = crushed[k]
    assert res.invariance.verdict in (Verdict.REFUTED, Verdict.UNKNOWN), res.invariance.reason
    assert not res.is_certified


def test_refuted_crush_instant_has_no_free_pose_near_the_reach(crushed):
    res = crushed[0.97]
    assert res.invariance.verdict is Verdict.REFUTED, res.invariance.reason
    wit = res.invariance.witness
    assert wit["crush"] is True
    fingers = plan_point(crush_plan(0.97), wit["segment"], wit["s"])
    # the certified initial set (within +-6.2 mm, +-15.5 deg) lies inside a grid of which every pose collides
    init = res.initial_set
    assert init is not None
    for sl in init.slices:
        assert max(abs(v) for v in sl.polygon.bounds) < 7e-3
        assert abs(sl.theta_lo) <= math.radians(16.0) and abs(sl.theta_hi) <= math.radians(16.0)
    xs = np.linspace(-7e-3, 7e-3, 57)
    best = -math.inf
    for th in np.radians(np.linspace(-16.0, 16.0, 129)):
        poses = np.array(np.meshgrid(xs, xs, [th], indexing="ij")).reshape(3, -1).T
        best = max(best, float(finger_clearances(SQUARE, fingers, 0.0, poses).min(axis=1).max()))
    assert best < -PENETRATION_TOL


def test_disk_finger_crush_is_not_certified():
    res = verify_plan(SQUARE, crush_plan(0.97, GRASP + RADIUS * NORMALS), finger_radius=RADIUS)
    assert res.invariance.verdict in (Verdict.REFUTED, Verdict.UNKNOWN), res.invariance.reason
    assert not res.is_certified


def test_recorded_crush_is_not_certified_by_the_episode_oracle():
    traj = recording(crush_plan(0.97))
    assert len(traj) == 37  # 36 control steps
    verdict = certify_trajectory(SQUARE, traj)
    assert not verdict.certified
    assert verdict.verdicts()["invariance"] in ("REFUTED", "UNKNOWN"), verdict.reason


def test_no_certificate_can_be_built_from_a_crush(crushed):
    w = crush_plan(0.97)
    cert = Certificate(
        shape=SQUARE,
        n_fingers=4,
        finger_radius=0.0,
        waypoints=w,
        theta_schedule=(0.0,) * (len(w) - 1),
        goal_pose=(0.0, 0.0, 0.0),
        goal_contacts=(None,) * 4,
        limit_rule="isolating",
        initial_set=None,
        verdicts=unverified_verdicts("not verified yet"),
        solver_stats={"source": "crush plan"},
    ).with_verification(crushed[0.97])
    assert not cert.is_certified
    with pytest.raises(FormatError):
        Certificate.from_json(cert.to_json())


def test_unrefuted_missing_witness_is_unknown_with_its_place(monkeypatch):
    # when the exact refutation cannot show that the whole reachable set is crushed (e.g. another
    # component survives), a component without a witness leaves invariance UNKNOWN, never CERTIFIED
    import certifier.verify.crush as crush

    monkeypatch.setattr(crush, "refute_crush", lambda *args: False)
    res = verify_plan(SQUARE, crush_plan(0.97), config=FAST)
    inv = res.invariance
    assert inv.verdict is Verdict.UNKNOWN, inv.reason
    assert res.convergence.verdict is Verdict.UNKNOWN and not res.is_certified
    assert "no exactly collision-free pose found in a reachable component" in inv.reason
    assert len(inv.witness["pose"]) == 3 and inv.witness["segment"] in (2, 3)
    assert inv.details["window"] >= 0 and inv.details["crush"]["windows"] >= 1


def test_closing_plan_keeps_its_certificate_with_witnesses():
    res = verify_plan(SQUARE, crush_plan(1.0), config=FAST)
    assert res.invariance.verdict is Verdict.CERTIFIED, res.invariance.reason
    stats = res.invariance.details["crush"]
    assert stats["windows"] == res.invariance.details["windows"]
    assert stats["witness_spans"] >= stats["components"] >= stats["windows"]
    assert stats["min_clearance_mm"] >= -PENETRATION_TOL * 1e3
    assert "exactly collision-free pose at every instant" in res.invariance.reason


def test_pole_witnesses_carry_a_loose_cage_without_the_goal():
    # the goal far outside the reach: every witness comes from the poles of exact free regions
    loose = np.stack([GRASP * s for s in (1.15, 1.08, 1.03)])
    res = verify_plan(SQUARE, loose, goal=(0.2, 0.2, 0.0), config=FAST)
    assert res.invariance.verdict is Verdict.CERTIFIED, res.invariance.reason
    stats = res.invariance.details["crush"]
    assert stats["sources"]["goal"] == 0 and stats["sources"]["pole"] >= 1
    assert stats["min_clearance_mm"] > 0


def test_span_clearance_is_exact_along_the_path():
    on_edge = (np.array([[0.03, -0.01]]), np.array([[0.03, 0.01]]))
    assert span_clearance(SQUARE, 0.0, *on_edge, (0.0, 0.0, 0.0)) >= -PENETRATION_TOL
    # slightly inside: within the tolerance, then beyond it
    assert span_clearance(SQUARE, 0.0, on_edge[0] - [1e-10, 0], on_edge[1] - [1e-10, 0], (0, 0, 0)) >= (
        -PENETRATION_TOL
    )
    assert span_clearance(SQUARE, 0.0, on_edge[0] - [1e-6, 0], on_edge[1] - [1e-6, 0], (0, 0, 0)) == -math.inf
    # both ends outside, the path crosses a corner: endpoint checks would miss it
    a, b = np.array([[0.034, 0.025]]), np.array([[0.025, 0.034]])
    assert finger_clearances(SQUARE, np.vstack([a, b]), 0.0, np.zeros((1, 3))).min() > 0
    assert span_clearance(SQUARE, 0.0, a, b, (0.0, 0.0, 0.0)) == -math.inf
    # a disk finger: the clearance is the segment's distance minus the radius
    gap = span_clearance(SQUARE, RADIUS, np.array([[0.036, -0.01]]), np.array([[0.036, 0.01]]), (0, 0, 0))
    assert gap == pytest.approx(0.001, abs=1e-12)
    assert span_clearance(SQUARE, RADIUS, np.array([[0.0349, 0.0]]), np.array([[0.0349, 0.0]]), (0, 0, 0)) < 0
    # the object moved (rotated by 90 deg about a shifted centre): the body frame is used
    gap = span_clearance(
        SQUARE, 0.0, np.array([[0.05, 0.0]]), np.array([[0.05, 0.0]]), (0.01, 0.0, math.pi / 2)
    )
    assert gap == pytest.approx(0.01, abs=1e-12)


def test_finger_pieces_follow_both_segments_across_a_waypoint():
    w = np.array([[[0.0, 0.0]], [[1.0, 0.0]], [[1.0, 1.0]]])
    starts, ends = finger_pieces(w, 0.5, 1.5)
    np.testing.assert_allclose(starts, [[0.5, 0.0], [1.0, 0.0]])
    np.testing.assert_allclose(ends, [[1.0, 0.0], [1.0, 0.5]])
    starts, ends = finger_pieces(w, 1.25, 2.0)
    np.testing.assert_allclose(starts, [[1.0, 0.25]])
    np.testing.assert_allclose(ends, [[1.0, 1.0]])


def test_flood_components_join_trees_only_through_recorded_links():
    a, b, c = (0, 0), (1, 0), (2, 0)
    parent = {a: None, b: None, c: a}
    roots = {a: a, b: b, c: a}
    apart = FloodResult(parent, None, False, roots=roots, links=set())
    assert sorted(map(sorted, apart.components())) == [[a, c], [b]]
    joined = FloodResult(parent, None, False, roots=roots, links={(b, a)})
    assert [sorted(g) for g in joined.components()] == [[a, b, c]]


def test_bench_crush_writes_its_table_section(tmp_path):
    from scripts.bench.crush import END, START, main

    doc = tmp_path / "doc.md"
    doc.write_text(f"intro\n{START}\nold\n{END}\nafter\n")
    assert main(["--plans", "square", "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert text.startswith("intro\n") and text.endswith("after\n") and "old" not in text
    row = next(line for line in text.splitlines() if line.startswith("| square |"))
    assert "| C/C/C |" in row


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(p.stem for p in PLANS_DIR.glob("*.json")))
def test_shipped_plans_are_proved_crush_free(name):
    cert = Certificate.from_json(shipped_path(name))
    res = cert.reverify()
    assert res.is_certified, res.failure_summary()
    stats = res.invariance.details["crush"]
    assert stats["windows"] == res.invariance.details["windows"]
    assert stats["witness_spans"] >= stats["windows"]

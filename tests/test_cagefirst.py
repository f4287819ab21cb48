"""Start cages of a requested box and the cage-first planner (certifier.planners.startcage, cagefirst)."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from shapely.geometry import box

from agents.plan_library import shipped_path
from certifier.certificate import Certificate
from certifier.geometry import get_shape
from certifier.planners import CageFirstOptions, CageFirstPlanner, Candidate, PlanRequest
from certifier.planners.cagefirst import (
    Attempt,
    CloseOrder,
    failing_segment,
    lift,
    matched,
    matched_lift,
    postpone,
    staged,
)
from certifier.planners.startcage import (
    StartCageOptions,
    evolve_start_cage,
    finger_boundary,
    search_start_cage,
    swept_object,
)
from certifier.pose_set import PoseSlice, SlicedPoseSet
from certifier.search import default_planners
from certifier.uncertainty import Uncertainty, set_size
from certifier.verify import verify_plan
from certifier.verify.cage import verify_cage
from certifier.verify.exact import finger_clearances
from certifier.verify.plan import start_set
from certifier.verify.types import Verdict

R = 0.005
BOX = (5e-3, 5e-3, math.radians(20))
#: The start of the triangle's ring plan (its largest set before the cage-first planner), metres.
RING_START = 1e-3 * np.array([[29.526, 17.047], [-29.526, 17.047], [-44.089, -8.177], [0.0, -34.094]])


def _triangle_seed() -> np.ndarray:
    """A seed plan for the planner's tests (they send fake verdicts): the ring start, then the
    shipped MIP plan of the triangle."""
    mip = np.asarray(Certificate.from_json(shipped_path("triangle")).waypoints)
    return np.concatenate([RING_START[None], mip])


def test_the_finger_boundary_keeps_every_pose_of_the_box_clear() -> None:
    tri = get_shape("triangle")
    opts = StartCageOptions()
    ring = finger_boundary(tri, BOX, R, opts)
    pts = np.asarray(ring.coords)[::7]
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(-BOX[0], BOX[0], 60), rng.uniform(-BOX[1], BOX[1], 60),
                             rng.uniform(-BOX[2], BOX[2], 60)])
    poses = np.vstack([poses, [[BOX[0], BOX[1], BOX[2]], [-BOX[0], BOX[1], -BOX[2]]]])
    for q in poses:
        gap = finger_clearances(tri, pts, R, q)[0]
        assert gap.min() >= opts.margin - 1e-6, q
    # and the boundary is tight: the swept object reaches within the margin of it
    swept = swept_object(tri, BOX, opts.theta_step)
    assert swept.exterior.distance(ring) == pytest.approx(R + opts.margin, abs=2e-4)
    assert swept.area > tri.polygon.area * 1.3  # ±20° and ±5 mm sweep much more than the object


def test_the_triangle_has_a_start_cage_holding_5mm_and_20_degrees() -> None:
    tri = get_shape("triangle")
    opts = StartCageOptions(random_starts=1, passes=0)
    cage = search_start_cage(tri, 4, BOX, R, opts, initial=RING_START)  # projected onto the boundary
    assert cage.scale == 1.0 and cage.checks == 1
    verdict, pose_set = start_set(tri, cage.fingers, R)
    assert verdict is None
    assert Uncertainty(BOX).contained_in(pose_set)  # the verifier's caged component holds the box


def test_start_set_is_the_plan_verifiers_initial_set_and_refutes_an_open_start() -> None:
    cert = Certificate.from_json(shipped_path("square"))
    sq = cert.shape
    verdict, pose_set = start_set(sq, cert.waypoints[0], cert.finger_radius)
    assert verdict is None
    full = verify_plan(sq, cert.waypoints, cert.finger_radius)
    assert set_size(pose_set).volume == pytest.approx(set_size(full.initial_set).volume, rel=1e-9)
    open_start = np.array([[0.06, 0.0], [0.0, 0.06]])  # two fingers on one side: the square slides away
    verdict, pose_set = start_set(sq, open_start, R)
    assert pose_set is None and verdict.verdict is Verdict.REFUTED and "escape" in verdict.reason
    verdict, pose_set = start_set(sq, np.zeros((4, 2)), R)  # fingers inside the object
    assert pose_set is None and verdict.verdict is Verdict.REFUTED and "collision" in verdict.reason


def test_staged_moves_groups_in_order_and_matched_minimises_travel() -> None:
    a = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    b = 0.5 * a
    w = staged(a, b, None)
    assert w.shape == (2, 4, 2)
    w = staged(a, b, CloseOrder([(2,), (0,), (1, 3)], 1))
    assert w.shape == (4, 4, 2)
    np.testing.assert_allclose(w[1], np.array([a[0], a[1], b[2], a[3]]))
    np.testing.assert_allclose(w[2], np.array([b[0], a[1], b[2], a[3]]))
    np.testing.assert_allclose(w[3], b)
    perm = a[[2, 0, 3, 1]]
    np.testing.assert_allclose(matched(perm, b), a)


def test_postpone_moves_the_failing_group_last() -> None:
    order = CloseOrder([(0,), (1,), (2,), (3,)], 3)
    nxt = postpone(order, 1, 4)
    assert nxt.groups == [(0,), (2,), (3,), (1,)] and nxt.left == 2
    assert postpone(order, 7, 4).groups == [(1,), (2,), (3,), (0,)]  # past the connection: the first
    assert postpone(CloseOrder([(0,), (1,)], 1), 0, 2) is None  # no orders left
    res = SimpleNamespace(invariance=SimpleNamespace(details={"step": 3}, witness=None))
    assert failing_segment(res) == 3
    assert Attempt({}, 2, None, 3, "x").where == "seed" and Attempt({}, 4, None, 3, "x").where == "connection"


def _fake(volume: float | None) -> SimpleNamespace:
    # one slice whose measure is ``volume``
    s = None if volume is None else SlicedPoseSet((PoseSlice(-0.5, 0.5, box(0, 0, volume, 1)),))
    inv = SimpleNamespace(details={"step": 0}, witness=None, verdict=Verdict.UNKNOWN)
    return SimpleNamespace(is_certified=volume is not None, initial_set=s, invariance=inv,
                           failure_summary=lambda: "invariance UNKNOWN: test")


def test_the_planner_connects_only_a_certified_seed_from_a_cage_of_the_box() -> None:
    tri = get_shape("triangle")
    w = _triangle_seed()
    seed = Candidate(w, "seed")
    req = PlanRequest(uncertainty=Uncertainty(BOX))
    opts = CageFirstOptions(orders=1, pull_bisections=1, pairs=False, joins=1,
                            start=StartCageOptions(random_starts=4, passes=0))
    gen = CageFirstPlanner([seed], opts).propose(tri, req)
    assert next(gen) is seed
    with pytest.raises(StopIteration):
        gen.send(_fake(None))  # not certified: nothing to connect
    planner = CageFirstPlanner([seed], opts)
    gen = planner.propose(tri, req)
    next(gen)
    c = gen.send(_fake(0.04))  # certified: the direct connection from the start cage
    assert c.params["cagefirst"] == "direct" and c.params["join"] == 0
    np.testing.assert_allclose(c.waypoints[1:], w)  # the start, then the whole seed plan
    start = c.waypoints[0]
    assert planner.cages[0].scale == 1.0
    assert finger_clearances(tri, start, R, (BOX[0], -BOX[1], BOX[2]))[0].min() > 0
    c = gen.send(_fake(None))  # failed: one finger at a time, the longest travel first
    assert c.params["cagefirst"] == "sequential" and len(c.waypoints) == len(w) + 4
    travel = np.linalg.norm(start - w[0], axis=1)
    first = int(c.params["order"].split("-")[0])
    assert travel[first] == pytest.approx(travel.max())
    with pytest.raises(StopIteration):
        gen.send(_fake(0.01))  # certified but smaller than the seed: no more orders, joins or pulls
    assert [a.volume for a in planner.log] == [None, 0.01]


def test_the_search_runs_the_cage_first_planner_only_for_a_box_with_given_plans() -> None:
    tri = get_shape("triangle")
    seed = Candidate(np.array(Certificate.from_json(shipped_path("triangle")).waypoints), "seed")

    def names(request: PlanRequest, given: list[Candidate]) -> list[str]:
        return [p.name for p in default_planners(tri, request, given)]

    assert "cagefirst" in names(PlanRequest(uncertainty=Uncertainty(BOX)), [seed])
    assert "cagefirst" not in names(PlanRequest(), [seed])
    assert "cagefirst" not in names(PlanRequest(uncertainty=Uncertainty((0.0, 0.0, math.pi))), [seed])
    assert "cagefirst" not in names(PlanRequest(uncertainty=Uncertainty(BOX)), [])


def test_a_partial_pull_that_certifies_seeds_the_next_round() -> None:
    tri = get_shape("triangle")
    w = _triangle_seed()
    req = PlanRequest(uncertainty=Uncertainty(BOX))
    opts = CageFirstOptions(orders=0, pull_bisections=2, pairs=False, joins=1, rounds=2,
                            start=StartCageOptions(random_starts=1, passes=0))
    planner = CageFirstPlanner([Candidate(w, "seed")], opts)
    gen = planner.propose(tri, req)
    next(gen)
    full = gen.send(_fake(0.04))  # the whole way (λ = 1): refuted
    half = gen.send(_fake(None))  # half way: certified, larger than the seed
    assert full.params["pull"] == 1.0 and half.params["pull"] == 0.5
    np.testing.assert_allclose(half.waypoints[0], 0.5 * (full.waypoints[0] + w[0]))
    nxt = gen.send(_fake(0.08))  # round 1 starts from the half-way plan, again the whole way
    assert nxt.params["cagefirst_round"] == 1 and nxt.params["pull"] == 1.0
    np.testing.assert_allclose(nxt.waypoints[0], full.waypoints[0])
    np.testing.assert_allclose(nxt.waypoints[1:], half.waypoints)


def test_capped_forwards_the_verdicts_and_stops_at_its_limit() -> None:
    from certifier.planners.base import capped

    received: list[object] = []

    def planner():
        for k in range(10):
            received.append((yield k))

    gen = capped(planner(), 3)
    assert next(gen) == 0 and gen.send("r0") == 1 and gen.send("r1") == 2
    with pytest.raises(StopIteration):
        gen.send("r2")
    assert received == ["r0", "r1"]  # the last verdict reaches no further proposal: the planner is closed
    assert list(capped(planner(), 12)) == list(range(10)) and list(capped(planner(), 0)) == []


def test_cagefirst_proposes_at_most_its_candidate_limit() -> None:
    """The partial-pull scenario above, capped at two candidates: the seed and the first connection."""
    tri = get_shape("triangle")
    opts = CageFirstOptions(orders=0, pull_bisections=2, pairs=False, joins=1, rounds=2, max_candidates=2,
                            start=StartCageOptions(random_starts=1, passes=0))
    gen = CageFirstPlanner([Candidate(_triangle_seed(), "seed")], opts).propose(
        tri, PlanRequest(uncertainty=Uncertainty(BOX)))
    next(gen)
    assert gen.send(_fake(0.04)).params["pull"] == 1.0
    with pytest.raises(StopIteration):
        gen.send(_fake(None))  # the half-way pull would be next, past the limit
    with pytest.raises(ValueError, match="max_candidates"):
        CageFirstOptions(max_candidates=0)


def test_the_evolution_strategy_grows_a_square_cage_to_the_whole_box() -> None:
    sq = get_shape("square")
    inner = np.array([[0.04, 0.0], [0.0, 0.04], [-0.04, 0.0], [0.0, -0.04]])  # cages, clears ~0.56 of the box
    opts = StartCageOptions(es_restarts=1, es_iterations=150)
    fingers, scale, checks = evolve_start_cage(sq, 4, BOX, R, opts, starts=[inner])
    assert scale == 1.0 and 0 < checks <= 151
    assert verify_cage(sq, fingers, R).verdict is Verdict.CERTIFIED
    verdict, pose_set = start_set(sq, fingers, R)
    assert verdict is None and Uncertainty(BOX).contained_in(pose_set)
    again = evolve_start_cage(sq, 4, BOX, R, opts, starts=[inner])  # seeded: the same result
    np.testing.assert_array_equal(again[0], fingers)
    # a start that does not cage (all fingers on one side) is skipped for a random one, or nothing
    one_side = np.array([[0.06, 0.0], [0.06, 0.02], [0.06, 0.04], [0.06, 0.06]])
    fingers, scale, _ = evolve_start_cage(sq, 4, BOX, R, replace(opts, es_iterations=1), starts=[one_side])
    assert fingers.shape != one_side.shape or not np.array_equal(fingers, one_side)
    caged = scale >= 0 and verify_cage(sq, fingers, R).verdict is Verdict.CERTIFIED
    assert caged or (scale == -1.0 and fingers.shape == (0, 2))
    with pytest.raises(ValueError, match="starts must be placements"):
        evolve_start_cage(sq, 4, BOX, R, opts, starts=[inner[:3]])
    with pytest.raises(ValueError, match="es_restarts"):
        StartCageOptions(es_restarts=-1)


def test_the_search_runs_the_evolution_strategy_after_the_ring_search() -> None:
    sq = get_shape("square")
    ring_only = StartCageOptions(random_starts=1, passes=0, refine_checks=0)
    base = search_start_cage(sq, 4, BOX, R, ring_only)
    assert 0 <= base.scale < 1.0
    cage = search_start_cage(sq, 4, BOX, R, replace(ring_only, es_restarts=1, es_iterations=150))
    assert cage.scale > base.scale and cage.checks > base.checks
    assert verify_cage(sq, cage.fingers, R).verdict is Verdict.CERTIFIED


def test_a_seed_with_fewer_fingers_is_lifted_extras_parked_then_holding_the_cage() -> None:
    """N = 5 from a 4-finger seed: first the seed with the fifth finger parked clear of every pose
    (the seed's own plan), then the 5-finger start cage of the box connected with the extra finger
    holding still until the seed's fingers are at the seed's start, then retreating and staying."""
    tri = get_shape("triangle")
    w = _triangle_seed()
    contacts = ((0, (0.0, 0.0)),) * 4
    opts = CageFirstOptions(orders=1, pull_bisections=1, pairs=False, joins=1,
                            start=StartCageOptions(random_starts=4, passes=0))
    planner = CageFirstPlanner([Candidate(w, "seed", goal_contacts=contacts)], opts)
    gen = planner.propose(tri, PlanRequest(n_fingers=5, uncertainty=Uncertainty(BOX)))
    parked = next(gen)
    assert parked.planner == "seed+lift" and parked.params["lifted_from"] == 4
    assert parked.waypoints.shape == (len(w), 5, 2) and parked.goal_contacts == (*contacts, None)
    np.testing.assert_allclose(parked.waypoints[:, :4], w)
    extra = parked.waypoints[:, 4]
    np.testing.assert_allclose(extra, extra[:1].repeat(len(w), axis=0))  # still
    far = tri.circumradius + R + opts.park_clearance
    assert np.linalg.norm(extra[0]) == pytest.approx(far)
    c = gen.send(_fake(0.04))  # the parked seed certified: the direct connection from the cage
    assert planner.cages[0].scale == 1.0 and c.params["cagefirst"] == "direct"
    cage, wp = planner.cages[0].fingers, c.waypoints
    assert wp.shape == (len(w) + 2, 5, 2) and c.goal_contacts == (*contacts, None)
    assert sorted(map(tuple, np.round(wp[0], 12))) == sorted(map(tuple, np.round(cage, 12)))
    assert finger_clearances(tri, wp[0], R, (BOX[0], -BOX[1], BOX[2]))[0].min() > 0
    np.testing.assert_allclose(wp[1, :4], w[0])  # the seed's fingers at its start ...
    np.testing.assert_allclose(wp[1, 4], wp[0, 4])  # ... while the extra finger holds the cage
    np.testing.assert_allclose(wp[2, :4], w[0])  # then only the extra finger moves: it retreats
    clear = [finger_clearances(tri, wp[k], R, np.zeros(3))[0][4] for k in (1, 2)]
    gap = clear[1] - clear[0]
    assert gap == pytest.approx(opts.extra_retreat, abs=1e-9)
    np.testing.assert_allclose(wp[3:, :4], w[1:])  # and the seed runs, the extra finger parked
    np.testing.assert_allclose(wp[3:, 4], wp[2:3, 4].repeat(len(w) - 1, axis=0))
    c = gen.send(_fake(None))  # one finger at a time: the extra one never moves in the connection
    assert c.params["cagefirst"] == "sequential" and "4" not in c.params["order"]


def test_lift_and_matched_lift_keep_the_seed_fingers_first() -> None:
    tri = get_shape("triangle")
    w = _triangle_seed()
    cage = np.vstack([w[0][::-1] * 1.1, [[0.0, 0.09]]])  # the seed's start, reversed and widened, + one
    m = matched_lift(cage, np.vstack([w[0], [[0.0, 0.1]]]), 4)
    np.testing.assert_allclose(m[:4], w[0] * 1.1)
    np.testing.assert_allclose(m[4], [0.0, 0.09])
    held = lift(tri, w, m[4:], 0.0)
    assert held.shape == (len(w), 5, 2) and np.all(held[:, 4] == m[4])
    with pytest.raises(ValueError, match="extra finger"):
        lift(tri, w, np.zeros((0, 2)), 0.01)
    with pytest.raises(ValueError, match="matched_lift"):
        matched_lift(cage, w[0], 4)
    with pytest.raises(ValueError, match="extra_retreat"):
        CageFirstOptions(extra_retreat=-1.0)

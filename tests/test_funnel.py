"""The funnel planner: back-off directions, the plan's geometry, the verifier-driven bisection."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from agents.plan_library import shipped_path
from certifier.certificate import Certificate
from certifier.geometry import get_shape
from certifier.planners import FunnelOptions, FunnelPlanner, GoalGrasp, PlanRequest, goal_of_plan
from certifier.planners.funnel import extra_fingers, funnel_directions, funnel_plan
from certifier.planners.goals import snap_to_contact
from certifier.search import SearchOptions, search
from certifier.verify import VerifierConfig
from certifier.verify.exact import finger_clearances
from certifier.verify.observe import consistent_pose_search
from certifier.verify.types import Verdict

R = 0.005


def _clearance(shape, pts: np.ndarray) -> np.ndarray:
    return finger_clearances(shape, np.atleast_2d(pts), R, np.zeros(3))[0]


def _corner_contacts(shape, backoff: float) -> list[np.ndarray]:
    """Contacts (sampled along the offset boundary) whose back-off along the contact normal collides:
    next to a concave corner sharper than a right angle the normal leads into the other edge."""
    off = shape.polygon.buffer(R, quad_segs=32).exterior
    out = []
    for s in np.linspace(0.0, off.length, 1000, endpoint=False):
        p, n = snap_to_contact(shape, np.array(off.interpolate(s).coords[0]), R)
        if abs(_clearance(shape, p)[0]) < 1e-7 and _clearance(shape, p + backoff * n)[0] < 0:
            out.append(p)
    return out


def _goal(shape, points: list[np.ndarray]) -> GoalGrasp:
    return GoalGrasp(np.array(points), (None,) * len(points), "test")


def test_funnel_backs_corner_fingers_off_without_collision() -> None:
    shape = get_shape("irregular:0")
    d = 2e-3
    corner = _corner_contacts(shape, d)
    assert corner, "the test needs a contact whose normal back-off collides"
    far = [snap_to_contact(shape, 0.2 * np.array([math.cos(a), math.sin(a)]), R)[0] for a in (0.5, 2.6, 4.4)]
    goal = _goal(shape, [corner[0], *far])
    dirs = funnel_directions(shape, goal.points, R, d)
    assert dirs is not None
    s = np.linspace(0.05, 1.0, 40)[:, None]
    for p, u in zip(goal.points, dirs, strict=True):
        assert _clearance(shape, p + s * d * u).min() > 0  # the whole back-off segment is free
    w = funnel_plan(shape, goal, 6, R, d)
    assert w.shape == (3, 6, 2)
    assert _clearance(shape, w[0]).min() > 0  # no start finger collides, extra fingers included
    assert _clearance(shape, w[1]).min() > 0  # nor at the pre-contact point
    np.testing.assert_allclose(_clearance(shape, w[-1])[:4], 0.0, atol=1e-6)  # the goal fingers touch
    opts = FunnelOptions()
    assert (_clearance(shape, w[-1])[4:] > opts.extra_clearance - 1e-5).all()  # the extras end clear
    assert (_clearance(shape, w[0])[4:] > opts.extra_clearance + d - 1e-5).all()
    two = funnel_plan(shape, goal, 4, R, 0.6e-3)  # too short for a pre-contact point
    assert two.shape == (2, 4, 2)
    with pytest.raises(ValueError, match="more than"):
        funnel_plan(shape, goal, 3, R, d)


def _fake(certified: bool) -> SimpleNamespace:
    return SimpleNamespace(is_certified=certified)


def test_funnel_bisects_the_backoff_with_the_verifier() -> None:
    sq = get_shape("square")
    goal = goal_of_plan(sq, Certificate.from_json(shipped_path("square")).waypoints, R, "shipped")
    opts = FunnelOptions(start_backoff=2e-3, max_backoff=8e-3, max_trials=5, resolution=0.5e-3, max_goals=1)
    gen = FunnelPlanner([goal, goal], opts).propose(sq, PlanRequest())
    seen = [next(gen).params["backoff_mm"]]
    for verdict in (True, False, True, False):  # 2 ok, 4 no, 3 ok, 3.5 no
        seen.append(gen.send(_fake(verdict)).params["backoff_mm"])
    assert seen == pytest.approx([2.0, 4.0, 3.0, 3.5, 3.25])
    with pytest.raises(StopIteration):  # certified with the first goal, max_goals=1: no second
        gen.send(_fake(True))
    gen = FunnelPlanner([goal], opts).propose(sq, PlanRequest())
    seen = [next(gen).params["backoff_mm"]]
    with pytest.raises(StopIteration):
        while True:
            seen.append(gen.send(_fake(False)).params["backoff_mm"])
    assert seen == pytest.approx([2.0, 1.0, 0.5, 0.25])  # halved down to the smallest back-off


def _lanes(planner: FunnelPlanner, shape, request: PlanRequest, verdict) -> list[dict]:
    """Every candidate's params, each answered by ``verdict(params)``."""
    gen = planner.propose(shape, request)
    seen = [next(gen).params]
    try:
        while True:
            seen.append(gen.send(_fake(verdict(seen[-1]))).params)
    except StopIteration:
        return seen


def test_funnel_bisects_several_goals_until_max_goals_have_certified() -> None:
    sq = get_shape("square")
    goal = goal_of_plan(sq, Certificate.from_json(shipped_path("square")).waypoints, R, "shipped")
    goals = [GoalGrasp(goal.points, goal.facets, f"g{k}") for k in range(4)]
    opts = FunnelOptions(max_trials=2, max_goals=2)
    # g0 never certifies (it does not count), g1 and g2 certify at 2 mm: g3 is not tried
    seen = _lanes(FunnelPlanner(goals, opts), sq, PlanRequest(), lambda p: p["goal"] != "g0")
    assert [(p["goal"], round(p["backoff_mm"], 6)) for p in seen] == [
        ("g0", 2.0), ("g0", 1.0), ("g1", 2.0), ("g1", 4.0), ("g2", 2.0), ("g2", 4.0)
    ]
    assert all("extra_start_mm" not in p for p in seen)  # 4 contacts, 4 fingers: no extra fingers


def test_funnel_runs_a_lane_per_extra_finger_start() -> None:
    shape = get_shape("irregular:0")
    angles = (0.5, 2.6, 4.4, 5.5)
    pts = [snap_to_contact(shape, 0.2 * np.array([math.cos(a), math.sin(a)]), R)[0] for a in angles]
    goal = _goal(shape, pts)
    opts = FunnelOptions(max_trials=2, extra_starts=(None, 4e-3))
    seen = _lanes(FunnelPlanner([goal], opts), shape, PlanRequest(n_fingers=6), lambda p: True)
    assert [(p.get("extra_start_mm"), round(p["backoff_mm"], 6)) for p in seen] == [
        (None, 2.0), (None, 4.0), (4.0, 2.0), (4.0, 4.0)
    ]
    w = funnel_plan(shape, goal, 6, R, 6e-3, opts, extra_start=4e-3)
    assert _clearance(shape, w[0])[4:] == pytest.approx(4e-3, abs=2e-6)  # the extras start 4 mm clear
    assert _clearance(shape, w[-1])[4:] == pytest.approx(opts.extra_clearance, abs=2e-6)
    with pytest.raises(ValueError, match="extra_starts"):
        FunnelOptions(extra_starts=(0.0,))


def test_funnel_lanes_share_the_time_to_the_deadline() -> None:
    import time

    sq = get_shape("square")
    goal = goal_of_plan(sq, Certificate.from_json(shipped_path("square")).waypoints, R, "shipped")
    goals = [GoalGrasp(goal.points, goal.facets, f"g{k}") for k in range(2)]
    planner = FunnelPlanner(goals, FunnelOptions(max_trials=3, lane_trials=1))
    planner.deadline = time.perf_counter() - 1.0  # past: every lane runs its lane_trials only
    seen = _lanes(planner, sq, PlanRequest(), lambda p: True)
    assert [(p["goal"], round(p["backoff_mm"], 6)) for p in seen] == [("g0", 2.0), ("g1", 2.0)]
    planner.deadline = None  # no deadline: full bisections
    assert len(_lanes(planner, sq, PlanRequest(), lambda p: True)) == 6


def test_a_funnel_onto_the_square_goal_is_certified() -> None:
    sq = get_shape("square")
    goal = goal_of_plan(sq, Certificate.from_json(shipped_path("square")).waypoints, R, "shipped")
    planner = FunnelPlanner([goal], FunnelOptions(start_backoff=1e-3, max_trials=1))
    options = SearchOptions(grow=False, climb=False, verifier=VerifierConfig())
    res = search(sq, PlanRequest(), [planner], options)
    assert [t.candidate for t in res.trials] == ["funnel(goal=shipped, backoff_mm=1)"]
    assert res.certified and res.certificate.initial_set is not None
    assert res.trials[0].elapsed >= res.trials[0].seconds > 0


@pytest.mark.slow
def test_the_default_search_certifies_an_irregular_shape_with_four_fingers() -> None:
    shape = get_shape("irregular:0")
    from certifier.search import default_planners

    req = PlanRequest(n_fingers=4)
    planners = default_planners(shape, req)
    funnel = next(p for p in planners if isinstance(p, FunnelPlanner))
    assert funnel.goals and all(len(g.points) <= 4 for g in funnel.goals)
    res = search(shape, req, [funnel], SearchOptions(time_budget=60, grow=False, climb=False))
    assert res.certified
    assert res.certificate.waypoints.shape[1:] == (4, 2)


def test_funnel_moves_to_the_next_goal_when_observability_is_refuted() -> None:
    sq = get_shape("square")
    goal = goal_of_plan(sq, Certificate.from_json(shipped_path("square")).waypoints, R, "shipped")
    other = GoalGrasp(goal.points, goal.facets, "other")
    gen = FunnelPlanner([goal, other]).propose(sq, PlanRequest())
    assert next(gen).params["goal"] == "shipped"
    refuted = SimpleNamespace(is_certified=False, observability=SimpleNamespace(verdict=Verdict.REFUTED))
    assert gen.send(refuted).params == {"goal": "other", "backoff_mm": 2.0}


def test_goal_grasps_judge_three_contact_grasps_with_the_extra_finger(monkeypatch) -> None:
    from certifier.errors import InfeasibleError
    from certifier.planners import goals

    shape = get_shape("irregular:2")

    def none_observable(*args, **kwargs):
        raise InfeasibleError("none of the 40 form-closure goal grasps is observable")

    monkeypatch.setattr(goals, "mip_goal_grasps", none_observable)
    fake = [
        _goal(
            shape, [snap_to_contact(shape, 0.2 * np.array([math.cos(a), math.sin(a)]), R)[0] for a in angles]
        )
        for angles in ((0.3, 2.4, 4.2), (1.0, 3.0, 5.0), (0.0, 2.1, 4.2))
    ]
    monkeypatch.setattr(goals, "_unscreened", lambda *a: fake)
    found, notes = goals.goal_grasps(shape, 4, R)
    assert "is observable" in notes[0]
    for g in found:  # what passed is what the verifier's observability test certifies
        final = np.concatenate(
            [g.points, extra_fingers(shape, g.points, 4, R, FunnelOptions().extra_clearance)]
        )
        assert (
            consistent_pose_search(shape, final, R, np.zeros(3), VerifierConfig()).verdict
            is Verdict.CERTIFIED
        )
    assert found or any("none of the" in n for n in notes)
    monkeypatch.setattr(goals, "_unscreened", lambda *a: [])
    found, notes = goals.goal_grasps(shape, 4, R)
    assert not found and notes[-1].startswith("no goal grasp for the funnel and the ring")


def test_request_funnel_starts_clear_of_the_requested_box_and_ends_on_the_goal() -> None:
    from certifier.planners.funnel import request_funnel
    from certifier.uncertainty import Uncertainty

    sq = get_shape("square")
    goal = goal_of_plan(sq, Certificate.from_json(shipped_path("square")).waypoints, R, "shipped")
    req = PlanRequest(n_fingers=5, uncertainty=Uncertainty((3e-3, 3e-3, math.radians(20))))
    w = request_funnel(sq, goal, req, 1e-3, 1.0)
    assert w.shape == (3, 5, 2)
    poses = np.array(
        [(x, y, t) for t in np.linspace(-0.349, 0.349, 9) for x in (-3e-3, 3e-3) for y in (-3e-3, 3e-3)]
    )
    assert finger_clearances(sq, w[0], R, poses).min() > 0  # clear over the request's corners
    np.testing.assert_allclose(w[-1][:4], goal.points)
    smaller = request_funnel(sq, goal, req, 1e-3, 0.6)
    assert np.linalg.norm(smaller[0] - smaller[-1], axis=1).max() < np.linalg.norm(w[0] - w[-1], axis=1).max()
    everything = PlanRequest(uncertainty=Uncertainty((0.0, 0.0, math.pi)))
    assert request_funnel(sq, goal, everything, 1e-3, 1.0) is None
    # after every lane, onto the first certified lane's goal at its largest back-off (4 mm), once
    seen = _lanes(FunnelPlanner([goal], FunnelOptions(max_trials=2)), sq, req, lambda p: True)
    assert [(p.get("extra_start_mm"), round(p["backoff_mm"], 6), p.get("request_scale")) for p in seen] == [
        (None, 2.0, None),
        (None, 4.0, None),
        (4.0, 2.0, None),  # the first lane failed nowhere: the fixed-extras lane starts at 2 mm
        (4.0, 4.0, None),
        (None, 4.0, 1.0),
        (None, 4.0, 0.6),
    ]
    # a first lane that fails at 4 mm: the fixed-extras lane starts there
    seen = _lanes(FunnelPlanner([goal], FunnelOptions(max_trials=2)), sq, PlanRequest(n_fingers=5),
                  lambda p: p["backoff_mm"] < 3.0 or "extra_start_mm" in p)
    assert [(p.get("extra_start_mm"), round(p["backoff_mm"], 6)) for p in seen] == [
        (None, 2.0), (None, 4.0), (4.0, 4.0), (4.0, 8.0)
    ]


def test_the_mip_planner_starts_no_solve_past_the_search_deadline(monkeypatch) -> None:
    import time

    from certifier.planners import MipPlanner
    from certifier.planners import mip as mip_module

    def no_solve(*args, **kwargs):
        raise AssertionError("a solve started past the deadline")

    monkeypatch.setattr(mip_module, "solve_grasp", no_solve)
    planner = MipPlanner()
    planner.deadline = time.perf_counter() - 1.0
    assert list(planner.propose(get_shape("square"), PlanRequest())) == []
    res = search(
        get_shape("square"), PlanRequest(), [MipPlanner()],
        SearchOptions(time_budget=1e-9, grow=False, climb=False),
    )
    assert not res.trials and "time budget" in res.reason  # the spent budget stops the MIP before its solve


def test_goal_grasps_are_searched_on_first_use_within_the_search_budget(monkeypatch) -> None:
    from certifier.planners import goals
    from certifier.search import default_planners

    calls = []

    def fake(shape, n_fingers, radius, max_count=1, deadline=None):
        calls.append(deadline)
        return [], ("no grasp (fake)",)

    monkeypatch.setattr(goals, "goal_grasps", fake)
    sq = get_shape("square")
    planners = default_planners(sq, PlanRequest())
    assert calls == []  # nothing is computed before the search's clock starts
    funnel = next(p for p in planners if isinstance(p, FunnelPlanner))
    res = search(sq, PlanRequest(), [funnel], SearchOptions(time_budget=30, grow=False, climb=False))
    assert len(calls) == 1 and calls[0] is not None  # once, with the search's deadline
    assert not res.trials and "no grasp (fake)" in res.reason


def test_goal_grasps_stop_at_their_deadline() -> None:
    import time

    from certifier.planners import goals

    found, notes = goals.goal_grasps(get_shape("square"), 4, R, deadline=time.perf_counter() - 1.0)
    assert not found and "reached its deadline" in notes[-1]


def test_the_mip_build_screens_no_goal_grasp_past_its_deadline() -> None:
    import time

    from certifier.mip.grasp import GraspConfig, solve_grasp

    past = time.perf_counter() - 1.0
    out = solve_grasp(get_shape("square"), GraspConfig(n_fingers=4, n_steps=2), deadline=past)
    assert out.plan is None and "stopped at its deadline" in out.reason


def test_goal_source_screens_for_more_goals_only_when_asked(monkeypatch) -> None:
    from certifier.planners import goals as goals_module

    sq = get_shape("square")
    goal = goal_of_plan(sq, Certificate.from_json(shipped_path("square")).waypoints, R, "shipped")
    found = [GoalGrasp(goal.points + 1e-3 * k, goal.facets, f"mip-goal-{k}") for k in range(3)]
    calls = []

    def fake(shape, n_fingers, radius, max_count=1, deadline=None):
        calls.append(max_count)
        return found[:max_count], (f"note {max_count}",)

    monkeypatch.setattr(goals_module, "goal_grasps", fake)
    given = GoalGrasp(goal.points, goal.facets, "given")
    source = goals_module.GoalSource(sq, 4, R, [given], max_count=3)
    it = iter(source)
    assert [next(it).source, next(it).source] == ["given", "mip-goal-0"]
    assert calls == [1]  # the first found goal: the cheapest screen only
    assert [g.source for g in it] == ["mip-goal-1", "mip-goal-2"]  # the first is not repeated
    assert calls == [1, 3] and source.notes == ("note 1", "note 3")
    assert len(source) == 4 and calls == [1, 3]  # computed once per count
    with pytest.raises(ValueError, match="max_count"):
        goals_module.GoalSource(sq, 4, R, max_count=0)

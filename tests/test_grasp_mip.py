"""Tests of the MIP building blocks and the trajectory MIP, with geometric checks independent of the MIP."""

from __future__ import annotations

import math

import numpy as np
import pyomo.environ as pyo
import pytest
import shapely
from shapely.geometry import Point, Polygon

from certifier.geometry import get_shape, rotation
from certifier.geometry.immobilize import is_form_closure, positively_spans_plane
from certifier.mip import SolverOptions, rows, solve
from certifier.mip.grasp import GraspConfig, GripperLimits, solve_grasp, theta_schedule

FAST = SolverOptions(time_limit=60.0)


# --------------------------------------------------------------------------- rows
def test_minkowski_difference_matches_shapely_intersection():
    rng = np.random.default_rng(0)
    a = rows.convex_hull_vertices(rng.normal(size=(7, 2)))
    b = rows.convex_hull_vertices(rng.normal(size=(6, 2)) + 0.5)
    A, bb = rows.minkowski_difference_hrep(a, b)
    for d in rng.uniform(-4, 4, size=(300, 2)):
        meets = Polygon(a + d).intersects(Polygon(b))
        inside = bool(np.all(A @ d <= bb + 1e-9))
        assert meets == inside


def test_arc_rows_imply_row_for_every_orientation_in_range():
    rng = np.random.default_rng(1)
    u = np.array([0.6, 0.8])
    lo, hi = -0.5, 0.9
    W = rows.arc_normals(u, lo, hi)
    thetas = np.linspace(lo, hi, 401)
    arc = np.array([rows.rotate(u, t) for t in thetas])
    pts = rng.uniform(-2, 2, size=(5000, 2))
    ok = np.all(pts @ W.T <= 1.0, axis=1)
    assert ok.sum() > 100
    assert np.all((pts[ok] @ arc.T).max(axis=1) <= 1.0 + 1e-12)
    # conservative by at most 1/cos(h): points with that much slack on the arc pass
    h = (hi - lo) / 2 / math.ceil((hi - lo) / (2 * rows.MAX_ARC_HALF_WIDTH))
    slack = (pts @ arc.T).max(axis=1) <= math.cos(h) - 1e-9
    assert np.all(ok[slack])


def test_arc_normals_degenerate_interval_is_one_row_and_errors():
    assert rows.arc_normals(np.array([1.0, 0.0]), 0.2, 0.2).shape == (1, 2)
    with pytest.raises(ValueError):
        rows.arc_normals(np.array([1.0, 0.0]), 0.3, 0.1)


def test_big_m_is_the_row_maximum_over_the_box():
    row = np.array([2.0, -1.0])
    assert rows.big_m(row, np.array([-1.0, -3.0]), np.array([1.0, 2.0]), rhs=1.0) == pytest.approx(4.0)
    with pytest.raises(ValueError, match="finite bounds"):
        rows.big_m(row, np.array([-np.inf, 0.0]), np.array([1.0, 1.0]))


def test_halfplanes_rejects_degenerate_polygons():
    with pytest.raises(ValueError):
        rows.halfplanes(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))


# --------------------------------------------------------------------------- solve
def _knapsack(n: int = 60, seed: int = 0) -> pyo.ConcreteModel:
    rng = np.random.default_rng(seed)
    w, v = rng.integers(10, 60, size=n), rng.integers(10, 60, size=n)
    m = pyo.ConcreteModel()
    m.x = pyo.Var(range(n), domain=pyo.Binary)
    m.c = pyo.Constraint(expr=sum(int(w[i]) * m.x[i] for i in range(n)) <= int(w.sum() // 2))
    m.o = pyo.Objective(expr=sum(int(v[i]) * m.x[i] for i in range(n)), sense=pyo.maximize)
    return m


def test_solve_reports_optimal_and_infeasible_without_raising():
    m = _knapsack(20)
    r = solve(m, FAST)
    assert r.status == "optimal" and r.has_solution and r.n_binary == 20 and r.n_rows == 1
    m.bad = pyo.Constraint(expr=sum(m.x[i] for i in range(20)) >= 21)
    r = solve(m, FAST)
    assert r.status == "infeasible" and not r.has_solution and r.objective is None


def test_solve_error_is_reported_not_raised():
    m = pyo.ConcreteModel()
    m.x = pyo.Var(bounds=(0, 1))
    m.o = pyo.Objective(expr=m.x * m.x * m.x)  # cubic: HiGHS cannot take it
    r = solve(m, FAST)
    assert r.status == "error" and r.message


def test_solver_options_validate():
    with pytest.raises(ValueError):
        SolverOptions(time_limit=0)
    with pytest.raises(ValueError):
        SolverOptions(rel_gap=1.5)


# --------------------------------------------------------------------------- schedule
def test_theta_schedule_reference_ratios_and_validation():
    s = theta_schedule(math.pi / 8, 5)
    assert s == pytest.approx((math.pi / 8, math.pi / 12, math.pi / 24, math.pi / 48, 0.0))
    assert theta_schedule(0.3, 1) == (0.0,)
    with pytest.raises(ValueError):
        theta_schedule(2.0, 3)
    with pytest.raises(ValueError, match="non-increasing"):
        GraspConfig(n_steps=2, schedule=(0.1, 0.2))


# --------------------------------------------------------------------------- geometric checks of a plan
def _clearance(shape, finger, theta):
    """Distance from a world point to the real object at (0, 0, theta) (negative inside)."""
    obj = shapely.affinity.rotate(shape.polygon, theta, origin=(0, 0), use_radians=True)
    d = obj.exterior.distance(Point(finger))
    return -d if obj.covers(Point(finger)) else d


def _check_plan_geometry(shape, cfg, plan):
    r = cfg.finger_radius
    th = list(plan.theta_schedule) + [0.0]
    wp = plan.waypoints
    T, N = wp.shape[0] - 1, wp.shape[1]
    # 1. disks never penetrate: waypoint t over [-th_t, th_t], segment t -> t+1 over [-th_{t+1}, th_{t+1}]
    for t in range(T + 1):
        for theta in np.linspace(-th[t], th[t], 9):
            for n in range(N):
                assert _clearance(shape, wp[t, n], theta) >= r - 1e-7
    for t in range(T):
        for theta in np.linspace(-th[t + 1], th[t + 1], 5):
            for s in np.linspace(0, 1, 11):
                for n in range(N):
                    assert _clearance(shape, (1 - s) * wp[t, n] + s * wp[t + 1, n], theta) >= r - 1e-7
    # 2. consecutive disk C-obstacles intersect over the step's interval at both ends of the motion
    body = shape.polygon.buffer(r, quad_segs=16)
    for t in range(T):
        for theta in np.linspace(-th[t], th[t], 7):
            rb = shapely.affinity.rotate(body, theta, origin=(0, 0), use_radians=True)
            for tt in (t, t + 1):
                for n in range(N):
                    a = shapely.affinity.scale(rb, -1, -1, origin=(0, 0))
                    c1 = shapely.affinity.translate(a, *wp[tt, n])
                    c2 = shapely.affinity.translate(a, *wp[tt, (n + 1) % N])
                    assert c1.intersects(c2)
    # 3. goal: the disks touch the object at (0, 0, 0)
    for n in range(N):
        c = plan.goal_contacts[n]
        if c is None:
            continue
        assert np.allclose(wp[T, n], c[1])
        assert abs(_clearance(shape, wp[T, n], 0.0) - r) < 5e-4


@pytest.fixture(scope="module")
def square_plan():
    shape = get_shape("square")
    cfg = GraspConfig(n_fingers=4, n_steps=2)
    out = solve_grasp(shape, cfg, FAST)
    return shape, cfg, out


def test_square_four_fingers_is_feasible_and_geometrically_sound(square_plan):
    shape, cfg, out = square_plan
    assert out.result.has_solution, out.reason
    assert out.plan.waypoints.shape == (3, 4, 2)
    _check_plan_geometry(shape, cfg, out.plan)


def test_square_goal_is_form_closure_and_pinches_span_the_plane(square_plan):
    from certifier.geometry.facets import facets

    shape, cfg, out = square_plan
    plan = out.plan
    fs = facets(out.model.planning_shape)
    pts = np.array([c[1] for c in plan.goal_contacts if c is not None])
    nrm = np.array([fs[c[0]].normal for c in plan.goal_contacts if c is not None])
    assert is_form_closure(pts, nrm)
    # normal lines not all concurrent (observability, first order)
    t = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    c, *_ = np.linalg.lstsq(t, np.einsum("ij,ij->i", t, pts), rcond=None)
    assert np.max(np.abs(t @ c - np.einsum("ij,ij->i", t, pts))) > 1e-4
    # every limit orientation: touched normals positively span the plane and fingers touch
    th = plan.theta_schedule
    for (step, side), touched in plan.limit_contacts.items():
        normals = np.array(
            [fs[f].normals[k] for f in touched if f is not None for k in range(len(fs[f].normals))]
        )
        assert positively_spans_plane(normals @ rotation(side * th[step]).T)
        for n, f in enumerate(touched):
            if f is not None:
                assert (
                    abs(_clearance(shape, plan.waypoints[step, n], side * th[step]) - cfg.finger_radius)
                    < 5e-4
                )


def test_three_fingers_cannot_grasp_a_square_reason_given():
    out = solve_grasp(get_shape("square"), GraspConfig(n_fingers=3, n_steps=2), FAST)
    assert out.plan is None and out.result.status == "infeasible"
    assert "form-closure" in out.reason


def test_isolating_rule_on_the_T_with_three_fingers_is_proved_infeasible():
    # without the observability screen the goal grasps exist, so HiGHS itself proves infeasibility
    out = solve_grasp(get_shape("T"), GraspConfig(n_fingers=3, n_steps=2, screen_observability=False), FAST)
    assert out.result.status == "infeasible" and out.plan is None and out.model is not None
    assert out.result.n_binary > 0 and "MIP is infeasible" in out.reason


def test_three_finger_goal_grasps_of_the_T_are_not_observable():
    from certifier.geometry.transforms import dilated_shape
    from certifier.mip.grasp_geometry import contact_elements, goal_candidates, other_consistent_pose

    shape = get_shape("T")
    els = contact_elements(dilated_shape(shape, 0.005, 2), shape, 0.005)
    cands = goal_candidates(els, 3, shape.circumradius)
    assert cands  # form closure with 3 fingers exists (two concave corners) ...
    other = other_consistent_pose(shape, cands[0].points, 0.005)
    assert other is not None  # ... but another pose touches all three fingers
    # that pose really touches every finger (clearance within the search band)
    for p in cands[0].points:
        assert abs(_clearance_at(shape, p, other) - 0.005) < 2e-3
    out = solve_grasp(shape, GraspConfig(n_fingers=3, n_steps=2), FAST)
    assert out.model is None and "observable" in out.reason


def _clearance_at(shape, finger, pose):
    obj = shapely.affinity.translate(
        shapely.affinity.rotate(shape.polygon, pose[2], origin=(0, 0), use_radians=True), pose[0], pose[1]
    )
    d = obj.exterior.distance(Point(finger))
    return -d if obj.covers(Point(finger)) else d


def test_parallel_jaws_too_narrow_make_the_request_infeasible():
    g = GripperLimits(parallel_pairs=((0, 2),), max_opening=0.02)
    out = solve_grasp(get_shape("square"), GraspConfig(n_fingers=4, n_steps=2, gripper=g), FAST)
    assert out.result.status == "infeasible"
    with pytest.raises(ValueError, match="min_opening"):
        solve_grasp(
            get_shape("square"),
            GraspConfig(
                n_fingers=4,
                n_steps=2,
                gripper=GripperLimits(parallel_pairs=((0, 2),), min_opening=0.1, max_opening=0.05),
            ),
            FAST,
        )


def test_finger_step_limit_is_respected(square_plan):
    free = square_plan[2]
    assert np.abs(np.diff(free.plan.waypoints, axis=0)).max() > 0.015  # the limit below is binding
    out = solve_grasp(
        get_shape("square"), GraspConfig(n_fingers=4, n_steps=2, gripper=GripperLimits(max_step=0.015)), FAST
    )
    assert out.plan is not None, out.reason
    assert np.abs(np.diff(out.plan.waypoints, axis=0)).max() <= 0.015 + 1e-7


def test_time_limit_gives_no_plan_or_a_flagged_one():
    out = solve_grasp(
        get_shape("square"), GraspConfig(n_fingers=4, n_steps=3), SolverOptions(time_limit=0.02)
    )
    assert out.result.timed_out and out.result.status in ("time_limit_no_solution", "feasible")
    assert (out.plan is None) == (out.result.status == "time_limit_no_solution")


def test_auto_dilation_segments_is_exact_along_every_edge_when_possible():
    """The planner's polygonal disk dilation has an edge parallel to every shape edge when it can
    (2 segments per quarter circle for rectilinear shapes, 3 for the equilateral triangle), so goal
    fingers placed on it touch the object; arbitrary edge directions fall back to 4."""
    from certifier.geometry import get_shape
    from certifier.mip.grasp import auto_dilation_segments

    assert auto_dilation_segments(get_shape("square")) == 2
    assert auto_dilation_segments(get_shape("T")) == 2
    assert auto_dilation_segments(get_shape("triangle")) == 3
    assert auto_dilation_segments(get_shape("random:0:6")) == 4

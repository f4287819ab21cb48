"""Trajectory cross-check: the pushing model, reachable-set recording, and pass/fail on good and bad plans."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely

from certifier.geometry import get_shape
from certifier.verify import (
    CrosscheckConfig,
    ReachRecord,
    crosscheck_plan,
    crosscheck_records,
    finger_clearances,
    verify_plan,
)
from certifier.verify.crosscheck import (
    clearance_jacobian,
    drift_step,
    min_norm_step,
    reach_excursion,
    resolve_penetration,
    tunnelling,
    vanishing_parts,
)
from certifier.verify.plan import motion_windows

SQUARE = get_shape("square")  # sides at +-3 cm, circumradius 3*sqrt(2) cm
T_SHAPE = get_shape("T")
#: Form-closure point contacts on the square's sides (moments of both signs), as in test_verify_plan.
GRASP = np.array([[0.03, 0.01], [-0.03, -0.01], [0.01, 0.03], [-0.01, -0.03]])
PLAN = np.stack([GRASP * k for k in (1.15, 1.08, 1.03, 1.0)])
CFG = CrosscheckConfig()


@pytest.fixture(scope="module")
def recorded():
    """The small certified plan verified once with its reachable sets recorded."""
    records: list[ReachRecord] = []
    res = verify_plan(SQUARE, PLAN, on_reach=records.append)
    assert res.is_certified, (res.invariance.reason, res.convergence.reason, res.observability.reason)
    return res, records


@pytest.fixture(scope="module")
def poses(recorded):
    return recorded[0].initial_set.sample(np.random.default_rng(3), 20)


# ------------------------------------------------------------------------------- motion model
def test_clearance_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    fingers = rng.uniform(-0.06, 0.06, (5, 2))
    q = np.column_stack([rng.uniform(-0.01, 0.01, (7, 2)), rng.uniform(-1.0, 1.0, 7)])
    c, jac = clearance_jacobian(T_SHAPE, fingers, 0.005, q)
    assert np.allclose(c, finger_clearances(T_SHAPE, fingers, 0.005, q), atol=1e-15)
    h = 1e-7
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        num = (
            finger_clearances(T_SHAPE, fingers, 0.005, q + d)
            - finger_clearances(T_SHAPE, fingers, 0.005, q - d)
        ) / (2 * h)
        assert np.max(np.abs(num - jac[..., k])) < 1e-6


def test_finger_at_face_centre_pushes_the_square_straight_back():
    # a point finger 1 mm inside the right face at its centre: the face moves back by exactly 1 mm
    q, pen, jam = resolve_penetration(SQUARE, np.array([[0.029, 0.0]]), 0.0, np.zeros((1, 3)), CFG)
    assert not jam[0] and pen[0] <= CFG.penetration_tol
    assert np.allclose(q[0], [-0.001, 0.0, 0.0], atol=1e-12)


def test_off_centre_push_is_the_minimum_norm_change():
    # finger 1 mm inside the right face, 2 cm above its centre. Linearised: dc = -dx + 0.02 dθ >= 1 mm;
    # the minimum of dx² + (ρ dθ)² gives dx = -1mm / (1 + a), dθ = 1mm * (0.02/ρ²) / (1 + a), a = 0.02²/ρ²
    rho = SQUARE.circumradius
    a = 0.02**2 / rho**2
    q, pen, jam = resolve_penetration(SQUARE, np.array([[0.029, 0.02]]), 0.0, np.zeros((1, 3)), CFG)
    assert not jam[0] and pen[0] <= CFG.penetration_tol
    assert q[0, 0] == pytest.approx(-1e-3 / (1 + a), rel=0.02)
    assert q[0, 2] == pytest.approx(1e-3 * (0.02 / rho**2) / (1 + a), rel=0.02)
    assert abs(finger_clearances(SQUARE, np.array([[0.029, 0.02]]), 0.0, q)[0, 0]) <= CFG.penetration_tol


def test_an_untouched_object_does_not_move():
    q0 = np.array([[0.001, -0.002, 0.1]])
    q, pen, jam = resolve_penetration(SQUARE, GRASP * 1.2, 0.0, q0, CFG)
    assert np.array_equal(q, q0) and pen[0] == 0 and not jam[0]


def test_squeezing_from_both_sides_is_reported_as_jammed():
    fingers = np.array([[0.029, 0.0], [-0.029, 0.0]])  # both faces pressed 1 mm in: no pose fits
    q, pen, jam = resolve_penetration(SQUARE, fingers, 0.0, np.zeros((1, 3)), CFG)
    assert jam[0] and pen[0] > 1e-4
    dq, ok = min_norm_step(np.array([[-1e-3, -1e-3]]), np.array([[[-1.0, 0, 0], [1.0, 0, 0]]]), 0.04)
    assert not ok[0] and np.all(dq == 0)


def _reference_min_norm_step(c, jac, rho, slack=0.0):
    """One active set at a time in ``combinations`` order, keeping a strictly smaller norm: the
    enumeration the batched :func:`min_norm_step` must reproduce exactly."""
    from itertools import combinations

    k_rows, n = c.shape
    winv = np.array([1.0, 1.0, 1.0 / rho])
    a, h = jac * winv, -c - slack
    best, best_z = np.full(k_rows, np.inf), np.zeros((k_rows, 3))
    best[np.all(h <= 0, axis=1)] = 0.0
    feas_tol = 1e-12 * (1.0 + np.abs(h).max(axis=1, initial=0.0))
    for size in range(1, min(3, n) + 1):
        for subset in combinations(range(n), size):
            a_s = a[:, list(subset), :]
            gram = a_s @ np.swapaxes(a_s, 1, 2)
            scale = np.prod(np.diagonal(gram, axis1=1, axis2=2), axis=1)
            ok = np.abs(np.linalg.det(gram)) > 1e-10 * np.maximum(scale, 1e-300)
            safe = np.where(ok[:, None, None], gram, np.eye(size)[None])
            lam = np.linalg.solve(safe, h[:, list(subset)][..., None])[..., 0]
            z = np.einsum("ksj,ks->kj", a_s, lam)
            primal = np.all(np.einsum("knj,kj->kn", a, z) >= h - feas_tol[:, None], axis=1)
            norm = np.einsum("kj,kj->k", z, z)
            better = ok & np.all(lam >= -1e-12, axis=1) & primal & (norm < best)
            best[better], best_z[better] = norm[better], z[better]
    return best_z * winv, np.isfinite(best)


def test_batched_min_norm_step_picks_the_same_active_set_as_the_enumeration():
    # random problems, with parallel (degenerate) constraints and rotation-free rows mixed in
    rng = np.random.default_rng(5)
    for trial in range(200):
        n, k = int(rng.integers(1, 7)), int(rng.integers(1, 40))
        c = rng.normal(scale=1e-4, size=(k, n))
        jac = rng.normal(size=(k, n, 3))
        if trial % 3 == 0:
            jac[:, -1] = jac[:, 0] * rng.choice([1.0, -1.0, 2.0])
        if trial % 5 == 0:
            jac[:, :, 2] = 0.0
        for slack in (0.0, 1e-7):
            got, want = min_norm_step(c, jac, 0.05, slack), _reference_min_norm_step(c, jac, 0.05, slack)
            assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert min_norm_step(np.zeros((3, 0)), np.zeros((3, 0, 3)), 0.05)[1].all()


def test_resolve_penetration_equals_re_evaluating_every_pose():
    # only moved poses are re-evaluated; the result must be that of re-evaluating all of them
    rng = np.random.default_rng(2)
    fingers = GRASP * 1.0  # the form-closure contacts: a displaced pose penetrates some fingers
    q0 = np.column_stack([rng.uniform(-2e-3, 2e-3, (30, 2)), rng.uniform(-0.1, 0.1, 30)])
    q0[:5] = 0.0  # untouched poses stay where they are
    q, pen, jam = resolve_penetration(SQUARE, fingers, 0.0, q0, CFG)
    ref, jammed = q0.copy(), np.zeros(len(q0), dtype=bool)
    for _ in range(CFG.max_projections):
        c, jac = clearance_jacobian(SQUARE, fingers, 0.0, ref)
        bad = (c.min(axis=1) < -CFG.penetration_tol * 1e-3) & ~jammed
        if not bad.any():
            break
        idx = np.nonzero(bad)[0]
        dq, ok = min_norm_step(c[idx], jac[idx], SQUARE.circumradius)
        if not ok.all():
            rest = idx[~ok]
            dq2, ok2 = min_norm_step(c[rest], jac[rest], SQUARE.circumradius, slack=CFG.penetration_tol)
            dq[~ok], ok[~ok] = dq2, ok2
        jammed[idx[~ok]] = True
        ref[idx[ok]] += dq[ok]
    c, _ = clearance_jacobian(SQUARE, fingers, 0.0, ref)
    assert np.array_equal(q, ref) and np.array_equal(jam, jammed)
    assert np.array_equal(pen, np.maximum(-c.min(axis=1), 0.0))
    moved = np.any(q != q0, axis=1)
    assert moved.sum() >= 10 and not moved[:5].any()  # some poses were pushed: the test bites


def test_a_push_does_not_tunnel_but_a_jump_across_a_finger_does():
    finger = np.array([[0.029, 0.0]])  # a point finger 1 mm inside the right face
    q, _, jam = resolve_penetration(SQUARE, finger, 0.0, np.zeros((1, 3)), CFG)
    assert not jam[0] and not tunnelling(SQUARE, finger, 0.0, np.zeros((1, 3)), q, CFG)[0]
    # the same penetration "removed" by moving the square 6 cm left, across the finger: a jump
    across = np.array([[0.06, 0.0, 0.0]])
    assert finger_clearances(SQUARE, finger, 0.0, across)[0, 0] > 0
    assert tunnelling(SQUARE, finger, 0.0, np.zeros((1, 3)), across, CFG)[0]
    assert not tunnelling(SQUARE, finger, 0.0, np.zeros((1, 3)), np.zeros((1, 3)), CFG)[0]


def test_a_wedged_object_is_jammed_not_teleported_out_of_the_reachable_set():
    """Regression: a 6-finger funnel plan on irregular:1 whose fingers wedge a sampled object at
    segment 0, s ~ 0.70 (no collision-free pose within 2 mm, 2.5° of it). The near-singular
    linearised QP "resolved" the wedge by a 44 mm, 51° step through a finger, out of the verifier's
    reachable set, so the wedge search blamed the verifier ("internal error: sampled motion left
    the verifier's reachable set") instead of reporting the wedge."""
    import json
    from pathlib import Path

    fixture = Path(__file__).parent / "test_env_data" / "irregular1_funnel_tunnel_plan.json"
    data = json.loads(fixture.read_text())
    shape, w, r = get_shape(data["shape"]), np.array(data["waypoints"]), data["finger_radius"]
    records: list[ReachRecord] = []
    verify_plan(shape, w, r, on_reach=records.append)
    assert records[-1].kind == "final"
    start = np.array([[-0.003276187694041432, -0.006405356305299568, 0.1520995550444385]])
    res = crosscheck_records(
        shape, w, r, records, start, (1.0, math.pi), config=CrosscheckConfig(wander=2e-5, drift="outward")
    )
    assert res.outside == 0, res.worst.get("excursion")
    assert res.jammed[0] and res.worst["jams"][0]["reason"] == "tunnelling"
    jam = res.worst["jams"][0]
    assert (jam["segment"], jam["s"]) == (0, pytest.approx(0.703125))
    assert np.linalg.norm(np.subtract(jam["pose"][:2], start[0, :2])) < 2e-3  # frozen before the jump


# ------------------------------------------------------------------------------- recording
def test_recording_leaves_the_verifier_unchanged(recorded):
    with_rec, records = recorded
    plain = verify_plan(SQUARE, PLAN)
    assert plain.verdicts() == with_rec.verdicts()
    assert plain.final_error_bound == with_rec.final_error_bound
    assert plain.initial_set.to_dict() == with_rec.initial_set.to_dict()
    assert plain.steps == with_rec.steps
    bad = verify_plan(SQUARE, PLAN[:, :3], on_reach=lambda r: None)  # a refuted plan stays refuted
    assert bad.verdicts() == verify_plan(SQUARE, PLAN[:, :3]).verdicts()


def test_records_cover_the_plan_in_order_with_their_fingers(recorded):
    _, records = recorded
    windows = motion_windows(PLAN, 1e-3)
    assert [r.kind for r in records] == ["initial"] + ["window"] * len(windows) + ["final"]
    assert np.array_equal(records[0].centres, PLAN[0]) and np.array_equal(records[-1].centres, PLAN[-1])
    ends = [(0, 0.0)] + [(r.seg_end, r.s_end) for r in records[1:-2]]
    for prev_end, rec in zip(ends, records[1:-1], strict=True):
        start = (rec.seg_start, rec.s_start)
        assert start == prev_end or (start == (prev_end[0] + 1, 0.0) and prev_end[1] == 1.0)
        for t, s in ((rec.seg_start, rec.s_start), (rec.seg_end, rec.s_end)):
            fingers = PLAN[t] + s * (PLAN[t + 1] - PLAN[t])
            assert np.max(np.linalg.norm(fingers - rec.centres, axis=1)) <= rec.radius + 1e-12
    assert (records[-2].seg_end, records[-2].s_end) == (len(PLAN) - 2, 1.0)
    assert all(r.contains((0.0, 0.0, 0.0)) for r in records)  # the goal is reachable throughout


# ------------------------------------------------------------------------------- cross-check
def test_crosscheck_passes_on_a_certified_plan():
    res = crosscheck_plan(SQUARE, PLAN, 0.0, 20, seed=1)
    assert res.verifier_certified and res.passed, res.summary()
    assert res.n_poses == 20 and res.outside == 0 and res.penetrating == 0 and res.off_goal == 0
    assert res.excursion.max() == 0.0 and res.depth.min() > 0.0  # strictly inside at record starts
    assert res.observable
    assert res.final_xy.max() <= res.error_bound[0] and res.final_theta.max() <= res.error_bound[1]
    moved = np.linalg.norm(res.final_poses - res.initial_poses, axis=1)
    assert np.median(moved) > 1e-4  # the fingers really pushed the sampled objects onto the goal
    again = crosscheck_plan(SQUARE, PLAN, 0.0, 20, seed=1)
    assert np.array_equal(again.final_poses, res.final_poses)  # seeded and deterministic


@pytest.mark.parametrize("drift", ["random", "outward"])
def test_crosscheck_with_drift_passes(recorded, poses, drift):
    res, records = recorded
    cfg = replace(CFG, wander=2e-5, drift=drift)
    out = crosscheck_records(SQUARE, PLAN, 0.0, records, poses, res.final_error_bound, config=cfg, seed=5)
    assert out.outside == 0 and out.penetrating == 0 and out.off_goal == 0, out.summary()


def test_drift_steps_have_the_stated_length_and_direction():
    rng = np.random.default_rng(0)
    q = np.array([[1e-3, 0.0, 0.0], [0.0, 0.0, 0.0]])
    rho = SQUARE.circumradius
    for drift in ("random", "outward"):
        step = drift_step(q, np.zeros(3), rho, replace(CFG, wander=2e-5, drift=drift), rng)
        assert np.allclose(np.linalg.norm(step * [1, 1, rho], axis=1), 2e-5)
    assert np.allclose(step[0], [2e-5, 0.0, 0.0])  # outward: straight away from the goal


def test_shrunk_reachable_sets_are_caught(recorded, poses):
    res, records = recorded
    shrunk = [replace(r, reach={j: g.buffer(-1e-3) for j, g in r.reach.items()}) for r in records]
    out = crosscheck_records(SQUARE, PLAN, 0.0, shrunk, poses, res.final_error_bound)
    assert out.outside > 0 and out.excursion.max() > CFG.reach_tol and out.depth.min() == 0.0
    assert out.worst["excursion"]["excursion_mm"] == pytest.approx(out.excursion.max() * 1e3)


def test_a_trajectory_that_crushes_the_object_is_caught(recorded, poses):
    res, records = recorded
    crushing = PLAN.copy()
    crushing[-1] = GRASP * 0.97  # the last segment drives every finger ~1 mm into the goal pose
    out = crosscheck_records(SQUARE, crushing, 0.0, records, poses, res.final_error_bound)
    assert out.penetrating > 0 and out.jammed.any()
    assert np.isnan(out.final_xy[out.jammed]).all() and out.outside == 0  # frozen where crushed


def test_a_wrong_goal_is_caught(recorded, poses):
    res, records = recorded
    out = crosscheck_records(SQUARE, PLAN, 0.0, records, poses, res.final_error_bound, goal=(1e-3, 0.0, 0.0))
    assert out.off_goal == len(poses)


def test_an_uncertified_plan_fails():
    res = crosscheck_plan(SQUARE, PLAN[:, :3], 0.0, 5, seed=0)  # a finger removed: the object escapes
    assert not res.verifier_certified and not res.passed and "invariance REFUTED" in res.verifier_reason


def test_excursion_is_the_distance_to_the_set(recorded):
    _, records = recorded
    rec = records[0]
    j = next(iter(rec.reach))
    geom = rec.reach[j]
    theta = -math.pi + (j + 0.5) * 2 * math.pi / rec.n_intervals
    _, _, x1, _ = geom.bounds
    far = np.array([[x1 + 0.002, geom.centroid.y, theta]])
    exc = reach_excursion(rec, far, SQUARE.circumradius)[0]
    point = shapely.Point(far[0, :2])
    # the distance to the set: at most the distance within its own slice, at least the planar distance
    assert exc <= geom.distance(point) + 1e-15
    assert exc >= shapely.union_all(list(rec.reach.values())).distance(point) - 1e-15 > 0
    inside = np.array([[*geom.representative_point().coords[0], theta]])
    assert reach_excursion(rec, inside, SQUARE.circumradius)[0] == 0.0


def test_bad_input_is_a_clear_error(recorded, poses):
    res, records = recorded
    with pytest.raises(ValueError, match="n_poses"):
        crosscheck_plan(SQUARE, PLAN, 0.0, 0, seed=0)
    with pytest.raises(ValueError, match="records"):
        crosscheck_records(SQUARE, PLAN, 0.0, records[:-1], poses, res.final_error_bound)
    with pytest.raises(ValueError, match="error_bound"):
        crosscheck_records(SQUARE, PLAN, 0.0, records, poses, (-1.0, 0.0))
    with pytest.raises(ValueError, match="model_step"):
        CrosscheckConfig(model_step=0.0)
    with pytest.raises(ValueError, match="drift"):
        CrosscheckConfig(drift="sideways")


def test_vanishing_parts_flag_a_part_with_no_successor(recorded):
    _, records = recorded
    a = records[1]
    assert vanishing_parts([a, a]) == []  # every part meets itself
    j = next(iter(a.reach))
    island = shapely.Point(0.1, 0.1).buffer(1e-3)  # 10 cm away: nothing of the next set is there
    extra = replace(a, reach={**a.reach, j: shapely.union_all([a.reach[j], island])})
    parts = vanishing_parts([extra, records[2]])
    assert [p["slice"] for p in parts if p["centroid_mm"][0] > 90] == [j]


@pytest.mark.slow
def test_shipped_square_certificate_passes_the_crosscheck():
    from agents.plan_library import get_plan

    cert = get_plan("square")
    res = crosscheck_plan(
        cert.shape,
        cert.waypoints,
        cert.finger_radius,
        20,
        seed=0,
        goal=cert.goal_pose,
        initial_set=cert.initial_set,
        error_bound=cert.final_error_bound,
    )
    assert res.passed, res.summary()
    assert res.verifier_error_bound == pytest.approx(cert.final_error_bound)


@pytest.mark.slow
def test_outward_drift_wedges_the_withdrawn_triangle_plan():
    """The triangle plan once shipped as certified: the verifier's component-level wedge check passes
    it, but an adversarial outward drift wedges sampled objects mid-plan (why it was withdrawn)."""
    from pathlib import Path

    from certifier.certificate import Certificate
    from certifier.verify.crosscheck import CrosscheckConfig, crosscheck_plan

    fixture = Path(__file__).parent / "test_env_data" / "triangle_wedge_certificate.json"
    cert = Certificate.from_json(fixture)
    res = crosscheck_plan(
        cert.shape, cert.waypoints, cert.finger_radius, 30, seed=0, goal=cert.goal_pose,
        initial_set=cert.initial_set, error_bound=cert.final_error_bound,
        config=CrosscheckConfig(wander=2e-5, drift="outward"),
    )
    assert res.jammed.any()

"""Tests of the wedge-freedom proof (research.wedge)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import box

from certifier.geometry import Shape
from certifier.verify.cspace import slice_of
from certifier.verify.plan import ReachRecord
from certifier.verify.types import Verdict
from research.wedge import (
    WedgeConfig,
    _Cell,
    _closest,
    _constraints,
    _Prover,
    collect_records,
    exact_goal_clearances,
    prove_wedge_free,
)

R = 0.005
N_INT = 512
DATA = Path(__file__).parent / "test_env_data"


def square() -> Shape:
    return Shape.from_parts([[[-0.03, -0.03], [0.03, -0.03], [0.03, 0.03], [-0.03, 0.03]]], name="sq")


def synthetic_records(w: np.ndarray, half: float = 5e-4) -> list[ReachRecord]:
    """Hand-made reach records: the object anywhere within ±half of the origin, θ near 0, one window."""
    reach = {j: box(-half, -half, half, half) for j in slice_of(0.0, N_INT)}
    centres = (w[0] + w[-1]) / 2
    rad = float(np.max(np.linalg.norm(w[-1] - w[0], axis=1))) / 2
    return [
        ReachRecord("initial", 0, 0, 0.0, 0, 0.0, w[0].copy(), 0.0, N_INT, reach),
        ReachRecord("window", 0, 0, 0.0, 0, 1.0, centres, rad, N_INT, reach),
        ReachRecord("final", 1, 0, 1.0, 0, 1.0, w[-1].copy(), 0.0, N_INT, reach),
    ]


def test_antipodal_squeeze_is_not_proved():
    # Two opposite fingers close from 1 mm of clearance each to 1 mm of penetration: at s = 1/2 an
    # object at the origin touches both and is crushed (D_0 + D_1 = ∂t g_0 + ∂t g_1 < 0 for every v).
    w = np.array([[[0.036, 0.0], [-0.036, 0.0]], [[0.034, 0.0], [-0.034, 0.0]]])
    res = prove_wedge_free(square(), w, R, synthetic_records(w), WedgeConfig(max_depth=10))
    assert res.verdict is Verdict.UNKNOWN
    assert set(res.witness["possibly_active"]) == {"finger 0/part 0", "finger 1/part 0"}
    assert res.witness["s"][0] <= 0.5 <= res.witness["s"][1]


def test_separating_fingers_are_proved():
    # The same fingers moving apart: every contact opens (N·ṗ > 0), the object may stay still.
    w = np.array([[[0.0351, 0.0], [-0.0351, 0.0]], [[0.040, 0.0], [-0.040, 0.0]]])
    res = prove_wedge_free(square(), w, R, synthetic_records(w))
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert res.details["cells"] > 0


def test_one_pushing_finger_is_proved():
    # One finger pushes the square along x while another passes far away: the object can always
    # move ahead of the pushing finger (a single active contact).
    w = np.array([[[0.0352, 0.0], [0.0, 0.08]], [[0.0340, 0.0], [0.002, 0.08]]])
    res = prove_wedge_free(square(), w, R, synthetic_records(w))
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert res.details["solved_cells"] > 0


def test_never_simultaneous_contacts_are_excluded():
    # Two fingers 0.6 mm wider apart than the square slide along its sides: each may touch it, never
    # both at once (g_0 + g_1 = 0.6 mm); no single v serves both contacts, the exclusion test does.
    w = np.array([[[0.0353, 0.0], [-0.0353, 0.0]], [[0.0353, 0.002], [-0.0353, 0.002]]])
    res = prove_wedge_free(square(), w, R, synthetic_records(w))
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert res.details["excluded_cells"] > 0


def test_touching_sliding_pair_is_not_proved():
    # The same slide with the fingers exactly 70 mm apart: both contacts active at once at the origin
    # with D_0 + D_1 = 0 for every v (a second-order case the first-order proof must not claim).
    w = np.array([[[0.035, 0.0], [-0.035, 0.0]], [[0.035, 0.002], [-0.035, 0.002]]])
    res = prove_wedge_free(square(), w, R, synthetic_records(w), WedgeConfig(max_depth=8))
    assert res.verdict is Verdict.UNKNOWN


def test_incomplete_records_are_unknown():
    w = np.array([[[0.036, 0.0], [-0.036, 0.0]], [[0.040, 0.0], [-0.040, 0.0]]])
    recs = synthetic_records(w)[:2]
    assert prove_wedge_free(square(), w, R, recs).verdict is Verdict.UNKNOWN
    assert prove_wedge_free(square(), w, R, []).verdict is Verdict.UNKNOWN


def test_enclosures_contain_true_normals_and_torques():
    """Item 3 of the module docstring: sampled contacts of a cell lie inside its enclosures."""
    rng = np.random.default_rng(7)
    shape = square()
    w = np.array([[[0.036, 0.004], [-0.02, 0.036]], [[0.0345, 0.006], [-0.018, 0.0348]]])
    prover = _Prover(shape, w, R, WedgeConfig())
    cons = _constraints(shape, 2)
    checked = 0
    for _ in range(300):
        xc = rng.uniform(-2e-3, 2e-3, 2)
        h = rng.uniform(1e-5, 1e-3)
        th = rng.uniform(-0.05, 0.05)
        dth = rng.uniform(1e-4, 5e-3)
        sa = rng.uniform(0, 0.9)
        sb = sa + rng.uniform(0.01, 0.1)
        cell = _Cell(th, dth, (xc[0] - h, xc[1] - h, xc[0] + h, xc[1] + h), 0, sa, sb, 0)
        status, rows, _ = prover._rows(cell)
        if status != "ok":
            continue
        for _ in range(20):
            x = xc + rng.uniform(-h, h, 2)
            t = rng.uniform(th - dth, th + dth)
            s = rng.uniform(sa, sb)
            p = w[0] + s * (w[1] - w[0])
            c, si = math.cos(t), math.sin(t)
            Rm = np.array([[c, -si], [si, c]])
            # every sample with d >= r (the enclosure's premise d = r is a special case)
            for rw in rows:
                con = cons[rw.con]
                u = Rm.T @ (p[con.finger] - x)
                d, cp = _closest(u, con)
                if d < R:
                    continue
                n_b = (u - cp) / d
                # D(v) for a random v must dominate the robust lower bound (d >= r is covered:
                # |n_b - n0| <= |u - u0| / min(d, d0) <= rho / min(r, d0))
                v = rng.normal(size=3) * np.array([0.01, 0.01, 0.3])
                pdot = w[1, con.finger] - w[0, con.finger]
                N = Rm @ n_b
                tau = u[0] * n_b[1] - u[1] * n_b[0]
                D = float(N @ (pdot - v[:2])) - tau * v[2]
                rel = pdot - v[:2]
                low = float(rw.N0 @ rel) - rw.eN * np.linalg.norm(rel) - rw.tau0 * v[2] - rw.etau * abs(v[2])
                assert D >= low - 1e-15
                checked += 1
    assert checked > 100


def test_exact_goal_clearances():
    # docs/wedge_proof.md: the square's goal contacts clear the object by +4e-18 m in exact
    # arithmetic, the rectangle's all penetrate it (by 3e-18 to 1e-17 m).
    from certifier.certificate import Certificate

    plans = Path(__file__).parent.parent / "agents" / "plans"
    sq = Certificate.from_json(plans / "square.json")
    rect = Certificate.from_json(plans / "rectangle.json")
    assert [s for _, _, s in exact_goal_clearances(sq.shape, sq.waypoints[-1], sq.finger_radius)] == [1] * 4
    assert [s for _, _, s in exact_goal_clearances(rect.shape, rect.waypoints[-1], rect.finger_radius)] == [
        -1
    ] * 4
    # a hand-made exact contact: 0.5 - 0.25 == 0.25 exactly in binary
    sq2 = Shape.from_parts([[[-0.25, -0.25], [0.25, -0.25], [0.25, 0.25], [-0.25, 0.25]]], recenter=False)
    assert exact_goal_clearances(sq2, np.array([[0.5, 0.0]]), 0.25) == [(0, 0, 0)]


@pytest.mark.slow
def test_triangle_wedge_fixture_is_not_proved():
    # The outward-drift cross-check wedges this plan at segment 2, s = 0.497 (docs/crosscheck.md);
    # the verifier certifies its invariance, the wedge proof must stop mid-plan.
    from certifier.certificate import Certificate

    cert = Certificate.from_json(DATA / "triangle_wedge_certificate.json", require_certified=False)
    res, recs = collect_records(
        cert.shape, cert.waypoints, cert.finger_radius, cert.goal_pose, cert.verifier_config()
    )
    assert res.invariance.verdict is Verdict.CERTIFIED
    out = prove_wedge_free(
        cert.shape, cert.waypoints, cert.finger_radius, recs, WedgeConfig(), cert.goal_pose
    )
    assert out.verdict is Verdict.UNKNOWN
    assert out.witness["segment"] == 2 and not out.witness["goal_contacts_only"]
    assert out.details["proved_until"][0] <= 2


@pytest.mark.slow
def test_hourglass_wedge_fixture_is_not_proved():
    # The strengthened verifier no longer certifies this plan's invariance (a vanishing component),
    # so its reach records are incomplete and nothing can be proved from them.
    from certifier.certificate import Certificate

    cert = Certificate.from_json(DATA / "hourglass_wedge_certificate.json", require_certified=False)
    res, recs = collect_records(
        cert.shape, cert.waypoints, cert.finger_radius, cert.goal_pose, cert.verifier_config()
    )
    assert res.invariance.verdict is not Verdict.CERTIFIED
    out = prove_wedge_free(
        cert.shape, cert.waypoints, cert.finger_radius, recs, WedgeConfig(), cert.goal_pose
    )
    assert out.verdict is Verdict.UNKNOWN
    assert "incomplete" in out.reason


# ---------------------------------------------------------------- sliding final grasp (item 5)
# A binary-exact square (half-width 2^-5 m) and finger radius (2^-8 m): a finger at x = 2^-5 + 2^-8
# touches it exactly, one ulp further out clears it by ~7e-18 m, one ulp in penetrates it.
A_SQ, R_SQ = 2.0**-5, 2.0**-8
C_SQ = A_SQ + R_SQ


def exact_square() -> Shape:
    return Shape.from_parts([[[-A_SQ, -A_SQ], [A_SQ, -A_SQ], [A_SQ, A_SQ], [-A_SQ, A_SQ]]], recenter=False)


def pinwheel_slide(c: float, outward: float = 0.0) -> np.ndarray:
    """Four fingers at distance c from the centre sliding along the four sides in form closure.

    Right finger above the centre, top finger right of it, left below, bottom left (torques −, +, −, +);
    every finger moves exactly parallel to its facet, except that the right one starts ``outward``
    closer to the object (it then moves away from its facet).
    """
    start = [[c - outward, 0.010], [0.010, c], [-c, -0.010], [-0.010, -c]]
    end = [[c, 0.014], [0.014, c], [-c, -0.014], [-0.014, -c]]
    return np.array([start, end])


def test_sliding_grasp_with_positive_exact_clearance_is_proved():
    # All four goal contacts clear the object by one ulp in exact arithmetic during the whole slide:
    # item 5 shows they are never all active near the goal, the proper subsets get a v.
    w = pinwheel_slide(float(np.nextafter(C_SQ, 1.0)))
    shape = exact_square()
    assert [s for _, _, s in exact_goal_clearances(shape, w[-1], R_SQ)] == [1] * 4
    recs = synthetic_records(w, half=2e-4)
    res = prove_wedge_free(shape, w, R_SQ, recs, WedgeConfig(max_depth=12))
    assert res.verdict is Verdict.CERTIFIED, res.reason
    sl = res.details["final"]["sliding"]
    assert sl["applies"] and sl["tail_from_s"] == 0.0
    assert res.details["sliding_cells"] > 0
    # without item 5 the same plan is a first-order-degenerate sliding grasp (D = 0): not proved
    off = prove_wedge_free(shape, w, R_SQ, recs, WedgeConfig(max_depth=8, sliding=False))
    assert off.verdict is Verdict.UNKNOWN
    assert set(off.witness["possibly_active"]) == {f"finger {i}/part 0" for i in range(4)}


@pytest.mark.parametrize("c", [C_SQ, float(np.nextafter(C_SQ, 0.0))])
def test_sliding_grasp_needs_positive_exact_clearance(c):
    # Exactly touching (clearance 0) or one ulp of penetration: the step must not apply, and the
    # plan is not proved (the floating-point clearances are the same as in the proved case).
    w = pinwheel_slide(c)
    res = prove_wedge_free(exact_square(), w, R_SQ, synthetic_records(w, half=2e-4), WedgeConfig(max_depth=8))
    sl = res.details["final"]["sliding"]
    assert not sl["applies"] and "exact goal clearance not > 0" in sl["reason"]
    assert res.details["sliding_cells"] == 0
    assert res.verdict is Verdict.UNKNOWN


def test_sliding_grasp_needs_fingers_not_moving_away():
    # The right finger drifts outward by one ulp over the segment (exactly touching at s = 0, clear
    # at T): its clearance is not bounded below by the goal clearance, the step must not apply.
    c = float(np.nextafter(C_SQ, 1.0))
    w = pinwheel_slide(c, outward=c - C_SQ)
    assert w[0, 0, 0] == C_SQ
    prover = _Prover(exact_square(), w, R_SQ, WedgeConfig())
    info = prover.prepare_final(np.zeros(3))
    gc = [k for k in range(len(prover.cons)) if prover._name(k) in info["goal_contacts"]]
    assert len(gc) == 4
    sl = prover.prepare_sliding(np.zeros(3), gc)
    assert not sl["applies"] and "moves away" in sl["reason"]
    assert prover.sliding is None
    # the same plan without the drift passes
    w2 = pinwheel_slide(c)
    prover2 = _Prover(exact_square(), w2, R_SQ, WedgeConfig())
    assert prover2.prepare_sliding(np.zeros(3), gc)["applies"]


def test_sliding_grasp_applies_to_the_shipped_square_only_where_exact():
    # docs/wedge_proof.md: the square's exact goal clearances are +4.3e-18 m (item 5 applies, from
    # shortly after the antipodal instant s ≈ 0.53 of the last segment), the rectangle's penetrate.
    from certifier.certificate import Certificate

    plans = Path(__file__).parent.parent / "agents" / "plans"
    out = {}
    for name in ("square", "rectangle"):
        cert = Certificate.from_json(plans / f"{name}.json")
        prover = _Prover(cert.shape, np.asarray(cert.waypoints), cert.finger_radius, WedgeConfig())
        info = prover.prepare_final(np.zeros(3))
        gc = [k for k in range(len(prover.cons)) if prover._name(k) in info["goal_contacts"]]
        out[name] = prover.prepare_sliding(np.zeros(3), gc)
    sq = out["square"]
    assert sq["applies"] and 0.52 < sq["tail_from_s"] < 0.6
    assert 0 < sq["c_min"] <= sq["c_max_at_end"] < 1e-17
    assert not out["rectangle"]["applies"] and "not > 0" in out["rectangle"]["reason"]


def _prove_shipped(name: str, config: WedgeConfig):
    """Collect the reach records of a shipped plan (its invariance must certify) and run the prover."""
    from certifier.certificate import Certificate

    cert = Certificate.from_json(Path(__file__).parent.parent / "agents" / "plans" / f"{name}.json")
    res, recs = collect_records(
        cert.shape, cert.waypoints, cert.finger_radius, cert.goal_pose, cert.verifier_config()
    )
    assert res.invariance.verdict is Verdict.CERTIFIED
    return prove_wedge_free(cert.shape, cert.waypoints, cert.finger_radius, recs, config, cert.goal_pose)


@pytest.mark.slow
def test_shipped_square_is_proved_except_near_the_antipodal_instant():
    # docs/wedge_proof.md: with item 5 the square's sliding tail is proved; what stays undischarged
    # is a short stretch of the last segment around s ≈ 0.53, where fingers 1 and 3 pass through an
    # antipodal (collinear) configuration and the four goal contacts lose form closure.
    out = _prove_shipped("square", WedgeConfig(stop_at_first=False))
    assert out.verdict is Verdict.UNKNOWN
    d = out.details
    assert d["final"]["sliding"]["applies"] and d["sliding_cells"] > 0
    assert all(f["segment"] == 4 and f["goal_contacts_only"] for f in d["failures"])
    assert not any(f["budget_exhausted"] for f in d["failures"])
    seg0, s0 = d["proved_until"]
    seg1, s1 = d["proved_after"]
    assert seg0 == seg1 == 4 and 0.5 <= s0 < 0.53 < s1 < 0.6


@pytest.mark.slow
def test_shipped_hourglass_is_proved_wedge_free():
    # docs/wedge_proof.md: the shipped hourglass plan ends with its fingers 0.86 µm off the object
    # (no goal contact within 1e-9 m), and every window of it is discharged: CERTIFIED.
    out = _prove_shipped("hourglass", WedgeConfig())
    assert out.verdict is Verdict.CERTIFIED, out.reason
    assert out.details["final"]["goal_contacts"] == [] and "no finger touches" in out.reason

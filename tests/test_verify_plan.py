"""Plan verification: invariance, convergence and observability on hand-made square plans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from certifier.geometry import get_shape
from certifier.verify import Verdict, VerifierConfig, finger_clearances, verify_cage, verify_plan
from certifier.verify.observe import consistent_pose_search

SQUARE = get_shape("square")  # sides at +-3 cm
#: Form-closure contacts on the square's sides, offset so that the moments have both signs.
GRASP = np.array([[0.03, 0.01], [-0.03, -0.01], [0.01, 0.03], [-0.01, -0.03]])
#: The same sides with the top and bottom offsets swapped: all moments have one sign (a pinwheel).
PINWHEEL = np.array([[0.03, 0.01], [-0.03, -0.01], [-0.01, 0.03], [0.01, -0.03]])


def closing(contacts: np.ndarray, scales=(1.15, 1.08, 1.03, 1.0)) -> np.ndarray:
    """Waypoints moving every finger radially from a loose cage onto its contact."""
    return np.stack([contacts * k for k in scales])


@pytest.fixture(scope="module")
def good_plan():
    return verify_plan(SQUARE, closing(GRASP))


def test_closing_onto_form_closure_is_certified(good_plan):
    res = good_plan
    assert res.invariance.verdict is Verdict.CERTIFIED, res.invariance.reason
    assert res.convergence.verdict is Verdict.CERTIFIED, res.convergence.reason
    assert res.observability.verdict is Verdict.CERTIFIED, res.observability.reason
    assert res.is_certified
    eps_xy, eps_th = res.final_error_bound
    assert 0 < eps_xy <= 2e-3 and 0 < eps_th <= math.radians(2)
    # the reachable set shrinks towards the goal waypoint after waypoint
    errors = [s.max_xy_error for s in res.steps]
    assert errors[-1] < errors[0] and all(b <= a + 1e-12 for a, b in zip(errors, errors[1:], strict=False))


def test_initial_set_is_collision_free_and_caged(good_plan):
    init = good_plan.initial_set
    assert init is not None and init.inscribed_box is not None
    hx, hy, hth = init.inscribed_box.half_widths
    assert hx > 1e-3 and hth > math.radians(1)
    rng = np.random.default_rng(0)
    first = closing(GRASP)[0]
    for pose in np.vstack([init.sample(rng, 15), init.inscribed_box.sample(rng, 10)]):
        assert init.contains(pose) or init.inscribed_box.contains(pose)
        assert finger_clearances(SQUARE, first, 0.0, pose).min() >= 0.0
        assert verify_cage(SQUARE, first, 0.0, pose).verdict is Verdict.CERTIFIED


def test_a_proof_over_no_initial_pose_is_not_certified():
    """Fingers already gripping the square: invariance holds for the touching pose, but the
    certified initial set is empty, so invariance is UNKNOWN, not a vacuous CERTIFIED."""
    from agents.plan_library import get_plan

    c = get_plan("square")
    still = np.stack([c.waypoints[-1], c.waypoints[-1]])
    res = verify_plan(get_shape("square"), still, c.finger_radius)
    assert res.initial_set is None and not res.is_certified
    assert res.invariance.verdict is Verdict.UNKNOWN and "initial set is empty" in res.invariance.reason
    assert res.convergence.verdict is Verdict.CERTIFIED  # the rest is still judged


def test_open_hand_is_refuted_with_a_real_escape():
    res = verify_plan(SQUARE, closing(GRASP, (1.8, 1.3, 1.0)))
    assert res.invariance.verdict is Verdict.REFUTED
    path = res.invariance.witness["escape_path"]
    assert path is not None and res.initial_set is None and not res.is_certified
    assert res.convergence.verdict is Verdict.REFUTED


def test_removing_a_finger_is_refuted():
    res = verify_plan(SQUARE, closing(GRASP[:3]))
    assert res.invariance.verdict is Verdict.REFUTED
    assert res.observability.verdict is Verdict.REFUTED  # three contacts on a square do not fix it
    assert not res.is_certified


def test_pinwheel_grasp_is_caged_but_not_certified():
    res = verify_plan(SQUARE, closing(PINWHEEL))
    assert res.invariance.verdict is Verdict.CERTIFIED
    assert res.convergence.verdict is not Verdict.CERTIFIED  # it can still turn one way
    assert res.observability.verdict is Verdict.REFUTED
    other = np.asarray(res.observability.witness)
    assert np.max(np.abs(finger_clearances(SQUARE, PINWHEEL, 0.0, other))) <= VerifierConfig().contact_tol


def test_crushing_plan_is_refuted():
    res = verify_plan(SQUARE, closing(GRASP, (1.15, 1.0, 0.97)))
    assert res.invariance.verdict is Verdict.REFUTED and "crush" in res.invariance.reason


def test_disk_fingers_plan_is_certified():
    r = 0.003
    normals = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    w = np.stack([GRASP * k + r * normals for k in (1.15, 1.06, 1.0)])
    res = verify_plan(SQUARE, w, r)
    assert res.is_certified, (res.invariance.reason, res.convergence.reason, res.observability.reason)


def test_observability_of_midpoint_contacts_is_refuted():
    # side midpoints are only second-order immobile: a few degrees of turn keep every finger in contact
    mids = np.array([[0.03, 0.0], [-0.03, 0.0], [0.0, 0.03], [0.0, -0.03]])
    res = consistent_pose_search(SQUARE, mids, 0.0, np.zeros(3), VerifierConfig())
    assert res.verdict is Verdict.REFUTED
    assert np.max(np.abs(finger_clearances(SQUARE, mids, 0.0, np.asarray(res.witness)))) <= 2e-4


def test_bad_waypoints_are_a_clear_error():
    with pytest.raises(ValueError, match="waypoints"):
        verify_plan(SQUARE, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        verify_plan(SQUARE, np.full((2, 3, 2), np.nan))


def test_hand_opening_mid_plan_is_refuted_at_that_moment():
    w = closing(GRASP, (1.15, 1.9, 1.15, 1.0))  # caged, opens wide, closes again
    res = verify_plan(SQUARE, w)
    assert res.invariance.verdict is Verdict.REFUTED
    witness = res.invariance.witness
    assert witness["segment"] == 0 and 0 < witness["s"] <= 1  # the escape opens during the first segment
    assert res.initial_set is not None  # the start itself was caged


def test_finely_sampled_trajectory_gives_the_same_verdicts_with_merged_windows():
    from certifier.verify.plan import motion_windows

    fine = closing(GRASP, tuple(np.linspace(1.15, 1.0, 120)))
    windows = motion_windows(fine, 1e-3)
    assert len(windows) < 20 and max(w.radius for w in windows) <= 0.5e-3 + 1e-12
    assert windows[0].seg_start == 0 and windows[-1].seg_end == len(fine) - 2 and windows[-1].s_end == 1.0
    res = verify_plan(SQUARE, fine)
    assert res.is_certified, (res.invariance.reason, res.convergence.reason)


def test_a_vanishing_reachable_component_is_not_certified():
    """The hourglass plan once shipped as certified lets a reachable free component vanish mid-plan
    (the trajectory cross-check wedged sampled objects at about (-6.0 mm, -2.7 mm, -27.9 deg)):
    the verifier must not certify it. It refutes it (UNKNOWN "may wedge" before the per-component
    crush refutation) with an exactly checked motion that ends where the cross-check wedged."""
    from pathlib import Path

    from certifier.certificate import Certificate

    cert = Certificate.from_json(Path(__file__).parent / "test_env_data" / "hourglass_wedge_certificate.json")
    res = cert.reverify()
    assert res.invariance.verdict is Verdict.REFUTED, res.invariance.reason
    assert "crush" in res.invariance.reason and res.invariance.witness["crush"] is True
    x, y, th = res.invariance.witness["entry"]["poses"][-1]
    assert abs(x + 0.006) < 0.002 and abs(y + 0.0027) < 0.002 and abs(math.degrees(th) + 27.9) < 2.0
    assert len(res.invariance.witness["pose"]) == 3
    assert not res.is_certified

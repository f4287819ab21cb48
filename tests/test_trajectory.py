"""``certifier.trajectory``: the recorded steps the episode-level oracle keeps, the goal it verifies."""

from __future__ import annotations

import numpy as np

from certifier.trajectory import (
    GOAL_PENETRATION_TOL,
    MOTIONLESS_TOL,
    certify_trajectory,
    compress_trajectory,
    contact_goal,
)


def test_compress_ends_exactly_on_the_recorded_final_fingers():
    # a final correction of a few nanometres (the expert's last step onto its waypoint) is below the
    # motionless tolerance but must not be dropped: the verifier checks contact at the goal to 1 nm
    w = np.array([[[0.0, 0.0]], [[1e-3, 0.0]], [[1e-3 + 4e-9, 0.0]]])
    kept = compress_trajectory(w)
    np.testing.assert_array_equal(kept[-1], w[-1])
    np.testing.assert_array_equal(kept, w)


def test_compress_drops_interior_motionless_steps_and_keeps_bounded_deviation():
    rng = np.random.default_rng(0)
    steps = rng.normal(size=(40, 3, 2)) * 1e-3
    steps[rng.random(40) < 0.5] *= 1e-6  # half the steps move a few nanometres
    w = np.concatenate([np.zeros((1, 3, 2)), np.cumsum(steps, axis=0)])
    kept = compress_trajectory(w)
    assert 2 <= len(kept) < len(w)
    np.testing.assert_array_equal(kept[0], w[0])
    np.testing.assert_array_equal(kept[-1], w[-1])
    # every recorded position is within the tolerance of some kept one
    dev = np.abs(w[:, None] - kept[None]).max(axis=(2, 3)).min(axis=1)
    assert dev.max() <= MOTIONLESS_TOL


def test_compress_of_a_motionless_recording_is_one_zero_length_segment():
    w = np.zeros((5, 2, 2))
    np.testing.assert_array_equal(compress_trajectory(w), np.zeros((2, 2, 2)))


# ---- contact_goal: the goal the final fingers define --------------------------------------------


def _square_grasp():
    from helpers_certificates import GRASP, RADIUS

    from certifier.geometry import get_shape

    return get_shape("square"), GRASP.copy(), RADIUS


def test_contact_goal_is_the_goal_when_nothing_penetrates():
    shape, grasp, r = _square_grasp()
    np.testing.assert_array_equal(contact_goal(shape, grasp, r, (0.0, 0.0, 0.0)), np.zeros(3))


def test_contact_goal_moves_nanometres_to_clear_a_penetrating_finger():
    from certifier.verify import finger_clearances

    shape, grasp, r = _square_grasp()
    grasp[0, 0] -= 2e-9  # finger 0 (on the +x side) 2 nm inside the object
    grasp[1, 0] -= 3e-9  # finger 1 (on the -x side) 3 nm away from it
    assert finger_clearances(shape, grasp, r, np.zeros((1, 3)))[0].min() < -GOAL_PENETRATION_TOL
    q = contact_goal(shape, grasp, r, (0.0, 0.0, 0.0))
    assert q is not None and np.abs(q).max() < 1e-8
    assert finger_clearances(shape, grasp, r, q[None])[0].min() >= -GOAL_PENETRATION_TOL / 2


def test_contact_goal_refuses_fingers_that_squeeze_tighter_than_the_object():
    shape, grasp, r = _square_grasp()
    grasp[0, 0] -= 3e-9  # both x fingers 3 nm inside: no pose clears both
    grasp[1, 0] += 3e-9
    assert contact_goal(shape, grasp, r, (0.0, 0.0, 0.0)) is None


def test_certify_trajectory_verifies_the_moved_goal_with_reduced_tolerances():
    from helpers_certificates import square_certificate

    cert = square_certificate()
    w = np.asarray(cert.waypoints, dtype=float).copy()
    w[-1, 0, 0] -= 2e-9
    w[-1, 1, 0] -= 3e-9
    tol = (1e-3, 0.03)
    v = certify_trajectory(cert.shape, w, cert.finger_radius, tolerances=tol)
    assert v.certified, v.reason
    assert "goal moved by" in v.reason and v.goal is not None and np.abs(v.goal).max() < 1e-8
    # the verified tolerances were reduced by the shift, and the bound still meets the requested ones
    assert v.plan.final_error_bound[0] + np.hypot(*v.goal[:2]) <= tol[0]
    # the same final fingers squeezing tighter than the object: refuted, never certified
    w[-1, 1, 0] += 6e-9
    assert not certify_trajectory(cert.shape, w, cert.finger_radius, tolerances=tol).certified


def _property(verdict: str):
    from certifier.verify import PropertyResult, Verdict

    return PropertyResult(Verdict(verdict), f"{verdict.lower()} for the test")


def _plan_result(invariance: str):
    from certifier.verify import PlanResult

    return PlanResult(_property(invariance), _property("CERTIFIED"), _property("CERTIFIED"), None, None)


def test_certify_trajectory_escalates_an_inconclusive_verdict_to_a_finer_resolution(monkeypatch):
    from helpers_certificates import square_certificate

    import certifier.verify as verify

    cert = square_certificate()
    answers = {512: "UNKNOWN", 1024: "CERTIFIED"}
    seen: list[int] = []

    def fake_verify_plan(shape, plan, finger_radius, goal, config, nominal):
        seen.append(config.plan_theta_intervals)
        return _plan_result(answers.get(config.plan_theta_intervals, "UNKNOWN"))

    monkeypatch.setattr(verify, "verify_plan", fake_verify_plan)
    w = np.asarray(cert.waypoints, dtype=float)
    assert certify_trajectory(cert.shape, w, cert.finger_radius).certified
    assert seen == [512, 1024]
    seen.clear()
    assert not certify_trajectory(cert.shape, w, cert.finger_radius, escalations=0).certified
    assert seen == [512]
    # a REFUTED verdict is final: no finer run can turn it into a certificate
    answers[512] = "REFUTED"
    seen.clear()
    assert not certify_trajectory(cert.shape, w, cert.finger_radius).certified
    assert seen == [512]


def test_finer_config_doubles_the_plan_resolution_and_keeps_everything_else():
    from certifier.verify import VerifierConfig

    base = VerifierConfig(wedge_search_poses=8)
    finer = base.finer()
    assert finer.plan_theta_intervals == 2 * base.plan_theta_intervals
    assert finer.observability_theta_cells == 2 * base.observability_theta_cells
    assert finer.wedge_search_poses == 8 and finer.motion_step == base.motion_step
    assert _plan_result("UNKNOWN").is_inconclusive
    assert not _plan_result("REFUTED").is_inconclusive and not _plan_result("CERTIFIED").is_inconclusive

"""End-to-end pipeline: MIP -> independent verifier -> certificate; impossible requests; time limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from certifier.certificate import Certificate
from certifier.certify import CertifyOptions, certify, maximize_theta
from certifier.errors import FormatError
from certifier.geometry import get_shape
from certifier.geometry.transforms import point_in_object
from certifier.mip.grasp import GraspConfig, GripperLimits
from certifier.mip.solve import SolverOptions

OPTS = CertifyOptions(
    grasp=GraspConfig(n_fingers=4, n_steps=2), solver=SolverOptions(time_limit=60), max_refinements=2
)


@pytest.fixture(scope="module")
def square_result():
    return certify(get_shape("square"), OPTS)


def test_square_is_certified_by_the_verifier_and_round_trips(square_result, tmp_path):
    r = square_result
    assert r.certified, r.reason
    cert = r.certificate
    assert cert.is_certified and all(v["verdict"] == "CERTIFIED" for v in cert.verdicts.values())
    # the verifier's verdict is reproducible on the stored plan
    assert cert.reverify().is_certified
    path = tmp_path / "sq.json"
    cert.to_json(path)
    back = Certificate.from_json(path)
    assert back.digest() == cert.digest() and back.initial_set is not None
    assert r.iterations[-1].action == "certified"
    assert r.build_seconds > 0 and r.solve_seconds > 0 and r.verify_seconds > 0


def test_certified_initial_set_is_collision_free_and_within_the_schedule(square_result):
    cert = square_result.certificate
    lo, hi = cert.initial_set.theta_range
    assert -cert.theta_schedule[0] - 0.02 <= lo < 0 < hi <= cert.theta_schedule[0] + 0.02
    poses = cert.initial_set.sample(np.random.default_rng(0), 200)
    poses = np.vstack([poses, cert.initial_set.inscribed_box.sample(np.random.default_rng(1), 200)])
    for q in poses:
        assert cert.initial_set.contains(q)
        for p in cert.waypoints[0]:
            assert not point_in_object(cert.shape, q, p)  # finger centres never inside the object


def test_too_few_fingers_is_not_certifiable_with_a_reason():
    r = certify(get_shape("square"), CertifyOptions(grasp=GraspConfig(n_fingers=3, n_steps=2)))
    assert not r.certified and r.certificate is None
    assert r.reason.startswith("not certifiable") and "form-closure" in r.reason


def test_contradictory_gripper_limits_are_not_certifiable():
    g = GripperLimits(parallel_pairs=((0, 2),), max_opening=0.02)
    r = certify(get_shape("square"), CertifyOptions(grasp=GraspConfig(n_fingers=4, n_steps=2, gripper=g)))
    assert not r.certified and r.certificate is None and "infeasible" in r.reason


def test_time_limit_never_yields_a_certificate():
    r = certify(
        get_shape("square"),
        CertifyOptions(
            grasp=GraspConfig(n_fingers=4, n_steps=4),
            solver=SolverOptions(time_limit=0.05),
            max_refinements=0,
        ),
    )
    assert not r.certified
    if r.certificate is None:
        assert r.reason.startswith("uncertified") and "time limit" in r.reason
    else:  # a plan found within the limit is still judged by the verifier only
        assert r.certificate.is_certified == all(v == "CERTIFIED" for v in r.iterations[-1].verdicts.values())


def test_uncertified_result_cannot_be_loaded_as_certified(square_result):
    from dataclasses import replace

    from certifier.certificate import unverified_verdicts

    bad = replace(square_result.certificate, verdicts=unverified_verdicts("not verified"))
    with pytest.raises(FormatError, match="not certified"):
        Certificate.from_json(bad.to_json())


@pytest.mark.slow
def test_maximize_theta_reports_a_verified_largest_value():
    res = maximize_theta(
        get_shape("square"), OPTS, lo=math.radians(5), hi=math.radians(40), tol=math.radians(5)
    )
    assert res.best is not None and res.best.certified
    certified = [t for t, ok, _ in res.trials if ok]
    assert res.best_theta0 == max(certified)


@pytest.mark.slow
def test_wedge_search_passes_a_shipped_plan_and_withdraws_a_wedging_one():
    """The verifier's adversarial wedge search (on in certify and ``certgrasp verify``): silent on
    the shipped square; on the triangle plan withdrawn for wedging (its jam rate is about 45 %)
    invariance is UNKNOWN with the jam recorded: a linearised jam is no exact witness, so no REFUTED."""
    from dataclasses import replace
    from pathlib import Path

    from agents.plan_library import get_plan
    from certifier.certificate import Certificate
    from certifier.verify import VerifierConfig

    square = get_plan("square")
    res = square.reverify(replace(square.verifier_config() or VerifierConfig(), wedge_search_poses=8))
    assert res.is_certified and res.invariance.details["wedge_search"]["wedged"] == 0
    fixture = Path(__file__).parent / "test_env_data" / "triangle_wedge_certificate.json"
    triangle = Certificate.from_json(fixture)
    res = triangle.reverify(replace(triangle.verifier_config() or VerifierConfig(), wedge_search_poses=16))
    assert res.invariance.verdict.value == "UNKNOWN" and "possible wedge" in res.invariance.reason
    search = res.invariance.details["wedge_search"]
    assert search["wedged"] > 0 and len(search["jam"]["pose"]) == 3
    assert not res.is_certified and not res.is_inconclusive


def test_certify_runs_the_wedge_search_inside_the_verifier():
    """CertifyOptions.wedge_search_poses reaches the verifier configuration (so it is stored with the
    certificate and repeated on re-verification); 0 leaves the configuration untouched."""
    from certifier.certify import CertifyOptions, _searching_config
    from certifier.verify import VerifierConfig

    cfg = _searching_config(CertifyOptions(wedge_search_poses=12, wedge_search_drift=3e-5))
    assert (cfg.wedge_search_poses, cfg.wedge_search_drift) == (12, 3e-5)
    assert _searching_config(CertifyOptions(wedge_search_poses=0)) is None
    with pytest.raises(ValueError, match="wedge_search"):
        VerifierConfig(wedge_search_poses=-1)

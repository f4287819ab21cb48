"""Limits on one verification (certifier.verify.limits): sound (UNKNOWN, never CERTIFIED), deterministic,
and invisible when not reached; the search's per-candidate limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from certifier.geometry import get_shape
from certifier.planners import Candidate, GivenPlans, PlanRequest
from certifier.search import SearchOptions, search
from certifier.verify import Verdict, VerifierConfig, verify_plan
from certifier.verify.limits import VerificationLimit, metered

SQUARE = get_shape("square")  # sides at +-3 cm
#: Form-closure contacts on the square's sides (as in test_verify_plan).
GRASP = np.array([[0.03, 0.01], [-0.03, -0.01], [0.01, 0.03], [-0.01, -0.03]])
SHORT = np.stack([GRASP * k for k in (1.05, 1.0)])  # certified, cheap
LONG = np.stack([GRASP * k for k in (1.15, 1.08, 1.03, 1.0)])  # certified, a larger set, more work


@pytest.fixture(scope="module")
def unlimited():
    return verify_plan(SQUARE, SHORT)


def test_unreached_limit_changes_nothing(unlimited) -> None:
    assert unlimited.is_certified and unlimited.work > 0 and not unlimited.limit_reached
    res = verify_plan(SQUARE, SHORT, limit=VerificationLimit(seconds=600.0, work=unlimited.work + 1.0))
    assert res.is_certified and not res.limit_reached
    assert res.verdicts() == unlimited.verdicts()
    assert res.initial_set.to_dict() == unlimited.initial_set.to_dict()
    assert res.final_error_bound == unlimited.final_error_bound
    assert res.work == unlimited.work  # the count is deterministic


def test_reached_work_limit_is_unknown_with_the_limit_and_stage(unlimited) -> None:
    half = VerificationLimit(work=unlimited.work / 2)
    res = verify_plan(SQUARE, SHORT, limit=half)
    assert not res.is_certified and res.limit_reached and not res.is_inconclusive
    assert res.invariance.verdict is Verdict.UNKNOWN
    expected = f"verification work limit of {unlimited.work / 2:.6g} units reached in "
    assert res.invariance.reason.startswith(expected)
    assert res.invariance.details["limit"]["kind"] == "work"
    assert res.convergence.verdict is Verdict.UNKNOWN
    assert res.observability.verdict is Verdict.CERTIFIED  # decided before the limit was reached
    again = verify_plan(SQUARE, SHORT, limit=half)
    assert again.invariance.reason == res.invariance.reason  # same stage, same counts: deterministic


def test_limit_reached_in_the_first_stage_leaves_every_property_unknown() -> None:
    res = verify_plan(SQUARE, SHORT, limit=VerificationLimit(work=1e-3))
    assert all(p.verdict is Verdict.UNKNOWN for p in (res.invariance, res.convergence, res.observability))
    assert "reached in the observability search" in res.observability.reason
    assert not res.is_certified


def test_time_limit_names_its_seconds() -> None:
    res = verify_plan(SQUARE, SHORT, limit=VerificationLimit(seconds=1e-9))
    assert not res.is_certified and res.limit_reached
    assert res.invariance.reason.startswith("verification time limit of 1e-09 s reached in ")
    assert res.invariance.details["limit"]["kind"] == "time"


def test_an_enclosing_limit_holds_inside_verify_plan() -> None:
    with metered(VerificationLimit(work=1.0)):
        res = verify_plan(SQUARE, SHORT)
    assert res.limit_reached and not res.is_certified
    assert "work limit of 1 units" in res.observability.reason


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, "5"])
def test_bad_limits_are_clear_errors(bad) -> None:
    with pytest.raises(ValueError, match="VerificationLimit"):
        VerificationLimit(seconds=bad)
    with pytest.raises(ValueError, match="VerificationLimit"):
        VerificationLimit(work=bad)


def test_search_candidate_limit_clips_to_the_remaining_time() -> None:
    opts = SearchOptions(candidate_seconds=120.0, candidate_work=5e4)
    assert opts.candidate_limit(math.inf) == VerificationLimit(seconds=120.0, work=5e4)
    assert opts.candidate_limit(3.5).seconds == 3.5
    assert opts.candidate_limit(-1.0).seconds > 0  # a spent phase still gives a valid (tiny) limit
    with pytest.raises(ValueError, match="candidate_work"):
        SearchOptions(candidate_work=0.0)


def test_search_records_a_limited_candidate_and_keeps_the_earlier_best(unlimited) -> None:
    # SHORT fits the work limit, LONG (certified without a limit, with a larger set) does not
    options = SearchOptions(grow=False, climb=False, verifier=VerifierConfig(),
                            candidate_work=unlimited.work + 50.0)
    plans = GivenPlans([Candidate(SHORT, "short"), Candidate(LONG, "long")])
    res = search(SQUARE, PlanRequest(finger_radius=0.0), [plans], options)
    short, long = res.trials
    assert short.limit == "" and short.reason == "certified" and short.work == unlimited.work
    assert long.limit == "work" and "verification work limit" in long.reason
    assert long.verdicts["invariance"] == "UNKNOWN" and long.work <= options.candidate_work + 10.0
    assert res.certified and res.certificate.notes["planner"] == "short()"
    assert res.certificate.solver_stats["trials"][1]["limit"] == "work"


def test_cli_verify_stops_at_its_limit_and_does_not_reverify(capsys) -> None:
    from agents.plan_library import shipped_path
    from scripts.cli import main

    square = str(shipped_path("square"))
    assert main(["verify", square, "--wedge-poses", "0", "--work-limit", "1"]) == 2
    out = capsys.readouterr().out
    assert "NOT RE-VERIFIED" in out and "verification work limit of 1 units" in out
    assert "CERTIFIED (re" not in out
    assert main(["verify", square, "--time-limit", "0"]) == 2
    assert "--time-limit must be greater than 0" in capsys.readouterr().err

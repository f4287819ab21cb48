"""The refinement bookkeeping of certifier.certify.certify, driven by a scripted MIP and verifier:
a rejected step is widened, an infeasible widening is undone in favour of a no-good cut, the reasons
and iteration records say so, and only a verifier-certified round ends the run as certified."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest

from certifier.geometry import get_shape
from certifier.mip.grasp import GraspConfig, GraspPlan, GraspSolveOutcome
from certifier.mip.solve import SolveResult

CERTIFY = __import__("certifier.certify", fromlist=["certify"])  # the module, not the exported function


@dataclass(frozen=True)
class _Cert:
    """A stand-in certificate: just the fields certify reads and replaces."""

    verdicts: dict
    notes: dict = field(default_factory=dict)
    solver_stats: dict = field(default_factory=dict)

    @property
    def is_certified(self) -> bool:
        return all(v["verdict"] == "CERTIFIED" for v in self.verdicts.values())

    def failed_properties(self) -> dict[str, str]:
        return {p: v["verdict"] for p, v in self.verdicts.items() if v["verdict"] != "CERTIFIED"}


def _prop(verdict: str, **details):
    return SimpleNamespace(verdict=SimpleNamespace(value=verdict), details=details)


def _result(status: str) -> SolveResult:
    return SolveResult(status, None, None, None, 0.5, 1.0, 0, 0, 0, False)


def _outcome(status: str, tag: int) -> GraspSolveOutcome:
    if status != "feasible":
        return GraspSolveOutcome(_result(status), None, None, "the trajectory MIP is infeasible")
    plan = GraspPlan(np.zeros((3, 4, 2)), (0.3, 0.2), (None,) * 4, combinatorics={0: (("z", (tag,)),)})
    return GraspSolveOutcome(_result(status), plan, SimpleNamespace(n_regions=4, candidates=[1]))


@pytest.fixture
def scripted(monkeypatch):
    """Install a MIP answering ``statuses`` in turn and a verifier answering ``verdicts`` in turn."""

    def install(statuses, verdicts):
        configs, plans = [], iter(verdicts)

        def solve_grasp(shape, cfg, options, goal_cache):
            configs.append(cfg)
            return _outcome(statuses[len(configs) - 1], len(configs))

        def verify(shape, plan, radius, config):
            inv = next(plans)
            res = SimpleNamespace(invariance=inv, convergence=_prop("CERTIFIED"),
                                  observability=_prop("CERTIFIED"), is_inconclusive=False)
            return res, ""

        def certificate(shape, cfg, plan, stats, plan_result, reason):
            return _Cert({"invariance": {"verdict": plan_result.invariance.verdict.value},
                          "convergence": {"verdict": "CERTIFIED"}}, solver_stats=stats)

        monkeypatch.setattr(CERTIFY, "solve_grasp", solve_grasp)
        monkeypatch.setattr(CERTIFY, "_verify", verify)
        monkeypatch.setattr(CERTIFY, "_certificate", certificate)
        return configs

    return install


def test_widened_step_infeasible_is_undone_then_the_plan_is_cut(scripted):
    configs = scripted(["feasible", "infeasible", "feasible"],
                       [_prop("REFUTED", step=1), _prop("CERTIFIED")])
    options = CERTIFY.CertifyOptions(grasp=GraspConfig(n_steps=2, theta0=0.3), max_refinements=3,
                                     wedge_search_poses=0)
    r = CERTIFY.certify(get_shape("square"), options)
    extra = max(configs[0].thetas[1], math.radians(2.0))  # the step's half-width, at least 2 deg
    assert r.iterations[0].action == f"loop of step 1 widened by {math.degrees(extra):.2f} deg"
    assert r.iterations[1].action == CERTIFY.UNDO_ACTION
    assert configs[1].loop_widen[1] > 0 and configs[1].nogoods == ()
    # the undo goes back to the configuration before the widening and cuts that round's plan
    assert configs[2].loop_widen is None and configs[2].nogoods == ((("z", (1,)),),)
    assert r.certified and r.reason == "certified by the independent verifier"
    assert [i["action"] for i in r.certificate.solver_stats["iterations"]][-1] == "certified"


def test_budget_exhausted_by_rejections_is_reported_and_not_certified(scripted):
    configs = scripted(["feasible"] * 2, [_prop("UNKNOWN"), _prop("UNKNOWN")])
    options = CERTIFY.CertifyOptions(grasp=GraspConfig(n_steps=2), max_refinements=1, margin_growth=2.0,
                                     wedge_search_poses=0)
    r = CERTIFY.certify(get_shape("square"), options)
    assert not r.certified
    assert [i.action for i in r.iterations] == [
        "no-good cut on the whole plan, loop margin 0.0003 -> 0.0006",
        "no-good cut on the whole plan, loop margin 0.0006 -> 0.0012",
    ]
    assert configs[1].nogoods == ((("z", (1,)),),) and configs[1].loop_margin == pytest.approx(6e-4)
    assert r.reason == ("not certified: invariance UNKNOWN (after 2 iterations, refinement budget exhausted)")


def test_cuts_that_empty_the_mip_end_the_run_with_that_reason(scripted):
    scripted(["feasible", "infeasible"], [_prop("UNKNOWN")])
    options = CERTIFY.CertifyOptions(grasp=GraspConfig(n_steps=2), max_refinements=3, wedge_search_poses=0)
    r = CERTIFY.certify(get_shape("square"), options)
    assert [i.action for i in r.iterations] == ["no-good cut on the whole plan", "stop"]
    assert r.reason.startswith("not certified: refinement cuts exhausted the MIP's feasible set")
    assert not r.certified and r.certificate is not None  # the last (rejected) plan is kept, flagged

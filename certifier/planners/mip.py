"""The trajectory MIP as a planner: each spec's solved plan is a candidate, re-solved with a
no-good cut on its combinatorics when the verifier rejects it."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

from certifier.geometry import Shape
from certifier.mip.grasp import GraspConfig, solve_grasp
from certifier.mip.solve import SolverOptions
from certifier.planners.base import Candidate, PlanRequest, Proposals


@dataclass(frozen=True)
class MipSpec:
    """One trajectory-MIP setting tried by :class:`MipPlanner`."""

    n_steps: int
    theta0: float
    limit_rule: str


#: The settings that certify the library shapes (docs/bench_certify.md): the 3-step antipodal spec
#: of the concave shapes, then the 5-step isolating default.
DEFAULT_MIP_SPECS = (
    MipSpec(3, math.pi / 8, "antipodal"),
    MipSpec(5, math.pi / 8, "isolating"),
    MipSpec(3, math.radians(10.0), "antipodal"),
)


class MipPlanner:
    """Plans from :func:`certifier.mip.grasp.solve_grasp` (single-threaded HiGHS)."""

    name = "mip"

    def __init__(self, specs: tuple[MipSpec, ...] = DEFAULT_MIP_SPECS, refinements: int = 1) -> None:
        """Each spec is solved once plus ``refinements`` re-solves after a rejection."""
        self.specs, self.refinements = specs, refinements
        self.goal_cache: dict = {}
        #: ``time.perf_counter()`` after which no solve starts, and which clips each solve's limit
        #: (set by the search to the end of the planners' share of its budget; None: no limit).
        self.deadline: float | None = None

    def propose(self, shape: Shape, request: PlanRequest) -> Proposals:
        """Solved plans, spec by spec; a rejected plan's combinatorics are cut from the next solve."""
        for spec in self.specs:
            cfg = GraspConfig(
                n_fingers=request.n_fingers,
                n_steps=spec.n_steps,
                theta0=spec.theta0,
                finger_radius=request.finger_radius,
                limit_rule=spec.limit_rule,
            )
            for k in range(self.refinements + 1):
                limit = request.mip_time_limit
                if self.deadline is not None:
                    limit = min(limit, self.deadline - time.perf_counter())
                    if limit < 1.0:  # the search's budget is spent: a failed solve yields nothing
                        return
                options = SolverOptions(time_limit=limit, threads=1)
                out = solve_grasp(shape, cfg, options, self.goal_cache, self.deadline)
                if out.plan is None:
                    break
                params = {
                    "steps": spec.n_steps,
                    "theta0_deg": math.degrees(spec.theta0),
                    "rule": spec.limit_rule,
                    "solve": k,
                }
                result = yield Candidate(
                    out.plan.waypoints,
                    self.name,
                    params,
                    out.plan.goal_contacts,
                    tuple(out.plan.theta_schedule),
                    spec.limit_rule,
                )
                if result is not None and result.is_certified:
                    break
                comb = out.plan.combinatorics
                cut = tuple(x for t in sorted(comb) for x in comb[t])
                cfg = replace(cfg, nogoods=cfg.nogoods + (cut,))

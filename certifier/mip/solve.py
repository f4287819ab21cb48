"""Solving a Pyomo model with HiGHS through the ``pyomo.contrib.solver`` API, never raising.

Every MIP of the certifier goes through :func:`solve`: one place for the solver options
(single thread, fixed seed, time limit, relative gap), one result type with the status, the
objective, the bound, the gap, the timings and the model size. A Pyomo or HiGHS exception becomes
``status == "error"`` with the message in :attr:`SolveResult.message`; a time limit without an
incumbent is ``"time_limit_no_solution"``; a time limit with an incumbent is ``"feasible"`` with
``timed_out == True``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import pyomo.environ as pyo

STATUSES = ("optimal", "feasible", "infeasible", "time_limit_no_solution", "error")


@dataclass(frozen=True)
class SolverOptions:
    """HiGHS settings. ``threads=1`` because the project's machine has two cores shared by all jobs."""

    time_limit: float = 60.0
    rel_gap: float = 1e-4
    threads: int = 1
    seed: int = 0
    tee: bool = False
    #: Extra HiGHS options as (name, value) pairs, e.g. (("mip_heuristic_effort", 0.3),).
    highs_options: tuple[tuple[str, object], ...] = ()

    def __post_init__(self) -> None:
        if not (self.time_limit > 0 and math.isfinite(self.time_limit)):
            raise ValueError(f"time_limit must be a positive finite number of seconds, got {self.time_limit}")
        if not (0 <= self.rel_gap < 1):
            raise ValueError(f"rel_gap must be in [0, 1), got {self.rel_gap}")
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")


@dataclass(frozen=True)
class SolveResult:
    """Outcome of one solve. ``status`` is one of :data:`STATUSES`."""

    status: str
    objective: float | None
    bound: float | None
    gap: float | None
    build_seconds: float
    solve_seconds: float
    n_binary: int
    n_continuous: int
    n_rows: int
    timed_out: bool
    message: str = ""

    @property
    def has_solution(self) -> bool:
        """Whether variable values of a feasible point were loaded into the model."""
        return self.status in ("optimal", "feasible")

    def to_dict(self) -> dict:
        """JSON-ready statistics."""
        return {
            "status": self.status,
            "objective": self.objective,
            "bound": self.bound,
            "gap": self.gap,
            "build_seconds": self.build_seconds,
            "solve_seconds": self.solve_seconds,
            "n_binary": self.n_binary,
            "n_continuous": self.n_continuous,
            "n_rows": self.n_rows,
            "timed_out": self.timed_out,
            "message": self.message,
        }


def model_size(model: pyo.ConcreteModel) -> tuple[int, int, int]:
    """(binary/integer variables, continuous variables, scalar constraint rows) of active components."""
    n_bin = n_cont = 0
    for v in model.component_data_objects(pyo.Var, active=True, descend_into=True):
        if v.fixed:
            continue
        if v.is_integer() or v.is_binary():
            n_bin += 1
        else:
            n_cont += 1
    n_rows = sum(1 for _ in model.component_data_objects(pyo.Constraint, active=True, descend_into=True))
    return n_bin, n_cont, n_rows


def _gap(objective: float | None, bound: float | None) -> float | None:
    if objective is None or bound is None or not (math.isfinite(objective) and math.isfinite(bound)):
        return None
    return abs(objective - bound) / max(abs(objective), 1e-9)


def solve(
    model: pyo.ConcreteModel, options: SolverOptions = SolverOptions(), build_seconds: float = 0.0
) -> SolveResult:
    """Solve ``model`` with HiGHS; load the incumbent if there is one. Never raises a solver exception.

    ``build_seconds`` is the caller's model-building time, recorded in the result.
    """
    from pyomo.contrib.solver.common.factory import SolverFactory
    from pyomo.contrib.solver.common.results import SolutionStatus, TerminationCondition

    n_bin, n_cont, n_rows = model_size(model)
    size = {"n_binary": n_bin, "n_continuous": n_cont, "n_rows": n_rows, "build_seconds": build_seconds}
    t0 = time.perf_counter()
    try:
        opt = SolverFactory("highs")
        res = opt.solve(
            model,
            tee=options.tee,
            time_limit=options.time_limit,
            rel_gap=options.rel_gap,
            threads=options.threads,
            solver_options={"random_seed": int(options.seed), **dict(options.highs_options)},
            raise_exception_on_nonoptimal_result=False,
            load_solutions=False,
        )
        seconds = time.perf_counter() - t0
        tc = res.termination_condition
        has = res.solution_status in (SolutionStatus.optimal, SolutionStatus.feasible)
        timed_out = tc in (TerminationCondition.maxTimeLimit, TerminationCondition.iterationLimit)
        obj = res.incumbent_objective if has else None
        bound = res.objective_bound
        bound = float(bound) if bound is not None and math.isfinite(bound) else None
        if has:
            res.solution_loader.load_vars()
            status = "optimal" if tc == TerminationCondition.convergenceCriteriaSatisfied else "feasible"
        elif tc in (
            TerminationCondition.provenInfeasible,
            TerminationCondition.locallyInfeasible,
            TerminationCondition.infeasibleOrUnbounded,
        ):
            status = "infeasible"
        elif timed_out:
            status = "time_limit_no_solution"
        else:
            return SolveResult(
                "error",
                None,
                bound,
                None,
                solve_seconds=seconds,
                timed_out=False,
                message=f"HiGHS terminated with {tc}",
                **size,
            )
        return SolveResult(
            status,
            None if obj is None else float(obj),
            bound,
            _gap(obj, bound),
            solve_seconds=seconds,
            timed_out=timed_out,
            **size,
        )
    except Exception as exc:  # noqa: BLE001 - the contract: no solver exception escapes
        return SolveResult(
            "error",
            None,
            None,
            None,
            solve_seconds=time.perf_counter() - t0,
            timed_out=False,
            message=f"{type(exc).__name__}: {exc}",
            **size,
        )

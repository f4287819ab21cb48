"""The one LP/MILP helper of the project: HiGHS through highspy, silent and single-threaded.

The Pyomo models (certifier.mip) go through :mod:`certifier.mip.solve`; every small LP written
directly as arrays (form closure, positive span, the free-space set cover, the trajectory oracle's
goal-contact LP in :mod:`certifier.trajectory`, research provers) uses
:func:`solve_lp` or, for a model built another way, :func:`highs`.
"""

from __future__ import annotations

import highspy
import numpy as np


def highs() -> highspy.Highs:
    """A silent single-threaded HiGHS instance (highspy prints nothing before ``run``)."""
    h = highspy.Highs()
    h.silent()
    h.setOptionValue("threads", 1)
    return h


def solve_lp(c: np.ndarray, A: np.ndarray, row_lo: np.ndarray, row_hi: np.ndarray,
             lb: np.ndarray, ub: np.ndarray, integer: np.ndarray | None = None,
             time_limit: float | None = None) -> tuple[np.ndarray, float] | None:
    """``min c.x`` s.t. ``row_lo <= A x <= row_hi``, ``lb <= x <= ub`` with HiGHS (threads=1).

    Infinite bounds are allowed; ``integer`` (bool mask) makes it a MILP. Returns ``(x, objective)``
    at an optimum (or, for a MILP stopped by ``time_limit``, the incumbent), None when infeasible,
    unbounded or without a feasible point.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[1]
    h = highs()
    h.addVars(n, np.asarray(lb, dtype=float), np.asarray(ub, dtype=float))
    idx = np.arange(n, dtype=np.int32)
    h.changeColsCost(n, idx, np.asarray(c, dtype=float))
    if integer is not None:
        kinds = np.where(np.asarray(integer, dtype=bool), highspy.HighsVarType.kInteger,
                         highspy.HighsVarType.kContinuous)
        h.changeColsIntegrality(n, idx, kinds)
    if time_limit is not None:
        h.setOptionValue("time_limit", float(time_limit))
    A = np.where(np.abs(A) < 1e-14, 0.0, A)
    nz_r, nz_c = np.nonzero(A)
    starts = np.searchsorted(nz_r, np.arange(A.shape[0])).astype(np.int32)
    h.addRows(A.shape[0], np.asarray(row_lo, dtype=float), np.asarray(row_hi, dtype=float), len(nz_r),
              starts, nz_c.astype(np.int32), A[nz_r, nz_c])
    h.run()
    status = h.getModelStatus()
    if status == highspy.HighsModelStatus.kOptimal or (
            integer is not None and status == highspy.HighsModelStatus.kTimeLimit
            and h.getInfo().primal_solution_status == 2):  # 2 = feasible incumbent
        return np.array(h.getSolution().col_value), float(h.getInfo().objective_function_value)
    return None

"""Mixed-integer models of the certifier (Pyomo + HiGHS) and their shared building blocks.

* :mod:`certifier.mip.solve` — :class:`SolverOptions`, :func:`solve`, :class:`SolveResult`.
* :mod:`certifier.mip.rows` — geometric row generators and big-M from bounds.
"""

from certifier.mip.solve import SolveResult, SolverOptions, solve

__all__ = ["SolveResult", "SolverOptions", "solve"]

"""certifier.lp: the one HiGHS helper solves small LPs and MILPs and prints nothing."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from certifier.lp import solve_lp


def test_lp_and_milp():
    # min -x - y  s.t.  x + 2y <= 4, 3x + y <= 6, 0 <= x, y
    A = np.array([[1.0, 2.0], [3.0, 1.0]])
    x, obj = solve_lp(np.array([-1.0, -1.0]), A, np.full(2, -np.inf), np.array([4.0, 6.0]),
                      np.zeros(2), np.full(2, np.inf))
    np.testing.assert_allclose(x, [1.6, 1.2], atol=1e-9)
    assert abs(obj + 2.8) < 1e-9
    xi, obj_i = solve_lp(np.array([-1.0, -1.0]), A, np.full(2, -np.inf), np.array([4.0, 6.0]),
                         np.zeros(2), np.full(2, np.inf), integer=np.array([True, True]))
    assert abs(obj_i + 2.0) < 1e-9 and np.allclose(xi, np.round(xi))
    infeasible = (np.zeros(1), np.ones((1, 1)), np.array([2.0]), np.array([3.0]), np.zeros(1), np.ones(1))
    assert solve_lp(*infeasible) is None


def test_first_solve_prints_nothing_at_the_file_descriptor_level():
    code = ("import numpy as np; from certifier.lp import solve_lp; "
            "solve_lp(np.ones(1), np.ones((1, 1)), np.zeros(1), np.ones(1), np.zeros(1), np.ones(1))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout == ""

"""Tests of the caging MIP (certifier.mip.cage): synthesis, verification mode, infeasible requests, CLI.

Every cage the MIP finds is handed to the independent verifier, which must never refute it; the
MIP's own semantics (fingers outside the object, loop polygons overlapping on the whole active range)
are re-checked with shapely.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers_geometry import shapely_signed_distance
from shapely.geometry import Polygon

from certifier.errors import InfeasibleError
from certifier.geometry import get_shape, random_polygon, shape_names
from certifier.geometry.transforms import c_obstacle_parts
from certifier.mip.cage import CageOptions, CageSolution, check_cage_mip, synthesize_cage
from certifier.mip.solve import SolverOptions
from certifier.verify import Verdict, verify_cage

FAST = SolverOptions(time_limit=30.0)
SQUARE_CAGE = np.array([[0.035, 0.0], [0.0, 0.035], [-0.035, 0.0], [0.0, -0.035]])


def _opts(**kw) -> CageOptions:
    return CageOptions(solver=kw.pop("solver", FAST), **kw)


def _check_semantics(shape, sol: CageSolution) -> None:
    """Independent re-check of what the MIP claims, with shapely on sampled orientations."""
    assert sol.found and sol.slots is not None and sol.limits is not None
    r = sol.options.finger_radius
    for p in sol.slots:  # non-penetration at the nominal pose
        assert shapely_signed_distance(shape, (0, 0, 0), p) >= r - 1e-6
    lo, hi = sol.limits
    for th in np.linspace(lo, hi, 13):
        for a, b, i, j in sol.loop:  # the selected C-obstacle polygons overlap (depth margin > 0)
            pa = Polygon(c_obstacle_parts(shape, sol.slots[a], th)[i])
            pb = Polygon(c_obstacle_parts(shape, sol.slots[b], th)[j])
            assert pa.intersection(pb).area > 1e-8, (a, b, i, j, th)


def _verified(shape, sol: CageSolution) -> Verdict:
    res = verify_cage(shape, sol.slots, finger_radius=sol.options.finger_radius)
    assert res.verdict != Verdict.REFUTED, res.reason
    return res.verdict


@pytest.mark.parametrize(
    "name, n, mode", [("square", 4, "limits"), ("triangle", 3, "limits"), ("square", 4, "fence")]
)
def test_synthesised_cage_is_certified_by_the_verifier(name, n, mode):
    shape = get_shape(name)
    sol = synthesize_cage(shape, n, _opts(mode=mode, n_slices=9 if mode == "fence" else 7))
    assert sol.status == "found", sol.reason
    assert sol.fingers.shape == (n, 2)
    _check_semantics(shape, sol)
    assert _verified(shape, sol) == Verdict.CERTIFIED
    if mode == "limits":  # the verifier's caged orientations lie inside the MIP's capped range
        res = verify_cage(shape, sol.slots)
        assert sol.limits[0] - 1e-9 <= res.theta_extent[0] and res.theta_extent[1] <= sol.limits[1] + 1e-9
    else:
        assert sol.limits == (-math.pi, math.pi)


def test_verification_mode_accepts_a_known_cage_and_rejects_open_or_penetrating_placements():
    shape = get_shape("square")
    assert verify_cage(shape, SQUARE_CAGE).verdict == Verdict.CERTIFIED
    ok = check_cage_mip(shape, SQUARE_CAGE, _opts(n_slices=7))
    assert ok.status == "found", ok.reason
    np.testing.assert_allclose(ok.fingers, SQUARE_CAGE)
    # shuffled input order: the cyclic order is recovered
    assert check_cage_mip(shape, SQUARE_CAGE[[0, 2, 1, 3]], _opts(n_slices=7)).found
    open_hand = SQUARE_CAGE * np.array([[1.0], [1.0], [1.0], [2.5]])
    assert verify_cage(shape, open_hand).verdict == Verdict.REFUTED
    rej = check_cage_mip(shape, open_hand, _opts(n_slices=7))
    assert rej.status == "infeasible" and "not cageable" in rej.reason
    inside = SQUARE_CAGE.copy()
    inside[0] = (0.01, 0.0)
    pen = check_cage_mip(shape, inside, _opts(n_slices=7))
    assert pen.status == "infeasible" and "penetrate" in pen.reason


def test_one_finger_is_not_cageable():
    sol = synthesize_cage(get_shape("square"), 1, _opts())
    assert sol.status == "infeasible" and sol.fingers is None
    assert "not cageable" in sol.reason and "simply connected" in sol.reason
    with pytest.raises(InfeasibleError, match="not cageable"):
        sol.require_found()


def test_workspace_too_small_is_not_cageable():
    sol = synthesize_cage(get_shape("square"), 4, _opts(workspace_half_width=0.02))
    assert sol.status == "infeasible" and "workspace" in sol.reason


def test_contradictory_jaw_limits_are_not_cageable():
    sol = synthesize_cage(
        get_shape("rectangle"), 4, _opts(n_slices=3, jaw_pairs=((0, 1),), jaw_opening=(0.1, 0.05))
    )
    assert sol.status == "infeasible" and "contradictory jaw limits" in sol.reason


def test_time_limit_gives_a_timed_out_result_not_an_exception():
    sol = synthesize_cage(random_polygon(0), 3, _opts(solver=SolverOptions(time_limit=0.5)))
    assert sol.status == "timed_out" and sol.timed_out and sol.fingers is None
    assert "time limit" in sol.reason
    with pytest.raises(InfeasibleError):
        sol.require_found()


def test_min_spread_objective_is_no_wider_than_the_feasibility_cage():
    shape = get_shape("square")
    feas = synthesize_cage(shape, 4, _opts(n_slices=5))
    best = synthesize_cage(shape, 4, _opts(n_slices=5, objective="min_spread_linf"))
    assert feas.found and best.found
    assert np.abs(best.fingers).max() <= np.abs(feas.fingers).max() + 1e-7
    assert best.solve.objective == pytest.approx(np.abs(best.fingers).max(), abs=1e-6)
    assert _verified(shape, best) == Verdict.CERTIFIED


def test_wall_and_jaw_options_give_certified_cages():
    shape = get_shape("square")
    wall = ((-0.03, -0.035), (0.0, -0.035), (0.03, -0.035))
    sol = synthesize_cage(shape, 3, _opts(mode="fence", n_slices=9, fixed_fingers=wall, arbitrary_loop=True))
    assert sol.found, sol.reason
    np.testing.assert_allclose(sol.slots[3:], np.array(wall))  # the wall stays where it is
    assert _verified(shape, sol) == Verdict.CERTIFIED
    tri = get_shape("triangle")
    jaw = synthesize_cage(tri, 3, _opts(jaw_pairs=((1, 0),), jaw_opening=(0.02, 0.1)))
    assert jaw.found, jaw.reason
    f = jaw.fingers
    assert abs(f[0, 1] - f[1, 1]) < 1e-7 and 0.02 - 1e-7 <= f[0, 0] - f[1, 0] <= 0.1 + 1e-7
    assert _verified(tri, jaw) == Verdict.CERTIFIED


def test_bad_options_raise_value_errors():
    with pytest.raises(ValueError, match="odd"):
        CageOptions(n_slices=4)
    with pytest.raises(ValueError, match="mode"):
        CageOptions(mode="cage")
    with pytest.raises(ValueError, match="objective"):
        CageOptions(objective="min_spread_l2")
    with pytest.raises(ValueError, match="n_fingers"):
        synthesize_cage(get_shape("square"), -1)
    with pytest.raises(ValueError, match="fingers"):
        check_cage_mip(get_shape("square"), [1.0, 2.0])


def test_cli_writes_cage_file_and_plot_and_reports_infeasible(tmp_path, capsys):
    from certifier.verify.cage_file import read_cage_file
    from scripts.cli import main

    out, png = tmp_path / "cage.json", tmp_path / "cage.png"
    rc = main(
        ["cage", "square", "--fingers", "4", "--out", str(out), "--plot", str(png), "--time-limit", "30"]
    )
    text = capsys.readouterr().out
    assert rc == 0 and "MIP: found" in text and "verifier: CERTIFIED" in text
    cage = read_cage_file(out)
    assert cage.fingers.shape == (4, 2) and json.loads(out.read_text())["mip"]["verifier"] == "CERTIFIED"
    assert png.stat().st_size > 10_000
    rc = main(["cage", "square", "--fingers", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and "not cageable" in err


@pytest.mark.slow
@pytest.mark.parametrize("name", shape_names())
def test_library_cages_are_never_refuted(name):
    shape = get_shape(name)
    for n in (3, 4):
        sol = synthesize_cage(shape, n, _opts(solver=SolverOptions(time_limit=20.0)))
        if sol.found:
            _check_semantics(shape, sol)
            _verified(shape, sol)
            again = check_cage_mip(shape, sol.fingers, _opts(solver=SolverOptions(time_limit=20.0)))
            assert again.found, again.reason


@pytest.mark.slow
def test_disk_fingers_keep_clearance_and_cage():
    shape = get_shape("triangle")
    sol = synthesize_cage(shape, 3, _opts(finger_radius=0.003, solver=SolverOptions(time_limit=60.0)))
    assert sol.found, sol.reason
    _check_semantics(shape, sol)
    assert _verified(shape, sol) == Verdict.CERTIFIED

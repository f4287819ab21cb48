"""The turning bound of a box request (certifier.planners.startcage, scripts.bench.turning)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from certifier.geometry import get_shape
from certifier.planners.startcage import nearest_clear_distance, turning_scale
from certifier.verify.exact import finger_clearances
from certifier.verify.plan import start_set
from scripts.bench.turning import main

R = 0.005
BOX = (5e-3, 5e-3, math.radians(20))
COARSE = math.radians(2.0)


def test_the_nearest_clear_distance_of_a_fixed_square_is_its_inradius_plus_the_finger() -> None:
    sq = get_shape("square")  # half-width 30 mm
    assert nearest_clear_distance(sq, (0.0, 0.0, 0.0), R) == pytest.approx(0.035, abs=1e-6)
    # a translation box moves the nearest clear point out by its half-width along an axis
    assert nearest_clear_distance(sq, (2e-3, 2e-3, 0.0), R) == pytest.approx(0.037, abs=1e-6)
    # every orientation: the circumscribed disk, sampled (a lower bound on circumradius + r)
    whole = nearest_clear_distance(sq, (0.0, 0.0, math.pi), R, COARSE)
    assert whole <= sq.circumradius + R + 1e-9
    assert whole == pytest.approx(sq.circumradius + R, abs=0.1e-3)


def test_no_finger_centre_nearer_than_the_bound_keeps_the_box_clear() -> None:
    """Points on the circle of the bound's radius minus 0.3 mm each touch some pose of the box."""
    cross = get_shape("cross")
    near = nearest_clear_distance(cross, BOX, R, COARSE)
    a = np.linspace(0.0, 2 * math.pi, 72, endpoint=False)
    pts = (near - 0.3e-3) * np.stack([np.cos(a), np.sin(a)], axis=1)
    thetas = np.linspace(-BOX[2], BOX[2], 41)
    shifts = [(sx * BOX[0], sy * BOX[1]) for sx in (-1, 0, 1) for sy in (-1, 0, 1)]
    worst = np.full(len(pts), np.inf)
    for th in thetas:
        for x, y in shifts:
            worst = np.minimum(worst, finger_clearances(cross, pts, R, (x, y, th))[0])
    assert np.all(worst < 0)  # each of them is in collision with some pose of the box


def test_the_cross_must_turn_freely_for_the_box_and_the_square_need_not() -> None:
    cross, sq = get_shape("cross"), get_shape("square")
    assert nearest_clear_distance(cross, BOX, R, COARSE) > cross.circumradius + R
    s = turning_scale(cross, BOX, R, tol=0.01, theta_step=COARSE)
    assert 0.9 < s < 1.0
    assert turning_scale(sq, BOX, R, tol=0.01, theta_step=COARSE) == 1.0
    with pytest.raises(ValueError):
        turning_scale(cross, BOX, R, tol=0.0)
    with pytest.raises(ValueError):
        nearest_clear_distance(cross, BOX, R, theta_step=0.0)


def test_a_ring_clear_of_the_box_cages_every_orientation_of_the_cross() -> None:
    """The consequence the verifier sees: 4 fingers on the diagonals just beyond the bound leave
    the cross free to turn at the nominal position, so its caged component holds every orientation."""
    cross = get_shape("cross")
    near = nearest_clear_distance(cross, BOX, R, COARSE)
    a = math.pi / 4 + np.arange(4) * math.pi / 2
    fingers = (near + 0.1e-3) * np.stack([np.cos(a), np.sin(a)], axis=1)
    verdict, pose_set = start_set(cross, fingers, R)
    assert verdict is None
    lo, hi = pose_set.theta_range
    assert hi - lo == pytest.approx(2 * math.pi)


def test_the_benchmark_writes_its_report(tmp_path) -> None:  # noqa: ANN001
    doc = tmp_path / "turning.md"
    assert main(["--shapes", "square", "--theta-step", "4", "--no-shipped", "--ring-shapes", "square",
                 "--ring-radii", "60", "--ring-phase", "0", "--ring-intervals", "128", "--out", str(tmp_path),
                 "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert "| square | 35.00 |" not in text  # the box moves the nearest clear point out
    assert "| square |" in text and "## Ring starts" in text
    rows = json.loads((tmp_path / "bench_turning.json").read_text())["rows"]
    assert rows[0]["turning_scale"] == 1.0
    assert rows[0]["rings"][0]["radius_mm"] == 60 and rows[0]["rings"][0]["intervals"] == 128


@pytest.mark.parametrize("argv", [["--theta-step", "0"], ["--shapes", "no-such-shape"],
                                  ["--box", "5,5"], ["--ring-radii", "-1"], ["--ring-intervals", "0"]])
def test_bad_arguments_exit_before_any_work(argv: list[str], capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert "error" in capsys.readouterr().err

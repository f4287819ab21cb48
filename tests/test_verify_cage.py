"""The independent cage verifier: proofs, real escape witnesses, monotonicity, file format, CLI."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

from certifier.errors import FormatError
from certifier.geometry import get_shape
from certifier.geometry.transforms import placed_polygon
from certifier.verify import Verdict, VerifierConfig, is_caged_fast, verify_cage
from certifier.verify.cage_file import read_cage_file, write_cage_file

SQUARE = get_shape("square")  # 6 cm, half-size 3 cm, half-diagonal 4.24 cm


def square_cage(a: float = 0.033) -> np.ndarray:
    """Four point fingers on the axes at distance ``a`` from the square's centre."""
    return np.array([[a, 0.0], [0.0, a], [-a, 0.0], [0.0, -a]])


def assert_real_escape(shape, fingers, radius, pose, path, max_step=2e-4):
    """Independent exact re-check with shapely: starts at the pose, never penetrates, ends out of reach."""
    path = np.asarray(path)
    assert np.allclose(path[0], pose)
    centre = fingers.mean(axis=0)
    reach = np.max(np.linalg.norm(fingers - centre, axis=1)) + shape.circumradius + radius
    assert np.linalg.norm(path[-1, :2] - centre) > reach  # beyond reach: no finger can touch it any more
    lever = np.max(np.linalg.norm(fingers, axis=1)) + np.max(np.abs(path[:, :2])) + 0.1
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, math.ceil((np.linalg.norm(b[:2] - a[:2]) + abs(b[2] - a[2]) * lever) / max_step))
        for s in np.linspace(0, 1, n + 1):
            obj = placed_polygon(shape, a + s * (b - a))
            for f in fingers:
                assert not obj.contains(Point(f)), f"finger {f} inside the object at {a + s * (b - a)}"
                assert obj.exterior.distance(Point(f)) >= radius - 1e-9


def test_tight_four_finger_cage_of_square_is_certified():
    res = verify_cage(SQUARE, square_cage(), 0.0, (0.0, 0.0, 0.0))
    assert res.verdict is Verdict.CERTIFIED, res.reason
    lo, hi = res.theta_extent
    # the square can really turn to arccos(3/3.3) = 24.6 deg; the over-approximation must contain that
    assert lo < -math.acos(0.03 / 0.033) and hi > math.acos(0.03 / 0.033) and hi - lo < math.pi
    assert res.escape_path is None and res.seconds < 5.0


def test_removing_a_finger_gives_a_real_escape_path():
    fingers = square_cage()[:3]
    res = verify_cage(SQUARE, fingers)
    assert res.verdict is Verdict.REFUTED, res.reason
    assert_real_escape(SQUARE, fingers, 0.0, (0.0, 0.0, 0.0), res.escape_path)


@pytest.mark.parametrize(
    "fingers",
    [np.array([[0.04, 0.0]]), square_cage(0.033 * 1.6)],
    ids=["one finger", "spread wider than the square"],
)
def test_open_hands_are_refuted(fingers):
    res = verify_cage(SQUARE, fingers)
    assert res.verdict is Verdict.REFUTED, res.reason
    assert_real_escape(SQUARE, fingers, 0.0, (0.0, 0.0, 0.0), res.escape_path)


def test_two_fingers_never_certify_a_convex_object():
    for a in (0.031, 0.035, 0.05):
        res = verify_cage(SQUARE, np.array([[a, 0.0], [-a, 0.0]]))
        assert res.verdict is not Verdict.CERTIFIED


@pytest.mark.parametrize("a", [0.031, 0.036, 0.040, 0.041, 0.0425, 0.045])
def test_finer_slices_never_turn_certified_into_refuted(a):
    verdicts = set()
    for n in (16, 32, 64, 128, 256):
        cfg = VerifierConfig(theta_intervals=n, max_theta_intervals=n)
        verdicts.add(verify_cage(SQUARE, square_cage(a), config=cfg).verdict)
    assert not {Verdict.CERTIFIED, Verdict.REFUTED} <= verdicts


def test_refinement_reaches_a_verdict_the_coarse_pass_cannot():
    coarse = verify_cage(
        SQUARE, square_cage(0.041), config=VerifierConfig(theta_intervals=16, max_theta_intervals=16)
    )
    assert coarse.verdict is Verdict.UNKNOWN and coarse.resolution["theta_intervals"] == 16
    fine = verify_cage(SQUARE, square_cage(0.041), config=VerifierConfig(theta_intervals=16))
    assert fine.verdict is Verdict.CERTIFIED and fine.resolution["theta_intervals"] > 16


def test_three_fingers_cage_a_triangle_and_the_verdict_is_frame_independent():
    tri = get_shape("triangle")
    ring = tri.polygon.exterior
    # edge midpoints pushed 2 mm outwards along the edge normals
    mids = []
    pts = np.asarray(ring.coords)[:-1]
    for k in range(3):
        a, b = pts[k], pts[(k + 1) % 3]
        e = b - a
        n = np.array([e[1], -e[0]]) / np.linalg.norm(e)
        n = n if np.dot(n, (a + b) / 2) > 0 else -n
        mids.append((a + b) / 2 + 0.002 * n)
    fingers = np.array(mids)
    res = verify_cage(tri, fingers)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    shift, th = np.array([0.2, -0.1]), 0.7
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    moved = verify_cage(tri, fingers @ rot.T + shift, 0.0, (shift[0], shift[1], th))
    assert moved.verdict is Verdict.CERTIFIED
    fewer = verify_cage(tri, fingers[:2])
    assert fewer.verdict is Verdict.REFUTED
    assert_real_escape(tri, fingers[:2], 0.0, (0.0, 0.0, 0.0), fewer.escape_path)


def test_disk_fingers_are_checked_with_their_radius():
    r = 0.002
    # point fingers at 3.3 cm cage; disks of radius 2 mm centred 3.3 cm away keep a 1 mm gap
    res = verify_cage(SQUARE, square_cage(0.033), r)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    # the same centres with 4 mm disks penetrate the object: never certified
    bad = verify_cage(SQUARE, square_cage(0.033), 0.004)
    assert bad.verdict is Verdict.UNKNOWN and "collision" in bad.reason
    # wide spread that point fingers escape through, closed by fat disks (gap 0.0747 - 2 r < 6 cm)
    wide = square_cage(0.0528)
    assert verify_cage(SQUARE, wide, 0.0).verdict is Verdict.REFUTED
    # 8 mm disks leave 5.87 cm between neighbours (< 6 cm side) but room to turn fully: a full-turn cage
    fat = verify_cage(SQUARE, wide, 0.008)
    assert fat.verdict is Verdict.CERTIFIED, fat.reason
    assert fat.theta_extent[1] - fat.theta_extent[0] == pytest.approx(2 * math.pi)
    esc = verify_cage(SQUARE, square_cage(0.033)[:3], r)
    assert esc.verdict is Verdict.REFUTED
    assert_real_escape(SQUARE, square_cage(0.033)[:3], r, (0.0, 0.0, 0.0), esc.escape_path)


@pytest.mark.parametrize("radius", [0.0, 0.002])
def test_three_fingers_cage_the_tee_under_its_bar(radius):
    tee = get_shape("T")  # bar y in [-0.005, 0.025], stem x in [-0.015, 0.015] down to y = -0.045
    fingers = np.array([[-0.03, -0.008], [0.03, -0.008], [0.0, 0.028]])
    t0 = time.perf_counter()
    res = verify_cage(tee, fingers, radius)
    assert time.perf_counter() - t0 < 5.0
    assert res.verdict is Verdict.CERTIFIED, res.reason
    # without the finger above the bar the T slides up and out
    no_top = np.array([[-0.03, -0.008], [0.03, -0.008], [0.0, -0.048]])
    res = verify_cage(tee, no_top, radius)
    assert res.verdict is Verdict.REFUTED
    assert_real_escape(tee, no_top, radius, (0.0, 0.0, 0.0), res.escape_path)


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="fingers"):
        verify_cage(SQUARE, [[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="finger_radius"):
        verify_cage(SQUARE, square_cage(), -1.0)
    with pytest.raises(ValueError, match="pose"):
        verify_cage(SQUARE, square_cage(), 0.0, (0.0, float("nan"), 0.0))
    with pytest.raises(ValueError, match="theta_intervals"):
        VerifierConfig(theta_intervals=2)


def test_is_caged_fast_agrees_and_is_fast():
    assert is_caged_fast(SQUARE, square_cage()) is True
    assert is_caged_fast(SQUARE, square_cage()[:1]) is False
    assert is_caged_fast(SQUARE, square_cage(0.0528)) in (False, None)
    times = []
    for _ in range(30):
        t0 = time.process_time()
        is_caged_fast(SQUARE, square_cage())
        times.append(time.process_time() - t0)
    assert np.median(times) < 0.05  # CPU seconds; the machine is shared, wall time is not meaningful


def test_cage_file_round_trip_and_malformed_files(tmp_path):
    path = tmp_path / "cage.json"
    write_cage_file(path, SQUARE, square_cage(), 0.001, (0.0, 0.0, 0.1), {"status": "optimal"})
    cage = read_cage_file(path)
    assert cage.shape == SQUARE and np.allclose(cage.fingers, square_cage())
    assert cage.finger_radius == 0.001 and cage.pose == (0.0, 0.0, 0.1) and cage.mip["status"] == "optimal"
    for text, message in [
        ("{oops", "malformed JSON"),
        ('{"format": "other", "version": 1}', "format"),
        ('{"format": "certgrasp.cage", "version": 2}', "version"),
        ('{"format": "certgrasp.cage", "version": 1, "fingers": []}', "shape"),
    ]:
        with pytest.raises(FormatError, match=message):
            read_cage_file(text)
    good = path.read_text()
    with pytest.raises(FormatError, match="fingers"):
        read_cage_file(good.replace('"fingers": [', '"fingers": ["x", '))
    with pytest.raises(FormatError, match="not found"):
        read_cage_file(tmp_path / "missing.json")


def test_cli_exit_status(tmp_path, capsys):
    from scripts.cli import main

    good, bad, broken = tmp_path / "good.json", tmp_path / "bad.json", tmp_path / "broken.json"
    write_cage_file(good, SQUARE, square_cage())
    write_cage_file(bad, SQUARE, square_cage()[:3])
    broken.write_text('{"format": "certgrasp.cage"')
    assert main(["verify-cage", str(good)]) == 0
    assert "CERTIFIED" in capsys.readouterr().out
    assert main(["verify-cage", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "REFUTED" in out and "escape path" in out
    assert main(["verify-cage", str(broken)]) == 2
    err = capsys.readouterr().err
    assert "malformed JSON" in err and "Traceback" not in err


@pytest.mark.slow
def test_no_configuration_is_both_certified_and_refuted_across_resolutions():
    """Cross-check of the two sound halves on seeded random near-contact finger placements."""
    from certifier.geometry import shape_names
    from certifier.verify import finger_clearances

    rng = np.random.default_rng(1)
    seen = set()
    for trial in range(60):
        shape = get_shape(shape_names()[trial % len(shape_names())])
        n = int(rng.integers(3, 6))
        ring = shape.polygon.exterior
        fingers = np.array(
            [ring.interpolate((k + rng.uniform(-0.3, 0.3)) / n, normalized=True).coords[0] for k in range(n)]
        ) * (1 + rng.uniform(0.02, 0.15, (n, 1)))
        radius = float(rng.choice([0.0, 0.003]))
        if finger_clearances(shape, fingers, radius, np.zeros(3)).min() < 0:
            continue
        verdicts = set()
        for j in (32, 128, 512):
            res = verify_cage(
                shape, fingers, radius, config=VerifierConfig(theta_intervals=j, max_theta_intervals=j)
            )
            verdicts.add(res.verdict)
            if res.verdict is Verdict.REFUTED:
                assert_real_escape(shape, fingers, radius, (0.0, 0.0, 0.0), res.escape_path, max_step=1e-3)
        assert not {Verdict.CERTIFIED, Verdict.REFUTED} <= verdicts, (shape.name, fingers.tolist(), radius)
        seen |= verdicts
    assert {Verdict.CERTIFIED, Verdict.REFUTED} <= seen


def test_cage_closed_at_every_fixed_orientation_near_zero_still_leaks_by_turning():
    """Fingers 4.45 cm out on the axes: no translation at θ = 0 gets the square out, turning 45° does."""
    from certifier.verify.cspace import SliceSpace

    fingers = square_cage(0.0445)
    bounds = (-0.2, -0.2, 0.2, 0.2)
    thin = SliceSpace(SQUARE, fingers, 0.0, 4096, bounds, "over")  # slices only 0.09 deg wide
    for theta in (0.0, 0.05, -0.05):
        nodes = thin.nodes_at(0.0, 0.0, theta)
        assert nodes and not any(thin.escapes(n) for n in nodes)  # a translational cage at that fixed θ
    res = verify_cage(SQUARE, fingers)
    assert res.verdict is Verdict.REFUTED
    assert np.max(np.abs(res.escape_path[:, 2])) > math.radians(30)  # the escape turns the square
    assert_real_escape(SQUARE, fingers, 0.0, (0.0, 0.0, 0.0), res.escape_path)


@pytest.mark.parametrize("samples", [1, 4])
@pytest.mark.parametrize("name, radius", [("T", 0.0), ("hourglass", 0.003), ("random:3", 0.002)])
def test_slice_obstacles_are_conservative_for_every_orientation(name, radius, samples):
    """Brute force: the core lies in the real obstacle, the dilation outside it, for all θ of an interval."""
    from certifier.verify.cspace import _obstacle_body
    from certifier.verify.exact import body_signed_distance

    shape = get_shape(name)
    n = 16
    phis = np.linspace(-math.pi / n, math.pi / n, 81)
    core = _obstacle_body(shape, radius, n, "over", 0.0, 8, 1e-7, 0.0, samples)
    grown = _obstacle_body(shape, radius, n, "under", 0.0, 8, 1e-7, 0.0, samples)
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = core.bounds
    pts = np.column_stack([rng.uniform(x0, x1, 4000), rng.uniform(y0, y1, 4000)])
    inside = np.vstack([pts[shapely.contains_xy(core, pts[:, 0], pts[:, 1])], shapely.get_coordinates(core)])
    ring = shapely.get_coordinates(grown.exterior.segmentize(1e-4))
    for phi in phis:
        rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        assert np.max(body_signed_distance(shape, inside @ rot)) <= radius  # in R(φ)O ⊕ B(r)
        assert np.min(body_signed_distance(shape, ring @ rot)) >= radius  # outside R(φ)O ⊕ B(r)

"""Chord compensation of the conservative C-space slices (issue 14, item 3).

GEOS approximates each buffer fillet by a rounded number of chords, so one chord can span up to 1.5
times the nominal step π/(2·quad_segs). The slices must stay conservative anyway: an obstacle core
never contains a collision-free configuration, and a dilated obstacle always contains the disk
dilation. Checked with exact distances (shapely), not with the buffer itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import shapely.affinity
from shapely.geometry import Point, Polygon

from certifier.geometry import Shape
from certifier.pose_set import PoseSlice, SlicedPoseSet
from certifier.verify.cspace import _margin, _obstacle_body, fillet_step

#: Reflex turn of the notch (degrees): its fillet needs 1.48 nominal steps at quad_segs 8, which
#: GEOS rounds to one chord of 1.48 q, the worst case of the old 1/cos(q/2) compensation.
NOTCH_TURN_DEG = 16.7
N_INTERVALS = 4096
QUAD_SEGS = 8


def notched_bar() -> Shape:
    """A 10 cm x 2 cm bar with a shallow V notch in its top edge (reflex turn of NOTCH_TURN_DEG)."""
    half = math.radians(NOTCH_TURN_DEG) / 2
    depth = 0.01 * math.tan(half)
    return Shape.from_polygon([(-0.05, -0.01), (0.05, -0.01), (0.05, 0.01), (0.01, 0.01), (0.0, 0.01 - depth),
                               (-0.01, 0.01)], name="notched bar")


def _probe_points(poly: shapely.Geometry, rng: np.random.Generator, n_random: int = 400) -> np.ndarray:
    """Every vertex and edge midpoint of ``poly`` (where chord errors peak) plus random inner points."""
    rings = [np.asarray(poly.exterior.coords)] + [np.asarray(r.coords) for r in poly.interiors]
    pts = [np.vstack([r[:-1], 0.5 * (r[:-1] + r[1:])]) for r in rings]
    x0, y0, x1, y1 = poly.bounds
    cand = rng.uniform((x0, y0), (x1, y1), size=(20 * n_random, 2))
    inside = shapely.contains_xy(poly, cand[:, 0], cand[:, 1])
    pts.append(cand[inside][:n_random])
    return np.vstack(pts)


def _fillet_steps(turn: float, sign: float) -> np.ndarray:
    """Angles of the chords GEOS puts around a corner at the origin with exterior turn ``turn``:
    ``sign`` +1 dilates a convex corner, -1 erodes a reflex one (both give one fillet there)."""
    corner = Polygon([(-1, 0), (0, 0), (math.cos(turn), math.sin(turn)), (0, 3 * sign)])
    ring = np.asarray(corner.buffer(sign * 0.01, quad_segs=QUAD_SEGS).exterior.coords)
    near = ring[np.linalg.norm(ring, axis=1) < 0.0100001]  # the fillet's vertices on the circle
    return np.diff(np.sort(np.unwrap(np.arctan2(near[:, 1], near[:, 0]))))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_fillet_step_bounds_what_geos_produces(sign):
    """The largest chord angle of real buffers stays below :func:`fillet_step` (turns of 1°..179°),
    and really exceeds the nominal step π/(2·quad_segs) that the old compensation assumed."""
    nominal = (math.pi / 2) / QUAD_SEGS
    worst = max(float(np.max(_fillet_steps(t, sign), initial=0.0))
                for t in np.radians(np.arange(1.0, 180.0, 0.25)))
    assert worst > 1.45 * nominal
    assert worst <= fillet_step(QUAD_SEGS)


def test_notched_bar_core_contains_no_free_configuration():
    """Every probed point of the obstacle core collides for every θ of its interval (point fingers)."""
    shape = notched_bar()
    n, delta = N_INTERVALS, math.pi / N_INTERVALS
    d = _margin(shape, 0.0, n, "over", 0.0, QUAD_SEGS, 1e-7, 0.0)
    core = _obstacle_body(shape, 0.0, n, "over", 0.0, QUAD_SEGS, 1e-7, 0.0)
    assert isinstance(core, Polygon) and not core.is_empty
    # the core keeps the rotation margin |x|·δ <= r_max·δ from the boundary everywhere, the notch's
    # fillet included (with the old 1/cos(q/2) compensation the fillet's chord came closer)
    assert shape.polygon.exterior.distance(core) >= shape.circumradius * delta
    assert d > shape.circumradius * delta
    rng = np.random.default_rng(0)
    pts = _probe_points(core, rng)
    body = shape.polygon
    for phi in np.linspace(-delta, delta, 9):  # body frame: the obstacle at θ_c + φ is R(φ)·A
        c, s = math.cos(phi), math.sin(phi)
        rotated = pts @ np.array([[c, s], [-s, c]])  # R(-φ)·x lies in A  <=>  x lies in R(φ)·A
        inside = shapely.contains_xy(body, rotated[:, 0], rotated[:, 1])
        assert inside.all(), f"a core point is collision-free at φ = {phi:.3g} rad"
        clear = min(body.exterior.distance(Point(p)) for p in rotated[: 2 * len(core.exterior.coords)])
        assert clear > 0.0  # exact clearance of the vertices and midpoints: strictly inside


@pytest.mark.parametrize("turn_deg", [12.0, 16.7, 25.0, 36.0])
def test_dilation_contains_the_disk_dilation(turn_deg):
    """The 'under' obstacle (a buffer by d·factor) keeps its boundary at least d from the shape."""
    half = math.radians(turn_deg) / 2
    peak = 0.01 + 0.01 * math.tan(half)
    shape = Shape.from_polygon([(-0.05, -0.01), (0.05, -0.01), (0.05, 0.01), (0.01, 0.01), (0.0, peak),
                                (-0.01, 0.01)], name="roof")  # convex turn: a fillet in the dilation
    r = 0.005
    d = _margin(shape, r, 512, "under", 0.0, QUAD_SEGS, 1e-7, 0.0)
    body = _obstacle_body(shape, r, 512, "under", 0.0, QUAD_SEGS, 1e-7, 0.0)
    wanted = (r + shape.circumradius * math.pi / 512)
    assert shape.polygon.distance(body.exterior) >= wanted
    assert d > wanted


def ring_cage_slices(n_intervals: int = 32) -> tuple[Shape, np.ndarray, SlicedPoseSet]:
    """The 6 cm square inside a ring of 16 point fingers (radius 12 cm) around a centre finger: the
    free translations inside the ring form an annulus in every slice, a polygon with a hole."""
    from certifier.geometry import get_shape
    from certifier.verify.cspace import SliceSpace

    shape = get_shape("square")
    ang = np.linspace(0.0, 2 * math.pi, 16, endpoint=False)
    fingers = np.vstack([[0.0, 0.0], 0.12 * np.c_[np.cos(ang), np.sin(ang)]])
    space = SliceSpace(shape, fingers, 0.0, n_intervals, (-0.3, -0.3, 0.3, 0.3), mode="under")
    slices = []
    for j in range(n_intervals):
        (annulus,) = [g for g in space.slice(j) if g.covers(Point(0.06, 0.0))]
        slices.append(PoseSlice(*space.theta_range(j), annulus))
    return shape, fingers, SlicedPoseSet(tuple(slices))


def test_pose_set_with_holes_round_trips_and_samples_stay_free():
    """Holes survive a JSON round trip (certificate version 2), so no sample lands on the centre finger."""
    import json

    from certifier.pose_set import pose_set_from_dict

    shape, fingers, pose_set = ring_cage_slices()
    assert all(len(s.polygon.interiors) == 1 for s in pose_set.slices)
    loaded = pose_set_from_dict(json.loads(json.dumps(pose_set.to_dict())))
    for a, b in zip(pose_set.slices, loaded.slices, strict=True):
        assert (a.theta_lo, a.theta_hi) == (b.theta_lo, b.theta_hi) and a.polygon.equals(b.polygon)
    samples = loaded.sample(np.random.default_rng(3), 400)
    finger_points = shapely.multipoints(fingers)
    for x, y, th in samples:
        obj = shapely.affinity.translate(shapely.affinity.rotate(shape.polygon, th, origin=(0, 0),
                                                                 use_radians=True), x, y)
        assert obj.distance(finger_points) > 0.0, (x, y, th)

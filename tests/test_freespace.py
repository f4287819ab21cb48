"""Free-space regions: exact cover of box minus object, disjoint from its interior, few regions."""

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

from certifier.geometry import (
    Shape,
    box_from_half_width,
    facet_interval,
    facet_regions,
    facets,
    free_space_regions,
    get_shape,
    region_facets,
    shape_names,
)
from certifier.geometry.freespace import Region, halfplane_vertices
from certifier.geometry.transforms import dilated_shape

BOX = box_from_half_width(0.15)
#: Region counts for the 0.15 m box: the exact set-cover optimum over the candidate family. For a convex
#: k-gon k is the true minimum (a convex region outside a convex object touches at most one edge); for
#: the others every concave pocket gets its own region besides the outer ones.
EXPECTED_COUNTS = {"square": 4, "rectangle": 4, "triangle": 3, "T": 6, "L": 5, "I-beam": 6,
                   "hourglass": 4, "U": 5, "cross": 8}
AREA_TOL = 1e-12  # m^2 (the box is 900 cm^2)


def check_cover(shape: Shape, box, regions) -> None:
    """Assert the contract: regions avoid interior(O) and their union is box minus interior(O)."""
    free = shapely.box(*box).difference(shape.polygon)
    union = shapely.union_all([r.polygon() for r in regions])
    assert union.symmetric_difference(free).area < AREA_TOL
    for r in regions:
        assert np.allclose(np.linalg.norm(r.A, axis=1), 1.0, atol=1e-12)
        assert r.polygon().intersection(shape.polygon).area < AREA_TOL
        for part in shape.parts:  # no region contains a strictly interior point of a part
            c = part.mean(axis=0)
            assert not r.contains(c, tol=-1e-12) or not shape.polygon.contains(Point(c))


@pytest.mark.parametrize("name", shape_names())
def test_library_shapes_cover_and_count(name):
    s = get_shape(name)
    regions = free_space_regions(s, BOX)
    check_cover(s, BOX, regions)
    assert len(regions) == EXPECTED_COUNTS[name]


def test_square_regions_are_the_four_outer_half_planes():
    s = get_shape("square")
    regions = free_space_regions(s, BOX)
    object_rows = sorted(tuple(np.round(np.concatenate([r.A[i], [r.b[i]]]), 12))
                         for r in regions for i in range(len(r.b)) if not r.box_rows[i])
    expected = [(-1.0, 0.0, -0.03), (1.0, 0.0, -0.03), (0.0, -1.0, -0.03), (0.0, 1.0, -0.03)]
    assert object_rows == sorted(expected)


def test_t_pockets_are_separate_regions():
    s = get_shape("T")
    regions = free_space_regions(s, BOX)
    # a point just below the bar, beside the stem, is only in a pocket region, which contains the
    # concave corner but not the far side of the bar
    pocket_point = np.array([-0.03, -0.01])
    containing = [r for r in regions if r.contains(pocket_point)]
    assert len(containing) == 1
    pocket = containing[0]
    assert pocket.contains([-0.015, -0.005])  # the left concave corner
    assert not pocket.contains([-0.06, 0.0])


def test_random_points_are_classified_consistently():
    rng = np.random.default_rng(0)
    for name in ("T", "hourglass", "cross"):
        s = get_shape(name)
        regions = free_space_regions(s, BOX)
        pts = rng.uniform(-0.15, 0.15, size=(2000, 2))
        for p in pts:
            inside = s.polygon.contains(Point(p)) and s.polygon.exterior.distance(Point(p)) > 1e-9
            covered = any(r.contains(p) for r in regions)
            assert covered != inside, (name, p)


def test_every_facet_touches_some_region_and_intervals_are_on_the_facet():
    for name in shape_names():
        s = get_shape(name)
        regions = free_space_regions(s, BOX)
        touched = region_facets(s, regions)
        assert set().union(*touched) == {f.index for f in facets(s)}
        by_facet = facet_regions(s, regions)
        assert all(by_facet[i] for i in range(len(by_facet)))
        assert {(r, i) for r, ts in enumerate(touched) for i in ts} == {
            (r, i) for i, rs in enumerate(by_facet) for r in rs}
        for r, ts in zip(regions, touched, strict=True):
            for i in ts:
                f = facets(s)[i]
                lo, hi = facet_interval(f, r)
                assert 0.0 <= lo <= hi <= 1.0
                assert r.contains(f.point(lo)) and r.contains(f.point(hi))


def test_box_smaller_than_object_is_clipped():
    s = get_shape("rectangle")  # 10 x 5 cm
    box = (-0.04, -0.04, 0.04, 0.04)
    regions = free_space_regions(s, box)
    check_cover(s, box, regions)
    assert len(regions) == 2  # only the strips above and below remain


def test_dilated_planning_shape_is_covered():
    s = dilated_shape(get_shape("T"), 0.005)
    regions = free_space_regions(s, BOX)
    check_cover(s, BOX, regions)


def test_halfplane_vertices_and_region_polygon():
    A = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [np.sqrt(0.5), np.sqrt(0.5)]])
    b = np.array([1.0, 1.0, 1.0, 1.0, 0.0])
    r = Region(A=A, b=b, box_rows=(True, True, True, True, False))
    assert r.area == pytest.approx(2.0)
    assert r.contains([-0.5, -0.5]) and not r.contains([0.5, 0.5])
    with pytest.raises(ValueError, match="unbounded"):
        halfplane_vertices(A[:2], b[:2])


@pytest.mark.parametrize("box", [(0.1, 0, 0, 0.1), (0, 0, 0.1), (0, 0, float("nan"), 1), "box"])
def test_bad_boxes_raise(box):
    with pytest.raises(ValueError, match="box"):
        free_space_regions(get_shape("square"), box)


def test_bad_half_width_raises():
    with pytest.raises(ValueError, match="half-width"):
        box_from_half_width(0.0)

"""Property tests over seeded random polygons (hypothesis, derandomised) and all library shapes."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from certifier.errors import ShapeError
from certifier.geometry import (
    Shape,
    box_from_half_width,
    contact_relations,
    facets,
    free_space_regions,
    get_shape,
    random_polygon,
    shape_digest,
    shape_names,
)
from certifier.geometry.decompose import convex_decomposition
from certifier.geometry.facets import RELATIONS
from certifier.geometry.transforms import dilated_shape

SETTINGS = dict(derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
AREA_TOL = 1e-12  # m^2
BOX = box_from_half_width(0.15)

random_shapes = st.builds(
    lambda seed, n, irr, spk: (seed, n, irr, spk),
    st.integers(0, 10**6), st.integers(3, 14), st.floats(0.0, 1.0), st.floats(0.0, 1.0),
)


def _make(params) -> Shape:
    seed, n, irr, spk = params
    return random_polygon(seed, n_vertices=n, irregularity=irr, spikiness=spk)


def _check_outward_normals(shape: Shape) -> None:
    poly = shape.polygon
    for f in facets(shape):
        mid = f.point(0.5)
        eps = 1e-8
        assert not poly.contains(Point(mid + eps * f.normal))
        if not f.is_vertex_point:
            assert poly.contains(Point(mid - eps * f.normal))
            d = f.end - f.start
            assert np.allclose(f.normal, np.array([d[1], -d[0]]) / np.linalg.norm(d), atol=1e-12)


def _check_relations(shape: Shape) -> None:
    rel = contact_relations(shape)
    fs = facets(shape)
    for r in RELATIONS:
        pairs = getattr(rel, r)
        assert pairs == {(j, i) for i, j in pairs}
        assert all(i != j for i, j in pairs)
    for i, j in rel.antipodal:  # between two edges, antipodal means exactly opposite normals
        if not fs[i].is_vertex_point and not fs[j].is_vertex_point:
            assert np.allclose(fs[i].normal, -fs[j].normal, atol=1e-9)
            assert (i, j) in rel.parallel and (i, j) in rel.different_direction


def _check_free_space(shape: Shape) -> None:
    regions = free_space_regions(shape, BOX)
    free = shapely.box(*BOX).difference(shape.polygon)
    union = shapely.union_all([r.polygon() for r in regions])
    assert union.symmetric_difference(free).area < AREA_TOL
    for r in regions:
        assert r.polygon().intersection(shape.polygon).area < AREA_TOL


def _is_convex_ccw(p: np.ndarray) -> bool:
    e = np.roll(p, -1, axis=0) - p
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    return bool(np.all(cross >= -1e-12))


@settings(max_examples=300, **SETTINGS)
@given(random_shapes)
def test_random_polygon_facets_relations_and_json(params):
    s = _make(params)
    _check_outward_normals(s)
    _check_relations(s)
    # concave corners of the boundary are exactly the vertex points
    b = s.boundary
    e = np.roll(b, -1, axis=0) - b
    turn = np.roll(e, 1, axis=0)[:, 0] * e[:, 1] - np.roll(e, 1, axis=0)[:, 1] * e[:, 0]
    assert sum(f.is_vertex_point for f in facets(s)) == int(np.sum(turn < 0))
    # exact JSON round trip
    t = Shape.from_json(s.to_json())
    assert t == s and shape_digest(t) == shape_digest(s)
    assert all(np.array_equal(p, q) for p, q in zip(t.parts, s.parts, strict=True))


@settings(max_examples=300, **SETTINGS)
@given(st.integers(3, 16), st.lists(st.floats(0.2, 1.0), min_size=16, max_size=16),
       st.lists(st.floats(0.3, 1.7), min_size=16, max_size=16))
def test_convex_decomposition_is_exact_and_convex(n, gaps, radii):
    """Star-shaped polygons built directly here (independent of random_polygon)."""
    g = np.array(gaps[:n])
    ang = np.cumsum(g / g.sum() * 2 * math.pi)
    r = 0.04 * np.array(radii[:n])
    pts = np.round(np.column_stack([r * np.cos(ang), r * np.sin(ang)]), 6)
    poly = Polygon(pts)
    assume(poly.is_valid and poly.area > 1e-6)
    parts = convex_decomposition(pts)
    assert all(_is_convex_ccw(p) for p in parts)
    union = shapely.union_all([Polygon(p) for p in parts])
    assert union.symmetric_difference(poly).area < AREA_TOL
    assert abs(sum(Polygon(p).area for p in parts) - poly.area) < AREA_TOL  # disjoint interiors
    assert len(parts) <= n - 2  # never worse than a triangulation


@settings(max_examples=80, **SETTINGS)
@given(st.integers(0, 10**6), st.integers(3, 10), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_random_polygon_free_space_cover(seed, n, irr, spk):
    _check_free_space(_make((seed, n, irr, spk)))


@settings(max_examples=15, **SETTINGS)
@given(st.integers(0, 10**6), st.integers(3, 9), st.floats(0.002, 0.01))
def test_dilated_random_polygon_free_space_cover(seed, n, radius):
    """The planning shapes (overlapping dilated parts, many short edges) are covered exactly too."""
    _check_free_space(dilated_shape(random_polygon(seed, n_vertices=n), radius))


def test_library_shapes_satisfy_the_same_properties():
    for name in shape_names():
        s = get_shape(name)
        _check_outward_normals(s)
        _check_relations(s)
        _check_free_space(s)
        assert Shape.from_json(s.to_json()) == s
        union = shapely.union_all([Polygon(p) for p in convex_decomposition(s.boundary)])
        assert union.symmetric_difference(s.polygon).area < AREA_TOL


def test_random_polygon_is_deterministic_across_calls():
    for seed in range(20):
        a, b = random_polygon(seed, n_vertices=9), random_polygon(seed, n_vertices=9)
        assert a == b and [f.normal.tolist() for f in facets(a)] == [f.normal.tolist() for f in facets(b)]


@pytest.mark.parametrize("kwargs", [{"n_vertices": 2}, {"irregularity": 1.5}, {"spikiness": -0.1},
                                    {"mean_radius": 0.0}])
def test_random_polygon_rejects_bad_parameters(kwargs):
    with pytest.raises(ShapeError):
        random_polygon(0, **kwargs)

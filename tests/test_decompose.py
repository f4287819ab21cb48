"""Convex decomposition on hand-checkable polygons, and clear errors for bad shape input."""

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from certifier.errors import FormatError, ShapeError
from certifier.geometry import Shape, get_shape, random_polygon
from certifier.geometry.decompose import convex_decomposition

AREA_TOL = 1e-12


def _check(poly: np.ndarray, parts: list[np.ndarray]) -> None:
    union = shapely.union_all([Polygon(p) for p in parts])
    assert union.symmetric_difference(Polygon(poly)).area < AREA_TOL
    assert abs(sum(Polygon(p).area for p in parts) - Polygon(poly).area) < AREA_TOL
    for p in parts:
        e = np.roll(p, -1, axis=0) - p
        cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
        assert np.all(cross >= -1e-12)


def test_convex_polygon_is_one_part():
    sq = np.array([[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]], dtype=float)
    parts = convex_decomposition(sq)
    assert len(parts) == 1 and np.array_equal(parts[0], sq)


def test_l_shape_splits_into_two_parts():
    ell = np.array([[0, 0], [0.08, 0], [0.08, 0.03], [0.03, 0.03], [0.03, 0.1], [0, 0.1]], dtype=float)
    parts = convex_decomposition(ell)
    _check(ell, parts)
    assert len(parts) == 2  # one reflex vertex: two convex pieces suffice, Hertel-Mehlhorn finds them


def test_comb_decomposes_within_the_hertel_mehlhorn_bound():
    # four teeth (1 x 3 cm) on a 7 x 2 cm base: r = 6 reflex vertices at the notch bottoms
    comb = np.array([[0, 0], [0.07, 0], [0.07, 0.05], [0.06, 0.05], [0.06, 0.02], [0.05, 0.02], [0.05, 0.05],
                     [0.04, 0.05], [0.04, 0.02], [0.03, 0.02], [0.03, 0.05], [0.02, 0.05], [0.02, 0.02],
                     [0.01, 0.02], [0.01, 0.05], [0, 0.05]], dtype=float)
    assert Polygon(comb).is_valid
    parts = convex_decomposition(comb)
    _check(comb, parts)
    # every reflex vertex needs a cut (>= r/2 + 1 parts); Hertel-Mehlhorn keeps at most 2 essential
    # diagonals per reflex vertex (<= 2r + 1 parts)
    assert 4 <= len(parts) <= 2 * 6 + 1


def test_from_polygon_matches_library_t():
    t = get_shape("T")
    rebuilt = Shape.from_polygon(t.boundary, name="T2")
    assert rebuilt.polygon.symmetric_difference(t.polygon).area < AREA_TOL
    assert len(rebuilt.parts) == 2


def test_random_polygons_decompose_exactly():
    for seed in range(30):
        s = random_polygon(seed, n_vertices=12, irregularity=0.8, spikiness=0.8)
        union = shapely.union_all([Polygon(p) for p in s.parts])
        assert union.symmetric_difference(s.polygon).area < AREA_TOL
        assert len(s.parts) <= 12 - 2


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Shape.from_parts(None), "parts must be a list"),
        (lambda: Shape.from_parts("abc"), "parts must be a list"),
        (lambda: Shape.from_parts([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]]), r"\[x, y\]"),
        (lambda: Shape.from_polygon([[0, 0], [0.1, 0.1], [0.1, 0], [0, 0.1]]), "self-intersecting"),
        (lambda: Shape.from_polygon([[0, 0], [0.1, 0], [0.2, 0]]), "zero-area"),
        (lambda: Shape.from_polygon("hello"), "vertices must be numbers"),
        (lambda: Shape.from_parts([[[0, 0], [3, 0], [3, 1], [0, 1]], [[0, 2], [3, 2], [3, 3], [0, 3]],
                                   [[0, 1], [1, 1], [1, 2], [0, 2]], [[2, 1], [3, 1], [3, 2], [2, 2]]]),
         "hole"),
        (lambda: get_shape(3), "must be a string"),
        (lambda: get_shape("nope"), "unknown shape"),
        (lambda: get_shape("random:x"), "bad random shape spec"),
        (lambda: get_shape("random:-1"), "non-negative integer"),
        (lambda: random_polygon(1, n_vertices=4.5), "must be an integer"),
        (lambda: random_polygon(1, n_vertices=5000), "at most"),
        (lambda: random_polygon(1, mean_radius=float("nan")), "mean_radius"),
        (lambda: convex_decomposition(np.array([[0.0, 0.0], [1.0, 0.0]])), "k >= 3"),
    ],
)
def test_bad_shape_input_raises_a_clear_shape_error(make, message):
    with pytest.raises(ShapeError, match=message):
        make()


def test_json_that_is_not_an_object_is_a_format_error():
    with pytest.raises(FormatError, match="must be an object"):
        Shape.from_json("[1, 2]")

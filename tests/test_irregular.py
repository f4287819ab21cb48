"""The seeded irregular-shape generator (``irregular:SEED``, certifier.geometry.irregular)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from certifier.errors import ShapeError
from certifier.geometry import get_shape
from certifier.geometry.irregular import (
    MIN_EDGE,
    PARTS_RANGE,
    SIZE_RANGE,
    irregular_draw,
    irregular_shape,
)
from certifier.geometry.shape import Shape
from scripts.common import load_shape

SEEDS = range(60)


def _diameter(pts: np.ndarray) -> float:
    d = pts[:, None, :] - pts[None, :, :]
    return float(np.sqrt((d ** 2).sum(axis=-1)).max())


def test_same_seed_same_shape_and_specs_agree():
    a, b = irregular_shape(7), irregular_shape(7)
    assert a == b and a.name == "irregular-7"
    assert get_shape("irregular:7") == a
    assert load_shape("irregular:7") == a
    assert irregular_shape(8) != a


@pytest.mark.parametrize("seed", SEEDS)
def test_draw_is_a_valid_union_of_two_or_three_overlapping_convex_parts(seed):
    draw = irregular_draw(seed)
    shape = draw.shape
    assert PARTS_RANGE[0] <= len(draw.parts) <= PARTS_RANGE[1]
    polys = [Polygon(p) for p in draw.parts]
    for p in polys:  # each drawn part convex
        assert p.is_valid and abs(p.convex_hull.area - p.area) < 1e-12
    for i in range(1, len(polys)):  # each part overlaps the union of the previous ones
        assert polys[i].intersection(shapely.union_all(polys[:i])).area > 0
    union = shapely.union_all(polys)
    # the shape is that union (up to the micrometre grid), one simple polygon without holes
    assert union.symmetric_difference(shape.polygon).area < shape.polygon.length * 1e-6
    assert shape.polygon.geom_type == "Polygon" and not shape.polygon.interiors
    assert shape.polygon.is_valid and Polygon(shape.boundary).is_valid
    # re-validating the parts as a shape succeeds (disjoint convex parts, connected, no holes)
    assert Shape.from_parts(shape.parts, name=shape.name, recenter=False) == shape
    # centred at the area centroid
    c = shape.polygon.centroid
    assert abs(c.x) < 1e-9 and abs(c.y) < 1e-9
    # overall size in range, no edge shorter than the minimum
    assert SIZE_RANGE[0] - 1e-5 <= _diameter(shape.boundary) <= SIZE_RANGE[1] + 1e-5
    edges = np.linalg.norm(np.roll(shape.boundary, -1, axis=0) - shape.boundary, axis=1)
    assert edges.min() >= MIN_EDGE - 2e-6


def test_seeds_cover_both_part_counts_and_the_size_range():
    draws = [irregular_draw(s) for s in SEEDS]
    assert {len(d.parts) for d in draws} == {2, 3}
    sizes = [_diameter(d.shape.boundary) for d in draws]
    assert min(sizes) < 0.04 and max(sizes) > 0.07
    assert any(not np.isclose(d.shape.polygon.convex_hull.area, d.shape.area) for d in draws)  # non-convex


@pytest.mark.parametrize("spec, message", [
    ("irregular:x", "bad irregular shape spec"),
    ("irregular:1:2", "bad irregular shape spec"),
    ("irregular:-1", "non-negative integer"),
])
def test_bad_irregular_spec_is_a_clear_shape_error(spec, message):
    with pytest.raises(ShapeError, match=message):
        get_shape(spec)

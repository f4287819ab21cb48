"""Shape construction, validation and JSON round trips."""

import numpy as np
import pytest

from certifier.errors import FormatError, ShapeError
from certifier.geometry import Shape, get_shape, random_polygon, shape_names


@pytest.mark.parametrize("name", shape_names())
def test_library_shapes_are_centred_and_round_trip(name):
    s = get_shape(name)
    assert np.allclose(s.polygon.centroid.coords[0], (0.0, 0.0), atol=1e-12)
    assert 0.05 <= max(s.bounds[2] - s.bounds[0], s.bounds[3] - s.bounds[1]) <= 0.15
    assert Shape.from_json(s.to_json()) == s


def test_random_polygon_is_seeded():
    assert random_polygon(7) == random_polygon(7)
    assert random_polygon(7) != random_polygon(8)


@pytest.mark.parametrize(
    "parts, message",
    [
        ([[[0, 0], [1, 0], [1, 1], [0, 1]], [[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]]], "overlap"),
        ([[[0, 0], [0.1, 0], [0.2, 0]]], "zero-area"),
        ([[[0, 0], [0.1, 0], [0.1, 0], [0, 0.1]]], "repeated vertex"),
        ([[[0, 0], [0.1, 0.1], [0.1, 0], [0, 0.1]]], "self-intersecting"),
        ([[[0, 0], [0.1, 0], [0.05, 0.02], [0.1, 0.1], [0, 0.1]]], "not convex"),
        ([[[0, 0], [0.1, 0], [0.1, 0.1]], [[0.2, 0.2], [0.3, 0.2], [0.3, 0.3]]], "not connected"),
        ([[[0, 0], [float("nan"), 0], [0.1, 0.1]]], "non-finite"),
        ([[[0, 0], [0.1, 0]]], "at least 3"),
    ],
)
def test_bad_parts_raise_clear_errors(parts, message):
    with pytest.raises(ShapeError, match=message):
        Shape.from_parts(parts)


def test_malformed_json_is_a_format_error():
    with pytest.raises(FormatError, match="malformed JSON"):
        Shape.from_json("{not json")
    with pytest.raises(FormatError, match="parts"):
        Shape.from_json('{"name": "x"}')

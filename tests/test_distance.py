"""certifier.geometry.distance, the one signed distance: agrees with the shapely reference, with the
verifier's exact clearances, and its world and body-frame forms agree."""

from __future__ import annotations

import numpy as np
import pytest
from helpers_geometry import shapely_signed_distance

from certifier.geometry import get_shape
from certifier.geometry.distance import ShapeDistance, body_signed_distance, shape_distance
from certifier.verify.exact import body_points
from certifier.verify.exact import body_signed_distance as verifier_body_signed_distance

NAMES = ["T", "U", "square", "hourglass", "random:3"]


@pytest.mark.parametrize("name", NAMES)
def test_signed_distance_matches_shapely(name: str) -> None:
    shape = get_shape(name)
    rng = np.random.default_rng(0)
    poses = rng.uniform(-0.02, 0.02, (4, 3))
    points = rng.uniform(-0.1, 0.1, (30, 2))
    ours = ShapeDistance(shape).signed_distance(poses, points)
    ref = np.array([[shapely_signed_distance(shape, p, q) for q in points] for p in poses])
    np.testing.assert_allclose(ours, ref, atol=1e-12)
    assert (ours < 0).any() and (ours > 0).any()  # both inside and outside points were tested


@pytest.mark.parametrize("name", NAMES)
def test_body_frame_form_agrees_with_the_world_form_and_the_verifiers(name: str) -> None:
    shape = get_shape(name)
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(-0.02, 0.02, (50, 2)), rng.uniform(-np.pi, np.pi, 50)])
    points = rng.uniform(-0.1, 0.1, (6, 2))
    world = ShapeDistance(shape).signed_distance(poses, points)
    u = body_points(points, poses)
    np.testing.assert_array_equal(body_signed_distance(shape, u), world)
    np.testing.assert_allclose(body_signed_distance(shape, u), verifier_body_signed_distance(shape, u),
                               rtol=0, atol=1e-15)
    assert shape_distance(shape) is shape_distance(shape)  # cached per shape


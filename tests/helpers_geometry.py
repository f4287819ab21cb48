"""Reference geometry for the tests, computed another way than the product (shapely, one point at a
time), to check the vectorised signed distance of :mod:`certifier.geometry.distance` against."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from shapely.geometry import Point

from certifier.geometry import Shape
from certifier.geometry.transforms import inverse_transform_points


def shapely_signed_distance(shape: Shape, pose: Sequence[float], point: Sequence[float]) -> float:
    """Signed distance (metres) from a world point to the object's boundary at ``pose``: negative inside."""
    q = inverse_transform_points(np.asarray(point, dtype=float)[None, :], pose)[0]
    poly = shape.polygon
    d = poly.exterior.distance(Point(q))
    return -d if poly.covers(Point(q)) else d

"""Geometry core: shapes, facets, free space, poses and C-obstacles."""

from certifier.geometry.library import DEFAULT_SHAPE, get_shape, random_polygon, shape_names
from certifier.geometry.shape import GEOM_TOL, Shape, rotation, shape_digest

__all__ = ["DEFAULT_SHAPE", "GEOM_TOL", "Shape", "get_shape", "random_polygon", "rotation",
           "shape_digest", "shape_names"]

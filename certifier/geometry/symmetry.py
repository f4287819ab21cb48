"""The rotational symmetry group of a shape, and pose errors modulo it.

A rotation by α about the area centroid ``c`` is a symmetry when the rotated polygon coincides with
the polygon within :data:`SYMMETRY_TOL` metres: the (vertex-based) Hausdorff distance of the two
boundaries is at most ``SYMMETRY_TOL`` and the symmetric difference has at most ``SYMMETRY_TOL``
times the perimeter in area (a sliver thinner than the tolerance). The symmetries of a polygon form
a finite cyclic group of order ``k`` (angles ``2πi/k``); a symmetry permutes the boundary vertices,
so ``k`` is at most their number and every candidate order is tested (largest first).

Poses are equivalent modulo the group when they place the same set: the object at ``(t, θ)``
occupies ``t + R(θ)O``; with ``R(α)(O − c) + c = O`` this is the set of the pose
``(t + (R(θ) − R(θ + α))c, θ + α)``. The body origin is the centroid for every shape built with
``recenter`` (the default), so then ``c = 0`` and only θ changes.

This module is the one place the project computes symmetry: the verifier (convergence bound,
observability), the environment's success test, the metrics and the cross-check all call
:func:`symmetry_group`; a certificate may record the order, which is re-derived from the shape on
load, never trusted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import shapely
import shapely.affinity

from certifier.geometry.primitives import rotate, rotation, wrap_angle
from certifier.geometry.shape import Shape, shape_digest

#: Tolerance (metres) of the symmetry test: boundaries within this Hausdorff distance coincide.
SYMMETRY_TOL = 1e-7


@dataclass(frozen=True)
class Symmetry:
    """A shape's cyclic rotational symmetry group: rotations by ``2πi/order`` about ``centre``."""

    order: int
    centre: tuple[float, float] = (0.0, 0.0)

    @property
    def angles(self) -> tuple[float, ...]:
        """The group's rotation angles (radians, ``0`` first)."""
        return tuple(2 * math.pi * i / self.order for i in range(self.order))

    @property
    def period(self) -> float:
        """The smallest positive symmetry rotation ``2π/order`` (radians)."""
        return 2 * math.pi / self.order

    def angle_offset(self, dtheta: float | np.ndarray) -> float | np.ndarray:
        """Signed orientation difference reduced modulo the group to ``[-period/2, period/2)``."""
        p = self.period
        return (np.asarray(dtheta, dtype=float) + p / 2) % p - p / 2 if isinstance(dtheta, np.ndarray) \
            else (float(dtheta) + p / 2) % p - p / 2

    def nearest_copy(self, pose: object, goal: object) -> np.ndarray:
        """The pose equivalent to ``pose`` (same occupied set) whose orientation is nearest ``goal``'s."""
        q, g = np.asarray(pose, dtype=float), np.asarray(goal, dtype=float)
        d = q[2] - g[2]
        alpha = float(self.angle_offset(d) - d)  # rotate by alpha: a multiple of the period
        return self.rotate_pose(q, alpha)

    def rotate_pose(self, pose: object, alpha: float) -> np.ndarray:
        """The pose placing the same set as ``pose`` with orientation ``θ + alpha`` (alpha in the group)."""
        q = np.asarray(pose, dtype=float)
        c = np.asarray(self.centre, dtype=float)
        shift = rotation(q[2]) @ c - rotation(q[2] + alpha) @ c
        return np.array([q[0] + shift[0], q[1] + shift[1], q[2] + alpha])

    def distance(self, pose: object, goal: object) -> tuple[float, float]:
        """(translation, |orientation|) distance from ``goal`` to the nearest equivalent copy of ``pose``."""
        q = self.nearest_copy(pose, goal)
        g = np.asarray(goal, dtype=float)
        return float(math.hypot(q[0] - g[0], q[1] - g[1])), float(abs(wrap_angle(q[2] - g[2])))

    def errors(self, poses: object, goal: object) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`distance` of poses (M, 3): translation and |orientation| errors (M,)."""
        q = np.atleast_2d(np.asarray(poses, dtype=float))
        g = np.asarray(goal, dtype=float)
        d = q[:, 2] - g[2]
        off = self.angle_offset(d)
        alpha = off - d
        c = np.asarray(self.centre, dtype=float)
        xy = q[:, :2] + rotate(c, q[:, 2]) - rotate(c, q[:, 2] + alpha)
        return np.linalg.norm(xy - g[:2], axis=1), np.abs(off)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready record (for certificates; re-derived from the shape on load)."""
        return {"order": self.order, "centre": list(self.centre)}


def symmetry_group(shape: Shape, tol: float = SYMMETRY_TOL) -> Symmetry:
    """The rotational symmetry group of ``shape`` about its area centroid (cached per geometry).

    Looked up first by the shape object's identity (shapes are immutable): the geometry cache's key
    hashes every vertex, which cost more than the distance computed with the group when called once
    per pose (the observability search's surviving cells). The entry keeps the shape alive, so its
    ``id`` cannot be reused while the entry exists.
    """
    tol = float(tol)
    hit = _BY_ID.get(id(shape))
    if hit is not None and hit[0] is shape and hit[1] == tol:
        return hit[2]
    group = _group(shape_digest(shape), shape, tol)
    if len(_BY_ID) > 256:
        _BY_ID.clear()
    _BY_ID[id(shape)] = (shape, tol, group)
    return group


_BY_ID: dict[int, tuple[Shape, float, Symmetry]] = {}


@lru_cache(maxsize=256)
def _group(digest: str, shape: Shape, tol: float) -> Symmetry:
    poly = shape.polygon
    c = poly.centroid
    centre = (float(c.x), float(c.y))
    n_vertices = len(shapely.get_coordinates(poly.exterior)) - 1
    for k in range(max(n_vertices, 1), 1, -1):
        if is_symmetry(poly, 2 * math.pi / k, centre, tol):
            return Symmetry(k, centre)
    return Symmetry(1, centre)


def is_symmetry(poly: shapely.Geometry, alpha: float, centre: tuple[float, float], tol: float) -> bool:
    """Whether the rotation by ``alpha`` about ``centre`` maps ``poly`` onto itself within ``tol`` metres."""
    rot = shapely.affinity.rotate(poly, alpha, origin=centre, use_radians=True)
    if shapely.hausdorff_distance(rot.boundary, poly.boundary) > tol:
        return False
    return rot.symmetric_difference(poly).area <= tol * poly.length

"""Signed distances between points and the object (the one definition, vectorised).

The signed distance of a point to the object is its Euclidean distance to the outer boundary of the
union of convex parts, negative inside (a point is inside when it lies in some part's half-planes,
boundary included). Exact up to floating point, 1-Lipschitz in the point. Used for the env's reset,
crush guard and immobilisation probe and for any caller that needs many points at many poses, where
shapely would be too slow.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from certifier.geometry.primitives import edge_normals, edge_vectors, unrotate_xy
from certifier.geometry.shape import Shape, shape_digest


class ShapeDistance:
    """Precomputed boundary segments and part half-planes of one shape (body frame)."""

    def __init__(self, shape: Shape) -> None:
        """Prepare the arrays of ``shape``."""
        ring = shape.boundary
        self._a = ring
        self._ab = edge_vectors(ring)
        self._ab_len2 = np.einsum("ij,ij->i", self._ab, self._ab)
        normals, offsets = [], []
        for part in shape.parts:
            n, off = edge_normals(part)
            normals.append(n)
            offsets.append(off)
        self._normals = np.vstack(normals)
        self._offsets = np.concatenate(offsets)
        self._inv_len2 = 1.0 / self._ab_len2
        bounds = np.cumsum([0] + [len(p) for p in shape.parts])
        self._part_slices = [slice(int(lo), int(hi)) for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)]

    def signed_distance(self, poses: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Signed distances (P, M) from world ``points`` (M, 2) to the object at ``poses`` (P, 3)."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        dx = points[None, :, 0] - poses[:, 0:1]                            # (P, M)
        dy = points[None, :, 1] - poses[:, 1:2]
        return self._body(*unrotate_xy(dx, dy, poses[:, 2:3]))            # body frame

    def body(self, u: np.ndarray) -> np.ndarray:
        """Signed distances (...) of body-frame points ``u`` (..., 2) to the object."""
        u = np.asarray(u, dtype=float)
        return self._body(u[..., 0], u[..., 1])

    def _body(self, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
        """Signed distances of the body-frame points with coordinates ``qx``, ``qy`` (same shape)."""
        rx = qx[..., None] - self._a[:, 0]                                 # (..., E)
        ry = qy[..., None] - self._a[:, 1]
        t = np.clip((rx * self._ab[:, 0] + ry * self._ab[:, 1]) * self._inv_len2, 0.0, 1.0)
        ex, ey = rx - t * self._ab[:, 0], ry - t * self._ab[:, 1]
        dist = np.sqrt((ex * ex + ey * ey).min(axis=-1))
        side = qx[..., None] * self._normals[:, 0] + qy[..., None] * self._normals[:, 1] - self._offsets
        inside = np.zeros(dist.shape, dtype=bool)
        for sl in self._part_slices:
            inside |= side[..., sl].max(axis=-1) <= 0.0
        return np.where(inside, -dist, dist)


@lru_cache(maxsize=64)
def _cached(digest: str, shape: Shape) -> ShapeDistance:
    """One :class:`ShapeDistance` per shape geometry (``digest`` is the cache key)."""
    return ShapeDistance(shape)


def shape_distance(shape: Shape) -> ShapeDistance:
    """The (cached) :class:`ShapeDistance` of ``shape``."""
    return _cached(shape_digest(shape), shape)


def body_signed_distance(shape: Shape, u: np.ndarray) -> np.ndarray:
    """Signed distance (metres, negative inside) of body-frame points ``u`` (..., 2) to the object."""
    return shape_distance(shape).body(u)

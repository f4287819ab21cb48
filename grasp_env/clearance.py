"""Vectorised signed distances between finger centres and the object at many poses.

Used at reset (an initial pose must not overlap a finger) and for the immobilisation probe of the
success test, where shapely would be too slow. Exact for the union of convex parts: the distance is
taken to the outer boundary of the union, negative inside.
"""

from __future__ import annotations

import numpy as np

from certifier.geometry import Shape
from certifier.geometry.primitives import edge_normals


class ShapeDistance:
    """Precomputed boundary segments and part half-planes of one shape (body frame)."""

    def __init__(self, shape: Shape) -> None:
        """Prepare the arrays of ``shape``."""
        ring = shape.boundary
        self._a = ring
        self._ab = np.roll(ring, -1, axis=0) - ring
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
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])               # (P, 1)
        dx = points[None, :, 0] - poses[:, 0:1]                            # (P, M)
        dy = points[None, :, 1] - poses[:, 1:2]
        qx, qy = c * dx + s * dy, c * dy - s * dx                          # body frame
        rx = qx[..., None] - self._a[:, 0]                                 # (P, M, E)
        ry = qy[..., None] - self._a[:, 1]
        t = np.clip((rx * self._ab[:, 0] + ry * self._ab[:, 1]) * self._inv_len2, 0.0, 1.0)
        ex, ey = rx - t * self._ab[:, 0], ry - t * self._ab[:, 1]
        dist = np.sqrt((ex * ex + ey * ey).min(axis=-1))
        side = qx[..., None] * self._normals[:, 0] + qy[..., None] * self._normals[:, 1] - self._offsets
        inside = np.zeros(dist.shape, dtype=bool)
        for sl in self._part_slices:
            inside |= side[..., sl].max(axis=-1) <= 0.0
        return np.where(inside, -dist, dist)

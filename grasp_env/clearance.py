"""Vectorised signed distances between finger centres and the object at many poses.

Used at reset (an initial pose must not overlap a finger) and for the immobilisation probe of the
success test, where shapely would be too slow. Exact for the union of convex parts: the distance is
taken to the outer boundary of the union, negative inside.
"""

from __future__ import annotations

import numpy as np

from certifier.geometry import Shape


class ShapeDistance:
    """Precomputed boundary segments and part half-planes of one shape (body frame)."""

    def __init__(self, shape: Shape) -> None:
        """Prepare the arrays of ``shape``."""
        ring = shape.boundary
        self._a = ring
        self._ab = np.roll(ring, -1, axis=0) - ring
        self._ab_len2 = np.einsum("ij,ij->i", self._ab, self._ab)
        normals, offsets, owner = [], [], []
        for k, part in enumerate(shape.parts):
            e = np.roll(part, -1, axis=0) - part
            n = np.column_stack([e[:, 1], -e[:, 0]]) / np.linalg.norm(e, axis=1)[:, None]
            normals.append(n)
            offsets.append(np.einsum("ij,ij->i", n, part))
            owner.append(np.full(len(part), k))
        self._normals = np.vstack(normals)
        self._offsets = np.concatenate(offsets)
        self._owner = np.concatenate(owner)
        self._n_parts = len(shape.parts)

    def signed_distance(self, poses: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Signed distances (P, M) from world ``points`` (M, 2) to the object at ``poses`` (P, 3)."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        d = points[None, :, :] - poses[:, None, :2]                      # (P, M, 2)
        q = np.stack([c[:, None] * d[..., 0] + s[:, None] * d[..., 1],
                      -s[:, None] * d[..., 0] + c[:, None] * d[..., 1]], axis=-1)  # body frame
        rel = q[:, :, None, :] - self._a[None, None, :, :]               # (P, M, E, 2)
        t = np.clip(np.einsum("pmek,ek->pme", rel, self._ab) / self._ab_len2, 0.0, 1.0)
        diff = rel - t[..., None] * self._ab
        dist = np.sqrt(np.einsum("pmek,pmek->pme", diff, diff).min(axis=-1))
        side = np.einsum("pmk,hk->pmh", q, self._normals) - self._offsets  # (P, M, H)
        inside = np.zeros(dist.shape, dtype=bool)
        for k in range(self._n_parts):
            inside |= np.all(side[..., self._owner == k] <= 0.0, axis=-1)
        return np.where(inside, -dist, dist)

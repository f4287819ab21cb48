"""Explicit paths inside free polygons (for escape witnesses): triangulate, walk triangle to triangle."""

from __future__ import annotations

from collections import deque

import numpy as np
import shapely
from shapely.geometry import Point, Polygon


def path_in_polygon(poly: Polygon, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A polyline from ``a`` to ``b`` inside the closed polygon ``poly`` (both points in it).

    The polygon is split into triangles (constrained Delaunay, holes respected); the path goes
    through the midpoints of the shared edges of a chain of adjacent triangles, so each straight
    piece lies in one convex triangle.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    tris = [np.asarray(t.exterior.coords)[:3] for t in shapely.constrained_delaunay_triangles(poly).geoms]
    if not tris:
        return np.vstack([a, b])
    start, goal = _locate(tris, a), _locate(tris, b)
    if start == goal:
        return np.vstack([a, b])
    edge_owner: dict[tuple, list[int]] = {}
    for k, t in enumerate(tris):
        for e in range(3):
            key = _edge_key(t[e], t[(e + 1) % 3])
            edge_owner.setdefault(key, []).append(k)
    adj: dict[int, list[tuple[int, tuple]]] = {k: [] for k in range(len(tris))}
    for key, owners in edge_owner.items():
        if len(owners) == 2:
            u, v = owners
            adj[u].append((v, key))
            adj[v].append((u, key))
    parent: dict[int, tuple[int, tuple] | None] = {start: None}
    queue = deque([start])
    while queue:
        k = queue.popleft()
        if k == goal:
            break
        for nb, key in adj[k]:
            if nb not in parent:
                parent[nb] = (k, key)
                queue.append(nb)
    if goal not in parent:
        raise ValueError("path_in_polygon: the two points lie in different pieces of the polygon")
    mids = []
    k = goal
    while parent[k] is not None:
        prev, key = parent[k]
        mids.append((np.asarray(key[0]) + np.asarray(key[1])) / 2)
        k = prev
    return np.vstack([a, *mids[::-1], b])


def _edge_key(p: np.ndarray, q: np.ndarray) -> tuple:
    s, t = (float(p[0]), float(p[1])), (float(q[0]), float(q[1]))
    return (s, t) if s <= t else (t, s)


def _locate(tris: list[np.ndarray], p: np.ndarray) -> int:
    """Index of the triangle containing ``p`` (the nearest one when rounding puts it just outside)."""
    pt = Point(p)
    best, best_d = 0, np.inf
    for k, t in enumerate(tris):
        d = Polygon(t).distance(pt)
        if d == 0.0:
            return k
        if d < best_d:
            best, best_d = k, d
    return best


def boundary_point_on_box(poly: Polygon, bounds: tuple[float, float, float, float]) -> np.ndarray:
    """A vertex of ``poly`` lying on the workspace box boundary (the polygon must touch it)."""
    pts = np.asarray(poly.exterior.coords)[:-1]
    x0, y0, x1, y1 = bounds
    gap = np.minimum.reduce([pts[:, 0] - x0, pts[:, 1] - y0, x1 - pts[:, 0], y1 - pts[:, 1]])
    return pts[int(np.argmin(gap))]

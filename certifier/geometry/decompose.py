"""Convex decomposition of a simple polygon: constrained triangulation, then Hertel–Mehlhorn merging.

Hertel–Mehlhorn removes triangulation diagonals greedily while the merged piece stays convex; the
result has at most four times the optimal number of convex parts, and in practice close to it.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

from certifier.errors import ShapeError


def _is_convex_ccw(pts: np.ndarray, tol: float = 1e-12) -> bool:
    k = len(pts)
    for i in range(k):
        a, b, c = pts[i - 1], pts[i], pts[(i + 1) % k]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if cross < -tol:
            return False
    return True


def _triangles_as_indices(poly: np.ndarray) -> list[list[int]]:
    """Constrained Delaunay triangles of ``poly`` as counter-clockwise vertex-index triples."""
    tris = shapely.constrained_delaunay_triangles(Polygon(poly))
    out: list[list[int]] = []
    for tri in tris.geoms:
        idx = []
        for x, y in list(tri.exterior.coords)[:-1]:
            d = np.hypot(poly[:, 0] - x, poly[:, 1] - y)
            j = int(np.argmin(d))
            if d[j] > 1e-9 * max(1.0, float(np.abs(poly).max())):
                raise ShapeError("convex decomposition: triangulation introduced a Steiner point")
            idx.append(j)
        pts = poly[idx]
        area = 0.5 * ((pts[1, 0] - pts[0, 0]) * (pts[2, 1] - pts[0, 1])
                      - (pts[2, 0] - pts[0, 0]) * (pts[1, 1] - pts[0, 1]))
        if area < 0:
            idx.reverse()
        if abs(area) > 0:
            out.append(idx)
    return out


def _merge(a: list[int], b: list[int], i: int, j: int) -> list[int] | None:
    """Merge index cycles ``a`` and ``b`` sharing directed edge i->j in ``a`` (j->i in ``b``)."""
    ka, kb = len(a), len(b)
    ia = a.index(i)
    if a[(ia + 1) % ka] != j:
        return None
    jb = b.index(j)
    if b[(jb + 1) % kb] != i:
        return None
    # walk a from j around to i, then b from i (exclusive) around to j (exclusive)
    seq = [a[(ia + 1 + t) % ka] for t in range(ka)]  # starts at j, ends at i
    ib = (jb + 1) % kb
    seq += [b[(ib + 1 + t) % kb] for t in range(kb - 2)]
    return seq


def convex_decomposition(poly: np.ndarray) -> list[np.ndarray]:
    """Split a simple counter-clockwise polygon into few convex parts (vertex arrays, CCW).

    A polygon that is already convex is returned as a single part.
    """
    poly = np.asarray(poly, dtype=float)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
        raise ShapeError(f"convex decomposition needs a (k >= 3, 2) vertex array, got shape {poly.shape}")
    if _is_convex_ccw(poly):
        return [poly.copy()]
    pieces = _triangles_as_indices(poly)
    merged = True
    while merged:
        merged = False
        for a_idx in range(len(pieces)):
            a = pieces[a_idx]
            for e in range(len(a)):
                i, j = a[e], a[(e + 1) % len(a)]
                for b_idx in range(len(pieces)):
                    if b_idx == a_idx:
                        continue
                    b = pieces[b_idx]
                    if i not in b or j not in b:
                        continue
                    cand = _merge(a, b, i, j)
                    if cand is None or not _is_convex_ccw(poly[cand]):
                        continue
                    pieces[a_idx] = cand
                    del pieces[b_idx]
                    merged = True
                    break
                if merged:
                    break
            if merged:
                break
    return [poly[p].copy() for p in pieces]

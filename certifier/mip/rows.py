"""Reusable geometric row generators for the certifier's MIPs (pure numpy, no Pyomo).

A *row* is a linear inequality ``a @ x <= b``. The helpers here produce rows for:

* convex polygons in H-representation (:func:`halfplanes`),
* the witness-free test "convex polygon ``P_i + d`` meets convex polygon ``P_j``" through the
  Minkowski difference ``P_j ⊕ (−P_i)`` (:func:`minkowski_difference_hrep`),
* the exact "for every θ in [θ_lo, θ_hi]" treatment of a rotated row ``u · R(θ)ᵀ p <= b``
  (:func:`arc_normals`): the normals ``R(θ) u`` of the arc lie in the triangle spanned by
  ``R(θ_lo) u``, ``R(θ_hi) u`` and ``R(θ_mid) u / cos(half-width)``; a point satisfying the row for
  the three triangle vertices satisfies it for every normal of the arc (convex combination with
  weights summing to one). Sound for any ``b``; conservative by at most the factor ``1/cos``,
* big-M constants computed from variable bounds (:func:`big_m`), never fixed constants.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull

from certifier.geometry.primitives import edge_vectors, rotate, unit_normals

#: Maximum half-width (radians) of one arc piece in :func:`arc_normals`; wider intervals are split.
MAX_ARC_HALF_WIDTH = math.pi / 8


def halfplanes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H-representation ``A p <= b`` (rows unit-normalised) of a convex polygon given CCW or CW.

    Raises ``ValueError`` for fewer than three vertices or zero area.
    """
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ValueError(f"a convex polygon needs at least three (x, y) vertices, got shape {v.shape}")
    area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    if abs(area2) < 1e-18:
        raise ValueError("polygon has zero area")
    if area2 < 0:
        v = v[::-1]
    e = edge_vectors(v)
    keep = np.linalg.norm(e, axis=1) > 1e-15
    v, e = v[keep], e[keep]
    a = unit_normals(e)
    return a, np.einsum("ij,ij->i", a, v)


def convex_hull_vertices(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise vertices of the convex hull of (k, 2) points."""
    pts = np.asarray(points, dtype=float)
    hull = ConvexHull(pts)
    return pts[hull.vertices]  # scipy returns 2-D hulls counter-clockwise


def minkowski_difference_hrep(p_i: np.ndarray, p_j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H-rep ``(A, b)`` of ``D = P_j ⊕ (−P_i) = {b − a : a ∈ P_i, b ∈ P_j}`` for convex polygons.

    ``(P_i + d) ∩ P_j ≠ ∅`` exactly when ``A @ d <= b``. For C-obstacles of point fingers
    ``p_n − R(θ)P_i`` and ``p_m − R(θ)P_j``, they meet exactly when ``R(θ)ᵀ(p_m − p_n) ∈ P_j ⊕ (−P_i)``.
    """
    a = np.asarray(p_i, dtype=float)
    b = np.asarray(p_j, dtype=float)
    diffs = (b[:, None, :] - a[None, :, :]).reshape(-1, 2)
    return halfplanes(convex_hull_vertices(diffs))


def arc_normals(
    u: np.ndarray, theta_lo: float, theta_hi: float, max_half_width: float = MAX_ARC_HALF_WIDTH
) -> np.ndarray:
    """Normals ``w_k`` such that ``w_k @ p <= b`` for all k implies ``(R(θ) u) @ p <= b`` on [θ_lo, θ_hi].

    Note ``u · R(θ)ᵀ p = (R(θ) u) · p``. The interval is split into pieces of half-width at most
    ``max_half_width``; each piece contributes its two end normals and the scaled mid normal
    ``R(θ_mid) u / cos(h)``. A degenerate interval gives the single normal ``R(θ) u``. Shared end
    normals are emitted once. Returns an array (k, 2).
    """
    if theta_hi < theta_lo:
        raise ValueError(f"empty orientation interval [{theta_lo}, {theta_hi}]")
    if not (0 < max_half_width < math.pi / 2):
        raise ValueError("max_half_width must be in (0, pi/2)")
    u = np.asarray(u, dtype=float)
    width = theta_hi - theta_lo
    if width <= 1e-15:
        return rotate(u, theta_lo)[None, :]
    pieces = max(1, math.ceil(width / (2 * max_half_width) - 1e-12))
    edges = np.linspace(theta_lo, theta_hi, pieces + 1)
    h = width / (2 * pieces)
    out = [rotate(u, edges[0])]
    for k in range(pieces):
        out.append(rotate(u, 0.5 * (edges[k] + edges[k + 1])) / math.cos(h))
        out.append(rotate(u, edges[k + 1]))
    return np.array(out)


def arc_rows(
    a: np.ndarray, b: np.ndarray, theta_lo: float, theta_hi: float, max_half_width: float = MAX_ARC_HALF_WIDTH
) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``(A', b')`` in ``p`` implying ``a_r · R(θ)ᵀ p <= b_r`` for every row r and every θ in range."""
    rows, rhs = [], []
    for a_r, b_r in zip(np.asarray(a, dtype=float), np.asarray(b, dtype=float), strict=True):
        w = arc_normals(a_r, theta_lo, theta_hi, max_half_width)
        rows.append(w)
        rhs.append(np.full(len(w), b_r))
    return np.vstack(rows), np.concatenate(rhs)


def big_m(row: np.ndarray, lower: np.ndarray, upper: np.ndarray, rhs: float = 0.0) -> float:
    """Smallest ``M >= 0`` such that ``row @ x <= rhs + M`` holds for every ``x`` in the box [lower, upper].

    Raises ``ValueError`` for infinite bounds (every variable of a big-M row must be bounded).
    """
    c = np.asarray(row, dtype=float)
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    if c.shape != lo.shape or c.shape != hi.shape:
        raise ValueError(f"row {c.shape} and bounds {lo.shape}/{hi.shape} differ in shape")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("big-M needs finite bounds on every variable of the row")
    return max(0.0, float(np.sum(np.maximum(c * lo, c * hi))) - rhs)

"""Planar primitives shared by the MIP rows, the verifier's exact checks and the environment: angle
wrapping, rotations, edge normals (one definition each).

Conventions: angles in radians; :func:`wrap_angle` maps to ``[-pi, pi)``. ``R(theta)`` rotates
counter-clockwise. A polygon's vertices are counter-clockwise, edge ``k`` runs from vertex ``k`` to
vertex ``k + 1`` (cyclically), and its outward unit normal is the edge direction turned by ``-pi/2``.
The verifier shares these arithmetic helpers with the MIP, not its models.
"""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(theta: float | np.ndarray) -> float | np.ndarray:
    """``theta`` wrapped to ``[-pi, pi)`` (floats stay floats, arrays are wrapped elementwise)."""
    if isinstance(theta, np.ndarray):
        return (theta + math.pi) % (2 * math.pi) - math.pi
    return (float(theta) + math.pi) % (2 * math.pi) - math.pi


def rotation(theta: float) -> np.ndarray:
    """The 2x2 counter-clockwise rotation matrix R(theta)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def rotate(u: np.ndarray, theta: float) -> np.ndarray:
    """``R(theta) @ u`` for vectors ``u`` of shape (2,) or rows of shape (k, 2)."""
    c, s = math.cos(theta), math.sin(theta)
    u = np.asarray(u, dtype=float)
    return np.stack([c * u[..., 0] - s * u[..., 1], s * u[..., 0] + c * u[..., 1]], axis=-1)


def edge_vectors(vertices: np.ndarray) -> np.ndarray:
    """Edge vectors ``v[k + 1] - v[k]`` (k, 2) of a closed polygon."""
    v = np.asarray(vertices, dtype=float)
    return np.roll(v, -1, axis=0) - v


def unit_normals(edges: np.ndarray) -> np.ndarray:
    """Outward unit normals (k, 2) of the edge vectors of a counter-clockwise polygon."""
    return np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]


def edge_normals(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit normals ``n`` (k, 2) and offsets ``n_k . v_k`` (k,) of a counter-clockwise convex
    polygon: the polygon is ``{p : n @ p <= offsets}``."""
    v = np.asarray(vertices, dtype=float)
    n = unit_normals(edge_vectors(v))
    return n, np.einsum("ij,ij->i", n, v)

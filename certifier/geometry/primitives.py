"""Planar primitives shared by the MIP rows, the verifier's exact checks and the environment: angle
wrapping and orientation intervals, rotations, edge normals (one definition each).

Conventions: angles in radians; :func:`wrap_angle` maps to ``[-pi, pi)``, :func:`angle_distance`
is the distance on the circle. ``R(theta)`` rotates counter-clockwise (:func:`rotation` as a
matrix; :func:`rotate` / :func:`unrotate` apply ``R`` / ``R.T`` to vectors, per vector angles
allowed; ``rotate_xy`` / ``unrotate_xy`` on components, for scalar loops). A polygon's vertices
are counter-clockwise, edge ``k`` runs from vertex ``k`` to vertex ``k + 1`` (cyclically), and its
outward unit normal is the edge direction turned by ``-pi/2``.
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


def interval_index(theta: float | np.ndarray, n_intervals: int) -> int | np.ndarray:
    """Index ``j`` of the orientation interval ``[-pi + j w, -pi + (j + 1) w)``, ``w = 2 pi / n``,
    that holds ``theta`` (wrapped first); an int for a float, an int array for an array."""
    w = 2 * math.pi / n_intervals
    if isinstance(theta, np.ndarray):
        return np.floor(((theta + math.pi) % (2 * math.pi)) / w).astype(int) % n_intervals
    return int(math.floor(((float(theta) + math.pi) % (2 * math.pi)) / w)) % n_intervals


def _cos_sin(theta: float | np.ndarray) -> tuple[float | np.ndarray, float | np.ndarray]:
    """``cos``, ``sin`` of a float (``math``) or elementwise of an array (``numpy``)."""
    if isinstance(theta, np.ndarray):
        return np.cos(theta), np.sin(theta)
    t = float(theta)
    return math.cos(t), math.sin(t)


def rotation(theta: float) -> np.ndarray:
    """The 2x2 counter-clockwise rotation matrix R(theta)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def rotate_xy(x: float | np.ndarray, y: float | np.ndarray, theta: float | np.ndarray) -> tuple:
    """Components of ``R(theta) @ (x, y)``; floats or arrays, broadcast together (plain floats stay
    plain, for scalar inner loops)."""
    c, s = _cos_sin(theta)
    return c * x - s * y, s * x + c * y


def unrotate_xy(x: float | np.ndarray, y: float | np.ndarray, theta: float | np.ndarray) -> tuple:
    """Components of ``R(theta).T @ (x, y)`` (the inverse rotation), like :func:`rotate_xy`."""
    c, s = _cos_sin(theta)
    return c * x + s * y, c * y - s * x


def rotate(u: np.ndarray, theta: float | np.ndarray) -> np.ndarray:
    """``R(theta) @ u`` for vectors ``u`` of shape (..., 2); an array ``theta`` rotates each vector
    by its own angle (broadcast against ``u[..., 0]``)."""
    u = np.asarray(u, dtype=float)
    return np.stack(rotate_xy(u[..., 0], u[..., 1], theta), axis=-1)


def unrotate(u: np.ndarray, theta: float | np.ndarray) -> np.ndarray:
    """``R(theta).T @ u`` for vectors ``u`` of shape (..., 2) (world to body frame), like :func:`rotate`."""
    u = np.asarray(u, dtype=float)
    return np.stack(unrotate_xy(u[..., 0], u[..., 1], theta), axis=-1)


def angle_distance(a: float, b: float) -> float:
    """``|a - b|`` on the circle, in ``[0, pi]`` (exact IEEE remainder, no rounding of the wrap)."""
    return abs(math.remainder(a - b, 2 * math.pi))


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

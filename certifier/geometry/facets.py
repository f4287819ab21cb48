"""The object's boundary as an ordered walk of contact features, and the pairwise contact relations.

A *facet* is a boundary edge of the object's outer boundary, walked counter-clockwise (object on the
left), with its outward unit normal computed with ``atan2`` (correct for any slope). At every
concave (reflex) corner a *vertex point* is inserted into the walk between its two edges: a point
contact there touches both edges, so it carries both adjacent outward normals ``(n_prev, n_next)``.

Contact relations (all ordered pairs ``(i, j)`` with ``i != j``, symmetric, de-duplicated), with
``N(i)`` the normals of feature ``i`` (one for a facet, two for a vertex point) and ``C(i)`` the cone
they span (a single ray for a facet, the arc from ``n_next`` to ``n_prev`` for a vertex point):

* **antipodal** — ``C(i)`` and ``C(j)`` contain opposite directions (within ``angle_tol``). This is
  the exact condition for two point contacts to pinch the object: the free translations
  ``{d : n . d <= 0 for all n in N(i) | N(j)}`` then have empty interior (a zero-area slice).
* **parallel** — some ``n in N(i)`` and ``m in N(j)`` are parallel (same or opposite direction).
* **non_parallel** — not parallel (the complement among ``i != j``).
* **different_direction** — no ``n in N(i)`` has the same direction as any ``m in N(j)``
  (the thesis' "non-co-directional"; opposite facets are included).

These replace the reference code's float-equality and count-based definitions (formulation.md §1.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from certifier.geometry.primitives import wrap_angle
from certifier.geometry.shape import Shape

#: Default angular tolerance (radians) when comparing normal directions.
ANGLE_TOL = 1e-9
#: A corner is concave when the walk turns clockwise by more than this (relative cross product).
CONCAVE_TOL = 1e-10

RELATIONS = ("antipodal", "parallel", "non_parallel", "different_direction")


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _unit_from_angle(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def outward_normal_angle(start: np.ndarray, end: np.ndarray) -> float:
    """Angle (radians, in (-pi, pi]) of the outward normal of a CCW boundary edge ``start -> end``.

    The object lies on the left of a counter-clockwise walk, so the outward normal is the edge
    direction rotated by -pi/2: ``atan2(dy, dx) - pi/2``, wrapped to (-pi, pi].
    """
    d = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
    a = wrap_angle(math.atan2(float(d[1]), float(d[0])) - math.pi / 2)
    return math.pi if a == -math.pi else a  # atan2's range: a normal pointing to -x has angle pi


@dataclass(frozen=True)
class Facet:
    """One contact feature of the boundary walk: an edge, or a vertex point at a concave corner."""

    index: int
    start: np.ndarray
    end: np.ndarray
    normal: np.ndarray
    is_vertex_point: bool
    normals: tuple[np.ndarray, ...]

    def point(self, rho: float) -> np.ndarray:
        """The boundary point ``start + rho * (end - start)`` for ``rho`` in [0, 1] (body frame)."""
        if not 0.0 <= rho <= 1.0:
            raise ValueError(f"facet parameter rho must lie in [0, 1], got {rho}")
        return self.start + rho * (self.end - self.start)

    @property
    def length(self) -> float:
        """Edge length in metres (0 for a vertex point)."""
        return float(np.linalg.norm(self.end - self.start))

    @property
    def angles(self) -> tuple[float, ...]:
        """Angles (radians) of :attr:`normals`, each in (-pi, pi]."""
        return tuple(math.atan2(float(n[1]), float(n[0])) for n in self.normals)

    def __repr__(self) -> str:
        kind = "vertex point" if self.is_vertex_point else "facet"
        return (f"Facet({self.index}, {kind}, start={np.round(self.start, 6).tolist()}, "
                f"end={np.round(self.end, 6).tolist()}, normal={np.round(self.normal, 6).tolist()})")


def _build_facets(boundary: np.ndarray) -> list[Facet]:
    k = len(boundary)
    edges = []
    for i in range(k):
        a, b = boundary[i], boundary[(i + 1) % k]
        edges.append((a, b, _unit_from_angle(outward_normal_angle(a, b))))
    out: list[Facet] = []

    def add(start, end, normal, is_vp, normals):
        out.append(Facet(index=len(out), start=_frozen(start), end=_frozen(end), normal=_frozen(normal),
                         is_vertex_point=is_vp, normals=tuple(_frozen(n) for n in normals)))

    for i in range(k):
        a, b, n = edges[i]
        add(a, b, n, False, (n,))
        # corner at b, between edge i and edge i+1
        a2, b2, n2 = edges[(i + 1) % k]
        d1, d2 = b - a, b2 - a2
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        if cross < -CONCAVE_TOL * np.linalg.norm(d1) * np.linalg.norm(d2):
            s = n + n2
            add(b, b, s / np.linalg.norm(s), True, (n, n2))
    return out


@lru_cache(maxsize=256)
def _facets_cached(shape: Shape) -> tuple[Facet, ...]:
    return tuple(_build_facets(shape.boundary))


def facets(shape: Shape) -> list[Facet]:
    """The boundary walk of ``shape`` (counter-clockwise, starting at ``shape.boundary[0]``).

    Edges appear in order; each concave corner appears as a vertex point right after the edge that
    ends there. Cached per shape (the returned list is a fresh copy of immutable facets).
    """
    return list(_facets_cached(shape))


# ------------------------------------------------------------------------------------------------
# contact relations


def _cone(f: Facet) -> tuple[float, float]:
    """The normal cone of a feature as (start angle, CCW width) in radians."""
    if not f.is_vertex_point:
        return math.atan2(float(f.normal[1]), float(f.normal[0])), 0.0
    n_prev, n_next = f.normals
    # at a concave corner of a CCW walk the normal turns clockwise: the arc runs CCW from n_next to n_prev
    a0 = math.atan2(float(n_next[1]), float(n_next[0]))
    a1 = math.atan2(float(n_prev[1]), float(n_prev[0]))
    return a0, (a1 - a0) % (2 * math.pi)


def _arc_distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Angular distance between two arcs (start, width) on the circle (0 when they overlap)."""
    two_pi = 2 * math.pi
    d_ab = (b[0] - a[0]) % two_pi  # CCW from the start of a to the start of b
    d_ba = (a[0] - b[0]) % two_pi
    gaps = [d_ab - a[1], d_ba - b[1]]
    if min(gaps) <= 0:
        return 0.0
    return min(gaps)


def _angle_between(u: np.ndarray, v: np.ndarray) -> float:
    """Unsigned angle between two unit vectors, robust near 0 and pi."""
    return math.atan2(abs(float(u[0] * v[1] - u[1] * v[0])), float(u @ v))


@dataclass(frozen=True)
class ContactRelations:
    """Pairwise relations between the features of a boundary walk (ordered pairs, ``i != j``)."""

    antipodal: frozenset[tuple[int, int]]
    parallel: frozenset[tuple[int, int]]
    non_parallel: frozenset[tuple[int, int]]
    different_direction: frozenset[tuple[int, int]]

    def of(self, relation: str, i: int) -> frozenset[int]:
        """The features ``j`` with ``(i, j)`` in ``relation`` (one of :data:`RELATIONS`)."""
        if relation not in RELATIONS:
            raise ValueError(f"unknown contact relation {relation!r}; expected one of {', '.join(RELATIONS)}")
        pairs: frozenset[tuple[int, int]] = getattr(self, relation)
        return frozenset(j for (a, j) in pairs if a == i)


def _relations(fs: tuple[Facet, ...], angle_tol: float) -> ContactRelations:
    cones = [_cone(f) for f in fs]
    anti, par, npar, diff = set(), set(), set(), set()
    for i, fi in enumerate(fs):
        opposite = ((cones[i][0] + math.pi), cones[i][1])
        for j, fj in enumerate(fs):
            if i == j:
                continue
            if _arc_distance(opposite, cones[j]) <= angle_tol:
                anti.add((i, j))
            angles = [_angle_between(n, m) for n in fi.normals for m in fj.normals]
            if any(a <= angle_tol or a >= math.pi - angle_tol for a in angles):
                par.add((i, j))
            else:
                npar.add((i, j))
            if all(a > angle_tol for a in angles):
                diff.add((i, j))
    return ContactRelations(antipodal=frozenset(anti), parallel=frozenset(par),
                            non_parallel=frozenset(npar), different_direction=frozenset(diff))


@lru_cache(maxsize=256)
def _relations_cached(shape: Shape, angle_tol: float) -> ContactRelations:
    return _relations(_facets_cached(shape), angle_tol)


def contact_relations(shape: Shape, angle_tol: float = ANGLE_TOL) -> ContactRelations:
    """The antipodal / parallel / non-parallel / different-direction relations of ``facets(shape)``.

    ``angle_tol`` (radians) is the tolerance of every direction comparison. See the module docstring
    for the definitions. Cached per (shape, tolerance).
    """
    if not (angle_tol >= 0 and math.isfinite(angle_tol)):
        raise ValueError(f"angle_tol must be a non-negative finite angle in radians, got {angle_tol}")
    return _relations_cached(shape, float(angle_tol))

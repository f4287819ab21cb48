"""Seeded irregular shapes: unions of 2-3 overlapping random convex polygons, 3-8 cm across.

This is the generator of the irregular-shape benchmark and corpus (shape spec ``irregular:SEED``).
It models what a user gets from a CAD outline: a few convex pieces fused into one simple polygon.

The generator, exactly (``rng = numpy.random.default_rng(seed)``; every number below is one draw
from it, in this order, and a rejected draw simply continues with the same stream, so a seed always
yields the same shape):

1. ``k = rng.integers(2, 4)`` convex parts (2 or 3) and an overall size ``S = rng.uniform(0.03, 0.08)``
   metres.
2. Each part (in unit-free coordinates): ``m = rng.integers(3, 7)`` vertices (3-6) on an ellipse
   with semi-axes ``1`` and ``b = rng.uniform(0.35, 1.0)``, at the angles
   ``a0 + (2 pi / m) * (j + u_j)`` for ``j = 0 .. m-1`` with ``a0 = rng.uniform(0, 2 pi)`` and
   ``u = rng.uniform(-0.35, 0.35, m)``, rotated by ``rng.uniform(0, 2 pi)`` and scaled by
   ``rng.uniform(0.6, 1.0)`` (points on an ellipse are in convex position). Part 0 is centred at the
   origin; part ``i > 0`` is centred at the centre of part ``rng.integers(0, i)`` plus an offset of
   length ``rng.uniform(0.3, 0.9)`` in direction ``rng.uniform(0, 2 pi)``.
3. The draw is rejected (and step 1 repeats with the continuing stream) unless: every part has all
   its interior angles below ``MAX_PART_ANGLE`` and all edges at least ``MIN_EDGE_FRACTION`` of its
   diameter; each part ``i > 0`` overlaps the union of the previous parts by at least
   ``MIN_OVERLAP`` of its own area and adds at least ``MIN_GAIN`` of its own area outside it; the
   union is one polygon without holes.
4. The union is scaled so that its diameter (largest distance between two vertices) is ``S``,
   rounded to a micrometre grid, and must then be a valid simple polygon whose edges are all at
   least ``MIN_EDGE`` long (else rejected as in step 3). It is decomposed into convex parts with
   disjoint interiors (:meth:`Shape.from_polygon`) and centred at its area centroid.

After ``MAX_ATTEMPTS`` rejected draws a :class:`ShapeError` is raised (never observed; the
acceptance rate is high).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from certifier.errors import ShapeError
from certifier.geometry.primitives import edge_vectors, rotation
from certifier.geometry.shape import Shape

#: Bounds (metres) of the overall size, the largest distance between two points of the shape.
SIZE_RANGE = (0.03, 0.08)
#: Number of convex parts, inclusive bounds.
PARTS_RANGE = (2, 3)
#: Vertices per convex part, inclusive bounds.
VERTICES_RANGE = (3, 6)
#: A part's interior angles must stay below this (radians); flatter vertices are near-degenerate.
MAX_PART_ANGLE = math.radians(170.0)
#: A part's edges must be at least this fraction of its diameter.
MIN_EDGE_FRACTION = 0.08
#: Each added part overlaps the union so far by at least this fraction of its area.
MIN_OVERLAP = 0.08
#: Each added part contributes at least this fraction of its area outside the union so far.
MIN_GAIN = 0.25
#: Shortest accepted edge of the final outline (metres).
MIN_EDGE = 1e-3
#: Coordinate grid of the outline (metres), as for the random polygons.
GRID = 1e-6
#: Rejected draws before giving up.
MAX_ATTEMPTS = 1000


@dataclass(frozen=True)
class IrregularDraw:
    """One accepted draw: the convex ``parts`` (metres, same frame as ``shape``) and the shape."""

    seed: int
    parts: tuple[np.ndarray, ...]
    shape: Shape
    attempts: int


def _part(rng: np.random.Generator) -> np.ndarray:
    """One random convex polygon in unit-free coordinates, centred at the origin."""
    m = int(rng.integers(VERTICES_RANGE[0], VERTICES_RANGE[1] + 1))
    b = rng.uniform(0.35, 1.0)
    angles = rng.uniform(0.0, 2 * math.pi) + (2 * math.pi / m) * (np.arange(m) + rng.uniform(-0.35, 0.35, m))
    phi = rng.uniform(0.0, 2 * math.pi)
    scale = rng.uniform(0.6, 1.0)
    pts = np.column_stack([np.cos(angles), b * np.sin(angles)])
    return scale * pts @ rotation(phi).T  # rows rotated by phi


def _part_ok(pts: np.ndarray) -> bool:
    """Convex, counter-clockwise, no near-flat vertex, no short edge."""
    k = len(pts)
    edges = edge_vectors(pts)
    lengths = np.linalg.norm(edges, axis=1)
    diameter = max(np.linalg.norm(pts[i] - pts[j]) for i in range(k) for j in range(i + 1, k))
    if lengths.min() < MIN_EDGE_FRACTION * diameter:
        return False
    for i in range(k):
        a, b = -edges[i - 1], edges[i]
        cross = a[0] * b[1] - a[1] * b[0]  # negative for a convex ccw vertex
        angle = math.atan2(abs(cross), float(np.dot(a, b)))
        if cross > 0 or angle > MAX_PART_ANGLE:
            return False
    return True


def _draw(rng: np.random.Generator) -> tuple[list[np.ndarray], Polygon, float] | None:
    """One attempt of steps 1-3: (parts, their union, target size S), or None if rejected."""
    k = int(rng.integers(PARTS_RANGE[0], PARTS_RANGE[1] + 1))
    size = rng.uniform(*SIZE_RANGE)
    parts: list[np.ndarray] = []
    for i in range(k):
        pts = _part(rng)
        if i > 0:
            anchor = parts[int(rng.integers(0, i))].mean(axis=0)
            r, d = rng.uniform(0.3, 0.9), rng.uniform(0.0, 2 * math.pi)
            pts = pts + anchor + r * np.array([math.cos(d), math.sin(d)])
        parts.append(pts)
    if not all(_part_ok(p) for p in parts):
        return None
    union = Polygon(parts[0])
    for p in parts[1:]:
        poly = Polygon(p)
        if poly.intersection(union).area < MIN_OVERLAP * poly.area:
            return None
        if poly.difference(union).area < MIN_GAIN * poly.area:
            return None
        union = union.union(poly)
    if union.geom_type != "Polygon" or len(union.interiors) > 0:
        return None
    return parts, union, size


def _outline(union: Polygon, scale: float) -> np.ndarray | None:
    """Step 4: the scaled outline on the grid, or None if it is not an acceptable simple polygon."""
    ring = shapely.geometry.polygon.orient(union, sign=1.0).exterior
    pts = np.round(np.asarray(ring.coords)[:-1] * scale / GRID) * GRID
    if not Polygon(pts).is_valid:
        return None
    if np.linalg.norm(edge_vectors(pts), axis=1).min() < MIN_EDGE:
        return None
    return pts


def _diameter(pts: np.ndarray) -> float:
    """Largest distance between two of the points."""
    d = pts[:, None, :] - pts[None, :, :]
    return float(np.sqrt((d ** 2).sum(axis=-1)).max())


def irregular_draw(seed: int) -> IrregularDraw:
    """The accepted draw of ``seed`` (see the module docstring for the exact generator)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ShapeError(f"irregular shape seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    for attempt in range(1, MAX_ATTEMPTS + 1):
        drawn = _draw(rng)
        if drawn is None:
            continue
        parts, union, size = drawn
        outline_unit = np.asarray(shapely.geometry.polygon.orient(union, sign=1.0).exterior.coords)[:-1]
        scale = size / _diameter(outline_unit)
        pts = _outline(union, scale)
        if pts is None:
            continue
        try:
            shape = Shape.from_polygon(pts, name=f"irregular-{int(seed)}")
        except ShapeError:
            continue
        shift = np.asarray(Polygon(pts).centroid.coords[0])
        scaled = tuple(p * scale - shift for p in parts)
        return IrregularDraw(seed=int(seed), parts=scaled, shape=shape, attempts=attempt)
    raise ShapeError(f"irregular:{seed}: no acceptable draw in {MAX_ATTEMPTS} attempts")


def irregular_shape(seed: int) -> Shape:
    """The seeded irregular shape ``irregular:SEED`` (same seed -> same shape)."""
    return irregular_draw(seed).shape

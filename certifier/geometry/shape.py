"""The object model: a planar rigid shape as a union of convex polygons in its body frame.

Convention used everywhere in the project: the object at pose ``q = (x, y, theta)`` occupies
``(x, y) + R(theta) @ O`` where ``O`` is the union of the parts below, expressed in the body frame
whose origin is the area centroid. Units are metres.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from certifier.errors import FormatError, ShapeError
from certifier.jsonio import atomic_write, load_json

#: Absolute geometric tolerance in metres (1e-9 m = 1 nm) used by validation and comparisons.
GEOM_TOL = 1e-9
#: Vertices closer than this (metres) count as repeated.
MIN_VERTEX_GAP = 1e-7
#: Smallest accepted part area in square metres (1 mm^2).
MIN_PART_AREA = 1e-6

JSON_FORMAT = "certgrasp.shape"


def _as_points(points: Any, what: str) -> np.ndarray:
    """Convert ``points`` to a float (k, 2) array with clear errors for bad input."""
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{what}: vertices must be numbers, got {points!r}") from exc
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ShapeError(f"{what}: expected a list of [x, y] vertices, got array of shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{what}: vertices contain non-finite coordinates (NaN or inf)")
    if len(arr) < 3:
        raise ShapeError(f"{what}: a polygon needs at least 3 vertices, got {len(arr)}")
    return arr


def signed_area(poly: np.ndarray) -> float:
    """Signed area of a closed polygon given as (k, 2) vertices (positive when counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _check_simple(poly: np.ndarray, what: str) -> None:
    """Reject repeated vertices, zero area and self-intersections of a closed polygon."""
    gaps = np.linalg.norm(poly - np.roll(poly, -1, axis=0), axis=1)
    if np.any(gaps < MIN_VERTEX_GAP):
        i = int(np.argmin(gaps))
        raise ShapeError(f"{what}: repeated vertex {poly[i].tolist()} (consecutive vertices coincide)")
    from scipy.spatial import cKDTree

    close = sorted(cKDTree(poly).query_pairs(MIN_VERTEX_GAP))  # O(k log k), not a double loop
    if close:
        i, j = close[0]
        raise ShapeError(f"{what}: repeated vertex {poly[i].tolist()} (vertices {i} and {j})")
    area = abs(signed_area(poly))
    if area < MIN_PART_AREA and abs(Polygon(poly).buffer(0).area) < MIN_PART_AREA:
        raise ShapeError(f"{what}: zero-area (degenerate) polygon, area {area:.3g} m^2")
    ring = Polygon(poly)
    if not ring.is_valid:
        reason = shapely.is_valid_reason(ring)
        raise ShapeError(f"{what}: self-intersecting polygon ({reason})")
    if area < MIN_PART_AREA:
        raise ShapeError(f"{what}: zero-area (degenerate) polygon, area {area:.3g} m^2")


def _drop_collinear(poly: np.ndarray) -> np.ndarray:
    """Remove vertices lying on the segment between their neighbours (the region is unchanged)."""
    keep = []
    k = len(poly)
    for i in range(k):
        a, b, c = poly[i - 1], poly[i], poly[(i + 1) % k]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        scale = np.linalg.norm(b - a) * np.linalg.norm(c - b)
        if abs(cross) > 1e-10 * max(scale, 1e-300):
            keep.append(i)
    return poly[keep]


def normalise_convex_part(points: Any, what: str = "part") -> np.ndarray:
    """Validate a convex polygon and return it counter-clockwise without collinear vertices.

    Raises :class:`ShapeError` for non-finite, repeated, degenerate, self-intersecting or
    non-convex input.
    """
    poly = _as_points(points, what)
    _check_simple(poly, what)
    if signed_area(poly) < 0:
        poly = poly[::-1]
    poly = _drop_collinear(poly)
    k = len(poly)
    for i in range(k):
        a, b, c = poly[i - 1], poly[i], poly[(i + 1) % k]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if cross < 0:
            raise ShapeError(f"{what}: polygon is not convex (reflex vertex at {b.tolist()})")
    return poly.copy()


@dataclass(frozen=True, eq=False)
class Shape:
    """A planar rigid object: a connected union of convex parts with disjoint interiors.

    Build one with :meth:`from_parts`, :meth:`from_polygon` or :meth:`from_json`; those validate and
    put the body origin at the area centroid. ``parts`` holds counter-clockwise vertex arrays in the
    body frame (metres).
    """

    parts: tuple[np.ndarray, ...]
    name: str = "shape"
    #: True when parts may overlap (dilated planning shapes); physics shapes never overlap.
    overlapping: bool = False

    # ----------------------------------------------------------------------------------------
    # constructors
    @classmethod
    def from_parts(
        cls, parts: Iterable[Any], name: str = "shape", recenter: bool = True, allow_overlap: bool = False
    ) -> Shape:
        """Build a shape from convex parts (each a list of [x, y] vertices).

        Parts may touch along edges but must not overlap (unless ``allow_overlap``, used for
        dilated planning shapes), and their union must be connected and free of holes. With
        ``recenter`` (default) the shape is translated so that its area centroid is the body origin.
        """
        if isinstance(parts, (str, bytes)) or not isinstance(parts, Iterable):
            raise ShapeError(f"{name}: parts must be a list of polygons (lists of [x, y] vertices), "
                             f"got {type(parts).__name__}")
        arrays = [normalise_convex_part(p, f"{name}: part {i}") for i, p in enumerate(parts)]
        if not arrays:
            raise ShapeError(f"{name}: a shape needs at least one part")
        polys = [Polygon(a) for a in arrays]
        for i in range(len(polys) if not allow_overlap else 0):
            for j in range(i + 1, len(polys)):
                overlap = polys[i].intersection(polys[j]).area
                if overlap > max(1e-12, 1e-9 * min(polys[i].area, polys[j].area)):
                    raise ShapeError(
                        f"{name}: parts {i} and {j} overlap (area {overlap:.3g} m^2); "
                        "parts must have disjoint interiors"
                    )
        union = shapely.union_all(polys).buffer(0)
        if union.geom_type != "Polygon":
            raise ShapeError(
                f"{name}: the union of the parts is not connected ({union.geom_type}); "
                "parts must share edge segments, not just corners"
            )
        if len(union.interiors) > 0:
            raise ShapeError(f"{name}: the union of the parts has {len(union.interiors)} hole(s); "
                             "holes are not supported")
        if recenter:
            c = np.array(union.centroid.coords[0])
            arrays = [a - c for a in arrays]
        for a in arrays:
            a.setflags(write=False)
        return cls(parts=tuple(arrays), name=str(name), overlapping=allow_overlap)

    @classmethod
    def from_polygon(cls, vertices: Any, name: str = "shape", recenter: bool = True) -> Shape:
        """Build a shape from a simple (possibly non-convex) polygon, decomposed into convex parts."""
        from certifier.geometry.decompose import convex_decomposition

        poly = _as_points(vertices, name)
        _check_simple(poly, name)
        if signed_area(poly) < 0:
            poly = poly[::-1]
        try:
            return cls.from_parts(convex_decomposition(poly), name=name, recenter=recenter)
        except ShapeError as exc:
            raise ShapeError(f"{name}: the convex decomposition of this valid polygon gave an invalid part "
                             f"({exc}); simplify the polygon (fewer or less clustered vertices)") from exc

    # ----------------------------------------------------------------------------------------
    # derived geometry
    @cached_property
    def polygon(self) -> Polygon:
        """The union of the parts as one shapely polygon (body frame)."""
        return shapely.union_all([Polygon(p) for p in self.parts]).buffer(0)

    @cached_property
    def boundary(self) -> np.ndarray:
        """Outer boundary vertices, counter-clockwise, without repetition or collinear vertices."""
        ring = shapely.geometry.polygon.orient(self.polygon, sign=1.0).exterior
        pts = np.asarray(ring.coords)[:-1]
        return _drop_collinear(pts)

    @cached_property
    def polar_moment_of_area(self) -> float:
        """Second moment of area about the body origin (m^4) of the union of the parts, so that
        overlapping parts count their overlap once (times the density: the moment of inertia)."""
        x, y = self.boundary[:, 0], self.boundary[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        return float(np.sum(cross * (x * x + x * xn + xn * xn + y * y + y * yn + yn * yn)) / 12.0)

    @property
    def centroid(self) -> tuple[float, float]:
        """Area centroid of the union in the body frame (the origin, up to rounding, once centred)."""
        c = self.polygon.centroid
        return (float(c.x), float(c.y))

    @property
    def area(self) -> float:
        """Area in square metres."""
        return float(self.polygon.area)

    @cached_property
    def circumradius(self) -> float:
        """Largest distance from the body origin (area centroid) to a point of the object, metres."""
        return float(max(np.linalg.norm(p, axis=1).max() for p in self.parts))

    @property
    def vertices(self) -> np.ndarray:
        """All part vertices stacked (with repetitions where parts share vertices)."""
        return np.vstack(self.parts)

    @cached_property
    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned bounding box (xmin, ymin, xmax, ymax) in the body frame."""
        v = self.vertices
        return (float(v[:, 0].min()), float(v[:, 1].min()), float(v[:, 0].max()), float(v[:, 1].max()))

    # ----------------------------------------------------------------------------------------
    # serialisation
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict ``{"format", "name", "parts": [[[x, y], ...], ...]}``."""
        return {
            "format": JSON_FORMAT,
            "name": self.name,
            "parts": parts_as_list(self.parts),
            **({"overlapping": True} if self.overlapping else {}),
        }

    def to_json(self, path: str | Path | None = None, indent: int | None = 2) -> str:
        """Serialise to JSON (exact: floats are written with full precision); optionally save."""
        text = json.dumps(self.to_dict(), indent=indent)
        if path is not None:
            atomic_write(path, text + "\n")
        return text

    @classmethod
    def from_dict(cls, data: Any, recenter: bool | None = None) -> Shape:
        """Inverse of :meth:`to_dict`.

        ``recenter=None`` (default) moves the shape to its area centroid only when it is off by more
        than :data:`GEOM_TOL` (a stored, already centred shape keeps its exact coordinates, so its
        digest is unchanged); True always recentres, False never does. :func:`centring_offset` tells
        how far a description is off-centre.
        """
        if not isinstance(data, dict) or "parts" not in data:
            raise FormatError("shape JSON must be an object with a 'parts' list of polygons")
        fmt = data.get("format", JSON_FORMAT)
        if fmt != JSON_FORMAT:
            raise FormatError(f"shape JSON has format {fmt!r}, expected {JSON_FORMAT!r}")
        parts = data["parts"]
        if not isinstance(parts, list) or not parts:
            raise FormatError("shape JSON: 'parts' must be a non-empty list of polygons")
        name = data.get("name", "shape")
        if not isinstance(name, str):
            raise FormatError("shape JSON: 'name' must be a string")
        overlap = bool(data.get("overlapping", False))
        shape = cls.from_parts(parts, name=name, recenter=bool(recenter), allow_overlap=overlap)
        if recenter is None and math.hypot(*shape.centroid) > GEOM_TOL:
            shape = cls.from_parts(parts, name=name, recenter=True, allow_overlap=overlap)
        return shape

    @classmethod
    def from_json(cls, text_or_path: str | Path, recenter: bool | None = None) -> Shape:
        """Load from a JSON string or a path to a JSON file; errors name the file and the problem.
        ``recenter`` as in :meth:`from_dict` (default: recentre an off-centre description)."""
        data, _ = load_json(text_or_path, "shape")
        return cls.from_dict(data, recenter=recenter)

    # ----------------------------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Shape):
            return NotImplemented
        return self.name == other.name and len(self.parts) == len(other.parts) and all(
            a.shape == b.shape and np.array_equal(a, b) for a, b in zip(self.parts, other.parts, strict=True)
        )

    def __hash__(self) -> int:
        return hash((self.name, tuple(tuple(map(tuple, p)) for p in self.parts)))

    def __repr__(self) -> str:
        return f"Shape(name={self.name!r}, parts={len(self.parts)}, area={self.area * 1e4:.1f} cm^2)"


def centring_offset(text_or_path: str | Path) -> tuple[float, float]:
    """The area centroid (metres) of a shape description as written: what :meth:`Shape.from_json`
    subtracts when it recentres it (reported to the user by the CLI)."""
    return Shape.from_json(text_or_path, recenter=False).centroid


def shape_digest(shape: Shape) -> str:
    """A stable hex digest of the shape geometry (used for cache keys and certificate hashes)."""
    import hashlib

    h = hashlib.sha256()
    for p in shape.parts:
        h.update(np.ascontiguousarray(p, dtype="<f8").tobytes())
        h.update(b"|")
    return h.hexdigest()


def parts_as_list(parts: Sequence[np.ndarray]) -> list[list[list[float]]]:
    """Plain nested lists of part vertices (for JSON)."""
    return [[[float(x), float(y)] for x, y in p] for p in parts]

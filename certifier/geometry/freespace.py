"""Free space around the object as few convex regions in H-representation (body frame).

Construction. For every convex part ``P_k`` and every edge ``e`` of it, let ``H(e)`` be the closed
outer half-plane of ``e``. A point lies outside ``interior(P_k)`` exactly when it lies in ``H(e)`` for
some edge of ``P_k``. Hence, choosing one edge ``e_k`` per part, the convex set
``box ∩ H(e_1) ∩ ... ∩ H(e_K)`` is disjoint from ``interior(O)`` by construction, and the union over
all choices is exactly ``box \\ interior(O)``. The cells of the arrangement of all edge lines inside
the box are each wholly inside or outside every such set, so picking few choices that cover every
free cell is a set-cover problem: solved exactly with a small MILP (HiGHS, one thread) when the
candidate list is small, greedily otherwise, then pruned of redundant regions. The count is thus
optimal over this candidate family (one supporting edge line per part), not a proven global minimum
convex cover; for a convex k-gon it is k, which is the true minimum.

Tolerance: arrangement cells smaller than :data:`SLIVER_AREA` (1e-14 m^2) are ignored, so the union
equals ``box \\ interior(O)`` up to such slivers (the tests assert a symmetric difference below
1e-12 m^2).

Regions may overlap each other (that only gives the planner more freedom); together they cover
``box \\ interior(O)`` and none meets ``interior(O)``. Rows are unit-normalised; the four box rows are
always kept, so every region is bounded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from certifier.errors import ShapeError
from certifier.geometry.facets import Facet, _facets_cached
from certifier.geometry.primitives import edge_normals
from certifier.geometry.shape import Shape

Box = tuple[float, float, float, float]

#: Largest number of edge choices enumerated exhaustively (product of part edge counts).
MAX_ENUMERATED = 20000
#: Largest candidate count whose pairwise dominance is checked (a matrix product of that size).
MAX_DOMINANCE = 600
#: Largest candidate count for which the set cover is solved exactly by MILP.
MAX_EXACT_CANDIDATES = 3000
#: Time limit (s) of the exact set-cover MILP; the greedy cover is kept if it runs out.
SET_COVER_TIME_LIMIT = 10.0
#: Arrangement cells thinner than this area (m^2) are ignored as numerical slivers.
SLIVER_AREA = 1e-14


@dataclass(frozen=True, eq=False)
class Region:
    """A closed convex region ``{p : A @ p <= b}`` of the body frame, with unit-normalised rows."""

    A: np.ndarray
    b: np.ndarray
    #: Which rows came from the workspace box (True) rather than from an object edge line.
    box_rows: tuple[bool, ...] = field(default=())

    def contains(self, p, tol: float = 1e-9) -> bool:
        """Whether the point ``p`` (2,) satisfies every row within ``tol`` metres."""
        return bool(np.all(self.A @ np.asarray(p, dtype=float) <= self.b + tol))

    def polygon(self) -> Polygon:
        """The region as a shapely polygon (bounded: the box rows are part of ``A``)."""
        return Polygon(halfplane_vertices(self.A, self.b))

    @property
    def area(self) -> float:
        """Area in square metres."""
        return float(self.polygon().area)

    def __repr__(self) -> str:
        return f"Region({len(self.b)} rows, area={self.area * 1e4:.2f} cm^2)"


def box_from_half_width(half_width: float) -> Box:
    """The square box ``(-h, -h, h, h)`` centred on the body origin."""
    if not (half_width > 0 and math.isfinite(half_width)):
        raise ValueError(f"box half-width must be a positive number of metres, got {half_width}")
    h = float(half_width)
    return (-h, -h, h, h)


def _check_box(box) -> Box:
    try:
        xmin, ymin, xmax, ymax = (float(v) for v in box)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"box must be (xmin, ymin, xmax, ymax), got {box!r}") from exc
    if not all(math.isfinite(v) for v in (xmin, ymin, xmax, ymax)) or not (xmin < xmax and ymin < ymax):
        raise ValueError(f"box must satisfy xmin < xmax and ymin < ymax with finite values, got {box!r}")
    return (xmin, ymin, xmax, ymax)


def _clip(poly: np.ndarray, a: np.ndarray, b: float) -> np.ndarray:
    """Clip a convex polygon (k, 2) by the half-plane ``a . p <= b`` (Sutherland–Hodgman)."""
    if len(poly) == 0:
        return poly
    s = poly @ a - b
    out = []
    k = len(poly)
    for i in range(k):
        j = (i + 1) % k
        if s[i] <= 0:
            out.append(poly[i])
        if (s[i] < 0 < s[j]) or (s[j] < 0 < s[i]):
            t = s[i] / (s[i] - s[j])
            out.append(poly[i] + t * (poly[j] - poly[i]))
    return np.array(out) if out else np.zeros((0, 2))


def halfplane_vertices(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Counter-clockwise vertices of the bounded polygon ``{p : A p <= b}`` (empty (0, 2) if empty)."""
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    r = 4.0 * float(np.abs(b).max() if len(b) else 1.0) + 1.0
    poly = np.array([[-r, -r], [r, -r], [r, r], [-r, r]])
    for a_i, b_i in zip(A, b, strict=True):
        poly = _clip(poly, a_i, b_i)
        if len(poly) == 0:
            break
    if len(poly) and np.isclose(np.abs(poly).max(), r):
        raise ValueError("half-plane intersection is unbounded (no box rows?)")
    return poly


# ------------------------------------------------------------------------------------------------


def _part_rows(part: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outer half-planes of a CCW convex part as rows ``-n . p <= -n . v`` (i.e. ``n . p >= n . v``)."""
    n, offsets = edge_normals(part)
    return -n, -offsets


def _box_rows(box: Box) -> tuple[np.ndarray, np.ndarray]:
    xmin, ymin, xmax, ymax = box
    return (np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]),
            np.array([xmax, ymax, -xmin, -ymin]))


def _arrangement_cells(rows: list[tuple[np.ndarray, np.ndarray]], box: Box) -> list[Polygon]:
    """Cells of the arrangement of all part edge lines inside the box."""
    xmin, ymin, xmax, ymax = box
    box_poly = shapely.box(xmin, ymin, xmax, ymax)
    ext = 4.0 * max(abs(v) for v in box) + 1.0
    lines = [box_poly.exterior]
    for A, b in rows:
        for a, c in zip(A, b, strict=True):
            p0 = a * c  # a point on the line a . p = c (|a| = 1)
            d = np.array([-a[1], a[0]])
            seg = LineString([p0 - ext * d, p0 + ext * d]).intersection(box_poly)
            if not seg.is_empty and seg.length > 0:
                lines.append(seg)
    # get_parts: the union is a single LineString when no edge line crosses the box
    cells = shapely.polygonize(shapely.get_parts(shapely.unary_union(lines)))
    return [c for c in shapely.get_parts(cells) if c.area > SLIVER_AREA]


def _free_space_cached_impl(shape: Shape, box: Box) -> tuple[Region, ...]:
    part_rows = [_part_rows(p) for p in shape.parts]
    cells = _arrangement_cells(part_rows, box)
    reps = np.array([c.representative_point().coords[0] for c in cells])
    areas = np.array([c.area for c in cells])
    # side[k][e, c]: cell c lies in the outer half-plane of edge e of part k
    side = [(A @ reps.T) <= b[:, None] for A, b in part_rows]
    free = np.all([s.any(axis=0) for s in side], axis=0)
    cand = _candidates(side, free)
    chosen = _set_cover(cand, free, areas)
    bA, bb = _box_rows(box)
    regions = []
    for choice in chosen:
        A = np.vstack([bA] + [part_rows[k][0][e][None] for k, e in enumerate(choice)])
        b = np.concatenate([bb] + [[part_rows[k][1][e]] for k, e in enumerate(choice)])
        regions.append(_reduced_region(A, b, n_box=4))
    return tuple(r for r in regions if r is not None)


def _candidates(side: list[np.ndarray], free: np.ndarray) -> dict[tuple[int, ...], np.ndarray]:
    """Edge choices (one edge per part) with the free cells each covers; empty/dominated ones dropped.

    Depth-first enumeration over the parts. At each level, partial choices whose coverage is empty,
    equal to or strictly inside a sibling's are pruned (any completion of a dominated choice is
    dominated by the same completion of the dominating one), so the result still contains every
    maximal region. If even that exceeds :data:`MAX_ENUMERATED` nodes, falls back to one locally
    optimised choice per still-uncovered free cell.
    """
    out: dict[tuple[int, ...], np.ndarray] = {}
    budget = [MAX_ENUMERATED]

    def dfs(k: int, choice: tuple[int, ...], cov: np.ndarray) -> bool:
        if k == len(side):
            out[choice] = cov
            return True
        options = {e: cov & side[k][e] for e in range(side[k].shape[0])}
        options = _drop_dominated({(e,): c for e, c in options.items() if c.any()})
        for (e,), c in options.items():
            budget[0] -= 1
            if budget[0] < 0 or not dfs(k + 1, choice + (e,), c):
                return False
        return True

    if not dfs(0, (), free.copy()):
        out = {}
        covered = ~free
        for c in np.flatnonzero(free):
            if covered[c]:
                continue
            choice = [int(np.flatnonzero(s[:, c])[0]) for s in side]
            for _ in range(3):
                for k, s in enumerate(side):
                    others = [side[j][e] for j, e in enumerate(choice) if j != k]
                    rest = np.logical_and.reduce(others + [free])
                    opts = np.flatnonzero(s[:, c])
                    choice[k] = int(opts[np.argmax((s[opts] & rest).sum(axis=1))])
            cov = np.logical_and.reduce([side[k][e] for k, e in enumerate(choice)]) & free
            out[tuple(choice)] = cov
            covered |= cov
    return _drop_dominated(out)


def _drop_dominated(cand: dict[tuple[int, ...], np.ndarray]) -> dict[tuple[int, ...], np.ndarray]:
    """Keep one candidate per distinct coverage, and (for up to :data:`MAX_DOMINANCE` of them) only
    those not strictly inside another's; the set cover ignores any dominated ones left over."""
    if not cand:
        return {}
    keys = list(cand)
    packed = np.packbits(np.array([cand[k] for k in keys]), axis=1)
    seen: dict[bytes, int] = {}
    for i, row in enumerate(packed):
        seen.setdefault(row.tobytes(), i)
    first = sorted(seen.values())
    keys = [keys[i] for i in first]
    if len(keys) > MAX_DOMINANCE:
        return {k: cand[k] for k in keys}
    packed = packed[first]
    n = len(keys)
    not_packed = ~packed
    dominated = np.zeros(n, dtype=bool)
    block = max(1, int(2e7 // max(1, n * packed.shape[1])))
    for s in range(0, n, block):
        # outside[i, j]: some cell is covered by i but not by j (bitwise on packed rows, no BLAS)
        outside = np.any(packed[s:s + block, None, :] & not_packed[None, :, :], axis=2)
        outside[np.arange(outside.shape[0]), np.arange(s, s + outside.shape[0])] = True
        dominated[s:s + block] = ~np.all(outside, axis=1)  # distinct coverages: inside means strictly
    return {k: cand[k] for k, d in zip(keys, dominated, strict=True) if not d}


def _set_cover(cand: dict[tuple[int, ...], np.ndarray], free: np.ndarray,
               areas: np.ndarray) -> list[tuple[int, ...]]:
    keys = list(cand)
    cov = np.array([cand[k] for k in keys]) if keys else np.zeros((0, len(free)), dtype=bool)
    chosen = _greedy_cover(cov, free, areas)
    if 0 < len(keys) <= MAX_EXACT_CANDIDATES and len(chosen) > 1:
        exact = _exact_cover(cov, free, len(chosen))
        if exact is not None and len(exact) < len(chosen):
            chosen = exact
    return [keys[i] for i in chosen]


def _greedy_cover(cov: np.ndarray, free: np.ndarray, areas: np.ndarray) -> list[int]:
    uncovered = free.copy()
    chosen: list[int] = []
    while uncovered.any():
        gain = (cov & uncovered) @ areas
        i = int(np.argmax(gain))
        if gain[i] <= 0:
            raise RuntimeError("free-space cover failed: a free cell is in no candidate region")
        chosen.append(i)
        uncovered &= ~cov[i]
    # prune regions made redundant by later picks
    for i in list(chosen):
        others = [j for j in chosen if j != i]
        if others and np.all(np.any(cov[others], axis=0) | ~free):
            chosen = others
    return chosen


def _exact_cover(cov: np.ndarray, free: np.ndarray, upper: int) -> list[int] | None:
    """Minimum set cover by MILP (HiGHS, threads=1, time-limited); None if no better point found."""
    from certifier.lp import solve_lp

    rows = np.unique(cov[:, free].T, axis=0).astype(float)  # distinct free-cell rows x candidates
    n = cov.shape[0]
    A = np.vstack([rows, np.ones((1, n))])
    row_lo = np.concatenate([np.ones(len(rows)), [0.0]])
    row_hi = np.concatenate([np.full(len(rows), np.inf), [upper - 1]])
    res = solve_lp(np.ones(n), A, row_lo, row_hi, np.zeros(n), np.ones(n), integer=np.ones(n, dtype=bool),
                   time_limit=SET_COVER_TIME_LIMIT)
    if res is None:
        return None
    pick = [i for i in range(n) if res[0][i] > 0.5]
    if not np.all(np.any(cov[pick], axis=0) | ~free):
        return None
    return pick


def _reduced_region(A: np.ndarray, b: np.ndarray, n_box: int) -> Region | None:
    """Drop object rows that do not support an edge of the polygon; keep the box rows."""
    verts = halfplane_vertices(A, b)
    if len(verts) < 3 or Polygon(verts).area <= SLIVER_AREA:
        return None
    keep = []
    scale = max(1.0, float(np.abs(verts).max()))
    for i, (a, c) in enumerate(zip(A, b, strict=True)):
        on = np.abs(verts @ a - c) <= 1e-12 * scale
        duplicate = any(np.allclose(A[j], a, atol=1e-12) and abs(b[j] - c) <= 1e-12 * scale for j in keep)
        if i < n_box or (on.sum() >= 2 and not duplicate):
            keep.append(i)
    A2, b2 = A[keep].copy(), b[keep].copy()
    if abs(Polygon(halfplane_vertices(A2, b2)).area - Polygon(verts).area) > SLIVER_AREA:
        A2, b2, keep = A.copy(), b.copy(), list(range(len(b)))  # a needed row looked redundant: keep all
    A2.setflags(write=False)
    b2.setflags(write=False)
    return Region(A=A2, b=b2, box_rows=tuple(i < n_box for i in keep))


@lru_cache(maxsize=128)
def _free_space_cached(shape: Shape, box: Box) -> tuple[Region, ...]:
    return _free_space_cached_impl(shape, box)


def free_space_regions(shape: Shape, box: Box) -> list[Region]:
    """Few convex regions covering ``box \\ interior(shape)`` and disjoint from its interior.

    ``box = (xmin, ymin, xmax, ymax)`` in the body frame (metres). Regions may overlap each other.
    Cached per (shape, box).
    """
    box = _check_box(box)
    _check_free(shape, box)
    return list(_free_space_cached(shape, box))


def _check_free(shape: Shape, box: Box) -> None:
    """:class:`ShapeError` when the object covers the whole box (no free space at all), e.g. a shape
    given in the wrong unit; a box that only cuts the object is fine (the regions are clipped)."""
    if shape.polygon.covers(shapely.box(*box)):
        x0, y0, x1, y1 = shape.bounds
        raise ShapeError(
            f"{shape.name}: the shape (x [{x0:.4g}, {x1:.4g}] m, y [{y0:.4g}, {y1:.4g}] m) covers the whole "
            f"workspace box x [{box[0]:.4g}, {box[2]:.4g}] m, y [{box[1]:.4g}, {box[3]:.4g}] m, so there "
            "is no free space (coordinates are in metres)"
        )


# ------------------------------------------------------------------------------------------------
# facet / region adjacency


def facet_interval(facet: Facet, region: Region, tol: float = 1e-9) -> tuple[float, float] | None:
    """The parameter interval ``[lo, hi]`` of ``facet`` whose points lie in ``region`` (within ``tol``).

    For a vertex point the interval is ``(0, 0)`` when the point is in the region. None when the
    facet does not meet the region.
    """
    s, d = facet.start, facet.end - facet.start
    lo, hi = 0.0, 1.0
    for a, c in zip(region.A, region.b, strict=True):
        slope, off = float(a @ d), float(a @ s - c - tol)  # a.(s + rho d) <= c + tol
        if abs(slope) <= 1e-15:
            if off > 0:
                return None
            continue
        r = -off / slope
        if slope > 0:
            hi = min(hi, r)
        else:
            lo = max(lo, r)
    if lo > hi:
        return None
    return (lo, hi)


def region_facets(shape: Shape, regions: list[Region], min_length: float = 1e-6) -> list[frozenset[int]]:
    """For each region, the facets it touches: edges along at least ``min_length`` metres, and the
    vertex points it contains."""
    fs = _facets_cached(shape)
    out = []
    for r in regions:
        touched = set()
        for f in fs:
            iv = facet_interval(f, r)
            if iv is None:
                continue
            if f.is_vertex_point or (iv[1] - iv[0]) * f.length >= min_length:
                touched.add(f.index)
        out.append(frozenset(touched))
    return out


def facet_regions(shape: Shape, regions: list[Region], min_length: float = 1e-6) -> list[frozenset[int]]:
    """For each facet of ``facets(shape)``, the indices of the regions touching it (inverse of
    :func:`region_facets`)."""
    out: list[set[int]] = [set() for _ in _facets_cached(shape)]
    for r, touched in enumerate(region_facets(shape, regions, min_length)):
        for f in touched:
            out[f].add(r)
    return [frozenset(s) for s in out]

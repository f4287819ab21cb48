"""Conservative orientation slices of the object's configuration space, built lazily.

The circle of orientations is cut into ``J`` closed intervals ``I_j = [θ_c − δ, θ_c + δ]``. For each
interval the translations of the object form a planar slice; both approximations below hold for
*every* θ in the interval and for every finger position within ``motion`` of the given ones.

* ``mode="over"`` (used to certify): obstacles are the cores of the real C-obstacles. With
  ``A = O ⊕ B(r)`` (disk fingers of radius r), a point x of ``erode(R(θ_c)A, d)`` with
  ``d = (r_max + r)·δ + motion`` lies in ``R(θ)A`` shifted by any finger motion ≤ ``motion``, since
  rotating x by at most δ moves it by at most ``|x|·δ``. The dilation uses the inner chord polygon
  of shapely's buffer, and the erosion is enlarged by ``1/cos(φ/2)`` (φ = the largest fillet step
  GEOS can produce, :func:`fillet_step`: 1.5× the nominal π/(2·quad_segs), since GEOS rounds each
  fillet's segment count) so that chord artefacts never enlarge the core. Free slices are
  therefore super-sets of the true free space.
* ``mode="under"`` (used to refute): obstacles are ``R(θ_c)O ⊕ B(r + r_max·δ + motion + clearance)``,
  enlarged by ``1/cos(φ/2)`` so the polygon contains the true disk dilation; every point of the free
  slice is truly collision-free for every θ in the interval.

With ``samples = k > 1`` the rotation margin shrinks k-fold: the core is the erosion of the
intersection of the k copies ``R(θ_c + φ_i)A`` (φ_i spaced 2δ/k apart, so every θ of the interval is
within δ/k of one of them) by ``(r_max + r)·δ/k + motion``; the dilated obstacle is the union of the
k rotated copies of O dilated by ``r + r_max·δ/k + motion + clearance``. The argument above applies
to the nearest sample, so the slices stay conservative while coarse intervals certify tight cages.

Slices are linked into a graph: two free polygons are adjacent when they touch (closed sets) in
the same slice or in neighbouring intervals (which share their boundary angle; the circle wraps).
A component touching the workspace box boundary has escaped: the box lies beyond every finger's reach.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import Polygon, box

from certifier.geometry import Shape
from certifier.geometry.primitives import interval_index, rotation
from certifier.geometry.shape import shape_digest
from certifier.verify.limits import charge

Node = tuple[int, int]  # (interval index j, polygon index within the slice)


def slice_center(j: int, n_intervals: int) -> float:
    """Centre angle of interval ``j`` of ``n_intervals`` covering [-pi, pi)."""
    return -math.pi + (j + 0.5) * 2 * math.pi / n_intervals


def slice_of(theta: float, n_intervals: int) -> list[int]:
    """Intervals whose closed range contains ``theta`` (two when it lies on a shared boundary)."""
    w = 2 * math.pi / n_intervals
    x = ((theta + math.pi) % (2 * math.pi)) / w
    j = interval_index(theta, n_intervals)
    out = [j]
    frac = x - math.floor(x)
    if frac < 1e-12:
        out.append((j - 1) % n_intervals)
    elif frac > 1 - 1e-12:
        out.append((j + 1) % n_intervals)
    return out


@dataclass
class SliceSpace:
    """Lazily built conservative slices for fixed fingers (with an optional motion allowance)."""

    shape: Shape
    fingers: np.ndarray  # (N, 2) world frame (a sub-step's midpoint positions)
    finger_radius: float
    n_intervals: int
    bounds: tuple[float, float, float, float]  # workspace box (xmin, ymin, xmax, ymax), world frame
    mode: str = "over"
    motion: float = 0.0  # finger displacement allowance (metres)
    quad_segs: int = 8
    abs_margin: float = 1e-7
    clearance: float = 0.0  # extra margin of the under-approximation
    samples: int = 1  # rotated copies per interval (k-fold smaller rotation margin)
    _slices: dict[int, list[Polygon]] = field(default_factory=dict, repr=False)
    _body: object = field(default=None, repr=False)
    _bounds: dict[int, np.ndarray] = field(default_factory=dict, repr=False)
    _arrays: dict[int, np.ndarray] = field(default_factory=dict, repr=False)  # slices as object arrays
    _requested: set[int] = field(default_factory=set, repr=False)  # slices asked for via slice()
    _touch: dict[tuple[Node, Node], bool] = field(default_factory=dict, repr=False)  # tested pairs

    @classmethod
    def from_config(
        cls,
        shape: Shape,
        fingers: np.ndarray,
        finger_radius: float,
        n_intervals: int,
        bounds: tuple[float, float, float, float],
        mode: str,
        config: object,
        motion: float = 0.0,
        clearance: float = 0.0,
    ) -> SliceSpace:
        """A slice space with the resolution settings (``quad_segs``, ``abs_margin``,
        ``theta_samples``) of a :class:`certifier.verify.types.VerifierConfig`."""
        return cls(
            shape,
            fingers,
            finger_radius,
            n_intervals,
            bounds,
            mode,
            motion=motion,
            quad_segs=config.quad_segs,
            abs_margin=config.abs_margin,
            clearance=clearance,
            samples=config.theta_samples,
        )

    def __post_init__(self) -> None:
        if self.mode not in ("over", "under"):
            raise ValueError(f"SliceSpace mode must be 'over' or 'under', got {self.mode!r}")
        self.fingers = np.asarray(self.fingers, dtype=float).reshape(-1, 2)
        self._box = box(*self.bounds)
        self._body_key = (
            shape_digest(self.shape),
            self.finger_radius,
            self.n_intervals,
            self.mode,
            self.motion,
            self.quad_segs,
            self.abs_margin,
            self.clearance,
            self.samples,
        )
        self._body = _obstacle_body(self.shape, *self._body_key[1:])

    @property
    def half_width(self) -> float:
        """Half-width δ (radians) of every orientation interval."""
        return math.pi / self.n_intervals

    @property
    def margin(self) -> float:
        """The translation margin d used for erosion (over) or dilation (under), metres."""
        return _margin(
            self.shape,
            self.finger_radius,
            self.n_intervals,
            self.mode,
            self.motion,
            self.quad_segs,
            self.abs_margin,
            self.clearance,
            self.samples,
        )

    @property
    def slices_built(self) -> int:
        """How many slices have been asked for so far (each is computed once)."""
        return len(self._requested)

    def theta_range(self, j: int) -> tuple[float, float]:
        """Closed orientation range of interval ``j``."""
        c = slice_center(j, self.n_intervals)
        return (c - self.half_width, c + self.half_width)

    def obstacles(self, j: int) -> shapely.Geometry:
        """Union of the (approximate) C-obstacles of all fingers in slice ``j``."""
        body = self._body
        if body.is_empty or len(self.fingers) == 0:
            return Polygon()
        ring = _rotated_ring(body, self.n_intervals, j, self._body_key)
        if ring is not None:  # simple polygon body: build all finger copies in one vectorised call
            polys = shapely.polygons(self.fingers[:, None, :] + ring[None, :, :])
            b = shapely.bounds(polys)
            if len(polys) == 1:
                return polys[0]
            overlap = (
                (b[:, None, 0] <= b[None, :, 2])
                & (b[None, :, 0] <= b[:, None, 2])
                & (b[:, None, 1] <= b[None, :, 3])
                & (b[None, :, 1] <= b[:, None, 3])
            )
            if overlap.sum() == len(polys):  # bounding boxes pairwise disjoint: a valid multipolygon
                return shapely.multipolygons(polys)
            return shapely.union_all(polys)
        th = slice_center(j, self.n_intervals)
        rot = rotation(th)
        parts = [shapely.transform(body, lambda xy, p=p: p[None, :] - xy @ rot.T) for p in self.fingers]
        return shapely.union_all(parts)

    def slice(self, j: int) -> list[Polygon]:
        """The free polygons (closed) of slice ``j``: the box minus the obstacles, cached."""
        j %= self.n_intervals
        self._requested.add(j)
        got = self._slices.get(j)
        if got is None:
            got = self._store(j, self._box.difference(self.obstacles(j)))
        return got

    def build(self, js: Iterable[int]) -> None:
        """Compute the slices ``js`` (interval indices, any integers) that are not cached yet.

        The same shapely operations as :meth:`slice` (finger copies of the rotated body ring, their
        union unless the bounding boxes are pairwise disjoint, the box minus it), run on arrays of
        slices at once, so the polygons are identical; only fewer Python calls are made. A slice
        built ahead here does not count in :attr:`slices_built` until :meth:`slice` asks for it.
        """
        n = self.n_intervals
        todo = sorted({int(j) % n for j in js} - self._slices.keys())
        body = self._body
        if len(todo) < 2 or len(self.fingers) < 2 or body.is_empty:
            return
        rings = [_rotated_ring(body, n, j, self._body_key) for j in todo]
        if rings[0] is None:  # not a simple polygon body: slice() builds those one by one
            return
        k = len(self.fingers)
        polys = shapely.polygons(self.fingers[None, :, None, :] + np.stack(rings)[:, None, :, :])  # (J, k)
        b = shapely.bounds(polys)
        overlap = (
            (b[:, :, None, 0] <= b[:, None, :, 2])
            & (b[:, None, :, 0] <= b[:, :, None, 2])
            & (b[:, :, None, 1] <= b[:, None, :, 3])
            & (b[:, None, :, 1] <= b[:, :, None, 3])
        )
        disjoint = overlap.sum(axis=(1, 2)) == k
        obstacles = np.empty(len(todo), dtype=object)
        if disjoint.any():
            obstacles[disjoint] = shapely.multipolygons(polys[disjoint])
        if not disjoint.all():
            obstacles[~disjoint] = shapely.union_all(polys[~disjoint], axis=1)
        for j, free in zip(todo, shapely.difference(self._box, obstacles), strict=True):
            self._store(j, free)

    def _store(self, j: int, free: shapely.Geometry) -> list[Polygon]:
        charge("slice")
        got = [g for g in getattr(free, "geoms", [free]) if isinstance(g, Polygon) and not g.is_empty]
        self._slices[j] = got
        self._arrays[j] = np.array(got, dtype=object)
        self._bounds[j] = shapely.bounds(self._arrays[j]) if got else np.zeros((0, 4))
        return got

    def slice_array(self, j: int) -> np.ndarray:
        """The free polygons of slice ``j`` as a numpy object array (for vectorised shapely calls)."""
        self.slice(j)
        return self._arrays[j % self.n_intervals]

    def escapes(self, node: Node) -> bool:
        """Whether the free polygon touches the workspace box boundary."""
        self.slice(node[0])
        x0, y0, x1, y1 = self._bounds[node[0] % self.n_intervals][node[1]]
        b = self.bounds
        tol = 1e-12 * max(1.0, max(abs(v) for v in b))
        return x0 <= b[0] + tol or y0 <= b[1] + tol or x1 >= b[2] - tol or y1 >= b[3] - tol

    def neighbours(self, node: Node) -> list[Node]:
        """Free polygons touching ``node`` in the same or an adjacent interval.

        Candidates with overlapping bounding boxes are tested in one vectorised ``intersects`` call;
        each unordered pair is tested once (the relation is symmetric) and remembered.
        """
        j, i = node
        poly = self.slice(j)[i]
        pb = self._bounds[j][i]
        cands: list[Node] = []
        todo: list[int] = []
        geoms: list[Polygon] = []
        known: dict[int, bool] = {}
        for jj in sorted({j, (j - 1) % self.n_intervals, (j + 1) % self.n_intervals}):
            self.slice(jj)
            ob = self._bounds[jj]
            hit = np.nonzero(
                (ob[:, 0] <= pb[2]) & (pb[0] <= ob[:, 2]) & (ob[:, 1] <= pb[3]) & (pb[1] <= ob[:, 3])
            )[0]
            for k in hit.tolist():
                if jj == j and k == i:
                    continue
                other = (jj, k)
                got = self._touch.get((other, node))
                if got is None:
                    todo.append(len(cands))
                    geoms.append(self._slices[jj][k])
                else:
                    known[len(cands)] = got
                cands.append(other)
        if geoms:
            touches = shapely.intersects(np.array(geoms, dtype=object), poly).tolist()
            for idx, touch in zip(todo, touches, strict=True):
                known[idx] = touch
                self._touch[(node, cands[idx])] = touch
        return [c for idx, c in enumerate(cands) if known[idx]]

    def nodes_at(self, x: float, y: float, theta: float) -> list[Node]:
        """Free polygons containing the translation (x, y) in the intervals containing ``theta``."""
        pt = shapely.Point(x, y)
        return [
            (j, i)
            for j in slice_of(theta, self.n_intervals)
            for i, g in enumerate(self.slice(j))
            if g.covers(pt)
        ]

    def flood(self, seeds: list[Node], max_slices: int = 200_000, stop_on_escape: bool = True) -> FloodResult:
        """Breadth-first search of the slice graph from ``seeds``."""
        parent: dict[Node, Node | None] = {s: None for s in seeds}
        root: dict[Node, Node] = {s: s for s in seeds}  # the seed whose BFS tree holds each node
        links: set[tuple[Node, Node]] = set()  # pairs of trees joined by an edge
        queue = deque(seeds)
        escape: Node | None = None
        while queue:
            node = queue.popleft()
            charge("flood_step")
            if self.escapes(node):
                escape = node
                if stop_on_escape:
                    break
            if self.slices_built > max_slices:
                return FloodResult(parent, escape, exhausted=True, roots=root, links=links)
            for nb in self.neighbours(node):
                if nb not in parent:
                    parent[nb] = node
                    root[nb] = root[node]
                    queue.append(nb)
                elif root[nb] != root[node]:
                    links.add((root[node], root[nb]))
        return FloodResult(parent, escape, exhausted=False, roots=root, links=links)

    def polygon(self, node: Node) -> Polygon:
        """The free polygon of a node."""
        return self.slice(node[0])[node[1]]


@dataclass
class FloodResult:
    """Reached nodes (with BFS parents), the first escaping node found, and whether the budget ran out."""

    parent: dict[Node, Node | None]
    escape: Node | None
    exhausted: bool
    roots: dict[Node, Node] = field(default_factory=dict)  # node -> the seed of its BFS tree
    links: set[tuple[Node, Node]] = field(default_factory=set)  # seeds of trees sharing an edge

    @property
    def nodes(self) -> list[Node]:
        """All reached nodes."""
        return list(self.parent)

    def components(self) -> list[list[Node]]:
        """The reached nodes grouped into connected components of the slice graph.

        Valid for a complete flood (not exhausted, not stopped at an escape): every reached node
        was expanded, so every edge between two BFS trees was seen and recorded in ``links``.
        """
        up = {s: s for s in set(self.roots.values())}

        def find(a: Node) -> Node:
            while up[a] != a:
                up[a] = up[up[a]]
                a = up[a]
            return a

        for a, b in self.links:
            ra, rb = find(a), find(b)
            if ra != rb:
                up[ra] = rb
        groups: dict[Node, list[Node]] = {}
        for node in self.parent:
            groups.setdefault(find(self.roots[node]), []).append(node)
        return list(groups.values())

    def path_to(self, node: Node) -> list[Node]:
        """Seed-to-node chain of nodes."""
        chain = [node]
        while self.parent[chain[-1]] is not None:
            chain.append(self.parent[chain[-1]])
        return chain[::-1]


def _bounds_touch(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


#: Largest angle one chord of a GEOS buffer fillet can span, in units of the nominal step
#: q = π/(2·quad_segs). GEOS (like JTS, ``OffsetSegmentGenerator::addDirectedFillet``) cuts a fillet of
#: total angle α into ``n = int(α/q + 0.5)`` equal chords, so a chord spans α/n < 1.5q (n = 1 for
#: α just below 1.5q; α/n <= 1.25q for n >= 2), and no chord at all (α < q/2: the segment joining the
#: offset end points spans α < q/2).
FILLET_STEP_FACTOR = 1.5
#: GEOS merges the two offset end points at a corner into one vertex when they are closer than 5 % of
#: the buffer distance (a turn below 2·asin(0.025) ≈ 0.05 rad); the edge that results lies within the
#: deficit of a chord spanning twice that turn, so every step is bounded by this angle as well (radians).
SNAP_STEP = 0.1


def fillet_step(quad_segs: int) -> float:
    """An upper bound (radians) on the angle spanned by one chord of a GEOS buffer fillet."""
    return max(FILLET_STEP_FACTOR * (math.pi / 2) / quad_segs, SNAP_STEP)


def _chord_factor(quad_segs: int) -> float:
    """``1/cos(φ/2)`` for the largest fillet step φ: a buffer by ``d·factor`` has every chord of its
    fillets at least ``d`` from the fillet's centre, so the polygon contains the disk dilation by ``d``
    (dilation) or stays ``d`` away from the boundary (erosion at reflex corners)."""
    return 1.0 / math.cos(fillet_step(quad_segs) / 2)


def _margin(
    shape: Shape,
    r: float,
    n: int,
    mode: str,
    motion: float,
    quad_segs: int,
    abs_margin: float,
    clearance: float,
    samples: int = 1,
) -> float:
    delta = math.pi / n / max(1, samples)
    if mode == "over":
        return ((shape.circumradius + r) * delta + motion) * _chord_factor(quad_segs) + abs_margin
    return (r + shape.circumradius * delta + motion + clearance) * _chord_factor(quad_segs) + abs_margin


_BODY_CACHE: dict[tuple, shapely.Geometry] = {}


def _obstacle_body(
    shape: Shape,
    r: float,
    n: int,
    mode: str,
    motion: float,
    quad_segs: int,
    abs_margin: float,
    clearance: float,
    samples: int = 1,
) -> shapely.Geometry:
    """The body-frame obstacle polygon (core or dilation) shared by all slices, cached."""
    key = (shape_digest(shape), r, n, mode, motion, quad_segs, abs_margin, clearance, samples)
    got = _BODY_CACHE.get(key)
    if got is not None:
        return got
    if samples < 1:
        raise ValueError(f"samples must be at least 1, got {samples}")
    d = _margin(shape, r, n, mode, motion, quad_segs, abs_margin, clearance, samples)
    delta = math.pi / n
    offsets = [-delta + (2 * i + 1) * delta / samples for i in range(samples)]
    poly = shape.polygon
    if mode == "over":
        inner = poly.buffer(r, quad_segs=quad_segs) if r > 0 else poly  # chord polygon ⊂ O ⊕ B(r)
        if samples > 1:
            inner = shapely.intersection_all(
                [shapely.affinity.rotate(inner, phi, origin=(0.0, 0.0), use_radians=True) for phi in offsets]
            )
        body = inner.buffer(-d, quad_segs=quad_segs)
    else:
        if samples > 1:
            poly = shapely.union_all(
                [shapely.affinity.rotate(poly, phi, origin=(0.0, 0.0), use_radians=True) for phi in offsets]
            )
        body = poly.buffer(d, quad_segs=quad_segs)
    if len(_BODY_CACHE) > 256:
        _BODY_CACHE.clear()
    shapely.prepare(body)
    _BODY_CACHE[key] = body
    return body


_RING_CACHE: dict[tuple, np.ndarray | None] = {}


def _rotated_ring(body: shapely.Geometry, n: int, j: int, key: tuple) -> np.ndarray | None:
    """``-R(θ_j) @ ring`` of a hole-free single-polygon body (None for other bodies), cached."""
    k = (key, j)
    if k in _RING_CACHE:
        return _RING_CACHE[k]
    ring = None
    if isinstance(body, Polygon) and not body.interiors:
        th = slice_center(j, n)
        xy = np.asarray(body.exterior.coords)
        ring = -(xy @ rotation(th).T)
    if len(_RING_CACHE) > 100_000:
        _RING_CACHE.clear()
    _RING_CACHE[k] = ring
    return ring

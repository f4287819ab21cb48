"""Crush freedom: every reachable over-approximate component keeps an exactly free pose at every instant.

The verifier's reachable set is an over-approximation. Per motion window (every finger within the
window's radius of its centre) it flood-fills slices whose obstacles are eroded by that radius plus a
rotation margin, so a plan whose real free space vanishes by less than the erosion would never
empty a component and would pass. This module closes that hole at component level.

Claim proved per motion window, per reachable component O of the window's slice graph (the flood of
:func:`certifier.verify.plan.verify_plan` from the previous reachable set): at **every** instant t of
the window O contains a pose that is collision-free with the real fingers at t, up to the verifier's
penetration tolerance ``PENETRATION_TOL`` (1e-9 m).

Argument (persistence witness). The window's time span is cut into sub-spans (bisection up to
``VerifierConfig.crush_max_depth``). For a sub-span, a pose q = (x, y, θ) is a witness when

1. q lies in O: θ in the closed orientation interval of a node of O and (x, y) in that node's
   polygon (closed), and
2. the object resting at q is free of every finger over the finger's actual path during the
   sub-span. Each finger moves on straight pieces (one per plan segment the sub-span touches), so
   with the object fixed at q the smallest clearance of finger i over a piece [a, b] is
   ``dist([a, b], R(θ)O + (x, y)) − r`` = ``dist([u_a, u_b], O) − r`` in the body frame
   (u = R(θ)ᵀ(p − (x, y)), a rigid motion, so segments stay segments). It is required to be
   ``>= −PENETRATION_TOL``; for a point finger (r below the tolerance) whose piece touches O the
   piece must miss the polygon eroded by the tolerance (GEOS's inward buffer contains the true
   erosion: its arc vertices lie on the arcs and the chords cut inside them), so no point of the
   path is deeper than the tolerance.

Then q itself is an exactly free pose of O at every instant of the sub-span; the sub-spans tile the
window, so O holds one at every instant. Different sub-spans may use different witnesses: the
claim is per instant, not a motion of the object.

Candidates, cheapest first: the previous witness (witnesses usually persist), the goal pose and its
symmetric copies (:mod:`certifier.geometry.symmetry`; the final approach, where the pocket is
smaller than any erosion), both first tried over the whole window; then, for sub-spans, for a few
nodes of O (largest polygon first, ``crush_candidates`` of them) the centre of the largest inscribed
circle of the node's *exact* free translations at the sub-span's mid instant and the node's centre
angle.

Vacuous components. A real motion inside a window stays in one component (components are disjoint
closed sets). At the window's start the object lies in the previous reachable set and is free, so if
O ∩ (previous reachable set) ∩ (static over-approximate slices at the start instant) is empty
(:func:`entered`), the object is never in O during the window and O needs no witness. This is tested
before the bisection when neither quick candidate covers the window.

If a sub-span at the depth limit has no witness, :func:`refute_crush` tries to show that no real
pose survives at an instant t* of it: the static over-approximate slices at t* (motion 0,
``crush_refute_factor`` times finer orientation intervals) meet the window's reachable set nowhere.
The real object is always inside the reachable set and always inside every over-approximation of
the free space, so then it has no collision-free pose at t*: the plan crushes it (REFUTED, with the
instant as witness). Failing that, :func:`_refute_component` tries the same for the component alone:
an instant t* of the window (from the sub-span's start on) at which the static slices meet the
component nowhere, and an exactly checked motion of the object from the nominal pose into the
component at the sub-span's start (:func:`certifier.verify.crush_entry.entry_path`, seeded at the
goal and at the component's poles). A real motion inside the window never leaves the component,
so that object has no collision-free pose at t*: REFUTED, the motion in the witness. Otherwise the
verdict is UNKNOWN (another component may survive, or this one may, below the resolution).

What is *not* proved: a real free pocket merged inside a larger over-approximate component could
vanish while the component keeps other free poses (within the erosion band of the window). The
sampled adversarial wedge search of :mod:`certifier.verify.crosscheck` stays as the second line.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import Polygon

from certifier.geometry import Shape
from certifier.geometry.primitives import rotation
from certifier.geometry.shape import shape_digest
from certifier.geometry.symmetry import symmetry_group
from certifier.verify.cage import PENETRATION_TOL
from certifier.verify.crush_entry import EntryConfig, EntryPath, best_nearby, entry_path
from certifier.verify.cspace import Node, SliceSpace, slice_center, slice_of
from certifier.verify.limits import charge
from certifier.verify.witness_refine import piece_distances, refine_pose

#: Tolerance (metres) of the largest-inscribed-circle search that proposes pole candidates.
POLE_TOLERANCE = 1e-7

Reach = dict[int, shapely.Geometry]


def plan_time_point(w: np.ndarray, t: float, segment: int | None = None) -> np.ndarray:
    """Finger positions (N, 2) at plan time ``t`` (= segment + s), optionally on a given segment."""
    last = len(w) - 1
    if last == 0:
        return w[0].copy()
    k = min(max(int(math.floor(t)), 0), last - 1) if segment is None else segment
    s = t - k
    return w[k] + s * (w[k + 1] - w[k])


def finger_pieces(w: np.ndarray, ta: float, tb: float) -> tuple[np.ndarray, np.ndarray]:
    """Straight pieces of every finger's path over plan times [ta, tb]: starts and ends (M, 2).

    One piece per finger and plan segment that the span touches, each computed on its own segment,
    so a span straddling a waypoint uses both straight pieces.
    """
    last = len(w) - 1
    if last == 0:
        return w[0].copy(), w[0].copy()
    k0 = min(max(int(math.floor(ta)), 0), last - 1)
    k1 = min(max(int(math.ceil(tb)) - 1, k0), last - 1)
    starts, ends = [], []
    for k in range(k0, k1 + 1):
        lo, hi = max(ta, float(k)), min(tb, float(k + 1))
        if hi < lo:
            continue
        starts.append(plan_time_point(w, lo, k))
        ends.append(plan_time_point(w, hi, k))
    return np.concatenate(starts), np.concatenate(ends)


@lru_cache(maxsize=64)
def _eroded(digest: str, shape: Shape, depth: float) -> shapely.Geometry:
    """The object polygon eroded by ``depth`` (GEOS inward buffer, a superset of the true erosion)."""
    got = shape.polygon.buffer(-depth)
    shapely.prepare(got)
    return got


@lru_cache(maxsize=64)
def _dilated(digest: str, shape: Shape, r: float) -> shapely.Geometry:
    """The object dilated by the finger radius (only used to propose candidates)."""
    return shape.polygon.buffer(r) if r > 0 else shape.polygon


def span_clearance(
    shape: Shape, finger_radius: float, starts: np.ndarray, ends: np.ndarray, pose: Sequence[float]
) -> float:
    """Smallest clearance (metres) of disk fingers moving on straight pieces, object fixed at ``pose``.

    Exact up to floating point for clearances above zero; for a point finger whose piece touches the
    object it returns ``-PENETRATION_TOL`` when no point of the piece is deeper than the tolerance
    and ``-inf`` otherwise (also ``-inf`` for a disk finger touching or crossing the polygon). The
    pose is a valid witness iff the result is ``>= -PENETRATION_TOL``.
    """
    lines, dist = piece_distances(shape, starts, ends, pose)
    gap = dist - finger_radius
    touching = dist <= 0.0
    if np.any(touching):
        if finger_radius >= PENETRATION_TOL:
            return -math.inf
        core = _eroded(shape_digest(shape), shape, PENETRATION_TOL - finger_radius)
        if np.any(shapely.intersects(lines[touching], core)):
            return -math.inf
        gap = np.where(touching, -PENETRATION_TOL, gap)
    return float(gap.min())


@dataclass(frozen=True)
class Witness:
    """An exactly free pose of a component over plan times [t0, t1] (clearance in metres)."""

    pose: tuple[float, float, float]
    t0: float
    t1: float
    clearance: float
    source: str  # "previous", "goal", "pole" or "refined"


@dataclass
class CrushStats:
    """What the crush proof did over a plan (for the CERTIFIED reason and the benchmark)."""

    windows: int = 0
    components: int = 0
    max_components: int = 0
    spans: int = 0
    splits: int = 0
    max_depth: int = 0
    sources: dict[str, int] = field(default_factory=lambda: {"previous": 0, "goal": 0, "pole": 0})
    min_clearance: float = math.inf
    vacuous: int = 0  # components without a witness that no real pose can enter
    seconds: float = 0.0  # time spent in prove_window (not part of to_dict)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary (clearance in mm), deterministic: the seconds are left out, since the
        summary goes into the verdict details that certificates store and hash."""
        return {
            "windows": self.windows,
            "components": self.components,
            "max_components": self.max_components,
            "witness_spans": self.spans,
            "splits": self.splits,
            "max_depth": self.max_depth,
            "sources": dict(self.sources),
            "min_clearance_mm": None if math.isinf(self.min_clearance) else self.min_clearance * 1e3,
            "vacuous_components": self.vacuous,
        }


@dataclass(frozen=True)
class CrushFailure:
    """A component without a witness for plan times [t0, t1] at the depth limit."""

    t0: float
    t1: float
    location: tuple[float, float, float]  # a representative pose of the component
    refuted_at: float | None  # an instant with no real free pose in the reachable set, if shown
    refute_intervals: int
    #: When set, ``refuted_at`` is an instant with no free pose in this component only, and this
    #: exactly checked motion brings the object into the component at plan time ``t0``.
    entry: EntryPath | None = None


@dataclass
class _Component:
    nodes: list[Node]
    by_interval: dict[int, list[Polygon]]


def _component(space: SliceSpace, nodes: list[Node]) -> _Component:
    by: dict[int, list[Polygon]] = {}
    for j, i in nodes:
        by.setdefault(j, []).append(space.polygon((j, i)))
    return _Component(nodes, by)


def _contains(comp: _Component, n: int, pose: Sequence[float]) -> bool:
    pt = shapely.Point(float(pose[0]), float(pose[1]))
    return any(p.covers(pt) for j in slice_of(float(pose[2]), n) for p in comp.by_interval.get(j, ()))


def exact_free_region(
    shape: Shape, finger_radius: float, fingers: np.ndarray, theta: float, region: Polygon
) -> shapely.Geometry:
    """Translations in ``region`` at orientation ``theta`` where no finger overlaps the object.

    The finger dilation is GEOS's chord polygon, so this is a proposal only: every candidate taken
    from it is re-checked by :func:`span_clearance`.
    """
    body = _dilated(shape_digest(shape), shape, finger_radius)
    rot = rotation(theta)
    obstacles = [shapely.transform(body, lambda xy, p=p: p[None, :] - xy @ rot.T) for p in fingers]
    return region.difference(shapely.union_all(obstacles))


def _poles(
    shape: Shape,
    r: float,
    space: SliceSpace,
    comp: _Component,
    fingers: np.ndarray,
    cap: int,
    angles: int = 1,
) -> Iterator[tuple[float, float, float]]:
    """Centres of the largest inscribed circles of the exact free translations of the largest nodes,
    at ``angles`` orientations evenly spread over each node's interval (1: its centre angle)."""
    polys = [space.polygon(node) for node in comp.nodes]
    order = np.argsort(-shapely.area(np.array(polys, dtype=object)), kind="stable")[:cap]
    width = 2 * math.pi / space.n_intervals
    for k in order:
        j = comp.nodes[int(k)][0]
        for m in range(angles):
            th = slice_center(j, space.n_intervals) + width * ((m + 0.5) / angles - 0.5)
            charge("crush_pole")
            free = exact_free_region(shape, r, fingers, th, polys[int(k)])
            if free.is_empty or free.area <= 0.0:
                continue
            centre = shapely.get_coordinates(shapely.maximum_inscribed_circle(free, POLE_TOLERANCE))[0]
            yield (float(centre[0]), float(centre[1]), th)


@dataclass(frozen=True)
class CrushContext:
    """The plan-wide inputs of the crush proof."""

    shape: Shape
    waypoints: np.ndarray
    finger_radius: float
    goal: tuple[float, float, float]
    bounds: tuple[float, float, float, float]
    max_depth: int
    candidates: int
    refute_factor: int
    config: object  # the VerifierConfig (slice resolution settings of the refutation)
    nominal: tuple[float, float, float] = (0.0, 0.0, 0.0)  # where entry paths start


def prove_window(
    ctx: CrushContext,
    space: SliceSpace,
    components: list[list[Node]],
    reach: Reach,
    before: Reach,
    span: tuple[float, float],
    previous: Witness | None,
    stats: CrushStats,
) -> tuple[Witness | None, CrushFailure | None]:
    """Witnesses for every component of one motion window over plan times ``span``.

    Returns (the last witness found, to seed the next window; None) or (None, the first failure).
    ``reach`` is the window's reachable set (all its components), used by the refutation; ``before``
    the previous reachable set. A component without a witness is skipped when no real pose can be in
    it at the window's start (:func:`entered`): a real motion inside the window never leaves the
    component it starts in, so then the object is never in it.
    """
    t_start = time.perf_counter()
    n = space.n_intervals
    stats.windows += 1
    stats.components += len(components)
    stats.max_components = max(stats.max_components, len(components))
    last = previous
    try:
        for nodes in components:
            comp = _component(space, nodes)
            quick = _witness(ctx, comp, n, span, _quick_candidates(ctx, last))
            if quick is not None:
                _count(stats, quick, 0)
                last = quick
                continue
            if not entered(ctx, space, comp.nodes, before, span[0]):
                stats.vacuous += 1
                continue
            got, fail = _prove_component(ctx, space, comp, span, last, stats)
            if fail is not None:
                return None, _failure(ctx, space, comp, reach, fail, span)
            last = got
        return last, None
    finally:
        stats.seconds += time.perf_counter() - t_start


def _prove_component(
    ctx: CrushContext,
    space: SliceSpace,
    comp: _Component,
    span: tuple[float, float],
    previous: Witness | None,
    stats: CrushStats,
) -> tuple[Witness | None, tuple[float, float] | None]:
    n = space.n_intervals
    stack = [(span[0], span[1], 0)]
    last = previous
    while stack:
        a, b, depth = stack.pop()
        found = _witness(ctx, comp, n, (a, b), _candidates(ctx, space, comp, last, (a + b) / 2))
        if found is not None:
            _count(stats, found, depth)
            last = found
            continue
        if depth >= ctx.max_depth:
            # last resort (only where the proof would fail): refine the quick candidates into the
            # pocket of a near-immobilising squeeze; the pose must pass the same exact check
            found = _witness(ctx, comp, n, (a, b), _refined_candidates(ctx, comp, n, last, (a, b)))
            if found is None:
                return None, (a, b)
            _count(stats, found, depth)
            last = found
            continue
        stats.splits += 1
        mid = (a + b) / 2
        stack.append((mid, b, depth + 1))
        stack.append((a, mid, depth + 1))
    return last, None


def _witness(
    ctx: CrushContext,
    comp: _Component,
    n: int,
    span: tuple[float, float],
    candidates: Iterator[tuple[tuple[float, float, float], str]],
) -> Witness | None:
    """The first candidate that lies in the component and is exactly free over ``span``."""
    starts, ends = finger_pieces(ctx.waypoints, *span)
    for pose, source in candidates:
        if not _contains(comp, n, pose):
            continue
        charge("crush_witness")
        gap = span_clearance(ctx.shape, ctx.finger_radius, starts, ends, pose)
        if gap >= -PENETRATION_TOL:
            return Witness(tuple(float(v) for v in pose), span[0], span[1], gap, source)
    return None


def _count(stats: CrushStats, found: Witness, depth: int) -> None:
    stats.spans += 1
    # "refined" appears only when used, so the statistics of proofs that never need it (and the
    # certificates storing them) are unchanged
    stats.sources[found.source] = stats.sources.get(found.source, 0) + 1
    stats.min_clearance = min(stats.min_clearance, found.clearance)
    stats.max_depth = max(stats.max_depth, depth)


def _quick_candidates(
    ctx: CrushContext, previous: Witness | None
) -> Iterator[tuple[tuple[float, float, float], str]]:
    if previous is not None:
        yield previous.pose, "previous"
    sym = symmetry_group(ctx.shape)  # the goal and its symmetric copies place the same set
    for alpha in sym.angles:
        yield tuple(float(v) for v in sym.rotate_pose(ctx.goal, alpha)), "goal"


def _candidates(
    ctx: CrushContext, space: SliceSpace, comp: _Component, previous: Witness | None, t_mid: float
) -> Iterator[tuple[tuple[float, float, float], str]]:
    yield from _quick_candidates(ctx, previous)
    fingers = plan_time_point(ctx.waypoints, t_mid)
    for pose in _poles(ctx.shape, ctx.finger_radius, space, comp, fingers, ctx.candidates):
        yield pose, "pole"


def _refined_candidates(
    ctx: CrushContext, comp: _Component, n: int, previous: Witness | None, span: tuple[float, float]
) -> Iterator[tuple[tuple[float, float, float], str]]:
    """The quick candidates lying in the component, each refined by :func:`refine_pose` over the
    fingers' pieces of ``span`` (proposals: :func:`_witness` checks them exactly)."""
    starts, ends = finger_pieces(ctx.waypoints, *span)
    seen: set[tuple[float, float, float]] = set()
    for pose, _ in _quick_candidates(ctx, previous):
        if pose in seen or not _contains(comp, n, pose):
            continue
        seen.add(pose)
        yield refine_pose(ctx.shape, ctx.finger_radius, starts, ends, pose)[0], "refined"


def may_be_free(ctx: CrushContext, region: Reach, n: int, t: float) -> bool:
    """False only when no pose of ``region`` (orientation intervals of ``n``) is free at plan time ``t``.

    Static over-approximate slices at the fingers' positions at ``t`` (no motion allowance) with
    ``ctx.refute_factor`` times finer intervals, each inside one interval of ``region``: every real
    free pose at ``t`` lies in one of them.
    """
    f = ctx.refute_factor
    static = SliceSpace.from_config(
        ctx.shape, plan_time_point(ctx.waypoints, t), ctx.finger_radius, n * f, ctx.bounds, "over", ctx.config
    )
    for j, geom in region.items():
        for jf in range(j * f, (j + 1) * f):
            if any(p.intersects(geom) for p in static.slice(jf)):
                return True
    return False


def refute_crush(ctx: CrushContext, reach: Reach, n: int, t: float) -> bool:
    """True when no pose of the window's reachable set ``reach`` is free at plan time ``t``.

    The real object always lies in ``reach`` and is always collision-free, so it cannot exist at
    ``t``: the fingers crush it.
    """
    return not may_be_free(ctx, reach, n, t)


def entered(ctx: CrushContext, space: SliceSpace, nodes: list[Node], before: Reach, t: float) -> bool:
    """False only when no real pose can lie in the component ``nodes`` at the window's start ``t``.

    At ``t`` the object lies in the previous reachable set ``before`` and is free, so it lies in
    (component) ∩ ``before`` ∩ (static over-approximation at ``t``).
    """
    region: dict[int, list[shapely.Geometry]] = {}
    for j, i in nodes:
        prev = before.get(j)
        if prev is None:
            continue
        piece = space.polygon((j, i)).intersection(prev)
        if not piece.is_empty:
            region.setdefault(j, []).append(piece)
    joined = {j: shapely.union_all(p) for j, p in region.items()}
    return bool(joined) and may_be_free(ctx, joined, space.n_intervals, t)


def _failure(
    ctx: CrushContext,
    space: SliceSpace,
    comp: _Component,
    reach: Reach,
    span: tuple[float, float],
    window: tuple[float, float],
) -> CrushFailure:
    """Try to refute at the failing sub-span's end, middle and start, then the window's waypoints and end."""
    a, b = span
    n = space.n_intervals
    j, i = comp.nodes[0]
    c = space.polygon((j, i)).representative_point()
    location = (float(c.x), float(c.y), slice_center(j, n))
    knots = [float(k) for k in range(math.ceil(window[0]), math.floor(window[1]) + 1)]
    for t in dict.fromkeys([b, (a + b) / 2, a, *knots, window[1]]):
        if refute_crush(ctx, reach, n, t):
            return CrushFailure(a, b, location, t, n * ctx.refute_factor)
    shown = _refute_component(ctx, space, comp, span, window)
    if shown is not None:
        return CrushFailure(a, b, location, shown[0], n * ctx.refute_factor, shown[1])
    return CrushFailure(a, b, location, None, n * ctx.refute_factor)


def entry_config(config: object) -> EntryConfig:
    """The entry-path budget of a VerifierConfig (:mod:`certifier.verify.crush_entry`)."""
    return EntryConfig(
        steps=int(getattr(config, "crush_entry_steps", EntryConfig.steps)),
        evaluations=int(getattr(config, "crush_entry_evaluations", EntryConfig.evaluations)),
        path_step=float(getattr(config, "path_check_step", EntryConfig.path_step)),
    )


def _refute_component(
    ctx: CrushContext,
    space: SliceSpace,
    comp: _Component,
    span: tuple[float, float],
    window: tuple[float, float],
) -> tuple[float, EntryPath] | None:
    """:func:`refute_component` for a component without a witness on the sub-span ``span`` of the
    window ``window``: entry at the sub-span's start, crush instants its end, the window's end and
    the window's waypoints."""
    a, b = span
    knots = [float(k) for k in range(math.ceil(a), math.floor(window[1]) + 1)]
    instants = [t for t in dict.fromkeys([b, window[1], *knots]) if a <= t <= window[1]]
    return refute_component(ctx, space, comp.nodes, a, instants)


def refute_component(
    ctx: CrushContext, space: SliceSpace, nodes: list[Node], t_entry: float, instants: Sequence[float]
) -> tuple[float, EntryPath] | None:
    """(t*, entry path) when the component ``nodes`` of ``space`` holds no free pose at one of
    ``instants`` (t* >= ``t_entry``; the static over-approximation at ``refute_factor`` times finer
    intervals meets it nowhere, :func:`refute_crush`) and an exactly checked motion
    (:func:`entry_path`) takes the object from the nominal pose into it at ``t_entry``; else None.

    ``space`` must over-approximate the free space at every instant from ``t_entry`` to t* (one
    motion window): a real motion in that time stays in the component, so the object brought
    there has no collision-free pose at t*.
    """
    cfg = entry_config(ctx.config)
    if cfg.steps <= 0:
        return None
    comp = _component(space, nodes)
    n = space.n_intervals
    region = {j: shapely.union_all(polys) for j, polys in comp.by_interval.items()}
    t_star = None
    for t in instants:
        if t >= t_entry and refute_crush(ctx, region, n, t):
            t_star = t
            break
    if t_star is None:
        return None
    fingers = plan_time_point(ctx.waypoints, t_entry)
    for seed in itertools.islice(_entry_seeds(ctx, space, comp, fingers), cfg.seeds):
        # the pose of largest clearance near the seed, then the seed itself
        moved = best_nearby(ctx.shape, fingers, ctx.finger_radius, np.array(seed), cfg)
        better = tuple(float(v) for v in moved)
        for pose in dict.fromkeys((better, tuple(float(v) for v in seed))):
            if not _contains(comp, n, pose):
                continue
            path = entry_path(ctx.shape, ctx.waypoints, ctx.finger_radius, ctx.nominal, pose, t_entry, cfg)
            if path is not None:
                return t_star, path
    return None


def _entry_seeds(
    ctx: CrushContext, space: SliceSpace, comp: _Component, fingers: np.ndarray
) -> Iterator[tuple[float, float, float]]:
    """Target poses of an entry path: the goal and its symmetric copies (a squeeze's last free pose),
    then the poles of the component's nodes (largest first) at the fingers ``fingers``, at the
    entry configuration's ``seed_angles`` orientations per node, then a point of every node (the
    caller moves each seed to the nearby pose of largest clearance)."""
    for pose, _ in _quick_candidates(ctx, None):
        yield pose
    angles = entry_config(ctx.config).seed_angles
    yield from _poles(ctx.shape, ctx.finger_radius, space, comp, fingers, len(comp.nodes), angles)
    for node in comp.nodes:  # no exact free translations found: a point of each node, refined
        c = space.polygon(node).representative_point()
        yield (float(c.x), float(c.y), slice_center(node[0], space.n_intervals))


def plan_instant(t: float, n_segments: int) -> tuple[int, float]:
    """(segment, s) of plan time ``t`` (the last segment's s = 1 at the end)."""
    if n_segments == 0:
        return 0, 0.0
    k = min(max(int(math.floor(t)), 0), n_segments - 1)
    return k, float(t - k)

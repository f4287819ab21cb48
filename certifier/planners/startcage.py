"""Start cages for a requested box: finger placements whose caged component holds the whole box.

For the certified initial set (the caged component of the nominal pose at the first waypoint) to
contain a box ``[±hx] × [±hy] × [±hθ]``, every pose of the box must be collision-free, so every
finger centre must lie outside the box's *swept object* (the union of the object over the box,
dilated by the finger radius) — and, the box being connected, the nominal pose must then be caged.
:func:`search_start_cage` looks for such placements: each finger sits on the boundary of the
swept object dilated by ``finger_radius + margin`` (the tightest placement that keeps the box
free), at a normalised arc-length position ``t`` along that boundary; the positions are drawn at
random (seeded) and improved by a coordinate search. A placement's score is the largest scale
``s`` in [0, 1] (bisected) such that the fingers at the same positions on the boundary of the
box scaled by ``s`` cage the object (:func:`certifier.verify.cage.verify_cage`, CERTIFIED only):
``s = 1`` meets the request. Nothing here is a certificate: the certified set of a plan is the
verifier's (:func:`certifier.verify.plan.start_set` computes the one of a static start).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.affinity

from certifier.geometry import Shape
from certifier.verify.cage import verify_cage
from certifier.verify.types import Verdict, VerifierConfig


@dataclass(frozen=True)
class StartCageOptions:
    """Search budget and geometry of :func:`search_start_cage` (metres, radians)."""

    #: Random placements drawn before the coordinate search.
    random_starts: int = 24
    #: Coordinate-search passes over the fingers (each tries every step size below).
    passes: int = 2
    #: Arc-length steps (fractions of the boundary) the coordinate search tries, largest first.
    steps: tuple[float, ...] = (0.06, 0.03, 0.015)
    #: Bisections of the box scale per score.
    scale_bisections: int = 4
    #: Clearance (metres) kept between a finger and the dilated swept object (absorbs the
    #: verifier's under-approximation of the free space at the plan resolution).
    margin: float = 0.6e-3
    #: Orientation step (radians) of the swept-object sampling; the chord error is dilated away.
    theta_step: float = math.radians(1.0)
    #: Cage checks (coarse): first and finest orientation resolution of :func:`verify_cage`.
    theta_intervals: int = 64
    max_theta_intervals: int = 256
    seed: int = 0

    def __post_init__(self) -> None:
        if self.random_starts < 1 or self.passes < 0 or self.scale_bisections < 1:
            raise ValueError("StartCageOptions: need random_starts >= 1, passes >= 0, scale_bisections >= 1")
        if not self.margin >= 0 or not self.theta_step > 0 or not all(s > 0 for s in self.steps):
            raise ValueError("StartCageOptions: margin >= 0, theta_step > 0 and positive steps required")


@dataclass(frozen=True)
class StartCage:
    """A placement (N, 2), its arc-length parameters and score: the largest box scale whose finger
    boundary caged the object at these positions (1: the whole box; -1: not even at scale 0)."""

    fingers: np.ndarray
    params: tuple[float, ...]
    scale: float
    #: Cage checks spent by the search that found it.
    checks: int = 0
    #: (score, params) of every random start, in order (for the record).
    history: tuple[tuple[float, tuple[float, ...]], ...] = field(default=(), repr=False)


def swept_object(
    shape: Shape, half_widths: tuple[float, float, float], theta_step: float
) -> shapely.Geometry:
    """The union of the object over the box ``[±hx] × [±hy] × [±hθ]`` of poses around the nominal one
    (a superset: orientations sampled every ``theta_step`` and dilated by the chord error)."""
    hx, hy, ht = (float(v) for v in half_widths)
    k = max(1, math.ceil(2 * ht / theta_step)) if ht > 0 else 0
    thetas = np.linspace(-ht, ht, k + 1) if k else np.array([0.0])
    step = 2 * ht / k if k else 0.0
    chord = shape.circumradius * (1 - math.cos(step / 2)) + shape.circumradius * math.sin(step / 2)
    corners = [(sx * hx, sy * hy) for sx in (-1, 1) for sy in (-1, 1)]
    parts = []
    for th in thetas:
        p = shapely.affinity.rotate(shape.polygon, float(th), origin=(0.0, 0.0), use_radians=True)
        parts.append(_plus_box(p, corners))
    return shapely.union_all(parts).buffer(chord + 1e-9)


def _plus_box(poly: shapely.Geometry, corners: list[tuple[float, float]]) -> shapely.Geometry:
    """``poly`` ⊕ the translation box: ``poly`` and the hulls of each edge moved to the box's corners."""
    if all(c == (0.0, 0.0) for c in corners):
        return poly
    pieces = [poly]
    for ring in [poly.exterior, *poly.interiors]:
        xy = np.asarray(ring.coords)
        for a, b in zip(xy[:-1], xy[1:], strict=True):
            pts = [(p[0] + cx, p[1] + cy) for p in (a, b) for cx, cy in corners]
            pieces.append(shapely.MultiPoint(pts).convex_hull)
    return shapely.union_all(pieces)


def finger_boundary(shape: Shape, half_widths: tuple[float, float, float], finger_radius: float,
                    options: StartCageOptions = StartCageOptions()) -> shapely.LinearRing:
    """The outer boundary of the swept object dilated by ``finger_radius + margin``: finger centres
    on it keep every pose of the box collision-free (with the margin)."""
    region = swept_object(shape, half_widths, options.theta_step).buffer(finger_radius + options.margin)
    if isinstance(region, shapely.MultiPolygon):
        region = max(region.geoms, key=lambda g: g.area)
    ring = shapely.LinearRing(region.exterior.coords)
    if not ring.is_ccw:
        ring = shapely.LinearRing(list(ring.coords)[::-1])
    # start at the point nearest the +x axis so that positions mean the same on every scale's ring
    xy = np.asarray(ring.coords)[:-1]
    k = int(np.argmin(np.abs(np.arctan2(xy[:, 1], xy[:, 0])) + (xy[:, 0] < 0) * 10))
    return shapely.LinearRing(np.roll(xy, -k, axis=0))


def place(ring: shapely.LinearRing, params: tuple[float, ...]) -> np.ndarray:
    """Finger centres (N, 2) at normalised arc lengths ``params`` (mod 1) along ``ring``."""
    pts = [ring.interpolate(float(t) % 1.0, normalized=True) for t in params]
    return np.array([[p.x, p.y] for p in pts])


class _Scorer:
    """Scores placements (the largest caged box scale), caching the rings and the cage checks."""

    def __init__(self, shape: Shape, half_widths: tuple[float, float, float], r: float,
                 options: StartCageOptions) -> None:
        self.shape, self.half, self.r, self.o = shape, half_widths, r, options
        self.config = VerifierConfig(theta_intervals=options.theta_intervals,
                                     max_theta_intervals=options.max_theta_intervals)
        self.rings: dict[float, shapely.LinearRing] = {}
        self.checks = 0

    def ring(self, s: float) -> shapely.LinearRing:
        if s not in self.rings:
            self.rings[s] = finger_boundary(self.shape, tuple(s * h for h in self.half), self.r, self.o)
        return self.rings[s]

    def caged(self, params: tuple[float, ...], s: float) -> bool:
        self.checks += 1
        res = verify_cage(self.shape, place(self.ring(s), params), self.r, (0.0, 0.0, 0.0), self.config)
        return res.verdict is Verdict.CERTIFIED

    def score(self, params: tuple[float, ...]) -> float:
        if self.caged(params, 1.0):
            return 1.0
        lo, hi = 0.0, 1.0
        for _ in range(self.o.scale_bisections - 1):
            mid = round(0.5 * (lo + hi), 6)
            lo, hi = (mid, hi) if self.caged(params, mid) else (lo, mid)
        return lo if lo > 0 or self.caged(params, 0.0) else -1.0


def search_start_cage(
    shape: Shape,
    n_fingers: int,
    half_widths: tuple[float, float, float],
    finger_radius: float,
    options: StartCageOptions = StartCageOptions(),
    initial: np.ndarray | None = None,
    deadline: float | None = None,
) -> StartCage:
    """The best placement found of ``n_fingers`` on the box's finger boundary (module docstring):
    ``initial`` fingers (N, 2) projected onto the boundary (e.g. a certified plan's start), then
    seeded random positions, then a coordinate search on the best; stops early at scale 1, and
    with the best so far once ``deadline`` (a :func:`time.perf_counter` value) has passed."""
    if n_fingers < 2:
        raise ValueError(f"n_fingers must be at least 2, got {n_fingers}")
    if any(not (math.isfinite(h) and h >= 0) for h in half_widths):
        raise ValueError(f"half_widths must be finite and >= 0, got {half_widths}")
    rng = np.random.default_rng(options.seed)
    sc = _Scorer(shape, tuple(float(h) for h in half_widths), finger_radius, options)
    history: list[tuple[float, tuple[float, ...]]] = []
    best: tuple[float, tuple[float, ...]] = (-1.0, ())
    starts: list[tuple[float, ...]] = []
    if initial is not None:
        f = np.asarray(initial, dtype=float)
        if f.shape != (n_fingers, 2):
            raise ValueError(f"initial fingers must have shape ({n_fingers}, 2), got {f.shape}")
        ring = sc.ring(1.0)
        starts.append(tuple(float(ring.project(shapely.Point(*p), normalized=True)) for p in f))
    for k in range(options.random_starts):
        if k % 2:  # independent positions
            starts.append(tuple(float(v) for v in np.sort(rng.uniform(0, 1, n_fingers))))
        else:  # evenly spaced, jittered
            phase = rng.uniform(0, 1)
            jitter = rng.normal(0, 0.35 / n_fingers, n_fingers)
            even = (phase + np.arange(n_fingers) / n_fingers + jitter) % 1.0
            starts.append(tuple(float(v) for v in np.sort(even)))

    def late() -> bool:
        return deadline is not None and bool(history) and time.perf_counter() > deadline

    for params in starts:
        if late():
            break
        s = sc.score(params)
        history.append((s, params))
        if s > best[0]:
            best = (s, params)
        if s >= 1.0:
            break
    for _ in range(options.passes if 0 <= best[0] < 1.0 else 0):
        improved = False
        for step in options.steps:
            for i in range(n_fingers):
                for sign in (1, -1):
                    if late():
                        return _result(sc, best, history)
                    trial = list(best[1])
                    trial[i] = (trial[i] + sign * step) % 1.0
                    s = sc.score(tuple(trial))
                    if s > best[0]:
                        best, improved = (s, tuple(trial)), True
                        break
                if best[0] >= 1.0:
                    break
            if best[0] >= 1.0:
                break
        if not improved or best[0] >= 1.0:
            break
    return _result(sc, best, history)


def _result(sc: _Scorer, best: tuple[float, tuple[float, ...]],
            history: list[tuple[float, tuple[float, ...]]]) -> StartCage:
    s, params = best
    return StartCage(place(sc.ring(max(s, 0.0)), params), params, s, sc.checks, tuple(history))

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
``s = 1`` meets the request. The best few caging placements (and an ``initial`` one, e.g. a
certified plan's start) are then refined in free finger coordinates (:func:`refine_start_cage`:
a finger step is kept when it raises the fingers' clearances of the scaled boxes and the fingers
still cage). Nothing here is a certificate: the certified set of a plan is the verifier's
(:func:`certifier.verify.plan.start_set` computes the one of a static start). Optionally
(``es_restarts``) a seeded evolution strategy in free coordinates follows
(:func:`evolve_start_cage`), a less local search scored the same way.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.affinity

from certifier.geometry import Shape
from certifier.verify.cage import verify_cage
from certifier.verify.types import Verdict, VerifierConfig

#: Random draws per evolution-strategy restart before it is skipped (:func:`evolve_start_cage`).
ES_DRAWS = 10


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
    #: Free-coordinate refinement (:func:`refine_start_cage`): finger steps (metres), largest
    #: first, box-scale levels of the clearance interpolation, and most cage checks.
    refine_steps: tuple[float, ...] = (4e-3, 2e-3, 1e-3, 0.5e-3)
    refine_levels: int = 20
    refine_checks: int = 120
    #: Ring placements refined (the best caging ones; the ``initial`` placement is refined too).
    refine_starts: int = 3
    #: Cage checks (coarse): first and finest orientation resolution of :func:`verify_cage`.
    theta_intervals: int = 64
    max_theta_intervals: int = 256
    seed: int = 0
    #: Free-coordinate evolution strategy after the refinement (:func:`evolve_start_cage`), for a
    #: search less local than the coordinate steps: restarts (0: none, the default), iterations per
    #: restart, first and smallest mutation step (metres), and the box-scale range of the rings its
    #: random starts are drawn on.
    es_restarts: int = 0
    es_iterations: int = 150
    es_sigma: float = 4e-3
    es_min_sigma: float = 2e-4
    es_start_scales: tuple[float, float] = (0.3, 0.9)

    def __post_init__(self) -> None:
        if self.random_starts < 1 or self.passes < 0 or self.scale_bisections < 1:
            raise ValueError("StartCageOptions: need random_starts >= 1, passes >= 0, scale_bisections >= 1")
        if not self.margin >= 0 or not self.theta_step > 0 or not all(s > 0 for s in self.steps):
            raise ValueError("StartCageOptions: margin >= 0, theta_step > 0 and positive steps required")
        lo, hi = self.es_start_scales
        if (self.es_restarts < 0 or self.es_iterations < 1 or not 0 < self.es_min_sigma <= self.es_sigma
                or not 0 <= lo <= hi <= 1):
            raise ValueError("StartCageOptions: need es_restarts >= 0, es_iterations >= 1, "
                             "0 < es_min_sigma <= es_sigma and 0 <= es_start_scales[0] <= [1] <= 1")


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


def nearest_clear_distance(shape: Shape, half_widths: tuple[float, float, float], finger_radius: float,
                           theta_step: float = math.radians(0.25)) -> float:
    """A lower bound (metres) on the distance from the nominal pose's origin of every finger centre
    that keeps each pose of the box ``[±hx] × [±hy] × [±hθ]`` collision-free.

    Such a centre lies outside the union of the object over the box dilated by ``finger_radius``.
    The union is taken over orientations sampled every ``theta_step`` (both ends included) without
    the chord dilation of :func:`swept_object`, and the disk is shapely's inscribed polygon: a
    subset of the true region, so the distance from the origin to its boundary (holes included)
    can only be smaller than the true one. 0 when the origin itself is outside the region.
    """
    hx, hy, ht = (float(v) for v in half_widths)
    if not (theta_step > 0 and finger_radius >= 0 and min(hx, hy, ht) >= 0):
        raise ValueError("nearest_clear_distance: need theta_step > 0, finger_radius >= 0 and "
                         f"half-widths >= 0, got {theta_step}, {finger_radius}, {half_widths}")
    k = max(1, math.ceil(2 * ht / theta_step)) if ht > 0 else 0
    thetas = np.linspace(-ht, ht, k + 1) if k else np.array([0.0])
    corners = [(sx * hx, sy * hy) for sx in (-1, 1) for sy in (-1, 1)]
    parts = [_plus_box(shapely.affinity.rotate(shape.polygon, float(th), origin=(0.0, 0.0),
                                                use_radians=True), corners) for th in thetas]
    region = shapely.union_all(parts).buffer(finger_radius, quad_segs=32)
    origin = shapely.Point(0.0, 0.0)
    return float(region.boundary.distance(origin)) if region.contains(origin) else 0.0


def turning_scale(shape: Shape, half_widths: tuple[float, float, float], finger_radius: float,
                  tol: float = 1e-3, s_max: float = 1.0, theta_step: float = math.radians(0.25)) -> float:
    """The largest box scale s in [0, ``s_max``] (bisected to ``tol``) at which some finger centre
    that keeps s·box free may still lie within ``circumradius + finger_radius`` of the origin
    (:func:`nearest_clear_distance`); ``s_max`` when that holds there.

    Beyond it every finger of every start whose fingers keep s·box free is farther than that
    from the origin, so the object turns through every orientation at the nominal position without
    touching a finger: the caged component of the nominal pose (a plan's certified initial set at
    most) then holds every orientation, or is unbounded. A set holding s·box with a bounded θ range
    needs s ≤ this scale. The nearest distance grows with s (the swept regions are nested), which
    the bisection assumes.
    """
    if not (tol > 0 and s_max > 0):
        raise ValueError(f"turning_scale: need tol > 0 and s_max > 0, got {tol}, {s_max}")
    limit = shape.circumradius + finger_radius

    def blocks(s: float) -> bool:
        return nearest_clear_distance(shape, tuple(s * v for v in half_widths), finger_radius,
                                      theta_step) <= limit

    if blocks(s_max):
        return s_max
    lo, hi = 0.0, s_max
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if blocks(mid) else (lo, mid)
    return lo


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
        self.checks = 0  # cage checks run (verify_cage calls)

    def ring(self, s: float) -> shapely.LinearRing:
        if s not in self.rings:
            self.rings[s] = finger_boundary(self.shape, tuple(s * h for h in self.half), self.r, self.o)
        return self.rings[s]

    def cages(self, fingers: np.ndarray) -> bool:
        """Whether ``fingers`` (N, 2) cage the object at the nominal pose (verify_cage CERTIFIED)."""
        self.checks += 1
        res = verify_cage(self.shape, fingers, self.r, (0.0, 0.0, 0.0), self.config)
        return res.verdict is Verdict.CERTIFIED

    def caged(self, params: tuple[float, ...], s: float) -> bool:
        return self.cages(place(self.ring(s), params))

    def score(self, params: tuple[float, ...]) -> float:
        if self.caged(params, 1.0):
            return 1.0
        lo, hi = 0.0, 1.0
        for _ in range(self.o.scale_bisections - 1):
            mid = round(0.5 * (lo + hi), 6)
            lo, hi = (mid, hi) if self.caged(params, mid) else (lo, mid)
        return lo if lo > 0 or self.caged(params, 0.0) else -1.0


class _Clearance:
    """Per finger, the largest box scale (continuous, in [0, 1]; -1: touching the nominal object)
    whose swept object the finger clears by ``finger_radius + margin``."""

    def __init__(self, shape: Shape, half_widths: tuple[float, float, float], r: float,
                 options: StartCageOptions) -> None:
        self.scales = np.linspace(0.0, 1.0, options.refine_levels + 1)
        self.regions = [swept_object(shape, tuple(s * h for h in half_widths), options.theta_step)
                        for s in self.scales]
        self.need = r + options.margin

    def of(self, fingers: np.ndarray) -> np.ndarray:
        out = []
        for p in np.asarray(fingers, dtype=float):
            pt = shapely.Point(float(p[0]), float(p[1]))
            d = np.array([reg.distance(pt) for reg in self.regions]) - self.need  # decreasing in s
            if d[0] < 0:
                out.append(-1.0)
                continue
            k = int(np.argmax(d < 0)) if np.any(d < 0) else len(d)
            if k == len(d):
                out.append(1.0)
                continue
            s0, s1, d0, d1 = self.scales[k - 1], self.scales[k], d[k - 1], d[k]
            out.append(float(s0 + (s1 - s0) * d0 / (d0 - d1)))
        return np.array(out)

    def key(self, fingers: np.ndarray) -> np.ndarray:
        """The per-finger scales of :meth:`of`, each capped at 1, sorted (the lowest first)."""
        return np.sort(np.minimum(self.of(fingers), 1.0))


def refine_start_cage(
    shape: Shape,
    fingers: np.ndarray,
    half_widths: tuple[float, float, float],
    finger_radius: float,
    options: StartCageOptions = StartCageOptions(),
    deadline: float | None = None,
    clearance: _Clearance | None = None,
) -> tuple[np.ndarray, float, int]:
    """A coordinate search over the 2N finger coordinates from a caging placement: a move is kept
    when it raises the sorted per-finger box scales (the lowest first, each capped at 1) and the
    fingers still cage the object (:func:`verify_cage` CERTIFIED). Returns (fingers, the box scale
    they clear, i.e. the lowest finger's, cage checks); a placement that does not cage is returned
    as it is with scale -1."""
    cl = clearance or _Clearance(shape, half_widths, finger_radius, options)
    sc = _Scorer(shape, half_widths, finger_radius, options)

    def spent() -> bool:
        return sc.checks >= options.refine_checks or (deadline is not None and time.perf_counter() > deadline)

    cur = np.array(fingers, dtype=float)
    if not sc.cages(cur):
        return cur, -1.0, sc.checks
    key = cl.key(cur)
    for step in options.refine_steps:
        improved = True
        while improved and key[0] < 1.0 and sc.checks < options.refine_checks:
            improved = False
            for i in np.argsort(np.minimum(cl.of(cur), 1.0)):  # the lowest finger first
                for move in ((step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step)):
                    if spent():
                        return cur, float(key[0]), sc.checks
                    trial = cur.copy()
                    trial[i] += move
                    tkey = cl.key(trial)
                    if tkey[0] < 0 or not _lex_greater(tkey, key):
                        continue
                    if sc.cages(trial):
                        cur, key, improved = trial, tkey, True
                        break
                if improved:
                    break
    return cur, float(key[0]), sc.checks


def spread_positions(rng: np.random.Generator, n_fingers: int) -> tuple[float, ...]:
    """Evenly spaced ring positions at a random phase, jittered (sorted, in [0, 1))."""
    phase = rng.uniform(0, 1)
    jitter = rng.normal(0, 0.35 / n_fingers, n_fingers)
    even = (phase + np.arange(n_fingers) / n_fingers + jitter) % 1.0
    return tuple(float(v) for v in np.sort(even))


def _lex_greater(a: np.ndarray, b: np.ndarray, tol: float = 1e-6) -> bool:
    for x, y in zip(a, b, strict=True):
        if x > y + tol:
            return True
        if x < y - tol:
            return False
    return False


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
            starts.append(spread_positions(rng, n_fingers))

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
                        return _refined(shape, n_fingers, sc, best, history, initial, deadline)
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
    return _refined(shape, n_fingers, sc, best, history, initial, deadline)


def _refined(shape: Shape, n_fingers: int, sc: _Scorer, best: tuple[float, tuple[float, ...]],
             history: list[tuple[float, tuple[float, ...]]], initial: np.ndarray | None,
             deadline: float | None) -> StartCage:
    """The ring search's best few placements, and ``initial`` as it is, refined in free coordinates
    (:func:`refine_start_cage`), then the evolution strategy (:func:`evolve_start_cage`, when
    ``es_restarts``); the best of all."""
    ring = _result(sc, best, history)
    if ring.scale >= 1.0:
        return ring
    out, cl = ring, None
    caging = [place(sc.ring(score), params)  # the ring search's caging placements, best first
              for score, params in sorted((h for h in history if h[0] >= 0), key=lambda h: -h[0])]
    if sc.o.refine_steps and sc.o.refine_checks >= 2:
        cl = _Clearance(shape, sc.half, sc.r, sc.o)
        starts = caging[: sc.o.refine_starts]
        for start in starts + ([] if initial is None else [np.asarray(initial, dtype=float)]):
            f, scale, checks = refine_start_cage(shape, start, sc.half, sc.r, sc.o, deadline, cl)
            sc.checks += checks
            if scale > out.scale:
                out = StartCage(f, out.params, scale, 0, ring.history)
            if out.scale >= 1.0:
                break
    if out.scale < 1.0 and sc.o.es_restarts:
        f, scale, checks = evolve_start_cage(shape, n_fingers, sc.half, sc.r, sc.o, deadline,
                                             cl or _Clearance(shape, sc.half, sc.r, sc.o), caging)
        sc.checks += checks
        if scale > out.scale:
            out = StartCage(f, out.params, scale, 0, ring.history)
    return StartCage(out.fingers, out.params, out.scale, sc.checks, ring.history)


def evolve_start_cage(
    shape: Shape,
    n_fingers: int,
    half_widths: tuple[float, float, float],
    finger_radius: float,
    options: StartCageOptions = StartCageOptions(),
    deadline: float | None = None,
    clearance: _Clearance | None = None,
    starts: Sequence[np.ndarray] = (),
) -> tuple[np.ndarray, float, int]:
    """A (1+1) evolution strategy in the 2N free finger coordinates, ``options.es_restarts`` times.

    Each restart starts from the next of ``starts`` (placements (N, 2), e.g. the ring search's
    caging ones), and once they are used up from seeded random positions on the finger boundary of
    the box scaled by a random s in ``es_start_scales`` (a start that does not cage is skipped; at
    most :data:`ES_DRAWS` draws per restart). A mutation moves each finger with probability 1/2
    (at least one) by a Gaussian step of the current size; it is kept when the sorted per-finger
    box scales (the lowest first, each capped at 1, as in :func:`refine_start_cage`) do not drop
    and the fingers still cage the object (:func:`verify_cage` CERTIFIED). The step grows 1.3-fold
    after a gain (to at most four times ``es_sigma``) and shrinks 0.93-fold otherwise; a restart
    ends after ``es_iterations`` mutations, below ``es_min_sigma``, at scale 1 or past
    ``deadline``. Returns (the best fingers, the box scale they clear, cage checks); scale -1 (and
    no fingers) when no start caged.
    """
    if n_fingers < 2:
        raise ValueError(f"n_fingers must be at least 2, got {n_fingers}")
    o = options
    cl = clearance or _Clearance(shape, half_widths, finger_radius, o)
    sc = _Scorer(shape, half_widths, finger_radius, o)
    rng = np.random.default_rng([o.seed, 1])  # a stream of its own: the ring search's draws are unchanged

    def late() -> bool:
        return deadline is not None and time.perf_counter() > deadline

    best_f, best_key = np.zeros((0, 2)), np.full(n_fingers, -1.0)
    given = [np.asarray(f, dtype=float) for f in starts]
    if any(f.shape != (n_fingers, 2) for f in given):
        raise ValueError(f"starts must be placements of shape ({n_fingers}, 2)")
    for _ in range(o.es_restarts):
        start = None
        while given and start is None and not late():
            f = given.pop(0)
            if cl.key(f)[0] >= 0 and sc.cages(f):
                start = f
        for _draw in range(0 if start is not None else ES_DRAWS):
            if late():
                break
            s = round(float(rng.uniform(*o.es_start_scales)), 3)
            f = place(sc.ring(s), spread_positions(rng, n_fingers))
            if cl.key(f)[0] >= 0 and sc.cages(f):
                start = f
                break
        if start is None:
            continue
        cur, key, sigma = start, cl.key(start), o.es_sigma
        for _it in range(o.es_iterations):
            if late() or key[0] >= 1.0 or sigma < o.es_min_sigma:
                break
            mask = rng.uniform(size=n_fingers) < 0.5
            mask[rng.integers(n_fingers)] = True
            trial = cur + rng.normal(0.0, sigma, cur.shape) * mask[:, None]
            tkey = cl.key(trial)
            if tkey[0] >= 0 and not _lex_greater(key, tkey) and sc.cages(trial):
                if _lex_greater(tkey, key):
                    sigma = min(1.3 * sigma, 4 * o.es_sigma)
                cur, key = trial, tkey
            else:
                sigma *= 0.93
        if _lex_greater(key, best_key):
            best_f, best_key = cur, key
        if best_key[0] >= 1.0 or late():
            break
    return best_f, float(best_key[0]), sc.checks


def _result(sc: _Scorer, best: tuple[float, tuple[float, ...]],
            history: list[tuple[float, tuple[float, ...]]]) -> StartCage:
    s, params = best
    return StartCage(place(sc.ring(max(s, 0.0)), params), params, s, sc.checks, tuple(history))

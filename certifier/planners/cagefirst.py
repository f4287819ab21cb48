"""Cage first, then connect: a start cage that holds the requested box, staged onto a certified plan.

The backward growth (:mod:`certifier.planners.growth`) prepends one waypoint with every finger
backed off along a ray and closes straight back onto the old start; it stops where the next
back-off opens an escape at the first waypoint. This planner starts instead from a placement that
already cages the requested box (:func:`certifier.planners.startcage.search_start_cage`: fingers on
the boundary of the box's swept object) and connects it to a certified seed plan's first waypoint
by a staged motion, then runs the seed plan:

1. the seeds themselves (the search has verified them already, so their verdicts come from the
   search's cache): only certified seeds are connected, the largest set first;
2. the start cage, its fingers matched to the seed's start (the assignment with the least total
   travel), moved onto the seed's start all at once (``direct``) or **one finger at a time**
   (``sequential``: the other fingers hold the cage while one moves), or half of them and then
   the other half (``pairs``: e.g. two opposite fingers squeeze the object, orienting it, while
   the others hold it). The first sequential order moves the finger with the longest travel
   first; when the verifier refutes or cannot certify the plan at a segment of the connection, the
   finger moved in that segment is moved last in the next order (the witness says which move
   opened the escape, wedged or crushed), up to ``orders`` orders. The start may be connected to
   the seed's first waypoint or to a later one (``joins``), skipping the seed's first squeezes,
   which wedge poses beyond the seed's own set;
3. when no schedule certifies, the start is pulled toward the seed's start (``start + λ ·
   (cage − start)``, λ bisected) and step 2 is repeated, so a partial way out of the seed can still
   give a larger set than the seed's; a certified plan short of the cage (λ < 1) becomes the seed
   of the next round (``rounds``), which pulls its start toward the cage again.

A seed with fewer fingers than the request (e.g. a shipped 4-finger plan for N = 5) is *lifted*
(``CageFirstOptions.extra_retreat``): the extra fingers' job is the start cage. The lifted seed is
first proposed with the extra fingers parked far from the object for the whole plan (the seed's own
set, as an N-finger plan, :func:`parked_extras`); then the start cage of the box is searched with N
fingers (seeded with that parked placement), the seed's M fingers are matched to M of the cage's
N fingers with the least travel (:func:`matched_lift`) and the others are the extras: they hold still while
the seed's fingers move onto the seed's start as above, then retreat from the object and stay
there while the seed runs (:func:`lift`), ending clear of the object (no goal contact).

Every candidate is a plan the verifier judges; the search keeps the certified one with the
largest set (or the first containing the request).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import shapely
import shapely.ops

from certifier.geometry import Shape
from certifier.planners.base import Candidate, PlanRequest, Proposals, capped
from certifier.planners.ring import extra_angles
from certifier.planners.startcage import StartCage, StartCageOptions, search_start_cage
from certifier.uncertainty import set_size
from certifier.verify.exact import finger_clearances

#: Finger travel (metres) below which a finger is treated as not moving in a sequential schedule.
STILL = 1e-7


@dataclass(frozen=True)
class CageFirstOptions:
    """Budget of :class:`CageFirstPlanner`."""

    #: Sequential orders tried per start (after the direct connection).
    orders: int = 4
    #: Bisections of the start's pull toward the seed (λ = 1, then halves).
    pull_bisections: int = 3
    #: Rounds: a round that certifies a larger set short of the start cage (λ < 1) is followed by
    #: one from its certified plan toward the start cage again.
    rounds: int = 3
    #: Seeds connected (the given plans the verifier certifies, the largest set first).
    max_seeds: int = 2
    #: Also try the two-group schedules (half of the fingers, then the other half).
    pairs: bool = True
    #: Seed waypoints the start is connected to, 0, 1, ... (None: every one but the last).
    joins: int | None = None
    #: The start-cage search.
    start: StartCageOptions = field(default_factory=StartCageOptions)
    #: Most candidates proposed (seeds included), so that the planners after it in a search keep a
    #: share of its candidates where no connection certifies the request (the triangle's took 87).
    max_candidates: int = 100
    #: Seeds with fewer fingers than requested are lifted (module docstring): after the connection
    #: the extra fingers retreat this far (metres) from the nominal object and stay (0: they hold
    #: still at the start cage to the end; None: such seeds are not used).
    extra_retreat: float | None = 20e-3
    #: Where the lifted seed's first candidate parks the extra fingers: this far (metres) beyond the
    #: circumradius plus the finger radius, in the widest gaps between the seed's start fingers.
    park_clearance: float = 20e-3

    def __post_init__(self) -> None:
        if (self.orders < 0 or min(self.pull_bisections, self.max_seeds, self.rounds, self.joins or 1,
                                   self.max_candidates) < 1):
            raise ValueError("CageFirstOptions: need orders >= 0, pull_bisections >= 1, max_seeds >= 1, "
                             "rounds >= 1, joins >= 1 (or None), max_candidates >= 1")
        if (self.extra_retreat is not None and not self.extra_retreat >= 0) or not self.park_clearance > 0:
            raise ValueError("CageFirstOptions: need extra_retreat >= 0 (or None) and park_clearance > 0, "
                             f"got {self.extra_retreat!r}, {self.park_clearance!r}")


class CageFirstPlanner:
    """Connects a start cage of the requested box to certified seed plans (module docstring)."""

    name = "cagefirst"

    def __init__(self, seeds: list[Candidate], options: CageFirstOptions = CageFirstOptions()) -> None:
        """``seeds``: plans to connect to (each is proposed first; only a certified one is used)."""
        self.seeds, self.options = list(seeds), options
        #: Set by the search: a :func:`time.perf_counter` time past which no start-cage search runs.
        self.deadline: float | None = None
        #: What the planner found about the start cages (for the search's notes).
        self.notes: list[str] = []
        #: Every connection candidate and its verdict, in order.
        self.log: list[Attempt] = []
        #: The start cage of each seed connected, in order.
        self.cages: list[StartCage] = []

    def propose(self, shape: Shape, request: PlanRequest) -> Proposals:
        """For each seed: the seed, then staged connections from the start cage (module docstring);
        at most ``options.max_candidates`` in all."""
        return capped(self._propose(shape, request), self.options.max_candidates)

    def _propose(self, shape: Shape, request: PlanRequest) -> Proposals:
        u = request.uncertainty
        if u is None or u.all_orientations:
            return
        certified: list[tuple[float, int, Candidate]] = []
        n, o = request.n_fingers, self.options
        for k, seed in enumerate(self.seeds):
            m = np.asarray(seed.waypoints).shape[1]
            if m < n and o.extra_retreat is not None:  # lifted: first the seed with parked extras
                seed = parked_extras(shape, seed, n, request.finger_radius, o.park_clearance)
            elif m != n:
                continue
            result = yield seed
            vol = _volume(result)
            if vol is not None:
                certified.append((vol, k, seed))
        for vol, _, seed in sorted(certified, key=lambda t: (-t[0], t[1]))[: o.max_seeds]:
            yield from self._connect(shape, request, seed, vol)

    def _connect(self, shape: Shape, request: PlanRequest, seed: Candidate, seed_volume: float) -> Proposals:
        """The start cage of the request, then ``rounds`` pull bisections: each round connects from
        the start cage toward the last round's certified winner (the seed at first). A lifted seed
        (``lifted_from`` in its parameters) is connected with its extra fingers holding the cage."""
        w_seed = np.asarray(seed.waypoints, dtype=float)
        cage = search_start_cage(shape, request.n_fingers, request.uncertainty.half_widths,
                                 request.finger_radius, self.options.start, initial=w_seed[0],
                                 deadline=self.deadline)
        self.cages.append(cage)
        self.notes.append(f"cagefirst: start cage at box scale {cage.scale:g} ({cage.checks} cage checks)")
        if cage.scale < 0:
            return
        m = int(seed.params.get("lifted_from", request.n_fingers))
        if m < request.n_fingers:  # the extras: the cage fingers the seed's fingers do not go to
            retreat = float(self.options.extra_retreat or 0.0)
            extras = matched_lift(cage.fingers, w_seed[0], m)[m:]
            w_seed = lift(shape, w_seed[:, :m], extras, retreat)
            seed = replace(seed, waypoints=w_seed,
                           params={**seed.params, "extra_retreat_mm": round(retreat * 1e3, 3)})
        current, best = w_seed, seed_volume
        for rnd in range(self.options.rounds):
            target = matched_lift(cage.fingers, current[0], m)
            won = yield from self._round(shape, request.finger_radius, seed, current, target, best, cage, rnd)
            if won is None:
                return
            current, best, lam = won
            if lam >= 1.0:  # the start cage itself is connected
                return

    def _round(self, shape: Shape, radius: float, seed: Candidate, w_seed: np.ndarray, target: np.ndarray,
               best: float, cage: StartCage, rnd: int):  # noqa: ANN202 - generator: (waypoints, volume, pull)
        """One pull bisection from ``w_seed`` toward ``target`` (module docstring, steps 2 and 3)."""
        o = self.options
        lo, hi, lam = 0.0, 1.0, 1.0
        found = None
        for _ in range(o.pull_bisections):
            start = w_seed[0] + lam * (target - w_seed[0])
            won = False
            joins = len(w_seed) - 1 if o.joins is None else min(o.joins, len(w_seed) - 1)
            if finger_clearances(shape, start, radius, np.zeros(3))[0].min() < 0:
                joins = 0  # the pulled start overlaps the nominal object (refuted at once): not proposed
            for k in range(joins):
                for schedule, order in self._schedules(start, w_seed[k]):
                    while True:
                        prefix = staged(start, w_seed[k], order)
                        w = np.concatenate([prefix, w_seed[k + 1:]])
                        cand = self._candidate(seed, w, cage, lam, k, schedule, order, rnd)
                        result = yield cand
                        vol = _volume(result)
                        self.log.append(Attempt(cand.params, len(prefix) - 1, vol, failing_segment(result),
                                                "" if result is None else result.failure_summary()))
                        if vol is not None and vol > best:
                            best, won, found = vol, True, (w, vol, lam)
                            break
                        seg = failing_segment(result)
                        if order is None or (seg is not None and seg >= len(prefix) - 1):
                            break  # the seed's part failed: the next schedule (or join) instead
                        order = postpone(order, seg, len(prefix) - 1)
                        if order is None:
                            break
                    if won:
                        break
                if won:
                    break
            lo, hi = (lam, hi) if won else (lo, lam)
            if won and lam >= 1.0:
                break
            lam = 0.5 * (lo + hi)
        return found

    def _schedules(self, start: np.ndarray, end: np.ndarray):  # noqa: ANN202 - a generator of schedules
        """('direct', None); ('sequential', order) one finger at a time, the longest travel first
        (each later order is derived from the previous one's failure by the caller, ``orders`` in
        all); then ('pairs', order) for each split of the moving fingers into two groups of equal
        size, the group with the longer travel first (``pairs``)."""
        yield "direct", None
        travel = np.linalg.norm(start - end, axis=1)
        moving = [int(i) for i in np.argsort(-travel) if travel[i] > STILL]
        if self.options.orders and len(moving) > 1:
            yield "sequential", CloseOrder([(i,) for i in moving], self.options.orders)
        if not self.options.pairs or len(moving) < 4 or len(moving) % 2:
            return
        half = len(moving) // 2
        for group in itertools.combinations(sorted(moving), half):
            if sorted(moving)[0] not in group:
                continue  # each split once
            rest = tuple(i for i in sorted(moving) if i not in group)
            a, b = sorted((group, rest), key=lambda g: -float(travel[list(g)].sum()))
            yield "pairs", CloseOrder([a, b], 2)

    def _candidate(self, seed: Candidate, w: np.ndarray, cage: StartCage, lam: float, join: int,
                   schedule: str, order: CloseOrder | None, rnd: int = 0) -> Candidate:
        params: dict[str, Any] = {**seed.params, "cagefirst": schedule, "pull": lam, "join": join,
                                  "cage_scale": cage.scale}
        if rnd:
            params["cagefirst_round"] = rnd
        if order is not None:
            params["order"] = "-".join("".join(str(i) for i in g) for g in order.groups)
        return Candidate(w, f"{seed.planner}+cagefirst", params, seed.goal_contacts, seed.theta_schedule,
                         seed.limit_rule, seed.verifier)


@dataclass(frozen=True)
class Attempt:
    """One connection candidate: its parameters, the segments of its connection (the seed's part
    follows), its certified volume (None: not certified), the segment its invariance failed at and
    the verifier's failure summary ('' when certified)."""

    params: dict[str, Any]
    connection_segments: int
    volume: float | None
    failed_segment: int | None
    reason: str

    @property
    def where(self) -> str:
        """'connection', 'seed' (the seed's part of the plan) or '' (no segment named)."""
        if self.failed_segment is None:
            return ""
        return "connection" if self.failed_segment < self.connection_segments else "seed"


@dataclass
class CloseOrder:
    """Groups of fingers moved one group after the other, and how many more orders may be tried."""

    groups: list[tuple[int, ...]]
    left: int


def postpone(order: CloseOrder, segment: int | None, n_connection: int) -> CloseOrder | None:
    """The next order: the group moved in the failing ``segment`` of the connection moved last (with
    no segment in the connection, the first group moved last); None when the orders are used up
    or the order would not change."""
    if order.left <= 1:
        return None
    k = segment if segment is not None and 0 <= segment < min(n_connection, len(order.groups)) else 0
    moved = order.groups[k]
    nxt = [g for g in order.groups if g != moved] + [moved]
    if nxt == order.groups:
        return None
    return CloseOrder(nxt, order.left - 1)


def staged(start: np.ndarray, end: np.ndarray, order: CloseOrder | None) -> np.ndarray:
    """Waypoints (K+1, N, 2) from ``start`` to ``end``: straight (``order`` None), or moving the
    groups of ``order`` one after the other (each finger straight from its start to its end;
    fingers in no group move together at the end)."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    if order is None:
        return np.stack([start, end])
    cur, out = start.copy(), [start.copy()]
    for g in order.groups:
        idx = [i for i in g if np.linalg.norm(end[i] - cur[i]) > STILL]
        if idx:
            cur = cur.copy()
            cur[idx] = end[idx]
            out.append(cur)
    if np.max(np.linalg.norm(end - cur, axis=1)) > STILL:
        out.append(end.copy())
    return np.stack(out)


def matched_lift(fingers: np.ndarray, starts: np.ndarray, m: int) -> np.ndarray:
    """``fingers`` (N, 2) reordered for a plan starting at ``starts`` (N, 2) whose first ``m`` fingers
    are a seed's: the m of them going to ``starts[:m]`` with the least total travel first, then the
    others matched to ``starts[m:]`` (the extra fingers) with the least travel (:func:`matched`);
    ``m = N``: :func:`matched`."""
    f, t = np.asarray(fingers, dtype=float), np.asarray(starts, dtype=float)
    if f.shape != t.shape or not 1 <= m <= len(f) <= 8:
        raise ValueError(f"matched_lift: fingers {f.shape} and starts {t.shape} must agree, "
                         f"1 <= m = {m} <= N <= 8")
    if m == len(f):
        return matched(f, t)
    cost = np.linalg.norm(f[:, None] - t[None, :m], axis=2)
    best = min(itertools.permutations(range(len(f)), m), key=lambda p: sum(cost[p[i], i] for i in range(m)))
    rest = [i for i in range(len(f)) if i not in best]
    return np.concatenate([f[list(best)], matched(f[rest], t[m:])])


def retreated(shape: Shape, points: np.ndarray, distance: float) -> np.ndarray:
    """``points`` (K, 2) moved ``distance`` (metres) straight away from the nearest point of the
    object at the nominal pose (from its centre for a point on the boundary)."""
    out = []
    for p in np.asarray(points, dtype=float):
        q = shapely.ops.nearest_points(shape.polygon, shapely.Point(*p))[0]
        d = p - np.array([q.x, q.y])
        if np.linalg.norm(d) < 1e-9:
            d = p
        if np.linalg.norm(d) < 1e-12:
            raise ValueError("retreated: a point at the object's centre has no direction to retreat")
        out.append(p + distance * d / np.linalg.norm(d))
    return np.array(out).reshape(-1, 2)


def lift(shape: Shape, waypoints: np.ndarray, extras: np.ndarray, retreat: float) -> np.ndarray:
    """A seed plan (T+1, M, 2) with extra fingers (K, 2) appended: they stand at ``extras`` at the
    first waypoint, then (one segment in which only they move) retreat ``retreat`` metres from
    the nominal object (:func:`retreated`) and stay there while the seed runs: (T+2, M+K, 2);
    ``retreat = 0``: they stand still throughout, (T+1, M+K, 2)."""
    w, e = np.asarray(waypoints, dtype=float), np.asarray(extras, dtype=float).reshape(-1, 2)
    if w.ndim != 3 or w.shape[2] != 2 or not len(e):
        raise ValueError(f"lift: need waypoints (T+1, M, 2) and at least one extra finger, got {w.shape}, "
                         f"{e.shape}")
    if not retreat >= 0:
        raise ValueError(f"lift: retreat must be >= 0, got {retreat!r}")
    if retreat == 0:
        return np.concatenate([w, np.broadcast_to(e, (len(w), *e.shape))], axis=1)
    parked = retreated(shape, e, retreat)
    rest = np.concatenate([w, np.broadcast_to(parked, (len(w), *e.shape))], axis=1)
    return np.concatenate([np.concatenate([w[:1], e[None]], axis=1), rest])


def parked_extras(shape: Shape, seed: Candidate, n_fingers: int, radius: float,
                  clearance: float) -> Candidate:
    """``seed`` as an ``n_fingers`` plan: the extra fingers stand still for the whole plan
    ``clearance`` beyond the circumradius plus ``radius``, each in the middle of the widest angular
    gap between the seed's start fingers (and the extras so far); they end clear of the object."""
    w = np.asarray(seed.waypoints, dtype=float)
    m = w.shape[1]
    if not m < n_fingers:
        raise ValueError(f"parked_extras: the seed has {m} fingers, not fewer than {n_fingers}")
    far = shape.circumradius + radius + clearance
    angles = extra_angles([math.atan2(p[1], p[0]) for p in w[0]], n_fingers - m)
    extras = far * np.array([[math.cos(a), math.sin(a)] for a in angles])
    contacts = None if seed.goal_contacts is None else (*seed.goal_contacts, *(None,) * (n_fingers - m))
    params = {**seed.params, "lifted_from": m}
    return replace(seed, waypoints=lift(shape, w, extras, 0.0), planner=f"{seed.planner}+lift",
                   params=params, goal_contacts=contacts)


def matched(fingers: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """``fingers`` (N, 2) reordered so that finger i goes to ``targets[i]`` with the least total
    travel (all N! assignments for N <= 8)."""
    f, t = np.asarray(fingers, dtype=float), np.asarray(targets, dtype=float)
    if f.shape != t.shape:
        raise ValueError(f"fingers {f.shape} and targets {t.shape} differ in shape")
    n = len(f)
    if n > 8:
        raise ValueError(f"matched: at most 8 fingers, got {n}")
    cost = np.linalg.norm(f[:, None] - t[None], axis=2)
    best = min(itertools.permutations(range(n)), key=lambda p: sum(cost[p[i], i] for i in range(n)))
    return f[list(best)]


def failing_segment(result: Any) -> int | None:
    """The segment (waypoint index of its start) where a non-certified plan's invariance failed."""
    if result is None:
        return None
    inv = result.invariance
    step = (inv.details or {}).get("step") if isinstance(inv.details, dict) else None
    if step is None and isinstance(inv.witness, dict):
        step = inv.witness.get("segment")
    return None if step is None or not math.isfinite(float(step)) else int(step)


def _volume(result: Any) -> float | None:
    if result is None or not result.is_certified:
        return None
    size = set_size(result.initial_set)
    return None if size is None else size.volume


__all__ = [
    "Attempt",
    "CageFirstOptions",
    "CageFirstPlanner",
    "failing_segment",
    "lift",
    "matched",
    "matched_lift",
    "parked_extras",
    "retreated",
    "staged",
]

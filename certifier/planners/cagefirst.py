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

Every candidate is a plan the verifier judges; the search keeps the certified one with the
largest set (or the first containing the request).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from certifier.geometry import Shape
from certifier.planners.base import Candidate, PlanRequest, Proposals, capped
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

    def __post_init__(self) -> None:
        if (self.orders < 0 or min(self.pull_bisections, self.max_seeds, self.rounds, self.joins or 1,
                                   self.max_candidates) < 1):
            raise ValueError("CageFirstOptions: need orders >= 0, pull_bisections >= 1, max_seeds >= 1, "
                             "rounds >= 1, joins >= 1 (or None), max_candidates >= 1")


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
        fitting = [c for c in self.seeds if np.asarray(c.waypoints).shape[1] == request.n_fingers]
        for k, seed in enumerate(fitting):
            result = yield seed
            vol = _volume(result)
            if vol is not None:
                certified.append((vol, k, seed))
        for vol, _, seed in sorted(certified, key=lambda t: (-t[0], t[1]))[: self.options.max_seeds]:
            yield from self._connect(shape, request, seed, vol)

    def _connect(self, shape: Shape, request: PlanRequest, seed: Candidate, seed_volume: float) -> Proposals:
        """The start cage of the request, then ``rounds`` pull bisections: each round connects from
        the start cage toward the last round's certified winner (the seed at first)."""
        w_seed = np.asarray(seed.waypoints, dtype=float)
        cage = search_start_cage(shape, request.n_fingers, request.uncertainty.half_widths,
                                 request.finger_radius, self.options.start, initial=w_seed[0],
                                 deadline=self.deadline)
        self.cages.append(cage)
        self.notes.append(f"cagefirst: start cage at box scale {cage.scale:g} ({cage.checks} cage checks)")
        if cage.scale < 0:
            return
        current, best = w_seed, seed_volume
        for rnd in range(self.options.rounds):
            target = matched(cage.fingers, current[0])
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


__all__ = ["Attempt", "CageFirstOptions", "CageFirstPlanner", "failing_segment", "matched", "staged"]

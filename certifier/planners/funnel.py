"""Funnel plans straight onto a goal grasp: back every goal finger off its contact, then close.

The smallest plan that can certify anything for an object whose goal grasp is form-closed and
observable: each goal finger starts ``d`` away from its contact and closes in two straight steps
(a pre-contact point ``approach`` from the contact along the same direction, then the contact), so
the object is squeezed into the grasp from a small neighbourhood of the nominal pose. A finger
backs off along the direction, within ``max_turn`` of its contact's outward normal, that leaves it
the most clearance at ``d`` with the whole segment collision-free at the nominal pose
(:func:`funnel_directions`): a finger in a concave corner touches two edges, and backing it off
along one edge's normal would push it into the other. Fingers beyond the goal's contacts (N larger
than the grasp) sit in the widest angular gaps between the goal fingers (seen from the origin),
start ``d + extra_clearance`` clear of the object along their ray (or a fixed clearance, below) and
end ``extra_clearance`` clear, closing the gaps through which the object would otherwise escape at
a larger ``d``.

How far ``d`` may go is the verifier's question: the planner bisects it, per goal grasp, starting at
``start_backoff`` (or the goal's own ``backoff``, e.g. a warm start's, and for at most its own
``max_trials`` if it has one), doubling while the verifier certifies (up to ``max_backoff``) and
halving when it does not (down to ``min_backoff``); the result of every candidate comes back through
``generator.send``. A goal with fewer contacts than fingers gets one more bisection per fixed
start clearance of the extra fingers (``extra_starts``), beginning at the back-off the first one
could not certify: extra fingers that stay near the object leave less room for the escapes that
stop the goal fingers' back-off. The planner goes on to the next goal grasps until ``max_goals``
of them have certified (the search keeps the largest set; different goals give very different
sets), sharing the time left until the search's deadline among the bisections still to run
(``share_time``). After all the bisections, when the user requested an uncertainty, the planner
also proposes funnels onto the first certified goal whose fingers each start just clear of the
object over the requested box (:func:`request_funnel`, per finger, not one uniform back-off). A
refuted observability (a property of the final fingers, the same for every back-off) moves on to
the next goal at once. The search then grows the best funnel backwards
(:class:`certifier.planners.growth.GrowthPlanner`) to enlarge its set. Nothing here is a
certificate: only the verifier's three CERTIFIED verdicts are.
"""

from __future__ import annotations

import math
import time
from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from certifier.geometry import Shape
from certifier.planners.base import Candidate, PlanRequest, Proposals
from certifier.planners.goals import GoalDrivenPlanner, GoalGrasp, GoalSource, ray_contact, snap_to_contact
from certifier.planners.ring import extra_angles
from certifier.verify.exact import finger_clearances


@dataclass(frozen=True)
class FunnelOptions:
    """The back-off bisection and geometry of :class:`FunnelPlanner` (metres, radians)."""

    #: First back-off tried per goal grasp.
    start_backoff: float = 2e-3
    #: Largest and smallest back-off tried.
    max_backoff: float = 8e-3
    min_backoff: float = 0.25e-3
    #: Most candidates per goal grasp (the bisection stops earlier when the bracket closes).
    max_trials: int = 5
    #: Bisection stops when the bracket [certified, refuted] is narrower than this.
    resolution: float = 0.5e-3
    #: Pre-contact point this far from the contact (none when the back-off is not twice as far).
    approach: float = 0.5e-3
    #: Back-off directions are searched within this angle of the contact's outward normal.
    max_turn: float = math.radians(80.0)
    #: Angular step of that direction search.
    turn_step: float = math.radians(5.0)
    #: Final clearance of the fingers beyond the goal's contacts.
    extra_clearance: float = 2e-3
    #: Stop after this many goal grasps have certified (in order; a goal that certifies nothing does
    #: not count): the search keeps the largest set and the growth enlarges it (1: the first goal
    #: that certifies only).
    max_goals: int = 3
    #: Start clearances of the fingers beyond the goal's contacts, one bisection of the goal fingers'
    #: back-off per entry (a *lane*): None = ``backoff + extra_clearance`` (they back off with the
    #: goal fingers); a number = that far clear of the object at the start whatever the back-off
    #: (they then leave less room to escape through their gaps as the goal fingers back off farther).
    #: Only for goals with fewer contacts than fingers.
    extra_starts: tuple[float | None, ...] = (None, 4e-3)
    #: Share the time left until the search's deadline (:attr:`FunnelPlanner.deadline`) equally
    #: among the lanes still to run: a lane starts no further candidate past its share once it has
    #: run ``lane_trials`` of them, so a long bisection of the first goal cannot starve the others.
    share_time: bool = True
    lane_trials: int = 4
    #: After the lanes, with a requested uncertainty: funnels onto the goal of the first lane that
    #: certified whose fingers each start just clear of the object over the request (scaled by
    #: these factors).
    request_scales: tuple[float, ...] = (1.0, 0.6)
    #: Clearance over the sampled request poses of such a start.
    request_margin: float = 0.5e-3

    def __post_init__(self) -> None:
        if not 0 < self.min_backoff <= self.start_backoff <= self.max_backoff:
            raise ValueError("FunnelOptions: need 0 < min_backoff <= start_backoff <= max_backoff")
        if self.max_trials < 1 or not self.resolution > 0 or not self.approach > 0:
            raise ValueError("FunnelOptions: max_trials must be >= 1, resolution and approach positive")
        if not 0 <= self.max_turn <= math.pi / 2 or not self.turn_step > 0:
            raise ValueError("FunnelOptions: need 0 <= max_turn <= pi/2 and turn_step > 0")
        if not self.extra_clearance > 0:
            raise ValueError("FunnelOptions: extra_clearance must be positive")
        if self.max_goals < 1 or self.lane_trials < 1 or not self.extra_starts:
            raise ValueError("FunnelOptions: max_goals and lane_trials must be >= 1, extra_starts non-empty")
        if any(e is not None and not e > 0 for e in self.extra_starts):
            raise ValueError("FunnelOptions: every extra_starts entry must be None or positive")


class FunnelPlanner(GoalDrivenPlanner):
    """Funnels onto each goal grasp with a verifier-bisected back-off (module docstring)."""

    name = "funnel"

    def __init__(
        self, goals: Sequence[GoalGrasp] | GoalSource, options: FunnelOptions = FunnelOptions()
    ) -> None:
        """Candidates are generated for each goal grasp in order (a :class:`GoalSource` is computed
        when the first goal is needed)."""
        super().__init__(goals)
        self.options = options

    @property
    def notes(self) -> tuple[str, ...]:
        """Why the goal-grasp tries failed (a lazy goal source's notes, once computed)."""
        return self.goals.notes if isinstance(self.goals, GoalSource) else ()

    def propose(self, shape: Shape, request: PlanRequest) -> Proposals:
        """Bisected back-offs per goal grasp and extra-finger start (a lane), the lanes of one goal
        after another until ``max_goals`` goals have certified; needs the verifier's results sent
        back. A goal's later lanes (fixed extra-finger starts) begin their bisection at the back-off
        its first lane could not certify (they exist to go farther). Last, with a requested
        uncertainty: the request funnels (:func:`request_funnel`) of the first lane that certified,
        at its largest certified back-off (last: they seldom certify, docs/sets.md)."""
        o = self.options
        n = request.n_fingers
        certified = 0
        first: tuple[GoalGrasp, float] | None = None  # the first certified lane's goal and back-off
        for goal in self.goals:  # a lazy source computes more goals only when asked for them
            if len(goal.points) > n:
                continue
            extras = o.extra_starts if len(goal.points) < n else (None,)
            goal_ok, first_fail = False, None
            for j, extra in enumerate(extras):
                lanes_left = len(extras) - j + max(o.max_goals - certified - 1, 0) * len(o.extra_starts)
                lane_end = self._lane_end(lanes_left)
                d0 = first_fail if j and first_fail is not None else self._start(goal)
                lo, hi, unobservable = yield from self._bisect(shape, request, goal, extra, d0, lane_end)
                if unobservable:  # the final fingers, the same in every lane: next goal
                    break
                if j == 0:
                    first_fail = hi if math.isfinite(hi) else None
                if lo > 0.0:
                    goal_ok = True
                    first = first or (goal, lo)
            certified += goal_ok
            if certified >= o.max_goals:  # before asking a lazy source for another goal
                break
        if first is not None and request.uncertainty is not None:  # last: they rarely certify
            yield from self._request_funnels(shape, request, *first)

    def _start(self, goal: GoalGrasp) -> float:
        """The first back-off of ``goal``'s first lane: its own (e.g. a warm start's, clipped to the
        options' range), else ``start_backoff``."""
        o = self.options
        if goal.backoff is None:
            return o.start_backoff
        return min(max(goal.backoff, o.min_backoff), o.max_backoff)

    def _lane_end(self, lanes_left: int) -> float | None:
        """When a lane starts no further candidate (after ``lane_trials``): an equal share of the time
        left until the deadline among the ``lanes_left`` lanes still to run."""
        if not self.options.share_time or self._deadline is None:
            return None
        return time.perf_counter() + max(self._deadline - time.perf_counter(), 0.0) / max(lanes_left, 1)

    def _request_funnels(
        self, shape: Shape, request: PlanRequest, goal: GoalGrasp, backoff: float
    ) -> Proposals:
        """The request funnels of ``goal`` at a certified ``backoff`` (one per ``request_scales``)."""
        contacts = goal.contacts + (None,) * (request.n_fingers - len(goal.points))
        params: dict[str, Any] = {"goal": goal.source, "backoff_mm": backoff * 1e3}
        for scale in self.options.request_scales:
            wr = request_funnel(shape, goal, request, backoff, scale, self.options)
            if wr is not None:
                yield Candidate(wr, self.name, {**params, "request_scale": scale}, contacts)

    def _bisect(
        self,
        shape: Shape,
        request: PlanRequest,
        goal: GoalGrasp,
        extra: float | None,
        first: float,
        lane_end: float | None,
    ) -> Generator[Candidate, Any, tuple[float, float, bool]]:
        """One lane: the back-off bisection of ``goal`` from ``first`` with the extra fingers starting
        ``extra`` clear (None: with the back-off). Returns the largest certified back-off (0: none),
        the smallest one not certified (inf: none) and whether observability was refuted."""
        o = self.options
        n = request.n_fingers
        lo, hi = 0.0, math.inf  # largest certified, smallest not certified
        d = first
        for trial in range(o.max_trials if goal.max_trials is None else goal.max_trials):
            if trial >= o.lane_trials and lane_end is not None and time.perf_counter() > lane_end:
                break
            w = funnel_plan(shape, goal, n, request.finger_radius, d, o, extra)
            if w is None:  # no collision-free start at this back-off
                hi = d
            else:
                contacts = goal.contacts + (None,) * (n - len(goal.points))
                params: dict[str, Any] = {"goal": goal.source, "backoff_mm": d * 1e3}
                if extra is not None:
                    params["extra_start_mm"] = extra * 1e3
                result = yield Candidate(w, self.name, params, goal_contacts=contacts)
                if result is not None and result.is_certified:
                    lo = d
                elif _unobservable(result):
                    return lo, hi, True
                else:
                    hi = d
            if hi == math.inf:
                d = min(2.0 * d, o.max_backoff)
                if d <= lo:
                    break
            elif lo == 0.0:
                d = 0.5 * d
                if d < o.min_backoff:
                    break
            else:
                if hi - lo < o.resolution:
                    break
                d = 0.5 * (lo + hi)
        return lo, hi, False


def funnel_directions(
    shape: Shape, points: np.ndarray, radius: float, backoff: float, options: FunnelOptions = FunnelOptions()
) -> np.ndarray | None:
    """Unit back-off directions (m, 2) of the goal fingers, or None if one has no free segment.

    Per finger: among the directions within ``max_turn`` of its contact's outward normal (steps of
    ``turn_step``), the one whose segment of length ``backoff`` from the contact is collision-free
    at the nominal pose (10 samples) and ends with the most clearance; ties go to the smaller turn.
    """
    out = []
    turns = np.arange(-options.max_turn, options.max_turn + 1e-12, options.turn_step)
    turns = turns[np.argsort(np.abs(turns), kind="stable")]
    s = np.linspace(0.1, 1.0, 10)[:, None]
    for p in np.asarray(points, dtype=float):
        n = snap_to_contact(shape, p, radius)[1]
        a0 = math.atan2(n[1], n[0])
        best: tuple[float, np.ndarray] | None = None
        for da in turns:
            u = np.array([math.cos(a0 + da), math.sin(a0 + da)])
            c = finger_clearances(shape, p + s * backoff * u, radius, np.zeros(3))[0]
            if c.min() <= 0:
                continue
            if best is None or c[-1] > best[0] + 1e-9:
                best = (float(c[-1]), u)
        if best is None:
            return None
        out.append(best[1])
    return np.array(out)


def extra_fingers(shape: Shape, points: np.ndarray, n_fingers: int, radius: float, gap: float) -> np.ndarray:
    """Centres (n_fingers - m, 2) of the fingers beyond the m goal contacts: each on the ray through
    the middle of the widest angular gap between the fingers so far (seen from the body origin),
    ``gap`` clear of the object at the nominal pose."""
    pts = np.asarray(points, dtype=float)
    angles = extra_angles([math.atan2(p[1], p[0]) for p in pts], n_fingers - len(pts))
    return np.array(
        [ray_contact(shape, a, radius, gap) * np.array([math.cos(a), math.sin(a)]) for a in angles]
    ).reshape(-1, 2)


def request_funnel(
    shape: Shape,
    goal: GoalGrasp,
    request: PlanRequest,
    backoff: float,
    scale: float,
    options: FunnelOptions = FunnelOptions(),
) -> np.ndarray | None:
    """A funnel whose fingers start just clear of the object over the requested uncertainty.

    Each finger backs off (along its funnel direction for ``backoff``; an extra finger along its ray)
    by the smallest multiple of 0.25 mm, times ``scale`` but at least ``backoff``, at which it is
    ``request_margin`` clear of the object at 81 poses sampled in the request box (a heuristic:
    the verifier judges). None without a request, for every orientation, or when no start is free.
    """
    u = request.uncertainty
    if u is None or u.all_orientations:
        return None
    hx, hy, ht = u.half_widths
    th = np.linspace(-ht, ht, 9)
    xy = np.array([(x, y) for x in (-hx, 0.0, hx) for y in (-hy, 0.0, hy)])
    poses = np.array([(x, y, t) for t in th for x, y in xy])
    radius, n = request.finger_radius, request.n_fingers
    base = funnel_plan(shape, goal, n, radius, backoff, options)
    if base is None:
        return None
    end = base[-1]
    dirs = base[0] - end
    dirs /= np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-12)
    steps = np.arange(1, int(4 * options.max_backoff / 0.25e-3) + 1) * 0.25e-3
    start = end.copy()
    for k in range(n):
        cands = end[k] + steps[:, None] * dirs[k]
        c = finger_clearances(shape, cands, radius, poses).min(axis=0)
        ok = np.nonzero(c >= options.request_margin)[0]
        if len(ok) == 0:
            return None
        d = max(backoff, scale * float(steps[ok[0]]))
        start[k] = end[k] + d * dirs[k]
    if finger_clearances(shape, start, radius, np.zeros(3))[0].min() <= 0:
        return None
    pre = end + options.approach * dirs
    return np.stack([start, pre, end])


def funnel_plan(
    shape: Shape,
    goal: GoalGrasp,
    n_fingers: int,
    radius: float,
    backoff: float,
    options: FunnelOptions = FunnelOptions(),
    extra_start: float | None = None,
) -> np.ndarray | None:
    """Waypoints (3 or 2, n_fingers, 2): start, pre-contact (when ``backoff >= 2 approach``), goal.

    The fingers beyond the goal's contacts start ``extra_start`` clear of the object (None:
    ``backoff + options.extra_clearance``) and end ``options.extra_clearance`` clear. None when a
    goal finger has no collision-free back-off segment or an extra finger's ray has no room (see the
    module docstring for the geometry).
    """
    pts = np.asarray(goal.points, dtype=float)
    m = len(pts)
    if m > n_fingers:
        raise ValueError(f"goal grasp has {m} contacts, more than the {n_fingers} fingers requested")
    dirs = funnel_directions(shape, pts, radius, backoff, options)
    if dirs is None:
        return None
    start = np.zeros((n_fingers, 2))
    end = np.zeros((n_fingers, 2))
    start[:m], end[:m] = pts + backoff * dirs, pts
    pre_frac = options.approach / backoff
    gap0 = options.extra_clearance + backoff if extra_start is None else extra_start
    start[m:] = extra_fingers(shape, pts, n_fingers, radius, gap0)
    end[m:] = extra_fingers(shape, pts, n_fingers, radius, options.extra_clearance)
    if pre_frac <= 0.5:
        pre = end + pre_frac * (start - end)
        return np.stack([start, pre, end])
    return np.stack([start, end])


def _unobservable(result: object) -> bool:
    """Whether the verifier refuted observability (a property of the goal alone, not of the back-off)."""
    obs = getattr(result, "observability", None)
    return obs is not None and getattr(obs.verdict, "value", None) == "REFUTED"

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
start ``d + extra_clearance`` clear of the object along their ray and end ``extra_clearance``
clear, closing the gaps through which the object would otherwise escape at a larger ``d``.

How far ``d`` may go is the verifier's question: the planner bisects it, per goal grasp, starting at
``start_backoff``, doubling while the verifier certifies (up to ``max_backoff``) and halving when it
does not (down to ``min_backoff``); the result of every candidate comes back through
``generator.send``. After a goal's first certified back-off, when the user requested an
uncertainty, the planner also proposes funnels whose fingers each start just clear of the object
over the requested box (:func:`request_funnel`, per finger, not one uniform back-off). A refuted
observability (a property of the final fingers, the same for every
back-off) moves on to the next goal at once. The search then grows the best funnel backwards
(:class:`certifier.planners.growth.GrowthPlanner`) to enlarge its set. Nothing here is a
certificate: only the verifier's three CERTIFIED verdicts are.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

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
    #: Stop after the first goal grasp that certifies (the growth then enlarges it).
    first_goal_only: bool = True
    #: After the first certified back-off of a goal, with a requested uncertainty: funnels whose
    #: fingers each start just clear of the object over the request (scaled by these factors).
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
        """Bisected back-offs per goal grasp; needs the verifier's results sent back."""
        o = self.options
        for goal in self.goals:
            if len(goal.points) > request.n_fingers:
                continue
            lo, hi = 0.0, math.inf  # largest certified, smallest not certified
            d = o.start_backoff
            for _ in range(o.max_trials):
                w = funnel_plan(shape, goal, request.n_fingers, request.finger_radius, d, o)
                if w is None:  # no collision-free start at this back-off
                    hi = d
                else:
                    contacts = goal.contacts + (None,) * (request.n_fingers - len(goal.points))
                    params = {"goal": goal.source, "backoff_mm": d * 1e3}
                    result = yield Candidate(w, self.name, params, goal_contacts=contacts)
                    if result is not None and result.is_certified:
                        if lo == 0.0 and request.uncertainty is not None:  # first certified: try the request
                            for scale in o.request_scales:
                                wr = request_funnel(shape, goal, request, d, scale, o)
                                if wr is not None:
                                    yield Candidate(
                                        wr, self.name, {**params, "request_scale": scale}, contacts
                                    )
                        lo = d
                    elif _unobservable(result):  # the final fingers, so every back-off: next goal
                        break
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
            if lo > 0.0 and o.first_goal_only:
                return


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
) -> np.ndarray | None:
    """Waypoints (3 or 2, n_fingers, 2): start, pre-contact (when ``backoff >= 2 approach``), goal.

    None when a goal finger has no collision-free back-off segment or an extra finger's ray has no
    room (see the module docstring for the geometry).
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
    start[m:] = extra_fingers(shape, pts, n_fingers, radius, options.extra_clearance + backoff)
    end[m:] = extra_fingers(shape, pts, n_fingers, radius, options.extra_clearance)
    if pre_frac <= 0.5:
        pre = end + pre_frac * (start - end)
        return np.stack([start, pre, end])
    return np.stack([start, end])


def _unobservable(result: object) -> bool:
    """Whether the verifier refuted observability (a property of the goal alone, not of the back-off)."""
    obs = getattr(result, "observability", None)
    return obs is not None and getattr(obs.verdict, "value", None) == "REFUTED"

"""Goal grasps for the planners: finger centres at the goal pose (0, 0, 0), exactly in contact.

Sources: the trajectory MIP's screened form-closure candidates (:func:`mip_goal_grasps`, the same
list the MIP chooses from) and the last waypoint of an existing plan (:func:`goal_of_plan`). Points
are snapped onto the exact disk offset of the object (clearance 0), since the MIP plans against a
polygonal dilation that may stand a fraction of a millimetre off.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import shapely
from shapely.ops import nearest_points

from certifier.errors import InfeasibleError
from certifier.geometry import Shape
from certifier.verify.exact import finger_clearances

#: Goal contacts further than this (metres) from the object are not contacts.
CONTACT_TOL = 2e-4


@dataclass(frozen=True, eq=False)
class GoalGrasp:
    """Finger centres (m, 2) at the goal pose, their facets (or None) and where they came from;
    ``backoff`` (metres) and ``max_trials`` are the funnel's first back-off and most candidates for
    this goal (None: the funnel's options)."""

    points: np.ndarray
    facets: tuple[int | None, ...]
    source: str
    backoff: float | None = None
    max_trials: int | None = None

    @property
    def contacts(self) -> tuple[Any, ...]:
        """Certificate-style goal contacts: (facet, point) per finger."""
        return tuple(
            None if f is None else (int(f), (float(p[0]), float(p[1])))
            for f, p in zip(self.facets, self.points, strict=True)
        )


def snap_to_contact(shape: Shape, point: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The disk centre at clearance 0 nearest ``point``, and the outward unit normal there."""
    poly = shape.polygon
    p = shapely.Point(float(point[0]), float(point[1]))
    b = np.array(nearest_points(poly.boundary, p)[0].coords[0])
    v = np.asarray(point, dtype=float) - b
    inside = poly.contains(p)
    norm = float(np.linalg.norm(v))
    if norm < 1e-12:  # on the boundary: the normal from a nearby outside sample
        q = b + 1e-6 * (b / max(float(np.linalg.norm(b)), 1e-12))
        return snap_to_contact(shape, q, radius)
    n = (-v if inside else v) / norm
    return b + radius * n, n


def ray_contact(shape: Shape, angle: float, radius: float, gap: float = 0.0) -> float:
    """Largest distance ρ from the body origin along ``angle`` at which a disk finger is within ``gap``
    of the object at the goal pose (outside-in scan, then bisection to 1 µm)."""
    u = np.array([math.cos(angle), math.sin(angle)])
    far = shape.circumradius + radius + gap + 1e-3

    def clear(rho: float) -> float:
        return float(finger_clearances(shape, (rho * u)[None], radius, np.zeros(3))[0, 0])

    step = 2.5e-4
    hi = far
    lo = hi - step
    while lo > 0 and clear(lo) > gap:
        hi, lo = lo, lo - step
    lo = max(lo, 0.0)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if clear(mid) <= gap else (lo, mid)
    return hi


def goal_of_plan(shape: Shape, waypoints: np.ndarray, radius: float, source: str) -> GoalGrasp:
    """The goal grasp of an existing plan: its last waypoint's fingers in contact (others dropped)."""
    last = np.asarray(waypoints, dtype=float)[-1]
    gap = finger_clearances(shape, last, radius, np.zeros(3))[0]
    pts = last[np.abs(gap) <= CONTACT_TOL]
    if len(pts) == 0:
        raise InfeasibleError(f"{source}: no finger of the last waypoint touches the object")
    return GoalGrasp(pts.copy(), _facets_of(shape, pts), source)


def mip_goal_grasps(
    shape: Shape,
    n_contacts: int,
    radius: float,
    max_count: int = 4,
    goal_pool: int | None = None,
    rhos: tuple[float, ...] | None = None,
    deadline: float | None = None,
) -> list[GoalGrasp]:
    """The trajectory MIP's observable form-closure goal grasps with ``n_contacts`` fingers, snapped.

    ``goal_pool`` and ``rhos`` override the MIP's candidate pool size and facet sampling
    (:class:`certifier.mip.grasp.GraspConfig`); ``deadline`` (``time.perf_counter()``) stops the
    observability screen. Raises :class:`InfeasibleError` with the MIP's reason (no form-closure
    grasp, none observable, or the deadline reached first) when there is none.
    """
    from certifier.geometry.transforms import dilated_shape
    from certifier.mip.grasp import GraspConfig, auto_dilation_segments, select_goal_grasps
    from certifier.mip.grasp_geometry import contact_elements

    plan_shape = dilated_shape(shape, radius, auto_dilation_segments(shape))
    elements = contact_elements(plan_shape, shape, radius)
    cfg = GraspConfig(n_fingers=n_contacts, finger_radius=radius, max_goal_candidates=max_count)
    if goal_pool is not None:
        cfg = replace(cfg, goal_pool=goal_pool)
    if rhos is not None:
        cfg = replace(cfg, goal_rhos=tuple(rhos))
    out = []
    for k, cand in enumerate(select_goal_grasps(shape, elements, cfg, deadline)):
        pts = np.array([snap_to_contact(shape, p, radius)[0] for p in np.asarray(cand.points)])
        out.append(GoalGrasp(pts, _facets_of(shape, pts), f"mip-goal-{k}"))
    return out


#: Goal-grasp search of :func:`goal_grasps`: the MIP's pool, the pool judged with extra fingers
#: (at most this many candidates), and the larger pool of other contact sets.
MIP_GOAL_POOL = 40
EXTRA_FINGER_TRIES = 12
LARGE_GOAL_POOL = 120


def goal_grasps(
    shape: Shape, n_fingers: int, radius: float, max_count: int = 1, deadline: float | None = None
) -> tuple[list[GoalGrasp], tuple[str, ...]]:
    """Up to ``max_count`` observable form-closure goal grasps for ``n_fingers`` fingers, and why
    the earlier tries failed (each screen stops at ``max_count``, so 1 is the cheapest).

    Frictionless form closure needs four contact normals (a finger in a concave corner gives two),
    so the grasps have min(N, 4) contacts first. The tries, in order, until one gives a grasp:

    1. the trajectory MIP's pool of form-closure grasps (best quality first), screened by its
       observability test (no other pose, up to symmetry, touches every contact finger);
    2. when N exceeds a grasp's contacts: the same pool judged by the verifier's observability test
       with the funnel's extra fingers in place (they end clear of the object and exclude every
       pose they would penetrate, so a grasp whose contacts alone admit another pose can pass);
    3. a larger pool (:data:`LARGE_GOAL_POOL`): other contact sets, screened as in 1;
    4. with N > 4, grasps of up to N contacts, screened as in 1.

    The notes name each failed try and the test that failed. ``deadline`` (``time.perf_counter()``,
    e.g. the end of a search's budget) stops the search: no try starts, and no grasp is screened,
    past it (the grasps found so far are returned, and a note says so).
    """
    notes: list[str] = []
    m = min(n_fingers, 4)

    def late() -> bool:
        return deadline is not None and time.perf_counter() > deadline

    def screened(contacts: int, pool: int) -> list[GoalGrasp]:
        if late():
            return []
        try:
            found = mip_goal_grasps(shape, contacts, radius, max_count, goal_pool=pool, deadline=deadline)
            if pool == MIP_GOAL_POOL and contacts <= 4:
                return found
            tag = f"mip-goal-pool{pool}" + ("" if contacts <= 4 else f"-{contacts}contacts")
            return [GoalGrasp(g.points, g.facets, g.source.replace("mip-goal", tag)) for g in found]
        except InfeasibleError as e:
            notes.append(f"goal grasps with {contacts} contacts from a pool of {pool}: {e}")
            return []

    found = screened(m, MIP_GOAL_POOL)
    if not found and not late():
        found = _observable_with_extra_fingers(shape, n_fingers, radius, max_count, notes, deadline)
    if not found:
        found = screened(m, LARGE_GOAL_POOL)
    if not found and n_fingers > 4:
        found = screened(n_fingers, MIP_GOAL_POOL)
    if not found and late():
        notes.append("no goal grasp for the funnel and the ring: the goal-grasp search reached its deadline "
                     "(the search's time budget) before the tries above found one")
    elif not found:
        notes.append("no goal grasp for the funnel and the ring: every try above failed")
    return found, tuple(notes)


class GoalSource:
    """The goal grasps of the funnel and ring planners: ``given`` ones first, then
    :func:`goal_grasps`, computed on first use, so that a search's budget covers their cost.

    The search sets :attr:`deadline` (the end of its planners' share) before asking for them; the
    search for goal grasps stops there. Iterating yields the goals: the given ones, the first found
    one (the cheapest screen, ``max_count=1``), and only when the consumer asks for more, the others
    of up to ``max_count`` (a second screen), so that a planner's first candidate does not wait for
    goals it may never use. ``given`` may be any iterable (e.g. a warm start's proposals, screened
    one by one): its goals are drawn only as far as a consumer iterates (each once, kept for later
    iterations), so a given goal that certifies spares the goal-grasp search as long as no consumer
    asks for more. :attr:`notes` says why the tries of :func:`goal_grasps` failed (empty until
    computed).
    """

    def __init__(
        self,
        shape: Shape,
        n_fingers: int,
        radius: float,
        given: Iterable[GoalGrasp] = (),
        max_count: int = 1,
    ) -> None:
        """Nothing is computed (or drawn from ``given``) here. ``max_count``: the most grasps
        :func:`goal_grasps` finds."""
        if max_count < 1:
            raise ValueError(f"GoalSource: max_count must be >= 1, got {max_count}")
        self.shape, self.n_fingers, self.radius = shape, n_fingers, radius
        self.given: list[GoalGrasp] = []  # drawn so far
        self._pending = iter(given)
        self.max_count = max_count
        self.deadline: float | None = None
        self.notes: tuple[str, ...] = ()
        self._found: dict[int, list[GoalGrasp]] = {}

    def _search(self, count: int) -> list[GoalGrasp]:
        """:func:`goal_grasps` with ``max_count=count`` (computed once per count)."""
        if count not in self._found:
            found, notes = goal_grasps(self.shape, self.n_fingers, self.radius, count, deadline=self.deadline)
            self._found[count] = found
            self.notes = tuple(dict.fromkeys(self.notes + notes))
        return self._found[count]

    def _given(self) -> Iterator[GoalGrasp]:
        """The given goals, drawn from ``given`` only as far as the consumer goes."""
        k = 0
        while True:
            if k == len(self.given):
                nxt = next(self._pending, None)
                if nxt is None:
                    return
                self.given.append(nxt)
            yield self.given[k]
            k += 1

    def goals(self) -> list[GoalGrasp]:
        """All the goal grasps: the given ones and up to ``max_count`` found ones (computed once)."""
        return list(iter(self))  # (list(self) would ask __len__, i.e. this method)

    def __iter__(self) -> Iterator[GoalGrasp]:
        yield from self._given()
        first = self._search(1)
        yield from first
        if self.max_count > 1 and first:
            for g in self._search(self.max_count):
                if not any(_same_grasp(g, f) for f in first):
                    yield g

    def __len__(self) -> int:
        return len(self.goals())


def _same_grasp(a: GoalGrasp, b: GoalGrasp) -> bool:
    """The same finger points (to 1 µm)."""
    return a.points.shape == b.points.shape and bool(np.allclose(a.points, b.points, rtol=0.0, atol=1e-6))


def goal_list(goals: Sequence[GoalGrasp] | GoalSource) -> list[GoalGrasp] | GoalSource:
    """``goals`` as a planner keeps them: a :class:`GoalSource` as it is (lazy), else a list copy."""
    return goals if isinstance(goals, GoalSource) else list(goals)


class GoalDrivenPlanner:
    """Base of the planners that work goal grasp by goal grasp (funnel, ring): keeps the goals (a
    :class:`GoalSource` as it is, computed when the first goal is needed) and passes the search's
    :attr:`deadline` on to it."""

    def __init__(self, goals: Sequence[GoalGrasp] | GoalSource) -> None:
        """Candidates are generated for each goal grasp in order."""
        self.goals = goal_list(goals)
        self._deadline: float | None = None

    @property
    def deadline(self) -> float | None:
        """The end of the search's planners' share (``time.perf_counter()``; None: none), passed on
        to a lazy goal source."""
        return self._deadline

    @deadline.setter
    def deadline(self, value: float | None) -> None:
        self._deadline = value
        if isinstance(self.goals, GoalSource):
            self.goals.deadline = value


def _observable_with_extra_fingers(
    shape: Shape,
    n_fingers: int,
    radius: float,
    max_count: int,
    notes: list[str],
    deadline: float | None = None,
) -> list[GoalGrasp]:
    """Try 2 of :func:`goal_grasps`: the MIP's unscreened pool, judged by the verifier's observability
    test with the funnel's extra fingers at their final positions."""
    from certifier.planners.funnel import FunnelOptions, extra_fingers
    from certifier.verify.observe import consistent_pose_search
    from certifier.verify.types import Verdict, VerifierConfig

    try:
        pool = _unscreened(shape, min(n_fingers, 4), radius, EXTRA_FINGER_TRIES)
    except InfeasibleError as e:
        notes.append(f"goal grasps judged with extra fingers: {e}")
        return []
    pool = [g for g in pool if len(g.points) < n_fingers]
    if not pool:
        notes.append(
            f"goal grasps judged with extra fingers: every grasp has {min(n_fingers, 4)} contacts, "
            "no finger is left"
        )
        return []
    out, config, gap = [], VerifierConfig(), FunnelOptions().extra_clearance
    last = ""
    for k, g in enumerate(pool):
        if deadline is not None and time.perf_counter() > deadline:
            last = f"stopped at the deadline after {k} of them"
            break
        final = np.concatenate([g.points, extra_fingers(shape, g.points, n_fingers, radius, gap)])
        res = consistent_pose_search(shape, final, radius, np.zeros(3), config)
        if res.verdict is Verdict.CERTIFIED:
            out.append(GoalGrasp(g.points, g.facets, g.source.replace("mip-goal", "mip-goal-extra")))
            if len(out) >= max_count:
                break
        else:
            last = res.reason
    if not out:
        notes.append(
            f"goal grasps judged with extra fingers: none of the {len(pool)} best grasps with fewer "
            f"than {n_fingers} contacts is observable with the extra fingers in place (last: {last[:160]})"
        )
    return out


def _unscreened(shape: Shape, n_contacts: int, radius: float, count: int) -> list[GoalGrasp]:
    """The best ``count`` form-closure grasps of the MIP's pool, without the observability screen."""
    from certifier.geometry.transforms import dilated_shape
    from certifier.mip.grasp import GraspConfig, auto_dilation_segments, select_goal_grasps
    from certifier.mip.grasp_geometry import contact_elements

    plan_shape = dilated_shape(shape, radius, auto_dilation_segments(shape))
    elements = contact_elements(plan_shape, shape, radius)
    cfg = GraspConfig(
        n_fingers=n_contacts,
        finger_radius=radius,
        max_goal_candidates=count,
        goal_pool=MIP_GOAL_POOL,
        screen_observability=False,
    )
    out = []
    for k, cand in enumerate(select_goal_grasps(shape, elements, cfg)):
        pts = np.array([snap_to_contact(shape, p, radius)[0] for p in np.asarray(cand.points)])
        out.append(GoalGrasp(pts, _facets_of(shape, pts), f"mip-goal-{k}"))
    return out


def _facets_of(shape: Shape, points: np.ndarray) -> tuple[int | None, ...]:
    """Index of the facet nearest each goal point (body frame = world frame at the goal)."""
    from certifier.geometry import facets

    fs = [f for f in facets(shape) if not f.is_vertex_point]
    out: list[int | None] = []
    for p in points:
        d = [shapely.LineString([f.start, f.end]).distance(shapely.Point(p)) for f in fs]
        out.append(fs[int(np.argmin(d))].index if d else None)
    return tuple(out)

"""Ring cages closing onto a goal grasp.

N fingers start on a circle of radius ``circumradius + r + ring_clearance`` around the nominal
pose (collision-free for every orientation), close in ``stages`` equal radial steps to a squeeze
radius just outside the goal grasp, and then move in two straight steps onto the goal: a
pre-contact point, then the contact. The goal fingers' ring angles are either the outward normals
of their goal contacts (each finger closes straight onto its facet, as a jaw would) or the
directions of the goal points themselves (``radial``), optionally turned by a pinwheel offset;
fingers beyond the goal's contacts sit in the widest angular gaps, close with the ring and stop
``extra_clearance`` clear of the object at the goal. The pre-contact point is the goal point backed
off along its normal by ``approach`` or, for ``slide``, the squeeze point projected onto the line
of the contact's facet offset (the finger then slides along the facet onto the goal).

**Ray rings** (every orientation with N fingers, issue #13): N evenly spaced fingers at a given phase
start ``ray_start_clearance`` beyond the circumradius (so every orientation with a translation box
of ±5 mm clears them) and each closes along its own ray onto the object at the nominal pose: its
goal is the ray's own contact point (a finger whose ray meets a convex vertex, or that is not a
contact finger by ``ray_contact_every``, ends ``extra_clearance`` clear). With N a multiple of the
shape's symmetry order and a phase on the shape's features, the closing formation keeps the shape's
rotational symmetry, so the squeeze's pieces of the free space are not forced into several
orientations that are not symmetric copies of each other (an evenly spaced ring of N fingers alone
is symmetric under turns of 2π/N: the orientations θ and θ + 2π/N then close alike, and only one
of them can end on the goal).

Every candidate is judged by the verifier; the ring gives a cage of every orientation only when
the gaps between neighbouring fingers are narrower than the object: :func:`ring_fingers_needed`
is the smallest N whose evenly spaced ring on the clearing circle leaves gaps narrower than the
object's minimum width (a necessary condition for a convex object, a heuristic for a concave one;
the verifier decides).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.ops import nearest_points

from certifier.geometry import Shape
from certifier.geometry.primitives import angle_distance, edge_vectors, unit_normals, wrap_angle
from certifier.planners.base import Candidate, PlanRequest, Proposals
from certifier.planners.goals import (
    GoalDrivenPlanner,
    GoalGrasp,
    GoalSource,
    _facets_of,
    ray_contact,
    snap_to_contact,
)


@dataclass(frozen=True)
class RingOptions:
    """The candidate grid of :class:`RingPlanner` (metres, radians)."""

    ring_clearance: float = 1e-3
    #: Start of the closing: None = the circle clearing every orientation; a gap g = each finger g
    #: clear of the object at the nominal pose along its ray (a cage of fewer orientations).
    start_gaps: tuple[float | None, ...] = (None, 6e-3)
    #: Radial closing steps of the ring (before the two approach steps).
    stages: tuple[int, ...] = (3,)
    #: Squeeze radius: this far outside each goal finger's contact distance along its ray.
    squeeze_gaps: tuple[float, ...] = (4e-3,)
    #: Ring angle rule (:func:`ring_angles`): 'normal', 'radial' or 'uniform'.
    angle_rules: tuple[str, ...] = ("normal", "radial", "uniform")
    #: Pinwheel offsets (radians) added to every ring angle.
    pinwheel: tuple[float, ...] = (0.0,)
    #: Pre-contact rule: 'slide' along the facet, or a normal back-off by ``approach``.
    approaches: tuple[str, ...] = ("slide", "normal")
    approach: float = 2e-3
    #: Final clearance of the fingers beyond the goal's contacts.
    extra_clearance: float = 2e-3
    #: Ray rings (:func:`ray_ring_plan`): the phases (radians, the first finger's ring angle) to
    #: try, or "auto" (:func:`auto_phases`: the shape's facet normals and concave-corner
    #: bisectors modulo the ring spacing); empty: no ray rings.
    ray_phases: tuple[float | str, ...] = ()
    #: Starts of a ray ring: this far beyond the circumradius plus the finger radius (7.5 mm: clear
    #: of every orientation translated by up to ±5 mm in x and y; 1 mm: a tighter cage).
    ray_start_clearances: tuple[float, ...] = (7.5e-3, 1e-3)
    #: Ray rings: every m-th finger (from finger 0) is a contact finger; the others end clear
    #: (tried in this order: half the fingers on contacts certified the square with 8 fingers).
    ray_contact_every: tuple[int, ...] = (2, 1)
    #: Ray rings: the contact fingers' goal points move this far along their facets, alternately
    #: counter-clockwise and clockwise (contacts on the rays alone, e.g. on a square's face centres,
    #: let the object turn a few degrees at the goal: no form closure); only the approach moves.
    ray_contact_shift: float = 5e-3
    #: Ray rings: how the fingers close, each a candidate: False = equal radial steps from the
    #: start circle, True = an offset closing (:func:`offset_radii`: the formation follows the
    #: object's offset contour, breaking the ring's N-fold symmetry; tried on the T, L and U, none
    #: certified: docs/bench_orient_TLU.md).
    ray_offset: tuple[bool, ...] = (False,)
    #: Staged ray rings with holders (:func:`held_ray_plan`): the fingers that are not contact
    #: fingers start this far beyond the start circle and hold the cage there while the contact
    #: fingers close; each value is a candidate (empty: none). Not in the search by default: no
    #: library shape certified with them (docs/sets.md, every orientation).
    ray_hold_clearances: tuple[float, ...] = ()
    #: Held ray rings: the contact fingers close to this clearance before their goal step.
    ray_hold_squeeze_gap: float = 3e-4
    #: Held ray rings: a holder whose ray meets a convex vertex ends on the edge before it (toward
    #: the previous finger), this far from the vertex (so that the goal holds against turning).
    ray_hold_vertex_offset: float = 10e-3


class RingPlanner(GoalDrivenPlanner):
    """Ring cages closing by radial squeezes onto each of the given goal grasps (module docstring)."""

    name = "ring"

    def __init__(self, goals: Sequence[GoalGrasp] | GoalSource, options: RingOptions = RingOptions()) -> None:
        """Candidates are generated for each goal grasp in order (a :class:`GoalSource` is computed
        when the first goal is needed)."""
        super().__init__(goals)
        self.options = options

    def propose(self, shape: Shape, request: PlanRequest) -> Proposals:
        """Candidates over the option grid, goal by goal; the verifier's results are not needed."""
        o = self.options
        phases: list[float] = []
        for ph in o.ray_phases:
            phases += auto_phases(shape, request.n_fingers) if ph == "auto" else [float(ph)]
        rays = itertools.product(phases, o.ray_contact_every, o.ray_start_clearances, o.stages, o.ray_offset)
        for phase, every, clear, stages, offset in rays:
            w, contacts = ray_ring_plan(
                shape, request.n_fingers, request.finger_radius, phase, stages, every, o, clear, offset=offset
            )
            params = {
                "goal": "rays",
                "phase_deg": math.degrees(phase),
                "contact_every": every,
                "start_clear_mm": clear * 1e3,
                "stages": stages,
                "squeeze_gap_mm": o.squeeze_gaps[0] * 1e3,
                **({"closing": "offset"} if offset else {}),
            }
            yield Candidate(w, self.name, params, goal_contacts=contacts)
            if every < 2 or offset:
                continue
            for hold in o.ray_hold_clearances:
                try:
                    w, contacts = held_ray_plan(shape, request.n_fingers, request.finger_radius, phase,
                                                stages, every, o, clear, hold)
                except ValueError:
                    continue
                yield Candidate(w, self.name, {**params, "hold_clear_mm": hold * 1e3}, goal_contacts=contacts)
        for goal in self.goals:
            if len(goal.points) > request.n_fingers:
                continue
            grid = itertools.product(
                o.start_gaps, o.angle_rules, o.pinwheel, o.stages, o.squeeze_gaps, o.approaches
            )
            for start, rule, twist, stages, gap, approach in grid:
                if start is not None and start <= gap:
                    continue
                w = ring_plan(
                    shape,
                    goal,
                    request.n_fingers,
                    request.finger_radius,
                    rule,
                    twist,
                    stages,
                    gap,
                    approach,
                    o,
                    start,
                )
                contacts = goal.contacts + (None,) * (request.n_fingers - len(goal.points))
                params = {
                    "goal": goal.source,
                    "start_gap_mm": "circle" if start is None else start * 1e3,
                    "angles": rule,
                    "pinwheel_deg": math.degrees(twist),
                    "stages": stages,
                    "squeeze_gap_mm": gap * 1e3,
                    "approach": approach,
                }
                yield Candidate(w, self.name, params, goal_contacts=contacts)


def ring_plan(
    shape: Shape,
    goal: GoalGrasp,
    n_fingers: int,
    radius: float,
    rule: str,
    twist: float,
    stages: int,
    gap: float,
    approach: str,
    options: RingOptions = RingOptions(),
    start_gap: float | None = None,
) -> np.ndarray:
    """Waypoints (stages + 3, n_fingers, 2): the ring, its squeezes, the pre-contact and the goal.

    ``start_gap`` None starts on the circle clearing every orientation, else each finger that far
    clear of the object at the nominal pose along its ray.
    """
    pts = np.asarray(goal.points, dtype=float)
    normals = np.array([snap_to_contact(shape, p, radius)[1] for p in pts])
    angles = ring_angles(rule, pts, normals, n_fingers, twist)
    circle = shape.circumradius + radius + options.ring_clearance
    starts = [
        circle if start_gap is None else min(circle, ray_contact(shape, a, radius, start_gap)) for a in angles
    ]
    ends = [ray_contact(shape, a, radius, gap) for a in angles]
    for k in range(len(pts), n_fingers):
        ends[k] = ray_contact(shape, angles[k], radius, options.extra_clearance)
    ends = [min(e, r0) for e, r0 in zip(ends, starts, strict=True)]
    dirs = np.array([[math.cos(a), math.sin(a)] for a in angles])
    extra = slice(len(pts), n_fingers)
    rows = []
    for i in range(stages + 1):
        s = i / stages
        rows.append(np.array([(r0 + s * (e - r0)) * d for r0, e, d in zip(starts, ends, dirs, strict=True)]))
    squeeze = rows[-1]
    pre = squeeze.copy()
    for k, (p, n) in enumerate(zip(pts, normals, strict=True)):
        if approach == "slide":
            t = np.array([-n[1], n[0]])
            pre[k] = p + float(np.dot(squeeze[k] - p, t)) * t
        else:
            pre[k] = p + options.approach * n
    final = squeeze.copy()
    final[: len(pts)] = pts
    final[extra] = squeeze[extra]
    rows += [pre, final]
    return np.stack(rows)


def ray_ring_plan(
    shape: Shape,
    n_fingers: int,
    radius: float,
    phase: float,
    stages: int,
    contact_every: int = 1,
    options: RingOptions = RingOptions(),
    start_clearance: float | None = None,
    angles: Sequence[float] | None = None,
    offset: bool = False,
) -> tuple[np.ndarray, tuple[Any, ...]]:
    """A ray ring (module docstring): waypoints (stages + 3, N, 2) and the goal contacts per finger.

    Finger i sits at ring angle ``phase + 2πi/N`` (or ``angles[i]`` when given: N = len(angles),
    e.g. :func:`grouped_angles`), starts ``start_clearance`` (None: the first of
    ``options.ray_start_clearances``) beyond the circumradius plus ``radius``, closes in ``stages``
    equal radial steps to ``options.squeeze_gaps[0]`` (contact fingers) or
    ``options.extra_clearance`` (the others) off the object along its ray, then a contact finger
    backs off ``options.approach`` along its contact normal (the pre-contact row) and touches. A
    contact finger is one whose index is a multiple of ``contact_every`` and whose ray meets an
    edge or a concave corner (not a convex vertex); on an edge its goal point moves
    ``options.ray_contact_shift`` along the edge, alternately counter-clockwise and clockwise (so
    that the goal contacts can hold the object against turning). Goal contacts: (facet index,
    point) per contact finger, None for the others.

    ``offset`` (an offset closing, :func:`offset_radii`): instead of equal radial steps, stage k puts
    every finger on its ray where it is g_k clear of the object at the nominal pose, for ``stages``
    clearances g_k falling evenly from the largest start clearance to the squeeze gap, a finger
    waiting on the start circle until that contour reaches it (the formation then has the object's
    shape, not the ring's N-fold symmetry, from the first step).
    """
    if n_fingers < 2 or stages < 1 or contact_every < 1:
        raise ValueError(
            f"ray ring needs n_fingers >= 2, stages >= 1, contact_every >= 1; got {n_fingers}, {stages}, "
            f"{contact_every}"
        )
    if angles is None:
        angles = [phase + 2.0 * math.pi * i / n_fingers for i in range(n_fingers)]
    elif len(angles) != n_fingers:
        raise ValueError(f"ray ring: {len(angles)} angles for {n_fingers} fingers")
    dirs = np.array([[math.cos(a), math.sin(a)] for a in angles])
    clear = options.ray_start_clearances[0] if start_clearance is None else start_clearance
    start = shape.circumradius + radius + clear
    squeeze_gap = options.squeeze_gaps[0]
    ends, final, normals, is_contact = [], [], [], []
    for i, (a, d) in enumerate(zip(angles, dirs, strict=True)):
        touch = ray_contact(shape, a, radius, 0.0)
        point, normal = snap_to_contact(shape, touch * d, radius)
        contact = i % contact_every == 0 and not _at_convex_vertex(shape, point, radius)
        if contact and options.ray_contact_shift and not _at_corner(shape, point, radius):
            sign = 1.0 if sum(is_contact) % 2 == 0 else -1.0
            tangent = np.array([-normal[1], normal[0]])
            point, normal = snap_to_contact(shape, point + sign * options.ray_contact_shift * tangent, radius)
        is_contact.append(contact)
        normals.append(normal)
        if contact:
            final.append(point)
            ends.append(ray_contact(shape, a, radius, squeeze_gap))
        else:
            ends.append(ray_contact(shape, a, radius, options.extra_clearance))
            final.append(ends[-1] * d)
    if not any(is_contact):
        raise ValueError("ray ring: no finger's ray meets an edge or a concave corner")
    ends = [min(e, start) for e in ends]
    if offset:
        gaps = [squeeze_gap if c else options.extra_clearance for c in is_contact]
        radii = offset_radii(shape, list(angles), radius, start, gaps, stages)
        rows = [r[:, None] * dirs for r in radii]
    else:
        rows = [np.array([(start + (i / stages) * (e - start)) * d for e, d in zip(ends, dirs, strict=True)])
                for i in range(stages + 1)]
    pre = rows[-1].copy()
    for k in range(n_fingers):
        if is_contact[k]:
            pre[k] = final[k] + options.approach * normals[k]
    rows += [pre, np.array(final)]
    pts = np.array([f for f, c in zip(final, is_contact, strict=True) if c])
    facets = iter(_facets_of(shape, pts))
    contacts = tuple(
        (int(next(facets)), (float(f[0]), float(f[1]))) if c else None
        for f, c in zip(final, is_contact, strict=True)
    )
    return np.stack(rows), contacts


def offset_radii(shape: Shape, angles: Sequence[float], radius: float, start: float,
                 end_gaps: Sequence[float], stages: int) -> list[np.ndarray]:
    """The finger radii (stages + 1 rows of N) of an offset closing (:func:`ray_ring_plan`): row k
    puts finger i on its ray ``max(g_k, end_gaps[i])`` clear of the object at the nominal pose, at
    most at ``start``, for clearances g_k falling evenly from the largest clearance of the start
    circle (row 0: every finger on the circle) to 0 (the last row: every finger at its end gap)."""
    from certifier.verify.exact import finger_clearances

    a = np.asarray(angles, dtype=float)
    ring = start * np.column_stack([np.cos(a), np.sin(a)])
    g0 = float(finger_clearances(shape, ring, radius, np.zeros(3))[0].max())
    rows = []
    for k in range(stages + 1):
        g = g0 * (1.0 - k / stages)
        rows.append(np.array([min(start, ray_contact(shape, float(ai), radius, max(g, e)))
                              for ai, e in zip(a, end_gaps, strict=True)]))
    return rows


def auto_phases(shape: Shape, n_fingers: int, tol: float = math.radians(0.5)) -> list[float]:
    """Ray-ring phases on the shape's features: the outward normals of its facets and the bisectors
    of its concave corners, each modulo the ring spacing 2π/N, distinct to ``tol``, ascending."""
    from certifier.geometry import facets

    period = 2.0 * math.pi / n_fingers
    out: list[float] = []
    for f in facets(shape):
        n = np.sum(f.normals, axis=0) if f.is_vertex_point else f.normal
        a = math.atan2(float(n[1]), float(n[0])) % period
        if all(min(abs(a - b), period - abs(a - b)) > tol for b in out):
            out.append(a)
    return sorted(out)


def _at_convex_vertex(shape: Shape, point: np.ndarray, radius: float, tol: float = 1e-6) -> bool:
    """Whether the object's boundary point nearest the disk centre ``point`` is a convex vertex."""
    return _vertex_kind(shape, point, tol) == "convex"


def _at_corner(shape: Shape, point: np.ndarray, radius: float, tol: float = 1e-6) -> bool:
    """Whether the object's boundary point nearest the disk centre ``point`` is any vertex."""
    return _vertex_kind(shape, point, tol) is not None


def _vertex_kind(shape: Shape, point: np.ndarray, tol: float) -> str | None:
    """'convex' or 'concave' when the boundary point nearest ``point`` is a vertex, else None."""
    poly = shape.polygon
    b = np.array(nearest_points(poly.boundary, shapely.Point(float(point[0]), float(point[1])))[0].coords[0])
    ring = np.asarray(poly.exterior.coords)[:-1]
    ccw = poly.exterior.is_ccw
    for i, v in enumerate(ring):
        if np.linalg.norm(b - v) < tol:
            a, c = ring[i - 1], ring[(i + 1) % len(ring)]
            cross = (v[0] - a[0]) * (c[1] - v[1]) - (v[1] - a[1]) * (c[0] - v[0])
            return "convex" if (cross > 0) == ccw else "concave"
    return None


def ring_angles(rule: str, pts: np.ndarray, normals: np.ndarray, n_fingers: int, twist: float) -> list[float]:
    """Ring angles: the goal fingers' first (in goal order), then the extra fingers'.

    'normal': each goal finger on its contact's outward normal (a finger whose normal direction is
    within half an even spacing of an earlier one takes its goal point's direction instead);
    'radial': on the goal point's direction; extra fingers fill the widest gaps. 'uniform': N evenly
    spaced angles, the goal fingers assigned to the nearest slots (least total angular mismatch over
    12 rotations of the slots), the extra fingers on the remaining slots.
    """
    radial = [math.atan2(p[1], p[0]) for p in pts]
    m = len(pts)
    if rule == "uniform":
        from scipy.optimize import linear_sum_assignment

        best = None
        for phi0 in np.linspace(0.0, 2 * math.pi / n_fingers, 12, endpoint=False):
            slots = phi0 + twist + 2 * math.pi * np.arange(n_fingers) / n_fingers
            cost = np.abs(wrap_angle(np.array(radial)[:, None] - slots[None]))
            rows, cols = linear_sum_assignment(cost)
            total = float(cost[rows, cols].sum())
            if best is None or total < best[0]:
                best = (total, slots, cols)
        _, slots, cols = best
        rest = [k for k in range(n_fingers) if k not in set(cols.tolist())]
        return [float(slots[c]) for c in cols] + [float(slots[k]) for k in rest]
    if rule == "normal":
        angles: list[float] = []
        for k, n in enumerate(normals):
            a = math.atan2(n[1], n[0])
            if any(angle_distance(a, b) < math.pi / n_fingers for b in angles):
                a = radial[k]
            angles.append(a)
    elif rule == "radial":
        angles = list(radial)
    else:
        raise ValueError(f"ring angle rule must be 'normal', 'radial' or 'uniform', got {rule!r}")
    angles = [a + twist for a in angles]
    return angles + extra_angles(angles, n_fingers - m)


def extra_angles(angles: list[float], count: int) -> list[float]:
    """``count`` further angles, each in the middle of the widest gap between the angles so far."""
    out: list[float] = []
    current = [a % (2 * math.pi) for a in angles]
    for _ in range(count):
        srt = sorted(current)
        gaps = [(srt[(i + 1) % len(srt)] - srt[i]) % (2 * math.pi) or 2 * math.pi for i in range(len(srt))]
        i = int(np.argmax(gaps))
        a = (srt[i] + gaps[i] / 2) % (2 * math.pi)
        out.append(a)
        current.append(a)
    return out


def min_width(shape: Shape) -> float:
    """The object's minimum width: the narrowest strip holding its convex hull (exact, over hull edges)."""
    hull = np.asarray(shape.polygon.convex_hull.exterior.coords)[:-1]
    normals = unit_normals(edge_vectors(hull))  # hull edges have positive length
    return min(float(np.max(np.abs((hull - a) @ n))) for a, n in zip(hull, normals, strict=True))


def ring_gap(
    shape: Shape,
    n_fingers: int,
    radius: float,
    options: RingOptions = RingOptions(),
    clearance: float | None = None,
) -> float:
    """Free gap between neighbouring disk fingers evenly spaced on the circle clearing every
    orientation by ``clearance`` (None: ``options.ring_clearance``; 7.5 mm also clears every
    orientation translated by ±5 mm)."""
    clear = options.ring_clearance if clearance is None else clearance
    circle = shape.circumradius + radius + clear
    return 2.0 * circle * math.sin(math.pi / n_fingers) - 2.0 * radius


def ring_fingers_needed(
    shape: Shape,
    radius: float,
    max_fingers: int = 8,
    options: RingOptions = RingOptions(),
    clearance: float | None = None,
) -> int | None:
    """Smallest N (3 … ``max_fingers``) whose evenly spaced ring clearing every orientation by
    ``clearance`` (:func:`ring_gap`) has gaps narrower than :func:`min_width`, else None."""
    w = min_width(shape)
    for n in range(3, max_fingers + 1):
        if ring_gap(shape, n, radius, options, clearance) < w:
            return n
    return None


def grouped_angles(phase: float, order: int, offsets: Sequence[float]) -> list[float]:
    """Ring angles of ``order`` identical groups, one per turn of 2π/``order`` (the shape's rotational
    symmetry), each with its fingers at ``phase + offset`` (radians) for the ``offsets`` in order:
    finger ``g·len(offsets) + j`` at ``phase + 2πg/order + offsets[j]``.

    Unlike an evenly spaced ring of N = order·len(offsets) fingers (symmetric under turns of 2π/N),
    the formation is symmetric under turns of 2π/order only (for offsets that are not themselves
    evenly spaced), so orientations that are not symmetric copies of each other do not close alike.
    """
    if order < 1 or not offsets:
        raise ValueError(f"grouped ring needs order >= 1 and at least one offset, got {order}, {offsets}")
    return [phase + 2.0 * math.pi * g / order + float(d) for g in range(order) for d in offsets]


def held_ray_plan(
    shape: Shape,
    n_fingers: int,
    radius: float,
    phase: float,
    stages: int,
    contact_every: int,
    options: RingOptions = RingOptions(),
    start_clearance: float | None = None,
    hold_clearance: float = 0.0,
    angles: Sequence[float] | None = None,
) -> tuple[np.ndarray, tuple[Any, ...]]:
    """A staged ray ring: waypoints (stages + 4, N, 2) and the goal contacts per finger.

    The contact fingers of :func:`ray_ring_plan` (every ``contact_every``-th, on an edge or a
    concave corner) start on the circle ``start_clearance`` beyond the circumradius plus ``radius``
    and close alone, in ``stages`` equal radial steps, to ``options.ray_hold_squeeze_gap`` off the
    object along their rays (a first squeeze that orients: with the contact fingers on the shape's
    features, the squeeze's stable poses are the goal's); the other fingers (holders) start
    ``hold_clearance`` farther out and hold the cage there. Then each holder whose ray meets a
    convex vertex moves past the vertex onto the edge before it (toward the previous finger),
    ``options.ray_hold_vertex_offset`` from the vertex (a waypoint clear of the vertex, then
    ``options.approach`` off the edge, then the contact), while the contact fingers move
    ``options.ray_contact_shift`` clockwise along their facets onto their goal points, all in the
    same sense (so that with the holders' contacts the goal holds the object against turning both
    ways). Holders whose rays meet no convex vertex stay where they hold.
    """
    if contact_every < 2:
        raise ValueError(f"a held ray ring needs contact_every >= 2 (holders), got {contact_every}")
    if hold_clearance < 0:
        raise ValueError(f"hold_clearance must be >= 0, got {hold_clearance}")
    base, contacts = ray_ring_plan(shape, n_fingers, radius, phase, stages, contact_every, options,
                                   start_clearance, angles)
    n = base.shape[1]
    ring = float(np.linalg.norm(base[0, 0]))
    dirs = base[0] / np.linalg.norm(base[0], axis=1, keepdims=True)
    is_contact = [c is not None for c in contacts]
    rows = [base[0].copy()]
    squeeze = base[0].copy()
    for k in range(n):
        if is_contact[k]:
            a = math.atan2(float(dirs[k, 1]), float(dirs[k, 0]))
            squeeze[k] = min(ring, ray_contact(shape, a, radius, options.ray_hold_squeeze_gap)) * dirs[k]
        else:
            rows[0][k] = (ring + hold_clearance) * dirs[k]
    for i in range(1, stages + 1):
        row = rows[0].copy()
        row[is_contact] = base[0][is_contact] + (i / stages) * (squeeze[is_contact] - base[0][is_contact])
        rows.append(row)
    final = rows[-1].copy()
    clear_row, pre_row = rows[-1].copy(), rows[-1].copy()
    out_contacts: list[Any] = list(contacts)
    for k in range(n):
        if is_contact[k]:
            point = squeeze[k]
            p, normal = snap_to_contact(shape, point, radius)
            tangent = np.array([-normal[1], normal[0]])
            if options.ray_contact_shift and not _at_corner(shape, p, radius):
                p, normal = snap_to_contact(shape, p - options.ray_contact_shift * tangent, radius)
            final[k] = p
            continue
        held = _vertex_contact(shape, radius, dirs[k], dirs[(k - 1) % n], options)
        if held is None:
            continue
        clear_row[k], pre_row[k], final[k] = held
    pts = np.array([final[k] for k in range(n) if is_contact[k] or not np.allclose(final[k], rows[-1][k])])
    facets = iter(_facets_of(shape, pts))
    for k in range(n):
        touching = is_contact[k] or not np.allclose(final[k], rows[-1][k])
        out_contacts[k] = (int(next(facets)), (float(final[k][0]), float(final[k][1]))) if touching else None
    rows += [clear_row, pre_row, final]
    return np.stack(rows), tuple(out_contacts)


def _vertex_contact(shape: Shape, radius: float, direction: np.ndarray, previous: np.ndarray,
                    options: RingOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """For a holder on the ray ``direction``: (a point clear of the vertex its ray meets, the
    pre-contact point, the contact point) on the edge before the vertex toward the finger on the
    ray ``previous``, or None when the ray meets no convex vertex."""
    a = math.atan2(float(direction[1]), float(direction[0]))
    touch = ray_contact(shape, a, radius, 0.0) * direction
    if not _at_convex_vertex(shape, touch, radius):
        return None
    poly = shape.polygon
    b = np.array(nearest_points(poly.boundary, shapely.Point(float(touch[0]), float(touch[1])))[0].coords[0])
    ring = np.asarray(poly.exterior.coords)[:-1]
    i = int(np.argmin(np.linalg.norm(ring - b, axis=1)))
    neighbours = [ring[i - 1], ring[(i + 1) % len(ring)]]
    # the neighbouring vertex on the side of the previous finger's ray
    side = max(neighbours, key=lambda v: float(np.dot((v - b) / np.linalg.norm(v - b), previous)))
    along = (side - b) / np.linalg.norm(side - b)
    near = b + options.ray_hold_vertex_offset * along + 1e-4 * direction
    point, normal = snap_to_contact(shape, near, radius)
    bisector = direction / np.linalg.norm(direction)
    out = normal + bisector
    clear = b + (radius + options.approach + 5e-3) * out / np.linalg.norm(out)
    return clear, point + options.approach * normal, point

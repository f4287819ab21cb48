"""The trajectory MIP of certified sensorless grasping (Pyomo + HiGHS).

Unknowns: waypoints ``p[n, t]`` (world frame, object nominally at (0, 0, 0)) for fingers
``n = 0..N-1`` and waypoints ``t = 0..T``; between waypoints all fingers move along straight segments.
Step ``t < T`` carries the orientation interval ``[-th_t, th_t]``; the goal waypoint ``T`` is at θ = 0
(``th_T := 0``). Fingers are planned as points against the dilated object (disk fingers stay out of the
real object); loops and enclosure use an *inner* polygonal dilation (so an intersection found by the
model is an intersection of the real disk C-obstacles).

Constraint groups (all rows exact over orientation intervals through :func:`rows.arc_rows`):

1. **Non-penetration.** One free-space region per finger per step; ``p[n, t]`` lies in it for every
   θ in ``[-th_t, th_t]`` and ``p[n, t+1]`` for every θ in ``[-th_{t+1}, th_{t+1}]``: the region is convex
   in the body frame, so the whole segment is collision-free for ``|θ| <= th_{t+1}``.
2. **Loop.** For each consecutive finger pair and step one part pair ``(i, j)`` whose C-obstacles meet
   for every θ in ``[-th_t, th_t]``, at both ends of the motion (by convexity in the difference vector
   the intersection persists along the straight motion): ``R(θ)ᵀ(p[n+1] - p[n]) ∈ P_j ⊕ (−P_i)``, shrunk
   by ``loop_margin``.
3. **Enclosure** at every step at θ = 0: a closed polyline ``x_{n-1} → c_n → x_n`` inside the C-obstacles
   (``x_n`` the intersection witness of fingers n and n+1, ``c_n = p_n − k`` with ``k`` a point common to
   the two parts used by finger n) winds once around the nominal configuration (signed crossings of a
   ray at a generic angle).
4. **Limit orientations** at (x, y, ±th_t) (translation within ±``pinch_translation``, default 0 as in the
   thesis): fingers touch contact elements (major facets, concave
   corners); the touched normal directions must satisfy the limit rule — ``"isolating"``: positively
   span the plane (every covered direction has a covered successor less than π counter-clockwise);
   ``"antipodal"``: isolating *or* containing an antipodal pair (the thesis' weaker rule).
5. **Goal grasp** at waypoint T: one of the precomputed form-closure, observable grasps
   (:func:`grasp_geometry.goal_candidates`), fingers assigned to its contacts.
6. **Gripper options**: parallel-jaw pairs with bounded opening, fixed (wall) fingers, a per-step
   finger displacement limit. **Objective**: none (feasibility) or the L1 finger path length.

All continuous variables have finite bounds; every big-M is computed from them (:func:`rows.big_m`).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pyomo.environ as pyo
from shapely.geometry import Polygon

from certifier.constants import DEFAULTS
from certifier.errors import InfeasibleError
from certifier.geometry import Shape
from certifier.geometry.primitives import edge_vectors, rotation
from certifier.geometry.transforms import dilated_shape
from certifier.mip import rows
from certifier.mip.grasp_geometry import (
    ContactElement,
    DirectionStructure,
    GoalCandidate,
    contact_elements,
    direction_structure,
    goal_candidates,
    other_consistent_pose,
)
from certifier.mip.solve import SolveResult, SolverOptions, solve

LIMIT_RULES = ("isolating", "antipodal")
OBJECTIVES = ("none", "l1")
#: Orientation ratios th_t / th_0 of the reference schedule (π/8, π/12, π/24, π/48), continued by halving.
REFERENCE_RATIOS = (1.0, 2.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


def theta_schedule(theta0: float, n_steps: int) -> tuple[float, ...]:
    """Decreasing orientation half-widths ``th_0 = theta0 > ... > th_{T-1} = 0`` (reference ratios)."""
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    if not (0 <= theta0 < math.pi / 2):
        raise ValueError(f"theta0 must be in [0, pi/2) radians, got {theta0}")
    ratios = list(REFERENCE_RATIOS)
    while len(ratios) < n_steps - 1:
        ratios.append(ratios[-1] / 2)
    return tuple(theta0 * r for r in ratios[: n_steps - 1]) + (0.0,)


@dataclass(frozen=True)
class GripperLimits:
    """Optional hardware constraints (metres)."""

    #: Finger pairs (a, b) forming parallel jaws: p_b - p_a is parallel to ``jaw_direction``.
    parallel_pairs: tuple[tuple[int, int], ...] = ()
    jaw_direction: float = 0.0
    min_opening: float = 0.0
    max_opening: float = math.inf
    #: Fixed fingers (a wall or a post): (finger, x, y), the same at every waypoint.
    fixed_fingers: tuple[tuple[int, float, float], ...] = ()
    #: Largest displacement of a finger coordinate between consecutive waypoints (None: unlimited).
    max_step: float | None = None


@dataclass(frozen=True)
class GraspConfig:
    """Everything that defines one trajectory MIP besides the shape."""

    n_fingers: int = DEFAULTS.n_fingers
    n_steps: int = 5
    theta0: float = math.pi / 8
    #: Explicit schedule th_0..th_{T-1} (radians, non-increasing); overrides ``theta0``.
    schedule: tuple[float, ...] | None = None
    finger_radius: float = DEFAULTS.finger_radius
    workspace: float = DEFAULTS.workspace_half_width
    limit_rule: str = "isolating"
    objective: str = "none"
    #: Depth (metres) by which loop intersections must overlap (robustness against degeneracy).
    loop_margin: float = 3e-4
    #: Minimum distance (metres) of enclosure polyline points strictly left of the ray line.
    ray_margin: float = 1e-4
    ray_angle: float = 0.37
    #: Largest translation (metres, per axis) of the pinched poses (x, y, ±th_t); 0 pins them to (0, 0).
    pinch_translation: float = 0.0
    #: Contacts at limit orientations stay this fraction of a facet's length away from its ends.
    contact_rho_margin: float = 0.05
    #: Angular tolerance (radians) of "strictly less than π" in the positive-span rule.
    span_tol: float = 1e-3
    #: Segments per quarter circle of the outer (planning) and inner (loop) disk dilations; None: 2 when
    #: every edge normal is a multiple of 45° (then the polygonal dilation is exact along the edges), else 4.
    dilation_segments: int | None = None
    #: Form-closure goal grasps generated (best quality first) and how many observable ones the MIP gets.
    goal_pool: int = 40
    #: Facet parameters at which goal contacts are sampled.
    goal_rhos: tuple[float, ...] = (0.2, 0.35, 0.5, 0.65, 0.8)
    max_goal_candidates: int = 4
    #: Drop goal grasps at which another (non-symmetric) pose touches every finger (global observability).
    screen_observability: bool = True
    #: Fix finger 0 to the first goal contact (removes the cyclic relabelling symmetry).
    symmetry_breaking: bool = True
    gripper: GripperLimits = GripperLimits()
    #: Per step, extra orientation (radians) beyond ±th_t over which the loop must persist (refinement).
    loop_widen: tuple[float, ...] | None = None
    #: Combinatorial solutions excluded by refinement: tuples of (variable name, index) set to 1.
    nogoods: tuple[tuple[tuple[str, tuple], ...], ...] = ()

    def __post_init__(self) -> None:
        if self.n_fingers < 2:
            raise ValueError(f"n_fingers must be >= 2, got {self.n_fingers}")
        if self.limit_rule not in LIMIT_RULES:
            raise ValueError(f"limit_rule must be one of {LIMIT_RULES}, got {self.limit_rule!r}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if self.finger_radius < 0 or self.workspace <= 0:
            raise ValueError("finger_radius must be >= 0 and workspace > 0")
        sched = self.thetas
        if any(b > a + 1e-15 for a, b in zip(sched, sched[1:], strict=False)) or min(sched) < 0:
            raise ValueError(f"the orientation schedule must be non-negative and non-increasing, got {sched}")
        if max(sched) >= math.pi / 2:
            raise ValueError("orientation half-widths must be below pi/2")
        if self.loop_widen is not None and (len(self.loop_widen) != self.n_steps or min(self.loop_widen) < 0):
            raise ValueError("loop_widen needs one non-negative entry per step")

    @property
    def thetas(self) -> tuple[float, ...]:
        """th_0..th_{T-1} of the steps."""
        if self.schedule is not None:
            if len(self.schedule) != self.n_steps:
                raise ValueError(f"schedule has {len(self.schedule)} entries, n_steps is {self.n_steps}")
            return tuple(float(v) for v in self.schedule)
        return theta_schedule(self.theta0, self.n_steps)


@dataclass
class GraspModel:
    """A built model with the data needed to read and refine its solution."""

    model: pyo.ConcreteModel
    config: GraspConfig
    shape: Shape
    planning_shape: Shape
    elements: list[ContactElement]
    directions: DirectionStructure
    candidates: list[GoalCandidate]
    n_regions: int
    build_seconds: float


@dataclass(frozen=True)
class GraspPlan:
    """A solution read from the model."""

    waypoints: np.ndarray  # (T+1, N, 2)
    theta_schedule: tuple[float, ...]
    goal_contacts: tuple[tuple[int, tuple[float, float]] | None, ...]  # per finger: (facet, point) or None
    limit_contacts: dict = field(default_factory=dict)  # (t, side) -> per finger facet index or None
    combinatorics: dict = field(default_factory=dict)  # step -> tuple of (var name, index) at 1


# ---------------------------------------------------------------------------------------------------
# geometry helpers


def inner_dilation(part: np.ndarray, radius: float, segments_per_quarter: int) -> np.ndarray:
    """A convex polygon *inside* ``part ⊕ B(radius)``: hull of the vertices offset by ``radius`` at sampled
    angles."""
    if radius <= 0:
        return np.asarray(part, float)
    ang = np.arange(0.0, 2 * math.pi, (math.pi / 2) / segments_per_quarter)
    pts = (
        np.asarray(part, float)[:, None, :] + radius * np.stack([np.cos(ang), np.sin(ang)], -1)[None]
    ).reshape(-1, 2)
    return rows.convex_hull_vertices(pts)


def _box_rows(A: np.ndarray, b: np.ndarray, half: float) -> np.ndarray:
    """Mask of the rows ``±x <= half`` / ``±y <= half`` that clip a region to the body-frame box."""
    axis = (np.abs(np.abs(A[:, 0]) - 1) < 1e-12) | (np.abs(np.abs(A[:, 1]) - 1) < 1e-12)
    return axis & (np.abs(b - half) < 1e-9)


def auto_dilation_segments(shape: Shape) -> int:
    """The fewest segments per quarter circle (2 to 6) whose polygonal dilation is exact along every
    boundary edge (every edge normal a multiple of 90 deg / k), else 4 (see GraspConfig).

    2 for rectilinear shapes and 45-degree normals, 3 for the equilateral triangle (normals at
    multiples of 30 deg). A dilation that is not exact along an edge pushes that edge out too far, so
    goal fingers planned against it stand off the object and leave it a small cage, not a grasp.
    """
    b = shape.boundary
    e = edge_vectors(b)
    ang = np.arctan2(e[:, 1], e[:, 0])
    for k in range(2, 7):
        q = ang / ((math.pi / 2) / k)
        if np.all(np.abs(q - np.round(q)) < 1e-9):
            return k
    return 4


def _common_point(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """A representative point of two overlapping convex polygons (centroid of the intersection)."""
    inter = Polygon(a).intersection(Polygon(b))
    if inter.is_empty or inter.area < 1e-12:
        return None
    c = inter.centroid
    return np.array([c.x, c.y])


# ---------------------------------------------------------------------------------------------------
# model building


class _Builder:
    """Adds the constraint groups to one Pyomo model (kept as a class to share bounds and indices)."""

    def __init__(
        self, shape: Shape, cfg: GraspConfig, goal_cache: dict | None = None, deadline: float | None = None
    ) -> None:
        self.shape, self.cfg, self.goal_cache, self.deadline = shape, cfg, goal_cache, deadline
        self.N, self.T = cfg.n_fingers, cfg.n_steps
        self.th = cfg.thetas + (0.0,)  # th[T] = 0: the goal
        self.W = cfg.workspace
        self.segs = cfg.dilation_segments or auto_dilation_segments(shape)
        self.plan_shape = dilated_shape(shape, cfg.finger_radius, self.segs)
        self.inner = [inner_dilation(p, cfg.finger_radius, self.segs) for p in shape.parts]
        self.R = max(float(np.linalg.norm(p, axis=1).max()) for p in self.plan_shape.parts)
        self.X = self.W + self.R  # bound of witness coordinates
        self.m = pyo.ConcreteModel(name=f"grasp_{shape.name}")
        self.m.cons = pyo.ConstraintList()

    # -- bounded big-M row: sum(c*v) <= rhs + M * (k - sum(gates)), M from bounds
    def le(self, coefs, vars_, rhs: float, gates=(), k: int | None = None) -> None:
        c = np.asarray(coefs, float)
        lo = np.array([v.lb for v in vars_], float)
        hi = np.array([v.ub for v in vars_], float)
        expr = sum(ci * v for ci, v in zip(c, vars_, strict=True) if ci != 0.0)
        if not gates:
            self.m.cons.add(expr <= rhs)
            return
        M = rows.big_m(c, lo, hi, rhs)
        if M <= 1e-12:
            return  # never binding within the bounds
        kk = len(gates) if k is None else k
        self.m.cons.add(expr <= rhs + M * (kk - sum(gates)))

    def build(self) -> GraspModel:
        t0 = time.perf_counter()
        cfg, m, N, T = self.cfg, self.m, self.N, self.T
        m.p = pyo.Var(range(N), range(T + 1), range(2), bounds=(-self.W, self.W))
        self._non_penetration()
        self._loops_and_enclosure()
        self._limit_orientations()
        self._goal()
        self._gripper()
        self._nogoods()
        self._objective()
        return GraspModel(
            m,
            cfg,
            self.shape,
            self.plan_shape,
            self.elements,
            self.dirs,
            self.candidates,
            self.n_regions,
            time.perf_counter() - t0,
        )

    def _non_penetration(self) -> None:
        from certifier.geometry.freespace import free_space_regions

        m, N, T = self.m, self.N, self.T
        box = 1.5 * self.W  # > √2 W: the box rows of the regions never bind
        regions = free_space_regions(self.plan_shape, (-box, -box, box, box))
        self.n_regions = len(regions)
        m.region = pyo.Var(range(N), range(T), range(len(regions)), domain=pyo.Binary)
        for n, t in itertools.product(range(N), range(T)):
            m.cons.add(sum(m.region[n, t, r] for r in range(len(regions))) == 1)
            for r, reg in enumerate(regions):
                keep = ~_box_rows(reg.A, reg.b, box)  # always satisfied: |R(θ)ᵀp|∞ <= √2 W < box
                for tt in (t, t + 1):
                    A, b = rows.arc_rows(reg.A[keep], reg.b[keep], -self.th[tt], self.th[tt])
                    for a_row, b_row in zip(A, b, strict=True):
                        self.le(a_row, [m.p[n, tt, 0], m.p[n, tt, 1]], float(b_row), [m.region[n, t, r]])

    def _loops_and_enclosure(self) -> None:
        cfg, m, N, T = self.cfg, self.m, self.N, self.T
        parts = self.inner
        P = len(parts)
        pairs = list(itertools.product(range(P), range(P)))
        D = {(i, j): rows.minkowski_difference_hrep(parts[i], parts[j]) for i, j in pairs}
        hrep = [rows.halfplanes(p) for p in parts]
        # parts a finger may pass through between its two loop intersections, with a common point
        combos = {}
        for j, i in pairs:
            k = np.mean(parts[i], axis=0) if i == j else _common_point(parts[j], parts[i])
            if k is not None and (i == j or Polygon(parts[i]).intersects(Polygon(parts[j]))):
                combos[(j, i)] = k
        m.H = pyo.Var(range(N), range(T), pairs, domain=pyo.Binary)
        m.x = pyo.Var(range(N), range(T), range(2), bounds=(-self.X, self.X))
        m.w = pyo.Var(range(N), range(T), list(combos), bounds=(0, 1))
        legs = range(2)
        classes = ("R", "L", "B", "XP", "XM")
        m.cls = pyo.Var(range(N), range(T), legs, classes, domain=pyo.Binary)
        e = np.array([math.cos(cfg.ray_angle), math.sin(cfg.ray_angle)])
        e_perp = np.array([-e[1], e[0]])
        for n, t in itertools.product(range(N), range(T)):
            nxt, prv = (n + 1) % N, (n - 1) % N
            m.cons.add(sum(m.H[n, t, ij] for ij in pairs) == 1)
            th = self.th[t] + (cfg.loop_widen[t] if cfg.loop_widen else 0.0)
            for ij in pairs:
                A, b = rows.arc_rows(D[ij][0], D[ij][1] - cfg.loop_margin, -th, th)
                for tt in (t, t + 1):
                    vs = [m.p[nxt, tt, 0], m.p[nxt, tt, 1], m.p[n, tt, 0], m.p[n, tt, 1]]
                    for a_row, b_row in zip(A, b, strict=True):
                        self.le([a_row[0], a_row[1], -a_row[0], -a_row[1]], vs, float(b_row), [m.H[n, t, ij]])
                # witness x[n,t] in (p_n - P_i) ∩ (p_nxt - P_j) at θ = 0:  A_i (p_n - x) <= b_i
                i, j = ij
                for finger, part in ((n, i), (nxt, j)):
                    Ah, bh = hrep[part]
                    vs = [m.p[finger, t, 0], m.p[finger, t, 1], m.x[n, t, 0], m.x[n, t, 1]]
                    for a_row, b_row in zip(Ah, bh, strict=True):
                        self.le([a_row[0], a_row[1], -a_row[0], -a_row[1]], vs, float(b_row), [m.H[n, t, ij]])
            # part combination of finger n: incoming part j (from H[prv]) and outgoing part i (from H[n])
            m.cons.add(sum(m.w[n, t, c] for c in combos) == 1)
            for jj in range(P):
                m.cons.add(
                    sum(m.w[n, t, c] for c in combos if c[0] == jj)
                    <= sum(m.H[prv, t, (a, jj)] for a in range(P))
                )
            for ii in range(P):
                m.cons.add(
                    sum(m.w[n, t, c] for c in combos if c[1] == ii)
                    <= sum(m.H[n, t, (ii, b)] for b in range(P))
                )
            # polyline legs: x_prv -> c_n -> x_n with c_n = p_n - sum_c w_c k_c (linear)
            kx = {c: combos[c] for c in combos}

            def cpoint(axis: int, n=n, t=t, kx=kx):
                return [(m.p[n, t, axis], 1.0)] + [(m.w[n, t, c], -float(kx[c][axis])) for c in kx]

            def xpoint(axis: int, f: int, t=t):
                return [(m.x[f, t, axis], 1.0)]

            ends = {0: (lambda ax, f=prv: xpoint(ax, f), cpoint), 1: (cpoint, lambda ax, f=n: xpoint(ax, f))}
            for leg in legs:
                m.cons.add(sum(m.cls[n, t, leg, k] for k in classes) == 1)
                for endpoint in ends[leg]:
                    terms_perp = [(v, c * e_perp[ax]) for ax in (0, 1) for v, c in endpoint(ax)]
                    terms_e = [(v, c * e[ax]) for ax in (0, 1) for v, c in endpoint(ax)]
                    self._gated(terms_perp, 0.0, m.cls[n, t, leg, "R"])  # e⊥·pt <= 0
                    self._gated(
                        terms_perp, -cfg.ray_margin, m.cls[n, t, leg, "L"], sign=-1
                    )  # e⊥·pt >= margin
                    self._gated(terms_e, 0.0, m.cls[n, t, leg, "B"])  # e·pt <= 0
                    self._gated(terms_e, 0.0, m.cls[n, t, leg, "XP"], sign=-1)  # e·pt >= 0
                    self._gated(terms_e, 0.0, m.cls[n, t, leg, "XM"], sign=-1)
                start, end = ends[leg]
                # XP: start right (<= 0), end left (>= margin); XM the opposite
                for gate, right, left in (
                    (m.cls[n, t, leg, "XP"], start, end),
                    (m.cls[n, t, leg, "XM"], end, start),
                ):
                    self._gated([(v, c * e_perp[ax]) for ax in (0, 1) for v, c in right(ax)], 0.0, gate)
                    self._gated(
                        [(v, c * e_perp[ax]) for ax in (0, 1) for v, c in left(ax)],
                        -cfg.ray_margin,
                        gate,
                        sign=-1,
                    )
        for t in range(T):
            m.cons.add(
                sum(m.cls[n, t, leg, "XP"] - m.cls[n, t, leg, "XM"] for n in range(N) for leg in legs) == 1
            )
        self.loop_pairs = pairs

    def _gated(self, terms, rhs: float, gate, sign: int = 1) -> None:
        """``sign * sum(c v) <= rhs`` when ``gate`` is 1 (so ``sign=-1`` gives ``sum(c v) >= -rhs``)."""
        merged: dict[int, list] = {}
        for v, c in terms:
            merged.setdefault(id(v), [v, 0.0])[1] += sign * c
        items = list(merged.values())
        self.le([c for _, c in items], [v for v, _ in items], rhs, [gate])

    def _limit_orientations(self) -> None:
        cfg, m, N, T = self.cfg, self.m, self.N, self.T
        self.elements = contact_elements(self.plan_shape, self.shape, cfg.finger_radius)
        self.dirs = direction_structure(self.elements, cfg.span_tol)
        E, Dn = len(self.elements), len(self.dirs.angles)
        sides = [(t, s) for t in range(T) for s in ((-1, 1) if self.th[t] > 0 else (1,))]
        self.sides = sides
        m.c = pyo.Var(range(N), sides, range(E), domain=pyo.Binary)
        m.rho = pyo.Var(range(N), sides, range(E), bounds=(0, 1))
        m.cov = pyo.Var(sides, range(Dn), bounds=(0, 1))
        # translation of the pinched pose (x, y, ±th_t); 0 pins it to the nominal translation (thesis)
        m.q = pyo.Var(sides, range(2), bounds=(-cfg.pinch_translation, cfg.pinch_translation))
        lo_r, hi_r = cfg.contact_rho_margin, 1 - cfg.contact_rho_margin
        for n, side in itertools.product(range(N), sides):
            t, s = side
            Rot = rotation(s * self.th[t])
            m.cons.add(sum(m.c[n, side, f] for f in range(E)) <= 1)
            for f, el in enumerate(self.elements):
                if el.is_vertex_point:
                    m.rho[n, side, f].fix(0.0)
                else:
                    m.cons.add(m.rho[n, side, f] >= lo_r * m.c[n, side, f])
                    m.cons.add(m.rho[n, side, f] <= hi_r * m.c[n, side, f])
            # p = Rot (sum_f c_f start_f + rho_f (end_f - start_f)) when some c_f = 1
            for ax in (0, 1):
                target = [
                    (m.c[n, side, f], float((Rot @ el.start)[ax])) for f, el in enumerate(self.elements)
                ]
                target += [
                    (m.rho[n, side, f], float((Rot @ (el.end - el.start))[ax]))
                    for f, el in enumerate(self.elements)
                    if not el.is_vertex_point
                ]
                gate_terms = [m.c[n, side, f] for f in range(E)]
                M = self.W + self.R + cfg.pinch_translation
                expr = m.p[n, t, ax] - m.q[side, ax] - sum(c * v for v, c in target)
                m.cons.add(expr <= M * (1 - sum(gate_terms)))
                m.cons.add(-expr <= M * (1 - sum(gate_terms)))
        m.anti = pyo.Var(sides, domain=pyo.Binary)
        anti_pairs = self.dirs.antipodal
        m.apair = pyo.Var(sides, range(len(anti_pairs)), bounds=(0, 1))
        for side in sides:
            for d in range(Dn):
                m.cons.add(
                    m.cov[side, d]
                    <= sum(
                        m.c[n, side, f] for n in range(N) for f in range(E) if d in self.dirs.element_dirs[f]
                    )
                )
                m.cons.add(
                    m.cov[side, d] <= sum(m.cov[side, s] for s in self.dirs.successors[d]) + m.anti[side]
                )
            m.cons.add(sum(m.cov[side, d] for d in range(Dn)) >= 1)
            if cfg.limit_rule == "isolating" or not anti_pairs:
                m.anti[side].fix(0)
            else:
                for k, (a, b) in enumerate(anti_pairs):
                    m.cons.add(m.apair[side, k] <= m.cov[side, a])
                    m.cons.add(m.apair[side, k] <= m.cov[side, b])
                m.cons.add(sum(m.apair[side, k] for k in range(len(anti_pairs))) >= m.anti[side])

    def _goal(self) -> None:
        cfg, m, N, T = self.cfg, self.m, self.N, self.T
        key = (
            self.shape.name,
            shape_key(self.shape),
            N,
            cfg.finger_radius,
            self.segs,
            cfg.goal_rhos,
            cfg.goal_pool,
            cfg.max_goal_candidates,
            cfg.screen_observability,
        )
        if self.goal_cache is not None and key in self.goal_cache:
            found = self.goal_cache[key]
        else:
            try:
                found = select_goal_grasps(self.shape, self.elements, cfg, self.deadline)
            except InfeasibleError as exc:
                found = exc
            late = self.deadline is not None and time.perf_counter() > self.deadline
            if self.goal_cache is not None and not late:  # a screen cut short is not remembered
                self.goal_cache[key] = found
        if isinstance(found, InfeasibleError):
            raise InfeasibleError(str(found))
        self.candidates = list(found)
        idx = [(k, j) for k, cand in enumerate(self.candidates) for j in range(len(cand.points))]
        m.goal = pyo.Var(range(len(self.candidates)), domain=pyo.Binary)
        m.assign = pyo.Var(range(N), idx, domain=pyo.Binary)
        m.cons.add(sum(m.goal[k] for k in range(len(self.candidates))) == 1)
        for k, j in idx:
            m.cons.add(sum(m.assign[n, (k, j)] for n in range(N)) == m.goal[k])
        for n in range(N):
            m.cons.add(sum(m.assign[n, kj] for kj in idx) <= 1)
            for kj in idx:
                pt = self.candidates[kj[0]].points[kj[1]]
                for ax in (0, 1):
                    M = self.W + abs(float(pt[ax]))
                    m.cons.add(m.p[n, T, ax] - float(pt[ax]) <= M * (1 - m.assign[n, kj]))
                    m.cons.add(float(pt[ax]) - m.p[n, T, ax] <= M * (1 - m.assign[n, kj]))
        g = cfg.gripper
        if cfg.symmetry_breaking and not g.parallel_pairs and not g.fixed_fingers:
            # fingers are interchangeable up to a cyclic shift (which keeps the loop order and winding):
            # let finger 0 hold the first contact of the chosen goal grasp
            for k in range(len(self.candidates)):
                m.cons.add(m.assign[0, k, 0] == m.goal[k])
        self.goal_index = idx

    def _gripper(self) -> None:
        g, m, N, T = self.cfg.gripper, self.m, self.N, self.T
        d = np.array([math.cos(g.jaw_direction), math.sin(g.jaw_direction)])
        dp = np.array([-d[1], d[0]])
        for a, b in g.parallel_pairs:
            if not (0 <= a < N and 0 <= b < N and a != b):
                raise ValueError(f"parallel pair ({a}, {b}) names fingers outside 0..{N - 1}")
            if g.min_opening > g.max_opening:
                raise ValueError("min_opening exceeds max_opening")
            for t in range(T + 1):
                rel = [m.p[b, t, ax] - m.p[a, t, ax] for ax in (0, 1)]
                m.cons.add(dp[0] * rel[0] + dp[1] * rel[1] == 0)
                m.cons.add(d[0] * rel[0] + d[1] * rel[1] >= g.min_opening)
                if math.isfinite(g.max_opening):
                    m.cons.add(d[0] * rel[0] + d[1] * rel[1] <= g.max_opening)
        for n, x, y in g.fixed_fingers:
            if not 0 <= n < N:
                raise ValueError(f"fixed finger {n} outside 0..{N - 1}")
            if max(abs(x), abs(y)) > self.W:
                raise ValueError(f"fixed finger {n} at ({x}, {y}) lies outside the workspace ±{self.W}")
            for t in range(T + 1):
                m.p[n, t, 0].fix(x)
                m.p[n, t, 1].fix(y)
        if g.max_step is not None:
            if g.max_step <= 0:
                raise ValueError(f"max_step must be positive, got {g.max_step}")
            for n, t, ax in itertools.product(range(N), range(T), (0, 1)):
                m.cons.add(m.p[n, t + 1, ax] - m.p[n, t, ax] <= g.max_step)
                m.cons.add(m.p[n, t, ax] - m.p[n, t + 1, ax] <= g.max_step)

    def _nogoods(self) -> None:
        m = self.m
        for cut in self.cfg.nogoods:
            vs = [getattr(m, name)[index] for name, index in cut]
            m.cons.add(sum(vs) <= len(vs) - 1)

    def _objective(self) -> None:
        m, N, T = self.m, self.N, self.T
        if self.cfg.objective == "l1":
            m.u = pyo.Var(range(N), range(T), range(2), bounds=(0, 2 * self.W))
            for n, t, ax in itertools.product(range(N), range(T), (0, 1)):
                m.cons.add(m.u[n, t, ax] >= m.p[n, t + 1, ax] - m.p[n, t, ax])
                m.cons.add(m.u[n, t, ax] >= m.p[n, t, ax] - m.p[n, t + 1, ax])
            m.obj = pyo.Objective(expr=sum(m.u.values()), sense=pyo.minimize)
        else:
            m.obj = pyo.Objective(expr=0.0, sense=pyo.minimize)


def shape_key(shape: Shape) -> tuple:
    """Hashable identity of a shape's geometry."""
    return tuple(tuple(map(tuple, np.round(p, 12))) for p in shape.parts)


def select_goal_grasps(
    shape: Shape, elements: list[ContactElement], cfg: GraspConfig, deadline: float | None = None
) -> list[GoalCandidate]:
    """Form-closure goal grasps, best first, keeping the globally observable ones.

    ``deadline`` (a ``time.perf_counter()`` value): screen no further candidate past it (the grasps
    chosen so far are returned). Raises :class:`InfeasibleError` if there is none."""
    N = cfg.n_fingers
    pool = goal_candidates(elements, N, shape.circumradius, rhos=cfg.goal_rhos, max_candidates=cfg.goal_pool)
    if not pool:
        raise InfeasibleError(
            f"no first-order form-closure goal grasp of '{shape.name}' with {N} point fingers "
            f"exists among the sampled contacts (frictionless form closure needs at least 4 contact "
            f"normals; concave corners count twice)"
        )
    chosen = []
    screened = 0
    for cand in pool:  # best quality first; keep the globally observable ones
        if len(chosen) >= cfg.max_goal_candidates:
            break
        if deadline is not None and time.perf_counter() > deadline:
            if not chosen:
                raise InfeasibleError(
                    f"the observability screen of the {len(pool)} form-closure goal grasps of "
                    f"'{shape.name}' with {N} fingers stopped at its deadline after {screened} of them "
                    "(none observable so far)"
                )
            break
        screened += 1
        if (
            not cfg.screen_observability
            or other_consistent_pose(shape, cand.points, cfg.finger_radius) is None
        ):
            chosen.append(cand)
    if not chosen:
        raise InfeasibleError(
            f"none of the {len(pool)} form-closure goal grasps of '{shape.name}' with {N} fingers "
            f"is observable: for each, another pose of the object (not a symmetric copy of the goal) "
            f"touches every finger"
        )
    return chosen


def build_grasp_model(
    shape: Shape,
    config: GraspConfig = GraspConfig(),
    goal_cache: dict | None = None,
    deadline: float | None = None,
) -> GraspModel:
    """Build the trajectory MIP. Raises :class:`InfeasibleError` when no goal grasp exists.

    ``goal_cache`` (a dict owned by the caller) reuses the screened goal grasps between builds that
    differ only in schedule, rule or refinement cuts.
    """
    return _Builder(shape, config, goal_cache, deadline).build()


def _on(v) -> bool:
    return v.value is not None and v.value > 0.5


def read_plan(gm: GraspModel) -> GraspPlan:
    """The waypoints, goal contacts, limit contacts and step combinatorics of a solved model."""
    m, cfg = gm.model, gm.config
    N, T = cfg.n_fingers, cfg.n_steps
    wp = np.array([[[pyo.value(m.p[n, t, ax]) for ax in (0, 1)] for n in range(N)] for t in range(T + 1)])
    goal: list = [None] * N
    for n, k, j in m.assign:
        if _on(m.assign[n, k, j]):
            cand = gm.candidates[k]
            goal[n] = (gm.elements[cand.elements[j]].facet_index, tuple(float(v) for v in cand.points[j]))
    limits: dict = {}
    for n, t, s, f in m.c:
        limits.setdefault((t, s), [None] * N)
        if _on(m.c[n, t, s, f]):
            limits[(t, s)][n] = gm.elements[f].facet_index
    comb: dict[int, list] = {t: [] for t in range(T)}
    for name in ("region", "H", "c"):
        var = getattr(m, name)
        for idx in var:
            if _on(var[idx]):
                comb[idx[1]].append((name, tuple(idx)))
    return GraspPlan(
        wp,
        cfg.thetas,
        tuple(goal),
        {k: tuple(v) for k, v in limits.items()},
        {t: tuple(v) for t, v in comb.items()},
    )


@dataclass(frozen=True)
class GraspSolveOutcome:
    """A solve of the trajectory MIP: the solver result and, if feasible, the plan."""

    result: SolveResult
    plan: GraspPlan | None
    model: GraspModel | None
    reason: str = ""


def solve_grasp(
    shape: Shape,
    config: GraspConfig = GraspConfig(),
    options: SolverOptions = SolverOptions(),  # noqa: B008 - frozen, immutable default
    goal_cache: dict | None = None,
    deadline: float | None = None,
) -> GraspSolveOutcome:
    """Build and solve; a missing goal grasp becomes an infeasible outcome with the reason.

    ``deadline`` (``time.perf_counter()``) bounds the goal grasps' observability screen of the build
    (:func:`select_goal_grasps`); the solve is bounded by ``options.time_limit``."""
    t0 = time.perf_counter()
    try:
        gm = build_grasp_model(shape, config, goal_cache, deadline)
    except InfeasibleError as exc:
        res = SolveResult(
            "infeasible", None, None, None, time.perf_counter() - t0, 0.0, 0, 0, 0, False, str(exc)
        )
        return GraspSolveOutcome(res, None, None, str(exc))
    res = solve(gm.model, options, build_seconds=gm.build_seconds)
    plan = read_plan(gm) if res.has_solution else None
    reason = {
        "infeasible": "the trajectory MIP is infeasible (no plan satisfies the sufficient conditions)",
        "time_limit_no_solution": "time limit reached before a feasible plan was found",
        "error": f"solver error: {res.message}",
    }.get(res.status, "")
    return GraspSolveOutcome(res, plan, gm, reason)

"""Cage synthesis and cage checking as a mixed-integer program (thesis ch. 2, "MIP1", made sound).

Given a :class:`~certifier.geometry.Shape` at its nominal pose ``q = (0, 0, 0)``, ``N`` point fingers
and orientation slices, :func:`synthesize_cage` searches finger positions ``p_k`` (world frame) whose
C-obstacles ``CO_k(θ) = p_k − R(θ) O`` trap ``q`` in a bounded free component. :func:`check_cage_mip`
is the same model with the fingers fixed (verification mode, issue item 2). The model states a set of
*sufficient* conditions; a found cage is still only labelled certified after the independent verifier
(:mod:`certifier.verify`) confirms it.

Conditions (slots ``k`` are the fingers in a fixed cyclic order, free fingers first, then any fixed
environment fingers; ``E[e, i, j]`` selects the loop edge ``e = (k → m)`` through parts ``i`` of
``CO_k`` and ``j`` of ``CO_m``):

1. **Loop (CT1–CT4)** — exactly one outgoing and one incoming edge per on-loop slot; without the
   arbitrary-loop extension the loop visits every finger in order, with it any subset (in cyclic order,
   skipped slots are off the loop). Intersections are witness-free: ``R(θ)ᵀ(p_m − p_k) ∈ D_ij ⊖ B(η)``,
   ``D_ij = P_j ⊕ (−P_i)``, eroded by the overlap margin ``η`` so that every intersection has interior.
2. **Continuous boundary variation (CT9–CT11)** — the intersection rows hold for *every* θ of every active
   interval between slices, exactly, by the arc-enclosing triangle (three rows per row, see
   :func:`certifier.mip.rows.arc_rows`). One edge selection is shared by all slices, so the loop keeps its
   combinatorics and deforms continuously (Theorem 1 of the thesis; no sampling gaps).
3. **Enclosing (CT5)** — at θ = 0 the loop is an explicit closed polyline: for each on-loop slot the
   legs *entry witness → hub → exit witness*, the hub being a fixed body point (part centroid, or the
   midpoint of the edge shared by the entry and exit parts), so each leg lies in one convex C-obstacle
   polygon. Each leg is classified against a ray from ``q`` at a generic angle (above / below / behind /
   crossing up / crossing down, with margin ``ε``); the number of crossings is odd: ``Σ F = 2z + 1``.
4. **Non-penetration (CT6)** — at the nominal pose each finger lies in one of the automatic free-space
   regions of :func:`certifier.geometry.freespace.free_space_regions` (of the disk-dilated object when
   ``finger_radius > 0``).
5. **Limit orientations (CT7–CT8), mode "limits"** — binaries ``a_s`` mark the slices the loop must
   persist to (``a_mid = a_mid±1 = 1``, monotone outwards). At the outermost active slice on each side
   (the *cap*, possibly the outermost slice of the range) all parts used by the loop share a common point
   at depth ``≥ η_cap``. Their union is then star-shaped, so every point the loop winds around at that
   orientation is inside the obstacles: the free component containing ``q`` cannot reach the cap.
   This is the sound closing condition; the thesis' contact patterns (two opposite facets, three
   non-parallel ones, ...) are only local and were shown insufficient (mip_prototype.md §3.7).
   Mode **"fence"**: the loop persists around the whole circle (full rotational cage), no caps.

Disk fingers: the loop and caps use the *point-finger* C-obstacles of the real object, which are
contained in the true disk C-obstacles (an inner approximation, so a found cage is sound for disks);
non-penetration uses the dilated object (an outer approximation, so disks stay outside the object).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pyomo.environ as pyo
import shapely
from shapely.geometry import Polygon

from certifier.constants import DEFAULTS
from certifier.errors import InfeasibleError
from certifier.geometry.primitives import rotate
from certifier.geometry.shape import Shape
from certifier.geometry.transforms import dilated_shape, point_in_object
from certifier.mip.cage_geometry import CageGeometry, cage_geometry
from certifier.mip.rows import arc_rows, big_m
from certifier.mip.solve import SolveResult, SolverOptions, solve

MODES = ("limits", "fence")
STRATEGIES = ("portfolio", "full")
#: Share of the time limit given to the restricted (largest-part) model of the portfolio.
PORTFOLIO_FIRST_SHARE = 0.3
OBJECTIVES = ("none", "min_spread_l1", "max_spread_l1", "min_spread_linf")
#: Status values of :class:`CageSolution`.
STATUSES = ("found", "infeasible", "timed_out", "error")
#: Coefficients smaller than this are dropped from rows (HiGHS warns about tiny coefficients).
COEF_EPS = 1e-12
#: Leg classes of the ray test; the last two cross the ray.
LEG_CLASSES = ("above", "below", "behind", "up", "down")


@dataclass(frozen=True)
class CageOptions:
    """Configuration of the caging MIP (lengths in metres, angles in radians)."""

    #: Number of orientation slices (odd, θ = 0 is the middle one).
    n_slices: int = 7
    #: Limit-orientation mode: slices span [−theta_max, theta_max]. Ignored in fence mode.
    theta_max: float = math.pi / 3
    #: "limits" (cage closed by two limit orientations) or "fence" (full rotational cage).
    mode: str = "limits"
    #: Fingers live in the box [−w, w]² around the nominal object pose.
    workspace_half_width: float = DEFAULTS.workspace_half_width
    #: Disk finger radius; 0 means point fingers.
    finger_radius: float = 0.0
    #: Depth η by which consecutive C-obstacle polygons must overlap on the whole orientation range.
    overlap_margin: float = 1e-3
    #: Depth of the common point of the loop's parts at a cap slice.
    cap_margin: float = 1e-3
    #: Margin ε of the ray-crossing classification.
    ray_margin: float = 1e-3
    #: Direction of the enclosing test's ray (generic, not along a symmetry axis).
    ray_angle: float = 0.37
    #: The arbitrary-loop extension: not every finger has to be on the loop.
    arbitrary_loop: bool = False
    #: Fixed environment fingers (e.g. a wall sampled as points), world frame.
    fixed_fingers: tuple[tuple[float, float], ...] = ()
    #: Parallel-jaw pairs (a, b) of free fingers: same y, x_b − x_a within ``jaw_opening``.
    jaw_pairs: tuple[tuple[int, int], ...] = ()
    #: (minimum, maximum) jaw opening in metres.
    jaw_opening: tuple[float, float] = (0.0, 2 * DEFAULTS.workspace_half_width)
    #: Linear objective on the free fingers' spread about the object centroid.
    objective: str = "none"
    #: Convex parts the loop may pass through (None: all). Any subset is sound: its C-obstacles are
    #: contained in the real ones; non-penetration always uses the whole object.
    loop_parts: tuple[int, ...] | None = None
    #: "portfolio": try a loop through the largest part first (a share of the time limit), then the
    #: full model; "full": only the full model.
    strategy: str = "portfolio"
    #: Finger 0 has the lowest y (valid under cyclic relabelling; off with jaws or fixed fingers).
    symmetry_breaking: bool = True
    #: HiGHS settings (single thread, seeded, time limit).
    solver: SolverOptions = field(default_factory=lambda: SolverOptions(time_limit=60.0))

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {STRATEGIES}, got {self.strategy!r}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if not (self.workspace_half_width > 0 and math.isfinite(self.workspace_half_width)):
            raise ValueError(
                f"workspace_half_width must be positive and finite, got {self.workspace_half_width}"
            )
        for name in ("finger_radius", "overlap_margin", "cap_margin", "ray_margin"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a non-negative finite number, got {v}")
        if self.ray_margin <= 0:
            raise ValueError("ray_margin must be positive (the enclosing test needs a strict margin)")
        if self.n_slices < 3 or self.n_slices % 2 == 0:
            raise ValueError(f"n_slices must be an odd integer >= 3, got {self.n_slices}")
        if len(self.jaw_opening) != 2 or not all(math.isfinite(v) for v in self.jaw_opening):
            raise ValueError(f"jaw_opening must be a finite (min, max) pair, got {self.jaw_opening}")
        fixed = (
            np.asarray(self.fixed_fingers, dtype=float).reshape(-1, 2) if len(self.fixed_fingers) else None
        )
        if fixed is not None and not np.all(np.isfinite(fixed)):
            raise ValueError("fixed_fingers must be finite (x, y) pairs")


@dataclass(frozen=True)
class CageSolution:
    """Outcome of :func:`synthesize_cage` or :func:`check_cage_mip`.

    ``status``: "found" (the sufficient conditions hold — not yet a certificate: run the verifier),
    "infeasible" (not cageable under these constraints: no placement satisfies the conditions),
    "timed_out" (time limit without a solution) or "error". ``fingers`` are the free fingers (N, 2);
    ``slots`` all finger positions in loop order (free, then fixed); ``loop`` the used edges as
    (from slot, to slot, part of from, part of to); ``limits`` the cap orientations (θ_L, θ_U) or
    (−π, π) for a fence.
    """

    status: str
    reason: str
    fingers: np.ndarray | None
    slots: np.ndarray | None = None
    loop: tuple[tuple[int, int, int, int], ...] = ()
    witnesses: np.ndarray | None = None
    limits: tuple[float, float] | None = None
    thetas: tuple[float, ...] = ()
    solve: SolveResult | None = None
    options: CageOptions | None = None
    order: tuple[int, ...] = ()

    @property
    def found(self) -> bool:
        """Whether finger positions satisfying the caging conditions were found."""
        return self.status == "found"

    @property
    def timed_out(self) -> bool:
        """Whether the solver stopped at its time limit (with or without a solution)."""
        return self.solve is not None and self.solve.timed_out

    def require_found(self) -> CageSolution:
        """Return ``self`` if a cage was found, else raise :class:`InfeasibleError` with the reason."""
        if not self.found:
            raise InfeasibleError(self.reason)
        return self

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (fingers, loop, limits, solver statistics)."""
        return {
            "status": self.status,
            "reason": self.reason,
            "fingers": None if self.fingers is None else self.fingers.tolist(),
            "slots": None if self.slots is None else self.slots.tolist(),
            "loop": [list(e) for e in self.loop],
            "limits": None if self.limits is None else list(self.limits),
            "thetas": list(self.thetas),
            "solve": None if self.solve is None else self.solve.to_dict(),
            "order": list(self.order),
        }


# ------------------------------------------------------------------------------------------------
# row helper: every implication gets its own big-M from the variable bounds
Terms = list[tuple[float, Any]]


def _bounds(v: Any) -> tuple[float, float]:
    if v.fixed:
        return float(v.value), float(v.value)
    return float(v.lb), float(v.ub)


class _Rows:
    """Adds ``Σ c v <= rhs`` to a ConstraintList, relaxed by ``M · Σ (1 − gate)`` with M from bounds."""

    def __init__(self, con: pyo.ConstraintList) -> None:
        self.con = con
        #: Set when a row without variables is violated (the model is infeasible as stated).
        self.contradiction: str | None = None

    def leq(self, terms: Terms, rhs: float, gates: Sequence[Any] = ()) -> None:
        terms = [(float(c), v) for c, v in terms if abs(c) > COEF_EPS]
        live = []
        for g in gates:
            if g.is_fixed():
                if pyo.value(g) < 0.5:
                    return  # the implication is switched off for good
                continue
            live.append(g)
        expr = sum(c * v for c, v in terms) if terms else 0.0
        if not live:
            if not terms:
                if rhs < -1e-12:
                    self.contradiction = f"a constant row 0 <= {rhs:g} is violated"
                return
            self.con.add(expr <= rhs)
            return
        lo = np.array([_bounds(v)[0] for _, v in terms])
        hi = np.array([_bounds(v)[1] for _, v in terms])
        m = big_m(np.array([c for c, _ in terms]), lo, hi, rhs) if terms else max(0.0, -rhs)
        if m <= 0:
            return  # holds for every value in the bounds
        self.con.add(expr <= rhs + m * sum(1 - g for g in live))

    def geq(self, terms: Terms, rhs: float, gates: Sequence[Any] = ()) -> None:
        self.leq([(-c, v) for c, v in terms], -rhs, gates)


# ------------------------------------------------------------------------------------------------
@dataclass
class _Model:
    """The Pyomo model plus the index bookkeeping needed to read a solution."""

    m: pyo.ConcreteModel
    geo: CageGeometry
    n_free: int
    slots: int
    edges: list[tuple[int, int]]
    pairs: list[tuple[int, int]]
    fixed: np.ndarray
    build_seconds: float = 0.0
    contradiction: str | None = None


def _edges(n_slots: int, arbitrary: bool) -> list[tuple[int, int]]:
    if n_slots < 2:
        return []
    if arbitrary:
        return [(k, m) for k in range(n_slots) for m in range(n_slots) if k != m]
    return [(k, (k + 1) % n_slots) for k in range(n_slots)]


def _between(k: int, m: int, n_slots: int) -> list[int]:
    out, slot = [], (k + 1) % n_slots
    while slot != m:
        out.append(slot)
        slot = (slot + 1) % n_slots
    return out


def _regions(shape: Shape, box: tuple[float, float, float, float]) -> list[tuple[np.ndarray, np.ndarray]]:
    from certifier.geometry.freespace import free_space_regions

    return [
        (np.asarray(r.A, dtype=float), np.asarray(r.b, dtype=float)) for r in free_space_regions(shape, box)
    ]


def build_cage_model(
    shape: Shape, n_fingers: int, options: CageOptions, fixed_free: np.ndarray | None = None
) -> _Model:
    """Build the caging MIP for ``n_fingers`` free fingers (fixed to ``fixed_free`` in verification mode)."""
    return _CageBuilder(shape, n_fingers, options, fixed_free).build()


class _CageBuilder:
    """Adds the constraint groups of the caging MIP to one Pyomo model, one method per group (in the
    order of the module docstring's conditions; the order of rows and variables is part of the model)."""

    def __init__(
        self, shape: Shape, n_fingers: int, options: CageOptions, fixed_free: np.ndarray | None
    ) -> None:
        self.t0 = time.perf_counter()
        self.shape, self.n_fingers, self.o, self.fixed_free = shape, n_fingers, options, fixed_free
        o = options
        self.fence = o.mode == "fence"
        self.geo = cage_geometry(shape, o.n_slices, o.theta_max, self.fence, o.ray_angle)
        fixed_env = np.asarray(o.fixed_fingers, dtype=float).reshape(-1, 2)
        if len(fixed_env):
            fixed_env = fixed_env[np.argsort(np.arctan2(fixed_env[:, 1], fixed_env[:, 0]), kind="stable")]
        self.fixed_env = fixed_env
        self.n_slots = n_fingers + len(fixed_env)
        self.edges = _edges(self.n_slots, o.arbitrary_loop)
        mparts = self.geo.n_parts
        allowed = list(range(mparts)) if o.loop_parts is None else sorted(set(o.loop_parts))
        if any(not 0 <= i < mparts for i in allowed) or not allowed:
            raise ValueError(f"loop_parts must name parts of the shape (0..{mparts - 1}), got {o.loop_parts}")
        self.allowed = allowed
        self.pairs = [(i, j) for i in allowed for j in allowed]
        self.w = w = o.workspace_half_width
        self.box = (-w, -w, w, w)
        # C-space box of witnesses / cap points: x = p − R(θ) v with |p| <= w, |v| <= circumradius
        cr = float(shape.circumradius)
        self.cbox = (-w - cr, w + cr)
        self.slot_ids = list(range(self.n_slots))
        self.eid = list(range(len(self.edges)))
        self.out_e = {k: [e for e, (a, _) in enumerate(self.edges) if a == k] for k in self.slot_ids}
        self.in_e = {k: [e for e, (_, b) in enumerate(self.edges) if b == k] for k in self.slot_ids}
        self.S, self.mid = len(self.geo.thetas), self.geo.mid
        # Without the arbitrary-loop extension every edge is used, so the finger offset d_e = p_b − p_a of
        # an edge lies in some D_ij (|d| <= diameter of O) and the witness offset r_e = p_a − x_e in O's
        # bounding box: bounded auxiliaries that give much smaller big-M constants than the workspace box.
        self.tight = not o.arbitrary_loop
        self.hub_pairs = sorted(hp for hp in self.geo.hubs if hp[0] in allowed and hp[1] in allowed)
        self.contradiction: str | None = None

    def build(self) -> _Model:
        """The model with every constraint group, its objective and the data to read a solution."""
        self.m = pyo.ConcreteModel(name=f"cage_{self.shape.name}_{self.n_fingers}")
        self.m.con = pyo.ConstraintList()
        self.rows = _Rows(self.m.con)
        self._variables()
        self._loop_structure()
        self._slice_activity()
        self._persistent_intersections()
        self._witnesses()
        self._hubs()
        self._enclosing()
        self._non_penetration()
        self._caps()
        self._kinematics()
        self._objective()
        return _Model(
            m=self.m,
            geo=self.geo,
            n_free=self.n_fingers,
            slots=self.n_slots,
            edges=self.edges,
            pairs=self.pairs,
            fixed=self.fixed_env,
            build_seconds=time.perf_counter() - self.t0,
            contradiction=self.contradiction or self.rows.contradiction,
        )

    def _variables(self) -> None:
        """Finger positions (fixed for environment fingers and in verification mode), on-loop flags,
        edge selections and witnesses."""
        m, w, o = self.m, self.w, self.o
        m.p = pyo.Var(self.slot_ids, [0, 1], bounds=(-w, w))
        for k, pos in enumerate(self.fixed_env):
            for c in (0, 1):
                m.p[self.n_fingers + k, c].fix(float(np.clip(pos[c], -w, w)))
        if self.fixed_free is not None:
            for k in range(self.n_fingers):
                for c in (0, 1):
                    m.p[k, c].fix(float(np.clip(self.fixed_free[k, c], -w, w)))
        m.u = pyo.Var(self.slot_ids, domain=pyo.Binary)
        if not o.arbitrary_loop:
            for k in self.slot_ids:
                m.u[k].fix(1)
        m.E = pyo.Var(self.eid, self.pairs, domain=pyo.Binary)
        m.x = pyo.Var(self.eid, [0, 1], bounds=self.cbox)

    def _loop_structure(self) -> None:
        """Loop structure (CT2-CT4): degree constraints and skipping."""
        m, pairs, cbox = self.m, self.pairs, self.cbox
        for k in self.slot_ids:
            m.con.add(sum(m.E[e, i, j] for e in self.out_e[k] for (i, j) in pairs) == m.u[k])
            m.con.add(sum(m.E[e, i, j] for e in self.in_e[k] for (i, j) in pairs) == m.u[k])
        m.con.add(sum(m.u[k] for k in self.slot_ids) >= 2)
        if self.o.arbitrary_loop:
            for e, (a, b) in enumerate(self.edges):
                g = sum(m.E[e, i, j] for (i, j) in pairs)
                for lk in _between(a, b, self.n_slots):
                    m.con.add(g <= 1 - m.u[lk])
                for c in (0, 1):  # unused edges have a zero witness so that sums select the used one
                    m.con.add(m.x[e, c] <= cbox[1] * g)
                    m.con.add(m.x[e, c] >= cbox[0] * g)

    def _slice_activity(self) -> None:
        """Limit orientations: the active slices, monotone outwards from the middle three."""
        if self.fence:
            return
        m, S, mid = self.m, self.S, self.mid
        m.a = pyo.Var(range(S), domain=pyo.Binary)
        for s in (mid - 1, mid, mid + 1):
            m.a[s].fix(1)
        for s in range(mid + 1, S - 1):
            m.con.add(m.a[s + 1] <= m.a[s])
        for s in range(1, mid):
            m.con.add(m.a[s - 1] <= m.a[s])

    def _interval_gate(self, s_lo: int, s_hi: int) -> list[Any]:
        if self.fence:
            return []
        return [self.m.a[s_lo]] if s_hi <= self.mid else [self.m.a[s_hi]]

    def _offset_terms(self, e: int, vec: np.ndarray) -> Terms:
        m = self.m
        a, b = self.edges[e]
        if self.tight:
            return [(vec[0], m.d[e, 0]), (vec[1], m.d[e, 1])]
        return [(vec[0], m.p[b, 0]), (-vec[0], m.p[a, 0]), (vec[1], m.p[b, 1]), (-vec[1], m.p[a, 1])]

    def _persistent_intersections(self) -> None:
        """Persistent intersections over every active interval (CT1, CT9-CT11)."""
        m, geo, w = self.m, self.geo, self.w
        eta = self.o.overlap_margin
        arc_cache = {}
        for i, j in self.pairs:
            A_d, b_d = geo.mink[(i, j)]
            for s_lo, _s_hi, th_lo, th_hi in geo.intervals:
                arc_cache[(i, j, s_lo)] = arc_rows(A_d, b_d - eta, th_lo, th_hi)
        if self.tight:
            verts = np.vstack(self.shape.parts)
            diam = float(np.max(np.linalg.norm(verts[:, None, :] - verts[None, :, :], axis=2)))
            r_d = min(diam, 2 * w)
            x0, y0, x1, y1 = self.shape.bounds
            m.d = pyo.Var(self.eid, [0, 1], bounds=(-r_d, r_d))
            m.r = pyo.Var(self.eid, [0, 1])
            for e, (a, b) in enumerate(self.edges):
                for c, (lo_c, hi_c) in enumerate(((x0, x1), (y0, y1))):
                    m.r[e, c].setlb(lo_c)
                    m.r[e, c].setub(hi_c)
                    m.con.add(m.d[e, c] == m.p[b, c] - m.p[a, c])
                    m.con.add(m.r[e, c] == m.p[a, c] - m.x[e, c])
        for e in self.eid:
            for i, j in self.pairs:
                for s_lo, s_hi, _, _ in geo.intervals:
                    W, rhs = arc_cache[(i, j, s_lo)]
                    gates = [m.E[e, i, j], *self._interval_gate(s_lo, s_hi)]
                    for wr, br in zip(W, rhs, strict=True):
                        self.rows.leq(self._offset_terms(e, wr), br, gates)

    def _witnesses(self) -> None:
        """Witnesses at θ = 0: x_e ∈ (p_a − P_i) ∩ (p_b − P_j)."""
        m = self.m
        for e, (a, b) in enumerate(self.edges):
            for i, j in self.pairs:
                for slot, part in ((a, i), (b, j)):
                    A_p, b_p = self.geo.part_hrep[part]
                    for ar, br in zip(A_p, b_p, strict=True):
                        if self.tight:  # p_a − x = r, p_b − x = d + r
                            t = [(ar[0], m.r[e, 0]), (ar[1], m.r[e, 1])]
                            if slot == b:
                                t += [(ar[0], m.d[e, 0]), (ar[1], m.d[e, 1])]
                        else:
                            t = [
                                (ar[0], m.p[slot, 0]),
                                (ar[1], m.p[slot, 1]),
                                (-ar[0], m.x[e, 0]),
                                (-ar[1], m.x[e, 1]),
                            ]
                        self.rows.leq(t, br, [m.E[e, i, j]])

    def _hubs(self) -> None:
        """Hubs: entry part j, exit part i of each slot."""
        m, allowed, hub_pairs = self.m, self.allowed, self.hub_pairs
        m.w = pyo.Var(self.slot_ids, hub_pairs, bounds=(0, 1))
        for k in self.slot_ids:
            for part in allowed:
                entry = sum(m.E[e, i, part] for e in self.in_e[k] for i in allowed)
                exit_ = sum(m.E[e, part, j] for e in self.out_e[k] for j in allowed)
                m.con.add(sum(m.w[k, jj, ii] for (jj, ii) in hub_pairs if jj == part) == entry)
                m.con.add(sum(m.w[k, jj, ii] for (jj, ii) in hub_pairs if ii == part) == exit_)

    def _point_terms(self, k: int, which: str, direction: np.ndarray) -> Terms:
        """direction · (loop point) as terms: 'in'/'out' witness sums or the hub of slot k."""
        m = self.m
        if which == "hub":
            t: Terms = [(direction[0], m.p[k, 0]), (direction[1], m.p[k, 1])]
            t += [(-float(direction @ self.geo.hubs[hp]), m.w[k, hp[0], hp[1]]) for hp in self.hub_pairs]
            return t
        es = self.in_e[k] if which == "in" else self.out_e[k]
        return [(direction[c], m.x[e, c]) for e in es for c in (0, 1)]

    def _enclosing(self) -> None:
        """Enclosing test at θ = 0 (CT5): an odd number of ray crossings by the loop's legs."""
        m, rows, slot_ids = self.m, self.rows, self.slot_ids
        u_dir, v_dir = self.geo.ray, self.geo.ray_normal
        eps = self.o.ray_margin
        m.F = pyo.Var(slot_ids, [0, 1], LEG_CLASSES, domain=pyo.Binary)
        m.z = pyo.Var(domain=pyo.NonNegativeIntegers, bounds=(0, 2 * self.n_slots))
        for k in slot_ids:
            for leg, (pa, pb) in enumerate((("in", "hub"), ("hub", "out"))):
                F = {c: m.F[k, leg, c] for c in LEG_CLASSES}
                m.con.add(sum(F.values()) == m.u[k])
                al_a, al_b = self._point_terms(k, pa, u_dir), self._point_terms(k, pb, u_dir)
                be_a, be_b = self._point_terms(k, pa, v_dir), self._point_terms(k, pb, v_dir)
                rows.geq(be_a, eps, [F["above"]])
                rows.geq(be_b, eps, [F["above"]])
                rows.leq(be_a, -eps, [F["below"]])
                rows.leq(be_b, -eps, [F["below"]])
                rows.leq(al_a, -eps, [F["behind"]])
                rows.leq(al_b, -eps, [F["behind"]])
                for c, (sa, sb) in (("up", (-1, 1)), ("down", (1, -1))):
                    rows.geq([(sa * cf, v) for cf, v in be_a], eps, [F[c]])
                    rows.geq([(sb * cf, v) for cf, v in be_b], eps, [F[c]])
                    rows.geq(al_a, eps, [F[c]])
                    rows.geq(al_b, eps, [F[c]])
        crossings = sum(m.F[k, leg, c] for k in slot_ids for leg in (0, 1) for c in ("up", "down"))
        m.con.add(crossings == 2 * m.z + 1)

    def _non_penetration(self) -> None:
        """Non-penetration at the nominal pose (CT6): each finger in one free-space region."""
        m, o, w = self.m, self.o, self.w
        np_shape = dilated_shape(self.shape, o.finger_radius) if o.finger_radius > 0 else self.shape
        free_area = shapely.box(*self.box).difference(np_shape.polygon).area
        regions = _regions(np_shape, self.box) if free_area > 1e-12 else []
        if not regions:
            self.contradiction = (
                f"the workspace box ±{w:g} m leaves no free space around the object for the fingers"
            )
        m.R = pyo.Var(self.slot_ids, range(len(regions)), domain=pyo.Binary)
        for k in self.slot_ids:
            if regions:
                m.con.add(sum(m.R[k, r] for r in range(len(regions))) == 1)
            for r, (A_r, b_r) in enumerate(regions):
                for ar, br in zip(A_r, b_r, strict=True):
                    self.rows.leq([(ar[0], m.p[k, 0]), (ar[1], m.p[k, 1])], br, [m.R[k, r]])

    def _caps(self) -> None:
        """Caps (CT7-CT8): the loop's parts share a deep common point at the outermost active slices."""
        if self.fence:
            return
        m, S, mid, allowed = self.m, self.S, self.mid, self.allowed
        caps = [s for s in range(S) if s not in (mid,)]
        m.cpt = pyo.Var(caps, [0, 1], bounds=self.cbox)
        m.used = pyo.Var(self.slot_ids, allowed, bounds=(0, 1))
        for k in self.slot_ids:
            for part in allowed:
                m.con.add(m.used[k, part] >= sum(m.E[e, i, part] for e in self.in_e[k] for i in allowed))
                m.con.add(m.used[k, part] >= sum(m.E[e, part, j] for e in self.out_e[k] for j in allowed))
        for s in caps:
            if s > mid:
                gate = m.a[s] - (m.a[s + 1] if s + 1 < S else 0)
            else:
                gate = m.a[s] - (m.a[s - 1] if s - 1 >= 0 else 0)
            th = float(self.geo.thetas[s])
            for k in self.slot_ids:
                for part in allowed:
                    A_p, b_p = self.geo.part_hrep[part]
                    A_rot = rotate(A_p, th)  # a · R(θ)ᵀ y = (R(θ) a) · y
                    for ar, br in zip(A_rot, b_p, strict=True):
                        self.rows.leq(
                            [
                                (ar[0], m.p[k, 0]),
                                (ar[1], m.p[k, 1]),
                                (-ar[0], m.cpt[s, 0]),
                                (-ar[1], m.cpt[s, 1]),
                            ],
                            br - self.o.cap_margin,
                            [m.used[k, part], gate],
                        )

    def _kinematics(self) -> None:
        """Kinematic options: parallel-jaw pairs and the symmetry-breaking order of the free fingers."""
        m, o, n_fingers = self.m, self.o, self.n_fingers
        lo_open, hi_open = o.jaw_opening
        for ja, jb in o.jaw_pairs:
            if not (0 <= ja < n_fingers and 0 <= jb < n_fingers and ja != jb):
                raise ValueError(
                    f"jaw pair {(ja, jb)} must name two different free fingers in 0..{n_fingers - 1}"
                )
            m.con.add(m.p[ja, 1] - m.p[jb, 1] == 0)
            m.con.add(m.p[jb, 0] - m.p[ja, 0] >= lo_open)
            m.con.add(m.p[jb, 0] - m.p[ja, 0] <= hi_open)
        if (
            o.symmetry_breaking
            and self.fixed_free is None
            and not o.jaw_pairs
            and not len(self.fixed_env)
            and not o.arbitrary_loop
        ):
            for k in range(1, n_fingers):
                m.con.add(m.p[0, 1] <= m.p[k, 1])

    def _objective(self) -> None:
        """The linear objective on the free fingers' spread (none in verification mode)."""
        m, o, w = self.m, self.o, self.w
        free = range(self.n_fingers)
        if o.objective == "none" or self.fixed_free is not None:
            m.obj = pyo.Objective(expr=0.0)
        elif o.objective == "min_spread_l1":
            m.t = pyo.Var(free, [0, 1], bounds=(0, w))
            for k in free:
                for c in (0, 1):
                    m.con.add(m.t[k, c] >= m.p[k, c])
                    m.con.add(m.t[k, c] >= -m.p[k, c])
            m.obj = pyo.Objective(expr=sum(m.t[k, c] for k in free for c in (0, 1)))
        elif o.objective == "min_spread_linf":
            m.t = pyo.Var(bounds=(0, w))
            for k in free:
                for c in (0, 1):
                    m.con.add(m.t >= m.p[k, c])
                    m.con.add(m.t >= -m.p[k, c])
            m.obj = pyo.Objective(expr=m.t)
        else:  # max_spread_l1: |p| needs a sign binary per coordinate
            m.t = pyo.Var(free, [0, 1], bounds=(0, w))
            m.sgn = pyo.Var(free, [0, 1], domain=pyo.Binary)
            for k in free:
                for c in (0, 1):
                    m.con.add(m.t[k, c] <= m.p[k, c] + 2 * w * (1 - m.sgn[k, c]))
                    m.con.add(m.t[k, c] <= -m.p[k, c] + 2 * w * m.sgn[k, c])
            m.obj = pyo.Objective(expr=sum(m.t[k, c] for k in free for c in (0, 1)), sense=pyo.maximize)


# ------------------------------------------------------------------------------------------------
def _read(model: _Model, res: SolveResult, options: CageOptions, order: tuple[int, ...]) -> CageSolution:
    m, geo = model.m, model.geo
    thetas = tuple(float(t) for t in geo.thetas)
    if res.status == "error":
        return CageSolution(
            "error",
            f"solver error: {res.message}",
            None,
            solve=res,
            options=options,
            thetas=thetas,
            order=order,
        )
    if res.status == "infeasible":
        return CageSolution(
            "infeasible",
            _infeasible_reason(model, options),
            None,
            solve=res,
            options=options,
            thetas=thetas,
            order=order,
        )
    if not res.has_solution:
        return CageSolution(
            "timed_out",
            f"time limit of {options.solver.time_limit:g} s reached without a cage "
            "(the question is undecided, not 'not cageable')",
            None,
            solve=res,
            options=options,
            thetas=thetas,
            order=order,
        )
    slots = np.array([[pyo.value(m.p[k, c]) for c in (0, 1)] for k in range(model.slots)])
    loop, wit = [], []
    for e, (a, b) in enumerate(model.edges):
        for i, j in model.pairs:
            if pyo.value(m.E[e, i, j]) > 0.5:
                loop.append((a, b, i, j))
                wit.append([pyo.value(m.x[e, 0]), pyo.value(m.x[e, 1])])
    if options.mode == "fence":
        limits = (-math.pi, math.pi)
    else:
        active = [s for s in range(len(thetas)) if pyo.value(m.a[s]) > 0.5]
        limits = (thetas[min(active)], thetas[max(active)])
    n = model.n_free
    where = f"loop persists for θ in [{math.degrees(limits[0]):.1f}°, {math.degrees(limits[1]):.1f}°]"
    if options.mode == "limits":
        where += ", closed by caps at both ends"
    else:
        where += " (fence)"
    reason = (
        f"{n} finger(s) satisfy the sufficient caging conditions: loop through slots "
        f"{[e[0] for e in loop]}, {where}"
    )
    if res.timed_out:
        reason += f"; objective not proven optimal within {options.solver.time_limit:g} s (gap {res.gap})"
    return CageSolution(
        "found",
        reason,
        slots[:n].copy(),
        slots=slots,
        loop=tuple(loop),
        witnesses=np.array(wit),
        limits=limits,
        thetas=thetas,
        solve=res,
        options=options,
        order=order,
    )


def _infeasible_reason(model: _Model, o: CageOptions) -> str:
    n = model.n_free
    what = [f"{n} free finger(s)"]
    if len(model.fixed):
        what.append(f"{len(model.fixed)} fixed finger(s)")
    what.append(f"{o.n_slices} slices, mode {o.mode}")
    what.append(f"workspace ±{o.workspace_half_width:g} m")
    if o.jaw_pairs:
        what.append(f"jaw opening in [{o.jaw_opening[0]:g}, {o.jaw_opening[1]:g}] m")
    hint = ""
    if model.slots < 2:
        hint = " (a single C-obstacle is simply connected and cannot enclose the object)"
    elif o.jaw_pairs and o.jaw_opening[0] > o.jaw_opening[1]:
        hint = " (contradictory jaw limits: minimum opening exceeds maximum)"
    return (
        "not cageable under these constraints: no placement satisfies the sufficient caging conditions ("
        + ", ".join(what)
        + ")"
        + hint
    )


def synthesize_cage(shape: Shape, n_fingers: int, options: CageOptions = CageOptions()) -> CageSolution:
    """Search finger positions caging ``shape`` at the nominal pose; never raises for infeasible requests.

    ``n_fingers`` free point fingers (plus ``options.fixed_fingers``). Returns a :class:`CageSolution`;
    use :meth:`CageSolution.require_found` to turn a failure into :class:`InfeasibleError`.
    """
    if not isinstance(n_fingers, (int, np.integer)) or n_fingers < 0:
        raise ValueError(f"n_fingers must be a non-negative integer, got {n_fingers!r}")
    n = int(n_fingers)
    order = tuple(range(n))
    if options.strategy == "full" or options.loop_parts is not None or len(shape.parts) == 1:
        return _solve_model(build_cage_model(shape, n, options), options, order)
    # portfolio: first a loop through the largest convex part only (a sound restriction, much easier
    # to solve), then the full model with the remaining time
    t0 = time.perf_counter()
    largest = int(np.argmax([Polygon(p).area for p in shape.parts]))
    budget = options.solver.time_limit
    first = replace(
        options,
        loop_parts=(largest,),
        solver=replace(options.solver, time_limit=max(budget * PORTFOLIO_FIRST_SHARE, 0.1)),
    )
    sol = _solve_model(build_cage_model(shape, n, first), first, order)
    spent = time.perf_counter() - t0
    if sol.found or (sol.status == "infeasible" and sol.solve is None):
        return replace(
            sol, options=options, reason=sol.reason + f" (loop restricted to the largest part {largest})"
        )
    rest = replace(options, solver=replace(options.solver, time_limit=max(budget - spent, 0.1)))
    full = _solve_model(build_cage_model(shape, n, rest), rest, order)
    if full.solve is not None and sol.solve is not None:  # report the time of both stages
        full = replace(
            full,
            solve=replace(
                full.solve,
                solve_seconds=full.solve.solve_seconds + sol.solve.solve_seconds,
                build_seconds=full.solve.build_seconds + sol.solve.build_seconds,
            ),
        )
    return replace(full, options=options)


def _solve_model(model: _Model, options: CageOptions, order: tuple[int, ...]) -> CageSolution:
    if model.contradiction:
        return CageSolution(
            "infeasible",
            f"not cageable under these constraints: {model.contradiction}",
            None,
            options=options,
            thetas=tuple(float(t) for t in model.geo.thetas),
            order=order,
        )
    res = solve(model.m, options.solver, build_seconds=model.build_seconds)
    return _read(model, res, options, order)


def _cyclic_orders(n: int) -> list[tuple[int, ...]]:
    """Distinct cyclic orders of n items (first fixed, reversal identified)."""
    if n <= 2:
        return [tuple(range(n))]
    out = []
    for perm in itertools.permutations(range(1, n)):
        if perm[0] < perm[-1]:
            out.append((0, *perm))
    return out


def check_cage_mip(
    shape: Shape, fingers: Any, options: CageOptions = CageOptions(), max_orders: int = 12
) -> CageSolution:
    """Verification mode: do the fixed ``fingers`` (N, 2) satisfy the model's sufficient caging conditions?

    Fingers are first ordered by angle about the object centroid; if that cyclic order fails, the other
    cyclic orders are tried (up to ``max_orders``). Status "found" means accepted, "infeasible" rejected.
    Fingers inside the object (or its dilation for disk fingers) are rejected with that reason.
    """
    pts = np.asarray(fingers, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise ValueError(f"fingers must be a finite (N, 2) array, got shape {pts.shape}")
    np_shape = dilated_shape(shape, options.finger_radius) if options.finger_radius > 0 else shape
    inside = [k for k, p in enumerate(pts) if point_in_object(np_shape, (0, 0, 0), p, tol=-1e-9)]
    w = options.workspace_half_width
    if inside:
        return CageSolution(
            "infeasible",
            f"finger(s) {inside} penetrate the object at the nominal pose",
            None,
            options=options,
        )
    if np.any(np.abs(pts) > w + 1e-12):
        return CageSolution(
            "infeasible", f"finger(s) outside the workspace box ±{w:g} m", None, options=options
        )
    base = np.argsort(np.arctan2(pts[:, 1], pts[:, 0]), kind="stable")
    opts = replace(options, symmetry_breaking=False, objective="none")
    last: CageSolution | None = None
    t0 = time.perf_counter()
    for order in _cyclic_orders(len(pts))[:max_orders]:
        idx = base[list(order)]
        model = build_cage_model(shape, len(pts), opts, fixed_free=pts[idx])
        sol = _solve_model(model, opts, tuple(int(i) for i in idx))
        if sol.found:
            return replace(sol, fingers=pts.copy())
        last = sol
        if sol.status in ("error", "timed_out"):
            return sol
    assert last is not None
    reason = last.reason
    if last.status == "infeasible":
        reason = (
            f"rejected after {min(len(_cyclic_orders(len(pts))), max_orders)} cyclic order(s) in "
            f"{time.perf_counter() - t0:.2f} s: " + reason
        )
    return replace(last, reason=reason)

"""A sound sufficient condition for wedge-freedom of a plan (issue #4): a viability (Nagumo/MFCQ) proof.

The verifier (:func:`certifier.verify.verify_plan`) proves that the object cannot escape and that the
reachable set shrinks to the goal, in the sensorless model where the object may be anywhere in its
free component at every instant. It does not prove that rigid fingers can *execute* the plan: a
WEDGE is a reachable pose at an instant t < T from which no collision-free continuation exists.
This module proves the absence of wedges from the verifier's own reachable sets
(:class:`certifier.verify.plan.ReachRecord`, one per motion window). It never changes a verdict of
the verifier; :func:`prove_wedge_free` returns its own :class:`PropertyResult`.

Notation. Pose q = (x, y, θ), plan time t = segment index + s (s in [0, 1] on each straight segment,
so finger i moves with the constant velocity ṗ_i = w[k+1, i] − w[k, i] on segment k). Constraint
k = (finger i, convex part P of the shape): g_k(q, t) = dist(u, P) − r with the body-frame finger
u = R(θ)ᵀ(p_i(t) − x). A pose is free when every g_k >= 0 (disk fingers, r > 0).

1. Derivative. Where dist(u, P) > 0, g_k is C¹ with ∇d(u) = n_b (unit vector from the nearest point
   of P to u) and, for a velocity v = (v_xy, v_θ) of the object (per unit t),
   ``D_k(q, t; v) = N·(ṗ_i − v_xy) − τ v_θ``, N = R(θ) n_b (world normal), τ = u × n_b
   (= c × n_b for the nearest point c = u − d n_b; × the planar cross product). On a segment this
   is the right derivative of t ↦ g_k(q + (t − t0) v, t).

2. Viability argument. Suppose every reachable free (q, t) with t < T admits a v with |v| <= V
   (V fixed) and D_k(q, t; v) > 0 for every k with g_k(q, t) = 0, using the finger velocities of the
   segment that contains [t, t + ε). Then the straight motion q + (t' − t) v is collision-free on
   some [t, t + ε): the active g_k start at 0 with a positive right derivative, the others are
   positive and continuous. Every pose of a collision-free motion from a reachable pose is
   reachable, so the condition holds again along it. Let t* be the supremum of the times to which a
   collision-free V-Lipschitz continuation from (q0, t0) exists. Continuations on [t0, t_n], t_n → t*,
   are equi-Lipschitz and bounded; by Arzelà–Ascoli a subsequence converges uniformly, and the limit
   is collision-free on [t0, t*] (the free set is closed). If t* < T the local step extends it past
   t*, a contradiction. So from every reachable pose a collision-free continuation to T exists: no
   wedge. No uniform step size is needed.

3. Robust cell check (every window except the final approach). A window record gives, for the whole
   time span of the window, orientation intervals [θc − δ, θc + δ] and translation polygons holding
   every reachable pose. We cover them by cells: θ sub-interval × axis-parallel box (centre xc,
   half-diagonal r_x, clipped to the polygon) × time piece [s_a, s_b] inside one segment (finger i on
   the segment from p_i(s_a) to p_i(s_b): within r_p,i of the midpoint pc_i). For every u of the cell,
   ``|u − u0| <= ρ = r_p,i + r_x + δ |pc_i − xc|`` with u0 = R(θc)ᵀ(pc_i − xc), because
   |R(a) − R(b)| <= |a − b|. Since dist is 1-Lipschitz, g_k lies in [d0 − ρ − r, d0 + ρ − r], d0 =
   dist(u0, P): constraint k is *possibly active* iff this interval contains 0 (if it lies below 0
   the cell holds no free pose at all). For a possibly active k with d0 > 0 and any u of the cell
   with g_k = 0 (dist(u, P) = r): the map u ↦ u − π_P(u) is 1-Lipschitz (I − π of a convex set is
   firmly non-expansive) and z ↦ z/|z| is (1/m)-Lipschitz on |z| >= m (m z/|z| is the projection onto
   the disk of radius m), so ``|n_b − n0| <= ε_n = ρ / min(r, d0)`` (n0 the unit normal at u0). Hence
   ``|N − N0| <= e_N = ε_n + δ`` (N0 = R(θc) n0) and ``|τ − τ0| <= e_τ = ρ + |u0| ε_n``
   (τ0 = u0 × n0). For a fixed v, every such contact therefore satisfies
   ``D_k >= L_k(v) = N0·(ṗ_i − v_xy) − e_N |ṗ_i − v_xy| − τ0 v_θ − e_τ |v_θ|``.
   A small LP (HiGHS, |·|₂ <= |·|₁ linearised) proposes a v with all L_k > 0 for the possibly
   active k; the proof rests only on re-evaluating min_k L_k(v) > 0 in floating point with a
   relative safety margin (every radius above is also inflated for rounding). A cell with no
   possibly active constraint, or whose fingers do not move, is trivially fine (v = 0). Cells that
   fail are split (time, box or θ, whichever contributes most to ρ) down to a resolution limit.
   V in item 2 is the largest |v| accepted over the finitely many cells.

3b. Exclusion of simultaneous contact. If no v exists for the possibly active set B of a cell, take
   λ >= 0 (NNLS) nearly balancing B's nominal wrenches and bound Σ λ_k g_k over the cell with the
   mean-value form g(z) = g(z0) + ∇g(ξ)·(z − z0) (z = (x, y, θ, s), z0 the cell centre, ∇_xy g = −N,
   ∂_θ g = −τ, ∂_s g = N·ṗ, N and τ enclosed at *every* point of the cell with
   |n_b − n0| <= ρ / (d0 − ρ), or exactly in a facet slab; g is C¹ on the cell since dist >= d0 − ρ
   > 0 there). If Σ λ g > 0 on the whole cell, the constraints of supp λ are never all active there,
   so every point's active set misses some k in supp λ, and it suffices that every B − {k} is
   discharged (recursively: LP or exclusion).

Partial result. If every window up to the start t₁ of the first undischarged window is discharged,
item 2 with T replaced by t₁ proves that every reachable pose before t₁ can be continued
collision-free up to t₁; the UNKNOWN result reports t₁ (``proved_until``) and the finger travel left.

4. Final approach. Near (goal, T) the goal contacts are all possibly active and positively
   dependent by design (form closure), so no v exists for the whole set. Let G be the goal contacts
   (|g_k(goal, T)| <= 1e-9) and X0 = goal ± (h_xy, h_xy, h_θ) × last-segment s in [1 − h_s, 1 + h_s]
   (the last segment's lines extended past s = 1). For every 4-subset S of G, the interval Krawczyk
   operator K(X0) = z̃ − Y F(z̃) + (I − Y J(X0))(X0 − z̃) of F = (g_k)_{k in S} in the unknowns
   (x, y, θ, s) (z̃ = (goal, 1), Y ≈ J(z̃)⁻¹, J(X0) enclosed with the bounds of item 3 taken over all
   of X0, where |n_b − n0| <= ρ / (d0 − ρ)) is evaluated; K(X0) ⊂ int X0 proves that S is
   simultaneously active at exactly one point of X0, inside K(X0) (Krawczyk/Moore; Rump). S is
   *certified* when the s-range of K(X0) starts at s_lo >= 1 − gap with a finger travel
   (1 − s_lo)·max|ṗ| <= ``end_tolerance``: then the constraints of S are never all active at an
   instant of X0 before T − gap. A failing cell inside X0 is then discharged when every subset B of
   its possibly active set either contains a certified S (B cannot be the active set before
   T − gap) or admits a v (item 3's LP restricted to B). ``end_tolerance`` is a stated modelling
   tolerance of the same kind as the verifier's goal penetration tolerance (1e-9 m): the goal
   contacts are zero only to floating-point accuracy, so the instant of the four-contact grasp is
   known only to within gap; the proved statement is "no wedge at any t < T − gap" and the result
   details report gap. With end_tolerance = 0 a plan whose grasp instant is not proved >= T is
   UNKNOWN.

5. Sliding final grasp (:meth:`_Prover.prepare_sliding`). When the plan ends with goal contacts
   that are facet contacts whose fingers never move outward and whose goal clearances are > 0 in
   exact rational arithmetic, a second-order (Taylor) bound and the form-closure margin show, for
   sub-intervals of the last segment's s and pose radii ρ, that the goal contacts are never all
   active at once at any pose within ρ of the goal (scaled by r_c in θ). A cell inside such a
   neighbourhood is then discharged by the proper subsets (item 3b's recursion). If any goal
   clearance is <= 0 in exact arithmetic (a crushing grasp at the 1e-17 m scale) the step does not
   apply. With ``stop_at_first=False`` the result also reports ``proved_after``: every window after
   the last undischarged one is discharged, so item 2 started there proves that every reachable pose
   at or after that instant can be continued collision-free to T.

Verdicts. CERTIFIED only when every cell of every window is discharged. UNKNOWN names the first
window / cell / possibly active contacts that could not be discharged. This checker never returns
REFUTED (it does not construct jams; the trajectory cross-check does).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import box as shapely_box

from certifier.geometry import Shape
from certifier.geometry.primitives import edge_vectors, rotation, unit_normals
from certifier.lp import highs
from certifier.verify.cspace import slice_center
from certifier.verify.plan import ReachRecord, as_waypoints, plan_point, verify_plan
from certifier.verify.types import PropertyResult, Verdict, VerifierConfig

_REL = 1e-9  # relative inflation of every enclosure radius (rounding)
_ABS = 1e-12  # absolute inflation (metres / radians) of every enclosure radius (rounding)
#: Candidate pose radii ρ (metres, scaled pose) of the sliding-grasp neighbourhood, largest first.
_SLIDING_RADII = tuple(1e-3 * 0.8**k for k in range(32))


@dataclass(frozen=True)
class WedgeConfig:
    """Resolution and budgets of :func:`prove_wedge_free` (SI units)."""

    #: Most splits of one window cell (time, box or θ bisections) before it counts as undischarged.
    max_depth: int = 18
    #: Object speed bound V (per unit segment parameter) as a multiple of the fastest finger's speed.
    speed_factor: float = 50.0
    #: Largest ε_n (normal enclosure) accepted before a cell is split instead of solved.
    max_normal_error: float = 0.5
    #: Final-approach box X0 candidates: (h_xy metres, h_θ radians, h_s finger travel metres).
    final_boxes: tuple[tuple[float, float, float], ...] = (
        (1e-3, 0.02, 2e-3),
        (5e-4, 0.01, 1e-3),
        (2e-4, 4e-3, 4e-4),
        (1e-4, 2e-3, 2e-4),
        (4e-5, 8e-4, 8e-5),
    )
    #: Largest finger travel (metres) before T in which a certified four-contact set may close.
    end_tolerance: float = 0.0
    #: Goal contacts: constraints with |g(goal, T)| at most this (metres).
    goal_contact_tol: float = 1e-9
    #: Use the sliding-grasp exclusion (item 5) where it applies (exact positive goal clearances).
    sliding: bool = True
    #: Stop at the first undischarged cell (False: record every failing window).
    stop_at_first: bool = True
    #: Most cells examined in total before giving up (UNKNOWN).
    max_cells: int = 3_000_000
    #: Wall-clock budget (seconds) before giving up (UNKNOWN).
    max_seconds: float = 3600.0


@dataclass(frozen=True)
class _Con:
    finger: int
    part: int
    verts: np.ndarray  # (m, 2) CCW
    normals: np.ndarray  # (m, 2) outward unit edge normals
    offsets: np.ndarray  # (m,)
    edges: np.ndarray  # (m, 2) edge vectors
    lengths: np.ndarray  # (m,)
    centre: np.ndarray  # (2,) vertex mean
    reach: float  # largest distance from centre to a vertex


def _constraints(shape: Shape, n_fingers: int) -> list[_Con]:
    out = []
    for i in range(n_fingers):
        for j, part in enumerate(shape.parts):
            v = np.asarray(part, dtype=float)
            e = edge_vectors(v)
            nrm = unit_normals(e)
            ctr = v.mean(axis=0)
            out.append(
                _Con(
                    i,
                    j,
                    v,
                    nrm,
                    np.einsum("ij,ij->i", nrm, v),
                    e,
                    np.linalg.norm(e, axis=1),
                    ctr,
                    float(np.max(np.linalg.norm(v - ctr, axis=1))),
                )
            )
    return out


def _closest(u: np.ndarray, con: _Con) -> tuple[float, np.ndarray]:
    """(distance, nearest point) of body-frame point u to the convex part (0 and u when inside)."""
    v = con.verts
    if np.all(con.normals @ u <= con.offsets):
        return 0.0, u.copy()
    e = con.edges
    lam = np.clip(((u[None] - v) * e).sum(axis=1) / (con.lengths * con.lengths), 0.0, 1.0)
    pts = v + lam[:, None] * e
    d = np.linalg.norm(pts - u[None], axis=1)
    k = int(np.argmin(d))
    return float(d[k]), pts[k]


def _facet_of(u0: np.ndarray, rho: float, con: _Con) -> int | None:
    """A facet whose outer slab contains the whole disk |u − u0| <= rho, or None.

    Every point u = c + λ n_f (c in the facet, λ >= 0) of a convex polygon's facet slab has its
    nearest point c on that facet, so there n_b = n_f exactly and τ = u × n_f.
    """
    v = con.verts
    L = con.lengths
    tang = ((u0[None] - v) * con.edges).sum(axis=1) / L
    norm = con.normals @ u0 - con.offsets
    m = rho * (1 + _REL) + _ABS
    ok = np.nonzero((tang >= m) & (tang <= L - m) & (norm >= m))[0]
    return int(ok[0]) if len(ok) else None


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass
class _Row:
    """One possibly active contact's enclosed derivative: D >= N0·(ṗ − v) − eN|ṗ − v| − τ0 vθ − eτ|vθ|."""

    con: int
    N0: np.ndarray
    eN: float
    tau0: float
    etau: float
    pdot: np.ndarray
    #: g at the cell centre, and the gradient enclosure radii valid at *every* point of the cell
    #: (|n_b − n0| <= ρ / (d0 − ρ); None when d0 <= ρ), for the mean-value exclusion test.
    g0: float = 0.0
    eN_all: float | None = None
    etau_all: float | None = None


def _robust_lower(rows: Sequence[_Row], v: np.ndarray) -> np.ndarray:
    out = []
    for rw in rows:
        rel = rw.pdot - v[:2]
        out.append(
            float(rw.N0 @ rel)
            - rw.eN * float(np.hypot(rel[0], rel[1]))
            - rw.tau0 * v[2]
            - rw.etau * abs(v[2])
        )
    return np.array(out)


def _accept(rows: Sequence[_Row], v: np.ndarray, speed: float, rc: float) -> bool:
    """The proof step: every enclosed derivative is positive at v, with a rounding margin."""
    if not rows:
        return True
    low = _robust_lower(rows, v)
    scale = speed + float(np.hypot(v[0], v[1])) + abs(v[2]) * rc
    return bool(np.all(low > 1e-9 * scale + 1e-15))


def _solve_lp(rows: Sequence[_Row], speed: float, rc: float) -> np.ndarray | None:
    """A candidate v maximising the smallest linearised lower bound (|·|₂ <= |·|₁), or None."""
    import highspy

    V = speed
    W = V / rc
    k = len(rows)
    # columns: vx, vy, vt, b, m, ax_1, ay_1, ..., ax_k, ay_k   (scaled: v = V v', vt = W vt')
    ncol = 5 + 2 * k
    cost = np.zeros(ncol)
    cost[4] = -1.0
    lo = np.full(ncol, 0.0)
    hi = np.full(ncol, highspy.kHighsInf)
    lo[:3], hi[:3] = -1.0, 1.0
    lo[4], hi[4] = -highspy.kHighsInf, 1.0
    A, rlo, rhi = [], [], []

    def row(coefs: dict[int, float], low: float, high: float) -> None:
        A.append(coefs)
        rlo.append(low)
        rhi.append(high)

    row({3: 1.0, 2: -1.0}, 0.0, highspy.kHighsInf)  # b >= vt
    row({3: 1.0, 2: 1.0}, 0.0, highspy.kHighsInf)  # b >= -vt
    for idx, rw in enumerate(rows):
        ax, ay = 5 + 2 * idx, 6 + 2 * idx
        p = rw.pdot / V
        row({ax: 1.0, 0: 1.0}, p[0], highspy.kHighsInf)  # ax >= p_x - vx
        row({ax: 1.0, 0: -1.0}, -p[0], highspy.kHighsInf)  # ax >= vx - p_x
        row({ay: 1.0, 1: 1.0}, p[1], highspy.kHighsInf)
        row({ay: 1.0, 1: -1.0}, -p[1], highspy.kHighsInf)
        # N0·p − N0·v − eN(ax+ay) − (τ0/rc) vt − (eτ/rc) b − m >= 0
        row(
            {0: -rw.N0[0], 1: -rw.N0[1], ax: -rw.eN, ay: -rw.eN, 2: -rw.tau0 / rc, 3: -rw.etau / rc, 4: -1.0},
            -float(rw.N0 @ p),
            highspy.kHighsInf,
        )
    h = highs()
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = ncol, len(A)
    lp.col_cost_, lp.col_lower_, lp.col_upper_ = cost, lo, hi
    lp.row_lower_, lp.row_upper_ = np.array(rlo), np.array(rhi)
    starts, index, value = [], [], []
    cols: list[list[tuple[int, float]]] = [[] for _ in range(ncol)]
    for r_i, coefs in enumerate(A):
        for c_i, val in coefs.items():
            cols[c_i].append((r_i, val))
    for c in cols:
        starts.append(len(index))
        for r_i, val in c:
            index.append(r_i)
            value.append(val)
    starts.append(len(index))
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.array(starts, dtype=np.int32)
    lp.a_matrix_.index_ = np.array(index, dtype=np.int32)
    lp.a_matrix_.value_ = np.array(value)
    h.passModel(lp)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    x = np.array(h.getSolution().col_value)
    if x[4] <= 0:
        return None
    return np.array([x[0] * V, x[1] * V, x[2] * W])


@dataclass
class _Cell:
    theta: float  # centre
    dtheta: float  # half-width
    box: tuple[float, float, float, float]
    seg: int
    sa: float
    sb: float
    depth: int
    v_hint: np.ndarray | None = None


@dataclass
class _Stats:
    cells: int = 0
    lps: int = 0
    trivial: int = 0
    solved: int = 0
    vacuous: int = 0
    final_cells: int = 0
    excluded: int = 0
    sliding: int = 0
    windows: int = 0
    failures: list[dict[str, Any]] = field(default_factory=list)


class _Prover:
    def __init__(self, shape: Shape, w: np.ndarray, r: float, config: WedgeConfig) -> None:
        if not r > 0:
            raise ValueError("prove_wedge_free needs disk fingers (finger_radius > 0)")
        self.shape, self.w, self.r, self.cfg = shape, w, r, config
        self.cons = _constraints(shape, w.shape[1])
        self.rc = float(shape.circumradius)
        self.T = len(w) - 1
        speeds = np.linalg.norm(np.diff(w, axis=0), axis=2) if len(w) > 1 else np.zeros((1, 1))
        self.seg_speed = speeds.max(axis=1) if len(w) > 1 else np.zeros(1)
        self.stats = _Stats()
        self.final: dict[str, Any] | None = None
        self._last_v: np.ndarray | None = None
        self.sliding: dict[str, Any] | None = None
        self.t_start = time.perf_counter()

    # ---------------------------------------------------------------- enclosures
    def _rows(self, cell: _Cell, theta: float | None = None) -> tuple[str, list[_Row], float]:
        """('vacuous'|'coarse'|'ok', possibly active rows, largest ε_n) for a cell."""
        th, dth = cell.theta, cell.dtheta
        x0, y0, x1, y1 = cell.box
        xc = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        rx = 0.5 * math.hypot(x1 - x0, y1 - y0)
        pa, pb = plan_point(self.w, cell.seg, cell.sa), plan_point(self.w, cell.seg, cell.sb)
        pc, rp = (pa + pb) / 2, np.linalg.norm(pb - pa, axis=1) / 2
        pdot = self.w[cell.seg + 1] - self.w[cell.seg]
        Rt = rotation(th)
        rows, worst = [], 0.0
        coarse = False
        for k, con in enumerate(self.cons):
            i = con.finger
            rel = pc[i] - xc
            u0 = Rt.T @ rel
            rho = (rp[i] + rx + dth * math.hypot(rel[0], rel[1])) * (1 + _REL) + _ABS
            far = math.hypot(u0[0] - con.centre[0], u0[1] - con.centre[1]) - con.reach
            if far - rho - self.r > 1e-9:  # dist(u0, P) >= far: surely inactive
                continue
            d0, c0 = _closest(u0, con)
            if d0 - rho - self.r > 0:
                continue
            if d0 + rho - self.r < 0:
                return "vacuous", [], 0.0
            if d0 <= 0:
                coarse = True
                continue
            eps = rho / min(self.r, d0) * (1 + _REL) + _ABS
            worst = max(worst, eps)
            if eps > self.cfg.max_normal_error:
                coarse = True
                continue
            n0 = (u0 - c0) / d0
            e_n, e_t = eps, rho + float(np.hypot(*u0)) * eps
            e_all = rho / (d0 - rho) * (1 + _REL) + _ABS if d0 > rho else None
            ea_n, ea_t = e_all, None if e_all is None else rho + math.hypot(u0[0], u0[1]) * e_all
            f = _facet_of(u0, rho, con)
            if f is not None:  # the whole disk |u - u0| <= rho projects into one facet's interior
                n0, e_n, e_t = con.normals[f], 0.0, rho
                ea_n, ea_t = 0.0, rho
            rows.append(
                _Row(
                    k,
                    Rt @ n0,
                    (e_n + dth) * (1 + _REL) + _ABS,
                    _cross(u0, n0),
                    e_t * (1 + _REL) + _ABS,
                    pdot[i],
                    d0 - self.r,
                    None if ea_n is None else (ea_n + dth) * (1 + _REL) + _ABS,
                    None if ea_t is None else ea_t * (1 + _REL) + _ABS,
                )
            )
        return ("coarse" if coarse else "ok"), rows, worst

    def _find_v(self, rows: list[_Row], seg: int, hint: np.ndarray | None) -> np.ndarray | None:
        speed = max(float(self.seg_speed[seg]), 1e-9)
        V = self.cfg.speed_factor * speed
        cands = [np.zeros(3)]
        if hint is not None:
            cands.insert(0, hint)
        if self._last_v is not None:
            cands.append(self._last_v)
        A = np.array([[rw.N0[0], rw.N0[1], rw.tau0] for rw in rows])
        b = np.array([float(rw.N0 @ rw.pdot) for rw in rows])
        for target in (0.5, 0.2):
            sol = np.linalg.lstsq(A, b - target * speed, rcond=None)[0]
            if np.all(np.isfinite(sol)):
                cands.append(sol)
        for v in cands:
            if _accept(rows, v, speed, self.rc):
                self._last_v = v
                return v
        self.stats.lps += 1
        v = _solve_lp(rows, V, self.rc)
        if v is not None and _accept(rows, v, speed, self.rc):
            self._last_v = v
            return v
        return None

    # ---------------------------------------------------------------- one cell
    def _split(self, cell: _Cell, poly: shapely.Geometry) -> list[_Cell]:
        x0, y0, x1, y1 = cell.box
        pa, pb = plan_point(self.w, cell.seg, cell.sa), plan_point(self.w, cell.seg, cell.sb)
        rp = float(np.max(np.linalg.norm(pb - pa, axis=1))) / 2
        rx = 0.5 * math.hypot(x1 - x0, y1 - y0)
        xc = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        pc = (pa + pb) / 2
        rth = cell.dtheta * float(np.max(np.linalg.norm(pc - xc[None], axis=1)))
        d = cell.depth + 1
        hint = cell.v_hint
        if rp >= rx and rp >= rth:
            sm = (cell.sa + cell.sb) / 2
            return [
                _Cell(cell.theta, cell.dtheta, cell.box, cell.seg, cell.sa, sm, d, hint),
                _Cell(cell.theta, cell.dtheta, cell.box, cell.seg, sm, cell.sb, d, hint),
            ]
        if rth > rx:
            h = cell.dtheta / 2
            return [
                _Cell(cell.theta - h, h, cell.box, cell.seg, cell.sa, cell.sb, d, hint),
                _Cell(cell.theta + h, h, cell.box, cell.seg, cell.sa, cell.sb, d, hint),
            ]
        out = []
        if x1 - x0 >= y1 - y0:
            xm = (x0 + x1) / 2
            boxes = [(x0, y0, xm, y1), (xm, y0, x1, y1)]
        else:
            ym = (y0 + y1) / 2
            boxes = [(x0, y0, x1, ym), (x0, ym, x1, y1)]
        for b in boxes:
            piece = poly.intersection(shapely_box(*b))
            if piece.is_empty:
                continue
            bx = piece.bounds
            out.append(_Cell(cell.theta, cell.dtheta, bx, cell.seg, cell.sa, cell.sb, d, hint))
        return out

    def _in_final(self, cell: _Cell) -> tuple[float, float, float] | None:
        if self.final is None or cell.seg != self.T - 1:
            return None
        g = self.final["goal"]
        hs = self.final["h_s"]
        x0, y0, x1, y1 = cell.box
        if (
            cell.sa >= 1 - hs
            and max(abs(x0 - g[0]), abs(x1 - g[0])) <= self.final["h_xy"]
            and max(abs(y0 - g[1]), abs(y1 - g[1])) <= self.final["h_xy"]
            and abs(cell.theta - g[2]) + cell.dtheta <= self.final["h_th"]
        ):
            return self.final["h_xy"], self.final["h_th"], hs
        return None

    def _final_ok(self, cell: _Cell, rows: list[_Row]) -> bool:
        """Item 4: every subset of the possibly active set admits a v or holds a certified 4-subset."""
        certified = self.final["certified"]
        ids = [rw.con for rw in rows]
        memo: dict[frozenset, bool] = {}

        def ok(sub: frozenset) -> bool:
            if sub in memo:
                return memo[sub]
            if any(s <= sub for s in certified):
                res = all(ok(sub - {c}) for c in sub)
            else:
                res = self._find_v([rw for rw in rows if rw.con in sub], cell.seg, None) is not None
            memo[sub] = res
            return res

        self.stats.final_cells += 1
        return ok(frozenset(ids))

    def check_cell(self, root: _Cell, poly: shapely.Geometry) -> _Cell | None:
        """Discharge a cell by splitting; returns an undischarged leaf or None."""
        stack = [root]
        while stack:
            cell = stack.pop()
            self.stats.cells += 1
            if (
                self.stats.cells > self.cfg.max_cells
                or time.perf_counter() - self.t_start > self.cfg.max_seconds
            ):
                return cell
            if not np.any(self.w[cell.seg + 1] != self.w[cell.seg]):
                self.stats.trivial += 1  # fingers at rest on this segment: the object may stay still
                continue
            status, rows, _ = self._rows(cell)
            if status == "vacuous":
                self.stats.vacuous += 1
                continue
            if status == "ok":
                if not rows:
                    self.stats.trivial += 1
                    continue
                v = self._find_v(rows, cell.seg, cell.v_hint)
                if v is not None:
                    self.stats.solved += 1
                    continue
                if self._exclusion_ok(cell, rows):
                    self.stats.excluded += 1
                    continue
                if self._in_final(cell) is not None and self._final_ok(cell, rows):
                    continue
            if cell.depth >= self.cfg.max_depth:
                return cell
            kids = self._split(cell, poly)
            for kid in kids:
                kid.v_hint = None
            stack.extend(kids)
        return None

    def _never_all_active(self, cell: _Cell, rows: list[_Row], lam: np.ndarray) -> bool:
        """Mean-value test: Σ λ_k g_k > 0 on the whole cell, so the rows are never all active at once.

        g_k(z) = g_k(z0) + ∇g_k(ξ)·(z − z0) with ∇_xy g = −N, ∂_θ g = −τ, ∂_s g = N·ṗ, and N, τ
        enclosed at every point of the cell (``eN_all``, ``etau_all``); z0 is the cell centre.
        """
        if any(rw.eN_all is None for rw in rows):
            return False
        x0, y0, x1, y1 = cell.box
        hx, hy, ht, hs = (x1 - x0) / 2, (y1 - y0) / 2, cell.dtheta, (cell.sb - cell.sa) / 2
        G0 = sum(lk * rw.g0 for lk, rw in zip(lam, rows, strict=True))
        Nsum = sum(lk * rw.N0 for lk, rw in zip(lam, rows, strict=True))
        tsum = sum(lk * rw.tau0 for lk, rw in zip(lam, rows, strict=True))
        dsum = sum(lk * float(rw.N0 @ rw.pdot) for lk, rw in zip(lam, rows, strict=True))
        eN = sum(lk * rw.eN_all for lk, rw in zip(lam, rows, strict=True))
        et = sum(lk * rw.etau_all for lk, rw in zip(lam, rows, strict=True))
        ed = sum(lk * rw.eN_all * math.hypot(*rw.pdot) for lk, rw in zip(lam, rows, strict=True))
        bound = (
            (abs(Nsum[0]) + eN) * hx
            + (abs(Nsum[1]) + eN) * hy
            + (abs(tsum) + et) * ht
            + (abs(dsum) + ed) * hs
        )
        scale = sum(lam) * (abs(rows[0].g0) + self.r)
        return bool(G0 - bound * (1 + 1e-9) > 1e-12 * scale + 1e-15)

    def _exclusion_ok(self, cell: _Cell, rows: list[_Row]) -> bool:
        """Every point of the cell has an escape velocity for its own active set.

        ok(B): every point whose active set lies in B has a v. True if the LP for B succeeds; else,
        with λ >= 0 (nearly) balancing B's nominal wrenches, if Σ λ_k g_k > 0 on the cell then
        supp(λ) is never all active, so ok(B) follows from ok(B − {k}) for every k in supp(λ).
        """
        from scipy.optimize import nnls

        memo: dict[frozenset, bool] = {}
        budget = [64]
        slide = self._in_sliding(cell)
        used = [False]

        def ok(sub: frozenset) -> bool:
            if not sub:
                return True
            if sub in memo:
                return memo[sub]
            budget[0] -= 1
            if budget[0] < 0:
                return False
            if slide is not None and slide <= {rows[i].con for i in sub}:
                # item 5: the goal contacts are never all active here; drop one of them
                pos = [i for i in sub if rows[i].con in slide]
                used[0] = True
                res = all(ok(sub - {i}) for i in pos)
                memo[sub] = res
                return res
            rs = [rows[i] for i in sorted(sub)]
            if len(sub) < len(rows) and self._find_v(rs, cell.seg, None) is not None:
                memo[sub] = True
                return True
            A = np.array([[rw.N0[0], rw.N0[1], rw.tau0 / self.rc] for rw in rs]).T
            big = 1e3
            lam, _ = nnls(np.vstack([A, big * np.ones(len(rs))]), np.r_[np.zeros(3), big])
            supp = [i for i, lk in zip(sorted(sub), lam, strict=True) if lk > 1e-12]
            res = False
            if supp and self._never_all_active(cell, [rows[i] for i in supp], lam[lam > 1e-12]):
                res = all(ok(sub - {i}) for i in supp)
            memo[sub] = res
            return res

        res = ok(frozenset(range(len(rows))))
        if res and used[0]:
            self.stats.sliding += 1
        return res

    # ---------------------------------------------------------------- sliding grasp (item 5)
    def _in_sliding(self, cell: _Cell) -> frozenset | None:
        """The goal contact set if the whole cell lies in the proved sliding neighbourhood, else None.

        The cell's time piece must be covered by proved sub-intervals of the last segment and all its
        poses must satisfy |(x, y, r_c θ)| <= the smallest ρ of those sub-intervals.
        """
        sl = self.sliding
        if sl is None or cell.seg != self.T - 1:
            return None
        pieces = sl["pieces"]
        n = len(pieces)
        j0, j1 = max(0, int(cell.sa * n) - 1), min(n - 1, int(cell.sb * n) + 1)
        rhos = [rho for lo, hi, rho in pieces[j0 : j1 + 1] if lo <= cell.sb and hi >= cell.sa]
        if not rhos or any(rho is None for rho in rhos):
            return None
        x0, y0, x1, y1 = cell.box
        mx = math.hypot(max(abs(x0), abs(x1)), max(abs(y0), abs(y1)))
        mt = (abs(cell.theta) + cell.dtheta) * self.rc
        if math.hypot(mx, mt) * (1 + _REL) + _ABS <= min(rhos):
            return sl["contacts"]
        return None

    def prepare_sliding(self, goal: np.ndarray, gc: list[int], pieces: int = 2048) -> dict[str, Any]:
        """Item 5: prove that the goal contacts are never all active near the goal late in the plan.

        Last segment, scaled pose d = (x, y, r_c θ) around the goal (0, 0, 0), m = |G| >= 4 goal
        contacts. Checked once for the plan, in exact rationals from the stored floats:

        * every goal contact k is a facet contact (finger in facet f's outer slab at T, margin 1 µm),
          its finger never moves outward, n_f·ṗ_i <= 0 with ṗ_i = w[T] − w[T−1] (exactly), and its
          goal clearance c_k(1) = dist − r is > 0 (exactly) and dist <= r + 1 µm; hence
          c_k(s) = g_k(goal, s) = c_k(1) − (1 − s) n_f·ṗ_i >= c_k(1) >= c_min > 0 on the segment
          (affine while the finger is in the slab), and c_k(s) <= c_k(1) + (1 − s)|n_f·ṗ_i|;
          c_min = min (dist² − r²)/(2r + 1 µm), c_k(1) <= (dist² − r²)/(2r) (rounded the safe way).

        Then for each of ``pieces`` sub-intervals J = [lo, hi] of s, the largest ρ of a short list
        passes, in floating point with relative margins 1e-9:

        * slab: the finger points at both ends of J (pose 0) lie in facet f's slab with margin
          ρ_u = ρ (1 + max|p| / r_c) >= |u(d, s) − p(s)| for |d| <= ρ (|R(θ)ᵀp − p| <= |θ||p|),
          so for every |d| <= ρ, s in J, g_k = (R(θ) n_f)·(p − x) − h_f − r exactly (convex slab);
        * Taylor: g_k(d, s) = c_k(s) − w_k(s)·d + e_k, w_k = (n_f, (p_i(s) × n_f) / r_c),
          |e_k| <= H |d|² / 2 with H = (max|p| + ρ)/r_c² + 1/r_c (norm of the Hessian in d);
        * form closure: λ >= 0, Σλ = 1, λ_min = min λ > 0 and |Σ λ_k w_k(s)| <= η on J (η includes
          the drift |ṗ_i| |s − s_c| / r_c of the torque entries); s_min(W(s)) >= s_min(W(s_c)) − |dw|.
          Then max_k w_k·d >= σ|d| with σ = λ_min s_min / √m − η: if the largest |w_k·d| is a
          negative entry −A (A >= s_min|d|/√m), −η|d| <= Σλ_k w_k·d <= −λ_min A + max(0, max_k w_k·d);
        * contradiction: ρ H <= σ; with c_max = max_k c_k(1) + (1 − lo)|n_f·ṗ_i| and
          d_max = 2 c_max / σ: c_min − η d_max − H d_max² / 2 > 0.

        Proof: at (d, s), s in J, |d| <= ρ, with every goal contact active, w_k·d = c_k(s) + e_k for
        all k, so σ|d| <= max_k w_k·d <= c_max + H|d|²/2 <= c_max + σ|d|/2 (|d| <= ρ <= σ/H), i.e.
        |d| <= d_max; then 0 = Σλ_k g_k >= c_min − η|d| − H|d|²/2 > 0, a contradiction. So the goal
        contacts are never all active there, and a cell inside is discharged by the proper subsets
        (:meth:`_exclusion_ok`). Returns the data, or a dict with the reason it does not apply.
        """
        from fractions import Fraction as Fr

        from scipy.optimize import nnls

        if self.T < 1 or len(gc) < 4 or np.any(np.asarray(goal) != 0.0):
            return {"applies": False, "reason": "needs >= 4 goal contacts at the goal pose (0, 0, 0)"}
        w = self.w
        pA, pB = w[-2], w[-1]
        pdot = pB - pA
        rc, r = self.rc, Fr(self.r)
        exact = {(f, q): sg for f, q, sg in exact_goal_clearances(self.shape, pB, self.r)}
        facets, c_top, vn_hi = [], [], []
        c_min = math.inf
        for k in gc:
            con = self.cons[k]
            i = con.finger
            if exact.get((i, con.part), 0) <= 0:
                return {"applies": False, "reason": f"{self._name(k)}: exact goal clearance not > 0"}
            f = _facet_of(pB[i], 1e-6, con)
            if f is None:
                return {"applies": False, "reason": f"{self._name(k)}: not a facet-interior contact"}
            a, b = con.verts[f], con.verts[(f + 1) % len(con.verts)]
            ex, ey = Fr(b[0]) - Fr(a[0]), Fr(b[1]) - Fr(a[1])
            e2 = ex * ex + ey * ey
            vx, vy = Fr(pB[i][0]) - Fr(pA[i][0]), Fr(pB[i][1]) - Fr(pA[i][1])  # exact ṗ_i
            out = ey * vx - ex * vy  # |e| n_f·ṗ_i, outward normal (ey, −ex) of a CCW polygon
            if out > 0:
                return {"applies": False, "reason": f"{self._name(k)}: the finger moves away from its facet"}
            cr = ey * (Fr(pB[i][0]) - Fr(a[0])) - ex * (Fr(pB[i][1]) - Fr(a[1]))  # |e| × signed distance
            d2 = cr * cr / e2
            if cr <= 0 or d2 - r * r <= 0 or d2 > (r + Fr(1, 10**6)) ** 2:
                return {"applies": False, "reason": f"{self._name(k)}: facet clearance not in (0, 1 µm]"}
            facets.append(f)
            # dist − r = (d2 − r²)/(dist + r), r < dist <= r + 1 µm
            c_min = min(c_min, float((d2 - r * r) / (2 * r + Fr(1, 10**6))) * (1 - 1e-9))
            c_top.append(float((d2 - r * r) / (2 * r)) * (1 + 1e-9))
            vn_hi.append(math.sqrt(float(out * out / e2)) * (1 + 1e-9))
        if not c_min > 0:
            return {"applies": False, "reason": "goal clearance lower bound not positive"}
        m = len(gc)
        edges = np.linspace(0.0, 1.0, pieces + 1)
        result: list[tuple[float, float, float | None]] = []
        worst_sigma, worst_eta = math.inf, 0.0
        for lo_s, hi_s in zip(edges[:-1], edges[1:], strict=True):
            ends = np.stack([pA + lo_s * pdot, pA + hi_s * pdot])
            pmax = float(np.max(np.linalg.norm(ends, axis=2)))
            sc, hs = (lo_s + hi_s) / 2, (hi_s - lo_s) / 2
            Wc = np.array(
                [
                    [*con.normals[f], _cross(pA[con.finger] + sc * pdot[con.finger], con.normals[f]) / rc]
                    for con, f in ((self.cons[k], f) for k, f in zip(gc, facets, strict=True))
                ]
            )
            dw = np.array([float(np.hypot(*pdot[self.cons[k].finger])) * hs / rc for k in gc])
            dw = dw * (1 + _REL) + _ABS
            big = 1e3
            lam, _ = nnls(np.vstack([Wc.T, big * np.ones(m)]), np.r_[np.zeros(3), big])
            lam = lam / lam.sum()
            lam_sum = float(np.sum(lam))
            lmin = float(lam.min())
            eta = float(np.linalg.norm(lam @ Wc)) * (1 + 1e-6) + 1e-14 + float(lam @ dw) * (1 + _REL)
            smin = float(np.linalg.svd(Wc, compute_uv=False)[-1])
            smin = smin * (1 - 1e-9) - 1e-14 - float(np.linalg.norm(dw)) * (1 + _REL)
            # σ >= (λ_min s_min/√m − η)/Σλ; Σλ = 1 up to rounding, covered by the 1e-9 margin
            sigma = (lmin * smin / math.sqrt(m) - eta) / lam_sum * (1 - 1e-9)
            c_max = max(ct + (1.0 - lo_s) * vn for ct, vn in zip(c_top, vn_hi, strict=True)) * (1 + _REL)
            got: float | None = None
            for rho in _SLIDING_RADII:
                if not (lmin > 1e-6 and sigma > 0):
                    break
                rho_u = rho * (1 + pmax / rc) * (1 + _REL) + _ABS
                if any(
                    _facet_of(pt[self.cons[k].finger], rho_u, self.cons[k]) != f
                    for pt in ends
                    for k, f in zip(gc, facets, strict=True)
                ):
                    continue
                H = ((pmax + rho) / rc**2 + 1.0 / rc) * (1 + _REL)
                if rho * H * (1 + _REL) > sigma:
                    continue
                dmax = 2 * c_max / sigma * (1 + _REL)
                loss = (eta * dmax + lam_sum * H * dmax * dmax / 2) * (1 + 1e-6)
                if lam_sum * (1 - 1e-12) * c_min - loss > 0:
                    got = rho
                    worst_sigma, worst_eta = min(worst_sigma, sigma), max(worst_eta, eta)
                    break
            result.append((float(lo_s), float(hi_s), got))
        # the proved tail: the smallest s from which every sub-interval up to s = 1 passed
        tail = 1.0
        for lo_s, _, rho in reversed(result):
            if rho is None:
                break
            tail = lo_s
        n_ok = sum(rho is not None for _, _, rho in result)
        if n_ok == 0:
            return {"applies": False, "reason": "no sub-interval passed the slab/σ/η tests"}
        self.sliding = {"pieces": result, "contacts": frozenset(gc)}
        return {
            "applies": True,
            "proved_pieces": n_ok,
            "pieces": pieces,
            "tail_from_s": tail,
            "rho_min": min(rho for _, _, rho in result if rho is not None),
            "rho_max": max(rho for _, _, rho in result if rho is not None),
            "c_min": c_min,
            "c_max_at_end": max(c_top),
            "sigma_min": worst_sigma,
            "eta_max": worst_eta,
        }

    # ---------------------------------------------------------------- final approach (item 4)
    def prepare_final(self, goal: np.ndarray) -> dict[str, Any]:
        """Goal contacts and the Krawczyk-certified 4-subsets for the largest box X0 that works."""
        if self.T < 1:
            return {"goal_contacts": [], "certified": []}
        fingers = self.w[-1]
        gc = []
        for k, con in enumerate(self.cons):
            u = rotation(goal[2]).T @ (fingers[con.finger] - goal[:2])
            d, _ = _closest(u, con)
            if abs(d - self.r) <= self.cfg.goal_contact_tol:
                gc.append(k)
        pdot = self.w[-1] - self.w[-2]
        vmax = max(float(np.max(np.linalg.norm(pdot, axis=1))), 1e-12)
        info: dict[str, Any] = {"goal_contacts": [self._name(k) for k in gc], "certified": [], "boxes": []}
        for h_xy, h_th, h_travel in self.cfg.final_boxes:
            h_s = min(h_travel / vmax, 0.5)
            cert, gaps = [], []
            for sub in itertools.combinations(gc, 4):
                res = self._krawczyk(sub, goal, h_xy, h_th, h_s, pdot)
                if res is None:
                    continue
                s_lo = res
                gap = max(0.0, 1.0 - s_lo) * vmax
                if gap <= self.cfg.end_tolerance:
                    cert.append(frozenset(sub))
                    gaps.append(gap)
            info["boxes"].append({"h_xy": h_xy, "h_theta": h_th, "h_s": h_s, "certified": len(cert)})
            if cert:
                self.final = {
                    "goal": goal,
                    "h_xy": h_xy,
                    "h_th": h_th,
                    "h_s": h_s,
                    "certified": cert,
                }
                info.update(
                    certified=[[self._name(k) for k in sorted(s)] for s in cert],
                    box={"h_xy": h_xy, "h_theta": h_th, "h_s": h_s},
                    end_gap_travel=max(gaps),
                )
                break
        return info

    def _name(self, k: int) -> str:
        return f"finger {self.cons[k].finger}/part {self.cons[k].part}"

    def _krawczyk(
        self,
        sub: Sequence[int],
        goal: np.ndarray,
        h_xy: float,
        h_th: float,
        h_s: float,
        pdot: np.ndarray,
    ) -> float | None:
        """Lower end of the s-range of the unique common zero of the 4 constraints in X0, or None."""
        th = float(goal[2])
        Rt = rotation(th)
        pT = self.w[-1]
        hvec = np.array([h_xy, h_xy, h_th, h_s])
        F = np.zeros(4)
        Jc = np.zeros((4, 4))
        Jr = np.zeros((4, 4))
        for row, k in enumerate(sub):
            con = self.cons[k]
            i = con.finger
            rel = pT[i] - goal[:2]
            u0 = Rt.T @ rel
            d0, c0 = _closest(u0, con)
            # every u of X0: |u - u0| <= |Δp| + |Δx| + |Δθ| (|rel| + |Δp| + |Δx|)
            dp = h_s * float(np.hypot(*pdot[i]))
            dx = math.sqrt(2) * h_xy
            rho = (dp + dx + h_th * (float(np.hypot(*rel)) + dp + dx)) * (1 + _REL) + _ABS
            if d0 - rho <= 0:
                return None
            eps = rho / (d0 - rho) * (1 + _REL) + _ABS
            if eps >= 1:
                return None
            n0 = (u0 - c0) / d0
            N0 = Rt @ n0
            eN = (eps + h_th) * (1 + _REL) + _ABS
            tau0 = _cross(u0, n0)
            etau = (rho + float(np.hypot(*u0)) * eps) * (1 + _REL) + _ABS
            F[row] = d0 - self.r
            Jc[row] = [-N0[0], -N0[1], -tau0, float(N0 @ pdot[i])]
            Jr[row] = [eN, eN, etau, eN * float(np.hypot(*pdot[i]))]
        try:
            Y = np.linalg.inv(Jc)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(Y)):
            return None
        eF = 1e-14
        aY = np.abs(Y)
        centre = -(Y @ F)
        M = np.abs(np.eye(4) - Y @ Jc) + aY @ Jr
        rad = aY @ np.full(4, eF) + M @ hvec
        # rounding of the products above: a relative allowance
        rad = rad * (1 + 1e-6) + 1e-12 * np.abs(centre) + 1e-15
        if np.all(np.abs(centre) + rad < hvec):
            return 1.0 + centre[3] - rad[3]
        return None


def exact_goal_clearances(
    shape: Shape, fingers: object, finger_radius: float, tol: float = 1e-9
) -> list[tuple[int, int, int]]:
    """Exact signs of the goal clearances at the pose (0, 0, 0), in rational arithmetic.

    For every (finger, part) whose floating-point clearance is within ``tol`` of zero, returns
    (finger, part, sign of dist² − r²) computed with :class:`fractions.Fraction` from the stored
    floats (at the goal pose (0, 0, 0) no rotation is involved, so this is exact).
    """
    from fractions import Fraction as Fr

    f = np.asarray(fingers, dtype=float).reshape(-1, 2)
    r2 = Fr(finger_radius) ** 2
    out = []
    for con in _constraints(shape, len(f)):
        u = f[con.finger]
        d, _ = _closest(u, con)
        if abs(d - finger_radius) > tol:
            continue
        ux, uy = Fr(u[0]), Fr(u[1])
        best = None
        m = len(con.verts)
        for a in range(m):
            ax, ay = (Fr(v) for v in con.verts[a])
            bx, by = (Fr(v) for v in con.verts[(a + 1) % m])
            ex, ey = bx - ax, by - ay
            t = min(max(((ux - ax) * ex + (uy - ay) * ey) / (ex * ex + ey * ey), Fr(0)), Fr(1))
            d2 = (ux - ax - t * ex) ** 2 + (uy - ay - t * ey) ** 2
            best = d2 if best is None else min(best, d2)
        diff = best - r2
        out.append((con.finger, con.part, (diff > 0) - (diff < 0)))
    return out


def _piece_list(w: np.ndarray, rec: ReachRecord) -> list[tuple[int, float, float]]:
    out = []
    for seg in range(rec.seg_start, rec.seg_end + 1):
        if seg >= len(w) - 1:
            continue
        a = rec.s_start if seg == rec.seg_start else 0.0
        b = rec.s_end if seg == rec.seg_end else 1.0
        if b > a:
            out.append((seg, a, b))
    return out


def collect_records(
    shape: Shape,
    waypoints: object,
    finger_radius: float,
    goal: Sequence[float] = (0.0, 0.0, 0.0),
    config: VerifierConfig | None = None,
) -> tuple[Any, list[ReachRecord]]:
    """Run the verifier once with recording on: (PlanResult, the ReachRecords in order)."""
    records: list[ReachRecord] = []
    res = verify_plan(shape, waypoints, finger_radius, goal=goal, config=config, on_reach=records.append)
    return res, records


def prove_wedge_free(
    shape: Shape,
    waypoints: object,
    finger_radius: float,
    records: Sequence[ReachRecord],
    config: WedgeConfig | None = None,
    goal: Sequence[float] = (0.0, 0.0, 0.0),
) -> PropertyResult:
    """Prove that no reachable pose is wedged before the end of the plan (see the module docstring).

    ``records`` must be the complete, ordered :class:`ReachRecord` list of a ``verify_plan`` run of
    this plan whose invariance was CERTIFIED (otherwise the reachable sets do not cover every
    reachable pose and the result is UNKNOWN).
    """
    cfg = config or WedgeConfig()
    t0 = time.perf_counter()
    w = as_waypoints(waypoints)
    g = np.asarray(goal, dtype=float)
    windows = [rec for rec in records if rec.kind == "window"]
    kinds = [rec.kind for rec in records]
    if len(w) < 2:
        return PropertyResult(Verdict.CERTIFIED, "a plan without motion cannot wedge", details={"windows": 0})
    if not records or kinds[0] != "initial" or kinds[-1] != "final" or not windows:
        return PropertyResult(
            Verdict.UNKNOWN,
            "incomplete reach records: the verifier did not finish (invariance not certified)",
            details={"records": len(records)},
        )
    last = windows[-1]
    covered = (windows[0].seg_start, windows[0].s_start) == (0, 0.0) and (last.seg_end, last.s_end) == (
        len(w) - 2,
        1.0,
    )
    for a, b in zip(windows[:-1], windows[1:], strict=True):
        end = (a.seg_end + 1, 0.0) if a.s_end == 1.0 else (a.seg_end, a.s_end)
        covered = covered and (b.seg_start, b.s_start) in (end, (a.seg_end, a.s_end))
    if not covered:
        return PropertyResult(Verdict.UNKNOWN, "the reach records do not cover the whole plan")
    prover = _Prover(shape, w, float(finger_radius), cfg)
    final_info = prover.prepare_final(g)
    if cfg.sliding:
        final_info["sliding"] = prover.prepare_sliding(
            g, [k for k in range(len(prover.cons)) if prover._name(k) in final_info["goal_contacts"]]
        )
    else:
        final_info["sliding"] = {"applies": False, "reason": "disabled (WedgeConfig.sliding)"}
    failure: dict[str, Any] | None = None
    for rec in windows:
        prover.stats.windows += 1
        n = rec.n_intervals
        bad = None
        for seg, sa, sb in _piece_list(w, rec):
            for j in sorted(rec.reach):
                geom = rec.reach[j]
                th = slice_center(j, n)
                for poly in getattr(geom, "geoms", [geom]):
                    if poly.is_empty:
                        continue
                    shapely.prepare(poly)
                    root = _Cell(th, math.pi / n, poly.bounds, seg, sa, sb, 0)
                    leaf = prover.check_cell(root, poly)
                    if leaf is not None:
                        bad = (leaf, seg)
                        break
                if bad:
                    break
            if bad:
                break
        if bad is not None:
            leaf, seg = bad
            status, rows, eps = prover._rows(leaf)
            entry = {
                "window": rec.index,
                "segment": seg,
                "s": [leaf.sa, leaf.sb],
                "theta_deg": [math.degrees(leaf.theta - leaf.dtheta), math.degrees(leaf.theta + leaf.dtheta)],
                "box_mm": [v * 1e3 for v in leaf.box],
                "possibly_active": [prover._name(rw.con) for rw in rows],
                "enclosure": status,
                "normal_error": eps,
                "in_final_box": prover._in_final(leaf) is not None,
                "goal_contacts_only": bool(rows)
                and {prover._name(rw.con) for rw in rows} <= set(final_info["goal_contacts"]),
                "window_start": [rec.seg_start, rec.s_start],
                "window_end": [rec.seg_end, rec.s_end],
                "budget_exhausted": prover.stats.cells > cfg.max_cells
                or time.perf_counter() - prover.t_start > cfg.max_seconds,
            }
            prover.stats.failures.append(entry)
            if failure is None:
                failure = entry
            if cfg.stop_at_first:
                break
    st = prover.stats
    if failure is None:
        until = [len(w) - 2, 1.0]
    else:
        until = failure["window_start"]
    # finger travel (metres, fastest finger) from the first undischarged window to the end
    rest = 0.0
    if failure is not None:
        seg0, s0 = until
        for k in range(seg0, len(w) - 1):
            move = float(np.max(np.linalg.norm(w[k + 1] - w[k], axis=1)))
            rest += move * ((1.0 - s0) if k == seg0 else 1.0)
    details = {
        "proved_until": until,
        "undischarged_travel": rest,
        "windows_checked": st.windows,
        "windows": len(windows),
        "cells": st.cells,
        "lps": st.lps,
        "solved_cells": st.solved,
        "trivial_cells": st.trivial,
        "vacuous_cells": st.vacuous,
        "final_cells": st.final_cells,
        "excluded_cells": st.excluded,
        "sliding_cells": st.sliding,
        # every window after the last recorded failure is discharged: from every reachable pose at
        # or after this instant a collision-free continuation to T exists (item 2 started there);
        # meaningful with stop_at_first=False
        "proved_after": None if failure is None or cfg.stop_at_first else st.failures[-1]["window_end"],
        "final": final_info,
        "failures": st.failures,
        "seconds": time.perf_counter() - t0,
    }
    if failure is not None:
        return PropertyResult(
            Verdict.UNKNOWN,
            f"could not discharge window {failure['window']} (segment {failure['segment']}, "
            f"s in [{failure['s'][0]:.4g}, {failure['s'][1]:.4g}], θ in "
            f"[{failure['theta_deg'][0]:.3g}°, {failure['theta_deg'][1]:.3g}°]): possibly active "
            f"{', '.join(failure['possibly_active']) or 'none'} ({failure['enclosure']}); proved only "
            f"up to segment {until[0]}, s = {until[1]:.4g}: every reachable pose before that instant "
            f"can be continued collision-free to it ({rest * 1e3:.3g} mm of finger travel unproved)",
            witness=failure,
            details=details,
        )
    if not final_info["goal_contacts"]:
        end = f"no finger touches the goal pose at T (|g| <= {cfg.goal_contact_tol:.2g} m)"
    elif final_info.get("certified"):
        gap = final_info["end_gap_travel"]
        end = f"the final grasp closes within {gap:.2g} m of finger travel of the end"
    else:
        end = "up to T"
    return PropertyResult(
        Verdict.CERTIFIED,
        f"every reachable pose of all {len(windows)} motion windows admits a collision-free "
        f"continuation (viability proof, {st.cells} cells, {st.lps} LPs, {st.sliding} sliding-grasp "
        f"cells); {end}",
        details=details,
    )

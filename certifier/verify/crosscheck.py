"""Physics-free trajectory cross-check of a verified plan: sampled poses pushed by the fingers.

The verifier (:func:`certifier.verify.verify_plan`) proves that, whatever the object does, its pose
stays in an over-approximate reachable set at every instant of the plan and ends within a bound
``ε`` of the goal. This module samples motions of that worst-case model and checks the claim
geometrically, without the physics engine.

**Motion model** (quasi-static pushing, no friction model, no inertia). Disk fingers of radius r
move along the straight waypoint segments, sampled at instants where no finger moves more than
``model_step`` since the previous one (every window boundary of the verifier is an instant). The
object does not move unless a finger penetrates it; then its pose q = (x, y, θ) takes the
minimum-norm change ``Δq`` in the metric ``|Δx|² + |Δy|² + (ρ Δθ)²`` (ρ the circumradius) that
removes every penetration to first order: ``min |W Δq|  s.t.  c_i(q) + ∇c_i(q)·Δq >= 0`` for every
finger i, with ``c_i`` the exact finger clearance (:func:`certifier.verify.exact.finger_clearances`)
and ``W = diag(1, 1, ρ)``. The tiny QP (3 unknowns, N half-spaces) is solved exactly by enumerating
active sets of at most three independent constraints (KKT: multipliers >= 0, all constraints met),
and re-linearised up to ``max_projections`` times until the true penetration is below
``penetration_tol``. With ``wander > 0`` the object also drifts freely at every instant, before
the penetration is resolved: a step of that length in the same metric, in a seeded random
direction (``drift="random"``) or straight away from the goal (``drift="outward"``, an adversary
that keeps the object pressed against the cage from inside). These are motions the verifier's
model allows as well, and they explore more of the caged component than pushing alone.

**Checks**, each a reported failure, never skipped: every sampled pose at every instant lies in the
verifier's recorded reachable set of every window that covers the instant (distance to the set in
the metric above at most ``reach_tol``); the finger penetration after resolution never exceeds
``penetration_tol`` (an infeasible QP — the fingers crush the object — or a penetration the
steps do not remove counts as a failure, "jammed", and that pose is frozen there). A resolution is
also a jam ("tunnelling") when the straight pose path from the pose before it to the pose after it
goes deeper into a finger than twice the penetration it started from (and ``penetration_tol``):
to first order every constraint of the linearised step improves monotonically along that path, so
a deeper path is no push but a jump through a finger or a gap narrower than the object, which a
near-singular wedge QP produces (a 44 mm, 51° step while the fingers move 50 µm); the pose is
frozen before the jump. The
final pose is within ``ε`` (translation, orientation; modulo the shape's rotational symmetry, like
the bound) of the goal. Observability is the verifier's own consistent-pose search
(:mod:`certifier.verify.observe`) for the final fingers, reported per plan, and every final model
pose is tested for consistency with the final fingers (all clearances within the contact tolerance).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from itertools import combinations
from typing import Any

import numpy as np
import shapely

from certifier.geometry import Shape
from certifier.geometry.primitives import edge_vectors, interval_index, rotate, unit_normals
from certifier.geometry.symmetry import symmetry_group
from certifier.pose_set import PoseSet
from certifier.verify.exact import body_inside, body_points, finger_clearances, per_shape, wrap_angle
from certifier.verify.limits import charge
from certifier.verify.plan import ReachRecord, as_waypoints, plan_point, verify_plan
from certifier.verify.types import PlanResult, PropertyResult, Verdict, VerifierConfig

#: Fields of a jam the wedge search reports.
_JAM_KEYS = ("initial_pose", "pose", "segment", "s", "fingers", "reason")
#: Drift directions of the wander mode.
DRIFTS = ("random", "outward")


@dataclass(frozen=True)
class CrosscheckConfig:
    """Resolution and tolerances of the cross-check (metres, radians)."""

    #: Largest finger displacement between two consecutive instants of the motion model.
    model_step: float = 5e-5
    #: Largest finger penetration (metres) accepted after the pose change is resolved.
    penetration_tol: float = 1e-7
    #: Largest distance (metres, metric |Δx|²+|Δy|²+(ρΔθ)²) of a pose outside the recorded reachable set.
    reach_tol: float = 1e-7
    #: Slack (metres, radians) on the comparison of the final error with the bound ε.
    final_tol: float = 1e-9
    #: Re-linearisations of the pose-change QP per instant.
    max_projections: int = 25
    #: Largest spacing (metres, same metric) of the samples of a resolution's straight pose path in
    #: the tunnelling test; resolutions shorter than this are not tested.
    tunnel_step: float = 5e-5
    #: Length (metres, same metric) of the free drift per instant; 0 = pure pushing.
    wander: float = 0.0
    #: Direction of the drift: "random" (seeded, uniform) or "outward" (away from the goal: an
    #: adversary pressing the object against the cage from inside).
    drift: str = "random"
    #: A final pose is consistent with the final fingers when every clearance is within this (metres).
    contact_tol: float = VerifierConfig().contact_tol

    def __post_init__(self) -> None:
        for name in ("model_step", "penetration_tol", "reach_tol", "tunnel_step"):
            if not getattr(self, name) > 0:
                raise ValueError(f"CrosscheckConfig: {name} must be positive, got {getattr(self, name)}")
        if self.final_tol < 0 or self.wander < 0:
            raise ValueError("CrosscheckConfig: final_tol and wander must be non-negative")
        if self.drift not in DRIFTS:
            raise ValueError(f"CrosscheckConfig: drift must be one of {DRIFTS}, got {self.drift!r}")
        if self.max_projections < 1:
            raise ValueError("CrosscheckConfig: max_projections must be at least 1")


@dataclass(frozen=True)
class CrosscheckResult:
    """Outcome of a cross-check; per-pose arrays are indexed like ``initial_poses``.

    ``excursion`` is each pose's largest distance outside the recorded reachable sets (0 inside),
    ``penetration`` its largest finger penetration after resolution, ``final_xy`` / ``final_theta``
    its final distance to the goal (metres, radians). A jammed pose (the linearised problem is
    infeasible — the fingers wedge it — or the penetration stays above ``penetration_tol`` after
    ``max_projections`` steps) is frozen at that instant and no longer checked; its final figures
    are NaN. ``worst`` holds the worst cases as plain dicts (``jams``: the first jams).
    """

    initial_poses: np.ndarray
    final_poses: np.ndarray
    excursion: np.ndarray
    penetration: np.ndarray
    jammed: np.ndarray
    final_xy: np.ndarray
    final_theta: np.ndarray
    final_contact_gap: np.ndarray
    error_bound: tuple[float, float]
    n_records: int
    n_instants: int
    config: CrosscheckConfig
    observability: PropertyResult | None = None
    verifier_certified: bool = True
    verifier_reason: str = ""
    worst: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0
    #: The final error bound the verifier computed in this run (None when it was not run or failed).
    verifier_error_bound: tuple[float, float] | None = None
    #: Per pose, the smallest planar depth inside the recorded set at the records' first instants.
    depth: np.ndarray | None = None

    @property
    def n_poses(self) -> int:
        """Number of sampled initial poses."""
        return len(self.initial_poses)

    @property
    def outside(self) -> int:
        """Poses that left the recorded reachable set by more than ``reach_tol``."""
        return int(np.sum(self.excursion > self.config.reach_tol))

    @property
    def penetrating(self) -> int:
        """Poses penetrated by a finger beyond ``penetration_tol`` or jammed at some instant."""
        return int(np.sum((self.penetration > self.config.penetration_tol) | self.jammed))

    @property
    def off_goal(self) -> int:
        """Poses whose final error exceeds the bound ε (plus ``final_tol``)."""
        eps_xy, eps_th = self.error_bound
        tol = self.config.final_tol
        return int(np.sum((self.final_xy > eps_xy + tol) | (self.final_theta > eps_th + tol)))

    @property
    def observable(self) -> bool:
        """Whether the consistent-pose search certified that only the goal touches the final fingers."""
        return self.observability is not None and self.observability.verdict.value == "CERTIFIED"

    @property
    def passed(self) -> bool:
        """True only if the verifier certified the plan and no check failed for any pose."""
        return (
            self.verifier_certified
            and self.n_poses > 0
            and self.outside == 0
            and self.penetrating == 0
            and self.off_goal == 0
            and self.observable
        )

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures (mm and degrees)."""
        obs = self.observability
        return {
            "passed": self.passed,
            "verifier_certified": self.verifier_certified,
            "poses": self.n_poses,
            "records": self.n_records,
            "instants": self.n_instants,
            "outside": self.outside,
            "max_excursion_mm": float(self.excursion.max(initial=0.0)) * 1e3,
            "min_depth_mm": _stat(np.min, self.depth, 1e3),
            "median_depth_mm": _stat(np.median, self.depth, 1e3),
            "penetrating": self.penetrating,
            "jammed": int(self.jammed.sum()),
            "max_penetration_mm": float(self.penetration.max(initial=0.0)) * 1e3,
            "off_goal": self.off_goal,
            "eps_mm": self.error_bound[0] * 1e3,
            "eps_deg": math.degrees(self.error_bound[1]),
            "max_final_mm": _stat(np.max, self.final_xy, 1e3),
            "max_final_deg": _stat(np.max, self.final_theta, 180 / math.pi),
            "median_final_mm": _stat(np.median, self.final_xy, 1e3),
            "max_final_contact_gap_mm": _stat(np.max, self.final_contact_gap, 1e3),
            "final_inconsistent": int(np.sum(self.final_contact_gap > self.config.contact_tol)),
            "observability": None if obs is None else obs.verdict.value,
            "observability_eps_mm": None if obs is None else obs.details.get("eps_mm"),
            "observability_eps_deg": None if obs is None else obs.details.get("eps_deg"),
            "seconds": self.seconds,
        }


def _stat(fn: Any, values: np.ndarray | None, scale: float) -> float | None:
    """``fn`` of the finite entries times ``scale``; None when there are none (e.g. every pose jammed)."""
    if values is None:
        return None
    v = values[np.isfinite(values)]
    return float(fn(v)) * scale if len(v) else None


# --------------------------------------------------------------------------------------------
# motion model


def _build_ring_edges(shape: Shape) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Outer boundary vertices, edge vectors, their squared lengths and outward unit normals."""
    ring = shape.boundary
    vecs = edge_vectors(ring)
    outward = unit_normals(vecs)
    return ring, vecs, np.einsum("ej,ej->e", vecs, vecs), outward


def clearance_jacobian(
    shape: Shape, fingers: np.ndarray, finger_radius: float, poses: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Finger clearances (M, N) and their gradients with respect to the pose (M, N, 3).

    ``c = sd(R(θ)ᵀ(p − t)) − r``; ``∂c/∂t = −R(θ) n`` and ``∂c/∂θ = n_x u_y − n_y u_x`` with u the
    finger in the body frame and n the body-frame gradient of the signed distance (from the nearest
    boundary point; the outward edge normal when the finger centre lies on the boundary). The
    clearance is :func:`certifier.verify.exact.finger_clearances`' (the same nearest-edge distance
    and inside test, computed once for both outputs).
    """
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    u = body_points(fingers, poses)  # (M, N, 2)
    ring, vecs, lengths2, outward_e = per_shape(shape, "ring_edges", _build_ring_edges)
    rel = u[..., None, :] - ring  # (M, N, E, 2)
    lam = np.clip(np.einsum("mnej,ej->mne", rel, vecs) / lengths2, 0.0, 1.0)
    diff = rel - lam[..., None] * vecs  # u - nearest point of each edge
    dist = np.linalg.norm(diff, axis=-1)
    k = np.argmin(dist, axis=-1)
    nearest = np.take_along_axis(dist, k[..., None], axis=-1)[..., 0]
    sd = np.where(body_inside(shape, u), -nearest, nearest)
    d = np.take_along_axis(diff, k[..., None, None], axis=-2)[..., 0, :]
    dn = np.linalg.norm(d, axis=-1, keepdims=True)
    outward = outward_e[k]
    sign = np.where(sd < 0, -1.0, 1.0)[..., None]
    n_body = np.where(dn > 1e-15, sign * d / np.maximum(dn, 1e-300), outward)
    n_world = rotate(n_body, poses[:, 2][:, None])
    dth = n_body[..., 0] * u[..., 1] - n_body[..., 1] * u[..., 0]
    jac = np.concatenate([-n_world, dth[..., None]], axis=-1)
    return sd - finger_radius, jac


@lru_cache(maxsize=32)
def _active_sets(n: int, size: int) -> np.ndarray:
    """All ``size``-subsets of ``range(n)`` in ``itertools.combinations`` order, as an (P, size) array."""
    return np.array(list(combinations(range(n), size)), dtype=np.intp).reshape(-1, size)


def min_norm_step(
    c: np.ndarray, jac: np.ndarray, rho: float, slack: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-norm pose changes removing the linearised penetrations of K poses.

    Solves ``min |x|²+|y|²+(ρθ)²  s.t.  c + jac·Δq >= -slack`` for each of the K rows of ``c``
    (K, N) and ``jac`` (K, N, 3) by enumerating active sets of 1-3 linearly independent constraints;
    an optimum always has one (Carathéodory). Every active set of one size is solved in one batched
    call; the optimum is the first active set (sizes ascending, subsets in ``combinations`` order)
    with the smallest norm among the KKT points. Returns ``(Δq (K, 3), feasible (K,))``; infeasible
    rows get Δq = 0.
    """
    k_rows, n = c.shape
    winv = np.array([1.0, 1.0, 1.0 / rho])
    a = jac * winv  # constraints in z = W Δq: a z >= h
    h = -c - slack
    already = np.all(h <= 0, axis=1)
    feas_tol = 1e-12 * (1.0 + np.abs(h).max(axis=1, initial=0.0))
    if n == 0 or k_rows == 0:
        return np.zeros((k_rows, 3)), already
    norms, steps = [], []
    for size in range(1, min(3, n) + 1):
        sets = _active_sets(n, size)  # (P, s)
        a_s = a[:, sets, :]  # (K, P, s, 3)
        gram = a_s @ np.swapaxes(a_s, -1, -2)  # (K, P, s, s)
        scale = np.prod(np.diagonal(gram, axis1=-2, axis2=-1), axis=-1)
        ok = np.abs(np.linalg.det(gram)) > 1e-10 * np.maximum(scale, 1e-300)
        safe = np.where(ok[..., None, None], gram, np.eye(size))
        lam = np.linalg.solve(safe, h[:, sets][..., None])[..., 0]  # (K, P, s)
        z = np.einsum("kpsj,kps->kpj", a_s, lam)
        primal = np.all(np.einsum("knj,kpj->kpn", a, z) >= (h - feas_tol[:, None])[:, None, :], axis=2)
        good = ok & np.all(lam >= -1e-12, axis=2) & primal
        norm = np.einsum("kpj,kpj->kp", z, z)
        norms.append(np.where(good & ~np.isnan(norm), norm, np.inf))
        steps.append(z)
    norm = np.concatenate(norms, axis=1)
    z = np.concatenate(steps, axis=1)
    pick = np.argmin(norm, axis=1)  # the first of the smallest, like a strict '<' scan in order
    rows = np.arange(k_rows)
    found = ~already & np.isfinite(norm[rows, pick])
    best_z = np.where(found[:, None], z[rows, pick], 0.0)
    return best_z * winv, already | found


def resolve_penetration(
    shape: Shape,
    fingers: np.ndarray,
    finger_radius: float,
    poses: np.ndarray,
    config: CrosscheckConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Push every pose out of the fingers by repeated minimum-norm steps (see the module docstring).

    Returns ``(new poses (M, 3), remaining penetration (M,) metres, jammed (M,) bool)``; jammed means
    the linearised problem had no solution even allowing ``penetration_tol`` (the fingers crush it).
    Clearances are re-evaluated only for the poses a step moved (the others keep theirs).
    """
    q = np.array(poses, dtype=float, copy=True)
    rho = shape.circumradius
    jammed = np.zeros(len(q), dtype=bool)
    trigger = config.penetration_tol * 1e-3
    c, jac = clearance_jacobian(shape, fingers, finger_radius, q)
    for _ in range(config.max_projections):
        bad = (c.min(axis=1) < -trigger) & ~jammed
        if not bad.any():
            break
        idx = np.nonzero(bad)[0]
        dq, ok = min_norm_step(c[idx], jac[idx], rho)
        if not ok.all():  # relax to the accepted penetration before declaring the object crushed
            dq2, ok2 = min_norm_step(c[idx[~ok]], jac[idx[~ok]], rho, slack=config.penetration_tol)
            dq[~ok], ok[~ok] = dq2, ok2
        jammed[idx[~ok]] = True
        moved = idx[ok]
        if len(moved):
            q[moved] += dq[ok]
            c[moved], jac[moved] = clearance_jacobian(shape, fingers, finger_radius, q[moved])
    return q, np.maximum(-c.min(axis=1), 0.0), jammed


def tunnelling(
    shape: Shape,
    fingers: np.ndarray,
    finger_radius: float,
    before: np.ndarray,
    after: np.ndarray,
    config: CrosscheckConfig,
) -> np.ndarray:
    """Whether each pose change ``before`` -> ``after`` (M, 3) jumps through a finger: bool (M,).

    The straight pose path is sampled at spacing at most ``config.tunnel_step`` (metric
    |Δx|²+|Δy|²+(ρΔθ)², ends included); a change tunnels when the deepest finger penetration along
    it exceeds ``max(2 p, p + penetration_tol)``, p the penetration at ``before``. A push removing
    a penetration to first order never gets deeper than its start along that path (each linearised
    constraint is affine in the path parameter and met at the end), so only a jump across a finger
    or through a gap narrower than the object fails the test. Changes shorter than ``tunnel_step``
    are not tested (False).
    """
    before = np.atleast_2d(np.asarray(before, dtype=float))
    after = np.atleast_2d(np.asarray(after, dtype=float))
    metric = np.array([1.0, 1.0, shape.circumradius])
    length = np.linalg.norm((after - before) * metric, axis=1)
    out = np.zeros(len(before), dtype=bool)
    idx = np.nonzero(length > config.tunnel_step)[0]
    if len(idx) == 0 or np.asarray(fingers).size == 0:
        return out
    ks = np.ceil(length[idx] / config.tunnel_step).astype(np.intp)  # pieces per path
    offsets = np.concatenate([[0], np.cumsum(ks + 1)[:-1]])  # each path's first sample
    owner = np.repeat(np.arange(len(idx)), ks + 1)
    t = (np.arange(len(owner)) - offsets[owner]) / ks[owner]  # 0, 1/k, ..., 1 per path
    a, b = before[idx][owner], after[idx][owner]
    clear = finger_clearances(shape, fingers, finger_radius, a + t[:, None] * (b - a))
    depth = np.maximum(-clear.min(axis=1), 0.0)
    start = depth[offsets]
    out[idx] = np.maximum.reduceat(depth, offsets) > np.maximum(2.0 * start, start + config.penetration_tol)
    return out


def drift_step(
    poses: np.ndarray, goal: np.ndarray, rho: float, config: CrosscheckConfig, rng: np.random.Generator
) -> np.ndarray:
    """Free pose changes of length ``config.wander`` in the metric |Δx|²+|Δy|²+(ρΔθ)², one per pose.

    ``random``: a uniformly random direction from ``rng``; ``outward``: directly away from the goal
    (a random direction for a pose exactly at the goal).
    """
    metric = np.array([1.0, 1.0, rho])
    d = rng.normal(size=poses.shape)
    if config.drift == "outward":
        away = poses - goal
        away[:, 2] = wrap_angle(away[:, 2])
        away *= metric
        moved = np.linalg.norm(away, axis=1) > 0
        d[moved] = away[moved]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return config.wander * d / metric


# --------------------------------------------------------------------------------------------
# reachable-set membership


def reach_excursion(record: ReachRecord, poses: np.ndarray, rho: float) -> np.ndarray:
    """Distance (metres, metric |Δx|²+|Δy|²+(ρΔθ)²) of each pose (M, 3) outside ``record``; 0 inside."""
    poses = np.atleast_2d(poses)
    n = record.n_intervals
    width = 2 * math.pi / n
    out = np.zeros(len(poses))
    j = interval_index(poses[:, 2], n)
    inside = np.zeros(len(poses), dtype=bool)
    for jj in np.unique(j):
        sel = np.nonzero(j == jj)[0]
        geom = record.reach.get(int(jj))
        if geom is not None:
            inside[sel] = shapely.covers(geom, shapely.points(poses[sel, :2]))
    for i in np.nonzero(~inside)[0]:  # rare: exact test on shared boundaries, then the distance
        if record.contains(poses[i]):
            continue
        pt = shapely.Point(poses[i, 0], poses[i, 1])
        best = math.inf
        for jj, geom in record.reach.items():
            lo = -math.pi + jj * width
            off = float(wrap_angle(poses[i, 2] - lo))  # position inside [lo, lo + width] if in [0, width]
            dth = 0.0 if 0.0 <= off <= width else min(abs(off), abs(float(wrap_angle(off - width))))
            best = min(best, math.hypot(geom.distance(pt), rho * dth))
        out[i] = best
    return out


def reach_depth(record: ReachRecord, poses: np.ndarray) -> np.ndarray:
    """Planar depth (metres) of each pose inside ``record``: the distance of (x, y) to the boundary of
    the translation set of the interval containing θ, 0 when outside it.

    A figure of how close the sampled motions come to the edge of the verifier's set (within their
    own orientation slice; the set may be narrower in a neighbouring slice).
    """
    poses = np.atleast_2d(poses)
    n = record.n_intervals
    j = interval_index(poses[:, 2], n)
    out = np.zeros(len(poses))
    for jj in np.unique(j):
        geom = record.reach.get(int(jj))
        if geom is None:
            continue
        sel = np.nonzero(j == jj)[0]
        pts = shapely.points(poses[sel, :2])
        inside = shapely.covers(geom, pts)
        out[sel] = np.where(inside, shapely.distance(geom.boundary, pts), 0.0)
    return out


def vanishing_parts(records: Sequence[ReachRecord]) -> list[dict[str, Any]]:
    """Parts of a recorded reachable set that meet nothing of the next one: potential crushes.

    A pose of ``R_k`` (slice j) that is collision-free at the instant shared with the next record
    lies in the next record's set in slice j or a neighbour. A connected part of ``R_k`` meeting none
    of them therefore holds no pose that is free at that instant: an object there would be crushed.
    The verifier drops such parts without a verdict (the parts are over-approximations, so they may
    hold no reachable pose at all). Returns one dict per part (records, slice, area in mm², centroid in mm).
    """
    out: list[dict[str, Any]] = []
    for a, b in zip(records[:-1], records[1:], strict=True):
        n = a.n_intervals
        for j, geom in a.reach.items():
            nxt = [b.reach[k % n] for k in (j - 1, j, j + 1) if k % n in b.reach]
            for part in getattr(geom, "geoms", [geom]):
                if not any(part.intersects(x) for x in nxt):
                    out.append(
                        {
                            "record_index": a.index,
                            "record": a.kind,
                            "slice": j,
                            "theta_deg": math.degrees(-math.pi + (j + 0.5) * 2 * math.pi / n),
                            "area_mm2": part.area * 1e6,
                            "centroid_mm": [v * 1e3 for v in part.centroid.coords[0]],
                        }
                    )
    return out


# --------------------------------------------------------------------------------------------
# the cross-check


def record_instants(record: ReachRecord, waypoints: np.ndarray, step: float) -> list[tuple[int, float]]:
    """Instants (segment, s) of the model inside a record's span, no finger moving more than ``step``.

    The start of a window is the end of the previous one, so it is not repeated; the end is included.
    Initial and final records are static (their single instant is checked once).
    """
    if record.kind != "window":
        return []
    out: list[tuple[int, float]] = []
    for t in range(record.seg_start, record.seg_end + 1):
        a = record.s_start if t == record.seg_start else 0.0
        b = record.s_end if t == record.seg_end else 1.0
        move = float(np.max(np.linalg.norm(waypoints[t + 1] - waypoints[t], axis=1))) * (b - a)
        m = max(1, math.ceil(move / step))
        out.extend((t, a + (b - a) * k / m) for k in range(1, m + 1))
    return out


def crosscheck_records(
    shape: Shape,
    waypoints: object,
    finger_radius: float,
    records: Sequence[ReachRecord],
    initial_poses: np.ndarray,
    error_bound: Sequence[float],
    goal: Sequence[float] = (0.0, 0.0, 0.0),
    config: CrosscheckConfig | None = None,
    seed: int = 0,
    progress: bool = False,
) -> CrosscheckResult:
    """Drive ``initial_poses`` (M, 3) through the plan with the motion model and check every record.

    ``records`` are the verifier's reachable sets in order (as passed to ``verify_plan``'s
    ``on_reach``); they must start with the ``initial`` record and end with the ``final`` one.
    ``seed`` drives the optional wander. See the module docstring for the model and the checks.
    """
    t0 = time.perf_counter()
    cfg = config or CrosscheckConfig()
    w = as_waypoints(waypoints)
    q = np.array(initial_poses, dtype=float, copy=True).reshape(-1, 3)
    if not np.all(np.isfinite(q)):
        raise ValueError("initial poses must be finite (M, 3) poses")
    if len(records) < 2 or records[0].kind != "initial" or records[-1].kind != "final":
        raise ValueError("records must run from the verifier's 'initial' record to its 'final' record")
    eps = tuple(float(v) for v in error_bound)
    if len(eps) != 2 or not all(math.isfinite(v) and v >= 0 for v in eps):
        raise ValueError(f"error_bound must be (metres, radians), finite and non-negative, got {error_bound}")
    g = np.asarray(goal, dtype=float)
    rho = shape.circumradius
    rng = np.random.default_rng(seed)
    m = len(q)
    excursion = np.zeros(m)
    depth = np.full(m, np.inf)
    penetration = np.zeros(m)
    jammed = np.zeros(m, dtype=bool)
    worst: dict[str, Any] = {}

    def observe(rec: ReachRecord, instant: tuple[int, float], measure_depth: bool = False) -> None:
        live = ~jammed
        if measure_depth:
            depth[live] = np.minimum(depth[live], reach_depth(rec, q[live]))
        exc = np.zeros(m)
        exc[live] = reach_excursion(rec, q[live], rho)
        i = int(np.argmax(exc))
        if exc[i] > excursion.max(initial=0.0) and exc[i] > 0:
            worst["excursion"] = {
                "pose_index": i,
                "initial_pose": q0[i].tolist(),
                "pose": q[i].tolist(),
                "record": rec.kind,
                "record_index": rec.index,
                "segment": instant[0],
                "s": instant[1],
                "excursion_mm": float(exc[i]) * 1e3,
            }
        np.maximum(excursion, exc, out=excursion)

    q0 = q.copy()
    c0 = clearance_jacobian(shape, w[0], finger_radius, q)[0]
    np.maximum(penetration, np.maximum(-c0.min(axis=1), 0.0), out=penetration)
    observe(records[0], (0, 0.0))
    n_instants = 1
    jams: list[dict[str, Any]] = []
    iterator: Any = records[1:-1]
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc=f"crosscheck {shape.name}", unit="window", leave=False)
    for rec in iterator:
        observe(rec, (rec.seg_start, rec.s_start), measure_depth=True)  # the shared instant is in both
        for t, s in record_instants(rec, w, cfg.model_step):
            fingers = plan_point(w, t, s)
            live = np.nonzero(~jammed)[0]
            charge("wedge_instant")
            charge("wedge_step", len(live))
            ql = q[live]
            if cfg.wander > 0:
                ql = ql + drift_step(ql, g, rho, cfg, rng)
            before = ql
            ql, pen, jam = resolve_penetration(shape, fingers, finger_radius, ql, cfg)
            tunnel = ~jam & tunnelling(shape, fingers, finger_radius, before, ql, cfg)
            if tunnel.any():  # a jump, not a push: freeze the pose where the fingers wedged it
                ql[tunnel] = before[tunnel]
                c_before = finger_clearances(shape, fingers, finger_radius, before[tunnel])
                pen[tunnel] = np.maximum(-c_before.min(axis=1), 0.0)
            q[live] = ql
            penetration[live] = np.maximum(penetration[live], pen)
            infeasible = jam.copy()
            jam = jam | tunnel | (pen > cfg.penetration_tol)  # not resolved either: the model lost the pose
            for k in np.nonzero(jam)[0][: max(0, 10 - len(jams))]:
                i = live[k]
                jams.append(
                    {
                        "pose_index": int(i),
                        "initial_pose": q0[i].tolist(),
                        "pose": q[i].tolist(),
                        "segment": t,
                        "s": s,
                        "record_index": rec.index,
                        "fingers": fingers.tolist(),
                        "reason": (
                            "infeasible" if infeasible[k] else "tunnelling" if tunnel[k] else "not converged"
                        ),
                        "clearances_mm": (
                            finger_clearances(shape, fingers, finger_radius, q[i])[0] * 1e3
                        ).tolist(),
                    }
                )
            jammed[live[jam]] = True
            observe(rec, (t, s))
            n_instants += 1
    observe(records[-1], (len(w) - 1, 0.0))
    final_gap = np.abs(clearance_jacobian(shape, w[-1], finger_radius, q)[0]).max(axis=1)
    dxy, dth = symmetry_group(shape).errors(q, g)  # like the bound: to the goal's nearest symmetric copy
    for arr in (final_gap, dxy, dth, depth):
        arr[jammed] = np.nan
    if jams:
        worst["jams"] = jams
    if m:
        i = int(np.argmax(penetration))
        worst["penetration"] = {
            "pose_index": i,
            "initial_pose": q0[i].tolist(),
            "mm": float(penetration[i]) * 1e3,
        }
    if np.isfinite(dxy).any():
        i = int(np.nanargmax(dxy))
        worst["final_xy"] = {"pose_index": i, "initial_pose": q0[i].tolist(), "final_pose": q[i].tolist()}
        i = int(np.nanargmax(dth))
        worst["final_theta"] = {"pose_index": i, "initial_pose": q0[i].tolist(), "final_pose": q[i].tolist()}
    return CrosscheckResult(
        initial_poses=q0,
        final_poses=q,
        excursion=excursion,
        penetration=penetration,
        jammed=jammed,
        final_xy=dxy,
        final_theta=dth,
        final_contact_gap=final_gap,
        error_bound=(eps[0], eps[1]),
        n_records=len(records),
        n_instants=n_instants,
        config=cfg,
        worst=worst,
        seconds=time.perf_counter() - t0,
        depth=depth,
    )


def crosscheck_plan(
    shape: Shape,
    waypoints: object,
    finger_radius: float,
    n_poses: int,
    seed: int,
    goal: Sequence[float] = (0.0, 0.0, 0.0),
    initial_set: PoseSet | None = None,
    error_bound: Sequence[float] | None = None,
    config: CrosscheckConfig | None = None,
    verifier_config: VerifierConfig | None = None,
    progress: bool = False,
) -> CrosscheckResult:
    """Verify the plan recording its reachable sets, then cross-check ``n_poses`` sampled motions.

    Poses are drawn with ``numpy.random.default_rng(seed)`` from ``initial_set`` (default: the
    initial set the verifier just computed; pass a certificate's stored set to check that one) and
    compared with ``error_bound`` (default: the verifier's bound; pass a certificate's
    ``final_error_bound``). If the verifier does not certify the plan the result says so and fails.
    """
    if not isinstance(n_poses, int | np.integer) or n_poses < 1:
        raise ValueError(f"n_poses must be a positive integer, got {n_poses!r}")
    records: list[ReachRecord] = []
    res: PlanResult = verify_plan(
        shape, waypoints, finger_radius, goal, verifier_config, progress=False, on_reach=records.append
    )
    pose_set = initial_set if initial_set is not None else res.initial_set
    bound = error_bound if error_bound is not None else res.final_error_bound
    complete = bool(records) and records[-1].kind == "final"
    if not res.is_certified or pose_set is None or bound is None or not complete:
        reason = res.failure_summary()
        empty = np.zeros((0, 3))
        return CrosscheckResult(
            empty,
            empty,
            np.zeros(0),
            np.zeros(0),
            np.zeros(0, bool),
            np.zeros(0),
            np.zeros(0),
            np.zeros(0),
            (math.nan, math.nan),
            len(records),
            0,
            config or CrosscheckConfig(),
            res.observability,
            verifier_certified=False,
            verifier_reason=reason or "no initial set or error bound",
        )
    rng = np.random.default_rng(seed)
    poses = np.atleast_2d(pose_set.sample(rng, n_poses))
    out = crosscheck_records(
        shape, waypoints, finger_radius, records, poses, bound, goal, config, seed=seed + 1, progress=progress
    )
    return replace(
        out,
        observability=res.observability,
        seconds=out.seconds + res.seconds,
        verifier_error_bound=res.final_error_bound,
    )


def wedge_search(
    shape: Shape,
    waypoints: np.ndarray,
    finger_radius: float,
    records: Sequence[ReachRecord],
    initial_set: PoseSet,
    error_bound: Sequence[float],
    goal: Sequence[float],
    config: VerifierConfig,
    invariance: PropertyResult,
) -> PropertyResult:
    """The verifier's adversarial wedge search: ``invariance`` if nothing is found, else UNKNOWN.

    ``config.wedge_search_poses`` poses are drawn from ``initial_set`` with
    ``numpy.random.default_rng(config.wedge_search_seed)`` and pushed through the plan by the
    outward-drift motion model (drift ``config.wedge_search_drift`` per instant) against the
    verifier's own ``records``. Two findings withdraw the certificate:

    * a sampled motion leaves the recorded reachable set: the over-approximation missed a pose the
      model reaches, a verifier bug, reported as UNKNOWN with reason ``"internal error: sampled
      motion left the verifier's reachable set ..."``;
    * a pose the fingers wedge mid-plan (the linearised pose-change QP is infeasible or does not
      converge): a possible crush, UNKNOWN with the jam as ``details``. A linearised QP is not an
      exact witness, so the search never refutes.

    Finding nothing is evidence, not proof; the verdict says so.
    """
    n = config.wedge_search_poses
    rng = np.random.default_rng(config.wedge_search_seed)
    poses = np.atleast_2d(initial_set.sample(rng, n))
    cc = CrosscheckConfig(wander=config.wedge_search_drift, drift="outward", contact_tol=config.contact_tol)
    seed = config.wedge_search_seed
    res = crosscheck_records(
        shape, waypoints, finger_radius, records, poses, error_bound, goal, cc, seed=seed + 1
    )
    search = {"poses": res.n_poses, "drift_mm": config.wedge_search_drift * 1e3, "seed": seed}
    jammed = int(res.jammed.sum())
    if res.outside:
        exc = res.worst.get("excursion", {})
        return PropertyResult(
            Verdict.UNKNOWN,
            f"internal error: sampled motion left the verifier's reachable set ({res.outside} of "
            f"{res.n_poses} sampled poses, up to {exc.get('excursion_mm', float('nan')):.3g} mm at "
            f"segment {exc.get('segment')}, s = {exc.get('s', float('nan')):.3g}); the reachable set is "
            "not an over-approximation, so nothing is certified",
            details={"wedge_search": {**search, "outside": res.outside, "wedged": jammed,
                                      "excursion": exc}},
        )
    if jammed == 0:
        return replace(
            invariance,
            reason=f"{invariance.reason}; the adversarial wedge search wedged none of {res.n_poses} "
            "sampled poses",
            details={**invariance.details, "wedge_search": {**search, "wedged": 0}},
        )
    jam = res.worst["jams"][0]
    x, y, th = jam["pose"]
    return PropertyResult(
        Verdict.UNKNOWN,
        f"possible wedge: the linearised pose change is {jam['reason']} for {jammed} of {res.n_poses} "
        f"sampled initial poses (adversarial outward drift), the first at segment {jam['segment']}, "
        f"s = {jam['s']:.3g}, pose ({x * 1e3:.3g} mm, {y * 1e3:.3g} mm, {math.degrees(th):.3g}°); not an "
        "exact witness, so neither certified nor refuted",
        details={"wedge_search": {**search, "wedged": jammed, "jam": {k: jam[k] for k in _JAM_KEYS}}},
    )

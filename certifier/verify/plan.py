"""Verification of an open-loop finger plan: invariance, convergence and observability.

Model: the object is quasi-static and sensorless, so in the worst case it may be anywhere in its
free component at every instant. Fingers move along straight segments between waypoints with one
common parameter per segment. Each segment is cut into sub-steps in which no finger moves more
than ``motion_step``; for a sub-step the slices of :mod:`certifier.verify.cspace` are built at the
sub-step's mid positions with the half-motion as an extra erosion, so every slice over-approximates
the free space at *every* instant of the sub-step. The reachable set ``R_k`` is the union of the
components of sub-step k that meet ``R_{k-1}`` (a configuration at the shared instant belongs to
both sub-steps' free sets, and a continuous motion inside one sub-step stays in one component).
``R_0`` is the caged component of the nominal pose at the first waypoint: the certified initial set.

Crush freedom (:mod:`certifier.verify.crush`, always on): for every window, every component of
``R_k`` must hold an exactly collision-free pose at every instant of the window (or be unenterable);
otherwise invariance is REFUTED with an instant at which no pose of ``R_k`` is free, or UNKNOWN.

Opt-in recording: ``verify_plan(..., on_reach=callback)`` calls ``callback`` with a
:class:`ReachRecord` for ``R_0``, for every motion window's ``R_k`` and for the static set at the
last waypoint, in order. Each record names the time span it covers and the finger positions
(window centres and motion radius). The callback only observes: verdicts, results and the work
done are the same with or without it (``None``, the default, costs one test per window).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import Polygon, box

from certifier.geometry import Shape
from certifier.geometry.symmetry import Symmetry, symmetry_group
from certifier.pose_set import PoseBox, PoseSlice, SlicedPoseSet
from certifier.verify.cage import as_pose, check_radius, verify_cage, workspace
from certifier.verify.crush import CrushContext, CrushFailure, CrushStats, Witness, plan_instant, prove_window
from certifier.verify.cspace import Node, SliceSpace, slice_center, slice_of
from certifier.verify.exact import finger_clearances, wrap_angle
from certifier.verify.observe import consistent_pose_search
from certifier.verify.types import PlanResult, PropertyResult, StepSummary, Verdict, VerifierConfig

Reach = dict[int, shapely.Geometry]  # interval index -> union of reachable translation polygons


@dataclass(frozen=True, eq=False)
class ReachRecord:
    """The verifier's over-approximate reachable set over one stretch of the plan.

    Every pose the object can take at any instant from (``seg_start``, ``s_start``) to
    (``seg_end``, ``s_end``) (segment index, straight-line parameter in [0, 1]) lies in ``reach``:
    orientation interval ``j`` of ``n_intervals`` (closed range ``[-pi + j w, -pi + (j+1) w]``,
    ``w = 2 pi / n_intervals``) maps to a shapely union of translations (x, y), valid for every θ of
    the interval. During the span every finger stays within ``radius`` of its row of ``centres``
    (N, 2). ``kind`` is ``"initial"`` (``R_0`` at the first waypoint), ``"window"`` (one motion
    window) or ``"final"`` (fingers resting at the last waypoint).
    """

    kind: str
    index: int
    seg_start: int
    s_start: float
    seg_end: int
    s_end: float
    centres: np.ndarray
    radius: float
    n_intervals: int
    reach: Reach

    def contains(self, pose: Sequence[float]) -> bool:
        """Whether the pose (x, y, θ) lies in the recorded set (closed slices)."""
        x, y, th = (float(v) for v in pose)
        pt = shapely.Point(x, y)
        return any(j in self.reach and self.reach[j].covers(pt) for j in slice_of(th, self.n_intervals))


ReachCallback = Callable[[ReachRecord], None]


def as_waypoints(waypoints: object) -> np.ndarray:
    """Waypoints as a finite float (T+1, N, 2) array with T >= 0 and N >= 1."""
    try:
        w = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError("waypoints must be an array (T+1, N, 2) of finger positions") from exc
    if w.ndim != 3 or w.shape[2] != 2 or w.shape[0] < 1 or w.shape[1] < 1:
        raise ValueError(f"waypoints must have shape (T+1, N, 2) with N >= 1, got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("waypoints must be finite")
    return w


def verify_plan(
    shape: Shape,
    waypoints: object,
    finger_radius: float = 0.0,
    goal: Sequence[float] = (0.0, 0.0, 0.0),
    config: VerifierConfig | None = None,
    nominal: Sequence[float] = (0.0, 0.0, 0.0),
    progress: bool = False,
    on_reach: ReachCallback | None = None,
) -> PlanResult:
    """Verify a finger plan for every pose of the caged component of ``nominal`` at the first waypoint.

    ``on_reach``, if given, receives a :class:`ReachRecord` for every reachable set computed (the
    initial one, one per motion window, the final static one); it does not change the result.
    """
    config = config or VerifierConfig()
    t0 = time.perf_counter()
    records: list[ReachRecord] | None = [] if config.wedge_search_poses > 0 else None
    if records is not None:
        user_callback = on_reach

        def on_reach(record: ReachRecord) -> None:
            records.append(record)
            if user_callback is not None:
                user_callback(record)

    w = as_waypoints(waypoints)
    r = check_radius(finger_radius)
    g, q0 = as_pose(goal), as_pose(nominal)
    n = config.plan_theta_intervals
    bounds, _, _ = workspace(shape, w.reshape(-1, 2), r, config.escape_margin)
    unknown = PropertyResult(Verdict.UNKNOWN, "not evaluated: invariance is not certified")
    observability = consistent_pose_search(shape, w[-1], r, g, config)

    def done(inv, conv, init=None, err=None, steps=()):
        return PlanResult(inv, conv, observability, init, err, tuple(steps), time.perf_counter() - t0)

    gap = finger_clearances(shape, w[0], r, q0)[0]
    if gap.min() < -1e-9:
        k = int(np.argmin(gap))
        inv = PropertyResult(
            Verdict.REFUTED,
            f"the nominal pose is in collision with finger {k} at the first "
            f"waypoint (penetration {-gap[k] * 1e3:.3g} mm)",
            witness={"finger": k},
        )
        return done(inv, inv)
    start = SliceSpace.from_config(
        shape,
        w[0],
        r,
        n,
        bounds,
        "over",
        config,
    )
    flood = start.flood(start.nodes_at(*q0), config.max_slices)
    if flood.escape is not None or flood.exhausted:
        inv = _static_refutation(shape, w[0], r, q0, config, 0, 0.0)
        conv = inv if inv.verdict is Verdict.REFUTED else unknown
        return done(inv, conv)
    reach = _union_by_slice(start, flood.nodes)
    if on_reach is not None:
        on_reach(ReachRecord("initial", 0, 0, 0.0, 0, 0.0, w[0].copy(), 0.0, n, reach))
    initial = initial_set(shape, w[0], r, n, bounds, reach, config)
    steps = [_summary(0, 0, reach, g, n)]
    windows = all_windows = motion_windows(w, config.motion_step)
    n_windows = len(windows)
    if progress:
        from tqdm import tqdm

        windows = tqdm(windows, desc="verify plan", unit="window")
    count = 0
    stage: _Stage | None = None  # the previous window (the static start needs no wedge check)
    crush = CrushContext(
        shape,
        w,
        r,
        (float(g[0]), float(g[1]), float(g[2])),
        bounds,
        config.crush_max_depth,
        config.crush_candidates,
        config.crush_refute_factor,
        config,
    )
    crush_stats = CrushStats()
    witness: Witness | None = None
    crush_open: PropertyResult | None = None  # the first window whose crush freedom is unproved
    for idx, win in enumerate(windows):
        space = SliceSpace.from_config(
            shape,
            win.centres,
            r,
            n,
            bounds,
            "over",
            config,
            motion=win.radius,
        )
        before = reach
        reach, nodes, failure, components = _advance(space, reach, config)
        count += 1
        where = f"segments {win.seg_start}-{win.seg_end} (s up to {win.s_end:.3g})"
        if failure is None and stage is not None:
            wedge = _wedge_verdict(shape, w, r, n, bounds, config, stage, space, all_windows[idx - 1])
            if wedge is not None:
                return done(wedge, unknown, initial, None, steps)
        stage = _Stage(space, nodes, before, plan_point(w, win.seg_start, win.s_start))
        if failure == "escape":
            later = [(x.seg_end, x.s_end) for x in all_windows[idx:]]
            inv = _escape_verdict(shape, w, r, q0, config, later)
            conv = inv if inv.verdict is Verdict.REFUTED else unknown
            return done(inv, conv, initial, None, steps)
        if failure == "empty":
            inv = PropertyResult(
                Verdict.REFUTED,
                f"no collision-free pose remains in {where}: the fingers would crush the object",
                witness={"segment": win.seg_end, "s": win.s_end},
                details={"step": win.seg_start},
            )
            return done(inv, inv, initial, None, steps)
        if failure == "budget":
            inv = PropertyResult(Verdict.UNKNOWN, f"slice budget exhausted in {where}")
            return done(inv, unknown, initial, None, steps)
        span = (win.seg_start + win.s_start, win.seg_end + win.s_end)
        witness, crushed = prove_window(crush, space, components, reach, before, span, witness, crush_stats)
        if crushed is not None:
            # an unproved window is not final: a later instant may still refute the plan exactly
            inv = _crush_verdict(crushed, len(w) - 1, idx, crush_stats)
            if inv.verdict is Verdict.REFUTED:
                return done(inv, inv, initial, None, steps)
            crush_open = crush_open or inv
        if on_reach is not None:
            on_reach(
                ReachRecord(
                    "window",
                    idx,
                    win.seg_start,
                    win.s_start,
                    win.seg_end,
                    win.s_end,
                    win.centres.copy(),
                    win.radius,
                    n,
                    reach,
                )
            )
        if win.s_end == 1.0:
            steps.append(_summary(win.seg_end + 1, count, reach, g, n))
            count = 0
    final = SliceSpace.from_config(
        shape,
        w[-1],
        r,
        n,
        bounds,
        "over",
        config,
    )
    reach, _, failure, _ = _advance(final, reach, config)
    if failure is None and stage is not None:
        wedge = _wedge_verdict(shape, w, r, n, bounds, config, stage, final, all_windows[-1])
        if wedge is not None:
            return done(wedge, unknown, initial, None, steps)
    if failure == "empty":
        inv = PropertyResult(
            Verdict.REFUTED,
            "no collision-free pose remains at the last waypoint: the fingers would crush the object",
            witness={"segment": len(w) - 1, "substep": 0},
            details={"step": len(w) - 2},
        )
        return done(inv, inv, initial, None, steps)
    if failure is not None:  # the static end state lies inside the last sub-step's set; keep it honest
        inv = PropertyResult(Verdict.UNKNOWN, f"final static check failed ({failure})")
        return done(inv, unknown, initial, None, steps)
    if crush_open is not None:
        return done(crush_open, unknown, initial, None, steps)
    if on_reach is not None:
        last, s_last = max(len(w) - 2, 0), (1.0 if len(w) > 1 else 0.0)
        on_reach(ReachRecord("final", n_windows, last, s_last, last, s_last, w[-1].copy(), 0.0, n, reach))
    inv = PropertyResult(
        Verdict.CERTIFIED,
        f"the over-approximate reachable set stays bounded through all {len(w) - 1} segments "
        f"({n_windows} motion windows, every finger within {config.motion_step * 500:.3g} mm of its "
        f"window centre; {n} orientation intervals), and every reachable component of every window "
        f"holds an exactly collision-free pose at every instant ({crush_stats.spans} witness spans, "
        f"{crush_stats.splits} splits; no crush)",
        details={
            "theta_intervals": n,
            "motion_step_mm": config.motion_step * 1e3,
            "windows": n_windows,
            "crush": crush_stats.to_dict(),
        },
    )
    conv, err = _convergence(shape, w[-1], r, g, final, reach, config)
    steps.append(_summary(len(w) - 1, 0, reach, g, n))
    if records is not None and conv.verdict is Verdict.CERTIFIED and initial is not None:
        from certifier.verify.crosscheck import wedge_search  # it drives the plan with our records

        inv = wedge_search(shape, w, r, records, initial, err, g, config, inv)
        if inv.verdict is not Verdict.CERTIFIED:
            conv = PropertyResult(Verdict.UNKNOWN, "not evaluated: the fingers wedge a sampled object")
    if (
        observability.verdict is Verdict.REFUTED
        and observability.witness is not None
        and len(observability.witness) == 3
    ):
        # say whether the other consistent pose could actually be reached from the initial set
        x, y, th = (float(v) for v in observability.witness)
        reachable = any(j in reach and reach[j].covers(shapely.Point(x, y)) for j in slice_of(th, n))
        observability = replace(
            observability, details={**observability.details, "witness_reachable": reachable}
        )
    return done(inv, conv, initial, err, steps)


def _advance(
    space: SliceSpace, reach: Reach, config: VerifierConfig
) -> tuple[Reach, list[Node], str | None, list[list[Node]]]:
    """Components of ``space`` meeting ``reach``, flood-filled: (their union, their nodes, failure,
    the nodes grouped by component); failure is 'escape', 'empty' or 'budget'."""
    seeds: list[Node] = []
    space.build(j + d for j in reach for d in (-1, 0, 1))  # the flood asks for these first
    for j, geom in reach.items():
        hits = np.nonzero(shapely.intersects(geom, space.slice_array(j)))[0]
        seeds.extend((j, int(i)) for i in hits)
    if not seeds:
        return {}, [], "empty", []
    flood = space.flood(seeds, config.max_slices)
    if flood.exhausted:
        return reach, [], "budget", []
    if flood.escape is not None:
        return reach, [], "escape", []
    return _union_by_slice(space, flood.nodes), flood.nodes, None, flood.components()


def _crush_verdict(fail: CrushFailure, n_segments: int, window: int, stats: CrushStats) -> PropertyResult:
    """REFUTED (no real pose survives an instant) or UNKNOWN (a component without a witness)."""
    a, b = (plan_instant(t, n_segments) for t in (fail.t0, fail.t1))
    x, y, th = fail.location
    span = f"segment {a[0]} s = {a[1]:.4g} to segment {b[0]} s = {b[1]:.4g}"
    details = {"window": window, "span": [list(a), list(b)], "crush": stats.to_dict()}
    if fail.refuted_at is not None:
        seg, s = plan_instant(fail.refuted_at, n_segments)
        return PropertyResult(
            Verdict.REFUTED,
            f"no collision-free pose of the reachable set remains at segment {seg}, s = {s:.4g} "
            f"(static over-approximation at {fail.refute_intervals} orientation intervals): the fingers "
            "would crush the object",
            witness={"segment": seg, "s": s, "crush": True},
            details={**details, "step": seg, "refute_intervals": fail.refute_intervals},
        )
    return PropertyResult(
        Verdict.UNKNOWN,
        f"no exactly collision-free pose found in a reachable component (near ({x * 1e3:.3g} mm, "
        f"{y * 1e3:.3g} mm, {math.degrees(th):.3g}°)) during {span} (motion window {window}), and no "
        f"crush shown either (the static over-approximation at {fail.refute_intervals} orientation "
        "intervals still meets the reachable set): the fingers may crush an object there",
        witness={"segment": b[0], "s": b[1], "pose": [x, y, th]},
        details={**details, "step": a[0]},
    )


@dataclass(frozen=True, eq=False)
class _Stage:
    """One motion window's reachable components: its slice space, their nodes, the reachable set
    they were seeded from (the previous window's) and the finger positions at the window's start."""

    space: SliceSpace
    nodes: list[Node]
    before: Reach
    start: np.ndarray


def _wedge_risk(stage: _Stage, following: SliceSpace, static_start: SliceSpace) -> Node | None:
    """A node of a reachable component of ``stage`` that may hold a real pose that gets crushed.

    A real motion inside a window stays in one component C of the window's over-approximate free
    set. If C meets nothing of the ``following`` space (an over-approximation of the free set at the
    shared instant), no real pose is in C at the window's end: an object in C at the window's start
    would be wedged by the fingers. That is harmless only if no real pose can be in C at the start:
    C ∩ (the previous reachable set) ∩ (the static over-approximate free set at the start instant,
    ``static_start``) is empty. Returns a node of a component for which this is not shown, else None.
    """
    space = stage.space
    members = set(stage.nodes)
    cont = {
        node
        for node in stage.nodes
        if shapely.intersects(following.slice_array(node[0]), space.polygon(node)).any()
    }
    seen = set(cont)
    for node in stage.nodes:
        if node in seen:
            continue
        component, queue, continues = [node], [node], False
        seen.add(node)
        while queue:
            for nb in space.neighbours(queue.pop()):
                if nb not in members:
                    continue
                if nb in cont:
                    continues = True
                if nb not in seen:
                    seen.add(nb)
                    component.append(nb)
                    queue.append(nb)
        if continues:
            continue
        for j, i in component:
            before = stage.before.get(j)
            if before is None:
                continue
            piece = space.polygon((j, i)).intersection(before)
            if not piece.is_empty and any(p.intersects(piece) for p in static_start.slice(j)):
                return (j, i)
    return None


def plan_point(w: np.ndarray, segment: int, s: float) -> np.ndarray:
    """Finger positions (N, 2) at parameter ``s`` of ``segment`` of the plan."""
    if segment >= len(w) - 1:
        return w[-1].copy()
    return w[segment] + s * (w[segment + 1] - w[segment])


def _wedge_verdict(
    shape: Shape,
    w: np.ndarray,
    r: float,
    n: int,
    bounds: tuple[float, float, float, float],
    config: VerifierConfig,
    stage: _Stage,
    following: SliceSpace,
    win: MotionWindow,
) -> PropertyResult | None:
    """UNKNOWN invariance if a reachable component of window ``win`` may be wedged (see
    :func:`_wedge_risk`), else None."""
    static_start = SliceSpace.from_config(shape, stage.start, r, n, bounds, "over", config)
    node = _wedge_risk(stage, following, static_start)
    if node is None:
        return None
    c = shapely.Point(stage.space.polygon(node).representative_point())
    th = math.degrees(slice_center(node[0], n))
    return PropertyResult(
        Verdict.UNKNOWN,
        f"a reachable part of the free space vanishes after segments {win.seg_start}-{win.seg_end} "
        f"(s up to {win.s_end:.3g}), near ({c.x * 1e3:.3g} mm, {c.y * 1e3:.3g} mm, {th:.3g}°): the "
        "fingers may wedge an object there",
        witness={"segment": win.seg_end, "s": win.s_end, "pose": [c.x, c.y, math.radians(th)]},
        details={"step": win.seg_start},
    )


def _union_by_slice(space: SliceSpace, nodes: list[Node]) -> Reach:
    by: dict[int, list[Polygon]] = {}
    for j, i in nodes:
        by.setdefault(j, []).append(space.polygon((j, i)))
    out = {}
    for j, polys in by.items():
        geom = shapely.union_all(polys) if len(polys) > 1 else polys[0]
        shapely.prepare(geom)
        out[j] = geom
    return out


def _theta_bounds(reach: Reach, n: int, ref: float) -> tuple[float, float]:
    w = 2 * math.pi / n
    offs = [wrap_angle(-math.pi + (j + 0.5) * w - ref) for j in reach]
    return (ref + min(offs) - w / 2, ref + max(offs) + w / 2)


def _summary(waypoint: int, substeps: int, reach: Reach, g: np.ndarray, n: int) -> StepSummary:
    xy = 0.0
    for geom in reach.values():
        pts = shapely.get_coordinates(geom)
        xy = max(xy, float(np.max(np.linalg.norm(pts - g[:2], axis=1))))
    area = sum(geom.area for geom in reach.values()) * (2 * math.pi / n)
    return StepSummary(waypoint, substeps, len(reach), _theta_bounds(reach, n, float(g[2])), xy, float(area))


def _convergence(
    shape: Shape,
    fingers: np.ndarray,
    r: float,
    g: np.ndarray,
    final: SliceSpace,
    reach: Reach,
    config: VerifierConfig,
) -> tuple[PropertyResult, tuple[float, float]]:
    n = final.n_intervals
    sym = symmetry_group(shape)
    eps_xy, eps_th = final_error_mod_symmetry(reach, g, n, sym)
    err = (eps_xy, eps_th)
    details = {
        "eps_mm": eps_xy * 1e3,
        "eps_deg": math.degrees(eps_th),
        "slices": len(reach),
        "symmetry_order": sym.order,
    }
    lo, hi = _theta_bounds(reach, n, float(g[2]))
    gap = finger_clearances(shape, fingers, r, g)[0]
    if gap.min() < -1e-9:
        return PropertyResult(
            Verdict.REFUTED,
            f"the final fingers penetrate the object at the goal "
            f"(finger {int(np.argmin(gap))}, {-gap.min() * 1e3:.3g} mm)",
            details=details,
        ), err
    copies = [sym.rotate_pose(g, a) for a in sym.angles]  # the goal's symmetric copies place one set
    if not any(
        j in reach and reach[j].covers(shapely.Point(q[0], q[1]))
        for q in copies
        for j in slice_of(float(q[2]), n)
    ):
        return PropertyResult(
            Verdict.REFUTED,
            "the goal (and each of its symmetric copies) lies outside the over-approximate final reachable "
            "set, so no initial pose ends there",
            witness={"theta_range": [lo, hi]},
            details=details,
        ), err
    if eps_xy <= config.convergence_tol_xy and eps_th <= config.convergence_tol_theta:
        return PropertyResult(
            Verdict.CERTIFIED,
            f"every reachable final pose lies within {eps_xy * 1e3:.3g} mm and "
            f"{math.degrees(eps_th):.3g} deg of the goal"
            + ("" if sym.order == 1 else f" up to the shape's {sym.order}-fold rotational symmetry"),
            details=details,
        ), err
    return PropertyResult(
        Verdict.UNKNOWN,
        f"the final reachable set is only bounded by {eps_xy * 1e3:.3g} mm and "
        f"{math.degrees(eps_th):.3g} deg (tolerance {config.convergence_tol_xy * 1e3:.3g} mm, "
        f"{math.degrees(config.convergence_tol_theta):.3g} deg)",
        details=details,
    ), err


def final_error_mod_symmetry(reach: Reach, g: np.ndarray, n: int, sym: Symmetry) -> tuple[float, float]:
    """Bound (translation m, orientation rad) on the distance of every pose of ``reach`` to ``g``,
    each pose compared with the goal through its nearest symmetric copy (:mod:`certifier.geometry.symmetry`).

    Orientation interval ``j`` (width ``w``, centre ``θ_j``) is reduced by the group rotation ``α_j``
    nearest for its centre: every θ of it is within ``|reduced offset| + w/2`` of the goal. The copy
    of a pose (t, θ) is at ``t + (R(θ) − R(θ + α))c``; over the interval that shift moves by at most
    ``|c|·w`` from its value at the centre, added to the translation bound when ``α ≠ 0``.
    """
    w = 2 * math.pi / n
    c = np.asarray(sym.centre, dtype=float)
    eps_xy = eps_th = 0.0
    for j, geom in reach.items():
        centre = -math.pi + (j + 0.5) * w
        d = centre - float(g[2])
        off = float(sym.angle_offset(d))
        alpha = off - d
        moved = sym.rotate_pose((0.0, 0.0, centre), alpha)
        slack = 0.0 if abs(wrap_angle(alpha)) < 1e-12 else float(np.linalg.norm(c)) * w
        pts = shapely.get_coordinates(geom) + moved[:2]
        eps_xy = max(eps_xy, float(np.max(np.linalg.norm(pts - g[:2], axis=1))) + slack)
        eps_th = max(eps_th, abs(off) + w / 2)
    return eps_xy, eps_th


def _static_refutation(
    shape: Shape, fingers: np.ndarray, r: float, q: np.ndarray, config: VerifierConfig, segment: int, s: float
) -> PropertyResult:
    """Invariance verdict from a static cage check of the fingers frozen at one instant."""
    cfg = replace(config, max_theta_intervals=max(config.max_theta_intervals, config.theta_intervals))
    res = verify_cage(shape, fingers, r, q, cfg)
    where = f"segment {segment} at s = {s:.3g}" if segment or s else "the first waypoint"
    if res.verdict is Verdict.REFUTED:
        return PropertyResult(
            Verdict.REFUTED,
            f"the object at the nominal pose can escape at {where}: {res.reason}",
            witness={"segment": segment, "s": s, "escape_path": res.escape_path},
            details={**res.resolution, "step": segment},
        )
    return PropertyResult(
        Verdict.UNKNOWN,
        f"the reachable set reaches the escape boundary at {where}; "
        f"static check: {res.verdict.value} ({res.reason})",
        details={**res.resolution, "step": segment},
    )


def _escape_verdict(
    shape: Shape,
    w: np.ndarray,
    r: float,
    q0: np.ndarray,
    config: VerifierConfig,
    instants: list[tuple[int, float]],
    max_checks: int = 12,
) -> PropertyResult:
    """Look for a real escape at the failing instant or later ones (window ends, in order).

    Witness model: the object rests at the nominal pose, untouched by the moving fingers (checked
    every ``path_check_step`` of finger motion) until instant (t, s), and escapes from there with
    the fingers at their positions at that instant (the sensorless worst case).
    """
    t0, s0 = instants[0]
    if len(instants) > max_checks:
        pick = np.unique(np.linspace(0, len(instants) - 1, max_checks).round().astype(int))
        instants = [instants[i] for i in pick]
    last: PropertyResult | None = None
    for t, s in instants:
        if _nominal_clearance(shape, w, r, q0, config, t, s) < -1e-9:
            break
        last = _static_refutation(shape, plan_point(w, t, s), r, q0, config, t, s)
        if last.verdict is Verdict.REFUTED:
            return last
    return PropertyResult(
        Verdict.UNKNOWN,
        f"the over-approximate reachable set reaches the escape boundary by segment {t0} (s = {s0:.3g}); "
        "no real escape found" + ("" if last is None else f" (last static check: {last.reason})"),
        witness={"segment": t0, "s": s0},
        details={"step": t0},
    )


def _nominal_clearance(
    shape: Shape, w: np.ndarray, r: float, q0: np.ndarray, config: VerifierConfig, t: int, s: float
) -> float:
    """Smallest finger clearance to the object resting at ``q0`` from the start up to instant (t, s)."""
    clear = math.inf
    for i in range(t + 1):  # every finger sampled at least every path_check_step along its segment
        end = 1.0 if i < t else s
        move = float(np.max(np.linalg.norm(w[i + 1] - w[i], axis=1))) * end
        us = np.linspace(0.0, end, max(2, math.ceil(move / config.path_check_step) + 1))
        pts = (w[i][None] + us[:, None, None] * (w[i + 1] - w[i])[None]).reshape(-1, 2)
        clear = min(clear, float(finger_clearances(shape, pts, r, q0).min()))
    return clear


@dataclass(frozen=True, eq=False)
class MotionWindow:
    """A stretch of the plan in which every finger stays within ``radius`` of its ``centres`` entry."""

    seg_start: int
    s_start: float
    seg_end: int
    s_end: float
    centres: np.ndarray
    radius: float


def motion_windows(w: np.ndarray, step: float) -> list[MotionWindow]:
    """Cut the piecewise-linear finger paths into consecutive windows of finger motion radius <= step/2.

    Segments are first cut into equal pieces no longer than ``step``; consecutive pieces (also across
    waypoints, useful for finely sampled recorded trajectories) are merged while every finger's
    knots stay in a disk of radius ``step/2``. A linear path between knots stays in their convex
    hull, hence in that disk, so the window's slices may use the disk centres with that radius.
    """
    knots: list[tuple[int, float, np.ndarray]] = [(0, 0.0, w[0])]
    for t in range(len(w) - 1):
        move = float(np.max(np.linalg.norm(w[t + 1] - w[t], axis=1)))
        m = max(1, math.ceil(move / step))
        for k in range(1, m + 1):
            knots.append((t, k / m, w[t] + (k / m) * (w[t + 1] - w[t])))
    out: list[MotionWindow] = []
    i = 0
    while i < len(knots) - 1:
        j = i + 1
        centres, radius = _disk(knots, i, j)
        while j + 1 < len(knots):
            c2, r2 = _disk(knots, i, j + 1)
            if r2 > step / 2:
                break
            j, centres, radius = j + 1, c2, r2
        seg_start = knots[i][0] if knots[i][1] < 1.0 else knots[i][0] + 1
        s_start = knots[i][1] if knots[i][1] < 1.0 else 0.0
        out.append(MotionWindow(seg_start, s_start, knots[j][0], knots[j][1], centres, radius))
        i = j
    return out


def _disk(knots: list[tuple[int, float, np.ndarray]], i: int, j: int) -> tuple[np.ndarray, float]:
    pts = np.stack([k[2] for k in knots[i : j + 1]])  # (L, N, 2)
    centres = (pts.min(axis=0) + pts.max(axis=0)) / 2
    return centres, float(np.max(np.linalg.norm(pts - centres[None], axis=2)))


def initial_set(
    shape: Shape,
    fingers: np.ndarray,
    r: float,
    n: int,
    bounds: tuple[float, float, float, float],
    reach: Reach,
    config: VerifierConfig,
) -> SlicedPoseSet | None:
    """The certified initial set: the caged component intersected with the surely-free slices.

    Every pose in it is collision-free and in the caged component. One polygon (the largest piece)
    per orientation interval, plus the largest θ-symmetric PoseBox around the nominal pose.
    """
    under = SliceSpace.from_config(
        shape,
        fingers,
        r,
        n,
        bounds,
        "under",
        config,
        clearance=0.0,
    )
    pieces: dict[int, Polygon] = {}
    under.build(reach)
    for j, geom in reach.items():
        free = under.slice(j)
        if not free:
            continue
        inter = geom.intersection(shapely.union_all(free))
        polys = [p for p in getattr(inter, "geoms", [inter]) if isinstance(p, Polygon) and p.area > 0]
        if polys:
            pieces[j] = max(polys, key=lambda p: p.area)
    if not pieces:
        return None
    slices = tuple(PoseSlice(*under.theta_range(j), pieces[j]) for j in sorted(pieces, key=under.theta_range))
    return SlicedPoseSet(slices, _inscribed_box(pieces, under))


#: Slack (metres) of the bound that lets :func:`_inscribed_box` skip a candidate box: more than the
#: bisection's resolution in :func:`_square_half_size` (its first bracket, at most the workspace
#: size, over 2**30: below 1e-9 m for any workspace under 1 m) plus the rounding of GEOS overlays.
_BOX_BOUND_SLACK = 1e-9


def _inscribed_box(pieces: dict[int, Polygon], space: SliceSpace) -> PoseBox | None:
    """Largest box [±h]x[±h]x[±hθ] around the origin inside the sliced set (hθ a multiple of the interval).

    For each half-width m (in intervals) the box's h is the square half-size of the intersection of
    the 2m pieces around θ = 0. That intersection lies in the intersection of the two outermost
    pieces of every window up to m, so the square half-size of those pairs (plus
    ``_BOX_BOUND_SLACK``) bounds h; a window whose bound cannot beat the best volume so far is skipped
    without intersecting all its pieces (it would not have been chosen), which gives the same box.
    """
    n = space.n_intervals
    w = 2 * math.pi / n
    centre = slice_of(0.0, n)
    right = max(centre) if len(centre) > 1 else centre[0]
    best, best_vol = None, 0.0
    common: shapely.Geometry | None = None
    bound = math.inf
    for m in range(1, n // 2 + 1):
        js = (
            [(right - m + k) % n for k in range(2 * m)]
            if len(centre) > 1
            else [(right - m + 1 + k) % n for k in range(2 * m - 1)]
        )
        if any(j not in pieces for j in js):
            break
        hth = m * w if len(centre) > 1 else (m - 0.5) * w
        if best is not None:
            pair = pieces[js[0]] if len(js) == 1 else pieces[js[0]].intersection(pieces[js[-1]])
            bound = min(bound, _square_half_size(pair) + _BOX_BOUND_SLACK)
            if bound * bound * hth <= best_vol:
                continue
        common = pieces[js[0]]
        for j in js[1:]:
            common = common.intersection(pieces[j])
        h = _square_half_size(common)
        if h > 0 and h * h * hth > best_vol:
            best, best_vol = PoseBox((h, h, hth)), h * h * hth
    return best


def _square_half_size(poly: shapely.Geometry) -> float:
    """Largest h with the square [±h]^2 inside ``poly`` (0 if the origin is outside)."""
    if poly.is_empty or not poly.covers(shapely.Point(0.0, 0.0)):
        return 0.0
    lo, hi = 0.0, max(abs(v) for v in poly.bounds)
    for _ in range(30):
        mid = (lo + hi) / 2
        if poly.covers(box(-mid, -mid, mid, mid)):
            lo = mid
        else:
            hi = mid
    return lo

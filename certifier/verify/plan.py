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
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon, box

from certifier.geometry import Shape
from certifier.geometry.symmetry import Symmetry, symmetry_group
from certifier.pose_set import PoseBox, PoseSlice, SlicedPoseSet
from certifier.verify.cage import as_pose, check_radius, verify_cage, workspace
from certifier.verify.crush import (
    CrushContext,
    CrushFailure,
    CrushStats,
    Witness,
    plan_instant,
    prove_window,
    refute_component,
)
from certifier.verify.cspace import Node, SliceSpace, slice_center, slice_of
from certifier.verify.exact import finger_clearances, wrap_angle
from certifier.verify.limits import (
    LimitReached,
    VerificationLimit,
    active_meter,
    charge,
    metered,
    set_stage,
)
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
    limit: VerificationLimit | None = None,
) -> PlanResult:
    """Verify a finger plan for every pose of the caged component of ``nominal`` at the first waypoint.

    ``on_reach``, if given, receives a :class:`ReachRecord` for every reachable set computed (the
    initial one, one per motion window, the final static one); it does not change the result.

    ``limit`` (:class:`certifier.verify.limits.VerificationLimit`) bounds this call's work and
    wall-clock time. Within it the result is the same as without it; when a bound is reached
    (or one of an enclosing :func:`~certifier.verify.limits.metered` block), every property not
    decided yet is UNKNOWN with a reason naming the limit and the stage, and its details carry
    ``"limit"`` (the work counts); such a result is never certified and not
    :attr:`~certifier.verify.types.PlanResult.is_inconclusive` (a finer resolution costs more).

    Stages (one method of :class:`_PlanRun` each; the first that decides the plan answers):
    the nominal pose's clearance, the caged component at the first waypoint (``R_0``, the
    certified initial set), one reachable-set step per motion window (with the wedge and crush
    checks), the static set at the last waypoint, then convergence, the wedge search and
    observability.
    """
    with metered(limit):
        run = _PlanRun(shape, waypoints, finger_radius, goal, config or VerifierConfig(), nominal, on_reach)
        try:
            run.observe()
            for stage in (run.nominal_clearance, run.start, lambda: run.motion(progress), run.last_waypoint):
                decided = stage()
                if decided is not None:
                    return decided
            return run.conclude()
        except LimitReached as exc:
            return run.limited(exc)


def start_set(
    shape: Shape,
    fingers: object,
    finger_radius: float = 0.0,
    config: VerifierConfig | None = None,
    nominal: Sequence[float] = (0.0, 0.0, 0.0),
) -> tuple[PropertyResult | None, SlicedPoseSet | None]:
    """The certified initial set a plan starting with the static ``fingers`` would have: the stage
    of :func:`verify_plan` that floods the caged component of ``nominal`` at the first waypoint
    (same resolution, same surely-free part), without the motion, convergence or observability.

    Returns (None, the set) when the component is bounded, else (the invariance verdict, None): the
    nominal pose in collision, an escape (REFUTED with its path) or an unresolved flood (UNKNOWN).
    A plan that starts here certifies at most this set; only :func:`verify_plan` certifies one.
    """
    f = np.asarray(fingers, dtype=float)
    run = _PlanRun(shape, np.stack([f, f]), finger_radius, nominal, config or VerifierConfig(), nominal, None)
    run.observability = PropertyResult(Verdict.UNKNOWN, "not evaluated: the start set only")
    for stage in (run.nominal_clearance, run.start):
        decided = stage()
        if decided is not None:
            return decided.invariance, None
    return None, run.initial


class _PlanRun:
    """The state that the stages of one :func:`verify_plan` call share (plan, resolution, reachable
    set, certified initial set, per-waypoint summaries, crush bookkeeping). Each stage returns the
    :class:`PlanResult` when it decides the plan, else None."""

    def __init__(
        self,
        shape: Shape,
        waypoints: object,
        finger_radius: float,
        goal: Sequence[float],
        config: VerifierConfig,
        nominal: Sequence[float],
        on_reach: ReachCallback | None,
    ) -> None:
        self.t0 = time.perf_counter()
        self.shape, self.config = shape, config
        # the wedge search (at the end) drives the plan with the records of every reachable set
        self.records: list[ReachRecord] | None = [] if config.wedge_search_poses > 0 else None
        self.user_on_reach = on_reach
        self.w = as_waypoints(waypoints)
        self.r = check_radius(finger_radius)
        self.g, self.q0 = as_pose(goal), as_pose(nominal)
        self.n = config.plan_theta_intervals
        self.bounds = workspace(shape, self.w.reshape(-1, 2), self.r, config.escape_margin)[0]
        self.unknown = PropertyResult(Verdict.UNKNOWN, "not evaluated: invariance is not certified")
        self.observability: PropertyResult | None = None  # the first stage, :meth:`observe`
        self.reach: Reach = {}
        self.initial: SlicedPoseSet | None = None
        self.steps: list[StepSummary] = []
        self.windows = motion_windows(self.w, config.motion_step)
        self.stage: _Stage | None = None  # the previous window (the static start needs no wedge check)
        self.crush_stats = CrushStats()
        self.crush_open: PropertyResult | None = None  # the first window whose crush freedom is unproved
        self.witness: Witness | None = None  # the crush proof's last witness (carried across windows)
        self.crush_ctx: CrushContext | None = None  # the crush proof's inputs (set by :meth:`motion`)
        self.substeps = 0  # windows since the last waypoint
        self.final: SliceSpace | None = None  # the static space at the last waypoint

    @property
    def recording(self) -> bool:
        return self.records is not None or self.user_on_reach is not None

    def record(self, record: ReachRecord) -> None:
        """Hand a reachable set to the wedge search's records and to the caller's ``on_reach``."""
        if self.records is not None:
            self.records.append(record)
        if self.user_on_reach is not None:
            self.user_on_reach(record)

    def space(self, fingers: np.ndarray, **kw: Any) -> SliceSpace:
        """The over-approximate free space of the fingers at ``fingers`` (``motion=`` for a window)."""
        return SliceSpace.from_config(
            self.shape, fingers, self.r, self.n, self.bounds, "over", self.config, **kw
        )

    def done(
        self,
        inv: PropertyResult,
        conv: PropertyResult,
        err: tuple[float, float] | None = None,
    ) -> PlanResult:
        assert self.observability is not None
        meter = active_meter()
        return PlanResult(
            inv,
            conv,
            self.observability,
            self.initial,
            err,
            tuple(self.steps),
            time.perf_counter() - self.t0,
            0.0 if meter is None else meter.work,
        )

    def limited(self, exc: LimitReached) -> PlanResult:
        """The result of a verification stopped by a limit: invariance UNKNOWN with the limit's
        reason (convergence not evaluated), observability too when it was not decided yet."""
        details = {"limit": {"kind": exc.kind, **exc.details}}
        hit = PropertyResult(Verdict.UNKNOWN, exc.reason, details=details)
        if self.observability is None:
            self.observability = hit
        return self.done(hit, replace(self.unknown, details={"limit": {"kind": exc.kind}}))

    # ---- stage 0: observability of the final fingers (independent of the motion) -----------------
    def observe(self) -> None:
        """Whether the final fingers determine the goal pose (:func:`consistent_pose_search`)."""
        set_stage("the observability search")
        self.observability = consistent_pose_search(self.shape, self.w[-1], self.r, self.g, self.config)

    def refuted_or_unknown(self, inv: PropertyResult) -> PlanResult:
        """Invariance ``inv`` not certified: convergence is refuted with it, else not evaluated."""
        return self.done(inv, inv if inv.verdict is Verdict.REFUTED else self.unknown)

    def wedged(self, following: SliceSpace, previous: MotionWindow) -> PlanResult | None:
        """UNKNOWN invariance when a reachable component of the ``previous`` window may be wedged
        before ``following``, REFUTED when an object brought into it is shown crushed
        (:func:`_wedge_verdict`); None when it is not, or at the static start."""
        if self.stage is None:
            return None
        wedge = _wedge_verdict(
            self.shape, self.w, self.r, self.n, self.bounds, self.config, self.stage, following, previous,
            self.crush_ctx,
        )
        return None if wedge is None else self.refuted_or_unknown(wedge)

    # ---- stage 1: the nominal pose ------------------------------------------------------------
    def nominal_clearance(self) -> PlanResult | None:
        """REFUTED when the nominal pose overlaps a finger at the first waypoint."""
        gap = finger_clearances(self.shape, self.w[0], self.r, self.q0)[0]
        if gap.min() >= -1e-9:
            return None
        k = int(np.argmin(gap))
        inv = PropertyResult(
            Verdict.REFUTED,
            f"the nominal pose is in collision with finger {k} at the first "
            f"waypoint (penetration {-gap[k] * 1e3:.3g} mm)",
            witness={"finger": k},
        )
        return self.done(inv, inv)

    # ---- stage 2: R_0, the certified initial set ------------------------------------------------
    def start(self) -> PlanResult | None:
        """Flood the caged component of the nominal pose at the first waypoint; its surely-free part
        is the certified initial set. An escape or an exhausted budget decides the plan."""
        w, n = self.w, self.n
        set_stage("the initial set (the caged component at the first waypoint)")
        start = self.space(w[0])
        flood = start.flood(start.nodes_at(*self.q0), self.config.max_slices)
        if flood.escape is not None or flood.exhausted:
            set_stage("the escape refutation at the first waypoint")
            return self.refuted_or_unknown(
                _static_refutation(self.shape, w[0], self.r, self.q0, self.config, 0, 0.0)
            )
        self.reach = _union_by_slice(start, flood.nodes)
        if self.recording:
            self.record(ReachRecord("initial", 0, 0, 0.0, 0, 0.0, w[0].copy(), 0.0, n, self.reach))
        set_stage("the certified initial set (its surely-free part and inscribed box)")
        self.initial = initial_set(self.shape, w[0], self.r, n, self.bounds, self.reach, self.config)
        self.steps.append(_summary(0, 0, self.reach, self.g, n))
        return None

    # ---- stage 3: one reachable-set step per motion window ---------------------------------------
    def motion(self, progress: bool) -> PlanResult | None:
        """Advance the reachable set through every motion window (:meth:`window`)."""
        g = self.g
        crush = self.crush_ctx = CrushContext(
            self.shape,
            self.w,
            self.r,
            (float(g[0]), float(g[1]), float(g[2])),
            self.bounds,
            self.config.crush_max_depth,
            self.config.crush_candidates,
            self.config.crush_refute_factor,
            self.config,
            (float(self.q0[0]), float(self.q0[1]), float(self.q0[2])),
        )
        windows: Sequence[MotionWindow] = self.windows
        if progress:
            from tqdm import tqdm

            windows = tqdm(windows, desc="verify plan", unit="window")
        for idx, win in enumerate(windows):
            decided = self.window(idx, win, crush)
            if decided is not None:
                return decided
        return None

    def window(self, idx: int, win: MotionWindow, crush: CrushContext) -> PlanResult | None:
        """``R_k`` of one window (:func:`_advance`), then the previous window's wedge check, the
        reachable set's failures (escape, emptied, budget) and this window's crush-freedom proof."""
        where = f"motion window {idx} of {len(self.windows)} (segment {win.seg_end}, s up to {win.s_end:.3g})"
        set_stage(f"the reachable set of {where}")
        space = self.space(win.centres, motion=win.radius)
        before = self.reach
        self.reach, nodes, failure, components = _advance(space, before, self.config)
        self.substeps += 1
        wedged = self.wedged(space, self.windows[idx - 1]) if failure is None else None
        if wedged is not None:
            return wedged
        self.stage = _Stage(space, nodes, before, plan_point(self.w, win.seg_start, win.s_start))
        if failure is not None:
            return self.window_failure(idx, win, failure)
        span = (win.seg_start + win.s_start, win.seg_end + win.s_end)
        set_stage(f"the crush proof of {where}")
        self.witness, crushed = prove_window(
            crush, space, components, self.reach, before, span, self.witness, self.crush_stats
        )
        if crushed is not None:
            # an unproved window is not final: a later instant may still refute the plan exactly
            inv = _crush_verdict(crushed, len(self.w) - 1, idx, self.crush_stats)
            if inv.verdict is Verdict.REFUTED:
                return self.done(inv, inv)
            self.crush_open = self.crush_open or inv
        if self.recording:
            self.record(
                ReachRecord(
                    "window",
                    idx,
                    win.seg_start,
                    win.s_start,
                    win.seg_end,
                    win.s_end,
                    win.centres.copy(),
                    win.radius,
                    self.n,
                    self.reach,
                )
            )
        if win.s_end == 1.0:
            self.steps.append(_summary(win.seg_end + 1, self.substeps, self.reach, self.g, self.n))
            self.substeps = 0
        return None

    def window_failure(self, idx: int, win: MotionWindow, failure: str) -> PlanResult:
        """The verdict of a window whose reachable set escapes, empties or exhausts the budget."""
        where = f"segments {win.seg_start}-{win.seg_end} (s up to {win.s_end:.3g})"
        if failure == "escape":
            set_stage(f"the escape refutation of motion window {idx} of {len(self.windows)} ({where})")
            later = [(x.seg_end, x.s_end) for x in self.windows[idx:]]
            return self.refuted_or_unknown(
                _escape_verdict(self.shape, self.w, self.r, self.q0, self.config, later)
            )
        if failure == "empty":
            inv = PropertyResult(
                Verdict.REFUTED,
                f"no collision-free pose remains in {where}: the fingers would crush the object",
                witness={"segment": win.seg_end, "s": win.s_end},
                details={"step": win.seg_start},
            )
            return self.done(inv, inv)
        return self.done(PropertyResult(Verdict.UNKNOWN, f"slice budget exhausted in {where}"), self.unknown)

    # ---- stage 4: the fingers at rest at the last waypoint ----------------------------------------
    def last_waypoint(self) -> PlanResult | None:
        """The static reachable set at the last waypoint (with the last window's wedge check); an
        unproved crush window of stage 3 decides here, after every window had its chance to refute."""
        w = self.w
        set_stage("the static set at the last waypoint")
        self.final = self.space(w[-1])
        self.reach, _, failure, _ = _advance(self.final, self.reach, self.config)
        wedged = self.wedged(self.final, self.windows[-1]) if failure is None else None
        if wedged is not None:
            return wedged
        if failure == "empty":
            inv = PropertyResult(
                Verdict.REFUTED,
                "no collision-free pose remains at the last waypoint: the fingers would crush the object",
                witness={"segment": len(w) - 1, "substep": 0},
                details={"step": len(w) - 2},
            )
            return self.done(inv, inv)
        if failure is not None:  # the static end state lies inside the last sub-step's set; keep it honest
            return self.done(
                PropertyResult(Verdict.UNKNOWN, f"final static check failed ({failure})"), self.unknown
            )
        if self.crush_open is not None:
            return self.done(self.crush_open, self.unknown)
        if self.recording:
            last, s_last = max(len(w) - 2, 0), (1.0 if len(w) > 1 else 0.0)
            self.record(
                ReachRecord(
                    "final",
                    len(self.windows),
                    last,
                    s_last,
                    last,
                    s_last,
                    w[-1].copy(),
                    0.0,
                    self.n,
                    self.reach,
                )
            )
        return None

    # ---- stage 5: invariance certified; convergence, wedge search, observability ------------------
    def conclude(self) -> PlanResult:
        """Invariance CERTIFIED; then convergence on the final set, the adversarial wedge search
        (when configured) and whether an observability counter-example is reachable."""
        inv = self.certified_invariance()
        if self.initial is None:  # a proof about no initial pose certifies nothing
            inv = PropertyResult(
                Verdict.UNKNOWN,
                "the certified initial set is empty: no pose of the caged component at the first "
                "waypoint is surely collision-free at this resolution (the proof covers no initial pose)",
                details=inv.details,
            )
        set_stage("the convergence check")
        conv, err = _convergence(self.shape, self.w[-1], self.r, self.g, self.final, self.reach, self.config)
        self.steps.append(_summary(len(self.w) - 1, 0, self.reach, self.g, self.n))
        if self.records is not None and conv.verdict is Verdict.CERTIFIED and self.initial is not None:
            from certifier.verify.crosscheck import wedge_search  # it drives the plan with our records

            set_stage("the adversarial wedge search")
            inv = wedge_search(
                self.shape, self.w, self.r, self.records, self.initial, err, self.g, self.config, inv
            )
            if inv.verdict is not Verdict.CERTIFIED:
                conv = PropertyResult(Verdict.UNKNOWN, "not evaluated: the fingers wedge a sampled object")
        self.observability = self.observability_reachability()
        return self.done(inv, conv, err)

    def certified_invariance(self) -> PropertyResult:
        """The CERTIFIED invariance result with the resolution and crush-proof statistics."""
        n, n_windows, config = self.n, len(self.windows), self.config
        return PropertyResult(
            Verdict.CERTIFIED,
            f"the over-approximate reachable set stays bounded through all {len(self.w) - 1} segments "
            f"({n_windows} motion windows, every finger within {config.motion_step * 500:.3g} mm of its "
            f"window centre; {n} orientation intervals), and every reachable component of every window "
            f"holds an exactly collision-free pose at every instant ({self.crush_stats.spans} witness spans, "
            f"{self.crush_stats.splits} splits; no crush)",
            details={
                "theta_intervals": n,
                "motion_step_mm": config.motion_step * 1e3,
                "windows": n_windows,
                "crush": self.crush_stats.to_dict(),
            },
        )

    def observability_reachability(self) -> PropertyResult:
        """The observability result, noting whether a refuting consistent pose is reachable."""
        obs = self.observability
        assert obs is not None
        if obs.verdict is not Verdict.REFUTED or obs.witness is None or len(obs.witness) != 3:
            return obs
        # say whether the other consistent pose could actually be reached from the initial set
        x, y, th = (float(v) for v in obs.witness)
        reach, n = self.reach, self.n
        reachable = any(j in reach and reach[j].covers(shapely.Point(x, y)) for j in slice_of(th, n))
        return replace(obs, details={**obs.details, "witness_reachable": reachable})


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
    if fail.refuted_at is not None and fail.entry is not None:
        seg, s = plan_instant(fail.refuted_at, n_segments)
        return PropertyResult(
            Verdict.REFUTED,
            f"an exactly checked motion ({len(fail.entry.times)} rests and moves) takes the object from "
            f"the nominal pose into a reachable component (near ({x * 1e3:.3g} mm, {y * 1e3:.3g} mm, "
            f"{math.degrees(th):.3g}°)) at segment {a[0]} s = {a[1]:.4g} (motion window {window}), and no "
            f"pose of that component is free at segment {seg}, s = {s:.4g} (static over-approximation at "
            f"{fail.refute_intervals} orientation intervals): the fingers would crush the object",
            witness={"segment": seg, "s": s, "crush": True, "pose": [x, y, th],
                     "entry": fail.entry.to_dict()},
            details={**details, "step": seg, "refute_intervals": fail.refute_intervals},
        )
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


def _wedge_risk(
    stage: _Stage, following: SliceSpace, static_start: SliceSpace
) -> tuple[Node, list[Node]] | None:
    """A node of a reachable component of ``stage`` that may hold a real pose that gets crushed,
    with that component's nodes.

    A real motion inside a window stays in one component C of the window's over-approximate free
    set. If C meets nothing of the ``following`` space (an over-approximation of the free set at the
    shared instant), no real pose is in C at the window's end: an object in C at the window's start
    would be wedged by the fingers. That is harmless only if no real pose can be in C at the start:
    C ∩ (the previous reachable set) ∩ (the static over-approximate free set at the start instant,
    ``static_start``) is empty. Returns a node of a component for which this is not shown and the
    component, else None.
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
                return (j, i), component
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
    crush: CrushContext | None = None,
) -> PropertyResult | None:
    """UNKNOWN invariance if a reachable component of window ``win`` may be wedged (see
    :func:`_wedge_risk`), else None; REFUTED when, with ``crush`` given, the component is shown
    crushed at the window's end with an object brought into it at the window's start
    (:func:`certifier.verify.crush.refute_component`)."""
    static_start = SliceSpace.from_config(shape, stage.start, r, n, bounds, "over", config)
    risk = _wedge_risk(stage, following, static_start)
    if risk is None:
        return None
    node, component = risk
    c = shapely.Point(stage.space.polygon(node).representative_point())
    th = math.degrees(slice_center(node[0], n))
    t0, t1 = win.seg_start + win.s_start, win.seg_end + win.s_end
    shown = None if crush is None else refute_component(crush, stage.space, component, t0, [t1])
    if shown is not None:
        return PropertyResult(
            Verdict.REFUTED,
            f"a reachable part of the free space vanishes after segments {win.seg_start}-{win.seg_end} "
            f"(s up to {win.s_end:.3g}), near ({c.x * 1e3:.3g} mm, {c.y * 1e3:.3g} mm, {th:.3g}°), and an "
            f"exactly checked motion ({len(shown[1].times)} rests and moves) takes the object from the "
            f"nominal pose into it at segment {win.seg_start} s = {win.s_start:.4g}; no pose of it is free "
            f"at the window's end (static over-approximation at {n * crush.refute_factor} orientation "
            "intervals): the fingers would crush the object",
            witness={"segment": win.seg_end, "s": win.s_end, "crush": True, "entry": shown[1].to_dict(),
                     "pose": [c.x, c.y, math.radians(th)]},
            details={"step": win.seg_start, "refute_intervals": n * crush.refute_factor},
        )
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
            charge("box_overlay")
            pair = pieces[js[0]] if len(js) == 1 else pieces[js[0]].intersection(pieces[js[-1]])
            bound = min(bound, _square_half_size(pair) + _BOX_BOUND_SLACK)
            if bound * bound * hth <= best_vol:
                continue
        common = pieces[js[0]]
        charge("box_overlay", len(js) - 1)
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
    charge("box_fit")
    lo, hi = 0.0, max(abs(v) for v in poly.bounds)
    for _ in range(30):
        mid = (lo + hi) / 2
        if poly.covers(box(-mid, -mid, mid, mid)):
            lo = mid
        else:
            hi = mid
    return lo

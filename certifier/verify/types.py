"""Verdicts, configuration and result records of the independent verifier."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any

import numpy as np

from certifier.pose_set import SlicedPoseSet


class Verdict(str, Enum):  # noqa: UP042 - the contract fixes str + Enum
    """Three-valued outcome: a proof, a real counterexample, or neither at the resolution reached."""

    CERTIFIED = "CERTIFIED"
    REFUTED = "REFUTED"
    UNKNOWN = "UNKNOWN"


@dataclass(frozen=True)
class VerifierConfig:
    """Resolutions, margins and budgets of the verifier (SI units: metres, radians, seconds)."""

    #: Orientation intervals covering [-pi, pi) at the first cage-check pass.
    theta_intervals: int = 64
    #: Rotated copies per interval: the rotation margin of every slice shrinks by this factor.
    theta_samples: int = 4
    #: Finest number of orientation intervals before the cage check gives up with UNKNOWN.
    max_theta_intervals: int = 1024
    #: Segments per quarter circle of shapely buffers; arc chords are compensated by 1/cos(step/2).
    quad_segs: int = 8
    #: Absolute extra margin (metres) on every erosion/dilation, absorbing floating-point error.
    abs_margin: float = 1e-7
    #: Distance (metres) beyond the reach of every finger at which a component counts as escaped.
    escape_margin: float = 0.01
    #: Extra clearance (metres) of the surely-free sets the refuter walks through.
    refuter_clearance: float = 2e-5
    #: Body-frame finger displacement (metres) between two samples of an exact path check.
    path_check_step: float = 1e-5
    #: Largest finger displacement (metres) within one sub-step of a plan.
    motion_step: float = 1e-3
    #: Orientation intervals used for plans (computed lazily, only where the reachable set goes).
    plan_theta_intervals: int = 512
    #: Convergence is CERTIFIED when the final reachable set is within these of the goal.
    convergence_tol_xy: float = 2e-3
    convergence_tol_theta: float = math.radians(2.0)
    #: A finger "touches" the object when its clearance is within this (metres) of zero.
    contact_tol: float = 2e-4
    #: Observability search: smallest cell half-size (metres) and initial cell size.
    observability_min_cell: float = 5e-5
    observability_start_cell: float = 4e-3
    observability_theta_cells: int = 64
    #: Consistent poses this close to the goal (or a symmetric copy) count as the goal.
    observability_radius_xy: float = 3e-3
    observability_radius_theta: float = math.radians(3.0)
    #: Most cells the observability search keeps at one level before giving up (UNKNOWN).
    observability_max_cells: int = 400_000
    #: Levels the observability search bisects only the cells far from the goal past the smallest
    #: cell size, when no witness is found in them (0: stop at the smallest size, UNKNOWN).
    observability_far_levels: int = 3
    #: Most orientation slices one flood fill may build before giving up (UNKNOWN).
    max_slices: int = 200_000
    #: Adversarial wedge search run after a plan is otherwise certified: this many initial poses
    #: (seeded by ``wedge_search_seed``) are pushed through the plan by the outward-drift
    #: cross-check of :mod:`certifier.verify.crosscheck`; a wedged pose REFUTES invariance. 0 = off.
    wedge_search_poses: int = 0
    #: Length (metres) of the adversary's outward drift per model instant of the wedge search.
    wedge_search_drift: float = 2e-5
    #: Seed of the wedge search's pose sample.
    wedge_search_seed: int = 0
    #: Crush proof (:mod:`certifier.verify.crush`, always on): bisections of a motion window's time
    #: span when no single exactly free pose of a reachable component covers it.
    crush_max_depth: int = 6
    #: Crush proof: nodes per component (largest first) whose exact free translations propose a
    #: witness pose, per sub-span.
    crush_candidates: int = 4
    #: Crush refutation: orientation intervals of the static slices at the failing instant, as a
    #: multiple of ``plan_theta_intervals``.
    crush_refute_factor: int = 4
    #: Crush refutation of one component (:mod:`certifier.verify.crush_entry`), tried only where the
    #: proof failed and the whole reachable set is not crushed: most rest-and-move steps of the
    #: exactly checked motion that brings the object from the nominal pose into the component
    #: (0: off), and Nelder-Mead evaluations per proposed pose.
    crush_entry_steps: int = 400
    crush_entry_evaluations: int = 200

    def __post_init__(self) -> None:
        if self.theta_intervals < 4 or self.max_theta_intervals < self.theta_intervals:
            raise ValueError("VerifierConfig: need 4 <= theta_intervals <= max_theta_intervals")
        if self.plan_theta_intervals < 4:
            raise ValueError("VerifierConfig: plan_theta_intervals must be at least 4")
        for name in (
            "abs_margin",
            "escape_margin",
            "refuter_clearance",
            "path_check_step",
            "motion_step",
            "contact_tol",
            "observability_min_cell",
            "observability_start_cell",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"VerifierConfig: {name} must be positive")
        if self.wedge_search_poses < 0 or not self.wedge_search_drift > 0:
            raise ValueError("VerifierConfig: wedge_search_poses must be >= 0, wedge_search_drift positive")
        if self.crush_entry_steps < 0 or self.crush_entry_evaluations < 1:
            raise ValueError("VerifierConfig: need crush_entry_steps >= 0, crush_entry_evaluations >= 1")
        if self.crush_max_depth < 0 or self.crush_candidates < 1 or self.crush_refute_factor < 1:
            raise ValueError(
                "VerifierConfig: need crush_max_depth >= 0, crush_candidates >= 1, crush_refute_factor >= 1"
            )
        if self.observability_far_levels < 0:
            raise ValueError("VerifierConfig: observability_far_levels must be >= 0")
        if self.theta_samples < 1:
            raise ValueError("VerifierConfig: theta_samples must be at least 1")
        if self.quad_segs < 2:
            raise ValueError("VerifierConfig: quad_segs must be at least 2")

    def finer(self) -> VerifierConfig:
        """This config with doubled plan orientation resolution and observability cells.

        Finer orientation intervals only tighten the verifier's over-approximations, so a verdict at
        the finer resolution is as sound as one at this one.
        """
        return replace(
            self,
            plan_theta_intervals=2 * self.plan_theta_intervals,
            observability_theta_cells=2 * self.observability_theta_cells,
        )


@dataclass(frozen=True)
class CageResult:
    """Outcome of :func:`certifier.verify.verify_cage`.

    ``escape_path`` is an (k, 3) array of poses, linearly interpolated, re-checked collision-free at
    ``path_check_step`` resolution, ending beyond every finger's reach (REFUTED only).
    ``theta_extent`` is the orientation range (radians, unwrapped around the pose) of the caged
    component's over-approximation (CERTIFIED only). ``resolution`` holds the orientation interval
    width and margins reached.
    """

    verdict: Verdict
    reason: str
    escape_path: np.ndarray | None = None
    theta_extent: tuple[float, float] | None = None
    resolution: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def is_certified(self) -> bool:
        """True only for a proven cage."""
        return self.verdict is Verdict.CERTIFIED

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "verdict": self.verdict.value,
            "reason": self.reason,
            "escape_path": None if self.escape_path is None else np.asarray(self.escape_path).tolist(),
            "theta_extent": None if self.theta_extent is None else list(self.theta_extent),
            "resolution": dict(self.resolution),
            "seconds": self.seconds,
        }


@dataclass(frozen=True)
class PropertyResult:
    """The verdict on one plan property, with a human-readable reason, a witness and numbers."""

    verdict: Verdict
    reason: str
    witness: Any = None
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (arrays become lists)."""
        w = self.witness
        if isinstance(w, np.ndarray):
            w = w.tolist()
        elif isinstance(w, dict):
            w = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in w.items()}
        return {
            "verdict": self.verdict.value,
            "reason": self.reason,
            "witness": w,
            "details": dict(self.details),
        }


@dataclass(frozen=True)
class StepSummary:
    """The over-approximate reachable set after one waypoint of a plan."""

    waypoint: int
    substeps: int
    slices: int
    theta_range: tuple[float, float] | None
    max_xy_error: float
    area: float


@dataclass(frozen=True)
class PlanResult:
    """Outcome of :func:`certifier.verify.verify_plan`."""

    invariance: PropertyResult
    convergence: PropertyResult
    observability: PropertyResult
    initial_set: SlicedPoseSet | None
    final_error_bound: tuple[float, float] | None
    steps: tuple[StepSummary, ...] = ()
    seconds: float = 0.0
    #: Work units spent (:class:`certifier.verify.limits.WorkCosts`); like ``seconds``, not part of
    #: any certificate.
    work: float = 0.0

    @property
    def is_certified(self) -> bool:
        """True only when all three properties are CERTIFIED."""
        return all(
            p.verdict is Verdict.CERTIFIED for p in (self.invariance, self.convergence, self.observability)
        )

    @property
    def is_inconclusive(self) -> bool:
        """True when nothing is REFUTED and something is UNKNOWN (a finer resolution may decide it).

        An UNKNOWN from the adversarial wedge search (a possible wedge, or a sampled motion outside
        the reachable set) is not a resolution problem, so it does not count as inconclusive; nor
        does a verification stopped by a limit (a finer resolution would cost more).
        """
        verdicts = [p.verdict for p in (self.invariance, self.convergence, self.observability)]
        search = self.invariance.details.get("wedge_search") or {}
        found = search.get("wedged", 0) > 0 or search.get("outside", 0) > 0
        return (
            Verdict.REFUTED not in verdicts
            and Verdict.UNKNOWN in verdicts
            and not found
            and not self.limit_reached
        )

    @property
    def limit_kind(self) -> str:
        """``"time"`` or ``"work"`` when a :class:`certifier.verify.limits.VerificationLimit` stopped
        the verification (its UNKNOWN properties carry ``details["limit"]``), else ``""``."""
        for p in (self.invariance, self.convergence, self.observability):
            got = p.details.get("limit")
            if got:
                return str(got.get("kind", ""))
        return ""

    @property
    def limit_reached(self) -> bool:
        """True when a :class:`certifier.verify.limits.VerificationLimit` stopped the verification."""
        return any("limit" in p.details for p in (self.invariance, self.convergence, self.observability))

    def verdicts(self) -> dict[str, dict[str, Any]]:
        """The three property results as JSON-ready dicts, keyed by property name."""
        return {
            "invariance": self.invariance.to_dict(),
            "convergence": self.convergence.to_dict(),
            "observability": self.observability.to_dict(),
        }

    def failure_summary(self) -> str:
        """'property VERDICT: reason' for every property that is not CERTIFIED, joined by '; '."""
        return "; ".join(
            f"{name} {p.verdict.value}: {p.reason}"
            for name, p in (
                ("invariance", self.invariance),
                ("convergence", self.convergence),
                ("observability", self.observability),
            )
            if p.verdict is not Verdict.CERTIFIED
        )

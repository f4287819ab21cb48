"""Metric functions of the comparison: success intervals, final pose error, per-episode records, summaries.

Definitions (stated once, used by the harness and the README):

* **Success rate** with the Wilson score 95% interval (scipy's ``binomtest``).
* **Final pose L1 error** ``|Δx| + |Δy| + r·|Δθ|`` in metres, with ``Δθ`` wrapped to [-π, π) and
  ``r`` the object's circumradius (largest distance of a point of the object from its centroid),
  so that ``r·|Δθ|`` is the largest displacement the rotation error causes on the object.
* **Cage violation**: an episode in which the per-step oracle reported the object not caged at
  least once (``None`` when no oracle was run).
* **Tracking distance**: mean over time steps and fingers of the distance between the agent's
  fingers and the certified trajectory at the same control step (the reference is held at its
  last point after it ends).
* **Share within tolerance** of a pose set: the fraction of poses sampled from it that already lie
  within the success tolerance of the goal (what "pinning the object where it lies" would pass).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from certifier.geometry.primitives import wrap_angle
from certifier.geometry.symmetry import Symmetry

#: Confidence level of the success-rate intervals.
CONFIDENCE = 0.95


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval ``(lo, hi)`` of a binomial proportion; ``(0, 1)`` when ``n == 0``.

    scipy's ``binomtest(successes, n).proportion_ci(confidence, method="wilson")``.
    """
    from scipy.stats import binomtest

    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return 0.0, 1.0
    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def pose_l1_error(pose: Any, goal: Any, radius: float, symmetry: Symmetry | None = None) -> float:
    """``|Δx| + |Δy| + radius·|wrap(Δθ)|`` (metres) between ``pose`` and ``goal``.

    With the shape's ``symmetry`` the pose's symmetric copy nearest the goal is compared (as in the
    environment's success test).
    """
    p, g = np.asarray(pose, dtype=float), np.asarray(goal, dtype=float)
    if p.shape != (3,) or g.shape != (3,):
        raise ValueError(f"poses must be (x, y, theta), got shapes {p.shape} and {g.shape}")
    if radius < 0 or not math.isfinite(radius):
        raise ValueError(f"radius must be finite and non-negative, got {radius}")
    if symmetry is not None:
        p = symmetry.nearest_copy(p, g)
    return float(abs(p[0] - g[0]) + abs(p[1] - g[1]) + radius * abs(wrap_angle(float(p[2] - g[2]))))


def share_within_tolerance(
    poses: Any, goal: Any, translation_tol: float, rotation_tol: float, symmetry: Symmetry | None = None
) -> float:
    """Fraction of ``poses`` (M, 3) within ``translation_tol`` (m) and ``rotation_tol`` (rad) of ``goal``.

    Translation error is Euclidean, rotation error wrapped to [-pi, pi), as in the success test
    (modulo the shape's ``symmetry`` when given).
    """
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise ValueError(f"poses must have shape (M, 3) with M >= 1, got {p.shape}")
    g = np.asarray(goal, dtype=float)
    if symmetry is not None:
        et, er = symmetry.errors(p, g)
        return float(np.mean((et <= translation_tol) & (er <= rotation_tol)))
    et = np.hypot(p[:, 0] - g[0], p[:, 1] - g[1])
    er = np.abs(wrap_angle(p[:, 2] - g[2]))
    return float(np.mean((et <= translation_tol) & (er <= rotation_tol)))


def tracking_distance(fingers: Any, reference: Any) -> float:
    """Mean finger distance (m) of a trajectory ``(T+1, N, 2)`` to a reference ``(K+1, N, 2)`` step by step.

    Steps past the end of the reference compare with its last point; a reference longer than the
    trajectory is cut to the trajectory's length.
    """
    f, r = np.asarray(fingers, dtype=float), np.asarray(reference, dtype=float)
    if f.ndim != 3 or r.ndim != 3 or f.shape[1:] != r.shape[1:] or f.shape[2] != 2:
        raise ValueError(f"trajectories must be (T+1, N, 2) with the same N, got {f.shape} and {r.shape}")
    idx = np.minimum(np.arange(len(f)), len(r) - 1)
    return float(np.linalg.norm(f - r[idx], axis=2).mean())


@dataclass
class EpisodeRecord:
    """Everything the harness keeps of one episode."""

    agent: str
    shape: str
    pose_set: str
    seed: int
    initial_pose: np.ndarray
    final_pose: np.ndarray
    success: bool
    length: int
    fingers: np.ndarray  #: (T+1, N, 2) finger positions, reset included
    l1_error: float
    inference_seconds: float  #: total time spent in the agent's act/predict
    caged_violation: bool | None = None  #: a proven escape after a cage; None: no per-step oracle was run
    cage_unproven: bool | None = None  #: no escape proven, but some step not proven caged; None: not run
    certified: bool | None = None  #: None: the episode-level oracle was not run
    tracking: float | None = None  #: mean distance to the certified trajectory (m)
    extra: dict = field(default_factory=dict)

    def row(self) -> dict[str, Any]:
        """A flat CSV row (no trajectory)."""
        return {
            "agent": self.agent,
            "shape": self.shape,
            "pose_set": self.pose_set,
            "seed": self.seed,
            "x0": float(self.initial_pose[0]),
            "y0": float(self.initial_pose[1]),
            "theta0": float(self.initial_pose[2]),
            "x": float(self.final_pose[0]),
            "y": float(self.final_pose[1]),
            "theta": float(self.final_pose[2]),
            "success": int(self.success),
            "length": self.length,
            "l1_error": self.l1_error,
            "inference_ms_per_step": 1e3 * self.inference_seconds / max(self.length, 1),
            "cage_violation": "" if self.caged_violation is None else int(self.caged_violation),
            "cage_unproven": "" if self.cage_unproven is None else int(self.cage_unproven),
            "certified": "" if self.certified is None else int(self.certified),
            "tracking": "" if self.tracking is None else self.tracking,
            **self.extra,
        }


def _rate(values: list[bool | None]) -> tuple[float, int]:
    known = [bool(v) for v in values if v is not None]
    return (float(np.mean(known)) if known else float("nan")), len(known)


def summarise(records: list[EpisodeRecord]) -> dict[str, Any]:
    """Aggregate metrics of one group of episodes (one agent × shape × pose set)."""
    if not records:
        raise ValueError("summarise needs at least one episode")
    n = len(records)
    k = sum(r.success for r in records)
    lo, hi = wilson_interval(k, n)
    l1 = np.array([r.l1_error for r in records])
    viol, n_viol = _rate([r.caged_violation for r in records])
    unproven, _ = _rate([getattr(r, "cage_unproven", None) for r in records])
    cert, n_cert = _rate([r.certified for r in records])
    track = [r.tracking for r in records if r.tracking is not None]
    steps = sum(r.length for r in records)
    pen = [float(r.extra["final_penetration"]) for r in records if "final_penetration" in r.extra]
    crushed, _ = _rate([r.extra.get("crushed") for r in records])
    return {
        "agent": records[0].agent,
        "shape": records[0].shape,
        "pose_set": records[0].pose_set,
        "episodes": n,
        "success_rate": k / n,
        "success_lo": lo,
        "success_hi": hi,
        "l1_median": float(np.median(l1)),
        "l1_p90": float(np.percentile(l1, 90)),
        "cage_violation_rate": viol,
        "cage_unproven_rate": unproven,
        "cage_checked": n_viol,
        "certified_share": cert,
        "certified_checked": n_cert,
        "tracking_mean": float(np.mean(track)) if track else float("nan"),
        "length_mean": float(np.mean([r.length for r in records])),
        "inference_ms_per_step": 1e3 * sum(r.inference_seconds for r in records) / max(steps, 1),
        #: Deepest finger penetration at the episode's end (m): 90th percentile and maximum.
        "penetration_p90": float(np.percentile(pen, 90)) if pen else float("nan"),
        "penetration_max": float(np.max(pen)) if pen else float("nan"),
        #: Share of episodes the simulator's crush guard ended (a finger 0.4 mm deep).
        "crushed_rate": crushed,
    }

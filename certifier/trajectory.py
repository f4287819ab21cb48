"""Episode-level oracle: does a recorded finger trajectory itself certify the grasp?

Any agent's fingers, recorded once per control step, form a plan in the verifier's semantics:
within a control step the environment moves all fingers along straight segments with one common
parameter. :func:`certify_trajectory` drops motionless steps (they leave the quasi-static
reachable sets unchanged) and hands the recording to the independent verifier
(:func:`certifier.verify.verify_plan`), with the reachable set started at the caged component of
the episode's true initial pose. ``tolerances`` (the environment's success tolerances, say) replace
the verifier's convergence tolerances: certified then means every pose of that component ends
within them of the goal, immobilised and observable. The trajectory certifies the grasp only when invariance,
convergence and observability are all CERTIFIED.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from certifier.geometry import Shape

#: A recorded step in which no finger moves more than this (metres) is dropped; well below the
#: verifier's absolute margin (1e-7 m by default), which absorbs the deviation.
MOTIONLESS_TOL = 2e-8


@dataclass(frozen=True)
class TrajectoryVerdict:
    """Outcome of :func:`certify_trajectory`. ``certified`` is True only with three CERTIFIED verdicts."""

    certified: bool
    reason: str
    waypoints: np.ndarray  # the compressed plan that was verified (K+1, N, 2)
    plan: Any = None  # the verifier's PlanResult (None when it did not run)

    def verdicts(self) -> dict[str, str]:
        """Property name -> verdict string ('' when the verifier did not run)."""
        if self.plan is None:
            return {"invariance": "", "convergence": "", "observability": ""}
        return {k: v["verdict"] for k, v in self.plan.verdicts().items()}


def compress_trajectory(fingers_traj: Any, tol: float = MOTIONLESS_TOL) -> np.ndarray:
    """Waypoints (K+1, N, 2) of a per-step recording (T+1, N, 2) without its motionless steps.

    A recorded position is dropped when every finger is within ``tol`` of the last kept one, so the
    kept plan never deviates from the recording by more than ``tol`` (below the verifier's absolute
    margin). Straight steps are kept as they are: splitting a straight motion into several
    segments changes neither the motion nor the verifier's sub-step resolution.
    """
    w = np.asarray(fingers_traj, dtype=float)
    if w.ndim != 3 or w.shape[2] != 2 or w.shape[0] < 1 or w.shape[1] < 1:
        raise ValueError(f"a finger trajectory must have shape (T+1, N, 2) with N >= 1, got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("the finger trajectory contains NaN or inf")
    kept = [w[0]]
    for p in w[1:]:
        if np.abs(p - kept[-1]).max() > tol:
            kept.append(p)
    if len(kept) == 1:
        kept.append(w[0])  # a motionless episode: one zero-length segment
    return np.stack(kept)


def certify_trajectory(
    shape: Shape,
    fingers_traj: Any,
    finger_radius: float = 0.0,
    goal: Sequence[float] = (0.0, 0.0, 0.0),
    initial_pose: Sequence[float] | None = None,
    config: Any = None,
    tolerances: tuple[float, float] | None = None,
) -> TrajectoryVerdict:
    """Verify a recorded finger trajectory (T+1, N, 2) with the independent verifier.

    ``initial_pose`` (default: the nominal (0, 0, 0)) selects the caged component at the first
    recorded fingers from which the reachable sets start. ``config`` is a
    :class:`certifier.verify.VerifierConfig` (None: defaults); ``tolerances`` = (metres, radians)
    overrides its convergence tolerances.
    """
    from dataclasses import replace

    from certifier.verify import VerifierConfig, verify_plan

    if tolerances is not None:
        config = replace(
            config or VerifierConfig(),
            convergence_tol_xy=float(tolerances[0]),
            convergence_tol_theta=float(tolerances[1]),
        )
    plan = compress_trajectory(fingers_traj)
    nominal = (0.0, 0.0, 0.0) if initial_pose is None else tuple(float(v) for v in initial_pose)
    result = verify_plan(shape, plan, finger_radius=finger_radius, goal=goal, config=config, nominal=nominal)
    if result.is_certified:
        return TrajectoryVerdict(
            True,
            "invariance, convergence and observability CERTIFIED by the independent verifier",
            plan,
            result,
        )
    failed = "; ".join(
        f"{name} {p.verdict.value}: {p.reason}"
        for name, p in (
            ("invariance", result.invariance),
            ("convergence", result.convergence),
            ("observability", result.observability),
        )
        if p.verdict.value != "CERTIFIED"
    )
    return TrajectoryVerdict(False, failed, plan, result)

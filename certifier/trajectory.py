"""Episode-level oracle: does a recorded finger trajectory itself certify the grasp?

Any agent's fingers, recorded once per control step, form a plan in the verifier's semantics:
within a control step the environment moves all fingers along straight segments with one common
parameter. :func:`certify_trajectory` drops motionless steps (they leave the quasi-static
reachable sets unchanged) and hands the recording to the independent verifier
(:func:`certifier.verify.verify_plan`), with the reachable set started at the caged component of
the episode's true initial pose. ``tolerances`` (the environment's success tolerances, say) replace
the verifier's convergence tolerances: certified then means every pose of that component ends
within them of the goal, immobilised and observable. The trajectory certifies the grasp only when invariance,
convergence and observability are all CERTIFIED. Invariance includes the verifier's crush proof
(:mod:`certifier.verify.crush`): a recording whose fingers squeeze a reachable component of the
object's free space to nothing (fingers pressed into the object, however shallowly) is REFUTED or
UNKNOWN, never certified.

When the last recorded fingers penetrate the object at the goal (by nanometres: an agent's fingers
reach a certified grasp only to the float32 resolution of its observations and actions), the goal
pose is infeasible in the verifier's rigid model and convergence would be REFUTED for that reason
alone. :func:`contact_goal` then moves the verified goal to the nearest pose (at most
``GOAL_SHIFT_LIMIT`` away) at which no final finger penetrates, and the convergence tolerances are
reduced by that shift, so that "within the reduced tolerances of the shifted goal" still implies
"within the requested tolerances of the requested goal" (triangle inequality). The verifier itself
is unchanged.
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
#: Largest shift (metres, and radians) of the verified goal from the requested one in
#: :func:`contact_goal`: recorded fingers sit a few nanometres off a certified grasp (float32
#: proprioception and actions), far below any tolerance this shift is subtracted from.
GOAL_SHIFT_LIMIT = 1e-6
#: Finite-difference step (metres, radians) of the clearance Jacobian in :func:`contact_goal`.
JACOBIAN_STEP = 1e-8
#: Clearance (metres) :func:`contact_goal` aims for at the moved goal (touching), and the weight of
#: reaching it against the size of the move (a rotation moves a contact by its lever arm, ~5 cm).
CLEARANCE_TARGET = 0.0
CLEARANCE_WEIGHT = 1e3
#: Length unit (metres) of the linear programme in :func:`contact_goal`.
LP_UNIT = 1e-9
#: Penetration (metres) of a final finger at the goal that the verifier's convergence check
#: tolerates (``certifier/verify/plan.py``: a clearance below -1e-9 m is REFUTED). A moved goal must
#: keep within half of it.
GOAL_PENETRATION_TOL = 1e-9


@dataclass(frozen=True)
class TrajectoryVerdict:
    """Outcome of :func:`certify_trajectory`. ``certified`` is True only with three CERTIFIED verdicts."""

    certified: bool
    reason: str
    waypoints: np.ndarray  # the compressed plan that was verified (K+1, N, 2)
    plan: Any = None  # the verifier's PlanResult (None when it did not run)
    goal: np.ndarray | None = None  # the goal pose that was verified (see contact_goal)

    def verdicts(self) -> dict[str, str]:
        """Property name -> verdict string ('' when the verifier did not run)."""
        if self.plan is None:
            return {"invariance": "", "convergence": "", "observability": ""}
        return {k: v["verdict"] for k, v in self.plan.verdicts().items()}


def compress_trajectory(fingers_traj: Any, tol: float = MOTIONLESS_TOL) -> np.ndarray:
    """Waypoints (K+1, N, 2) of a per-step recording (T+1, N, 2) without its motionless steps.

    A recorded position is dropped when every finger is within ``tol`` of the last kept one, so the
    kept plan never deviates from the recording by more than ``tol`` (below the verifier's absolute
    margin); the last recorded position is always the plan's end, exactly. Straight steps are kept
    as they are: splitting a straight motion into several segments changes neither the motion nor
    the verifier's sub-step resolution.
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
    elif not np.array_equal(kept[-1], w[-1]):
        # end exactly where the fingers ended: the goal checks of the verifier are far finer than
        # ``tol`` (a final correction step of a few nm, dropped, left a finger 1.1 nm inside the
        # object at the goal and convergence REFUTED)
        kept.append(w[-1])
    return np.stack(kept)


def contact_goal(
    shape: Shape, fingers: Any, finger_radius: float, goal: Sequence[float], band: float = 2e-4
) -> np.ndarray | None:
    """A pose near ``goal`` at which no finger of ``fingers`` (N, 2) penetrates the object.

    ``goal`` itself when no finger penetrates there by more than the verifier tolerates
    (``GOAL_PENETRATION_TOL``); otherwise the nearest pose at which the smallest clearance of the
    fingers within ``band`` of the object reaches ``CLEARANCE_TARGET``, or failing that is largest,
    from a linearisation of the clearances (a small linear programme, a few Newton steps), at most
    ``GOAL_SHIFT_LIMIT`` per coordinate from ``goal``; where that fails (central slopes at a kink
    of the clearance), the pose of largest smallest clearance found by :func:`_refined_goal`.
    ``None`` when even the best pose leaves a finger deeper than half the tolerance (the fingers
    squeeze tighter than the object).
    """
    from certifier.lp import solve_lp
    from certifier.verify import finger_clearances

    f = np.asarray(fingers, dtype=float).reshape(-1, 2)
    g = np.asarray(goal, dtype=float)
    q = g.copy()

    def gaps(pose: np.ndarray) -> np.ndarray:
        return finger_clearances(shape, f, finger_radius, pose[None, :])[0]

    if gaps(q).min() >= -GOAL_PENETRATION_TOL:
        return q
    for _ in range(4):
        gap = gaps(q)
        if gap.min() >= 0.0:
            return q
        near = gap < band
        jac = np.stack(
            [
                (gaps(q + JACOBIAN_STEP * e) - gaps(q - JACOBIAN_STEP * e)) / (2 * JACOBIAN_STEP)
                for e in np.eye(3)
            ],
            axis=1,
        )[near]
        # variables (dq+, dq-, t) in nanometres (HiGHS's tolerances are ~1e-7 in absolute terms),
        # dq = dq+ - dq-: first reach the clearance target t (weight CLEARANCE_WEIGHT), then move
        # as little as possible (L1), |q + dq - g| <= limit
        room = np.concatenate([g + GOAL_SHIFT_LIMIT - q, q - g + GOAL_SHIFT_LIMIT]) / LP_UNIT
        res = solve_lp(
            c=np.array([1.0] * 6 + [-CLEARANCE_WEIGHT]),
            A=np.hstack([-jac, jac, np.ones((len(jac), 1))]),
            row_lo=np.full(len(jac), -np.inf),
            row_hi=gap[near] / LP_UNIT,
            lb=np.array([0.0] * 6 + [-np.inf]),
            ub=np.append(np.maximum(0.0, room), CLEARANCE_TARGET / LP_UNIT),
        )
        if res is None:
            break
        x = res[0]
        q = q + (x[:3] - x[3:6]) * LP_UNIT
    if gaps(q).min() >= -GOAL_PENETRATION_TOL / 2:
        return q
    return _refined_goal(shape, f, finger_radius, g)


def _refined_goal(
    shape: Shape, fingers: np.ndarray, finger_radius: float, goal: np.ndarray
) -> np.ndarray | None:
    """The fallback of :func:`contact_goal` where its central slopes mislead it (a finger in a
    reflex corner, where the clearance has a kink): the pose of largest smallest clearance
    (:func:`certifier.verify.witness_refine.refine_pose`, one-sided slopes) when it keeps every
    finger within half the tolerance and lies within ``GOAL_SHIFT_LIMIT`` per coordinate of ``goal``."""
    from certifier.verify.witness_refine import refine_pose

    pose, clearance = refine_pose(shape, finger_radius, fingers, fingers, goal)
    q = np.asarray(pose, dtype=float)
    if clearance >= -GOAL_PENETRATION_TOL / 2 and np.abs(q - goal).max() <= GOAL_SHIFT_LIMIT:
        return q
    return None


def certify_trajectory(
    shape: Shape,
    fingers_traj: Any,
    finger_radius: float = 0.0,
    goal: Sequence[float] = (0.0, 0.0, 0.0),
    initial_pose: Sequence[float] | None = None,
    config: Any = None,
    tolerances: tuple[float, float] | None = None,
    escalations: int = 1,
) -> TrajectoryVerdict:
    """Verify a recorded finger trajectory (T+1, N, 2) with the independent verifier.

    ``initial_pose`` (default: the nominal (0, 0, 0)) selects the caged component at the first
    recorded fingers from which the reachable sets start. ``config`` is a
    :class:`certifier.verify.VerifierConfig` (None: defaults); ``tolerances`` = (metres, radians)
    overrides its convergence tolerances. When the verdict is inconclusive (nothing REFUTED,
    something UNKNOWN) the trajectory is verified again at doubled orientation resolution, up to
    ``escalations`` times, as :func:`certifier.certify.certify` does for its plans.
    """
    if escalations < 0:
        raise ValueError(f"certify_trajectory: escalations must be >= 0, got {escalations}")
    from dataclasses import replace

    from certifier.verify import VerifierConfig, verify_plan

    if tolerances is not None:
        config = replace(
            config or VerifierConfig(),
            convergence_tol_xy=float(tolerances[0]),
            convergence_tol_theta=float(tolerances[1]),
        )
    config = config or VerifierConfig()
    plan = compress_trajectory(fingers_traj)
    nominal = (0.0, 0.0, 0.0) if initial_pose is None else tuple(float(v) for v in initial_pose)
    goal = np.asarray(goal, dtype=float)
    verified_goal = contact_goal(shape, plan[-1], finger_radius, goal, band=config.contact_tol)
    shift = "" if verified_goal is None else _shift_note(verified_goal, goal)
    if verified_goal is not None and shift:
        d_xy = float(np.hypot(*(verified_goal[:2] - goal[:2])))
        d_th = float(abs(verified_goal[2] - goal[2]))
        config = replace(
            config,
            convergence_tol_xy=config.convergence_tol_xy - d_xy,
            convergence_tol_theta=config.convergence_tol_theta - d_th,
        )
    else:
        verified_goal = goal  # nothing to shift, or no pose without penetration: verify as asked
    result = verify_plan(
        shape, plan, finger_radius=finger_radius, goal=verified_goal, config=config, nominal=nominal
    )
    for _ in range(escalations):
        if not result.is_inconclusive:
            break
        config = config.finer()
        result = verify_plan(
            shape, plan, finger_radius=finger_radius, goal=verified_goal, config=config, nominal=nominal
        )
    if result.is_certified:
        return TrajectoryVerdict(
            True,
            "invariance, convergence and observability CERTIFIED by the independent verifier" + shift,
            plan,
            result,
            verified_goal,
        )
    return TrajectoryVerdict(False, result.failure_summary() + shift, plan, result, verified_goal)


def _shift_note(verified_goal: np.ndarray, goal: np.ndarray) -> str:
    """'' when the goal was not moved, else a note with the shift (nm, nrad)."""
    if np.array_equal(verified_goal, goal):
        return ""
    d = verified_goal - goal
    return (
        f" (goal moved by {1e9 * float(np.hypot(d[0], d[1])):.3g} nm and {1e9 * abs(float(d[2])):.3g} "
        "nrad to where the final fingers do not penetrate the object; tolerances reduced by the same)"
    )

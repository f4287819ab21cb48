"""Pose refinement proposing crush witnesses in near-immobilising grasps (a proposal only).

In a form-closure squeeze the exactly free poses of the object form a pocket nanometres wide, or
none at all. The crush proof's ordinary candidates (:mod:`certifier.verify.crush`: the previous
witness, the goal, the centres of exact free regions at an interval's *centre* angle) miss such a
pocket as soon as the fingers sit a nanometre off the certified grasp, as recorded fingers do
(float32 proprioception): at the goal some finger is then a nanometre or two inside, while a pose
a fraction of a nanometre and some ten nanoradians away is free up to the verifier's tolerance.

:func:`refine_pose` climbs from a start pose to a pose maximising the smallest clearance of the
fingers over their straight pieces (:func:`piece_gaps`), by trust-region linear programmes on
one-sided finite-difference slopes, a step being kept only when the exact smallest clearance
grows, then a Nelder-Mead polish (the slopes stall where a penetrating finger's clearance has a
convex kink: the MIP I-beam's squeeze, -1.13 nm after the programmes, -0.999 nm after the polish).
It proves nothing: the crush proof accepts the pose only after its own exact check
(:func:`certifier.verify.crush.span_clearance` and membership of the component), so a wrong slope
or a local optimum can only cost a witness, never certify a crushed object.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely

from certifier.geometry import Shape
from certifier.lp import solve_lp
from certifier.verify.exact import body_points
from certifier.verify.limits import charge


@dataclass(frozen=True)
class RefineConfig:
    """Constants of :func:`refine_pose` (metres; orientations scaled by the shape's circumradius)."""

    #: Pieces with a clearance below this (m) enter the linear programme; the others are far.
    band: float = 2e-4
    #: Finite-difference step (m, and m / circumradius in orientation).
    slope_step: float = 1e-10
    #: Initial and smallest trust radius (m) per coordinate; the radius grows by ``grow`` after an
    #: accepted step and shrinks by ``shrink`` after a rejected one.
    radius: float = 1e-8
    min_radius: float = 1e-13
    grow: float = 2.0
    shrink: float = 0.25
    #: Most linear programmes per refinement.
    iterations: int = 40
    #: Length unit (m) of the linear programme's variables (HiGHS's tolerances are ~1e-7 absolute).
    lp_unit: float = 1e-9
    #: Largest total move (m per coordinate) from the start pose: the pocket is near it.
    max_move: float = 1e-5
    #: Nelder-Mead polish after the linear programmes (they stall where a penetrating finger's
    #: clearance has a convex kink): most clearance evaluations, and the initial simplex size (m).
    polish_evaluations: int = 600
    polish_step: float = 1e-9


REFINE = RefineConfig()


def piece_distances(
    shape: Shape, starts: np.ndarray, ends: np.ndarray, pose: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """The finger pieces [start, end] (M, 2) in the body frame of ``pose`` (u = R(θ)ᵀ(p − t), a
    rigid motion, so segments stay segments) as shapely lines, and each one's distance (m) to the
    object polygon (0 for a piece touching or crossing it)."""
    q = np.asarray(pose, dtype=float).reshape(1, 3)
    lines = shapely.linestrings(np.stack([body_points(starts, q)[0], body_points(ends, q)[0]], axis=1))
    return lines, shapely.distance(lines, shape.polygon)


def piece_gaps(
    shape: Shape, finger_radius: float, starts: np.ndarray, ends: np.ndarray, pose: Sequence[float]
) -> np.ndarray:
    """Clearance (m) of each finger piece to the object at rest at ``pose``: its distance minus the
    finger radius (:func:`piece_distances`; ``-r`` for a piece touching the polygon, whose true
    depth is not measured here)."""
    return piece_distances(shape, starts, ends, pose)[1] - finger_radius


def refine_pose(
    shape: Shape,
    finger_radius: float,
    starts: np.ndarray,
    ends: np.ndarray,
    pose: Sequence[float],
    cfg: RefineConfig = REFINE,
) -> tuple[tuple[float, float, float], float]:
    """A pose near ``pose`` with a larger smallest piece clearance, and that clearance (m).

    Returns ``pose`` itself when no step improves it. Charges ``crush_refine`` work per linear
    programme (:mod:`certifier.verify.limits`).
    """
    q0 = np.asarray(pose, dtype=float)
    scale = np.array([1.0, 1.0, 1.0 / max(float(shape.circumradius), 1e-12)])  # metres -> coordinates
    q = q0.copy()
    gaps = piece_gaps(shape, finger_radius, starts, ends, q)
    best = float(gaps.min())
    radius = cfg.radius
    for _ in range(cfg.iterations):
        if radius < cfg.min_radius:
            break
        charge("crush_refine")
        near = gaps < cfg.band
        if not np.any(near):
            break
        rows = []
        for sign in (1.0, -1.0):  # both one-sided slopes: a kink (a finger at a corner) is kept
            cols = []
            for k in range(3):
                h = np.zeros(3)
                h[k] = sign * cfg.slope_step * scale[k]
                cols.append((piece_gaps(shape, finger_radius, starts, ends, q + h)[near] - gaps[near])
                            / (sign * cfg.slope_step))
            rows.append(np.stack(cols, axis=1))
        jac = np.vstack(rows)  # d gap / d (x, y, θ·R) per unit of metres
        rhs = np.concatenate([gaps[near], gaps[near]]) / cfg.lp_unit
        room = cfg.max_move / cfg.lp_unit - np.abs(q - q0) / scale / cfg.lp_unit
        bound = np.minimum(radius / cfg.lp_unit, np.maximum(room, 0.0))
        # variables (d, t) in lp units: maximise t subject to gap + J d >= t, |d| <= bound
        res = solve_lp(
            c=np.array([0.0, 0.0, 0.0, -1.0]),
            A=np.hstack([-jac, np.ones((len(jac), 1))]),
            row_lo=np.full(len(jac), -np.inf),
            row_hi=rhs,
            lb=np.append(-bound, -np.inf),
            ub=np.append(bound, cfg.band / cfg.lp_unit),
        )
        if res is None:
            break
        cand = q + res[0][:3] * cfg.lp_unit * scale
        cand_gaps = piece_gaps(shape, finger_radius, starts, ends, cand)
        if float(cand_gaps.min()) > best:
            q, gaps, best = cand, cand_gaps, float(cand_gaps.min())
            radius *= cfg.grow
        else:
            radius *= cfg.shrink
    q, best = _polish(shape, finger_radius, starts, ends, q, best, scale, cfg)
    return (float(q[0]), float(q[1]), float(q[2])), best


def _polish(
    shape: Shape,
    finger_radius: float,
    starts: np.ndarray,
    ends: np.ndarray,
    q: np.ndarray,
    best: float,
    scale: np.ndarray,
    cfg: RefineConfig,
) -> tuple[np.ndarray, float]:
    """Nelder-Mead on the smallest piece clearance from ``q`` (derivative-free: kinks do not trap
    it); the better of its result and ``q``."""
    from scipy.optimize import minimize

    unit = cfg.polish_step * scale

    def loss(z: np.ndarray) -> float:
        return -float(piece_gaps(shape, finger_radius, starts, ends, q + z * unit).min()) / cfg.polish_step

    charge("crush_refine", max(1, cfg.polish_evaluations // 7))
    simplex = np.vstack([np.zeros(3), np.eye(3)])
    res = minimize(loss, np.zeros(3), method="Nelder-Mead",
                   options={"initial_simplex": simplex, "maxfev": cfg.polish_evaluations,
                            "xatol": 1e-4, "fatol": 1e-6})
    cand = q + np.asarray(res.x, dtype=float) * unit
    if np.abs(cand - q).max() > 0 and -float(res.fun) * cfg.polish_step > best:
        gap = float(piece_gaps(shape, finger_radius, starts, ends, cand).min())
        if gap > best:
            return cand, gap
    return q, best

"""Exact (floating-point) geometry of disk fingers against the object: clearances and path checks.

These functions decide collisions from the true object polygon, not from the inflated planning
shape, so the verifier never relies on obstacles larger than the real ones.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from certifier.geometry import Shape
from certifier.geometry.distance import ShapeDistance
from certifier.geometry.primitives import edge_normals, unrotate, wrap_angle  # noqa: F401  (wrap_angle: re-exported)
from certifier.geometry.symmetry import symmetry_group
from certifier.verify.limits import charge

_PER_SHAPE: dict[tuple[int, str], tuple[Shape, Any]] = {}


def per_shape(shape: Shape, name: str, build: Callable[[Shape], Any]) -> Any:
    """``build(shape)``, computed once per Shape object and ``name`` (an identity cache).

    For tables used in inner loops: looking one up costs no hashing of the shape's vertices. Like
    the shape's own cached properties it relies on shapes being immutable. The entry keeps the shape
    alive, so its ``id`` cannot be reused while the entry exists.
    """
    key = (id(shape), name)
    got = _PER_SHAPE.get(key)
    if got is not None and got[0] is shape:
        return got[1]
    value = build(shape)
    if len(_PER_SHAPE) > 256:
        _PER_SHAPE.clear()
    _PER_SHAPE[key] = (shape, value)
    return value


def _halfplanes(shape: Shape) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Per-part half-planes (unit normals, offsets) of ``shape``, computed once per shape object."""
    return per_shape(shape, "halfplanes", lambda sh: tuple(edge_normals(part) for part in sh.parts))


def body_signed_distance(shape: Shape, u: np.ndarray) -> np.ndarray:
    """Signed distance (metres, negative inside) of body-frame points ``u`` (..., 2) to the object.

    The one definition, :class:`certifier.geometry.distance.ShapeDistance`, looked up per shape
    object (:func:`per_shape`, no hashing in the verifier's inner loops).
    """
    return per_shape(shape, "distance", ShapeDistance).body(u)


def body_inside(shape: Shape, u: np.ndarray) -> np.ndarray:
    """Whether body-frame points ``u`` (..., 2) lie in the closed object (in some convex part)."""
    halfplanes = _halfplanes(shape)
    u = np.asarray(u, dtype=float)
    flat = u.reshape(-1, 2)
    inside = np.zeros(len(flat), dtype=bool)
    for n, b in halfplanes:
        inside |= np.all(flat @ n.T <= b[None, :], axis=1)
    return inside.reshape(u.shape[:-1])


def body_points(fingers: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Fingers (N, 2) in the body frame of each pose (M, 3): array (M, N, 2), u = R(θ)ᵀ(p − t)."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    fingers = np.asarray(fingers, dtype=float).reshape(-1, 2)
    d = fingers[None, :, :] - poses[:, None, :2]
    return unrotate(d, poses[:, 2][:, None])


def finger_clearances(
    shape: Shape, fingers: np.ndarray, finger_radius: float, poses: np.ndarray
) -> np.ndarray:
    """Gap (metres) between each disk finger and the object at each pose: (M, N); negative = penetration."""
    if np.asarray(fingers).size == 0:
        return np.zeros((len(np.atleast_2d(poses)), 0))
    return body_signed_distance(shape, body_points(fingers, poses)) - finger_radius


def interpolate_path(path: np.ndarray, fingers: np.ndarray, step: float) -> np.ndarray:
    """Samples along a piecewise-linear pose path, no finger moving more than ``step`` in the body frame."""
    path = np.asarray(path, dtype=float)
    fingers = np.asarray(fingers, dtype=float).reshape(-1, 2)
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        reach = 0.0
        if len(fingers):
            reach = float(np.max(np.linalg.norm(fingers - a[:2], axis=1))) + float(
                np.linalg.norm(b[:2] - a[:2])
            )
        bound = float(np.linalg.norm(b[:2] - a[:2])) + abs(b[2] - a[2]) * reach
        n = max(1, math.ceil(bound / step))
        s = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.append(a + s * (b - a))
    return np.vstack(out)


#: Bisection levels of :func:`check_path` below its sampling step (step / 2**40: far below 1 nm).
MAX_REFINE_LEVELS = 40
#: Largest number of poses :func:`check_path` evaluates before it gives up (not proved, never a pass).
MAX_PATH_SAMPLES = 2_000_000


def _segment_speed(a: np.ndarray, b: np.ndarray, fingers: np.ndarray) -> float:
    """Bound on how far any finger moves in the body frame per unit of the parameter s along a->b.

    The body point of finger p is u = R(θ)ᵀ(p − t), so |du| <= |dt| + |p − t|·|dθ|, and along the
    segment |p − t| <= |p − a_xy| + |b_xy − a_xy|.
    """
    step = float(np.linalg.norm(b[:2] - a[:2]))
    reach = float(np.max(np.linalg.norm(fingers - a[:2], axis=1))) + step
    return step + abs(float(b[2] - a[2])) * reach


def check_path(
    shape: Shape,
    fingers: np.ndarray,
    finger_radius: float,
    path: np.ndarray,
    step: float = 1e-5,
    tol: float = 1e-9,
) -> tuple[bool, float]:
    """Whether a piecewise-linear pose path stays collision-free with static disk fingers, *exactly*.

    Each segment is sampled so that no finger moves more than ``step`` in the body frame between
    samples. The clearance is 1-Lipschitz in the body-frame finger position, so on an interval
    where the fingers move at most ``L`` it is at least ``(c0 + c1 − L) / 2`` (c0, c1 the clearances
    at its ends). Intervals whose bound is below ``−tol`` are bisected until it is not; the path is
    accepted only when every interval's bound is at least ``−tol`` (touching is allowed, penetration
    deeper than ``tol`` anywhere between the samples is not). A sample deeper than ``−tol``, or more
    than ``MAX_REFINE_LEVELS`` bisections / ``MAX_PATH_SAMPLES`` poses, rejects the path.

    Returns (ok, smallest sampled clearance in metres).
    """
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    fingers = np.asarray(fingers, dtype=float).reshape(-1, 2)
    if fingers.size == 0:
        return True, math.inf
    best, budget = math.inf, MAX_PATH_SAMPLES
    for a, b in zip(path[:-1], path[1:], strict=True):
        speed = _segment_speed(a, b, fingers)
        n = max(1, math.ceil(speed / step))
        s = np.linspace(0.0, 1.0, n + 1)
        c = _min_clearance(shape, fingers, finger_radius, a, b, s)
        budget -= len(s)
        for _ in range(MAX_REFINE_LEVELS + 1):
            best = min(best, float(c.min()))
            if best < -tol or budget < 0:
                return False, best
            lower = 0.5 * (c[:-1] + c[1:] - np.diff(s) * speed)
            bad = np.nonzero(lower < -tol)[0]
            if len(bad) == 0:
                break
            mid = 0.5 * (s[bad] + s[bad + 1])
            cm = _min_clearance(shape, fingers, finger_radius, a, b, mid)
            budget -= len(mid)
            s, c = np.insert(s, bad + 1, mid), np.insert(c, bad + 1, cm)
        else:
            return False, best
    if len(path) == 1:
        best = float(finger_clearances(shape, fingers, finger_radius, path).min())
        return best >= -tol, best
    return True, best


def _min_clearance(
    shape: Shape, fingers: np.ndarray, finger_radius: float, a: np.ndarray, b: np.ndarray, s: np.ndarray
) -> np.ndarray:
    """Smallest finger clearance at the poses a + s·(b − a), in chunks (one value per s)."""
    out = np.empty(len(s))
    for idx in np.array_split(np.arange(len(s)), max(1, len(s) // 20_000 + 1)):
        charge("path_sample", len(idx))
        poses = a + s[idx, None] * (b - a)
        out[idx] = finger_clearances(shape, fingers, finger_radius, poses).min(axis=1)
    return out




def rotational_symmetries(shape: Shape) -> tuple[float, ...]:
    """Rotations about the centroid (radians, including 0) that map the object onto itself
    (:func:`certifier.geometry.symmetry.symmetry_group`)."""
    return symmetry_group(shape).angles


def pose_distance_mod_symmetry(shape: Shape, pose: np.ndarray, goal: np.ndarray) -> tuple[float, float]:
    """(translation, orientation) distance from ``goal`` to the nearest symmetric copy of ``pose``."""
    return symmetry_group(shape).distance(pose, goal)

"""Entry paths: a real motion of the object from the nominal pose to a given pose at a given instant.

The crush proof (:mod:`certifier.verify.crush`) refutes a plan per component: if the object can
really be inside a reachable component O of a motion window at some instant of the window, and at
a later instant t* of the window no pose of O is free (the static over-approximation at t* meets O
nowhere), the object has no collision-free pose at t* whatever it does in between (a real motion
inside a window never leaves its component): the fingers crush it. This module supplies the first
half, an *entry path*, exactly checked:

* at the first waypoint (fingers frozen) the object moves from the nominal pose to ``poses[0]``
  along ``start_path`` (straight pieces in (x, y, θ), :func:`certifier.verify.exact.check_path`:
  straight, turn then translate, or translate then turn, after up to a few straight moves from
  ``poses[0]`` to poses of larger clearance);
* it then rests at ``poses[i]`` over plan times ``[times[i], times[i+1]]`` while the fingers move on
  their straight pieces (:func:`certifier.verify.crush.span_clearance`: free of every finger along
  its actual path), and at ``times[i+1]``, with the fingers frozen there, moves straight to
  ``poses[i+1]`` (:func:`check_path`);
* the last pose is the target, reached at the last time.

Every check allows touching up to ``PENETRATION_TOL`` and no deeper penetration anywhere, so the path
is a continuous collision-free motion of the object: a possible behaviour of the unsensed object.
It is built backward from the target: at an earlier instant, the pose of largest smallest finger
clearance near the current one (Nelder-Mead on the static clearances, a proposal only), the time
step halved until both checks pass. Nothing here proves the plan correct; a path found only adds a
refutation, and no path found leaves the verdict as it was.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from certifier.geometry import Shape
from certifier.verify.cage import PENETRATION_TOL
from certifier.verify.exact import check_path, finger_clearances, wrap_angle
from certifier.verify.limits import charge


@dataclass(frozen=True)
class EntryConfig:
    """Search budget of :func:`entry_path` (plan times are segment + s)."""

    #: Most rest-and-move steps of one path (0: no search).
    steps: int = 400
    #: Halvings of a rejected time step before the search gives up.
    halvings: int = 12
    #: Nelder-Mead evaluations per proposed pose.
    evaluations: int = 200
    #: Fraction of the current clearance the fingers may close in one proposed time step.
    step_fraction: float = 0.5
    #: Body-frame finger displacement (m) between samples of the exact path checks.
    path_step: float = 1e-5
    #: A proposed pose stops improving at this clearance (m), and moves at most ``max_move`` (m in
    #: x, y and circumradius × θ) from the current one.
    enough: float = 2e-3
    max_move: float = 5e-3
    #: Most seed poses tried per component (each one entry search).
    seeds: int = 32
    #: Orientations per node of the component at which seed poses are proposed (the centres of the
    #: exact free translations' largest inscribed circles).
    seed_angles: int = 9
    #: Moves to poses of larger clearance (fingers at the first waypoint) tried before connecting
    #: the first rest pose to the nominal pose.
    start_rounds: int = 4


@dataclass(frozen=True)
class EntryPath:
    """A collision-free motion from the nominal pose (module docstring): ``start_path`` (k, 3) at the
    first waypoint (ending on ``poses[0]``, θ unwrapped along the path, so up to whole turns), then
    rests at ``poses`` (m, 3) over ``times`` (m,) with moves between them."""

    start_path: np.ndarray
    times: np.ndarray
    poses: np.ndarray

    def to_dict(self) -> dict[str, list]:
        """JSON-ready lists (metres, radians, plan times)."""
        return {
            "start_path": self.start_path.tolist(),
            "times": self.times.tolist(),
            "poses": self.poses.tolist(),
        }


def _plan_point(w: np.ndarray, t: float) -> np.ndarray:
    from certifier.verify.crush import plan_time_point

    return plan_time_point(w, t)


def _clearance(shape: Shape, fingers: np.ndarray, r: float, q: np.ndarray) -> float:
    return float(finger_clearances(shape, fingers, r, q.reshape(1, 3))[0].min())


def best_nearby(
    shape: Shape, fingers: np.ndarray, r: float, q: np.ndarray, cfg: EntryConfig = EntryConfig()
) -> np.ndarray:
    """A pose near ``q`` with a larger smallest static clearance to ``fingers``, up to ``cfg.enough``
    (Nelder-Mead, at most ``cfg.max_move`` away; ``q`` itself when nothing better is found). A
    proposal only: callers check it exactly."""
    from scipy.optimize import minimize

    q = np.asarray(q, dtype=float).reshape(3)
    scale = np.array([1.0, 1.0, 1.0 / max(float(shape.circumradius), 1e-12)])
    c0 = _clearance(shape, fingers, r, q)
    if c0 >= cfg.enough:
        return q.copy()
    size = min(max(abs(c0), 1e-6), cfg.max_move / 2)
    charge("crush_entry", max(1, cfg.evaluations // 7))

    def loss(z: np.ndarray) -> float:
        if np.abs(z).max() > cfg.max_move:
            return math.inf
        return -min(_clearance(shape, fingers, r, q + z * scale), cfg.enough)

    simplex = np.vstack([np.zeros(3), size * np.eye(3)])
    options = {"initial_simplex": simplex, "maxfev": cfg.evaluations, "xatol": 1e-9, "fatol": 1e-10}
    res = minimize(loss, np.zeros(3), method="Nelder-Mead", options=options)
    cand = q + np.asarray(res.x, dtype=float) * scale
    ok = np.abs(res.x).max() <= cfg.max_move and _clearance(shape, fingers, r, cand) > c0
    return cand if ok else q.copy()


def _speed(w: np.ndarray, t: float) -> float:
    """Largest finger speed (m per unit plan time) on the segment ending at or containing ``t``."""
    if len(w) < 2:
        return 0.0
    k = min(max(math.ceil(t) - 1, 0), len(w) - 2)
    return float(np.max(np.linalg.norm(w[k + 1] - w[k], axis=1)))


def _rests(shape: Shape, w: np.ndarray, r: float, q: np.ndarray, ta: float, tb: float) -> bool:
    from certifier.verify.crush import finger_pieces, span_clearance

    charge("crush_witness")
    return span_clearance(shape, r, *finger_pieces(w, ta, tb), q) >= -PENETRATION_TOL


def _moves(shape: Shape, fingers: np.ndarray, r: float, path: np.ndarray, step: float) -> bool:
    return check_path(shape, fingers, r, path, step)[0]


def start_path(
    shape: Shape, fingers: np.ndarray, r: float, nominal: np.ndarray, q: np.ndarray, step: float
) -> np.ndarray | None:
    """An exactly checked path (k, 3) from ``nominal`` to ``q`` with the fingers frozen at ``fingers``:
    straight, turn then translate, or translate then turn (θ unwrapped along the shorter turn, then
    the longer); None when none of them is free."""
    turn = wrap_angle(float(q[2] - nominal[2]))
    for dth in (turn, turn - math.copysign(2 * math.pi, turn)):
        end = np.array([q[0], q[1], nominal[2] + dth])
        for via in (None, [nominal[0], nominal[1], end[2]], [end[0], end[1], nominal[2]]):
            path = np.vstack([nominal, end] if via is None else [nominal, via, end])
            if _moves(shape, fingers, r, path, step):
                return path
    return None


def entry_path(
    shape: Shape,
    w: np.ndarray,
    r: float,
    nominal: Sequence[float],
    target: Sequence[float],
    t_end: float,
    cfg: EntryConfig = EntryConfig(),
) -> EntryPath | None:
    """An exactly checked motion (module docstring) from ``nominal`` at plan time 0 to ``target`` at
    plan time ``t_end``, or None when the backward search finds none within ``cfg``'s budget."""
    q = np.asarray(target, dtype=float).reshape(3)
    q0 = np.asarray(nominal, dtype=float).reshape(3)
    if cfg.steps <= 0 or _clearance(shape, _plan_point(w, t_end), r, q) < -PENETRATION_TOL:
        return None
    times, poses = [float(t_end)], [q]
    t = float(t_end)
    for _ in range(cfg.steps):
        if t <= 0.0:
            break
        fingers_t = _plan_point(w, t)
        gap = max(_clearance(shape, fingers_t, r, q), 0.0)
        speed = _speed(w, t)
        seg_start = float(min(max(math.ceil(t) - 1, 0), len(w) - 2))
        dt = t - seg_start if speed == 0.0 else min(t - seg_start, cfg.step_fraction * gap / speed)
        dt = max(dt, (t - seg_start) * 2.0 ** -cfg.halvings)
        for _ in range(cfg.halvings + 1):
            ta = max(t - dt, seg_start)
            cand = best_nearby(shape, _plan_point(w, ta), r, q, cfg)
            moved = np.vstack([cand, q])
            if _rests(shape, w, r, cand, ta, t) and _moves(shape, fingers_t, r, moved, cfg.path_step):
                break
            if _rests(shape, w, r, q, ta, t):  # resting where it is works too
                cand = q.copy()
                break
            dt /= 2
        else:
            return None
        t, q = ta, cand
        times.append(t)
        poses.append(q)
    if t > 0.0:
        return None
    start = _connect(shape, _plan_point(w, 0.0), r, q0, q, cfg)
    if start is None:
        return None
    return EntryPath(start, np.array(times[::-1]), np.vstack(poses[::-1]))


def _connect(
    shape: Shape, fingers: np.ndarray, r: float, nominal: np.ndarray, q: np.ndarray, cfg: EntryConfig
) -> np.ndarray | None:
    """A frozen-finger path from ``nominal`` to ``q``: :func:`start_path` from ``q`` or from a pose
    reached from it by up to ``cfg.start_rounds`` straight, exactly checked moves to poses of
    larger clearance (:func:`best_nearby` without the ``enough`` cap)."""
    chain = [q]
    free = replace(cfg, enough=math.inf)
    for _ in range(cfg.start_rounds + 1):
        start = start_path(shape, fingers, r, nominal, chain[-1], cfg.path_step)
        if start is not None:
            # the start path ends on chain[-1] up to a whole turn: carry that turn along the chain
            turn = float(start[-1, 2] - chain[-1][2])
            back = [c + np.array([0.0, 0.0, turn]) for c in chain[-2::-1]]
            return np.vstack([start, *back]) if back else start
        nxt = best_nearby(shape, fingers, r, chain[-1], free)
        step = np.vstack([chain[-1], nxt])
        if np.array_equal(nxt, chain[-1]) or not _moves(shape, fingers, r, step, cfg.path_step):
            return None
        chain.append(nxt)
    return None

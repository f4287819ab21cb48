"""Baseline: Goldberg's (1993) sensorless squeeze plan, with two fingers acting as a parallel-jaw pair.

baselines.md §3(b). Planning uses Goldberg's model of a frictionless parallel-jaw gripper:

* the **diameter function** ``d(φ)`` of the object's convex hull (width between parallel support
  lines whose normal makes angle φ with the body x axis; period π);
* the **squeeze function**: a squeeze along world direction α of an object at orientation θ turns
  the relative angle ``φ = α - θ`` to the local minimum of ``d`` between the two local maxima that
  bracket it, so ``θ ← α - s(α - θ)``;
* a plan is a list of squeeze directions. Starting from the orientation interval the object may
  have, each step picks (on a 1° grid) the direction that leaves the fewest distinct orientations
  (mod π, the jaw's symmetry), ties broken by margin from the unstable maxima; once one orientation
  is left the plan adds squeezes that bring it onto the goal orientation (mod π) when possible.

Execution: fingers 0 and 1 are the jaws; the others stay where they start. For each squeeze the
pair moves along the open-hand circle to opposite points ``±R u(α)``, closes along the line through
the nominal centroid until each finger touches the object (``press`` deep, 0 by default) at its predicted
orientation, and (except after the last squeeze) opens again. Point fingers are not jaws: the real
squeeze acts through two contacts on one line, so the model's prediction can fail (and Goldberg
fixes only the orientation and the coordinate along the squeeze axis, not the position along the
jaws). That gap is part of what the comparison measures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from agents.baselines.planned import PRESS, PlannedAgent, ray_extent, route_via_circle
from certifier.geometry import Shape
from grasp_env.config import EnvConfig

#: Resolution of the tabulated diameter function (samples over [0, π)).
N_GRID = 3600
#: Candidate squeeze directions per step (over [0, π)).
N_ALPHA = 180
#: Two orientations closer than this (rad, mod π) count as one.
ORIENT_TOL = 1e-3


@dataclass(frozen=True)
class GoldbergConfig:
    """Options of the squeeze planner and its execution."""

    max_squeezes: int = 6
    press: float = PRESS


def _hull(shape: Shape) -> np.ndarray:
    v = shape.vertices
    return v[ConvexHull(v).vertices]


def diameter_function(shape: Shape, phi: np.ndarray) -> np.ndarray:
    """Width of the object's convex hull in direction ``φ`` (body frame), vectorised over ``phi``."""
    h = _hull(shape)
    u = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    proj = u @ h.T
    return proj.max(axis=-1) - proj.min(axis=-1)


@dataclass(frozen=True)
class SqueezeFunction:
    """Local minima of ``d`` and the maxima that bound their basins, over one period [0, π).

    Basin ``i`` is the open interval ``(maxima[i], maxima[i+1])`` (cyclic) and holds ``minima[i]``.
    """

    minima: np.ndarray
    maxima: np.ndarray

    def __call__(self, phi: np.ndarray | float) -> np.ndarray:
        """The stable relative angle reached from ``phi`` (lifted to lie within π of ``phi``)."""
        p = np.asarray(phi, float)
        r = np.mod(p, math.pi)
        k = len(self.maxima)
        idx = (np.searchsorted(self.maxima, r, side="right") - 1) % k
        left = self.maxima[idx]
        right = self.maxima[(idx + 1) % k] + np.where(idx + 1 == k, math.pi, 0.0)
        r_lift = np.where(r < left, r + math.pi, r)  # r inside (left, right)
        m = self.minima[idx]
        m_lift = m + math.pi * np.round((r_lift - m) / math.pi)
        m_lift = np.where(
            m_lift <= left, m_lift + math.pi, np.where(m_lift >= right, m_lift - math.pi, m_lift)
        )
        return p + (m_lift - r_lift)

    def margin(self, phi: np.ndarray) -> np.ndarray:
        """Angular distance of ``phi`` from the nearest maximum (mod π)."""
        d = np.abs(((np.asarray(phi, float)[..., None] - self.maxima) + math.pi / 2) % math.pi - math.pi / 2)
        return d.min(axis=-1)


def squeeze_function(shape: Shape) -> SqueezeFunction:
    """Tabulate ``d`` and return its squeeze function (see the module docstring)."""
    phi = np.linspace(0.0, math.pi, N_GRID, endpoint=False)
    d = diameter_function(shape, phi)
    prev, nxt = np.roll(d, 1), np.roll(d, -1)
    tol = 1e-12
    is_max = (d >= prev - tol) & (d >= nxt - tol) & ((d > prev + tol) | (d > nxt + tol))
    maxima = phi[is_max]
    if len(maxima) == 0:
        raise ValueError(f"the diameter function of {shape.name!r} is constant: squeezing cannot orient it")
    maxima = maxima[np.r_[True, np.diff(maxima) > 2 * math.pi / N_GRID]]  # merge plateau duplicates
    minima = []
    for i, a in enumerate(maxima):
        b = maxima[(i + 1) % len(maxima)] + (math.pi if i + 1 == len(maxima) else 0.0)
        sel = (phi > a) & (phi < b) if b <= math.pi else (phi > a) | (phi < b - math.pi)
        minima.append(phi[sel][np.argmin(d[sel])] if sel.any() else a)
    return SqueezeFunction(np.array(minima), maxima)


def _mod_pi(a: np.ndarray) -> np.ndarray:
    return np.mod(a, math.pi)


def _distinct(orients: np.ndarray) -> np.ndarray:
    o = np.sort(_mod_pi(orients))
    keep = [o[0]]
    for v in o[1:]:
        if v - keep[-1] > ORIENT_TOL:
            keep.append(v)
    if len(keep) > 1 and keep[0] + math.pi - keep[-1] <= ORIENT_TOL:
        keep.pop()
    return np.array(keep)


def apply_squeeze(s: SqueezeFunction, alpha: float, thetas: np.ndarray) -> np.ndarray:
    """World orientations after squeezing along ``alpha`` objects at ``thetas``."""
    return alpha - s(alpha - np.asarray(thetas, float))


def squeeze_plan(
    shape: Shape, theta_lo: float, theta_hi: float, goal_theta: float = 0.0, max_squeezes: int = 6
) -> list[float]:
    """Squeeze directions (world, rad) that orient all θ in [theta_lo, theta_hi] alike (mod π), at goal."""
    s = squeeze_function(shape)
    states = np.linspace(theta_lo, theta_hi, 721)
    alphas = np.linspace(0.0, math.pi, N_ALPHA, endpoint=False)
    plan: list[float] = []
    for _ in range(max_squeezes):
        if len(_distinct(states)) == 1:
            break
        best = None
        for a in alphas:
            out = apply_squeeze(s, a, states)
            key = (len(_distinct(out)), -float(s.margin(a - states).min()))
            if best is None or key < best[0]:
                best = (key, a, out)
        plan.append(float(best[1]))
        states = _distinct(best[2])
    # bring the single orientation onto the goal (mod π): squeeze along alpha = goal + minimum
    if len(_distinct(states)) == 1 and len(plan) < max_squeezes:
        cur = float(_distinct(states)[0])
        if abs(((cur - goal_theta) + math.pi / 2) % math.pi - math.pi / 2) > ORIENT_TOL:
            for m in s.minima:
                a = goal_theta + float(m)
                after = apply_squeeze(s, a, np.array([cur]))
                if abs(((after[0] - goal_theta) + math.pi / 2) % math.pi - math.pi / 2) <= ORIENT_TOL:
                    plan.append(a)
                    break
    return plan


def predicted_orientations(shape: Shape, plan: list[float], theta: float) -> list[float]:
    """Orientation after each squeeze of ``plan`` for an object starting at ``theta``."""
    s = squeeze_function(shape)
    out, th = [], np.array([theta])
    for a in plan:
        th = apply_squeeze(s, a, th)
        out.append(float(th[0]))
    return out


class GoldbergAgent(PlannedAgent):
    """Executes :func:`squeeze_plan` with fingers 0 and 1 as the jaws (see the module docstring)."""

    name = "goldberg"

    def __init__(
        self,
        shape: Shape,
        config: EnvConfig,
        theta_half_width: float,
        options: GoldbergConfig = GoldbergConfig(),
    ) -> None:
        """``theta_half_width``: orientation uncertainty (rad) to cover around the nominal 0."""
        if config.n_fingers < 2:
            raise ValueError("the Goldberg squeeze needs at least two fingers (a jaw pair)")
        super().__init__(shape, config)
        self.options = options
        goal = float(config.goal_pose[2])
        self.squeezes = squeeze_plan(shape, -theta_half_width, theta_half_width, goal, options.max_squeezes)
        self.orientations = predicted_orientations(shape, self.squeezes, 0.0)

    def plan(self, start: np.ndarray) -> np.ndarray:
        """Jaw transfers on the start circle, closes and opens; the other fingers hold."""
        r = self.config.finger_radius
        radius = float(np.linalg.norm(start[:2], axis=1).max())
        cur = start.copy()
        wp = [cur.copy()]
        for k, (alpha, theta) in enumerate(zip(self.squeezes, self.orientations, strict=True)):
            u = np.array([math.cos(alpha), math.sin(alpha)])
            open_pair = np.stack([-radius * u, radius * u])
            if np.linalg.norm(cur[0] - open_pair[1]) < np.linalg.norm(cur[0] - open_pair[0]):
                open_pair = open_pair[::-1]
            target = cur.copy()
            target[:2] = open_pair
            for w in route_via_circle(cur, target, radius)[1:]:
                step = cur.copy()
                step[:2] = w[:2]
                wp.append(step)
            closed = cur.copy()
            for i in range(2):
                d = open_pair[i] / np.linalg.norm(open_pair[i])
                closed[i] = (ray_extent(self.shape, d, theta) + r - self.options.press) * d
            wp.append(closed)
            cur = closed.copy()
            if k + 1 < len(self.squeezes):
                cur[:2] = open_pair
                wp.append(cur.copy())
        return np.stack(wp)

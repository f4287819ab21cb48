"""Baseline: the force-closure grasp of best Ferrari–Canny quality at the nominal pose, executed open loop.

baselines.md §3(a), the thesis' comparison of Fig. 3-10.

* Contact candidates every ``spacing`` metres along each boundary edge of the nominal object,
  keeping ``edge_margin`` from the vertices (normals are undefined there) and only points whose
  outward normal ray is free of the object (the finger can approach along it).
* Primitive wrenches with a Coulomb cone of coefficient ``mu``: ``f± = (n ± μτ)/‖·‖`` with the
  inward normal ``n``, ``w = [f_x, f_y, ((p - c) × f)/ρ]``, ``c`` the centroid and ``ρ`` the
  circumradius. ``Q1`` = radius of the largest origin-centred ball in the convex hull of all
  primitive wrenches (the L1 "sum of normal forces ≤ 1" model); negative when the origin is outside
  (not force closure), which still ranks near misses.
* Search: every N-tuple when there are at most ``exhaustive_limit``, otherwise seeded random tuples
  followed by coordinate ascent; finger centres at least ``2·finger_radius + min_gap`` apart.
* Execution: transfer on the open-hand circle to each contact's normal line, then straight in along
  the normal until the finger touches the nominal object (``press`` deep, 0 by default); hold.

The simulated fingers are frictionless by default while the planner assumes ``mu`` (0.5, the
authors' value): the baseline is planned as in the literature, not tuned to our physics.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial import ConvexHull, QhullError
from shapely.geometry import LineString

from agents.baselines.planned import PRESS, PlannedAgent, route_via_circle
from certifier.geometry import Shape, shape_digest
from certifier.geometry.primitives import edge_vectors, unit_normals
from grasp_env.config import EnvConfig


@dataclass(frozen=True)
class ForceClosureConfig:
    """Options of the force-closure planner (metres)."""

    mu: float = 0.5
    spacing: float = 0.004
    edge_margin: float = 0.003
    min_gap: float = 0.004
    press: float = PRESS
    exhaustive_limit: int = 5000
    random_tuples: int = 2500
    seed: int = 0


@dataclass(frozen=True)
class Grasp:
    """Contacts (N, 2) and inward normals (N, 2) in the body frame, with their quality."""

    points: np.ndarray
    normals: np.ndarray
    quality: float


def contact_candidates(
    shape: Shape, finger_radius: float, cfg: ForceClosureConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate contact points (M, 2) and inward unit normals (M, 2) on the object boundary (body frame)."""
    b = shape.boundary
    poly = shape.polygon
    reach = 4.0 * shape.circumradius + 1.0
    pts, nrm = [], []
    edges = edge_vectors(b)
    outwards = unit_normals(edges)  # counter-clockwise boundary
    for i in range(len(b)):
        a, d, outward = b[i], edges[i], outwards[i]
        length = float(np.linalg.norm(d))
        usable = length - 2 * cfg.edge_margin
        if usable <= 0:
            continue
        k = max(1, int(usable // cfg.spacing) + 1)
        for s in np.linspace(cfg.edge_margin, length - cfg.edge_margin, k) if k > 1 else [length / 2]:
            p = a + d * (s / length)
            ray = LineString([tuple(p + outward * (finger_radius + 1e-4)), tuple(p + outward * reach)])
            if ray.distance(poly) < finger_radius:
                continue  # the normal line is shadowed by another part of the object
            pts.append(p)
            nrm.append(-outward)
    if len(pts) == 0:
        raise ValueError(f"shape {shape.name!r} has no approachable contact candidates")
    return np.array(pts), np.array(nrm)


def primitive_wrenches(points: np.ndarray, normals: np.ndarray, mu: float, rho: float) -> np.ndarray:
    """Primitive contact wrenches (k·m, 3) of the friction-cone edges (m = 1 when frictionless)."""
    tang = np.column_stack([-normals[:, 1], normals[:, 0]])
    forces = [normals] if mu == 0 else [normals + mu * tang, normals - mu * tang]
    out = []
    for f in forces:
        f = f / np.linalg.norm(f, axis=1, keepdims=True)
        torque = (points[:, 0] * f[:, 1] - points[:, 1] * f[:, 0]) / rho
        out.append(np.column_stack([f, torque]))
    return np.vstack(out)


def ferrari_canny_q1(wrenches: np.ndarray) -> float:
    """Signed distance from the origin to the boundary of the wrench hull (positive = force closure)."""
    try:
        hull = ConvexHull(wrenches)
    except (QhullError, ValueError):
        return -math.inf
    offsets = -hull.equations[:, 3]  # a·x + b <= 0 inside, with unit a: distance of origin = -b
    return float(offsets.min()) if np.all(offsets > 0) else -float(np.max(-offsets))


def _quality(idx: tuple[int, ...], w_by_contact: list[np.ndarray]) -> float:
    return ferrari_canny_q1(np.vstack([w_by_contact[i] for i in idx]))


def best_grasp(
    shape: Shape, n_fingers: int, finger_radius: float, cfg: ForceClosureConfig = ForceClosureConfig()
) -> Grasp:
    """The contact tuple of largest Q1 (see the module docstring); deterministic for a given ``cfg.seed``."""
    return _best_grasp_cached(shape_digest(shape), shape, n_fingers, finger_radius, cfg)


@lru_cache(maxsize=64)
def _best_grasp_cached(_digest: str, shape: Shape, n: int, radius: float, cfg: ForceClosureConfig) -> Grasp:
    pts, nrm = contact_candidates(shape, radius, cfg)
    m = len(pts)
    if m < n:
        raise ValueError(f"only {m} contact candidates for {n} fingers on {shape.name!r}")
    centres = pts - nrm * radius
    sep = 2 * radius + cfg.min_gap
    dist = np.linalg.norm(centres[:, None] - centres[None], axis=2)
    w = [primitive_wrenches(pts[i : i + 1], nrm[i : i + 1], cfg.mu, shape.circumradius) for i in range(m)]

    def ok(idx: tuple[int, ...]) -> bool:
        return all(dist[a, b] >= sep for a, b in itertools.combinations(idx, 2))

    best, best_q = None, -math.inf
    if math.comb(m, n) <= cfg.exhaustive_limit:
        for idx in itertools.combinations(range(m), n):
            if ok(idx):
                q = _quality(idx, w)
                if q > best_q:
                    best, best_q = idx, q
    else:
        rng = np.random.default_rng(cfg.seed)
        for _ in range(cfg.random_tuples):
            idx = tuple(sorted(rng.choice(m, n, replace=False).tolist()))
            if ok(idx):
                q = _quality(idx, w)
                if q > best_q:
                    best, best_q = idx, q
        improved = best is not None
        while improved:  # coordinate ascent: replace one contact at a time
            improved = False
            for pos in range(n):
                for cand in range(m):
                    idx = tuple(sorted(best[:pos] + (cand,) + best[pos + 1 :]))
                    if len(set(idx)) == n and ok(idx):
                        q = _quality(idx, w)
                        if q > best_q + 1e-12:
                            best, best_q, improved = idx, q, True
    if best is None:
        raise ValueError(f"no {n} contacts of {shape.name!r} are {sep:.4g} m apart")
    sel = list(best)
    return Grasp(pts[sel], nrm[sel], best_q)


def _ray_circle(p: np.ndarray, u: np.ndarray, radius: float) -> np.ndarray:
    """The point ``p + t u`` (t >= 0) on the circle of ``radius`` around the origin."""
    b = float(p @ u)
    c = float(p @ p) - radius * radius
    t = -b + math.sqrt(max(b * b - c, 0.0))
    return p + max(t, 0.0) * u


class ForceClosureAgent(PlannedAgent):
    """Executes the best Ferrari–Canny grasp of the nominal pose open loop (see the module docstring)."""

    name = "force_closure"

    def __init__(
        self, shape: Shape, config: EnvConfig, options: ForceClosureConfig = ForceClosureConfig()
    ) -> None:
        """Plans the grasp once (cached per shape, finger count, radius and options)."""
        super().__init__(shape, config)
        self.options = options
        self.grasp = best_grasp(shape, config.n_fingers, config.finger_radius, options)

    def plan(self, start: np.ndarray) -> np.ndarray:
        """Transfer on the start circle to the normal lines, then in along the inward normals."""
        r = self.config.finger_radius
        radius = float(np.linalg.norm(start, axis=1).max())
        outward = -self.grasp.normals
        finals = self.grasp.points + outward * (r - self.options.press)
        entries = np.stack([_ray_circle(p, u, radius) for p, u in zip(finals, outward, strict=True)])
        wp = route_via_circle(start, entries, radius)
        wp.append(entries)
        wp.append(finals)
        return np.stack(wp)

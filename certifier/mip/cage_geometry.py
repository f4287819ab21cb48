"""Constant data of the caging MIP: convex parts in H-rep, Minkowski differences, hubs, slices, ray.

Everything here is pure numpy, computed once per (shape, options) before the Pyomo model is built:

* each convex part ``P_i`` of the object as ``A_i x <= b_i`` (body frame);
* for every ordered part pair ``(i, j)`` the Minkowski difference ``D_ij = P_j ⊕ (−P_i)`` in H-rep:
  the C-obstacle polygons ``p_k − R(θ) P_i`` and ``p_m − R(θ) P_j`` of two fingers meet exactly when
  ``R(θ)ᵀ (p_m − p_k) ∈ D_ij`` (mip_prototype.md §1, witness-free);
* *hubs*: for an entry part ``j`` and an exit part ``i`` of one finger's C-obstacle, a fixed body point
  ``v_ji`` such that the loop's two legs (entry witness → ``p − R v_ji`` inside part ``j`` and
  ``p − R v_ji`` → exit witness inside part ``i``) stay inside that C-obstacle: the centroid of the
  part when ``i == j``, the midpoint of the shared edge when the parts are adjacent; other pairs are
  not allowed (a documented restriction);
* the orientation slices and the intervals between them;
* the ray frame of the enclosing (parity) test at a generic angle (mip_prototype.md §3.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from certifier.geometry.shape import Shape
from certifier.mip.rows import halfplanes, minkowski_difference_hrep

#: Shared edges shorter than this (metres) do not make two parts adjacent for a hub.
MIN_SHARED_EDGE = 1e-6


@dataclass(frozen=True)
class CageGeometry:
    """Precomputed constants of one caging model (see the module docstring)."""

    part_hrep: tuple[tuple[np.ndarray, np.ndarray], ...]  # (A_i, b_i) per part
    part_bounds: np.ndarray  # (M, 4) xmin, ymin, xmax, ymax
    mink: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]]  # (i, j) -> H-rep of P_j ⊕ (−P_i)
    hubs: dict[tuple[int, int], np.ndarray]  # (entry j, exit i) -> body point
    thetas: np.ndarray  # slice orientations, sorted
    intervals: tuple[tuple[int, int, float, float], ...]  # (s, s', θ_lo, θ_hi)
    mid: int  # index of the slice θ = 0
    ray: np.ndarray  # unit ray direction u
    ray_normal: np.ndarray  # u rotated by +90°

    @property
    def n_parts(self) -> int:
        """Number of convex parts M."""
        return len(self.part_hrep)


def part_hubs(shape: Shape) -> dict[tuple[int, int], np.ndarray]:
    """Hub body points for (entry part, exit part).

    The centroid of the part if the two are equal, the midpoint of the shared edge if they are adjacent.
    """
    polys = [Polygon(p) for p in shape.parts]
    hubs: dict[tuple[int, int], np.ndarray] = {}
    for i, p in enumerate(shape.parts):
        hubs[(i, i)] = np.asarray(p, dtype=float).mean(axis=0)
    for i in range(len(polys)):
        for j in range(i + 1, len(polys)):
            shared = polys[i].intersection(polys[j])
            lines = [
                g
                for g in getattr(shared, "geoms", [shared])
                if g.geom_type == "LineString" and g.length > MIN_SHARED_EDGE
            ]
            if not lines:
                continue
            longest = max(lines, key=lambda g: g.length)
            mid = np.asarray(longest.interpolate(0.5, normalized=True).coords[0])
            hubs[(i, j)] = mid
            hubs[(j, i)] = mid
    return hubs


def slice_angles(n_slices: int, theta_max: float, fence: bool) -> tuple[np.ndarray, tuple, int]:
    """Slice orientations, the intervals between consecutive slices, and the index of θ = 0.

    Limit-orientation mode: ``n_slices`` (odd) angles evenly spaced in [−theta_max, theta_max].
    Fence mode: ``n_slices`` angles ``2π (s − mid) / S`` plus the wrap-around interval, covering the circle.
    """
    if n_slices < 3 or n_slices % 2 == 0:
        raise ValueError(f"n_slices must be an odd integer >= 3 (so that θ = 0 is a slice), got {n_slices}")
    mid = n_slices // 2
    if fence:
        thetas = 2 * math.pi * (np.arange(n_slices) - mid) / n_slices
        intervals = [(s, s + 1, float(thetas[s]), float(thetas[s + 1])) for s in range(n_slices - 1)]
        intervals.append((n_slices - 1, 0, float(thetas[-1]), float(thetas[0] + 2 * math.pi)))
    else:
        if not (0 < theta_max <= math.pi):
            raise ValueError(f"theta_max must lie in (0, pi] radians, got {theta_max}")
        thetas = np.linspace(-theta_max, theta_max, n_slices)
        thetas[mid] = 0.0
        intervals = [(s, s + 1, float(thetas[s]), float(thetas[s + 1])) for s in range(n_slices - 1)]
    return thetas, tuple(intervals), mid


def cage_geometry(
    shape: Shape, n_slices: int, theta_max: float, fence: bool, ray_angle: float
) -> CageGeometry:
    """All constants of the caging model for ``shape`` (the loop shape: point-finger C-obstacles)."""
    hrep = tuple(halfplanes(p) for p in shape.parts)
    bounds = np.array([[p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()] for p in shape.parts])
    m = len(shape.parts)
    mink = {
        (i, j): minkowski_difference_hrep(shape.parts[i], shape.parts[j]) for i in range(m) for j in range(m)
    }
    thetas, intervals, mid = slice_angles(n_slices, theta_max, fence)
    u = np.array([math.cos(ray_angle), math.sin(ray_angle)])
    return CageGeometry(
        part_hrep=hrep,
        part_bounds=bounds,
        mink=mink,
        hubs=part_hubs(shape),
        thetas=thetas,
        intervals=intervals,
        mid=mid,
        ray=u,
        ray_normal=np.array([-u[1], u[0]]),
    )

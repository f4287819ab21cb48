"""Goal grasps for the planners: finger centres at the goal pose (0, 0, 0), exactly in contact.

Sources: the trajectory MIP's screened form-closure candidates (:func:`mip_goal_grasps`, the same
list the MIP chooses from) and the last waypoint of an existing plan (:func:`goal_of_plan`). Points
are snapped onto the exact disk offset of the object (clearance 0), since the MIP plans against a
polygonal dilation that may stand a fraction of a millimetre off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.ops import nearest_points

from certifier.errors import InfeasibleError
from certifier.geometry import Shape
from certifier.verify.exact import finger_clearances

#: Goal contacts further than this (metres) from the object are not contacts.
CONTACT_TOL = 2e-4


@dataclass(frozen=True, eq=False)
class GoalGrasp:
    """Finger centres (m, 2) at the goal pose, their facets (or None) and where they came from."""

    points: np.ndarray
    facets: tuple[int | None, ...]
    source: str

    @property
    def contacts(self) -> tuple[Any, ...]:
        """Certificate-style goal contacts: (facet, point) per finger."""
        return tuple(
            None if f is None else (int(f), (float(p[0]), float(p[1])))
            for f, p in zip(self.facets, self.points, strict=True)
        )


def snap_to_contact(shape: Shape, point: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The disk centre at clearance 0 nearest ``point``, and the outward unit normal there."""
    poly = shape.polygon
    p = shapely.Point(float(point[0]), float(point[1]))
    b = np.array(nearest_points(poly.boundary, p)[0].coords[0])
    v = np.asarray(point, dtype=float) - b
    inside = poly.contains(p)
    norm = float(np.linalg.norm(v))
    if norm < 1e-12:  # on the boundary: the normal from a nearby outside sample
        q = b + 1e-6 * (b / max(float(np.linalg.norm(b)), 1e-12))
        return snap_to_contact(shape, q, radius)
    n = (-v if inside else v) / norm
    return b + radius * n, n


def ray_contact(shape: Shape, angle: float, radius: float, gap: float = 0.0) -> float:
    """Largest distance ρ from the body origin along ``angle`` at which a disk finger is within ``gap``
    of the object at the goal pose (outside-in scan, then bisection to 1 µm)."""
    u = np.array([math.cos(angle), math.sin(angle)])
    far = shape.circumradius + radius + gap + 1e-3

    def clear(rho: float) -> float:
        return float(finger_clearances(shape, (rho * u)[None], radius, np.zeros(3))[0, 0])

    step = 2.5e-4
    hi = far
    lo = hi - step
    while lo > 0 and clear(lo) > gap:
        hi, lo = lo, lo - step
    lo = max(lo, 0.0)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if clear(mid) <= gap else (lo, mid)
    return hi


def goal_of_plan(shape: Shape, waypoints: np.ndarray, radius: float, source: str) -> GoalGrasp:
    """The goal grasp of an existing plan: its last waypoint's fingers in contact (others dropped)."""
    last = np.asarray(waypoints, dtype=float)[-1]
    gap = finger_clearances(shape, last, radius, np.zeros(3))[0]
    pts = last[np.abs(gap) <= CONTACT_TOL]
    if len(pts) == 0:
        raise InfeasibleError(f"{source}: no finger of the last waypoint touches the object")
    return GoalGrasp(pts.copy(), _facets_of(shape, pts), source)


def mip_goal_grasps(shape: Shape, n_contacts: int, radius: float, max_count: int = 4) -> list[GoalGrasp]:
    """The trajectory MIP's observable form-closure goal grasps with ``n_contacts`` fingers, snapped.

    Raises :class:`InfeasibleError` with the MIP's reason when there is none.
    """
    from certifier.geometry.transforms import dilated_shape
    from certifier.mip.grasp import GraspConfig, auto_dilation_segments, select_goal_grasps
    from certifier.mip.grasp_geometry import contact_elements

    plan_shape = dilated_shape(shape, radius, auto_dilation_segments(shape))
    elements = contact_elements(plan_shape, shape, radius)
    cfg = GraspConfig(n_fingers=n_contacts, finger_radius=radius, max_goal_candidates=max_count)
    out = []
    for k, cand in enumerate(select_goal_grasps(shape, elements, cfg)):
        pts = np.array([snap_to_contact(shape, p, radius)[0] for p in np.asarray(cand.points)])
        out.append(GoalGrasp(pts, _facets_of(shape, pts), f"mip-goal-{k}"))
    return out


def _facets_of(shape: Shape, points: np.ndarray) -> tuple[int | None, ...]:
    """Index of the facet nearest each goal point (body frame = world frame at the goal)."""
    from certifier.geometry import facets

    fs = [f for f in facets(shape) if not f.is_vertex_point]
    out: list[int | None] = []
    for p in points:
        d = [shapely.LineString([f.start, f.end]).distance(shapely.Point(p)) for f in fs]
        out.append(fs[int(np.argmin(d))].index if d else None)
    return tuple(out)

"""Precomputed geometry of the trajectory MIP: contact elements, direction successors, goal grasps.

Everything here is fixed data derived from the (dilated) shape before a model is built:

* :func:`contact_elements` — the boundary features a finger may touch at a limit orientation or in
  the goal grasp: the *major* facets (offsets of the real object's edges; chamfer facets of the
  dilation are excluded because a disk centred on them does not touch the object exactly) and the
  concave corners (vertex points, two normals each).
* :func:`direction_structure` — the distinct outward normal directions, for every direction the set of
  directions strictly less than π counter-clockwise from it (a covered direction set positively spans
  the plane exactly when every covered direction has a covered successor), and the antipodal pairs.
* :func:`goal_candidates` — concrete goal grasps (contact points on contact elements) that are
  first-order form closure with a positive margin and whose contact normal lines are not all
  concurrent (observable). The MIP picks one of them and assigns fingers to its contacts.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.spatial import ConvexHull, QhullError
from shapely.geometry import Point

from certifier.geometry import Shape
from certifier.geometry.primitives import angle_distance, edge_vectors, unit_normals
from certifier.geometry.symmetry import symmetry_group


@dataclass(frozen=True)
class ContactElement:
    """A facet (segment ``start``→``end``) or a vertex point (``start == end``) of the planning shape."""

    facet_index: int
    start: np.ndarray
    end: np.ndarray
    normals: tuple[np.ndarray, ...]
    is_vertex_point: bool

    def point(self, rho: float) -> np.ndarray:
        """``start + rho * (end - start)``."""
        return self.start + rho * (self.end - self.start)


@dataclass(frozen=True)
class GoalCandidate:
    """A goal grasp at pose (0, 0, 0): contact points (body = world frame) and their elements."""

    elements: tuple[int, ...]  # indices into the contact-element list
    points: np.ndarray  # (m, 2) finger centres
    quality: float  # radius of the largest ball around 0 in the wrench hull (torque / length)


def _angle(v: np.ndarray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def contact_elements(
    planning_shape: Shape,
    real_shape: Shape,
    finger_radius: float,
    max_offset: float | None = None,
    tol: float = 1e-7,
) -> list[ContactElement]:
    """Major facets and vertex points of ``planning_shape`` (the ``real_shape`` dilated by ``finger_radius``).

    A major facet is a facet of the planning shape parallel to a real edge at a distance between
    ``finger_radius`` and ``max_offset`` (default ``finger_radius * 1.03``: the polygonal dilation
    lies slightly outside the true disk offset for edges not aligned with its sampling directions);
    it is clipped to the extent of that real edge, so that a disk centred anywhere on it touches the
    real edge or stands off it by at most ``max_offset - finger_radius``. Facet indices are those of
    :func:`certifier.geometry.facets.facets`
    on the planning shape.
    """
    from certifier.geometry.facets import facets

    real_b = real_shape.boundary
    real_e = edge_vectors(real_b)
    real_n = unit_normals(real_e)
    limit = finger_radius * 1.03 if max_offset is None else max_offset
    out = []
    for f in facets(planning_shape):
        start, end = np.asarray(f.start, float), np.asarray(f.end, float)
        if f.is_vertex_point:
            out.append(
                ContactElement(f.index, start, end, tuple(np.asarray(n, float) for n in f.normals), True)
            )
            continue
        n = np.asarray(f.normal, float)
        t = end - start
        for k in range(len(real_b)):
            if np.linalg.norm(real_n[k] - n) > 1e-6:
                continue
            offset = float(n @ (start - real_b[k]))
            if not (finger_radius - tol <= offset <= limit + tol):
                continue  # parallel but not on the offset line
            a = real_b[k] + offset * n
            b = a + real_e[k]
            lo = float(t @ (a - start)) / float(t @ t)
            hi = float(t @ (b - start)) / float(t @ t)
            lo, hi = max(0.0, min(lo, hi)), min(1.0, max(lo, hi))
            if hi - lo <= 1e-9:
                continue
            out.append(ContactElement(f.index, start + lo * t, start + hi * t, (n,), False))
            break
    return out


@dataclass(frozen=True)
class DirectionStructure:
    """Distinct contact-normal directions and their relations."""

    angles: np.ndarray  # (D,) radians
    element_dirs: tuple[tuple[int, ...], ...]  # per contact element: the directions it covers
    successors: tuple[tuple[int, ...], ...]  # per direction: directions in (tol, pi - tol) CCW
    antipodal: tuple[tuple[int, int], ...]  # pairs d < d' with opposite directions (within tol)


def direction_structure(elements: list[ContactElement], tol: float = 1e-3) -> DirectionStructure:
    """Group the elements' normals into distinct directions (within ``tol`` radians)."""
    angles: list[float] = []
    element_dirs = []
    for el in elements:
        dirs = []
        for n in el.normals:
            a = _angle(n)
            for k, b in enumerate(angles):
                if angle_distance(a, b) < tol:
                    dirs.append(k)
                    break
            else:
                angles.append(a)
                dirs.append(len(angles) - 1)
        element_dirs.append(tuple(sorted(set(dirs))))
    ang = np.array(angles)
    succ = []
    for a in ang:
        ccw = np.mod(ang - a, 2 * math.pi)
        succ.append(tuple(int(k) for k in np.nonzero((ccw > tol) & (ccw < math.pi - tol))[0]))
    anti = tuple(
        (i, j)
        for i, j in itertools.combinations(range(len(ang)), 2)
        if angle_distance(ang[i] - ang[j], math.pi) < tol
    )
    return DirectionStructure(ang, tuple(element_dirs), tuple(succ), anti)


def spans_plane(covered: set[int], dirs: DirectionStructure) -> bool:
    """Whether the covered directions positively span the plane (every one has a covered successor)."""
    return bool(covered) and all(any(s in covered for s in dirs.successors[d]) for d in covered)


def wrench_quality(points: np.ndarray, normals: np.ndarray, length: float) -> float:
    """Radius of the largest origin-centred ball inside the convex hull of the contact wrenches.

    Wrench of a frictionless push along the inward normal ``-n`` at ``x``: ``(-n, (x × -n) / length)``.
    Positive exactly when the wrenches positively span R^3 (first-order form closure); 0 otherwise.
    """
    f = -np.asarray(normals, float)
    x = np.asarray(points, float)
    tau = (x[:, 0] * f[:, 1] - x[:, 1] * f[:, 0]) / length
    w = np.column_stack([f, tau])
    if len(w) < 4 or np.linalg.matrix_rank(w, tol=1e-9) < 3:
        return 0.0
    try:
        hull = ConvexHull(w)
    except QhullError:
        return 0.0
    offsets = -hull.equations[:, 3]  # unit normals: n·w + d <= 0 inside -> distance of 0 is -d
    return float(max(0.0, offsets.min()))


def normal_lines_concurrent(points: np.ndarray, normals: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether all contact normal lines pass through one point (or are all parallel)."""
    x = np.asarray(points, float)
    n = np.asarray(normals, float)
    # line k: {c : t_k · (c - x_k) = 0} with t_k = n_k rotated by 90°; concurrent iff A c = b solvable
    t = np.column_stack([-n[:, 1], n[:, 0]])
    b = np.einsum("ij,ij->i", t, x)
    scale = max(1.0, float(np.abs(x).max()))
    if np.linalg.matrix_rank(t, tol=1e-9) < 2:
        return True  # all parallel: concurrent at infinity (translation along them unobservable)
    c, *_ = np.linalg.lstsq(t, b, rcond=None)
    return bool(np.max(np.abs(t @ c - b)) <= tol * scale)


#: Smallest wrench-hull ball radius (torque / length) of a goal grasp's form closure.
MIN_GOAL_QUALITY = 1e-3


def goal_candidates(
    elements: list[ContactElement],
    n_fingers: int,
    length: float,
    rhos: tuple[float, ...] = (0.2, 0.5, 0.8),
    max_candidates: int = 40,
    per_element_set: int = 2,
    min_quality: float = MIN_GOAL_QUALITY,
) -> list[GoalCandidate]:
    """Form-closure, observable goal grasps with at most ``n_fingers`` contacts, best quality first.

    Facets are sampled at the parameters ``rhos``; vertex points are used as they are. At most
    ``per_element_set`` candidates are kept per set of touched elements, for diversity.
    """
    dirs = direction_structure(elements)
    found: list[GoalCandidate] = []
    for m in range(2, n_fingers + 1):
        for combo in itertools.combinations_with_replacement(range(len(elements)), m):
            if any(combo.count(i) > 1 for i in combo if elements[i].is_vertex_point):
                continue
            if sum(len(elements[i].normals) for i in combo) < 4:
                continue
            if not spans_plane({d for i in combo for d in dirs.element_dirs[i]}, dirs):
                continue
            choices = [
                [elements[i].start] if elements[i].is_vertex_point else [elements[i].point(r) for r in rhos]
                for i in combo
            ]
            best: list[GoalCandidate] = []
            for pts in itertools.product(*choices):
                pp, nn = [], []
                for i, x in zip(combo, pts, strict=True):
                    for n in elements[i].normals:
                        pp.append(x)
                        nn.append(n)
                pp_a, nn_a = np.array(pp), np.array(nn)
                if len({tuple(np.round(x, 12)) for x in pts}) < len(pts):
                    continue  # two fingers at the same point
                q = wrench_quality(pp_a, nn_a, length)
                if q < min_quality or normal_lines_concurrent(pp_a, nn_a):
                    continue
                best.append(GoalCandidate(tuple(combo), np.array(pts), q))
                if len(best) >= 4 * per_element_set:
                    break
            best.sort(key=lambda c: -c.quality)
            found.extend(best[:per_element_set])
            if len(found) >= 4 * max_candidates:
                break
        if len(found) >= 4 * max_candidates:
            break
    found.sort(key=lambda c: (-c.quality, len(c.elements)))
    return found[:max_candidates]


def shape_symmetries(shape: Shape) -> list[float]:
    """Rotations θ in [0, 2π) about the centroid that map the object onto itself (always includes 0;
    :func:`certifier.geometry.symmetry.symmetry_group`)."""
    return list(symmetry_group(shape).angles)


def _touching_poses(ring: shapely.Geometry, pts: np.ndarray, th: float) -> shapely.Geometry | None:
    """Translations at orientation ``th`` where every finger point lies in the placed ``ring``."""
    rr = shapely.affinity.rotate(ring, th, origin=(0, 0), use_radians=True)
    refl = shapely.affinity.scale(rr, -1, -1, origin=(0, 0))
    inter = None
    for p in pts:
        piece = shapely.affinity.translate(refl, float(p[0]), float(p[1]))
        inter = piece if inter is None else inter.intersection(piece)
        if inter.is_empty:
            return None
    return inter


def _contact_ring(shape: Shape, finger_radius: float, band: float) -> shapely.Geometry:
    """Body-frame set of finger centres within ``band`` of distance ``finger_radius`` from the object."""
    poly = shape.polygon
    # the outer buffer must contain the true offset (chords lie inside arcs): grow it by 1/cos(half step)
    segs = 4
    outer = poly.buffer((finger_radius + band) / math.cos(math.pi / (4 * segs)), quad_segs=segs)
    inner = poly.buffer(finger_radius - band, quad_segs=segs)  # chords inside: a smaller inner set
    return outer.difference(inner) if not inner.is_empty else outer


def other_consistent_pose(
    shape: Shape,
    points: np.ndarray,
    finger_radius: float,
    n_theta: int = 180,
    contact_tol: float = 2.5e-4,
    refine: int = 16,
    levels: int = 2,
    goal_radius: tuple[float, float] = (3e-3, math.radians(3.0)),
) -> tuple[float, float, float] | None:
    """A pose far from the goal (0, 0, 0) and its symmetric copies at which every finger touches the object.

    Grid search over θ: at a grid orientation the contact band has half-width ``contact_tol`` plus the
    largest finger displacement over half a grid step, so no consistent pose between grid
    orientations is missed; flagged orientations are re-examined ``levels`` times on a ``refine``-fold
    finer grid with the correspondingly thinner band. Returns a pose whose fingers are all within the
    final band (conservative: it may only nearly touch), or None if only the goal (up to the shape's
    rotational symmetry) is consistent.
    """
    pts = np.asarray(points, float)
    reach = float(np.linalg.norm(pts, axis=1).max()) + shape.circumradius + finger_radius
    syms = shape_symmetries(shape)

    def far_pose(th: float, inter: shapely.Geometry, dth: float) -> tuple[float, float, float] | None:
        near_sym = any(angle_distance(th, s) <= goal_radius[1] + dth for s in syms)
        for g in getattr(inter, "geoms", [inter]):
            if g.is_empty:
                continue
            rest = g if not near_sym else g.difference(Point(0.0, 0.0).buffer(goal_radius[0] + reach * dth))
            if not rest.is_empty and rest.area > 0:
                c = rest.representative_point()
                return (float(c.x), float(c.y), th)
        return None

    def search(centres: np.ndarray, dth: float, level: int) -> tuple[float, float, float] | None:
        ring = _contact_ring(shape, finger_radius, contact_tol + reach * dth / 2)
        for th in centres:
            inter = _touching_poses(ring, pts, float(th))
            if inter is None:
                continue
            hit = far_pose(float(th), inter, dth)
            if hit is None:
                continue
            if level == levels:
                return hit
            sub = th - dth / 2 + (np.arange(refine) + 0.5) * dth / refine
            deeper = search(sub, dth / refine, level + 1)
            if deeper is not None:
                return deeper
        return None

    dth = 2 * math.pi / n_theta
    return search(-math.pi + (np.arange(n_theta) + 0.5) * dth, dth, 0)

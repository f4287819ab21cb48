"""Poses, placed shapes, C-obstacles and point queries, all under the project's one convention.

The object at pose ``q = (x, y, theta)`` occupies ``(x, y) + R(theta) @ O``. The C-obstacle of a
point finger at ``p`` at orientation ``theta`` is the set of object positions ``(x, y)`` at which the
object would contain the finger: ``p - R(theta) @ O``, one convex polygon per part.

Disk fingers: a disk of radius ``r`` at ``p`` overlaps the object exactly when the point ``p`` lies in
the object dilated by ``r`` (the Minkowski sum ``O + B(r)``). The planner treats fingers as points and
keeps disk contacts valid by planning against the dilated object, whose parts are the convex hulls
of each part offset by ``r`` (a polygonal *outer* approximation of ``P_i + B(r)``): a point outside it
is at least ``r`` away from the true object, so the disk does not penetrate. See
:func:`dilated_shape`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from certifier.geometry.primitives import edge_normals, rotation
from certifier.geometry.shape import Shape

Pose = Sequence[float]


def transform_points(points: np.ndarray, pose: Pose) -> np.ndarray:
    """Map body-frame points (k, 2) to the world frame at ``pose``: ``t + R(theta) @ p``."""
    x, y, th = pose
    return np.asarray(points, dtype=float) @ rotation(th).T + np.array([x, y])


def inverse_transform_points(points: np.ndarray, pose: Pose) -> np.ndarray:
    """Map world points (k, 2) to the body frame of the object at ``pose``."""
    x, y, th = pose
    return (np.asarray(points, dtype=float) - np.array([x, y])) @ rotation(th)


def placed_parts(shape: Shape, pose: Pose) -> list[np.ndarray]:
    """The object's convex parts in the world frame at ``pose``."""
    return [transform_points(p, pose) for p in shape.parts]


def placed_polygon(shape: Shape, pose: Pose) -> Polygon:
    """The object at ``pose`` as one shapely polygon."""
    x, y, th = pose
    return shapely.affinity.translate(
        shapely.affinity.rotate(shape.polygon, th, origin=(0.0, 0.0), use_radians=True), x, y
    )


def c_obstacle_parts(shape: Shape, finger: Sequence[float], theta: float) -> list[np.ndarray]:
    """Convex C-obstacle polygons ``p - R(theta) @ P_i`` of a point finger at ``finger``.

    Each is returned counter-clockwise (point reflection preserves orientation).
    """
    p = np.asarray(finger, dtype=float)
    R = rotation(theta)
    return [p - part @ R.T for part in shape.parts]


def c_obstacle_polygon(shape: Shape, finger: Sequence[float], theta: float) -> Polygon:
    """The C-obstacle of a point finger at ``finger`` for orientation ``theta`` as one polygon."""
    return shapely.union_all([Polygon(c) for c in c_obstacle_parts(shape, finger, theta)])


def point_in_object(shape: Shape, pose: Pose, point: Sequence[float], tol: float = 0.0) -> bool:
    """Whether the world point lies in the object at ``pose`` (boundary included, within ``tol``)."""
    q = inverse_transform_points(np.asarray(point, dtype=float)[None, :], pose)[0]
    for part in shape.parts:
        n, _ = edge_normals(part)
        if np.all(np.einsum("ij,ij->i", n, q - part) <= tol):
            return True
    return False


def dilated_shape(shape: Shape, radius: float, segments_per_quarter: int = 4) -> Shape:
    """The object dilated by a disk of ``radius`` as a :class:`Shape` of convex parts.

    Each part ``P_i`` becomes the convex polygon circumscribing ``P_i + B(radius)``: every arc of the
    rounded corners is replaced by tangent segments pushed out by ``1/cos(half step)``, so the
    result *contains* the true Minkowski sum. Planning point fingers against it therefore keeps a
    disk finger of that radius out of the real object. ``radius = 0`` returns ``shape``.
    """
    if radius < 0:
        raise ValueError(f"dilation radius must be non-negative, got {radius}")
    if radius == 0:
        return shape
    step = (math.pi / 2) / segments_per_quarter
    grow = radius / math.cos(step / 2)
    parts = []
    for part in shape.parts:
        pts = []
        for v in part:
            angles = np.arange(0.0, 2 * math.pi, step) + step / 2
            pts.append(v + grow * np.column_stack([np.cos(angles), np.sin(angles)]))
        hull = shapely.MultiPoint(np.vstack(pts)).convex_hull
        parts.append(np.asarray(shapely.geometry.polygon.orient(hull, 1.0).exterior.coords)[:-1])
    # Minkowski sum distributes over union, so the dilated parts (which overlap where parts meet)
    # together are exactly the dilation of the whole object.
    return Shape.from_parts(parts, name=f"{shape.name}+r{radius:g}", recenter=False, allow_overlap=True)

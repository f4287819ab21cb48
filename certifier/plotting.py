"""Pictures of shapes, C-space slices, certified initial sets and plans (matplotlib).

Every function draws into a given ``matplotlib.axes.Axes`` (or creates a figure) and returns the
axes, so the commands compose them into the figures they save. Lengths are drawn in centimetres.
The caller picks the matplotlib backend (the ``certgrasp`` CLI and the tests use Agg).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import shapely
from matplotlib.axes import Axes
from shapely.geometry import Point, Polygon

from certifier.geometry.shape import Shape
from certifier.geometry.transforms import c_obstacle_parts, placed_parts
from certifier.jsonio import atomic_open

CM = 100.0  # metres -> centimetres for axis labels
FINGER_COLORS = plt.get_cmap("tab10").colors


def _axes(ax: Axes | None, title: str | None = None) -> Axes:
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    ax.set_aspect("equal")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    if title:
        ax.set_title(title)
    return ax


def _fill(ax: Axes, pts: np.ndarray, **kw: Any) -> None:
    ax.fill(pts[:, 0] * CM, pts[:, 1] * CM, **kw)


def _geom_patches(ax: Axes, geom: Any, **kw: Any) -> None:
    """Fill a shapely (multi)polygon, holes drawn in white."""
    polys = getattr(geom, "geoms", [geom])
    for g in polys:
        if g.is_empty or g.geom_type != "Polygon":
            continue
        _fill(ax, np.asarray(g.exterior.coords), **kw)
        for hole in g.interiors:
            _fill(ax, np.asarray(hole.coords), color="white", lw=0)


def draw_object(ax: Axes, shape: Shape, pose: Sequence[float] = (0.0, 0.0, 0.0), **kw: Any) -> None:
    """Fill the object at ``pose`` (default style: light blue with an outline)."""
    style = {"facecolor": "#9ecae1", "edgecolor": "#08519c", "lw": 1.0, **kw}
    for part in placed_parts(shape, pose):
        _fill(ax, part, **style)


def plot_shape(
    shape: Shape, box_half_width: float = 0.15, ax: Axes | None = None, show_regions: bool = True
) -> Axes:
    """The shape with its convex parts, facets and outward normals, vertex points and free-space regions."""
    from certifier.geometry.facets import facets
    from certifier.geometry.freespace import free_space_regions

    ax = _axes(ax, f"{shape.name}: parts, facets, free-space regions")
    if show_regions:
        w = box_half_width
        regions = free_space_regions(shape, (-w, -w, w, w))
        cmap = plt.get_cmap("Pastel2")
        for k, reg in enumerate(regions):
            poly = reg.polygon()
            _fill(ax, np.asarray(poly.exterior.coords), color=cmap(k % 8), alpha=0.6, lw=0.5, ec="grey")
            c = poly.representative_point()
            ax.text(c.x * CM, c.y * CM, f"R{k}", fontsize=7, ha="center", va="center", color="dimgray")
    for part in shape.parts:
        _fill(ax, part, facecolor="#c6dbef", edgecolor="#6baed6", lw=0.8, ls="--")
    scale = 0.2 * shape.circumradius
    for f in facets(shape):
        mid = f.point(0.5)
        if f.is_vertex_point:
            ax.plot(mid[0] * CM, mid[1] * CM, "o", color="crimson", ms=5)
        else:
            ax.plot([f.start[0] * CM, f.end[0] * CM], [f.start[1] * CM, f.end[1] * CM], color="#08306b", lw=2)
        ax.annotate(
            "",
            xy=((mid + scale * f.normal) * CM),
            xytext=(mid * CM),
            arrowprops={"arrowstyle": "->", "color": "crimson" if f.is_vertex_point else "k", "lw": 0.8},
        )
        ax.text(*((mid + 1.6 * scale * f.normal) * CM), str(f.index), fontsize=7, ha="center", va="center")
    ax.plot(0, 0, "k+", ms=8)
    return ax


def free_component(
    shape: Shape,
    fingers: np.ndarray,
    theta: float,
    box_half_width: float,
    pose_xy: Sequence[float] = (0.0, 0.0),
) -> Polygon | None:
    """The connected free translation region at orientation ``theta`` containing ``pose_xy`` (or None).

    Computed with shapely for drawing only; the certifier's decisions come from the verifier.
    """
    w = box_half_width
    obstacles = shapely.union_all([Polygon(c) for p in fingers for c in c_obstacle_parts(shape, p, theta)])
    free = shapely.box(-w, -w, w, w).difference(obstacles)
    pt = Point(*pose_xy)
    for g in getattr(free, "geoms", [free]):
        if g.geom_type == "Polygon" and g.buffer(1e-12).covers(pt):
            return g
    return None


def plot_cspace_slice(
    shape: Shape,
    fingers: np.ndarray,
    theta: float,
    ax: Axes | None = None,
    box_half_width: float = 0.15,
    pose_xy: Sequence[float] = (0.0, 0.0),
) -> Axes:
    """One C-space slice: the finger C-obstacles ``p - R(theta) O`` and the object's free component."""
    fingers = np.asarray(fingers, dtype=float)
    ax = _axes(ax, f"C-space slice, θ = {np.degrees(theta):.1f}°")
    comp = free_component(shape, fingers, theta, box_half_width, pose_xy)
    if comp is not None:
        caged = (
            comp.distance(
                shapely.box(-box_half_width, -box_half_width, box_half_width, box_half_width).exterior
            )
            > 1e-9
        )
        _geom_patches(ax, comp, color="#a1d99b" if caged else "#fdae6b", alpha=0.7, lw=0)
    for n, p in enumerate(fingers):
        for c in c_obstacle_parts(shape, p, theta):
            _fill(ax, c, facecolor=FINGER_COLORS[n % 10], alpha=0.45, edgecolor=FINGER_COLORS[n % 10])
    ax.plot(pose_xy[0] * CM, pose_xy[1] * CM, "k*", ms=8)
    lim = 1.3 * (np.abs(fingers).max() + shape.circumradius) * CM
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    return ax


def plot_initial_set(initial_set: Any, ax: Axes | None = None, max_slices: int = 12) -> Axes:
    """A certified initial set as stacked translation slices coloured by orientation."""
    ax = _axes(ax, "certified initial set (translation slices by θ)")
    slices = list(initial_set.slices)
    step = max(1, len(slices) // max_slices)
    lo, hi = initial_set.theta_range
    cmap = plt.get_cmap("viridis")
    for s in slices[::step]:
        mid = 0.5 * (s.theta_lo + s.theta_hi)
        xy = np.asarray(s.polygon.exterior.coords)
        ax.plot(xy[:, 0] * CM, xy[:, 1] * CM, color=cmap((mid - lo) / max(hi - lo, 1e-12)), lw=1)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(np.degrees(lo), np.degrees(hi)))
    plt.colorbar(sm, ax=ax, label="θ [deg]", shrink=0.8)
    return ax


def plot_plan(
    shape: Shape,
    waypoints: np.ndarray,
    initial_poses: np.ndarray | None = None,
    goal: Sequence[float] = (0.0, 0.0, 0.0),
    ax: Axes | None = None,
    title: str | None = None,
    finger_radius: float = 0.0,
) -> Axes:
    """A plan in the style of the thesis' Fig. 3-8: initial poses in grey, the goal, the finger paths."""
    waypoints = np.asarray(waypoints, dtype=float)
    ax = _axes(ax, title or f"{shape.name}: certified finger paths")
    if initial_poses is not None:
        for q in initial_poses:
            for part in placed_parts(shape, q):
                _fill(ax, part, facecolor="none", edgecolor="grey", alpha=0.35, lw=0.6, zorder=3)
    draw_object(ax, shape, goal, alpha=0.8)
    for n in range(waypoints.shape[1]):
        path = waypoints[:, n, :] * CM
        color = FINGER_COLORS[n % 10]
        ax.plot(path[:, 0], path[:, 1], "-", color=color, lw=1.5)
        ax.plot(path[:-1, 0], path[:-1, 1], "o", color=color, ms=4, mfc="white")
        ax.plot(path[-1, 0], path[-1, 1], "o", color=color, ms=6, label=f"finger {n + 1}")
        if finger_radius > 0:
            ax.add_patch(plt.Circle(tuple(path[-1]), finger_radius * CM, color=color, alpha=0.5))
    ax.legend(loc="upper right", fontsize=7)
    return ax


def save(fig_or_ax: Any, path: str | Path, dpi: int = 150) -> str | Path:
    """Lay out the figure of an axes (or a figure), write it to ``path`` atomically and close it.

    The image format follows the file suffix (``.png``, ``.svg``, ``.pdf``); the file appears only
    once complete (:func:`certifier.jsonio.atomic_open`). Returns ``path``.
    """
    fig = (
        fig_or_ax.figure if hasattr(fig_or_ax, "figure") and not hasattr(fig_or_ax, "savefig") else fig_or_ax
    )
    fig.tight_layout()
    fmt = Path(path).suffix.lstrip(".") or "png"
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, dpi=dpi, format=fmt)
    plt.close(fig)
    return path

"""Further pictures built on :mod:`certifier.plotting`: C-space slices with the loop, the initial set
as a stack of slices in (x, y, θ), a plan's C-space over time, and final-pose error comparisons.

All geometry drawn here is computed with shapely for display only; what is *certified* is decided by
the independent verifier (:mod:`certifier.verify`), never by a picture. Lengths are drawn in
centimetres (C-space and plans) or millimetres (errors).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from shapely.geometry import Point, Polygon

from certifier.geometry.shape import Shape
from certifier.geometry.transforms import c_obstacle_polygon
from certifier.plotting import CM, FINGER_COLORS, _axes, _geom_patches

#: Colours of the methods in comparison plots (certified first, baselines after).
METHOD_COLORS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e")
MM = 1000.0  # metres -> millimetres for error axes
#: Fill of the object's free component in a C-space slice: enclosed by the loop / reaching the boundary.
FREE_ENCLOSED, FREE_OPEN = "#ffd92f", "#fc8d62"


def disk_c_obstacles(shape: Shape, fingers: np.ndarray, theta: float,
                     finger_radius: float = 0.0) -> list[Any]:
    """The C-obstacle of each disk finger at orientation ``theta``: ``(p - R(θ) O) ⊕ B(r)`` (shapely).

    Buffered with 16 segments per quarter circle (chords inside the arcs, so never larger than
    the true obstacle); ``finger_radius = 0`` gives the exact point-finger polygons.
    """
    out = []
    for p in np.asarray(fingers, dtype=float):
        poly = c_obstacle_polygon(shape, p, theta)
        out.append(poly.buffer(finger_radius, quad_segs=16) if finger_radius > 0 else poly)
    return out


def angular_order(fingers: np.ndarray, center: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """Indices of the fingers sorted counter-clockwise by their angle about ``center``."""
    d = np.asarray(fingers, dtype=float) - np.asarray(center, dtype=float)
    return np.argsort(np.arctan2(d[:, 1], d[:, 0]))


def loop_overlaps(obstacles: Sequence[Any], order: Sequence[int]) -> list[Any]:
    """Intersections of consecutive C-obstacles in ``order`` (cyclic); an empty geometry marks a gap."""
    k = len(order)
    if k < 2:
        return []
    return [obstacles[order[i]].intersection(obstacles[order[(i + 1) % k]]) for i in range(k)]


def free_component_at(obstacles: Sequence[Any], box_half_width: float,
                      pose_xy: Sequence[float] = (0.0, 0.0)) -> Polygon | None:
    """The connected part of ``box \\ ∪ obstacles`` containing ``pose_xy`` (None if it is covered)."""
    w = box_half_width
    free = shapely.box(-w, -w, w, w).difference(shapely.union_all(list(obstacles)))
    pt = Point(*pose_xy)
    for g in getattr(free, "geoms", [free]):
        if g.geom_type == "Polygon" and g.buffer(1e-12).covers(pt):
            return g
    return None


def default_view(obstacles: Sequence[Any], fingers: np.ndarray, shape: Shape, finger_radius: float,
                 order: Sequence[int]) -> float:
    """Half-width (m) of a view centred on the nominal pose that shows the loop of overlaps with a margin
    (the whole C-obstacles when the loop has a gap)."""
    overlaps = loop_overlaps(obstacles, order)
    if overlaps and all(not ov.is_empty and ov.area > 0 for ov in overlaps):
        x0, y0, x1, y1 = shapely.union_all(overlaps).bounds
        return 1.25 * max(abs(x0), abs(y0), abs(x1), abs(y1))
    return 1.15 * float(np.abs(fingers).max() + shape.circumradius + finger_radius)


def plot_cspace_loop(shape: Shape, fingers: np.ndarray, theta: float, finger_radius: float = 0.0,
                     ax: Axes | None = None, box_half_width: float = 0.15,
                     pose_xy: Sequence[float] = (0.0, 0.0), view_half_width: float | None = None,
                     zoom: bool = False) -> Axes:
    """One C-space slice at ``theta``: disk-finger C-obstacles, the loop of their overlaps, the free
    component.

    The view shows the loop (default), ``view_half_width`` metres around ``pose_xy``, or with
    ``zoom`` the enclosed free component (falling back to the loop view when it is not enclosed).

    The free component of the object's position (x, y) that contains ``pose_xy`` is yellow when it
    stays clear of the workspace boundary in this slice (enclosed by the loop), orange otherwise; its
    area is written in the corner.
    Overlaps of angularly consecutive C-obstacles (the loop) are drawn dark.
    """
    fingers = np.asarray(fingers, dtype=float)
    ax = _axes(ax, f"C-space slice θ = {np.degrees(theta):+.1f}°")
    obstacles = disk_c_obstacles(shape, fingers, theta, finger_radius)
    comp = free_component_at(obstacles, box_half_width, pose_xy)
    w = box_half_width
    enclosed = comp is not None and comp.distance(shapely.box(-w, -w, w, w).exterior) > 1e-9
    if comp is not None:
        _geom_patches(ax, comp, facecolor=FREE_ENCLOSED if enclosed else FREE_OPEN, edgecolor="k", lw=0.6)
        state = "enclosed" if enclosed else "reaches the boundary"
        note = (f"free component {comp.area * 1e6:.3g} mm², {state}" if comp.area > 1e-12
                else "pinched: free area ≈ 0 at the pose")
    else:
        note = "pose not in free space (pinched)"
    ax.text(0.02, 0.02, note, transform=ax.transAxes, fontsize=7, bbox={"fc": "white", "alpha": 0.8, "lw": 0})
    for n, obs in enumerate(obstacles):
        _geom_patches(ax, obs, facecolor=FINGER_COLORS[n % 10], alpha=0.35, edgecolor=FINGER_COLORS[n % 10])
    order = angular_order(fingers)
    for ov in loop_overlaps(obstacles, order):
        if not ov.is_empty and ov.area > 0:
            _geom_patches(ax, ov, color="#252525", alpha=0.7, lw=0)
    if view_half_width is None:
        view_half_width = (component_view(comp, box_half_width) if zoom else None) or default_view(
            obstacles, fingers, shape, finger_radius, order)
    ax.plot(pose_xy[0] * CM, pose_xy[1] * CM, "k*", ms=4 if view_half_width < 0.01 else 7)
    lim = view_half_width * CM
    ax.set_xlim(pose_xy[0] * CM - lim, pose_xy[0] * CM + lim)
    ax.set_ylim(pose_xy[1] * CM - lim, pose_xy[1] * CM + lim)
    return ax


def component_view(component: Polygon | None, box_half_width: float, factor: float = 2.5,
                   minimum: float = 1e-3) -> float | None:
    """Half-width (m) of a view around an enclosed free component (None when it is absent or unbounded)."""
    if component is None:
        return None
    w = box_half_width
    if component.distance(shapely.box(-w, -w, w, w).exterior) <= 1e-9:
        return None
    x0, y0, x1, y1 = component.bounds
    return max(factor * max(abs(x0), abs(y0), abs(x1), abs(y1)), minimum)


def plot_plan_cspace(shape: Shape, waypoints: np.ndarray, theta_schedule: Sequence[float],
                     finger_radius: float = 0.0, steps: Sequence[int] | None = None,
                     box_half_width: float = 0.15, orientations: Sequence[float] = (-1.0, 0.0, 1.0),
                     zoom: bool = False) -> Figure:
    """C-space slices of a plan: at each shown waypoint ``t``, slices at orientations ``k·θ_t``.

    ``k`` runs over ``orientations``; ``theta_schedule[t]`` is the orientation half-width of
    waypoint ``t`` (0 at the goal). One row per waypoint, or with a single orientation one row of
    waypoints (the funnel: the enclosed
    free component shrinking from waypoint to waypoint). ``zoom`` zooms each slice onto its
    enclosed free component.
    """
    waypoints = np.asarray(waypoints, dtype=float)
    n_wp = waypoints.shape[0]
    sched = list(theta_schedule) + [0.0] * max(0, n_wp - len(theta_schedule))
    steps = list(range(n_wp)) if steps is None else list(steps)
    ks = list(orientations)
    if len(ks) == 1:
        fig, axes = plt.subplots(1, len(steps), figsize=(3 * len(steps), 3.2), squeeze=False)
        grid = [[ax] for ax in axes[0]]
    else:
        fig, axes = plt.subplots(len(steps), len(ks), figsize=(3 * len(ks), 3 * len(steps)), squeeze=False)
        grid = list(axes)
    view = None if zoom else 1.15 * (np.abs(waypoints).max() + shape.circumradius + finger_radius)
    for row, t in zip(grid, steps, strict=True):
        for ax, k in zip(row, ks, strict=True):
            theta = k * float(sched[t])
            plot_cspace_loop(shape, waypoints[t], theta, finger_radius, ax, box_half_width,
                             view_half_width=view, zoom=zoom)
            ax.set_title(f"waypoint {t}, θ = {np.degrees(theta):+.1f}°", fontsize=9)
    return fig


def plot_initial_set_stack(initial_set: Any, ax: Axes | None = None, max_slices: int = 24,
                           shape: Shape | None = None) -> Axes:
    """The certified initial set as translation slices stacked at their orientation, in 3-D (x, y, θ).

    Each drawn slice is the polygon of one orientation interval, placed at its mid-orientation;
    with ``shape`` the figure title names it.
    """
    if ax is None:
        fig = plt.figure(figsize=(5.5, 5))
        ax = fig.add_subplot(projection="3d")
    slices = list(initial_set.slices)
    step = max(1, int(np.ceil(len(slices) / max_slices)))
    lo, hi = initial_set.theta_range
    cmap = plt.get_cmap("viridis")
    for s in slices[::step]:
        mid = 0.5 * (s.theta_lo + s.theta_hi)
        xy = np.asarray(s.polygon.exterior.coords) * MM
        color = cmap((mid - lo) / max(hi - lo, 1e-12))
        z = np.full(len(xy), np.degrees(mid))
        ax.plot(xy[:, 0], xy[:, 1], z, color=color, lw=1.0)
        try:
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection

            ax.add_collection3d(Poly3DCollection([np.column_stack([xy, z])], facecolor=color, alpha=0.25))
        except ImportError:  # pragma: no cover - mplot3d ships with matplotlib
            pass
    box = getattr(initial_set, "inscribed_box", None)
    if box is not None:
        hx, hy, ht = box.half_widths
        cx, cy, ct = box.center
        for zs in (ct - ht, ct + ht):
            r = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]]) + (cx, cy)
            ax.plot(r[:, 0] * MM, r[:, 1] * MM, np.full(5, np.degrees(zs)), "k--", lw=0.8)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("θ [deg]")
    ax.set_title(("certified initial set" + (f" of {shape.name}" if shape is not None else ""))
                 + f"\n{len(slices)} slices, θ in [{np.degrees(lo):.1f}°, {np.degrees(hi):.1f}°]", fontsize=9)
    return ax


def plot_final_errors(final_poses: Mapping[str, np.ndarray], errors: Mapping[str, np.ndarray],
                      goal: Sequence[float] = (0.0, 0.0, 0.0),
                      success: Mapping[str, np.ndarray] | None = None,
                      error_label: str = "L1 final-pose error [mm]") -> Figure:
    """Side by side (cf. the thesis' Fig. 3-10): final offsets (dx, dy) per method and a per-episode error.

    ``final_poses`` maps a method name to its (n, 3) final poses, ``errors`` to its (n,) final-pose
    errors in metres (the caller's metric, named by ``error_label``); ``success`` (optional) marks
    failed episodes with crosses.
    """
    fig, (ax_xy, ax_err) = plt.subplots(1, 2, figsize=(10, 4.2))
    names = list(final_poses)
    g = np.asarray(goal, dtype=float)
    for k, name in enumerate(names):
        q = np.atleast_2d(np.asarray(final_poses[name], dtype=float))
        color = METHOD_COLORS[k % len(METHOD_COLORS)]
        ok = np.ones(len(q), bool) if success is None else np.asarray(success[name], bool)
        d = (q[:, :2] - g[:2]) * MM
        z = 3 + len(names) - k  # the first method (the certified one) on top
        if ok.any():
            ax_xy.scatter(d[ok, 0], d[ok, 1], s=18, color=color, alpha=0.7, zorder=z,
                          label=f"{name}: success")
        if (~ok).any():
            ax_xy.scatter(d[~ok, 0], d[~ok, 1], s=26, color=color, marker="x", zorder=z,
                          label=f"{name}: failed")
    ax_xy.plot(0, 0, "k+", ms=12, mew=1.5)
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("final x offset [mm]")
    ax_xy.set_ylabel("final y offset [mm]")
    ax_xy.set_title("final object positions relative to the goal", fontsize=10)
    ax_xy.legend(fontsize=7, loc="best")
    jitter = np.random.default_rng(0)  # horizontal jitter of the strip plot only (display)
    vals_all = []
    for k, name in enumerate(names):
        vals = np.asarray(errors[name], dtype=float) * MM
        vals_all.append(vals)
        color = METHOD_COLORS[k % len(METHOD_COLORS)]
        ax_err.boxplot([vals], positions=[k], widths=0.5, showfliers=False,
                       medianprops={"color": "k"}, boxprops={"color": color})
        ax_err.scatter(k + jitter.uniform(-0.15, 0.15, len(vals)), vals, s=12, color=color, alpha=0.6)
    ax_err.set_xticks(range(len(names)), names)
    ax_err.set_ylabel(error_label)
    ax_err.set_title("final-pose error per episode", fontsize=10)
    if vals_all and max((float(v.max()) for v in vals_all if len(v)), default=0.0) > 0:
        ax_err.set_yscale("symlog", linthresh=0.1)
        ax_err.set_ylim(bottom=0)
    return fig

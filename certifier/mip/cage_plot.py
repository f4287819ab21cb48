"""Picture of a cage found by the caging MIP: the object, the fingers, C-space slices with the loop."""

from __future__ import annotations

import math

import numpy as np

from certifier.geometry.shape import Shape
from certifier.mip.cage import CageSolution
from certifier.mip.cage_geometry import part_hubs


def loop_polyline(shape: Shape, sol: CageSolution) -> np.ndarray:
    """The enclosing test's closed polyline at θ = 0 (witness → hub → witness ...), shape (k + 1, 2)."""
    if not sol.found or sol.slots is None or sol.witnesses is None:
        raise ValueError("only a found cage has a loop to draw")
    hubs = part_hubs(shape)
    by_from = {e[0]: (e, x) for e, x in zip(sol.loop, sol.witnesses, strict=True)}
    by_to = {e[1]: e for e in sol.loop}
    start = sol.loop[0][0]
    pts, k = [], start
    for _ in range(len(sol.loop)):
        (a, b, i, _j), x = by_from[k]
        entry = by_to[k][3]
        pts.append(sol.slots[k] - hubs[(entry, i)])
        pts.append(np.asarray(x))
        k = b
    pts.append(pts[0])
    return np.array(pts)


def plot_cage(
    shape: Shape, sol: CageSolution, path: str, box_half_width: float | None = None, title: str | None = None
) -> str:
    """Save a PNG: workspace view (object, fingers) and C-space slices at θ_L, 0, θ_U with the θ = 0 loop."""
    import matplotlib.pyplot as plt

    from certifier.plotting import CM, FINGER_COLORS, draw_object, plot_cspace_slice, save

    if not sol.found or sol.slots is None:
        raise ValueError(f"cannot plot a cage that was not found (status {sol.status})")
    w = box_half_width if box_half_width is not None else float(np.abs(sol.slots).max() + shape.circumradius)
    lo, hi = sol.limits if sol.limits is not None else (0.0, 0.0)
    if sol.options is not None and sol.options.mode == "fence":
        lo, hi = -math.pi / 2, math.pi / 2
    thetas = [lo, 0.0, hi]
    fig, axes = plt.subplots(1, 4, figsize=(18, 4.8))
    ax = axes[0]
    ax.set_aspect("equal")
    draw_object(ax, shape)
    for k, p in enumerate(sol.slots):
        ax.plot(p[0] * CM, p[1] * CM, "o", color=FINGER_COLORS[k % 10], ms=8, mec="k")
        ax.text(p[0] * CM, p[1] * CM, f" {k}", fontsize=8)
    lim = 1.2 * (np.abs(sol.slots).max() + 0.2 * shape.circumradius) * CM
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_title(title or f"{shape.name}: {len(sol.slots)} fingers")
    ax.set_xlabel("x [cm]")
    loop = loop_polyline(shape, sol)
    for ax, th in zip(axes[1:], thetas, strict=True):
        plot_cspace_slice(shape, sol.slots, th, ax=ax, box_half_width=w)
        if abs(th) < 1e-12:
            ax.plot(loop[:, 0] * CM, loop[:, 1] * CM, "k-", lw=1.2, label="enclosing loop")
            ax.legend(loc="lower right", fontsize=7)
        elif sol.options is not None and sol.options.mode == "limits":
            ax.set_title(f"cap slice θ = {math.degrees(th):.1f}°")
    fig.tight_layout()
    out = save(fig, path)
    plt.close(fig)
    return out

"""Plots of the comparison: success against uncertainty, final L1 error box plot, trajectory overlays.

* ``success_vs_uncertainty.png``: per shape (a grid of up to three columns), the success rate
  (Wilson 95% bars) of each agent on the pose sets in the configured order (by default the
  certified set, its box 2× and 5×, every orientation).
* ``l1_boxplot_SHAPE.png``: the final pose L1 error per agent on the certified set (log scale; cf.
  the thesis' Fig. 3-10).
* ``overlay_SHAPE.png``: per agent, the finger paths of many episodes over the nominal object, the
  final object outlines in grey (cf. Fig. 3-8).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from certifier.plotting import draw_object
from certifier.plotting import save as save_figure
from grasp_env.env import resolve_shape

CM = 100.0


def _agents(res: Any) -> list[str]:
    seen: list[str] = []
    for s in res.summaries:
        if s["agent"] not in seen:
            seen.append(s["agent"])
    return seen


def plot_success(res: Any, cfg: Any, out: Path) -> Path:
    """Success rate vs pose-set size, one panel per shape."""
    shapes = list(cfg.shapes)
    cols = min(3, len(shapes))
    rows = -(-len(shapes) // cols)
    fig, grid = plt.subplots(rows, cols, figsize=(4.5 * cols, 3.6 * rows), squeeze=False, sharey=True)
    for ax in grid.ravel()[len(shapes):]:
        ax.set_visible(False)
    axes = [list(grid.ravel()[: len(shapes)])]
    agents = _agents(res)
    x = np.arange(len(cfg.pose_sets))
    handles: dict[str, Any] = {}  # one legend entry per agent, from whichever panel drew it
    for ax, shape in zip(axes[0], shapes, strict=True):
        for k, agent in enumerate(agents):
            rows = {s["pose_set"]: s for s in res.summaries if s["shape"] == shape and s["agent"] == agent}
            if not rows:
                continue
            y = np.array([rows[p]["success_rate"] if p in rows else np.nan for p in cfg.pose_sets])
            lo = np.array([rows[p]["success_lo"] if p in rows else np.nan for p in cfg.pose_sets])
            hi = np.array([rows[p]["success_hi"] if p in rows else np.nan for p in cfg.pose_sets])
            off = (k - len(agents) / 2) * 0.02
            handles[agent] = ax.errorbar(
                x + off,
                y,
                yerr=[np.maximum(y - lo, 0), np.maximum(hi - y, 0)],
                marker="osD^v<>p*hX"[k % 10],
                color=plt.get_cmap("tab20")(k % 20),
                capsize=2,
                label=agent,
            )
        ax.set_xticks(x, list(cfg.pose_sets))
        ax.set_title(shape)
        ax.set_xlabel("initial pose set")
        ax.set_ylim(-0.03, 1.03)
    for row in grid:
        row[0].set_ylabel("success rate (Wilson 95%)")
    grid[0][-1].legend(
        list(handles.values()), list(handles), fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5)
    )
    path = out / "success_vs_uncertainty.png"
    save_figure(fig, path, dpi=130)
    return path


def plot_l1(res: Any, shape: str, pose_set: str, out: Path) -> Path | None:
    """Box plot of the final L1 error (mm) per agent for one shape and pose set."""
    agents = [
        a
        for a in _agents(res)
        if any(r.agent == a and r.shape == shape and r.pose_set == pose_set for r in res.records)
    ]
    if not agents:
        return None
    data = [
        [
            1e3 * max(r.l1_error, 1e-6)
            for r in res.records
            if r.agent == a and r.shape == shape and r.pose_set == pose_set
        ]
        for a in agents
    ]
    fig, ax = plt.subplots(figsize=(1.0 + 0.8 * len(agents), 4))
    ax.boxplot(data, tick_labels=agents, whis=(5, 95), showfliers=True)
    ax.set_yscale("log")
    ax.set_ylabel("final pose L1 error |Δx|+|Δy|+r|Δθ| [mm]")
    ax.set_title(f"{shape}, {pose_set} initial poses")
    ax.tick_params(axis="x", rotation=45)
    path = out / f"l1_boxplot_{shape.replace(':', '_')}.png"
    save_figure(fig, path, dpi=130)
    return path


def plot_overlay(res: Any, shape_name: str, pose_set: str, n: int, out: Path) -> Path | None:
    """Finger paths of up to ``n`` episodes per agent over the nominal object (final poses in grey)."""
    agents = [a for a in _agents(res) if any(r.agent == a and r.shape == shape_name for r in res.records)]
    if not agents:
        return None
    shape = resolve_shape(shape_name)
    cols = min(4, len(agents))
    rows = int(np.ceil(len(agents) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.set_visible(False)
    for ax, agent in zip(axes.ravel(), agents, strict=False):
        ax.set_visible(True)
        recs = [
            r for r in res.records if r.agent == agent and r.shape == shape_name and r.pose_set == pose_set
        ][:n]
        for r in recs:
            draw_object(ax, shape, r.final_pose, facecolor="none", edgecolor="0.6", lw=0.4)
        draw_object(ax, shape, (0.0, 0.0, 0.0), facecolor="#9ecae1", edgecolor="#08519c", lw=0.8, alpha=0.5)
        for r in recs:
            for f in range(r.fingers.shape[1]):
                ax.plot(r.fingers[:, f, 0] * CM, r.fingers[:, f, 1] * CM, lw=0.5, color=f"C{f}", alpha=0.5)
                ax.plot(r.fingers[-1, f, 0] * CM, r.fingers[-1, f, 1] * CM, "o", ms=2, color=f"C{f}")
        wins = sum(r.success for r in recs)
        ax.set_title(f"{agent} ({wins}/{len(recs)} success)", fontsize=8)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    fig.suptitle(
        f"{shape_name}: finger paths and final object poses, {pose_set} initial poses [cm]", fontsize=9
    )
    path = out / f"overlay_{shape_name.replace(':', '_')}.png"
    save_figure(fig, path, dpi=130)
    return path


def plot_all(res: Any, cfg: Any, out: Path) -> dict[str, Path]:
    """Every plot of the module docstring; returns name -> path."""
    paths = {"success_plot": plot_success(res, cfg, out)}
    main_set = cfg.pose_sets[0]
    for shape in cfg.shapes:
        p = plot_l1(res, shape, main_set, out)
        if p is not None:
            paths[f"l1_{shape}"] = p
        p = plot_overlay(res, shape, main_set, cfg.overlay_episodes, out)
        if p is not None:
            paths[f"overlay_{shape}"] = p
    return paths

"""Survival basins of a closing: a sampled screen for every-orientation plans (not a proof).

The verifier's object may sit still anywhere it is free. So a pose that stays free from the first
waypoint up to plan time s is reachable at s, and the poses of the cage's initial component that are
free for all of [0, s] form, for each s, a set whose pieces are what the closing squeezes. Write
σ(q) for the plan time at which pose q is first blocked by a finger (its *survival time*; the end
of the plan plus one step if it is never blocked). A piece of {σ ≥ s} that holds no pose surviving
longer is born at s (a regional maximum of σ): the fingers close it to nothing at s, which the
verifier calls a crush (REFUTED) or a possible wedge (UNKNOWN). A plan can converge from every
orientation only if every such birth is the goal's (or a symmetric copy of the goal's) and only
goal poses survive the plan. A piece closes to nothing where the fingers of that instant touch it
enough to hold the object still: a pocket is the closing formation grasping the object in a pose
that is not the goal's.

:func:`survival_basins` samples σ on a grid of poses (x, y around the nominal pose, θ over a full
turn, periodic) and plan times (no finger moving more than ``ScreenGrid.time_step`` between
samples), keeps the initial component (the grid poses free at the first waypoint connected to the
nominal pose), and builds the merge tree of the superlevel sets of σ: each birth with its level,
the plan time at which it merges into an older piece (its prominence is the difference) and a
pose of its maximum. The model assumes a closing whose fingers never open again (the superlevel
sets then are the free set at s); the grid may miss thin pieces and invent flat ones, hence the
prominence threshold. Only the verifier decides.

The argument it checks: when an evenly spaced ring's N fingers close alike, σ is unchanged by
turning a pose by 2π/N about the ring's centre, so on a shape whose symmetry group lacks that turn
σ has N maxima that are not symmetric copies of each other: all but one are births that are not
the goal's. A ray ring closes each finger to its own distance, so the argument holds only while
the closing is still nearly even; the screen measures where the pieces are born.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from certifier.geometry import Shape
from certifier.geometry.symmetry import symmetry_group


@dataclass(frozen=True)
class ScreenGrid:
    """The pose and time grid of :func:`survival_basins` (metres, radians)."""

    #: Half width of the x and y range around the nominal pose.
    xy: float = 20e-3
    #: Spacing of x and y.
    xy_step: float = 1.5e-3
    #: Orientations over the full turn.
    thetas: int = 360
    #: Largest finger motion between two time samples.
    time_step: float = 2.5e-4
    #: Births merging within this many time samples of their level, or whose piece never holds more
    #: than ``min_cells`` grid poses, are taken for grid noise (not reported).
    min_prominence: int = 4
    min_cells: int = 8
    #: A birth within this distance and angle of the goal (modulo the symmetry) is the goal's.
    goal_tol: tuple[float, float] = (3e-3, math.radians(6.0))


@dataclass(frozen=True)
class Birth:
    """One piece of the squeezed set: born (closed to nothing) at plan time ``level``, merged into
    an older piece at plan time ``merge`` (going back in time; None: never, the oldest piece); a
    grid pose where it closes, its largest size (grid poses) while separate, and whether it holds
    a goal pose (within ``ScreenGrid.goal_tol`` modulo the symmetry) while separate, and whether it
    reaches the grid's edge then."""

    level: float
    merge: float | None
    pose: tuple[float, float, float]
    size: int
    goal: bool
    #: Whether the piece reaches the grid's x or y edge while separate (its maximum may lie beyond).
    edge: bool = False


@dataclass(frozen=True)
class BasinScreen:
    """The screen's result: the births (oldest first), the grid poses of the initial component,
    whether that component reaches the grid's edge (the cage may be open or the grid too small),
    and how many of its poses are never blocked, in total and away from the goal."""

    births: tuple[Birth, ...]
    initial_poses: int
    open_edge: bool
    survivors: int
    survivors_off_goal: int
    #: The plan's end time (number of segments).
    end: float

    @property
    def pockets(self) -> tuple[Birth, ...]:
        """The births that are not the goal's and lie inside the grid: pieces the closing crushes."""
        return tuple(b for b in self.births if not b.goal and not b.edge)

    @property
    def edge_births(self) -> tuple[Birth, ...]:
        """The births that are not the goal's and reach the grid's edge (undecided by the screen)."""
        return tuple(b for b in self.births if not b.goal and b.edge)

    def summary(self) -> str:
        """One line: pockets (θ of each, degrees, and their levels), survivors, edge."""
        pk = self.pockets
        head = f"{len(pk)} pocket(s)" if pk else "no pocket"
        if pk:
            head += ": " + ", ".join(f"{math.degrees(b.pose[2]):.0f}° at t={b.level:.2f}" if b.level >= 0
                                     and b.level <= self.end else f"{math.degrees(b.pose[2]):.0f}° survives"
                                     for b in pk[:6])
            head += " …" if len(pk) > 6 else ""
        tail = ""
        if self.survivors:
            tail = f"; {self.survivors_off_goal} of {self.survivors} survivors off the goal"
        edge = len(self.edge_births)
        tail += f"; {edge} more at the grid edge" if edge else ""
        return head + tail + ("; initial component reaches the grid edge" if self.open_edge else "")


def survival_times(shape: Shape, waypoints: np.ndarray, radius: float, grid: ScreenGrid = ScreenGrid()
                   ) -> tuple[np.ndarray, np.ndarray, float]:
    """(σ, times, end): σ on the pose grid (nx, ny, nθ) in plan time (segment index plus fraction;
    ``end`` + 1 for poses never blocked, -1 for poses blocked at the first waypoint), and the plan
    times sampled."""
    from certifier.verify.exact import finger_clearances

    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 3 or w.shape[0] < 2 or w.shape[2] != 2:
        raise ValueError(f"waypoints must be (T+1, N, 2) with T >= 1, got {w.shape}")
    if grid.xy <= 0 or grid.xy_step <= 0 or grid.thetas < 4 or grid.time_step <= 0:
        raise ValueError(f"bad screen grid {grid}")
    xs = np.arange(-grid.xy, grid.xy + grid.xy_step / 2, grid.xy_step)
    th = np.linspace(-math.pi, math.pi, grid.thetas, endpoint=False)
    q = np.stack(np.meshgrid(xs, xs, th, indexing="ij"), axis=-1).reshape(-1, 3)
    times = [0.0]
    for k in range(len(w) - 1):
        move = float(np.max(np.linalg.norm(w[k + 1] - w[k], axis=1)))
        n = max(1, math.ceil(move / grid.time_step))
        times += [k + i / n for i in range(1, n + 1)]
    end = float(len(w) - 1)
    sigma = np.full(len(q), end + 1.0)
    alive = np.arange(len(q))
    for t in times:
        k = min(int(t), len(w) - 2)
        s = t - k
        fingers = (1 - s) * w[k] + s * w[k + 1]
        blocked = finger_clearances(shape, fingers, radius, q[alive]).min(axis=1) < 0
        sigma[alive[blocked]] = -1.0 if t == 0.0 else t
        alive = alive[~blocked]
    return sigma.reshape(len(xs), len(xs), len(th)), np.asarray(times), end


def _label(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """Connected components of a 3-D mask (6-neighbour), periodic in the last axis."""
    lab, n = ndimage.label(mask)
    if n == 0:
        return lab, 0
    parent = list(range(n + 1))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    a, b = lab[..., 0], lab[..., -1]
    for u, v in zip(a[(a > 0) & (b > 0)], b[(a > 0) & (b > 0)], strict=True):
        ru, rv = find(int(u)), find(int(v))
        if ru != rv:
            parent[max(ru, rv)] = min(ru, rv)
    roots = np.array([find(i) for i in range(n + 1)])
    uniq, dense = np.unique(roots, return_inverse=True)
    return dense[lab], len(uniq) - 1


def survival_basins(shape: Shape, waypoints: np.ndarray, radius: float, grid: ScreenGrid = ScreenGrid()
                    ) -> BasinScreen:
    """The merge tree of σ's superlevel sets on the initial component (module docstring)."""
    sigma, _, end = survival_times(shape, waypoints, radius, grid)
    nx, ny, nt = sigma.shape
    xs = np.arange(-grid.xy, grid.xy + grid.xy_step / 2, grid.xy_step)[:nx]
    th = np.linspace(-math.pi, math.pi, nt, endpoint=False)
    lab0, _ = _label(sigma >= 0)
    centre = lab0[nx // 2, ny // 2, int(np.argmin(np.abs(th)))]
    if centre == 0:
        raise ValueError("the nominal pose is blocked at the first waypoint")
    initial = lab0 == centre
    open_edge = bool(initial[0].any() or initial[-1].any() or initial[:, 0].any() or initial[:, -1].any())
    sig = np.where(initial, sigma, -1.0)
    group = symmetry_group(shape)
    gx, gy, gt = np.meshgrid(xs, xs, th, indexing="ij")
    turn = 2 * math.pi / group.order
    dtheta = np.abs((gt + turn / 2) % turn - turn / 2)
    goal_mask = (np.hypot(gx, gy) <= grid.goal_tol[0]) & (dtheta <= grid.goal_tol[1])
    edge_mask = np.zeros(sig.shape, dtype=bool)
    edge_mask[[0, -1]] = True
    edge_mask[:, [0, -1]] = True
    levels = np.unique(sig[sig >= 0])[::-1]
    level_index = {float(v): i for i, v in enumerate(levels)}
    active: list[dict] = []  # births: representative cell, level, merge level, largest size, goal
    for v in levels:
        lab, n = _label(sig >= v)
        sizes = np.bincount(lab.ravel(), minlength=n + 1)
        goal_labels = set(np.unique(lab[goal_mask]).tolist()) - {0}
        edge_labels = set(np.unique(lab[edge_mask]).tolist()) - {0}
        owners: dict[int, list[dict]] = {}
        for b in active:
            if b["merge"] is None:
                owners.setdefault(int(lab[b["rep"]]), []).append(b)
        for c in range(1, n + 1):
            members = owners.get(c, [])
            if not members:
                cells = np.argwhere((lab == c) & (sig == v))
                rep = tuple(int(i) for i in cells[0])
                members = [{"rep": rep, "level": float(v), "merge": None, "size": 0, "goal": False,
                            "edge": False}]
                active += members
            members.sort(key=lambda b: -b["level"])
            members[0]["size"] = int(sizes[c])
            members[0]["goal"] = members[0]["goal"] or c in goal_labels
            members[0]["edge"] = members[0]["edge"] or c in edge_labels
            for b in members[1:]:
                b["merge"] = float(v)
    births = []
    for b in active:
        prom = len(levels) if b["merge"] is None else level_index[b["merge"]] - level_index[b["level"]]
        if b["merge"] is not None and (prom < grid.min_prominence or b["size"] < grid.min_cells):
            continue
        i, j, t = b["rep"]
        births.append(Birth(b["level"], b["merge"], (float(xs[i]), float(xs[j]), float(th[t])), b["size"],
                            bool(b["goal"]), bool(b["edge"])))
    surv = np.argwhere(sig > end)
    off = int(np.sum(~goal_mask[tuple(surv.T)])) if len(surv) else 0
    return BasinScreen(tuple(births), int(initial.sum()), open_edge, len(surv), off, end)

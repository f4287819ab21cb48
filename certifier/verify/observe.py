"""Observability of the final grasp: which object poses touch the contact fingers without penetration?

The contact fingers are those within the contact tolerance of the object at the goal; fingers that
end clear of it (the extra fingers of a ring plan) only exclude the poses they would penetrate. A
finger penetrating the goal, or no finger in contact, refutes observability.

A sound branch-and-bound over (x, y, θ) cells: a cell is discarded only when some finger is surely
out of contact over the whole cell (its clearance, which changes by at most
``|Δt| + |Δθ|·|p − t_c|`` across the cell, stays beyond the contact tolerance). Surviving cells are
bisected down to the minimum size. If all survivors lie within the stated radius of the goal (up to
the object's rotational symmetry) the final pose is CERTIFIED observable to that resolution; a
survivor far away is polished by least squares into a real consistent pose (REFUTED witness). When
no witness is found, only the far survivors are bisected further (at most
``observability_far_levels`` levels past the minimum size): a far cell that only survived by its
cell-size slack, next to the consistent set around the goal, is discarded there or lands near the
goal, so the verdict does not hinge on the uniform resolution (the branch-and-bound stays sound:
every cell dropped has a finger surely out of contact over it).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from certifier.geometry import Shape
from certifier.geometry.symmetry import symmetry_group
from certifier.verify.exact import finger_clearances, pose_distance_mod_symmetry
from certifier.verify.limits import charge
from certifier.verify.types import PropertyResult, Verdict, VerifierConfig

#: Cells whose distance to the goal is computed between two charges of a verification limit.
DISTANCE_CHUNK = 1000


def consistent_pose_search(
    shape: Shape, fingers: np.ndarray, finger_radius: float, goal: np.ndarray, config: VerifierConfig
) -> PropertyResult:
    """Three-valued observability of ``goal`` from the final finger positions."""
    tol = config.contact_tol
    fingers = np.asarray(fingers, dtype=float).reshape(-1, 2)
    if len(fingers) == 0:
        return PropertyResult(
            Verdict.REFUTED,
            "no fingers: every pose is consistent",
            witness=(np.asarray(goal) + np.array([1.0, 0.0, 0.0])).tolist(),
        )
    gap = finger_clearances(shape, fingers, finger_radius, goal)[0]
    touching = np.abs(gap) <= tol
    if gap.min() < -tol or not touching.any():
        k = int(np.argmin(gap)) if gap.min() < -tol else int(np.argmax(np.abs(gap)))
        return PropertyResult(
            Verdict.REFUTED,
            f"at the goal finger {k} is {gap[k] * 1e3:+.3f} mm from the object "
            f"(contact tolerance {tol * 1e3:.3g} mm): the goal is not the contact state",
            details={"goal_clearances_mm": (gap * 1e3).tolist()},
        )
    rho = shape.circumradius + finger_radius + tol
    lo = fingers[touching].max(axis=0) - rho  # the centre is within rho of every contact finger
    hi = fingers[touching].min(axis=0) + rho
    h = config.observability_start_cell / 2
    nx, ny = (max(1, math.ceil((hi[i] - lo[i]) / (2 * h))) for i in range(2))
    nth = config.observability_theta_cells
    hth = math.pi / nth
    xs = lo[0] + (np.arange(nx) + 0.5) * 2 * h
    ys = lo[1] + (np.arange(ny) + 0.5) * 2 * h
    ths = -math.pi + (np.arange(nth) + 0.5) * 2 * hth
    cells = np.stack(np.meshgrid(xs, ys, ths, indexing="ij"), axis=-1).reshape(-1, 3)
    levels = 0
    while True:
        cells = _survivors(shape, fingers, finger_radius, cells, h, hth, tol, touching)
        levels += 1
        if len(cells) == 0 or h <= config.observability_min_cell:
            break
        if len(cells) * 8 > config.observability_max_cells:
            return PropertyResult(
                Verdict.UNKNOWN,
                f"{len(cells)} candidate cells at cell size {2 * h * 1e3:.3g} mm: "
                "budget exhausted (the consistent set is not isolated)",
                details={"cells": int(len(cells)), "cell_mm": 2 * h * 1e3},
            )
        h, hth = h / 2, hth / 2
        off = np.array([[dx, dy, dt] for dx in (-1, 1) for dy in (-1, 1) for dt in (-1, 1)], dtype=float)
        cells = (cells[:, None, :] + off[None] * np.array([h, h, hth])).reshape(-1, 3)
    details = {
        "cells": int(len(cells)),
        "cell_mm": 2 * h * 1e3,
        "cell_deg": math.degrees(2 * hth),
        "levels": levels,
        "contact_tol_mm": tol * 1e3,
    }
    if len(cells) == 0:  # cannot happen when the goal itself is consistent; keep the logic honest
        return PropertyResult(
            Verdict.UNKNOWN, "no consistent cell survived, although the goal is consistent", details=details
        )
    sym = symmetry_group(shape)  # once, not per cell (the same group and arithmetic)
    sizes = np.tile([h, hth], (len(cells), 1))  # half-sizes (xy, θ) of each cell
    dist = _distances(sym, cells, goal)
    details["far_levels"] = 0
    while True:
        near = (dist[:, 0] <= config.observability_radius_xy) & (
            dist[:, 1] <= config.observability_radius_theta
        )
        eps_xy = float(np.max(dist[near, 0] + sizes[near, 0] * math.sqrt(2))) if near.any() else math.nan
        eps_th = float(np.max(dist[near, 1] + sizes[near, 1])) if near.any() else math.nan
        details.update(
            {"eps_mm": eps_xy * 1e3, "eps_deg": math.degrees(eps_th), "far_cells": int((~near).sum())}
        )
        if not (~near).any():
            return PropertyResult(
                Verdict.CERTIFIED,
                f"every pose touching {_which(touching)} within {tol * 1e3:.3g} mm"
                + ("" if touching.all() else " and not penetrating the others")
                + " lies within "
                f"{eps_xy * 1e3:.3g} mm and {math.degrees(eps_th):.3g} deg of the goal (up to symmetry)",
                details=details,
            )
        far, half = cells[~near], sizes[~near][0]  # the far cells all have the latest (smallest) size
        witness = _polished_witness(
            shape, fingers, finger_radius, goal, config, touching, far, half, rho, details
        )
        if witness is not None:
            return witness
        if details["far_levels"] >= config.observability_far_levels or (
            len(far) * 8 > config.observability_max_cells
        ):
            break
        # bisect the far cells only; the near ones keep their size
        fh, fth = half / 2
        off = np.array([[dx, dy, dt] for dx in (-1, 1) for dy in (-1, 1) for dt in (-1, 1)], dtype=float)
        children = (far[:, None, :] + off[None] * np.array([fh, fh, fth])).reshape(-1, 3)
        children = _survivors(shape, fingers, finger_radius, children, fh, fth, tol, touching)
        details["far_levels"] += 1
        cells = np.vstack([cells[near], children])
        sizes = np.vstack([sizes[near], np.tile([fh, fth], (len(children), 1))])
        dist = np.vstack([dist[near], _distances(sym, children, goal)])
    return PropertyResult(
        Verdict.UNKNOWN,
        f"{len(far)} candidate cells far from the goal could not be "
        f"resolved at cell size {2 * half[0] * 1e3:.3g} mm",
        details=details,
    )


def _distances(sym: Any, cells: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(translation, rotation) distance of each cell centre to the goal, up to symmetry (charged)."""
    dist = np.empty((len(cells), 2))
    for start in range(0, len(cells), DISTANCE_CHUNK):  # charged per chunk: a limit can stop it
        part = cells[start : start + DISTANCE_CHUNK]
        charge("observability_distance", len(part))
        dist[start : start + len(part)] = [sym.distance(c, goal) for c in part]
    return dist.reshape(-1, 2)


def _polished_witness(
    shape: Shape,
    fingers: np.ndarray,
    finger_radius: float,
    goal: np.ndarray,
    config: VerifierConfig,
    touching: np.ndarray,
    far: np.ndarray,
    half: np.ndarray,
    rho: float,
    details: dict[str, Any],
) -> PropertyResult | None:
    """A REFUTED result with a real consistent pose far from the goal, polished by least squares from
    the far cells (half-sizes ``half`` = (xy, θ)), or None when none is found."""
    tol = config.contact_tol
    h, hth = float(half[0]), float(half[1])
    gaps = np.max(_violation(finger_clearances(shape, fingers, finger_radius, far), touching), axis=1)
    order = np.argsort(gaps)
    candidates = [far[i] for i in order[:5]] + list(_spread(far, 20))
    box = np.array([4 * h, 4 * h, 4 * hth])
    for c in candidates:
        sol = least_squares(
            lambda q: _violation(finger_clearances(shape, fingers, finger_radius, q)[0], touching),
            c,
            bounds=(c - box, c + box),
            x_scale=np.array([1.0, 1.0, 1.0 / max(rho, 1e-9)]),
        )
        for q in (c, sol.x):
            gap = finger_clearances(shape, fingers, finger_radius, q)[0]
            dxy, dth = pose_distance_mod_symmetry(shape, q, goal)
            if np.max(_violation(gap, touching)) <= tol and (
                dxy > config.observability_radius_xy or dth > config.observability_radius_theta
            ):
                return PropertyResult(
                    Verdict.REFUTED,
                    f"another pose {np.round(q, 5).tolist()} touches {_which(touching)} "
                    f"(within {tol * 1e3:.3g} mm): "
                    f"{dxy * 1e3:.3g} mm, {math.degrees(dth):.3g} deg from the goal",
                    witness=np.asarray(q).tolist(),
                    details={**details, "witness_clearances_mm": (gap * 1e3).tolist()},
                )
    return None


def _violation(gap: np.ndarray, touching: np.ndarray) -> np.ndarray:
    """How far each clearance is from consistent: |gap| for touching fingers, penetration for the others."""
    return np.where(touching, np.abs(gap), np.maximum(-gap, 0.0))


def _which(touching: np.ndarray) -> str:
    return f"all {len(touching)} fingers" if touching.all() else f"the {int(touching.sum())} contact fingers"


def _survivors(
    shape: Shape,
    fingers: np.ndarray,
    r: float,
    cells: np.ndarray,
    h: float,
    hth: float,
    tol: float,
    touching: np.ndarray,
) -> np.ndarray:
    out = []
    for chunk in np.array_split(cells, max(1, len(cells) // 50_000 + 1)):
        if len(chunk) == 0:
            continue
        charge("observability_cell", len(chunk))
        gap = finger_clearances(shape, fingers, r, chunk)
        lever = np.linalg.norm(fingers[None, :, :] - chunk[:, None, :2], axis=2)
        slack = tol + h * math.sqrt(2) + hth * (lever + h * math.sqrt(2))
        out.append(chunk[np.all(_violation(gap, touching) <= slack, axis=1)])
    return np.vstack(out) if out else np.zeros((0, 3))


def _spread(cells: np.ndarray, k: int) -> np.ndarray:
    """Up to ``k`` cells far apart from each other (farthest-point sampling, deterministic)."""
    chosen = [0]
    d = np.linalg.norm(cells - cells[0], axis=1)
    while len(chosen) < min(k, len(cells)):
        i = int(np.argmax(d))
        if d[i] == 0:
            break
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(cells - cells[i], axis=1))
    return cells[chosen]

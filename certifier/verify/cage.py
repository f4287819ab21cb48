"""Static cage verification: a sound certifier (over-approximate free space) and a sound refuter.

``verify_cage`` alternates, at doubling orientation resolution, between

1. flood-filling the over-approximate free space (:mod:`certifier.verify.cspace`, ``mode="over"``)
   from the pose: if the component never touches the workspace box (which lies beyond every
   finger's reach) the real component is bounded, so the object is caged: CERTIFIED;
2. searching the under-approximate (surely free) slice graph for an escape, then turning the chain
   of free polygons into an explicit pose path and re-checking it with the exact disk geometry at
   ``path_check_step`` resolution: REFUTED with that path.

If neither succeeds up to ``max_theta_intervals`` the answer is UNKNOWN with the resolution reached.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
import shapely
import shapely.errors
import shapely.ops
from shapely.geometry import Point

from certifier.geometry import Shape
from certifier.verify.cspace import Node, SliceSpace, slice_center, slice_of
from certifier.verify.exact import check_path, finger_clearances, wrap_angle
from certifier.verify.paths import boundary_point_on_box, path_in_polygon
from certifier.verify.types import CageResult, Verdict, VerifierConfig

#: Orientation intervals of the thin slice the fast oracle uses to detect a translational escape.
THIN_INTERVALS = 4096
#: Penetration (metres) below which an input pose still counts as touching rather than colliding.
PENETRATION_TOL = 1e-9


def as_fingers(fingers: object) -> np.ndarray:
    """Finger positions as a float (N, 2) array; ValueError naming the problem otherwise."""
    try:
        arr = np.asarray(fingers, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"fingers must be a list of [x, y] positions, got {fingers!r}") from exc
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"fingers must have shape (N, 2), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("finger positions must be finite numbers")
    return arr


def as_pose(pose: Sequence[float]) -> np.ndarray:
    """A finite (x, y, θ) pose with θ wrapped to [-pi, pi)."""
    try:
        arr = np.asarray(pose, dtype=float).reshape(3)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"pose must be three numbers (x, y, theta), got {pose!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"pose must be finite, got {arr.tolist()}")
    arr[2] = wrap_angle(float(arr[2]))
    return arr


def check_radius(finger_radius: float) -> float:
    """A finite, non-negative finger radius."""
    r = float(finger_radius)
    if not math.isfinite(r) or r < 0:
        raise ValueError(f"finger_radius must be finite and non-negative, got {finger_radius}")
    return r


def workspace(
    shape: Shape, fingers: np.ndarray, finger_radius: float, margin: float
) -> tuple[tuple[float, float, float, float], np.ndarray, float]:
    """(box bounds, finger centre, reach): beyond ``reach`` from the centre the object touches no finger."""
    centre = fingers.mean(axis=0)
    reach = float(np.max(np.linalg.norm(fingers - centre, axis=1))) + shape.circumradius + finger_radius
    w = reach + margin
    return (centre[0] - w, centre[1] - w, centre[0] + w, centre[1] + w), centre, reach


def verify_cage(
    shape: Shape,
    fingers: object,
    finger_radius: float = 0.0,
    pose: Sequence[float] = (0.0, 0.0, 0.0),
    config: VerifierConfig | None = None,
) -> CageResult:
    """Decide whether static disk fingers cage the object at ``pose`` (three-valued, sound both ways)."""
    config = config or VerifierConfig()
    t0 = time.perf_counter()
    fingers = as_fingers(fingers)
    r = check_radius(finger_radius)
    q = as_pose(pose)
    if len(fingers):
        gap = finger_clearances(shape, fingers, r, q)[0]
        k = int(np.argmin(gap))
        if gap[k] < -PENETRATION_TOL:
            return CageResult(
                Verdict.UNKNOWN,
                f"the pose is in collision: finger {k} penetrates the object by {-gap[k] * 1e3:.4g} mm",
                seconds=time.perf_counter() - t0,
            )
    if len(fingers) == 0:
        path = np.vstack([q, q + np.array([1.0, 0.0, 0.0])])
        return CageResult(
            Verdict.REFUTED,
            "no fingers: the object translates away freely",
            escape_path=path,
            seconds=time.perf_counter() - t0,
        )
    bounds, centre, reach = workspace(shape, fingers, r, config.escape_margin)
    if np.linalg.norm(q[:2] - centre) >= reach:
        out = q.copy()
        out[:2] = centre + (q[:2] - centre) * (reach + config.escape_margin) / np.linalg.norm(q[:2] - centre)
        path = np.vstack([q, out])
        ok, _ = check_path(shape, fingers, r, path, config.path_check_step)
        if ok:
            return CageResult(
                Verdict.REFUTED,
                "the object is already beyond the reach of every finger",
                escape_path=path,
                seconds=time.perf_counter() - t0,
            )
    n = config.theta_intervals
    res: dict[str, float] = {}
    while n <= config.max_theta_intervals:
        over = SliceSpace.from_config(
            shape,
            fingers,
            r,
            n,
            bounds,
            "over",
            config,
        )
        res = {
            "theta_intervals": n,
            "theta_width_deg": math.degrees(2 * over.half_width),
            "erosion_mm": over.margin * 1e3,
        }
        seeds = over.nodes_at(q[0], q[1], q[2])
        flood = over.flood(seeds, config.max_slices)
        if flood.exhausted:
            return CageResult(
                Verdict.UNKNOWN,
                f"slice budget of {config.max_slices} exhausted at {n} intervals",
                resolution=res,
                seconds=time.perf_counter() - t0,
            )
        if seeds and flood.escape is None:
            extent = theta_extent(sorted({j for j, _ in flood.nodes}), n, q[2])
            return CageResult(
                Verdict.CERTIFIED,
                f"the over-approximate free component of the pose ({len(flood.nodes)} polygons in "
                f"{len({j for j, _ in flood.nodes})} of {n} orientation intervals) never reaches the escape "
                f"boundary {reach * 1e3:.1f} mm + {config.escape_margin * 1e3:.1f} mm "
                "from the fingers' centre",
                theta_extent=extent,
                resolution=res,
                seconds=time.perf_counter() - t0,
            )
        path = find_escape(shape, fingers, r, q, n, bounds, config)
        if path is not None:
            return CageResult(
                Verdict.REFUTED,
                f"escape path of {len(path)} poses through surely-free slices at {n} orientation intervals, "
                f"re-checked collision-free every {config.path_check_step * 1e6:.0f} um",
                escape_path=path,
                resolution=res,
                seconds=time.perf_counter() - t0,
            )
        n *= 2
    return CageResult(
        Verdict.UNKNOWN,
        "neither a proof nor a real escape found at the finest resolution",
        resolution=res,
        seconds=time.perf_counter() - t0,
    )


def theta_extent(indices: list[int], n: int, theta: float) -> tuple[float, float]:
    """Orientation range (unwrapped around ``theta``) covered by a cyclically contiguous set of intervals."""
    if len(indices) >= n:
        return (theta - math.pi, theta + math.pi)
    idx = np.array(sorted(indices))
    gaps = np.diff(np.concatenate([idx, [idx[0] + n]]))
    k = int(np.argmax(gaps))  # the largest gap follows idx[k]; the arc starts at idx[k+1]
    start = int(idx[(k + 1) % len(idx)])
    length = int(n - gaps[k] + 1)
    w = 2 * math.pi / n
    lo = slice_center(start, n) - w / 2
    lo = theta + wrap_angle(lo - theta)
    hi = lo + length * w
    if hi < theta:  # keep the pose inside the reported range
        lo, hi = lo + 2 * math.pi, hi + 2 * math.pi
    return (float(lo), float(hi))


def find_escape(
    shape: Shape,
    fingers: np.ndarray,
    r: float,
    q: np.ndarray,
    n: int,
    bounds: tuple[float, float, float, float],
    config: VerifierConfig,
    space: SliceSpace | None = None,
) -> np.ndarray | None:
    """A real escape path (k, 3) from ``q``, or None: walk the surely-free slice graph, then check exactly."""
    under = space or SliceSpace.from_config(
        shape,
        fingers,
        r,
        n,
        bounds,
        "under",
        config,
        clearance=config.refuter_clearance,
    )
    start = _join(shape, fingers, r, q, under, config)
    if start is None:
        return None
    node, xy = start
    flood = under.flood([node], config.max_slices)
    if flood.escape is None:
        return None
    try:
        path = chain_to_path(under, flood.path_to(flood.escape), q, xy)
    except (ValueError, IndexError, shapely.errors.GEOSException):
        return None  # a degenerate (rounding-level) contact between polygons: no witness, never a crash
    ok, _ = check_path(shape, fingers, r, path, config.path_check_step)
    return path if ok else None


def _join(
    shape: Shape,
    fingers: np.ndarray,
    r: float,
    q: np.ndarray,
    under: SliceSpace,
    config: VerifierConfig,
    tries: int = 6,
) -> tuple[Node, np.ndarray] | None:
    """A surely-free polygon reachable from ``q`` by an exactly checked straight translation."""
    pt = Point(q[0], q[1])
    cands = []
    for j in slice_of(q[2], under.n_intervals):
        for i, g in enumerate(under.slice(j)):
            cands.append((g.distance(pt), (j, i)))
    for dist, node in sorted(cands)[:tries]:
        g = under.polygon(node)
        if dist == 0.0:
            return node, q[:2].copy()
        target = np.asarray(shapely.ops.nearest_points(g, pt)[0].coords[0])
        seg = np.vstack([q, [target[0], target[1], q[2]]])
        ok, _ = check_path(shape, fingers, r, seg, config.path_check_step)
        if ok:
            return node, target
    return None


def chain_to_path(space: SliceSpace, chain: list[Node], q: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Poses along a chain of touching free polygons, ending on the workspace boundary."""
    poses = [q.copy(), np.array([xy[0], xy[1], q[2]])]
    cur, th = np.asarray(xy, dtype=float), float(q[2])
    for a, b in zip(chain[:-1], chain[1:], strict=True):
        pa, pb = space.polygon(a), space.polygon(b)
        t = np.asarray(pa.intersection(pb).representative_point().coords[0])
        for p in path_in_polygon(pa, cur, t)[1:]:
            poses.append(np.array([p[0], p[1], th]))
        if b[0] != a[0]:
            th = th + wrap_angle(slice_center(b[0], space.n_intervals) - th)
            poses.append(np.array([t[0], t[1], th]))
        cur = t
    last = space.polygon(chain[-1])
    end = boundary_point_on_box(last, space.bounds)
    for p in path_in_polygon(last, cur, end)[1:]:
        poses.append(np.array([p[0], p[1], th]))
    return np.vstack(poses)


def is_caged_fast(
    shape: Shape,
    fingers: object,
    finger_radius: float = 0.0,
    pose: Sequence[float] = (0.0, 0.0, 0.0),
    n_intervals: int = 24,
    escape_margin: float = 0.01,
    max_slices: int = 2048,
    quad_segs: int = 4,
    samples: int = 4,
) -> bool | None:
    """Quick three-valued cage test for per-step reward oracles.

    True: proven caged (the over-approximate component over all orientations at ``n_intervals`` is
    bounded). False: surely not caged (the object can translate out at its current orientation
    through surely-free space). None: undecided at this resolution (or the pose is in collision).
    Cost grows with the number of orientation intervals the caged component spans; coarser
    ``n_intervals`` is faster but certifies only looser cages.
    """
    fingers = as_fingers(fingers)
    r = check_radius(finger_radius)
    q = as_pose(pose)
    if len(fingers) == 0:
        return False
    if np.any(finger_clearances(shape, fingers, r, q)[0] < -PENETRATION_TOL):
        return None
    bounds, centre, reach = workspace(shape, fingers, r, escape_margin)
    if np.linalg.norm(q[:2] - centre) >= reach:
        return False
    # a thin orientation interval around the current θ: "translates out without turning"
    under = SliceSpace(shape, fingers, r, THIN_INTERVALS, bounds, "under", clearance=0.0, quad_segs=quad_segs)
    for node in under.nodes_at(q[0], q[1], q[2]):
        if under.escapes(node):  # a straight-ish translation at fixed θ inside surely-free space
            return False
    over = SliceSpace(shape, fingers, r, n_intervals, bounds, "over", quad_segs=quad_segs, samples=samples)
    seeds = over.nodes_at(q[0], q[1], q[2])
    flood = over.flood(seeds, max_slices)
    if seeds and flood.escape is None and not flood.exhausted:
        return True
    return None

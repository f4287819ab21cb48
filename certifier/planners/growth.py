"""Backward growth of a certified plan: prepend a waypoint that backs every finger off outward.

The fingers start farther out, so the certified initial set (the caged component at the first
waypoint) can only grow if the cage still holds while they close back onto the old start. How far
is a question for the verifier: each round bisects the back-off ``d``, keeping the largest ``d``
whose plan is certified with a larger set, and then grows again from the new start (bisecting
below that ``d``). Every finger moves by ``d`` away from the nominal pose: along the ray from its
origin, or, where that ray gains little clearance (a finger in a pocket near the origin), along
the normal of the object's nearest boundary point, so it backs out of the pocket instead of into
the object (:func:`backoff_directions`). When the verifier refutes a back-off with an escape, its
witness says where the object got out: the fingers whose directions flank the escape are backed
off by half as much (one cheap repair) before the bisection gives up on that value. After the
uniform bisection of a round, each finger in turn is backed off further on its own (bisected
again), keeping every extra back-off the verifier certifies with a larger set: the uniform
back-off stops at the first finger pair that opens an escape, while the other fingers can often
go farther.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from certifier.geometry import Shape
from certifier.geometry.primitives import wrap_angle
from certifier.planners.base import Candidate, PlanRequest, Proposals
from certifier.uncertainty import set_size


@dataclass(frozen=True)
class GrowthOptions:
    """Bisection range and budget of :class:`GrowthPlanner` (metres)."""

    max_backoff: float = 8e-3
    bisections: int = 4
    rounds: int = 4
    #: Stop growing once a round adds less than this fraction of volume.
    min_gain: float = 0.05
    #: Bisections of each finger's own extra back-off after a round's uniform one (0: none).
    finger_bisections: int = 2
    #: Back-off directions (:func:`backoff_directions`): 'auto', 'radial' or 'away'.
    directions: str = "auto"

    def __post_init__(self) -> None:
        if self.directions not in ("auto", "away", "radial"):
            raise ValueError(f"growth directions must be 'auto', 'away' or 'radial', got {self.directions!r}")


class GrowthPlanner:
    """Grows one certified plan backwards (module docstring)."""

    name = "growth"

    def __init__(self, seed: Candidate, seed_volume: float, options: GrowthOptions = GrowthOptions()) -> None:
        """``seed`` must be a plan the verifier certified, with initial-set volume ``seed_volume``."""
        self.seed, self.seed_volume, self.options = seed, seed_volume, options

    def propose(self, shape: Shape, request: PlanRequest) -> Proposals:
        """Bisected back-offs, round after round; needs the verifier's results sent back."""
        o = self.options
        current, best = np.asarray(self.seed.waypoints, dtype=float), self.seed_volume
        limit = o.max_backoff  # later rounds bisect below the previous round's back-off
        for rnd in range(o.rounds):
            start_volume = best
            dirs = backoff_directions(shape, current[0], o.directions)
            lo, hi, found = 0.0, limit, None
            d = hi
            for _ in range(o.bisections):
                offsets = d * dirs
                for attempt in ("uniform", "repair"):
                    w = np.concatenate([(current[0] + offsets)[None], current])
                    result = yield self._candidate(w, rnd, d, attempt)
                    vol = _volume(result)
                    if vol is not None and vol > best:
                        lo, found, best = d, w, vol
                        break
                    flank = escape_flank(result, current[0])
                    if attempt == "repair" or flank is None:
                        hi = d
                        break
                    offsets = offsets.copy()
                    offsets[flank] *= 0.5
                d = 0.5 * (lo + hi)
            if found is None:
                return
            kept: dict[int, float] = {}  # finger -> extra back-off kept this round
            for i in range(len(dirs)) if o.finger_bisections else ():
                f_lo, f_hi = 0.0, max(limit - lo, lo)
                e = f_hi
                for _ in range(o.finger_bisections):
                    w = found.copy()
                    w[0, i] += e * dirs[i]
                    result = yield self._candidate(w, rnd, lo, "finger", {**kept, i: e})
                    vol = _volume(result)
                    if vol is not None and vol > best:
                        kept[i], best, found = e, vol, w
                        break
                    f_hi = e
                    e = 0.5 * (f_lo + f_hi)
            current, limit = found, lo
            if best < (1 + o.min_gain) * start_volume:
                return

    def _candidate(
        self, w: np.ndarray, rnd: int, d: float, attempt: str, extras: dict[int, float] | None = None
    ) -> Candidate:
        s = self.seed
        params = {**s.params, "growth_round": rnd, "backoff_mm": d * 1e3}
        if attempt == "repair":
            params["repaired"] = True
        for i, e in sorted((extras or {}).items()):
            params[f"finger{i}_extra_mm"] = e * 1e3
        return Candidate(
            w, f"{s.planner}+growth", params, s.goal_contacts, s.theta_schedule, s.limit_rule, s.verifier
        )


def _volume(result: Any) -> float | None:
    """The certified initial set's volume, or None when the plan is not certified."""
    if result is None or not result.is_certified:
        return None
    size = set_size(result.initial_set)
    return None if size is None else size.volume


def outward(fingers: np.ndarray) -> np.ndarray:
    """Unit vectors from the nominal pose's origin through each finger (N, 2)."""
    f = np.asarray(fingers, dtype=float)
    n = np.linalg.norm(f, axis=1, keepdims=True)
    return np.where(n > 1e-12, f / np.maximum(n, 1e-12), np.array([[1.0, 0.0]]))


def away(shape: Shape, fingers: np.ndarray) -> np.ndarray:
    """Unit vectors (N, 2) that increase each finger's clearance fastest at the nominal pose: from
    the object's nearest boundary point to the finger centre, averaged over the edges at the same
    distance (the bisector at a concave corner); a finger inside the object gets :func:`outward`."""
    f = np.asarray(fingers, dtype=float)
    out = outward(f)
    rings = [shape.polygon.exterior, *shape.polygon.interiors]
    edges = np.concatenate([np.stack([c[:-1], c[1:]], axis=1) for c in (np.asarray(r.coords) for r in rings)])
    a, e = edges[:, 0], edges[:, 1] - edges[:, 0]
    for i, p in enumerate(f):
        t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-30), 0, 1)
        v = p - (a + t[:, None] * e)
        d = np.linalg.norm(v, axis=1)
        near = d <= d.min() + 1e-7
        if d.min() < 1e-9 or shape.polygon.contains(_point(p)):
            continue
        u = (v[near] / d[near, None]).sum(axis=0)
        if float(np.linalg.norm(u)) > 1e-9:
            out[i] = u / np.linalg.norm(u)
    return out


def backoff_directions(shape: Shape, fingers: np.ndarray, rule: str) -> np.ndarray:
    """Growth directions (N, 2): 'radial' (:func:`outward`), 'away' (:func:`away`), or 'auto': radial
    where moving 1 mm radially gains at least 0.5 mm of clearance, else away (a finger in a pocket
    near the origin would otherwise be pushed into the object)."""
    from certifier.verify.exact import finger_clearances

    radial = outward(fingers)
    if rule == "radial":
        return radial
    off = away(shape, fingers)
    if rule == "away":
        return off
    f = np.asarray(fingers, dtype=float)
    before = finger_clearances(shape, f, 0.0, np.zeros(3))[0]
    after = finger_clearances(shape, f + 1e-3 * radial, 0.0, np.zeros(3))[0]
    return np.where((after - before >= 0.5e-3)[:, None], radial, off)


def _point(p: np.ndarray):  # noqa: ANN202 - a shapely Point
    import shapely

    return shapely.Point(float(p[0]), float(p[1]))


def escape_flank(result: Any, fingers: np.ndarray) -> list[int] | None:
    """The two fingers whose directions are nearest the direction of a REFUTED escape witness."""
    if result is None or result.invariance.verdict.value != "REFUTED":
        return None
    witness = result.invariance.witness
    path = None if not isinstance(witness, dict) else witness.get("escape_path")
    if path is None or len(np.atleast_2d(path)) < 2:
        return None
    path = np.atleast_2d(np.asarray(path, dtype=float))
    v = path[-1, :2] - path[0, :2]
    if float(np.linalg.norm(v)) < 1e-9:
        return None
    phi = math.atan2(v[1], v[0])
    ang = np.arctan2(fingers[:, 1], fingers[:, 0])
    diff = np.abs(wrap_angle(ang - phi))
    return [int(i) for i in np.argsort(diff)[:2]]

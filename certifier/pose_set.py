"""Sets of object poses: the uncertain initial sets that certificates and the environment share.

Two kinds, both sampled from a caller's seeded ``numpy.random.Generator``:

* :class:`PoseBox` — the box ``[cx ± hx] x [cy ± hy] x [cθ ± hθ]``.
* :class:`SlicedPoseSet` — a union of orientation intervals, each with a translation polygon that
  holds for every θ in the interval (the form in which the verifier reports a certified initial set).
  It carries its largest inscribed :class:`PoseBox` for convenient sampling.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.prepared import prep

from certifier.errors import FormatError

#: Tolerance (metres for translations, radians for orientations) of :meth:`SlicedPoseSet.uncovered_by`:
#: far below any certified set's size, far above the rounding of a JSON round trip (exact for floats).
SUBSET_TOL = 1e-9


@dataclass(frozen=True)
class PoseBox:
    """Poses (x, y, θ) with |x - cx| <= hx, |y - cy| <= hy, |θ - cθ| <= hθ (metres, radians)."""

    half_widths: tuple[float, float, float]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        hw = tuple(float(v) for v in self.half_widths)
        c = tuple(float(v) for v in self.center)
        if len(hw) != 3 or len(c) != 3:
            raise ValueError("PoseBox needs three half-widths and a three-component centre (x, y, theta)")
        if not all(np.isfinite(hw + c)) or min(hw) < 0:
            raise ValueError(f"PoseBox half-widths must be finite and non-negative, got {hw}")
        object.__setattr__(self, "half_widths", hw)
        object.__setattr__(self, "center", c)

    def sample(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform samples: shape (3,) if ``n`` is None, else (n, 3)."""
        size = None if n is None else (n, 3)
        u = rng.uniform(-1.0, 1.0, size=size if size else 3)
        return np.asarray(self.center) + u * np.asarray(self.half_widths)

    def contains(self, pose: Any, tol: float = 1e-12) -> bool:
        """Whether ``pose`` lies in the box."""
        d = np.abs(np.asarray(pose, dtype=float) - np.asarray(self.center))
        return bool(np.all(d <= np.asarray(self.half_widths) + tol))

    def scaled(self, factor: float) -> PoseBox:
        """The box with every half-width multiplied by ``factor`` (same centre)."""
        return PoseBox(tuple(h * factor for h in self.half_widths), self.center)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation."""
        return {"kind": "box", "half_widths": list(self.half_widths), "center": list(self.center)}


@dataclass(frozen=True)
class PoseSlice:
    """All poses with θ in ``[theta_lo, theta_hi]`` and (x, y) in ``polygon`` (world frame)."""

    theta_lo: float
    theta_hi: float
    polygon: Polygon

    @property
    def measure(self) -> float:
        """Volume of the slice in m^2·rad."""
        return float(self.polygon.area * (self.theta_hi - self.theta_lo))


@dataclass(frozen=True)
class SlicedPoseSet:
    """A union of :class:`PoseSlice` (sorted, non-overlapping θ intervals) plus an inscribed box."""

    slices: tuple[PoseSlice, ...]
    inscribed_box: PoseBox | None = None
    _weights: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.slices:
            raise ValueError("SlicedPoseSet needs at least one slice")
        for s in self.slices:
            if not s.theta_hi >= s.theta_lo or s.polygon.is_empty:
                raise ValueError(
                    f"invalid pose slice [{s.theta_lo}, {s.theta_hi}] with empty polygon or bad range"
                )
        meas = np.array([max(s.measure, 0.0) for s in self.slices])
        if meas.sum() <= 0:
            meas = np.array([max(s.polygon.area, 1e-300) for s in self.slices])
        object.__setattr__(self, "_weights", meas / meas.sum())

    @property
    def theta_range(self) -> tuple[float, float]:
        """Smallest and largest orientation in the set."""
        return (min(s.theta_lo for s in self.slices), max(s.theta_hi for s in self.slices))

    def sample(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform samples (by volume) by rejection inside each slice's polygon."""
        m = 1 if n is None else n
        out = np.empty((m, 3))
        picks = rng.choice(len(self.slices), size=m, p=self._weights)
        for k, i in enumerate(picks):
            s = self.slices[i]
            x0, y0, x1, y1 = s.polygon.bounds
            prepared = prep(s.polygon)
            for _ in range(10_000):
                x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
                if prepared.covers(Point(x, y)):
                    break
            else:  # pragma: no cover - a non-empty polygon is always hit eventually
                x, y = s.polygon.representative_point().coords[0]
            out[k] = (x, y, rng.uniform(s.theta_lo, s.theta_hi))
        return out[0] if n is None else out

    def contains(self, pose: Any, tol: float = 1e-12) -> bool:
        """Whether ``pose`` lies in one of the slices."""
        x, y, th = (float(v) for v in pose)
        pt = Point(x, y)
        return any(
            s.theta_lo - tol <= th <= s.theta_hi + tol and s.polygon.buffer(tol).covers(pt)
            for s in self.slices
        )

    def uncovered_by(self, other: SlicedPoseSet, tol: float = SUBSET_TOL) -> str | None:
        """Why this set is not contained in ``other`` (up to ``tol`` metres/radians), or None if it is.

        Slice by slice: the orientation interval of every slice must be covered by the intervals of
        ``other``, and its polygon must be covered by the ``tol``-dilated polygon of every slice of
        ``other`` whose interval overlaps it (``other`` holds one polygon per interval).
        """
        for k, s in enumerate(self.slices):
            overlap = [o for o in other.slices
                       if o.theta_lo < s.theta_hi - tol and o.theta_hi > s.theta_lo + tol]
            if s.theta_hi - s.theta_lo <= tol:  # a degenerate interval: the slices containing it
                overlap = [o for o in other.slices if o.theta_lo - tol <= s.theta_lo <= o.theta_hi + tol]
            covered, reach = not overlap, s.theta_lo
            for o in sorted(overlap, key=lambda o: o.theta_lo):
                if o.theta_lo > reach + tol:
                    break
                reach = max(reach, o.theta_hi)
            else:
                covered = bool(overlap) and reach >= s.theta_hi - tol
            if not covered:
                return (f"slice {k} (theta [{s.theta_lo:.9g}, {s.theta_hi:.9g}] rad) is not covered by the "
                        "other set's orientation intervals")
            for o in overlap:
                if not o.polygon.buffer(tol).covers(s.polygon):
                    excess = s.polygon.difference(o.polygon).area
                    return (f"slice {k} (theta [{s.theta_lo:.9g}, {s.theta_hi:.9g}] rad): its polygon leaves "
                            f"the other set's by {excess:.3g} m^2")
        return None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation: per slice the exterior vertex list, and ``holes`` (a list of
        interior vertex lists) when the polygon has holes."""
        return {
            "kind": "sliced",
            "slices": [_slice_dict(s) for s in self.slices],
            "inscribed_box": None if self.inscribed_box is None else self.inscribed_box.to_dict(),
        }


def _ring_list(ring: Any) -> list[list[float]]:
    """A closed ring's vertices (without the repeated last one) as plain floats."""
    return [list(map(float, xy)) for xy in np.asarray(ring.coords)[:-1]]


def _slice_dict(s: PoseSlice) -> dict[str, Any]:
    if not isinstance(s.polygon, Polygon):
        raise ValueError(f"a pose slice needs a Polygon, got {s.polygon.geom_type}")
    out: dict[str, Any] = {"theta": [s.theta_lo, s.theta_hi], "polygon": _ring_list(s.polygon.exterior)}
    if s.polygon.interiors:
        out["holes"] = [_ring_list(r) for r in s.polygon.interiors]
    return out


def _slice_from_dict(s: dict[str, Any]) -> PoseSlice:
    poly = Polygon(s["polygon"], [list(h) for h in s.get("holes") or ()])
    if not poly.is_valid:
        raise ValueError(f"slice polygon is invalid ({shapely.is_valid_reason(poly)})")
    return PoseSlice(float(s["theta"][0]), float(s["theta"][1]), poly)


PoseSet = PoseBox | SlicedPoseSet


def pose_set_from_dict(data: Any) -> PoseSet:
    """Inverse of ``to_dict`` for either kind; raises :class:`FormatError` on malformed input."""
    try:
        if data["kind"] == "box":
            return PoseBox(tuple(data["half_widths"]), tuple(data.get("center", (0.0, 0.0, 0.0))))
        if data["kind"] == "sliced":
            slices = tuple(_slice_from_dict(s) for s in data["slices"])
            box = data.get("inscribed_box")
            return SlicedPoseSet(slices, None if box is None else pose_set_from_dict(box))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise FormatError(f"malformed pose set: {exc}") from exc
    raise FormatError(f"malformed pose set: unknown kind {data.get('kind')!r}")

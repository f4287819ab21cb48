"""The user's pose uncertainty, as a request a certified initial set must contain, and set sizes.

An :class:`Uncertainty` is a box ``[±hx] × [±hy] × [±hθ]`` around the nominal pose (0, 0, 0);
``hθ >= π`` means every orientation. A certified initial set (:class:`SlicedPoseSet`) *contains*
it when the orientation slices cover ``[-hθ, hθ]`` without a gap and every slice meeting that
range holds the translation rectangle ``[±hx] × [±hy]``. :func:`set_size` states a set's θ range,
inscribed box and volume, the figures the search, the CLI and the benchmark report.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from shapely.geometry import box

from certifier.pose_set import SlicedPoseSet

#: Command-line spelling of "every orientation, at the nominal position".
ALL_ORIENTATIONS = "all-orientations"
#: Slack (radians) when checking that slices leave no orientation gap.
THETA_GAP_TOL = 1e-9


@dataclass(frozen=True)
class Uncertainty:
    """Half-widths (metres, metres, radians) of the requested box around the nominal pose."""

    half_widths: tuple[float, float, float]

    def __post_init__(self) -> None:
        hx, hy, ht = self.half_widths
        if not all(math.isfinite(v) and v >= 0 for v in (hx, hy, ht)):
            raise ValueError(f"uncertainty half-widths must be finite and >= 0, got {self.half_widths}")

    @property
    def all_orientations(self) -> bool:
        """Whether every orientation is requested."""
        return self.half_widths[2] >= math.pi

    @classmethod
    def parse(cls, text: str) -> Uncertainty:
        """``'X,Y,THETA'`` (mm, mm, degrees) or ``'all-orientations'``; ``ValueError`` naming the problem."""
        t = text.strip().lower()
        if t == ALL_ORIENTATIONS:
            return cls((0.0, 0.0, math.pi))
        parts = [p.strip() for p in t.split(",")]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            vals = []
        if len(vals) != 3:
            raise ValueError(
                f"--uncertainty must be 'X,Y,THETA' (mm, mm, degrees) or '{ALL_ORIENTATIONS}', got {text!r}"
            )
        if not all(math.isfinite(v) and v >= 0 for v in vals):
            raise ValueError(f"--uncertainty half-widths must be finite and >= 0, got {text!r}")
        return cls((vals[0] * 1e-3, vals[1] * 1e-3, min(math.radians(vals[2]), math.pi)))

    def describe(self) -> str:
        """Human-readable form (mm, degrees)."""
        hx, hy, ht = self.half_widths
        theta = "every orientation" if self.all_orientations else f"±{math.degrees(ht):.3g}°"
        return f"±{hx * 1e3:.3g} mm × ±{hy * 1e3:.3g} mm × {theta}"

    def contained_in(self, pose_set: SlicedPoseSet | None) -> bool:
        """Whether ``pose_set`` contains the whole requested box (see the module docstring)."""
        return pose_set is not None and coverage_gap(self, pose_set) is None


def coverage_gap(request: Uncertainty, pose_set: SlicedPoseSet) -> str | None:
    """Why ``pose_set`` misses ``request`` (None when it contains it)."""
    hx, hy, ht = request.half_widths
    lo, hi = (-math.pi, math.pi) if request.all_orientations else (-ht, ht)
    rect = box(-hx, -hy, hx, hy) if hx > 0 or hy > 0 else box(-1e-12, -1e-12, 1e-12, 1e-12)
    reached, checked = lo, False
    for s in sorted(pose_set.slices, key=lambda s: s.theta_lo):
        # slices within the tolerance of the interval are checked too: a request of one orientation
        # (θ half-width 0) between two slices that meet there (θ ends ±2e-16) checks both
        if s.theta_hi < lo - THETA_GAP_TOL or s.theta_lo > hi + THETA_GAP_TOL:
            continue
        checked = True
        if s.theta_lo > reached + THETA_GAP_TOL:
            return f"no certified pose at θ = {math.degrees(reached):.3g}°"
        if not s.polygon.covers(rect):
            return (
                f"the slice at θ in [{math.degrees(s.theta_lo):.3g}°, {math.degrees(s.theta_hi):.3g}°] "
                "does not hold the requested translations"
            )
        reached = max(reached, s.theta_hi)
    if not checked or reached < hi - THETA_GAP_TOL:
        return f"no certified pose at θ = {math.degrees(reached):.3g}°"
    return None


@dataclass(frozen=True)
class SetSize:
    """θ range (radians), inscribed box half-widths (m, m, rad; None: no box) and volume (m²·rad)."""

    theta_range: tuple[float, float]
    box: tuple[float, float, float] | None
    volume: float

    @property
    def every_orientation(self) -> bool:
        """Whether the θ range spans the whole circle."""
        return self.theta_range[1] - self.theta_range[0] >= 2 * math.pi - 1e-6

    def describe(self) -> str:
        """'θ [a°, b°], box ±x mm × ±θ°, volume V mm²·rad'."""
        lo, hi = (math.degrees(v) for v in self.theta_range)
        th = "every orientation" if self.every_orientation else f"θ [{lo:.1f}°, {hi:.1f}°]"
        b = "no box"
        if self.box is not None:
            b = f"box ±{self.box[0] * 1e3:.2f} mm × ±{math.degrees(self.box[2]):.1f}°"
        return f"{th}, {b}, volume {self.volume * 1e6:.4g} mm²·rad"


def set_size(pose_set: SlicedPoseSet | None) -> SetSize | None:
    """The :class:`SetSize` of a certified initial set (None for no set)."""
    if pose_set is None:
        return None
    b = pose_set.inscribed_box
    return SetSize(
        pose_set.theta_range,
        None if b is None else tuple(float(v) for v in b.half_widths),
        float(sum(s.measure for s in pose_set.slices)),
    )


def max_translation_at(pose_set: SlicedPoseSet | None, theta_half: float, tol: float = 1e-5) -> float | None:
    """Largest t (metres, to ``tol``) such that ``pose_set`` contains ±t × ±t × ±``theta_half``;
    None when it does not even hold the nominal position over ±``theta_half``."""
    if pose_set is None or not Uncertainty((0.0, 0.0, theta_half)).contained_in(pose_set):
        return None
    return _largest(lambda t: Uncertainty((t, t, theta_half)).contained_in(pose_set), 0.2, tol)


def max_rotation_at(pose_set: SlicedPoseSet | None, xy_half: float, tol: float = 1e-4) -> float | None:
    """Largest θ half-width (radians, to ``tol``; π: every orientation) such that ``pose_set``
    contains ±``xy_half`` × ±``xy_half`` × ±θ; None when it does not hold ±``xy_half`` at θ = 0."""
    if pose_set is None or not Uncertainty((xy_half, xy_half, 0.0)).contained_in(pose_set):
        return None
    if Uncertainty((xy_half, xy_half, math.pi)).contained_in(pose_set):
        return math.pi
    return _largest(lambda t: Uncertainty((xy_half, xy_half, t)).contained_in(pose_set), math.pi, tol)


def max_box_scale(pose_set: SlicedPoseSet | None, half_widths: tuple[float, float, float],
                  tol: float = 1e-3, s_max: float = 4.0) -> float | None:
    """Largest s in [0, ``s_max``] (bisected to ``tol`` from that fixed interval, so equal sets give
    equal values) such that ``pose_set`` contains the box s·``half_widths`` (θ part capped at π:
    every orientation); None when it does not even contain the nominal pose."""
    if not all(math.isfinite(v) and v >= 0 for v in half_widths) or not max(half_widths) > 0:
        raise ValueError(f"max_box_scale: half-widths must be finite, >= 0 and not all 0, got {half_widths}")
    if not (tol > 0 and s_max > 0):
        raise ValueError(f"max_box_scale: need tol > 0 and s_max > 0, got {tol}, {s_max}")

    def holds(s: float) -> bool:
        hx, hy, ht = (s * v for v in half_widths)
        return Uncertainty((hx, hy, min(ht, math.pi))).contained_in(pose_set)

    if pose_set is None or not holds(0.0):
        return None
    return s_max if holds(s_max) else _largest(holds, s_max, tol)


def _largest(holds: Callable[[float], bool], hi: float, tol: float) -> float:
    """Bisection on [0, ``hi``] of a monotone test true at 0: the last value found true, to ``tol``."""
    lo = 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return lo

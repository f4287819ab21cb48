"""A fast, conservative cage test on a band of orientation slices around the object's orientation.

Written for the per-step reward oracle (it shares no code with the independent verifier, against
which it is tested). For fixed disk fingers the configuration space of the object is cut into
``n_intervals`` closed orientation intervals ``I_j`` of half-width δ. In interval j the free
translations are *over*-approximated by the box minus the obstacle cores
``p − R(θ_j)·core``, ``core = erode(∩_k R(φ_k)·(O ⊕ B(r)), e)`` with ``e = (R + r)·(δ/S) / cos(α/2)``
(R the circumradius, α the buffer's arc step, φ_k the midpoints of S equal sub-intervals of
[-δ, δ], ``S = core_samples``): a point of the core is inside the real C-obstacle for every θ in
``I_j`` (every θ is within δ/S of some θ_j + φ_k, and rotating by at most δ/S moves the point by at
most ``(R + r)·δ/S``), so every truly free pose of the interval lies in the free polygons. The
dilation ``O ⊕ B(r)`` is shapely's chord polygon, which lies inside the true disk dilation, and
chord artefacts of the erosion are absorbed by the ``1/cos(α/2)`` factor, so both approximations
only shrink the obstacles. The core's rings are then simplified from the inside
(:func:`inner_simplify`, ``simplify_tol``; ``fallback_simplify_tol`` for the coarse level below,
whose intersected copies leave a saw-tooth of low teeth in the concave corners): cutting off low
convex ears removes points of the core and adds none, so the simplified core is sound too, with
fewer vertices (cheaper slices), and it can only lose proofs, never add one.

The bounded free regions of a slice are the holes of the union of its obstacle cores (the rest of
the free plane is the unbounded outside). Starting from the hole that holds the object, a flood
fill over holes of neighbouring slices that intersect it (neighbouring intervals share their
boundary angle) is confined to the band ``j0 - M .. j0 + M``. A hole that is not strictly inside a
neighbour's filled obstacle union meets that neighbour's outside: not caged. If the component
meets no outside and does not reach the band's outer slices, it is a bounded component of an
over-approximation of the free space over *all* orientations, hence the object is **caged** (a
proof). Otherwise the band is doubled up to ``max_half_band`` (the full circle when that covers
it). The full circle is also flooded once at the coarse resolution ``fallback_intervals`` (wide
intervals whose cores intersect ``fallback_samples`` rotated copies, the same erosion as the fine
slices): loose cages that let the object turn far or all the way round are proven there in a few
slices. By default (``fallback_after=0``) one more full-circle flood runs at ``middle_intervals``
(same erosion again), and the three floods follow the object's own fine slice in the order below;
with ``fallback_after=M > 0`` the coarse flood runs once the band reaches ±M undecided (and no
middle one). The fine band's flood resumes where the narrower band stopped when it widens.

The three levels are nested: with the default resolutions the sample angles of the middle and coarse
cores are fine interval centres, so a middle core is the intersection of the fine cores of the
intervals it spans and a coarse core that of the middle ones (``erode(∩ R·D) = ∩ R·erode(D)``, up
to the polygons' approximation of the erosion; the coarser simplification only removes more).
Hence the coarse free space contains the middle one, which contains the fine one, and a component
of a finer level lies in the component of the same object at a coarser one: a finer level that
finds its component meeting the unbounded free region, or a middle flood that proves no cage,
means that no coarser level can prove the cage, and such coarser floods are skipped (were the
approximation to break this, a proof would be forgone, which is conservative). The order of the
floods follows the previous check: after a check that proved no cage (``band_after_open``) the
fine band runs first, then the middle flood and the coarse one (``coarse_after_open``; without it,
the coarse flood first, then the fine band, then the middle flood); after a proof by the middle
flood for which the coarse flood had failed (``skip_coarse_after_miss``) the next check starts with
the middle flood, and the one after that with the coarse flood again; otherwise coarse, middle,
fine. When the budget is spent the answer is "not proven caged" — conservative, never
optimistic. Each flood is a proof on its own, so the answer is "caged" iff one of the floods run
proves it, and the order only changes which floods run, by the nesting above. The cyclic garbage
collector is paused during a check (``pause_gc``).

The ``"clipper"`` backend (:class:`_ClipHoles`, the default when pyclipper is installed) builds
the slices one at a time as the flood reaches them, with Clipper's integer polygon operations;
the ``"geos"`` backend (:class:`_Holes`, shapely) is the reference it is tested
against (the same flags on the benchmark's states; its predicates are strict where Clipper's ask for
positive area, which only matters for zero-area contacts no true path can use).
``BandCageConfig(n_intervals=64, core_samples=2, max_half_band=8)`` keeps the erosion of the
default at half the slices (cheaper, with slightly different proofs: docs/bench_oracle.md);
``extra_core_samples`` unites the core with a less eroded sampled one (more proofs on clean
states, fewer where the simulator's fingers sink into the object, which the erosion absorbs).

Two shortcuts run first (``BandCageConfig.shortcuts``; each is much cheaper than building a slice,
costs in docs/bench_oracle.md):

* **Free ray** (a rejection that never changes the answer): if a straight ray from the object's
  position misses the convex hulls of all obstacle cores of its slice (angular arcs, numpy only),
  the position is in the unbounded free region of that slice, so the band check would find no
  bounded region holding it: "not caged", without building the slice.
* **Chord cycle** (a proof): take a body point ``b`` and the chord function
  ``s(ψ) = a(ψ) + a(ψ + π)``, where ``a(ψ)`` is how far the ray from ``b`` in direction ψ stays
  inside ``K = O ⊕ B(r)``, and ``W = min_ψ s(ψ)``. Two fingers closer than ``W`` cover the
  segment between them for *every* orientation (a point at fraction t of the segment lies within
  ``t·d < a`` of one finger along the body ray), so a cycle of fingers with consecutive distances
  below ``W`` is a closed curve Γ inside the obstacles of every slice. Free space cannot cross
  Γ × S¹; if Γ winds around the current world position of ``b``, the object's free component lies
  in the bounded inside of Γ (times S¹): **caged**. ``a`` is sampled at ``chord_directions``
  directions on ``K`` eroded by ``(R_b + r)·π/chord_directions`` (times the chord factor), so a
  sample bounds ``a`` for every direction within half a sample spacing; ``b`` is the candidate
  (origin, pole of inaccessibility, part centroids) with the largest ``W``.
"""

from __future__ import annotations

import gc
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import shapely
import shapely.affinity
import shapely.ops
from shapely.geometry import Point, Polygon

from certifier.geometry import Shape
from certifier.geometry.primitives import interval_index, rotate_xy, rotation, wrap_angle

try:  # Clipper's integer polygon operations: the fast backend of the slices (GEOS otherwise)
    import pyclipper
except ImportError:  # pragma: no cover - pyclipper is a dependency; GEOS is the reference backend
    pyclipper = None

#: Absolute extra erosion (metres) absorbing floating-point error.
ABS_MARGIN = 1e-7
#: Clipper units per metre (the ``"clipper"`` backend rounds coordinates to 1 nm, a hundredth of
#: :data:`ABS_MARGIN`).
CLIP_SCALE = 1e9
#: The slice backends (:class:`BandCageConfig.backend`).
BACKENDS = ("auto", "clipper", "geos")


@dataclass(frozen=True)
class BandCageConfig:
    """Resolution and budget of :class:`BandCage`."""

    #: Orientation intervals covering [-pi, pi).
    n_intervals: int = 128
    #: Rotated copies of the body intersected per interval (1: none); the erosion shrinks by this
    #: factor, so wider intervals (fewer slices) keep their obstacles (module docstring).
    core_samples: int = 1
    #: When > 0, the core is the union of the cores of ``core_samples`` and of this many copies
    #: (each is inside the C-obstacle over the whole interval, so their union is too).
    extra_core_samples: int = 0
    #: Largest half-band (intervals on each side of the object's) before giving up.
    max_half_band: int = 16
    #: Segments per quarter circle of the shapely buffers (fewer = faster, slightly more conservative).
    quad_segs: int = 2
    #: Distance (m) beyond every finger's reach at which a component counts as escaped.
    escape_margin: float = 0.01
    #: Run the rotation-invariant shortcuts (free ray, chord cycle) before the band flood.
    shortcuts: bool = True
    #: Body directions sampled for the chord function of the chord-cycle test (even).
    chord_directions: int = 1024
    #: When the band is undecided at ``max_half_band``, try the full circle at this coarser
    #: resolution (0: no fallback), with ``fallback_samples`` rotated copies per interval.
    fallback_intervals: int = 16
    fallback_samples: int = 8
    #: Try the fallback first (0), or as soon as the band reaches this half-width without a decision
    #: (before widening it further); at ``max_half_band`` or above, only when the budget is spent.
    fallback_after: int = 0
    #: With ``fallback_after=0``: after the coarse flood, try the full circle at this intermediate
    #: resolution (0: none), with ``n_intervals / middle_intervals`` times ``core_samples`` rotated
    #: copies per interval (the same erosion as the fine slices), before the fine band.
    middle_intervals: int = 32
    #: Polygon library of the slices: ``"clipper"`` (pyclipper, integer coordinates), ``"geos"``
    #: (shapely; the reference the tests compare with) or ``"auto"`` (clipper when installed).
    backend: str = "auto"
    #: Convex vertices of the fine and middle cores whose ear (the triangle each spans with its
    #: neighbours, holding no other vertex) is lower than this (m) are cut off, lowest first: an inner
    #: approximation with fewer vertices (cheaper slices, slightly smaller obstacles; 0: none).
    simplify_tol: float = 1e-4
    #: ``simplify_tol`` of the coarse (fallback) level: its cores intersect many rotated copies, whose
    #: eroded concave corners interleave into a saw-tooth of low convex teeth (cut off at this height).
    fallback_simplify_tol: float = 1e-3
    #: After a check whose floods proved no cage, run the fine band before the middle flood; a fine
    #: band that meets the unbounded free region then answers "not caged" without the middle flood
    #: (module docstring). Consecutive states of an episode are mostly decided alike.
    band_after_open: bool = True
    #: With ``band_after_open`` (and ``fallback_after=0``): after an unproven check the coarse flood
    #: also waits for the fine band, and a fine band that meets the unbounded free region skips it
    #: (the coarse cores intersect the fine cores of the intervals they span, like the middle ones).
    coarse_after_open: bool = True
    #: After a check that the middle flood proved once the coarse flood had failed, run the middle
    #: flood first in the next check, without the coarse one (which cannot prove what the middle one
    #: refutes, and which a proof by the middle one makes redundant); the check after that tries
    #: the coarse flood first again.
    skip_coarse_after_miss: bool = True
    #: Pause Python's cyclic garbage collector during :meth:`BandCage.check`: a check allocates
    #: thousands of short-lived lists (Clipper's integer paths), which trigger repeated collections
    #: that find nothing to collect (the slices hold no reference cycles; they are freed by reference
    #: counting when the next check replaces them).
    pause_gc: bool = True

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"BandCageConfig: backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.backend == "clipper" and pyclipper is None:
            raise ValueError("BandCageConfig: backend='clipper' needs pyclipper (pip install pyclipper)")
        if self.n_intervals < 8:
            raise ValueError(f"BandCageConfig: n_intervals must be >= 8, got {self.n_intervals}")
        if self.extra_core_samples < 0:
            raise ValueError(
                f"BandCageConfig: extra_core_samples must be >= 0, got {self.extra_core_samples}"
            )
        if self.core_samples < 1:
            raise ValueError(f"BandCageConfig: core_samples must be >= 1, got {self.core_samples}")
        if self.max_half_band < 1:
            raise ValueError(f"BandCageConfig: max_half_band must be >= 1, got {self.max_half_band}")
        if self.quad_segs < 1:
            raise ValueError(f"BandCageConfig: quad_segs must be >= 1, got {self.quad_segs}")
        if not self.escape_margin > 0:
            raise ValueError("BandCageConfig: escape_margin must be positive")
        if self.fallback_intervals != 0 and self.fallback_intervals < 8:
            raise ValueError(
                f"BandCageConfig: fallback_intervals must be 0 or >= 8, got {self.fallback_intervals}"
            )
        if self.middle_intervals and (
            self.middle_intervals < 8 or self.n_intervals % self.middle_intervals
        ):
            raise ValueError(
                "BandCageConfig: middle_intervals must be 0 or >= 8 and divide n_intervals, "
                f"got {self.middle_intervals} for {self.n_intervals}"
            )
        if self.fallback_samples < 1 or self.fallback_after < 0:
            raise ValueError("BandCageConfig: fallback_samples must be >= 1 and fallback_after >= 0")
        for name in ("simplify_tol", "fallback_simplify_tol"):
            tol = getattr(self, name)
            if not (tol >= 0 and math.isfinite(tol)):
                raise ValueError(f"BandCageConfig: {name} must be finite and >= 0, got {tol}")
        if self.chord_directions < 16 or self.chord_directions % 2:
            raise ValueError(
                f"BandCageConfig: chord_directions must be even and >= 16, got {self.chord_directions}"
            )


@dataclass(frozen=True)
class CageSignal:
    """Outcome of one :meth:`BandCage.check`.

    ``caged`` is True only for a proof. ``area`` is the area (m²) of the over-approximate free
    polygon holding the object in its own orientation slice (0 when the pose is in collision with an
    obstacle core). ``half_band`` is the band reached, ``slices`` the slices built.
    """

    caged: bool
    reason: str
    area: float
    half_band: int
    slices: int


class BandCage:
    """Conservative cage test for one shape and finger radius (body geometry precomputed)."""

    def __init__(self, shape: Shape, finger_radius: float, config: BandCageConfig = BandCageConfig()) -> None:
        """Precompute the eroded obstacle body."""
        r = float(finger_radius)
        if not (r >= 0 and math.isfinite(r)):
            raise ValueError(f"finger_radius must be finite and non-negative, got {finger_radius}")
        self.shape, self.radius, self.config = shape, r, config
        n, q = config.n_intervals, config.quad_segs
        chord = 1.0 / math.cos((math.pi / 2) / q / 2)
        dilated = shape.polygon.buffer(r, quad_segs=q) if r > 0 else shape.polygon
        reach = shape.circumradius + r
        self.erosion = reach * (math.pi / n / config.core_samples) * chord + ABS_MARGIN
        core = _interval_core(dilated, reach, math.pi / n, config.core_samples, q)
        if config.extra_core_samples:  # a union of two sound cores is a sound core
            core = core.union(_interval_core(dilated, reach, math.pi / n, config.extra_core_samples, q))
        self._rings = [
            inner_simplify(np.asarray(p.exterior.coords)[:-1], config.simplify_tol)
            for p in getattr(core, "geoms", [core])
            if isinstance(p, Polygon) and not p.is_empty
        ]
        self._rotated: dict[int, list[np.ndarray]] = {}
        self._padded: dict[int, np.ndarray] = {}
        self._clip: dict[int, list[np.ndarray]] = {}
        self.chord = ChordCycle(shape, r, config.quad_segs, config.chord_directions)
        self._last_space: tuple[bytes, _Holes | _ClipHoles] | None = None
        self._last_open = False  # the floods of the last check proved no cage (band_after_open)
        self._coarse_missed = False  # the last check's coarse flood failed where a finer one proved
        clip = config.backend == "clipper" or (config.backend == "auto" and pyclipper is not None)
        self._space_type = _ClipHoles if clip else _Holes
        self._fallback: BandCage | None = None
        if config.fallback_intervals:
            fb = config.fallback_intervals
            self._fallback = BandCage(
                shape,
                r,
                replace(
                    config,
                    n_intervals=fb,
                    core_samples=config.fallback_samples,
                    simplify_tol=config.fallback_simplify_tol,
                    extra_core_samples=0,
                    max_half_band=fb // 2,
                    shortcuts=False,
                    fallback_intervals=0,
                    middle_intervals=0,
                ),
            )
        # the coarse cores intersect the fine (and middle) cores of the intervals they span when their
        # sample angles are sub-interval centres of the fine ones (module docstring)
        subs, mid = config.n_intervals * config.core_samples, config.middle_intervals
        self._coarse_nested = bool(config.fallback_intervals) and (
            config.fallback_intervals * config.fallback_samples == subs
            and (not mid or config.fallback_samples % (subs // mid) == 0)
        )
        self._middle: BandCage | None = None
        if config.middle_intervals:
            mid = config.middle_intervals
            self._middle = BandCage(
                shape,
                r,
                replace(
                    config,
                    n_intervals=mid,
                    core_samples=config.core_samples * (config.n_intervals // mid),
                    extra_core_samples=0,
                    max_half_band=mid // 2,
                    shortcuts=False,
                    fallback_intervals=0,
                    middle_intervals=0,
                ),
            )

    # ------------------------------------------------------------------------------------------
    def _interval(self, theta: float) -> int:
        return interval_index(theta, self.config.n_intervals)

    def _obstacle_rings(self, j: int) -> list[np.ndarray]:
        """Rings of ``-R(θ_j)·core`` (the C-obstacle of a finger at the origin), cached per interval."""
        got = self._rotated.get(j)
        if got is None:
            th = -math.pi + (j + 0.5) * 2 * math.pi / self.config.n_intervals
            m = -rotation(th)  # x -> -R(θ) x
            got = [ring @ m.T for ring in self._rings]
            self._rotated[j] = got
        return got

    def _clip_rings(self, j: int) -> list[np.ndarray]:
        """:meth:`_obstacle_rings` in Clipper's integer units (rounded), cached per interval."""
        got = self._clip.get(j)
        if got is None:
            got = self._clip[j] = [np.rint(g * CLIP_SCALE).astype(np.int64) for g in self._obstacle_rings(j)]
        return got

    def slice_obstacles(self, fingers: np.ndarray, j: int) -> np.ndarray:
        """Vertices ``(fingers * parts, vertices, 2)`` of the obstacle cores of slice ``j``."""
        padded = self._padded.get(j)
        if padded is None:
            rings = self._obstacle_rings(j)
            size = max(len(g) for g in rings)  # pad shorter rings with their first vertex (same hull)
            padded = np.stack([np.vstack([g, np.repeat(g[:1], size - len(g), axis=0)]) for g in rings])
            self._padded[j] = padded
        return (fingers[:, None, None, :] + padded[None]).reshape(-1, padded.shape[1], 2)

    def slice_holes(self, fingers: np.ndarray, theta: float) -> tuple[Any, int]:
        """The over-approximate bounded free regions (holes) of the slice holding orientation ``theta``.

        An opaque handle for :meth:`slice_area` (the backend's slices and the slice index).
        """
        fingers = np.array(fingers, dtype=float).reshape(-1, 2)
        j = self._interval(theta)
        if len(fingers) == 0 or not self._rings:
            return None, j
        space = self._space_type(self, fingers)
        space.holes(j, 0)
        return space, j

    def slice_area(
        self, pose: np.ndarray, fingers: np.ndarray, holes: tuple[Any, int] | None = None
    ) -> float:
        """Area (m²) of the over-approximate bounded free region holding the object in its slice (0: none).

        ``holes`` may pass precomputed :meth:`slice_holes` of the same fingers and slice.
        """
        x, y, theta = (float(v) for v in pose)
        space, j = self.slice_holes(fingers, theta) if holes is None else holes
        if space is None:
            return 0.0
        return float(sum(space.area(j, i) for i in space.covering(j, x, y)))

    def _space(self, fingers: np.ndarray) -> _Holes | _ClipHoles:
        """The slices of this finger placement; those of the previous call when it had the same fingers."""
        key = fingers.tobytes()
        if self._last_space is None or self._last_space[0] != key:
            self._last_space = (key, self._space_type(self, fingers))
        return self._last_space[1]

    def check(self, pose: np.ndarray, fingers: np.ndarray) -> CageSignal:
        """Whether the fingers provably cage the object at ``pose`` (see the module docstring).

        With ``pause_gc`` the cyclic garbage collector is paused during the check (and restored
        after it, also on an error); the answer does not depend on it.
        """
        if not (self.config.pause_gc and gc.isenabled()):
            return self._check(pose, fingers)
        gc.disable()
        try:
            return self._check(pose, fingers)
        finally:
            gc.enable()

    def _check(self, pose: np.ndarray, fingers: np.ndarray) -> CageSignal:
        cfg = self.config
        fingers = np.array(fingers, dtype=float).reshape(-1, 2)  # a copy: the slices keep it
        x, y, theta = (float(v) for v in pose)
        if len(fingers) == 0 or not self._rings:
            return CageSignal(False, "no fingers" if len(fingers) == 0 else "empty obstacle core", 0.0, 0, 0)
        centre = fingers.mean(axis=0)
        reach = float(np.linalg.norm(fingers - centre, axis=1).max()) + self.shape.circumradius + self.radius
        if math.hypot(x - centre[0], y - centre[1]) >= reach:
            return CageSignal(False, "the object is beyond every finger's reach", 0.0, 0, 0)
        n = cfg.n_intervals
        j0 = self._interval(theta)
        space = self._space(fingers)
        if cfg.shortcuts:
            if self.chord.encloses(np.array([x, y, theta]), fingers):
                area = float(sum(space.area(j0, i) for i in space.covering(j0, x, y)))
                return CageSignal(
                    True,
                    "rotation-invariant: a cycle of fingers closer than the chord width winds around it",
                    area,
                    0,
                    space.built,
                )
            if free_ray(np.array([x, y]), self.slice_obstacles(fingers, j0)):
                return CageSignal(
                    False,
                    "a straight ray from the object's position clears the obstacles of its slice",
                    0.0,
                    0,
                    0,
                )
        seeds = [(0, i) for i in space.covering(j0, x, y)]
        if not seeds:
            return CageSignal(
                False, "the object's position is in no bounded free region of its slice", 0.0, 0, space.built
            )
        area = float(sum(space.area(j0, i) for _, i in seeds))
        outcome, m, extra = "open", 0, 0  # extra: slices of the coarser floods
        middle_failed = fine_outside = coarse_failed = False
        for level in self._levels():
            if level == "fine":
                outcome, m, coarse = self._fine_band(space, j0, seeds, pose, fingers)
                if coarse is not None:  # the coarse flood run from the band (fallback_after > 0)
                    extra += coarse.slices
                    if coarse.caged:
                        return self._proved(f"{coarse.reason} (fallback)", area, coarse, space.built + extra)
                if outcome == "closed":
                    reason = f"bounded component within ±{m} of {n} orientation intervals"
                    return self._proved(reason, area, m, space.built + extra)
                fine_outside = outcome == "outside"
                continue
            if (fine_outside and (level == "middle" or self._coarse_nested)) or (
                level == "coarse" and middle_failed and self._coarse_nested
            ):
                continue  # a coarser level cannot prove what a finer one refuted (module docstring)
            sub = self._fallback if level == "coarse" else self._middle
            if sub is None:
                continue
            got = sub.check(pose, fingers)
            extra += got.slices
            if got.caged:
                label = "fallback" if level == "coarse" else "middle"
                missed = coarse_failed and level == "middle"
                return self._proved(f"{got.reason} ({label})", area, got, space.built + extra, missed)
            middle_failed = middle_failed or level == "middle"
            coarse_failed = coarse_failed or level == "coarse"
        self._last_open, self._coarse_missed = True, False
        if outcome == "outside":
            reason = "the over-approximate component meets the unbounded free region"
        else:
            reason = f"undecided within ±{m} orientation intervals (conservatively not caged)"
        return CageSignal(False, reason, area, m, space.built + extra)

    def _levels(self) -> tuple[str, ...]:
        """The order of the floods of this check, from the previous check's outcome (module docstring)."""
        cfg = self.config
        if cfg.fallback_after > 0:  # the coarse flood runs from inside the fine band
            return ("fine",)
        if cfg.band_after_open and self._last_open:
            return ("fine", "middle", "coarse") if cfg.coarse_after_open else ("coarse", "fine", "middle")
        if cfg.skip_coarse_after_miss and self._coarse_missed:
            return ("middle", "fine", "coarse")
        return ("coarse", "middle", "fine")

    def _fine_band(
        self, space: _Holes | _ClipHoles, j0: int, seeds: list[tuple[int, int]], pose: Any, fingers: Any
    ) -> tuple[str, int, CageSignal | None]:
        """The fine band flood, doubled from ±1 up to ``max_half_band``: (outcome, half-band, the coarse
        flood's signal when ``fallback_after > 0`` ran it from the band, else None)."""
        cfg, n = self.config, self.config.n_intervals
        hook = self._fallback is not None and cfg.fallback_after > 0
        m, flood, coarse = 1, _BandFlood(space, j0, seeds), None
        while True:
            full = 2 * m + 1 >= n
            space.prepare(j0, n // 2 if full else m)
            outcome = flood.run(None if full else m)
            if outcome != "open":
                return outcome, m, coarse
            done = full or m >= cfg.max_half_band
            if hook and coarse is None and not full and (done or m >= cfg.fallback_after):
                coarse = self._fallback.check(pose, fingers)
                if coarse.caged:
                    return "open", m, coarse
            if done:
                return "open", m, coarse
            m = min(2 * m, cfg.max_half_band)

    def _proved(
        self, reason: str, area: float, band: int | CageSignal, slices: int, coarse_missed: bool = False
    ) -> CageSignal:
        """A proof (``band``: the half-band reached, or the coarser flood's signal that proved it;
        ``coarse_missed``: the middle flood proved it after the coarse one had failed)."""
        self._last_open, self._coarse_missed = False, coarse_missed
        half_band = band.half_band if isinstance(band, CageSignal) else band
        return CageSignal(True, reason, area, half_band, slices)


def _interval_core(
    dilated: Polygon, reach: float, delta: float, samples: int, quad_segs: int
) -> shapely.Geometry:
    """``erode(∩_k R(φ_k)·dilated, e)`` for the ``samples`` sub-interval midpoints φ_k of [-δ, δ].

    ``e = reach·(δ/samples)/cos(α/2)`` plus the absolute margin (module docstring).
    """
    body = dilated
    for k in range(samples):
        phi = delta * (2 * k + 1 - samples) / samples
        if phi != 0.0:
            body = body.intersection(shapely.affinity.rotate(dilated, phi, origin=(0, 0), use_radians=True))
    chord = 1.0 / math.cos((math.pi / 2) / quad_segs / 2)
    return body.buffer(-(reach * (delta / samples) * chord + ABS_MARGIN), quad_segs=quad_segs)


def inner_simplify(ring: np.ndarray, tol: float) -> np.ndarray:
    """``ring`` (a simple polygon's ``(k, 2)`` vertices, not closed) with ears lower than ``tol`` cut off.

    Repeatedly removes the convex vertex of smallest height over the chord of its two neighbours,
    among those lower than ``tol`` whose triangle with the neighbours holds no other vertex (boundary
    included). Such a triangle is an ear of the simple polygon, so the result is the polygon minus the
    ear: still simple and contained in the input, which makes it a sound (smaller) core. Returns
    the input unchanged when ``tol <= 0`` or when the result fails a containment check.
    """
    pts = np.asarray(ring, dtype=float)
    if tol <= 0 or len(pts) <= 3:
        return pts
    sign = 1.0 if Polygon(pts).exterior.is_ccw else -1.0  # convex vertices turn with the ring
    while len(pts) > 3:
        prev, nxt = np.roll(pts, 1, axis=0), np.roll(pts, -1, axis=0)
        cross = sign * _cross(prev, pts, nxt)
        chord = np.linalg.norm(nxt - prev, axis=1)
        height = np.where((chord > 0) & (cross > 0), cross / np.where(chord > 0, chord, 1.0), np.inf)
        cut = None
        for i in np.argsort(height):
            if not height[i] < tol:  # reflex, straight and high vertices are inf or >= tol
                break
            others = np.delete(pts, [(i - 1) % len(pts), i, (i + 1) % len(pts)], axis=0)
            a, v, c = prev[i], pts[i], nxt[i]
            d1, d2, d3 = (sign * _cross(p, q, others) for p, q in ((a, v), (v, c), (c, a)))
            if not np.any((d1 >= 0) & (d2 >= 0) & (d3 >= 0)):  # no vertex in or on the ear
                cut = int(i)
                break
        if cut is None:
            break
        pts = np.delete(pts, cut, axis=0)
    before, after = Polygon(ring), Polygon(pts)
    if not after.is_valid or after.difference(before).area > 1e-9 * before.area:  # pragma: no cover
        return np.asarray(ring, dtype=float)
    return pts


def _cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """z-component of ``(b - a) x (c - a)`` (row-wise, broadcasting)."""
    ab, ac = b - a, c - a
    return ab[..., 0] * ac[..., 1] - ab[..., 1] * ac[..., 0]


def free_ray(point: np.ndarray, polygons: np.ndarray) -> bool:
    """Whether some straight ray from ``point`` misses every polygon (``(k, vertices, 2)`` array).

    Each polygon blocks the directions of its convex hull: an arc narrower than π around the point,
    spanned by its vertices (False, conservatively, when the point is inside some hull). A free
    direction exists iff these arcs leave a gap, and a gap, if any, starts just after an arc's end.
    """
    rel = np.asarray(polygons, dtype=float) - np.asarray(point, dtype=float)
    if len(rel) == 0:
        return True
    ang = np.arctan2(rel[..., 1], rel[..., 0])
    off = wrap_angle(ang - ang[:, :1])  # relative to the first vertex
    lo, hi = off.min(axis=1), off.max(axis=1)
    if np.any(hi - lo >= math.pi - 1e-9):
        return False
    centre, half = ang[:, 0] + (lo + hi) / 2, (hi - lo) / 2
    ends = centre + half + 1e-9  # just past the end of each blocked arc
    gap = np.abs(wrap_angle(ends[:, None] - centre[None, :]))
    return bool(np.any(np.all(gap > half[None, :] + 1e-12, axis=1)))


class ChordCycle:
    """The rotation-invariant chord-cycle cage proof of the module docstring, for one shape and radius."""

    def __init__(self, shape: Shape, finger_radius: float, quad_segs: int, n_directions: int) -> None:
        """Choose the body point with the widest chord width ``W`` (``W <= 0`` disables the test)."""
        self.n_directions = int(n_directions)
        r = float(finger_radius)
        dilated = shape.polygon.buffer(r, quad_segs=quad_segs) if r > 0 else shape.polygon
        poly = shape.polygon
        candidates = [(0.0, 0.0), tuple(shapely.ops.polylabel(poly, 1e-4).coords[0])]
        candidates += [tuple(np.asarray(p, dtype=float).mean(axis=0)) for p in shape.parts]
        best = max(
            ((self._width(dilated, poly, np.array(c), r, quad_segs), c) for c in candidates),
            key=lambda t: t[0],
        )
        self.width = float(best[0])
        self.ref = np.array(best[1], dtype=float)

    def _width(self, dilated: Polygon, poly: Polygon, ref: np.ndarray, r: float, quad_segs: int) -> float:
        """Sound lower bound (m) of ``min_ψ s(ψ)`` around the body point ``ref``."""
        m = self.n_directions
        reach = float(np.linalg.norm(np.asarray(poly.exterior.coords) - ref, axis=1).max()) + r
        chord = 1.0 / math.cos((math.pi / 2) / quad_segs / 2)
        inner = dilated.buffer(-(reach * math.pi / m * chord + ABS_MARGIN), quad_segs=quad_segs)
        if inner.is_empty or not inner.contains(Point(*ref)):
            return 0.0
        psi = 2 * math.pi * np.arange(m) / m
        ends = ref[None, :] + 2 * reach * np.column_stack([np.cos(psi), np.sin(psi)])
        rays = shapely.linestrings(np.stack([np.repeat(ref[None, :], m, axis=0), ends], axis=1))
        hits = shapely.intersection(rays, inner.boundary)
        a = shapely.distance(shapely.points(ref), hits) - ABS_MARGIN
        return float(np.min(a + np.roll(a, m // 2)))

    def encloses(self, pose: np.ndarray, fingers: np.ndarray) -> bool:
        """Whether a cycle of fingers with consecutive distances below ``W`` winds around the body point.

        Plain Python on purpose: for a handful of fingers it is several times faster than numpy;
        O(fingers²) through the fundamental cycles of the graph of close fingers.
        """
        pts = np.asarray(fingers, dtype=float).reshape(-1, 2).tolist()
        n = len(pts)
        if self.width <= 0 or n < 3:
            return False
        x, y, th = (float(v) for v in pose)
        rx, ry = rotate_xy(self.ref[0], self.ref[1], th)
        bx, by = x + rx, y + ry
        rel = [(px - bx, py - by) for px, py in pts]  # fingers seen from the body point
        phi = [math.atan2(ry, rx) for rx, ry in rel]
        w2, tiny2, two_pi = self.width**2, ABS_MARGIN**2, 2 * math.pi
        turn: list[float | None] = [None] * (n * n)  # angle swept along edge i -> j, None if unusable
        for i in range(n):
            rx, ry = rel[i]
            for j in range(i + 1, n):
                dx, dy = rel[j][0] - rx, rel[j][1] - ry
                length2 = dx * dx + dy * dy
                if length2 >= w2:
                    continue
                t = min(max(-(rx * dx + ry * dy) / length2, 0.0), 1.0) if length2 > 0 else 0.0
                gx, gy = rx + t * dx, ry + t * dy
                if gx * gx + gy * gy <= tiny2:
                    continue  # the body point is on the segment
                a = (phi[j] - phi[i] + math.pi) % two_pi - math.pi
                turn[i * n + j], turn[j * n + i] = a, -a
        # Angles accumulated along a spanning forest of the close-finger graph: an edge closing a
        # cycle whose turns do not sum to 0 closes a walk that winds around the body point (the
        # winding number is additive over cycles, so the fundamental cycles decide every cycle).
        acc: list[float | None] = [None] * n
        for root in range(n):
            if acc[root] is not None:
                continue
            acc[root], stack = 0.0, [root]
            while stack:
                i = stack.pop()
                for j in range(n):
                    a = turn[i * n + j]
                    if a is None:
                        continue
                    if acc[j] is None:
                        acc[j] = acc[i] + a
                        stack.append(j)
                    elif abs(acc[i] + a - acc[j]) > math.pi:
                        return True
        return False


class _Holes:
    """Bounded free regions (holes of the obstacle union) of the slices for one finger placement."""

    def __init__(self, cage: BandCage, fingers: np.ndarray) -> None:
        self.cage, self.fingers = cage, fingers
        self._holes: dict[int, list[Polygon]] = {}
        self._filled: dict[int, shapely.Geometry] = {}
        self._unions: dict[int, shapely.Geometry] = {}
        self._boxes: dict[int, list[tuple[float, float, float, float]]] = {}

    @property
    def built(self) -> int:
        return len(self._holes)

    def prepare(self, j0: int, m: int) -> None:
        """Build every missing slice of offsets [-m, m] with one vectorised union."""
        n = self.cage.config.n_intervals
        todo = sorted({(j0 + k) % n for k in range(-m, m + 1)} - set(self._holes))
        if not todo:
            return
        rings = self.cage._rings
        if len(rings) == 1:  # one core polygon: every obstacle of every slice in one call
            rot = np.stack([self.cage._obstacle_rings(j)[0] for j in todo])  # (slices, vertices, 2)
            coords = self.fingers[None, :, None, :] + rot[:, None, :, :]  # (slices, fingers, vertices, 2)
            rows = shapely.polygons(coords.reshape(-1, *coords.shape[2:])).reshape(len(todo), -1)
        else:
            rows = np.array(
                [
                    np.concatenate(
                        [
                            shapely.polygons(self.fingers[:, None, :] + ring[None, :, :])
                            for ring in self.cage._obstacle_rings(j)
                        ]
                    )
                    for j in todo
                ],
                dtype=object,
            )
        unions = shapely.union_all(rows, axis=1)
        for j, u in zip(todo, unions, strict=True):
            holes = [
                Polygon(ring)
                for poly in getattr(u, "geoms", [u])
                if isinstance(poly, Polygon)
                for ring in poly.interiors
            ]
            self._holes[j] = holes
            self._unions[j] = u
            self._boxes[j] = [tuple(b) for b in shapely.bounds(np.array(holes, dtype=object)).tolist()]

    def holes(self, j0: int, k: int) -> list[Polygon]:
        """Holes of the slice at offset ``k`` from ``j0``."""
        j = (j0 + k) % self.cage.config.n_intervals
        if j not in self._holes:
            self.prepare(j, 0)
        return self._holes[j]

    def filled(self, j0: int, k: int) -> shapely.Geometry:
        """The obstacle union with its holes filled: its complement is the unbounded free region."""
        self.holes(j0, k)
        j = (j0 + k) % self.cage.config.n_intervals
        got = self._filled.get(j)
        if got is None:
            u = self._unions[j]
            shells = [Polygon(p.exterior) for p in getattr(u, "geoms", [u]) if isinstance(p, Polygon)]
            # one component: its shell; several: their shells may nest, so unite them
            got = shells[0] if len(shells) == 1 else shapely.union_all(shells) if shells else Polygon()
            shapely.prepare(got)
            self._filled[j] = got
        return got

    def boxes(self, j0: int, k: int) -> list[tuple[float, float, float, float]]:
        """Bounding boxes of :meth:`holes`."""
        self.holes(j0, k)
        return self._boxes[(j0 + k) % self.cage.config.n_intervals]

    def covering(self, j0: int, x: float, y: float) -> list[int]:
        """Indices of the holes of slice ``j0`` that cover the point (boundary included)."""
        point = shapely.Point(x, y)
        return [i for i, g in enumerate(self.holes(j0, 0)) if g.covers(point)]

    def area(self, j0: int, i: int) -> float:
        """Area (m²) of hole ``i`` of slice ``j0``."""
        return float(self.holes(j0, 0)[i].area)

    def inside_filled(self, j0: int, k: int, i: int, kk: int) -> bool:
        """Whether hole ``i`` of offset ``k`` lies strictly inside the filled obstacle union of ``kk``."""
        return bool(self.filled(j0, kk).contains_properly(self.holes(j0, k)[i]))

    def overlap(self, j0: int, k: int, i: int, kk: int, ii: int) -> bool:
        """Whether hole ``i`` of offset ``k`` and hole ``ii`` of offset ``kk`` intersect."""
        return bool(self.holes(j0, kk)[ii].intersects(self.holes(j0, k)[i]))


class _ClipHoles:
    """:class:`_Holes` on Clipper's integer polygons (``pyclipper``): the same slices, cheaper.

    Coordinates are rounded to :data:`CLIP_SCALE` units per metre (the fingers and the rotated core
    vertices each to the nearest unit, so a coordinate moves by at most one unit, well below
    :data:`ABS_MARGIN`, which the cores' erosion adds on top of what soundness needs). Clipper's
    integer union, difference and intersection replace GEOS's. The flood's predicates ask for
    *positive-area* overlaps: a true free path that crosses the boundary angle between two slices
    at a point ``x`` is free with a disk of radius about ``ABS_MARGIN`` around ``x`` (the cores are
    eroded by that much more than needed), and that disk lies in both slices' holes, or in a hole
    and the neighbour's unbounded outside; rounding (one unit) cannot remove a disk of 100 units,
    so zero-area contacts between polygons connect nothing a true path could use.
    """

    def __init__(self, cage: BandCage, fingers: np.ndarray) -> None:
        self.cage, self.fingers = cage, fingers
        self._fingers = np.rint(fingers * CLIP_SCALE).astype(np.int64)
        self._holes: dict[int, list[list[list[int]]]] = {}
        self._solid: dict[int, list[list[list[int]]]] = {}
        self._boxes: dict[int, list[tuple[int, int, int, int]]] = {}
        self._inside: dict[tuple[int, int, int], bool] = {}
        self._overlap: dict[tuple[int, int, int, int], bool] = {}

    @property
    def built(self) -> int:
        return len(self._holes)

    def prepare(self, j0: int, m: int) -> None:
        """Nothing to do: slices are built one by one when first asked for (:meth:`holes`)."""

    def _build(self, j: int) -> None:
        cl = pyclipper.Pyclipper()
        for ring in self.cage._clip_rings(j):
            cl.AddPaths((self._fingers[:, None, :] + ring[None, :, :]).tolist(), pyclipper.PT_SUBJECT, True)
        holes, solid, boxes = [], [], []
        for path in cl.Execute(pyclipper.CT_UNION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO):
            if pyclipper.Orientation(path):  # positive area: an outer contour
                solid.append(path)
            else:  # negative area: a hole of the union
                holes.append(path)
                xs, ys = zip(*path, strict=True)
                boxes.append((min(xs), min(ys), max(xs), max(ys)))
        self._holes[j], self._solid[j], self._boxes[j] = holes, solid, boxes

    def _slice(self, j0: int, k: int) -> int:
        j = (j0 + k) % self.cage.config.n_intervals
        if j not in self._holes:
            self._build(j)
        return j

    def holes(self, j0: int, k: int) -> list[list[list[int]]]:
        """Holes (integer rings) of the slice at offset ``k`` from ``j0``."""
        return self._holes[self._slice(j0, k)]

    def boxes(self, j0: int, k: int) -> list[tuple[int, int, int, int]]:
        """Bounding boxes (Clipper units) of :meth:`holes`."""
        return self._boxes[self._slice(j0, k)]

    def covering(self, j0: int, x: float, y: float) -> list[int]:
        """Indices of the holes of slice ``j0`` that cover the point (boundary included)."""
        pt = (int(round(x * CLIP_SCALE)), int(round(y * CLIP_SCALE)))
        return [i for i, h in enumerate(self.holes(j0, 0)) if pyclipper.PointInPolygon(pt, h) != 0]

    def area(self, j0: int, i: int) -> float:
        """Area (m²) of hole ``i`` of slice ``j0``."""
        return abs(pyclipper.Area(self.holes(j0, 0)[i])) / CLIP_SCALE**2

    def inside_filled(self, j0: int, k: int, i: int, kk: int) -> bool:
        """Whether hole ``i`` of offset ``k`` minus the filled obstacle union of ``kk`` has no area."""
        j, jj = self._slice(j0, k), self._slice(j0, kk)
        key = (j, i, jj)
        got = self._inside.get(key)
        if got is None:
            solid = self._solid[jj]
            got = False
            if solid:
                cl = pyclipper.Pyclipper()
                cl.AddPath(self._holes[j][i], pyclipper.PT_SUBJECT, True)
                cl.AddPaths(solid, pyclipper.PT_CLIP, True)
                got = not cl.Execute(pyclipper.CT_DIFFERENCE, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)
            self._inside[key] = got
        return got

    def overlap(self, j0: int, k: int, i: int, kk: int, ii: int) -> bool:
        """Whether hole ``i`` of offset ``k`` and hole ``ii`` of offset ``kk`` overlap with positive area."""
        j, jj = self._slice(j0, k), self._slice(j0, kk)
        key = (j, i, jj, ii) if j < jj else (jj, ii, j, i)
        got = self._overlap.get(key)
        if got is None:
            cl = pyclipper.Pyclipper()
            cl.AddPath(self._holes[j][i], pyclipper.PT_SUBJECT, True)
            cl.AddPath(self._holes[jj][ii], pyclipper.PT_CLIP, True)
            got = bool(cl.Execute(pyclipper.CT_INTERSECTION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO))
            self._overlap[key] = got
        return got


class _BandFlood:
    """A flood fill over holes of neighbouring slices from ``seeds`` (offset k, hole i), resumable as
    the band widens: :meth:`run` continues from where the previous, narrower band stopped.

    A component's outcome within a band does not depend on the order in which its holes are
    visited, except which of "outside" and "open" comes first when both occur: "closed" (the
    proof) holds for a band iff every hole reachable within it is strictly inside both neighbours'
    filled unions and none lies on the band's outer offsets, and the holes a narrower band visited
    are all reachable within the wider one.
    """

    def __init__(self, space: _Holes | _ClipHoles, j0: int, seeds: list[tuple[int, int]]) -> None:
        self.space, self.j0 = space, j0
        self.seen = set(seeds)
        self.stack = list(seeds)
        self.beyond: list[tuple[int, int]] = []  # reached on a narrower band's outer offsets

    def run(self, m: int | None) -> str:
        """Flood within offsets [-m, m] (the full circle when None).

        ``"closed"`` when the component never reaches the band's outer offsets and never meets the
        unbounded free region of a neighbouring slice; ``"outside"`` when it meets one (a hole that
        is not inside the neighbour's filled obstacle union overlaps that neighbour's outside);
        ``"open"`` when it reaches the band's outer offsets. Slices are built as the flood reaches
        them.
        """
        space, j0, seen, stack = self.space, self.j0, self.seen, self.stack
        n = space.cage.config.n_intervals
        if self.beyond:
            inside = [node for node in self.beyond if m is None or abs(node[0]) < m]
            self.beyond = [node for node in self.beyond if not (m is None or abs(node[0]) < m)]
            stack.extend(inside)
        while stack:
            k, i = stack.pop()
            if m is not None and abs(k) >= m:
                self.beyond.append((k, i))
                return "open"
            x0, y0, x1, y1 = space.boxes(j0, k)[i]
            for dk in (-1, 1):
                kk = k + dk
                if m is None:
                    kk = (kk + n // 2) % n - n // 2  # wrap on the full circle
                if not space.inside_filled(j0, k, i, kk):
                    stack.append((k, i))  # not expanded: a later run meets the same outside
                    return "outside"
                for ii, (u0, v0, u1, v1) in enumerate(space.boxes(j0, kk)):
                    if u0 <= x1 and x0 <= u1 and v0 <= y1 and y0 <= v1:  # bounding boxes meet
                        node = (kk, ii)
                        if node not in seen and space.overlap(j0, k, i, kk, ii):
                            seen.add(node)
                            stack.append(node)
        return "open" if self.beyond else "closed"

"""Warm starts: goal grasps carried over from similar shapes whose plans certified.

A :class:`WarmStartModel` holds *exemplars*: shapes with a certified plan, each with its shape
descriptor (:func:`radial_profile`, the outermost boundary distance from the body origin at
:data:`PROFILE_ANGLES` equally spaced angles, divided by its mean, so that it is scale-free), its
size (that mean), the goal contacts of its certified plan (finger centres in the body frame at the
goal pose) and the funnel back-off of that plan. For a new shape the model ranks the exemplars by
the distance between descriptors under the best rotation and reflection (:func:`align`), maps each
neighbour's contacts and their normals onto the new shape by that rotation, reflection and the ratio
of sizes, picks near each a few finger positions exactly in contact with the new shape with similar
normals and keeps the combination with the best form-closure margin (:func:`match_contacts`), and
screens the first of them (nearest exemplar first) with the goal search's own tests
(:func:`screen_goal`: first-order form closure with the same margin, contact normal lines not
concurrent, and the observability screen of :func:`~certifier.planners.goals.goal_grasps`). The
survivors are goal grasps for the funnel, each with a small number of funnel candidates
(:class:`WarmStartProposals`, drawn one by one, so a proposal is screened only when the funnel
reaches it), tried before the MIP's goal search (:func:`certifier.search.default_planners`), which
remains the fallback. Nothing here certifies anything: the verifier judges every plan built on a
proposal like any other candidate.

The model is plain data (:meth:`WarmStartModel.to_dict`); fitting it from a corpus of certificates
lives in :mod:`agents.warmstart`.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from certifier.errors import FormatError
from certifier.geometry import Shape
from certifier.planners.goals import CONTACT_TOL, GoalGrasp, _facets_of

#: Angles of the shape descriptor (every 5°).
PROFILE_ANGLES = 72
#: Format tag and version of a serialised model.
MODEL_FORMAT, MODEL_VERSION = "certgrasp.warmstart-model", 1
#: Two contact normals at one finger count as one when they differ by less than this (radians).
NORMAL_MERGE = 0.1
#: A boundary edge touches a finger when its distance from the centre is within this of the radius
#: (metres): the goal search's contact tolerance, so that a finger a fraction of a millimetre from a
#: concave corner's second edge counts as touching both, as in the plans the verifier certified.
TOUCH_TOL = CONTACT_TOL
#: Spacing (metres) of the contact samples a transferred contact is matched to.
SAMPLE_SPACING = 5e-4
#: Normal mismatch (radians) charged when a sample touches a different number of edges than the
#: transferred contact (a concave corner against an edge).
NORMAL_COUNT_PENALTY = 0.5
#: Contact samples considered per transferred contact, and their least spacing (metres).
MATCH_CHOICES, MATCH_SPREAD = 4, 1.5e-3


def radial_profile(shape: Shape, n: int = PROFILE_ANGLES) -> tuple[np.ndarray, float]:
    """The descriptor of ``shape``: the outermost boundary distance along ``n`` rays from the body
    origin at angles ``2 pi k / n`` (0 for a ray that meets no boundary), divided by its mean; and
    that mean (metres, the shape's size)."""
    if n < 4:
        raise ValueError(f"radial_profile: need at least 4 angles, got {n}")
    v = np.asarray(shape.boundary, dtype=float)
    a, e = v, np.roll(v, -1, axis=0) - v  # edges a + s e, s in [0, 1]
    phi = 2.0 * math.pi * np.arange(n) / n
    u = np.column_stack([np.cos(phi), np.sin(phi)])  # rays t u, t >= 0
    # t u = a + s e  <=>  [u, -e] (t, s) = a, per ray and edge (Cramer's rule)
    det = -u[:, None, 0] * e[None, :, 1] + u[:, None, 1] * e[None, :, 0]
    safe = np.where(np.abs(det) < 1e-15, np.inf, det)
    t = (-a[None, :, 0] * e[None, :, 1] + a[None, :, 1] * e[None, :, 0]) / safe
    s = (u[:, None, 0] * a[None, :, 1] - u[:, None, 1] * a[None, :, 0]) / safe
    hit = np.isfinite(safe) & (s >= 0.0) & (s <= 1.0) & (t >= 0.0)
    r = np.where(hit, t, 0.0).max(axis=1)
    scale = float(r.mean())
    if not scale > 0:
        raise ValueError(f"radial_profile: shape {shape.name!r} has no boundary around its origin")
    return r / scale, scale


@dataclass(frozen=True)
class Alignment:
    """How an exemplar's body frame maps onto a new shape's: reflect about the x axis (``mirror``),
    then rotate by ``shift`` descriptor steps; ``distance`` is the RMS difference of the aligned
    descriptors."""

    shift: int
    mirror: bool
    distance: float
    n: int = PROFILE_ANGLES

    @property
    def angle(self) -> float:
        """The rotation in radians."""
        return 2.0 * math.pi * self.shift / self.n

    def apply(self, points: np.ndarray, ratio: float = 1.0) -> np.ndarray:
        """Exemplar points (m, 2) in the new shape's frame (reflected, rotated, scaled by ``ratio``)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        if self.mirror:
            p = p * np.array([1.0, -1.0])
        c, s = math.cos(self.angle), math.sin(self.angle)
        return ratio * p @ np.array([[c, s], [-s, c]])


def align(profile: np.ndarray, other: np.ndarray) -> Alignment:
    """The rotation (and reflection) of descriptor ``other`` closest to ``profile`` (ties: the
    smallest shift, no reflection first)."""
    a, b = np.asarray(profile, dtype=float), np.asarray(other, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"align: descriptors of different lengths ({a.shape} and {b.shape})")
    n = len(a)
    idx = (np.arange(n)[None, :] - np.arange(n)[:, None]) % n  # row s: roll by s
    best: Alignment | None = None
    for mirror in (False, True):
        bb = b[(-np.arange(n)) % n] if mirror else b  # r(-phi)
        d = np.sqrt(np.mean((a[None, :] - bb[idx]) ** 2, axis=1))
        s = int(np.argmin(d))
        if best is None or d[s] < best.distance - 1e-12:
            best = Alignment(s, mirror, float(d[s]), n)
    assert best is not None
    return best


def _edge_geometry(shape: Shape, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per point (m, 2) and boundary edge: the distance (m, E) and the unit vector from the edge's
    nearest point to the point (m, E, 2)."""
    v = np.asarray(shape.boundary, dtype=float)
    a, e = v, np.roll(v, -1, axis=0) - v
    p = np.asarray(points, dtype=float).reshape(-1, 1, 2)
    s = np.clip(np.einsum("mij,ij->mi", p - a, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300), 0, 1)
    diff = p - (a + s[..., None] * e)
    d = np.linalg.norm(diff, axis=2)
    return d, diff / np.maximum(d, 1e-300)[..., None]


def _normals_at(d: np.ndarray, u: np.ndarray, radius: float) -> list[np.ndarray]:
    """The distinct outward normals of the edges touching a finger (one row of :func:`_edge_geometry`)."""
    out: list[np.ndarray] = []
    for k in np.argsort(d, kind="stable"):
        if abs(d[k] - radius) > TOUCH_TOL:
            continue
        if all(float(np.arccos(np.clip(u[k] @ m, -1.0, 1.0))) >= NORMAL_MERGE for m in out):
            out.append(u[k])
    return out


def contact_normals(shape: Shape, point: np.ndarray, radius: float) -> list[np.ndarray]:
    """Outward unit normals of the boundary edges a disk finger centred at ``point`` touches (two in
    a concave corner; one on an edge or at a convex vertex; none when it does not touch)."""
    d, u = _edge_geometry(shape, np.asarray(point, dtype=float)[None])
    return _normals_at(d[0], u[0], radius)


def contact_samples(shape: Shape, radius: float, spacing: float = SAMPLE_SPACING
                    ) -> tuple[np.ndarray, list[list[np.ndarray]]]:
    """Finger centres exactly in contact all around ``shape`` (about ``spacing`` apart, the concave
    corners included) and the outward normals of the edges each touches."""
    ring = shape.polygon.buffer(radius, quad_segs=8).exterior.segmentize(spacing)
    pts = np.asarray(ring.coords)[:-1]
    d, u = _edge_geometry(shape, pts)
    k = np.argmin(d, axis=1)
    rows = np.arange(len(pts))
    snapped = pts + (radius - d[rows, k])[:, None] * u[rows, k]  # onto the nearest edge's offset
    d, u = _edge_geometry(shape, snapped)
    normals = [_normals_at(d[i], u[i], radius) for i in range(len(snapped))]
    keep = [i for i, n in enumerate(normals) if n and d[i].min() >= radius - TOUCH_TOL]
    return snapped[keep], [normals[i] for i in keep]


def match_contacts(samples: tuple[np.ndarray, list[list[np.ndarray]]], targets: np.ndarray,
                   target_normals: Sequence[Sequence[np.ndarray]], scale: float, length: float,
                   choices: int = MATCH_CHOICES, spread: float = MATCH_SPREAD
                   ) -> tuple[np.ndarray, float] | None:
    """Finger centres in contact for the transferred contacts ``targets`` (positions and outward
    normals, already in the new shape's frame), or None.

    Per target, the ``choices`` contact samples (at least ``spread`` metres apart) with the lowest
    cost: distance (in units of ``scale``) plus normal mismatch (radians: each target normal to its
    nearest sample normal, averaged, plus :data:`NORMAL_COUNT_PENALTY` when the counts differ).
    Of their combinations, the one with the best form-closure margin
    (:func:`~certifier.mip.grasp_geometry.wrench_quality` with torques divided by ``length``, at least
    :data:`~certifier.mip.grasp_geometry.MIN_GOAL_QUALITY`, contact normal lines not concurrent);
    Returns the points and that margin, None when no combination is form closure."""
    import itertools

    from certifier.mip.grasp_geometry import MIN_GOAL_QUALITY, normal_lines_concurrent, wrench_quality

    pts, normals = samples
    width = max(len(ns) for ns in normals)
    padded = np.array([list(ns) + [ns[0]] * (width - len(ns)) for ns in normals])  # (M, width, 2)
    counts = np.array([len(ns) for ns in normals])
    options = []
    for q, tn in zip(np.asarray(targets, dtype=float), target_normals, strict=True):
        dist = np.linalg.norm(pts - q, axis=1) / scale
        angles = np.arccos(np.clip(np.einsum("mwd,td->mtw", padded, np.asarray(tn, dtype=float)), -1, 1))
        mis = angles.min(axis=2).mean(axis=1) + NORMAL_COUNT_PENALTY * (counts != len(tn))
        picked: list[int] = []
        for k in np.argsort(dist + mis, kind="stable"):
            if all(np.linalg.norm(pts[k] - pts[j]) >= spread for j in picked):
                picked.append(int(k))
                if len(picked) >= choices:
                    break
        options.append(picked)
    best: tuple[float, tuple[int, ...]] | None = None
    for combo in itertools.product(*options):
        if len(set(combo)) < len(combo):
            continue
        pp = np.array([pts[k] for k in combo for _ in normals[k]])
        nn = np.array([n for k in combo for n in normals[k]])
        qual = wrench_quality(pp, nn, length)
        if qual >= MIN_GOAL_QUALITY and (best is None or qual > best[0] + 1e-12) \
                and not normal_lines_concurrent(pp, nn):
            best = (qual, combo)
    return None if best is None else (pts[list(best[1])].copy(), best[0])


def screen_goal(shape: Shape, points: np.ndarray, n_fingers: int, radius: float) -> str | None:
    """Why the goal grasp ``points`` (finger centres in contact) fails the goal search's tests, or
    None when it passes them all: every finger touches the object, first-order form closure with
    :data:`~certifier.mip.grasp_geometry.MIN_GOAL_QUALITY`, contact normal lines not concurrent,
    and the first observability screen of :func:`~certifier.planners.goals.goal_grasps` (no other
    pose, up to symmetry, touches every contact finger; the verifier judges the funnel's extra
    fingers, if any)."""
    from certifier.mip.grasp_geometry import (
        MIN_GOAL_QUALITY,
        normal_lines_concurrent,
        other_consistent_pose,
        wrench_quality,
    )

    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) > n_fingers:
        return f"{len(pts)} contacts for {n_fingers} fingers"
    if len(pts) > 1 and min(np.linalg.norm(pts[i] - pts[j]) for i in range(len(pts))
                            for j in range(i)) < 1e-4:
        return "two contacts at the same point"
    pp, nn = [], []
    for p in pts:
        normals = contact_normals(shape, p, radius)
        if not normals:
            return f"the finger at ({p[0] * 1e3:.2f}, {p[1] * 1e3:.2f}) mm does not touch the object"
        pp += [p] * len(normals)
        nn += normals
    pp_a, nn_a = np.array(pp), np.array(nn)
    q = wrench_quality(pp_a, nn_a, shape.circumradius)
    if q < MIN_GOAL_QUALITY:
        return f"not form closure (wrench quality {q:.2g} < {MIN_GOAL_QUALITY:g})"
    if normal_lines_concurrent(pp_a, nn_a):
        return "contact normal lines concurrent (not observable)"
    other = other_consistent_pose(shape, pts, radius)
    if other is None:
        return None
    x, y, th = other
    return (f"not observable: the pose ({x * 1e3:.2f} mm, {y * 1e3:.2f} mm, {math.degrees(th):.1f}°) "
            "touches every finger")


@dataclass(frozen=True)
class Exemplar:
    """A shape whose plan certified: its name, finger count and radius, descriptor and size
    (:func:`radial_profile`), goal contacts (finger centres at the goal, body frame, metres), the
    directions (radians) of each contact's outward normals (two in a concave corner) and the funnel
    back-off of the certified plan (metres; None when not a funnel)."""

    name: str
    n_fingers: int
    finger_radius: float
    profile: tuple[float, ...]
    scale: float
    contacts: tuple[tuple[float, float], ...]
    normals: tuple[tuple[float, ...], ...]
    backoff: float | None = None

    def __post_init__(self) -> None:
        if len(self.normals) != len(self.contacts) or not all(self.normals):
            raise ValueError(f"exemplar {self.name!r}: every contact needs its normals")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (rounded to 1e-9 m, 1e-6 of the descriptor)."""
        return {"name": self.name, "n_fingers": self.n_fingers, "finger_radius": self.finger_radius,
                "profile": [round(x, 6) for x in self.profile], "scale": round(self.scale, 9),
                "contacts": [[round(x, 9), round(y, 9)] for x, y in self.contacts],
                "normals": [[round(a, 9) for a in ns] for ns in self.normals],
                "backoff": None if self.backoff is None else round(self.backoff, 9)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Exemplar:
        """Inverse of :meth:`to_dict`."""
        return cls(str(d["name"]), int(d["n_fingers"]), float(d["finger_radius"]),
                   tuple(float(x) for x in d["profile"]), float(d["scale"]),
                   tuple((float(x), float(y)) for x, y in d["contacts"]),
                   tuple(tuple(float(a) for a in ns) for ns in d["normals"]),
                   None if d.get("backoff") is None else float(d["backoff"]))


@dataclass(frozen=True)
class WarmStartOptions:
    """How many neighbours are transferred, screened and handed to the funnel, and at what cost."""

    #: Nearest exemplars whose contacts are transferred (the form-closure ones are then screened for
    #: observability, nearest first).
    neighbours: int = 8
    #: Most observability screens (each costs a grid search over poses).
    max_screens: int = 4
    #: Most screened proposals handed to the funnel.
    max_goals: int = 2
    #: Most funnel candidates per proposal (the MIP's goals get the funnel's default).
    max_trials: int = 2
    #: The funnel's first back-off on a proposal: the neighbour's certified back-off times the size
    #: ratio, at most this (metres; a smaller back-off certifies more often and verifies faster,
    #: and the funnel doubles it after a certificate).
    max_start_backoff: float = 2e-3

    def __post_init__(self) -> None:
        if min(self.neighbours, self.max_screens, self.max_goals, self.max_trials) < 1:
            raise ValueError("WarmStartOptions: neighbours, max_screens, max_goals and max_trials "
                             "must be >= 1")
        if not self.max_start_backoff > 0:
            raise ValueError("WarmStartOptions: max_start_backoff must be positive")


class WarmStartProposals:
    """The screened goal grasps of one shape, drawn lazily (an iterable for
    :class:`~certifier.planners.goals.GoalSource`); :attr:`screened` records every neighbour tried
    as ``(source, reason or None)``, :attr:`seconds` the time spent transferring and screening."""

    def __init__(self, model: WarmStartModel, shape: Shape, n_fingers: int, radius: float,
                 options: WarmStartOptions) -> None:
        """Nothing is computed here."""
        self.model, self.shape, self.n_fingers, self.radius = model, shape, n_fingers, radius
        self.options = options
        self.screened: list[tuple[str, str | None]] = []
        self.seconds = 0.0

    def __iter__(self) -> Iterator[GoalGrasp]:
        t = time.perf_counter()
        o = self.options
        ranked = self.model.neighbours(self.shape, self.n_fingers, self.radius, o.neighbours)
        samples = contact_samples(self.shape, self.radius) if ranked else None
        self.seconds += time.perf_counter() - t
        passed = screens = 0
        for ex, al, ratio in ranked:  # nearest first
            t = time.perf_counter()
            source = f"warm-{ex.name}"
            target = al.apply(np.array(ex.contacts), ratio)
            normals = [al.apply(np.array([[math.cos(a), math.sin(a)] for a in ns])) for ns in ex.normals]
            m = match_contacts(samples, target, normals, ratio * ex.scale, self.shape.circumradius)
            if m is None:
                why: str | None = "no form-closure grasp near the transferred contacts"
            else:
                why = screen_goal(self.shape, m[0], self.n_fingers, self.radius)
                screens += 1
            self.screened.append((source, why))
            self.seconds += time.perf_counter() - t
            if why is None and m is not None:
                backoff = None if ex.backoff is None else min(ex.backoff * ratio, o.max_start_backoff)
                yield GoalGrasp(m[0], _facets_of(self.shape, m[0]), source, backoff, o.max_trials)
                passed += 1
            if passed >= o.max_goals or screens >= o.max_screens:
                return


@dataclass(frozen=True)
class WarmStartModel:
    """Exemplars of certified shapes (module docstring); plain data, deterministic."""

    exemplars: tuple[Exemplar, ...]

    def neighbours(self, shape: Shape, n_fingers: int, radius: float, k: int
                   ) -> list[tuple[Exemplar, Alignment, float]]:
        """The ``k`` exemplars with ``n_fingers`` fingers of ``radius`` (and at most that many
        contacts) closest to ``shape``, with their alignment and size ratio (new / exemplar);
        closest first, ties in exemplar order."""
        profile, scale = radial_profile(shape)
        out = []
        for i, ex in enumerate(self.exemplars):
            if (ex.n_fingers != n_fingers or abs(ex.finger_radius - radius) > 1e-9
                    or len(ex.profile) != len(profile)):
                continue
            al = align(profile, np.array(ex.profile))
            out.append((al.distance, i, ex, al, scale / ex.scale))
        out.sort(key=lambda x: (x[0], x[1]))
        return [(ex, al, ratio) for _, _, ex, al, ratio in out[:k]]

    def proposals(self, shape: Shape, n_fingers: int, radius: float,
                  options: WarmStartOptions = WarmStartOptions()) -> WarmStartProposals:
        """The screened goal grasps for ``shape`` (lazy; see :class:`WarmStartProposals`)."""
        return WarmStartProposals(self, shape, n_fingers, radius, options)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, with format tag and version."""
        return {"format": MODEL_FORMAT, "version": MODEL_VERSION, "profile_angles": PROFILE_ANGLES,
                "exemplars": [e.to_dict() for e in self.exemplars]}

    def digest(self) -> str:
        """SHA-256 (hex, 16 chars) of :meth:`to_dict` as canonical JSON: names the model in plan keys."""
        text = json.dumps(self.to_dict(), sort_keys=True, allow_nan=False, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, d: Any, source: str = "warm-start model") -> WarmStartModel:
        """Inverse of :meth:`to_dict`; :class:`FormatError` for another format or version."""
        if not isinstance(d, dict) or d.get("format") != MODEL_FORMAT:
            raise FormatError(f"{source}: not a {MODEL_FORMAT!r} file")
        if d.get("version") != MODEL_VERSION:
            raise FormatError(f"{source}: version {d.get('version')!r}, this build reads {MODEL_VERSION}")
        try:
            return cls(tuple(Exemplar.from_dict(e) for e in d["exemplars"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise FormatError(f"{source}: malformed exemplar ({exc})") from exc


def exemplar_of(name: str, shape: Shape, n_fingers: int, radius: float, contacts: Sequence[Any],
                backoff: float | None) -> Exemplar:
    """The exemplar of a certified plan: ``contacts`` are its goal contacts (certificate style,
    ``(facet, (x, y))`` or None per finger; the None ones, fingers clear of the object, dropped)."""
    pts = tuple((float(c[1][0]), float(c[1][1])) for c in contacts if c is not None)
    if not pts:
        raise ValueError(f"exemplar {name!r}: the plan has no goal contact")
    normals = []
    for p in pts:
        ns = contact_normals(shape, np.array(p), radius)
        if not ns:
            raise ValueError(f"exemplar {name!r}: the goal contact at {p} does not touch the shape")
        normals.append(tuple(math.atan2(float(n[1]), float(n[0])) for n in ns))
    profile, scale = radial_profile(shape)
    return Exemplar(name, int(n_fingers), float(radius), tuple(float(x) for x in profile), scale, pts,
                    tuple(normals), backoff)


__all__ = [
    "Alignment",
    "Exemplar",
    "WarmStartModel",
    "WarmStartOptions",
    "WarmStartProposals",
    "align",
    "contact_normals",
    "contact_samples",
    "exemplar_of",
    "match_contacts",
    "radial_profile",
    "screen_goal",
]

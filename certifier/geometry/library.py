"""Named shapes and a seeded random-polygon generator.

Sizes are physical, in metres, chosen as hand-sized objects of roughly 5-15 cm: a 6 cm square, a
10 x 5 cm rectangle, an 8 cm equilateral triangle, a T 10 cm wide and 7 cm tall, and so on. The
random polygons have a mean radius of 4 cm (about 8 cm across); the irregular shapes
(``irregular:SEED``, :mod:`certifier.geometry.irregular`) are 3-8 cm across.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from certifier.errors import ShapeError
from certifier.geometry.shape import Shape


def _rect(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def square() -> Shape:
    """A 6 cm square."""
    return Shape.from_parts([_rect(-0.03, -0.03, 0.03, 0.03)], name="square")


def rectangle() -> Shape:
    """A 10 cm x 5 cm rectangle."""
    return Shape.from_parts([_rect(-0.05, -0.025, 0.05, 0.025)], name="rectangle")


def triangle() -> Shape:
    """An equilateral triangle with 8 cm sides."""
    s = 0.08
    h = s * math.sqrt(3) / 2
    return Shape.from_parts([[[-s / 2, 0.0], [s / 2, 0.0], [0.0, h]]], name="triangle")


def tee() -> Shape:
    """A T: a 10 x 3 cm bar on a 3 x 4 cm stem (7 cm tall)."""
    return Shape.from_parts([_rect(-0.05, 0.04, 0.05, 0.07), _rect(-0.015, 0.0, 0.015, 0.04)], name="T")


def ell() -> Shape:
    """An L: a 3 x 10 cm upright and a 5 x 3 cm foot (8 cm wide)."""
    return Shape.from_parts([_rect(0.0, 0.0, 0.03, 0.10), _rect(0.03, 0.0, 0.08, 0.03)], name="L")


def ibeam() -> Shape:
    """An I-beam: 9 x 2.5 cm flanges joined by a 3 x 5 cm web (10 cm tall)."""
    return Shape.from_parts(
        [_rect(-0.045, 0.0, 0.045, 0.025), _rect(-0.015, 0.025, 0.015, 0.075),
         _rect(-0.045, 0.075, 0.045, 0.10)],
        name="I-beam",
    )


def hourglass() -> Shape:
    """Two trapezoids meeting at a 2 cm waist: 10 cm wide at top and bottom, 10 cm tall."""
    return Shape.from_parts(
        [[[-0.01, 0.0], [0.01, 0.0], [0.05, 0.05], [-0.05, 0.05]],
         [[-0.05, -0.05], [0.05, -0.05], [0.01, 0.0], [-0.01, 0.0]]],
        name="hourglass",
    )


def you() -> Shape:
    """A U: a 10 x 3 cm base with two 2.5 x 6 cm arms (9 cm tall, 5 cm gap)."""
    return Shape.from_parts(
        [_rect(-0.05, 0.0, 0.05, 0.03), _rect(-0.05, 0.03, -0.025, 0.09), _rect(0.025, 0.03, 0.05, 0.09)],
        name="U",
    )


def cross() -> Shape:
    """A plus-shaped cross, 10 cm across with 3 cm thick arms."""
    return Shape.from_parts(
        [_rect(-0.05, -0.015, 0.05, 0.015), _rect(-0.015, 0.015, 0.015, 0.05),
         _rect(-0.015, -0.05, 0.015, -0.015)],
        name="cross",
    )


LIBRARY: dict[str, Callable[[], Shape]] = {
    "square": square,
    "rectangle": rectangle,
    "triangle": triangle,
    "T": tee,
    "L": ell,
    "I-beam": ibeam,
    "hourglass": hourglass,
    "U": you,
    "cross": cross,
}

#: Largest vertex count of :func:`random_polygon` (more gives sub-millimetre parts and slow decomposition).
MAX_RANDOM_VERTICES = 200

#: The built-in default shape used by the demo and by ``gym.make`` without a shape.
DEFAULT_SHAPE = "T"


def shape_names() -> list[str]:
    """Names of the library shapes, in a stable order."""
    return list(LIBRARY)


def get_shape(name: str) -> Shape:
    """A library shape by name (case-insensitive), ``random:SEED[:N]`` for a random polygon,
    ``irregular:SEED`` for a seeded union of 2-3 convex polygons (:mod:`certifier.geometry.irregular`).

    Raises :class:`ShapeError` naming the available shapes when the name is unknown.
    """
    if not isinstance(name, str):
        raise ShapeError(f"shape name must be a string, got {type(name).__name__}")
    if name.lower().startswith("random:"):
        fields = name.split(":")
        try:
            seed = int(fields[1])
            n = int(fields[2]) if len(fields) > 2 else 8
        except (IndexError, ValueError) as exc:
            raise ShapeError(f"bad random shape spec {name!r}; "
                             "use random:SEED or random:SEED:NVERTICES") from exc
        return random_polygon(seed, n_vertices=n)
    if name.lower().startswith("irregular:"):
        from certifier.geometry.irregular import irregular_shape

        fields = name.split(":")
        try:
            if len(fields) != 2:
                raise ValueError(name)
            seed = int(fields[1])
        except ValueError as exc:
            raise ShapeError(f"bad irregular shape spec {name!r}; use irregular:SEED") from exc
        return irregular_shape(seed)
    for key, make in LIBRARY.items():
        if key.lower() == name.lower():
            return make()
    raise ShapeError(f"unknown shape {name!r}; available: {', '.join(LIBRARY)}, random:SEED[:N] "
                     "or irregular:SEED")


def random_polygon(
    seed: int,
    n_vertices: int = 8,
    mean_radius: float = 0.04,
    irregularity: float = 0.5,
    spikiness: float = 0.3,
) -> Shape:
    """A seeded random simple polygon, star-shaped about its centre (same seed -> same polygon).

    Vertices are placed at increasing angles with random gaps (``irregularity`` in [0, 1] spreads
    the gaps) and at random radii around ``mean_radius`` (``spikiness`` in [0, 1] is the relative
    standard deviation, clipped to [0.2, 1.8] x mean). The polygon is decomposed into convex parts.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ShapeError(f"random polygon seed must be a non-negative integer, got {seed!r}")
    if isinstance(n_vertices, bool) or not isinstance(n_vertices, (int, np.integer)):
        raise ShapeError(f"random polygon vertex count must be an integer, got {n_vertices!r}")
    if n_vertices < 3:
        raise ShapeError(f"random polygon needs at least 3 vertices, got {n_vertices}")
    if n_vertices > MAX_RANDOM_VERTICES:
        raise ShapeError(f"random polygon supports at most {MAX_RANDOM_VERTICES} vertices, got {n_vertices}")
    if not (0.0 <= irregularity <= 1.0 and 0.0 <= spikiness <= 1.0):
        raise ShapeError("irregularity and spikiness must lie in [0, 1]")
    if not (mean_radius > 0 and math.isfinite(mean_radius)):
        raise ShapeError(f"mean_radius must be a positive number of metres, got {mean_radius!r}")
    rng = np.random.default_rng(seed)
    step = 2 * math.pi / n_vertices
    gaps = rng.uniform(step * (1 - irregularity), step * (1 + irregularity), n_vertices)
    gaps *= 2 * math.pi / gaps.sum()
    angles = rng.uniform(0, 2 * math.pi) + np.cumsum(gaps)
    radii = np.clip(rng.normal(mean_radius, spikiness * mean_radius, n_vertices),
                    0.2 * mean_radius, 1.8 * mean_radius)
    pts = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
    pts = np.round(pts, 6)  # micrometre grid: exact JSON, stable decomposition
    return Shape.from_polygon(pts, name=f"random-{seed}-{n_vertices}")

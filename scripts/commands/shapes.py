"""``certgrasp shapes``: list the shape library."""

from __future__ import annotations

import argparse

NAME = "shapes"
HELP = "list the built-in shapes with their sizes"
EXAMPLES = "examples:\n  certgrasp shapes"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options."""


def run(args: argparse.Namespace) -> int:
    """Print one line per library shape."""
    from certifier.geometry import get_shape, shape_names

    print(f"{'name':<10} {'parts':>5} {'area cm^2':>9} {'width cm':>8} {'height cm':>9} {'radius cm':>9}")
    for name in shape_names():
        s = get_shape(name)
        x0, y0, x1, y1 = s.bounds
        print(f"{name:<10} {len(s.parts):>5} {s.area * 1e4:>9.1f} {(x1 - x0) * 100:>8.1f} "
              f"{(y1 - y0) * 100:>9.1f} {s.circumradius * 100:>9.2f}")
    print("random:SEED[:N]  seeded random polygon with N vertices (default 8), mean radius 4 cm")
    print("irregular:SEED   seeded union of 2-3 overlapping convex polygons, 3-8 cm across")
    return 0

"""``certgrasp demo``: the main job on the built-in default shape."""

from __future__ import annotations

import argparse

from scripts.common import add_out_argument, add_seed_argument, add_shape_argument, load_shape

NAME = "demo"
HELP = "run the main job on a shape (default: the built-in default)"
EXAMPLES = "examples:\n  certgrasp demo\n  certgrasp demo --shape square --out out/demo"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Shape, seed and output directory."""
    add_shape_argument(parser)
    add_seed_argument(parser)
    add_out_argument(parser, default="out/demo", what="output directory")


def run(args: argparse.Namespace) -> int:
    """Describe the shape (the full pipeline grows here as the certifier and environment land)."""
    shape = load_shape(args.shape)
    print(f"{shape!r}: {len(shape.parts)} convex parts, circumradius {shape.circumradius * 100:.2f} cm")
    return 0

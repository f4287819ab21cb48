"""Options and helpers shared by the subcommands (one definition of ``--shape``, ``--seed``, ``--out``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from certifier.geometry import DEFAULT_SHAPE, Shape, get_shape


def load_shape(spec: str) -> Shape:
    """A library name (``T``, ``random:3``) or a path to a shape JSON file."""
    if spec.endswith(".json") or Path(spec).is_file():
        return Shape.from_json(Path(spec))
    return get_shape(spec)


def add_shape_argument(parser: argparse.ArgumentParser, positional: bool = False) -> None:
    """``SHAPE`` (positional) or ``--shape``: a library name or a shape JSON file."""
    help_ = ("library shape name (see 'certgrasp shapes'), random:SEED[:N], irregular:SEED, "
             "or a shape JSON file")
    if positional:
        parser.add_argument("shape", metavar="SHAPE", help=help_)
    else:
        parser.add_argument("--shape", default=DEFAULT_SHAPE, help=f"{help_} (default: {DEFAULT_SHAPE})")


def add_seed_argument(parser: argparse.ArgumentParser, default: int = 0) -> None:
    """``--seed``: the seed of every random draw of the command."""
    parser.add_argument("--seed", type=int, default=default, help=f"random seed (default: {default})")


def add_out_argument(
    parser: argparse.ArgumentParser, default: str | None = None, what: str = "output"
) -> None:
    """``--out``: where the command writes its files."""
    parser.add_argument(
        "--out", default=default, help=f"{what} path" + (f" (default: {default})" if default else "")
    )

"""``certgrasp bench NAME [OPTIONS]``: run one benchmark of :mod:`scripts.bench` (same as
``python -m scripts.bench.NAME [OPTIONS]``)."""

from __future__ import annotations

import argparse
import importlib

from scripts.bench import BENCHMARKS

NAME = "bench"
HELP = "run a benchmark: " + ", ".join(BENCHMARKS)
DESCRIPTION = "Run one benchmark of scripts/bench/; its options follow NAME:\n" + "\n".join(
    f"  {name:<11} {text}" for name, text in BENCHMARKS.items()
)
EXAMPLES = (
    "examples:\n  certgrasp bench env --steps 2000 --repeats 3 --out out/bench_env\n"
    "  certgrasp bench crosscheck --poses 500 --seed 0\n  certgrasp bench oracle --help"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The benchmark's name and its own options (passed through)."""
    parser.add_argument("name", choices=sorted(BENCHMARKS), metavar="NAME", help="benchmark to run")
    parser.add_argument("options", nargs=argparse.REMAINDER, help="options of the benchmark")


def run(args: argparse.Namespace) -> int:
    """Import ``scripts.bench.NAME`` and run its ``main`` with the remaining options."""
    module = importlib.import_module(f"scripts.bench.{args.name}")
    return int(module.main(list(args.options)) or 0)

"""``certgrasp bench-env``: environment throughput vs raw pymunk stepping (see :mod:`scripts.bench_env`)."""

from __future__ import annotations

import argparse

NAME = "bench-env"
HELP = "benchmark environment steps/s against raw pymunk stepping of the same scene"
EXAMPLES = ("examples:\n  certgrasp bench-env\n  certgrasp bench-env --steps 2000 --repeats 3 "
            "--out out/bench_env")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Steps, repeats, frames, seed and output directory."""
    from scripts.bench_env import add_arguments as add

    add(parser)


def run(args: argparse.Namespace) -> int:
    """Run the benchmark, print the table and save JSON and CSV."""
    from scripts.bench_env import main

    return main(args)

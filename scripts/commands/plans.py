"""``certgrasp plans``: show or (re)build the library of certified plans shipped with the package."""

from __future__ import annotations

import argparse

from scripts.common import add_executor_arguments, executor_config

NAME = "plans"
HELP = "list the shipped certified plans, or rebuild them with the certifier"
EXAMPLES = """examples:
  certgrasp plans
  certgrasp plans --rebuild --shapes square T
  certgrasp plans --rebuild --workers 2"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """--rebuild, --shapes and the output directory."""
    parser.add_argument("--rebuild", action="store_true", help="solve and verify the plans again")
    parser.add_argument("--shapes", nargs="+", default=None, help="library shapes (default: all)")
    parser.add_argument(
        "--out", default=None, help="directory for rebuilt certificates (default: agents/plans)"
    )
    add_executor_arguments(parser)  # one task per shape


def run(args: argparse.Namespace) -> int:
    """Print the library status, after rebuilding when asked."""
    from pathlib import Path

    from agents.plan_library import PLANS_DIR, library_status, rebuild_library
    from scripts.cli import UserError

    if args.rebuild:
        try:
            rows = rebuild_library(args.shapes, Path(args.out) if args.out else PLANS_DIR, progress=True,
                                   executor=executor_config(args, "plan library"))
        except ValueError as exc:
            raise UserError(str(exc), "run 'certgrasp shapes' for the library names") from exc
        for r in rows:
            mark = "CERTIFIED" if r.certified else "not certified"
            spec = f"theta0={r.spec['theta0']:.3f} steps={r.spec['n_steps']}" if r.spec else "(task failed)"
            print(f"{r.shape:<10} {spec} {mark:<13} {r.seconds:6.1f} s  {r.reason}")
    print(
        f"{'shape':<10} {'shipped':<7} {'fingers':>7} {'steps':>5} {'box (mm, mm, deg)':<22} error bound"
    )
    for row in library_status():
        if row.get("shipped"):
            box = row.get("box")
            b = "-" if box is None else f"{box[0] * 1e3:.2f}, {box[1] * 1e3:.2f}, {box[2] * 57.29578:.1f}"
            e = row.get("error_bound")
            eb = "-" if e is None else f"{e[0] * 1e3:.2f} mm {e[1] * 57.29578:.2f} deg"
            print(f"{row['shape']:<10} {'yes':<7} {row['n_fingers']:>7} {row['steps']:>5} {b:<22} {eb:<18}")
        else:
            print(f"{row['shape']:<10} {'no':<7}" + (f"  ({row['error']})" if "error" in row else ""))
    return 0

"""``certgrasp plans``: show or (re)build the library of certified plans shipped with the package."""

from __future__ import annotations

import argparse
import math
from typing import Any

from scripts.common import add_executor_arguments, executor_config

NAME = "plans"
HELP = "list the shipped certified plans and their certified sets, or rebuild the MIP plans"
EXAMPLES = """examples:
  certgrasp plans
  certgrasp plans --plan largest
  certgrasp plans --rebuild --shapes square T
  certgrasp plans --rebuild --workers 2"""
#: What ``--plan`` lists: the largest certified sets (the default plans), the MIP plans, or both.
LISTS = ("all", "largest", "mip")
_TITLES = {
    "largest": "largest certified sets (agents/plans/largest/, the default plan)",
    "mip": "trajectory-MIP plans (agents/plans/, --plan mip; --rebuild re-solves them)",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """--plan, --rebuild, --shapes and the output directory."""
    parser.add_argument("--plan", choices=LISTS, default="all",
                        help="which shipped plans to list (default: all)")
    parser.add_argument("--rebuild", action="store_true", help="solve and verify the MIP plans again")
    parser.add_argument("--shapes", nargs="+", default=None, help="library shapes (default: all)")
    parser.add_argument(
        "--out", default=None, help="directory for rebuilt certificates (default: agents/plans)"
    )
    add_executor_arguments(parser)  # one task per shape


def format_status(rows: list[dict[str, Any]]) -> str:
    """A text table of :func:`agents.plan_library.library_status` rows: fingers, steps, the certified
    initial set (θ range, inscribed box, volume, ±t held over ±20°, ±θ held at ±5 mm) and the final
    error bound."""
    head = (f"{'shape':<10} {'fingers':>7} {'steps':>5}  {'theta range':<17} {'inscribed box':<18} "
            f"{'mm2·rad':>8}  {'±mm@20°':>7}  {'±°@5mm':>6}  error bound")
    lines = [head]
    for row in rows:
        if not row.get("shipped"):
            why = f"  ({row['error']})" if "error" in row else ""
            lines.append(f"{row['shape']:<10} not shipped{why}")
            continue
        size = row["size"]
        lo, hi = (math.degrees(v) for v in size.theta_range)
        theta = "every orientation" if size.every_orientation else f"{lo:.1f}° … {hi:.1f}°"
        box = "-" if size.box is None else f"±{size.box[0] * 1e3:.2f} mm × ±{math.degrees(size.box[2]):.1f}°"
        held_xy = "-" if row["held_xy"] is None else f"{row['held_xy'] * 1e3:.2f}"
        held_th = "-" if row["held_theta"] is None else f"{math.degrees(row['held_theta']):.1f}"
        e = row["error_bound"]
        eb = "-" if e is None else f"{e[0] * 1e3:.2f} mm {math.degrees(e[1]):.2f}°"
        lines.append(f"{row['shape']:<10} {row['n_fingers']:>7} {row['steps']:>5}  {theta:<17} {box:<18} "
                     f"{size.volume * 1e6:>8.4g}  {held_xy:>7}  {held_th:>6}  {eb}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the library status, after rebuilding the MIP plans when asked."""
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
    for i, plan in enumerate(("largest", "mip") if args.plan == "all" else (args.plan,)):
        rows = library_status(plan)
        if args.shapes:
            rows = [r for r in rows if r["shape"] in args.shapes]
        print(("\n" if i else "") + _TITLES[plan])
        print(format_status(rows))
    return 0

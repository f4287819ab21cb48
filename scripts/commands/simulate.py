"""``certgrasp simulate``: run an agent from many initial poses and report success and final pose error."""

from __future__ import annotations

import argparse

from scripts.common import add_out_argument, add_plan_argument, add_seed_argument, add_shape_argument

NAME = "simulate"
HELP = "simulate an agent on a shape from sampled initial poses (success rate, final pose error)"
EXAMPLES = """examples:
  certgrasp simulate square --agent expert --episodes 200 --seed 0
  certgrasp simulate square --pose-set box:5,5,20 --episodes 100 --out out/square_box.csv
  certgrasp simulate T --plan mip --episodes 50

--pose-set: 'certified' (the certificate's certified initial set) or box:X,Y,DEG (half-widths in
millimetres, millimetres and degrees around the nominal pose)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Shape, agent, episode count, seed, pose set and the optional per-episode table."""
    add_shape_argument(parser, positional=True)
    parser.add_argument(
        "--agent", default="expert", choices=["expert"], help="agent to run (default: expert)"
    )
    parser.add_argument("--episodes", type=int, default=200, help="number of episodes (default: 200)")
    add_seed_argument(parser)
    add_plan_argument(parser)
    parser.add_argument(
        "--pose-set", default="certified", help="certified | box:X,Y,DEG (default: certified)"
    )
    parser.add_argument(
        "--to-completion",
        action="store_true",
        help="run every episode through the whole plan (no early success termination); "
        "success = final error within the certificate's verified bound",
    )
    add_out_argument(parser, what="per-episode CSV table")


def run(args: argparse.Namespace) -> int:
    """Load the shape's certified plan, simulate, print the summary, optionally save the table."""
    from agents.plan_library import get_plan, library_plan
    from agents.simulate import parse_pose_set, simulate, write_table
    from scripts.cli import UserError
    from scripts.common import check_writable, load_shape

    if args.episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {args.episodes}", "pass a positive number")
    check_writable(args.out)
    shape = load_shape(args.shape)
    try:
        cert = library_plan(args.shape, args.plan) if not args.shape.endswith(".json") else get_plan(shape)
    except ValueError as exc:
        raise UserError(
            str(exc), "use --plan mip, or build the plan first with 'certgrasp plans --rebuild --shapes NAME'"
        ) from exc
    try:
        parse_pose_set(args.pose_set, cert)
    except ValueError as exc:
        raise UserError(str(exc), "use --pose-set certified or --pose-set box:5,5,20") from exc
    outcomes, summary = simulate(
        cert,
        args.episodes,
        args.seed,
        args.pose_set,
        args.agent,
        progress=True,
        to_completion=args.to_completion,
    )
    print(
        f"{cert.shape.name} ({cert.n_fingers} fingers, {args.plan} plan, cert {cert.digest()[:12]}), "
        f"agent {args.agent}, "
        f"pose set {args.pose_set}, seed {args.seed}"
    )
    print(summary.line())
    if args.out:
        print(f"per-episode table: {write_table(outcomes, args.out)}")
    return 0

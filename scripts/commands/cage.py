"""``certgrasp cage``: synthesise a cage with the caging MIP, then check it with the independent verifier."""

from __future__ import annotations

import argparse
import math

import numpy as np

from scripts.common import (
    add_jaw_argument,
    add_out_argument,
    add_shape_argument,
    check_fingers,
    check_range,
    check_writable,
    degrees,
    load_shape,
)

NAME = "cage"
HELP = "find finger positions that cage a shape (caging MIP + independent verifier)"
DESCRIPTION = (
    "Synthesise N point-finger positions whose C-obstacles cage the object at its nominal pose (sufficient\n"
    "conditions of the caging MIP), then run the independent verifier on them. Only the verifier's\n"
    "CERTIFIED verdict makes a certified cage; the MIP result alone is labelled 'found'."
)
EXAMPLES = """examples:
  certgrasp cage square --fingers 4
  certgrasp cage T --fingers 4 --slices 7 --out cage.json --plot cage.png
  certgrasp cage random:3 --fingers 3 --objective min_spread_l1 --time-limit 20
  certgrasp cage triangle --fingers 3 --mode fence --slices 9
  certgrasp cage square --fingers 3 --wall -0.035 --wall-points 3 --mode fence --slices 9 --arbitrary-loop
  certgrasp cage triangle --fingers 3 --jaw 1,0 --jaw-opening 0.02,0.1"""


def _pair(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected two comma-separated numbers, got {text!r}") from exc
    return a, b


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Shape, finger count, slices, mode, workspace, options, outputs."""
    from certifier.mip.cage import OBJECTIVES, CageOptions

    d = CageOptions()
    add_shape_argument(parser, positional=True)
    parser.add_argument("--fingers", type=int, default=3, help="number of free point fingers (default: 3)")
    parser.add_argument(
        "--slices", type=int, default=d.n_slices, help=f"orientation slices, odd (default: {d.n_slices})"
    )
    parser.add_argument(
        "--mode",
        choices=("limits", "fence"),
        default=d.mode,
        help="cage closed by limit orientations, or a full rotational fence (default: limits)",
    )
    parser.add_argument(
        "--theta-max",
        type=degrees(0.0, 180.0, lo_open=True),
        default=math.degrees(d.theta_max),
        help=f"orientation range ± in degrees for mode limits (default: {math.degrees(d.theta_max):g})",
    )
    parser.add_argument(
        "--workspace",
        type=float,
        default=d.workspace_half_width,
        help=f"half-width of the square finger workspace in metres (default: {d.workspace_half_width:g})",
    )
    parser.add_argument(
        "--finger-radius", type=float, default=0.0, help="disk finger radius in metres (default: 0)"
    )
    parser.add_argument(
        "--objective", choices=OBJECTIVES, default="none", help="linear objective (default: none)"
    )
    parser.add_argument(
        "--arbitrary-loop", action="store_true", help="allow fingers that are not on the loop"
    )
    parser.add_argument(
        "--wall",
        type=float,
        default=None,
        metavar="Y",
        help="add a fixed wall of points at height Y (metres) as environment fingers",
    )
    parser.add_argument("--wall-points", type=int, default=5, help="points sampling the wall (default: 5)")
    add_jaw_argument(parser, "fingers A and B form a parallel jaw (same y, bounded opening); repeatable")
    parser.add_argument(
        "--jaw-opening",
        type=_pair,
        default=d.jaw_opening,
        metavar="MIN,MAX",
        help="jaw opening limits in metres",
    )
    parser.add_argument(
        "--time-limit", type=float, default=60.0, help="solver time limit in seconds (default: 60)"
    )
    add_out_argument(parser, what="cage JSON file (certgrasp.cage)")
    parser.add_argument(
        "--plot", default=None, metavar="FILE", help="save a PNG of the cage and C-space slices"
    )
    parser.add_argument("--no-verify", action="store_true", help="skip the independent verifier")


def wall_points(
    shape_bounds: tuple[float, float, float, float], y: float, n: int
) -> tuple[tuple[float, float], ...]:
    """``n`` fixed points at height ``y`` spanning the object's x-extent (a wall sampled as fingers)."""
    if n < 1:
        raise ValueError(f"--wall-points must be at least 1, got {n}")
    x0, _, x1, _ = shape_bounds
    return tuple((float(x), float(y)) for x in np.linspace(x0, x1, n))


def _check_arguments(args: argparse.Namespace) -> None:
    """Reject impossible option values before the MIP is built (one line, a hint, exit 2)."""
    check_fingers(args.fingers, minimum=1)
    check_range(args.slices, "--slices", low=3, example="e.g. --slices 7 (odd)")
    if args.slices % 2 == 0:
        from scripts.cli import UserError

        raise UserError(f"--slices must be odd (the nominal orientation is a slice), got {args.slices}",
                        f"e.g. --slices {args.slices + 1}")
    check_range(args.workspace, "--workspace", low=0.0, strict_low=True,
                example="e.g. --workspace 0.15 (metres)")
    check_range(args.finger_radius, "--finger-radius", low=0.0, example="e.g. --finger-radius 0.005 (metres)")
    check_range(args.wall_points, "--wall-points", low=1, example="e.g. --wall-points 5")
    if args.wall is not None:
        check_range(args.wall, "--wall", example="e.g. --wall -0.035 (metres)")
    check_range(args.time_limit, "--time-limit", low=0.0, strict_low=True, example="e.g. --time-limit 60")
    check_writable(args.out)
    check_writable(args.plot, "--plot")


def run(args: argparse.Namespace) -> int:
    """Synthesise, print the MIP result, verify, print the verdict, write the cage file and the plot."""
    from certifier.mip.cage import CageOptions, synthesize_cage
    from certifier.mip.solve import SolverOptions

    _check_arguments(args)
    shape = load_shape(args.shape, workspace_half_width=args.workspace)
    fixed = wall_points(shape.bounds, args.wall, args.wall_points) if args.wall is not None else ()
    options = CageOptions(
        n_slices=args.slices,
        theta_max=math.radians(args.theta_max),
        mode=args.mode,
        workspace_half_width=args.workspace,
        finger_radius=args.finger_radius,
        objective=args.objective,
        arbitrary_loop=args.arbitrary_loop,
        fixed_fingers=fixed,
        jaw_pairs=tuple(args.jaw),
        jaw_opening=tuple(args.jaw_opening),
        solver=SolverOptions(time_limit=args.time_limit),
    )
    sol = synthesize_cage(shape, args.fingers, options)
    st = sol.solve
    size = f"{st.n_binary} binaries, {st.n_continuous} continuous, {st.n_rows} rows" if st else "not solved"
    print(f"MIP: {sol.status} — {sol.reason}")
    if st:
        print(
            f"     {size}; build {st.build_seconds:.2f} s, solve {st.solve_seconds:.2f} s"
            + (" (timed out)" if st.timed_out else "")
        )
    if sol.status == "timed_out":
        print("certgrasp: the time limit was reached without a cage; try --time-limit or fewer slices")
        return 3
    sol.require_found()  # InfeasibleError -> one-line error from the CLI frame
    for k, p in enumerate(sol.slots):
        kind = "free" if k < args.fingers else "fixed"
        print(f"  finger {k} ({kind}): ({p[0]:+.5f}, {p[1]:+.5f}) m")
    verdict = None
    if not args.no_verify:
        from certifier.verify import verify_cage

        res = verify_cage(shape, sol.slots, finger_radius=args.finger_radius)
        verdict = res.verdict.value
        print(f"verifier: {verdict} ({res.seconds:.2f} s) — {res.reason}")
    if args.out:
        from certifier.verify.cage_file import write_cage_file

        write_cage_file(
            args.out,
            shape,
            sol.slots,
            finger_radius=args.finger_radius,
            mip={**sol.to_dict(), "verifier": verdict},
        )
        print(f"wrote {args.out}")
    if args.plot:
        from certifier.mip.cage_plot import plot_cage

        plot_cage(shape, sol, args.plot, box_half_width=args.workspace)
        print(f"wrote {args.plot}")
    return 0

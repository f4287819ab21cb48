"""``certgrasp certify``: plan, verify and refine a certified sensorless grasp; write the certificate."""

from __future__ import annotations

import argparse
import math

from certifier.constants import DEFAULTS
from scripts.common import (
    add_jaw_argument,
    add_out_argument,
    add_seed_argument,
    add_shape_argument,
    degrees,
    load_shape,
)

NAME = "certify"
HELP = "plan an open-loop grasp with the trajectory MIP and certify it with the independent verifier"
EXAMPLES = """examples:
  certgrasp certify square --fingers 4 --steps 5 --out plan.json
  certgrasp certify T --fingers 3 --steps 5 --rule antipodal --theta0 15 --time-limit 60 --out t.json
  certgrasp certify square --fingers 4 --maximize --out best.json --plot best.png"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Shape, finger count, steps, uncertainty, limits, output."""
    add_shape_argument(parser, positional=True)
    parser.add_argument("--fingers", type=int, default=DEFAULTS.n_fingers,
                        help=f"number of fingers N (default: {DEFAULTS.n_fingers})")
    parser.add_argument(
        "--steps", type=int, default=5, help="number of straight motion segments T (default: 5)"
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--theta0",
        type=degrees(0.0, 90.0, hi_open=True),
        default=22.5,
        help="initial orientation uncertainty ±th_1 in degrees (default: 22.5)",
    )
    group.add_argument(
        "--maximize",
        action="store_true",
        help="bisect for the largest certifiable th_1 (schedule scaled with it)",
    )
    parser.add_argument(
        "--rule",
        choices=("isolating", "antipodal"),
        default="isolating",
        help="limit-orientation rule: sound 'isolating' (positive span) or the thesis' "
        "'antipodal' (default: isolating)",
    )
    parser.add_argument("--radius", type=float, default=None, help="finger radius in metres (default: 0.005)")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per MIP solve (default: 60)")
    parser.add_argument(
        "--improve",
        type=float,
        default=0.0,
        help="extra seconds to shorten the L1 finger path after a feasible plan (default: 0)",
    )
    parser.add_argument("--refinements", type=int, default=3, help="re-solves after a rejection (default: 3)")
    parser.add_argument("--max-step", type=float, default=None, help="finger speed limit: metres per segment")
    add_jaw_argument(parser, "fingers A and B form a parallel jaw (repeatable)")
    parser.add_argument("--jaw-angle", type=float, default=0.0, help="jaw axis in degrees (default: 0 = x)")
    parser.add_argument("--min-opening", type=float, default=0.0, help="jaw opening lower bound (m)")
    parser.add_argument("--max-opening", type=float, default=math.inf, help="jaw opening upper bound (m)")
    add_out_argument(parser, default="plan.json", what="certificate JSON")
    parser.add_argument("--plot", default=None, help="also draw the plan (Fig. 3-8 style) to this PNG")
    add_seed_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run the pipeline; exit 0 when certified, 2 when not (the certificate is still written, flagged)."""
    from dataclasses import replace

    from certifier.certify import CertifyOptions, certify, maximize_theta
    from certifier.constants import DEFAULTS
    from certifier.mip.grasp import GraspConfig, GripperLimits
    from certifier.mip.solve import SolverOptions

    shape = load_shape(args.shape)
    gripper = GripperLimits(
        parallel_pairs=tuple(tuple(j) for j in (args.jaw or ())),
        jaw_direction=math.radians(args.jaw_angle),
        min_opening=args.min_opening,
        max_opening=args.max_opening,
        max_step=args.max_step,
    )
    cfg = GraspConfig(
        n_fingers=args.fingers,
        n_steps=args.steps,
        theta0=math.radians(args.theta0),
        limit_rule=args.rule,
        gripper=gripper,
        finger_radius=DEFAULTS.finger_radius if args.radius is None else args.radius,
    )
    opts = CertifyOptions(
        grasp=cfg,
        solver=SolverOptions(time_limit=args.time_limit, seed=args.seed),
        improve_seconds=args.improve,
        max_refinements=args.refinements,
    )
    if args.maximize:
        mres = maximize_theta(shape, opts, progress=True)
        for theta, ok, why in mres.trials:
            print(f"  th1 = {math.degrees(theta):6.2f} deg: {'CERTIFIED' if ok else 'not certified'} ({why})")
        if mres.best is None:
            print(f"{shape.name}: no th1 in the search range could be certified")
            return 2
        result = mres.best
        print(f"largest certified th1 = {math.degrees(mres.best_theta0):.2f} deg")
    else:
        result = certify(shape, replace(opts), progress=True)
    for it in result.iterations:
        print(
            f"  iteration {it.index}: MIP {it.mip_status}, build {it.build_seconds:.2f} s, solve "
            f"{it.solve_seconds:.2f} s, verify {it.verify_seconds:.2f} s, {it.verdicts or '-'}: {it.action}"
        )
    cert = result.certificate
    if cert is not None:
        cert.to_json(args.out)
        print(f"wrote {args.out} ({'CERTIFIED' if cert.is_certified else 'NOT certified'})")
        if cert.initial_set is not None and cert.initial_set.inscribed_box is not None:
            hx, hy, ht = cert.initial_set.inscribed_box.half_widths
            lo, hi = cert.initial_set.theta_range
            print(
                f"certified initial set: theta in [{math.degrees(lo):.2f}, {math.degrees(hi):.2f}] deg; "
                f"inscribed box ±{hx * 1e3:.2f} mm × ±{hy * 1e3:.2f} mm × ±{math.degrees(ht):.2f} deg"
            )
        if args.plot:
            from scripts.plan_figure import plan_figure

            plan_figure(cert, args.plot, seed=args.seed)
            print(f"wrote {args.plot}")
    print(("CERTIFIED: " if result.certified else "NOT CERTIFIED: ") + result.reason)
    return 0 if result.certified else 2

"""``certgrasp certify``: plan, verify and refine a certified sensorless grasp; write the certificate.

Two pipelines. The default is the search of :mod:`certifier.search` (the verifier judges the
candidates of several planners and the largest certified set wins; ``--uncertainty`` names the
box it must contain, ``--fingers auto`` tries N = 3 … 8). Any trajectory-MIP option (``--steps``,
``--theta0``, ``--maximize``, ``--rule``, ``--jaw``, ``--max-step``, ``--improve``,
``--refinements``) or ``--planner mip`` selects the original MIP → verifier → refinement pipeline.
"""

from __future__ import annotations

import argparse
import math

from certifier.constants import DEFAULTS
from scripts.common import (
    add_jaw_argument,
    add_out_argument,
    add_seed_argument,
    add_shape_argument,
    add_warm_start_argument,
    check_fingers,
    check_range,
    check_writable,
    degrees,
    load_shape,
    warm_start_model,
)

NAME = "certify"
HELP = ("find a certified open-loop grasp: planners propose, the independent verifier judges, the "
        "largest certified set wins (or the trajectory-MIP pipeline with --planner mip)")
#: The MIP pipeline's options: giving any of them selects it (their defaults are applied there).
MIP_DEFAULTS = {"steps": 5, "theta0": 22.5, "rule": "isolating", "improve": 0.0, "refinements": 3}
#: Finger counts tried by ``--fingers auto``.
AUTO_FINGERS = tuple(range(3, 9))
EXAMPLES = """examples:
  certgrasp certify T --out t.json                         (search: the largest certified set found)
  certgrasp certify square --uncertainty 5,5,30 --out sq.json
  certgrasp certify T --uncertainty all-orientations --fingers auto --budget 900
  certgrasp certify irregular:205 --warm-start --budget 30 --out irr.json   (goals from the corpus)
  certgrasp certify square --fingers 4 --steps 5 --out plan.json
  certgrasp certify T --fingers 3 --steps 5 --rule antipodal --theta0 15 --time-limit 60 --out t.json
  certgrasp certify square --fingers 4 --maximize --out best.json --plot best.png"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Shape, finger count, steps, uncertainty, limits, output."""
    add_shape_argument(parser, positional=True)
    parser.add_argument("--fingers", type=_fingers, default=DEFAULTS.n_fingers,
                        help="number of fingers N, or 'auto' (search: N = 3..8; default: "
                        f"{DEFAULTS.n_fingers})")
    parser.add_argument(
        "--uncertainty", default=None, metavar="X,Y,THETA",
        help="search: the initial pose box the certified set must contain, 'X,Y,THETA' in mm, mm, "
        "degrees around the nominal pose, or 'all-orientations' (default: the largest set found)",
    )
    parser.add_argument("--planner", choices=("auto", "search", "mip"), default="auto",
                        help="'search' (planners judged by the verifier), 'mip' (the trajectory MIP "
                        "pipeline); 'auto' = mip when a MIP option is given, else search")
    parser.add_argument("--budget", type=float, default=600.0,
                        help="search: wall-clock seconds per finger count (default: 600)")
    parser.add_argument("--climb", action="store_true",
                        help="search: add a last phase, the volume climb from the best certified plan's "
                        "start (certifier.planners.climb; default: off, docs/sets.md)")
    add_warm_start_argument(parser)
    parser.add_argument("--wedge-poses", type=int, default=None,
                        help="search: poses of the verifier's adversarial wedge search (default: "
                        "certify's 64; 0 switches it off)")
    parser.add_argument(
        "--steps", type=int, default=None, help="MIP: number of straight motion segments T (default: 5)"
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--theta0",
        type=degrees(0.0, 90.0, hi_open=True),
        default=None,
        help="MIP: initial orientation uncertainty ±th_1 in degrees (default: 22.5)",
    )
    group.add_argument(
        "--maximize",
        action="store_true",
        help="bisect for the largest certifiable th_1 (schedule scaled with it)",
    )
    parser.add_argument(
        "--rule",
        choices=("isolating", "antipodal"),
        default=None,
        help="limit-orientation rule: sound 'isolating' (positive span) or the thesis' "
        "'antipodal' (default: isolating)",
    )
    parser.add_argument("--radius", type=float, default=None, help="finger radius in metres (default: 0.005)")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per MIP solve (default: 60)")
    parser.add_argument(
        "--improve",
        type=float,
        default=None,
        help="extra seconds to shorten the L1 finger path after a feasible plan (default: 0)",
    )
    parser.add_argument("--refinements", type=int, default=None,
                        help="MIP: re-solves after a rejection (default: 3)")
    parser.add_argument("--max-step", type=float, default=None, help="finger speed limit: metres per segment")
    add_jaw_argument(parser, "fingers A and B form a parallel jaw (repeatable)")
    parser.add_argument("--jaw-angle", type=float, default=0.0, help="jaw axis in degrees (default: 0 = x)")
    parser.add_argument("--min-opening", type=float, default=0.0, help="jaw opening lower bound (m)")
    parser.add_argument("--max-opening", type=float, default=math.inf, help="jaw opening upper bound (m)")
    add_out_argument(parser, default="plan.json", what="certificate JSON")
    parser.add_argument("--plot", default=None, help="also draw the plan (Fig. 3-8 style) to this PNG")
    add_seed_argument(parser)


def _fingers(text: str) -> int | str:
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer or 'auto', got {text!r}") from None


def _uses_mip(args: argparse.Namespace) -> bool:
    if args.planner != "auto":
        return args.planner == "mip"
    given = [k for k in MIP_DEFAULTS if getattr(args, k) is not None]
    return bool(given or args.maximize or args.jaw or args.max_step is not None)


def _check_arguments(args: argparse.Namespace) -> None:
    """Reject impossible option values before any work, naming the option (one line, a hint, exit 2)."""
    if args.fingers != "auto":
        check_fingers(args.fingers)
    for name, option, low, strict, example in (
        ("steps", "--steps", 1, False, "e.g. --steps 5"),
        ("radius", "--radius", 0.0, False, "e.g. --radius 0.005 (metres)"),
        ("time_limit", "--time-limit", 0.0, True, "e.g. --time-limit 60"),
        ("improve", "--improve", 0.0, False, "e.g. --improve 10, or 0 for no improvement"),
        ("refinements", "--refinements", 0, False, "e.g. --refinements 3"),
        ("max_step", "--max-step", 0.0, True, "e.g. --max-step 0.02"),
    ):
        value = getattr(args, name, None)
        if value is not None:
            check_range(value, option, low=low, strict_low=strict, example=example)
    _check_gripper(args)
    check_writable(args.out)
    check_writable(getattr(args, "plot", None), "--plot")


def _check_gripper(args: argparse.Namespace) -> None:
    """The jaw options, answered in their own names and units (degrees, metres)."""
    from scripts.cli import UserError

    check_range(args.jaw_angle, "--jaw-angle", example="e.g. --jaw-angle 90 (degrees)")
    check_range(args.min_opening, "--min-opening", low=0.0, example="e.g. --min-opening 0.02 (metres)")
    if math.isnan(args.max_opening) or not args.min_opening <= args.max_opening:
        raise UserError(f"--max-opening must be at least --min-opening ({args.min_opening:g} m), "
                        f"got {args.max_opening:g} m", "e.g. --max-opening 0.1 (metres; default: unbounded)")
    if args.fingers == "auto":
        return
    for a, b in args.jaw or ():
        bad = [f for f in (a, b) if not 0 <= f < args.fingers]
        if bad or a == b:
            what = f"no finger {bad[0]} (0..{args.fingers - 1})" if bad else "the same finger twice"
            raise UserError(f"--jaw {a},{b}: {what}", "e.g. --jaw 0,1 (two different finger indices)")


def run(args: argparse.Namespace) -> int:
    """Run the search or the MIP pipeline (module docstring); exit 0 when certified, else 2."""
    if _uses_mip(args):
        return run_mip(args)
    return run_search(args)


def run_search(args: argparse.Namespace) -> int:
    """The search; writes the best certified certificate; exit 0 when it contains the request."""
    from dataclasses import replace

    from agents.plan_library import largest_seed_candidates, seed_candidates
    from certifier.planners import PlanRequest
    from certifier.search import SearchOptions, search_fingers
    from certifier.uncertainty import Uncertainty

    _check_arguments(args)
    shape = load_shape(args.shape)
    uncertainty = None if args.uncertainty is None else Uncertainty.parse(args.uncertainty)
    counts = AUTO_FINGERS if args.fingers == "auto" else (args.fingers,)
    if args.budget <= 0:
        raise ValueError(f"--budget must be positive, got {args.budget}")
    request = PlanRequest(
        n_fingers=counts[0],
        finger_radius=DEFAULTS.finger_radius if args.radius is None else args.radius,
        uncertainty=uncertainty,
        mip_time_limit=args.time_limit,
    )
    options = SearchOptions(time_budget=args.budget, climb=args.climb)
    if args.wedge_poses is not None:
        if args.wedge_poses < 0:
            raise ValueError(f"--wedge-poses must be >= 0, got {args.wedge_poses}")
        judge = replace(options.judge_config(), wedge_search_poses=args.wedge_poses)
        options = replace(options, verifier=judge)
    hook = None
    if args.warm_start is not None:
        from agents.warmstart import warm_start

        hook = warm_start(warm_start_model(args.warm_start), request.finger_radius)
    given = seed_candidates(shape)
    if uncertainty is not None and not uncertainty.all_orientations:  # a box: also the shipped largest
        given = given + largest_seed_candidates(shape)  # set (a seed of the cage-first planner)
    n, res = search_fingers(shape, request, counts, given, options, progress=True,
                            warm_start=hook)
    print(f"{len(res.trials)} candidates verified with N = {n} in {res.seconds:.1f} s")
    for note in res.notes:
        print(f"  {note}")
    if res.certificate is not None:
        res.certificate.to_json(args.out)
        print(f"wrote {args.out} (CERTIFIED, {res.certificate.notes.get('planner')})")
        if args.plot:
            from scripts.plan_figure import plan_figure

            plan_figure(res.certificate, args.plot, seed=args.seed)
            print(f"wrote {args.plot}")
    ok = res.certified and res.satisfied
    label = "CERTIFIED: " if ok else "REQUEST NOT MET: " if res.certified else "NOT CERTIFIED: "
    print(label + res.reason)
    return 0 if ok else 2


def run_mip(args: argparse.Namespace) -> int:
    """Run the MIP pipeline; exit 0 when certified, 2 when not (the certificate is still written, flagged)."""
    from dataclasses import replace

    from certifier.certify import CertifyOptions, certify, maximize_theta
    from certifier.constants import DEFAULTS
    from certifier.mip.grasp import GraspConfig, GripperLimits
    from certifier.mip.solve import SolverOptions

    for key, value in MIP_DEFAULTS.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.fingers == "auto":
        raise ValueError("--fingers auto needs the search (drop the MIP options)")
    _check_arguments(args)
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

"""``certgrasp verify``: re-check a certificate file (format, hash, and optionally the verifier again)."""

from __future__ import annotations

import argparse
import math

NAME = "verify"
HELP = "load a certificate, check its format and hash, and re-run the independent verifier on its plan"
EXAMPLES = """examples:
  certgrasp verify plan.json
  certgrasp verify plan.json --no-rerun --plot plan.png
  certgrasp verify plan.json --time-limit 60             # UNKNOWN (exit 2) if the re-run needs longer
  certgrasp verify old.json --reissue new.json   # a file made by an older verifier version"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Certificate path and options."""
    parser.add_argument("certificate", help="certificate JSON written by 'certgrasp certify'")
    parser.add_argument(
        "--no-rerun", action="store_true", help="only check the file, do not re-run the verifier"
    )
    parser.add_argument(
        "--wedge-poses",
        type=int,
        default=64,
        help="initial poses of the verifier's adversarial wedge search (default: 64; 0: skip it)",
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="stop the verifier's re-run after this many wall-clock seconds: the plan is then not "
        "re-verified (UNKNOWN, exit 2), never certified (default: none)",
    )
    parser.add_argument(
        "--work-limit",
        type=float,
        default=None,
        metavar="UNITS",
        help="the same with a machine-independent bound: work units of the verifier "
        "(certifier.verify.limits.WorkCosts, about one orientation slice each; default: none)",
    )
    parser.add_argument("--plot", default=None, help="draw the plan (Fig. 3-8 style) to this PNG")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampled initial poses in the plot")
    parser.add_argument(
        "--reissue",
        default=None,
        metavar="PATH",
        help="write the certificate with the re-verified initial set and error bound to PATH (for a "
        "file made by another verifier version; the plan itself is unchanged)",
    )


def run(args: argparse.Namespace) -> int:
    """Exit 0 if the certificate is valid and (re-)verified, 2 otherwise."""
    from certifier.certificate import Certificate
    from scripts.common import check_range, check_writable

    check_range(args.wedge_poses, "--wedge-poses", low=0, example="e.g. --wedge-poses 64 (0: no search)")
    for value, option in ((args.time_limit, "--time-limit"), (args.work_limit, "--work-limit")):
        if value is not None:
            check_range(value, option, low=0.0, strict_low=True, example=f"e.g. {option} 60")
    check_writable(args.plot, "--plot")
    check_writable(args.reissue, "--reissue")
    if args.reissue and args.no_rerun:
        from scripts.cli import UserError

        raise UserError("--reissue needs the verifier's re-run", "drop --no-rerun")
    # A malformed, tampered or uncertified file raises FormatError: one error line plus a hint, exit 2.
    cert = Certificate.from_json(args.certificate, require_certified=True)
    print(
        f"{args.certificate}: {cert.shape.name}, {cert.n_fingers} fingers "
        f"(radius {cert.finger_radius * 1e3:g} mm), "
        f"{cert.n_steps} steps, rule {cert.limit_rule}, digest {cert.digest()[:16]}"
    )
    lo, hi = cert.initial_set.theta_range
    print(
        f"stored verdicts: all CERTIFIED; initial set theta in "
        f"[{math.degrees(lo):.2f}, {math.degrees(hi):.2f}] deg"
    )
    if args.plot:
        from scripts.plan_figure import plan_figure

        plan_figure(cert, args.plot, seed=args.seed)
        print(f"wrote {args.plot}")
    if args.no_rerun:
        return 0
    from dataclasses import replace

    from certifier.verify import VerifierConfig
    from certifier.verify.limits import VerificationLimit, metered
    from scripts.cli import UserError

    config = replace(cert.verifier_config() or VerifierConfig(), wedge_search_poses=args.wedge_poses)
    limit = VerificationLimit(
        seconds=math.inf if args.time_limit is None else args.time_limit,
        work=math.inf if args.work_limit is None else args.work_limit,
    )
    with metered(limit):  # the re-run inside answers UNKNOWN when the limit is reached
        result = cert.reverify(config, compare=False)
    for name, v in result.verdicts().items():
        print(f"  {name}: {v['verdict']} - {v['reason']}")
    if result.limit_reached:
        print(f"NOT RE-VERIFIED: the verifier stopped at its limit ({limit.describe()}); the stored "
              "verdicts were not re-checked")
        return 2
    if not result.is_certified:
        print("REJECTED: the verifier no longer certifies this plan")
        return 2
    if args.reissue:
        cert.with_verification(result).to_json(args.reissue)
        print(f"CERTIFIED (re-verified); wrote {args.reissue} with the re-verified initial set and "
              "error bound")
        return 0
    problem = cert.mismatch(result)
    if problem is not None:
        print("REJECTED: the certificate claims more than the verifier proves")
        raise UserError(f"{args.certificate}: {problem}",
                        "the file was forged or made by another verifier version; regenerate it with "
                        "'certgrasp certify'")
    searched = "" if args.wedge_poses else " (no wedge search: --wedge-poses 0)"
    print(f"CERTIFIED (re-verified{searched}; the stored initial set and error bound are confirmed)")
    return 0

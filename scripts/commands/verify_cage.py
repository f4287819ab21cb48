"""``certgrasp verify-cage``: independently verify a cage file."""

from __future__ import annotations

import argparse
import json
import math

NAME = "verify-cage"
HELP = "independently verify a cage file (CERTIFIED / REFUTED with escape path / UNKNOWN)"
EXAMPLES = (
    "examples:\n  certgrasp verify-cage cage.json\n"
    "  certgrasp verify-cage cage.json --max-intervals 2048 --json"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The cage file and the verifier's resolution."""
    parser.add_argument(
        "cage", metavar="CAGE_JSON", help="a certgrasp.cage file (written by 'certgrasp cage')"
    )
    parser.add_argument(
        "--intervals", type=int, default=64, help="initial orientation intervals (default: 64)"
    )
    parser.add_argument(
        "--max-intervals",
        type=int,
        default=1024,
        help="finest orientation intervals before UNKNOWN (default: 1024)",
    )
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args: argparse.Namespace) -> int:
    """Print verdict, reason, resolution and escape witness; exit 0 only when CERTIFIED."""
    from certifier.verify import Verdict, VerifierConfig, verify_cage
    from certifier.verify.cage_file import read_cage_file

    cage = read_cage_file(args.cage)
    try:
        config = VerifierConfig(theta_intervals=args.intervals, max_theta_intervals=args.max_intervals)
    except ValueError as exc:
        from scripts.cli import UserError

        raise UserError(str(exc), "use 4 <= --intervals <= --max-intervals") from exc
    res = verify_cage(cage.shape, cage.fingers, cage.finger_radius, cage.pose, config)
    if args.json:
        print(json.dumps(res.to_dict(), indent=2))
    else:
        print(f"verdict: {res.verdict.value}")
        print(f"reason: {res.reason}")
        if res.resolution:
            r = res.resolution
            print(
                f"resolution: {int(r['theta_intervals'])} orientation intervals "
                f"({r['theta_width_deg']:.3g} deg), erosion {r['erosion_mm']:.3g} mm"
            )
        if res.theta_extent is not None:
            lo, hi = res.theta_extent
            print(f"caged orientations within: [{math.degrees(lo):.2f}, {math.degrees(hi):.2f}] deg")
        if res.escape_path is not None:
            p = res.escape_path
            print(
                f"escape path: {len(p)} poses from ({p[0, 0]:.4f}, {p[0, 1]:.4f}, {p[0, 2]:.4f}) to "
                f"({p[-1, 0]:.4f}, {p[-1, 1]:.4f}, {p[-1, 2]:.4f}); use --json for all poses"
            )
        print(f"time: {res.seconds:.3f} s")
    return 0 if res.verdict is Verdict.CERTIFIED else 1

"""``certgrasp demo``: the main job — a certified plan, verified, simulated against a classic baseline."""

from __future__ import annotations

import argparse
import math

from scripts.common import (
    add_out_argument,
    add_plan_argument,
    add_seed_argument,
    check_fingers,
    check_writable,
    load_shape,
)

NAME = "demo"
HELP = "certified plan vs force-closure baseline in simulation: table, figures, animation"
DESCRIPTION = (
    "The main job. Takes the shape's shipped certificate (--plan: the largest certified set, by default,\n"
    "or the MIP plan; certifies one, with a progress bar, when none is shipped), re-checks it with the\n"
    "independent verifier, runs the certified expert and the force-closure baseline from the same\n"
    "uncertain initial poses (drawn from the certified initial set with --seed), prints success rates\n"
    "and final-pose errors, and writes to --out: certificate.json, plan.png (Fig. 3-8 style), cspace.png\n"
    "(shape, initial set, C-space slices), funnel.png (the caged free component at every waypoint),\n"
    "errors.png (Fig. 3-10 style), rollouts.gif (several rollouts overlaid) and results.json. Runs\n"
    "offline on the CPU."
)
EXAMPLES = """examples:
  certgrasp demo
  certgrasp demo --episodes 20 --out out/quick
  certgrasp demo --shape square --fingers 4 --seed 3
  certgrasp demo --plan mip
  certgrasp demo --certificate plan.json --shape square --fingers 4
  certgrasp demo --shape my_polygon.json --fingers 4 --time-limit 60"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Shape, fingers, episodes, seed, output directory, certificate source, budgets."""
    from agents.demo import DemoConfig

    d = DemoConfig()
    parser.add_argument("--shape", default=None,
                        help="library shape name (see 'certgrasp shapes'), random:SEED[:N], "
                             "irregular:SEED, or a shape JSON file (default: the library default if its "
                             "certificate is shipped, else the first shipped shape; see 'certgrasp plans')")
    parser.add_argument("--fingers", type=int, default=None,
                        help="number of fingers N (default: the shipped certificate's; 4 when certifying)")
    parser.add_argument("--episodes", type=int, default=d.episodes,
                        help=f"episodes per method (default: {d.episodes})")
    add_seed_argument(parser)
    add_out_argument(parser, default="out/demo", what="output directory")
    parser.add_argument("--certificate", default=None, metavar="FILE",
                        help="use this certificate JSON instead of the shipped one")
    add_plan_argument(parser, "; with 'largest' the MIP plan where no largest set ships")
    parser.add_argument("--recertify", action="store_true",
                        help="ignore shipped and cached certificates and certify from scratch")
    parser.add_argument("--time-limit", type=float, default=d.certify_time_limit,
                        help=f"seconds per MIP solve when certifying (default: {d.certify_time_limit:g})")
    parser.add_argument("--animated", type=int, default=d.animated_rollouts, metavar="K",
                        help=f"rollouts per method overlaid in rollouts.gif, 0 for none "
                             f"(default: {d.animated_rollouts})")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def _check_arguments(args: argparse.Namespace) -> None:
    """Reject impossible option values with the option's name (one line and a hint, exit status 2)."""
    from scripts.cli import UserError

    if args.episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {args.episodes}", "e.g. --episodes 20")
    if args.fingers is not None:
        check_fingers(args.fingers)
    if not args.time_limit > 0:
        raise UserError(f"--time-limit must be positive, got {args.time_limit:g}", "e.g. --time-limit 60")
    if args.animated < 0:
        raise UserError(f"--animated must be 0 or more, got {args.animated}", "use --animated 0 for no GIF")
    check_writable(args.out, directory=True)


def run(args: argparse.Namespace) -> int:
    """Run the demo, print the table and the files written; 0 on completion."""
    from agents.demo import EXPERT, DemoConfig, default_demo_shape, run_demo
    from certifier.errors import FormatError
    from grasp_env.config import EnvConfig
    from scripts.cli import UserError

    _check_arguments(args)
    shape = load_shape(args.shape if args.shape is not None else default_demo_shape())
    config = DemoConfig(n_fingers=args.fingers, episodes=args.episodes, seed=args.seed,
                        animated_rollouts=args.animated, certify_time_limit=args.time_limit,
                        recertify=args.recertify, certificate=args.certificate, plan=args.plan)
    try:
        result = run_demo(shape, config, out_dir=args.out, progress=not args.quiet)
    except FormatError as exc:
        hint = ("pass a certificate written by 'certgrasp certify' for this --shape and --fingers, or omit "
                "--certificate" if args.certificate else
                "the stored certificate failed its checks; run again with --recertify")
        raise UserError(str(exc), hint) from exc
    except ValueError as exc:
        if type(exc) is not ValueError:  # ShapeError keeps the CLI frame's hint
            raise
        raise UserError(str(exc), "check --shape, --fingers and --certificate") from exc
    print()
    print(result.table())
    env_config = EnvConfig()
    tol_mm, tol_rad = env_config.success_translation_tol * 1e3, env_config.success_rotation_tol
    print(f"L1 = |dx| + |dy| + r|dθ| with r the circumradius; success = within {tol_mm:g} mm and "
          f"{tol_rad:g} rad of the goal, immobilised, with the hand at rest.")
    expert = result.summaries[EXPERT]
    print(f"largest final error of the certified plan in simulation: {expert.translation_max * 1e3:.2f} mm, "
          f"{math.degrees(expert.rotation_max):.2f}°", end="")
    if result.final_error_bound is not None:
        xy, th = result.final_error_bound
        print(f" (the verifier's bound for the completed plan: {xy * 1e3:.2f} mm, {math.degrees(th):.2f}°; "
              "'certgrasp simulate "
              f"{result.shape.name} --to-completion' compares the completed plan)")
    else:
        print()
    t = result.timings
    parts = ", ".join(f"{k} {t[k]:.1f} s" for k in ("certificate", "verify", "rollouts", "figures") if k in t)
    print(f"time: {t.get('total', 0.0):.1f} s ({parts})")
    for name, path in result.files.items():
        print(f"wrote {path}  ({name})")
    return 0

"""``certgrasp library``: build a certificate library for many shapes (local pool or Ray), describe one."""

from __future__ import annotations

import argparse
import math

from certifier.constants import DEFAULTS
from scripts.common import (
    add_executor_arguments,
    add_warm_start_argument,
    degrees,
    executor_config,
    warm_start_model,
)

NAME = "library"
HELP = ("build a library of certificates for many shapes in parallel (resumable), write its datasheet, "
        "pack it as a versioned dataset, or unpack one to extend it")
EXAMPLES = """examples:
  certgrasp library build --shapes square T --fingers 4 --out out/lib --workers 2
  certgrasp library build --shapes irregular:0..199 --fingers 4 6 --escalate --out out/corpus \\
      --planner search --budget 30 --backend ray --address auto --task-time-limit 900
  certgrasp library build --shapes square rectangle --fingers 4 --steps 2 --theta0 5.7 --out out/tiny
  certgrasp library build --shapes irregular:0..49 --fingers 4 --planner search --candidates 60 \
      --out out/irregular
  certgrasp library build --shapes parts/*.json --fingers 4 --planner search --budget 60 \
      --warm-start --out out/parts            (goal grasps transferred from the shipped corpus)
  certgrasp library datasheet out/corpus
  certgrasp library pack out/corpus data/corpus/irregular-v1 --name certgrasp-irregular --version v1
  certgrasp library unpack data/irregular-corpus out/corpus2      (then build --out out/corpus2, pack)"""

#: Default per-task wall-clock limit of a build (seconds): the longest candidate budget is several solves.
DEFAULT_TASK_TIME_LIMIT = 1800.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Subcommands ``build`` and ``datasheet``."""
    sub = parser.add_subparsers(dest="library_command", metavar="ACTION", required=True)
    b = sub.add_parser("build", help="certify shapes x finger counts; a rerun skips what is done",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EXAMPLES)
    b.add_argument("--shapes", nargs="+", required=True, metavar="SPEC",
                   help="library names, random:SEED[:N], irregular:SEED, shape JSON files; "
                        "SEED may be a range A..B (inclusive)")
    b.add_argument("--fingers", type=int, nargs="+", default=[4], help="finger counts N (default: 4)")
    b.add_argument("--out", required=True, help="library directory (created; reused on reruns)")
    spec = b.add_argument_group("planning spec (default: the plan library's candidate MIP specs per shape)")
    spec.add_argument("--planner", choices=("mip", "search"), default="mip",
                      help="'mip': the trajectory MIP specs below; 'search': the certified-set search "
                           "(planners judged by the verifier, the largest certified set kept)")
    spec.add_argument("--candidates", type=int, default=None,
                      help=f"search: candidates verified per shape and N (default: "
                           f"{DEFAULTS.search_candidates}); with no --budget the result does not depend "
                           "on the machine's speed")
    spec.add_argument("--uncertainty", default=None, metavar="X,Y,THETA",
                      help="search: the box the certified set must contain, 'X,Y,THETA' in mm, mm, "
                           "degrees, or 'all-orientations' (default: the largest set found)")
    spec.add_argument("--budget", type=float, default=None,
                      help="search: wall-clock seconds per shape and N (default: none; not part of "
                           "the plan key)")
    add_warm_start_argument(spec)
    spec.add_argument("--steps", type=int, default=None,
                      help="one explicit spec for every shape: motion segments T")
    spec.add_argument("--theta0", type=degrees(0.0, 90.0, hi_open=True), default=22.5,
                      help="explicit spec: initial orientation uncertainty in degrees (default: 22.5)")
    spec.add_argument("--rule", choices=("isolating", "antipodal"), default="isolating",
                      help="explicit spec: limit-orientation rule (default: isolating)")
    spec.add_argument("--time-limit", type=float, default=60.0,
                      help="explicit spec: seconds per MIP solve (default: 60)")
    spec.add_argument("--refinements", type=int, default=2,
                      help="explicit spec: re-solves after a rejection (default: 2)")
    b.add_argument("--all-specs", action="store_true",
                   help="try every candidate spec, not only until the first certifies")
    b.add_argument("--retry-failed", action="store_true",
                   help="repeat attempts recorded as error, timeout or killed")
    b.add_argument("--retry-not-certified", action="store_true",
                   help="also repeat attempts recorded as not_certified (after a fix of the search, or "
                        "with a larger --budget); the new record replaces the old one")
    b.add_argument("--escalate", action="store_true",
                   help="the finger counts in order, each only on the shapes no earlier count certified")
    add_executor_arguments(b, task_time_limit=DEFAULT_TASK_TIME_LIMIT)
    d = sub.add_parser("datasheet",
                       help="write DIR/DATASHEET.md (contents, outcomes, set sizes) and print it")
    d.add_argument("dir", metavar="DIR", help="library directory")
    d.add_argument("--title", default=None,
                   help="datasheet title (default: a dataset's manifest title, else 'Certificate library')")
    pk = sub.add_parser("pack", help="write a library as a versioned dataset: MANIFEST.json (generator, "
                        "builds, commits, SHA-256 of every file), index.jsonl, gzip-compressed "
                        "certificates, DATASHEET.md")
    pk.add_argument("dir", metavar="DIR", help="library directory (a build's --out)")
    pk.add_argument("dest", metavar="DEST", help="dataset directory (created or updated)")
    pk.add_argument("--name", required=True, help="dataset name, e.g. certgrasp-irregular")
    pk.add_argument("--version", required=True, dest="dataset_version", help="version tag, e.g. v1")
    pk.add_argument("--title", default=None, help="datasheet title (default: the name and version)")
    up = sub.add_parser("unpack", help="write a packed dataset back as a library directory (records, "
                        "certificates, build log), to resume or extend it with 'build --out DIR' and pack "
                        "its next version")
    up.add_argument("dataset", metavar="DATASET", help="dataset directory (with MANIFEST.json)")
    up.add_argument("dir", metavar="DIR", help="new library directory")


def run(args: argparse.Namespace) -> int:
    """Dispatch to the action."""
    return {"build": _build, "datasheet": _datasheet, "pack": _pack,
            "unpack": _unpack}[args.library_command](args)


def _build(args: argparse.Namespace) -> int:
    from agents.library_build import BuildOptions, build_library
    from agents.plan_library import PlanSpec, SearchSpec
    from scripts.cli import UserError

    explicit: PlanSpec | SearchSpec | None = None
    search_flags = [f for f in ("candidates", "uncertainty", "budget", "warm_start")
                    if getattr(args, f) is not None]
    if args.planner == "search":
        if args.steps is not None:
            raise UserError("--steps is a trajectory-MIP option; drop it or use --planner mip")
        try:
            explicit = SearchSpec(
                uncertainty=args.uncertainty,
                max_candidates=DEFAULTS.search_candidates if args.candidates is None else args.candidates,
                time_budget=args.budget,
            )
        except ValueError as exc:
            raise UserError(str(exc)) from exc
    elif search_flags:
        raise UserError(f"--{search_flags[0].replace('_', '-')} needs --planner search")
    elif args.steps is not None:
        if args.steps < 1:
            raise UserError(f"--steps must be >= 1, got {args.steps}")
        explicit = PlanSpec(theta0=math.radians(args.theta0), n_steps=args.steps, limit_rule=args.rule,
                            time_limit=args.time_limit, max_refinements=args.refinements)
    warm = None if args.warm_start is None else warm_start_model(args.warm_start)
    options = BuildOptions(fingers=tuple(args.fingers), spec=explicit, all_specs=args.all_specs,
                           retry_failed=args.retry_failed, retry_not_certified=args.retry_not_certified,
                           escalate=args.escalate, warm_start=warm)
    import shlex

    command = "certgrasp " + shlex.join(args._argv) if getattr(args, "_argv", None) else None
    report = build_library(args.shapes, args.out, options, executor_config(args, "library build"),
                           command=command)
    print(f"{report.ran} attempt(s) run, {report.skipped} already done; records in {args.out}/records, "
          f"certificates in {args.out}/certificates")
    print(report.table())
    return 0


def _datasheet(args: argparse.Namespace) -> int:
    from pathlib import Path

    from agents.corpus import datasheet, load_manifest
    from certifier.jsonio import atomic_write

    manifest = load_manifest(args.dir) if Path(args.dir).is_dir() else None
    title = args.title or (manifest or {}).get("title") or "Certificate library"
    text = datasheet(args.dir, title)
    atomic_write(Path(args.dir) / "DATASHEET.md", text)
    print(text, end="")
    return 0


def _pack(args: argparse.Namespace) -> int:
    from agents.corpus import pack

    title = args.title or f"{args.name} {args.dataset_version}"
    manifest = pack(args.dir, args.dest, args.name, args.dataset_version, title)
    c = manifest["counts"]
    print(f"packed {c['shapes']} shapes, {c['attempts']} attempts, {c['certificates']} certificates "
          f"into {args.dest} (MANIFEST.json, index.jsonl, certificates/, DATASHEET.md)")
    return 0


def _unpack(args: argparse.Namespace) -> int:
    import shlex

    from agents.corpus import unpack
    from scripts.cli import UserError

    command = "certgrasp " + shlex.join(args._argv) if getattr(args, "_argv", None) else None
    try:
        n = unpack(args.dataset, args.dir, command)
    except FileExistsError as exc:
        raise UserError(str(exc)) from exc
    print(f"unpacked {n} records into {args.dir}; resume or extend it with "
          f"'certgrasp library build --out {args.dir} ...', then pack it again")
    return 0

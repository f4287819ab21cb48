"""``certgrasp evaluate``: every agent x shape x initial-pose set; CSV, markdown table and plots."""

from __future__ import annotations

import argparse
from pathlib import Path

from scripts.common import add_executor_arguments, add_seed_argument, executor_config

#: Finished cells are cached (and reused when their inputs are unchanged) in OUT/CELLS_SUBDIR.
CELLS_SUBDIR = "cells"

NAME = "evaluate"
HELP = "compare certified, classic and learned agents under pose uncertainty (tables and plots)"
EXAMPLES = """examples:
  certgrasp evaluate --shapes square rectangle T --episodes 100 --out out/eval
  certgrasp evaluate --shapes square --agents expert force_closure centroid --episodes 20 --no-certify
finished (agent, shape, pose set) cells are cached in OUT/cells and reused when unchanged"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Shapes, agents, pose sets, budgets, models and certificates, output."""
    from agents.evaluate import DEFAULT_AGENTS, POSE_SETS, EvalConfig

    d = EvalConfig()
    parser.add_argument(
        "--shapes", nargs="+", default=list(d.shapes), help=f"shapes (default: {' '.join(d.shapes)})"
    )
    parser.add_argument("--agents", nargs="+", default=list(DEFAULT_AGENTS), help="agents (default: all)")
    parser.add_argument(
        "--pose-sets",
        nargs="+",
        default=list(POSE_SETS),
        help="'certified' and/or boxF (inscribed box scaled by F) (default: certified box1.5 box2)",
    )
    parser.add_argument(
        "--episodes", type=int, default=d.episodes, help=f"episodes per cell (default: {d.episodes})"
    )
    parser.add_argument(
        "--certify-episodes",
        type=int,
        default=d.certify_episodes,
        help=f"episodes per cell checked by the episode-level verifier (default: {d.certify_episodes})",
    )
    parser.add_argument(
        "--certify-episodes-learned",
        type=int,
        default=d.certify_episodes_learned,
        help=f"the same for learned agents (default: {d.certify_episodes_learned})",
    )
    parser.add_argument(
        "--certify-sets",
        nargs="+",
        default=list(d.certify_sets),
        help=f"pose sets checked by the episode-level verifier (default: {' '.join(d.certify_sets)})",
    )
    parser.add_argument("--no-certify", action="store_true", help="skip the episode-level verifier")
    parser.add_argument("--no-cage", action="store_true", help="skip the per-step cage oracle")
    parser.add_argument(
        "--models", default=d.models_dir, help=f"trained models directory (default: {d.models_dir})"
    )
    parser.add_argument(
        "--certificates",
        default=None,
        help="directory with SHAPE.json certificates (default: the shipped plan library)",
    )
    parser.add_argument("--out", default="out/eval", help="output directory (default: out/eval)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_seed_argument(parser)
    add_executor_arguments(parser)  # one task per (agent, shape, pose set) cell


def run(args: argparse.Namespace) -> int:
    """Run the harness and write its outputs."""
    from agents.evaluate import EvalConfig, evaluate, write_outputs
    from scripts.cli import UserError
    from scripts.common import check_writable

    if args.episodes < 1:
        raise UserError("--episodes must be positive")
    check_writable(args.out, directory=True)
    cfg = EvalConfig(
        shapes=tuple(args.shapes),
        agents=tuple(args.agents),
        pose_sets=tuple(args.pose_sets),
        episodes=args.episodes,
        seed=args.seed,
        certify_episodes=0 if args.no_certify else args.certify_episodes,
        certify_episodes_learned=0 if args.no_certify else args.certify_episodes_learned,
        certify_sets=tuple(args.certify_sets),
        check_cage=not args.no_cage,
        models_dir=args.models,
        certificates_dir=args.certificates,
        cache_dir=str(Path(args.out) / CELLS_SUBDIR),
    )
    try:
        res = evaluate(cfg, progress=not args.quiet, executor=executor_config(args, "evaluate"))
    except FileNotFoundError as exc:
        raise UserError(str(exc), "pass --certificates DIR with SHAPE.json certificates") from exc
    paths = write_outputs(res, cfg, args.out)
    print(paths["table"].read_text())
    for k, p in paths.items():
        print(f"{k}: {p}")
    return 0

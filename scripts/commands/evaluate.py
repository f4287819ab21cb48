"""``certgrasp evaluate``: every agent x shape x initial-pose set; CSV, markdown table and plots."""

from __future__ import annotations

import argparse
from pathlib import Path

from scripts.common import (
    add_env_version_argument,
    add_executor_arguments,
    add_plan_argument,
    add_seed_argument,
    executor_config,
)

#: Finished cells are cached (and reused when their inputs are unchanged) in OUT/CELLS_SUBDIR.
CELLS_SUBDIR = "cells"

NAME = "evaluate"
HELP = "compare certified, classic and learned agents under pose uncertainty (tables and plots)"
EXAMPLES = """examples:
  certgrasp evaluate --all --episodes 50 --out out/eval/all
  certgrasp evaluate --shapes square rectangle T --episodes 100 --out out/eval
  certgrasp evaluate --shapes square --plan mip --agents expert centroid --episodes 20 --no-certify
  certgrasp evaluate --shapes T --agents expert bc --env-version v0 --out out/eval/v0
--all: every library shape (every agent and pose set unless --agents / --pose-sets narrow them).
Finished (agent, shape, pose set) cells are cached in OUT/cells and reused only when their inputs
(plan, certificate and environment version included) are unchanged, so an interrupted run resumes
where it stopped."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Shapes, agents, pose sets, budgets, models and certificates, output."""
    from agents.evaluate import DEFAULT_AGENTS, POSE_SETS, EvalConfig

    d = EvalConfig()
    parser.add_argument(
        "--shapes", nargs="+", default=None, help=f"shapes (default: {' '.join(d.shapes)})"
    )
    parser.add_argument("--all", action="store_true",
                        help="every library shape (see 'certgrasp shapes'); not with --shapes")
    add_plan_argument(parser)
    add_env_version_argument(parser, d.env_version, "; learned agents run only on the version they were "
                             "trained on, and cached cells of another version are never reused")
    parser.add_argument("--agents", nargs="+", default=list(DEFAULT_AGENTS), help="agents (default: all)")
    parser.add_argument(
        "--pose-sets",
        nargs="+",
        default=list(POSE_SETS),
        help="'certified', boxF (the certified set's inscribed box scaled by F, e.g. box2) and/or "
        f"'all-orientations' (its translation, every orientation) (default: {' '.join(POSE_SETS)})",
    )
    parser.add_argument(
        "--episodes", type=int, default=d.episodes, help=f"episodes per cell (default: {d.episodes})"
    )
    parser.add_argument(
        "--episode-steps", type=int, default=d.episode_steps,
        help=f"control steps per episode (default: {d.episode_steps}); a learned agent runs only at the "
        "length it was trained with (its observation holds the elapsed fraction of the episode)",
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
    from agents.evaluate import EvalConfig, evaluate, load_certificate, parse_pose_set_name, write_outputs
    from certifier.geometry import shape_names
    from scripts.cli import UserError
    from scripts.common import check_writable

    if args.episodes < 1:
        raise UserError("--episodes must be positive")
    if args.episode_steps < 1:
        raise UserError("--episode-steps must be positive")
    if args.all and args.shapes is not None:
        raise UserError("--all and --shapes exclude each other", "pass one of them")
    for name in args.pose_sets:
        try:
            parse_pose_set_name(name)
        except ValueError as exc:
            raise UserError(str(exc)) from exc
    check_writable(args.out, directory=True)
    shapes = tuple(shape_names()) if args.all else tuple(args.shapes or EvalConfig().shapes)
    cfg = EvalConfig(
        shapes=shapes,
        plan=args.plan,
        agents=tuple(args.agents),
        pose_sets=tuple(args.pose_sets),
        episodes=args.episodes,
        episode_steps=args.episode_steps,
        seed=args.seed,
        certify_episodes=0 if args.no_certify else args.certify_episodes,
        certify_episodes_learned=0 if args.no_certify else args.certify_episodes_learned,
        certify_sets=tuple(args.certify_sets),
        check_cage=not args.no_cage,
        models_dir=args.models,
        certificates_dir=args.certificates,
        cache_dir=str(Path(args.out) / CELLS_SUBDIR),
        env_version=args.env_version,
    )
    certificates = {}
    for shape in shapes:
        try:
            certificates[shape] = load_certificate(shape, cfg.certificates_dir, cfg.plan)
        except FileNotFoundError as exc:
            raise UserError(str(exc), "pass --certificates DIR with SHAPE.json certificates") from exc
        except ValueError as exc:
            raise UserError(str(exc), "use --plan mip for shapes without a shipped largest set") from exc
    res = evaluate(cfg, progress=not args.quiet, certificates=certificates,
                   executor=executor_config(args, "evaluate"))
    paths = write_outputs(res, cfg, args.out)
    print(paths["table"].read_text())
    for k, p in paths.items():
        print(f"{k}: {p}")
    return 0

"""``certgrasp demos``: record certified-expert rollouts as a Minari dataset."""

from __future__ import annotations

import argparse

from scripts.common import add_plan_argument, add_seed_argument, add_shape_argument

NAME = "demos"
HELP = "record certified-expert demonstrations as a Minari (hdf5) dataset"
EXAMPLES = """examples:
  certgrasp demos --shape square --episodes 500 --out certgrasp/square/expert-v0
  certgrasp demos --shape square --episodes 20 --out certgrasp/square/tiny-v0 --root /tmp/datasets
  certgrasp demos --shape T --plan mip --episodes 200 --out certgrasp/t/expert-mip-v0"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Shape, plan, episodes, dataset id, seed and dataset root."""
    add_shape_argument(parser)
    add_plan_argument(parser)
    parser.add_argument("--episodes", type=int, default=500, help="number of episodes (default: 500)")
    parser.add_argument(
        "--out",
        required=True,
        metavar="DATASET_ID",
        help="Minari dataset id, e.g. certgrasp/square/expert-v0",
    )
    add_seed_argument(parser)
    parser.add_argument(
        "--root",
        default=None,
        help="dataset directory (default: $MINARI_DATASETS_PATH or ~/.minari/datasets)",
    )


def run(args: argparse.Namespace) -> int:
    """Record the dataset and print where it went."""
    from agents.datasets import dataset_root, record_demos
    from agents.plan_library import library_plan
    from scripts.cli import UserError

    if args.episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {args.episodes}", "pass a positive number")
    try:
        cert = library_plan(args.shape, args.plan)
    except ValueError as exc:
        raise UserError(
            str(exc), "use --plan mip, or build the plan first with 'certgrasp plans --rebuild --shapes NAME'"
        ) from exc
    with dataset_root(args.root):
        import minari

        if args.out in minari.list_local_datasets():
            raise UserError(
                f"dataset {args.out!r} already exists",
                "choose another id or delete it first (minari delete ID)",
            )
    ds = record_demos(cert, args.out, args.episodes, args.seed, root=args.root, progress=True)
    print(
        f"dataset {args.out}: {ds.total_episodes} episodes, {ds.total_steps} steps "
        f"({args.plan} plan, certificate {cert.digest()[:12]})"
    )
    return 0

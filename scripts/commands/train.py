"""``certgrasp train``: train one learned agent (BC, DAgger or PPO with a reward mode) on a shape."""

from __future__ import annotations

import argparse

from scripts.common import add_seed_argument, add_shape_argument

NAME = "train"
HELP = "train a learned agent (bc, dagger, ppo) against a shape's certified plan"
EXAMPLES = """examples:
  certgrasp train --algo ppo --reward certificate --shape T --steps 1000000 --seed 0
  certgrasp train --algo ppo --reward sparse --history 4 --shape T --steps 200000
  certgrasp train --algo ppo --shape square --hyperparams my_ppo.yml
  certgrasp train --algo bc --shape square --episodes 200
  certgrasp train --algo dagger --shape T --episodes 100 --iterations 5
PPO hyperparameters: hyperparams/ppo.yml (rl-baselines3-zoo layout, entry grasp_env/SensorlessGrasp-v0).
files go to OUT/SHAPE/NAME/: train.json; BC/DAgger policy.pt; PPO model.zip, best_model.zip,
checkpoints/, evaluations.npz, progress.csv, TensorBoard events (tensorboard --logdir OUT),
learning_curve.csv/.png"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Algorithm, reward, history, budgets, certificate source, output."""
    parser.add_argument("--algo", choices=("bc", "dagger", "ppo"), required=True, help="learning algorithm")
    parser.add_argument(
        "--reward",
        choices=("sparse", "dense", "certificate", "tracking"),
        default="sparse",
        help="PPO reward mode (default: sparse)",
    )
    parser.add_argument(
        "--history",
        type=int,
        default=1,
        help="observations stacked as the policy input (default: 1 for PPO, 4 for BC/DAgger)",
    )
    add_shape_argument(parser)
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help="PPO environment steps (default: n_timesteps of the hyperparameter file)",
    )
    parser.add_argument(
        "--hyperparams",
        default=None,
        metavar="YAML",
        help="PPO hyperparameters, zoo layout, entry grasp_env/SensorlessGrasp-v0 "
        "(default: the shipped hyperparams/ppo.yml)",
    )
    parser.add_argument(
        "--eval-freq",
        type=int,
        default=None,
        help="PPO: environment steps between evaluations (default: a tenth of --steps)",
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=200,
        help="BC demonstrations / DAgger episodes in total (default: 200)",
    )
    parser.add_argument("--iterations", type=int, default=5, help="DAgger iterations (default: 5)")
    parser.add_argument("--epochs", type=int, default=30, help="BC/DAgger epochs per fit (default: 30)")
    parser.add_argument(
        "--min-updates",
        type=int,
        default=None,
        help="BC/DAgger: at least this many gradient steps per fit (default: BCConfig.min_updates)",
    )
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=50,
        help="episodes of the final evaluation (default: 50; PPO's periodic evaluations use at most 20)",
    )
    parser.add_argument(
        "--dataset", default=None, help="BC: Minari dataset id (default: record expert rollouts)"
    )
    parser.add_argument(
        "--dataset-root",
        default=None,
        help="directory of the Minari datasets (default: $MINARI_DATASETS_PATH or ~/.minari/datasets)",
    )
    parser.add_argument(
        "--certificates",
        default=None,
        help="directory with SHAPE.json certificates (default: the shipped plan library)",
    )
    parser.add_argument("--out", default="out/models", help="models directory (default: out/models)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_seed_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Train, save, print the summary line."""
    from agents.evaluate import load_certificate
    from agents.learn.train import TrainSpec, train_agent
    from scripts.cli import UserError

    counts = (args.episodes, args.history, args.iterations, args.epochs, args.eval_episodes)
    if min(counts) < 1 or any(v is not None and v < 1 for v in (args.steps, args.eval_freq)):
        raise UserError(
            "--steps, --eval-freq, --episodes, --history, --iterations, --epochs and --eval-episodes "
            "must be positive"
        )
    if args.min_updates is not None and args.min_updates < 0:
        raise UserError(f"--min-updates must be >= 0, got {args.min_updates}")
    try:
        cert = load_certificate(args.shape, args.certificates)
    except FileNotFoundError as exc:
        raise UserError(
            str(exc), "build certificates with 'certgrasp certify' or pass --certificates DIR"
        ) from exc
    spec = TrainSpec(
        algo=args.algo,
        shape=args.shape,
        reward=args.reward,
        history=args.history,
        steps=args.steps,
        episodes=args.episodes,
        iterations=args.iterations,
        epochs=args.epochs,
        min_updates=args.min_updates,
        hyperparams=args.hyperparams,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        seed=args.seed,
    )
    s = train_agent(spec, cert, args.out, dataset=args.dataset, progress=not args.quiet,
                    dataset_root=args.dataset_root)
    print(
        f"{s['agent']} on {args.shape}: {s['env_steps']} environment steps in {s['wall_seconds']:.0f} s; "
        f"final success {100 * s['final_eval_success']:.0f}% over {s['eval_episodes']} episodes"
    )
    return 0

"""``certgrasp train``: train one learned agent (BC, DAgger, or PPO, SAC, RecurrentPPO with a reward mode
and optional RL aids) on a shape."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from grasp_env.config import OBS_TYPES
from scripts.common import add_env_version_argument, add_plan_argument, add_seed_argument, add_shape_argument

if TYPE_CHECKING:
    from agents.learn.train import TrainSpec

NAME = "train"
HELP = "train a learned agent (bc, dagger, ppo, sac, recurrentppo) against a shape's certified plan"
EXAMPLES = """examples:
  certgrasp train --algo ppo --reward certificate --shape T --steps 1000000 --seed 0
  certgrasp train --algo ppo --reward sparse --history 4 --shape T --steps 200000
  certgrasp train --algo ppo --shape square --hyperparams my_ppo.yml
  certgrasp train --algo ppo --reward dense --residual 0.2 --shape square --steps 30000
  certgrasp train --algo ppo --reward dense --curriculum 0 --shaping 0.1 --failure-penalty 2 \
      --episode-steps 40 --shape square --steps 200000
  certgrasp train --algo ppo --reward sparse --shaping 1 --goal-cost 0.1 --failure-penalty 2 \
      --episode-steps 15 --hyperparams hyperparams/ppo_goal.yml --shape square --steps 1000000
  certgrasp train --algo sac --reward dense --shape square --steps 20000
  certgrasp train --algo ppo --obs-type state --reward sparse --shaping 1 --goal-cost 0.1 \
      --failure-penalty 2 --episode-steps 15 --hyperparams hyperparams/ppo_goal.yml --shape U
  certgrasp train --algo recurrentppo --reward dense --shape square --steps 100000
  certgrasp train --algo bc --shape square --episodes 200
  certgrasp train --algo dagger --shape T --episodes 100 --iterations 5
  certgrasp train --algo bc --shape T --plan mip --episodes 200
  certgrasp train --algo bc --shape T --env-version v1   # on the -v1 physics, as 'certgrasp evaluate'
Hyperparameters: hyperparams/ALGO.yml (rl-baselines3-zoo layout, entry grasp_env/SensorlessGrasp-v0).
files go to OUT/SHAPE/NAME/: train.json; BC/DAgger policy.pt; PPO model.zip, best_model.zip,
checkpoints/, evaluations.npz, progress.csv, TensorBoard events (tensorboard --logdir OUT),
learning_curve.csv/.png"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Algorithm, reward, history, budgets, certificate source, output, environment version."""
    from agents.learn.train import TRAIN_ENV_VERSION

    parser.add_argument(
        "--algo", choices=("bc", "dagger", "ppo", "sac", "recurrentppo"), required=True,
        help="learning algorithm",
    )
    parser.add_argument(
        "--reward",
        choices=("sparse", "dense", "certificate", "tracking"),
        default="sparse",
        help="RL reward mode (default: sparse)",
    )
    parser.add_argument(
        "--residual",
        type=float,
        default=0.0,
        metavar="SCALE",
        help="RL: learn a correction of this scale on top of the certified expert (default: 0, off)",
    )
    parser.add_argument(
        "--curriculum",
        type=float,
        default=None,
        metavar="START",
        help="RL: start the initial set scaled by START in [0, 1] and widen it to the certified set",
    )
    parser.add_argument(
        "--curriculum-fraction",
        type=float,
        default=0.5,
        help="RL: share of the steps over which the curriculum reaches the certified set (default: 0.5)",
    )
    parser.add_argument(
        "--init-scale",
        type=float,
        default=1.0,
        help="RL: train on the certified set scaled by this factor (the curriculum's end; default: 1)",
    )
    parser.add_argument(
        "--finger-friction",
        type=float,
        default=None,
        help="finger friction coefficient in training and evaluation, a perturbation of the "
        "certificate's frictionless fingers (default: the environment's, 0)",
    )
    parser.add_argument(
        "--shaping",
        type=float,
        default=0.0,
        metavar="COEF",
        help="RL: potential-based shaping towards the goal grasp with this weight (default: 0, off)",
    )
    parser.add_argument(
        "--goal-cost",
        type=float,
        default=0.0,
        metavar="COEF",
        help="RL: subtract COEF x the fingers' mean distance to the goal grasp (in steps of travel) "
        "in every step (default: 0, off)",
    )
    parser.add_argument(
        "--waypoint-cost",
        type=float,
        default=None,
        metavar="COEF",
        help="RL: subtract COEF x the fingers' mean distance to the certified plan's reference "
        "positions at the same control step (the certificate as a reward oracle; default: off)",
    )
    parser.add_argument(
        "--waypoint-timing",
        choices=("plan", "per-finger"),
        default=None,
        help="RL, with --waypoint-cost: the reference positions' timing, 'plan' (default: the certified "
        "plan's synchronised segments) or 'per-finger' (every finger along its own waypoints at the "
        "expert's speed, not waiting for the others)",
    )
    parser.add_argument(
        "--critic-obs",
        choices=("state",),
        default=None,
        help="RL (PPO): asymmetric actor-critic, the value function also sees this privileged "
        "observation in training while the policy reads --obs-type proprio only (default: off)",
    )
    parser.add_argument(
        "--failure-penalty",
        type=float,
        default=0.0,
        help="RL: subtracted when an episode ends by a crush or escape (default: 0)",
    )
    parser.add_argument(
        "--failure-penalty-per-step",
        type=float,
        default=None,
        metavar="PENALTY",
        help="RL: added to --failure-penalty per control step the failed episode had left (default: off)",
    )
    parser.add_argument(
        "--episode-steps",
        type=int,
        default=200,
        help="control steps per training and evaluation episode (default: 200)",
    )
    parser.add_argument(
        "--obs-type",
        choices=OBS_TYPES,
        default="proprio",
        help="observation in training and evaluation: proprio (default, sensorless), state (privileged: "
        "+ the object pose), pixels or pixels_proprio (a rendered frame; SB3 algorithms with an image "
        "policy, e.g. --hyperparams hyperparams/ppo_goal_pixels.yml)",
    )
    parser.add_argument(
        "--obs-size",
        type=int,
        default=None,
        metavar="PIXELS",
        help="pixel observations: side of the rendered frame (default: the environment's)",
    )
    parser.add_argument(
        "--history",
        type=int,
        default=1,
        help="observations stacked as the policy input (default: 1 for PPO, 4 for BC/DAgger)",
    )
    add_shape_argument(parser)
    add_plan_argument(parser, "; the model records the certificate it learned from")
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
        help="hyperparameters, zoo layout, entry grasp_env/SensorlessGrasp-v0 "
        "(default: the shipped hyperparams/ALGO.yml; BC and DAgger: the learner settings)",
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
        help="BC/DAgger: at least this many gradient steps per fit (default: the hyperparameter file's)",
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
    add_env_version_argument(parser, TRAIN_ENV_VERSION, "; 'certgrasp evaluate' runs the model only "
                             "at this version (the recorded RL runs trained on v0)")
    add_seed_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Train, save, print the summary line."""
    from agents.evaluate import load_certificate
    from agents.learn.train import train_agent
    from scripts.cli import UserError

    counts = (args.episodes, args.history, args.iterations, args.epochs, args.eval_episodes,
              args.episode_steps)
    if min(counts) < 1 or any(v is not None and v < 1 for v in (args.steps, args.eval_freq)):
        raise UserError(
            "--steps, --eval-freq, --episodes, --history, --iterations, --epochs, --eval-episodes "
            "and --episode-steps must be positive"
        )
    if not 0.0 <= args.residual <= 2.0:
        raise UserError(f"--residual must be in [0, 2], got {args.residual}")
    if not 0.0 <= args.init_scale <= 10.0:
        raise UserError(f"--init-scale must be in [0, 10], got {args.init_scale}")
    if args.curriculum is not None and not 0.0 <= args.curriculum <= args.init_scale:
        raise UserError(f"--curriculum must be in [0, --init-scale], got {args.curriculum}")
    if args.finger_friction is not None and args.finger_friction < 0:
        raise UserError(f"--finger-friction must be >= 0, got {args.finger_friction}")
    if not 0.0 < args.curriculum_fraction <= 1.0:
        raise UserError(f"--curriculum-fraction must be in (0, 1], got {args.curriculum_fraction}")
    optional = [v for v in (args.waypoint_cost, args.failure_penalty_per_step) if v is not None]
    if min(args.shaping, args.failure_penalty, args.goal_cost, *optional) < 0:
        raise UserError("--shaping, --goal-cost, --waypoint-cost, --failure-penalty and "
                        "--failure-penalty-per-step must be >= 0")
    if args.waypoint_timing is not None and not args.waypoint_cost:
        raise UserError("--waypoint-timing needs --waypoint-cost > 0")
    if args.min_updates is not None and args.min_updates < 0:
        raise UserError(f"--min-updates must be >= 0, got {args.min_updates}")
    try:
        cert = load_certificate(args.shape, args.certificates, args.plan)
    except FileNotFoundError as exc:
        raise UserError(
            str(exc), "build certificates with 'certgrasp certify' or pass --certificates DIR"
        ) from exc
    except ValueError as exc:
        raise UserError(str(exc), "use --plan mip for shapes without a shipped largest set") from exc
    try:
        spec = _spec(args)
    except ValueError as exc:  # an observation type the algorithm cannot train (TrainSpec's checks)
        raise UserError(str(exc)) from exc
    s = train_agent(spec, cert, args.out, dataset=args.dataset, progress=not args.quiet,
                    dataset_root=args.dataset_root)
    print(
        f"{s['agent']} on {args.shape}: {s['env_steps']} environment steps in {s['wall_seconds']:.0f} s; "
        f"final success {100 * s['final_eval_success']:.0f}% over {s['eval_episodes']} episodes"
    )
    return 0


def _spec(args: argparse.Namespace) -> TrainSpec:
    """The TrainSpec of the parsed arguments (``ValueError`` for a combination it rejects)."""
    from agents.learn.train import TrainSpec

    return TrainSpec(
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
        episode_steps=args.episode_steps,
        seed=args.seed,
        residual=args.residual,
        curriculum=args.curriculum,
        curriculum_fraction=args.curriculum_fraction,
        shaping=args.shaping,
        failure_penalty=args.failure_penalty,
        failure_penalty_per_step=args.failure_penalty_per_step,
        goal_cost=args.goal_cost,
        waypoint_cost=args.waypoint_cost,
        waypoint_timing=args.waypoint_timing,
        init_scale=args.init_scale,
        finger_friction=args.finger_friction,
        obs_type=args.obs_type,
        obs_size=args.obs_size,
        env_version=args.env_version,
        critic_obs=args.critic_obs,
    )

"""One entry point for training any learned agent of the comparison (``certgrasp train``, train_all).

Every learned agent trains in the environment started from the shape's certificate (fingers at
its first waypoints, poses from its certified initial set), which is also where the evaluation
runs it. Files go to ``MODELS/SHAPE/NAME/`` (see :mod:`agents.zoo`) with a ``train.json`` holding the
wall time, environment steps, final evaluation success and the configuration.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from agents.zoo import model_dir
from certifier.jsonio import atomic_write

#: Control steps the expert demonstrations (BC) and DAgger's rollouts hold still at the goal
#: before they end (``success_rest_steps`` while recording; the evaluation ends at the first step at
#: rest). Without the hold hardly any sample shows the stop: BC kept its fingers moving after the
#: plan, and DAgger, whose rollouts then ended at the plan's last step, extrapolated beyond it
#: (docs/train_summary.md).
DEMO_HOLD_STEPS = 10
#: The environment version (:data:`grasp_env.PHYSICS_VERSIONS`) a :class:`TrainSpec` trains on by
#: default: ``-v0``, on which the recorded RL runs were measured (``train.json`` files written before
#: the field existed count as trained on it).
TRAIN_ENV_VERSION = "v0"
#: Seeds of the post-training evaluation episodes (disjoint from training seeds).
EVAL_SEED0 = 10_000_000
#: Periodic evaluations of a PPO run when its evaluation interval is not given ...
EVALUATIONS = 10
#: ... and at most this many episodes each (the final evaluation runs ``eval_episodes``).
PERIODIC_EVAL_EPISODES = 20


@dataclass(frozen=True)
class TrainSpec:
    """What to train: algorithm (bc | dagger | ppo | sac | recurrentppo), reward and RL aids, budgets.

    The RL aids (:mod:`agents.learn.wrappers`) apply to the SB3 algorithms only: ``residual`` > 0
    learns a correction of that scale on top of the certified expert; ``curriculum`` (a scale in
    [0, 1]) starts the initial set shrunk by it towards the nominal pose and widens it to the
    training set (``init_scale`` times the certified set, default 1) over the first
    ``curriculum_fraction`` of the steps; ``shaping`` > 0 adds potential-based shaping towards the
    goal grasp, ``goal_cost`` > 0 a per-step cost towards it, ``waypoint_cost`` > 0 one towards the
    certified plan's reference positions at the same control step (the certificate as a reward
    oracle, no expert actions); ``failure_penalty`` is subtracted when an episode terminates without
    success, plus ``failure_penalty_per_step`` per control step it had left.
    ``finger_friction`` (default: the environment's frictionless fingers) perturbs the physics the
    certificate assumes, in training and in the final evaluation alike. ``obs_type`` is the
    environment's observation (:data:`grasp_env.config.OBS_TYPES`; default the sensorless
    ``"proprio"``; ``"state"`` adds the object pose, the pixel types a rendered frame of
    ``obs_size`` pixels a side, default the environment's), in training and every evaluation; the
    pixel types need an SB3 algorithm, an image policy in the hyperparameters and ``history`` 1.
    ``env_version`` is the environment's physics version (``"v0"`` or ``"v1"``,
    :data:`grasp_env.PHYSICS_VERSIONS`) in training and every evaluation; the evaluation harness
    runs a model only at the version it was trained on (:func:`agents.zoo.model_unavailable`).
    """

    algo: str
    shape: str = "T"
    reward: str = "sparse"
    history: int = 1
    steps: int | None = None  # PPO environment steps (None: n_timesteps of the hyperparameters)
    episodes: int = 200  # BC: expert episodes; DAgger: episodes per iteration x iterations
    iterations: int = 5  # DAgger
    epochs: int = 30  # BC / DAgger
    min_updates: int | None = None  # BC / DAgger: gradient steps per fit at least (None: BCConfig's)
    eval_episodes: int = 50
    episode_steps: int = 200
    seed: int = 0
    hyperparams: str | None = None  # zoo-style YAML file (None: the shipped hyperparams/ALGO.yml)
    eval_freq: int | None = None  # PPO: environment steps between evaluations (None: EVALUATIONS per run)
    residual: float = 0.0
    curriculum: float | None = None
    curriculum_fraction: float = 0.5
    shaping: float = 0.0
    failure_penalty: float = 0.0
    goal_cost: float = 0.0
    #: A per-step cost towards the certified plan's reference positions at the same control step
    #: (:func:`~agents.learn.wrappers.plan_schedule`) with this weight (None: off).
    waypoint_cost: float | None = None
    #: How the waypoint cost times its targets (:data:`agents.learn.wrappers.WAYPOINT_TIMINGS`;
    #: None: "plan", the certified plan's synchronised segments; "per-finger": every finger along its
    #: own waypoints at the expert's speed, :func:`~agents.learn.wrappers.route_schedule`).
    waypoint_timing: str | None = None
    #: Added to ``failure_penalty`` per control step a failed episode had left (None: off).
    failure_penalty_per_step: float | None = None
    init_scale: float = 1.0
    finger_friction: float | None = None
    obs_type: str = "proprio"
    obs_size: int | None = None  # pixel observations: frame side (None: the environment's default)
    env_version: str = TRAIN_ENV_VERSION
    #: Asymmetric actor-critic (PPO only): the critic's observation in training
    #: (:data:`agents.learn.asymmetric.CRITIC_OBS_TYPES`), the actor's being ``obs_type`` "proprio"
    #: (None: one observation for both).
    critic_obs: str | None = None

    def __post_init__(self) -> None:
        """Reject an unknown observation type or environment version and the combinations it cannot train."""
        from grasp_env import physics_of
        from grasp_env.config import OBS_TYPES

        physics_of(self.env_version)  # ValueError naming the known versions

        if self.obs_type not in OBS_TYPES:
            raise ValueError(f"unknown obs_type {self.obs_type!r}; use one of {', '.join(OBS_TYPES)}")
        if self.obs_type in PIXEL_OBS_TYPES:
            if self.algo in ("bc", "dagger"):
                raise ValueError(f"obs_type {self.obs_type!r} needs an SB3 algorithm (BC and DAgger "
                                 "fit a policy on flat observations: use 'proprio' or 'state')")
            if self.history > 1:
                raise ValueError(f"obs_type {self.obs_type!r} cannot be stacked (history must be 1)")
        if self.critic_obs is not None:
            from agents.learn.asymmetric import CRITIC_OBS_TYPES

            if self.critic_obs not in CRITIC_OBS_TYPES:
                raise ValueError(f"unknown critic_obs {self.critic_obs!r}; use one of "
                                 f"{', '.join(CRITIC_OBS_TYPES)}")
            if self.algo != "ppo" or self.obs_type != "proprio" or self.history > 1 or self.residual > 0:
                raise ValueError("critic_obs (asymmetric actor-critic) needs algo 'ppo', obs_type "
                                 "'proprio', history 1 and no residual")
        if self.waypoint_timing is not None:
            from agents.learn.wrappers import WAYPOINT_TIMINGS

            if self.waypoint_timing not in WAYPOINT_TIMINGS:
                raise ValueError(f"unknown waypoint_timing {self.waypoint_timing!r}; use one of "
                                 f"{', '.join(WAYPOINT_TIMINGS)}")
            if not self.waypoint_cost:
                raise ValueError("waypoint_timing needs a waypoint_cost > 0")
        if self.obs_size is not None and self.obs_size < 8:
            raise ValueError(f"obs_size must be >= 8 pixels, got {self.obs_size}")

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """Environment options beyond the defaults (the version's physics, the physics perturbation,
        the observation)."""
        kw = physics_kwargs(self.env_version)
        if self.finger_friction is not None:
            kw["finger_friction"] = self.finger_friction
        return kw | obs_kwargs(self.obs_type, self.obs_size)

    @property
    def is_rl(self) -> bool:
        """Whether this is an SB3 algorithm (trained by reinforcement learning)."""
        from agents.learn.ppo import SB3_ALGOS

        return self.algo in SB3_ALGOS

    @property
    def name(self) -> str:
        """The agent name used by the zoo and the tables."""
        if self.algo in ("bc", "dagger"):
            return self.algo
        if self.is_rl:
            return (
                f"{self.algo}-{self.reward}"
                + (f"-h{self.history}" if self.history > 1 else "")
                + ("-residual" if self.residual > 0 else "")
                + ("-curriculum" if self.curriculum is not None else "")
                + ("-shaped" if self.shaping > 0 else "")
                + ("-goalcost" if self.goal_cost > 0 else "")
                + ("-waypoints" if self.waypoint_cost else "")
                + (f"-{self.obs_type}" if self.obs_type != "proprio" else "")
                + ("-asym" if self.critic_obs is not None else "")
            )
        raise ValueError(f"unknown algorithm {self.algo!r}; use bc, dagger, ppo, sac or recurrentppo")


#: Observation types rendered as images (an image policy, no history stacking, no BC).
PIXEL_OBS_TYPES = ("pixels", "pixels_proprio")


def obs_kwargs(obs_type: str = "proprio", obs_size: int | None = None) -> dict[str, Any]:
    """The environment options of an observation type (none for the default ``"proprio"``).

    Pixel observations are drawn without the initial-set overlay (``render_initial_set``): it is the
    same picture in every episode, and drawing the slices of a large certified set costs far more
    than drawing the scene.
    """
    kw: dict[str, Any] = {} if obs_type == "proprio" else {"obs_type": obs_type}
    if obs_type in PIXEL_OBS_TYPES:
        kw["render_initial_set"] = False
    return kw | ({} if obs_size is None else {"obs_size": int(obs_size)})


def physics_kwargs(env_version: str) -> dict[str, Any]:
    """The physics options of environment version ``env_version`` that differ from
    :class:`~grasp_env.config.EnvConfig`'s defaults (none for ``-v0``, whose physics they are)."""
    from grasp_env import physics_of
    from grasp_env.config import EnvConfig

    default = EnvConfig()
    return {k: v for k, v in physics_of(env_version).overrides().items() if getattr(default, k) != v}


def trained_env_version(train_meta: dict[str, Any]) -> str:
    """The environment version a model was trained on, from its ``train.json`` (models trained
    before the field existed: :data:`TRAIN_ENV_VERSION`)."""
    return str((train_meta.get("spec") or {}).get("env_version", TRAIN_ENV_VERSION))


def trained_obs_kwargs(train_meta: dict[str, Any]) -> dict[str, Any]:
    """The observation options a model was trained with, from its ``train.json`` (none for models
    trained before the field existed, which saw proprio observations)."""
    spec = train_meta.get("spec") or {}
    return obs_kwargs(spec.get("obs_type", "proprio"), spec.get("obs_size"))


def env_factory(
    shape: str, certificate: Any, reward: str = "sparse", episode_steps: int = 200, **env_kwargs: Any
):
    """A function building the certificate-started training environment (``env_kwargs``: more
    :class:`~grasp_env.config.EnvConfig` fields)."""
    from grasp_env.env import SensorlessGraspEnv

    kwargs = {
        "shape": shape,
        "n_fingers": int(certificate.n_fingers),
        "finger_radius": float(certificate.finger_radius),
        "reward_mode": reward,
        "episode_steps": episode_steps,
        **env_kwargs,
    }

    def make():
        oracle = None
        if reward in ("certificate", "tracking"):
            from grasp_env.oracle import CertifierOracle

            oracle = CertifierOracle()
        return SensorlessGraspEnv(certificate=certificate, reward_oracle=oracle, **kwargs)

    return make


def rl_env_factories(spec: TrainSpec, certificate: Any):
    """(training, evaluation) environment builders of an RL ``spec``: the wrappers of its aids.

    Training: ``spec.reward`` with the residual expert, failure penalty, shaping, goal-grasp cost
    and curriculum as configured; evaluation: the sparse environment on the certified set (with the residual
    expert when ``spec.residual``), where success is judged. With ``spec.critic_obs`` training
    gives that observation and the evaluation its proprio observations padded with NaN to its size
    (:class:`~agents.learn.asymmetric.PadPrivileged`).
    """
    from agents.expert import CertifiedExpert
    from agents.learn.wrappers import (
        FailurePenalty,
        GoalGraspCost,
        GoalGraspShaping,
        ResidualExpert,
        ScaledInitialSet,
        waypoint_schedule,
    )

    kw = spec.env_kwargs
    train_kw = kw if spec.critic_obs is None else kw | obs_kwargs(spec.critic_obs)
    train_base = env_factory(spec.shape, certificate, spec.reward, spec.episode_steps, **train_kw)
    eval_base = env_factory(spec.shape, certificate, "sparse", spec.episode_steps, **kw)
    if spec.critic_obs is not None:  # the proprio evaluation padded to the critic's observation
        from agents.learn.asymmetric import PadPrivileged

        space = env_factory(spec.shape, certificate, "sparse", spec.episode_steps,
                            **train_kw)().observation_space
        proprio_base = eval_base

        def eval_base():
            return PadPrivileged(proprio_base(), space)
    goal = np.asarray(certificate.waypoints, dtype=float)[-1]

    def residual(env):
        if spec.residual > 0:
            env = ResidualExpert(env, CertifiedExpert(certificate, env.unwrapped.config), spec.residual)
        return env

    def make_train():
        env = residual(train_base())
        if spec.failure_penalty > 0 or spec.failure_penalty_per_step:
            env = FailurePenalty(env, spec.failure_penalty, spec.failure_penalty_per_step or 0.0)
        if spec.shaping > 0:
            env = GoalGraspShaping(env, goal, spec.shaping, GAMMA_SHAPING)
        if spec.goal_cost > 0:
            env = GoalGraspCost(env, goal, spec.goal_cost)
        if spec.waypoint_cost:
            schedule = waypoint_schedule(certificate, env.unwrapped.config.max_step_travel,
                                         spec.waypoint_timing or "plan")
            env = GoalGraspCost(env, schedule, spec.waypoint_cost)
        if spec.curriculum is not None or spec.init_scale != 1.0:
            env = ScaledInitialSet(env, spec.init_scale if spec.curriculum is None else spec.curriculum)
        return env

    def make_eval():
        return residual(eval_base())

    return make_train, make_eval


#: Discount of the shaping potential (the hyperparameter files' gamma).
GAMMA_SHAPING = 0.99


def imitation_configs(spec: TrainSpec) -> tuple[Any, float]:
    """The behaviour-cloning fit of a BC or DAgger ``spec`` and DAgger's β: the entry of its
    hyperparameter file (:func:`~agents.learn.hyperparams.load_imitation_hyperparams`), with the
    spec's ``history`` (when > 1), ``epochs``, ``min_updates`` (when given) and ``seed``."""
    from agents.learn.bc import BCConfig
    from agents.learn.dagger import DaggerConfig
    from agents.learn.hyperparams import load_imitation_hyperparams
    from grasp_env import ENV_ID

    kw = load_imitation_hyperparams(spec.algo, ENV_ID, spec.hyperparams)
    beta = float(kw.pop("beta", DaggerConfig.beta))
    if spec.history > 1:
        kw["history"] = spec.history
    if spec.min_updates is not None:
        kw["min_updates"] = spec.min_updates
    return BCConfig(**{**kw, "epochs": spec.epochs, "seed": spec.seed}), beta


def _demo_episodes(
    make_env, expert, n: int, seed: int, dataset: str | None, dataset_root: str | None = None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(observations, actions) episodes: the first ``n`` of Minari ``dataset``, else expert rollouts."""
    if dataset is not None:
        from agents.datasets import load_demos

        arr = load_demos(dataset, dataset_root)
        episodes = []
        for ep in np.unique(arr.episode_ids)[:n]:
            sel = np.flatnonzero(arr.episode_ids == ep)
            obs = np.concatenate([arr.observations[sel], arr.next_observations[sel[-1:]]])
            episodes.append((obs, arr.actions[sel]))
        return episodes
    from agents.learn.rollout import rollout

    env = make_env()
    eps = [rollout(env, expert, seed * 100_000 + i) for i in range(n)]
    return [(e.observations, e.actions) for e in eps]


def train_agent(
    spec: TrainSpec,
    certificate: Any,
    models_dir: str | Path,
    dataset: str | None = None,
    progress: bool = True,
    dataset_root: str | None = None,
) -> dict[str, Any]:
    """Train ``spec`` and save it; returns the summary written to ``train.json``."""
    from agents.expert import CertifiedExpert
    from agents.learn.bc import train_bc
    from agents.learn.dagger import DaggerConfig, train_dagger
    from agents.learn.policy import step_scale_of
    from agents.learn.ppo import PPOConfig, evaluate_success, train_ppo

    out = model_dir(models_dir, spec.shape, spec.name)
    out.mkdir(parents=True, exist_ok=True)
    n = int(certificate.n_fingers)
    make_env = env_factory(spec.shape, certificate, "sparse", spec.episode_steps, **spec.env_kwargs)
    t0 = time.time()
    summary: dict[str, Any] = {"agent": spec.name, "spec": asdict(spec),
                               "certificate_digest": certificate.digest()}
    if spec.algo in ("bc", "dagger"):
        env_cfg = make_env().config
        expert = CertifiedExpert(certificate, env_cfg)
        make_hold_env = env_factory(spec.shape, certificate, "sparse", spec.episode_steps,
                                    **spec.env_kwargs, success_rest_steps=DEMO_HOLD_STEPS)
        bc_cfg, beta = imitation_configs(spec)
        summary["learner"] = asdict(bc_cfg) | ({"beta": beta} if spec.algo == "dagger" else {})
        if spec.algo == "bc":
            episodes = _demo_episodes(make_hold_env, expert, spec.episodes, spec.seed, dataset,
                                      dataset_root)
            agent, losses = train_bc(episodes, n, bc_cfg, step_scale=step_scale_of(env_cfg))
            summary.update(
                env_steps=int(sum(len(a) for _, a in episodes)),
                final_loss=losses[-1],
                demonstrations=len(episodes),
                source=dataset or "expert rollouts",
            )
        else:
            per_it = max(1, spec.episodes // spec.iterations)
            agent, log = train_dagger(
                make_hold_env,
                expert,
                n,
                DaggerConfig(spec.iterations, per_it, beta, bc=bc_cfg, seed=spec.seed),
                progress,
            )
            summary.update(
                env_steps=log.env_steps,
                rollout_success=log.rollout_success,
                beta=log.beta,
                samples=log.samples[-1],
            )
        agent.save(out / "policy.pt")
        history = agent.history
        summary["wall_seconds"] = time.time() - t0
        rate, _ = evaluate_success(
            make_env(), agent, list(range(EVAL_SEED0, EVAL_SEED0 + spec.eval_episodes))
        )
        summary["final_eval_success"] = rate
    else:
        from agents.learn.hyperparams import load_hyperparams
        from agents.learn.wrappers import CurriculumCallback, ResidualAgent
        from grasp_env import ENV_ID

        hp = load_hyperparams(spec.algo, ENV_ID, spec.hyperparams)
        steps = hp.n_timesteps if spec.steps is None else spec.steps
        cfg = PPOConfig(
            hyperparams=hp,
            total_steps=steps,
            history=spec.history,
            seed=spec.seed,
            eval_every=spec.eval_freq or max(steps // EVALUATIONS, 1),
            eval_episodes=min(spec.eval_episodes, PERIODIC_EVAL_EPISODES),
            algo=spec.algo,
        )
        make_train, make_eval = rl_env_factories(spec, certificate)
        if spec.critic_obs is not None:
            cfg = replace(cfg, privileged_dims=int(make_train().observation_space.shape[-1]
                                                   - make_env().observation_space.shape[-1]))
        extra = ()
        if spec.curriculum is not None:
            extra = (
                CurriculumCallback(spec.curriculum, steps, spec.curriculum_fraction, spec.init_scale),
            )
        agent, curve, ppo_summary = train_ppo(
            make_train, n, cfg, out, progress, make_eval_env=make_eval, extra_callbacks=extra
        )
        agent.name = spec.name
        if spec.residual > 0:
            agent = ResidualAgent(agent, CertifiedExpert(certificate, make_env().config), spec.residual,
                                  spec.name)
        history = spec.history
        summary.update(ppo_summary)
        rate, _ = evaluate_success(
            make_env(), agent, list(range(EVAL_SEED0, EVAL_SEED0 + spec.eval_episodes))
        )
        summary["final_eval_success"] = rate
        if curve:
            _plot_curve(curve, out / "learning_curve.png", spec.name)
    summary["history"] = history
    summary["eval_episodes"] = spec.eval_episodes
    atomic_write(out / "train.json", json.dumps(summary, indent=1, default=float))
    return summary


def _plot_curve(curve: list[dict[str, float]], path: Path, title: str) -> None:
    """Evaluation success against environment steps, as a PNG."""
    import matplotlib.pyplot as plt

    from certifier.plotting import save as save_figure

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot([c["timesteps"] for c in curve], [c["eval_success"] for c in curve], marker="o", ms=3)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation success rate")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title(title)
    save_figure(fig, path, dpi=130)

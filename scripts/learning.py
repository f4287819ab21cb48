"""Reinforcement-learning runs on the library shapes and their report (docs/learning.md, its figure).

``python -m scripts.learning run [--variants ...] [--seeds 0 1 2] [--set KEY=VALUE ...]`` trains
every variant of :data:`VARIANTS` (the goal-grasp variant's per-shape settings come from
``hyperparams/ppo_goal_shapes.yml``; ``--set`` tries others) with ``certgrasp train``'s code path
(:func:`agents.learn.train.train_agent`) into ``OUT/models/VARIANT/seedK/``, one job at a time, and
evaluates the certified expert in each variant's evaluation environment on the same fixed-seed
episodes (``expert`` does that alone). ``diagnose`` measures why plain RL finds no success
(exploration crushes, reward scale); ``cross`` evaluates the residual models and the expert with and
without the friction perturbation; ``outcomes`` records how the plain agents' evaluation episodes
end; ``entropy`` sets SAC's entropy bonus beside the task's rewards; ``critic`` SAC's value of
stopping at the goal grasp beside what stopping earns, ``noise`` what exploration noise does there
(:mod:`scripts.learning_critic`), ``sacprobe`` whether its critic tells the stop from a push and
how often its training behaviour tries the stop (:mod:`scripts.learning_sacprobe`); ``approach``
how the goal-grasp agents arrive at the goal grasp (:mod:`scripts.learning_approach`); ``compare``
runs the goal-grasp models and the expert in the evaluation harness
(:mod:`scripts.learning_compare`). ``report`` merges
the records of ``--out`` and ``--trials`` into the archive in git (:mod:`scripts.learning_records`)
and writes the figure and the generated part of the page from the archive alone.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from agents.learn.hyperparams import HYPERPARAMS_DIR, load_shape_settings, parse_settings
from agents.learn.train import EVAL_SEED0, TrainSpec
from agents.plan_library import PLAN_CHOICES
from scripts.common import use_file_backend
from scripts.learning_records import archive_records, read_rows, write_rows

DEFAULT_OUT = Path("out/learning")
#: Settings trials (``run --set``), one run directory each, and their place in the archive.
DEFAULT_TRIALS = Path("out/trials")
TRIALS_DIR = "trials"
DOC = Path("docs/learning.md")
FIGURE = Path("docs/img/learning_curves.png")
#: Final evaluation episodes per run (fixed seeds EVAL_SEED0...).
FINAL_EPISODES = 100
SHAPE = "square"
#: Hyperparameters of the aided variants (relative to the repository root, where this script runs).
AIDED = "hyperparams/ppo_aided.yml"
RESIDUAL = "hyperparams/ppo_residual.yml"
GOAL = "hyperparams/ppo_goal.yml"
#: The goal-grasp variant's training environment: sparse reward, potential-based shaping and a
#: per-step cost towards the goal grasp, a failure penalty, 15-step episodes (the expert needs 9).
GOAL_SPEC = TrainSpec(
    "ppo",
    SHAPE,
    reward="sparse",
    shaping=1.0,
    goal_cost=0.1,
    failure_penalty=2.0,
    episode_steps=15,
    steps=300_000,
    eval_freq=25_000,
    eval_episodes=FINAL_EPISODES,
    hyperparams=GOAL,
)

#: name -> (what it is, the TrainSpec of seed 0)
VARIANTS: dict[str, tuple[str, TrainSpec]] = {
    "residual": (
        "PPO residual (scale 0.2) on the certified expert, dense reward, certified set",
        TrainSpec(
            "ppo",
            SHAPE,
            reward="dense",
            residual=0.2,
            failure_penalty=1.0,
            episode_steps=40,
            steps=20_000,
            eval_freq=4_000,
            eval_episodes=FINAL_EPISODES,
            hyperparams=RESIDUAL,
        ),
    ),
    "residual-friction": (
        "PPO residual (scale 0.3), finger friction 1.0 (contact friction 0.5; the certificate assumes 0)",
        TrainSpec(
            "ppo",
            SHAPE,
            reward="dense",
            residual=0.3,
            failure_penalty=1.0,
            episode_steps=40,
            finger_friction=1.0,
            steps=40_000,
            eval_freq=8_000,
            eval_episodes=FINAL_EPISODES,
            hyperparams=RESIDUAL,
        ),
    ),
    "ppo-curriculum": (
        "plain PPO (no expert): curriculum 0 -> certified set over half the steps, goal-grasp "
        "shaping 0.5, failure penalty 0.5",
        TrainSpec(
            "ppo",
            SHAPE,
            reward="dense",
            curriculum=0.0,
            curriculum_fraction=0.5,
            shaping=0.5,
            failure_penalty=0.5,
            episode_steps=40,
            steps=150_000,
            eval_freq=25_000,
            eval_episodes=FINAL_EPISODES,
            hyperparams=AIDED,
        ),
    ),
    "ppo-sparse-shaped": (
        "plain PPO (no expert): sparse reward (no per-step cost, so no gain from ending an episode) "
        "+ goal-grasp shaping 0.5, no failure penalty, curriculum 0 -> certified set over half the steps",
        TrainSpec(
            "ppo",
            SHAPE,
            reward="sparse",
            curriculum=0.0,
            curriculum_fraction=0.5,
            shaping=0.5,
            episode_steps=40,
            steps=100_000,
            eval_freq=10_000,
            eval_episodes=FINAL_EPISODES,
            hyperparams=AIDED,
        ),
    ),
    "sac-sparse-shaped": (
        "plain SAC (no expert, hyperparams/sac.yml): sparse reward + goal-grasp shaping 0.5, "
        "curriculum 0 -> certified set over half the steps",
        TrainSpec(
            "sac",
            SHAPE,
            reward="sparse",
            curriculum=0.0,
            curriculum_fraction=0.5,
            shaping=0.5,
            episode_steps=40,
            steps=20_000,
            eval_freq=4_000,
            eval_episodes=FINAL_EPISODES,
        ),
    ),
    "ppo-shaped": (
        "plain PPO (no expert): sparse reward + goal-grasp shaping 1.0 only, 40-step episodes, "
        "hyperparams/ppo_goal.yml (the goal-grasp variant without its goal cost, failure penalty "
        "and shorter episodes)",
        replace(GOAL_SPEC, goal_cost=0.0, failure_penalty=0.0, episode_steps=40),
    ),
    "ppo-goal": (
        "plain PPO (no expert, no demonstrations, proprio observations): sparse reward + goal-grasp "
        "shaping 1.0 + goal-grasp cost 0.1 per step + failure penalty 2, 15-step episodes, "
        "300 k steps, hyperparams/ppo_goal.yml",
        GOAL_SPEC,
    ),
    "ppo-goal-no-shaping": (
        "ablation of ppo-goal: without the potential-based shaping",
        replace(GOAL_SPEC, shaping=0.0),
    ),
    "ppo-goal-40-steps": (
        "ablation of ppo-goal: 40-step episodes",
        replace(GOAL_SPEC, episode_steps=40),
    ),
}
#: The square's goal-grasp variant at 1 M steps: the previous session's seed 0 (imported), kept apart
#: from the 300 k-step seeds of ``ppo-goal`` so that no mean mixes the two budgets.
VARIANTS["ppo-goal-1M"] = (
    "the square's goal-grasp variant at 1 M steps (the previous session's seed 0, imported; not "
    "pooled with ppo-goal's 300 k-step seeds)",
    replace(GOAL_SPEC, steps=1_000_000),
)
#: The library shapes other than the square that the goal-grasp variant runs on (``ppo-goal-SHAPE``).
GOAL_SHAPES = ("T", "rectangle", "triangle", "L", "I-beam", "hourglass", "U", "cross")
#: Per-shape settings of ``ppo-goal-SHAPE`` where the shared ones of :data:`GOAL_SPEC` fail (data,
#: measured in docs/learning.md): shape -> TrainSpec fields.
GOAL_SHAPE_SETTINGS = HYPERPARAMS_DIR / "ppo_goal_shapes.yml"


def _settings_note(settings: dict[str, Any], source: Path) -> str:
    """``", per-shape settings K V, ... (DIR/FILE)"`` for a variant's description, or "" without any."""
    if not settings:
        return ""
    listed = ", ".join(f"{k} {v}" for k, v in settings.items())
    return f", per-shape settings {listed} ({source.parent.name}/{source.name})"


def _goal_variant(shape: str, settings: dict[str, Any]) -> tuple[str, TrainSpec]:
    """The goal-grasp variant on ``shape`` (300 k steps) with its per-shape ``settings``."""
    spec = replace(GOAL_SPEC, shape=shape, steps=300_000, eval_freq=25_000, **settings)
    what = f"the goal-grasp variant on the {shape} (its largest certified set), {spec.steps // 1000} k steps"
    return what + _settings_note(settings, GOAL_SHAPE_SETTINGS), spec


_SHAPE_SETTINGS = load_shape_settings(GOAL_SHAPE_SETTINGS)
VARIANTS.update({f"ppo-goal-{shape}": _goal_variant(shape, _SHAPE_SETTINGS.get(shape, {}))
                 for shape in GOAL_SHAPES})

#: The certificate as a reward oracle (``ppo-waypoints-SHAPE``) on a shape where the goal-grasp
#: variant stays below 80 % (the I-beam, where it crushes every episode): plain PPO (no expert
#: actions, no demonstrations, proprio observations) with a per-step cost towards the certified
#: plan's reference positions at the same control step in place of the goal-grasp cost and shaping,
#: a failure penalty of 10 (with 2 it learned to crush at once, docs/learning.md); episodes a few
#: steps longer than the plan. Per-shape settings in ``hyperparams/ppo_waypoints_shapes.yml``.
WAYPOINT_SPEC = replace(GOAL_SPEC, goal_cost=0.0, shaping=0.0, waypoint_cost=0.1, failure_penalty=10.0)
WAYPOINT_SHAPES = ("I-beam",)
WAYPOINT_SHAPE_SETTINGS = HYPERPARAMS_DIR / "ppo_waypoints_shapes.yml"


def _waypoint_variant(shape: str, settings: dict[str, Any]) -> tuple[str, TrainSpec]:
    """The waypoint-cost variant on ``shape`` with its per-shape ``settings``."""
    spec = replace(WAYPOINT_SPEC, shape=shape, **settings)
    what = (f"plain PPO (no expert actions, no demonstrations, proprio observations) on the {shape} "
            f"(its largest certified set): sparse reward + a cost {spec.waypoint_cost:g} per step towards "
            f"the certified plan's reference finger positions at the same control step + failure "
            f"penalty {spec.failure_penalty:g}, {spec.episode_steps}-step episodes, "
            f"{spec.steps // 1000} k steps, {spec.hyperparams} "
            f"({WAYPOINT_SHAPE_SETTINGS.parent.name}/{WAYPOINT_SHAPE_SETTINGS.name})")
    return what, spec


_WAYPOINT_SETTINGS = load_shape_settings(WAYPOINT_SHAPE_SETTINGS)
VARIANTS.update({f"ppo-waypoints-{shape}": _waypoint_variant(shape, _WAYPOINT_SETTINGS.get(shape, {}))
                 for shape in WAYPOINT_SHAPES})

#: The asymmetric actor-critic (``ppo-asym-SHAPE``) on the shapes where the goal-grasp variant on
#: proprio stays below 80 % but its privileged ``state`` twin learns (docs/learning.md): the
#: goal-grasp variant of the shape, its settings unchanged, with a critic that also sees the object's
#: pose in training (:mod:`agents.learn.asymmetric`); the policy reads proprio only, in training and
#: at test time. Per-shape settings in ``hyperparams/ppo_asym_shapes.yml``.
ASYM_SHAPES = ("I-beam", "U")
ASYM_SHAPE_SETTINGS = HYPERPARAMS_DIR / "ppo_asym_shapes.yml"


def _asym_variant(shape: str, settings: dict[str, Any]) -> tuple[str, TrainSpec]:
    """The asymmetric actor-critic on ``shape``: its goal-grasp variant with a privileged critic."""
    spec = replace(VARIANTS[f"ppo-goal-{shape}"][1], critic_obs="state", **settings)
    what = (f"asymmetric actor-critic PPO on the {shape} (no expert, no demonstrations): the policy "
            f"reads proprio observations only, the value function in training also the object's "
            f"pose; otherwise ppo-goal-{shape}, {spec.episode_steps}-step episodes, "
            f"{spec.steps // 1000} k steps")
    return what + _settings_note(settings, ASYM_SHAPE_SETTINGS), spec


_ASYM_SETTINGS = load_shape_settings(ASYM_SHAPE_SETTINGS)
VARIANTS.update({f"ppo-asym-{shape}": _asym_variant(shape, _ASYM_SETTINGS.get(shape, {}))
                 for shape in ASYM_SHAPES})

#: SAC and RecurrentPPO on the goal-grasp task of ``ppo-goal`` (same reward wrappers, episodes and
#: evaluation), on the square and the T: ``ALGO-goal`` and ``ALGO-goal-T``. Step budgets sized to the
#: shared machine (their throughput in docs/learning.md), not to convergence.
OTHER_ALGOS: dict[str, tuple[str, int]] = {
    "sac": ("hyperparams/sac_goal.yml", 32_000),
    "recurrentppo": ("hyperparams/recurrentppo_goal.yml", 100_000),
}
OTHER_ALGO_SHAPES = ("square", "T")
#: The second, third and fourth rounds of SAC and RecurrentPPO on the same task (``NAME`` on the square,
#: ``NAME-T`` on the T): NAME -> (algorithm, hyperparameters, steps); why these settings:
#: docs/learning.md.
RETUNED_ALGOS: dict[str, tuple[str, str, int]] = {
    "sac-goal-lowent": ("sac", "hyperparams/sac_goal_lowent.yml", 100_000),
    "recurrentppo-goal-200k": ("recurrentppo", "hyperparams/recurrentppo_goal.yml", 200_000),
    "recurrentppo-goal-lowstd": ("recurrentppo", "hyperparams/recurrentppo_goal_lowstd.yml", 200_000),
    "sac-goal-norm": ("sac", "hyperparams/sac_goal_norm.yml", 50_000),
    "sac-goal-hold": ("sac", "hyperparams/sac_goal_hold.yml", 100_000),
}


def _algo_variant(algo: str, shape: str, hyperparams: str, steps: int) -> tuple[str, TrainSpec]:
    """``algo`` with ``hyperparams`` for ``steps`` on the goal-grasp task of ``ppo-goal`` on ``shape``."""
    spec = replace(GOAL_SPEC, algo=algo, shape=shape, steps=steps, eval_freq=steps // 10,
                   hyperparams=hyperparams)
    what = (f"{algo} on the goal-grasp task of ppo-goal on the {shape} (its largest certified set), "
            f"{steps // 1000} k steps, {hyperparams}")
    return what, spec


def _shape_suffix(shape: str) -> str:
    return "" if shape == SHAPE else f"-{shape}"


VARIANTS.update({f"{algo}-goal{_shape_suffix(shape)}": _algo_variant(algo, shape, *OTHER_ALGOS[algo])
                 for algo in OTHER_ALGOS for shape in OTHER_ALGO_SHAPES})
VARIANTS.update({f"{name}{_shape_suffix(shape)}": _algo_variant(algo, shape, hp, steps)
                 for name, (algo, hp, steps) in RETUNED_ALGOS.items() for shape in OTHER_ALGO_SHAPES})


#: The privileged closed-loop upper bounds of what sensing buys (``ppo-goal-OBS-SHAPE``): the
#: goal-grasp variant of the shape, its settings unchanged, on observations that show the object.
#: ``state``: proprio + the object's pose, on every shape; ``pixels``: a rendered frame of
#: :data:`PIXEL_OBS_SIZE` pixels a side beside proprio (``pixels_proprio``, SB3's
#: ``MultiInputPolicy``, :data:`PIXEL_HYPERPARAMS`) on :data:`PIXEL_SHAPES`, at
#: :data:`PIXEL_STEPS` steps (rendering makes its steps dear; docs/learning.md).
STATE_SHAPES = ("square", *GOAL_SHAPES)
PIXEL_SHAPES = ("square",)
PIXEL_OBS_SIZE = 64
PIXEL_STEPS = 80_000
PIXEL_HYPERPARAMS = "hyperparams/ppo_goal_pixels.yml"


def _privileged_variant(shape: str, obs: str) -> tuple[str, TrainSpec]:
    """The goal-grasp variant of ``shape`` on the observation ``obs`` ("state" or "pixels")."""
    proprio = "ppo-goal" if shape == "square" else f"ppo-goal-{shape}"
    base = VARIANTS[proprio][1]
    if obs == "state":
        return (f"privileged upper bound: {proprio} (the goal-grasp variant on the {shape}) on state "
                "observations (proprio + the object's x, y, cos θ, sin θ), its settings unchanged"
                ), replace(base, obs_type="state")
    spec = replace(base, obs_type="pixels_proprio", obs_size=PIXEL_OBS_SIZE, steps=PIXEL_STEPS,
                   eval_freq=PIXEL_STEPS // 10, hyperparams=PIXEL_HYPERPARAMS)
    return (f"privileged upper bound: the goal-grasp variant on the {shape} on a {PIXEL_OBS_SIZE} × "
            f"{PIXEL_OBS_SIZE} rendered frame beside proprio (pixels_proprio, {PIXEL_HYPERPARAMS}), "
            f"{PIXEL_STEPS // 1000} k steps"), spec


VARIANTS.update({f"ppo-goal-state-{shape}": _privileged_variant(shape, "state") for shape in STATE_SHAPES})
VARIANTS.update({f"ppo-goal-pixels-{shape}": _privileged_variant(shape, "pixels") for shape in PIXEL_SHAPES})


def _wilson(k: int, n: int) -> tuple[float, float]:
    from agents.metrics import wilson_interval

    return wilson_interval(k, n)


def expert_success(spec: TrainSpec, episodes: int, plan: str = "largest") -> int:
    """Successes of the certified expert in ``spec``'s evaluation environment, same seeds as the runs;
    where its certified plan needs more control steps than ``spec``'s episodes have (the goal-grasp
    variant's 15 on the longer plans), in episodes of the plan's length instead."""
    from agents.evaluate import load_certificate
    from agents.expert import CertifiedExpert
    from agents.learn.ppo import evaluate_success
    from agents.learn.train import env_factory
    from grasp_env.reference import DEFAULT_SPEED_FRACTION, timed_plan

    cert = load_certificate(spec.shape, None, plan)
    spec = replace(spec, obs_type="proprio", obs_size=None)  # the expert reads the fingers only
    env = env_factory(spec.shape, cert, "sparse", spec.episode_steps, **spec.env_kwargs)()
    waypoints = np.asarray(cert.waypoints)
    needed = timed_plan(waypoints, env.config.max_step_travel, DEFAULT_SPEED_FRACTION).n_steps
    if needed > spec.episode_steps:
        env.close()
        env = env_factory(spec.shape, cert, "sparse", needed, **spec.env_kwargs)()
    rate, _ = evaluate_success(
        env, CertifiedExpert(cert, env.config), list(range(EVAL_SEED0, EVAL_SEED0 + episodes))
    )
    return round(rate * episodes)


def run(variants: list[str], seeds: list[int], out: Path, plan: str = "largest",
        overrides: dict[str, Any] | None = None) -> None:
    """Train every (variant, seed), then evaluate the expert per variant; appends to ``OUT/runs.jsonl``.
    ``overrides`` (TrainSpec fields, e.g. from ``--set``) replace the variants' settings: a trial of
    other settings, recorded in each row."""
    from agents.evaluate import load_certificate
    from agents.learn.train import train_agent

    out.mkdir(parents=True, exist_ok=True)
    overrides = overrides or {}
    for v in variants:
        base = replace(VARIANTS[v][1], **overrides)
        cert = load_certificate(base.shape, None, plan)
        for seed in seeds:
            spec = replace(base, seed=seed)
            t0 = time.time()
            s = train_agent(spec, cert, out / "models" / v / f"seed{seed}", progress=False)
            row = {
                "variant": v,
                "seed": seed,
                "agent": spec.name,
                "env_steps": s["env_steps"],
                "train_seconds": s["wall_seconds"],
                "total_seconds": time.time() - t0,
                "final_success": s["final_eval_success"],
                "episodes": spec.eval_episodes,
                "episode_steps": spec.episode_steps,
                "certificate_digest": s["certificate_digest"],
                "env_version": spec.env_version,
                **({"overrides": overrides} if overrides else {}),
            }
            print(json.dumps(row), flush=True)
            with open(out / "runs.jsonl", "a") as fh:
                fh.write(json.dumps(row) + "\n")
        expert_row(v, base, cert, out, plan)


def expert_row(variant: str, spec: TrainSpec, cert: Any, out: Path, plan: str = "largest") -> None:
    """The certified expert on ``spec``'s final-evaluation episodes (:func:`expert_success`),
    appended to ``OUT/expert.jsonl``."""
    k = expert_success(spec, spec.eval_episodes, plan)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "expert.jsonl", "a") as fh:
        fh.write(json.dumps({"variant": variant, "successes": k, "episodes": spec.eval_episodes,
                             "certificate_digest": cert.digest()}) + "\n")


#: Exploration noise levels (std of the Gaussian action, in units of the speed limit) of ``diagnose``.
NOISE_STDS = (1.0, 0.37, 0.08, 0.0)
DIAGNOSE_EPISODES = 30
#: Radial offsets (mm, + = away from the object's centre) of the goal grasp that ``diagnose`` gives
#: the scripted straight-to-goal policy: how precisely the fingers must stop.
GOAL_OFFSETS_MM = (-0.3, -0.2, 0.0, 0.25, 0.5, 1.0)


def diagnose(episode_steps: int = 40, plan: str = "largest") -> str:
    """Why plain RL finds no success: crushes under exploration noise, the scale of the dense reward,
    the goal-grasp distance along the certified plan, and how precisely the straight-to-goal-grasp
    policy must stop (its success with the goal grasp offset radially). Returns a markdown section."""
    from agents.evaluate import load_certificate
    from agents.expert import CertifiedExpert
    from agents.learn.ppo import evaluate_success
    from agents.learn.train import env_factory

    cert = load_certificate(SHAPE, None, plan)
    env = env_factory(SHAPE, cert, "dense", episode_steps)()
    rows = [
        f"| action noise std | episodes | crushed | mean length (of {episode_steps}) | success at the end |",
        "|---|---|---|---|---|",
    ]
    noise = {}
    for std in NOISE_STDS:
        rng = np.random.default_rng(0)
        crushed, lengths, wins = 0, [], 0
        for ep in range(DIAGNOSE_EPISODES):
            env.reset(seed=ep)
            k, done, info = 0, False, {}
            while not done:
                a = np.clip(rng.normal(0.0, std, (cert.n_fingers, 2)), -1, 1).astype(np.float32)
                _, _, te, tr, info = env.step(a)
                k, done = k + 1, te or tr
            crushed += bool(info["crushed"])
            wins += bool(info["is_success"])
            lengths.append(k)
        noise[std] = (crushed, float(np.mean(lengths)))
        rows.append(f"| {std} | {DIAGNOSE_EPISODES} | {crushed} | {np.mean(lengths):.1f} | {wins} |")
    expert = CertifiedExpert(cert, env.config)
    goal = np.asarray(cert.waypoints, float)[-1]
    obs, info = env.reset(seed=0)
    costs, dists, done = (
        [info["reward_terms"]["pose_cost"]],
        [np.linalg.norm(info["fingers"] - goal, axis=1).mean()],
        False,
    )
    while not done:
        obs, r, te, tr, info = env.step(expert.act(obs))
        costs.append(info["reward_terms"]["pose_cost"])
        dists.append(np.linalg.norm(info["fingers"] - goal, axis=1).mean())
        done = te or tr
    d = 1e3 * np.array(dists)
    cfg = env.config
    sparse = env_factory(SHAPE, cert, "sparse", episode_steps)()
    seeds = list(range(EVAL_SEED0, EVAL_SEED0 + FINAL_EPISODES))
    straight, _ = evaluate_success(sparse, StraightToGoalGrasp(cert, cfg), seeds)
    offsets = ["| goal grasp offset, mm (+ = outwards) | success |", "|---|---|"]
    for mm in GOAL_OFFSETS_MM:
        rate, _ = evaluate_success(sparse, StraightToGoalGrasp(cert, cfg, 1e-3 * mm),
                                   seeds[:DIAGNOSE_EPISODES])
        offsets.append(f"| {mm:+.2f} | {round(rate * DIAGNOSE_EPISODES)}/{DIAGNOSE_EPISODES} |")
    kmax = int(np.argmax(d))
    crush1, len1 = noise[NOISE_STDS[0]]
    return DIAGNOSIS.format(
        crush="\n".join(rows),
        crushes=f"{crush1} of the {DIAGNOSE_EPISODES} exploratory episodes end in the crush guard "
        f"(mean length {len1:.1f} of {episode_steps} steps)",
        steps=episode_steps,
        expert_len=len(costs) - 1,
        cost0=costs[0],
        cost1=0.5 * 1e-3 / cfg.workspace_half_width,
        costmin=min(costs),
        funnel=(
            f"goes from {d[0]:.1f} mm to {d.max():.1f} mm (step {kmax}) before it falls to {d[-1]:.2f} mm: "
            "the funnel moves the fingers around the object, so a shaping towards the goal grasp pulls "
            "away from it early on"
            if kmax > 0
            else f"falls from {d[0]:.1f} mm to {d[-1]:.2f} mm and is never larger than at the start: on "
            "this plan a shaping towards the goal grasp points the way the certified plan goes"
        ),
        straight=round(straight * FINAL_EPISODES),
        n_final=FINAL_EPISODES,
        offsets="\n".join(offsets),
    )


def straight_outcomes(out: Path, plan: str = "largest") -> list[dict[str, Any]]:
    """:class:`StraightToGoalGrasp` on every shape of the goal-grasp variants, in its variant's
    episodes (the first :data:`DIAGNOSE_EPISODES` final-evaluation seeds): how its episodes end, the
    farthest finger's straight way in control steps at the speed limit, and the certified plan's
    control steps; beside it :class:`RouteTracking` (the per-finger routes through the plan's
    waypoints) in episodes of at least its schedule's length, without and with Gaussian action noise
    of :data:`ROUTE_NOISE_STDS` (seeded); writes ``OUT/straight.jsonl``."""
    from agents.evaluate import load_certificate
    from agents.learn.rollout import episode_ends
    from agents.learn.train import env_factory
    from grasp_env.reference import DEFAULT_SPEED_FRACTION, timed_plan

    rows = []
    for v in ("ppo-goal", *(f"ppo-goal-{shape}" for shape in GOAL_SHAPES)):
        spec = VARIANTS[v][1]
        cert = load_certificate(spec.shape, None, plan)
        env = env_factory(spec.shape, cert, "sparse", spec.episode_steps)()
        cfg = env.config
        wp = np.asarray(cert.waypoints, float)
        agent = StraightToGoalGrasp(cert, cfg)
        seeds = range(EVAL_SEED0, EVAL_SEED0 + DIAGNOSE_EPISODES)
        ends = episode_ends(env, agent, seeds)
        route = RouteTracking(cert, cfg)
        route_episode = max(spec.episode_steps, route.n_steps)
        route_env = env_factory(spec.shape, cert, "sparse", route_episode)()
        rows.append({
            "variant": v, "shape": spec.shape, "episode_steps": spec.episode_steps,
            "farthest_straight_steps": round(float(np.linalg.norm(wp[-1] - wp[0], axis=1).max()
                                                   / cfg.max_step_travel), 1),
            "plan_steps": timed_plan(wp, cfg.max_step_travel, DEFAULT_SPEED_FRACTION).n_steps,
            **ends, "episodes": DIAGNOSE_EPISODES, "certificate_digest": cert.digest(),
            "route_steps": route.n_steps, "route_episode_steps": route_episode,
            "route": episode_ends(route_env, route, seeds),
            "route_noise": [{"std": std, **episode_ends(route_env, NoisyActions(route, std, ROUTE_NOISE_SEED),
                                                        seeds)} for std in ROUTE_NOISE_STDS],
        })
    out.mkdir(parents=True, exist_ok=True)
    write_rows(out / "straight.jsonl", rows)
    return rows


def _straight_table(out: Path) -> str:
    rows = _latest(out / "straight.jsonl", "variant")
    if not rows:
        return ""
    lines = ["| shape | episode steps | farthest finger's straight way, steps | certified plan, steps "
             "| success | crushed | timed out | per-finger routes, steps (episode) | routes: success "
             "| routes: crushed | routes: timed out | routes with action noise: success, crushed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows.values():
        n = r["episodes"]
        route = r.get("route")
        routes = (f"{r['route_steps']} ({r['route_episode_steps']}) | {route['successes']}/{n} | "
                  f"{route['crushed']}/{n} | {route['timed_out']}/{n}" if route else "– | – | – | –")
        noisy = "; ".join(f"std {e['std']:g}: {e['successes']}/{n}, {e['crushed']}/{n}"
                          for e in r.get("route_noise", [])) or "–"
        lines.append(f"| {r['shape']} | {r['episode_steps']} | {r['farthest_straight_steps']:.1f} | "
                     f"{r['plan_steps']} | {r['successes']}/{n} | {r['crushed']}/{n} | "
                     f"{r['timed_out']}/{n} | {routes} | {noisy} |")
    return STRAIGHT.format(table="\n".join(lines), n=DIAGNOSE_EPISODES)


STRAIGHT = """
### The scripted straight-to-goal policy on every shape

`StraightToGoalGrasp` (every finger straight to its goal position at the speed limit, then hold; no
learning) in each goal-grasp variant's episodes, the first {n} final-evaluation episodes
(`python -m scripts.learning straight`). "Farthest finger's straight way": the largest distance
from a finger's start to its goal position in control steps at the speed limit (5 mm); "certified
plan": the expert's control steps. "Per-finger routes": `RouteTracking`, every finger along its own
route through the plan's waypoints at the expert's speed without waiting for the others
(`agents.learn.wrappers.route_schedule`, the targets of `waypoint_timing: per-finger`), in episodes
of the variant's length or the schedule's, whichever is longer (in brackets); "with action noise":
the same with seeded Gaussian noise of that std (in units of the speed limit, as PPO's exploration
noise: `log_std_init` −1 starts at 0.37) added to every action, clipped.

{table}
"""


#: Exploration-noise levels (std, units of the speed limit) at which ``straight`` runs the routes, and
#: the noise generator's seed.
ROUTE_NOISE_STDS = (0.1, 0.25)
ROUTE_NOISE_SEED = 0


class NoisyActions:
    """``agent``'s actions plus Gaussian noise of std ``std`` (units of the speed limit), clipped to
    the action box; the generator is seeded once (episodes draw in turn)."""

    def __init__(self, agent: Any, std: float, seed: int) -> None:
        """``std >= 0``."""
        if not np.isfinite(std) or std < 0:
            raise ValueError(f"noise std must be finite and >= 0, got {std}")
        self.agent, self.std, self.name = agent, float(std), f"{agent.name}+noise{std:g}"
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        """Reset the wrapped agent."""
        self.agent.reset(seed)

    def act(self, obs: Any) -> np.ndarray:
        """The wrapped action plus noise, clipped to [-1, 1]."""
        a = np.asarray(self.agent.act(obs), float)
        return np.clip(a + self.rng.normal(0.0, self.std, a.shape), -1.0, 1.0).astype(np.float32)


class RouteTracking:
    """Scripted sensorless policy: after k control steps every finger heads for its target of
    :func:`~agents.learn.wrappers.route_schedule` (its own route through the certificate's
    waypoints), at most the speed limit per step; open loop in time like the expert, but not
    synchronised at the waypoints."""

    name = "route-tracking"

    def __init__(self, cert: Any, config: Any) -> None:
        """Schedule from ``cert``, scales from the environment ``config``."""
        from agents.learn.wrappers import route_schedule

        self.schedule = route_schedule(cert, config.max_step_travel)
        self.w, self.step = config.workspace_half_width, config.max_step_travel
        self._k = 0

    @property
    def n_steps(self) -> int:
        """Control steps until every finger's target is its goal position."""
        return len(self.schedule) - 1

    def reset(self, seed: int | None = None) -> None:
        """Restart the schedule."""
        self._k = 0

    def act(self, obs: Any) -> np.ndarray:
        """Displacement towards the next target, at most one step of travel per finger."""
        n = self.schedule.shape[1]
        self._k += 1
        target = self.schedule[min(self._k, self.n_steps)]
        d = (target - np.asarray(obs[: 2 * n], float).reshape(n, 2) * self.w) / self.step
        return (d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1.0)).astype(np.float32)


class StraightToGoalGrasp:
    """Scripted sensorless policy: every finger straight to its goal position (the certificate's last
    waypoint, optionally moved ``offset`` metres radially away from the origin) at the speed limit,
    then hold. A target a proprioceptive policy can represent exactly."""

    name = "straight-to-goal-grasp"

    def __init__(self, cert: Any, config: Any, offset: float = 0.0) -> None:
        """Goal fingers from ``cert``, scales from the environment ``config``."""
        goal = np.asarray(cert.waypoints, float)[-1]
        self.goal = goal + offset * goal / np.linalg.norm(goal, axis=1, keepdims=True)
        self.w, self.step = config.workspace_half_width, config.max_step_travel

    def reset(self, seed: int | None = None) -> None:
        """Stateless."""

    def act(self, obs: Any) -> np.ndarray:
        """Displacement towards the goal grasp, at most one step of travel per finger."""
        n = len(self.goal)
        d = (self.goal - np.asarray(obs[: 2 * n], float).reshape(n, 2) * self.w) / self.step
        return (d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1.0)).astype(np.float32)


DIAGNOSIS = """
## Why plain RL finds no success (measured on the square, {steps}-step episodes)

Random Gaussian actions (units of the speed limit, 5 mm per step), {n} episodes from the certified
set started at the certificate's first waypoints:

{crush}

* **Exploration ends in crushes.** The certificate's fingers start a few millimetres from the
  object; the crush guard ends an episode as soon as the fingers pinch it. At SB3's default noise
  (std 1) {crushes}, and none succeeds.
* **The dense reward pays for crushing.** Its per-step reward is a negative pose cost, so a
  shorter episode is a better one while success is never seen (a first curriculum run without a
  failure penalty, whose shaping potential was 0 at termination, learned to crush the object within
  the first steps; that pilot is not part of this script). `FailurePenalty` removes the incentive.
* **The dense reward barely distinguishes the start from the goal.** The pose cost of the first
  state of the expert's episode is {cost0:.4f} per step; 1 mm of translation error costs
  {cost1:.4f}; the expert's best state costs {costmin:.5f}. The +1 of the success test is the only
  strong signal, and it needs the object within 1 mm / 0.03 rad *and* immobilised by the fingers.
* **The goal grasp along the certified plan.** Along the expert's episode ({expert_len} steps) the
  mean distance of the fingers to their goal positions {funnel}.
* **Yet the goal grasp alone suffices on the square.** A scripted sensorless policy that moves
  every finger straight to its goal position and holds (`StraightToGoalGrasp`) succeeds in
  {straight}/{n_final} episodes of the certified set (the final-evaluation seeds below): the
  target is a simple function of the proprioceptive observation.
* **It must stop precisely.** The same policy with every finger's goal moved radially by an offset
  (the first {n} of those episodes):

{offsets}
""".replace("{n}", str(DIAGNOSE_EPISODES))


#: Evaluation conditions of ``cross``: name -> environment options.
CONDITIONS = {"nominal": {}, "finger friction 1.0": {"finger_friction": 1.0}}


def cross(out: Path, variants: tuple[str, ...] = ("residual", "residual-friction"),
          plan: str = "largest") -> None:
    """Every residual model (and the expert) in every condition of :data:`CONDITIONS`, the same
    fixed-seed episodes; writes ``OUT/cross.jsonl``."""
    from agents.evaluate import load_certificate
    from agents.expert import CertifiedExpert
    from agents.learn.ppo import SB3Agent, evaluate_success
    from agents.learn.train import env_factory
    from agents.learn.wrappers import ResidualAgent

    cert = load_certificate(SHAPE, None, plan)
    seeds = list(range(EVAL_SEED0, EVAL_SEED0 + FINAL_EPISODES))
    rows = []
    for cond, kw in CONDITIONS.items():
        env = env_factory(SHAPE, cert, "sparse", VARIANTS["residual"][1].episode_steps, **kw)()
        expert = CertifiedExpert(cert, env.config)
        rate, _ = evaluate_success(env, expert, seeds)
        rows.append(
            {
                "agent": "expert",
                "condition": cond,
                "successes": round(rate * len(seeds)),
                "episodes": len(seeds),
                "seeds": 0,
            }
        )
        for v in variants:
            _, spec = VARIANTS[v]
            wins, n, k = 0, 0, 0
            for model in sorted((out / "models" / v).glob(f"seed*/{SHAPE}/{spec.name}/model.zip")):
                policy = SB3Agent.load(model, int(cert.n_fingers), 1)
                rate, _ = evaluate_success(env, ResidualAgent(policy, expert, spec.residual), seeds)
                wins, n, k = wins + round(rate * len(seeds)), n + len(seeds), k + 1
            if k:
                rows.append({"agent": v, "condition": cond, "successes": wins, "episodes": n, "seeds": k})
    write_rows(out / "cross.jsonl", rows)
    for r in rows:
        print(json.dumps(r))


#: Variants trained without the expert (their outcome is summarised by :func:`plain_outcomes`).
PLAIN = ("ppo-curriculum", "ppo-sparse-shaped", "sac-sparse-shaped", "ppo-shaped", "ppo-goal",
         "ppo-goal-1M", "ppo-goal-no-shaping", "ppo-goal-40-steps",
         *(f"ppo-goal-{shape}" for shape in GOAL_SHAPES),
         *(f"ppo-waypoints-{shape}" for shape in WAYPOINT_SHAPES),
         *(f"ppo-asym-{shape}" for shape in ASYM_SHAPES),
         *(v for v in VARIANTS if v.split("-goal")[0] in OTHER_ALGOS),
         *(v for v in VARIANTS if v.startswith(("ppo-goal-state-", "ppo-goal-pixels-"))))


#: The variants ``physics`` evaluates by default: the goal-grasp PPO variants on proprio observations.
PHYSICS_DEFAULT = ("ppo-goal", "ppo-goal-1M", *(f"ppo-goal-{shape}" for shape in GOAL_SHAPES))


#: Stochastic-policy samples per observation of ``entropy`` (its estimate of -log pi).
ENTROPY_SAMPLES = 256
#: Episodes (the first final-evaluation seeds) over which ``entropy`` measures the per-step rewards.
ENTROPY_EPISODES = 10


#: The SAC variants on the square's goal-grasp task (``entropy`` and ``critic`` read their models).
SAC_GOAL = ("sac-goal", *(n for n, (algo, _, _) in RETUNED_ALGOS.items() if algo == "sac"))


def _sac_alpha(model: Any) -> float:
    """The entropy coefficient of an SB3 SAC model as it stands (learned or fixed)."""
    if model.log_ent_coef is not None:
        return float(model.log_ent_coef.detach().exp().item())
    return float(model.ent_coef_tensor.item())


def _neg_log_prob(model: Any, observations: list[np.ndarray]) -> float:
    """Mean -log pi (nats) of ``ENTROPY_SAMPLES`` stochastic actions per observation of ``model``'s actor."""
    import torch

    x = torch.as_tensor(np.repeat(np.asarray(observations, np.float32), ENTROPY_SAMPLES, axis=0))
    with torch.no_grad():
        _, log_prob = model.actor.action_log_prob(x)
    return float(-log_prob.mean())


def _episodes(env: Any, agent: Any, seeds: list[int]) -> tuple[list[np.ndarray], list[float]]:
    """The observations ``agent`` acted on and the rewards of ``env`` over episodes reset with ``seeds``."""
    from agents.learn.rollout import rollout

    episodes = [rollout(env, agent, s) for s in seeds]
    return ([o for e in episodes for o in e.observations[:-1]],
            [float(r) for e in episodes for r in e.rewards])


class HoldStill:
    """Scripted policy: every finger stays where it is (the zero action)."""

    name = "hold-still"

    def __init__(self, n_fingers: int) -> None:
        """Actions for ``n_fingers`` fingers."""
        self.n = int(n_fingers)

    def reset(self, seed: int | None = None) -> None:
        """Stateless."""

    def act(self, obs: Any) -> np.ndarray:
        """The zero displacement."""
        return np.zeros((self.n, 2), np.float32)


def sac_entropy(out: Path, plan: str = "largest") -> list[dict[str, Any]]:
    """SAC's entropy bonus against the task's rewards, per SAC variant on the square: the entropy
    coefficient and -log pi (the bonus per step of SAC's soft return is their product) of the
    untrained model (seed 0) at the first observations of the final-evaluation episodes, and of every
    trained model in ``OUT/models`` along its deterministic episodes; beside them the per-step training
    reward of the straight-to-goal policy and of holding still. Writes ``OUT/entropy.jsonl``."""
    from agents.evaluate import load_certificate
    from agents.learn import single_threaded_torch
    from agents.learn.hyperparams import load_hyperparams
    from agents.learn.ppo import PPOConfig, SB3Agent, model_class, sb3_policy
    from agents.learn.train import rl_env_factories
    from grasp_env import ENV_ID

    single_threaded_torch()
    seeds = list(range(EVAL_SEED0, EVAL_SEED0 + ENTROPY_EPISODES))
    rows = []
    for v in SAC_GOAL:
        spec = VARIANTS[v][1]
        cert = load_certificate(spec.shape, None, plan)
        env = rl_env_factories(spec, cert)[0]()
        cfg = env.unwrapped.config

        _, straight = _episodes(env, StraightToGoalGrasp(cert, cfg), seeds)
        _, still = _episodes(env, HoldStill(int(cert.n_fingers)), seeds)
        scale = {"reward_straight": round(float(np.mean(straight)), 3),
                 "reward_still": round(float(np.mean(still)), 3)}
        hp = load_hyperparams("sac", ENV_ID, spec.hyperparams)
        # the untrained actor reads raw observations (a fresh VecNormalize passes them unchanged), a
        # trained one what its VecNormalize statistics make of them
        policy, policy_kwargs = sb3_policy(PPOConfig(hp, algo="sac"))
        untrained = model_class("sac", hp)(policy, env, seed=0, device="cpu",
                                      policy_kwargs=policy_kwargs or None, **hp.algo_kwargs)
        first = [env.reset(seed=s)[0] for s in seeds]
        models = [("untrained", untrained, first)]
        for path in sorted((out / "models" / v).glob(f"seed*/{spec.shape}/{spec.name}/model.zip")):
            agent = SB3Agent.load(path, int(cert.n_fingers), 1, v, "sac")
            seen = _episodes(env, agent, seeds)[0]
            if agent.normalizer is not None:
                seen = [agent.normalizer.normalize_obs(o) for o in seen]
            models.append((path.parts[-4], agent.model, seen))
        for name, model, observations in models:
            alpha, nlp = _sac_alpha(model), _neg_log_prob(model, observations)
            rows.append({"variant": v, "model": name, "ent_coef": round(alpha, 4),
                         "neg_log_prob": round(nlp, 2), "bonus": round(alpha * nlp, 3), **scale,
                         "certificate_digest": cert.digest()})
    write_rows(out / "entropy.jsonl", rows)
    return rows


def _entropy_table(out: Path) -> str:
    rows = read_rows(out / "entropy.jsonl")
    if not rows:
        return ""
    lines = ["| variant | model | entropy coefficient | −log π, nats per step | entropy bonus per step "
             "| training reward per step: straight-to-goal policy | holding still |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['variant']} | {r['model']} | {r['ent_coef']:g} | {r['neg_log_prob']:.2f} | "
              f"{r['bonus']:.3f} | {r['reward_straight']:.3f} | {r['reward_still']:.3f} |" for r in rows]
    return ENTROPY.format(table="\n".join(lines), n=ENTROPY_EPISODES, k=ENTROPY_SAMPLES)


ENTROPY = """
### SAC's entropy bonus against the task's rewards

`python -m scripts.learning entropy`: per SAC variant on the square, the entropy coefficient α and
−log π of its stochastic policy ({k} samples per observation; SAC's soft return adds α · (−log π)
per step), untrained (seed 0, at the first observation of the first {n} final-evaluation episodes)
and for every trained model (along its deterministic episodes of those seeds), beside the mean
per-step training reward (the goal-grasp task's wrappers) of the scripted straight-to-goal policy
and of holding still, on the same episodes.

{table}
"""


def plain_outcomes(out: Path, plan: str = "largest") -> None:
    """Where the plain RL agents' episodes end: per model, over the final-evaluation episodes, the
    median distance of each finger to its goal position, the median object error, and how the
    episodes end (success, crush guard, time-out without success, other termination: the object
    left the workspace); writes ``OUT/plain.jsonl``."""
    from agents.evaluate import load_certificate
    from agents.learn.ppo import SB3Agent
    from agents.learn.rollout import rollout
    from agents.learn.train import env_factory, physics_kwargs, trained_env_version, trained_obs_kwargs

    rows = []
    for v in PLAIN:
        _, spec = VARIANTS[v]
        cert = load_certificate(spec.shape, None, plan)
        goal = np.asarray(cert.waypoints, float)[-1]
        # every agent of the variant's run directories: a --set trial may train another agent name
        for model in sorted((out / "models" / v).glob(f"seed*/{spec.shape}/*/model.zip")):
            # the episode length the model was trained with (a --set trial may differ from VARIANTS)
            meta = json.loads((model.parent / "train.json").read_text())
            # on the observations and the physics the model was trained with
            env = env_factory(spec.shape, cert, "sparse", int(meta["spec"]["episode_steps"]),
                              **trained_obs_kwargs(meta),
                              **physics_kwargs(trained_env_version(meta)))()
            agent = SB3Agent.load(model, int(cert.n_fingers), 1, v, spec.algo)
            dist, err = [], []
            ends = {"successes": 0, "success_at_limit": 0, "crushed": 0, "timed_out": 0, "escaped": 0}
            for s in range(EVAL_SEED0, EVAL_SEED0 + FINAL_EPISODES):
                ep = rollout(env, agent, s)
                dist.append(np.linalg.norm(np.asarray(ep.final_info["fingers"]) - goal, axis=1))
                err.append(ep.final_info["translation_error"])
                ends[ep.end] += 1
                ends["success_at_limit"] += bool(ep.success and not ep.terminated)
            rows.append(
                {
                    "variant": v,
                    "seed": int(model.parts[-4][4:]),
                    "finger_goal_mm": [round(1e3 * float(x), 2) for x in np.median(dist, axis=0)],
                    "object_error_mm": round(1e3 * float(np.median(err)), 2),
                    **ends,
                    "episodes": FINAL_EPISODES,
                }
            )
    write_rows(out / "plain.jsonl", rows)
    for r in rows:
        print(json.dumps(r))


def _plain_table(out: Path) -> str:
    rows = read_rows(out / "plain.jsonl")
    if not rows:
        return ""
    lines = [
        "| variant | seed | final distance of each finger to its goal position, median mm "
        "| object error median mm | success | of which at the step limit | crushed "
        "| timed out without success |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        d = ", ".join(f"{x:.2f}" for x in r["finger_goal_mm"])
        n = r["episodes"]
        timed = f"{r['timed_out']}/{n}" if "timed_out" in r else "–"
        limit = f"{r['success_at_limit']}/{n}" if "success_at_limit" in r else "–"
        lines.append(
            f"| {r['variant']} | {r['seed']}{' ' + NOTE_MARK if r.get('note') else ''} | {d} | "
            f"{r['object_error_mm']:.2f} | {r['successes']}/{n} | {limit} | {r['crushed']}/{n} | {timed} |"
        )
    notes = sorted({r.get("note") for r in rows} - {None})
    if notes:
        lines.append("\n" + NOTE_MARK + " " + "; ".join(notes) + ".")
    return PLAIN_TEXT.format(table="\n".join(lines), n=FINAL_EPISODES)


PLAIN_TEXT = """
### Where the plain RL agents' episodes end

The final models of the variants trained without the expert, on the {n} final-evaluation
episodes (`python -m scripts.learning outcomes`). "At the step limit": successes judged at the
episode's last step while the hand was still moving (the environment ends an episode on success
only once the hand is at rest; at the time limit it judges the state as it is).

{table}
"""


def _privileged_table(out: Path) -> str:
    """Per shape with a privileged run: the proprio goal-grasp variant beside its state (and pixels)
    upper bound, pooled success over seeds and how seed 0's final-evaluation episodes end."""
    runs, plain = _latest(out / "runs.jsonl", "run"), _latest(out / "plain.jsonl", "run")
    lines = ["| shape | observation | variant | seeds | success pooled [95% Wilson] | seed 0: crushed "
             "| seed 0: timed out | seed 0: object error median mm | seed 0: fingers' goal distance "
             "median mm |", "|---|---|---|---|---|---|---|---|---|"]
    for shape in STATE_SHAPES:
        privileged = [f"ppo-goal-{obs}-{shape}" for obs in ("state", "pixels")] + (
            [f"ppo-asym-{shape}"] if shape in ASYM_SHAPES else [])
        if not any(r["variant"] in privileged for r in runs.values()):
            continue
        for v in ("ppo-goal" if shape == "square" else f"ppo-goal-{shape}", *privileged):
            rows = [r for r in runs.values() if r["variant"] == v]
            if not rows:
                continue
            wins = sum(round(r["final_success"] * r["episodes"]) for r in rows)
            n = sum(r["episodes"] for r in rows)
            lo, hi = _wilson(wins, n)
            end = plain.get(f"{v}/0")
            ends = ("–",) * 4 if end is None else (
                f"{end['crushed']}/{end['episodes']}",
                f"{end['timed_out']}/{end['episodes']}" if "timed_out" in end else "–",
                f"{end['object_error_mm']:.2f}", ", ".join(f"{x:.2f}" for x in end["finger_goal_mm"]))
            spec = VARIANTS[v][1]
            obs = spec.obs_type + (f" (critic: {spec.critic_obs})" if spec.critic_obs else "")
            lines.append(f"| {shape} | {obs} | {v} | {len(rows)} | {wins}/{n} = {100 * wins / n:.0f}% "
                         f"[{100 * lo:.0f}, {100 * hi:.0f}] | " + " | ".join(ends) + " |")
    if len(lines) == 2:
        return ""
    return PRIVILEGED.format(table="\n".join(lines), n=FINAL_EPISODES)


PRIVILEGED = """
### Privileged observations: what sensing buys

The goal-grasp variant of each shape (proprio observations, sensorless) beside the same settings
on observations that show the object (`ppo-goal-state-SHAPE`: proprio + the object's x, y, cos θ,
sin θ; `ppo-goal-pixels-SHAPE`: a rendered frame beside proprio, its own budget; `ppo-asym-SHAPE`:
the asymmetric actor-critic, whose policy reads proprio only, in training and at test time, while
its value function sees the state in training), on the same {n}
final-evaluation episodes per seed; how the episodes end and the median final errors of seed 0
from `python -m scripts.learning outcomes` ("Where the plain RL agents' episodes end").

{table}
"""


def _cross_table(out: Path) -> str:
    rows = read_rows(out / "cross.jsonl")
    if not rows:
        return ""
    conds = list(dict.fromkeys(r["condition"] for r in rows))
    agents = list(dict.fromkeys(r["agent"] for r in rows))
    lines = [
        "| trained as | seeds | " + " | ".join(f"evaluated: {c}" for c in conds) + " |",
        "|---|---|" + "---|" * len(conds),
    ]
    for a in agents:
        cells, seeds = [], 0
        for c in conds:
            r = next((r for r in rows if r["agent"] == a and r["condition"] == c), None)
            if r is None:
                cells.append("–")
                continue
            seeds = r["seeds"]
            lo, hi = _wilson(r["successes"], r["episodes"])
            cells.append(
                f"{r['successes']}/{r['episodes']} = {100 * r['successes'] / r['episodes']:.0f}% "
                f"[{100 * lo:.0f}, {100 * hi:.0f}]"
            )
        lines.append(f"| {a} | {seeds or '–'} | " + " | ".join(cells) + " |")
    return CROSS.format(table="\n".join(lines), n=FINAL_EPISODES)


CROSS = """
### Residual RL under a perturbation the certificate does not cover

The final models of both residual variants (all seeds pooled) and the certified expert, each in
both conditions, on the same {n} fixed-seed episodes of the certified set per seed
(`python -m scripts.learning cross`). Finger friction 1.0 with the object's 0.5 gives contacts a
friction coefficient of 0.5; the certificates assume frictionless fingers.

{table}
"""


def _latest(path: Path, key: str) -> dict[str, dict]:
    rows: dict[str, dict] = {}
    for r in read_rows(path):
        rows[r[key] if key == "variant" else f"{r['variant']}/{r['seed']}"] = r
    return rows


def curves(out: Path, variant: str) -> tuple[np.ndarray, np.ndarray] | None:
    """Evaluation timesteps and success per seed (seeds x evaluations) from the EvalCallback logs."""
    runs = sorted((out / "models" / variant).glob(f"seed*/{VARIANTS[variant][1].shape}/*/evaluations.npz"))
    if not runs:
        return None
    data = [np.load(p) for p in runs]
    n = min(len(d["timesteps"]) for d in data)
    return data[0]["timesteps"][:n], np.stack([d["successes"][:n].mean(axis=1) for d in data])


def _panels(out: Path) -> list[tuple[str, str, Path]]:
    """(title, variant, run directory) of the figure's panels: every variant with curves in ``out``,
    then every variant of a settings trial (``out/trials/TAG``) with curves of two seeds or more."""
    panels = []
    for v in VARIANTS:
        if curves(out, v) is not None:
            shape = VARIANTS[v][1].shape
            panels.append((v if v.endswith(shape) else f"{v} ({shape})", v, out))
    for d in sorted(p for p in (out / TRIALS_DIR).glob("*") if (p / "models").is_dir()):
        for v in VARIANTS:
            c = curves(d, v)
            if c is not None and len(c[1]) >= 2:
                panels.append((f"{v}, trial {d.name}", v, d))
    return panels


#: Resolution of the learning-curve figure: its panels grow with the variants and trials, and the
#: docs' pictures stay under 1 MB (tests/test_demo.py).
FIGURE_DPI = 90


def plot(out: Path, path: Path) -> None:
    """Mean evaluation success over seeds with a 95 % t-interval band, one panel per variant (and per
    settings trial of several seeds, :func:`_panels`)."""
    import matplotlib.pyplot as plt
    from scipy import stats

    panels = _panels(out)
    cols = min(3, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, (title, v, d) in zip(axes.flat, panels, strict=False):
        experts = _latest(d / "expert.jsonl", "variant")
        t, s = curves(d, v)
        m = s.mean(axis=0)
        if len(s) > 1:
            h = stats.t.ppf(0.975, len(s) - 1) * s.std(axis=0, ddof=1) / math.sqrt(len(s))
            ax.fill_between(
                t, np.clip(m - h, 0, 1), np.clip(m + h, 0, 1), alpha=0.25, label="95% CI of the mean"
            )
        for row in s:
            ax.plot(t, row, color="grey", lw=0.6, alpha=0.6)
        ax.plot(t, m, marker="o", ms=3, label=f"mean of {len(s)} seeds")
        if v in experts:
            e = experts[v]
            ax.axhline(
                e["successes"] / e["episodes"],
                color="k",
                ls="--",
                lw=0.8,
                label=f"certified expert ({e['episodes']} episodes)",
            )
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("environment steps")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(3, 3))
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    for row in axes:
        row[0].set_ylabel("success (20 fixed-seed episodes)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=FIGURE_DPI)
    plt.close(fig)
    tmp.replace(path)


#: The physics version of the run records written before ``runs.jsonl`` recorded it: every one of
#: them trained and was evaluated on ``-v0`` (``TrainSpec``'s only version then).
RECORDED_ENV_VERSION = "v0"


def shipped_digests(plan: str = "largest") -> dict[str, str]:
    """shape -> the content hash of its shipped ``plan`` certificate, for every shape of :data:`VARIANTS`."""
    from agents.evaluate import load_certificate

    shapes = sorted({spec.shape for _, spec in VARIANTS.values()})
    return {shape: load_certificate(shape, None, plan).digest() for shape in shapes}


def older_plan(row: dict[str, Any], shipped: dict[str, str] | None, shape: str | None = None) -> bool:
    """Whether ``row`` records a certificate digest other than its shape's in ``shipped`` (a run on an
    earlier plan of that shape; False without ``shipped`` or a recorded digest)."""
    if shipped is None or not row.get("certificate_digest"):
        return False
    shape = shape or row.get("shape") or VARIANTS[row["variant"]][1].shape
    return shape in shipped and row["certificate_digest"] != shipped[shape]


def results_tables(out: Path, shipped: dict[str, str] | None = None) -> tuple[str, str]:
    """(pooled, per-run) markdown tables of ``OUT/runs.jsonl`` and ``OUT/expert.jsonl``, in the
    order of :data:`VARIANTS` (the latest row of each variant and seed), with the physics version
    each run trained and was evaluated on. With ``shipped`` (:func:`shipped_digests`) a run on
    another certificate than its shape's shipped one is marked in the per-run table and pooled on
    a row of its own, labelled as measured on an older plan."""
    runs, experts = _latest(out / "runs.jsonl", "run"), _latest(out / "expert.jsonl", "variant")
    lines = [
        "| variant | seed | agent | env steps | train wall s | success [95% Wilson] "
        "| expert, same episodes | certificate | physics |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    pooled = [
        "| variant | seeds | success pooled [95% Wilson] | mean over seeds | expert [95% Wilson] | physics |",
        "|---|---|---|---|---|---|",
    ]
    for v in VARIANTS:
        rows = [r for k, r in sorted(runs.items()) if r["variant"] == v]
        if not rows:
            continue
        e = experts.get(v)
        etxt = "–"
        if e:
            lo, hi = _wilson(e["successes"], e["episodes"])
            etxt = f"{e['successes']}/{e['episodes']} [{100 * lo:.0f}, {100 * hi:.0f}]"
            if older_plan(e, shipped, VARIANTS[v][1].shape):
                etxt += " (older plan)"
        groups: dict[tuple[str, str], list[dict]] = {}
        for r in rows:
            k = round(r["final_success"] * r["episodes"])
            lo, hi = _wilson(k, r["episodes"])
            digest = r.get("certificate_digest")
            older = older_plan(r, shipped)
            physics = r.get("env_version", RECORDED_ENV_VERSION)
            label = f"{v} (older plan `{digest[:12]}`)" if older else v
            groups.setdefault((label, physics), []).append(r)
            lines.append(
                f"| {v} | {r['seed']}{' ' + NOTE_MARK if r.get('note') else ''} | {r['agent']} | "
                f"{r['env_steps']} | {r['train_seconds']:.0f} | "
                f"{k}/{r['episodes']} [{100 * lo:.0f}, {100 * hi:.0f}] | {etxt} | "
                f"{'`' + digest[:12] + '`' if digest else '–'}{' (older plan)' if older else ''} | "
                f"{physics} |"
            )
        for (label, physics), group in groups.items():
            wins = sum(round(r["final_success"] * r["episodes"]) for r in group)
            n = sum(r["episodes"] for r in group)
            lo, hi = _wilson(wins, n)
            mean = np.mean([r["final_success"] for r in group])
            pooled.append(
                f"| {label} | {len(group)} | {wins}/{n} = {100 * wins / n:.0f}% [{100 * lo:.0f}, "
                f"{100 * hi:.0f}] | {100 * mean:.0f}% | {etxt} | {physics} |"
            )
    notes = sorted({r["note"] for r in runs.values() if r.get("note")})
    if notes:
        lines.append("\n" + NOTE_MARK + " " + "; ".join(notes) + ".")
    return "\n".join(pooled), "\n".join(lines)


#: Marks the runs whose row carries a ``note`` (how the record came about).
NOTE_MARK = "†"


#: Rows of the tables this report generated from the runs on the square's MIP plan (their training
#: logs were not kept) and the figure drawn from them; :func:`report` appends them as they are.
MIP_ARCHIVE = Path("docs/data/learning_mip")
#: The records of the runs on the largest certified sets (:mod:`scripts.learning_records`): the
#: report writes the page from them.
ARCHIVE = Path("docs/data/learning_largest")
MIP_FIGURE = Path("docs/img/learning_curves_mip.png")


def _relative(path: Path, doc: Path) -> Path:
    return path.relative_to(doc.parent) if path.is_relative_to(doc.parent) else path


def archived_section(archive: Path, doc: Path) -> str:
    """The earlier runs' section from ``archive`` (``runs.jsonl``, ``expert.jsonl``, ``cross.jsonl``,
    ``plain.jsonl``, ``diagnosis.md``), or "" when it holds no runs."""
    if not (archive / "runs.jsonl").is_file():
        return ""
    pooled, table = results_tables(archive)
    diag = (archive / "diagnosis.md").read_text() if (archive / "diagnosis.md").is_file() else ""
    return ARCHIVED.format(
        archive=archive.as_posix(),
        pooled=pooled,
        table=table,
        diag=diag.replace("\n## ", "\n### ").strip(),
        cross=_cross_table(archive).replace("\n### ", "\n#### ") + _plain_table(archive).replace(
            "\n### ", "\n#### "),
        figure=_relative(MIP_FIGURE, doc).as_posix(),
    )


ARCHIVED = """
## Earlier runs on the square's MIP plan

Before the default plan became the square's largest certified set, every variant ran on its MIP
plan (`--plan mip`: a smaller certified set whose funnel moves the fingers around the object).
Those training logs were not kept: `{archive}/` holds the rows of the tables this report
generated from them (transcribed from docs/learning.md at commit a1d56ee) and the diagnosis of
`python -m scripts.learning diagnose --plan mip --out {archive}` (re-run with today's script;
its measurements are those of then, plus the goal-offset test); the figure is the one drawn from
those logs.

{diag}

Pooled over seeds (40-step episodes):

{pooled}

Per run:

{table}
{cross}

![learning curves, MIP plan]({figure})
"""


def trials_section(trials: Path) -> str:
    """The table of the settings trials archived under ``trials/TAG/`` (each a run directory of
    ``run --set ...``: its ``runs.jsonl`` and, from ``outcomes``, its ``plain.jsonl``), or ""."""
    lines, pooled = [], {}
    for d in sorted(p for p in trials.glob("*") if (p / "runs.jsonl").is_file()):
        ends = _latest(d / "plain.jsonl", "run")
        for key, r in sorted(_latest(d / "runs.jsonl", "run").items()):
            n = r["episodes"]
            e = ends.get(key)
            settings = ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                                 for k, v in (r.get("overrides") or {}).items()) or "the shared ones"
            pooled.setdefault((d.name, r["variant"], settings), []).append(
                (r["seed"], round(r["final_success"] * n), n))
            how = "–"
            if e is not None:
                how = (f"{e['crushed']} crushed, {e['timed_out']} timed out, "
                       f"{e.get('success_at_limit', 0)} of the successes at the step limit; fingers "
                       + ", ".join(f"{x:.2f}" for x in e["finger_goal_mm"]) + " mm from their goal")
            lines.append(f"| {d.name} | {r['variant']} | {settings} | {r['seed']} | {r['env_steps']} | "
                         f"{round(r['final_success'] * n)}/{n} | {how} |")
    if not lines:
        return ""
    head = ["| trial | variant | settings (replacing the variant's) | seed | env steps | success "
            "| how the episodes end (median finger distances) |", "|---|---|---|---|---|---|---|"]
    pooled_lines = ["| trial | variant | settings (replacing the variant's) | seeds | per seed "
                    "| success pooled [95% Wilson] |", "|---|---|---|---|---|---|"]
    for (tag, v, settings), runs in pooled.items():
        if len(runs) < 2:
            continue
        k, n = sum(r[1] for r in runs), sum(r[2] for r in runs)
        lo, hi = _wilson(k, n)
        per_seed = ", ".join(f"{kk}/{nn}" for _, kk, nn in sorted(runs))
        pooled_lines.append(f"| {tag} | {v} | {settings} | {len(runs)} | {per_seed} | "
                            f"{k}/{n} = {100 * k / n:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}] |")
    pooled_table = ("\n\nPooled over the seeds of the trials run on several seeds:\n\n"
                    + "\n".join(pooled_lines)) if len(pooled_lines) > 2 else ""
    return TRIALS.format(table="\n".join(head + lines) + pooled_table, archive=trials.as_posix(),
                         n=FINAL_EPISODES)


TRIALS = """
### Per-shape settings tried

Runs of `python -m scripts.learning run --variants VARIANT --seeds 0 --set KEY=VALUE ...
--out out/trials/TAG` (then `outcomes --out out/trials/TAG`), on the same {n} final-evaluation
episodes, archived in `{archive}/TAG/` (most of them `ppo-goal-SHAPE`; `rppo-300k` is RecurrentPPO's
longer budget, `hg-1M` and `U-1M` the hourglass's and the U's goal-grasp variants at 1 M steps,
`ibwp-rem` another failure penalty of `ppo-waypoints-I-beam`, `Uasym-std02` a smaller initial
noise for `ppo-asym-U` and the other `Uasym-*` its failure penalty per remaining step and the
per-finger waypoint cost (`waypoint_timing per-finger`), `rppo-std02` and the `sac-*` trials the
third round of RecurrentPPO and SAC, `sac-hold01` the fourth round's SAC with holds in its exploration
(run at the variant's 100 k steps), `sac-utd1`, `sac-pow3` and `sac-pow3e3g2` the fifth round's SAC
(one gradient step per environment step, a power-law action scale; the variant `sac-goal-hold` with
their own zoo files and 50 k steps), `v1-ppo-goal` and `v1-ppo-goal-T` the square's and the T's
goal-grasp variants trained on the `-v1` physics (`--set env_version=v1`), `cross-std16` the cross's
goal-grasp variant with less initial exploration noise (`hyperparams/ppo_goal_lowstd.yml`,
`log_std_init` −1.6 for −1; its setting since), `cross-shared` the cross's three runs with the
shared settings, the variant's records until then, a trial's own zoo file
archived beside it as `hyperparams.yml`
and resolved in its `train.json`); the chosen per-shape settings are in
`hyperparams/ppo_goal_shapes.yml` and their runs in the tables above.

{table}
"""


def report(out: Path, doc: Path, figure: Path, archive: Path | None = MIP_ARCHIVE) -> str:
    """The generated part of docs/learning.md from ``OUT/runs.jsonl`` and ``OUT/expert.jsonl`` (and
    the other logs of ``OUT``), the figure, and the archived runs of ``archive``."""
    shipped = shipped_digests()
    pooled, table = results_tables(out, shipped)
    plot(out, figure)
    specs = "\n".join(
        f"* `{v}`: {what}. `{json.dumps({k: x for k, x in asdict(s).items() if x is not None})}`"
        for v, (what, s) in VARIANTS.items()
    )
    diag = (out / "diagnosis.md").read_text() if (out / "diagnosis.md").is_file() else ""
    from scripts.learning_approach import APPROACH_FILE, approach_table
    from scripts.learning_compare import COMPARE_FILE, compare_section
    from scripts.learning_critic import CRITIC_FILE, NOISE_FILE, critic_table, noise_table
    from scripts.learning_physics import PHYSICS_FILE, physics_table
    from scripts.learning_records import RECORD_KEYS, merge_rows
    from scripts.learning_sacprobe import PROBE_FILE, probe_table

    compared = [r | {"shape": f"{r['shape']} (older plan `{r['certificate_digest'][:12]}`)"}
                if older_plan(r, shipped) else r
                for r in merge_rows(read_rows(out / COMPARE_FILE), [], RECORD_KEYS[COMPARE_FILE])]
    text = diag + TEMPLATE.format(
        cross=_cross_table(out) + _plain_table(out) + _entropy_table(out)
        + critic_table(read_rows(out / CRITIC_FILE))
        + probe_table([r for d in (out, *sorted((out / TRIALS_DIR).glob("*")))
                       for r in read_rows(d / PROBE_FILE)])
        + noise_table(read_rows(out / NOISE_FILE))
        + _privileged_table(out)
        + _straight_table(out)
        + physics_table(read_rows(out / PHYSICS_FILE), _latest(out / "runs.jsonl", "run"))
        + approach_table(read_rows(out / APPROACH_FILE))
        + trials_section(out / TRIALS_DIR) + compare_section(compared),
        pooled=pooled,
        table=table,
        specs=specs,
        figure=_relative(figure, doc).as_posix(),
    )
    return text + (archived_section(archive, doc) if archive is not None else "")


def emit_rows(out: Path, file: str, rows: list[dict[str, Any]]) -> None:
    """Print ``rows`` (one JSON object per line) and merge them into ``out/file`` by that file's
    record keys (:data:`scripts.learning_records.RECORD_KEYS`), replacing rows with the same key."""
    from scripts.learning_records import RECORD_KEYS, merge_rows

    for r in rows:
        print(json.dumps(r))
    path = out / file
    path.parent.mkdir(parents=True, exist_ok=True)
    write_rows(path, merge_rows(read_rows(path), rows, RECORD_KEYS[file]))


def main(argv: list[str] | None = None) -> int:
    """``run``, ``expert``, ``diagnose``, ``cross``, ``outcomes``, ``compare``, ``approach`` or
    ``report`` (and the other subcommands of the module docstring)."""
    use_file_backend()
    p = argparse.ArgumentParser(prog="python -m scripts.learning", description=__doc__.splitlines()[0])
    p.add_argument("command",
                   choices=("run", "expert", "diagnose", "straight", "cross", "outcomes", "compare",
                            "entropy", "critic", "noise", "sacprobe", "physics", "approach", "report"))
    p.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    p.add_argument("--doc", type=Path, default=DOC)
    p.add_argument("--set", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   dest="overrides",
                   help="run: other settings for the variants (TrainSpec fields of "
                   "hyperparams/ppo_goal_shapes.yml), recorded in runs.jsonl; use another --out; "
                   "repeated --set flags add up")
    p.add_argument("--archive", type=Path, default=ARCHIVE,
                   help="report: the archive the records of --out are merged into and the page is "
                   f"written from (default {ARCHIVE})")
    p.add_argument("--trials", type=Path, default=DEFAULT_TRIALS,
                   help="report: directory of settings trials (one run directory per trial, "
                   f"archived under ARCHIVE/{TRIALS_DIR}/; default {DEFAULT_TRIALS})")
    p.add_argument("--figure", type=Path, default=FIGURE, help=f"report: the figure (default {FIGURE})")
    p.add_argument("--seed", type=int, default=0, help="compare: the harness's pose seed (default 0)")
    p.add_argument("--models", type=Path, default=None,
                   help="physics, approach: the run directories' models (VARIANT/seedK/...; default "
                   "OUT/models); the rows are merged into OUT/physics.jsonl, OUT/approach.jsonl; "
                   "sacprobe: RUN/models of one run directory, the rows merged into OUT/sac_probe.jsonl "
                   "(the report reads it in ARCHIVE and in every archived trial)")
    p.add_argument("--plan", choices=PLAN_CHOICES, default=PLAN_CHOICES[0],
                   help="the square's shipped certificate (the runs of docs/learning.md used 'mip')")
    args = p.parse_args(argv)
    if args.command == "run":
        run(args.variants, args.seeds, args.out, args.plan, parse_settings(args.overrides))
        return 0
    if args.command == "cross":
        cross(args.out, plan=args.plan)
        plain_outcomes(args.out, args.plan)
        return 0
    if args.command == "expert":
        from agents.evaluate import load_certificate

        for v in args.variants:
            spec = replace(VARIANTS[v][1], **parse_settings(args.overrides))
            expert_row(v, spec, load_certificate(spec.shape, None, args.plan), args.out, args.plan)
        return 0
    if args.command == "compare":
        from scripts.learning_compare import compare

        goal = [v for v in args.variants if v == "ppo-goal" or v.removeprefix("ppo-goal-") in GOAL_SHAPES]
        compare(args.out, goal, args.seeds, args.seed)
        return 0
    if args.command in ("physics", "approach"):
        from scripts.learning_approach import APPROACH_FILE, approach_rows
        from scripts.learning_physics import PHYSICS_FILE, physics_rows

        file, rows_of = {"physics": (PHYSICS_FILE, physics_rows),
                         "approach": (APPROACH_FILE, approach_rows)}[args.command]
        chosen = args.variants if args.variants != list(VARIANTS) else list(PHYSICS_DEFAULT)
        emit_rows(args.out, file, rows_of(args.models or args.out / "models",
                                          {v: VARIANTS[v][1] for v in chosen}, args.plan))
        return 0
    if args.command == "straight":
        for r in straight_outcomes(args.out, args.plan):
            print(json.dumps(r))
        return 0
    if args.command == "outcomes":
        plain_outcomes(args.out, args.plan)
        return 0
    if args.command == "entropy":
        for r in sac_entropy(args.out, args.plan):
            print(json.dumps(r))
        return 0
    if args.command == "critic":
        from scripts.learning_critic import critic

        for r in critic(args.out, {v: VARIANTS[v][1] for v in SAC_GOAL}, args.plan):
            print(json.dumps(r))
        return 0
    if args.command == "sacprobe":
        from scripts.learning_sacprobe import PROBE_FILE, probe_rows

        if args.models is None:
            raise SystemExit("sacprobe needs --models RUN/models (a run directory's models)")
        emit_rows(args.out, PROBE_FILE, probe_rows(args.models, args.plan))
        return 0
    if args.command == "noise":
        from scripts.learning_critic import goal_noise

        for r in goal_noise(args.out, VARIANTS["ppo-goal"][1], args.plan):
            print(json.dumps(r))
        return 0
    if args.command == "diagnose":
        args.out.mkdir(parents=True, exist_ok=True)
        text = diagnose(plan=args.plan)
        (args.out / "diagnosis.md").write_text(text)
        print(text)
        return 0
    if (args.out / "runs.jsonl").is_file():
        archive_records(args.out, args.archive)
    for trial in sorted(p for p in args.trials.glob("*") if (p / "runs.jsonl").is_file()):
        archive_records(trial, args.archive / TRIALS_DIR / trial.name)
    text = report(args.archive, args.doc, args.figure)
    start = args.doc.read_text().split(GENERATED)[0] if args.doc.is_file() else ""
    tmp = args.doc.with_suffix(".tmp")
    tmp.write_text(start + GENERATED + "\n" + text)
    tmp.replace(args.doc)
    print(text)
    return 0


#: The generated part of docs/learning.md starts after this line (text above it is kept).
GENERATED = "<!-- generated by python -m scripts.learning report: edit above this line -->"

TEMPLATE = """
## Measured results (largest certified sets)

Every variant trains and is evaluated on its shape's largest certified set
(`agents/plans/largest/SHAPE.json`, the default plan of `certgrasp train` and of
`grasp_env/SensorlessGraspCertified-v0`; the square's holds every orientation); all run on the
square except `ppo-goal-SHAPE` (on SHAPE) and `ALGO-goal-T` (on the T). "certificate": the first
12 hex digits of the SHA-256 content hash of the certificate the run trained on (`train.json`'s
`certificate_digest`); a run on another certificate than its shape's shipped one is marked "older
plan" and pooled on a row of its own: it is not a figure of the plan that ships. "physics": the
environment version the run trained and was evaluated on (`TrainSpec.env_version`; records that
predate the field were all on `-v0`), while `certgrasp evaluate`, BC and DAgger and the default env
ids use `-v1` (the same models on both: "The RL models on the other physics version" below).
The records are archived in `docs/data/learning_largest/` (`python -m scripts.learning report`
regenerates this part of the page from them alone).
Success = `is_success` at the episode's last step over the {N} episodes reset with seeds
{FINAL} (from `agents.learn.train.EVAL_SEED0`: the final evaluation of `certgrasp train`),
deterministic policy, the variant's episode length (`episode_steps` of its `TrainSpec` below).
"expert" is the certified expert in the same environment on the same episodes.

Pooled over seeds:

{pooled}

Per run:

{table}
{cross}

![learning curves]({figure})

Learning curves: the `EvalCallback`'s periodic evaluation (20 fixed-seed episodes of the
certified set each, the same episodes every time), mean over seeds with a 95 % t-interval band,
single seeds in grey.

Variants (the `TrainSpec` of seed 0; seeds 1 and 2 differ only in `seed`):

{specs}
""".replace("{FINAL}", f"{EVAL_SEED0}–{EVAL_SEED0 + FINAL_EPISODES - 1}").replace("{N}", str(FINAL_EPISODES))


if __name__ == "__main__":
    raise SystemExit(main())

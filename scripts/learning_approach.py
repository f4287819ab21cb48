"""How the goal-grasp agents arrive at the goal grasp (``python -m scripts.learning approach``; its
table in docs/learning.md).

A plain-RL agent that reaches the certificate's goal grasp can still end its episodes in the crush
guard: it passes the goal positions while moving and keeps pushing. This measures the arrival of
every final model of a variant (``MODELS/VARIANT/seedK/SHAPE/AGENT/``) on the first final-evaluation
episodes (deterministic policy) in its *training* environment (the reward wrappers and episode
length of its ``train.json`` spec, so the rewards are the ones it learned from; the success test
and the crush guard are the evaluation's): the step of its first success, its speed in the step
after it (the stop it must make), and for the crushed episodes the step of the crush, the finger
that went deepest past its goal position and by how much, and the goal-grasp cost and reward of the
crushing step. "Past its goal position" is the finger's displacement from its goal position along
the goal position's direction towards the origin (the goal pose's centre): + = deeper into the
object's side.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

#: The record file (one row per variant, seed and settings).
APPROACH_FILE = "approach.jsonl"
#: The training settings a row names (the ones the goal-grasp variants' trials change).
SETTINGS_SHOWN = ("hyperparams", "episode_steps", "failure_penalty", "goal_cost", "steps")


@dataclass(frozen=True)
class ApproachConfig:
    """How many final-evaluation episodes a model is traced on."""

    episodes: int = 20


def inward_mm(fingers: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Each finger's displacement from its goal position towards the origin, mm (+ = past it).

    ``fingers`` and ``goal`` are (N, 2) in metres; a goal position at the origin has no direction
    and is refused (``ValueError``)."""
    goal = np.asarray(goal, float)
    norm = np.linalg.norm(goal, axis=1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("a goal finger position at the origin has no inward direction")
    return -1e3 * ((np.asarray(fingers, float) - goal) * goal / norm).sum(axis=1)


def settings_of(meta_spec: dict[str, Any]) -> str:
    """A run's training settings of :data:`SETTINGS_SHOWN` from its recorded spec (``train.json``'s
    ``spec``), as ``"KEY VALUE, ..."``: what tells a ``--set`` trial from its variant."""
    return ", ".join(f"{k} {meta_spec.get(k)}" for k in SETTINGS_SHOWN)


def _trace(env: Any, agent: Any, goal: np.ndarray, seed: int) -> dict[str, Any]:
    """One deterministic episode: per step the action's speed per finger, each finger's inward
    displacement, the goal-grasp cost, the reward, success and crush."""
    obs, _ = env.reset(seed=seed)
    agent.reset(seed)
    steps, done = [], False
    while not done:
        a = np.asarray(agent.act(obs), float)
        obs, r, te, tr, info = env.step(a)
        steps.append({"speed": np.linalg.norm(a.reshape(len(goal), 2), axis=1),
                      "inward": inward_mm(info["fingers"], goal), "goal_cost": info.get("goal_cost", 0.0),
                      "reward": float(r), "success": bool(info["is_success"]),
                      "crushed": bool(info["crushed"])})
        done = te or tr
    return {"steps": steps}


def _median(xs: list[float]) -> float | None:
    return round(float(np.median(xs)), 3) if xs else None


def summarise(traces: list[dict[str, Any]]) -> dict[str, Any]:
    """The row fields of one model's traced episodes (see the module docstring); steps count from 1."""
    first, stop_speed, crush_step, deepest, depth, cost, reward = [], [], [], [], [], [], []
    for t in traces:
        steps = t["steps"]
        hits = [k for k, s in enumerate(steps) if s["success"]]
        if hits:
            first.append(hits[0] + 1)
            if hits[0] + 1 < len(steps):
                stop_speed.append(float(np.mean(steps[hits[0] + 1]["speed"])))
        if steps[-1]["crushed"]:
            last = steps[-1]
            crush_step.append(len(steps))
            deepest.append(int(np.argmax(last["inward"])))
            depth.append(float(np.max(last["inward"])))
            cost.append(float(last["goal_cost"]))
            reward.append(float(last["reward"]))
    return {
        "episodes": len(traces),
        "reached": len(first),
        "first_success_step": _median(first),
        "stop_speed": _median(stop_speed),
        "crushed": len(crush_step),
        "crush_step": _median(crush_step),
        "deepest_finger": Counter(deepest).most_common(1)[0][0] if deepest else None,
        "deepest_mm": _median(depth),
        "crush_goal_cost": _median(cost),
        "crush_reward": _median(reward),
        "successes": sum(t["steps"][-1]["success"] for t in traces),
    }


def approach_rows(models: Path, variants: dict[str, Any], plan: str = "largest",
                  config: ApproachConfig = ApproachConfig()) -> list[dict[str, Any]]:
    """One row per model of ``variants`` (name -> TrainSpec) under ``models`` (every agent of its
    seed directories, as a ``--set`` trial may train another agent name)."""
    from agents.evaluate import load_certificate
    from agents.learn.ppo import SB3Agent
    from agents.learn.train import EVAL_SEED0, TrainSpec, rl_env_factories
    from scripts.learning_records import check_trained_on

    known = {f.name for f in fields(TrainSpec)}
    rows = []
    for variant, base in variants.items():
        cert = load_certificate(base.shape, None, plan)
        goal = np.asarray(cert.waypoints, float)[-1]
        found = (models / variant).glob(f"seed*/{base.shape}/*/model.zip")
        for model in sorted(found, key=lambda p: int(p.parts[-4][4:])):
            meta = json.loads((model.parent / "train.json").read_text())
            check_trained_on(model, meta, cert.digest(), f"{plan} plan of the {base.shape}")
            spec = TrainSpec(**{k: v for k, v in meta["spec"].items() if k in known})
            if spec.critic_obs is not None or spec.history > 1 or spec.residual > 0:
                raise ValueError(f"{model}: approach traces plain proprio PPO models only")
            env = rl_env_factories(spec, cert)[0]()
            agent = SB3Agent.load(model, int(cert.n_fingers), 1, variant, spec.algo)
            traces = [_trace(env, agent, goal, s)
                      for s in range(EVAL_SEED0, EVAL_SEED0 + config.episodes)]
            env.close()
            rows.append({"variant": variant, "seed": spec.seed,
                         "settings": settings_of(meta["spec"]),
                         **summarise(traces), "certificate_digest": cert.digest()})
    return rows


def _cell(x: Any, fmt: str = "{}") -> str:
    return "–" if x is None else fmt.format(x)


def approach_table(rows: list[dict[str, Any]]) -> str:
    """The markdown section of ``approach.jsonl`` rows ("" without rows)."""
    if not rows:
        return ""
    lines = ["| variant | training settings | seed | reached success | first success, "
             "step | speed in the next step, of the limit | crushed | crush at step | deepest finger "
             "(index), mm past its goal position | goal-grasp cost, reward of the crushing step "
             "| success at the end |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        n = r["episodes"]
        settings = r["settings"]
        deep = ("–" if r["deepest_finger"] is None
                else f"{r['deepest_finger']}, {r['deepest_mm']:+.2f}")
        crush = ("–" if r["crush_goal_cost"] is None
                 else f"{r['crush_goal_cost']:.4f}, {r['crush_reward']:+.2f}")
        lines.append(f"| {r['variant']} | {settings} | {r['seed']} | {r['reached']}/{n} | "
                     f"{_cell(r['first_success_step'], '{:g}')} | {_cell(r['stop_speed'], '{:.2f}')} | "
                     f"{r['crushed']}/{n} | {_cell(r['crush_step'], '{:g}')} | {deep} | {crush} | "
                     f"{r['successes']}/{n} |")
    return APPROACH_TEXT.format(table="\n".join(lines), n=rows[0]["episodes"])


APPROACH_TEXT = """
### How the goal-grasp agents arrive at the goal grasp

`python -m scripts.learning approach --variants VARIANT [--models DIR]` (module
`scripts.learning_approach`): every final model of the variant on the first {n} final-evaluation
episodes, deterministic policy, in its training environment (its reward wrappers and episode
length; the success test and the crush guard are the evaluation's). Medians over the episodes:
the control step of the first success, the mean finger speed (fraction of the speed limit) in the
step after it, the step of the crush, the finger that went deepest past its goal position at the
crush (its index in the certificate and its displacement from the goal position towards the goal
pose's centre, + = past it) and the crushing step's goal-grasp cost and training reward (the
failure penalty included). "Training settings": the run's own (its `train.json`), which tell a
`--set` trial from its variant.

{table}
"""

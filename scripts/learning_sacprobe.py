"""SAC at the goal grasp, probed: does its critic tell the stop from a push, and is the stop tried?

``python -m scripts.learning sacprobe --models RUN/models`` (its table in docs/learning.md). For every
SAC model of a run directory (``RUN/models/VARIANT/seedK/SHAPE/AGENT/model.zip``, trained on the
goal-grasp task) and its training environment (the reward wrappers of its ``train.json``):

* *critic over the step size*: the deterministic policy runs the first :data:`PROBE_EPISODES`
  final-evaluation episodes; at the first state that passes the success test, the critic's value
  (the smaller twin) of the policy's action scaled by each factor of :data:`STEP_SCALES` (0: the
  stop) beside the discounted return that follows (that action, then the policy);
* *the stop tried*: :data:`BEHAVIOUR_EPISODES` episodes of the training behaviour (the stochastic
  policy, and the zero action with the model's ``hold_prob`` as :class:`~agents.learn.hold.HoldStillSAC`
  explores; seeded): the fraction of steps taken from a success state, the holds among them, those
  that ended the episode as a success at rest, and the episodes that ended as a success.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

#: Records of ``sacprobe``; episodes of each part; the step scales; the behaviour's seeds.
PROBE_FILE = "sac_probe.jsonl"
PROBE_EPISODES = 10
STEP_SCALES = (0.0, 0.5, 1.0)
BEHAVIOUR_EPISODES = 200
BEHAVIOUR_SEED = 0


class _Then:
    """Replays ``prefix``, takes ``action`` once, then follows ``agent``."""

    name = "replay-step-then-policy"

    def __init__(self, prefix: Any, action: np.ndarray, agent: Any) -> None:
        self.prefix, self.action, self.agent, self._k = list(prefix), action, agent, 0

    def reset(self, seed: int | None = None) -> None:
        self._k = 0
        self.agent.reset(seed)

    def act(self, observation: Any) -> np.ndarray:
        k, self._k = self._k, self._k + 1
        if k < len(self.prefix):
            return self.prefix[k]
        return self.action if k == len(self.prefix) else self.agent.act(observation)


def _critic_over_steps(env: Any, agent: Any, seeds: list[int]) -> dict[str, Any]:
    """The critic's values and the returns of the scaled policy steps at the first success states."""
    from agents.learn.rollout import rollout
    from scripts.learning_critic import _discounted, _q

    model, gamma = agent.model, float(agent.model.gamma)
    q = {c: [] for c in STEP_SCALES}
    ret = {c: [] for c in STEP_SCALES}
    for s in seeds:
        ep = rollout(env, agent, s)
        k = next((j + 1 for j, ok in enumerate(ep.step_success) if ok and j + 1 < len(ep.actions)), None)
        if k is None:
            continue
        for c in STEP_SCALES:
            a = (c * ep.actions[k]).astype(np.float32)
            q[c].append(_q(model, ep.observations[k], a))
            ret[c].append(_discounted(rollout(env, _Then(ep.actions[:k], a, agent), s).rewards[k:], gamma))
    return {"reached_success": len(q[STEP_SCALES[0]]),
            "q": [_mean(q[c]) for c in STEP_SCALES], "returns": [_mean(ret[c]) for c in STEP_SCALES]}


def _mean(values: list[float]) -> float | None:
    """The mean to 3 decimals (None of no values)."""
    return round(float(np.mean(values)), 3) if values else None


def _behaviour(env: Any, model: Any, hold_prob: float, episodes: int) -> dict[str, Any]:
    """Counts of the training behaviour (stochastic policy, holds with ``hold_prob``), seeded."""
    rng = np.random.default_rng(BEHAVIOUR_SEED)
    still = np.zeros(env.action_space.shape, np.float32)
    steps = from_success = holds = rested = successes = 0
    for e in range(episodes):
        obs, info = env.reset(seed=BEHAVIOUR_SEED + e)
        at_success, done = False, False
        while not done:
            hold = rng.random() < hold_prob
            a = still if hold else model.predict(obs, deterministic=False)[0]
            obs, _, te, tr, info = env.step(a)
            steps += 1
            from_success += at_success
            holds += at_success and hold
            rested += at_success and hold and te and bool(info["is_success"])
            at_success, done = bool(info["is_success"]), te or tr
        successes += bool(info["is_success"])
    return {"behaviour_episodes": episodes, "behaviour_steps": steps, "steps_from_success": from_success,
            "holds_from_success": holds, "holds_at_rest_success": rested,
            "behaviour_successes": successes}


def probe_rows(models: Path, plan: str = "largest") -> list[dict[str, Any]]:
    """One row per SAC model of the run directory's ``models`` (see the module docstring)."""
    from agents.evaluate import load_certificate
    from agents.learn import single_threaded_torch
    from agents.learn.ppo import SB3Agent
    from agents.learn.train import EVAL_SEED0, TrainSpec, rl_env_factories
    from scripts.learning_records import check_trained_on

    single_threaded_torch()
    seeds = list(range(EVAL_SEED0, EVAL_SEED0 + PROBE_EPISODES))
    rows = []
    for path in sorted(models.glob("*/seed*/*/*/model.zip")):
        meta = json.loads((path.parent / "train.json").read_text())
        spec = TrainSpec(**meta["spec"])
        if spec.algo != "sac":
            continue
        cert = load_certificate(spec.shape, None, plan)
        check_trained_on(path, meta, cert.digest(), f"{plan} plan of the {spec.shape}")
        env = rl_env_factories(spec, cert)[0]()
        agent = SB3Agent.load(path, int(cert.n_fingers), spec.history, path.parts[-5], "sac")
        if agent.normalizer is not None:
            raise ValueError(f"{path}: sacprobe reads raw observations; this model normalises them")
        hold = float(meta["config"]["hyperparams"]["algo_kwargs"].get("hold_prob", 0.0))
        rows.append({"run": models.parent.name, "variant": path.parts[-5], "model": path.parts[-4],
                     "hyperparams": spec.hyperparams, "env_steps": int(meta["env_steps"]),
                     "hold_prob": hold, "episodes": len(seeds), "step_scales": list(STEP_SCALES),
                     **_critic_over_steps(env, agent, seeds),
                     **_behaviour(env, agent.model, hold, BEHAVIOUR_EPISODES),
                     "certificate_digest": cert.digest()})
    return rows


def probe_table(rows: list[dict]) -> str:
    """The markdown section of ``sacprobe`` rows ("" without rows)."""
    if not rows:
        return ""

    def cells(v: list) -> str:
        return " / ".join("–" if x is None else f"{x:.2f}" for x in v)

    scales = " / ".join(f"{c:g}" for c in STEP_SCALES)
    lines = [f"| run | model | hyperparameters | env steps | reached a success state "
             f"| critic: step × {scales} | return: step × {scales} | behaviour: steps from a success state "
             "| holds there "
             "| of them ended a success at rest | episodes ending a success |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        n = r["behaviour_steps"]
        lines.append(
            f"| {r['run']} | {r['model']} | `{r['hyperparams']}` | {r['env_steps']} | "
            f"{r['reached_success']}/{r['episodes']} | {cells(r['q'])} | {cells(r['returns'])} | "
            f"{r['steps_from_success']}/{n} = {100 * r['steps_from_success'] / n:.1f} % | "
            f"{r['holds_from_success']} | {r['holds_at_rest_success']} | "
            f"{r['behaviour_successes']}/{r['behaviour_episodes']} |")
    return PROBE_TEXT.format(table="\n".join(lines), n=PROBE_EPISODES, b=BEHAVIOUR_EPISODES)


PROBE_TEXT = """
### SAC at the goal grasp, probed

`python -m scripts.learning sacprobe --models RUN/models` (`scripts/learning_sacprobe.py`), per SAC
model of a run directory, in its training environment. *Critic over the step size*: the
deterministic policy on the first {n} final-evaluation episodes; at the first success state the
critic's value (the smaller twin) of the policy's step scaled by each factor (0: the stop, 1: its
own step) beside the discounted return that follows (that step, then the policy); means over the
episodes that reached a success state. *Behaviour*: {b} seeded episodes of the training behaviour
(the stochastic policy, and a zero action in a `hold_prob` fraction of the steps as in training):
the steps taken from a success state, the holds among them, those holds that ended the episode as
a success at rest, and the episodes that ended as a success.

{table}
"""

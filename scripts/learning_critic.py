"""SAC's critic at the goal grasp: what it expects of stopping there against what stopping earns
(``python -m scripts.learning critic``; its table in docs/learning.md).

For every trained SAC model of ``OUT/models`` the deterministic policy runs the first
:data:`CRITIC_EPISODES` final-evaluation episodes in its training environment (the goal-grasp task's
reward wrappers). At the first state whose object pose passes the success test (else the last state
an action was taken from) the critic's value of the policy's action and of the zero action (every
finger stays) is set beside the discounted return that follows each: the policy's own rest of the
episode, and the same episode replayed up to that state and then held still. A critic that values
stopping as low as pushing on, where stopping earns more, has never seen the stop tried there.

``python -m scripts.learning noise`` measures what exploration noise does at the goal grasp: the
scripted straight-to-goal policy brings the fingers there, then one step of its (zero) action plus
Gaussian noise of each standard deviation of :data:`NOISE_STDS` (units of the speed limit, as the
policies' actions): how often that step ends in the crush guard and how often the state stays a
success.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

#: Records of ``critic`` and the episodes (the first final-evaluation seeds) per model.
CRITIC_FILE = "critic.jsonl"
CRITIC_EPISODES = 10
#: Records of ``noise``: its standard deviations, episodes (the first final-evaluation seeds), noisy
#: steps per episode and the seed of its noise.
NOISE_FILE = "noise.jsonl"
NOISE_STDS = (0.37, 0.2, 0.1, 0.05)
NOISE_EPISODES = 20
NOISE_REPEATS = 10
NOISE_SEED = 0


def _q(model: Any, obs: np.ndarray, action: np.ndarray) -> float:
    """The smaller of SAC's twin critics at (``obs``, environment ``action``), the value its targets
    use; the critic reads the action as the replay buffer stores it (the policy's ``scale_action``:
    the identity on this [-1, 1] box, the inverse power map for
    :class:`~agents.learn.power.PowerActionSACPolicy`)."""
    import torch

    o = torch.as_tensor(np.asarray(obs, np.float32)[None])
    scaled = model.policy.scale_action(np.asarray(action, np.float32).reshape(model.action_space.shape))
    a = torch.as_tensor(np.asarray(scaled, np.float32).reshape(1, -1))
    with torch.no_grad():
        return float(torch.min(torch.cat(model.critic(o, a), dim=1)))


class _Replay:
    """An agent that takes the actions of ``prefix`` in turn, then holds every finger still."""

    name = "replay-then-hold"

    def __init__(self, prefix: Any, n_fingers: int) -> None:
        self.prefix, self.still, self._k = list(prefix), np.zeros((n_fingers, 2), np.float32), 0

    def reset(self, seed: int | None = None) -> None:
        self._k = 0

    def act(self, _observation: Any) -> np.ndarray:
        a = self.prefix[self._k] if self._k < len(self.prefix) else self.still
        self._k += 1
        return a


def _discounted(rewards: list[float], gamma: float) -> float:
    return float(sum(r * gamma**i for i, r in enumerate(rewards)))


def critic_rows(variant: str, spec: Any, cert: Any, models: list[Path], seeds: list[int]) -> list[dict]:
    """One row per SAC model file of ``models`` (``.../seedK/SHAPE/AGENT/model.zip``) of ``variant``
    (its TrainSpec ``spec``, certificate ``cert``), over the episodes reset with ``seeds``."""
    from agents.learn.ppo import SB3Agent
    from agents.learn.rollout import rollout
    from agents.learn.train import rl_env_factories

    env = rl_env_factories(spec, cert)[0]()
    n = int(cert.n_fingers)
    still = np.zeros((n, 2), np.float32)
    rows = []
    for path in models:
        agent = SB3Agent.load(path, n, 1, variant, "sac")
        model, gamma = agent.model, float(agent.model.gamma)
        acc: dict[str, list[float]] = {k: [] for k in ("q_policy", "q_stop", "return_policy", "return_stop",
                                                       "step", "policy_step_norm")}
        reached = stop_success = 0
        for s in seeds:
            ep = rollout(env, agent, s)
            steps = len(ep.actions)
            # the state after step j is observation j + 1; the policy acts on it at step j + 1
            k = next((j + 1 for j, ok in enumerate(ep.step_success) if ok and j + 1 < steps), steps - 1)
            reached += bool(ep.step_success.any())
            held = rollout(env, _Replay(ep.actions[:k], n), s)
            stop_success += bool(held.step_success[-1])
            obs, a = ep.observations[k], ep.actions[k]
            if agent.normalizer is not None:  # the critic reads what the policy reads
                obs = agent.normalizer.normalize_obs(obs)
            acc["q_policy"].append(_q(model, obs, a))
            acc["q_stop"].append(_q(model, obs, still))
            acc["return_policy"].append(_discounted(ep.rewards[k:], gamma))
            acc["return_stop"].append(_discounted(held.rewards[k:], gamma))
            acc["step"].append(k)
            acc["policy_step_norm"].append(float(np.linalg.norm(a.reshape(n, 2), axis=1).max()))
        rows.append({"variant": variant, "model": path.parts[-4], "episodes": len(seeds),
                     "reached_success": reached, "stop_success": stop_success,
                     **{k: round(float(np.mean(v)), 3) for k, v in acc.items()},
                     "certificate_digest": cert.digest()})
    return rows


def critic_table(rows: list[dict]) -> str:
    """The markdown section of ``critic`` rows ("" without rows)."""
    if not rows:
        return ""
    lines = ["| variant | model | episodes that reached a success state | step | policy's largest finger "
             "step (of the speed limit) | critic: policy's action | return: policy's | critic: stop "
             "| return: stop, then hold | success after the stop |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['variant']} | {r['model']} | {r['reached_success']}/{r['episodes']} | {r['step']:.1f} | "
              f"{r['policy_step_norm']:.2f} | {r['q_policy']:.2f} | {r['return_policy']:.2f} | "
              f"{r['q_stop']:.2f} | {r['return_stop']:.2f} | {r['stop_success']}/{r['episodes']} |"
              for r in rows]
    return CRITIC_TEXT.format(table="\n".join(lines), n=CRITIC_EPISODES)


CRITIC_TEXT = """
### SAC's critic at the goal grasp

`python -m scripts.learning critic`: every trained SAC model's deterministic policy on the first
{n} final-evaluation episodes in its training environment (the task's reward wrappers). At the
first state that passes the success test (else the last state acted on; "step": its mean index),
the critic's value (the smaller of the twin critics) of the policy's action and of the zero action
("stop": every finger stays), beside the discounted return that actually follows each: the
policy's own rest of the episode, and the episode replayed to that state and then held still.
Means over the episodes.

{table}
"""


def critic(out: Path, specs: dict[str, Any], plan: str = "largest") -> list[dict]:
    """:func:`critic_rows` for every trained model in ``OUT/models`` of the SAC variants ``specs``
    (name -> TrainSpec); writes ``OUT/critic.jsonl`` and returns its rows."""
    from agents.evaluate import load_certificate
    from agents.learn import single_threaded_torch
    from agents.learn.train import EVAL_SEED0
    from scripts.learning_records import write_rows

    single_threaded_torch()
    seeds = list(range(EVAL_SEED0, EVAL_SEED0 + CRITIC_EPISODES))
    rows = []
    for v, spec in specs.items():
        if spec.algo != "sac":
            raise ValueError(f"{v}: critic reads SAC's Q-function; {v} is {spec.algo}")
        models = sorted((out / "models" / v).glob(f"seed*/{spec.shape}/{spec.name}/model.zip"))
        if models:
            rows += critic_rows(v, spec, load_certificate(spec.shape, None, plan), models, seeds)
    write_rows(out / CRITIC_FILE, rows)
    return rows


def goal_noise(out: Path, spec: Any, plan: str = "largest") -> list[dict]:
    """One row per standard deviation of :data:`NOISE_STDS` (see the module docstring) in ``spec``'s
    evaluation environment; writes ``OUT/noise.jsonl`` and returns its rows. The straight-to-goal
    policy must reach a success state within the episode (``ValueError`` otherwise)."""
    from agents.evaluate import load_certificate
    from agents.learn.rollout import rollout
    from agents.learn.train import EVAL_SEED0, rl_env_factories
    from scripts.learning import StraightToGoalGrasp
    from scripts.learning_records import write_rows

    cert = load_certificate(spec.shape, None, plan)
    env = rl_env_factories(spec, cert)[1]()
    straight = StraightToGoalGrasp(cert, env.unwrapped.config)
    rng = np.random.default_rng(NOISE_SEED)
    seeds = list(range(EVAL_SEED0, EVAL_SEED0 + NOISE_EPISODES))
    reach = {}
    for s in seeds:  # steps until the straight-to-goal policy first reaches a success state
        ep = rollout(env, straight, s)
        if not ep.step_success.any():
            raise ValueError(f"the straight-to-goal policy reaches no success state in episode {s}")
        reach[s] = ep.actions[: int(np.argmax(ep.step_success)) + 1]
    rows = []
    for std in NOISE_STDS:
        crushed = success = 0
        for s in seeds:
            for _ in range(NOISE_REPEATS):
                obs, _ = env.reset(seed=s)
                for a in reach[s]:
                    obs, *_ = env.step(a)
                noise = rng.normal(0.0, std, (int(cert.n_fingers), 2)).astype(np.float32)
                *_, info = env.step(straight.act(obs) + noise)
                crushed += bool(info["crushed"])
                success += bool(info["is_success"])
        rows.append({"variant": spec.shape, "std": std, "steps": len(seeds) * NOISE_REPEATS,
                     "crushed": crushed, "success": success, "certificate_digest": cert.digest()})
    write_rows(out / NOISE_FILE, rows)
    return rows


def noise_table(rows: list[dict]) -> str:
    """The markdown section of ``noise`` rows ("" without rows)."""
    if not rows:
        return ""
    lines = ["| shape | noise std (of the speed limit) | noisy steps | crushed | still a success |",
             "|---|---|---|---|---|"]
    lines += [f"| {r['variant']} | {r['std']:g} | {r['steps']} | {r['crushed']}/{r['steps']} | "
              f"{r['success']}/{r['steps']} |" for r in rows]
    return NOISE_TEXT.format(table="\n".join(lines), n=NOISE_EPISODES, k=NOISE_REPEATS)


NOISE_TEXT = """
### Exploration noise at the goal grasp

`python -m scripts.learning noise`: the scripted straight-to-goal policy brings the fingers to the
goal grasp (its first success state) in each of the first {n} final-evaluation episodes, then
takes one step of its own action (what remains of the way, about zero) plus Gaussian noise of the
given standard deviation per action component, {k} times per episode (seeded): how often that step
ends in the crush guard, and how often the state after it is still a success. PPO's and
RecurrentPPO's training noise is such a Gaussian (std `exp(log_std)`; `log_std_init` −1: 0.37,
−1.6: 0.20).

{table}
"""

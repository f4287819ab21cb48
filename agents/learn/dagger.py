"""DAgger (Ross, Gordon & Bagnell 2011) with the certified expert as the labeller.

Iteration 0 records expert rollouts; each later iteration rolls out the mixture that executes the
expert's action with probability ``β_i = beta ** i`` (per step, drawn from a seeded Generator) and
the learner's otherwise, labels every visited observation with the expert's action, aggregates all
data and retrains the behaviour-cloning policy from scratch. The labeller is any :class:`Agent`
whose action depends only on the observation (the certified expert reads time and fingers from it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from agents.base import Agent
from agents.learn.bc import BCConfig, train_bc
from agents.learn.policy import TorchPolicyAgent, step_scale_of
from agents.learn.rollout import rollout


@dataclass(frozen=True)
class DaggerConfig:
    """Budgets of DAgger."""

    iterations: int = 5
    episodes_per_iteration: int = 20
    beta: float = 0.5
    bc: BCConfig = field(default_factory=BCConfig)
    seed: int = 0


@dataclass
class DaggerLog:
    """Per-iteration numbers: expert share β, rollout success, samples, env steps."""

    beta: list[float] = field(default_factory=list)
    rollout_success: list[float] = field(default_factory=list)
    samples: list[int] = field(default_factory=list)
    env_steps: int = 0


def train_dagger(
    make_env: Callable[[], gym.Env],
    expert: Agent,
    n_fingers: int,
    config: DaggerConfig = DaggerConfig(),
    progress: bool = True,
) -> tuple[TorchPolicyAgent, DaggerLog]:
    """Run DAgger; returns the final learner and the log."""
    env = make_env()
    scale = step_scale_of(env.unwrapped.config)
    rng = np.random.default_rng(config.seed)
    data: list[tuple[np.ndarray, np.ndarray]] = []
    log = DaggerLog()
    learner: TorchPolicyAgent | None = None
    seed = config.seed * 100_000
    for it in tqdm(range(config.iterations), desc="dagger", disable=not progress):
        beta = 1.0 if it == 0 else config.beta**it
        actor = expert if learner is None else learner

        def choose(a_learner: np.ndarray, a_expert: np.ndarray, beta: float = beta) -> np.ndarray:
            return a_expert if rng.random() < beta else a_learner

        wins = 0
        for _ in range(config.episodes_per_iteration):
            ep = rollout(env, actor, seed, labeller=expert, choose=choose)
            seed += 1
            data.append((ep.observations, ep.labels))
            wins += ep.success
            log.env_steps += len(ep.actions)
        learner, _ = train_bc(data, n_fingers, config.bc, name="dagger", step_scale=scale)
        log.beta.append(beta)
        log.rollout_success.append(wins / config.episodes_per_iteration)
        log.samples.append(sum(len(a) for _, a in data))
    env.close()
    assert learner is not None
    return learner, log

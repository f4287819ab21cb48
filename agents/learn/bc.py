"""Behaviour cloning: regress the expert's actions on history-stacked proprioceptive observations.

Our own small PyTorch code (the ``imitation`` package does not support gymnasium 1.x). Training
data are episodes of observations (T+1, d) and actions (T, N, 2): the Minari demonstrations of
:mod:`agents.datasets` or expert rollouts recorded with :func:`agents.learn.rollout.rollout`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agents.learn.history import stack_episode
from agents.learn.policy import MLPPolicy, TorchPolicyAgent, fit_regression


@dataclass(frozen=True)
class BCConfig:
    """Hyper-parameters of behaviour cloning."""

    history: int = 4
    hidden: tuple[int, ...] = (128, 128)
    epochs: int = 30
    #: At least this many gradient updates whatever the data size (short plans give few samples:
    #: 30 epochs of 786 samples are only 90 updates, which left the policy underfitted).
    min_updates: int = 3000
    batch_size: int = 256
    lr: float = 1e-3
    seed: int = 0


def episode_arrays(
    episodes: Sequence[tuple[np.ndarray, np.ndarray]], history: int
) -> tuple[np.ndarray, np.ndarray]:
    """Stacked inputs (Σ T, k·d) and flat targets (Σ T, 2N) from ``(observations, actions)`` episodes."""
    xs, ys = [], []
    for obs, act in episodes:
        obs, act = np.asarray(obs, np.float32), np.asarray(act, np.float32)
        if len(obs) != len(act) + 1:
            raise ValueError(
                f"an episode needs T+1 observations for T actions, got {len(obs)} and {len(act)}"
            )
        xs.append(stack_episode(obs, history)[:-1])
        ys.append(act.reshape(len(act), -1))
    if not xs:
        raise ValueError("behaviour cloning needs at least one episode")
    return np.concatenate(xs), np.concatenate(ys)


def train_bc(
    episodes: Sequence[tuple[np.ndarray, np.ndarray]],
    n_fingers: int,
    config: BCConfig = BCConfig(),
    name: str = "bc",
) -> tuple[TorchPolicyAgent, list[float]]:
    """Fit a policy to the episodes; returns the agent and the per-epoch training losses."""
    import torch

    torch.manual_seed(config.seed)
    x, y = episode_arrays(episodes, config.history)
    policy = MLPPolicy(x.shape[1], y.shape[1], config.hidden)
    losses = fit_regression(
        policy, x, np.clip(y, -1, 1), _epochs(config, len(x)), config.batch_size, config.lr, config.seed
    )
    policy.eval()
    return TorchPolicyAgent(policy, n_fingers, config.history, name), losses


def _epochs(config: BCConfig, n_samples: int) -> int:
    """``config.epochs``, raised so that training makes at least ``config.min_updates`` gradient steps."""
    per_epoch = max(1, math.ceil(n_samples / config.batch_size))
    return max(config.epochs, math.ceil(config.min_updates / per_epoch))

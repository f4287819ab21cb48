"""Behaviour cloning: regress the expert's actions on history-stacked proprioceptive observations.

Our own small PyTorch code (the ``imitation`` package does not support gymnasium 1.x). Training
data are episodes of observations (T+1, d) and actions (T, N, 2): the Minari demonstrations of
:mod:`agents.datasets` or expert rollouts recorded with :func:`agents.learn.rollout.rollout`.

The policy predicts either the delta action itself or the fingers' commanded next positions
(``action``, :data:`agents.learn.policy.ACTION_PARAMS`), from inputs and towards targets
standardised on the training data (``normalize``). Measured on the largest certified sets
(docs/train_summary.md): the raw observation puts control steps 0.005 apart in time and 0.25 mm
of finger position 0.0017 apart, and an unnormalised tanh network regressing deltas did not resolve
the final squeeze to the fraction of a millimetre the crush guard leaves; standardising fixed it,
with either parametrisation (the shipped ``hyperparams/bc.yml`` uses deltas, which measured at least
as well in the training check).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agents.learn.history import stack_episode
from agents.learn.policy import (
    ACTION_PARAMS,
    MLPPolicy,
    TorchPolicyAgent,
    check_action_param,
    commanded_targets,
    fit_regression,
)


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
    #: Standardise inputs and targets on the training data (:class:`MLPPolicy` ``normalize``).
    normalize: bool = True
    #: What the network predicts: ``"target"`` (next finger positions) or ``"delta"`` (the action).
    action: str = "delta"
    seed: int = 0

    def __post_init__(self) -> None:
        if self.action not in ACTION_PARAMS:
            raise ValueError(f"unknown action parametrisation {self.action!r}; use one of {ACTION_PARAMS}")
        if self.history < 1 or self.epochs < 1 or self.min_updates < 0 or self.batch_size < 1:
            raise ValueError("history, epochs and batch_size must be positive, min_updates >= 0")
        if not self.lr > 0 or any(h < 1 for h in self.hidden):
            raise ValueError("the learning rate and every hidden width must be positive")


def episode_arrays(
    episodes: Sequence[tuple[np.ndarray, np.ndarray]],
    history: int,
    action: str = "delta",
    step_scale: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Stacked inputs (Σ T, k·d) and flat targets (Σ T, 2N) from ``(observations, actions)`` episodes.

    The targets are the actions clipped to [-1, 1] (``"delta"``) or the finger positions they
    command (``"target"``, :func:`~agents.learn.policy.commanded_targets` with ``step_scale``).
    """
    check_action_param(action, step_scale)
    xs, ys = [], []
    for obs, act in episodes:
        obs, act = np.asarray(obs, np.float32), np.asarray(act, np.float32)
        if len(obs) != len(act) + 1:
            raise ValueError(
                f"an episode needs T+1 observations for T actions, got {len(obs)} and {len(act)}"
            )
        xs.append(stack_episode(obs, history)[:-1])
        if action == "target":
            ys.append(commanded_targets(obs[:-1], act, float(step_scale)))
        else:
            ys.append(np.clip(act.reshape(len(act), -1), -1, 1))
    if not xs:
        raise ValueError("behaviour cloning needs at least one episode")
    return np.concatenate(xs), np.concatenate(ys)


def train_bc(
    episodes: Sequence[tuple[np.ndarray, np.ndarray]],
    n_fingers: int,
    config: BCConfig = BCConfig(),
    name: str = "bc",
    step_scale: float | None = None,
) -> tuple[TorchPolicyAgent, list[float]]:
    """Fit a policy to the episodes; returns the agent and the per-epoch training losses.

    ``step_scale`` (needed by ``config.action == "target"``): the environment's largest finger step
    in observation units, :func:`agents.learn.policy.step_scale_of`.
    """
    import torch

    torch.manual_seed(config.seed)
    x, y = episode_arrays(episodes, config.history, config.action, step_scale)
    squash = config.action == "delta" and not config.normalize
    policy = MLPPolicy(x.shape[1], y.shape[1], config.hidden, squash=squash, normalize=config.normalize)
    losses = fit_regression(
        policy, x, y, _epochs(config, len(x)), config.batch_size, config.lr, config.seed
    )
    policy.eval()
    agent = TorchPolicyAgent(policy, n_fingers, config.history, name, config.action,
                             step_scale if config.action == "target" else None)
    return agent, losses


def _epochs(config: BCConfig, n_samples: int) -> int:
    """``config.epochs``, raised so that training makes at least ``config.min_updates`` gradient steps."""
    per_epoch = max(1, math.ceil(n_samples / config.batch_size))
    return max(config.epochs, math.ceil(config.min_updates / per_epoch))

"""A small PyTorch MLP policy and the :class:`Agent` that runs it (used by behaviour cloning and DAgger)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.base import Agent
from agents.learn import single_threaded_torch
from agents.learn.history import HistoryBuffer
from certifier.jsonio import atomic_open, atomic_write


class MLPPolicy(nn.Module):
    """``obs -> tanh(MLP) in [-1, 1]^act_dim``."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...] = (128, 128)) -> None:
        """Fully connected layers with ReLU, tanh output."""
        super().__init__()
        layers: list[nn.Module] = []
        d = obs_dim
        for h in hidden:
            layers += [nn.Linear(d, h), nn.ReLU()]
            d = h
        layers += [nn.Linear(d, act_dim), nn.Tanh()]
        self.net = nn.Sequential(*layers)
        self.obs_dim, self.act_dim, self.hidden = obs_dim, act_dim, tuple(hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Actions for a batch of (stacked) observations."""
        return self.net(x)


def fit_regression(
    policy: MLPPolicy,
    inputs: np.ndarray,
    targets: np.ndarray,
    epochs: int,
    batch_size: int,
    lr: float,
    seed: int,
) -> list[float]:
    """Mean-squared-error regression of ``policy`` on (inputs, targets); returns the per-epoch losses."""
    if len(inputs) == 0:
        raise ValueError("no training samples")
    single_threaded_torch()
    gen = torch.Generator().manual_seed(seed)
    x = torch.as_tensor(np.asarray(inputs, np.float32))
    y = torch.as_tensor(np.asarray(targets, np.float32).reshape(len(inputs), -1))
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    losses = []
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        total = 0.0
        for i in range(0, len(x), batch_size):
            idx = perm[i : i + batch_size]
            loss = ((policy(x[idx]) - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(x))
    return losses


class TorchPolicyAgent(Agent):
    """Runs an :class:`MLPPolicy` on the history-stacked observation."""

    def __init__(self, policy: MLPPolicy, n_fingers: int, history: int = 1, name: str = "bc") -> None:
        """``history`` must match the stacking used in training."""
        single_threaded_torch()
        self.policy, self.n_fingers, self.history, self.name = policy, n_fingers, history, name
        self._buffer = HistoryBuffer(history)
        self._started = False

    def reset(self, seed: int | None = None) -> None:
        """Clear the history window."""
        self._started = False

    def act(self, observation: Any) -> np.ndarray:
        """Deterministic action (N, 2)."""
        obs = observation["agent_pos"] if isinstance(observation, dict) else observation
        x = self._buffer.push(obs) if self._started else self._buffer.reset(obs)
        self._started = True
        with torch.no_grad():
            a = self.policy(torch.as_tensor(x[None])).numpy()[0]
        return a.reshape(self.n_fingers, 2).astype(np.float32)

    def save(self, path: str | Path) -> None:
        """Weights (``.pt``) plus a JSON of the architecture next to them."""
        path = Path(path)
        with atomic_open(path, "wb") as fh:
            torch.save(self.policy.state_dict(), fh)
        meta = {
            "obs_dim": self.policy.obs_dim,
            "act_dim": self.policy.act_dim,
            "hidden": list(self.policy.hidden),
            "n_fingers": self.n_fingers,
            "history": self.history,
            "name": self.name,
        }
        atomic_write(path.with_suffix(".json"), json.dumps(meta, indent=1))

    @classmethod
    def load(cls, path: str | Path) -> TorchPolicyAgent:
        """Inverse of :meth:`save`."""
        path = Path(path)
        meta = json.loads(path.with_suffix(".json").read_text())
        policy = MLPPolicy(meta["obs_dim"], meta["act_dim"], tuple(meta["hidden"]))
        policy.load_state_dict(torch.load(path, weights_only=True))
        policy.eval()
        return cls(policy, meta["n_fingers"], meta["history"], meta["name"])

"""A small PyTorch MLP policy and the :class:`Agent` that runs it (used by behaviour cloning and DAgger)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.base import Agent, speed_clip
from agents.learn import single_threaded_torch
from agents.learn.history import HistoryBuffer
from certifier.jsonio import atomic_open, atomic_write

#: Smallest standard deviation a feature is divided by when inputs and targets are standardised
#: (a feature that hardly varies in the training data is not blown up at run time; in the units of
#: the observation, 1e-3 is 0.15 mm of finger position or a fifth of a control step of time).
MIN_STD = 1e-3


class MLPPolicy(nn.Module):
    """``obs -> MLP``: a tanh output in [-1, 1]^act_dim (``squash``) or a linear one.

    With ``normalize`` the network sees standardised inputs and predicts standardised targets
    (means and deviations of the training data, :meth:`set_normalization`, stored with the
    weights); :meth:`forward` maps raw observations to raw outputs either way.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...] = (128, 128),
        squash: bool = True,
        normalize: bool = False,
    ) -> None:
        """Fully connected layers with ReLU; tanh output when ``squash``."""
        super().__init__()
        layers: list[nn.Module] = []
        d = obs_dim
        for h in hidden:
            layers += [nn.Linear(d, h), nn.ReLU()]
            d = h
        layers += [nn.Linear(d, act_dim)] + ([nn.Tanh()] if squash else [])
        self.net = nn.Sequential(*layers)
        self.obs_dim, self.act_dim, self.hidden = obs_dim, act_dim, tuple(hidden)
        self.squash, self.normalize = bool(squash), bool(normalize)
        if self.normalize:
            self.register_buffer("in_mean", torch.zeros(obs_dim))
            self.register_buffer("in_std", torch.ones(obs_dim))
            self.register_buffer("out_mean", torch.zeros(act_dim))
            self.register_buffer("out_std", torch.ones(act_dim))

    def set_normalization(self, inputs: np.ndarray, targets: np.ndarray) -> None:
        """Standardise by the per-feature mean and deviation (at least :data:`MIN_STD`) of the data."""
        if not self.normalize:
            raise ValueError("this policy was built without normalize=True")
        for name, arr in (("in", inputs), ("out", targets)):
            a = torch.as_tensor(np.asarray(arr, np.float32).reshape(len(arr), -1))
            getattr(self, f"{name}_mean").copy_(a.mean(0))
            getattr(self, f"{name}_std").copy_(a.std(0, unbiased=False).clamp_min(MIN_STD))

    def normalized(self, x: torch.Tensor) -> torch.Tensor:
        """The network's output in its own (standardised) units for raw inputs ``x``."""
        if self.normalize:
            x = (x - self.in_mean) / self.in_std
        return self.net(x)

    def normalize_targets(self, y: torch.Tensor) -> torch.Tensor:
        """Raw targets in the units of :meth:`normalized`."""
        return (y - self.out_mean) / self.out_std if self.normalize else y

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Raw outputs for a batch of raw (stacked) observations."""
        y = self.normalized(x)
        return y * self.out_std + self.out_mean if self.normalize else y


def fit_regression(
    policy: MLPPolicy,
    inputs: np.ndarray,
    targets: np.ndarray,
    epochs: int,
    batch_size: int,
    lr: float,
    seed: int,
) -> list[float]:
    """Mean-squared-error regression of ``policy`` on (inputs, targets); returns the per-epoch losses.

    A ``normalize`` policy is first standardised on the data and the loss is taken in its
    standardised units (every target dimension weighs the same, whatever its scale).
    """
    if len(inputs) == 0:
        raise ValueError("no training samples")
    single_threaded_torch()
    gen = torch.Generator().manual_seed(seed)
    x = torch.as_tensor(np.asarray(inputs, np.float32))
    y = torch.as_tensor(np.asarray(targets, np.float32).reshape(len(inputs), -1))
    if policy.normalize:
        policy.set_normalization(x.numpy(), y.numpy())
    y = policy.normalize_targets(y)
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    losses = []
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        total = 0.0
        for i in range(0, len(x), batch_size):
            idx = perm[i : i + batch_size]
            loss = ((policy.normalized(x[idx]) - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(x))
    return losses


#: What a policy's output is: ``"delta"``, the environment's action itself (finger displacements in
#: units of the speed limit); ``"target"``, the fingers' commanded positions at the next control
#: step in the units of the observation (workspace half-widths), turned into the delta action from
#: the sensed fingers at every step. A target is a closed loop on the fingers: an error of one step
#: is corrected at the next instead of adding up, and holding still is one constant output.
ACTION_PARAMS = ("delta", "target")


def check_action_param(action: str, step_scale: float | None) -> None:
    """``ValueError`` unless ``action`` is one of :data:`ACTION_PARAMS` with what it needs."""
    if action not in ACTION_PARAMS:
        raise ValueError(f"unknown action parametrisation {action!r}; use one of {ACTION_PARAMS}")
    if action == "target" and not (step_scale is not None and step_scale > 0):
        raise ValueError("the 'target' parametrisation needs step_scale > 0 (the largest finger step "
                         "per control step in observation units: max_step_travel / workspace_half_width)")


def step_scale_of(config: Any) -> float:
    """The largest finger step per control step in observation units of an ``EnvConfig``
    (``max_step_travel / workspace_half_width``): what the ``"target"`` parametrisation needs."""
    return float(config.max_step_travel / config.workspace_half_width)


def commanded_targets(observations: np.ndarray, actions: np.ndarray, step_scale: float) -> np.ndarray:
    """The finger positions (T, 2N) the delta ``actions`` (T, N, 2) command from ``observations``
    (T, d; the first 2N entries are the fingers), in observation units: the ``"target"`` labels."""
    act = np.asarray(actions, np.float32)
    fingers = np.asarray(observations, np.float32)[:, : act.shape[1] * 2].reshape(act.shape)
    return (fingers + step_scale * speed_clip(act)).reshape(len(act), -1)


class TorchPolicyAgent(Agent):
    """Runs an :class:`MLPPolicy` on the history-stacked observation (outputs: :data:`ACTION_PARAMS`)."""

    def __init__(
        self,
        policy: MLPPolicy,
        n_fingers: int,
        history: int = 1,
        name: str = "bc",
        action: str = "delta",
        step_scale: float | None = None,
    ) -> None:
        """``history`` must match the stacking used in training; ``step_scale`` (for ``"target"``):
        the environment's ``max_step_travel / workspace_half_width``."""
        check_action_param(action, step_scale)
        single_threaded_torch()
        self.policy, self.n_fingers, self.history, self.name = policy, n_fingers, history, name
        self.action, self.step_scale = action, step_scale
        self._buffer = HistoryBuffer(history)
        self._started = False

    def reset(self, seed: int | None = None) -> None:
        """Clear the history window."""
        self._started = False

    def act(self, observation: Any) -> np.ndarray:
        """Deterministic action (N, 2), within the speed limit (each finger's norm at most 1)."""
        obs = observation["agent_pos"] if isinstance(observation, dict) else observation
        x = self._buffer.push(obs) if self._started else self._buffer.reset(obs)
        self._started = True
        with torch.no_grad():
            out = self.policy(torch.as_tensor(x[None])).numpy()[0].reshape(self.n_fingers, 2)
        if self.action == "target":
            fingers = np.asarray(obs, np.float32).reshape(-1)[: 2 * self.n_fingers].reshape(-1, 2)
            return speed_clip((out - fingers) / self.step_scale, box=False)
        if self.policy.squash:
            return out.astype(np.float32)
        return speed_clip(out, box=False)

    def save(self, path: str | Path) -> None:
        """Weights (``.pt``) plus a JSON of the architecture next to them."""
        path = Path(path)
        with atomic_open(path, "wb") as fh:
            torch.save(self.policy.state_dict(), fh)
        meta = {
            "obs_dim": self.policy.obs_dim,
            "act_dim": self.policy.act_dim,
            "hidden": list(self.policy.hidden),
            "squash": self.policy.squash,
            "normalize": self.policy.normalize,
            "n_fingers": self.n_fingers,
            "history": self.history,
            "name": self.name,
            "action": self.action,
            "step_scale": self.step_scale,
        }
        atomic_write(path.with_suffix(".json"), json.dumps(meta, indent=1))

    @classmethod
    def load(cls, path: str | Path) -> TorchPolicyAgent:
        """Inverse of :meth:`save` (files without the later keys: tanh deltas, no normalisation)."""
        path = Path(path)
        meta = json.loads(path.with_suffix(".json").read_text())
        policy = MLPPolicy(meta["obs_dim"], meta["act_dim"], tuple(meta["hidden"]),
                           squash=meta.get("squash", True), normalize=meta.get("normalize", False))
        policy.load_state_dict(torch.load(path, weights_only=True))
        policy.eval()
        return cls(policy, meta["n_fingers"], meta["history"], meta["name"],
                   meta.get("action", "delta"), meta.get("step_scale"))

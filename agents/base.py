"""The one interface every agent implements: classic baselines, the certified expert, learned agents.

An agent maps the environment's observation to an action of its ``Box(-1, 1, (N, 2))`` space.
``predict`` mirrors stable-baselines3's ``BasePolicy.predict`` so that evaluation code can treat
SB3 models and our agents alike.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np


class Agent(ABC):
    """Base class of non-SB3 agents. Open-loop agents keep their own step counter."""

    #: Short name used in tables and plots.
    name: str = "agent"

    def reset(self, seed: int | None = None) -> None:  # noqa: B027 (optional hook)
        """Start a new episode (seed any internal randomness from ``seed``)."""

    @abstractmethod
    def act(self, observation: Any) -> np.ndarray:
        """The action for ``observation`` (float32 array of the action space's shape)."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """SB3-style call: ``(action, state)``; resets itself when ``episode_start`` is true."""
        if episode_start is not None and bool(np.any(episode_start)):
            self.reset()
        return self.act(observation), state


def speed_clip(delta: np.ndarray, box: bool = True) -> np.ndarray:
    """Delta actions (..., N, 2) as the environment executes them: each component clipped to
    [-1, 1] (``box``), then each finger's displacement shortened to norm 1, keeping its direction."""
    d = np.clip(delta, -1.0, 1.0) if box else np.asarray(delta, dtype=np.float64)
    norms = np.linalg.norm(d, axis=-1, keepdims=True)
    return (d / np.maximum(norms, 1.0)).astype(np.float32)

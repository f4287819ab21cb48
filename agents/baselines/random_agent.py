"""The floor: uniformly random actions from a seeded numpy Generator."""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.base import Agent


class RandomAgent(Agent):
    """Uniform actions in [-1, 1]^(N×2); ``reset(seed)`` reseeds the generator."""

    name = "random"

    def __init__(self, n_fingers: int, seed: int = 0) -> None:
        """``n_fingers`` sets the action shape (N, 2)."""
        self.n_fingers = n_fingers
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        """Reseed when a seed is given (otherwise continue the stream)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def act(self, observation: Any) -> np.ndarray:
        """A fresh uniform action."""
        return self._rng.uniform(-1.0, 1.0, (self.n_fingers, 2)).astype(np.float32)

"""History stacking of the proprioceptive observation (the sensorless task is partially observed).

One :class:`HistoryBuffer` implementation serves both training (the :class:`HistoryStack` wrapper)
and evaluation (agents that stack internally), so the two always build identical inputs: the last
``k`` observations, oldest first, the first observation of an episode repeated to fill the window.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class HistoryBuffer:
    """The last ``k`` flat observations, oldest first."""

    def __init__(self, k: int) -> None:
        """``k >= 1`` observations per stacked input."""
        if k < 1:
            raise ValueError(f"history length must be >= 1, got {k}")
        self.k = k
        self._buf: np.ndarray | None = None

    def reset(self, obs: np.ndarray) -> np.ndarray:
        """Start an episode with ``obs`` repeated ``k`` times; returns the stacked input."""
        o = np.asarray(obs, dtype=np.float32).reshape(-1)
        self._buf = np.tile(o, (self.k, 1))
        return self._buf.reshape(-1).copy()

    def push(self, obs: np.ndarray) -> np.ndarray:
        """Append ``obs`` (dropping the oldest); returns the stacked input."""
        if self._buf is None:
            return self.reset(obs)
        self._buf = np.roll(self._buf, -1, axis=0)
        self._buf[-1] = np.asarray(obs, dtype=np.float32).reshape(-1)
        return self._buf.reshape(-1).copy()


def stack_episode(observations: np.ndarray, k: int) -> np.ndarray:
    """Stacked inputs (T, k·d) for every observation of one episode (T, d) (as HistoryBuffer)."""
    buf = HistoryBuffer(k)
    obs = np.asarray(observations, dtype=np.float32)
    out = [buf.reset(obs[0])]
    out += [buf.push(o) for o in obs[1:]]
    return np.stack(out)


class HistoryStack(gym.Wrapper):
    """Observation = the last ``k`` flat observations (a FrameStack for proprio vectors)."""

    def __init__(self, env: gym.Env, k: int) -> None:
        """Wrap a Box-observation environment."""
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError("HistoryStack needs a flat Box observation (obs_type 'proprio' or 'state')")
        self._buffer = HistoryBuffer(k)
        self.observation_space = spaces.Box(np.tile(space.low, k), np.tile(space.high, k), dtype=np.float32)

    def reset(self, **kwargs: Any):
        """Reset and fill the window with the first observation."""
        obs, info = self.env.reset(**kwargs)
        return self._buffer.reset(obs), info

    def step(self, action: Any):
        """Step and push the new observation."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._buffer.push(obs), reward, terminated, truncated, info

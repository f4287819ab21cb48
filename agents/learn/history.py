"""History stacking of the proprioceptive observation (the sensorless task is partially observed).

Training wraps the environment with Gymnasium's frame stack (:func:`history_stack`); agents that
stack internally at evaluation (and behaviour cloning's offline data) use :class:`HistoryBuffer`,
which builds the same inputs: the last ``k`` observations, oldest first, the first observation of
an episode repeated to fill the window (a test checks that the two agree).
"""

from __future__ import annotations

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


def history_stack(env: gym.Env, k: int) -> gym.Env:
    """Observation = the last ``k`` flat observations, oldest first (Gymnasium's frame stack, flattened).

    ``FlattenObservation(FrameStackObservation(env, k, padding_type="reset"))``: the first
    observation of an episode fills the window, exactly as :class:`HistoryBuffer` does.
    """
    from gymnasium.wrappers import FlattenObservation, FrameStackObservation

    space = env.observation_space
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise ValueError("history stacking needs a flat Box observation (obs_type 'proprio' or 'state')")
    if k < 1:
        raise ValueError(f"history length must be >= 1, got {k}")
    return FlattenObservation(FrameStackObservation(env, k, padding_type="reset"))

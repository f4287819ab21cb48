"""agents.learn.rollout: how a recorded episode ended (Episode.end) and the counts of episode_ends."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from agents.learn.rollout import ENDS, episode_ends, rollout


class _Scripted(gym.Env):
    """Ends after two steps in the way its reset seed picks: 0 success, 1 crushed, 2 escaped
    (terminated), 3 truncated without success."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1, 2), np.float32)

    def reset(self, *, seed=None, options=None):  # noqa: ANN001, ANN201 - Gymnasium's signature
        super().reset(seed=seed)
        self.kind, self.t = int(seed), 0
        return np.zeros(2, np.float32), {}

    def step(self, action):  # noqa: ANN001, ANN201 - Gymnasium's signature
        self.t += 1
        last = self.t == 2
        info = {"is_success": last and self.kind == 0, "crushed": last and self.kind == 1}
        terminated = last and self.kind in (1, 2)
        truncated = last and self.kind in (0, 3)
        return np.zeros(2, np.float32), 0.0, terminated, truncated, info


class _Still:
    def reset(self, seed: int | None = None) -> None:
        """Stateless."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((1, 2), np.float32)


def test_each_way_an_episode_ends_is_named() -> None:
    env, agent = _Scripted(), _Still()
    assert [rollout(env, agent, s).end for s in range(4)] == ["successes", "crushed", "escaped", "timed_out"]
    ep = rollout(env, agent, 1)
    assert ep.terminated and ep.final_info["crushed"] and len(ep.actions) == 2


def test_episode_ends_counts_every_key() -> None:
    ends = episode_ends(_Scripted(), _Still(), [0, 0, 1, 3, 3, 3])
    assert ends == {"successes": 2, "crushed": 1, "timed_out": 3, "escaped": 0}
    assert set(ends) == set(ENDS)

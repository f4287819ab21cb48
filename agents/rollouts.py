"""Run an agent in the environment from given initial poses and record what happened.

A :class:`Rollout` keeps the object pose and the finger positions after reset and after every
control step (for animations and error plots) together with the final info of the episode.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm


@dataclass(frozen=True)
class Rollout:
    """One recorded episode. ``object_poses`` (S+1, 3) and ``fingers`` (S+1, N, 2) start at reset."""

    initial_pose: np.ndarray
    object_poses: np.ndarray
    fingers: np.ndarray
    success: bool
    terminated: bool
    truncated: bool
    final_info: dict[str, Any]

    @property
    def final_pose(self) -> np.ndarray:
        """The object pose at the end of the episode (x, y, θ wrapped)."""
        return self.object_poses[-1]

    @property
    def n_steps(self) -> int:
        """Control steps taken."""
        return len(self.object_poses) - 1


def run_episode(env: Any, agent: Any, initial_pose: Sequence[float], seed: int,
                reset_options: dict[str, Any] | None = None, max_steps: int | None = None) -> Rollout:
    """Reset ``env`` at ``initial_pose`` (option ``initial_pose``), run ``agent.act`` until the episode ends.

    ``max_steps`` caps the episode (default: the environment's own truncation).
    """
    options = {**(reset_options or {}), "initial_pose": [float(v) for v in initial_pose]}
    obs, info = env.reset(seed=seed, options=options)
    agent.reset(seed)
    poses, fingers = [np.array(info["object_pose"], float)], [np.array(info["fingers"], float)]
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(agent.act(obs))
        poses.append(np.array(info["object_pose"], float))
        fingers.append(np.array(info["fingers"], float))
        steps += 1
        if max_steps is not None and steps >= max_steps:
            truncated = truncated or not terminated
            break
    return Rollout(np.asarray(initial_pose, float), np.array(poses), np.array(fingers),
                   bool(info["is_success"]), bool(terminated), bool(truncated), dict(info))


def run_rollouts(make_env: Callable[[], Any], agent: Any, initial_poses: np.ndarray, seed: int = 0,
                 reset_options: dict[str, Any] | None = None, desc: str | None = None,
                 progress: bool = True) -> list[Rollout]:
    """One episode per initial pose (episode ``k`` reset with seed ``seed + k``), in one environment."""
    env = make_env()
    try:
        out = []
        for k, pose in enumerate(tqdm(initial_poses, desc=desc, disable=not progress, leave=False)):
            out.append(run_episode(env, agent, pose, seed + k, reset_options))
        return out
    finally:
        env.close()



"""Rolling an agent out in an environment and recording (observation, action) episodes."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from agents.base import Agent


@dataclass
class Episode:
    """One recorded episode: observations (T+1, d), executed actions (T, N, 2), labels (T, N, 2) or
    None, the environment's rewards (T,), whether the state after each step passed the success
    test (T,), the last step's ``info`` and whether the episode was terminated (not truncated)."""

    observations: np.ndarray
    actions: np.ndarray
    labels: np.ndarray | None
    success: bool
    seed: int
    rewards: np.ndarray
    step_success: np.ndarray
    final_info: dict[str, Any]
    terminated: bool

    @property
    def end(self) -> str:
        """How the episode ended: ``"successes"`` (the success test held at the end),
        ``"crushed"`` (the crush guard stopped it), ``"escaped"`` (terminated otherwise: the object
        left the workspace) or ``"timed_out"`` (truncated without success): the keys of the
        outcome counts in the learning records."""
        if self.success:
            return "successes"
        if self.final_info.get("crushed", False):
            return "crushed"
        return "escaped" if self.terminated else "timed_out"


def rollout(
    env: gym.Env,
    actor: Agent,
    seed: int,
    labeller: Agent | None = None,
    choose: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    reset_options: dict[str, Any] | None = None,
) -> Episode:
    """Run one episode; with a ``labeller`` every visited observation is also labelled by it.

    ``choose(actor_action, label)`` picks the executed action (default: the actor's).
    """
    obs, info = env.reset(seed=seed, options=reset_options)
    actor.reset(seed)
    if labeller is not None:
        labeller.reset(seed)
    observations, actions, labels, rewards, step_success = [np.asarray(obs, np.float32)], [], [], [], []
    done = False
    while not done:
        a = actor.act(obs)
        if labeller is not None:
            lab = labeller.act(obs)
            labels.append(lab)
            if choose is not None:
                a = choose(a, lab)
        obs, reward, terminated, truncated, info = env.step(a)
        rewards.append(float(reward))
        step_success.append(bool(info.get("is_success", False)))
        observations.append(np.asarray(obs, np.float32))
        actions.append(np.asarray(a, np.float32))
        done = terminated or truncated
    return Episode(
        np.stack(observations),
        np.stack(actions),
        np.stack(labels) if labels else None,
        bool(info.get("is_success", False)),
        seed,
        np.asarray(rewards, np.float64),
        np.asarray(step_success, bool),
        dict(info),
        bool(terminated),
    )


#: The ways an episode ends (:attr:`Episode.end`), the keys of :func:`episode_ends`.
ENDS = ("successes", "crushed", "timed_out", "escaped")


def episode_ends(env: gym.Env, actor: Agent, seeds: Iterable[int]) -> dict[str, int]:
    """How the episodes of ``actor`` reset with ``seeds`` end: a count per key of :data:`ENDS`."""
    ends = dict.fromkeys(ENDS, 0)
    for s in seeds:
        ends[rollout(env, actor, s).end] += 1
    return ends

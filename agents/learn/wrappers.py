"""Training wrappers that make reinforcement learning on the sensorless grasp tractable.

* :class:`ScaledInitialSet` — a curriculum over the size of the initial set: every reset draws a
  pose from the environment's own initial set (the certified set when started from a certificate)
  and scales it by ``scale`` towards the nominal pose (0, 0, 0). ``scale = 0`` starts every episode
  at the nominal pose, ``1`` is the unchanged set, ``> 1`` lies beyond it (poses that overlap a
  finger are redrawn). :class:`CurriculumCallback` raises the scale during training.
* :class:`ResidualExpert` — residual RL: the executed action is the certified expert's action plus
  ``scale`` times the learned one (clipped to the action box), so a policy whose output is 0 is the
  expert. :class:`ResidualAgent` runs a trained residual policy the same way at evaluation.
* :class:`GoalGraspShaping` — potential-based reward shaping (Ng et al., 1999) towards the goal
  grasp, the certificate's last finger positions: ``r + coef (γ Φ(s') − Φ(s))`` with
  ``Φ = −mean_n |p_n − g_n| / max_step_travel``, the policy still sees only its fingers. Φ of a
  terminal state is its own value, not 0: with 0, ending an episode far from the goal (a crush)
  would earn a bonus of ``−coef Φ``.
* :class:`GoalGraspCost` — a per-step cost ``coef · mean_n |p_n − g_n| / max_step_travel``: the
  fingers' distance to the same goal grasp, paid in every step (not a potential difference). Unlike
  the shaping it changes the task's optimum (to "reach the goal grasp soon and stay"): with
  bootstrapped time-outs a potential-based term telescopes to ``−Φ(s_0)`` whatever the policy does,
  so once the value function has learned it, it stops paying for closing the fingers, and plain PPO
  drifted away from the grasp it had first approached (docs/learning.md).
  With a schedule of targets (K+1, N, 2) instead of one grasp, the target after k control steps is
  row min(k, K): with the certified plan's reference positions (:func:`plan_schedule`) this is a
  cost of the distance to the certified trajectory at the same time (the certificate as a reward
  oracle; the policy still sees only its fingers and the time).
* :class:`FailurePenalty` — ``−penalty`` when an episode terminates without success (the crush
  guard stopped the hand, or the object left the workspace). Without it the ``dense`` reward, a
  negative cost in every step, pays an agent for ending its episodes early: the first PPO runs
  learned to crush the object within two steps. Optionally it also charges a rate per control step
  the episode had left.

All draws come from the wrapped environment's seeded ``np_random``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from agents.base import Agent

#: Redraws of a scaled pose that overlaps a finger before giving up.
MAX_SCALED_DRAWS = 100


class ScaledInitialSet(gym.Wrapper):
    """Initial poses of the wrapped environment's set scaled by ``scale`` towards the nominal pose."""

    def __init__(self, env: gym.Env, scale: float = 1.0) -> None:
        """``scale >= 0``; it may be changed between episodes with :meth:`set_scale`."""
        super().__init__(env)
        self.set_scale(scale)

    def set_scale(self, scale: float) -> None:
        """The factor applied from the next reset on."""
        if not np.isfinite(scale) or scale < 0:
            raise ValueError(f"initial-set scale must be finite and >= 0, got {scale}")
        self.scale = float(scale)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset, then restart from the drawn pose scaled (unless ``options`` names a pose)."""
        obs, info = self.env.reset(seed=seed, options=options)
        if self.scale == 1.0 or (options and options.get("initial_pose") is not None):
            return obs, info
        keep = {k: v for k, v in (options or {}).items() if k != "initial_pose"}
        for _ in range(MAX_SCALED_DRAWS):
            pose = self.scale * np.asarray(info["object_pose"], dtype=float)
            try:
                return self.env.reset(options={**keep, "initial_pose": pose.tolist()})
            except ValueError:  # overlaps a finger (scale > 1): draw another pose of the set
                obs, info = self.env.reset(options=keep or None)
        raise ValueError(f"no pose of the initial set scaled by {self.scale} is clear of the fingers")


class CurriculumCallback(BaseCallback):
    """Raise the initial-set scale of every training environment linearly from ``start`` to ``end``.

    The scale reaches ``end`` after ``fraction`` of the training steps and stays there.
    """

    def __init__(self, start: float, total_steps: int, fraction: float = 0.5, end: float = 1.0) -> None:
        """``0 <= start <= end``, ``0 < fraction <= 1``."""
        super().__init__()
        if not 0.0 <= start <= end or not 0.0 < fraction <= 1.0:
            raise ValueError(
                f"curriculum start must be in [0, {end}] and fraction in (0, 1], got {start}, {fraction}"
            )
        self.start, self.end, self.ramp = float(start), float(end), max(int(total_steps * fraction), 1)
        self.scale = float(start)

    def _on_training_start(self) -> None:
        self.training_env.env_method("set_scale", self.start)

    def _on_rollout_start(self) -> None:
        s = min(self.end, self.start + (self.end - self.start) * self.num_timesteps / self.ramp)
        if s != self.scale:
            self.scale = s
            self.training_env.env_method("set_scale", s)
        self.logger.record("curriculum/initial_set_scale", self.scale)

    def _on_step(self) -> bool:
        return True


class ResidualExpert(gym.Wrapper):
    """Executed action = clip(expert(obs) + scale · action, −1, 1) (see the module docstring)."""

    def __init__(self, env: gym.Env, expert: Any, scale: float) -> None:
        """``expert.act(obs)`` maps the wrapped environment's observation to an action."""
        super().__init__(env)
        if not 0.0 < scale <= 2.0:
            raise ValueError(f"residual scale must be in (0, 2], got {scale}")
        self.expert, self.scale = expert, float(scale)
        self._obs: Any = None

    def reset(self, **kwargs: Any):
        """Reset and remember the observation the expert acts on."""
        self._obs, info = self.env.reset(**kwargs)
        return self._obs, info

    def step(self, action: Any):
        """Step with the expert's action corrected by the learned one."""
        a = np.clip(self.expert.act(self._obs) + self.scale * np.asarray(action, np.float32), -1.0, 1.0)
        self._obs, r, te, tr, info = self.env.step(a.astype(np.float32))
        return self._obs, r, te, tr, info


class ResidualAgent(Agent):
    """A trained residual policy plus the expert it corrects, as an :class:`Agent`."""

    def __init__(self, policy: Agent, expert: Any, scale: float, name: str = "residual") -> None:
        """``policy.act`` returns the learned correction (N, 2) for the raw observation."""
        self.policy, self.expert, self.scale, self.name = policy, expert, float(scale), name

    def reset(self, seed: int | None = None) -> None:
        """Reset the learned policy (its history window)."""
        self.policy.reset(seed)

    def act(self, observation: Any) -> np.ndarray:
        """The expert's action plus the scaled correction, clipped."""
        a = self.expert.act(observation) + self.scale * self.policy.act(observation)
        return np.clip(a, -1.0, 1.0).astype(np.float32)


class GoalGraspShaping(gym.Wrapper):
    """Adds ``coef (γ Φ(s') − Φ(s))`` to the reward, Φ = −mean finger distance to the goal grasp."""

    def __init__(self, env: gym.Env, goal_fingers: Any, coef: float, gamma: float) -> None:
        """``goal_fingers`` (N, 2) in metres; distances are measured in control steps of travel."""
        super().__init__(env)
        self.goal = np.asarray(goal_fingers, dtype=float)
        self.coef, self.gamma = float(coef), float(gamma)
        self.unit = float(env.unwrapped.config.max_step_travel)
        self._phi = 0.0

    def _potential(self, info: dict[str, Any]) -> float:
        return -goal_grasp_distance(info, self.goal, self.unit)

    def reset(self, **kwargs: Any):
        """Reset and record the potential of the first state."""
        obs, info = self.env.reset(**kwargs)
        self._phi = self._potential(info)
        return obs, info

    def step(self, action: Any):
        """Step and add the shaping term."""
        obs, r, te, tr, info = self.env.step(action)
        phi = self._potential(info)
        shaped = self.coef * (self.gamma * phi - self._phi)
        self._phi = phi
        info = {**info, "shaping": shaped}
        return obs, float(r) + shaped, te, tr, info


def goal_grasp_distance(info: dict[str, Any], goal: np.ndarray, unit: float) -> float:
    """Mean distance of ``info["fingers"]`` to ``goal`` (both (N, 2), metres) in units of ``unit``."""
    return float(np.linalg.norm(np.asarray(info["fingers"], float) - goal, axis=1).mean()) / unit


class GoalGraspCost(gym.Wrapper):
    """Subtracts ``coef`` times the fingers' mean distance to their target from every step's reward.

    The target is the goal grasp (``goal_fingers`` of shape (N, 2)) or, with a schedule of shape
    (K+1, N, 2), its row ``min(k, K)`` after ``k`` control steps of the episode.
    """

    def __init__(self, env: gym.Env, goal_fingers: Any, coef: float) -> None:
        """``goal_fingers`` (N, 2) or (K+1, N, 2) in metres; ``coef > 0``; distances in control steps
        of travel."""
        super().__init__(env)
        if not np.isfinite(coef) or coef <= 0:
            raise ValueError(f"goal-grasp cost must be finite and > 0, got {coef}")
        goal = np.asarray(goal_fingers, dtype=float)
        if goal.ndim == 2:
            goal = goal[None]
        if goal.ndim != 3 or goal.shape[2] != 2 or len(goal) == 0 or not np.all(np.isfinite(goal)):
            raise ValueError(
                f"goal-grasp targets must be finite, shape (N, 2) or (K+1, N, 2), got {goal.shape}")
        self.schedule = goal
        self.coef = float(coef)
        self.unit = float(env.unwrapped.config.max_step_travel)
        self._k = 0

    @property
    def goal(self) -> np.ndarray:
        """The last target (the goal grasp), shape (N, 2)."""
        return self.schedule[-1]

    def reset(self, **kwargs: Any):
        """Reset and restart the schedule."""
        self._k = 0
        return self.env.reset(**kwargs)

    def step(self, action: Any):
        """Step and subtract the cost of the state reached."""
        obs, r, te, tr, info = self.env.step(action)
        self._k += 1
        target = self.schedule[min(self._k, len(self.schedule) - 1)]
        cost = self.coef * goal_grasp_distance(info, target, self.unit)
        return obs, float(r) - cost, te, tr, {**info, "goal_cost": cost}


def plan_schedule(certificate: Any, max_step_travel: float) -> np.ndarray:
    """The certified reference positions after 0, 1, ... control steps until the goal, (K+1, N, 2):
    the trajectory the certified expert follows (:mod:`grasp_env.reference`, same speed fraction)."""
    from grasp_env.reference import DEFAULT_SPEED_FRACTION, timed_plan

    return timed_plan(np.asarray(certificate.waypoints, dtype=float), max_step_travel,
                      DEFAULT_SPEED_FRACTION).trajectory()


#: How a waypoint cost times its targets: ``"plan"`` the certified plan's synchronised segments
#: (:func:`plan_schedule`), ``"per-finger"`` every finger along its own waypoints (:func:`route_schedule`).
WAYPOINT_TIMINGS = ("plan", "per-finger")


def route_schedule(certificate: Any, max_step_travel: float) -> np.ndarray:
    """Every finger along its own route through the certificate's waypoints, (K+1, N, 2).

    Finger n's route is the polyline of its waypoints; after k control steps its target is the point
    at arc length ``min(k v, L_n)`` (``v`` the expert's speed fraction of ``max_step_travel``,
    ``L_n`` the route's length): the fingers do not wait for each other at the waypoints as in the
    certified plan (:func:`plan_schedule`), so the schedule is as long as the longest route alone
    (K = ceil(max_n L_n / v)). The route of the plan, not its timing: it goes round the object where
    the plan does, the time is that of the farthest finger."""
    from grasp_env.reference import DEFAULT_SPEED_FRACTION, STEP_COUNT_RTOL

    wp = np.asarray(certificate.waypoints, dtype=float)
    if wp.ndim != 3 or wp.shape[2] != 2 or len(wp) == 0 or not np.all(np.isfinite(wp)):
        raise ValueError(f"waypoints must be finite, shape (T+1, N, 2), got {wp.shape}")
    if not np.isfinite(max_step_travel) or max_step_travel <= 0:
        raise ValueError(f"max_step_travel must be finite and > 0, got {max_step_travel}")
    v = DEFAULT_SPEED_FRACTION * float(max_step_travel)
    seg = np.linalg.norm(np.diff(wp, axis=0), axis=2)  # (T, N)
    arc = np.vstack([np.zeros((1, wp.shape[1])), np.cumsum(seg, axis=0)])  # (T+1, N)
    k_max = int(np.ceil(arc[-1].max() / v * (1.0 - STEP_COUNT_RTOL))) if arc[-1].max() > 0 else 0
    out = np.empty((k_max + 1, wp.shape[1], 2))
    for n in range(wp.shape[1]):
        s = np.minimum(np.arange(k_max + 1) * v, arc[-1, n])
        for d in range(2):
            out[:, n, d] = np.interp(s, arc[:, n], wp[:, n, d])
    return out


def waypoint_schedule(certificate: Any, max_step_travel: float, timing: str = "plan") -> np.ndarray:
    """The waypoint cost's targets with ``timing`` of :data:`WAYPOINT_TIMINGS`."""
    if timing == "plan":
        return plan_schedule(certificate, max_step_travel)
    if timing == "per-finger":
        return route_schedule(certificate, max_step_travel)
    raise ValueError(f"unknown waypoint timing {timing!r}; use one of {', '.join(WAYPOINT_TIMINGS)}")


class FailurePenalty(gym.Wrapper):
    """Subtracts ``penalty`` (plus ``per_remaining_step`` times the control steps the episode had
    left) from the reward of a step that terminates the episode without success.

    The second part makes a termination cost what the steps it skips would have cost at that rate,
    so that with a per-step cost (:class:`GoalGraspCost`) ending an episode early is no escape from
    it, while a failure near the time limit costs little more than ``penalty``.
    """

    def __init__(self, env: gym.Env, penalty: float, per_remaining_step: float = 0.0) -> None:
        """``penalty >= 0``, ``per_remaining_step >= 0``."""
        super().__init__(env)
        if penalty < 0 or per_remaining_step < 0:
            raise ValueError(f"failure penalty must be >= 0, got {penalty}, {per_remaining_step} per step")
        self.penalty, self.per_remaining_step = float(penalty), float(per_remaining_step)
        self._k = 0

    def reset(self, **kwargs: Any):
        """Reset the step count."""
        self._k = 0
        return self.env.reset(**kwargs)

    def step(self, action: Any):
        """Step; penalise a termination that is not a success."""
        obs, r, te, tr, info = self.env.step(action)
        self._k += 1
        if te and not info.get("is_success", False):
            left = max(int(self.env.unwrapped.config.episode_steps) - self._k, 0)
            r = float(r) - self.penalty - self.per_remaining_step * left
        return obs, r, te, tr, info

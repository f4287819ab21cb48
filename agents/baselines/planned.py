"""Open-loop planned agents: a plan of finger waypoints, followed from proprioception like the expert.

A :class:`PlannedAgent` computes its waypoints once per episode from the sensed start positions of
the fingers (never from the object, which is not sensed) and then tracks them with the reference
timing of :mod:`grasp_env.reference` (all fingers synchronous along straight segments, the slowest
finger at ``speed_fraction`` of the speed limit), holding the last waypoint afterwards. A plan
longer than the episode is simply cut by the time limit.

Also here: :func:`route_via_circle`, the collision-avoiding transfer every baseline uses to bring its
fingers from the open hand to its own approach points (out to a circle around the initial set,
along it, then in).
"""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import Any

import numpy as np

from agents.base import Agent, speed_clip
from certifier.geometry import Shape
from certifier.geometry.primitives import wrap_angle
from grasp_env.config import EnvConfig
from grasp_env.reference import timed_plan

#: Largest angle (rad) of one arc segment of a circular transfer (arcs become polylines).
ARC_STEP = math.radians(15.0)
#: Planned depth (m) of the final finger positions inside the *nominal* object (0: exactly touching).
#: Kinematic fingers cannot press with a force, so a positive depth squeezes the simulated object
#: into a penetrating state deeper than planned; the baselines therefore stop at the planned
#: contacts, as the certified plan does.
PRESS = 0.0


def action_towards(target: np.ndarray, fingers: np.ndarray, config: EnvConfig) -> np.ndarray:
    """The action moving ``fingers`` (N, 2) towards ``target`` (N, 2) within one control step."""
    if config.action_mode == "absolute":
        return np.clip(target / (config.workspace_half_width - config.finger_radius), -1, 1).astype(
            np.float32
        )
    return np.clip(speed_clip((target - fingers) / config.max_step_travel, box=False), -1.0, 1.0)


def decode_proprio(observation: Any, config: EnvConfig) -> tuple[np.ndarray, int]:
    """Finger positions (N, 2) in metres and the elapsed control steps of a proprio(-prefixed) observation."""
    obs = observation["agent_pos"] if isinstance(observation, dict) else observation
    obs = np.asarray(obs, dtype=float).reshape(-1)
    n = 2 * config.n_fingers
    if obs.shape[0] < n + 1:
        raise ValueError(f"observation of length {obs.shape[0]} has no proprioceptive part of length {n + 1}")
    return obs[:n].reshape(-1, 2) * config.workspace_half_width, int(
        round(float(obs[n]) * config.episode_steps)
    )


def route_via_circle(start: np.ndarray, targets: np.ndarray, radius: float) -> list[np.ndarray]:
    """Waypoints (each (N, 2)) from ``start`` to ``targets``: out to ``radius``, along the circle, then in.

    Each finger leaves radially to the circle, follows the shorter arc to the polar angle of its
    target and ends on the circle there (the caller appends the approach from the circle). All
    fingers use the same number of arc segments so that the waypoints stay synchronous.
    """
    start, targets = np.asarray(start, float), np.asarray(targets, float)
    a0 = np.arctan2(start[:, 1], start[:, 0])
    a1 = np.arctan2(targets[:, 1], targets[:, 0])
    turn = wrap_angle(a1 - a0)
    n_arc = max(1, int(math.ceil(np.abs(turn).max() / ARC_STEP)))
    out = [start.copy()]
    for k in range(n_arc + 1):
        a = a0 + turn * k / n_arc
        out.append(radius * np.column_stack([np.cos(a), np.sin(a)]))
    return out


def ray_extent(shape: Shape, direction: np.ndarray, theta: float = 0.0) -> float:
    """Distance from the centroid to the outermost boundary point of the object (at θ) along ``direction``."""
    from shapely.affinity import rotate
    from shapely.geometry import LineString

    u = np.asarray(direction, float) / np.linalg.norm(direction)
    poly = rotate(shape.polygon, theta, origin=(0, 0), use_radians=True)
    far = 2.0 * shape.circumradius + 1.0
    hit = LineString([(0.0, 0.0), tuple(far * u)]).intersection(poly)
    if hit.is_empty:
        return 0.0
    coords = np.array([c for g in getattr(hit, "geoms", [hit]) for c in g.coords])
    return float(np.max(coords @ u))


class PlannedAgent(Agent):
    """Base of the open-loop baselines: subclasses implement :meth:`plan`."""

    def __init__(self, shape: Shape, config: EnvConfig, speed_fraction: float = 0.95) -> None:
        """``shape`` and the environment's configuration (finger count, radius, speed limit, workspace)."""
        if config.obs_type == "pixels":
            raise ValueError("planned agents need the finger positions: use a proprio-bearing obs_type")
        self.shape, self.config, self.speed_fraction = shape, config, speed_fraction
        self._reference: np.ndarray | None = None
        self.waypoints: np.ndarray | None = None

    @abstractmethod
    def plan(self, start: np.ndarray) -> np.ndarray:
        """Waypoints (T+1, N, 2), world frame, starting at ``start`` (N, 2)."""

    def reset(self, seed: int | None = None) -> None:
        """Forget the plan; the next observation at step 0 plans again."""
        self._reference = None

    def act(self, observation: Any) -> np.ndarray:
        """Track the plan's reference at the next control step."""
        cfg = self.config
        fingers, step = decode_proprio(observation, cfg)
        if self._reference is None or step == 0:
            wp = np.asarray(self.plan(fingers), dtype=float)
            lim = cfg.workspace_half_width - cfg.finger_radius
            self.waypoints = np.clip(wp, -lim, lim)
            tp = timed_plan(self.waypoints, cfg.max_step_travel, self.speed_fraction)
            self._reference = tp.trajectory(max(tp.n_steps, cfg.episode_steps) + 1)
        target = self._reference[min(step + 1, len(self._reference) - 1)]
        return action_towards(target, fingers, cfg)

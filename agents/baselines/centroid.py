"""Baseline "close toward the centroid" (baselines.md §3(c)): fingers on a circle close on the centroid.

Fingers are placed on the open-hand circle at angles ``φ0 + 2πi/N`` and move radially towards the
nominal centroid, all at once, until each touches the *nominal* object (``press`` metres deep, 0 by default)
along its ray (an open-loop stand-in for the force threshold, which a sensorless agent lacks);
then they hold. Descent of the formation-scale grasping function; it may break the cage on the way.
"""

from __future__ import annotations

import math

import numpy as np

from agents.baselines.planned import PRESS, PlannedAgent, ray_extent, route_via_circle
from certifier.geometry import Shape
from grasp_env.config import EnvConfig


class CentroidAgent(PlannedAgent):
    """Fingers on a circle closing radially on the nominal centroid (see the module docstring)."""

    name = "centroid"

    def __init__(
        self, shape: Shape, config: EnvConfig, phase: float = math.pi / 2, press: float = PRESS
    ) -> None:
        """``phase`` is the angle of finger 0 on the circle (the open hand's own layout by default)."""
        super().__init__(shape, config)
        self.phase, self.press = phase, press

    def plan(self, start: np.ndarray) -> np.ndarray:
        """Out to the circle, to the evenly spaced angles, then radially in to the nominal surface."""
        n = self.config.n_fingers
        angles = self.phase + 2 * math.pi * np.arange(n) / n
        dirs = np.column_stack([np.cos(angles), np.sin(angles)])
        radius = float(np.linalg.norm(start, axis=1).max())
        stops = np.array([ray_extent(self.shape, u) for u in dirs]) + self.config.finger_radius - self.press
        wp = route_via_circle(start, radius * dirs, radius)
        wp.append(stops[:, None] * dirs)
        return np.stack(wp)

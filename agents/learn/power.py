"""SAC with a power-law action scale: finer resolution of small finger steps for its critic.

At the goal grasp of the goal-grasp task a small fraction of the speed limit decides between a
success and a crush, and SAC's critic, whose action inputs span [-1, 1], was measured flat over such
steps there (docs/learning.md, "SAC at the goal grasp, probed"). :class:`PowerActionSACPolicy` lets
the agent act in a space whose component ``a`` becomes the environment's ``sign(a) |a|^p`` (``p`` =
``action_power`` >= 1; 1 is SAC unchanged): with ``p`` = 3 an environment step of 0.05 of the speed
limit is the agent's 0.05^(1/3) = 0.37. The map is applied where SB3 converts between the policy's
[-1, 1] and the environment's action box (``scale_action``/``unscale_action``), so the replay buffer,
the critic and the entropy live in the agent's space while the environment, the task and its reward
are unchanged, and ``predict`` (training, every evaluation, a loaded model: the class and ``action_power`` are
saved with the model) returns environment actions.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.sac.policies import SACPolicy


def power_map(a: np.ndarray, power: float) -> np.ndarray:
    """``sign(a) |a|^power``, componentwise (agent space -> environment space, both [-1, 1])."""
    a = np.asarray(a)
    return np.sign(a) * np.abs(a) ** power


class PowerActionSACPolicy(SACPolicy):
    """SAC's MLP policy acting in the power-law space of ``action_power`` (module docstring)."""

    def __init__(self, *args: Any, action_power: float = 1.0, **kwargs: Any) -> None:
        """``action_power`` >= 1 (finite); the action box must be symmetric, [-h, h]."""
        action_power = float(action_power)
        if not np.isfinite(action_power) or action_power < 1.0:
            raise ValueError(f"action_power must be finite and >= 1, got {action_power}")
        self.action_power = action_power
        super().__init__(*args, **kwargs)
        if not np.allclose(self.action_space.low, -self.action_space.high):
            raise ValueError("PowerActionSACPolicy needs a symmetric action box [-h, h]")

    def _get_constructor_parameters(self) -> dict[str, Any]:
        """SAC's parameters and ``action_power`` (saved with the policy)."""
        return {**super()._get_constructor_parameters(), "action_power": self.action_power}

    def scale_action(self, action: np.ndarray) -> np.ndarray:
        """Environment action -> the agent's [-1, 1] (the inverse power map)."""
        return power_map(super().scale_action(action), 1.0 / self.action_power)

    def unscale_action(self, scaled_action: np.ndarray) -> np.ndarray:
        """The agent's [-1, 1] -> environment action (the power map)."""
        return super().unscale_action(power_map(scaled_action, self.action_power))

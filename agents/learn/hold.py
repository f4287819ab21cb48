"""SAC whose exploration sometimes holds still: an exploration scheme, not demonstrations.

SAC's critic on the goal-grasp task never sees the fingers stop at the goal grasp: its policy
reaches the grasp pushing at nearly the speed limit, its samples there are pushes, and the critic
extrapolates their crush to the stop (docs/learning.md, "SAC's critic at the goal grasp").
:class:`HoldStillSAC` replaces the sampled action of a training step, with probability
``hold_prob`` and independently per step and environment, by the centre of the action box (zero
finger displacement in this environment's ``delta`` actions: the hand holds still). The replaced
action is the one executed and stored in the replay buffer, so the critic learns from what was
done; no expert, plan or goal position enters it. Evaluation and ``predict`` are SAC's own.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3 import SAC
from stable_baselines3.common.noise import ActionNoise


class HoldStillSAC(SAC):
    """SAC with a ``hold_prob`` chance per training step of executing (and storing) a zero action.

    ``hold_prob`` must lie in [0, 1); 0 is SAC unchanged (no random numbers are drawn). The holds are
    drawn from a generator seeded with the model's ``seed``, so a run is reproducible.
    """

    def __init__(self, *args: Any, hold_prob: float = 0.0, **kwargs: Any) -> None:
        """``hold_prob``: the probability that a training step's action is replaced by a hold."""
        hold_prob = float(hold_prob)
        if not 0.0 <= hold_prob < 1.0:
            raise ValueError(f"hold_prob must be in [0, 1), got {hold_prob}")
        self.hold_prob = hold_prob
        super().__init__(*args, **kwargs)
        if not hasattr(self, "_hold_rng"):  # set_random_seed seeds it when the model is set up
            self._hold_rng = np.random.default_rng(self.seed)

    def _excluded_save_params(self) -> list[str]:
        """The generator is not saved (a loaded model is evaluated, or reseeded by ``set_random_seed``)."""
        return [*super()._excluded_save_params(), "_hold_rng"]

    def set_random_seed(self, seed: int | None = None) -> None:
        """Seed SB3's generators and the holds' generator."""
        super().set_random_seed(seed)
        self._hold_rng = np.random.default_rng(seed)

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """SAC's exploration action, replaced by the box centre (scaled action 0) with ``hold_prob``."""
        action, buffer_action = super()._sample_action(learning_starts, action_noise, n_envs)
        if self.hold_prob > 0.0:
            hold = self._hold_rng.random(n_envs) < self.hold_prob
            if hold.any():
                buffer_action = np.array(buffer_action, copy=True)
                buffer_action[hold] = 0.0
                action = self.policy.unscale_action(buffer_action)
        return action, buffer_action

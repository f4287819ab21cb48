"""The certified reference trajectory in control-step time: where the fingers should be after k steps.

A plan's waypoints are joined by straight segments along which all fingers move *synchronously*
(one common parameter s in [0, 1] per segment, the verifier's semantics). In the environment a
finger moves at most ``max_step_travel = speed_limit / control_hz`` per control step, so segment t
takes ``k_t = ceil(max_n |p_{n,t+1} - p_{n,t}| / (speed_fraction * max_step_travel))`` whole control
steps (the slowest finger sets the pace) and after j of them the fingers are at s = j / k_t. After
the last segment the reference holds the goal waypoints.

Used by the certified expert (``agents.expert``) and by the tracking reward of the certifier
oracle (``grasp_env.oracle``); both therefore agree on "the certified trajectory at the same time".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Fraction of the speed limit at which the slowest finger follows a plan (headroom for corrections).
DEFAULT_SPEED_FRACTION = 0.95
#: Relative slack when counting control steps (a segment of exactly k steps is not rounded to k+1).
STEP_COUNT_RTOL = 1e-9


@dataclass(frozen=True)
class TimedPlan:
    """Waypoints with a whole number of control steps per segment."""

    waypoints: np.ndarray  # (T+1, N, 2) world frame
    steps_per_segment: tuple[int, ...]  # k_t >= 1 (0 only for a zero-length segment)

    @property
    def n_steps(self) -> int:
        """Control steps until the goal waypoint is reached."""
        return int(sum(self.steps_per_segment))

    @property
    def boundaries(self) -> np.ndarray:
        """Control step at which each waypoint is reached, shape (T+1,)."""
        return np.concatenate([[0], np.cumsum(self.steps_per_segment)]).astype(int)

    def position(self, step: int) -> np.ndarray:
        """Reference finger positions (N, 2) after ``step`` control steps (held at the goal afterwards)."""
        if step <= 0:
            return self.waypoints[0].copy()
        if step >= self.n_steps:
            return self.waypoints[-1].copy()
        b = self.boundaries
        t = int(np.searchsorted(b, step, side="right") - 1)
        s = (step - b[t]) / self.steps_per_segment[t]
        return (1.0 - s) * self.waypoints[t] + s * self.waypoints[t + 1]

    def trajectory(self, n_steps: int | None = None) -> np.ndarray:
        """Reference positions after 0..n_steps control steps, shape (n_steps + 1, N, 2)."""
        n = self.n_steps if n_steps is None else int(n_steps)
        return np.stack([self.position(k) for k in range(n + 1)])


def timed_plan(waypoints: np.ndarray, max_step_travel: float, speed_fraction: float = 1.0) -> TimedPlan:
    """Time ``waypoints`` (T+1, N, 2) at ``speed_fraction`` of the per-step travel limit (metres)."""
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 3 or w.shape[2] != 2 or w.shape[0] < 1:
        raise ValueError(f"waypoints must have shape (T+1, N, 2), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("waypoints must be finite")
    if not (max_step_travel > 0 and math.isfinite(max_step_travel)):
        raise ValueError(f"max_step_travel must be positive, got {max_step_travel}")
    if not (0 < speed_fraction <= 1):
        raise ValueError(f"speed_fraction must be in (0, 1], got {speed_fraction}")
    step = speed_fraction * max_step_travel
    moves = np.linalg.norm(np.diff(w, axis=0), axis=2).max(axis=1) if len(w) > 1 else np.zeros(0)
    counts = tuple(int(math.ceil(m / step * (1.0 - STEP_COUNT_RTOL))) if m > 0 else 0 for m in moves)
    wp = w.copy()
    wp.setflags(write=False)
    return TimedPlan(wp, counts)

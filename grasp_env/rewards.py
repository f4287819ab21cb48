"""Pose error, the success test, the built-in rewards and the certifier-oracle reward hook.

Definitions (all deterministic functions of the simulator state):

* **Pose error** to the goal ``g``: translation ``e_t = ||(x, y) - (g_x, g_y)||`` (m) and rotation
  ``e_r = |wrap(theta - g_theta)|`` (rad, wrapped to [0, pi]), both taken to the symmetric copy of
  the pose nearest the goal (the shape's rotational symmetry group, :mod:`certifier.geometry.symmetry`):
  poses that place the same set are the same pose.
* **Immobilised** (probe test): with the fingers held where they are, every probe displacement
  ``delta_u = (u_x eps_t, u_y eps_t, u_theta eps_r) / ||u||`` for the 26 directions
  ``u in {-1, 0, 1}^3 \\ {0}`` makes some finger penetrate the object at least ``probe_penetration``
  deeper than it does now. This is a finite local test, not a certificate: it says that the
  object cannot move by the probe size in any probe direction.
* **Success**: ``e_t <= success_translation_tol`` and ``e_r <= success_rotation_tol`` and immobilised.
* ``"sparse"`` reward: 1.0 on success, else 0.0.
* ``"dense"`` reward: ``float(success) - 0.5 * (e_t / workspace_half_width + e_r / pi)``, in
  [-1, 1]; the cost part is 0 at the goal and -1 at the farthest corner of the workspace turned
  by pi.
* ``"certificate"`` / ``"tracking"``: supplied by a :class:`RewardOracle` (the certifier oracle,
  :mod:`grasp_env.oracle`); without one, the environment refuses these modes with
  :class:`OracleUnavailableError`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from certifier.geometry.distance import ShapeDistance
from certifier.geometry.primitives import wrap_angle
from certifier.geometry.symmetry import Symmetry
from grasp_env.config import EnvConfig


class OracleUnavailableError(ValueError):
    """A reward mode needs a certifier oracle that was not supplied (or is not implemented yet)."""


@runtime_checkable
class RewardOracle(Protocol):
    """What the environment needs from a certifier oracle for ``"certificate"``/``"tracking"`` rewards."""

    def reset(self, certificate: Any, shape: Any, config: EnvConfig) -> None:
        """Start an episode (certificate may be ``None``)."""

    def reward(self, object_pose: np.ndarray, fingers: np.ndarray,
               step: int) -> tuple[float, dict[str, float]]:
        """Reward of the state after ``step`` control steps, and named terms (same keys every call)."""


def pose_error(
    pose: Sequence[float], goal: Sequence[float], symmetry: Symmetry | None = None
) -> tuple[float, float]:
    """Translation (m) and absolute rotation (rad) error of ``pose`` to ``goal`` (Python floats).

    With the shape's ``symmetry`` (:func:`certifier.geometry.symmetry.symmetry_group`) the pose is
    compared through its symmetric copy nearest the goal: a square a quarter turn off is on the goal.
    """
    if symmetry is not None and symmetry.order > 1:
        return symmetry.distance(pose, goal)
    et = math.hypot(float(pose[0]) - goal[0], float(pose[1]) - goal[1])
    return et, abs(wrap_angle(float(pose[2]) - goal[2]))


def probe_directions() -> np.ndarray:
    """The 26 unit directions of {-1, 0, 1}^3 without 0, shape (26, 3)."""
    u = np.array([d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)])
    return u / np.linalg.norm(u, axis=1, keepdims=True)


class SuccessTest:
    """Pose tolerance plus the immobilisation probe, for one shape and configuration."""

    def __init__(self, distance: ShapeDistance, config: EnvConfig) -> None:
        """Precompute the probe displacements."""
        self._distance = distance
        self._cfg = config
        scale = np.array([config.probe_translation, config.probe_translation, config.probe_rotation])
        # row 0: the current pose; rows 1..26: the probe displacements
        self._deltas = np.vstack([np.zeros(3), probe_directions() * scale])
        self._last_key: tuple[bytes, bytes] | None = None
        self._last_answer = False

    def within_tolerance(self, et: float, er: float) -> bool:
        """Whether the pose error is inside the success tolerance."""
        return et <= self._cfg.success_translation_tol and er <= self._cfg.success_rotation_tol

    def immobilised(self, pose: np.ndarray, fingers: np.ndarray) -> bool:
        """The probe test of the module docstring (the last answer is reused for a bit-identical state)."""
        key = (pose.tobytes(), np.asarray(fingers, dtype=float).tobytes())
        if key != self._last_key:
            self._last_key, self._last_answer = key, self._probe(pose, fingers)
        return self._last_answer

    def _probe(self, pose: np.ndarray, fingers: np.ndarray) -> bool:
        sd = self._distance.signed_distance(pose[None, :] + self._deltas, fingers)
        depth = self._cfg.finger_radius - sd
        now = np.maximum(depth[0], 0.0)
        deeper = (depth[1:] - now[None, :]) >= self._cfg.probe_penetration
        return bool(np.all(deeper.any(axis=1)))

    def __call__(self, pose: Sequence[float], fingers: np.ndarray, et: float, er: float) -> bool:
        """Success: within tolerance and immobilised (the probe runs only inside the tolerance)."""
        return self.within_tolerance(et, er) and self.immobilised(np.asarray(pose, dtype=float), fingers)


def builtin_reward(mode: str, success: bool, et: float, er: float, config: EnvConfig) -> tuple[float, dict]:
    """Reward and its terms for ``"sparse"`` or ``"dense"`` (see the module docstring)."""
    cost = float(0.5 * (et / config.workspace_half_width + er / math.pi))
    if mode == "sparse":
        return float(success), {"success": float(success), "pose_cost": cost}
    if mode == "dense":
        return float(success) - cost, {"success": float(success), "pose_cost": cost}
    raise ValueError(f"not a built-in reward mode: {mode!r}")

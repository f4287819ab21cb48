"""The certified expert: a sensorless policy that executes a verifier-certified plan in the environment.

The plan is open loop *in the object* (the object is never sensed) but the fingers are: at every
control step the expert reads the finger positions from the proprioceptive observation and commands
the displacement that brings them onto the reference trajectory of :mod:`grasp_env.reference` at the
next control step. The reference moves all fingers synchronously along the certified straight
segments (one common parameter per segment), each segment lasting a whole number of control steps
set by the slowest finger at ``speed_fraction`` of the speed limit; after the last waypoint the
expert holds the goal grasp.

Time comes from the observation's elapsed fraction (``step / episode_steps``), so the policy is a
pure function of the observation: it works on batches (``predict`` of stacked observations, as
stable-baselines3 does for vectorised environments) and needs no reset between episodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.base import Agent, speed_clip
from grasp_env.config import EnvConfig
from grasp_env.reference import DEFAULT_SPEED_FRACTION, TimedPlan, timed_plan


@dataclass(frozen=True)
class ExpertConfig:
    """Options of :class:`CertifiedExpert`."""

    #: Fraction of the speed limit used by the slowest finger (the rest is headroom for corrections).
    speed_fraction: float = DEFAULT_SPEED_FRACTION
    #: Largest distance (m) between the sensed fingers and the certificate's first waypoints at step 0;
    #: farther means the episode did not start from the certified configuration (an error).
    start_tolerance: float = 1e-6


class CertifiedExpert(Agent):
    """Follows a certificate's waypoints from proprioception only (see the module docstring)."""

    name = "expert"

    def __init__(
        self, certificate: Any, config: EnvConfig | Any, options: ExpertConfig = ExpertConfig()
    ) -> None:
        """Build from a certificate and an :class:`EnvConfig` (or an environment, whose config is used).

        Raises ``ValueError`` when the certificate is not certified, does not match the
        environment's fingers, or does not fit into one episode at the speed limit.
        """
        cfg = _env_config(config)
        if not bool(getattr(certificate, "is_certified", False)):
            raise ValueError(
                "the certificate is not certified by the independent verifier; refusing to follow it"
            )
        wp = np.asarray(certificate.waypoints, dtype=float)
        if wp.ndim != 3 or wp.shape[1] != cfg.n_fingers or wp.shape[2] != 2:
            raise ValueError(
                f"the certificate's waypoints have shape {wp.shape}, the environment has "
                f"{cfg.n_fingers} fingers"
            )
        if abs(float(certificate.finger_radius) - cfg.finger_radius) > 1e-12:
            raise ValueError(
                f"the certificate assumes finger_radius={certificate.finger_radius}, the environment "
                f"{cfg.finger_radius}"
            )
        if cfg.obs_type == "pixels":
            raise ValueError(
                "the certified expert needs the finger positions: use obs_type 'proprio', 'state' "
                "or 'pixels_proprio'"
            )
        self.certificate = certificate
        self.config = cfg
        self.options = options
        self.plan: TimedPlan = timed_plan(wp, cfg.max_step_travel, options.speed_fraction)
        if self.plan.n_steps > cfg.episode_steps:
            raise ValueError(
                f"the certified plan needs {self.plan.n_steps} control steps at the speed limit, "
                f"the episode has only {cfg.episode_steps}; raise episode_steps"
            )
        self._reference = self.plan.trajectory(cfg.episode_steps + 1)
        self._limit = cfg.workspace_half_width - cfg.finger_radius

    @property
    def n_steps(self) -> int:
        """Control steps until the goal grasp is reached (the expert holds it afterwards)."""
        return self.plan.n_steps

    def decode(self, observation: Any) -> tuple[np.ndarray, int]:
        """Finger positions (N, 2) in metres and the elapsed control steps from one observation."""
        obs = observation["agent_pos"] if isinstance(observation, dict) else observation
        obs = np.asarray(obs, dtype=float).reshape(-1)
        n = 2 * self.config.n_fingers
        if obs.shape[0] < n + 1:
            raise ValueError(
                f"observation of length {obs.shape[0]} has no proprioceptive part of length {n + 1}"
            )
        fingers = obs[:n].reshape(-1, 2) * self.config.workspace_half_width
        step = int(round(float(obs[n]) * self.config.episode_steps))
        return fingers, step

    def act(self, observation: Any) -> np.ndarray:
        """The action moving the fingers onto the reference at the next control step."""
        fingers, step = self.decode(observation)
        if step == 0 and np.abs(fingers - self._reference[0]).max() > self.options.start_tolerance + 1e-7:
            raise ValueError(
                "the fingers do not start at the certificate's first waypoints; reset the environment "
                "with this certificate (reset(options={'certificate': cert}))"
            )
        target = self._reference[min(step + 1, len(self._reference) - 1)]
        cfg = self.config
        if cfg.action_mode == "absolute":
            action = target / self._limit
        else:
            action = speed_clip((target - fingers) / cfg.max_step_travel, box=False)  # keeps directions
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """SB3-style ``(action, state)``; a batch of observations (leading axis) gives a batch of actions."""
        obs = observation["agent_pos"] if isinstance(observation, dict) else observation
        arr = np.asarray(obs)
        if arr.ndim == 2:
            return np.stack([self.act(row) for row in arr]), state
        return self.act(observation), state


def _env_config(config: Any) -> EnvConfig:
    """The :class:`EnvConfig` of an environment (possibly wrapped) or the config itself."""
    if isinstance(config, EnvConfig):
        return config
    inner = getattr(config, "unwrapped", config)
    cfg = getattr(inner, "config", None)
    if not isinstance(cfg, EnvConfig):
        raise ValueError("CertifiedExpert needs an EnvConfig or a SensorlessGrasp environment")
    return cfg

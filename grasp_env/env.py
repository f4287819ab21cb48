"""``SensorlessGraspEnv``: point-like disk fingers grasp a planar object whose initial pose is uncertain.

## Description
A top-down table (pymunk) holds one rigid object, a union of convex polygons from the certifier's
shape library, and N kinematic disk fingers. The object's initial pose is drawn from an uncertain
set around the nominal pose (0, 0, 0); the task is to bring it to the goal pose (0, 0, 0 by
default) and immobilise it there. In the default, sensorless observation the agent sees only its
own fingers: an open-loop certified plan (``certifier``) solves the task for every pose of a
certified initial set. Units: metres, radians, seconds.

## Action Space
``Box(-1, 1, (N, 2), float32)``. ``action_mode="delta"`` (default): the displacement of each finger
in this control step is ``a * speed_limit / control_hz``, shortened to that length if longer (so the
Euclidean speed never exceeds ``speed_limit``). ``action_mode="absolute"``: ``a`` is a target
position ``a * (workspace_half_width - finger_radius)``, approached in a straight line at most at the
speed limit. Targets are clamped to the workspace. During a control step all fingers move at
constant velocity along straight segments, parametrised by one common s in [0, 1], and end exactly
on their targets. Actions outside [-1, 1] are clipped; NaN/inf actions or a wrong shape raise
``ValueError`` and leave the simulation untouched.

## Observation Space (``obs_type``)
* ``"proprio"`` (default, sensorless): float32 ``(2N + 1,)``: finger positions divided by
  ``workspace_half_width`` (in [-1, 1]), then the elapsed fraction ``step / episode_steps`` in [0, 1].
* ``"state"`` (privileged): proprio followed by the object ``x / w``, ``y / w`` (clipped to [-1, 1])
  and ``cos(theta)``, ``sin(theta)``: float32 ``(2N + 5,)``.
* ``"pixels"``: uint8 ``(obs_size, obs_size, 3)`` frame of the scene.
* ``"pixels_proprio"``: ``Dict(pixels=..., agent_pos=<proprio>)`` (LeRobot-style key names).

## Rewards (``reward_mode``)
``"sparse"``: 1 on success, else 0. ``"dense"``: ``success - 0.5 (e_t / w + e_r / pi)``.
``"certificate"`` and ``"tracking"`` come from a certifier oracle passed as ``reward_oracle=``
(:class:`grasp_env.rewards.RewardOracle`), by default :class:`grasp_env.oracle.CertifierOracle`
(``"tracking"`` with it needs a certificate at construction). See :mod:`grasp_env.rewards` and
:mod:`grasp_env.oracle` for the exact definitions.

## Success Criteria
Translation error <= ``success_translation_tol`` (1 mm), rotation error <= ``success_rotation_tol``
(0.03 rad), and the object immobilised by the fingers (probe test, :mod:`grasp_env.rewards`).
``info["is_success"]`` is this test on the current state; the episode's outcome is its value at
the last step.

## Starting State
Object pose: sampled with ``self.np_random`` from ``init_pose_set`` (a pose box by default), or from
the certified initial set of a certificate (its slices or its inscribed box); poses closer than
``min_initial_clearance`` to a finger disk are redrawn. Fingers: the certificate's first
waypoints, else the open hand of :mod:`grasp_env.initial`.

## Episode End
Terminated on success in a step in which the hand is at rest (no finger faster than
``success_rest_speed``, 1 mm/s), for ``success_rest_steps`` consecutive steps (1 by default), when
the object centre leaves the workspace square, or when the crush guard stopped the hand
(``info["crushed"]``: the fingers pinch the object and would have to penetrate it deeper than
``crush_penetration``; the fingers stay where they stopped and the step is no success). Truncated after
``episode_steps`` control steps (the environment does this itself; ``gym.make(...,
max_episode_steps=k)`` adds a ``TimeLimit`` as usual).

## Reset Options
``{"initial_pose": [x, y, theta]}`` (must not overlap a finger), ``{"certificate": cert}`` (for this
episode; same checks as the constructor's ``certificate=``).

## Info
Same keys at reset and every step: ``object_pose`` (x, y, theta wrapped), ``goal_pose``,
``fingers`` (N, 2), ``translation_error``, ``rotation_error``, ``is_success``, ``n_contacts``
(finger-object contact points), ``penetration`` (the deepest finger penetration, m, exact: signed
distance of the finger centre to the object polygon minus the radius), ``crushed`` (the crush guard
stopped the hand in this step), ``reward_terms`` (dict).

## Physics
See :mod:`grasp_env.physics`: quasi-static table by default (``table_model="quasi_static"``), or
Coulomb table friction (``"coulomb"``); velocity-driven kinematic fingers whose pymunk steps are
sized from their motion relative to the object, and a crush guard that bounds the penetration by
``crush_penetration`` for any action sequence (no finger passes through the object). The space
is rebuilt at every reset, so seed + actions replay bit-identically. A pickled environment
continues from the same state but, as with any copied pymunk space, not bit-identically (contact
warm-starts are lost).

## Version History
* v0: initial version.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from certifier.geometry import Shape, get_shape
from certifier.geometry.distance import ShapeDistance
from certifier.geometry.symmetry import symmetry_group
from certifier.pose_set import PoseSet
from grasp_env.config import ORACLE_REWARD_MODES, EnvConfig
from grasp_env.initial import (
    certificate_pose_set,
    check_certificate,
    check_explicit_pose,
    config_pose_set,
    load_certificate,
    open_hand,
    sample_pose,
)
from grasp_env.physics import GraspScene
from grasp_env.rewards import (
    OracleUnavailableError,
    RewardOracle,
    SuccessTest,
    builtin_reward,
    pose_error,
    wrap_angle,
)

RESET_OPTIONS = ("initial_pose", "certificate")
#: An object pose ``(x, y, theta)`` as Python floats.
Pose3 = tuple[float, float, float]
#: Distance (m) below which a finger counts as on its waypoint (float32 actions resolve ~1e-10 m).
WAYPOINT_TOL = 1e-9


def resolve_shape(spec: str | dict) -> Shape:
    """A library name, ``random:SEED[:N]``, a shape JSON path, or a shape dict -> :class:`Shape`."""
    if isinstance(spec, dict):
        return Shape.from_dict(spec)
    if spec.endswith(".json") or Path(spec).is_file():
        return Shape.from_json(Path(spec))
    return get_shape(spec)


def _largest_move(before: list[tuple[float, float]], after: list[tuple[float, float]]) -> float:
    """Largest finger displacement (m) between two lists of finger positions."""
    return max(math.hypot(bx - ax, by - ay) for (bx, by), (ax, ay) in zip(before, after, strict=True))


class SensorlessGraspEnv(gym.Env):
    """See the module docstring (Gymnasium-style sections)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, certificate: Any = None,
                 reward_oracle: RewardOracle | None = None, **kwargs: Any) -> None:
        """Build from :class:`~grasp_env.config.EnvConfig` keyword arguments.

        ``certificate`` may be a path (stored in the config) or a certificate object;
        ``reward_oracle`` supplies the ``"certificate"``/``"tracking"`` rewards.
        """
        if isinstance(certificate, str | Path):
            kwargs["certificate"] = str(certificate)
            certificate = None
        self.config = cfg = EnvConfig.from_kwargs(**kwargs)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']} "
                             f"('human' is provided by gym.make through HumanRendering), got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": cfg.control_hz}
        self.shape = resolve_shape(cfg.shape)
        if cfg.reward_mode in ORACLE_REWARD_MODES:
            if reward_oracle is None:
                if cfg.reward_mode == "tracking" and certificate is None and cfg.certificate is None:
                    raise OracleUnavailableError(
                        "reward_mode='tracking' needs a certificate (certificate=...): "
                        "without one the certified trajectory is not available"
                    )
                from grasp_env.oracle import CertifierOracle  # the default certifier oracle

                reward_oracle = CertifierOracle()
            if not isinstance(reward_oracle, RewardOracle):
                raise ValueError("reward_oracle must implement reset(certificate, shape, config) and "
                                 "reward(object_pose, fingers, step) -> (float, dict)")
        self._oracle = reward_oracle
        self._distance = ShapeDistance(self.shape)
        self._success = SuccessTest(self._distance, cfg)
        self._symmetry = symmetry_group(self.shape)  # success and errors modulo the shape's symmetry
        self._rest_travel = cfg.rest_step_travel
        self._rest_needed = cfg.success_rest_steps
        self._default_pose_set = config_pose_set(cfg)
        self._default_certificate = None
        if certificate is None and cfg.certificate is not None:
            certificate = load_certificate(cfg.certificate)
        if certificate is not None:
            check_certificate(certificate, self.shape, cfg)
            self._default_certificate = certificate
        else:
            open_hand(self.shape, cfg, self._default_pose_set)  # fail at construction, not at reset
        self._limit = cfg.workspace_half_width - cfg.finger_radius
        self._inv_w = 1.0 / cfg.workspace_half_width
        self._max_travel = cfg.max_step_travel
        self._absolute = cfg.action_mode == "absolute"
        self._goal = cfg.goal_pose
        self._renderer = None
        self._scene: GraspScene | None = None
        self._step = 0
        self._rest_steps = 0  # consecutive steps with success and the hand at rest
        self._certificate = None
        self._pose_set: PoseSet = self._default_pose_set
        self.action_space = spaces.Box(-1.0, 1.0, (cfg.n_fingers, 2), np.float32)
        self.observation_space = self._make_observation_space()

    # -----------------------------------------------------------------------------------------
    def _make_observation_space(self) -> spaces.Space:
        n = 2 * self.config.n_fingers
        proprio = spaces.Box(np.r_[-np.ones(n), 0.0].astype(np.float32), np.ones(n + 1, np.float32),
                             dtype=np.float32)
        pixels = spaces.Box(0, 255, (self.config.obs_size, self.config.obs_size, 3), np.uint8)
        obs_type = self.config.obs_type
        if obs_type == "proprio":
            return proprio
        if obs_type == "state":
            return spaces.Box(np.r_[proprio.low, -np.ones(4)].astype(np.float32), np.ones(n + 5, np.float32),
                              dtype=np.float32)
        if obs_type == "pixels":
            return pixels
        return spaces.Dict({"pixels": pixels, "agent_pos": proprio})

    def _get_renderer(self):
        if self._renderer is None:
            from grasp_env.render import Renderer

            cfg = self.config
            self._renderer = Renderer(self.shape, cfg.workspace_half_width, cfg.finger_radius, cfg.goal_pose)
        return self._renderer

    def _frame(self, size: int) -> np.ndarray:
        assert self._scene is not None
        init = self._pose_set if self.config.render_initial_set else None
        return self._get_renderer().frame(size, self._scene.object_pose, self._scene.finger_positions, init)

    def _proprio(self) -> np.ndarray:
        inv_w = self._inv_w
        vals = [c * inv_w for p in self._scene.finger_list for c in p]
        vals.append(min(self._step / self.config.episode_steps, 1.0))
        return np.array(vals, dtype=np.float32)

    def _observation(self, pose: Pose3) -> Any:
        obs_type = self.config.obs_type
        if obs_type == "pixels":
            return self._frame(self.config.obs_size)
        proprio = self._proprio()
        if obs_type == "proprio":
            return proprio
        if obs_type == "state":
            w = self.config.workspace_half_width
            x, y, th = pose
            extra = (min(max(x / w, -1.0), 1.0), min(max(y / w, -1.0), 1.0), math.cos(th), math.sin(th))
            return np.concatenate([proprio, np.array(extra, dtype=np.float32)])
        return {"pixels": self._frame(self.config.obs_size), "agent_pos": proprio}

    def _evaluate(self) -> tuple[Pose3, dict[str, Any], bool]:
        """Object pose (floats, theta wrapped), the info dict and success, from the current scene."""
        scene = self._scene
        x, y, th = scene.pose_tuple()
        pose = (x, y, wrap_angle(th))
        et, er = pose_error(pose, self._goal, self._symmetry)
        fingers = scene.finger_positions
        success = self._success(pose, fingers, et, er)
        crushed = scene.crushed
        success = success and not crushed
        info = {
            "object_pose": np.array(pose),
            "goal_pose": np.array(self._goal),
            "fingers": fingers,
            "translation_error": et,
            "rotation_error": er,
            "is_success": success,
            "n_contacts": scene.contacts(),
            "penetration": scene.penetration(),
            "crushed": crushed,
        }
        return pose, info, success

    def _reward(self, pose: Pose3, info: dict[str, Any]) -> tuple[float, dict[str, float]]:
        mode = self.config.reward_mode
        if mode in ORACLE_REWARD_MODES:
            reward, terms = self._oracle.reward(np.array(pose), info["fingers"].copy(), self._step)
            return float(reward), dict(terms)
        return builtin_reward(mode, info["is_success"], info["translation_error"], info["rotation_error"],
                              self.config)

    # -----------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        """Start an episode; see "Reset Options" in the module docstring."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; valid: {list(RESET_OPTIONS)}")
        cfg = self.config
        cert = self._default_certificate
        if options.get("certificate") is not None:
            cert = load_certificate(options["certificate"])
            check_certificate(cert, self.shape, cfg)
        if cert is not None:
            fingers = np.asarray(cert.waypoints, dtype=float)[0].copy()
            self._pose_set = certificate_pose_set(cert, cfg)
        else:
            self._pose_set = self._default_pose_set
            fingers = open_hand(self.shape, cfg, self._pose_set)
        if options.get("initial_pose") is not None:
            pose = check_explicit_pose(options["initial_pose"], fingers, self._distance, cfg)
        else:
            pose = sample_pose(self.np_random, self._pose_set, fingers, self._distance, cfg)
        self._certificate = cert
        self._scene = GraspScene(self.shape, cfg, pose, fingers)
        self._step = 0
        self._rest_steps = 0
        if self._oracle is not None and cfg.reward_mode in ORACLE_REWARD_MODES:
            self._oracle.reset(cert, self.shape, cfg)
        pose, info, _ = self._evaluate()
        info["reward_terms"] = self._reward(pose, info)[1]
        return self._observation(pose), info

    def _targets(self, action: Any) -> list[tuple[float, float]]:
        """Validated, clipped action -> finger targets, honouring the speed limit and the workspace.

        Pure Python on the (N, 2) numbers: for a handful of fingers this is several times faster
        than the equivalent numpy calls.
        """
        if type(action) is not np.ndarray or action.dtype.kind != "f":
            try:
                action = np.asarray(action, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"action must be numeric with shape {self.action_space.shape}") from exc
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        rows = action.tolist()  # exact float32 -> Python float
        if not all(math.isfinite(v) for row in rows for v in row):
            raise ValueError("action contains NaN or inf; the simulation was not stepped")
        step, lim, absolute = self._max_travel, self._limit, self._absolute
        step2 = step * step
        targets = []
        # conditional expressions instead of min/max: faster on this hot path
        for (px, py), (ax, ay) in zip(self._scene.finger_list, rows, strict=True):
            ax = -1.0 if ax < -1.0 else (1.0 if ax > 1.0 else ax)
            ay = -1.0 if ay < -1.0 else (1.0 if ay > 1.0 else ay)
            if absolute:
                dx, dy = ax * lim - px, ay * lim - py
            else:
                dx, dy = ax * step, ay * step
            n2 = dx * dx + dy * dy
            if n2 > step2:
                k = step / math.sqrt(n2)
                dx, dy = dx * k, dy * k
            x, y = px + dx, py + dy
            targets.append((-lim if x < -lim else (lim if x > lim else x),
                            -lim if y < -lim else (lim if y > lim else y)))
        return targets

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        """Advance one control step (see "Physics" in the module docstring)."""
        if self._scene is None:
            raise RuntimeError("call reset() before step()")
        before = self._scene.finger_list
        crushed = self._scene.move_fingers_unchecked(self._targets(action))
        self._step += 1
        pose, info, success = self._evaluate()
        reward, terms = self._reward(pose, info)
        info["reward_terms"] = terms
        w = self.config.workspace_half_width
        at_rest = success and _largest_move(before, self._scene.finger_list) <= self._rest_travel
        self._rest_steps = self._rest_steps + 1 if at_rest else 0
        terminated = crushed or self._rest_steps >= self._rest_needed or abs(pose[0]) > w or abs(pose[1]) > w
        truncated = bool(not terminated and self._step >= self.config.episode_steps)
        return self._observation(pose), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An ``(render_size, render_size, 3)`` uint8 frame in ``"rgb_array"`` mode, else ``None``."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        if self._scene is None:
            raise RuntimeError("call reset() before render()")
        return self._frame(self.config.render_size)

    def close(self) -> None:
        """Release the renderer (safe to call more than once)."""
        self._renderer = None

    def action_toward(self, targets: Any) -> np.ndarray:
        """The delta action that moves all fingers toward ``targets`` (N, 2) with one common s.

        Every finger moves along its straight segment to its target by the same fraction
        ``s = min(1, step / longest)`` of the way, where ``longest`` is the longest remaining segment:
        repeated calls follow a certificate's synchronous segment at the speed limit and end on the
        waypoint to float32 resolution of the action (< 1 nm; treat a waypoint as reached when
        every finger is within :data:`WAYPOINT_TOL` of it). Only for ``action_mode="delta"``.
        """
        if self._absolute:
            raise ValueError("action_toward() builds delta actions; this environment uses "
                             "action_mode='absolute'")
        if self._scene is None:
            raise RuntimeError("call reset() before action_toward()")
        goal = np.asarray(targets, dtype=float)
        if goal.shape != self.action_space.shape or not np.all(np.isfinite(goal)):
            raise ValueError(f"targets must be finite with shape {self.action_space.shape}")
        d = goal - self._scene.finger_positions
        longest = float(np.linalg.norm(d, axis=1).max())
        if longest > self._max_travel:
            d *= self._max_travel / longest
        return (d / self._max_travel).astype(np.float32)

    @property
    def certificate(self) -> Any:
        """The certificate of the current episode (or ``None``)."""
        return self._certificate

    @property
    def scene(self) -> GraspScene | None:
        """The pymunk scene of the current episode (for experts, tests and benchmarks)."""
        return self._scene

"""Initial conditions: certificates, pose sets, the open-hand finger placement and pose sampling.

* A certificate is duck-typed on the project contract (``shape``, ``n_fingers``, ``finger_radius``,
  ``waypoints`` (T+1, N, 2), ``initial_set``, ``is_certified``); :func:`check_certificate` refuses
  one that is malformed (:class:`FormatError`), not certified, or made for another shape, finger
  count or finger radius (``ValueError``).
* Open hand (no certificate): the N fingers sit on a circle around the nominal pose, at angles
  ``pi/2 + 2 pi k / N``, with radius ``reach + finger_radius + open_hand_margin`` where ``reach`` is
  the farthest distance from the origin that the object can cover from any pose of the initial set
  (largest translation of the set plus the shape's circumradius). So no initial pose can touch a
  finger, whatever its orientation.
* Sampling draws from the set with the environment's generator and redraws poses whose gap to a
  finger disk is below ``min_initial_clearance`` (relevant for certificate fingers, which may start
  a few millimetres from the object).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from certifier.errors import FormatError
from certifier.geometry import Shape, shape_digest
from certifier.geometry.distance import ShapeDistance
from certifier.pose_set import PoseBox, PoseSet, SlicedPoseSet, pose_set_from_dict
from grasp_env.config import EnvConfig

CERTIFICATE_FIELDS = ("shape", "n_fingers", "finger_radius", "waypoints", "initial_set", "is_certified")


def load_certificate(source: Any) -> Any:
    """A certificate object from a path or the certificate's JSON text (via ``certifier.certificate``),
    or the object itself.

    The JSON text (``Certificate.to_json()``; recognised by its leading ``{``) makes an environment
    spec self-contained: Minari datasets store it, so they recover their environment anywhere.
    """
    if isinstance(source, str) and source.lstrip().startswith("{"):
        from certifier.certificate import Certificate

        return Certificate.from_json(source)
    if isinstance(source, str | Path):
        if not Path(source).is_file():
            raise FormatError(f"certificate file not found: {source}")
        try:
            from certifier.certificate import Certificate
        except ImportError as exc:  # the certificate module lands in a parallel issue
            raise FormatError(f"cannot load certificate {source}: "
                              "certifier.certificate is not available") from exc
        return Certificate.from_json(str(source))
    return source


def check_certificate(cert: Any, shape: Shape, config: EnvConfig) -> np.ndarray:
    """Validate ``cert`` against the environment; returns its waypoints as a float (T+1, N, 2) array."""
    missing = [f for f in CERTIFICATE_FIELDS if not hasattr(cert, f)]
    if missing:
        raise FormatError(f"malformed certificate: missing field(s) {missing}")
    try:
        waypoints = np.asarray(cert.waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"malformed certificate: waypoints are not numeric ({exc})") from exc
    if waypoints.ndim != 3 or waypoints.shape[2] != 2 or waypoints.shape[0] < 1:
        raise FormatError("malformed certificate: waypoints must have shape (T+1, N, 2), "
                          f"got {waypoints.shape}")
    if not np.all(np.isfinite(waypoints)):
        raise FormatError("malformed certificate: waypoints contain NaN or inf")
    if not bool(cert.is_certified):
        raise ValueError("the certificate is not certified (not all verifier verdicts are CERTIFIED); "
                         "refusing it")
    if not isinstance(cert.initial_set, PoseBox | SlicedPoseSet):
        raise FormatError("malformed certificate: initial_set must be a PoseBox or SlicedPoseSet")
    if not isinstance(cert.shape, Shape) or shape_digest(cert.shape) != shape_digest(shape):
        name = getattr(cert.shape, "name", "?")
        raise ValueError(f"the certificate is for shape {name!r}, the environment simulates {shape.name!r}")
    if int(cert.n_fingers) != config.n_fingers or waypoints.shape[1] != config.n_fingers:
        raise ValueError(f"the certificate has {cert.n_fingers} fingers (waypoints: {waypoints.shape[1]}), "
                         f"the environment {config.n_fingers}; pass n_fingers={cert.n_fingers}")
    if abs(float(cert.finger_radius) - config.finger_radius) > 1e-12:
        raise ValueError(f"the certificate assumes finger_radius={cert.finger_radius}, the environment "
                         f"{config.finger_radius}; pass finger_radius={cert.finger_radius}")
    goal = getattr(cert, "goal_pose", config.goal_pose)
    if not np.allclose(np.asarray(goal, dtype=float), config.goal_pose, rtol=0.0, atol=1e-9):
        raise ValueError(f"the certificate's goal pose {tuple(goal)} differs from the environment's "
                         f"goal_pose {config.goal_pose}")
    limit = config.workspace_half_width - config.finger_radius
    if np.abs(waypoints).max() > limit + 1e-12:
        raise ValueError(f"certificate waypoints leave the workspace (|coordinate| > {limit:.4g} m)")
    return waypoints


def certificate_pose_set(cert: Any, config: EnvConfig) -> PoseSet:
    """The set to sample from a certificate: its slices or its inscribed box (``certificate_sampling``)."""
    init = cert.initial_set
    if config.certificate_sampling == "inscribed_box" and isinstance(init, SlicedPoseSet):
        if init.inscribed_box is None:
            raise FormatError("the certificate's initial set has no inscribed box; "
                              "use certificate_sampling='slices'")
        return init.inscribed_box
    return init


def config_pose_set(config: EnvConfig) -> PoseSet:
    """The configured initial set (raises :class:`FormatError` when malformed)."""
    if not isinstance(config.init_pose_set, dict):
        raise FormatError("init_pose_set must be a dict (PoseBox.to_dict() or SlicedPoseSet.to_dict())")
    return pose_set_from_dict(config.init_pose_set)


def max_translation(pose_set: PoseSet) -> float:
    """Largest distance from the origin of a translation in the set (m)."""
    if isinstance(pose_set, PoseBox):
        c, h = np.abs(pose_set.center[:2]), np.asarray(pose_set.half_widths[:2])
        return float(np.hypot(*(c + h)))
    return float(max(np.linalg.norm(np.asarray(s.polygon.exterior.coords), axis=1).max()
                     for s in pose_set.slices))


def open_hand(shape: Shape, config: EnvConfig, pose_set: PoseSet) -> np.ndarray:
    """The documented open-hand finger placement (N, 2); ``ValueError`` if it leaves the workspace."""
    radius = max_translation(pose_set) + shape.circumradius + config.finger_radius + config.open_hand_margin
    limit = config.workspace_half_width - config.finger_radius
    if radius > limit:
        raise ValueError(f"the open hand needs a circle of radius {radius:.4g} m around the initial set, "
                         f"but the workspace allows {limit:.4g} m; shrink init_pose_set or enlarge the "
                         "workspace")
    angles = math.pi / 2 + 2 * math.pi * np.arange(config.n_fingers) / config.n_fingers
    return radius * np.column_stack([np.cos(angles), np.sin(angles)])


def sample_pose(rng: np.random.Generator, pose_set: PoseSet, fingers: np.ndarray, distance: ShapeDistance,
                config: EnvConfig) -> np.ndarray:
    """A pose of ``pose_set`` whose gap to every finger disk is at least ``min_initial_clearance``."""
    need = config.finger_radius + config.min_initial_clearance
    for _ in range(config.max_pose_draws):
        pose = np.asarray(pose_set.sample(rng), dtype=float)
        if distance.signed_distance(pose[None, :], fingers).min() >= need:
            return pose
    raise ValueError(f"no pose of the initial set clears the fingers by {need:.3g} m in "
                     f"{config.max_pose_draws} draws; the initial set overlaps the initial fingers")


def check_explicit_pose(pose: Any, fingers: np.ndarray, distance: ShapeDistance,
                        config: EnvConfig) -> np.ndarray:
    """Validate a pose from ``reset(options={"initial_pose": ...})``: finite, in the workspace, no overlap."""
    try:
        arr = np.asarray(pose, dtype=float).reshape(3)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"initial_pose must be three numbers (x, y, theta), got {pose!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"initial_pose must be finite, got {arr.tolist()}")
    if max(abs(arr[0]), abs(arr[1])) >= config.workspace_half_width:
        raise ValueError(f"initial_pose {arr.tolist()} lies outside the workspace")
    gap = distance.signed_distance(arr[None, :], fingers).min()
    if gap < config.finger_radius:
        raise ValueError(f"initial_pose {arr.tolist()} overlaps a finger "
                         f"(clearance {gap - config.finger_radius:.3g} m)")
    return arr

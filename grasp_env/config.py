"""One frozen configuration for the sensorless-grasp environment.

Every field is a plain JSON value (numbers, strings, lists, dicts, ``None``) so that
``gym.make(id, **kwargs)`` specs serialise with ``EnvSpec.to_json`` and Minari. Units are SI:
metres, radians, seconds, kilograms. :meth:`EnvConfig.validate` rejects bad combinations with a
``ValueError`` naming the field, before any physics is built.

The physics defaults were fixed by measurement (``python -m scripts.bench.env --physics``); the
numbers and the reasoning are in ``docs/environment.md`` ("Physics defaults"). The penetration
guard of :mod:`grasp_env.physics` (``max_substep_travel``, ``crush_penetration``) is measured by
``python -m scripts.bench.physics`` (``docs/bench_physics.md``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from certifier.constants import DEFAULTS

OBS_TYPES = ("proprio", "state", "pixels", "pixels_proprio")
REWARD_MODES = ("sparse", "dense", "certificate", "tracking")
#: Reward modes whose reward comes from a certifier oracle (see :mod:`grasp_env.rewards`).
ORACLE_REWARD_MODES = ("certificate", "tracking")
ACTION_MODES = ("delta", "absolute")
TABLE_MODELS = ("quasi_static", "coulomb")
CERTIFICATE_SAMPLING = ("slices", "inscribed_box")
#: Standard gravity used to turn the table friction coefficient into a force (m/s^2).
GRAVITY = 9.81


@dataclass(frozen=True)
class PhysicsVersion:
    """The physics options that differ between environment versions (``-v0`` and ``-v1`` ids)."""

    #: :attr:`EnvConfig.substep_growth` of this version.
    substep_growth: float | None

    def overrides(self) -> dict[str, Any]:
        """The version's options as ``gym.make`` keyword arguments (JSON values)."""
        return asdict(self)


#: The ``-v0`` physics (unlimited step growth), the :class:`EnvConfig` defaults.
PHYSICS_V0 = PhysicsVersion(substep_growth=None)
#: The ``-v1`` physics (step growth at most 2); the ``-v1`` ids pass it to :class:`EnvConfig`,
#: whose own defaults stay the ``-v0`` physics so that code building the environment directly
#: (training, evaluation) reproduces its recorded results.
PHYSICS_V1 = PhysicsVersion(substep_growth=2.0)


@dataclass(frozen=True)
class EnvConfig:
    """All options of :class:`grasp_env.env.SensorlessGraspEnv` (JSON-serialisable keyword arguments)."""

    # ---- task -------------------------------------------------------------------------------
    #: Library shape name (``certgrasp shapes``), ``random:SEED[:N]``, a shape JSON file path, or
    #: a shape JSON dict (``Shape.to_dict()``).
    shape: str | dict = "T"
    n_fingers: int = DEFAULTS.n_fingers
    #: Radius of the disk fingers (m). 0 gives point fingers (simulated as 0-radius circles).
    finger_radius: float = DEFAULTS.finger_radius
    #: Half-width of the square workspace centred on the goal (m). Fingers are clamped to it; the
    #: episode terminates when the object centre leaves it.
    workspace_half_width: float = DEFAULTS.workspace_half_width
    #: Goal pose (x, y, theta) of the object, world frame.
    goal_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Uncertain initial set as ``PoseBox.to_dict()`` / ``SlicedPoseSet.to_dict()`` (around the
    #: nominal pose). Ignored when a certificate is given (its initial set is used instead).
    init_pose_set: dict = field(
        default_factory=lambda: {"kind": "box", "half_widths": [0.01, 0.01, 0.1], "center": [0.0, 0.0, 0.0]}
    )
    #: With a certificate: sample its certified initial set by ``"slices"`` or ``"inscribed_box"``.
    certificate_sampling: str = "slices"
    #: Path of a certificate JSON file, the certificate's JSON text itself (self-contained, what
    #: Minari datasets store), or ``None`` (a certificate object may be passed as the
    #: ``certificate=`` keyword of the environment instead; objects are not JSON-serialisable).
    certificate: str | None = None
    #: Clearance (m) between the open-hand fingers and the farthest point the object can reach from
    #: its initial set.
    open_hand_margin: float = 0.01
    #: Smallest gap (m) between a sampled initial pose and any finger disk (poses closer are redrawn;
    #: certificate fingers may start a few millimetres from the object).
    min_initial_clearance: float = 1e-4
    #: Rejection-sampling budget for an initial pose that overlaps no finger.
    max_pose_draws: int = 1000
    #: Episode length in control steps (the env truncates itself; the elapsed fraction in the
    #: observation is ``step / episode_steps``).
    episode_steps: int = 200

    # ---- control ----------------------------------------------------------------------------
    #: ``"delta"``: action = finger displacement, scaled by the speed limit; ``"absolute"``: action =
    #: target position, scaled by the workspace half-width, approached at most at the speed limit.
    action_mode: str = "delta"
    #: Maximum finger speed (m/s); the Euclidean norm of each finger's displacement per control
    #: step is at most ``speed_limit / control_hz``.
    speed_limit: float = 0.05
    control_hz: float = 10.0

    # ---- physics ----------------------------------------------------------------------------
    #: Least number of pymunk steps per control step (nominal sim rate = control_hz * substeps).
    #: More are taken when a finger travels farther than ``max_substep_travel`` in one of them, and
    #: single steps are shortened when the object moves fast relative to a finger (see
    #: :mod:`grasp_env.physics`).
    substeps: int = 20
    #: Largest motion (m) of a finger relative to the object within one pymunk step, for fingers
    #: that may touch the object (a twentieth of the default finger radius).
    max_substep_travel: float = 2.5e-4
    #: A pymunk step is shortened at most to ``sim_dt / max_substep_split``.
    max_substep_split: int = 64
    #: Crush guard: a pymunk step after which some finger would penetrate the object deeper than
    #: this (m) is refused; the hand stops and the episode terminates with ``info["crushed"]``
    #: (the fingers pinch the object, which cannot get out of the way).
    crush_penetration: float = 4e-4
    #: Allowance (m) in the crush guard's prediction for pymunk's position correction (bias
    #: velocity), which the prediction from the object's velocity does not see.
    crush_prediction_margin: float = 2e-5
    #: Largest ratio between the lengths of consecutive pymunk steps (``None``: unlimited, the
    #: physics of the ``-v0`` ids). Chipmunk warm-starts every contact with its last impulse times
    #: that ratio, which the quasi-static table (velocity zeroed every step) does not need; after a
    #: shortened step the inflated warm start can grow without bound in a multi-finger contact
    #: until the crush guard stops the hand (``docs/environment.md``, "Versions").
    substep_growth: float | None = PHYSICS_V0.substep_growth
    #: Solver iterations per pymunk step.
    iterations: int = 30
    #: Allowed overlap before contacts push back (m); pymunk's default 0.1 is meant for pixels.
    collision_slop: float = 1e-5
    #: ``"quasi_static"``: the object keeps no velocity between substeps (pymunk damping 0), so it
    #: moves only while pushed — the assumption of the certificates. ``"coulomb"``: the object
    #: slides with inertia against Coulomb table friction (pivot and gear joints to the table with
    #: bounded force and torque).
    table_model: str = "quasi_static"
    #: Table friction coefficient (used by ``"coulomb"``).
    table_friction: float = 0.5
    #: Object mass (kg), spread uniformly over its area.
    object_mass: float = 0.2
    #: Friction coefficients of the object and finger shapes; pymunk multiplies them per contact.
    #: Fingers are frictionless by default so that a squeeze slides onto the goal grasp instead of
    #: jamming (see physics notes).
    object_friction: float = 0.5
    finger_friction: float = 0.0

    # ---- observation, reward, rendering -----------------------------------------------------
    obs_type: str = "proprio"
    reward_mode: str = "sparse"
    #: Success tolerance: translation error (m) and rotation error (rad) to the goal pose. Every
    #: shipped certificate's verified final error bound must lie inside it
    #: (``tests/test_success_tolerance.py``), and it should be tighter than the certified initial
    #: sets, so that pinning the object where it lies does not pass (figures: ``docs/environment.md``).
    success_translation_tol: float = 0.001
    success_rotation_tol: float = 0.03
    #: The episode terminates on success only in a control step in which no finger moved faster
    #: than this (m/s): the hand has stopped. A plan that is still closing in when the object
    #: first passes the tolerance is not cut short (its recorded trajectory is then a prefix that
    #: need not certify anything). An agent that never stops runs until truncation; ``is_success``
    #: of the last step is the episode's outcome either way.
    success_rest_speed: float = 0.001
    #: ... for this many consecutive control steps (1: the first step at rest with success ends the
    #: episode; more records a hold, as in the demonstrations behaviour cloning learns from).
    success_rest_steps: int = 1
    #: Immobilisation probe: displacements of this size in each probe direction must make a finger
    #: penetrate the object by at least ``probe_penetration`` (m) — see :mod:`grasp_env.rewards`.
    probe_translation: float = 0.002
    probe_rotation: float = 0.03
    probe_penetration: float = 2e-4
    #: Square frame sizes (pixels) of ``render()`` and of pixel observations.
    render_size: int = 512
    obs_size: int = 96
    #: Draw the initial set (translation region at the mean orientation) in rendered frames.
    render_initial_set: bool = True

    # -----------------------------------------------------------------------------------------
    def __post_init__(self) -> None:
        object.__setattr__(self, "goal_pose", tuple(float(v) for v in self.goal_pose))

    @property
    def control_dt(self) -> float:
        """Duration of one control step (s)."""
        return 1.0 / self.control_hz

    @property
    def sim_dt(self) -> float:
        """Duration of one pymunk step (s)."""
        return 1.0 / (self.control_hz * self.substeps)

    @property
    def rest_step_travel(self) -> float:
        """Largest finger displacement in one control step that counts as the hand at rest (m)."""
        return self.success_rest_speed / self.control_hz

    @property
    def max_step_travel(self) -> float:
        """Largest finger displacement in one control step (m)."""
        return self.speed_limit / self.control_hz

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every field (round-trips through ``EnvConfig(**d)``)."""
        d = asdict(self)
        d["goal_pose"] = list(self.goal_pose)
        return d

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """Build from keyword arguments; unknown names raise a ``ValueError`` listing the valid ones."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise ValueError(f"unknown environment option(s) {unknown}; valid options: {sorted(names)}")
        cfg = cls(**kwargs)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first invalid field or combination."""
        _choice("obs_type", self.obs_type, OBS_TYPES)
        _choice("reward_mode", self.reward_mode, REWARD_MODES)
        _choice("action_mode", self.action_mode, ACTION_MODES)
        _choice("table_model", self.table_model, TABLE_MODELS)
        _choice("certificate_sampling", self.certificate_sampling, CERTIFICATE_SAMPLING)
        if not isinstance(self.shape, str | dict):
            raise ValueError("shape must be a name, a JSON path or a shape dict, "
                             f"got {type(self.shape).__name__}")
        if not isinstance(self.n_fingers, int) or isinstance(self.n_fingers, bool) or self.n_fingers < 1:
            raise ValueError(f"n_fingers must be a positive integer, got {self.n_fingers!r}")
        for name in ("substeps", "iterations", "episode_steps", "max_pose_draws", "render_size", "obs_size",
                     "success_rest_steps", "max_substep_split"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        positive = ("workspace_half_width", "speed_limit", "control_hz", "collision_slop", "object_mass",
                    "success_translation_tol", "success_rotation_tol", "success_rest_speed",
                    "probe_translation", "probe_rotation", "probe_penetration", "max_substep_travel",
                    "crush_penetration")
        non_negative = ("finger_radius", "table_friction", "object_friction", "finger_friction",
                        "open_hand_margin", "min_initial_clearance", "crush_prediction_margin")
        for name in positive + non_negative:
            v = getattr(self, name)
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
            if (name in positive and v <= 0) or v < 0:
                kind = "positive" if name in positive else "non-negative"
                raise ValueError(f"{name} must be {kind}, got {v}")
        if len(self.goal_pose) != 3 or not all(math.isfinite(v) for v in self.goal_pose):
            raise ValueError(f"goal_pose must be three finite numbers (x, y, theta), got {self.goal_pose}")
        if max(abs(self.goal_pose[0]), abs(self.goal_pose[1])) >= self.workspace_half_width:
            raise ValueError("goal_pose must lie inside the workspace")
        if self.finger_radius >= self.workspace_half_width / 2:
            raise ValueError("finger_radius must be smaller than half the workspace half-width")
        travel = self.speed_limit * self.sim_dt
        limit = 0.5 * self.finger_radius if self.finger_radius > 0 else 5e-4
        if travel > limit:
            raise ValueError(
                f"a finger at speed_limit={self.speed_limit} m/s moves {travel * 1e3:.3g} mm per pymunk "
                f"step, more than {limit * 1e3:.3g} mm (half the finger radius): it could tunnel through "
                "the object; "
                "raise substeps or control_hz, or lower speed_limit"
            )
        if self.max_substep_travel > limit:
            raise ValueError(f"max_substep_travel must be at most {limit * 1e3:.3g} mm (half the finger "
                             f"radius), got {self.max_substep_travel * 1e3:.3g} mm: a finger could tunnel "
                             "through the object")
        if self.finger_radius > 0 and self.crush_penetration >= self.finger_radius:
            raise ValueError(f"crush_penetration ({self.crush_penetration} m) must be smaller than "
                             f"finger_radius ({self.finger_radius} m): a finger centre must never enter "
                             "the object")
        if self.substep_growth is not None and (
            not isinstance(self.substep_growth, int | float) or isinstance(self.substep_growth, bool)
            or not math.isfinite(self.substep_growth) or self.substep_growth <= 1.0
        ):
            raise ValueError(
                f"substep_growth must be None or a finite number above 1, got {self.substep_growth!r}"
            )
        if self.crush_prediction_margin >= self.crush_penetration:
            raise ValueError("crush_prediction_margin must be smaller than crush_penetration")
        if self.certificate is not None and not isinstance(self.certificate, str):
            raise ValueError("the certificate option must be a path string; pass objects as certificate=")


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")

"""The :class:`Certificate` of a certified sensorless grasp and its versioned, tamper-evident JSON format.

A certificate records one open-loop plan (waypoints of point/disk fingers in the world frame, the
nominal and goal pose both (0, 0, 0)), the orientation schedule and goal contacts the MIP used, the
certified initial set *computed by the independent verifier*, the verifier's verdicts on invariance,
convergence and observability, and solver statistics.

File format (``CERTIFICATE_VERSION``): ``{"format": "certgrasp-certificate", "version": 2,
"payload": {...}, "sha256": hex}``, the hash taken over the canonical JSON of the payload (sorted
keys, no whitespace). Loading checks format, version, hash and every field, raising
:class:`certifier.errors.FormatError` with the problem. ``from_json(..., require_certified=True)``
(the default) refuses a certificate whose three verdicts are not all ``CERTIFIED``. The hash detects
edits and corruption, not a forger who recomputes it: :meth:`Certificate.reverify` re-runs the
independent verifier on the stored plan and rejects a certificate whose stored initial set or final
error bound claims more than the re-run proves (:meth:`Certificate.mismatch`).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from certifier.errors import FormatError
from certifier.geometry import Shape
from certifier.geometry.shape import GEOM_TOL
from certifier.jsonio import atomic_write, load_json
from certifier.pose_set import SlicedPoseSet, pose_set_from_dict

#: Version written. 2: a slice of the initial set may carry ``holes`` (version 1 dropped them).
CERTIFICATE_VERSION = 2
#: Versions read (a version-1 file has no holes, so it means what it always meant).
READABLE_VERSIONS = (1, 2)
CERTIFICATE_FORMAT = "certgrasp-certificate"
PROPERTIES = ("invariance", "convergence", "observability")
VERDICT_VALUES = ("CERTIFIED", "REFUTED", "UNKNOWN")
LIMIT_RULES = ("isolating", "antipodal")
#: Certificate note holding the verifier configuration (``dataclasses.asdict``) that gave the verdicts,
#: when it is not the default one (after an escalation to a finer resolution, or a caller's config).
VERIFIER_CONFIG_NOTE = "verifier_config"
#: Tolerance (metres / radians) when a stored final error bound is compared with a re-verified one.
BOUND_TOL = 1e-12


def _jsonable(obj: Any) -> Any:
    """Convert numpy values and tuples recursively into plain JSON types (non-finite floats -> None)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if hasattr(obj, "value") and isinstance(obj.value, str):  # enums such as Verdict
        return obj.value
    return obj


def _canonical(payload: dict) -> str:
    return json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _hash(payload: dict) -> str:
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()


@dataclass(frozen=True)
class Certificate:
    """One plan with the independent verifier's verdicts. See the module docstring for the format."""

    shape: Shape
    n_fingers: int
    finger_radius: float
    waypoints: np.ndarray  # (T+1, N, 2), world frame
    theta_schedule: tuple[float, ...]
    goal_pose: tuple[float, float, float]
    goal_contacts: tuple[tuple[int, tuple[float, float]] | None, ...]  # per finger: (facet, point) or None
    limit_rule: str
    initial_set: SlicedPoseSet | None
    verdicts: dict[str, dict[str, Any]]
    solver_stats: dict[str, Any] = field(default_factory=dict)
    final_error_bound: tuple[float, float] | None = None
    notes: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        wp = np.asarray(self.waypoints, dtype=float)
        if wp.ndim != 3 or wp.shape[2] != 2 or wp.shape[0] < 2:
            raise ValueError(f"waypoints must have shape (T+1, N, 2) with T >= 1, got {wp.shape}")
        if wp.shape[1] != self.n_fingers:
            raise ValueError(f"waypoints hold {wp.shape[1]} fingers, n_fingers is {self.n_fingers}")
        if not np.all(np.isfinite(wp)):
            raise ValueError("waypoints must be finite")
        if not (self.finger_radius >= 0 and math.isfinite(self.finger_radius)):
            raise ValueError(f"finger_radius must be finite and >= 0, got {self.finger_radius}")
        if self.limit_rule not in LIMIT_RULES:
            raise ValueError(f"limit_rule must be one of {LIMIT_RULES}, got {self.limit_rule!r}")
        if len(self.goal_contacts) != self.n_fingers:
            raise ValueError("goal_contacts needs one entry (or None) per finger")
        for name in PROPERTIES:
            v = self.verdicts.get(name)
            if not isinstance(v, dict) or v.get("verdict") not in VERDICT_VALUES:
                raise ValueError(f"verdicts[{name!r}] must be a dict with 'verdict' in {VERDICT_VALUES}")
        wp = wp.copy()
        wp.setflags(write=False)
        object.__setattr__(self, "waypoints", wp)
        object.__setattr__(self, "theta_schedule", tuple(float(t) for t in self.theta_schedule))
        object.__setattr__(self, "goal_pose", tuple(float(v) for v in self.goal_pose))

    @property
    def n_steps(self) -> int:
        """Number of straight motion segments T."""
        return self.waypoints.shape[0] - 1

    @property
    def is_certified(self) -> bool:
        """True only when the verifier returned CERTIFIED for all three properties and an initial set."""
        return self.initial_set is not None and all(
            self.verdicts[p]["verdict"] == "CERTIFIED" for p in PROPERTIES
        )

    def failed_properties(self) -> dict[str, str]:
        """Property name -> 'VERDICT: reason' for every property that is not CERTIFIED."""
        return {
            p: f"{self.verdicts[p]['verdict']}: {self.verdicts[p].get('reason', '')}"
            for p in PROPERTIES
            if self.verdicts[p]["verdict"] != "CERTIFIED"
        }

    # ---------------------------------------------------------------------------------------
    def payload(self) -> dict[str, Any]:
        """The hashed content as plain JSON types."""
        return _jsonable(
            {
                "shape": self.shape.to_dict(),
                "n_fingers": self.n_fingers,
                "finger_radius": self.finger_radius,
                "waypoints": self.waypoints,
                "theta_schedule": list(self.theta_schedule),
                "goal_pose": list(self.goal_pose),
                "goal_contacts": [
                    None if c is None else {"facet": int(c[0]), "point": list(c[1])}
                    for c in self.goal_contacts
                ],
                "limit_rule": self.limit_rule,
                "initial_set": None if self.initial_set is None else self.initial_set.to_dict(),
                "verdicts": self.verdicts,
                "solver_stats": self.solver_stats,
                "final_error_bound": None if self.final_error_bound is None else list(self.final_error_bound),
                "notes": self.notes,
            }
        )

    def digest(self) -> str:
        """SHA-256 of the canonical payload."""
        return _hash(self.payload())

    def to_json(self, path: str | Path | None = None, indent: int | None = 1) -> str:
        """Serialise (optionally write to ``path``); returns the text."""
        payload = self.payload()
        doc = {
            "format": CERTIFICATE_FORMAT,
            "version": CERTIFICATE_VERSION,
            "payload": payload,
            "sha256": _hash(payload),
        }
        text = json.dumps(doc, indent=indent, allow_nan=False)
        if path is not None:
            atomic_write(path, text + "\n")
        return text

    @classmethod
    def from_json(cls, path_or_text: str | Path, require_certified: bool = True) -> Certificate:
        """Load and check a certificate; :class:`FormatError` on any problem.

        With ``require_certified`` (default) a certificate whose verdicts are not all CERTIFIED is
        refused, so an uncertified plan can never be loaded as a certified one.
        """
        doc, source = load_json(path_or_text, "certificate")
        if not isinstance(doc, dict) or doc.get("format") != CERTIFICATE_FORMAT:
            raise FormatError(f"{source}: not a certgrasp certificate (format field missing or wrong)")
        if doc.get("version") not in READABLE_VERSIONS:
            raise FormatError(
                f"{source}: certificate version {doc.get('version')!r}, this program reads "
                f"versions {', '.join(map(str, READABLE_VERSIONS))}"
            )
        payload = doc.get("payload")
        if not isinstance(payload, dict) or not isinstance(doc.get("sha256"), str):
            raise FormatError(f"{source}: certificate needs a 'payload' object and a 'sha256' string")
        try:
            actual = _hash(payload)
        except ValueError as exc:
            raise FormatError(f"{source}: payload is not canonical JSON ({exc})") from exc
        if actual != doc["sha256"]:
            raise FormatError(f"{source}: content hash mismatch (the certificate was modified or corrupted)")
        cert = _from_payload(payload, source)
        if require_certified and not cert.is_certified:
            failed = "; ".join(f"{k} {v}" for k, v in cert.failed_properties().items()) or "no initial set"
            raise FormatError(f"{source}: the certificate is not certified by the verifier ({failed})")
        return cert

    def with_verification(self, plan_result: Any) -> Certificate:
        """A copy carrying the verdicts, initial set and error bound of a :class:`PlanResult`."""
        return replace(
            self,
            verdicts=plan_result.verdicts(),
            initial_set=plan_result.initial_set,
            final_error_bound=plan_result.final_error_bound,
        )

    def verifier_config(self) -> Any:
        """The ``VerifierConfig`` the stored verdicts were obtained with (None: the default one)."""
        stored = self.notes.get(VERIFIER_CONFIG_NOTE)
        if stored is None:
            return None
        from certifier.verify import VerifierConfig  # the verifier package, imported lazily

        try:
            return VerifierConfig(**stored)
        except TypeError as exc:
            raise FormatError(f"malformed verifier configuration in the certificate notes: {exc}") from exc

    def reverify(self, config: Any = None, compare: bool = True) -> Any:
        """Re-run the independent verifier on the stored plan; returns its ``PlanResult``.

        ``config`` defaults to the configuration the stored verdicts were obtained with
        (:meth:`verifier_config`), so a certificate proved at a finer resolution is re-checked at it.
        With ``compare`` (the default) a re-run that certifies the plan is also compared with the
        stored claims (:meth:`mismatch`), and :class:`FormatError` is raised when the certificate
        claims more than the verifier proves: a forged or stale initial set or error bound.
        """
        from certifier.verify import verify_plan  # the verifier package, imported lazily

        config = config if config is not None else self.verifier_config()
        kwargs = {} if config is None else {"config": config}
        result = verify_plan(
            self.shape, self.waypoints, finger_radius=self.finger_radius, goal=self.goal_pose, **kwargs
        )
        if compare and result.is_certified:
            problem = self.mismatch(result)
            if problem is not None:
                raise FormatError(problem)
        return result

    def mismatch(self, plan_result: Any) -> str | None:
        """Why the stored initial set or error bound claims more than ``plan_result`` proves, or None.

        The stored set must lie inside the re-verified one (slice by slice, up to
        :data:`certifier.pose_set.SUBSET_TOL`) and the stored final error bound must be at least the
        re-verified one (up to ``BOUND_TOL``).
        """
        if self.initial_set is not None:
            if plan_result.initial_set is None:
                return "stored initial set is not what the verifier certifies (the re-run certifies no set)"
            why = self.initial_set.uncovered_by(plan_result.initial_set)
            if why is not None:
                return f"stored initial set is not what the verifier certifies: {why}"
        if self.final_error_bound is not None:
            got = plan_result.final_error_bound
            if got is None:
                return "stored final error bound is not what the verifier certifies (the re-run gives none)"
            for stored, proved, unit in zip(self.final_error_bound, got, ("m", "rad"), strict=True):
                if stored < proved - BOUND_TOL:
                    return (
                        f"stored final error bound is not what the verifier certifies: stored "
                        f"{stored:.6g} {unit}, re-verified {proved:.6g} {unit}"
                    )
        return None


def unverified_verdicts(reason: str) -> dict[str, dict[str, Any]]:
    """UNKNOWN verdicts for all three properties with one reason (e.g. the verifier did not run)."""
    return {p: {"verdict": "UNKNOWN", "reason": reason, "witness": None, "details": {}} for p in PROPERTIES}


def _from_payload(p: dict, source: str) -> Certificate:
    try:
        shape = Shape.from_dict(p["shape"], recenter=False)  # the waypoints are in this exact frame
        if math.hypot(*shape.centroid) > GEOM_TOL:
            raise FormatError(
                f"the certificate's shape is not centred on its area centroid (off by "
                f"{math.hypot(*shape.centroid) * 1e3:.3g} mm)"
            )
        contacts = tuple(
            None if c is None else (int(c["facet"]), (float(c["point"][0]), float(c["point"][1])))
            for c in p["goal_contacts"]
        )
        init = p["initial_set"]
        init_set = None if init is None else pose_set_from_dict(init)
        if init_set is not None and not isinstance(init_set, SlicedPoseSet):
            raise FormatError("initial_set must be a sliced pose set")
        feb = p.get("final_error_bound")
        return Certificate(
            shape=shape,
            n_fingers=int(p["n_fingers"]),
            finger_radius=float(p["finger_radius"]),
            waypoints=np.asarray(p["waypoints"], dtype=float),
            theta_schedule=tuple(p["theta_schedule"]),
            goal_pose=tuple(p["goal_pose"]),
            goal_contacts=contacts,
            limit_rule=str(p["limit_rule"]),
            initial_set=init_set,
            verdicts=dict(p["verdicts"]),
            solver_stats=dict(p.get("solver_stats") or {}),
            final_error_bound=None if feb is None else (float(feb[0]), float(feb[1])),
            notes=dict(p.get("notes") or {}),
        )
    except FormatError as exc:
        raise FormatError(f"{source}: {exc}") from exc
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise FormatError(f"{source}: malformed certificate field ({type(exc).__name__}: {exc})") from exc

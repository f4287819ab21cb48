"""Certified plans ready to use: shipped certificates for the library shapes and an on-disk cache.

* **Shipped**: ``agents/plans/<shape>.json``, one certificate per library shape that the
  independent verifier CERTIFIED, built by ``certgrasp plans --rebuild``. For every shape the
  planning options tried are :data:`LIBRARY_SPECS` (in order; the first that certifies is shipped).
* **Largest sets**: ``agents/plans/largest/<shape>.json``, the largest certified initial set the
  search found (:func:`largest_plan`; the square from every orientation, docs/sets.md). The
  certified environment id (``grasp_env/SensorlessGraspCertified-v1``), :func:`expert_env` and
  ``certgrasp demo`` use these by default; ``plan="mip"`` (``--plan mip``) picks the MIP plan
  (:func:`library_plan`).
* **Every orientation**: :func:`every_orientation_plan`, per library shape the shipped certificate
  with the fewest fingers (N <= 8) whose certified initial set holds every orientation (issue #13):
  a largest-set certificate that does, or ``agents/plans/largest/every_orientation/<shape>-N<n>.json``.
* **Cache** for other shapes or options: ``$CERTGRASP_CACHE`` or ``~/.cache/certgrasp``, one file
  per :func:`plan_key` (a hash of the shape's geometry and the planning options).
* **Loading re-verifies**: :meth:`Certificate.from_json` checks the content hash and refuses
  verdicts that are not all CERTIFIED; then the plan key stored in the certificate must match the
  requested shape and options. Any failure raises :class:`FormatError` and the file is not used.
  ``reverify=True`` additionally re-runs the independent verifier on the stored plan.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from certifier.certificate import Certificate
from certifier.constants import DEFAULTS
from certifier.errors import FormatError, InfeasibleError
from certifier.geometry import Shape, get_shape, shape_names
from certifier.geometry.shape import shape_digest
from certifier.jsonio import atomic_write

#: Directory of the certificates shipped with the package.
PLANS_DIR = Path(__file__).resolve().parent / "plans"
#: Certificates of the largest certified initial sets the search found (``certgrasp certify SHAPE``,
#: docs/sets.md), one per library shape where it beat the MIP plan; loaded by :func:`largest_plan`.
LARGEST_DIR = PLANS_DIR / "largest"
#: Which shipped certificate of a library shape :func:`library_plan` loads: ``"largest"``
#: (:data:`LARGEST_DIR`, the default) or ``"mip"`` (:data:`PLANS_DIR`, the trajectory MIP's plan).
PLAN_CHOICES = ("largest", "mip")
#: Certificates certified from every orientation, named ``<shape>-N<n>.json``, beyond the largest-set
#: ones (:func:`every_orientation_plan`).
EVERY_ORIENTATION_DIR = LARGEST_DIR / "every_orientation"
#: Environment variable naming the cache directory.
CACHE_ENV = "CERTGRASP_CACHE"


@dataclass(frozen=True)
class PlanSpec:
    """Planning options of one certificate (what the plan key hashes) and the solver budget."""

    n_fingers: int = 4
    theta0: float = math.pi / 8
    n_steps: int = 5
    limit_rule: str = "isolating"
    finger_radius: float = DEFAULTS.finger_radius
    workspace: float = DEFAULTS.workspace_half_width
    #: Segments per quarter circle of the planner's disk dilation (None: ``auto_dilation_segments``,
    #: which picks one exact along every edge where 2..6 segments can be). Hashed only when set, so
    #: the keys of specs without it are unchanged.
    dilation_segments: int | None = None
    #: Budget (not hashed): HiGHS seconds per solve and verifier-driven refinements.
    time_limit: float = 90.0
    max_refinements: int = 3

    planner = "mip"

    def key_fields(self) -> dict[str, Any]:
        """The fields that define the planning problem (the budget is excluded)."""
        d = asdict(self)
        d.pop("time_limit")
        d.pop("max_refinements")
        if d["dilation_segments"] is None:
            d.pop("dilation_segments")
        return d

    def build(self, shape: Shape, progress: bool = False) -> Any:
        """Plan and certify ``shape`` with these options (:func:`build_plan`)."""
        return build_plan(shape, self, progress)

    def budget(self) -> dict[str, Any]:
        """What bounds the run without being hashed."""
        return {"time_limit": self.time_limit, "max_refinements": self.max_refinements}

    def certify_options(self) -> Any:
        """The :class:`certifier.certify.CertifyOptions` of this spec (single-threaded HiGHS)."""
        from certifier.certify import CertifyOptions
        from certifier.mip.grasp import GraspConfig
        from certifier.mip.solve import SolverOptions

        grasp = GraspConfig(
            n_fingers=self.n_fingers,
            n_steps=self.n_steps,
            theta0=self.theta0,
            finger_radius=self.finger_radius,
            workspace=self.workspace,
            limit_rule=self.limit_rule,
            dilation_segments=self.dilation_segments,
        )
        return CertifyOptions(
            grasp=grasp,
            solver=SolverOptions(time_limit=self.time_limit, threads=1),
            max_refinements=self.max_refinements,
        )


@dataclass(frozen=True)
class SearchSpec:
    """Options of a certificate found by the certified-set search (:mod:`certifier.search`).

    The search verifies at most ``max_candidates`` candidates (a share of them kept for the growth)
    and, with ``time_budget`` None, has no wall-clock limit of its own, so the machine's speed decides
    nothing but the trajectory MIP's solves, which stop at ``mip_time_limit`` (HiGHS may return a
    different incumbent, or none, on a slower machine). A time budget makes the whole result depend
    on the machine's speed; it is recorded in the certificate's notes but not hashed.
    ``uncertainty`` is the box the certified set must contain, in the CLI's syntax (``'X,Y,THETA'``
    in mm, mm, degrees, or ``'all-orientations'``; None: the largest set found).
    """

    n_fingers: int = 4
    finger_radius: float = DEFAULTS.finger_radius
    uncertainty: str | None = None
    max_candidates: int = DEFAULTS.search_candidates
    wedge_search_poses: int = 64
    #: Seconds per trajectory-MIP solve inside the search (hashed: it changes which plans it finds).
    mip_time_limit: float = 30.0
    #: Budget (not hashed): wall-clock seconds, None for none.
    time_budget: float | None = None
    #: The digest (:meth:`~certifier.planners.warmstart.WarmStartModel.digest`) of the warm-start
    #: model whose transferred goal grasps the funnel tries first (hashed); None: no warm start, and
    #: then the field is left out of the key, so keys of searches without one are what they were.
    warm_start: str | None = None

    planner = "search"

    def __post_init__(self) -> None:
        if self.max_candidates < 1:
            raise ValueError(f"max_candidates must be >= 1, got {self.max_candidates}")
        if self.time_budget is not None and not self.time_budget > 0:
            raise ValueError(f"time_budget must be positive or None, got {self.time_budget}")
        if self.uncertainty is not None:
            from certifier.uncertainty import Uncertainty

            Uncertainty.parse(self.uncertainty)  # ValueError naming the problem

    def key_fields(self) -> dict[str, Any]:
        """The fields that define the search (the wall-clock budget is excluded), tagged ``planner``."""
        d = asdict(self)
        d.pop("time_budget")
        if d["warm_start"] is None:
            d.pop("warm_start")
        return {"planner": self.planner, **d}

    def build(self, shape: Shape, progress: bool = False, warm_start: Any = None) -> Any:
        """Run the search (seeded with the shipped plan of a library shape); a
        :class:`~certifier.search.SearchResult` whose certificate carries the plan key.

        ``warm_start``: the :class:`~certifier.planners.warmstart.WarmStartModel` the spec names by
        its digest (required exactly when the spec names one; :class:`ValueError` otherwise)."""
        from certifier.planners import PlanRequest
        from certifier.search import SearchOptions, default_planners, search
        from certifier.uncertainty import Uncertainty

        given_digest = None if warm_start is None else warm_start.digest()
        if given_digest != self.warm_start:
            raise ValueError(f"the search spec names warm-start model {self.warm_start}, "
                             f"but the build was given {given_digest}")

        request = PlanRequest(
            n_fingers=self.n_fingers,
            finger_radius=self.finger_radius,
            uncertainty=None if self.uncertainty is None else Uncertainty.parse(self.uncertainty),
            mip_time_limit=self.mip_time_limit,
        )
        options = SearchOptions(
            time_budget=math.inf if self.time_budget is None else self.time_budget,
            max_candidates=self.max_candidates,
        )
        options = replace(options, verifier=replace(options.judge_config(),
                                                    wedge_search_poses=self.wedge_search_poses))
        given = seed_candidates(shape)
        goals = () if warm_start is None else warm_start.proposals(shape, self.n_fingers, self.finger_radius)
        res = search(shape, request, default_planners(shape, request, given, goals=goals), options, progress)
        if res.certificate is None:
            return res
        notes = {**res.certificate.notes, "plan_key": plan_key(shape, self), "plan_spec": self.key_fields(),
                 "build_seconds": round(res.seconds, 3), "time_budget": self.time_budget}
        return replace(res, certificate=replace(res.certificate, notes=notes))

    def budget(self) -> dict[str, Any]:
        """What bounds the run without being hashed."""
        return {"time_budget": self.time_budget}


#: Candidate specs per library shape, tried in order by the library build (why each shape has the
#: specs it has, with the runs that chose them: docs/plan_specs.md). Four fingers: with frictionless
#: point contacts first-order form closure needs four normals. Larger initial orientation
#: uncertainty first; a sixth step gives the MIP room where five are not enough.
_CANDIDATES = tuple(
    PlanSpec(theta0=theta0, n_steps=steps) for theta0 in (math.pi / 8, 0.2, 0.1) for steps in (5, 6)
)
#: Concave library shapes: the thesis' antipodal limit rule (the isolating rule is infeasible for
#: the T) and three steps. The verifier still judges the whole plan, so these certificates are as
#: strong as any other.
_CONCAVE_SPEC = PlanSpec(n_steps=3, limit_rule="antipodal", time_limit=200.0, max_refinements=2)
_CONCAVE = ("T", "L", "I-beam", "hourglass", "U", "cross")
#: The cross: a smaller initial orientation uncertainty keeps a finger on an arm's end facet at the
#: pinched poses (0, 0, ±th_1).
_CROSS_SPEC = replace(_CONCAVE_SPEC, theta0=math.radians(10.0))
#: The U: a smaller initial orientation uncertainty and more refinements.
_U_SPEC = replace(_CONCAVE_SPEC, theta0=math.radians(10.0), max_refinements=4)
#: The triangle: six steps first (the shipped plan; docs/triangle_plan.md).
_TRIANGLE_SPEC = PlanSpec(theta0=math.pi / 8, n_steps=6)
#: The hourglass: the concave spec with a planner dilation of 7 segments per quarter circle, the
#: fewest along which its slanted edges are nearly exact (docs/plan_hourglass.md).
_HOURGLASS_SPEC = replace(_CONCAVE_SPEC, dilation_segments=7)
_FIRST: dict[str, tuple[PlanSpec, ...]] = {
    "hourglass": (_HOURGLASS_SPEC,),
    "triangle": (_TRIANGLE_SPEC,),
    "cross": (_CROSS_SPEC, _CONCAVE_SPEC),
    "U": (_U_SPEC, _CONCAVE_SPEC),
}
LIBRARY_SPECS: dict[str, tuple[PlanSpec, ...]] = {
    name: tuple(dict.fromkeys(_FIRST.get(name, (_CONCAVE_SPEC,) if name in _CONCAVE else ()) + _CANDIDATES))
    for name in shape_names()
}
#: Candidate specs for random polygons and other shapes outside the library, tried in order: the
#: three-step antipodal spec of the concave library shapes with smaller initial orientation
#: uncertainties (random polygons have no parallel opposite edges, so the antipodal rule is the
#: isolating rule here), the last with more refinements (docs/plan_specs.md).
RANDOM_POLYGON_SPECS: tuple[PlanSpec, ...] = tuple(
    PlanSpec(theta0=math.radians(deg), n_steps=3, limit_rule="antipodal", time_limit=120.0, max_refinements=k)
    for deg, k in ((10.0, 2), (5.0, 2), (3.0, 5))
)


def plan_key(shape: Shape, spec: PlanSpec | SearchSpec) -> str:
    """SHA-256 (hex, 16 chars) of the shape geometry and the planning options."""
    text = json.dumps({"shape": shape_digest(shape), "spec": spec.key_fields()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def cache_dir() -> Path:
    """The cache directory (``$CERTGRASP_CACHE`` or ``~/.cache/certgrasp``); not created here."""
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "certgrasp"


def shipped_path(name: str) -> Path:
    """Path of the shipped certificate of library shape ``name``."""
    return PLANS_DIR / f"{name}.json"


def cached_path(shape: Shape, spec: PlanSpec) -> Path:
    """Path of the cached certificate of ``shape`` planned with ``spec``."""
    return cache_dir() / f"{_slug(shape.name)}-{plan_key(shape, spec)}.json"


def load_checked(
    path: str | Path, shape: Shape | None = None, spec: PlanSpec | SearchSpec | None = None,
    reverify: bool = False,
) -> Certificate:
    """Load a stored certificate, refusing corrupted, uncertified or mismatched ones (:class:`FormatError`).

    With ``shape`` (and ``spec``) the certificate must be for that geometry (and those options).
    """
    cert = Certificate.from_json(Path(path), require_certified=True)
    stored = cert.notes.get("plan_key")
    if shape is not None and shape_digest(cert.shape) != shape_digest(shape):
        raise FormatError(f"{path}: the certificate is for shape {cert.shape.name!r}, not {shape.name!r}")
    if spec is not None:
        want = plan_key(cert.shape, spec)
        if stored != want:
            raise FormatError(
                f"{path}: the certificate was planned with other options (key {stored}, requested {want})"
            )
    elif stored is not None:
        stored_spec = cert.notes.get("plan_spec")
        if not isinstance(stored_spec, dict) or plan_key(cert.shape, spec_from_dict(stored_spec)) != stored:
            raise FormatError(f"{path}: the stored plan key does not match its shape and options")
    if reverify:
        try:
            res = cert.reverify()
        except FormatError as exc:  # the stored claims exceed what the re-run proves
            raise FormatError(f"{path}: {exc}") from exc
        if not res.is_certified:
            raise FormatError(f"{path}: the independent verifier no longer certifies the stored plan")
    return cert


def largest_plan(name: str, reverify: bool = False) -> Certificate:
    """The shipped largest-set certificate of library shape ``name`` (:data:`LARGEST_DIR`).

    Raises ``ValueError`` when none ships for it and :class:`FormatError` for a bad file.
    """
    lib = _library_name(name)
    path = LARGEST_DIR / f"{lib}.json"
    if not path.is_file():
        have = sorted(p.stem for p in LARGEST_DIR.glob("*.json"))
        raise ValueError(f"no largest-set certificate ships for {name!r} (shipped: {', '.join(have)})")
    return load_checked(path, get_shape(lib), None, reverify)


def library_plan(shape: str | Shape, plan: str = "largest", reverify: bool = False,
                 solve: bool = False, progress: bool = False) -> Certificate:
    """The certificate ``plan`` (:data:`PLAN_CHOICES`) of ``shape``: :func:`largest_plan` for
    ``"largest"`` (library shape names only); :func:`get_plan` (shipped, else cached, else solved
    when ``solve``) for ``"mip"``. Every command and harness that picks a stored plan goes through
    this selector.

    Raises ``ValueError`` for an unknown ``plan`` or a plan that is not stored, and
    :class:`FormatError` for a bad file.
    """
    check_plan_choice(plan)
    if plan == "largest":
        if not isinstance(shape, str):
            raise ValueError(f"plan='largest' needs a library shape name, got the shape {shape.name!r}; "
                             "plan='mip' loads a cached plan or certifies one")
        try:
            return largest_plan(shape, reverify)
        except ValueError as exc:
            raise ValueError(f"{exc}; plan='mip' loads the MIP plan or a cached one") from exc
    return get_plan(shape, solve=solve, progress=progress, reverify=reverify)


def check_plan_choice(plan: str) -> str:
    """``plan`` if it is one of :data:`PLAN_CHOICES`, else ``ValueError`` naming them."""
    if plan not in PLAN_CHOICES:
        raise ValueError(f"plan must be one of {', '.join(map(repr, PLAN_CHOICES))}, got {plan!r}")
    return plan


def every_orientation_plan(name: str, reverify: bool = False) -> Certificate:
    """The shipped certificate of library shape ``name`` whose certified initial set holds every
    orientation (at the nominal position), with the fewest fingers: the files
    :data:`EVERY_ORIENTATION_DIR` ``/<shape>-N<n>.json`` and the largest-set certificate
    (:data:`LARGEST_DIR`) when its set holds every orientation (the square's 4-finger ring).

    Raises ``ValueError`` when none ships for it and :class:`FormatError` for a bad file.
    """
    from certifier.uncertainty import Uncertainty

    lib = _library_name(name)
    every = Uncertainty.parse("all-orientations")
    found: list[Certificate] = []
    for path in sorted(EVERY_ORIENTATION_DIR.glob(f"{lib}-N*.json")) + [LARGEST_DIR / f"{lib}.json"]:
        if path.is_file():
            cert = load_checked(path, get_shape(lib), None, reverify)
            if every.contained_in(cert.initial_set):
                found.append(cert)
    if not found:
        raise ValueError(f"no every-orientation certificate ships for {name!r}")
    return min(found, key=lambda c: c.n_fingers)


def find_plan_path(shape: str | Shape, spec: PlanSpec | None = None) -> Path | None:
    """The stored certificate :func:`get_plan` would load: shipped (library, no ``spec``), else cached."""
    name = shape if isinstance(shape, str) else None
    obj = get_shape(shape) if isinstance(shape, str) else shape
    if spec is None and name is not None and shipped_path(_library_name(name)).is_file():
        return shipped_path(_library_name(name))
    for s in _specs_for(obj, name, spec):
        if cached_path(obj, s).is_file():
            return cached_path(obj, s)
    return None


def get_plan(
    shape: str | Shape,
    spec: PlanSpec | None = None,
    solve: bool = False,
    progress: bool = False,
    reverify: bool = False,
) -> Certificate:
    """A certified plan: shipped (library shape, ``spec`` None), else cached, else solved if ``solve``.

    Raises :class:`FormatError` for a bad stored file, :class:`InfeasibleError` when solving does not
    certify, and ``ValueError`` when no plan is stored and ``solve`` is False.
    """
    name = shape if isinstance(shape, str) else None
    obj = get_shape(shape) if isinstance(shape, str) else shape
    path = find_plan_path(shape, spec)
    if path is not None:
        if path.parent == PLANS_DIR:
            return load_checked(path, obj, None, reverify)
        stored = [s for s in _specs_for(obj, name, spec) if cached_path(obj, s) == path]
        return load_checked(path, obj, stored[0], reverify)
    if not solve:
        raise ValueError(
            f"no certified plan for {obj.name!r} is shipped or cached; run 'certgrasp plans "
            f"--rebuild --shapes {obj.name}' or call get_plan(..., solve=True)"
        )
    reasons = []
    for s in _specs_for(obj, name, spec):
        res = build_plan(obj, s, progress)
        if res.certified:
            path = cached_path(obj, s)
            path.parent.mkdir(parents=True, exist_ok=True)
            res.certificate.to_json(path)
            return load_checked(path, obj, s)
        reasons.append(res.reason)
    raise InfeasibleError(f"no certified plan for {obj.name!r}: " + " | ".join(reasons))


def _specs_for(shape: Shape, name: str | None, spec: PlanSpec | None) -> tuple[PlanSpec, ...]:
    if spec is not None:
        return (spec,)
    return LIBRARY_SPECS.get(_library_name(name or ""), RANDOM_POLYGON_SPECS)


def build_plan(shape: Shape, spec: PlanSpec, progress: bool = False) -> Any:
    """Run :func:`certifier.certify.certify`; a certified result's certificate carries the plan key."""
    from certifier.certify import certify

    res = certify(shape, spec.certify_options(), progress=progress)
    if res.certificate is not None:
        notes = {
            **res.certificate.notes,
            "plan_key": plan_key(shape, spec),
            "plan_spec": spec.key_fields(),
            "build_seconds": round(res.seconds, 3),
        }
        res = replace(res, certificate=replace(res.certificate, notes=notes))
    return res


@dataclass(frozen=True)
class BuildRow:
    """One line of a library build."""

    shape: str
    certified: bool
    spec: dict
    key: str
    seconds: float
    reason: str
    path: str


def rebuild_shape(name: str) -> list[tuple[BuildRow, str | None]]:
    """Try the specs of library shape ``name`` in order until one certifies (one executor task).

    Returns one ``(row, certificate JSON or None)`` per attempt; the caller writes the certificate.
    """
    shape = get_shape(name)
    out = []
    for spec in LIBRARY_SPECS[name]:
        t0 = time.perf_counter()
        res = build_plan(shape, spec)
        row = BuildRow(name, res.certified, spec.key_fields(), plan_key(shape, spec),
                       time.perf_counter() - t0, res.reason, "")
        out.append((row, res.certificate.to_json() if res.certified else None))
        if res.certified:
            break
    return out


def rebuild_library(
    names: Sequence[str] | None = None, out_dir: Path = PLANS_DIR, progress: bool = True,
    executor: Any = None,
) -> list[BuildRow]:
    """(Re)build the shipped certificates, one executor task per shape (``executor``: a
    :class:`certifier.executor.ExecutorConfig`, default one local worker); writes only verifier-CERTIFIED
    ones (atomically), each checked to load. A failed task is a row with its reason."""
    from certifier.executor import ExecutorConfig, Task, run_tasks

    names = list(names) if names else shape_names()
    unknown = [n for n in names if _library_name(n) not in LIBRARY_SPECS]
    if unknown:
        raise ValueError(f"not library shapes: {unknown}; available: {shape_names()}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    libs = list(dict.fromkeys(_library_name(n) for n in names))
    cfg = replace(executor or ExecutorConfig(), progress=progress, desc="plan library")
    rows: dict[str, list[BuildRow]] = {}
    for result in run_tasks([Task(lib, rebuild_shape, (lib,)) for lib in libs], cfg):
        lib = result.key
        if not result.ok:
            reason = f"{result.status}: {result.reason}"
            rows[lib] = [BuildRow(lib, False, {}, "", result.seconds, reason, "")]
            continue
        rows[lib] = []
        for row, text in result.value:
            if text is not None:
                dest = out_dir / f"{lib}.json"
                atomic_write(dest, text + "\n")
                spec = next(s for s in LIBRARY_SPECS[lib] if plan_key(get_shape(lib), s) == row.key)
                load_checked(dest, get_shape(lib), spec)  # what is shipped must load
                row = replace(row, path=str(dest))
            rows[lib].append(row)
    return [r for lib in libs for r in rows[lib]]


#: The box the set-size columns of :func:`library_status` are read at (issue #13's target):
#: the translation held over ±20° and the rotation held at ±5 mm.
HELD_AT_THETA = math.radians(20.0)
HELD_AT_XY = 0.005


def library_status(plan: str = "mip") -> list[dict[str, Any]]:
    """Per library shape, the shipped certificate ``plan`` (:data:`PLAN_CHOICES`) as measured from
    its file: whether one ships (``error``: why a file was refused), its fingers, steps, plan key,
    certified initial set (``size``: :class:`~certifier.uncertainty.SetSize`; ``box``: the
    inscribed box's half-widths), the largest ±t held over ±20° (``held_xy``, m) and ±θ held at
    ±5 mm (``held_theta``, rad; None: not even the nominal pose) and the final error bound."""
    from certifier.uncertainty import max_rotation_at, max_translation_at, set_size

    check_plan_choice(plan)
    out = []
    for name in shape_names():
        path = (LARGEST_DIR / f"{name}.json") if plan == "largest" else shipped_path(name)
        row: dict[str, Any] = {"shape": name, "plan": plan, "shipped": path.is_file()}
        if path.is_file():
            try:
                cert = load_checked(path, get_shape(name))
                size = set_size(cert.initial_set)
                row.update(
                    n_fingers=cert.n_fingers,
                    key=cert.notes.get("plan_key"),
                    steps=cert.n_steps,
                    theta0=cert.notes.get("plan_spec", {}).get("theta0"),
                    size=size,
                    box=None if size is None else size.box,
                    held_xy=max_translation_at(cert.initial_set, HELD_AT_THETA),
                    held_theta=max_rotation_at(cert.initial_set, HELD_AT_XY),
                    error_bound=cert.final_error_bound,
                )
            except FormatError as exc:
                row.update(shipped=False, error=str(exc))
        out.append(row)
    return out


def plan_env_kwargs(cert: Certificate) -> dict[str, Any]:
    """Environment options that match a certificate: its shape, finger count and radius; no open-hand
    margin (the fingers start at the certificate's first waypoints)."""
    return {
        "shape": cert.shape.to_dict(),
        "n_fingers": cert.n_fingers,
        "finger_radius": cert.finger_radius,
        "open_hand_margin": 0.0,
    }


def expert_env(
    shape: str | Certificate,
    env_id: str | None = None,
    plan: str = "largest",
    **env_kwargs: Any,
) -> tuple[Any, Any]:
    """``(env, expert)`` for a shape with a stored certificate (or for a loaded ``Certificate``),
    ready to run without solving a MIP.

    A shape name loads its ``plan`` (:func:`library_plan`: the largest certified set by default,
    ``"mip"`` for the MIP plan or a cached one). The certifier oracle is supplied for the
    ``"certificate"`` and ``"tracking"`` reward modes. ``env_id`` defaults to
    :data:`grasp_env.LATEST_ENV_ID`.
    """
    import gymnasium as gym

    import grasp_env
    from agents.expert import CertifiedExpert

    cert = shape if isinstance(shape, Certificate) else library_plan(shape, plan)
    if env_kwargs.get("reward_mode") in ("certificate", "tracking") and "reward_oracle" not in env_kwargs:
        from grasp_env.oracle import CertifierOracle

        env_kwargs["reward_oracle"] = CertifierOracle()
    env_id = env_id or grasp_env.LATEST_ENV_ID
    env = gym.make(env_id, certificate=cert, **{**plan_env_kwargs(cert), **env_kwargs})
    return env, CertifiedExpert(cert, env)


def spec_from_dict(d: dict) -> PlanSpec | SearchSpec:
    """The spec a ``key_fields()`` (or ``asdict``) dict describes: a :class:`SearchSpec` when it is
    tagged ``planner: search``, else a :class:`PlanSpec`; :class:`FormatError` names a bad one."""
    d = dict(d)
    kind = d.pop("planner", "mip")
    cls = {"mip": PlanSpec, "search": SearchSpec}.get(kind)
    if cls is None:
        raise FormatError(f"malformed plan options {d}: unknown planner {kind!r}")
    try:
        return cls(**d)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"malformed plan options {d}: {exc}") from exc


def _library_name(name: str) -> str:
    for n in shape_names():
        if n.lower() == name.lower():
            return n
    return name


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def seed_candidates(shape: Shape) -> list[Any]:
    """The shipped certificate of a library shape (same geometry) as a search candidate, else []."""
    return _seed(shape, shipped_path, "shipped")


def largest_seed_candidates(shape: Shape) -> list[Any]:
    """The shipped largest-set certificate of a library shape (same geometry) as a candidate, else []."""
    return _seed(shape, lambda name: LARGEST_DIR / f"{name}.json", "largest")


def _seed(shape: Shape, path_of: Any, label: str) -> list[Any]:
    from certifier.planners import Candidate

    for name in shape_names():
        path = path_of(name)
        if path.is_file() and shape_digest(get_shape(name)) == shape_digest(shape):
            cert = load_checked(path, shape)
            params = {"shape": name}
            if "planner" in cert.notes:  # a search's certificate: how its plan was made
                params["plan"] = str(cert.notes["planner"])
            return [Candidate(np.asarray(cert.waypoints), label, params, cert.goal_contacts,
                              cert.theta_schedule, cert.limit_rule, cert.verifier_config())]
    return []

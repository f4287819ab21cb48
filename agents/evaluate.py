"""The comparison harness: every agent × shape × initial-pose set on the same fixed seeds.

For each shape the certificate (the certified plan and its verifier-computed initial set; for a
library shape the shipped plan ``EvalConfig.plan`` picks, :func:`agents.plan_library.library_plan`:
the largest certified set by default) defines the finger count, the finger radius and the pose sets
(:data:`POSE_SETS`): ``certified`` (samples of the certified initial set), ``boxF`` (its largest
inscribed pose box scaled by F: ``box2``, ``box5``, or any other factor such as ``box1.5``) and
``all-orientations`` (the inscribed box's translation with every orientation). The
initial poses of a (shape, pose set) cell are drawn once from a seeded Generator and replayed for
every agent (each must be clear of both finger starts, see :mod:`agents.zoo`). Per episode the
harness records the final pose, success (the environment's test), the L1 error
(:mod:`agents.metrics`, r = circumradius), the finger trajectory, the per-step cage state
(:func:`cage_state`: the certifier oracle's proof, else the independent verifier's verdict on that
state; "unproven" is kept apart from a refuted cage), the tracking distance to the certified
reference, inference time,
and for the first ``certify_episodes`` episodes of each cell whether the independent verifier
certifies the agent's own finger trajectory.

Outputs (:func:`write_outputs`): ``episodes.csv``, ``summary.csv``, ``results.md`` and the plots of
:mod:`agents.eval_plots`.
"""

from __future__ import annotations

import csv
import hashlib
import importlib.util
import json
import pickle
import time
import warnings
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.base import Agent
from agents.metrics import EpisodeRecord, pose_l1_error, summarise, tracking_distance
from agents.zoo import (
    AgentContext,
    build_agent,
    is_learned,
    model_dir,
    model_unavailable,
    start_of,
    trained_env_options,
)
from certifier.geometry.symmetry import symmetry_group
from certifier.jsonio import atomic_open, atomic_write
from certifier.pose_set import PoseBox, PoseSet
from grasp_env import LATEST_VERSION, physics_of
from grasp_env.config import EnvConfig
from grasp_env.env import SensorlessGraspEnv, resolve_shape
from grasp_env.oracle import CertifierOracle
from grasp_env.reference import DEFAULT_SPEED_FRACTION, timed_plan

DEFAULT_AGENTS = (
    "expert",
    "force_closure",
    "centroid",
    "goldberg",
    "random",
    "bc",
    "dagger",
    "ppo-sparse",
    "ppo-dense",
    "ppo-certificate",
    "ppo-tracking",
    "ppo-dense-h4",
)
#: The default pose sets: the certified initial set, its inscribed box scaled 2x and 5x, every orientation.
POSE_SETS = ("certified", "box2", "box5", "all-orientations")
#: Name of the pose set with the inscribed box's translation and every orientation.
ALL_ORIENTATIONS = "all-orientations"


@dataclass(frozen=True)
class EvalConfig:
    """What to evaluate and how much."""

    shapes: tuple[str, ...] = ("square", "rectangle", "T")
    #: Which shipped certificate of a library shape (:data:`agents.plan_library.PLAN_CHOICES`).
    plan: str = "largest"
    agents: tuple[str, ...] = DEFAULT_AGENTS
    pose_sets: tuple[str, ...] = POSE_SETS
    episodes: int = 100
    seed: int = 0
    episode_steps: int = 200
    #: Episodes per cell whose trajectory the independent verifier checks (0 = off) ...
    certify_episodes: int = 10
    #: ... and for learned agents, whose jittery trajectories keep every step (each verification
    #: costs several times an expert episode's, whose plan compresses to a few segments).
    certify_episodes_learned: int = 3
    #: Pose sets whose cells the episode-level verifier checks (trajectories from the enlarged boxes
    #: take far longer to verify: skipped for time by default).
    certify_sets: tuple[str, ...] = ("certified",)
    #: Run the per-step cage oracle (cage-violation and cage-unproven metrics) ...
    check_cage: bool = True
    #: ... every ``cage_stride`` control steps (and at the last step) ...
    cage_stride: int = 5
    #: ... and ask the independent verifier about the states the oracle does not prove caged, after
    #: its first proof (:func:`run_episode`); False: such states stay "unproven" (none "escaped").
    resolve_cage: bool = True
    #: Directory of finished (agent, shape, pose set) cells, reused when their inputs are unchanged.
    cache_dir: str | None = "out/eval/cells"
    models_dir: str = "out/models"
    #: Directory with ``SHAPE.json`` certificates; None = the shipped plan library.
    certificates_dir: str | None = None
    #: Episodes drawn per agent in the trajectory overlays.
    overlay_episodes: int = 30
    #: Environment version whose physics every episode runs on (:data:`grasp_env.PHYSICS_VERSIONS`;
    #: the newcomer's default, :data:`grasp_env.LATEST_VERSION`); part of every cell's cache key and
    #: of the configuration written with the results, and learned agents run only at the version
    #: they were trained on.
    env_version: str = LATEST_VERSION

    def __post_init__(self) -> None:
        """Reject an unknown environment version (``ValueError`` naming the known ones)."""
        physics_of(self.env_version)


@dataclass
class EvalResult:
    """Episode records, group summaries, agents skipped (with the reason), wall time."""

    records: list[EpisodeRecord] = field(default_factory=list)
    summaries: list[dict[str, Any]] = field(default_factory=list)
    skipped: list[dict[str, str]] = field(default_factory=list)
    references: dict[str, np.ndarray] = field(default_factory=dict)
    seconds: float = 0.0


def load_certificate(shape_name: str, certificates_dir: str | None, plan: str = "largest") -> Any:
    """The certified certificate of ``shape_name`` from ``certificates_dir/SHAPE.json`` or the plan library.

    The plan library (:func:`agents.plan_library.library_plan`) returns the shipped certificate
    ``plan`` of a library shape (``"largest"``: the largest certified set; ``"mip"``: the MIP plan),
    or for ``"mip"`` a cached certificate, solving and verifying one (and caching it) when none
    exists; a certificate the verifier does not certify is never returned.
    """
    from certifier.certificate import Certificate

    if certificates_dir is not None:
        path = Path(certificates_dir) / f"{shape_name.replace(':', '_')}.json"
        if not path.is_file():
            raise FileNotFoundError(f"no certificate {path} for shape {shape_name!r}")
        return Certificate.from_json(path)
    from agents.plan_library import library_plan

    return library_plan(shape_name, plan, solve=True)


def parse_pose_set_name(name: str) -> float | None:
    """Check a pose set's name: the box factor F of ``boxF`` (> 0), None for ``certified`` and
    ``all-orientations``; ``ValueError`` naming the accepted forms otherwise."""
    forms = f"use 'certified', 'boxF' (e.g. box2) or '{ALL_ORIENTATIONS}'"
    if name in ("certified", ALL_ORIENTATIONS):
        return None
    if name.startswith("box"):
        try:
            factor = float(name[3:])
        except ValueError as exc:
            raise ValueError(f"pose set {name!r}: F of boxF is not a number; {forms}") from exc
        if not factor > 0 or not np.isfinite(factor):
            raise ValueError(f"pose set {name!r}: the factor of boxF must be positive and finite")
        return factor
    raise ValueError(f"unknown pose set {name!r}; {forms}")


def pose_set_named(name: str, certificate: Any) -> PoseSet:
    """``certified`` = the certificate's initial set; ``boxF`` = its inscribed box scaled by F;
    ``all-orientations`` = the inscribed box's translation half-widths with every orientation."""
    factor = parse_pose_set_name(name)
    init = certificate.initial_set
    if name == "certified":
        return init
    box = init.inscribed_box
    if not isinstance(box, PoseBox):
        raise ValueError(f"pose set {name!r} needs the certificate's inscribed box")
    if name == ALL_ORIENTATIONS:
        return PoseBox((box.half_widths[0], box.half_widths[1], float(np.pi)), box.center[:2] + (0.0,))
    return box.scaled(factor)


def theta_half_width(pose_set: PoseSet) -> float:
    """Largest |θ| of the set around the nominal 0 (rad)."""
    if isinstance(pose_set, PoseBox):
        return abs(pose_set.center[2]) + pose_set.half_widths[2]
    lo, hi = pose_set.theta_range
    return max(abs(lo), abs(hi))


def _cell_seed(seed: int, *names: str) -> np.random.Generator:
    """A Generator for one cell, stable across runs and independent of dict order."""
    return np.random.default_rng([seed] + [zlib.crc32(n.encode()) for n in names])


def draw_poses(
    envs: list[SensorlessGraspEnv],
    pose_set: PoseSet,
    n: int,
    rng: np.random.Generator,
    max_draws: int = 100_000,
) -> np.ndarray:
    """``n`` poses of ``pose_set`` that every env in ``envs`` accepts as an explicit initial pose."""
    poses = []
    for _ in range(max_draws):
        if len(poses) == n:
            break
        pose = np.asarray(pose_set.sample(rng), dtype=float)
        try:
            for env in envs:
                env.reset(seed=0, options={"initial_pose": pose.tolist()})
        except ValueError:
            continue
        poses.append(pose)
    if len(poses) < n:
        raise ValueError(f"only {len(poses)} of {n} poses of the set are clear of the finger starts")
    return np.array(poses)


def run_episode(
    env: SensorlessGraspEnv,
    agent: Agent,
    seed: int,
    pose: np.ndarray,
    oracle: CertifierOracle | None = None,
    certificate: Any = None,
    cage_stride: int = 1,
    resolve_cage: bool = True,
) -> tuple[dict[str, Any], np.ndarray, list[str] | None, float]:
    """One episode from ``pose``: final info, fingers (T+1, N, 2), per-step cage states, inference seconds.

    The cage states (:data:`CAGE_STATES`) come from :func:`cage_state` on the true state: the
    certifier oracle's conservative ``caged`` term (a proof: the certificate while the fingers
    follow it, else the band check), and where it proves nothing (with ``resolve_cage``) the
    independent verifier's verdict, asked only where it can change :func:`cage_outcome`: after the
    first step the oracle proves caged and until the first proven escape (an episode the oracle
    never proves caged stays "unproven"; the verifier costs up to about a second per state).
    """
    obs, info = env.reset(seed=seed, options={"initial_pose": pose.tolist()})
    agent.reset(seed)
    fingers = [info["fingers"].copy()]
    flags = None
    if oracle is not None:
        oracle.reset(certificate, env.shape, env.config)
        flags = [cage_state(oracle, env.shape, env.config.finger_radius, info, 0, False)]
    step = 0
    spent, done = 0.0, False
    while not done:
        t0 = time.perf_counter()
        action = agent.act(obs)
        spent += time.perf_counter() - t0
        obs, _, terminated, truncated, info = env.step(action)
        step += 1
        fingers.append(info["fingers"].copy())
        done = terminated or truncated
        if flags is not None and (step % cage_stride == 0 or done):
            # the verifier only where it can change the outcome: after a proven cage, before an escape
            ask = resolve_cage and "caged" in flags and "escaped" not in flags
            flags.append(cage_state(oracle, env.shape, env.config.finger_radius, info, step, ask))
    return info, np.stack(fingers), flags, spent


#: Per-step cage states of an episode: proven caged, proven escaped (REFUTED), neither.
CAGE_STATES = ("caged", "escaped", "unproven")
#: Thinning (m) of penetrating fingers beyond their penetration for the verifier's cage proof.
CAGE_THIN_MARGIN = 1e-6


def cage_state(
    oracle: CertifierOracle,
    shape: Any,
    finger_radius: float,
    info: dict[str, Any],
    step: int,
    resolve: bool = True,
) -> str:
    """The state after ``step`` control steps: ``"caged"``, ``"escaped"`` or ``"unproven"``
    (``shape`` and ``finger_radius``: the episode's, as the oracle was reset with).

    ``"caged"`` when the oracle proves the cage, else (``resolve``) when the independent verifier
    (:func:`certifier.verify.verify_cage`) certifies it: at the true finger radius, or, where the
    simulator lets fingers sink into the object (the verifier does not judge poses in collision),
    with the fingers thinned by their penetration plus :data:`CAGE_THIN_MARGIN` at the same
    centres (a cage of thinner fingers is a cage of the real ones: their free component holding
    the object lies inside the thinner fingers'). ``"escaped"`` only when the verifier refutes the
    cage of a collision-free state at the true radius. Everything else is ``"unproven"``.
    """
    pose = np.asarray(info["object_pose"], float)
    fingers = np.asarray(info["fingers"], float)
    if oracle.caged(pose, fingers, step)[0]:
        return "caged"
    if not resolve:
        return "unproven"
    from certifier.verify import finger_clearances, verify_cage

    radius = float(finger_radius)
    gap = float(finger_clearances(shape, fingers, radius, pose).min())
    if gap < 0:
        radius += gap - CAGE_THIN_MARGIN
        if radius <= 0:
            return "unproven"
    verdict = verify_cage(shape, fingers, radius, pose).verdict.value
    if verdict == "CERTIFIED":
        return "caged"
    return "escaped" if verdict == "REFUTED" and gap >= 0 else "unproven"


def cage_outcome(flags: list[str] | list[bool] | None) -> str | None:
    """``"kept"``, ``"violated"`` or ``"unproven"`` for an episode's per-step cage states.

    From the first caged step on (the whole episode if none is caged): ``"violated"`` when some
    step is proven escaped, ``"unproven"`` when some step is not proven caged (or none ever is),
    else ``"kept"``. Booleans are read as oracle flags (True caged, False unproven: the oracle
    never refutes). None without flags.
    """
    if flags is None:
        return None
    states = [("caged" if f else "unproven") if isinstance(f, bool | np.bool_) else f for f in flags]
    bad = set(states) - set(CAGE_STATES)
    if bad:
        raise ValueError(f"unknown cage states {sorted(bad)}; expected {CAGE_STATES}")
    tail = states[states.index("caged"):] if "caged" in states else states
    if "escaped" in tail:
        return "violated"
    if "caged" not in states or "unproven" in tail:
        return "unproven"
    return "kept"


def cage_violation(flags: list[str] | list[bool] | None) -> bool | None:
    """True when a step from the first caged one on is proven escaped (:func:`cage_outcome`)."""
    outcome = cage_outcome(flags)
    return None if outcome is None else outcome == "violated"


def cage_unproven(flags: list[str] | list[bool] | None) -> bool | None:
    """True when no escape is proven but some step from the first caged one on (or every step, when
    none is caged) is not proven caged (:func:`cage_outcome`)."""
    outcome = cage_outcome(flags)
    return None if outcome is None else outcome == "unproven"


def episode_certified(
    shape: Any, fingers: np.ndarray, radius: float, initial_pose: np.ndarray, config: EnvConfig
) -> bool:
    """The episode-level oracle: does the recorded trajectory itself certify the grasp (independent verifier)?

    Reachable sets start at the caged component of the episode's true initial pose; convergence
    uses the environment's success tolerances.
    """
    from certifier.trajectory import certify_trajectory

    verdict = certify_trajectory(
        shape,
        fingers,
        radius,
        goal=config.goal_pose,
        initial_pose=initial_pose,
        tolerances=(config.success_translation_tol, config.success_rotation_tol),
    )
    return bool(verdict.certified)


def _configs(shape_name: str, cert: Any, pose_set: PoseSet, cfg: EvalConfig) -> tuple[EnvConfig, EnvConfig]:
    common = {
        "shape": shape_name,
        "n_fingers": int(cert.n_fingers),
        "finger_radius": float(cert.finger_radius),
        "episode_steps": cfg.episode_steps,
        **physics_of(cfg.env_version).overrides(),
    }
    return (
        EnvConfig.from_kwargs(**common),
        EnvConfig.from_kwargs(**common, init_pose_set=pose_set.to_dict()),
    )


@dataclass
class _CellInputs:
    """What the cells of one (shape, pose set) share: configurations, environments, poses, seeds."""

    cert_cfg: EnvConfig
    envs: dict[str, SensorlessGraspEnv]
    reference: np.ndarray
    poses: np.ndarray
    seeds: list[int]
    ctx: AgentContext

    def close(self) -> None:
        """Close the environments."""
        for env in self.envs.values():
            env.close()


def _cell_inputs(cfg: EvalConfig, shape_name: str, set_name: str, cert: Any) -> _CellInputs:
    """The deterministic inputs of the (shape, pose set) cells (same in the driver and in a worker)."""
    shape = resolve_shape(shape_name)
    pose_set = pose_set_named(set_name, cert)
    cert_cfg, open_cfg = _configs(shape_name, cert, pose_set, cfg)
    envs = {
        "certificate": SensorlessGraspEnv(**{**cert_cfg.to_dict(), "certificate": cert}),
        "open_hand": SensorlessGraspEnv(**open_cfg.to_dict()),
    }
    reference = timed_plan(
        np.asarray(cert.waypoints), cert_cfg.max_step_travel, DEFAULT_SPEED_FRACTION
    ).trajectory(cfg.episode_steps)
    rng = _cell_seed(cfg.seed, shape_name, set_name)
    poses = draw_poses(list(envs.values()), pose_set, cfg.episodes, rng)
    seeds = [int(v) for v in rng.integers(0, 2**31 - 1, cfg.episodes)]
    ctx = AgentContext(
        shape,
        shape_name,
        cert,
        cert_cfg,
        open_cfg,
        theta_half_width(pose_set),
        Path(cfg.models_dir),
        cfg.seed,
    )
    return _CellInputs(cert_cfg, envs, reference, poses, seeds, ctx)


def run_cell(
    cfg: EvalConfig, shape_name: str, set_name: str, agent_name: str, cert: Any
) -> list[EpisodeRecord] | None:
    """The episodes of one (agent, shape, pose set) cell (an executor task); None without a trained model."""
    inputs = _cell_inputs(cfg, shape_name, set_name, cert)
    try:
        agent = build_agent(agent_name, inputs.ctx)
        if agent is None:
            return None
        shape, cert_cfg = inputs.ctx.shape, inputs.cert_cfg
        env = inputs.envs[start_of(agent_name)]
        observe = trained_env_options(agent_name, inputs.ctx)
        if observe:  # a model trained on another observation than proprio sees that one here too
            env = inputs.envs["observed"] = SensorlessGraspEnv(
                **{**env.config.to_dict(), **observe, "certificate": cert})
        oracle = CertifierOracle() if cfg.check_cage else None
        group = []
        for i, (pose, seed) in enumerate(zip(inputs.poses, inputs.seeds, strict=True)):
            info, fingers, flags, spent = run_episode(env, agent, seed, pose, oracle, cert, cfg.cage_stride,
                                                      cfg.resolve_cage)
            certified = None
            if i < _certify_count(cfg, agent_name, set_name):
                certified = episode_certified(shape, fingers, float(cert.finger_radius), pose, env.config)
            final = np.asarray(info["object_pose"], float)
            group.append(
                EpisodeRecord(
                    agent=agent_name,
                    shape=shape_name,
                    pose_set=set_name,
                    seed=seed,
                    initial_pose=pose,
                    final_pose=final,
                    success=bool(info["is_success"]),
                    length=len(fingers) - 1,
                    fingers=fingers,
                    l1_error=pose_l1_error(final, cert_cfg.goal_pose, shape.circumradius,
                                           symmetry_group(shape)),
                    inference_seconds=spent,
                    caged_violation=cage_violation(flags),
                    cage_unproven=cage_unproven(flags),
                    certified=certified,
                    tracking=tracking_distance(fingers, inputs.reference),
                    extra={
                        "final_penetration": float(info["penetration"]),
                        "final_contacts": int(info["n_contacts"]),
                        "crushed": bool(info.get("crushed", False)),
                    },
                )
            )
        return group
    finally:
        inputs.close()


def evaluate(
    cfg: EvalConfig, progress: bool = True, certificates: dict[str, Any] | None = None,
    executor: Any = None,
) -> EvalResult:
    """Run the whole comparison (see the module docstring).

    ``certificates`` (shape name -> certificate object) overrides :func:`load_certificate`. Cells
    not in the cache run as tasks of ``executor`` (a :class:`certifier.executor.ExecutorConfig`;
    default one local worker); each finished cell is cached as it arrives, and a failed cell raises
    ``RuntimeError`` after the others finished.
    """
    from dataclasses import replace

    from certifier.executor import ExecutorConfig, Task, run_tasks

    t_start = time.time()
    res = EvalResult()
    cells: list[tuple[str, str, str, str]] = []  # (shape, pose set, agent, cache key), in table order
    groups: dict[int, list[EpisodeRecord] | None] = {}
    unavailable: dict[int, str] = {}  # cell -> why its learned agent cannot run (no task, no cache)
    tasks = []
    for shape_name in cfg.shapes:
        cert = (certificates or {}).get(shape_name) or load_certificate(shape_name, cfg.certificates_dir,
                                                                        cfg.plan)
        for set_name in cfg.pose_sets:
            inputs = _cell_inputs(cfg, shape_name, set_name, cert)
            res.references[shape_name] = inputs.reference
            for agent_name in cfg.agents:
                reason = model_unavailable(agent_name, inputs.ctx)
                if reason is not None:
                    unavailable[len(cells)] = reason
                    groups[len(cells)] = None
                    cells.append((shape_name, set_name, agent_name, ""))
                    continue
                env = inputs.envs[start_of(agent_name)]
                key = _cell_key(cfg, agent_name, shape_name, set_name, cert, inputs.poses, inputs.seeds,
                                env.config)
                cached = _load_cell(cfg, key)
                if cached is not None:
                    groups[len(cells)] = cached
                else:
                    args = (cfg, shape_name, set_name, agent_name, cert)
                    tasks.append(Task(str(len(cells)), run_cell, args))
                cells.append((shape_name, set_name, agent_name, key))
            inputs.close()
    failures = []
    for result in run_tasks(tasks, replace(executor or ExecutorConfig(), progress=progress, desc="evaluate")):
        idx = int(result.key)
        if not result.ok:
            failures.append(f"{'/'.join(cells[idx][:3])}: {result.status}: {result.reason}")
            continue
        groups[idx] = result.value
        if result.value is not None:
            _store_cell(cfg, cells[idx][3], result.value)
    if failures:
        raise RuntimeError("evaluation cells failed (the others are cached): " + "; ".join(failures))
    for idx, (shape_name, _, agent_name, _) in enumerate(cells):
        group = groups[idx]
        if group is None:
            res.skipped.append({"agent": agent_name, "shape": shape_name,
                                "reason": unavailable.get(idx, "no trained model")})
            continue
        res.records += group
        res.summaries.append(summarise(group))
    res.seconds = time.time() - t_start
    return res


def _cell_key(
    cfg: EvalConfig,
    agent: str,
    shape: str,
    pose_set: str,
    cert: Any,
    poses: np.ndarray,
    seeds: list[int],
    env_config: EnvConfig,
) -> str:
    """Hash of everything a cell's episodes depend on (agent files included for learned agents).

    The environment's whole configuration is part of it (success tolerances and termination rule
    included), and so is the source of the environment's success and termination code and of the
    episode-level oracle and the independent verifier it runs (:func:`_verdict_sources`), so a cell
    computed under another success test or verifier is never reused; so are
    the plan choice (``cfg.plan``) and the certificate's content hash (its initial set, from which
    the pose sets come, included), so a cell of one shipped plan is never reused for another, and
    the environment version (``cfg.env_version``), so cells of two physics are never mixed.
    """
    h = hashlib.sha256()
    h.update(repr(("env version", cfg.env_version)).encode())
    h.update(json.dumps(env_config.to_dict(), sort_keys=True, default=str).encode())
    for path in _verdict_sources():
        h.update(path.read_bytes())
    for part in (
        agent,
        shape,
        pose_set,
        cfg.episode_steps,
        _certify_count(cfg, agent, pose_set),
        cfg.check_cage,
        cfg.cage_stride,
        ("cage states", CAGE_STATES, cfg.resolve_cage, CAGE_THIN_MARGIN),
    ):
        h.update(repr(part).encode())
    h.update(repr(("plan", cfg.plan, cert.digest())).encode())
    h.update(np.asarray(cert.waypoints, dtype=float).tobytes())
    h.update(np.asarray(poses, dtype=float).tobytes())
    h.update(repr(seeds).encode())
    if is_learned(agent):
        d = model_dir(cfg.models_dir, shape, agent)
        for f in sorted(d.glob("*")):
            if f.suffix in (".pt", ".zip", ".json") and not f.name.startswith("checkpoint"):
                h.update(f.read_bytes())
    else:
        for mod in ("agents.expert", "agents.baselines.planned", f"agents.baselines.{_module_of(agent)}"):
            spec = importlib.util.find_spec(mod)
            if spec is not None and spec.origin:
                h.update(Path(spec.origin).read_bytes())
    return h.hexdigest()[:20]


#: Modules whose source decides a cell's success, termination and oracle verdicts (hashed into the key).
_VERDICT_MODULES = ("grasp_env.env", "grasp_env.rewards", "grasp_env.config", "certifier.trajectory")
#: Packages whose every module is hashed too: the independent verifier the episode-level oracle runs.
_VERDICT_PACKAGES = ("certifier.verify",)


def _verdict_sources() -> list[Path]:
    """Source files of :data:`_VERDICT_MODULES` and of every module of :data:`_VERDICT_PACKAGES`, in a
    fixed order (a change to the verifier invalidates the cached cells' certification column)."""
    paths = []
    for mod in _VERDICT_MODULES:
        spec = importlib.util.find_spec(mod)
        if spec is not None and spec.origin:
            paths.append(Path(spec.origin))
    for pkg in _VERDICT_PACKAGES:
        spec = importlib.util.find_spec(pkg)
        if spec is not None and spec.submodule_search_locations:
            for loc in spec.submodule_search_locations:
                paths += sorted(Path(loc).glob("*.py"))
    return paths


def _certify_count(cfg: EvalConfig, agent: str, pose_set: str) -> int:
    """Episodes of a cell the episode-level verifier checks for ``agent`` on ``pose_set``."""
    if pose_set not in cfg.certify_sets:
        return 0
    return cfg.certify_episodes_learned if is_learned(agent) else cfg.certify_episodes


def _module_of(agent: str) -> str:
    return {"random": "random_agent"}.get(agent, agent)


def _load_cell(cfg: EvalConfig, key: str) -> list[EpisodeRecord] | None:
    if cfg.cache_dir is None:
        return None
    path = Path(cfg.cache_dir) / f"{key}.pkl"
    if not path.is_file():
        return None
    try:
        with open(path, "rb") as fh:
            group = pickle.load(fh)
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, IndexError, ValueError,
            TypeError) as exc:  # a truncated or foreign file: recompute the cell, never crash
        warnings.warn(f"evaluation cache entry {path} is unreadable ({type(exc).__name__}: {exc}); "
                      "recomputing the cell", RuntimeWarning, stacklevel=2)
        return None
    if not isinstance(group, list) or not all(isinstance(r, EpisodeRecord) for r in group):
        warnings.warn(f"evaluation cache entry {path} does not hold episode records; recomputing the cell",
                      RuntimeWarning, stacklevel=2)
        return None
    return group


def _store_cell(cfg: EvalConfig, key: str, group: list[EpisodeRecord]) -> None:
    if cfg.cache_dir is None:
        return
    d = Path(cfg.cache_dir)
    d.mkdir(parents=True, exist_ok=True)
    with atomic_open(d / f"{key}.pkl", "wb") as fh:
        pickle.dump(group, fh)


SUMMARY_COLUMNS = (
    "agent",
    "shape",
    "pose_set",
    "episodes",
    "success_rate",
    "success_lo",
    "success_hi",
    "l1_median",
    "l1_p90",
    "cage_violation_rate",
    "cage_unproven_rate",
    "cage_checked",
    "certified_share",
    "certified_checked",
    "tracking_mean",
    "length_mean",
    "inference_ms_per_step",
    "penetration_p90",
    "penetration_max",
    "crushed_rate",
)


def paired_comparison(
    records: list[EpisodeRecord], a: str = "expert", b: str = "force_closure"
) -> list[dict]:
    """Per (shape, pose set): median final L1 error of agents ``a`` and ``b`` on the same initial poses,
    their ratio, and the share of poses on which ``a`` ends closer to the goal than ``b``."""
    out = []
    cells = sorted({(r.shape, r.pose_set) for r in records})
    for shape, ps in cells:
        ra = {
            (r.seed, tuple(r.initial_pose)): r
            for r in records
            if (r.agent, r.shape, r.pose_set) == (a, shape, ps)
        }
        rb = {
            (r.seed, tuple(r.initial_pose)): r
            for r in records
            if (r.agent, r.shape, r.pose_set) == (b, shape, ps)
        }
        common = sorted(set(ra) & set(rb))
        if not common:
            continue
        la = np.array([ra[k].l1_error for k in common])
        lb = np.array([rb[k].l1_error for k in common])
        out.append(
            {
                "shape": shape,
                "pose_set": ps,
                "pairs": len(common),
                f"{a}_l1_median": float(np.median(la)),
                f"{b}_l1_median": float(np.median(lb)),
                "ratio": float(np.median(lb) / max(np.median(la), 1e-12)),
                f"{a}_closer_share": float(np.mean(la < lb)),
            }
        )
    return out


def paired_table(rows: list[dict], a: str = "expert", b: str = "force_closure") -> str:
    """Markdown of :func:`paired_comparison`."""
    lines = [
        f"| shape | pose set | pairs | {a} L1 median mm | {b} L1 median mm | ratio {b}/{a} | {a} closer |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['shape']} | {r['pose_set']} | {r['pairs']} | {1e3 * r[f'{a}_l1_median']:.3f} | "
            f"{1e3 * r[f'{b}_l1_median']:.3f} | {r['ratio']:.1f} | {100 * r[f'{a}_closer_share']:.0f}% |"
        )
    return "\n".join(lines) + "\n"


def markdown_table(summaries: list[dict[str, Any]]) -> str:
    """The results table: success [Wilson 95%], L1 median / p90 (mm), cage violation (a proven escape) and
    unproven (missing in summaries of older runs, whose "violation" meant unproven: –), certified share,
    final finger penetration (p90 / max, mm; missing in summaries of older runs: –), crushed share, ..."""
    head = (
        "| agent | shape | pose set | n | success [95% CI] | L1 median mm | L1 p90 mm | cage violation "
        "| cage unproven | certified (n) | penetration p90 / max mm | crushed | tracking mm | length "
        "| ms/step |"
    )
    lines = [head, "|" + "---|" * 15]

    nan = float("nan")

    def mm(v: float) -> str:
        return "–" if v != v else f"{1e3 * v:.2f}"

    def pct(v: float) -> str:
        return "–" if v != v else f"{100 * v:.0f}%"

    for s in summaries:
        lines.append(
            f"| {s['agent']} | {s['shape']} | {s['pose_set']} | {s['episodes']} | "
            f"{100 * s['success_rate']:.0f}% [{100 * s['success_lo']:.0f}, {100 * s['success_hi']:.0f}] | "
            f"{1e3 * s['l1_median']:.2f} | {1e3 * s['l1_p90']:.2f} | {pct(s['cage_violation_rate'])} | "
            f"{pct(s.get('cage_unproven_rate', nan))} | "
            f"{pct(s['certified_share'])} ({s['certified_checked']}) | "
            f"{mm(s.get('penetration_p90', nan))} / {mm(s.get('penetration_max', nan))} | "
            f"{pct(s.get('crushed_rate', nan))} | {1e3 * s['tracking_mean']:.1f} | "
            f"{s['length_mean']:.0f} | {s['inference_ms_per_step']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(
    res: EvalResult, cfg: EvalConfig, out_dir: str | Path, plots: bool = True
) -> dict[str, Path]:
    """Write ``episodes.csv``, ``summary.csv``, ``results.md`` (+ plots); returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"episodes": out / "episodes.csv", "summary": out / "summary.csv", "table": out / "results.md"}
    if res.records:
        with atomic_open(paths["episodes"], "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(res.records[0].row()))
            w.writeheader()
            w.writerows(r.row() for r in res.records)
    with atomic_open(paths["summary"], "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(SUMMARY_COLUMNS))
        w.writeheader()
        w.writerows({k: s[k] for k in SUMMARY_COLUMNS} for s in res.summaries)
    skipped = "".join(
        f"- {s['agent']} on {s['shape']}: {s['reason']}\n"
        for s in {(d["agent"], d["shape"]): d for d in res.skipped}.values()
    )
    text = markdown_table(res.summaries)
    pairs = paired_comparison(res.records)
    if pairs:
        text += "\nCertified expert vs force-closure baseline on the same initial poses (final L1 error):\n\n"
        text += paired_table(pairs)
    if skipped:
        text += "\nNot evaluated:\n" + skipped
    from agents.datasets import code_reference

    text += f"\nEvaluation wall time {res.seconds:.0f} s. Configuration: `{json.dumps(asdict(cfg))}`\n"
    text += f"\nCode: {code_reference()}\n"
    atomic_write(paths["table"], text)
    if plots and res.records:
        from agents.eval_plots import plot_all

        paths.update(plot_all(res, cfg, out))
    return paths

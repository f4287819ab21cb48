"""Simulation validation of certificates: run an agent from many initial poses and measure the outcome.

The initial poses are drawn with a seeded generator from the certificate's certified initial set
(``"certified"``) or from a pose box around the nominal pose (``"box:X,Y,DEG"``: half-widths in
millimetres, millimetres and degrees), and passed to the environment explicitly
(``reset(options={"initial_pose": ...})``), so every episode is reproducible from ``(seed, index)``.
Poses of a box that overlap the first fingers are physically impossible starts and are redrawn.
Each episode records success, the final pose error, the deepest finger penetration, and whether
the initial pose lies in the certified set. The success rate comes with its Wilson 95% interval.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from agents.metrics import wilson_interval
from certifier.constants import DEFAULTS
from certifier.geometry.distance import ShapeDistance
from certifier.jsonio import atomic_open
from certifier.pose_set import PoseBox, PoseSet

AGENTS = ("expert",)
#: Control steps the expert holds the goal grasp after the plan in ``to_completion`` runs.
HOLD_STEPS = 10


@dataclass(frozen=True)
class EpisodeOutcome:
    """One simulated episode."""

    index: int
    x0: float
    y0: float
    theta0: float
    in_certified_set: bool
    success: bool
    steps: int
    x: float
    y: float
    theta: float
    error_mm: float
    error_deg: float
    max_penetration_mm: float
    #: Whether the episode ended with the crush guard stopping the hand (``info["crushed"]``).
    crushed: bool = False
    note: str = ""


@dataclass(frozen=True)
class SimulationSummary:
    """Aggregate of a set of episodes."""

    episodes: int
    successes: int
    rate: float
    interval: tuple[float, float]
    mean_error_mm: float
    max_error_mm: float
    mean_error_deg: float
    max_error_deg: float
    in_set_fraction: float
    #: CPU seconds of this process spent in the episodes (environment construction and pose
    #: sampling excluded); 0 when not measured.
    cpu_s: float = 0.0

    def line(self) -> str:
        """One human-readable line."""
        lo, hi = self.interval
        return (
            f"success {self.successes}/{self.episodes} = {100 * self.rate:.1f}% "
            f"(95% Wilson [{100 * lo:.1f}, {100 * hi:.1f}]%), final error mean {self.mean_error_mm:.3f} mm / "
            f"{self.mean_error_deg:.3f} deg, max {self.max_error_mm:.3f} mm / {self.max_error_deg:.3f} deg; "
            f"{100 * self.in_set_fraction:.0f}% of initial poses in the certified set"
        )


def parse_pose_set(spec: str, certificate: Any) -> PoseSet:
    """``"certified"`` -> the certificate's initial set; ``"box:X,Y,DEG"`` -> a PoseBox (mm, mm, degrees)."""
    if spec == "certified":
        if certificate.initial_set is None:
            raise ValueError("the certificate has no certified initial set")
        return certificate.initial_set
    if spec.startswith("box:"):
        try:
            x, y, deg = (float(v) for v in spec[4:].split(","))
        except ValueError as exc:
            raise ValueError(
                f"bad pose set {spec!r}: use box:X,Y,DEG (half-widths in mm, mm, degrees)"
            ) from exc
        if min(x, y, deg) < 0 or not all(map(math.isfinite, (x, y, deg))):
            raise ValueError(f"bad pose set {spec!r}: half-widths must be finite and non-negative")
        reach = DEFAULTS.workspace_half_width * 1e3
        if max(x, y) >= reach:
            raise ValueError(f"bad pose set {spec!r}: the translation half-widths must be below the "
                             f"workspace half-width, {reach:g} mm")
        if deg > 180.0:
            raise ValueError(f"bad pose set {spec!r}: the orientation half-width must be at most 180 degrees")
        return PoseBox((x * 1e-3, y * 1e-3, math.radians(deg)))
    raise ValueError(f"bad pose set {spec!r}: use 'certified' or 'box:X,Y,DEG'")


def sample_initial_poses(
    pose_set: PoseSet,
    rng: np.random.Generator,
    n: int,
    shape: Any,
    fingers: np.ndarray,
    finger_radius: float,
    max_draws: int = 2_000_000,
) -> np.ndarray:
    """``n`` poses of ``pose_set`` that do not overlap the disk fingers (redrawn otherwise)."""
    dist = ShapeDistance(shape)
    out: list[np.ndarray] = []
    draws = 0
    while len(out) < n:
        batch = np.atleast_2d(pose_set.sample(rng, max(n - len(out), 1024)))
        draws += len(batch)
        ok = dist.signed_distance(batch, fingers).min(axis=1) >= finger_radius
        out.extend(batch[ok])
        if draws > max_draws:
            raise ValueError(f"only {len(out)} of {n} poses of the set clear the fingers after {draws} draws")
    return np.array(out[:n])


def make_agent(name: str, certificate: Any, env: Any) -> Any:
    """An agent by name (``"expert"``: the certified expert)."""
    if name == "expert":
        from agents.expert import CertifiedExpert

        return CertifiedExpert(certificate, env)
    raise ValueError(f"unknown agent {name!r}; available: {AGENTS}")


def run_episode(
    env: Any, agent: Any, pose: np.ndarray, seed: int, index: int, in_set: bool
) -> EpisodeOutcome:
    """One episode from ``pose``; the final pose error is measured when the episode ends."""
    obs, info = env.reset(seed=seed, options={"initial_pose": [float(v) for v in pose]})
    agent.reset(seed)
    depth, steps, done = float(info["penetration"]), 0, False
    while not done:
        action, _ = agent.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        depth = max(depth, float(info["penetration"]))
        done = terminated or truncated
    x, y, th = (float(v) for v in info["object_pose"])
    return EpisodeOutcome(
        index,
        float(pose[0]),
        float(pose[1]),
        float(pose[2]),
        bool(in_set),
        bool(info["is_success"]),
        steps,
        x,
        y,
        th,
        1e3 * float(info["translation_error"]),
        math.degrees(float(info["rotation_error"])),
        1e3 * depth,
        bool(info["crushed"]),
    )


def summarise(outcomes: list[EpisodeOutcome], cpu_s: float = 0.0) -> SimulationSummary:
    """Success rate with its Wilson interval and the final pose error statistics (``cpu_s``: the
    episodes' CPU seconds, recorded as given)."""
    if not outcomes:
        raise ValueError("no episodes to summarise")
    k = sum(o.success for o in outcomes)
    n = len(outcomes)
    e_mm = np.array([o.error_mm for o in outcomes])
    e_deg = np.array([o.error_deg for o in outcomes])
    return SimulationSummary(
        n,
        k,
        k / n,
        wilson_interval(k, n),
        float(e_mm.mean()),
        float(e_mm.max()),
        float(e_deg.mean()),
        float(e_deg.max()),
        float(np.mean([o.in_certified_set for o in outcomes])),
        float(cpu_s),
    )


def simulate(
    certificate: Any,
    episodes: int,
    seed: int,
    pose_set: str = "certified",
    agent: str = "expert",
    env_kwargs: dict | None = None,
    progress: bool = False,
    to_completion: bool = False,
    env_id: str | None = None,
) -> tuple[list[EpisodeOutcome], SimulationSummary]:
    """Run ``episodes`` episodes of ``agent`` on the certificate's shape (see the module docstring).

    ``env_id``: the environment id (default :data:`grasp_env.LATEST_ENV_ID`; a ``-v0`` id replays
    the old physics).

    ``to_completion``: the environment's success tolerances are made negligible, so no episode ends
    early on success; every episode runs the whole plan plus :data:`HOLD_STEPS` and ``success``
    then means that the final pose error lies within the certificate's verified final error bound.
    """
    import gymnasium as gym
    from tqdm import tqdm

    import grasp_env  # noqa: F401

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    env_id = env_id or grasp_env.LATEST_ENV_ID
    kwargs = {
        "shape": certificate.shape.to_dict(),
        "n_fingers": certificate.n_fingers,
        "finger_radius": certificate.finger_radius,
        "open_hand_margin": 0.0,
        **(env_kwargs or {}),
    }
    env = gym.make(env_id, certificate=certificate, **kwargs)
    pol = make_agent(agent, certificate, env)
    if to_completion:
        if certificate.final_error_bound is None:
            raise ValueError("the certificate has no final error bound to compare with")
        kwargs.update(
            success_translation_tol=1e-12,
            success_rotation_tol=1e-12,
            episode_steps=int(pol.n_steps) + HOLD_STEPS,
        )
        env.close()
        env = gym.make(env_id, certificate=certificate, **kwargs)
        pol = make_agent(agent, certificate, env)
    rng = np.random.default_rng(seed)
    sset = parse_pose_set(pose_set, certificate)
    fingers0 = np.asarray(certificate.waypoints[0], dtype=float)
    poses = sample_initial_poses(sset, rng, episodes, certificate.shape, fingers0, certificate.finger_radius)
    init = certificate.initial_set
    outcomes = []
    cpu = time.process_time()
    for i, pose in enumerate(
        tqdm(
            poses, desc=f"simulate {certificate.shape.name} {pose_set}", unit="episode", disable=not progress
        )
    ):
        out = run_episode(env, pol, pose, seed + i, i, init is not None and init.contains(pose))
        if to_completion:
            bound_mm, bound_rad = certificate.final_error_bound
            within = out.error_mm <= 1e3 * bound_mm and out.error_deg <= math.degrees(bound_rad)
            out = replace(
                out, success=bool(within), note="to completion: success = within the certified bound"
            )
        outcomes.append(out)
    cpu = time.process_time() - cpu
    env.close()
    return outcomes, summarise(outcomes, cpu)


def write_table(outcomes: list[EpisodeOutcome], path: str | Path) -> Path:
    """Write the per-episode table as CSV (one row per episode)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [asdict(o) for o in outcomes]
    with atomic_open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path

"""Benchmark of the certifier reward oracle: per-step cost on and off the certified trajectory, the
physics step cost of the same run, and agreement of the caged flag with the independent verifier.

    python -m scripts.bench.oracle --shapes square T --episodes 4 --repeats 3 --agree-states 30 --seed 0

For every shape with a shipped certificate, four seeded finger motions drive the environment in
``reward_mode="certificate"`` from the certificate's initial set (:data:`MOTIONS`):

* ``certified``: the certified expert (on the trajectory: the certificate's fast path);
* ``perturbed``: the expert's action plus independent Gaussian noise every step;
* ``agent``: the expert's action plus temporally correlated (AR(1)) noise, i.e. a policy that
  roughly follows the plan but drifts off it smoothly, as an imperfect learned agent does;
* ``random``: uniform random actions.

The oracle's ``reward`` call is timed per step (``time.process_time``: CPU time of this process,
robust to a shared machine; wall time is saved too). The same action sequences are replayed in a
``reward_mode="sparse"`` environment to time the environment step without the oracle (physics +
success test): the "physics" cost of the same run, and the ratio oracle / physics. Each timing is
repeated ``--repeats`` times; the tables show the median over repeats of each run's median and p90.

Agreement: on ``--agree-states`` states per shape and kind, drawn (seeded) from the off-trajectory
episodes and from collision-free sampled hands (:func:`sampled_states`), the oracle's caged flag
(``terms["caged"]``, or :meth:`BandCage.check` for sampled states) is compared with
:func:`certifier.verify.verify_cage`; a (caged=True, REFUTED) entry would be an optimistic error.
The shortcut-free band check (``BandCageConfig(shortcuts=False)``) is compared on the same states.
With ``--baseline REV``, the off-trajectory states of the timed episodes are also checked,
alternately (with the cyclic garbage collector off), by :meth:`BandCage.check` of the default
configuration and by the cage check of git revision ``REV`` (``grasp_env/cage_check.py`` of that
commit, loaded from git: the previous implementation measured in the same run): CPU ms per check,
median over repeats, the states each proves caged and the states whose flags differ
(``baseline.csv``). The load average of the machine at the start and end of the run is recorded.
Writes ``timing.csv``, ``agreement.csv``, ``disagreements.csv`` and ``bench_oracle.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import gc
import os
import subprocess
import sys
import time
import types
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

DEFAULT_OUT = "out/bench_oracle"
MOTIONS = ("certified", "perturbed", "agent", "random")
#: The shipped certificate sets a run can cover (``--plans``).
PLANS = ("mip", "largest")
#: Standard deviation (action units) of the perturbed motion's noise.
PERTURB_SIGMA = 0.3
#: AR(1) coefficient and stationary standard deviation (action units) of the agent-like motion.
AGENT_RHO, AGENT_SIGMA = 0.9, 0.6
#: Control steps per off-trajectory episode at most.
MAX_STEPS = 60
#: Finger clearance (m) required of sampled states (the verifier rejects poses in collision).
SAMPLE_CLEARANCE = 1e-4
#: Simulator states whose fingers must move farther than this (m) to clear the object are skipped.
MAX_SEPARATION = 1e-3


@dataclass(frozen=True)
class Episode:
    """One recorded episode: actions, and per oracle step the state, terms and CPU/wall seconds."""

    motion: str
    actions: list[np.ndarray]
    poses: list[np.ndarray]
    fingers: list[np.ndarray]
    terms: list[dict[str, float]]
    cpu: list[float]
    wall: list[float]


class TimedOracle:
    """A reward oracle proxy that times every ``reward`` call of the oracle it wraps."""

    def __init__(self, oracle: Any) -> None:
        """Wrap ``oracle`` (a :class:`grasp_env.oracle.CertifierOracle`)."""
        self.oracle = oracle
        self.cpu: list[float] = []
        self.wall: list[float] = []

    def reset(self, certificate: Any, shape: Any, config: Any) -> None:
        """Forward to the wrapped oracle."""
        self.oracle.reset(certificate, shape, config)

    def reward(self, object_pose: np.ndarray, fingers: np.ndarray, step: int) -> tuple[float, dict]:
        """Forward and record the CPU and wall time of the call."""
        c0, w0 = time.process_time(), time.perf_counter()
        out = self.oracle.reward(object_pose, fingers, step)
        self.cpu.append(time.process_time() - c0)
        self.wall.append(time.perf_counter() - w0)
        return out


def motion_actions(
    motion: str, expert: Any, obs: Any, n_fingers: int, rng: np.random.Generator, noise: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The action of ``motion`` at this observation, and the updated AR(1) noise state."""
    if motion == "certified":
        return expert.act(obs), noise
    if motion == "random":
        return rng.uniform(-1.0, 1.0, (n_fingers, 2)).astype(np.float32), noise
    if motion == "perturbed":
        a = expert.act(obs) + rng.normal(0.0, PERTURB_SIGMA, (n_fingers, 2))
        return np.clip(a, -1.0, 1.0).astype(np.float32), noise
    if motion == "agent":
        innovation = rng.normal(0.0, AGENT_SIGMA * np.sqrt(1 - AGENT_RHO**2), (n_fingers, 2))
        noise = AGENT_RHO * noise + innovation
        return np.clip(expert.act(obs) + noise, -1.0, 1.0).astype(np.float32), noise
    raise ValueError(f"unknown motion {motion!r}; expected one of {MOTIONS}")


def run_episode(env: Any, expert: Any, timer: TimedOracle, motion: str, seed: int) -> Episode:
    """One seeded episode of ``motion`` in a certificate-reward environment, timing the oracle."""
    rng = np.random.default_rng([seed, MOTIONS.index(motion)])
    n = expert.certificate.n_fingers
    obs, info = env.reset(seed=seed)
    timer.cpu.clear()
    timer.wall.clear()
    noise = np.zeros((n, 2))
    ep = Episode(motion, [], [], [], [], [], [])
    for _ in range(MAX_STEPS):
        action, noise = motion_actions(motion, expert, obs, n, rng, noise)
        obs, _, term, trunc, info = env.step(action)
        ep.actions.append(action)
        ep.poses.append(np.asarray(info["object_pose"], dtype=float).copy())
        ep.fingers.append(np.asarray(info["fingers"], dtype=float).copy())
        ep.terms.append(dict(info["reward_terms"]))
        if term or trunc:
            break
    ep.cpu.extend(timer.cpu[-len(ep.actions) :])  # the reset's call is not a step
    ep.wall.extend(timer.wall[-len(ep.actions) :])
    return ep


def physics_times(env: Any, actions: list[np.ndarray], seed: int) -> tuple[list[float], list[float]]:
    """CPU and wall seconds of each ``env.step`` replaying ``actions`` (sparse reward: no oracle)."""
    env.reset(seed=seed)
    cpu, wall = [], []
    for a in actions:
        c0, w0 = time.process_time(), time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        if term or trunc:
            break
    return cpu, wall


def sampled_states(
    shape: Any, waypoints: np.ndarray, radius: float, n: int, rng: np.random.Generator
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Collision-free (pose, fingers) around a plan, cycling through three kinds of hands.

    A point of the plan's finger path jittered by 1 mm; the goal hand scaled by 1..1.35 and
    jittered by 2 mm; the goal hand scaled by 1.2..2, turned by up to 0.5 rad and jittered by 5 mm
    (loose hands near the edge of caging). Poses within 4 mm and 0.3 rad of the origin.
    """
    from certifier.geometry.primitives import rotation
    from certifier.verify import finger_clearances

    w = np.asarray(waypoints, dtype=float)
    out: list[tuple[np.ndarray, np.ndarray]] = []
    while len(out) < n:
        kind = len(out) % 3
        if kind == 0:
            t = rng.integers(len(w) - 1)
            s = rng.uniform()
            fingers = (1 - s) * w[t] + s * w[t + 1] + rng.normal(0, 0.001, w[0].shape)
        elif kind == 1:
            fingers = w[-1] * rng.uniform(1.0, 1.35) + rng.normal(0, 0.002, w[0].shape)
        else:
            a = rng.uniform(-0.5, 0.5)
            fingers = (w[-1] @ rotation(a).T) * rng.uniform(1.2, 2.0) + rng.normal(0, 0.005, w[0].shape)
        pose = np.array([*rng.uniform(-0.004, 0.004, 2), rng.uniform(-0.3, 0.3)])
        if finger_clearances(shape, fingers, radius, pose).min() > SAMPLE_CLEARANCE:
            out.append((pose, fingers))
    return out


def separated(
    shape: Any, pose: np.ndarray, fingers: np.ndarray, radius: float, clearance: float = SAMPLE_CLEARANCE
) -> np.ndarray | None:
    """The fingers, each one closer than ``clearance`` to the object pushed straight out to
    ``2 * clearance`` (the simulator lets fingers sink into the object by up to a fraction of a
    millimetre, the verifier only judges collision-free poses); None when that fails."""
    import shapely
    import shapely.ops
    from shapely import affinity

    from certifier.verify import finger_clearances

    gaps = finger_clearances(shape, fingers, radius, pose).ravel()
    if gaps.min() > clearance:
        return np.asarray(fingers, dtype=float)
    body = affinity.translate(
        affinity.rotate(shape.polygon, float(pose[2]), origin=(0, 0), use_radians=True),
        float(pose[0]),
        float(pose[1]),
    )
    out = np.array(fingers, dtype=float)
    for k in np.nonzero(gaps <= clearance)[0]:
        point = shapely.Point(out[k])
        if body.contains(point):
            return None
        near = np.asarray(shapely.ops.nearest_points(body.exterior, point)[0].coords[0])
        away = out[k] - near
        out[k] = near + away / np.linalg.norm(away) * (radius + 2 * clearance)
    return out if finger_clearances(shape, out, radius, pose).min() > clearance else None


def _stats(samples: list[float]) -> tuple[float, float]:
    a = np.asarray(samples) * 1e3
    return (float(np.median(a)), float(np.percentile(a, 90))) if len(a) else (float("nan"),) * 2


def band_config_from(args: argparse.Namespace) -> Any:
    """The oracle's :class:`BandCageConfig` with the fields given on the command line replaced."""
    from dataclasses import replace

    from grasp_env.cage_check import BandCageConfig

    fields = ("n_intervals", "core_samples", "extra_core_samples", "max_half_band", "fallback_intervals")
    return replace(
        BandCageConfig(), **{k: getattr(args, k) for k in fields if getattr(args, k, None) is not None}
    )


def bench_shape(
    name: str, args: argparse.Namespace, plan: str = "mip", baseline: Any = None
) -> tuple[list[dict], list[dict], list[dict], dict, list[dict]]:
    """Timing rows, agreement rows, disagreement rows, a note on the compared states of one shape, and
    the rows of :func:`baseline_rows` (none without a ``baseline`` module).

    ``plan``: ``"mip"`` (the shipped MIP certificate, agents/plans/) or ``"largest"`` (the shipped
    largest-set certificate, agents/plans/largest/).
    """
    from agents.plan_library import expert_env
    from certifier.verify import verify_cage
    from grasp_env.cage_check import BandCage, BandCageConfig
    from grasp_env.oracle import CertifierOracle, OracleConfig

    band_config = band_config_from(args)
    timer = TimedOracle(CertifierOracle(OracleConfig(band=band_config)))
    env, expert = expert_env(name, plan=plan, reward_mode="certificate", reward_oracle=timer)
    plain, _ = expert_env(name, plan=plan)
    cert = expert.certificate
    timing, episodes = [], {m: [] for m in MOTIONS}
    for motion in MOTIONS:
        runs = []
        for rep in range(args.repeats):
            cpu, wall, pcpu, pwall, paths = [], [], [], [], Counter()
            for e in range(args.episodes):
                ep = run_episode(env, expert, timer, motion, args.seed + e)
                c, w = physics_times(plain, ep.actions, args.seed + e)
                cpu += ep.cpu
                wall += ep.wall
                pcpu += c
                pwall += w
                paths.update(_path(t) for t in ep.terms)
                if rep == 0:
                    episodes[motion].append(ep)
            runs.append(
                (*_stats(cpu), *_stats(wall), *_stats(pcpu), *_stats(pwall), len(cpu), paths, max(cpu))
            )
        med = [float(np.median([r[k] for r in runs])) for k in range(8)]
        timing.append(
            {
                "shape": name,
                "plan": plan,
                "motion": motion,
                "steps": runs[0][8],
                "oracle_cpu_median_ms": med[0],
                "oracle_cpu_p90_ms": med[1],
                "oracle_wall_median_ms": med[2],
                "oracle_wall_p90_ms": med[3],
                "physics_cpu_median_ms": med[4],
                "physics_cpu_p90_ms": med[5],
                "physics_wall_median_ms": med[6],
                "physics_wall_p90_ms": med[7],
                "oracle_cpu_max_ms": 1e3 * max(r[10] for r in runs),
                "ratio_median": med[0] / med[4],
                "caged_fraction": runs[0][9]["certificate"] / runs[0][8] + runs[0][9]["proved"] / runs[0][8],
                "paths": " ".join(f"{k}:{v}" for k, v in sorted(runs[0][9].items())),
            }
        )
    versus = [] if baseline is None else baseline_rows(name, plan, cert, episodes, baseline, args.repeats)
    rng = np.random.default_rng(args.seed)
    band = BandCage(cert.shape, cert.finger_radius, band_config)
    slow = BandCage(cert.shape, cert.finger_radius, BandCageConfig(shortcuts=False))
    kinds: dict[str, list[tuple[np.ndarray, np.ndarray, bool]]] = {}
    moved: list[float] = []
    skipped = 0
    for motion in MOTIONS:
        pool = [
            (p, f, bool(t["caged"]))
            for ep in episodes[motion]
            for p, f, t in zip(ep.poses, ep.fingers, ep.terms, strict=True)
        ]
        pick = rng.choice(len(pool), size=min(args.agree_states, len(pool)), replace=False)
        kinds[motion] = []
        for i in sorted(pick):
            pose, fingers, flag = pool[i]
            out = separated(cert.shape, pose, fingers, cert.finger_radius)
            shift = float(np.abs(out - fingers).max()) if out is not None else np.inf
            if shift > MAX_SEPARATION:
                skipped += 1  # deep in the object: no nearby collision-free state
                continue
            if shift > 0:  # pushed out of the object: the oracle's answer for the moved fingers
                moved.append(shift)
                flag = band.check(pose, out).caged
            kinds[motion].append((pose, out, flag))
    sampled = sampled_states(cert.shape, cert.waypoints, cert.finger_radius, args.agree_states, rng)
    kinds["sampled"] = [(p, f, band.check(p, f).caged) for p, f in sampled]
    agreement, disagreements = [], []
    bar = tqdm(total=sum(len(v) for v in kinds.values()), desc=f"verify {name} ({plan})", file=sys.stderr)
    for kind, states in kinds.items():
        table: Counter = Counter()
        for pose, fingers, flag in states:
            res = verify_cage(cert.shape, fingers, cert.finger_radius, pose)
            verdict = res.verdict.value
            if res.reason.startswith("the pose is in collision"):
                verdict = "UNKNOWN (collision)"
            slow_flag = slow.check(pose, fingers).caged
            table[(flag, slow_flag, verdict)] += 1
            wrong = (flag and verdict == "REFUTED") or (not flag and verdict == "CERTIFIED")
            if wrong or flag != slow_flag:
                disagreements.append(
                    {
                        "shape": name,
                        "plan": plan,
                        "kind": kind,
                        "oracle_caged": flag,
                        "slow_caged": slow_flag,
                        "verdict": verdict,
                        "direction": _direction(flag, verdict),
                        "pose": " ".join(f"{v:.6g}" for v in pose),
                        "fingers": " ".join(f"{v:.6g}" for v in np.ravel(fingers)),
                    }
                )
            bar.update()
        for (flag, slow_flag, verdict), count in sorted(table.items(), key=str):
            agreement.append(
                {
                    "shape": name,
                    "plan": plan,
                    "kind": kind,
                    "oracle_caged": flag,
                    "slow_caged": slow_flag,
                    "verdict": verdict,
                    "count": count,
                    "direction": _direction(flag, verdict),
                }
            )
    bar.close()
    env_states = sum(len(kinds[m]) for m in MOTIONS)
    note = {
        "shape": name,
        "plan": plan,
        "env_states": env_states,
        "moved": len(moved),
        "skipped": skipped,
        "max_shift_mm": 1e3 * max(moved, default=0.0),
    }
    return timing, agreement, disagreements, note, versus


def load_revision_module(rev: str, path: str = "grasp_env/cage_check.py") -> types.ModuleType:
    """The module ``path`` as of git revision ``rev`` (read with ``git show``, run in a new namespace).

    Raises ``ValueError`` when git cannot show the file (unknown revision, not a checkout).
    """
    root = Path(__file__).resolve().parents[2]
    got = subprocess.run(["git", "-C", str(root), "show", f"{rev}:{path}"], capture_output=True, text=True)
    if got.returncode:
        raise ValueError(f"git show {rev}:{path} failed: {got.stderr.strip()}")
    name = f"_baseline_{path.replace('/', '_').removesuffix('.py')}_{rev}"
    module = types.ModuleType(name)
    module.__file__ = f"{rev}:{path}"
    sys.modules[name] = module  # dataclasses look their module up
    exec(compile(got.stdout, module.__file__, "exec"), module.__dict__)  # the project's own code
    return module


def baseline_rows(
    name: str, plan: str, cert: Any, episodes: dict[str, list[Episode]], baseline: Any, repeats: int
) -> list[dict]:
    """CPU ms of the default :class:`BandCage` and of the ``baseline`` module's on the same states.

    The states are the off-trajectory steps (not decided by the certificate) of the recorded
    episodes of each motion, in episode order (as the oracle sees them); each repeat times both
    checks alternately on every state, with Python's cyclic garbage collector off (so that neither
    pays for collecting the other's objects; the current check's own pause of the collector,
    ``BandCageConfig.pause_gc``, then saves nothing here) and takes each one's median; the rows hold
    the median over repeats, the number of states each proves caged and the number of states whose
    flags differ (last repeat).
    """
    from grasp_env.cage_check import BandCage

    now = BandCage(cert.shape, cert.finger_radius)
    then = baseline.BandCage(cert.shape, cert.finger_radius)
    rows = []
    for motion in MOTIONS:
        states = [
            (p, f)
            for ep in episodes[motion]
            for p, f, t in zip(ep.poses, ep.fingers, ep.terms, strict=True)
            if not t["certificate_path"]
        ]
        if not states:
            continue
        medians: dict[str, list[float]] = {"now": [], "then": []}
        flags: dict[str, list[bool]] = {}
        for _ in range(repeats):
            cpu: dict[str, list[float]] = {"now": [], "then": []}
            flags = {"now": [], "then": []}
            gc.collect()
            gc.disable()  # neither check pays for collecting the other's objects
            try:
                for pose, fingers in states:
                    for key, band in (("then", then), ("now", now)):
                        c0 = time.process_time()
                        flags[key].append(band.check(pose, fingers).caged)
                        cpu[key].append(time.process_time() - c0)
            finally:
                gc.enable()
            for key in medians:
                medians[key].append(float(np.median(cpu[key])) * 1e3)
        then_ms, now_ms = float(np.median(medians["then"])), float(np.median(medians["now"]))
        rows.append(
            {
                "shape": name,
                "plan": plan,
                "motion": motion,
                "states": len(states),
                "baseline_cpu_median_ms": then_ms,
                "now_cpu_median_ms": now_ms,
                "speedup": then_ms / now_ms if now_ms > 0 else float("nan"),
                "baseline_caged": sum(flags["then"]),
                "now_caged": sum(flags["now"]),
                "flags_differ": sum(a != b for a, b in zip(flags["then"], flags["now"], strict=True)),
            }
        )
    return rows


def ppo_throughput(name: str, plan: str, steps: int, seed: int) -> dict:
    """Training-loop CPU time of PPO with the certificate reward, and with the sparse reward (no oracle).

    ``certgrasp train --algo ppo``'s environments and hyperparameters (hyperparams/ppo.yml, 8
    environments, every episode from the certificate's first waypoints) through
    :func:`agents.learn.ppo.train_ppo`, with no periodic evaluation; the CPU time between
    ``model.learn``'s start and end (rollouts and updates, not imports, model setup or saving) is
    taken by a callback. The projection to 1 M steps is linear.
    """
    import tempfile

    from stable_baselines3.common.callbacks import BaseCallback

    from agents.learn.hyperparams import load_hyperparams
    from agents.learn.ppo import PPOConfig, train_ppo
    from agents.learn.train import TrainSpec, rl_env_factories
    from agents.plan_library import library_plan
    from grasp_env import ENV_ID

    class LoopTimer(BaseCallback):
        def _on_training_start(self) -> None:
            self.t0 = time.process_time()

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self.cpu = time.process_time() - self.t0

    cert = library_plan(name, plan)
    row: dict[str, Any] = {"shape": name, "plan": plan}
    for reward in ("certificate", "sparse"):
        spec = TrainSpec("ppo", name, reward=reward, steps=steps, seed=seed)
        cfg = PPOConfig(
            hyperparams=load_hyperparams("ppo", ENV_ID, None),
            total_steps=steps,
            seed=seed,
            eval_every=100 * steps,  # never during the run
            eval_episodes=1,
            checkpoints=1,
        )
        make_train, make_eval = rl_env_factories(spec, cert)
        timer = LoopTimer()
        with tempfile.TemporaryDirectory() as tmp:
            _, _, summary = train_ppo(
                make_train, cert.n_fingers, cfg, tmp, progress=False, make_eval_env=make_eval,
                extra_callbacks=(timer,),
            )
        row[f"{reward}_env_steps"] = int(summary["env_steps"])
        row[f"{reward}_cpu_s"] = timer.cpu
        row[f"{reward}_steps_per_cpu_s"] = summary["env_steps"] / timer.cpu
    row["hours_per_1M_cpu"] = 1e6 / row["certificate_steps_per_cpu_s"] / 3600
    return row


def _path(terms: dict[str, float]) -> str:
    """Which path decided a step: the certificate, a proof off it, or not caged."""
    if terms["certificate_path"]:
        return "certificate"
    return "proved" if terms["caged"] else "not_caged"


def _direction(flag: bool, verdict: str) -> str:
    if flag and verdict == "REFUTED":
        return "OPTIMISTIC"
    if not flag and verdict == "CERTIFIED":
        return "conservative"
    if verdict.startswith("UNKNOWN"):
        return "verifier undecided"
    return "agree"


def write_outputs(
    out: Path,
    timing: list[dict],
    agreement: list[dict],
    disagreements: list[dict],
    notes: list[dict],
    command: str,
    ppo: list[dict] | None = None,
    versus: list[dict] | None = None,
    load: str = "",
) -> str:
    """Write the CSV files and the markdown summary (each atomically); return the markdown.

    ``versus``: rows of :func:`baseline_rows`; ``load``: a sentence on the machine's load.
    """
    from certifier.jsonio import atomic_open, atomic_write

    out.mkdir(parents=True, exist_ok=True)
    for fname, rows in (
        ("timing.csv", timing),
        ("agreement.csv", agreement),
        ("disagreements.csv", disagreements),
        ("ppo_throughput.csv", ppo or []),
        ("baseline.csv", versus or []),
    ):
        with atomic_open(out / fname, "w", newline="") as fh:
            if rows:
                w = csv.DictWriter(fh, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)
    md = [
        f"# Certificate reward oracle: per-step cost and agreement\n\nCommand: `{command}`\n",
        *([f"{load}\n"] if load else []),
        "Per-step CPU time (ms), median over repeats of each run's median / p90; physics = the "
        "environment step with the sparse reward on the same actions; paths = steps decided by the "
        "certificate, by a cage proof off it, or not caged; max = the slowest step of all runs (the "
        "goal test's observability search, cached per finger placement, can take seconds).\n",
        "| shape | plan | motion | steps | oracle median | oracle p90 | oracle max | physics median "
        "| physics p90 | oracle/physics | paths |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in timing:
        md.append(
            f"| {r['shape']} | {r['plan']} | {r['motion']} | {r['steps']} | {r['oracle_cpu_median_ms']:.3f} "
            f"| {r['oracle_cpu_p90_ms']:.3f} | {r['oracle_cpu_max_ms']:.1f} "
            f"| {r['physics_cpu_median_ms']:.3f} | {r['physics_cpu_p90_ms']:.3f} "
            f"| {r['ratio_median']:.2f} | {r['paths']} |"
        )
    md += [
        "",
        "Agreement of the oracle's caged flag with `verify_cage` (and with the band check "
        "without shortcuts, `slow`) on the same states:",
        "",
        "| shape | plan | kind | oracle caged | slow caged | verifier | count | direction |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in agreement:
        md.append(
            f"| {r['shape']} | {r['plan']} | {r['kind']} | {r['oracle_caged']} | {r['slow_caged']} "
            f"| {r['verdict']} "
            f"| {r['count']} | {r['direction']} |"
        )
    optimistic = sum(r["count"] for r in agreement if r["direction"] == "OPTIMISTIC")
    conservative = sum(r["count"] for r in agreement if r["direction"] == "conservative")
    total = sum(r["count"] for r in agreement)
    md += [
        "",
        f"States compared: {total}; optimistic (caged but REFUTED): {optimistic}; conservative "
        f"(not caged but CERTIFIED): {conservative}. Every disagreement with its state: "
        "`disagreements.csv`.",
        "",
    ]
    md += [
        "Simulator states (kinds certified / perturbed / agent / random) whose fingers sank into the "
        "object (contact slop) were pushed out to 0.2 mm clearance first, and the oracle's check was "
        "re-run on the moved fingers: "
        + "; ".join(
            f"{n['shape']} ({n['plan']}) {n['moved']} of {n['env_states']} "
            f"(at most {n['max_shift_mm']:.2f} mm; "
            f"{n['skipped']} more skipped, deeper than {MAX_SEPARATION * 1e3:g} mm)"
            for n in notes
        )
        + ".",
        "",
    ]
    if versus:
        md += [
            "Cage check alone (`BandCage.check`, CPU ms, median over repeats of each run's median) on the "
            "off-trajectory states of the timed episodes, the baseline revision's check and the current "
            "one alternately on every state, with Python's cyclic garbage collector off (neither pays "
            "for collecting the other's objects, and the current check's pause of the collector saves "
            "nothing here); caged = states each proves caged; differ = states whose caged flags differ "
            "(last repeat):",
            "",
            "| shape | plan | motion | states | baseline median | now median | speed-up | baseline caged "
            "| now caged | differ |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        md += [
            f"| {r['shape']} | {r['plan']} | {r['motion']} | {r['states']} "
            f"| {r['baseline_cpu_median_ms']:.3f} | {r['now_cpu_median_ms']:.3f} | {r['speedup']:.2f} "
            f"| {r['baseline_caged']} | {r['now_caged']} | {r['flags_differ']} |"
            for r in versus
        ]
        differ = sum(r["flags_differ"] for r in versus)
        md += ["", f"States whose caged flags differ between the baseline and the current check: {differ}."]
        md.append("")
    if ppo:
        md += [
            "PPO training loop (rollouts and updates, CPU seconds; hyperparams/ppo.yml, 8 environments) "
            "with the certificate reward and, on the same budget, the sparse reward (no oracle); "
            "1 M steps projected linearly from the certificate-reward rate:",
            "",
            "| shape | plan | env steps | certificate: steps per CPU s | sparse: steps per CPU s "
            "| CPU hours per 1 M steps (certificate) |",
            "|---|---|---|---|---|---|",
        ]
        md += [
            f"| {r['shape']} | {r['plan']} | {r['certificate_env_steps']} "
            f"| {r['certificate_steps_per_cpu_s']:.0f} | {r['sparse_steps_per_cpu_s']:.0f} "
            f"| {r['hours_per_1M_cpu']:.2f} |"
            for r in ppo
        ]
        md.append("")
    text = "\n".join(md)
    atomic_write(out / "bench_oracle.md", text)
    return text


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the markdown summary; exit status 1 on an optimistic disagreement."""
    from agents.plan_library import shipped_path

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--shapes", nargs="+", default=["square", "T"], help="shapes with a shipped certificate, or 'all'"
    )
    p.add_argument("--episodes", type=int, default=4, help="episodes per motion")
    p.add_argument("--repeats", type=int, default=3, help="timing repeats (median reported)")
    p.add_argument(
        "--agree-states", type=int, default=30, help="states per shape and kind checked by the verifier"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--plans",
        nargs="+",
        choices=PLANS,
        default=["mip"],
        help="shipped certificates: the MIP plans (agents/plans/), the largest sets (agents/plans/largest/)",
    )
    p.add_argument(
        "--ppo-steps",
        type=int,
        default=0,
        help="also time PPO training with the certificate reward for this many steps (0: no)",
    )
    p.add_argument(
        "--ppo-shapes",
        nargs="+",
        default=["square", "T", "U", "I-beam"],
        help="shapes (MIP plans) whose PPO training is timed with --ppo-steps",
    )
    p.add_argument("--n-intervals", type=int, help="BandCageConfig.n_intervals (default: the oracle's)")
    p.add_argument("--core-samples", type=int, help="BandCageConfig.core_samples")
    p.add_argument("--extra-core-samples", type=int, help="BandCageConfig.extra_core_samples")
    p.add_argument("--max-half-band", type=int, help="BandCageConfig.max_half_band")
    p.add_argument("--fallback-intervals", type=int, help="BandCageConfig.fallback_intervals (0: none)")
    p.add_argument(
        "--baseline",
        metavar="REV",
        help="also time the cage check of this git revision on the same off-trajectory states",
    )
    p.add_argument("--out", default=DEFAULT_OUT)
    args = p.parse_args(argv)
    for k in ("episodes", "repeats"):
        if getattr(args, k) < 1:
            p.error(f"--{k} must be >= 1")
    if args.agree_states < 0:
        p.error("--agree-states must be >= 0")
    if args.ppo_steps < 0:
        p.error("--ppo-steps must be >= 0")
    try:
        band_config_from(args)
    except ValueError as exc:
        p.error(str(exc))
    shipped = sorted(f.stem for f in shipped_path("square").parent.glob("*.json"))
    shapes = shipped if args.shapes == ["all"] else args.shapes
    unknown = sorted(set(shapes) - set(shipped))
    if unknown:
        p.error(f"no shipped certificate for {unknown}; shipped: {shipped}")
    try:
        baseline = None if args.baseline is None else load_revision_module(args.baseline)
    except ValueError as exc:
        p.error(str(exc))
    load_start = os.getloadavg()
    timing, agreement, disagreements, notes, ppo, versus = [], [], [], [], [], []
    jobs = [(name, plan) for plan in args.plans for name in shapes]
    for name, plan in tqdm(jobs, desc="plans", file=sys.stderr):
        t, a, d, note, v = bench_shape(name, args, plan, baseline)
        notes.append(note)
        timing += t
        agreement += a
        disagreements += d
        versus += v
        if args.ppo_steps and plan == "mip" and name in args.ppo_shapes:
            ppo.append(ppo_throughput(name, plan, args.ppo_steps, args.seed))
        partial = "(partial: run in progress)"
        write_outputs(Path(args.out), timing, agreement, disagreements, notes, partial, ppo, versus)
    command = "python -m scripts.bench.oracle " + " ".join(sys.argv[1:] if argv is None else argv)
    command += f"`\n\nBand check: `{band_config_from(args)}"
    if baseline is not None:
        command += f"`; baseline: `grasp_env/cage_check.py` at `{args.baseline}"
    load = (
        "Load average (1, 5, 15 min) of the machine: "
        + " at the start, ".join(", ".join(f"{v:.2f}" for v in la) for la in (load_start, os.getloadavg()))
        + f" at the end ({os.cpu_count()} CPUs)."
    )
    print(write_outputs(Path(args.out), timing, agreement, disagreements, notes, command, ppo, versus, load))
    return 1 if any(r["direction"] == "OPTIMISTIC" for r in agreement) else 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

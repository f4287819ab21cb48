"""Penetration, pass-throughs and crush terminations of the environment's physics under random and
adversarial actions, and the throughput of the penetration guard (``docs/bench_physics.md``).

Policies (delta actions on ``grasp_env/SensorlessGrasp-VERSION`` with ``shape=SHAPE``, VERSION the
``--env-version``, default ``v1``; seeded; episodes are reset when they end, with seeds drawn from the
benchmark's generator):

* ``random``: uniform random actions in [-1, 1];
* ``squeeze``: every finger at full speed toward the object's centre (read from the simulator);
* ``pinch``: the two fingers whose connecting segment passes closest to the object's centre are
  driven at full speed toward each other's position (through the object); the others stay still.

Measured after every control step, independently of the environment's own bookkeeping: the exact
penetration of every finger (signed distance of its centre to the object polygon by
:class:`certifier.geometry.distance.ShapeDistance`, minus the radius); *pass-throughs*: a finger centre
inside the object polygon, or the straight body-frame segment between a finger centre's positions
before and after the step crossing the polygon; crush terminations (``info["crushed"]``); the
largest object displacement in one step (translation plus circumradius times rotation).
Throughput: ``env.step`` calls per CPU-second of this process for the random policy (resets
excluded), against raw pymunk stepping (``substeps`` pymunk steps per control step through the same
Chipmunk calls, no guard) of the same scenes and finger targets, measured in the same run.

    nice -n 10 python -m scripts.bench.physics --shapes square      # one shape per run, then
    python -m scripts.bench.physics --render-only --doc docs/bench_physics.md

writes ``out/bench_physics/bench_physics_SHAPE.json`` per shape and, with ``--doc``, the markdown
page of every report in ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from certifier.jsonio import atomic_write

DEFAULT_OUT = "out/bench_physics"
DEFAULT_DOC = "docs/bench_physics.md"
POLICIES = ("random", "squeeze", "pinch")
#: Random-policy steps replayed through raw pymunk stepping for the throughput ratio.
RAW_REPLAY_STEPS = 20_000
#: Targets of the benchmark (docs/bench_physics.md says which are met).
TARGET_PENETRATION = 5e-4
TARGET_STEPS_PER_S = 10_000
#: Environment options the report records.
CONFIG_KEYS = ("finger_radius", "speed_limit", "control_hz", "substeps", "max_substep_travel",
               "crush_penetration", "substep_growth", "table_model")


@dataclass
class Tally:
    """Running statistics of one (shape, policy) run."""

    steps: int = 0
    episodes: int = 0
    crushed: int = 0
    successes: int = 0
    max_penetration: float = 0.0
    centre_inside: int = 0
    crossings: int = 0
    max_jump: float = 0.0
    worst: dict = field(default_factory=dict)

    @property
    def pass_throughs(self) -> int:
        """Finger centres inside the object plus crossings between steps."""
        return self.centre_inside + self.crossings


def _policy_action(policy: str, env, rng: np.random.Generator, pair: tuple[int, int]) -> np.ndarray:
    """The next action of ``policy`` (see the module docstring)."""
    shape = env.action_space.shape
    if policy == "random":
        return rng.uniform(-1.0, 1.0, shape).astype(np.float32)
    fingers = env.scene.finger_positions
    if policy == "squeeze":
        d = env.scene.object_pose[:2] - fingers
    else:
        d = np.zeros(shape)
        i, j = pair
        d[i], d[j] = fingers[j] - fingers[i], fingers[i] - fingers[j]
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(norm > 1e-12, d / np.maximum(norm, 1e-12), 0.0).astype(np.float32)


def _pinch_pair(env) -> tuple[int, int]:
    """The two fingers whose segment passes closest to the object's centre."""
    f, c = env.scene.finger_positions, env.scene.object_pose[:2]
    best, pair = math.inf, (0, 1)
    for i in range(len(f)):
        for j in range(i + 1, len(f)):
            ab = f[j] - f[i]
            t = np.clip(np.dot(c - f[i], ab) / max(np.dot(ab, ab), 1e-18), 0.0, 1.0)
            dist = float(np.linalg.norm(f[i] + t * ab - c))
            if dist < best:
                best, pair = dist, (i, j)
    return pair


def _body_frame(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    from certifier.geometry.primitives import unrotate

    return unrotate(points - pose[:2], pose[2])


class _Crossing:
    """Whether a body-frame segment of a finger centre crosses the object polygon."""

    def __init__(self, shape) -> None:
        import shapely

        self._polygon = shape.polygon
        shapely.prepare(self._polygon)

    def __call__(self, a: np.ndarray, b: np.ndarray) -> bool:
        from shapely.geometry import LineString

        return bool(self._polygon.intersects(LineString([a, b])))


#: The id this benchmark measured before it took ``--env-version`` (reports without an id: this one).
ENV_ID = "grasp_env/SensorlessGrasp-v0"


def _make_env(shape_name: str, env_id: str = ENV_ID):
    import gymnasium as gym

    import grasp_env  # noqa: F401

    return gym.make(env_id, shape=shape_name).unwrapped


def run_policy(shape_name: str, policy: str, steps: int, seed: int, env_id: str = ENV_ID) -> Tally:
    """Run and measure ``steps`` control steps of ``policy`` on ``shape_name`` (on ``env_id``)."""
    from certifier.geometry.distance import ShapeDistance
    from certifier.geometry.primitives import wrap_angle

    env = _make_env(shape_name, env_id)
    cfg = env.config
    dist = ShapeDistance(env.shape)
    crossing = _Crossing(env.shape)
    reach = env.shape.circumradius
    rng = np.random.default_rng(seed)
    tally = Tally()
    _, info = env.reset(seed=int(rng.integers(2**31)))
    pair = _pinch_pair(env)
    prev_pose, prev_fingers = info["object_pose"], info["fingers"]
    sd_prev = dist.signed_distance(prev_pose[None], prev_fingers)[0]
    for t in range(steps):
        _, _, term, trunc, info = env.step(_policy_action(policy, env, rng, pair))
        tally.steps += 1
        pose, fingers = info["object_pose"], info["fingers"]
        sd = dist.signed_distance(pose[None], fingers)[0]
        pen = float(cfg.finger_radius - sd.min())
        if pen > tally.max_penetration:
            tally.max_penetration = pen
            tally.worst = {"step": t, "pose": pose.tolist(), "fingers": fingers.tolist(),
                           "crushed": info["crushed"]}
        tally.centre_inside += int((sd < 0.0).sum())
        a, b = _body_frame(prev_pose, prev_fingers), _body_frame(pose, fingers)
        # 1-Lipschitz: a segment longer than the two end distances together may reach the polygon
        near = (sd >= 0.0) & (sd_prev >= 0.0) & (sd + sd_prev <= np.hypot(*(b - a).T))
        for k in np.flatnonzero(near):
            tally.crossings += crossing(a[k], b[k])
        dtheta = abs(wrap_angle(pose[2] - prev_pose[2]))
        tally.max_jump = max(tally.max_jump, float(np.hypot(*(pose[:2] - prev_pose[:2]))) + reach * dtheta)
        tally.crushed += int(info["crushed"])
        if term or trunc:
            tally.episodes += 1
            tally.successes += int(info["is_success"])
            _, info = env.reset(seed=int(rng.integers(2**31)))
            pair = _pinch_pair(env)
            sd = dist.signed_distance(info["object_pose"][None], info["fingers"])[0]
        prev_pose, prev_fingers, sd_prev = info["object_pose"], info["fingers"], sd
    return tally


def random_episodes(env, steps: int, seed: int, record: bool) -> tuple[float, list]:
    """``steps`` random-action steps with resets: CPU seconds of the whole loop (resets included),
    and, with ``record``, the episodes as (initial pose, initial fingers, finger targets per step)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, *env.action_space.shape)).astype(np.float32)
    episodes: list = []
    step, reset = env.step, env.reset
    t0 = time.process_time()
    _, info = reset(seed=seed)
    if record:
        episodes.append((info["object_pose"], info["fingers"], []))
    for a in actions:
        _, _, term, trunc, info = step(a)
        if record:
            episodes[-1][2].append(list(env.scene.finger_list))
        if term or trunc:
            _, info = reset()
            if record:
                episodes.append((info["object_pose"], info["fingers"], []))
    return time.process_time() - t0, episodes


def raw_rate(env, episodes: list) -> float:
    """Control steps per CPU-second of raw pymunk stepping (:func:`scripts.bench.env.time_raw`) of
    the recorded episodes' scenes and finger targets."""
    from grasp_env.physics import GraspScene
    from scripts.bench.env import time_raw

    cpu, n = 0.0, 0
    for pose, fingers, targets in episodes:
        cpu += time_raw(GraspScene(env.shape, env.config, pose, fingers), targets).cpu
        n += len(targets)
    return n / max(cpu, 1e-9)


def benchmark_shape(shape_name: str, steps: int, adversarial_steps: int, seed: int,
                    env_id: str = ENV_ID) -> list[dict]:
    """All policies on one shape (on ``env_id``); one row per policy."""
    rows = []
    for policy in POLICIES:
        n = steps if policy == "random" else adversarial_steps
        if n <= 0:
            continue
        t0 = time.perf_counter()
        tally = run_policy(shape_name, policy, n, seed, env_id)
        row = {"shape": shape_name, "policy": policy, "steps": tally.steps, "episodes": tally.episodes,
               "crushed": tally.crushed, "successes": tally.successes,
               "max_penetration_m": tally.max_penetration, "centre_inside": tally.centre_inside,
               "crossings": tally.crossings, "pass_throughs": tally.pass_throughs,
               "max_object_jump_m": tally.max_jump, "wall_s": time.perf_counter() - t0, "worst": tally.worst}
        rows.append(row)
        print(f"{shape_name:<10} {policy:<8} {tally.steps:>8} steps  max pen "
              f"{tally.max_penetration * 1e3:.3f} mm  pass-throughs {tally.pass_throughs}  "
              f"crushed {tally.crushed}", flush=True)
    return rows


def throughput(shape_name: str, steps: int, seed: int, env_id: str = ENV_ID) -> dict:
    """Random-action env steps per CPU-second (resets included) and raw pymunk steps per CPU-second
    of the first ``RAW_REPLAY_STEPS`` of the same episodes, in the same process (on ``env_id``)."""
    env = _make_env(shape_name, env_id)
    random_episodes(env, 1000, seed + 1, record=False)  # warm-up
    cpu, _ = random_episodes(env, steps, seed, record=False)
    _, episodes = random_episodes(env, min(steps, RAW_REPLAY_STEPS), seed, record=True)
    raw = raw_rate(env, episodes)
    row = {"shape": shape_name, "steps": steps, "env_steps_per_cpu_s": steps / max(cpu, 1e-9),
           "raw_steps_per_cpu_s": raw}
    row["ratio_env_to_raw"] = row["env_steps_per_cpu_s"] / raw
    print(f"{shape_name:<10} throughput {row['env_steps_per_cpu_s']:.0f} env steps/CPU-s, raw {raw:.0f}",
          flush=True)
    return row


def render_markdown(report: dict) -> str:
    """The ``docs/bench_physics.md`` page of a report."""
    cfg, machine = report["config"], report["machine"]
    lines = [
        "# Physics benchmark: penetration, pass-throughs, crush terminations, throughput",
        "",
        f"Generated by `python -m scripts.bench.physics` runs `{report['command']}` (one run per "
        f"shape, then `--render-only --doc`; {machine['platform']}, Python {machine['python']}, "
        f"{machine['cpus']} CPUs shared with other jobs, load average "
        f"{machine['load_average_1min_at_end']:.1f} at the end) on `{report.get('env_id', ENV_ID)}`. "
        "Do not edit by hand.",
        "",
        f"Environment defaults: finger radius {cfg['finger_radius'] * 1e3:g} mm, speed limit "
        f"{cfg['speed_limit'] * 1e3:g} mm/s at {cfg['control_hz']:g} Hz, at least {cfg['substeps']} pymunk "
        f"steps per control step, max_substep_travel {cfg['max_substep_travel'] * 1e3:g} mm, "
        f"crush_penetration {cfg['crush_penetration'] * 1e3:g} mm, substep_growth "
        f"{cfg.get('substep_growth')}, table `{cfg['table_model']}`. "
        "Policies and measurements: see the docstring of `scripts/bench/physics.py`. Penetration is "
        "exact (finger-centre signed distance to the object polygon minus the radius) after every "
        "control step; a pass-through is a finger centre inside the polygon or a body-frame segment "
        "between consecutive centres crossing it.",
        "",
        "| shape | policy | steps | episodes | crush terminations | successes | max penetration (mm) "
        "| pass-throughs | max object jump per step (mm) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in report["rows"]:
        lines.append(
            f"| {r['shape']} | {r['policy']} | {r['steps']:,} | {r['episodes']:,} | {r['crushed']:,} | "
            f"{r['successes']:,} | {r['max_penetration_m'] * 1e3:.3f} | {r['pass_throughs']} | "
            f"{r['max_object_jump_m'] * 1e3:.1f} |")
    lines += ["", "Throughput, random actions (episodes reset when they end, resets included), and raw "
              "pymunk stepping of the same scenes and finger targets (nominal substeps, no guard), "
              "CPU time of this process:", "",
              "| shape | env steps | env steps / CPU-s | raw pymunk control steps / CPU-s | env / raw |",
              "|---|---|---|---|---|"]
    for r in report["throughput"]:
        lines.append(f"| {r['shape']} | {r['steps']:,} | {r['env_steps_per_cpu_s']:.0f} | "
                     f"{r['raw_steps_per_cpu_s']:.0f} | {r['ratio_env_to_raw']:.2f} |")
    pen = max(r["max_penetration_m"] for r in report["rows"])
    passes = sum(r["pass_throughs"] for r in report["rows"])
    rates = [r["env_steps_per_cpu_s"] for r in report["throughput"]]
    lines += ["", "Targets: 0 pass-throughs, penetration ≤ 0.5 mm, ≥ 10k env steps per CPU-second with "
              "random actions.", ""]
    lines.append(f"* pass-throughs: {passes} — " + ("met." if passes == 0 else "**missed**."))
    lines.append(f"* max penetration: {pen * 1e3:.3f} mm — "
                 + ("met." if pen <= TARGET_PENETRATION else "**missed**."))
    if rates:
        lines.append(f"* random-action throughput: {min(rates):.0f}–{max(rates):.0f} steps per CPU-second — "
                     + ("met." if min(rates) >= TARGET_STEPS_PER_S else "**missed**."))
    lines += ["", "Steps in which no finger can reach the resting object skip pymunk; steps near the "
              "object run the guarded pymunk steps (a prediction and a clearance bound per finger before "
              "each one, in Python), which is where the time goes relative to raw stepping.", ""]
    return "\n".join(lines)


def load_reports(out: Path) -> dict:
    """Merge the per-shape reports in ``out`` (``bench_physics_SHAPE.json``) into one, in file order."""
    parts = [json.loads(p.read_text()) for p in sorted(out.glob("bench_physics_*.json"))]
    if not parts:
        raise ValueError(f"no bench_physics_*.json reports in {out}; run the benchmark first")
    ids = {p.get("env_id", ENV_ID) for p in parts}
    if len(ids) > 1:
        raise ValueError(f"the reports in {out} measure different ids {sorted(ids)}; one page holds one")
    return {"command": "; ".join(p["command"] for p in parts), "config": parts[0]["config"],
            "env_id": ids.pop(),
            "machine": parts[-1]["machine"], "rows": [r for p in parts for r in p["rows"]],
            "throughput": [r for p in parts for r in p["throughput"]]}


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default: the command line), run, print and save."""
    from certifier.geometry import get_shape
    from grasp_env import LATEST_VERSION, physics_of, versioned
    from grasp_env.config import EnvConfig
    from scripts.common import add_env_version_argument

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shapes", nargs="+", default=["square", "T", "U"], help="library shapes")
    parser.add_argument("--steps", type=int, default=1_000_000, help="random-policy steps per shape")
    parser.add_argument("--adversarial-steps", type=int, default=100_000,
                        help="steps per shape of each adversarial policy (squeeze, pinch)")
    parser.add_argument("--throughput-steps", type=int, default=100_000,
                        help="random-action steps per shape of the timed throughput run")
    parser.add_argument("--seed", type=int, default=0)
    add_env_version_argument(parser, LATEST_VERSION)
    parser.add_argument("--out", default=DEFAULT_OUT,
                        help=f"directory of the per-shape JSON reports (default {DEFAULT_OUT})")
    parser.add_argument("--doc", default=None,
                        help=f"also write the markdown page of every report in --out (e.g. {DEFAULT_DOC})")
    parser.add_argument("--render-only", action="store_true",
                        help="only write --doc from the reports already in --out")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.adversarial_steps < 0 or args.throughput_steps < 1:
        parser.error("--steps and --throughput-steps must be positive, --adversarial-steps non-negative")
    if args.render_only and not args.doc:
        parser.error("--render-only needs --doc")

    out = Path(args.out)
    env_id = versioned(ENV_ID, args.env_version)
    cfg = EnvConfig(**physics_of(args.env_version).overrides())
    for name in [] if args.render_only else args.shapes:
        get_shape(name)  # fail early on an unknown shape
    for name in [] if args.render_only else args.shapes:
        rates = [throughput(name, args.throughput_steps, args.seed, env_id)]
        rows = benchmark_shape(name, args.steps, args.adversarial_steps, args.seed, env_id)
        command = " ".join(["--shapes", name, "--steps", str(args.steps), "--adversarial-steps",
                            str(args.adversarial_steps), "--throughput-steps", str(args.throughput_steps),
                            "--seed", str(args.seed), "--env-version", args.env_version])
        report = {"command": command, "env_id": env_id, "config": {k: getattr(cfg, k) for k in CONFIG_KEYS},
                  "machine": {"python": platform.python_version(), "platform": platform.platform(),
                              "cpus": os.cpu_count(), "load_average_1min_at_end": os.getloadavg()[0]},
                  "rows": rows, "throughput": rates}
        path = out / f"bench_physics_{name}.json"
        atomic_write(path, json.dumps(report, indent=2) + "\n")
        print(f"wrote {path}")
    if args.doc:
        atomic_write(Path(args.doc), render_markdown(load_reports(out)))
        print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

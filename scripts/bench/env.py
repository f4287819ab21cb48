"""Environment throughput against raw pymunk stepping of the same scene, measured in the same run.

Two scenarios, each repeated and reported as the median:

* ``random``: seeded uniform random delta actions on the chosen id (few contacts);
* ``squeeze``: the easy variant's four fingers squeeze the square onto a pinwheel grasp and hold it
  (contacts on every step after the first few), a worst case for the physics.

For each run the same action sequence drives (a) the environment (``step`` with proprio
observations, no rendering, unwrapped, and through ``gym.make``'s wrappers), (b) "raw": a fresh
:class:`GraspScene` of the same initial state stepped with the same finger targets and the same
substeps through the same Chipmunk calls the environment uses (without its penetration guard),
and (c) "raw_public": the same through pymunk's public ``Space.step`` and attribute setters. The
ratio env/raw is the overhead of everything that is not raw physics. Rates are steps per
CPU-second of the benchmark process (``time.process_time``: the cost on one core even when other
jobs share the machine); wall-clock rates are saved too. Also reported: the cost of one
``rgb_array`` frame and of one 96 px pixel observation.

Run: ``python -m scripts.bench.env`` (or ``certgrasp bench env``); writes
``out/bench_env/bench_env.json`` and ``.csv``. ``--physics`` adds the squeeze measurement behind the
physics defaults (penetration and final pose error per variant, ``physics_sweep.csv``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from certifier.jsonio import atomic_write, atomic_write_csv

DEFAULT_OUT = "out/bench_env"
#: The squeeze scenario's goal (a first-order form-closure grasp of the 6 cm square, 5 mm disks).
PINWHEEL = np.array([[0.01, 0.035], [-0.035, -0.01], [-0.01, -0.035], [0.035, 0.01]])


@dataclass(frozen=True)
class Scenario:
    """One benchmark workload."""

    name: str
    env_id: str


class _Clock:
    """Wall-clock and process CPU time of a block (CPU time is what one core spends, even when
    other jobs share the machine; wall time is what a user waits)."""

    def __enter__(self) -> _Clock:
        self._w, self._c = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self._w
        self.cpu = max(time.process_time() - self._c, 1e-9)


def _random_actions(env, steps: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (steps, *env.action_space.shape)).astype(np.float32)


def _squeeze_actions(env, steps: int) -> np.ndarray:
    """Synchronous straight-line delta actions to the pinwheel grasp, then zeros (finger kinematics only)."""
    pos = env.scene.finger_positions
    step = env.config.max_step_travel
    out = np.zeros((steps, *env.action_space.shape), np.float32)
    for t in range(steps):
        d = PINWHEEL - pos
        longest = np.linalg.norm(d, axis=1).max()
        if longest < 1e-12:
            break
        d = d * min(1.0, step / longest)
        out[t] = d / step
        pos = pos + d
    return out


def _make(env_id: str, steps: int, wrapped: bool):
    import gymnasium as gym

    import grasp_env  # noqa: F401

    env = gym.make(env_id, episode_steps=steps + 1, obs_type="proprio")
    return env if wrapped else env.unwrapped


def _time_env(env, actions: np.ndarray, seed: int) -> _Clock:
    """Time all actions. Episodes are not reset on termination (the squeeze holds its grasp after
    success), so the raw replay of the same targets stays the same physical run."""
    env.reset(seed=seed)
    step = env.step
    with _Clock() as clock:
        for a in actions:
            step(a)
    return clock


def _targets(env, actions: np.ndarray, seed: int) -> list:
    env.reset(seed=seed)
    out = []
    for a in actions:
        env.step(a)
        out.append(list(env.scene.finger_list))
    return out


def _fresh_scene(env, seed: int):
    from grasp_env.physics import GraspScene

    _, info = env.reset(seed=seed)
    return GraspScene(env.shape, env.config, info["object_pose"], info["fingers"])


def time_raw(scene, targets: list) -> _Clock:
    """Raw pymunk stepping of ``targets`` (one list of finger positions per control step): the
    nominal ``substeps`` Chipmunk steps with the fingers at constant velocity, then placed on their
    targets, through the direct Chipmunk calls of :mod:`grasp_env.physics` (no guard, no skipping)."""
    from grasp_env.physics import _LIB

    cfg = scene.config
    dt, k, inv_t = cfg.sim_dt, cfg.substeps, 1.0 / cfg.control_dt
    set_v, set_p, step = _LIB.cpBodySetVelocity, _LIB.cpBodySetPosition, _LIB.cpSpaceStep
    scene.space.step(dt)  # pymunk's first-step body check, outside the timing
    space, handles = scene.space._space, [fb._body for fb in scene.fingers]
    pos = scene.finger_list
    with _Clock() as clock:
        for goals in targets:
            for h, g, p in zip(handles, goals, pos, strict=True):
                set_v(h, ((g[0] - p[0]) * inv_t, (g[1] - p[1]) * inv_t))
            for _ in range(k):
                step(space, dt)
            for h, g in zip(handles, goals, strict=True):
                set_v(h, (0.0, 0.0))
                set_p(h, g)
            pos = goals
    return clock


def _time_raw_public(scene, targets: list) -> _Clock:
    space, fingers = scene.space, scene.fingers
    dt, k = scene.config.sim_dt, scene.config.substeps
    inv_t = 1.0 / (dt * k)
    pos = scene.finger_list
    with _Clock() as clock:
        for goals in targets:
            for fb, g, p in zip(fingers, goals, pos, strict=True):
                fb.velocity = ((g[0] - p[0]) * inv_t, (g[1] - p[1]) * inv_t)
            for _ in range(k):
                space.step(dt)
            for fb, g in zip(fingers, goals, strict=True):
                fb.velocity = (0.0, 0.0)
                fb.position = g
            pos = goals
    return clock


def _time_frames(env_id: str, frames: int, seed: int) -> dict[str, float]:
    import gymnasium as gym

    env = gym.make(env_id, render_mode="rgb_array").unwrapped
    env.reset(seed=seed)
    env.render()  # first frame creates the surface
    with _Clock() as render:
        for _ in range(frames):
            env.render()
    pix = gym.make(env_id, obs_type="pixels").unwrapped
    pix.reset(seed=seed)
    zero = np.zeros(pix.action_space.shape, np.float32)
    with _Clock() as pixel:
        for _ in range(frames):
            pix.step(zero)
    return {"rgb_array_frame_ms": render.cpu / frames * 1e3,
            "rgb_array_frame_wall_ms": render.wall / frames * 1e3,
            "render_size": env.config.render_size, "pixels_obs_step_ms": pixel.cpu / frames * 1e3,
            "pixels_obs_step_wall_ms": pixel.wall / frames * 1e3, "obs_size": pix.config.obs_size}


def run_benchmark(env_id: str, steps: int, repeats: int, seed: int, frames: int) -> dict:
    """Medians over ``repeats`` of every throughput in the module docstring."""
    from tqdm import tqdm

    scenarios = [Scenario("random", env_id), Scenario("squeeze", "grasp_env/SensorlessGraspEasy-v0")]
    results = []
    for sc in scenarios:
        rows = []
        for r in tqdm(range(repeats), desc=f"bench {sc.name}", leave=False):
            env = _make(sc.env_id, steps, wrapped=False)
            env.reset(seed=seed + r)
            actions = (_random_actions(env, steps, seed + r) if sc.name == "random"
                       else _squeeze_actions(env, steps))
            n = len(actions)
            t_env = _time_env(env, actions, seed + r)
            t_wrapped = _time_env(_make(sc.env_id, steps, wrapped=True), actions, seed + r)
            targets = _targets(env, actions, seed + r)
            t_raw = time_raw(_fresh_scene(env, seed + r), targets)
            t_pub = _time_raw_public(_fresh_scene(env, seed + r), targets)
            row = {"steps": n}
            clocks = (("env", t_env), ("env_wrapped", t_wrapped), ("raw", t_raw), ("raw_public", t_pub))
            for key, clock in clocks:
                row[key] = n / clock.cpu
                row[key + "_wall"] = n / clock.wall
            rows.append(row)
        keys = ("env", "env_wrapped", "raw", "raw_public")
        med = {k: statistics.median(row[k] for row in rows) for k in keys + tuple(k + "_wall" for k in keys)}
        results.append({
            "scenario": sc.name, "env_id": sc.env_id, "steps": rows[0]["steps"], "repeats": repeats,
            "env_steps_per_s": med["env"], "env_wrapped_steps_per_s": med["env_wrapped"],
            "raw_steps_per_s": med["raw"], "raw_public_steps_per_s": med["raw_public"],
            "ratio_env_to_raw": statistics.median(row["env"] / row["raw"] for row in rows),
            "ratio_env_to_raw_public": statistics.median(row["env"] / row["raw_public"] for row in rows),
            "env_steps_per_wall_s": med["env_wall"], "raw_steps_per_wall_s": med["raw_wall"],
            "ratio_env_to_raw_wall": statistics.median(row["env_wall"] / row["raw_wall"] for row in rows),
            "runs": rows})
    env = _make(env_id, steps, wrapped=False)
    return {
        "config": {"env_id": env_id, "substeps": env.config.substeps, "control_hz": env.config.control_hz,
                   "iterations": env.config.iterations, "seed": seed},
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "cpus": os.cpu_count(), "load_average_1min_at_end": os.getloadavg()[0]},
        "scenarios": results,
        "render": _time_frames(env_id, frames, seed),
    }


#: Physics variants of the squeeze measurement that fixed the defaults (label, overrides).
PHYSICS_VARIANTS: tuple[tuple[str, dict], ...] = (
    ("defaults", {}),
    ("10 substeps", {"substeps": 10}),
    ("50 substeps", {"substeps": 50}),
    ("collision_slop 1e-4", {"collision_slop": 1e-4}),
    ("10 iterations", {"iterations": 10}),
    ("finger_friction 0.3", {"finger_friction": 0.3}),
    ("coulomb table", {"table_model": "coulomb"}),
)


def physics_sweep(seeds: int = 20, steps: int = 40) -> list[dict]:
    """Pinwheel squeeze of the easy variant from ``seeds`` initial poses, then a hold, per variant.

    Per variant: success rate, deepest transient penetration, penetration when success is first
    declared, and penetration / pose error after ``steps`` control steps (m, rad).
    """
    import gymnasium as gym

    import grasp_env  # noqa: F401

    rows = []
    for label, overrides in PHYSICS_VARIANTS:
        env = gym.make("grasp_env/SensorlessGraspEasy-v0", episode_steps=steps + 1, **overrides)
        u = env.unwrapped
        success, deepest, at_success, final = 0, 0.0, 0.0, np.zeros(3)
        for seed in range(seeds):
            env.reset(seed=seed)
            first = None
            for _ in range(steps):
                info = env.step(u.action_toward(PINWHEEL))[-1]
                deepest = max(deepest, info["penetration"])
                if info["is_success"] and first is None:
                    first = info["penetration"]
            success += first is not None
            at_success = max(at_success, first or 0.0)
            last = [info["penetration"], info["translation_error"], info["rotation_error"]]
            final = np.maximum(final, last)
        rows.append({"variant": label, **overrides, "success_rate": success / seeds,
                     "max_penetration_m": deepest, "penetration_at_success_m": at_success,
                     "final_penetration_m": final[0], "final_translation_error_m": final[1],
                     "final_rotation_error_rad": final[2]})
    return rows


def save(report: dict, out: Path) -> tuple[Path, Path]:
    """Write the JSON report and a CSV with one row per scenario."""
    out.mkdir(parents=True, exist_ok=True)
    jpath, cpath = out / "bench_env.json", out / "bench_env.csv"
    atomic_write(jpath, json.dumps(report, indent=2) + "\n")
    cols = ["scenario", "env_id", "steps", "repeats", "env_steps_per_s", "env_wrapped_steps_per_s",
            "raw_steps_per_s", "raw_public_steps_per_s", "ratio_env_to_raw", "ratio_env_to_raw_public",
            "env_steps_per_wall_s", "raw_steps_per_wall_s", "ratio_env_to_raw_wall"]
    atomic_write_csv(cpath, report["scenarios"], cols, extrasaction="ignore")
    return jpath, cpath


def print_report(report: dict) -> None:
    """A short human-readable table."""
    c = report["config"]
    print(f"substeps={c['substeps']} control_hz={c['control_hz']} iterations={c['iterations']} "
          "(median of runs; steps per CPU-second of this process, wall-clock ratio in the last column)")
    print(f"{'scenario':<9} {'env/s':>9} {'wrapped/s':>10} {'raw/s':>9} {'public/s':>9} {'env/raw':>8} "
          f"{'env/pub':>8} {'wall env/raw':>13}")
    for s in report["scenarios"]:
        print(f"{s['scenario']:<9} {s['env_steps_per_s']:>9.0f} {s['env_wrapped_steps_per_s']:>10.0f} "
              f"{s['raw_steps_per_s']:>9.0f} {s['raw_public_steps_per_s']:>9.0f} "
              f"{s['ratio_env_to_raw']:>8.2f} {s['ratio_env_to_raw_public']:>8.2f} "
              f"{s['ratio_env_to_raw_wall']:>13.2f}")
    print(f"load average (1 min) at the end: {report['machine']['load_average_1min_at_end']:.2f} "
          f"on {report['machine']['cpus']} CPUs (other work on the machine slows every column)")
    r = report["render"]
    print(f"rgb_array frame {r['render_size']} px: {r['rgb_array_frame_ms']:.2f} ms CPU "
          f"({r['rgb_array_frame_wall_ms']:.2f} ms wall); step with {r['obs_size']} px pixel obs: "
          f"{r['pixels_obs_step_ms']:.2f} ms CPU ({r['pixels_obs_step_wall_ms']:.2f} ms wall)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--env-id", default="grasp_env/SensorlessGrasp-v0", help="id for the random scenario")
    parser.add_argument("--steps", type=int, default=5000, help="control steps per run (default 5000)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per scenario; the median is reported")
    parser.add_argument("--frames", type=int, default=200, help="frames for the rendering cost")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})")
    parser.add_argument("--physics", action="store_true",
                        help="also run the squeeze measurement behind the physics defaults "
                             "(physics_sweep.csv)")


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default: the command line), run, print and save."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeats < 1 or args.frames < 1:
        raise ValueError("--steps, --repeats and --frames must be positive")
    report = run_benchmark(args.env_id, args.steps, args.repeats, args.seed, args.frames)
    print_report(report)
    for p in save(report, Path(args.out)):
        print(f"wrote {p}")
    if args.physics:
        rows = physics_sweep()
        print(f"{'variant':<20} {'success':>7} {'max pen mm':>10} {'pen@success':>11} {'final pen':>9} "
              f"{'final e_t mm':>12} {'final e_r':>9}")
        for r in rows:
            print(f"{r['variant']:<20} {r['success_rate']:>7.2f} {r['max_penetration_m'] * 1e3:>10.3f} "
                  f"{r['penetration_at_success_m'] * 1e3:>11.3f} {r['final_penetration_m'] * 1e3:>9.3f} "
                  f"{r['final_translation_error_m'] * 1e3:>12.3f} {r['final_rotation_error_rad']:>9.4f}")
        path = Path(args.out) / "physics_sweep.csv"
        cols = ["variant", "success_rate", "max_penetration_m", "penetration_at_success_m",
                "final_penetration_m", "final_translation_error_m", "final_rotation_error_rad"]
        atomic_write_csv(path, rows, cols, extrasaction="ignore")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

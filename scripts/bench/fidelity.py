"""Fidelity of the environment to its certificates: physics settings against crush-guard stops of
certified plans, and their cost (``docs/bench_fidelity.md``).

The cases are in-set episodes of the certified expert on the largest-set plans that the ``-v0``
physics ends with a crush-guard stop (``--cases SHAPE:INDEX``: episode ``INDEX`` of
``scripts.bench.validate --largest --seed SEED``, i.e. the ``INDEX``-th pose drawn from the certified
set with ``--seed`` and reset seed ``SEED + INDEX``). For every candidate physics setting
(:data:`CANDIDATES`, ``EnvConfig`` overrides of the ``-v0`` physics) the run records:

* the outcome of every case (success, crush-guard stop, control steps, deepest penetration);
* the cost: CPU milliseconds per control step of this process for the expert from the first
  ``--cost-episodes`` in-set poses of every plan of ``--cost-shapes``, and for ``--random-steps``
  random actions on ``SensorlessGrasp`` (the T, its pose box), seeded; ``--repeats`` rounds, each
  round running every candidate once (round ``r`` starts at candidate ``r``, so no candidate always
  runs first), the median per candidate (environments are built outside the timed part);
* for the first case, a trace of every pymunk step (``GraspScene._space_step`` wrapped): the
  largest ratio of consecutive step lengths, the largest object speed after a step and the deepest
  penetration after a step, under the ``-v0`` physics and under ``-v1``.

    nice -n 19 python -m scripts.bench.fidelity --cases T:356 triangle:61 --doc docs/bench_fidelity.md
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from certifier.jsonio import atomic_write

DEFAULT_DOC = "docs/bench_fidelity.md"
DEFAULT_OUT = "out/bench_fidelity"
#: (label, ``EnvConfig`` overrides of the ``-v0`` physics); ``v1`` is :data:`grasp_env.config.PHYSICS_V1`.
CANDIDATES: tuple[tuple[str, dict[str, Any]], ...] = (
    ("v0 (substeps 20)", {}),
    ("substeps 40", {"substeps": 40}),
    ("substeps 60", {"substeps": 60}),
    ("substeps 100", {"substeps": 100}),
    ("iterations 100", {"iterations": 100}),
    ("iterations 300", {"iterations": 300}),
    ("collision_slop 1e-4", {"collision_slop": 1e-4}),
    ("collision_slop 1e-6", {"collision_slop": 1e-6}),
    ("substep_growth 8", {"substep_growth": 8.0}),
    ("substep_growth 4", {"substep_growth": 4.0}),
    ("v1 (substep_growth 2)", {"substep_growth": 2.0}),
)
V0_LABEL = CANDIDATES[0][0]


@dataclass(frozen=True)
class Case:
    """One in-set episode of a largest-set plan: shape, episode index, its pose and reset seed."""

    shape: str
    index: int
    pose: tuple[float, float, float]
    seed: int


def parse_case(text: str) -> tuple[str, int]:
    """``SHAPE:INDEX`` -> ``(shape, index)``."""
    shape, sep, index = text.rpartition(":")
    if not sep or not shape or not index.isdigit():
        raise argparse.ArgumentTypeError(f"bad case {text!r}: use SHAPE:INDEX, e.g. T:356")
    return shape, int(index)


def in_set_poses(cert: Any, n: int, seed: int) -> np.ndarray:
    """The first ``n`` in-set poses of ``scripts.bench.validate`` with ``--seed seed``."""
    from agents.simulate import parse_pose_set, sample_initial_poses

    rng = np.random.default_rng(seed)
    fingers = np.asarray(cert.waypoints[0], dtype=float)
    return sample_initial_poses(parse_pose_set("certified", cert), rng, n, cert.shape, fingers,
                                cert.finger_radius)


def make_cases(specs: list[tuple[str, int]], seed: int, pool: int) -> list[Case]:
    """The cases' poses, drawn as the validation with ``--episodes pool`` draws them (the draw
    depends on the pool size, so it must be the validation's episode count)."""
    from agents.plan_library import library_plan

    out = []
    for shape in dict.fromkeys(s for s, _ in specs):
        indices = [i for s, i in specs if s == shape]
        if max(indices) >= pool:
            raise ValueError(f"case {shape}:{max(indices)} is beyond the pool of {pool} episodes")
        poses = in_set_poses(library_plan(shape, "largest"), pool, seed)
        out += [Case(shape, i, tuple(float(v) for v in poses[i]), seed + i) for i in indices]
    return out


def expert_env(shape: str, overrides: dict[str, Any]) -> tuple[Any, Any]:
    """``(env, expert)`` on the shape's largest-set plan with the ``-v0`` id and ``overrides``."""
    from agents.plan_library import expert_env as make

    return make(shape, env_id="grasp_env/SensorlessGrasp-v0", **overrides)


def run_case(env: Any, expert: Any, case: Case) -> dict[str, Any]:
    """One episode of the expert from the case's pose: outcome, steps, crush, deepest penetration (mm)."""
    from agents.simulate import run_episode

    o = run_episode(env, expert, np.array(case.pose), case.seed, case.index, True)
    return {"success": o.success, "crushed": o.crushed, "steps": o.steps,
            "max_penetration_mm": o.max_penetration_mm}


def expert_cost(envs: dict[str, tuple[Any, Any]], poses: dict[str, np.ndarray],
                seed: int) -> tuple[float, int]:
    """CPU seconds and control steps of the expert from every pose of every shape."""
    from agents.simulate import run_episode

    cpu, steps = 0.0, 0
    for shape, (env, expert) in envs.items():
        t = time.process_time()
        for i, pose in enumerate(poses[shape]):
            steps += run_episode(env, expert, pose, seed + i, i, True).steps
        cpu += time.process_time() - t
    return cpu, steps


def random_cost(env: Any, steps: int, seed: int) -> float:
    """CPU seconds of ``steps`` seeded random actions (resets included)."""
    env.action_space.seed(seed)
    env.reset(seed=seed)
    t = time.process_time()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    return time.process_time() - t


def trace_case(case: Case, overrides: dict[str, Any]) -> dict[str, Any]:
    """Every pymunk step of the case's episode: the largest ratio of consecutive step lengths, the
    largest object speed (mm/s, translation plus 5 cm times the angular speed) and the deepest
    finger penetration (mm) after a step, and the outcome."""
    from grasp_env import physics

    env, expert = expert_env(case.shape, overrides)
    rows: list[tuple[float, float, float]] = []
    original = physics.GraspScene._space_step

    def traced(scene: physics.GraspScene, dt: float) -> None:
        original(scene, dt)
        lib = physics._LIB
        v, w = lib.cpBodyGetVelocity(scene._object), lib.cpBodyGetAngularVelocity(scene._object)
        pos = [lib.cpBodyGetPosition(h) for h in scene._handles]
        depth = max(0.0, -min(scene._point_distance(p.x, p.y) - scene._radius for p in pos))
        rows.append((dt, math.hypot(v.x, v.y) + 0.05 * abs(w), depth))

    physics.GraspScene._space_step = traced
    try:
        outcome = run_case(env, expert, case)
    finally:
        physics.GraspScene._space_step = original
    dts = [r[0] for r in rows]
    ratios = [b / a for a, b in zip(dts, dts[1:], strict=False) if a > 0]
    return {**outcome, "pymunk_steps": len(rows), "max_step_ratio": max(ratios, default=1.0),
            "max_object_speed_mm_s": 1e3 * max((r[1] for r in rows), default=0.0),
            "max_penetration_after_step_mm": 1e3 * max((r[2] for r in rows), default=0.0)}


def measure(args: argparse.Namespace) -> dict[str, Any]:
    """The whole benchmark (see the module docstring)."""
    import gymnasium as gym

    from grasp_env.config import PHYSICS_V1

    cases = make_cases(args.cases, args.seed, args.pool)
    from agents.plan_library import library_plan

    cost_poses = {s: in_set_poses(library_plan(s, "largest"), args.pool, args.seed)[:args.cost_episodes]
                  for s in args.cost_shapes}
    results: dict[str, dict[str, Any]] = {}
    for label, overrides in CANDIDATES:
        by_shape = {}
        outcomes = []
        for case in cases:
            if case.shape not in by_shape:
                by_shape[case.shape] = expert_env(case.shape, overrides)
            outcomes.append({"case": f"{case.shape}:{case.index}", **run_case(*by_shape[case.shape], case)})
        results[label] = {"overrides": overrides, "cases": outcomes, "expert_ms": [], "random_ms": []}
        print(f"{label:<24} {sum(o['success'] for o in outcomes)}/{len(outcomes)} cases succeed", flush=True)
    for r in range(args.repeats):
        for label, overrides in CANDIDATES[r % len(CANDIDATES):] + CANDIDATES[:r % len(CANDIDATES)]:
            envs = {s: expert_env(s, overrides) for s in args.cost_shapes}
            cpu, steps = expert_cost(envs, cost_poses, args.seed)
            results[label]["expert_ms"].append(1e3 * cpu / steps)
            results[label]["expert_steps"] = steps
            if args.random_steps:
                env = gym.make("grasp_env/SensorlessGrasp-v0", **overrides)
                results[label]["random_ms"].append(1e3 * random_cost(env, args.random_steps, args.seed + r)
                                                   / args.random_steps)
        print(f"round {r + 1}/{args.repeats} done", flush=True)
    traces = {}
    if cases:
        traces = {"case": f"{cases[0].shape}:{cases[0].index}",
                  "v0": trace_case(cases[0], {}), "v1": trace_case(cases[0], PHYSICS_V1.overrides())}
    return {
        "args": {"cases": [f"{s}:{i}" for s, i in args.cases], "seed": args.seed, "pool": args.pool,
                 "cost_shapes": args.cost_shapes, "cost_episodes": args.cost_episodes,
                 "random_steps": args.random_steps, "repeats": args.repeats},
        "results": results,
        "trace": traces,
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count(), "load_average_1min_at_end": os.getloadavg()[0]},
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
    }


def render_markdown(report: dict[str, Any]) -> str:
    """The markdown page of one report."""
    a, res = report["args"], report["results"]
    base_e = statistics.median(res[V0_LABEL]["expert_ms"])
    base_r = statistics.median(res[V0_LABEL]["random_ms"]) if res[V0_LABEL]["random_ms"] else None
    cmd = (f"python -m scripts.bench.fidelity --cases {' '.join(a['cases'])} --seed {a['seed']} "
           f"--pool {a['pool']} "
           f"--cost-shapes {' '.join(a['cost_shapes'])} --cost-episodes {a['cost_episodes']} "
           f"--random-steps {a['random_steps']} --repeats {a['repeats']} --doc {DEFAULT_DOC}")
    m = report["machine"]
    lines = [
        "# Physics settings against crush-guard stops of certified plans, and their cost",
        "",
        f"Generated by `{cmd}` ({report['date_utc']} UTC; {m['platform']}, Python {m['python']}, "
        f"{m['cpus']} CPUs shared with other jobs, load average {m['load_average_1min_at_end']:.1f} "
        "at the end). "
        "Do not edit by hand. What is measured: the docstring of `scripts/bench/fidelity.py`.",
        "",
        f"Cases: {len(res[V0_LABEL]['cases'])} in-set episodes of the largest-set plans "
        f"(`scripts.bench.validate --largest --seed {a['seed']}` episode indices) that the `-v0` physics "
        "ends with a crush-guard stop. Cost: CPU ms per control step of the certified expert from the "
        f"first {a['cost_episodes']} in-set poses of each of {', '.join(a['cost_shapes'])} "
        f"({res[V0_LABEL].get('expert_steps', 0)} control steps at `-v0`), and of {a['random_steps']} "
        f"random actions on `SensorlessGrasp` (the T); median of {a['repeats']} interleaved rounds.",
        "",
        "| setting | overrides | cases succeeding | crush stops | expert ms / step | × v0 "
        "| random ms / step | × v0 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, r in res.items():
        ok = sum(c["success"] for c in r["cases"])
        crushed = sum(c["crushed"] for c in r["cases"])
        e = statistics.median(r["expert_ms"])
        rnd = statistics.median(r["random_ms"]) if r["random_ms"] else None
        over = ", ".join(f"`{k}={v}`" for k, v in r["overrides"].items()) or "—"
        rnd_cells = f"{rnd:.3f} | {rnd / base_r:.2f}" if rnd is not None and base_r else "— | —"
        lines.append(f"| {label} | {over} | {ok}/{len(r['cases'])} | {crushed} | {e:.3f} | "
                     f"{e / base_e:.2f} | {rnd_cells} |")
    lines += ["", "Per case (success ✓, crush-guard stop ✗; control steps):", ""]
    names = [c["case"] for c in res[V0_LABEL]["cases"]]
    lines += ["| setting | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, r in res.items():
        cells = [("✓" if c["success"] else ("✗" if c["crushed"] else "·")) + f" {c['steps']}"
                 for c in r["cases"]]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    t = report.get("trace")
    if t:
        lines += [
            "",
            f"Every pymunk step of case {t['case']} (`GraspScene._space_step` wrapped; object speed = "
            "translation speed + 5 cm × angular speed, after the step):",
            "",
            "| physics | outcome | control steps | pymunk steps | largest dt / previous dt | "
            "largest object speed mm/s | deepest penetration after a step mm |",
            "|---|---|---|---|---|---|---|",
        ]
        for key in ("v0", "v1"):
            x = t[key]
            outcome = "success" if x["success"] else ("crush-guard stop" if x["crushed"] else "failure")
            lines.append(f"| {key} | {outcome} | {x['steps']} | {x['pymunk_steps']} | "
                         f"{x['max_step_ratio']:.1f} | {x['max_object_speed_mm_s']:.3g} | "
                         f"{x['max_penetration_after_step_mm']:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Measure (or ``--render-only``) and write the JSON report and, with ``--doc``, the page."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", nargs="+", type=parse_case, default=[])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--pool", type=int, default=2000, help="the validation's --episodes (default 2000)")
    p.add_argument("--cost-shapes", nargs="+", default=["triangle", "hourglass", "T", "cross"])
    p.add_argument("--cost-episodes", type=int, default=20)
    p.add_argument("--random-steps", type=int, default=2000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default=DEFAULT_OUT)
    p.add_argument("--doc", default=None)
    p.add_argument("--render-only", action="store_true")
    args = p.parse_args(argv)
    # the candidates are overrides of the -v0 physics: Gymnasium's "out of date" notice is expected
    warnings.filterwarnings("ignore", message=".*is out of date.*")
    path = Path(args.out) / "bench_fidelity.json"
    if args.render_only:
        report = json.loads(path.read_text())
    else:
        if not args.cases:
            p.error("--cases is required (SHAPE:INDEX ...)")
        if args.repeats < 1 or args.cost_episodes < 1 or args.random_steps < 0:
            p.error("--repeats and --cost-episodes must be positive, --random-steps non-negative")
        report = measure(args)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, json.dumps(report, indent=1))
        print(f"wrote {path}")
    text = render_markdown(report)
    print(text)
    if args.doc:
        atomic_write(Path(args.doc), text)
        print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

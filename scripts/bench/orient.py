"""Every-orientation closings (issue #13): a pushing screen at every orientation, then the verifier.

For each candidate closing of a library shape (ray rings of :mod:`certifier.planners.ring`: evenly
spaced, grouped, and staged rings whose holders keep the cage while the contact fingers close
first; and cage-first connections, :mod:`certifier.planners.cagefirst`'s schedules, from a ring
that cages every orientation onto the shape's shipped largest-set plan), two figures:

* **Pushing screen** (:func:`push_screen`, not a proof): the trajectory cross-check's motion model
  (:mod:`certifier.verify.crosscheck`: quasi-static pushing with a small outward drift, an
  adversary pressing the object against the fingers) drives seeded poses at every orientation
  (modulo the shape's rotational symmetry, ±1 mm in x and y, those collision-free at the first
  waypoint) through the plan, with no reachable set to check against; counted: poses the fingers
  jam (the linearised pose change is infeasible: a wedge or crush of that motion), poses that end
  within 2 mm and 0.03 rad of the goal (modulo the symmetry), and the rest.
* **Survival basins** (``--basins``, :func:`certifier.planners.basins.survival_basins`, not a
  proof): on a grid of poses at every orientation, the pieces of the set of poses still free that
  the closing squeezes to nothing away from the goal (pockets: a crush or a possible wedge for
  the verifier), with the orientation, plan time and grid size of the largest.
* **Verifier** (``--verify``): :func:`certifier.verify.verify_plan` with its default configuration
  (no wedge search, no time limit): the three verdicts and the invariance reason, which names where
  the reachable set failed; for a crush refuted per component (:mod:`certifier.verify.crush_entry`)
  the entry motion's rests and the clearance of its last pose at the entry and, near it, at the
  refuting instant (:func:`entry_summary`, a local search, not a proof).

A candidate the screen passes can still fail the verifier: the verifier's object may move anywhere
in its free component (it can slip out between fingers that are still far apart and be trapped
there later), the screen's object only drifts while it is pushed.

    .venv/bin/python -m scripts.bench.orient --verify --doc docs/bench_orient.md
    .venv/bin/python -m scripts.bench.orient --shapes T L U --basins --verify --doc docs/bench_orient_TLU.md
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from certifier.geometry import Shape, get_shape
from certifier.geometry.symmetry import symmetry_group
from certifier.jsonio import atomic_write


@dataclass(frozen=True)
class ScreenOptions:
    """Poses and motion model of :func:`push_screen` (metres, radians)."""

    poses: int = 120
    xy: float = 1e-3
    drift: float = 2e-5
    model_step: float = 2e-4
    seed: int = 0
    goal_tol: tuple[float, float] = (2e-3, 0.03)


def push_screen(shape: Shape, waypoints: np.ndarray, radius: float,
                options: ScreenOptions = ScreenOptions()) -> dict[str, object]:
    """The pushing screen of one plan (module docstring): counts of poses, jammed, at the goal, other,
    and the initial orientations (degrees) of the first jammed poses with the segment of each jam."""
    from certifier.verify.crosscheck import CrosscheckConfig, crosscheck_records
    from certifier.verify.exact import finger_clearances
    from certifier.verify.plan import ReachRecord

    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 3 or w.shape[0] < 2 or w.shape[2] != 2:
        raise ValueError(f"waypoints must be (T+1, N, 2) with T >= 1, got {w.shape}")
    k = symmetry_group(shape).order
    rng = np.random.default_rng(options.seed)
    n = options.poses
    q = np.column_stack([rng.uniform(-options.xy, options.xy, n), rng.uniform(-options.xy, options.xy, n),
                         np.linspace(-math.pi / k, math.pi / k, n, endpoint=False)])
    q = q[finger_clearances(shape, w[0], radius, q).min(axis=1) > 0]
    everything = {0: shapely.box(-1.0, -1.0, 1.0, 1.0)}  # one orientation interval: no reach check

    def record(kind: str, index: int, seg: int, s0: float, s1: float, row: int) -> ReachRecord:
        return ReachRecord(kind, index, seg, s0, seg, s1, w[row], 0.0, 1, everything)

    last = len(w) - 1
    records = ([record("initial", 0, 0, 0.0, 0.0, 0)]
               + [record("window", t + 1, t, 0.0, 1.0, t) for t in range(last)]
               + [record("final", last + 1, last, 0.0, 0.0, last)])
    cfg = CrosscheckConfig(model_step=options.model_step, wander=options.drift,
                           drift="outward" if options.drift else "random")
    res = crosscheck_records(shape, w, radius, records, q, options.goal_tol, (0.0, 0.0, 0.0), cfg,
                             seed=options.seed)
    at_goal = (~res.jammed) & (res.final_xy <= options.goal_tol[0]) & (res.final_theta <= options.goal_tol[1])
    jams = res.worst.get("jams", [])
    return {
        "poses": len(q),
        "jammed": int(res.jammed.sum()),
        "at_goal": int(at_goal.sum()),
        "other": int(((~res.jammed) & ~at_goal).sum()),
        "jam_segments": sorted({int(j["segment"]) for j in jams}),
        "jam_theta_deg": [round(math.degrees(j["initial_pose"][2]), 1) for j in jams[:3]],
    }


@dataclass(frozen=True)
class Closing:
    """One candidate: its shape, a label, and how to build its waypoints (radius -> (T+1, N, 2))."""

    shape: str
    label: str
    build: Callable[[float], np.ndarray]


def closings() -> list[Closing]:
    """The candidates of docs/bench_orient.md (the shapes' feature phases, module docstring)."""
    from certifier.planners.ring import RingOptions, grouped_angles, held_ray_plan, ray_ring_plan

    o = RingOptions()
    deg = math.radians
    out: list[Closing] = []

    def ray(shape: str, n: int, phase: float, every: int, clear: float, angles: list[float] | None = None,
            label: str = "", offset: bool = False, stages: int = 3) -> None:
        s = get_shape(shape)
        name = (f"{'offset' if offset else 'ray'} ring N={n}, phase {phase:g}°, every {every}, "
                f"start +{clear * 1e3:g} mm" + (f", {stages} stages" if stages != 3 else ""))
        out.append(Closing(shape, label or name,
                           lambda r: ray_ring_plan(s, n, r, deg(phase), stages, every, o, clear, angles,
                                                   offset)[0]))

    def held(shape: str, n: int, phase: float, clear: float, hold: float) -> None:
        s = get_shape(shape)
        out.append(Closing(shape, f"held ray ring N={n}, phase {phase:g}°, start +{clear * 1e3:g} mm, "
                           f"holders +{hold * 1e3:g} mm",
                           lambda r: held_ray_plan(s, n, r, deg(phase), 3, 2, o, clear, hold)[0]))

    for every in (2, 1):
        ray("triangle", 6, -90, every, 1e-3)
    for d in (20, 40):
        ang = grouped_angles(deg(-90), 3, (0.0, deg(d)))
        ray("triangle", 6, -90, 1, 1e-3, ang,
            f"grouped ring N=6 (3 pairs 0°/{d}°), phase -90°, every 1, start +1 mm")
    for clear, hold in ((1e-3, 0.0), (1e-3, 10e-3), (1e-3, 22.8e-3), (7.5e-3, 16.3e-3)):
        held("triangle", 6, -90, clear, hold)
    for n, phase in ((3, 45), (3, 15), (4, 45), (4, 0), (8, 0)):
        ray("cross", n, phase, 1, 1e-3)
    held("cross", 8, 45, 1e-3, 10e-3)
    for shape, phase in (("triangle", 0.0), ("cross", 45.0)):
        out += cage_first(shape, phase)
    # the shapes without rotational symmetry: evenly spaced rays and offset closings (the formation
    # follows the object's offset contour), at the phases with the fewest survival pockets
    for shape, n, phase, every, offset in TLU_CLOSINGS:
        ray(shape, n, phase, every, 1e-3, offset=offset, stages=6 if offset else 3)
    return out


#: The T, L and U candidates (shape, N, phase degrees, contact every, offset closing).
TLU_CLOSINGS: tuple[tuple[str, int, float, int, bool], ...] = (
    ("T", 6, 0.0, 1, False),
    ("T", 8, 0.0, 2, False),
    ("T", 6, 30.0, 1, True),
    ("L", 6, 0.0, 1, False),
    ("L", 6, 45.0, 1, True),
    ("U", 8, 0.0, 1, False),
    ("U", 8, 0.0, 1, True),
)


def cage_first(shape_name: str, phase: float, clearance: float = 1e-3) -> list[Closing]:
    """Cage-first connections (:mod:`certifier.planners.cagefirst`'s schedules) from a 4-finger ring
    clearing every orientation by ``clearance`` (first finger at ``phase`` degrees) onto the first
    waypoint of the shape's shipped largest-set plan, then that plan: all fingers at once, one at a
    time (longest travel first), and each split into two pairs (either pair first)."""
    from agents.plan_library import largest_plan
    from certifier.planners.cagefirst import CloseOrder, matched, staged

    shape = get_shape(shape_name)
    plan = largest_plan(shape_name)
    seed = np.asarray(plan.waypoints, dtype=float)
    n, r0 = seed.shape[1], plan.finger_radius
    out: list[Closing] = []
    start = matched(_ring(shape, n, r0, math.radians(phase), clearance), seed[0])

    def add(label: str, order: CloseOrder | None) -> None:
        def build(r: float) -> np.ndarray:
            if not math.isclose(r, r0):
                raise ValueError(f"the shipped plan's finger radius is {r0}, not {r}")
            return np.concatenate([staged(start, seed[0], order), seed[1:]])

        out.append(Closing(shape_name, f"cage first: {n}-finger ring (phase {phase:g}°, "
                           f"+{clearance * 1e3:g} mm) onto the shipped largest plan, {label}", build))

    travel = np.linalg.norm(start - seed[0], axis=1)
    add("all at once", None)
    longest = [int(i) for i in np.argsort(-travel)]
    add("one at a time " + "-".join(map(str, longest)), CloseOrder([(i,) for i in longest], 1))
    for pair in itertools.combinations(range(n), 2):
        rest = tuple(i for i in range(n) if i not in pair)
        add(f"pair {pair[0]}{pair[1]} first", CloseOrder([pair, rest], 1))
    return out


def _ring(shape: Shape, n: int, radius: float, phase: float, clearance: float) -> np.ndarray:
    """N evenly spaced fingers (the first at ``phase`` radians) ``clearance`` beyond the circumradius."""
    r = shape.circumradius + radius + clearance
    a = phase + 2 * math.pi * np.arange(n) / n
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


def entry_summary(shape: Shape, w: np.ndarray, radius: float, witness: dict | None) -> str:
    """For a crush refuted per component (an ``"entry"`` motion in the witness): its rests, and the
    smallest finger clearance of its last pose at the entry instant against the largest found near
    that pose (Nelder-Mead, a local search, no proof) at the refuting instant; "–" otherwise."""
    from certifier.verify.crush import plan_time_point
    from certifier.verify.crush_entry import EntryConfig, best_nearby
    from certifier.verify.exact import finger_clearances

    if not witness or "entry" not in witness:
        return "–"
    times, poses = np.asarray(witness["entry"]["times"]), np.asarray(witness["entry"]["poses"])
    q, t_star = poses[-1], witness["segment"] + witness["s"]

    def gap(pose: np.ndarray, t: float) -> float:
        return float(finger_clearances(shape, plan_time_point(w, t), radius, pose[None])[0].min())

    near = best_nearby(shape, plan_time_point(w, t_star), radius, q,
                       EntryConfig(evaluations=2000, enough=math.inf))
    return (f"{len(times)} rests; clearance {gap(q, float(times[-1])) * 1e6:.3g} µm at the entry, "
            f"best near it {gap(near, t_star) * 1e6:.3g} µm at the crush instant")


#: The survival screen's grid in this benchmark (coarser than the default: seconds per candidate).
BASIN_GRID_KW = {"xy": 30e-3, "xy_step": 2e-3, "thetas": 120}


def basin_summary(shape: Shape, w: np.ndarray, radius: float) -> dict[str, object]:
    """The survival screen's figures of one plan: pockets, their total grid size, the largest."""
    from certifier.planners.basins import ScreenGrid, survival_basins

    res = survival_basins(shape, w, radius, ScreenGrid(**BASIN_GRID_KW))
    pk = sorted(res.pockets, key=lambda b: -b.size)
    big = "–" if not pk else (f"{math.degrees(pk[0].pose[2]):.0f}° at t={pk[0].level:.2f} "
                              f"({pk[0].size} poses)")
    turn = 2 * math.pi / w.shape[1]  # the evenly spaced ring's turn
    near = sum(b.size for b in pk if abs((b.pose[2] + turn / 2) % turn - turn / 2) <= math.radians(10))
    total = sum(b.size for b in pk)
    return {"pockets": len(pk), "pocket_poses": total, "largest_pocket": big,
            "near_turn": None if not total else near / total, "edge_births": len(res.edge_births),
            "basin_poses": res.initial_poses, "goal_births": len(res.births) - len(pk)}


def run(verify: bool, options: ScreenOptions, shapes: list[str] | None,
        basins: bool = False, time_limit: float = math.inf) -> list[dict[str, object]]:
    """Screen (and verify) every candidate, in order; ``time_limit``: wall-clock seconds per
    verification (:class:`certifier.verify.limits.VerificationLimit`; reached: UNKNOWN)."""
    from certifier.constants import DEFAULTS
    from certifier.verify.limits import VerificationLimit
    from certifier.verify.plan import verify_plan
    from certifier.verify.types import VerifierConfig

    limit = None if math.isinf(time_limit) else VerificationLimit(seconds=time_limit)

    rows = []
    for c in closings():
        if shapes and c.shape not in shapes:
            continue
        shape = get_shape(c.shape)
        w = c.build(DEFAULTS.finger_radius)
        t0 = time.perf_counter()
        row: dict[str, object] = {"shape": c.shape, "candidate": c.label, "fingers": w.shape[1],
                                  **push_screen(shape, w, DEFAULTS.finger_radius, options),
                                  "screen_s": round(time.perf_counter() - t0, 1)}
        if basins:
            row.update(basin_summary(shape, w, DEFAULTS.finger_radius))
        if verify:
            t0 = time.perf_counter()
            res = verify_plan(shape, w, DEFAULTS.finger_radius, config=VerifierConfig(), limit=limit)
            row.update({"invariance": res.invariance.verdict.value,
                        "convergence": res.convergence.verdict.value,
                        "observability": res.observability.verdict.value,
                        "why": res.invariance.reason.split(";")[0][:230],
                        "verify_s": round(time.perf_counter() - t0, 1),
                        "entry": entry_summary(shape, w, DEFAULTS.finger_radius, res.invariance.witness)})
        print(row, flush=True)
        rows.append(row)
    return rows


def report(rows: list[dict[str, object]], argv: list[str], options: ScreenOptions) -> str:
    """docs/bench_orient.md from the rows."""
    head = ["shape", "candidate", "N", "screen: jammed / at goal / other of poses", "jam segments",
            "invariance", "convergence", "observability", "verifier: where invariance failed", "verify s",
            "entry motion (REFUTED per component)"]
    lines = [
        "# Every-orientation closings: pushing screen and verifier",
        "",
        f"`python -m scripts.bench.orient {' '.join(argv)}` on this machine (2 shared cores, one process, "
        "`nice -n 19`). Written by the script; see its docstring for the screen's model "
        f"({options.poses} poses at every orientation modulo the symmetry, ±{options.xy * 1e3:g} mm, "
        f"outward drift {options.drift * 1e3:g} mm per instant) and the verifier's run (default "
        "configuration, no wedge search). The screen is not a proof; only the verifier's verdicts count.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    basins = any("pockets" in r for r in rows)
    if basins:
        head.insert(5, "survival screen: pockets (grid poses), largest; share within 10° of a turn "
                    "by k·360°/N")
        lines[-2] = "| " + " | ".join(head) + " |"
        lines[-1] = "|" + "---|" * len(head)
        lines[2] += (f" Survival screen (`--basins`): grid ±{BASIN_GRID_KW['xy'] * 1e3:g} mm at "
                     f"{BASIN_GRID_KW['xy_step'] * 1e3:g} mm, {BASIN_GRID_KW['thetas']} orientations; a "
                     "pocket is a piece of the still-free poses that the closing squeezes to nothing away "
                     "from the goal (`certifier.planners.basins`); pieces that reach the grid's x or y edge "
                     "are counted apart (undecided by the screen).")
    for r in rows:
        screen = f"{r['jammed']} / {r['at_goal']} / {r['other']} of {r['poses']}"
        segs = ", ".join(str(s) for s in r["jam_segments"]) or "–"
        cells = [r["shape"], r["candidate"], r["fingers"], screen, segs, r.get("invariance", "–"),
                 r.get("convergence", "–"), r.get("observability", "–"),
                 str(r.get("why", "–")).replace("|", "/"),
                 r.get("verify_s", "–"), r.get("entry", "–")]
        if basins:
            share = r.get("near_turn")
            edge = f"; {r['edge_births']} more at the grid edge" if r.get("edge_births") else ""
            cells.insert(5, (f"{r['pockets']} ({r['pocket_poses']}), {r['largest_pocket']}; "
                             + ("–" if share is None else f"{share:.0%}") + edge) if "pockets" in r else "–")
        lines.append("| " + " | ".join(str(v) for v in cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the screen (module docstring)."""
    p = argparse.ArgumentParser(prog="python -m scripts.bench.orient", description=__doc__.split("\n\n")[0])
    p.add_argument("--verify", action="store_true", help="also run the verifier on every candidate")
    p.add_argument("--shapes", nargs="*", default=None, help="only these shapes")
    p.add_argument("--basins", action="store_true", help="also run the survival screen on every candidate")
    p.add_argument("--time-limit", type=float, default=math.inf,
                   help="wall-clock seconds per verification (default: none; reached: UNKNOWN)")
    p.add_argument("--poses", type=int, default=ScreenOptions.poses, help="screen poses per candidate")
    p.add_argument("--doc", default=None, help="write the markdown report here")
    p.add_argument("--json", default=None, help="also write the rows as JSON here")
    args = p.parse_args(argv)
    if args.poses < 1 or not args.time_limit > 0:
        p.error("--poses must be >= 1 and --time-limit positive")
    options = ScreenOptions(poses=args.poses)
    rows = run(args.verify, options, args.shapes, args.basins, args.time_limit)
    if args.json:
        atomic_write(Path(args.json), json.dumps(rows, indent=1))
    if args.doc:
        atomic_write(Path(args.doc), report(rows, list(sys.argv[1:] if argv is None else argv), options))
        print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

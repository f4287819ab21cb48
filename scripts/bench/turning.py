"""Benchmark of the turning bound of a box request (issue #13): ``python -m scripts.bench.turning``.

Per library shape, finger radius and box (default ±5 mm × ±5 mm × ±20°):

* **turning bound**: every finger centre that keeps each pose of the box collision-free is at least
  :func:`certifier.planners.startcage.nearest_clear_distance` from the nominal origin (a lower
  bound). When that exceeds the circumradius plus the finger radius, the object turns through every
  orientation at the nominal position without touching a finger of *any* start holding the box, so
  the caged component of the nominal pose (a plan's certified initial set at most) holds every
  orientation or is unbounded: a set containing the box needs a plan funnelling every orientation.
  The turning scale (:func:`certifier.planners.startcage.turning_scale`) is the largest box scale
  at which a finger may still block the turn; the shipped largest set's box scale beside it;
* **ring starts** (``--ring-radii``, for the ``--ring-shapes`` among ``--shapes``): the verifier's
  caged component of the nominal pose (:func:`certifier.verify.plan.start_set`) of N evenly spaced
  fingers at ``--ring-phase`` on circles of the given radii, at each plan resolution of
  ``--ring-intervals``: its box scale, θ range and volume, or why there is none (an escape, an
  unresolved flood).

Every caged set is the verifier's static component, not a certified plan. Writes
``OUT/bench_turning.json`` and the markdown report ``--doc``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from scripts.bench.cagefirst import _commit, _f
from scripts.bench.sets import _write


@dataclass
class Row:
    """One shape's turning bound (mm) and its shipped largest set's box scale."""

    shape: str
    nearest_mm: float
    turn_limit_mm: float
    turning_scale: float
    shipped_scale: float | None
    shipped_theta_deg: list[float] | None
    seconds: float
    #: Ring starts: radius mm, box scale, θ range deg, volume mm²·rad, or the reason there is no cage.
    rings: list[dict] = field(default_factory=list)


def turning_row(name: str, box: tuple[float, float, float], radius: float, theta_step: float,
                shipped: bool = True) -> Row:
    """The turning bound of library shape ``name`` for ``box`` (metres, radians) and fingers of
    ``radius``, with its shipped largest set's box scale (``shipped``)."""
    from certifier.geometry import get_shape
    from certifier.planners.startcage import nearest_clear_distance, turning_scale
    from certifier.uncertainty import max_box_scale

    shape = get_shape(name)
    t0 = time.perf_counter()
    near = nearest_clear_distance(shape, box, radius, theta_step)
    scale = turning_scale(shape, box, radius, theta_step=theta_step)
    seconds = time.perf_counter() - t0
    s_ship, th = None, None
    if shipped:
        from agents.plan_library import largest_plan

        pose_set = largest_plan(name).initial_set
        s_ship = max_box_scale(pose_set, box)
        th = [math.degrees(v) for v in pose_set.theta_range]
    return Row(name, near * 1e3, (shape.circumradius + radius) * 1e3, scale, s_ship, th, seconds)


def ring_starts(name: str, radii_mm: list[float], phase: float, n_fingers: int, radius: float,
                box: tuple[float, float, float], intervals: list[int | None] | None = None) -> list[dict]:
    """The static caged component of ``n_fingers`` evenly spaced fingers at ``phase`` on each circle
    of ``radii_mm``, at each plan resolution of ``intervals`` (``VerifierConfig.plan_theta_intervals``;
    None: the default)."""
    import numpy as np

    from certifier.geometry import get_shape
    from certifier.uncertainty import max_box_scale, set_size
    from certifier.verify.plan import start_set
    from certifier.verify.types import VerifierConfig

    shape = get_shape(name)
    out = []
    angles = phase + 2 * math.pi * np.arange(n_fingers) / n_fingers
    for n in intervals or [None]:
        config = VerifierConfig() if n is None else VerifierConfig(plan_theta_intervals=n)
        for r_mm in radii_mm:
            fingers = r_mm * 1e-3 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
            verdict, pose_set = start_set(shape, fingers, radius, config)
            head = {"radius_mm": r_mm, "intervals": config.plan_theta_intervals}
            if pose_set is None:
                why = "no cage" if verdict is None else f"{verdict.verdict.value}: {verdict.reason}"
                out.append({**head, "scale": None, "reason": why[:160]})
                continue
            size = set_size(pose_set)
            out.append({**head, "scale": max_box_scale(pose_set, box),
                        "theta_deg": [math.degrees(v) for v in size.theta_range],
                        "volume": size.volume * 1e6})
    return out


def report(rows: list[Row], args: argparse.Namespace, commit: str) -> str:
    """The markdown report."""
    hx, hy, ht = args.box_mm_deg
    lines = [
        "# Turning bound: when a box request needs every orientation (issue #13)",
        "",
        f"Written by `python -m scripts.bench.turning {' '.join(args.argv)}` at commit {commit} "
        f"({platform.python_version()}, `nice -n 19`, one process on the shared 2 cores). Box ±{hx:g} mm "
        f"× ±{hy:g} mm × ±{ht:g}°, fingers of radius {args.finger_radius:g} mm.",
        "",
        "A finger centre that keeps every pose of the box collision-free lies outside the union of "
        "the object over the box dilated by the finger radius; 'nearest' is a lower bound on its "
        "distance from the nominal origin (`certifier.planners.startcage.nearest_clear_distance`: "
        f"orientations sampled every {args.theta_step:g}°, a subset of the true region). When it "
        "exceeds 'turn limit' (circumradius + finger radius), the object at the nominal position turns "
        "through every orientation touching no finger, whatever the start: the caged component of the "
        "nominal pose, and so every certified set containing the box, then holds every orientation "
        "(or the start does not cage). 'turning scale': the largest box scale at which a finger may "
        "still block that turn (`turning_scale`, bisected to 0.001; 1: the box itself); a set with a "
        "bounded θ range holds at most that scale of the box. 'shipped': the box scale and θ range "
        "of the shipped largest set (agents/plans/largest/).",
        "",
        "| shape | nearest (mm) | turn limit (mm) | turning scale | box needs every orientation | "
        "shipped box scale | shipped θ range | seconds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        th = "–" if r.shipped_theta_deg is None else (
            "every orientation" if r.shipped_theta_deg[1] - r.shipped_theta_deg[0] >= 359.9
            else f"{r.shipped_theta_deg[0]:.1f}° … {r.shipped_theta_deg[1]:.1f}°")
        lines.append(f"| {r.shape} | {r.nearest_mm:.2f} | {r.turn_limit_mm:.2f} | {r.turning_scale:.3f} | "
                     f"{'yes' if r.nearest_mm > r.turn_limit_mm else 'no'} | {_f(r.shipped_scale, '.3f')} | "
                     f"{th} | {r.seconds:.0f} |")
    if any(r.rings for r in rows):
        lines += ["", "## Ring starts", "",
                  f"{args.ring_fingers} evenly spaced fingers, the first at {args.ring_phase:g}°, on a "
                  "circle of the radius given around the nominal pose: the verifier's caged component of "
                  "the nominal pose with the static fingers (`certifier.verify.plan.start_set`) at the "
                  "plan resolution given ('intervals': `VerifierConfig.plan_theta_intervals`, orientation "
                  "intervals of the initial set; a slice must hold the box over its whole interval, so a "
                  "coarser one holds less of it), its box scale, θ range and volume, or why there is "
                  "none.", "",
                  "| shape | intervals | radius (mm) | box scale | θ range | volume (mm²·rad) | "
                  "no cage because |", "|---|---|---|---|---|---|---|"]
        for r in rows:
            for g in r.rings:
                head = f"| {r.shape} | {g['intervals']} | {g['radius_mm']:g} |"
                if g["scale"] is None:
                    lines.append(f"{head} – | – | – | {g['reason']} |")
                    continue
                lo, hi = g["theta_deg"]
                th = "every orientation" if hi - lo >= 359.9 else f"{lo:.1f}° … {hi:.1f}°"
                lines.append(f"{head} {_f(g['scale'], '.3f')} | {th} | {g['volume']:.4g} | |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark (module docstring)."""
    from certifier.constants import DEFAULTS
    from certifier.geometry.library import shape_names
    from certifier.uncertainty import Uncertainty

    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shapes", nargs="*", default=None, help="library shapes (default: all)")
    p.add_argument("--box", default="5,5,20", help="the box 'X,Y,THETA' (mm, mm, degrees; 5,5,20)")
    p.add_argument("--theta-step", type=float, default=0.25, help="orientation sampling, degrees (0.25)")
    p.add_argument("--no-shipped", action="store_true", help="skip the shipped sets' box scales")
    p.add_argument("--ring-shapes", nargs="*", default=[], help="shapes whose ring starts are checked")
    p.add_argument("--ring-radii", type=float, nargs="*", default=[], help="ring radii, mm")
    p.add_argument("--ring-phase", type=float, default=45.0, help="the first finger's angle, degrees (45)")
    p.add_argument("--ring-fingers", type=int, default=4, help="fingers of the ring starts (4)")
    p.add_argument("--ring-intervals", type=int, nargs="*", default=[],
                   help="plan resolutions (orientation intervals) of the ring starts (the default)")
    p.add_argument("--out", default="out/bench_turning", help="output directory")
    p.add_argument("--doc", default="docs/bench_sets_turning.md", help="markdown report")
    args = p.parse_args(argv)
    args.argv = argv
    if (not args.theta_step > 0 or args.ring_fingers < 2 or any(not r > 0 for r in args.ring_radii)
            or any(n < 1 for n in args.ring_intervals)):
        p.error("--theta-step, --ring-radii and --ring-intervals must be positive, --ring-fingers >= 2")
    try:
        box = Uncertainty.parse(args.box).half_widths
    except ValueError as e:
        p.error(str(e).replace("--uncertainty", "--box"))
    shapes = shape_names() if args.shapes is None else args.shapes
    unknown = [s for s in [*shapes, *args.ring_shapes] if s not in shape_names()]
    if unknown:
        p.error(f"unknown library shapes {unknown}")
    args.box_mm_deg = (box[0] * 1e3, box[1] * 1e3, math.degrees(box[2]))
    args.finger_radius = DEFAULTS.finger_radius * 1e3
    rows = []
    for name in shapes:
        row = turning_row(name, box, DEFAULTS.finger_radius, math.radians(args.theta_step),
                          not args.no_shipped)
        if name in args.ring_shapes:
            row.rings = ring_starts(name, args.ring_radii, math.radians(args.ring_phase), args.ring_fingers,
                                    DEFAULTS.finger_radius, box, args.ring_intervals or None)
        print(f"{name}: {row}", flush=True)
        rows.append(row)
    out, commit = Path(args.out), _commit()
    _write(out / "bench_turning.json", json.dumps({"argv": argv, "commit": commit,
                                                   "rows": [asdict(r) for r in rows]}, indent=1))
    _write(Path(args.doc), report(rows, args, commit))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

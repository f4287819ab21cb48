"""Benchmark of cage-first sets (issue #13): ``python -m scripts.bench.cagefirst``.

Per library shape with 4 fingers and the request ±5 mm × ±5 mm × ±20°:

* **ceiling**: the start-cage search (:func:`certifier.planners.startcage.search_start_cage`,
  seeded with the shipped largest plan's start, then seeded random placements and a coordinate
  search) and the verifier's caged component of the best placement
  (:func:`certifier.verify.plan.start_set`): whether 4 static fingers can cage the whole box at
  all, and the largest box scale found;
* **connection**: the search (:func:`certifier.search.search`) with the shipped largest plan as
  the given plan and the cage-first planner (:class:`certifier.planners.cagefirst.CageFirstPlanner`)
  connecting the start cage to it, no growth: the certified set before (the shipped plan, judged
  by the search) and after, whether it contains the request, and every connection candidate's
  verdict (the condition, the segment, and whether it fell in the connection or the seed's part).

Every set figure is the independent verifier's. Writes ``OUT/bench_cagefirst.json`` (after every
shape) and the markdown report ``--doc``; ``--save DIR`` writes each shape's best certificate when
the cage-first planner's plan is larger than the shipped one.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import subprocess
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from scripts.bench.sets import TARGET_THETA, TARGET_XY, _write, target_figures

#: The library shapes the benchmark runs by default (the hourglass's grown set holds the box already).
SHAPES = ("square", "T", "L", "triangle", "I-beam", "cross", "rectangle", "U")


@dataclass
class SetFigures:
    """A certified (or caged) set's size (mm, degrees, mm²·rad; None: no set)."""

    volume: float | None = None
    theta_lo: float | None = None
    theta_hi: float | None = None
    box_mm: float | None = None
    box_deg: float | None = None
    xy_at_20_mm: float | None = None
    theta_at_5_deg: float | None = None
    contains: bool = False


@dataclass
class Row:
    """One shape's ceiling and connection."""

    shape: str
    cage_scale: float = -1.0
    cage_checks: int = 0
    cage_seconds: float = 0.0
    cage_fingers_mm: list[list[float]] = field(default_factory=list)
    cage_set: SetFigures = field(default_factory=SetFigures)
    cage_reason: str = ""
    before: SetFigures = field(default_factory=SetFigures)
    after: SetFigures = field(default_factory=SetFigures)
    after_planner: str = ""
    connect_seconds: float = 0.0
    candidates: int = 0
    #: Box scale of the start cage the planner found (with its default, smaller budget).
    planner_cage_scale: float | None = None
    attempts: list[dict] = field(default_factory=list)


def figures(pose_set) -> SetFigures:  # noqa: ANN001 - a SlicedPoseSet or None
    """The :class:`SetFigures` of a set."""
    from certifier.uncertainty import Uncertainty, set_size

    size = set_size(pose_set)
    if size is None:
        return SetFigures()
    t = target_figures(pose_set)
    return SetFigures(
        size.volume * 1e6,
        math.degrees(size.theta_range[0]),
        math.degrees(size.theta_range[1]),
        None if size.box is None else size.box[0] * 1e3,
        None if size.box is None else math.degrees(size.box[2]),
        t["xy_at_20_mm"],
        t["theta_at_5_deg"],
        Uncertainty((TARGET_XY, TARGET_XY, TARGET_THETA)).contained_in(pose_set),
    )


def record_outcome(row: Any, res: Any, planner: str, save: str | None) -> None:
    """Fill ``row``'s ``before`` (the shipped largest set, when the search judged it first),
    ``after`` and ``after_planner`` from the search result ``res``; with ``save``, write its
    certificate to ``SAVE/<shape>.json`` when ``planner`` made it."""
    first = res.trials[0] if res.trials else None
    if first is not None and first.size is not None:  # the shipped plan, judged by the search
        from agents.plan_library import largest_plan

        row.before = figures(largest_plan(row.shape).initial_set)
    if res.certificate is not None:
        row.after = figures(res.certificate.initial_set)
        row.after_planner = str(res.certificate.notes.get("planner", ""))
        if save is not None and planner in row.after_planner:
            Path(save).mkdir(parents=True, exist_ok=True)
            res.certificate.to_json(Path(save) / f"{row.shape}.json")


def ceiling(row: Row, starts: int, seed: int, es_restarts: int = 0) -> None:
    """The start-cage search and the verifier's caged component of its best placement."""
    from agents.plan_library import largest_plan
    from certifier.constants import DEFAULTS
    from certifier.geometry import get_shape
    from certifier.planners.startcage import StartCageOptions, search_start_cage
    from certifier.verify.plan import start_set

    shape = get_shape(row.shape)
    initial = largest_plan(row.shape).waypoints[0]
    options = StartCageOptions(random_starts=starts, passes=3, steps=(0.06, 0.03, 0.015, 0.0075),
                               refine_checks=300, seed=seed, es_restarts=es_restarts)
    t0 = time.perf_counter()
    cage = search_start_cage(shape, 4, (TARGET_XY, TARGET_XY, TARGET_THETA), DEFAULTS.finger_radius,
                             options, initial=initial)
    row.cage_seconds = time.perf_counter() - t0
    row.cage_scale, row.cage_checks = cage.scale, cage.checks
    row.cage_fingers_mm = [[round(float(v) * 1e3, 2) for v in f] for f in cage.fingers]
    verdict, pose_set = start_set(shape, cage.fingers, DEFAULTS.finger_radius)
    row.cage_set = figures(pose_set)
    row.cage_reason = "" if verdict is None else verdict.reason


def connect(row: Row, budget: float, save: str | None) -> None:
    """The search with the shipped largest plan and the cage-first planner (no growth)."""
    from agents.plan_library import largest_seed_candidates
    from certifier.geometry import get_shape
    from certifier.planners import CageFirstPlanner, GivenPlans, PlanRequest
    from certifier.search import SearchOptions, search
    from certifier.uncertainty import Uncertainty

    shape = get_shape(row.shape)
    seeds = largest_seed_candidates(shape)
    planner = CageFirstPlanner(seeds)
    req = PlanRequest(n_fingers=4, uncertainty=Uncertainty((TARGET_XY, TARGET_XY, TARGET_THETA)))
    t0 = time.perf_counter()
    res = search(shape, req, [GivenPlans(seeds), planner], SearchOptions(time_budget=budget, grow=False))
    row.connect_seconds = time.perf_counter() - t0
    row.candidates = len(res.trials)
    row.planner_cage_scale = planner.cages[0].scale if planner.cages else None
    record_outcome(row, res, "cagefirst", save)
    keys = ("cagefirst", "pull", "join", "order")
    row.attempts = [
        {"params": {k: v for k, v in a.params.items() if k in keys},
         "connection_segments": a.connection_segments,
         "volume": None if a.volume is None else a.volume * 1e6,
         "failed_segment": a.failed_segment, "where": a.where, "kind": _kind(a.reason),
         "reason": a.reason[:300]}
        for a in planner.log
    ]


def _kind(reason: str) -> str:
    """The failure condition of a summary ('' when certified)."""
    from agents.corpus import failure_kind

    if not reason:
        return ""
    if "limit of" in reason and "reached" in reason:
        return "verification limit"
    if "no exactly collision-free pose found" in reason:
        return "crush unproved"
    inv = reason.split("; convergence")[0]
    if "collision with finger" in inv:
        return "start overlaps the object"
    if "escape" in inv and "UNKNOWN" in inv:
        return "escape boundary reached (UNKNOWN)"
    kind = failure_kind(reason)
    return "escape (REFUTED)" if kind == "escape" else kind


def _f(v: float | None, spec: str = ".2f") -> str:
    return "–" if v is None else format(v, spec)


def _theta(s: SetFigures) -> str:
    return "–" if s.theta_lo is None else f"{s.theta_lo:.1f}° … {s.theta_hi:.1f}°"


def _box(s: SetFigures) -> str:
    return "–" if s.box_mm is None else f"±{s.box_mm:.2f} mm × ±{s.box_deg:.1f}°"


def report(rows: list[Row], args: argparse.Namespace, commit: str, regenerated: str = "") -> str:
    """The markdown report (``regenerated``: the commit that rewrote it from the run's JSON)."""
    again = f"; report rewritten from its JSON by `--report-only` at {regenerated}" if regenerated else ""
    lines = [
        "# Cage-first sets: start cages holding ±5 mm × ±20°, connected to the shipped plans (issue #13)",
        "",
        f"Written by `python -m scripts.bench.cagefirst {' '.join(args.argv)}` at commit {commit} "
        f"({platform.python_version()}, `nice -n 19`, one process on the shared 2 cores{again}). 4 fingers "
        "of radius 5 mm; every set is the independent verifier's.",
        "",
        "## Ceiling: can 4 static fingers cage the whole box?",
        "",
        "The start-cage search (`certifier.planners.startcage.search_start_cage`: fingers on the "
        "boundary of the box's swept object dilated by the finger radius + 0.6 mm, seeded with the "
        f"shipped largest plan's start, then {args.starts} seeded random placements and a coordinate "
        "search on the ring positions; score = the largest box scale s in [0, 1] whose finger boundary "
        "cages the object, by `verify_cage` at 64–256 orientation intervals; then the best ring "
        "placements and the shipped start refined in free coordinates, `refine_start_cage`, 300 cage "
        "checks each: a finger step is kept when it raises the per-finger box clearances and the "
        f"fingers still cage{_es(args)}), then the verifier's caged component of the "
        "best placement at the plan resolution (`certifier.verify.plan.start_set`, the certified "
        "initial set a plan starting there would have at most). 'scale' 1 means the box fits; "
        "'±t @ 20°': the largest ±t × ±t held over ±20°; '±θ @ 5 mm': the largest ±θ held at ±5 mm.",
        "",
        "| shape | scale | contains ±5 mm × ±20° | θ range | inscribed box | ±t @ 20° | ±θ @ 5 mm | "
        "volume mm²·rad | cage checks | seconds |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        c = r.cage_set
        lines.append(
            f"| {r.shape} | {r.cage_scale:.3g} | {'yes' if c.contains else 'no'} | {_theta(c)} | {_box(c)} | "
            f"{_f(c.xy_at_20_mm)} mm | {_f(c.theta_at_5_deg, '.1f')}° | {_f(c.volume, '.4g')} | "
            f"{r.cage_checks} | {r.cage_seconds:.0f} |"
        )
    lines += [
        "",
        "Placements (mm): " + "; ".join(f"{r.shape} {r.cage_fingers_mm}" for r in rows) + ".",
        "",
        "## Connection: the start cage staged onto the shipped largest plan",
        "",
        f"`certifier.search.search` with the shipped largest plan and `CageFirstPlanner` (defaults), "
        f"no growth, budget {args.budget:g} s per shape: before = the shipped set, after = the "
        "search's best certified set.",
        "",
        "| shape | planner's start cage: box scale | before: θ range, box, volume | contains ±5 mm × ±20° "
        "before | after: θ range, box, volume | contains ±5 mm × ±20° after | candidates | seconds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        b, a = r.before, r.after
        better = a.volume is not None and b.volume is not None and a.volume > b.volume * (1 + 1e-9)
        after = f"{_theta(a)}, {_box(a)}, {_f(a.volume, '.4g')}" if better else "the same (nothing larger)"
        lines.append(
            f"| {r.shape} | {_f(r.planner_cage_scale, '.3g')} | {_theta(b)}, {_box(b)}, "
            f"{_f(b.volume, '.4g')} | {'yes' if b.contains else 'no'} | {after}"
            f" | {'yes' if a.contains else 'no'} | {r.candidates} | {r.connect_seconds:.0f} |"
        )
    lines += ["", "Verdicts of the connection candidates (condition, where it failed: count; "
              "'certified' counts every certified candidate, larger than the set so far or not):", ""]
    for r in rows:
        tally = Counter(
            "certified" if at["volume"] is not None
            else f"{_kind(at['reason'])} in the {at['where'] or '?'} part" for at in r.attempts
        )
        joins = Counter(at["params"].get("join") for at in r.attempts)
        text = ", ".join(f"{k}: {v}" for k, v in tally.most_common()) or "no candidate"
        lines.append(f"* **{r.shape}**: {text} (joins tried: {dict(sorted(joins.items()))}).")
        first = next((at for at in r.attempts if at["volume"] is None), None)
        if first is not None:
            lines.append(f"  First failure ({first['params']}): {first['reason']}")
    return "\n".join(lines) + "\n"


def _es(args: argparse.Namespace) -> str:
    """The evolution strategy's part of the ceiling's description ('' without it)."""
    k = getattr(args, "es_restarts", 0)
    if not k:
        return ""
    return (f"; then {k} restart{'s' if k != 1 else ''} of a (1+1) evolution strategy in the 8 free "
            "finger coordinates, `evolve_start_cage`, from the ring search's caging placements, scored "
            "the same way")


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, check=True).stdout.strip()
        return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark (module docstring)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shapes", nargs="*", default=list(SHAPES), help="library shapes (default: the seven)")
    p.add_argument("--starts", type=int, default=96, help="random start placements (default: 96)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start-cage search (default: 0)")
    p.add_argument("--budget", type=float, default=240.0, help="connection search seconds per shape (240)")
    p.add_argument("--es-restarts", type=int, default=0,
                   help="restarts of the start-cage search's free-coordinate evolution strategy (default: 0)")
    p.add_argument("--no-connect", action="store_true", help="only the ceiling")
    p.add_argument("--save", default=None, help="write larger cage-first certificates to this directory")
    p.add_argument("--out", default="out/bench_cagefirst", help="output directory")
    p.add_argument("--doc", default="docs/bench_sets_cagefirst.md", help="markdown report")
    p.add_argument("--report-only", action="store_true",
                   help="rewrite --doc from OUT/bench_cagefirst.json (the run's command and commit in it)")
    args = p.parse_args(argv)
    args.argv = argv
    if args.starts < 1 or not args.budget > 0 or args.es_restarts < 0:
        p.error("--starts must be >= 1, --budget positive and --es-restarts >= 0")
    out = Path(args.out)
    commit = _commit()
    if args.report_only:
        return _report_only(args, out, commit)
    rows: list[Row] = []
    for name in args.shapes:
        row = Row(name)
        ceiling(row, args.starts, args.seed, args.es_restarts)
        print(f"{name}: ceiling scale {row.cage_scale:g}, {row.cage_set}", flush=True)
        if not args.no_connect:
            connect(row, args.budget, args.save)
            print(f"{name}: before {row.before.volume}, after {row.after.volume} ({row.after_planner[:80]})",
                  flush=True)
        rows.append(row)
        run = {"argv": argv, "commit": commit, "rows": [asdict(r) for r in rows]}
        _write(out / "bench_cagefirst.json", json.dumps(run, indent=1))
        _write(Path(args.doc), report(rows, args, commit))
    return 0


def _report_only(args: argparse.Namespace, out: Path, commit: str) -> int:
    """Rewrite the report from a run's JSON; a JSON without its run's command and commit (a list of
    rows, written before they were recorded) is refused unless RUN_ARGV and RUN_COMMIT say them."""
    import os

    data = json.loads((out / "bench_cagefirst.json").read_text())
    if isinstance(data, list):
        run_argv, run_commit = os.environ.get("RUN_ARGV"), os.environ.get("RUN_COMMIT")
        if not run_argv or not run_commit:
            raise SystemExit("bench_cagefirst.json has no run command/commit: set RUN_ARGV and RUN_COMMIT")
        data = {"argv": run_argv.split(), "commit": run_commit, "rows": data}
    rows = []
    for r in data["rows"]:
        sets = {k: SetFigures(**r.pop(k)) for k in ("cage_set", "before", "after")}
        rows.append(Row(**r, **sets))
    run_args = argparse.Namespace(**{**vars(args), "argv": data["argv"]})
    for k, v in _parsed(data["argv"]).items():
        setattr(run_args, k, v)
    _write(Path(args.doc), report(rows, run_args, data["commit"], commit))
    return 0


def _parsed(argv: list[str]) -> dict:
    """The run's --starts and --budget (what the report states)."""
    out: dict = {}
    for flag, key, kind in (("--starts", "starts", int), ("--budget", "budget", float),
                            ("--es-restarts", "es_restarts", int)):
        if flag in argv:
            out[key] = kind(argv[argv.index(flag) + 1])
    return out


if __name__ == "__main__":
    raise SystemExit(main())

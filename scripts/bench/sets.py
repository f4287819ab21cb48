"""Benchmark of the certified-set search (:mod:`certifier.search`): ``python -m scripts.bench.sets``.

Per library shape × finger count: the largest certified initial set the search finds within the
budget (θ range, inscribed box, volume) and the time to the first verified certificate; on seeded
irregular shapes (``irregular:SEED``, :mod:`certifier.geometry.irregular`) the share certified, the
share whose certified set contains the issue's request ``±3 mm × ±3 mm × ±20°``, the set sizes and
the wall-clock time to the first verified certificate, per finger count (``--irregular-fingers 4 6
--escalate`` tries 6 only where 4 certified nothing). Every figure is the independent verifier's
(with certify's adversarial wedge search); cells run in ``--workers`` processes. Writes
``OUT/bench_sets.json`` and the markdown report ``--doc`` (docs/bench_sets.md) for the library
shapes, and ``OUT/bench_sets_irregular.json`` and ``--irregular-doc``
(docs/bench_sets_irregular.md) for the irregular ones, both rewritten after every shape (a
checkpoint: ``--resume`` skips the shapes already done). ``--save DIR`` also writes each cell's
best certificate to ``DIR/SHAPE-N.json`` (the files shipped in ``agents/plans/largest/`` come from
such a run). The search is seeded with the shipped MIP plan of a library shape and, with
``--seed-largest``, also with its shipped largest-set plan (then the search starts from the best set
known and tries to grow it; the report says so). ``--against DIR`` compares two versions of the
search on the irregular shapes (or, without ``--irregular``, on the library ``--shapes``, seeded as
``--seed-largest`` says, without a request): every shape × finger count runs once with the code of the source
tree DIR (e.g. ``git archive`` of main, with a ``COMMIT`` file naming its commit) and once with this
tree's, one after the other in fresh processes, alternating which goes first, and the report
(``--irregular-doc``, e.g. docs/bench_sets_irregular_request.md) puts the two side by side.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from agents.corpus import (  # noqa: F401 - re-exported: the bench's failure classes live with the corpus
    BENCHMARK_REQUEST,
    FAILURE_KINDS,
    failure_kind,
    irregular_failure_kind,
    quantile,
)

#: The conditions this benchmark sorts a library cell's failed candidates into (:func:`bench_failure_kind`).
BENCH_FAILURE_KINDS = ("start", *FAILURE_KINDS)
#: The issue's request for irregular shapes (metres, metres, radians).
IRREGULAR_REQUEST = BENCHMARK_REQUEST
#: The issue's targets for library shapes: ±5 mm translation at ±20° (N = 4), ±5 mm over every
#: orientation (N ≤ 8).
TARGET_XY, TARGET_THETA = 5e-3, math.radians(20.0)
#: Volumes of the shipped 4-finger sets before this search (mm²·rad, issue #13's table).
BEFORE = {
    "square": 12.5,
    "rectangle": 0.38,
    "triangle": 10.2,
    "T": 226,
    "L": 21.7,
    "I-beam": 41.1,
    "hourglass": 122,
    "U": 1.2,
    "cross": 17.4,
}


@dataclass(frozen=True)
class Cell:
    """One search: shape × finger count, its best certified set and timings."""

    shape: str
    n_fingers: int
    certified: bool
    satisfied: bool
    theta_lo_deg: float | None
    theta_hi_deg: float | None
    box_mm: float | None
    box_deg: float | None
    volume: float | None  # mm²·rad
    first_seconds: float | None  # to the first verified certificate
    seconds: float
    trials: int
    planner: str
    reason: str
    #: Against the issue's targets: the largest ±t (mm) contained at ±20°, the largest ±θ (degrees)
    #: contained at ±5 mm, and the largest ±t contained over every orientation (None: none).
    xy_at_20_mm: float | None = None
    theta_at_5_deg: float | None = None
    xy_every_mm: float | None = None
    #: Per failed condition (:func:`failure_kind`), how many of the cell's candidates it refuted.
    failures: dict[str, int] | None = None

    #: Wall-clock seconds from the start of the cell (goal grasps and planning included) to the end
    #: of the first certified verification (None: none certified; absent in older runs).
    first_wall_seconds: float | None = None
    #: The largest ±θ (degrees) contained at ±3 mm (the irregular request's translation).
    theta_at_3_deg: float | None = None
    #: The ray-ring candidates per start clearance (:func:`ray_tally`; None: absent in older runs).
    ray_failures: dict[str, dict[str, int]] | None = None
    #: What the search's climb phase did (its note in :attr:`certifier.search.SearchResult.notes`;
    #: None: no climb phase, or a run of code without one).
    climb: str | None = None


def saved_path(save: str, spec: str, n: int) -> Path:
    """Where ``--save`` puts the certificate of shape ``spec`` with ``n`` fingers."""
    return Path(save) / f"{spec.replace(':', '_')}-{n}.json"


def target_figures(pose_set) -> dict[str, float | None]:  # noqa: ANN001 - a SlicedPoseSet or None
    """The :class:`Cell` target fields of a certified initial set."""
    from certifier.uncertainty import max_rotation_at, max_translation_at

    def mm(v: float | None) -> float | None:
        return None if v is None else v * 1e3

    def deg(v: float | None) -> float | None:
        return None if v is None else math.degrees(v)

    return {
        "xy_at_20_mm": mm(max_translation_at(pose_set, TARGET_THETA)),
        "theta_at_5_deg": deg(max_rotation_at(pose_set, TARGET_XY)),
        "xy_every_mm": mm(max_translation_at(pose_set, math.pi)),
        "theta_at_3_deg": deg(max_rotation_at(pose_set, IRREGULAR_REQUEST[0])),
    }


def run_cell(
    spec: str,
    n: int,
    budget: float,
    request: tuple[float, float, float] | None,
    use_seeds: bool,
    seed_largest: bool = False,
    save: str | None = None,
    growth_share: float | None = None,
    ring_only: bool = False,
    ray_phases: tuple[float | str, ...] = (),
    uncertainty: str | None = None,
    ray_start_clearances: tuple[float, ...] = (),
    ray_holds: tuple[float, ...] = (),
    climb: bool = False,
) -> Cell:
    """Search one shape with ``n`` fingers (in a worker process); optionally save its certificate.

    ``ring_only``: only the ring planner's candidates, no growth; ``ray_phases``: the ring
    planner's ray rings (:class:`certifier.planners.ring.RingOptions`); ``uncertainty``: the
    request of a library cell (``Uncertainty.parse``, e.g. ``'5,5,180'``: every orientation with
    ±5 mm; the search stops at the first certificate that holds it); ``ray_start_clearances``
    (metres; empty: the ring's defaults): where the ray rings start, beyond the circumradius plus
    the finger radius (negative: inside that circle, a cage of fewer orientations); ``ray_holds``: the
    ray rings' holder clearances (metres; :func:`certifier.planners.ring.held_ray_plan`, staged rings).
    ``growth_share`` (None: the search's default) and ``climb``: the search's phases
    (:func:`search_options`)."""
    from agents.plan_library import largest_seed_candidates, seed_candidates
    from certifier.geometry import get_shape
    from certifier.planners import PlanRequest, RingOptions
    from certifier.search import default_planners, search
    from certifier.uncertainty import Uncertainty

    shape = get_shape(spec)
    unc = None if uncertainty is None else Uncertainty.parse(uncertainty)
    if request is not None:
        unc = Uncertainty(request)
    req = PlanRequest(n_fingers=n, uncertainty=unc)
    seeds = seed_candidates(shape) if use_seeds else []
    if seed_largest:
        seeds = largest_seed_candidates(shape) + seeds
    t0 = time.perf_counter()
    options = search_options(budget, growth_share, climb, ring_only)
    ring = None
    if ray_phases:
        ring = RingOptions(ray_phases=tuple(ray_phases), ray_hold_clearances=tuple(ray_holds))
        if ray_start_clearances:
            ring = replace(ring, ray_start_clearances=tuple(ray_start_clearances))
    planners = default_planners(shape, req, seeds, ring)
    if ring_only:
        planners = [p for p in planners if p.name == "ring"]
    res = search(shape, req, planners, options)
    secs = time.perf_counter() - t0
    if save is not None and res.certificate is not None:
        Path(save).mkdir(parents=True, exist_ok=True)
        res.certificate.to_json(saved_path(save, spec, n))
    first, acc, first_wall = None, 0.0, None
    setup = secs - res.seconds  # goal grasps and planner construction before the search's clock
    for t in res.trials:
        acc += t.seconds
        if t.size is not None:
            first, first_wall = acc, setup + t.elapsed
            break
    s = res.best_size
    return Cell(
        spec,
        n,
        res.certified,
        res.certified and res.satisfied,
        None if s is None else math.degrees(s.theta_range[0]),
        None if s is None else math.degrees(s.theta_range[1]),
        None if s is None or s.box is None else s.box[0] * 1e3,
        None if s is None or s.box is None else math.degrees(s.box[2]),
        None if s is None else s.volume * 1e6,
        first,
        secs,
        len(res.trials),
        "" if res.certificate is None else str(res.certificate.notes.get("planner", "")),
        res.reason,
        **target_figures(None if res.certificate is None else res.certificate.initial_set),
        failures=_tally(res.trials),
        first_wall_seconds=first_wall,
        ray_failures=ray_tally(res.trials) or None,
        climb=next((n for n in getattr(res, "notes", ()) if n.startswith("climb")), None),
    )


def search_options(budget: float, growth_share: float | None = None, climb: bool = False,
                   ring_only: bool = False):  # noqa: ANN201 - a certifier.search.SearchOptions (lazy import)
    """The search options of one cell: the budget, the growth's share (None: the search's default), the
    climb on or off; ``ring_only``: neither growth nor climb."""
    from certifier.search import SearchOptions

    shares = {} if growth_share is None else {"growth_share": growth_share}
    return SearchOptions(time_budget=budget, grow=not ring_only, climb=climb and not ring_only, **shares)


def phases_text(args: argparse.Namespace) -> str:
    """How a run's budget is split between the search's phases, for the reports."""
    if getattr(args, "ring_only", False):
        return "no growth, no climb"
    o = search_options(1.0, args.growth_share, getattr(args, "climb", False))
    growth, climb = o.shares()
    return f"{growth:.0%} of it reserved for the growth, " + (
        f"{climb:.0%} for the climb" if o.climb else "no climb")


def bench_failure_kind(reason: str) -> str:
    """:func:`failure_kind`, except that a plan whose first waypoint's fingers collide with the
    object at the nominal pose is ``"start"`` (``failure_kind`` counts it under convergence, the
    corpus's records keep that)."""
    r = reason.lower()
    if r.startswith("invariance") and "nominal pose is in collision" in r.split("; convergence")[0]:
        return "start"
    return failure_kind(reason)


def _tally(trials) -> dict[str, int]:  # noqa: ANN001 - a sequence of certifier.search.Trial
    """Per failure condition, how many trials failed on it (certified trials are not counted)."""
    out: dict[str, int] = {}
    for t in trials:
        if t.size is None:
            k = bench_failure_kind(t.reason)
            out[k] = out.get(k, 0) + 1
    return out


#: A ray ring's start clearance (mm) in its candidate's description (the ring planner's parameters).
_RAY_START = re.compile(r"goal=rays,.*start_clear_mm=([-+0-9.e]+)")


def ray_tally(trials) -> dict[str, dict[str, int]]:  # noqa: ANN001 - a sequence of certifier.search.Trial
    """Per ray-ring start clearance (mm, as the candidates name it): how many ray-ring candidates
    were verified (``candidates``), how many certified (``certified``) and how many failed on each
    condition (:func:`bench_failure_kind`). Other candidates are not counted."""
    out: dict[str, dict[str, int]] = {}
    for t in trials:
        m = _RAY_START.search(t.candidate)
        if m is None:
            continue
        row = out.setdefault(m.group(1), {"candidates": 0, "certified": 0})
        row["candidates"] += 1
        kind = "certified" if t.size is not None else bench_failure_kind(t.reason)
        row[kind] = row.get(kind, 0) + 1
    return out


def ray_section(cells: list[Cell]) -> list[str]:
    """Markdown: per cell with ray-ring candidates, their verdicts per start clearance."""
    rows = [c for c in cells if c.ray_failures]
    if not rows:
        return []
    out = [
        "",
        "## Ray rings by start clearance",
        "",
        "The cell's ray-ring candidates (all phases and contact patterns) per start clearance (mm "
        "beyond the circumradius plus the finger radius): how many the verifier judged, how many it "
        "certified, and the first condition each of the others failed on (as in 'why not' above).",
        "",
        "| shape | N | start mm | candidates | certified | " + " | ".join(BENCH_FAILURE_KINDS) + " |",
        "|---|---|---|---|---|" + "---|" * len(BENCH_FAILURE_KINDS),
    ]
    for c in rows:
        for start in sorted(c.ray_failures, key=float, reverse=True):
            row = c.ray_failures[start]
            out.append(
                f"| {c.shape} | {c.n_fingers} | {start} | {row['candidates']} | {row['certified']} | "
                + " | ".join(str(row.get(k, 0)) for k in BENCH_FAILURE_KINDS) + " |"
            )
    return out


def run_irregular(
    spec: str,
    counts: tuple[int, ...],
    budget: float,
    save: str | None,
    growth_share: float | None,
    escalate: bool,
    climb: bool = False,
) -> list[Cell]:
    """One irregular shape with each finger count in order (with ``escalate``, the next count only
    when the previous one certified nothing)."""
    cells = []
    for n in counts:
        cells.append(run_cell(spec, n, budget, IRREGULAR_REQUEST, False, False, save, growth_share,
                              climb=climb))
        if escalate and cells[-1].certified:
            break
    return cells


def ring_section(shapes: list[str]) -> list[str]:
    """Markdown: per shape, the ring criterion for caging every orientation (geometry only)."""
    from certifier.constants import DEFAULTS
    from certifier.geometry import get_shape
    from certifier.planners.ring import RingOptions, min_width, ring_fingers_needed, ring_gap

    if not shapes:
        return []
    r = DEFAULTS.finger_radius
    start5 = RingOptions().ray_start_clearances[0]  # clears every orientation translated by ±5 mm
    out = [
        "",
        "## Every orientation: the ring criterion",
        "",
        f"N evenly spaced disk fingers (radius {r * 1e3:g} mm) on the circle clearing every orientation "
        "leave gaps narrower than the object's minimum width from N on (`ring_fingers_needed`); "
        "necessary for a convex object, a heuristic for a concave one. The verifier decides. "
        f"A ring {start5 * 1e3:g} mm beyond the circumradius also clears every orientation "
        "translated by ±5 mm (the every-orientation target's box), and needs more fingers.",
        "",
        "| shape | minimum width mm | gap at N = 4 mm | N needed (≤ 8) | N needed with ±5 mm |",
        "|---|---|---|---|---|",
    ]
    for name in shapes:
        shape = get_shape(name)
        need = ring_fingers_needed(shape, r)
        need5 = ring_fingers_needed(shape, r, clearance=start5)
        out.append(
            f"| {name} | {min_width(shape) * 1e3:.1f} | {ring_gap(shape, 4, r) * 1e3:.1f} | "
            f"{'–' if need is None else need} | {'–' if need5 is None else need5} |"
        )
    return out


def _fmt(v: float | None, spec: str = ".2f") -> str:
    return "–" if v is None else format(v, spec)


def report(cells: list[Cell], args: argparse.Namespace) -> str:
    """The markdown report of the library shapes."""
    lines = [
        "# Certified-set search benchmark",
        "",
        f"`python -m scripts.bench.sets {' '.join(a for a in args.argv if a != '--report-only')}` "
        + (
            "(this report rewritten from that run's JSON and saved certificates with `--report-only`) "
            if getattr(args, "report_only", False)
            else ""
        )
        + "on this machine (2 shared cores), "
        f"{args.budget:g} s search budget per cell ("
        + phases_text(args)
        + f"), {args.workers} worker(s). Figures are the independent "
        "verifier's (all three properties CERTIFIED, with certify's 64-pose adversarial wedge search); "
        "θ range and box of the certified initial set, volume in mm²·rad; 'first' is the verification "
        "time until the first certified candidate. 'before' is the shipped 4-finger set's volume "
        "before this search (issue #13)."
        + (
            " Seeded with the shipped largest-set plans (`--seed-largest`): a cell starts from the "
            "best set an earlier search found and tries to grow it, so 'first' is the seed's "
            "verification."
            if args.seed_largest
            else ""
        )
        + (
            " Ring planner only (`--ring-only`): no MIP, no growth."
            if getattr(args, "ring_only", False)
            else ""
        )
        + (
            f" Ray rings at phases {', '.join(getattr(args, 'ray_phases', []))} (degrees; 'auto': the "
            "shape's facet normals and concave-corner bisectors modulo the ring spacing)."
            if getattr(args, "ray_phases", [])
            else ""
        )
        + (
            f" Ray rings start {', '.join(getattr(args, 'ray_start_clearances', []))} mm beyond the "
            "circumradius plus the finger radius (negative: inside that circle)."
            if getattr(args, "ray_start_clearances", [])
            else ""
        )
        + (
            f" Staged ray rings with holders {', '.join(f'{h:g}' for h in getattr(args, 'ray_hold', []))} mm "
            "beyond the start circle (`--ray-hold`: the contact fingers close first while the others hold "
            "the cage, then the holders move onto contacts beside their vertices; "
            "`certifier.planners.ring.held_ray_plan`)."
            if getattr(args, "ray_hold", [])
            else ""
        )
        + (
            f" Library cells request `{args.uncertainty}` (`Uncertainty.parse`; a cell stops at its first "
            "certificate holding it)."
            if getattr(args, "uncertainty", None)
            else ""
        )
        + (
            " 'best plan / why not' of a cell without a certificate starts with the number of its "
            "candidates that failed on each condition: start (the first waypoint's fingers collide "
            "with the object at the nominal pose), escape (the object gets out), crush (REFUTED: "
            "no collision-free pose remains), wedge (UNKNOWN: a reachable part vanishes, a possible "
            "crush), convergence, observability."
        ),
        "",
        "",
        "Targets (issue #13): with N = 4 a box of ±5 mm × ±20° and 10× the 'before' volume; with "
        "N ≤ 8 every orientation with ±5 mm. '±t @ 20°' is the largest ±t × ±t × ±20° box the set "
        "contains, '±θ @ 5 mm' the largest ±5 mm × ±θ box, '±t @ all θ' the largest translation box "
        "held over every orientation ('–': none, not even the nominal position).",
        "",
        "| shape | N | θ range | box | volume | before | × | ±t @ 20° | ±θ @ 5 mm | ±t @ all θ "
        "| first s | total s | trials | best plan / why not |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        theta = (
            "every orientation"
            if c.theta_lo_deg is not None and c.theta_hi_deg - c.theta_lo_deg >= 359.9
            else "–"
            if c.theta_lo_deg is None
            else f"{c.theta_lo_deg:.1f}°..{c.theta_hi_deg:.1f}°"
        )
        box = "–" if c.box_mm is None else f"±{c.box_mm:.2f} mm × ±{c.box_deg:.1f}°"
        before = BEFORE.get(c.shape) if c.n_fingers == 4 else None
        ratio = None if before is None or c.volume is None else c.volume / before
        why = c.planner if c.certified else c.reason[:200].replace("|", "/")
        if not c.certified and c.failures:
            tally = ", ".join(f"{k} {c.failures[k]}" for k in BENCH_FAILURE_KINDS if c.failures.get(k))
            why = f"failed: {tally}. {why}"
        t20 = "–" if c.xy_at_20_mm is None else f"±{c.xy_at_20_mm:.2f} mm"
        th5 = "–" if c.theta_at_5_deg is None else f"±{c.theta_at_5_deg:.1f}°"
        tall = "–" if c.xy_every_mm is None else f"±{c.xy_every_mm:.2f} mm"
        lines.append(
            f"| {c.shape} | {c.n_fingers} | {theta} | {box} | {_fmt(c.volume, '.4g')} | "
            f"{_fmt(before, '.3g')} | {_fmt(ratio, '.3g')} | {t20} | {th5} | {tall} | "
            f"{_fmt(c.first_seconds, '.0f')} | {c.seconds:.0f} | {c.trials} | {why} |"
        )
    lines += ray_section(cells)
    lines += ring_section(sorted({c.shape for c in cells}, key=[c.shape for c in cells].index))
    return "\n".join(lines) + "\n"


def _pct(values: list[float], q: float) -> float | None:
    """The q-quantile (nearest rank) of ``values``, None for none (:func:`agents.corpus.quantile`)."""
    return quantile(values, q)


def _count(by_shape: dict[str, list[Cell]], n: int, certified: bool) -> int:
    """Shapes run with ``n`` fingers (that certified, with ``certified``)."""
    return sum(
        1 for v in by_shape.values() if any(c.n_fingers == n and (c.certified or not certified) for c in v)
    )


def shape_time(cells: list[Cell]) -> float | None:
    """Seconds to the first verified certificate of one shape over its escalating finger counts: the
    full time of the counts that certified nothing plus the certifying count's time to its first."""
    spent = 0.0
    for c in cells:
        if c.certified and c.first_wall_seconds is not None:
            return spent + c.first_wall_seconds
        spent += c.seconds
    return None


def irregular_report(cells: list[Cell], args: argparse.Namespace) -> str:
    """The markdown report of the irregular shapes (docs/bench_sets_irregular.md)."""
    by_shape: dict[str, list[Cell]] = {}
    for c in cells:
        by_shape.setdefault(c.shape, []).append(c)
    for v in by_shape.values():
        v.sort(key=lambda c: c.n_fingers)
    seeds = sorted(by_shape, key=lambda s: int(s.split(":")[1]))
    n = len(seeds)
    counts = sorted({c.n_fingers for c in cells})
    best = {
        s: max((c for c in by_shape[s] if c.certified), key=lambda c: c.volume or 0.0, default=None)
        for s in seeds
    }
    cert = [s for s in seeds if best[s] is not None]
    sat = [s for s in seeds if any(c.satisfied for c in by_shape[s])]
    times = [t for s in seeds if (t := shape_time(by_shape[s])) is not None]
    med, p90 = (statistics.median(times) if times else None), _pct(times, 0.9)
    vols = [best[s].volume for s in cert if best[s].volume is not None]
    spans = [best[s].theta_hi_deg - best[s].theta_lo_deg for s in cert if best[s].theta_lo_deg is not None]
    boxes = [best[s].box_mm for s in cert if best[s].box_mm is not None]
    th3 = [best[s].theta_at_3_deg or 0.0 for s in cert]
    t20 = [best[s].xy_at_20_mm or 0.0 for s in cert]
    share = 100.0 * len(cert) / n if n else 0.0
    cmd = " ".join(a for a in args.argv if a != "--report-only")
    source = getattr(args, "source", None)
    lines = [
        "# Certified-set search benchmark: irregular shapes",
        "",
        source
        or f"`python -m scripts.bench.sets {cmd}`"
        + (
            " (this report rewritten from its checkpoint with `--report-only`)"
            if getattr(args, "report_only", False)
            else ""
        )
        + " on this machine (2 cores shared with other jobs, run "
        f"with `nice -n 19`), {args.budget:g} s search budget per shape and finger count "
        f"({phases_text(args)}), {args.workers} worker(s), finger "
        f"counts {', '.join(map(str, args.irregular_fingers))}"
        + (" (the next count only for a shape the previous one did not certify)" if args.escalate else "")
        + ".",
        "",
        "**Shapes**: `irregular:SEED` from `certifier.geometry.irregular` (seeds "
        f"{seeds[0].split(':')[1] if seeds else '–'}..{seeds[-1].split(':')[1] if seeds else '–'}): "
        "a union of 2–3 overlapping random convex polygons (3–6 vertices each, on random ellipses), "
        "scaled to a diameter drawn uniformly in 3–8 cm, drawn from `numpy.random.default_rng(SEED)` "
        "(the module docstring states every draw). Fingers: disks of radius 5 mm. **Planners**: the "
        "search's defaults (`certifier.search.default_planners`): no given plan; funnels straight "
        "onto the first observable form-closure goal grasp with a verifier-bisected back-off "
        "(`certifier.planners.funnel`); ring cages onto the same goal; the trajectory MIP; then "
        "backward growth of the best certified plan. Every figure is the independent verifier's "
        "(all three properties CERTIFIED, with certify's 64-pose adversarial wedge search).",
        "",
        "## Summary",
        "",
        *(
            [
                f"**{n} of the {args.irregular} requested shapes** were measured (the run was cut at its "
                "checkpoint for the session's CPU time; the issue asks for ≥ 50).",
                "",
            ]
            if n < getattr(args, "irregular", n)
            else []
        ),
        f"* **Certified with N ≤ {max(counts) if counts else '–'}: {len(cert)}/{n} ({share:.0f} %)**"
        + "".join(
            f"; with N = {k}: {_count(by_shape, k, True)}/{_count(by_shape, k, False)} run" for k in counts
        )
        + ". Target ≥ 90 %.",
        f"* **Containing the request ±3 mm × ±3 mm × ±20°: {len(sat)}/{n}**. Target: every certified set.",
        f"* **Time to the first verified certificate** (wall clock from the start of the shape's search, "
        f"goal grasps included, summed over the finger counts tried before): median {_fmt(med, '.0f')} s, "
        f"90th percentile {_fmt(p90, '.0f')} s over the {len(times)} certified shapes. Targets: "
        "median ≤ 30 s, 90th percentile ≤ 120 s.",
        "* **Set sizes** (the largest certified set per shape): volume median "
        f"{_fmt(statistics.median(vols) if vols else None, '.3g')} mm²·rad (range "
        f"{_fmt(min(vols) if vols else None, '.3g')}–{_fmt(max(vols) if vols else None, '.3g')}); "
        f"θ range width median {_fmt(statistics.median(spans) if spans else None, '.1f')}°; inscribed box "
        f"median ±{_fmt(statistics.median(boxes) if boxes else None)} mm; the largest ±θ held at ±3 mm: "
        f"median {_fmt(statistics.median(th3) if th3 else None, '.1f')}° (0 where ±3 mm is not held even "
        "at θ = 0), max "
        f"{_fmt(max(th3) if th3 else None, '.1f')}°; the largest ±t held at ±20°: max "
        f"{_fmt(max(t20) if t20 else None)} mm.",
    ]
    fails: dict[str, int] = {}
    for s in seeds:
        if best[s] is None:
            k = irregular_failure_kind(by_shape[s][-1].reason)
            fails[k] = fails.get(k, 0) + 1
    if fails:
        lines.append(
            "* **Not certified**, by the last finger count's reason: "
            + ", ".join(f"{k}: {v}" for k, v in sorted(fails.items(), key=lambda kv: -kv[1]))
            + "."
        )
    lines += [
        "",
        "## Per shape and finger count",
        "",
        "'first s' is the wall-clock time of that finger count's search to its first certificate; "
        "'±θ @ 3 mm' the largest ±3 mm × ±3 mm × ±θ box in the set, '±t @ 20°' the largest "
        "±t × ±t × ±20° box ('–': none).",
        "",
        "| seed | N | certified | θ range | box | volume | ±θ @ 3 mm | ±t @ 20° | first s | total s | trials "
        "| best plan / why not |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in seeds:
        for c in by_shape[s]:
            theta = "–" if c.theta_lo_deg is None else f"{c.theta_lo_deg:.1f}°..{c.theta_hi_deg:.1f}°"
            box = "–" if c.box_mm is None else f"±{c.box_mm:.2f} mm × ±{c.box_deg:.1f}°"
            th = "–" if c.theta_at_3_deg is None else f"±{c.theta_at_3_deg:.1f}°"
            tt = "–" if c.xy_at_20_mm is None else f"±{c.xy_at_20_mm:.2f} mm"
            why = (c.planner if c.certified else c.reason)[:240].replace("|", "/")
            lines.append(
                f"| {s.split(':')[1]} | {c.n_fingers} | {'yes' if c.certified else 'no'} | {theta} | {box} | "
                f"{_fmt(c.volume, '.3g')} | {th} | {tt} | {_fmt(c.first_wall_seconds, '.0f')} | "
                f"{c.seconds:.0f} | {c.trials} | {why} |"
            )
    return "\n".join(lines) + "\n"


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


#: What a comparison subprocess runs: one cell with the code of its working directory (``run_cell``'s
#: first eight parameters are the same in the baseline; the keywords only those the run was given,
#: so each code otherwise runs its own defaults), printed as one JSON line after ``CELL``.
_CELL_SCRIPT = (
    "import json, sys\n"
    "from dataclasses import asdict\n"
    "from scripts.bench.sets import IRREGULAR_REQUEST, run_cell\n"
    "a = json.loads(sys.argv[1])\n"
    "req = tuple(IRREGULAR_REQUEST) if a['irregular'] else None\n"
    "c = run_cell(a['spec'], a['n'], a['budget'], req, a['seeds'], a['largest'], None, **a['kw'])\n"
    "print('CELL' + json.dumps(asdict(c)), flush=True)\n"
)


def run_cell_in(tree: str, spec: str, n: int, budget: float, growth_share: float | None = None,
                library: tuple[bool, bool] | None = None, climb: bool = False) -> Cell:
    """One cell run in a fresh process with the code of the source tree ``tree`` (its
    ``scripts.bench.sets.run_cell``), so that two versions of the search are measured alike (each
    pays its own imports): an irregular cell (the irregular request, no seeds), or with ``library``
    = (use_seeds, seed_largest) a library cell without a request. ``growth_share`` (None: the
    tree's default) and ``climb=True`` are passed only when given (so a baseline whose ``run_cell``
    has no ``climb`` runs)."""
    import subprocess

    kw: dict[str, object] = {} if growth_share is None else {"growth_share": growth_share}
    if climb:
        kw["climb"] = True
    seeds, largest = library or (False, False)
    arg = json.dumps({"spec": spec, "n": n, "budget": budget, "kw": kw, "irregular": library is None,
                      "seeds": seeds, "largest": largest})
    env = {**os.environ, "PYTHONPATH": str(Path(tree).resolve())}
    done = subprocess.run(
        [sys.executable, "-c", _CELL_SCRIPT, arg],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    rows = [line[4:] for line in done.stdout.splitlines() if line.startswith("CELL")]
    if done.returncode != 0 or not rows:
        raise RuntimeError(f"{tree}: cell {spec} N={n} failed ({done.returncode}): {done.stderr[-2000:]}")
    row = json.loads(rows[-1])
    known = set(Cell.__dataclass_fields__)
    return Cell(**{k: v for k, v in row.items() if k in known})


def tree_commit(tree: str) -> str:
    """The commit of a source tree (``git rev-parse HEAD``, '+changes' when it has uncommitted ones),
    or the first line of its COMMIT file (a ``git archive`` copy), else '?'."""
    import subprocess

    git = subprocess.run(
        ["git", "-C", tree, "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True
    )
    if git.returncode == 0 and (Path(tree) / ".git").exists():
        dirty = subprocess.run(
            ["git", "-C", tree, "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
        ).stdout.strip()
        return git.stdout.strip() + ("+changes" if dirty else "")
    f = Path(tree) / "COMMIT"
    return f.read_text().split()[0][:12] if f.is_file() else "?"


def comparison_cells(args: argparse.Namespace) -> list[tuple[str, int, int]]:
    """The cells of ``--against``, each (shape, finger count, index): the irregular shapes with
    ``--irregular N``, else the library shapes ``--shapes`` × ``--fingers``."""
    if args.irregular:
        return [(f"irregular:{args.irregular_start + k}", n, args.irregular_start + k)
                for k in range(args.irregular) for n in args.irregular_fingers]
    return [(s, n, k) for k, s in enumerate(args.shapes or ()) for n in args.fingers]


def run_comparison(args: argparse.Namespace, out: Path) -> list[dict]:
    """``--against DIR``: every cell (:func:`comparison_cells`) run with the code of DIR (the baseline)
    and with this tree's, one after the other, alternating which goes first (by index + N), one
    process each; checkpointed after every pair (``--resume`` keeps the pairs done). The irregular
    cells write OUT/bench_sets_irregular_compare.json and ``--irregular-doc``, the library cells
    (seeded as ``--no-seeds`` / ``--seed-largest`` say, no request) OUT/bench_sets_compare.json and
    ``--doc``."""
    irregular = bool(args.irregular)
    path = out / ("bench_sets_irregular_compare.json" if irregular else "bench_sets_compare.json")
    doc = Path(args.irregular_doc if irregular else args.doc)
    library = None if irregular else (not args.no_seeds, args.seed_largest)
    rows: list[dict] = json.loads(path.read_text()) if args.resume and path.is_file() else []
    done = {(r["shape"], r["n_fingers"], r["code"]) for r in rows}
    here = str(Path(__file__).resolve().parents[2])
    trees = {"baseline": args.against, "this": here}
    args.commits = {k: tree_commit(v) for k, v in trees.items()}
    for spec, n, index in comparison_cells(args):
        order = ("baseline", "this") if (index + n) % 2 == 0 else ("this", "baseline")
        for code in order:
            if (spec, n, code) in done:
                continue
            cell = run_cell_in(trees[code], spec, n, args.budget, args.growth_share, library,
                               args.climb and code == "this")
            rows.append({"code": code, "order": order.index(code), **asdict(cell)})
            print(
                f"{spec} N={n} {code}: {'certified' if cell.certified else 'not certified'} "
                f"volume={_fmt(cell.volume, '.4g')} first={_fmt(cell.first_wall_seconds, '.0f')} s "
                f"total={cell.seconds:.0f} s",
                flush=True,
            )
            _write(path, json.dumps(rows, indent=1))
        _write(doc, comparison_report(rows, args))
    _write(doc, comparison_report(rows, args))
    print(f"wrote {path} and {doc}")
    return rows


def holds_irregular_request(c: Cell) -> bool:
    """Whether a cell's certified set holds the irregular request ±3 mm × ±3 mm × ±20° (its largest ±θ
    at ±3 mm reaches 20°; for a cell that requested it, :attr:`Cell.satisfied` says so directly)."""
    return c.certified and (c.theta_at_3_deg or 0.0) >= math.degrees(IRREGULAR_REQUEST[2]) - 1e-6


def _stats(cells: list[Cell], library: bool = False) -> dict[str, object]:
    """Summary figures of one code version's cells of one finger count (or best over counts);
    ``library``: 'satisfied' counts the sets holding the irregular request (no request was made)."""
    cert = [c for c in cells if c.certified]
    times = [c.first_wall_seconds for c in cert if c.first_wall_seconds is not None]
    vols = [c.volume for c in cert if c.volume is not None]

    def med(v: list[float]) -> float | None:
        return statistics.median(v) if v else None

    return {
        "n": len(cells),
        "certified": len(cert),
        "satisfied": sum(1 for c in cells if (holds_irregular_request(c) if library else c.satisfied)),
        "volume": med(vols),
        "volume_mean": statistics.fmean(vols) if vols else None,
        "box": med([c.box_mm or 0.0 for c in cert]),
        "span": med([c.theta_hi_deg - c.theta_lo_deg for c in cert if c.theta_lo_deg is not None]),
        "th3": med([c.theta_at_3_deg or 0.0 for c in cert]),
        "th3_max": max((c.theta_at_3_deg or 0.0 for c in cert), default=None),
        "t20_max": max((c.xy_at_20_mm or 0.0 for c in cert), default=None),
        "first": med(times),
        "first_p90": _pct(times, 0.9),
        "trials": med([float(c.trials) for c in cells]),
        "climbed": sum(1 for c in cert if "+climb" in c.planner),
    }


def comparison_report(rows: list[dict], args: argparse.Namespace) -> str:
    """The markdown report of ``--against`` (e.g. docs/bench_sets_irregular_request.md)."""
    cells: dict[tuple[str, int, str], Cell] = {}
    for r in rows:
        known = {k: v for k, v in r.items() if k in Cell.__dataclass_fields__}
        cells[(r["shape"], r["n_fingers"], r["code"])] = Cell(**known)
    library = not bool(getattr(args, "irregular", 1))

    def key(spec: str) -> tuple[int, str]:
        return (int(spec.split(":")[1]), "") if spec.startswith("irregular:") else (-1, spec)

    pairs = sorted(
        {(s, n) for s, n, _ in cells if (s, n, "baseline") in cells and (s, n, "this") in cells},
        key=lambda p: (key(p[0]), p[1]),
    )
    seeds = sorted({s for s, _ in pairs}, key=key)
    counts = sorted({n for _, n in pairs})
    commits = getattr(args, "commits", {})
    cmd = " ".join(args.argv)
    if args.growth_share is None:
        shares = f"each code with its own default phase shares, this code with {phases_text(args)}"
    else:
        shares = f"this code: {phases_text(args)}; the baseline given the same growth share"
    if library:
        title = "library shapes"
        what = ("no request (the largest set found), seeded with the shipped MIP plan"
                + (" and the shipped largest-set plan" if args.seed_largest else "")
                if not args.no_seeds else "no request (the largest set found), no seed plans")
    else:
        title = "irregular shapes with the request ±3 mm × ±20°"
        what = "the request ±3 mm × ±3 mm × ±20° (`--uncertainty 3,3,20`), no seed plans"
    lines = [
        f"# Certified-set search on {title}: baseline against this code",
        "",
        f"`python -m scripts.bench.sets {cmd}` on this machine (2 cores shared with other jobs, run with "
        f"`nice -n 19`): {len(seeds)} shapes × finger counts {', '.join(map(str, counts))}, each cell run "
        f"twice in the same run, once with the baseline code (`{args.against}`, commit "
        f"`{commits.get('baseline', '?')}`) and once with this tree's (commit `{commits.get('this', '?')}`), "
        "one after the other in fresh processes, alternating which goes first; "
        f"{args.budget:g} s search budget per cell ({shares}), {what}. The budget is wall clock, so "
        "the load of the shared machine changes how many candidates a cell verifies: compare the two "
        "codes within this run only. Every figure is the independent verifier's (all three properties "
        "CERTIFIED, with certify's 64-pose adversarial wedge search).",
        "",
        "## Summary",
        "",
        "Per finger count and, last, the better of the counts per shape ('N ≤ max'); 'box' is the inscribed "
        "box's ±translation (0 for a certified set without one), 'θ span' the width of the θ range, "
        "'±θ @ 3 mm' the largest ±θ held with ±3 mm (0 where ±3 mm is not held), '±t @ 20°' the largest "
        "±t held at ±20°; medians over the certified cells; 'first' the wall-clock seconds to the first "
        "verified certificate (goal grasps included).",
        "",
        f"| N | code | certified | {'holding ±3 mm × ±20°' if library else 'containing the request'} | "
        "volume median (mean) mm²·rad | box median | "
        "θ span median | ±θ @ 3 mm median (max) | ±t @ 20° max | first median / p90 s | trials median | "
        "best plan from the climb |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups: list[tuple[str, dict[str, list[Cell]]]] = []
    for n in counts:
        groups.append(
            (str(n), {c: [cells[(s, n, c)] for s, m in pairs if m == n] for c in ("baseline", "this")})
        )
    if len(counts) > 1:
        best: dict[str, list[Cell]] = {}
        for code in ("baseline", "this"):
            best[code] = []
            for s in seeds:
                mine = [cells[(s, n, code)] for n in counts if (s, n) in pairs]
                top = max(mine, key=lambda c: (c.satisfied, c.certified, c.volume or 0.0))
                best[code].append(top)
        groups.append((f"≤ {max(counts)}", best))
    for label, by_code in groups:
        for code in ("baseline", "this"):
            st = _stats(by_code[code], library)
            lines.append(
                f"| {label} | {code} | {st['certified']}/{st['n']} | {st['satisfied']}/{st['n']} | "
                f"{_fmt(st['volume'], '.3g')} ({_fmt(st['volume_mean'], '.3g')}) | ±{_fmt(st['box'])} mm | "
                f"{_fmt(st['span'], '.1f')}° | ±{_fmt(st['th3'], '.1f')}° (±{_fmt(st['th3_max'], '.1f')}°) | "
                f"±{_fmt(st['t20_max'])} mm | {_fmt(st['first'], '.0f')} / {_fmt(st['first_p90'], '.0f')} | "
                f"{_fmt(st['trials'], '.0f')} | {st['climbed']} |"
            )
    wins = {"this": 0, "baseline": 0, "tie": 0}
    for s, n in pairs:
        a, b = cells[(s, n, "baseline")].volume or 0.0, cells[(s, n, "this")].volume or 0.0
        wins["tie" if abs(a - b) <= 1e-9 * max(a, b, 1.0) else "this" if b > a else "baseline"] += 1
    lines += ["", "Failed candidates by the condition the verifier names first (summed over the cells; "
              "'escape' includes an over-approximate reachable set that reaches the escape boundary "
              "without a real escape found, UNKNOWN) and, for the cells without a certificate, why:", ""]
    for code in ("baseline", "this"):
        tally: dict[str, int] = {}
        why: dict[str, int] = {}
        for s_, n in pairs:
            c = cells[(s_, n, code)]
            for k, v in (c.failures or {}).items():
                tally[k] = tally.get(k, 0) + v
            if not c.certified:
                k = irregular_failure_kind(c.reason)
                why[k] = why.get(k, 0) + 1
        lines.append(
            f"* {code}: " + (", ".join(f"{k} {tally[k]}" for k in FAILURE_KINDS if tally.get(k)) or "none")
            + "; not certified: " + (", ".join(f"{k} {v}" for k, v in sorted(why.items())) or "none") + "."
        )
    lines += [
        "",
        f"Larger certified set per cell: this code {wins['this']}, baseline {wins['baseline']}, "
        f"equal {wins['tie']} (of {len(pairs)}).",
        "",
        "## Per shape and finger count",
        "",
        f"| {'shape' if library else 'seed'} | N | volume baseline → this | box baseline → this | "
        "θ range baseline → this | ±θ @ 3 mm → | "
        "first s → | trials → | this code's best plan / why not | this code's climb |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]

    def theta(c: Cell) -> str:
        return "–" if c.theta_lo_deg is None else f"{c.theta_lo_deg:.1f}..{c.theta_hi_deg:.1f}°"

    def box(c: Cell) -> str:
        return "–" if c.box_mm is None else f"±{c.box_mm:.2f} mm × ±{c.box_deg:.1f}°"

    def climbed(c: Cell) -> str:
        return (c.climb or "–").removeprefix("climb: ").replace("|", "/")

    for s, n in pairs:
        a, b = cells[(s, n, "baseline")], cells[(s, n, "this")]
        why = (b.planner if b.certified else b.reason)[:200].replace("|", "/")
        lines.append(
            f"| {s.split(':')[-1]} | {n} | {_fmt(a.volume, '.3g')} → {_fmt(b.volume, '.3g')} | "
            f"{box(a)} → {box(b)} | {theta(a)} → {theta(b)} | "
            f"{_fmt(a.theta_at_3_deg, '.1f')} → {_fmt(b.theta_at_3_deg, '.1f')} | "
            f"{_fmt(a.first_wall_seconds, '.0f')} → {_fmt(b.first_wall_seconds, '.0f')} | "
            f"{a.trials} → {b.trials} | {why} | {climbed(b)} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark (module docstring)."""
    from certifier.geometry import shape_names

    p = argparse.ArgumentParser(prog="python -m scripts.bench.sets", description=__doc__.split("\n\n")[0])
    p.add_argument("--shapes", nargs="*", default=None, help="library shapes (default: all)")
    p.add_argument("--fingers", type=int, nargs="+", default=[4], help="finger counts (default: 4)")
    p.add_argument("--budget", type=float, default=300.0, help="search seconds per cell (default: 300)")
    p.add_argument("--irregular", type=int, default=0, help="number of irregular:SEED shapes (default: 0)")
    p.add_argument("--irregular-start", type=int, default=0, help="first irregular seed (default: 0)")
    p.add_argument(
        "--irregular-fingers", type=int, nargs="+", default=[4], help="N for irregular shapes (default: 4)"
    )
    p.add_argument(
        "--escalate",
        action="store_true",
        help="irregular shapes: run the next --irregular-fingers count only where the previous one "
        "certified nothing",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="irregular shapes: keep the shapes already in OUT/bench_sets_irregular.json (the checkpoint)",
    )
    p.add_argument("--no-seeds", action="store_true", help="do not seed the search with the shipped plans")
    p.add_argument("--seed-largest", action="store_true", help="also seed with the shipped largest-set plans")
    p.add_argument("--save", default=None, help="write each cell's best certificate to this directory")
    p.add_argument(
        "--report-only",
        action="store_true",
        help="run nothing: rewrite --doc from OUT/bench_sets.json (target figures from the --save files); "
        "pass the run's other options again, the report states them",
    )
    p.add_argument(
        "--growth-share", type=float, default=None,
        help="share of the budget reserved for the growth (default: the search's)"
    )
    p.add_argument("--climb", action="store_true",
                   help="add the search's last phase, the volume climb (certifier.planners.climb; with "
                   "--against: this tree's cells only)")
    p.add_argument(
        "--ring-only",
        action="store_true",
        help="library cells: the ring planner's candidates only, no growth"
    )
    p.add_argument(
        "--ray-phases",
        nargs="*",
        default=[],
        help="ray rings of the ring planner: phases in degrees or 'auto' (default: none)",
    )
    p.add_argument(
        "--ray-start-clearances",
        nargs="*",
        default=[],
        help="ray rings: starts in mm beyond the circumradius plus the finger radius, negative inside "
        "it (default: the ring's, 7.5 and 1)",
    )
    p.add_argument(
        "--ray-hold",
        type=float,
        nargs="*",
        default=[],
        help="ray rings: also staged rings whose holders start this many mm beyond the start circle "
        "(default: none)",
    )
    p.add_argument(
        "--uncertainty",
        default=None,
        help="library cells request this set ('X,Y,THETA' mm, mm, degrees, or 'all-orientations'; "
        "'5,5,180': every orientation with ±5 mm); a cell stops at its first certificate holding it",
    )
    p.add_argument(
        "--from-corpus",
        default=None,
        metavar="DIR",
        help="run nothing: write --irregular-doc from the records of a corpus built by "
        "'certgrasp library build --planner search' (its seeds --irregular-start .. + --irregular - 1)",
    )
    p.add_argument(
        "--against",
        default=None,
        metavar="DIR",
        help="irregular shapes (else the library --shapes): run every cell with the code of the source tree "
        "DIR (the baseline, e.g. "
        "a git archive of main) and with this tree's, alternating, one process each; writes "
        "OUT/bench_sets_irregular_compare.json and --irregular-doc as a comparison",
    )
    p.add_argument("--workers", type=int, default=1, help="worker processes (default: 1)")
    p.add_argument("--out", default="out/bench_sets", help="output directory (default: out/bench_sets)")
    p.add_argument(
        "--doc", default="docs/bench_sets.md", help="markdown report (default: docs/bench_sets.md)"
    )
    p.add_argument(
        "--irregular-doc",
        default="docs/bench_sets_irregular.md",
        help="markdown report of the irregular shapes (default: docs/bench_sets_irregular.md)",
    )
    args = p.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    if args.workers < 1 or args.budget <= 0:
        p.error("--workers must be >= 1 and --budget positive")
    try:
        search_options(args.budget, args.growth_share, args.climb)
    except ValueError as exc:
        p.error(f"--growth-share: {exc}")
    try:
        phases = tuple(a if a == "auto" else math.radians(float(a)) for a in args.ray_phases)
    except ValueError:
        p.error(f"--ray-phases takes degrees or 'auto', got {args.ray_phases}")
    try:
        starts = tuple(float(v) * 1e-3 for v in args.ray_start_clearances)
    except ValueError:
        p.error(f"--ray-start-clearances takes millimetres, got {args.ray_start_clearances}")
    if starts and not phases:
        p.error("--ray-start-clearances needs --ray-phases")
    if args.irregular < 0 or args.irregular_start < 0 or min(args.irregular_fingers) < 2:
        p.error("--irregular and --irregular-start must be >= 0, --irregular-fingers at least 2")
    if args.against is not None:
        tree_ok = (Path(args.against) / "scripts" / "bench" / "sets.py").is_file()
        if not (args.irregular or args.shapes) or not tree_ok:
            p.error("--against needs --irregular N or --shapes, and a source tree with scripts/bench/sets.py")
        run_comparison(args, Path(args.out))
        return 0
    if args.from_corpus is not None:
        if not args.irregular:
            p.error("--from-corpus needs --irregular N (the number of seeds to report)")
        return _from_corpus(args)
    if args.report_only:
        return _report_only(args)
    out = Path(args.out)
    shapes = shape_names() if args.shapes is None else args.shapes
    jobs = [
        (s, n, args.budget, None, not args.no_seeds, args.seed_largest, args.save, args.growth_share,
         args.ring_only, phases, args.uncertainty, starts, tuple(h * 1e-3 for h in args.ray_hold),
         args.climb)
        for s in shapes
        for n in args.fingers
    ]
    if jobs or not args.irregular:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            lib = list(pool.map(run_cell, *zip(*jobs, strict=True))) if jobs else []
        for c in lib:
            print(
                f"{c.shape} N={c.n_fingers}: {'certified' if c.certified else 'not certified'} "
                f"volume={_fmt(c.volume, '.4g')} box={_fmt(c.box_mm)} mm {c.seconds:.0f} s",
                flush=True,
            )
        _write(out / "bench_sets.json", json.dumps([asdict(c) for c in lib], indent=1))
        _write(Path(args.doc), report(lib, args))
        print(f"wrote {out / 'bench_sets.json'} and {args.doc}")
    if args.irregular:
        run_irregular_benchmark(args, out)
    return 0


def run_irregular_benchmark(args: argparse.Namespace, out: Path) -> list[Cell]:
    """The irregular shapes, one task per shape, checkpointed: after each shape the JSON
    (OUT/bench_sets_irregular.json) and the report are rewritten, and ``--resume`` skips the shapes
    already in the JSON."""
    from concurrent.futures import as_completed

    from tqdm import tqdm

    path = out / "bench_sets_irregular.json"
    cells = [Cell(**row) for row in json.loads(path.read_text())] if args.resume and path.is_file() else []
    done = {c.shape for c in cells}
    specs = [f"irregular:{args.irregular_start + k}" for k in range(args.irregular)]
    todo = [s for s in specs if s not in done]
    cells = [c for c in cells if c.shape in set(specs)]
    counts = tuple(args.irregular_fingers)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [
            pool.submit(run_irregular, s, counts, args.budget, args.save, args.growth_share, args.escalate,
                        args.climb)
            for s in todo
        ]
        bar = tqdm(as_completed(futures), total=len(futures), desc="irregular shapes", file=sys.stderr)
        for fut in bar:
            new = fut.result()
            cells += new
            bar.write(
                "; ".join(
                    f"{c.shape} N={c.n_fingers}: {'certified' if c.certified else 'not certified'} "
                    f"volume={_fmt(c.volume, '.4g')} first={_fmt(c.first_wall_seconds, '.0f')} s "
                    f"total={c.seconds:.0f} s"
                    for c in new
                )
            )
            _write(path, json.dumps([asdict(c) for c in cells], indent=1))
            _write(Path(args.irregular_doc), irregular_report(cells, args))
    _write(path, json.dumps([asdict(c) for c in cells], indent=1))
    _write(Path(args.irregular_doc), irregular_report(cells, args))
    print(f"wrote {path} and {args.irregular_doc}")
    return cells


def cell_of_record(entry) -> Cell:  # noqa: ANN001 - an agents.corpus.CorpusEntry
    """The :class:`Cell` of one corpus record of the certified-set search (its certificate loaded
    with the checked loader for the plan's name)."""
    rec = entry.record
    search = rec.get("search") or {}
    trials = entry.trials
    st = rec.get("set") or {}
    lo, hi = st.get("theta_range") or (None, None)
    box = st.get("box_half_widths")
    first, acc = None, 0.0
    for t in trials:
        acc += float(t["seconds"])
        if t.get("certified"):
            first = acc
            break
    cert = entry.certificate()
    tally: dict[str, int] = {}
    for t in trials:
        if not t.get("certified"):
            k = failure_kind(str(t.get("reason", "")))
            tally[k] = tally.get(k, 0) + 1
    reason = str(rec["reason"]) if rec["status"] in ("certified", "not_certified") else (
        f"{rec['status']}: {rec['reason']}")
    return Cell(
        entry.shape_spec,
        entry.n_fingers,
        entry.certified,
        entry.certified and bool(search.get("satisfied")),
        None if lo is None else math.degrees(lo),
        None if hi is None else math.degrees(hi),
        None if not box else box[0] * 1e3,
        None if not box else math.degrees(box[2]),
        None if not st else st["volume"] * 1e6,
        first,
        float(search.get("wall_seconds", rec["seconds"])),
        len(trials),
        "" if cert is None else str(cert.notes.get("planner", "")),
        reason,
        xy_at_20_mm=st.get("xy_at_request_theta_mm"),
        theta_at_3_deg=st.get("theta_at_request_xy_deg"),
        failures=tally,
        first_wall_seconds=search.get("first_certificate_seconds"),
    )


def _from_corpus(args: argparse.Namespace) -> int:
    """Write the irregular report from the records of a corpus (``--from-corpus DIR``): seeds
    ``--irregular-start`` .. ``+ --irregular - 1`` of its ``irregular:SEED`` shapes, every finger
    count recorded; nothing is run."""
    from agents import corpus

    root = Path(args.from_corpus)
    wanted = {f"irregular:{args.irregular_start + k}" for k in range(args.irregular)}
    entries = [e for e in corpus.iter_corpus(root) if e.shape_spec in wanted]
    if not entries:
        raise SystemExit(f"{root}: no records of the requested irregular seeds")
    cells = [cell_of_record(e) for e in entries]
    builds = corpus.load_builds(root)
    budgets = sorted({str((e.record.get("budget") or {}).get("time_budget")) for e in entries})
    counts = sorted({e.n_fingers for e in entries})
    runs = "; ".join(
        f"`{b.get('command') or '?'}` at commit `{str((b.get('code') or {}).get('commit') or '?')[:12]}` "
        f"({b.get('started_at', '?')}{', ' + b['note'] if b.get('note') else ''})" for b in builds
    ) or "no build log"
    args.irregular_fingers, args.escalate = counts, len(counts) > 1
    args.source = (
        f"`python -m scripts.bench.sets {' '.join(args.argv)}`: nothing was run for this report; it reads "
        f"the records of the corpus `{root.as_posix()}` (the first {args.irregular} seeds of the "
        f"corpus are this benchmark), built with {runs}. Search budget {', '.join(budgets)} s per shape "
        f"and finger count (the search's default phase shares at the build's commit), finger "
        f"counts {', '.join(map(str, counts))}"
        + (" (a larger count only on shapes a smaller one did not certify, into the same corpus)"
           if len(counts) > 1 else "")
        + "; this machine (2 cores shared with other jobs, builds run with `nice -n 19`). A `timeout` "
        "row is a task stopped at the build's time limit (its certificate, if any, lost)."
    )
    _write(Path(args.irregular_doc), irregular_report(cells, args))
    print(f"wrote {args.irregular_doc} from {len(cells)} records of {root}")
    return 0


def _report_only(args: argparse.Namespace) -> int:
    """Rewrite the report of an earlier run, with the target figures of its saved certificates."""
    from certifier.certificate import Certificate

    out = Path(args.out)
    irr_path = out / "bench_sets_irregular.json"
    if args.irregular and irr_path.is_file():
        cells = [Cell(**row) for row in json.loads(irr_path.read_text())]
        _write(Path(args.irregular_doc), irregular_report(cells, args))
        print(f"wrote {args.irregular_doc}")
    if not (out / "bench_sets.json").is_file() and args.irregular:
        return 0
    rows = json.loads((out / "bench_sets.json").read_text())
    cells = []
    for row in rows:
        c = Cell(**row)
        path = None if args.save is None else saved_path(args.save, c.shape, c.n_fingers)
        if path is not None and path.is_file():
            c = replace(c, **target_figures(Certificate.from_json(path).initial_set))
        cells.append(c)
    lib = [c for c in cells if not c.shape.startswith("irregular:")]
    _write(Path(args.doc), report(lib, args))
    print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark of the volume climb (issue #13): ``python -m scripts.bench.climb``.

Per library shape with 4 fingers:

* **climb**: the search (:func:`certifier.search.search`) with the shipped largest plan as the seed
  of :class:`certifier.planners.climb.VolumeClimbPlanner` (its defaults), no growth, no request
  (maximise the volume): the certified set before (the shipped plan, judged by the search) and
  after, × the issue's table, the walks (length, prefix certified, volume) and every prefix
  candidate's verdict;
* **box objective** (``--objective box``): the same search with the climb raising the box scale
  instead (``ClimbOptions(objective="box")``, box ``--box``, default ±5 mm × ±5 mm × ±20°): the
  largest scale s with s·box inside the set, ties broken by the volume. "After" is the climb's best
  plan by that score (:attr:`VolumeClimbPlanner.best`), verified once more by a search of that plan
  alone (which makes its certificate); with ``--rejudge N`` the first N candidates left UNKNOWN
  because their reachable set reached the escape boundary are verified again with each override
  of ``--rejudge-set`` (``VerifierConfig`` fields, default ``escape_margin=0.05``: a larger escape
  region), to see what bounds those verdicts;
* **static ceiling** (``--ceiling``): the static walk alone (:func:`certifier.planners.climb.static_walk`
  without the robustness key, steps 3, 1.5, 0.75 mm, up to ``--ceiling-moves`` moves) from the
  shipped start and, with ``--ceiling-cage``, from the cage-first start cage of the box scale
  search: the largest caged component of the nominal pose found for 4 static fingers
  (:func:`certifier.verify.plan.start_set`). A plan's certified set is contained in its start's
  caged component, so this bounds what a plan from these starts can certify; it is a local
  search, not a proof of the maximum.

Every set figure is the independent verifier's. Writes ``OUT/bench_climb.json`` (after every
shape) and the markdown report ``--doc``; ``--save DIR`` writes each shape's certificate when the
climb's plan is larger than the shipped one.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from scripts.bench.cagefirst import SetFigures, _box, _commit, _f, _kind, _theta, record_outcome
from scripts.bench.sets import BEFORE, _write

if TYPE_CHECKING:
    from certifier.planners.climb import ClimbOptions

#: The failure kind (:func:`scripts.bench.cagefirst._kind`) of an UNKNOWN at the escape boundary.
ESCAPE_BOUNDARY = "escape boundary reached (UNKNOWN)"
#: The library shapes the benchmark runs by default.
SHAPES = ("L",)


@dataclass
class Row:
    """One shape's climb and static ceiling."""

    shape: str
    before: SetFigures = field(default_factory=SetFigures)
    after: SetFigures = field(default_factory=SetFigures)
    after_planner: str = ""
    seconds: float = 0.0
    candidates: int = 0
    #: (walk length, prefix certified, certified volume mm²·rad) per walk.
    walks: list[list[float]] = field(default_factory=list)
    attempts: list[dict] = field(default_factory=list)
    #: Static ceiling: (start, volume mm²·rad, moves, seconds, fingers mm) per start.
    ceiling: list[dict] = field(default_factory=list)
    #: Box objective: the box scale of the set before and after (-1: not even the nominal pose).
    before_scale: float | None = None
    after_scale: float | None = None
    #: Escape-boundary UNKNOWNs verified again with a verifier override.
    rejudged: list[dict] = field(default_factory=list)
    #: The command, commit, climb options and budget of the run that made this row (``--append``).
    command: str = ""
    commit: str = ""
    options: str = ""
    budget: float = 0.0

    @classmethod
    def from_dict(cls, d: dict) -> Row:
        """A row as written to ``bench_climb.json``."""
        return cls(**{**d, "before": SetFigures(**d["before"]), "after": SetFigures(**d["after"])})


class Recording:
    """A planner that passes another's candidates through and keeps every (candidate, verdict)."""

    name = "climb"

    def __init__(self, inner: Any) -> None:
        """``inner``: the planner recorded (its ``deadline`` and ``notes`` are passed through)."""
        self.inner = inner
        self.judged: list[tuple[Any, Any]] = []

    @property
    def deadline(self) -> float | None:
        """The inner planner's deadline (set by the search)."""
        return self.inner.deadline

    @deadline.setter
    def deadline(self, value: float | None) -> None:
        self.inner.deadline = value

    @property
    def notes(self) -> list[str]:
        """The inner planner's notes."""
        return self.inner.notes

    def propose(self, shape: Any, request: Any) -> Iterator[Any]:
        """The inner planner's candidates, each verdict recorded and sent on."""
        gen = self.inner.propose(shape, request)
        try:
            cand = next(gen)
            while True:
                res = yield cand
                self.judged.append((cand, res))
                cand = gen.send(res)
        except StopIteration:
            return


def climb(row: Row, budget: float, save: str | None, options: ClimbOptions | None = None,
          rejudge: int = 0, overrides: tuple[tuple[str, float], ...] = ()) -> None:
    """The search with the shipped largest plan as the climb's seed (no growth, no request); with
    the box objective, "after" is the climb's best plan by its score; ``rejudge`` escape-boundary
    UNKNOWNs verified again with each of the verifier ``overrides`` (field, value)."""
    from agents.plan_library import largest_plan, largest_seed_candidates
    from certifier.geometry import get_shape
    from certifier.planners import GivenPlans, PlanRequest
    from certifier.planners.climb import ClimbOptions, VolumeClimbPlanner, set_score
    from certifier.search import SearchOptions, search

    options = options or ClimbOptions()
    shape = get_shape(row.shape)
    planner = VolumeClimbPlanner(largest_seed_candidates(shape), options)
    recording = Recording(planner)
    t0 = time.perf_counter()
    res = search(shape, PlanRequest(n_fingers=4), [recording],
                 SearchOptions(time_budget=budget, grow=False, max_candidates=400), progress=True)
    row.seconds = time.perf_counter() - t0
    row.candidates = len(res.trials)
    record_outcome(row, res, "climb", save)
    if options.objective == "box":
        row.before_scale = _scale(set_score(largest_plan(row.shape).initial_set, options))
        row.after_scale = row.before_scale
        best = planner.best
        if best is not None and "climb" in best[0].planner:  # a climbed plan beat the seed
            again = search(shape, PlanRequest(n_fingers=4), [GivenPlans([best[0]])],
                           SearchOptions(grow=False), progress=True)
            if again.certificate is None or not again.certified:
                raise SystemExit(f"{row.shape}: the climb's best plan did not certify again")
            record_outcome(row, again, "climb", save)
            row.after_scale = _scale(set_score(again.certificate.initial_set, options))
    radius = PlanRequest(n_fingers=4).finger_radius
    row.rejudged = _rejudge(shape, radius, recording.judged, rejudge, overrides)
    row.walks = [[k, lo, vol * 1e6] for k, lo, vol in planner.rounds]
    row.attempts = [{"round": rnd, "k": k, "volume": None if vol is None else vol * 1e6,
                     "kind": _kind(why), "reason": why[:300]} for rnd, k, vol, why in planner.log]


def _scale(score: tuple[float, ...] | None) -> float | None:
    return None if score is None else score[0]


def _rejudge(shape: Any, radius: float, judged: list[tuple[Any, Any]], count: int,
             overrides: tuple[tuple[str, float], ...]) -> list[dict]:
    """The first ``count`` candidates UNKNOWN at the escape boundary, verified with each override
    (field, value) of the candidate's own configuration (the search's candidate limit)."""
    from dataclasses import replace

    from certifier.search import SearchOptions
    from certifier.verify.plan import verify_plan

    out: list[dict] = []
    opts = SearchOptions()
    unknown = [(c, r) for c, r in judged if r is not None and not r.is_certified
               and _kind(r.failure_summary()) == ESCAPE_BOUNDARY][:count]
    for j, (cand, res) in enumerate(unknown):
        for name, value in overrides:
            config = replace(cand.verifier or opts.judge_config(), **{name: value})
            t0 = time.perf_counter()
            again = verify_plan(shape, cand.waypoints, radius, config=config,
                                limit=opts.candidate_limit(opts.candidate_seconds))
            why = "certified" if again.is_certified else again.failure_summary()
            out.append({"candidate": j, "plan": cand.describe()[-160:], "override": f"{name}={value:g}",
                        "seconds": time.perf_counter() - t0, "before": res.failure_summary()[:300],
                        "kind": "certified" if again.is_certified else _kind(why), "after": why[:300]})
            print(f"  rejudged candidate {j} with {name}={value:g}: {out[-1]['kind']}", flush=True)
    return out


def ceiling(row: Row, moves: int, with_cage: bool, random_starts: int = 0, seed: int = 0) -> None:
    """The static walk without the robustness key from the shipped start (and the start cage, and
    the best of ``random_starts`` seeded random placements)."""
    import numpy as np

    from agents.plan_library import largest_plan
    from certifier.constants import DEFAULTS
    from certifier.geometry import get_shape
    from certifier.planners.climb import ClimbOptions, static_walk
    from certifier.verify.types import VerifierConfig

    shape = get_shape(row.shape)
    cert = largest_plan(row.shape)
    config = cert.verifier_config() or VerifierConfig()
    starts = [("shipped start", np.asarray(cert.waypoints[0], dtype=float))]
    if with_cage:
        from certifier.planners.startcage import StartCageOptions, search_start_cage
        from scripts.bench.sets import TARGET_THETA, TARGET_XY

        cage = search_start_cage(shape, 4, (TARGET_XY, TARGET_XY, TARGET_THETA), DEFAULTS.finger_radius,
                                 StartCageOptions(), initial=starts[0][1])
        if cage.scale >= 0:
            starts.append((f"start cage (box scale {cage.scale:.3g})", cage.fingers))
    if random_starts:
        starts.append(_best_random(shape, cert.finger_radius, config, random_starts, seed))
    opts = ClimbOptions(robust_margin=None, max_walk=moves)
    for name, start in starts:
        t0 = time.perf_counter()
        walk = static_walk(shape, start, cert.finger_radius, config, opts)
        row.ceiling.append({"start": name, "start_volume": walk.volumes[0] * 1e6,
                            "volume": walk.volumes[-1] * 1e6, "moves": len(walk.moves),
                            "seconds": time.perf_counter() - t0,
                            "fingers_mm": np.round(walk.placements[-1] * 1e3, 2).tolist()})


def _best_random(shape, radius: float, config, count: int, seed: int):  # noqa: ANN001, ANN202
    """('best of K random placements', fingers): ``count`` seeded placements of 4 fingers evenly
    spaced (jittered, random phase) on the finger boundary of the ±5 mm × ±20° box scaled by a random
    s in [0, 1.2], the one whose static caged component is largest."""
    import numpy as np

    from certifier.planners.climb import static_volume
    from certifier.planners.startcage import finger_boundary, place, spread_positions
    from scripts.bench.sets import TARGET_THETA, TARGET_XY

    rng = np.random.default_rng(seed)
    best, best_v = None, -1.0
    for _ in range(count):
        s = float(rng.uniform(0.0, 1.2))
        ring = finger_boundary(shape, (s * TARGET_XY, s * TARGET_XY, s * TARGET_THETA), radius)
        f = place(ring, spread_positions(rng, 4))
        v = static_volume(shape, f, radius, config)
        if v is not None and v > best_v:
            best, best_v = f, v
    if best is None:
        raise SystemExit(f"none of the {count} random placements cages the object")
    return (f"best of {count} random placements (seed {seed})", best)


def report(rows: list[Row], args: argparse.Namespace, commit: str) -> str:
    """The markdown report."""
    static = getattr(args, "no_climb", False)
    box = getattr(args, "objective", "volume") == "box"
    title = ("# Static 4-finger ceilings of the volume climb (issue #13)" if static
             else "# Box climb: certified sets climbed toward a box, one finger move at a time (issue #13)"
             if box else "# Volume climb: certified sets grown one finger move at a time (issue #13)")
    commands = {r.command for r in rows if r.command}
    written = (f"`python -m scripts.bench.climb {' '.join(args.argv)}` at commit {commit}"
               if len(commands) <= 1 else "`python -m scripts.bench.climb`, one run per shape "
               "(commands and commits below the table, later runs with `--append`)")
    lines = [
        title,
        "",
        f"Written by {written} "
        f"({platform.python_version()}, `nice -n 19`, one process on the shared 2 cores). 4 fingers of "
        + ("radius 5 mm; every volume is the verifier's caged component of the nominal pose with static "
           "fingers (`certifier.verify.plan.start_set`), not a certified plan." if static else
           "radius 5 mm; every set is the independent verifier's (all three properties CERTIFIED, with "
           "the search's 64-pose wedge search)."),
    ]
    if not getattr(args, "no_climb", False):
        lines += _box_section(rows, args) if box else _climb_section(rows, args)
        if any(r.rejudged for r in rows):
            lines += _rejudge_section(rows)
    if any(r.ceiling for r in rows):
        lines += _ceiling_section(rows, args)
    return "\n".join(lines) + "\n"


def _climb_section(rows: list[Row], args: argparse.Namespace) -> list[str]:
    lines = [
        "",
        "The planner (`certifier.planners.climb.VolumeClimbPlanner`, defaults): from the shipped largest "
        "plan's start, a static hill climb moves one finger at a time by 3, 1.5 or 0.75 mm in one of 8 "
        "directions, keeping the move that most raises (robust, volume): the volume of the nominal "
        "pose's caged component with the static fingers, and whether that component stays bounded "
        "with every finger eroded by 0.55 mm (the verifier's motion windows erode the fingers by half "
        "their motion). The walk is run backwards as a plan prefix (the finger moved last closes "
        "first), its length bisected by the verifier; a failing prefix is also tried with each finger "
        "straight back on its own (3 orders). The largest certified prefix seeds the next walk (3 "
        "rounds, one more walk without a failed first move); then single moves are judged one at a "
        "time (the 4 best-ranked per step size, 20 kept at most). "
        f"Search budget {args.budget:g} s per shape, no growth.",
        "",
        "| shape | before: θ range, box, volume (× table) | after: θ range, box, volume (× table) | "
        "candidates | seconds |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        b, a = r.before, r.after
        table = BEFORE.get(r.shape)
        better = a.volume is not None and b.volume is not None and a.volume > b.volume * (1 + 1e-9)
        after = f"{_theta(a)}, {_box(a)}, {_f(a.volume, '.4g')}{_times(a.volume, table)}" if better \
            else "the same (nothing larger)"
        before = f"{_theta(b)}, {_box(b)}, {_f(b.volume, '.4g')}{_times(b.volume, table)}"
        lines.append(f"| {r.shape} | {before} | {after} | {r.candidates} | {r.seconds:.0f} |")
    lines += ["", "Walks (moves in the walk, prefix certified (0: none), certified volume mm²·rad after it) "
              "and the verdicts of the prefix candidates (condition: count):", ""]
    for r in rows:
        walks = "; ".join(f"{int(k)} moves, prefix {int(lo)}, {v:.4g}" for k, lo, v in r.walks) or "none"
        tally = Counter("certified" if at["volume"] is not None else at["kind"] for at in r.attempts)
        lines.append(f"* **{r.shape}**: walks: {walks}. Candidates: "
                     + (", ".join(f"{k}: {v}" for k, v in tally.most_common()) or "none") + ".")
        if r.after_planner:
            lines.append(f"  Best plan: `{r.after_planner}`.")
    return lines


def _box_section(rows: list[Row], args: argparse.Namespace) -> list[str]:
    hx, hy, ht = args.box_mm_deg
    lines = [
        "",
        "The planner (`certifier.planners.climb.VolumeClimbPlanner` with the box objective, each row's "
        "options below, otherwise its defaults) walks and judges as the volume climb "
        "(docs/bench_sets_climb.md) but "
        f"raises the *box scale*: the largest s such that the set contains s·(±{hx:g} mm × ±{hy:g} mm × "
        f"±{ht:g}°) (`certifier.uncertainty.max_box_scale`, bisected to 0.001 on [0, 4]; s ≥ 1: the box "
        "is held), ties broken by the volume. A move or plan counts only when its score beats the "
        "current one; the verifier judges every candidate, and \"after\" is the climb's best certified "
        "plan by that score, verified once more on its own. "
        "No growth. ±xy at ±20°: the largest translation "
        "half-width held over the whole θ range (`max_translation_at`; –: not even the nominal "
        "position over that range).",
        "",
        "| shape | box scale before → after | ±xy at ±20° before → after (mm) | volume before → after "
        "(mm²·rad) | θ range after | box after | candidates | seconds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        b, a = r.before, r.after
        changed = r.after_scale is not None and r.before_scale is not None and r.after_scale > r.before_scale
        a = a if changed else b
        lines.append(f"| {r.shape} | {_f(r.before_scale, '.3f')} → {_f(r.after_scale, '.3f')} | "
                     f"{_f(b.xy_at_20_mm)} → {_f(a.xy_at_20_mm)} | "
                     f"{_f(b.volume, '.4g')} → {_f(a.volume, '.4g')} | {_theta(a)} | {_box(a)} | "
                     f"{r.candidates} | {r.seconds:.0f} |")
    lines += ["", "Walks (moves in the walk, prefix certified (0: none), certified volume mm²·rad after it) "
              "and the verdicts of the climb's candidates (condition: count; \"certified\" counts every "
              "certified candidate, kept or not):", ""]
    for r in rows:
        lines.append(f"* **{r.shape}**: `{r.options}`, search budget {r.budget:g} s"
                     + (f"; `python -m scripts.bench.climb {r.command}` at commit {r.commit}" if r.command
                        else "") + ".")
        walks = "; ".join(f"{int(k)} moves, prefix {int(lo)}, {v:.4g}" for k, lo, v in r.walks) or "none"
        tally = Counter("certified" if at["volume"] is not None else at["kind"] for at in r.attempts)
        lines.append(f"  Walks: {walks}. Candidates: "
                     + (", ".join(f"{k}: {v}" for k, v in tally.most_common()) or "none") + ".")
        if r.after_planner and r.after_scale is not None and r.before_scale is not None \
                and r.after_scale > r.before_scale:
            lines.append(f"  Best plan: `{r.after_planner}`.")
    return lines


def _options_text(args: argparse.Namespace) -> str:
    """The benchmark's ClimbOptions as the fields it sets (the box in mm and degrees)."""
    parts = [f"objective=\"{args.objective}\""]
    if args.objective == "box":
        parts.append("box=(" + ", ".join(f"{v:g}" for v in args.box_mm_deg) + ") mm, mm, °")
    if args.steps is not None:
        parts.append("steps=(" + ", ".join(f"{v:g}" for v in args.steps) + ") mm")
    if args.max_volume_ratio is not None:
        parts.append(f"max_volume_ratio={args.max_volume_ratio:g}")
    if getattr(args, "motion_step", None) is not None:
        parts.append(f"motion_step={args.motion_step:g} mm")
    if getattr(args, "joint_moves", False):
        parts.append("joint_moves=True")
    if getattr(args, "max_theta", None) is not None:
        parts.append(f"max_theta={args.max_theta:g}°")
    return "ClimbOptions(" + ", ".join(parts) + ")"


def _rejudge_section(rows: list[Row]) -> list[str]:
    lines = ["", "## Escape-boundary UNKNOWNs with a larger escape region", "",
             "Candidates the verifier left UNKNOWN because the over-approximate reachable set reached "
             "the escape boundary (the first ones, in the order proposed), verified again with one "
             "`VerifierConfig` field changed (`escape_margin`: the escape box's distance beyond every "
             "finger's reach, 0.01 m in the search; `motion_step`: the largest finger motion in one "
             "motion window, 1 mm).", "",
             "What bounds the region (`certifier.verify.cage.workspace`, `SliceSpace.escapes`): the free "
             "space is built inside the square of half-width reach + `escape_margin` around the mean of "
             "every waypoint's fingers, reach = the largest finger distance from that centre + the "
             "shape's circumradius + the finger radius, and a component escapes when it touches the "
             "square's edge. A pose there is farther than reach from the centre, so the object touches "
             "no finger at any instant of the plan and can translate away: the component is unbounded "
             "in the over-approximation whatever the margin. A larger region only adds free space to "
             "flood; it cannot turn these UNKNOWNs into CERTIFIED. They come from the over-approximation "
             "(each finger eroded by half its motion in a window) together with the refuter finding no "
             "real escape from the nominal pose; `motion_step` is the resolution that shrinks that "
             "erosion (sound: a finer window only tightens the over-approximation).", "",
             "| shape | candidate | override | verdict again | seconds | reason again |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        for j in r.rejudged:
            lines.append(f"| {r.shape} | {j['candidate']} | `{j['override']}` | {j['kind']} | "
                         f"{j['seconds']:.0f} | {j['after'][:200]} |")
    return lines


def _ceiling_section(rows: list[Row], args: argparse.Namespace) -> list[str]:
    lines = ["", "## Static ceiling", "",
             "The static walk alone, without the robustness key (volume only, steps 3, 1.5, "
             f"0.75 mm, at most {args.ceiling_moves} moves): the largest caged component of the nominal "
             "pose found for 4 static fingers. A plan's certified set lies in its start's caged "
             "component; this is a local search from the starts named, not a proof of the maximum.",
             "", "| shape | start | its caged volume | walk's caged volume (× table) | moves | "
             "seconds | fingers (mm) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        for c in r.ceiling:
            lines.append(f"| {r.shape} | {c['start']} | {c['start_volume']:.4g} | {c['volume']:.4g}"
                         f"{_times(c['volume'], BEFORE.get(r.shape))} | {c['moves']} | "
                         f"{c['seconds']:.0f} | {c['fingers_mm']} |")
    return lines


def _times(volume: float | None, table: float | None) -> str:
    return "" if volume is None or not table else f" ({volume / table:.1f}×)"


def _options(p: argparse.ArgumentParser, args: argparse.Namespace) -> ClimbOptions:
    """The climb's options from ``--objective`` and ``--box`` (also sets ``args.box_mm_deg``)."""
    from certifier.planners.climb import ClimbOptions
    from certifier.uncertainty import Uncertainty

    try:
        box = Uncertainty.parse(args.box)
    except ValueError as e:
        p.error(str(e).replace("--uncertainty", "--box"))
    hx, hy, ht = box.half_widths
    args.box_mm_deg = (hx * 1e3, hy * 1e3, math.degrees(ht))
    kw: dict[str, Any] = {"max_volume_ratio": args.max_volume_ratio,
                          "max_theta": None if args.max_theta is None else math.radians(args.max_theta),
                          "joint_moves": args.joint_moves,
                          "motion_step": None if args.motion_step is None else args.motion_step * 1e-3}
    if args.steps is not None:
        kw["steps"] = tuple(v * 1e-3 for v in args.steps)
    if args.objective == "box":
        kw.update(objective="box", box=box.half_widths)
    try:
        return ClimbOptions(**kw)
    except ValueError as e:
        p.error(str(e))


def _overrides(p: argparse.ArgumentParser, items: list[str]) -> tuple[tuple[str, float], ...]:
    """``FIELD=VALUE`` items as (field, value), each checked by building the VerifierConfig."""
    from dataclasses import fields, replace

    from certifier.verify.types import VerifierConfig

    names = {f.name for f in fields(VerifierConfig)}
    out = []
    for item in items:
        name, _, text = item.partition("=")
        try:
            value = float(text)
            if name not in names:
                raise ValueError(f"no VerifierConfig field {name!r}")
            replace(VerifierConfig(), **{name: value})
        except (ValueError, TypeError) as e:
            p.error(f"--rejudge-set {item!r}: {e}")
        out.append((name, value))
    return tuple(out)


def _kept_rows(p: argparse.ArgumentParser, path: Path, shapes: list[str]) -> list[Row]:
    """The rows of ``path`` for shapes not run again; a row without its command (written before
    ``--append`` existed) gets the file's command and commit, its options and budget from them."""
    data = json.loads(path.read_text())
    rows = []
    for d in data["rows"]:
        if d["shape"] in shapes:
            continue
        row = Row.from_dict(d)
        if not row.command:
            old = p.parse_args(data["argv"])
            _options(p, old)
            row.command, row.commit = " ".join(data["argv"]), data["commit"]
            row.options, row.budget = _options_text(old), old.budget
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark (module docstring)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shapes", nargs="*", default=list(SHAPES), help="library shapes (default: L)")
    p.add_argument("--budget", type=float, default=1800.0, help="search seconds per shape (1800)")
    p.add_argument("--no-climb", action="store_true", help="only the static ceiling")
    p.add_argument("--ceiling", action="store_true", help="also the static ceiling")
    p.add_argument("--ceiling-moves", type=int, default=40, help="moves of the ceiling's walk (40)")
    p.add_argument("--ceiling-cage", action="store_true", help="the ceiling also from the start cage")
    p.add_argument("--ceiling-random", type=int, default=0,
                   help="the ceiling also from the best of this many seeded random placements (0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random placements (0)")
    p.add_argument("--objective", choices=("volume", "box"), default="volume",
                   help="what the climb raises (volume)")
    p.add_argument("--box", default="5,5,20",
                   help="the box objective's box 'X,Y,THETA' (mm, mm, degrees; 5,5,20)")
    p.add_argument("--steps", type=float, nargs="+", default=None,
                   help="the climb's finger steps, mm, largest first (ClimbOptions' 3 1.5 0.75)")
    p.add_argument("--max-volume-ratio", type=float, default=None,
                   help="skip moves whose static volume exceeds this multiple of the current (none)")
    p.add_argument("--joint-moves", action="store_true", help="also move every finger at once (off)")
    p.add_argument("--motion-step", type=float, default=None,
                   help="the verifier's motion step for the climb's candidates, mm (the seed's)")
    p.add_argument("--max-theta", type=float, default=None,
                   help="skip moves whose static caged component reaches beyond this |θ|, degrees (none)")
    p.add_argument("--rejudge", type=int, default=0,
                   help="escape-boundary UNKNOWNs verified again with a larger escape margin (0)")
    p.add_argument("--rejudge-set", nargs="+", default=["escape_margin=0.05"], metavar="FIELD=VALUE",
                   help="VerifierConfig overrides they are verified with, one at a time "
                        "(escape_margin=0.05)")
    p.add_argument("--append", action="store_true",
                   help="keep the other shapes' rows of OUT/bench_climb.json (each with its own command)")
    p.add_argument("--merge", nargs="*", default=[], metavar="JSON",
                   help="also keep the rows of these bench_climb.json files (as --append does)")
    p.add_argument("--save", default=None, help="write larger climb certificates to this directory")
    p.add_argument("--out", default="out/bench_climb", help="output directory")
    p.add_argument("--doc", default=None, help="markdown report (docs/bench_sets_climb.md, with "
                   "--objective box docs/bench_sets_climb_box.md)")
    args = p.parse_args(argv)
    args.argv = argv
    if not args.budget > 0 or args.ceiling_moves < 1 or args.ceiling_random < 0:
        p.error("--budget must be positive, --ceiling-moves >= 1 and --ceiling-random >= 0")
    if args.rejudge < 0:
        p.error("--rejudge must be >= 0")
    overrides = _overrides(p, args.rejudge_set)
    options = _options(p, args)
    if args.doc is None:
        args.doc = "docs/bench_sets_climb_box.md" if args.objective == "box" else "docs/bench_sets_climb.md"
    out, commit = Path(args.out), _commit()
    rows: list[Row] = []
    if args.append and (out / "bench_climb.json").is_file():
        rows = _kept_rows(p, out / "bench_climb.json", args.shapes)
    for path in args.merge:
        rows += _kept_rows(p, Path(path), args.shapes)
    for name in args.shapes:
        row = Row(name, command=" ".join(argv), commit=commit, options=_options_text(args),
                  budget=args.budget)
        if not args.no_climb:
            climb(row, args.budget, args.save, options, args.rejudge, overrides)
            print(f"{name}: before {row.before.volume}, after {row.after.volume}", flush=True)
        if args.ceiling or args.no_climb:
            ceiling(row, args.ceiling_moves, args.ceiling_cage, args.ceiling_random, args.seed)
            print(f"{name}: ceiling {row.ceiling}", flush=True)
        rows.append(row)
        _save(rows, args, argv, commit, out)
    if not args.shapes and rows:  # --append with no shape: the kept rows' report
        _save(rows, args, argv, commit, out)
    return 0


def _save(rows: list[Row], args: argparse.Namespace, argv: list[str], commit: str, out: Path) -> None:
    _write(out / "bench_climb.json", json.dumps({"argv": argv, "commit": commit,
                                                 "rows": [asdict(r) for r in rows]}, indent=1))
    _write(Path(args.doc), report(rows, args, commit))


if __name__ == "__main__":
    raise SystemExit(main())

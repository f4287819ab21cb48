"""Which finger count holds the box ±5 mm × ±5 mm × ±20°? A report over certified-set search runs.

``python -m scripts.bench.box_fingers --run LABEL=DIR ... --doc docs/bench_sets_box_fingers.md``
reads runs of :mod:`scripts.bench.sets` made with ``--uncertainty 5,5,20 --save DIR --out DIR
--doc DIR/report.md`` (the cells ``DIR/bench_sets.json``, each cell's best certificate
``DIR/SHAPE-N.json`` with every trial the search verified, and the command from the run's own
report), summarises each run into ``DATA/LABEL.json`` (the cells, and per cell the trials' failure
conditions by planner family and the start-cage box scales the cage-first candidates name), and
writes the markdown report from those summaries: per run and cell whether a certificate holds the
box, its set, what the candidates failed on; then per shape the smallest N found that holds the
box. ``--from-data`` rewrites the report from the summaries in ``DATA`` alone (they are kept in
git; the runs' directories are not). Every figure is the independent verifier's, as the search
recorded it; nothing is measured here. Files are written atomically.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from certifier.jsonio import atomic_write
from scripts.bench.sets import bench_failure_kind, saved_path


@dataclass(frozen=True)
class ReportConfig:
    """What the report names: the box, the failure conditions in column order, the summaries' folder."""

    box: str = "±5 mm × ±5 mm × ±20°"
    kinds: tuple[str, ...] = ("start", "escape", "crush", "wedge", "convergence", "observability", "other")
    data_dir: str = "docs/data/box_n"


CONFIG = ReportConfig()

#: A cage-first candidate's start-cage scale in its description (certifier.planners.cagefirst).
_CAGE_SCALE = re.compile(r"cage_scale=([-+0-9.e]+)")
#: The command in the first backtick span of a scripts.bench.sets report.
_COMMAND = re.compile(r"`(python -m scripts\.bench\.sets[^`]*)`")


def planner_family(candidate: str) -> str:
    """A trial's planner family from its description: 'lift: parked' (a seed with fewer fingers,
    its extra fingers parked), 'lift: connection' (its start cage connected with the extras holding
    it), else the last planner that made it ('cagefirst', 'growth', 'funnel', 'ring', ...)."""
    parts = candidate.split("(", 1)[0].split("+")
    if parts[-1] == "lift":
        return "lift: parked"
    if parts[-1] == "cagefirst" and "lift" in parts:
        return "lift: connection"
    return parts[-1]


def summarise_run(label: str, run_dir: str | Path) -> dict[str, Any]:
    """The summary of one run directory (module docstring)."""
    d = Path(run_dir)
    cells = json.loads((d / "bench_sets.json").read_text())
    report = d / "report.md"
    m = _COMMAND.search(report.read_text()) if report.is_file() else None
    out = []
    for cell in cells:
        cert_path = saved_path(str(d), cell["shape"], cell["n_fingers"])
        trials = []
        if cert_path.is_file():
            payload = json.loads(cert_path.read_text())["payload"]
            trials = payload.get("solver_stats", {}).get("trials", [])
        out.append({**cell, "by_planner": tally_by_planner(trials), "cage_scales": cage_scales(trials),
                    "trials_recorded": len(trials)})
    return {"label": label, "command": m.group(1) if m else "", "cells": out}


def tally_by_planner(trials: Sequence[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Per planner family: candidates, certified, and the failure condition counts."""
    out: dict[str, dict[str, int]] = {}
    for t in trials:
        fam = out.setdefault(planner_family(t["candidate"]), {"candidates": 0, "certified": 0})
        fam["candidates"] += 1
        if t.get("size") is not None:
            fam["certified"] += 1
        else:
            k = bench_failure_kind(t["reason"])
            fam[k] = fam.get(k, 0) + 1
    return out


def cage_scales(trials: Sequence[dict[str, Any]]) -> list[float]:
    """The distinct start-cage box scales of the cage-first connections (lifted or not), in order."""
    seen: list[float] = []
    for t in trials:
        found = _CAGE_SCALE.findall(t["candidate"])  # the last one is this candidate's, the others its seed's
        if planner_family(t["candidate"]) in ("lift: connection", "cagefirst") and found:
            if float(found[-1]) not in seen:
                seen.append(float(found[-1]))
    return seen


def _num(v: float | None, fmt: str) -> str:
    return "–" if v is None else format(v, fmt)


def _pm(v: float | None, unit: str, fmt: str) -> str:
    return "no box" if v is None else f"±{format(v, fmt)}{unit}"


def _failures(fam: dict[str, int], kinds: Sequence[str]) -> str:
    parts = [f"{k} {fam[k]}" for k in kinds if fam.get(k)]
    return ", ".join(parts) or "–"


def render(summaries: Sequence[dict[str, Any]], config: ReportConfig = CONFIG) -> str:
    """The markdown report of the run summaries (module docstring)."""
    lines = [
        f"# Which finger count holds {config.box}? (issue #13)",
        "",
        "Written by `python -m scripts.bench.box_fingers` from the runs below (their summaries are "
        f"`{config.data_dir}/LABEL.json`); every figure is the independent verifier's (all three "
        "properties CERTIFIED, certify's 64-pose adversarial wedge search), as the search recorded it. "
        f"A cell holds the box when its best certified initial set contains {config.box}. θ range and "
        "inscribed box of the best certified set, volume in mm²·rad; '±t @ 20°' the largest ±t × ±t "
        "held over ±20°, '±θ @ 5 mm' the largest ±θ held at ±5 mm ('–': none). Failure conditions as in "
        "docs/bench_sets.md: start (fingers in collision at the nominal pose), escape (includes an "
        "over-approximate reachable set reaching the escape boundary without a real escape, UNKNOWN), "
        "crush, wedge, convergence, observability, other (e.g. a verification limit).",
        "",
        "Runs:",
        "",
    ]
    for s in summaries:
        note = f" ({s['note']})" if s.get("note") else ""
        lines.append(f"* **{s['label']}**: `{s['command'] or 'command not recorded'}`{note}")
    lines += ["", "## Cells", "",
              "| run | shape | N | holds the box | θ range | box | volume | ±t @ 20° | ±θ @ 5 mm | seconds | "
              "candidates | best plan / why not |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        for c in s["cells"]:
            theta = ("–" if c["theta_lo_deg"] is None
                     else f"{c['theta_lo_deg']:.1f}° … {c['theta_hi_deg']:.1f}°")
            box = "–" if c["box_mm"] is None else f"±{c['box_mm']:.2f} mm × ±{c['box_deg']:.1f}°"
            why = c["planner"] if c["certified"] else c["reason"]
            lines.append(
                f"| {s['label']} | {c['shape']} | {c['n_fingers']} | {'yes' if c['satisfied'] else 'no'} | "
                f"{theta} | {box} | {_num(c['volume'], '.4g')} | {_num(c['xy_at_20_mm'], '.2f')} | "
                f"{_num(c['theta_at_5_deg'], '.1f')} | {c['seconds']:.0f} | {c['trials']} | "
                f"{str(why)[:220].replace('|', '/')} |")
    lines += ["", "## What the candidates failed on, by planner", "",
              "From the trials recorded in each cell's best certificate (a cell without a certificate "
              "records none). 'lift: parked': a shipped plan with fewer fingers than N lifted by the "
              "cage-first planner (`CageFirstOptions.extra_retreat`) with its extra fingers parked clear "
              "of the object (its own set); 'lift: connection': an N-finger start cage of the box "
              "connected to it with the extra fingers holding the cage, then retreating; a planner "
              "name after it (e.g. growth) is that planner's candidate made from such a plan; "
              "'start cage scale': the box scale the connections' start cage holds (1: the whole box).", "",
              "| run | shape | N | planner | candidates | certified | failed on | start cage scale |",
              "|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        for c in s["cells"]:
            scales = ", ".join(f"{v:g}" for v in c["cage_scales"]) or "–"
            if not c["by_planner"]:
                lines.append(f"| {s['label']} | {c['shape']} | {c['n_fingers']} | – | {c['trials']} | 0 | "
                             f"{_failures(c.get('failures') or {}, config.kinds)} | – |")
            for fam, t in sorted(c["by_planner"].items()):
                lines.append(f"| {s['label']} | {c['shape']} | {c['n_fingers']} | {fam} | "
                             f"{t['candidates']} | {t['certified']} | {_failures(t, config.kinds)} | "
                             f"{scales if fam in ('lift: connection', 'cagefirst') else '–'} |")
    lines += ["", "## Smallest N found holding the box", ""]
    shapes = list(dict.fromkeys(c["shape"] for s in summaries for c in s["cells"]))
    for shape in shapes:
        cells = [c for s in summaries for c in s["cells"] if c["shape"] == shape]
        held = sorted({c["n_fingers"] for c in cells if c["satisfied"]})
        tried = sorted({c["n_fingers"] for c in cells})
        if held:
            lines.append(f"* **{shape}**: N = {held[0]} (N tried: {', '.join(map(str, tried))}).")
        else:
            best = max(cells, key=lambda c: c["volume"] or 0.0)
            lines.append(f"* **{shape}**: none of N = {', '.join(map(str, tried))} in these runs; the "
                         f"largest set found (N = {best['n_fingers']}, {_num(best['volume'], '.4g')} "
                         f"mm²·rad) holds {_pm(best['xy_at_20_mm'], ' mm', '.2f')} at ±20° and "
                         f"{_pm(best['theta_at_5_deg'], '°', '.1f')} at ±5 mm." + _why(cells, config))
    return "\n".join(lines) + "\n"


def _why(cells: Sequence[dict[str, Any]], config: ReportConfig) -> str:
    """Per cell with lifted candidates: its start-cage scales and what the lifted candidates failed on."""
    parts = []
    for c in cells:
        if "lift: parked" in c["by_planner"]:
            fam = c["by_planner"].get("lift: connection", {"candidates": 0, "certified": 0})
            scales = ", ".join(f"{v:g}" for v in c["cage_scales"]) or "– (no connection proposed)"
            parts.append(f"N = {c['n_fingers']}: start cage scale {scales}, {fam['candidates']} "
                         f"connections of a lifted seed, {fam['certified']} certified, failed on "
                         f"{_failures(fam, config.kinds)}")
    return (" Why: " + "; ".join(parts) + ".") if parts else ""


def main(argv: Sequence[str] | None = None) -> int:
    """CLI (module docstring)."""
    p = argparse.ArgumentParser(prog="python -m scripts.bench.box_fingers",
                                description=(__doc__ or "").split("\n")[0])
    p.add_argument("--run", action="append", default=[], metavar="LABEL=DIR",
                   help="a scripts.bench.sets run directory (repeatable, in report order)")
    p.add_argument("--note", action="append", default=[], metavar="LABEL=TEXT",
                   help="what the report says about a run besides its command (e.g. the code it ran)")
    p.add_argument("--from-data", action="store_true",
                   help="rewrite the report from the summaries in --data (labels from --run or all)")
    p.add_argument("--data", default=CONFIG.data_dir,
                   help=f"summaries' directory (default: {CONFIG.data_dir})")
    p.add_argument("--doc", default="docs/bench_sets_box_fingers.md", help="markdown report")
    args = p.parse_args(argv)
    runs = []
    for item in args.run:
        label, sep, path = item.partition("=")
        if not sep or not label or (not args.from_data and not path):
            p.error(f"--run takes LABEL=DIR, got {item!r}")
        runs.append((label, path))
    summaries = []
    if args.from_data:
        labels = [lb for lb, _ in runs] or None
        files = ([Path(args.data) / f"{lb}.json" for lb in labels] if labels
                 else sorted(Path(args.data).glob("*.json")))
        summaries = [json.loads(f.read_text()) for f in files]
    else:
        if not runs:
            p.error("give --run LABEL=DIR (or --from-data)")
        notes = dict(item.partition("=")[::2] for item in args.note)
        for label, path in runs:
            s = {**summarise_run(label, path), "note": notes.get(label, "")}
            text = json.dumps(s, indent=1, ensure_ascii=False) + "\n"
            atomic_write(Path(args.data) / f"{label}.json", text)
            summaries.append(s)
    atomic_write(args.doc, render(summaries))
    print(f"wrote {args.doc} ({sum(len(s['cells']) for s in summaries)} cells)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

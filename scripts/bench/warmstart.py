"""Benchmark of learned warm starts: ``python -m scripts.bench.warmstart``.

A warm-start model (:mod:`certifier.planners.warmstart`) is fitted on the certified shapes of the
corpus with seeds ``--fit`` (default 0..159) and the certified-set search is run on the held-out
seeds ``--seeds`` (default 160..199) of the same corpus twice per shape, with and without the
model's goal-grasp proposals, in alternating order (the even shapes without first, swapped in each
further repeat), in one
process, one run at a time, with the corpus's spec (N = 4, request ±3 mm × ±3 mm × ±20°, 30 s
budget, certify's 64-pose wedge search; see the corpus MANIFEST). Per run: whether it certified,
the wall-clock seconds from the start of the search to its first verified certificate (goal grasps
and the proposals' screening included: both are computed inside the search's clock), the largest
certified set's volume, whether the first certificate came from a proposal, and the load average.
Every result is appended to ``OUT/results.jsonl`` (rewritten atomically, ``--resume`` skips the
shapes done) and the report ``--doc`` (docs/bench_warmstart.md) is rewritten after every shape.
Every figure is the independent verifier's.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from agents.corpus import SHIPPED_CORPUS, quantile
from certifier.jsonio import atomic_write
from certifier.planners.warmstart import PROFILE_ANGLES, WarmStartOptions

#: The corpus's search spec (data/irregular-corpus/MANIFEST.json).
FINGERS, RADIUS, REQUEST, BUDGET, MIP_TIME_LIMIT, WEDGE_POSES = 4, 5e-3, "3,3,20", 30.0, 30.0, 64
MODES = ("baseline", "warm")


def run_one(seed: int, warm: Any, budget: float = BUDGET) -> dict[str, Any]:
    """One search of ``irregular:SEED`` (``warm``: the model, or None for the baseline)."""
    from dataclasses import replace

    from agents.warmstart import warm_start
    from certifier.planners import PlanRequest
    from certifier.search import SearchOptions, search_fingers
    from certifier.uncertainty import Uncertainty
    from scripts.common import load_shape

    shape = load_shape(f"irregular:{seed}")
    request = PlanRequest(n_fingers=FINGERS, finger_radius=RADIUS, uncertainty=Uncertainty.parse(REQUEST),
                          mip_time_limit=MIP_TIME_LIMIT)
    options = SearchOptions(time_budget=budget)
    options = replace(options, verifier=replace(options.judge_config(), wedge_search_poses=WEDGE_POSES))
    proposals: list[Any] = []

    def hook(s: Any, n: int) -> Any:
        p = warm_start(warm, RADIUS)(s, n)
        proposals.append(p)
        return p

    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    _, res = search_fingers(shape, request, (FINGERS,), (), options,
                            warm_start=None if warm is None else hook)
    wall = time.perf_counter() - t0
    first = next((t for t in res.trials if t.size is not None), None)
    p = proposals[0] if proposals else None
    return {
        "seed": seed,
        "mode": "warm" if warm is not None else "baseline",
        "certified": bool(res.certified),
        "first_seconds": None if first is None else round(first.elapsed, 3),
        "first_candidate": None if first is None else first.candidate,
        "first_verify_seconds": None if first is None else round(first.seconds, 3),
        "first_from_warm": first is not None and "goal=warm-" in first.candidate,
        "first_position": None if first is None else res.trials.index(first) + 1,
        "volume_mm2_rad": None if res.best_size is None else res.best_size.volume * 1e6,
        "search_seconds": round(res.seconds, 3),
        "wall_seconds": round(wall, 3),
        "trials": len(res.trials),
        "warm_screened": None if p is None else [[s, w] for s, w in p.screened],
        "warm_seconds": None if p is None else round(p.seconds, 3),
        "load_1min": round(load, 2),
    }


def _dist(xs: list[float], fmt: str = ".1f") -> str:
    if not xs:
        return "–"
    return (f"median {statistics.median(xs):{fmt}}, p90 {quantile(xs, 0.9):{fmt}}, "
            f"min {min(xs):{fmt}}, max {max(xs):{fmt}} ({len(xs)})")


def median_run(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The run of median time to the first certificate (the lower median; a run that certified
    nothing counts as infinitely slow)."""
    runs = sorted(runs, key=lambda r: (math.inf if r["first_seconds"] is None else r["first_seconds"],
                                       r.get("repeat", 0)))
    return runs[(len(runs) - 1) // 2]


def report(rows: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    """The markdown report of the runs ``rows`` (per shape and mode, the :func:`median_run`)."""
    groups: dict[tuple[int, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((int(r["seed"]), r["mode"]), []).append(r)
    by: dict[int, dict[str, dict[str, Any]]] = {}
    for (seed, mode), runs in groups.items():
        by.setdefault(seed, {})[mode] = median_run(runs)
    reps = sorted({len(g) for g in groups.values()})
    pairs = {s: m for s, m in sorted(by.items()) if all(k in m for k in MODES)}
    n = len(pairs)
    cert = {k: sum(m[k]["certified"] for m in pairs.values()) for k in MODES}
    first = {k: [m[k]["first_seconds"] for m in pairs.values() if m[k]["first_seconds"] is not None]
             for k in MODES}
    both = [m for m in pairs.values() if all(m[k]["first_seconds"] is not None for k in MODES)]
    ratios = [m["baseline"]["first_seconds"] / max(m["warm"]["first_seconds"], 1e-9) for m in both]
    vol = {k: [m[k]["volume_mm2_rad"] for m in pairs.values() if m[k]["volume_mm2_rad"] is not None]
           for k in MODES}
    from_warm = [m["warm"] for m in pairs.values() if m["warm"]["first_from_warm"]]
    warm_first = [r["first_seconds"] for r in from_warm]
    warm_verify = [r["first_verify_seconds"] for r in from_warm]
    screened = [len(m["warm"]["warm_screened"] or []) for m in pairs.values()]
    passed = [sum(w is None for _, w in (m["warm"]["warm_screened"] or [])) for m in pairs.values()]
    loads = [r["load_1min"] for r in rows]
    gain = [m for m in both if m["warm"]["first_seconds"] < m["baseline"]["first_seconds"]]
    lost = [s for s, m in pairs.items() if m["baseline"]["certified"] and not m["warm"]["certified"]]
    won = [s for s, m in pairs.items() if m["warm"]["certified"] and not m["baseline"]["certified"]]
    screen_s = [m["warm"]["warm_seconds"] for m in pairs.values() if m["warm"]["warm_seconds"] is not None]
    o = WarmStartOptions()
    run_first = {k: [r["first_seconds"] for r in rows if r["mode"] == k and r["first_seconds"] is not None]
                 for k in MODES}
    same: dict[tuple[int, int], dict[str, dict[str, Any]]] = {}
    for r in rows:
        same.setdefault((int(r["seed"]), int(r.get("repeat", 0))), {})[r["mode"]] = r
    timed = [p for p in same.values()
             if all(k in p and p[k]["first_seconds"] is not None for k in MODES)]
    gains = [p["baseline"]["first_seconds"] - p["warm"]["first_seconds"] for p in timed
             if p["warm"]["first_from_warm"]]
    losses = [p["warm"]["first_seconds"] - p["baseline"]["first_seconds"] for p in timed
              if not p["warm"]["first_from_warm"]]
    med = {k: statistics.median(v) if v else None for k, v in first.items()}
    stopped = ("" if n == meta["planned"]
               else f" of the {meta['planned']} planned: the run was stopped at the deadline")
    lines = [
        "# Learned warm starts: time to a verified certificate (issue #16 item 4)",
        "",
        f"`{meta['command']}` at commit `{meta['commit']}` ({meta['started']}, run with `nice -n 19` on this "
        f"machine: 2 cores shared with other jobs; 1-minute load average at the runs' starts: "
        f"{min(loads, default=0):.1f}–{max(loads, default=0):.1f}, median "
        f"{statistics.median(loads) if loads else 0:.1f}).",
        "",
        f"**Split**: the warm-start model (`certifier.planners.warmstart`, fitted by `agents.warmstart.fit`) "
        f"holds the {meta['exemplars']} certified shapes of the corpus `data/irregular-corpus` with seeds "
        f"{meta['fit']} (fitted in {meta['fit_seconds']:.1f} s, not counted below); the searches run on the "
        f"held-out seeds {meta['seeds']} of the same corpus ({n} shapes measured{stopped}). "
        f"Each shape is searched with and without the warm start in the same process, alternately (even "
        f"shapes without it first in the first repeat, swapped in the next): **baseline** = the search "
        f"as shipped (funnels onto the MIP pool's observable form-closure "
        f"goal grasps, rings, the MIP, growth); **warm** = the same search whose funnel first tries up to "
        f"{o.max_goals} goal grasps transferred from the {o.neighbours} nearest corpus shapes (descriptor: "
        f"radial profile at {PROFILE_ANGLES} angles, scale-free, best rotation and reflection; contacts "
        f"and normals mapped, matched to the new shape's contact samples, the best form-closure "
        f"combination near them; at most {o.max_screens} of them, nearest first, screened by the goal "
        f"search's observability test), {o.max_trials} funnel back-offs each (the first the neighbour's, "
        f"at most {o.max_start_backoff * 1e3:g} mm), the MIP pool remaining the fallback. Spec as the "
        f"corpus: N = {FINGERS}, request ±3 mm × ±3 mm × ±20°, "
        f"{meta['budget']:g} s budget, {WEDGE_POSES}-pose wedge search. Times are seconds from the start "
        "of the search (goal grasps and the proposals' screening included, both computed inside it) to "
        "its first candidate with three CERTIFIED verdicts.",
        "",
        "## Summary",
        "",
        f"* **Certified**: baseline {cert['baseline']}/{n}, warm {cert['warm']}/{n} (certified only with "
        f"the warm start: {', '.join(map(str, won)) or 'none'}; only without: "
        f"{', '.join(map(str, lost)) or 'none'}).",
        f"* **Time to the first verified certificate**, baseline: {_dist(first['baseline'])}; warm: "
        f"{_dist(first['warm'])}. Ratio of the medians (baseline / warm): "
        + (f"{med['baseline'] / med['warm']:.2f}" if med["baseline"] and med["warm"] else "–")
        + f"; per shape certified by both ({len(both)}), baseline / warm: {_dist(ratios, '.2f')}; the warm "
        f"start was faster on {len(gain)} of them.",
        f"* **First certificate from a transferred goal**: {len(from_warm)}/{n} shapes; on those, time to "
        f"it {_dist(warm_first, '.2f')}, of which the certified candidate's own verification "
        f"{_dist(warm_verify, '.2f')}.",
        f"* **Over all runs** ({len(rows)}; each (shape, repeat) pair run back to back): time to the first "
        f"certificate, baseline {_dist(run_first['baseline'])}; warm {_dist(run_first['warm'])}; where the "
        f"warm start's first certificate came from a transferred goal it gained "
        f"{_dist(gains, '.2f')} s over the baseline of the same pair; where it did not (the proposals "
        f"failed and the MIP pool's goal certified), it lost {_dist(losses, '.2f')} s.",
        f"* **Target under a second**: "
        f"{sum(t < 1.0 for t in first['warm'])}/{n} shapes certified within 1 s with the warm start "
        f"({sum(t < 1.0 for t in first['baseline'])}/{n} without).",
        f"* **Proposals**: neighbours screened per shape {_dist([float(x) for x in screened], '.0f')}; "
        f"proposals passing the screens {_dist([float(x) for x in passed], '.0f')}; screening time per "
        f"shape (all proposals drawn) "
        f"{_dist(screen_s, '.2f')} s.",
        f"* **Set volume** (largest certified set, mm²·rad), baseline: {_dist(vol['baseline'], '.3g')}; "
        f"warm: {_dist(vol['warm'], '.3g')}.",
        "",
        "## Per shape",
        "",
        "| seed | baseline first s | warm first s | baseline / warm | warm's first certificate | "
        "its verification s | proposals passed / screened | baseline volume | warm volume |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s, m in pairs.items():
        b, w = m["baseline"], m["warm"]
        ratio = (f"{b['first_seconds'] / max(w['first_seconds'], 1e-9):.2f}"
                 if b["first_seconds"] is not None and w["first_seconds"] is not None else "–")
        scr = w["warm_screened"] or []

        def f(x: Any, fmt: str = ".1f") -> str:
            return "–" if x is None else format(x, fmt)

        lines.append(
            f"| {s} | {f(b['first_seconds'])} | {f(w['first_seconds'])} | {ratio} | "
            f"{w['first_candidate'] or 'none'} | {f(w['first_verify_seconds'], '.2f')} | "
            f"{sum(x is None for _, x in scr)} / {len(scr)} | {f(b['volume_mm2_rad'], '.3g')} | "
            f"{f(w['volume_mm2_rad'], '.3g')} |")
    lines += ["", f"Per shape and mode the figures are those of the median run of its "
              f"{'/'.join(map(str, reps))} repeat(s) (the lower median of the time to the first "
              "certificate, i.e. the faster of two; "
              "a run that certified nothing counts as infinitely slow; the repeats run after every shape's "
              "first pair), so a single shape's ratio carries the noise of a loaded machine; the medians "
              "over shapes are the figures to read.", ""]
    return "\n".join(lines)


def _commit() -> str:
    from agents.corpus import code_version

    c = code_version()
    return f"{str(c.get('commit') or '?')[:12]}{' (uncommitted changes)' if c.get('dirty') else ''}"


def main(argv: list[str] | None = None) -> int:
    """Run (or, with ``--report-only``, only report) the benchmark."""
    p = argparse.ArgumentParser(prog="python -m scripts.bench.warmstart",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--corpus", default=str(SHIPPED_CORPUS),
                   help="corpus directory (default: the shipped one)")
    p.add_argument("--fit", type=int, nargs=2, default=[0, 159], metavar=("LO", "HI"),
                   help="seeds the model is fitted on (default: 0 159)")
    p.add_argument("--seeds", type=int, nargs=2, default=[160, 199], metavar=("LO", "HI"),
                   help="held-out seeds searched (default: 160 199)")
    p.add_argument("--budget", type=float, default=BUDGET,
                   help=f"search seconds per run (default: {BUDGET:g})")
    p.add_argument("--repeats", type=int, default=1,
                   help="passes over the shapes (each shape's first pair first; default: 1)")
    p.add_argument("--out", default="out/bench_warmstart", help="output directory")
    p.add_argument("--doc", default="docs/bench_warmstart.md", help="markdown report")
    p.add_argument("--resume", action="store_true", help="skip the shapes already in OUT/results.jsonl")
    p.add_argument("--report-only", action="store_true", help="rewrite the report from OUT/results.jsonl")
    args = p.parse_args(argv)
    from agents.warmstart import fit, seed_range

    lo, hi = args.seeds
    if hi < lo or args.fit[1] < args.fit[0]:
        p.error("seed ranges need LO <= HI")
    if not (args.fit[1] < lo or hi < args.fit[0]):
        p.error("the searched seeds must be held out of the fitted ones")
    out = Path(args.out)
    results, meta_path = out / "results.jsonl", out / "meta.json"
    rows = ([json.loads(x) for x in results.read_text().splitlines() if x.strip()]
            if results.is_file() and (args.resume or args.report_only) else [])
    if args.report_only:
        meta = json.loads(meta_path.read_text())
        atomic_write(args.doc, report(rows, meta))
        print(f"wrote {args.doc} ({len(rows)} runs)")
        return 0
    t = time.perf_counter()
    model = fit(args.corpus, seed_range(*args.fit))
    fit_seconds = time.perf_counter() - t
    given = argv if argv is not None else sys.argv[1:]
    meta = {"command": "python -m scripts.bench.warmstart " + " ".join(given),
            "commit": _commit(), "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "fit": f"{args.fit[0]}..{args.fit[1]}", "seeds": f"{lo}..{hi}", "planned": hi - lo + 1,
            "exemplars": len(model.exemplars), "fit_seconds": fit_seconds, "budget": args.budget}
    if args.resume and meta_path.is_file():
        meta = {**json.loads(meta_path.read_text()), "planned": hi - lo + 1}
    atomic_write(meta_path, json.dumps(meta, indent=1) + "\n")
    done = {(int(r["seed"]), r["mode"], int(r.get("repeat", 0))) for r in rows}
    for rep, (k, seed) in itertools.product(range(args.repeats), enumerate(range(lo, hi + 1))):
        order = MODES if (k + rep) % 2 == 0 else MODES[::-1]
        for mode in order:
            if (seed, mode, rep) in done:
                continue
            r = {**run_one(seed, model if mode == "warm" else None, args.budget), "repeat": rep}
            rows.append(r)
            atomic_write(results, "".join(json.dumps(x, sort_keys=True) + "\n" for x in rows))
            print(f"irregular:{seed} {mode} #{rep}: certified={r['certified']} first={r['first_seconds']} "
                  f"({r['first_candidate']}) load={r['load_1min']}", flush=True)
        atomic_write(args.doc, report(rows, meta))
    print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark of the certification pipeline: shapes × finger counts → CSV + markdown summary.

Every instance (a library shape or a seeded random polygon ``random:SEED:V``, with N fingers) is
certified with a list of candidate planning specs (:class:`agents.plan_library.PlanSpec`), tried in
order until one certifies; a missing goal grasp (no form closure, or no observable grasp: independent
of the spec) stops the list at once. Where the specs come from (``--spec``):

* ``shipped`` (default): a library shape with a shipped certificate uses the spec that certificate
  was built with (its budget from the library table); other library shapes use their library
  candidates; random polygons use :data:`RANDOM_POLYGON_SPECS`.
* ``library``: the library candidates of :data:`agents.plan_library.LIBRARY_SPECS` (random polygons:
  :data:`RANDOM_POLYGON_SPECS`).
* ``fixed``: the command-line ``--steps``, ``--theta0`` (largest first) and ``--rule`` for every shape.

``--max-specs`` caps the number of candidates per instance. ``--skip-specs K`` starts the list at its
(K+1)-th candidate: it continues instances that an earlier run left uncertified after the first K
candidates, and ``--summarize`` then adds the two rows of such an instance into one (specs tried,
iterations and times summed) — the same result as one run over the whole list, since the specs are
tried in order and each run is independent of the earlier ones. ``--summarize ... --rerun CSV``
instead replaces the rows of re-run instances (the whole list run again, e.g. after a change of
``certify``). The finger count of a spec is replaced by the instance's N.

For every instance: MIP size, build / solve / verify seconds, refinement iterations, status, the
spec that certified (or the last one tried), the certified initial set (orientation range and
inscribed box), the final error bound and the reason of a failure. Every certified certificate is
written to ``--out`` (``cert_<shape>_N<n>.json``, loadable with ``certgrasp verify``). For every
certified instance a geometric cross-check independent of physics and of the verifier:

* ``n_check`` poses sampled (seeded) from the certified initial set: each is collision-free at the
  first waypoint and, in its own orientation slice, lies in a *bounded* free component (shapely union
  of the exact-disk C-obstacles);
* observability: a search over poses consistent with the final finger positions
  (:func:`certifier.mip.grasp_geometry.other_consistent_pose`) finds only the goal up to symmetry.

Usage::

    .venv/bin/python -m scripts.bench.certify --out out/bench_certify --random 16
    .venv/bin/python -m scripts.bench.certify --shapes square T --fingers 4 --random 0
    .venv/bin/python -m scripts.bench.certify --spec fixed --steps 5 --theta0 22.5 --rule isolating
    .venv/bin/python -m scripts.bench.certify --shapes --seeds 5 7 --random-fingers 4 --out out/b/rerun
    .venv/bin/python -m scripts.bench.certify --summarize out/b/bench_certify.csv --rerun \
        out/b/rerun/bench_certify.csv --out out/b/merged
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Point, box

from agents.plan_library import (
    LIBRARY_SPECS,
    RANDOM_POLYGON_SPECS,
    PlanSpec,
    load_checked,
    plan_key,
    shipped_path,
)
from certifier.certificate import Certificate
from certifier.certify import CertifyResult, certify, verifier_config_of
from certifier.errors import FormatError
from certifier.executor import Task, TaskResult, run_tasks
from certifier.geometry import Shape, get_shape, shape_names
from certifier.jsonio import atomic_write, atomic_write_csv
from certifier.mip.grasp_geometry import other_consistent_pose
from certifier.verify import VerifierConfig
from scripts.common import add_executor_arguments, executor_config

#: Vertex count of the benchmark's random polygons (``random:SEED:V``). With 8 vertices (the generator's
#: default) the pilot certified 1 of seeds 0..4 at th_1 = 10 deg (seeds 0, 2, 4: time limit; 3: MIP
#: infeasible); with 6 the polygons have at most 2 convex parts and the MIP is smaller.
RANDOM_VERTICES = 6

FIELDS = [
    "shape",
    "fingers",
    "steps",
    "rule",
    "specs_tried",
    "status",
    "certified",
    "iterations",
    "n_binary",
    "n_continuous",
    "n_rows",
    "build_s",
    "solve_s",
    "verify_s",
    "total_s",
    "theta1_deg",
    "init_theta_lo_deg",
    "init_theta_hi_deg",
    "box_x_mm",
    "box_y_mm",
    "box_theta_deg",
    "final_err_mm",
    "final_err_deg",
    "check_poses",
    "check_failures",
    "observable_check",
    "verifier_config",
    "default_reverify",
    "certificate",
    "reason",
    "history",
]
#: Columns a CSV of an earlier version of this script may lack (read back as empty).
_OPTIONAL = ("history",)


@dataclass(frozen=True)
class Instance:
    """One benchmark instance: a shape, a finger count and the candidate specs (in order)."""

    shape: Shape
    n_fingers: int
    specs: tuple[PlanSpec, ...]


def slice_caged(shape, fingers: np.ndarray, radius: float, pose: np.ndarray, margin: float = 0.05) -> bool:
    """Whether ``pose`` is free and its free component at θ is bounded (exact disks, shapely)."""
    x, y, th = pose
    body = shapely.affinity.rotate(
        shape.polygon.buffer(radius, quad_segs=16), th, origin=(0, 0), use_radians=True
    )
    refl = shapely.affinity.scale(body, -1, -1, origin=(0, 0))
    obst = shapely.union_all([shapely.affinity.translate(refl, *p) for p in fingers])
    lo = fingers.min(axis=0) - shape.circumradius - radius - margin
    hi = fingers.max(axis=0) + shape.circumradius + radius + margin
    frame = box(lo[0], lo[1], hi[0], hi[1])
    free = frame.difference(obst)
    pt = Point(x, y)
    for comp in getattr(free, "geoms", [free]):
        if comp.covers(pt):
            return not comp.exterior.intersects(frame.exterior)
    return False  # in collision


def cross_check(cert, n: int, seed: int) -> tuple[int, int]:
    """(poses checked, failures) of the geometric cross-check of a certified initial set."""
    rng = np.random.default_rng(seed)
    poses = cert.initial_set.sample(rng, n)
    fails = sum(not slice_caged(cert.shape, cert.waypoints[0], cert.finger_radius, q) for q in poses)
    return n, int(fails)


def shipped_spec(name: str) -> PlanSpec | None:
    """The library spec (with its budget) of the shipped certificate of ``name``, or None if none loads."""
    path = shipped_path(name)
    if not path.is_file():
        return None
    try:
        cert = load_checked(path, get_shape(name))
    except FormatError:
        return None
    stored = cert.notes.get("plan_spec")
    for spec in LIBRARY_SPECS.get(name, ()):
        if spec.key_fields() == stored:
            return spec
    return None


def candidate_specs(shape_name: str | None, mode: str, fixed: Sequence[PlanSpec]) -> tuple[PlanSpec, ...]:
    """The specs tried for a library shape (``shape_name``) or a random polygon (None), see the module doc."""
    if mode == "fixed":
        return tuple(fixed)
    if shape_name is None:
        return RANDOM_POLYGON_SPECS
    if mode == "shipped":
        spec = shipped_spec(shape_name)
        if spec is not None:
            return (spec,)
    return LIBRARY_SPECS[shape_name]


def fixed_specs(args: argparse.Namespace) -> tuple[PlanSpec, ...]:
    """The ``--spec fixed`` candidates: every ``--theta0`` (largest first) × rule (isolating first)."""
    rules = ["isolating", "antipodal"] if args.rule == "both" else [args.rule]
    return tuple(
        PlanSpec(
            theta0=math.radians(th),
            n_steps=args.steps,
            limit_rule=rule,
            time_limit=args.time_limit,
            max_refinements=args.refinements,
        )
        for th in sorted(args.theta0, reverse=True)
        for rule in rules
    )


def _window(specs: tuple[PlanSpec, ...], args: argparse.Namespace) -> tuple[PlanSpec, ...]:
    """The candidates after ``--skip-specs``, at most ``--max-specs`` of them; refuses an empty list."""
    stop = None if args.max_specs is None else args.skip_specs + args.max_specs
    window = specs[args.skip_specs : stop]
    if not window:
        raise SystemExit(f"error: --skip-specs {args.skip_specs} leaves none of the {len(specs)} candidates")
    return window


def build_instances(args: argparse.Namespace) -> list[Instance]:
    """Library shapes × ``--fingers``, then ``random:SEED:V`` (``--seeds``, else 0..K-1) × random fingers."""
    fixed = fixed_specs(args)
    names = args.shapes if args.shapes is not None else shape_names()
    unknown = [s for s in names if s not in shape_names()]
    if unknown:
        raise SystemExit(f"error: not library shapes: {unknown}; available: {shape_names()}")
    jobs = []
    for name in names:
        specs = _window(candidate_specs(name, args.spec, fixed), args)
        jobs += [Instance(get_shape(name), n, specs) for n in args.fingers]
    seeds = args.seeds if args.seeds is not None else range(args.random)
    for k in seeds:
        shape = get_shape(f"random:{k}:{args.random_vertices}")
        specs = _window(candidate_specs(None, args.spec, fixed), args)
        jobs += [Instance(shape, n, specs) for n in args.random_fingers]
    return jobs


def goal_missing(result: CertifyResult) -> bool:
    """Whether the run failed for lack of a goal grasp (no form closure, none observable)."""
    return result.certificate is None and "goal grasp" in result.reason


def with_plan_notes(cert: Certificate, shape: Shape, spec: PlanSpec, seconds: float) -> Certificate:
    """The certificate with the plan key and spec in its notes (as the plan library writes them)."""
    notes = {
        **cert.notes,
        "plan_key": plan_key(shape, spec),
        "plan_spec": spec.key_fields(),
        "build_seconds": round(seconds, 3),
    }
    return replace(cert, notes=notes)


def iteration_label(spec: PlanSpec, it) -> str:
    """One solve + verify round, short: θ₁, MIP status, the verdicts that are not CERTIFIED, the action."""
    bad = [
        f"{p} {v}" + (" (wedge search)" if "adversarial" in it.reasons.get(p, "") else "")
        for p, v in it.verdicts.items()
        if v != "CERTIFIED"
    ]
    verdicts = ", ".join(bad) if bad else ("all CERTIFIED" if it.verdicts else "")
    action = it.action.split(":")[0]  # "tightened step infeasible: undone, ..." -> its first clause
    return (
        f"{math.degrees(spec.theta0):g}°: {it.mip_status}"
        + (f", {verdicts}" if verdicts else "")
        + f" -> {action}"
    )


def run_instance(inst: Instance, n_check: int, seed: int, out: Path | None) -> dict:
    """Certify one instance with its candidate specs; one CSV row."""
    t0 = time.perf_counter()
    cache: dict = {}  # screened goal grasps, shared by the specs of this instance
    build = solve = verify = 0.0
    n_iter = tried = 0
    history: list[str] = []
    result: CertifyResult | None = None
    spec = inst.specs[0]
    for spec in inst.specs:
        spec = replace(spec, n_fingers=inst.n_fingers)
        result = certify(inst.shape, spec.certify_options(), goal_cache=cache)
        tried += 1
        build += result.build_seconds
        solve += result.solve_seconds
        verify += result.verify_seconds
        n_iter += len(result.iterations)
        history += [iteration_label(spec, it) for it in result.iterations]
        if result.certified or goal_missing(result):
            break
    assert result is not None, "an instance has at least one spec"
    row = {k: "" for k in FIELDS}
    row.update(
        shape=inst.shape.name,
        fingers=inst.n_fingers,
        steps=spec.n_steps,
        rule=spec.limit_rule,
        specs_tried=tried,
        certified=result.certified,
        iterations=n_iter,
        build_s=round(build, 3),
        solve_s=round(solve, 3),
        verify_s=round(verify, 3),
        total_s=round(time.perf_counter() - t0, 3),
        theta1_deg=round(math.degrees(spec.theta0), 3),
        status=result.iterations[-1].mip_status if result.iterations else "no-model",
        reason=result.reason[:300],
        history="; ".join(history),
    )
    cert = result.certificate
    if cert is None:
        return row
    st = cert.solver_stats
    row.update(n_binary=st.get("n_binary"), n_continuous=st.get("n_continuous"), n_rows=st.get("n_rows"))
    if not result.certified:
        return row  # the initial set and error bound of a rejected plan are not reported
    if cert.final_error_bound is not None:
        row.update(
            final_err_mm=round(cert.final_error_bound[0] * 1e3, 4),
            final_err_deg=round(math.degrees(cert.final_error_bound[1]), 4),
        )
    if cert.initial_set is not None:
        lo, hi = cert.initial_set.theta_range
        row.update(init_theta_lo_deg=round(math.degrees(lo), 3), init_theta_hi_deg=round(math.degrees(hi), 3))
        if cert.initial_set.inscribed_box is not None:
            hx, hy, ht = cert.initial_set.inscribed_box.half_widths
            row.update(
                box_x_mm=round(hx * 1e3, 3),
                box_y_mm=round(hy * 1e3, 3),
                box_theta_deg=round(math.degrees(ht), 3),
            )
    if out is not None:
        path = out / f"cert_{inst.shape.name}_N{inst.n_fingers}.json"
        with_plan_notes(cert, inst.shape, spec, result.seconds).to_json(path)
        row.update(certificate=path.name)
    n, fails = cross_check(cert, n_check, seed)
    row.update(check_poses=n, check_failures=fails)
    other = other_consistent_pose(cert.shape, cert.waypoints[-1], cert.finger_radius)
    row.update(observable_check="only goal" if other is None else f"other pose {np.round(other, 4).tolist()}")
    row.update(verifier_config=config_label(cert), default_reverify=default_reverify(cert))
    return row


def failed_row(inst: Instance, result: TaskResult) -> dict:
    """The CSV row of an instance whose task raised, timed out or lost its worker."""
    row = {k: "" for k in FIELDS}
    row.update(shape=inst.shape.name, fingers=inst.n_fingers, certified=False, status=result.status,
               total_s=round(result.seconds, 3), reason=result.reason[:300])
    return row


def _resolution_label(cfg: VerifierConfig) -> str:
    """The orientation resolutions of a verifier configuration, as the CSV column states them."""
    return f"plan_theta_intervals={cfg.plan_theta_intervals} obs_theta_cells={cfg.observability_theta_cells}"


#: Label of the default orientation resolution (``certify`` stores its configuration, with the wedge
#: search, in every certificate, so a stored configuration is not by itself a finer resolution).
_DEFAULT_RESOLUTION = _resolution_label(VerifierConfig())


def config_label(cert: Certificate) -> str:
    """``default``, or the orientation resolutions of the verifier configuration stored with the verdicts.

    ``default`` also when a configuration is stored but its resolutions are the default ones.
    """
    cfg = verifier_config_of(cert)
    if cfg is None or _resolution_label(cfg) == _DEFAULT_RESOLUTION:
        return "default"
    return _resolution_label(cfg)


def default_reverify(cert: Certificate) -> str:
    """The verifier re-run at its default configuration (what ``certgrasp verify`` does): verdicts."""
    if verifier_config_of(cert) is None:
        return "CERTIFIED (same config)"
    if config_label(cert) == "default":
        return "CERTIFIED (same resolution)"
    res = cert.reverify(VerifierConfig(), compare=False)  # another resolution: another set
    if res.is_certified:
        return "CERTIFIED"
    return "; ".join(f"{k} {v['verdict']}" for k, v in res.verdicts().items() if v["verdict"] != "CERTIFIED")


#: Columns filled only for certified instances.
_CERTIFIED_ONLY = FIELDS[FIELDS.index("init_theta_lo_deg") : FIELDS.index("certificate") + 1]
#: CSV columns read back as numbers by :func:`read_rows` (the others stay strings).
_NUMERIC = ("fingers", "steps", "specs_tried", "iterations", "build_s", "solve_s", "verify_s", "total_s")


def read_rows(path: str | Path) -> list[dict]:
    """The rows of a ``bench_certify.csv`` with ``certified`` as bool and the timing columns as numbers."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    missing = [k for k in FIELDS if rows and k not in rows[0] and k not in _OPTIONAL]
    if missing:
        raise SystemExit(f"error: {path} is not a bench_certify CSV (missing columns {missing})")
    for r in rows:
        for k in _OPTIONAL:
            r.setdefault(k, "")
        if r["certified"] not in ("True", "False"):
            raise SystemExit(f"error: {path}: bad 'certified' value {r['certified']!r}")
        r["certified"] = r["certified"] == "True"
        for k in _NUMERIC:
            r[k] = float(r[k]) if "." in r[k] else int(r[k])
        if not r["certified"]:
            r.update({k: "" for k in _CERTIFIED_ONLY})  # (files of earlier versions reported them)
    return rows


#: Columns added when a continued row (``--skip-specs``) is merged with the row it continues.
_SUMMED = ("specs_tried", "iterations", "build_s", "solve_s", "verify_s", "total_s")


def merge_continued(rows: list[dict]) -> list[dict]:
    """One row per (shape, N): a later row of an uncertified instance continues it (see the module doc).

    The merged row keeps the first row's place and takes the later row's outcome, with the summed
    columns added. A later row for an instance that is already certified is refused.
    """
    merged: dict[tuple[str, int], dict] = {}
    for r in rows:
        key = (r["shape"], r["fingers"])
        prev = merged.get(key)
        if prev is None:
            merged[key] = dict(r)
            continue
        if prev["certified"]:
            raise SystemExit(
                f"error: {key[0]} N={key[1]} is certified in an earlier CSV; nothing to continue"
            )
        sums = {k: round(prev[k] + r[k], 3) for k in _SUMMED}
        history = "; ".join(h for h in (prev.get("history", ""), r.get("history", "")) if h)
        merged[key] = {**r, **sums, "history": history}
    return list(merged.values())


def supersede(rows: list[dict], reruns: list[dict]) -> list[dict]:
    """``rows`` with every instance of ``reruns`` replaced by its re-run row (in place); new ones appended."""
    by_key = {(r["shape"], r["fingers"]): r for r in reruns}
    if len(by_key) != len(reruns):
        raise SystemExit("error: --rerun lists an instance twice")
    out = [by_key.pop((r["shape"], r["fingers"]), r) for r in rows]
    return out + [r for r in reruns if (r["shape"], r["fingers"]) in by_key]


def _verifier_cell(r: dict) -> str:
    """``default``, or the finer resolution the verdicts came from and what the default one says."""
    if r["verifier_config"] in ("", "default", _DEFAULT_RESOLUTION):  # (the last: rows of earlier versions)
        return "default"
    return f"finer ({r['verifier_config']}); at default: {r['default_reverify']}"


def _cell(r: dict, key: str) -> str:
    return "" if r[key] in ("", None) else str(r[key])


def summary(rows: list[dict]) -> str:
    """Markdown: per-instance table, then time-to-certificate statistics per finger count."""
    lines = [
        "| shape | N | T | rule | th1 deg | specs | status | certified | iters | bin/rows | build s "
        "| solve s | verify s | total s | init θ (deg) | box ±mm,±mm,±deg | final mm/deg | check | verifier "
        "| reason |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ok = r["certified"]
        init = (
            f"{r['init_theta_lo_deg']}..{r['init_theta_hi_deg']}"
            if ok and r["init_theta_lo_deg"] != ""
            else ""
        )
        bx = f"{r['box_x_mm']},{r['box_y_mm']},{r['box_theta_deg']}" if ok and r["box_x_mm"] != "" else ""
        err = f"{r['final_err_mm']}/{r['final_err_deg']}" if ok and r["final_err_mm"] != "" else ""
        size = f"{r['n_binary']}/{r['n_rows']}" if r["n_binary"] not in ("", None) else ""
        check = (
            f"{r['check_failures']}/{r['check_poses']} {r['observable_check']}"
            if r["check_poses"] != ""
            else ""
        )
        verifier = "" if not ok else _verifier_cell(r)
        lines.append(
            f"| {r['shape']} | {r['fingers']} | {r['steps']} | {r['rule']} | {_cell(r, 'theta1_deg')} | "
            f"{r['specs_tried']} | {r['status']} | {'yes' if r['certified'] else 'no'} | {r['iterations']} | "
            f"{size} | {r['build_s']} | {r['solve_s']} | {r['verify_s']} | {r['total_s']} | {init} | {bx} | "
            f"{err} | {check} | {verifier} | {'' if r['certified'] else r['reason'][:160]} |"
        )
    lines.append("")
    lines += counts(rows)
    runs = [r for r in rows if r.get("history") and "goal grasp" not in r["reason"]]
    if runs:
        lines += [
            "",
            "Solve + verify rounds (every spec tried, in order) of the instances that reached the MIP:",
            "",
        ]
        lines += [f"* {r['shape']} N={r['fingers']}: {r['history']}" for r in runs]
    return "\n".join(lines)


def counts(rows: list[dict]) -> list[str]:
    """Certified counts (library / random) and time to a verified certificate per finger count."""
    out = []
    for n in sorted({r["fingers"] for r in rows}):
        tried = [r for r in rows if r["fingers"] == n]
        ok = [r for r in tried if r["certified"]]
        rnd = [r for r in tried if r["shape"].startswith("random-")]
        rnd_ok = [r for r in rnd if r["certified"]]
        parts = f"N = {n}: {len(ok)} of {len(tried)} certified"
        if rnd:
            parts += f" (random polygons: {len(rnd_ok)} of {len(rnd)})"
        if ok:
            tt = np.array([r["total_s"] for r in ok])
            b, s, v = (sum(r[k] for r in ok) for k in ("build_s", "solve_s", "verify_s"))
            tot = float(tt.sum())
            rest = max(tot - b - s - v, 0.0)  # goal screening between the solves, bookkeeping
            parts += (
                f"; time to a verified certificate: median {np.median(tt):.1f} s, 90th percentile "
                f"{np.percentile(tt, 90):.1f} s, max {tt.max():.1f} s; shares of the total: build "
                f"{100 * b / tot:.0f} %, solve {100 * s / tot:.0f} %, verify (with its wedge search) "
                f"{100 * v / tot:.0f} %, other {100 * rest / tot:.0f} %"
            )
        out.append(parts)
    return out


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--shapes", nargs="*", default=None, help="library shapes (default: all)")
    p.add_argument("--fingers", nargs="*", type=int, default=[2, 3, 4])
    p.add_argument("--random", type=int, default=12, help="number of seeded random polygons random:0..K-1:V")
    p.add_argument(
        "--seeds",
        nargs="*",
        type=int,
        default=None,
        help="random polygon seeds to run, in this order (default: 0..K-1 from --random)",
    )
    p.add_argument("--random-vertices", type=int, default=RANDOM_VERTICES, help="V (default: %(default)s)")
    p.add_argument("--random-fingers", nargs="*", type=int, default=[2, 3, 4])
    p.add_argument("--spec", choices=("shipped", "library", "fixed"), default="shipped")
    p.add_argument(
        "--max-specs", type=int, default=None, help="at most this many candidate specs per instance"
    )
    p.add_argument(
        "--skip-specs",
        type=int,
        default=0,
        help="start each candidate list after its first K specs (continues an earlier run; see above)",
    )
    p.add_argument("--steps", type=int, default=5, help="--spec fixed: number of steps T")
    p.add_argument(
        "--theta0",
        type=float,
        nargs="*",
        default=[22.5, 15.0, 7.5],
        help="--spec fixed: th_1 values in degrees, tried largest first (default: 22.5 15 7.5)",
    )
    p.add_argument("--rule", choices=("isolating", "antipodal", "both"), default="both", help="--spec fixed")
    p.add_argument("--time-limit", type=float, default=15.0, help="--spec fixed: seconds per MIP solve")
    p.add_argument("--refinements", type=int, default=2, help="--spec fixed: re-solves after a rejection")
    p.add_argument("--n-check", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/bench_certify")
    p.add_argument(
        "--summarize",
        nargs="+",
        default=None,
        metavar="CSV",
        help="only merge these bench_certify.csv files into one CSV and table in --out; no solving",
    )
    p.add_argument(
        "--rerun",
        nargs="*",
        default=[],
        metavar="CSV",
        help="with --summarize: rows of these CSVs (re-runs) replace the same instances' rows",
    )
    add_executor_arguments(p)
    args = p.parse_args(argv)
    if args.max_specs is not None and args.max_specs < 1:
        p.error(f"--max-specs must be >= 1, got {args.max_specs}")
    if args.skip_specs < 0:
        p.error(f"--skip-specs must be >= 0, got {args.skip_specs}")
    if args.seeds is not None and any(k < 0 for k in args.seeds):
        p.error("--seeds must be >= 0")
    if args.random < 0 or args.random_vertices < 3:
        p.error("--random must be >= 0 and --random-vertices >= 3")
    if any(n < 2 for n in args.fingers + args.random_fingers):
        p.error("finger counts must be >= 2")
    return args


def write_results(out: Path, rows: list[dict]) -> str:
    """Write ``bench_certify.csv`` and ``bench_certify.md`` to ``out`` atomically; returns the summary."""
    atomic_write_csv(out / "bench_certify.csv", rows, FIELDS)
    text = summary(rows)
    atomic_write(out / "bench_certify.md", text + "\n")
    return text


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; write ``bench_certify.csv``, ``bench_certify.md`` and certificates to ``--out``."""
    args = parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.summarize:
        rows = merge_continued([r for path in args.summarize for r in read_rows(path)])
        rows = supersede(rows, [r for path in args.rerun for r in read_rows(path)])
        print(write_results(out, rows))
        return 0
    jobs = build_instances(args)
    rows, order = [], []
    tasks = [Task(f"{k}", run_instance, (inst, args.n_check, args.seed, out)) for k, inst in enumerate(jobs)]
    with open(out / "bench_certify.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        for result in run_tasks(tasks, executor_config(args, "bench certify")):  # rows as tasks finish
            inst = jobs[int(result.key)]
            row = result.value if result.ok else failed_row(inst, result)
            rows.append(row)
            order.append(int(result.key))
            writer.writerow(row)
            fh.flush()
            atomic_write(out / "bench_certify.md", summary(rows) + "\n")  # partial results survive a stop
    rows = [row for _, row in sorted(zip(order, rows, strict=True), key=lambda kr: kr[0])]  # job order
    text = write_results(out, rows)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

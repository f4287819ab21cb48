"""Benchmark of the certification pipeline: shapes × finger counts → CSV + markdown summary.

For every instance: MIP size, build / solve / verify seconds, refinement iterations, status, the
certified initial set (orientation range and inscribed box) and the final error bound; for every
certified instance a geometric cross-check independent of physics and of the verifier:

* ``n_check`` poses sampled (seeded) from the certified initial set: each is collision-free at the
  first waypoint and, in its own orientation slice, lies in a *bounded* free component (shapely union
  of the exact-disk C-obstacles);
* observability: a search over poses consistent with the final finger positions
  (:func:`certifier.mip.grasp_geometry.other_consistent_pose`) finds only the goal up to symmetry.

Usage::

    .venv/bin/python scripts/bench_certify.py --out out/bench --time-limit 30
    .venv/bin/python scripts/bench_certify.py --shapes square T --fingers 3 4 --random 0
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Point, box
from tqdm import tqdm

from certifier.certify import CertifyOptions, certify
from certifier.geometry import get_shape, shape_names
from certifier.mip.grasp import GraspConfig
from certifier.mip.grasp_geometry import other_consistent_pose
from certifier.mip.solve import SolverOptions

FIELDS = [
    "shape",
    "fingers",
    "steps",
    "rule",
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
    "reason",
]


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


def run_instance(shape, n_fingers: int, args) -> dict:
    """Certify one instance (isolating rule first; the antipodal rule if the isolating MIP is infeasible)."""
    rules = ["isolating", "antipodal"] if args.rule == "both" else [args.rule]
    t0 = time.perf_counter()
    result, rule, theta0 = None, rules[0], args.theta0[0]
    build = solve = verify = 0.0
    n_iter = 0
    cache: dict = {}  # screened goal grasps, shared by the trials of this instance
    for theta0 in args.theta0:  # largest first: the first certified value is the reported th_1
        for rule in rules:
            cfg = GraspConfig(
                n_fingers=n_fingers, n_steps=args.steps, theta0=math.radians(theta0), limit_rule=rule
            )
            opts = CertifyOptions(
                grasp=cfg,
                solver=SolverOptions(time_limit=args.time_limit, seed=args.seed),
                max_refinements=args.refinements,
            )
            result = certify(shape, opts, goal_cache=cache)
            build, solve, verify = (
                build + result.build_seconds,
                solve + result.solve_seconds,
                verify + result.verify_seconds,
            )
            n_iter += len(result.iterations)
            if result.certified or not (
                result.iterations and result.iterations[0].mip_status == "infeasible"
            ):
                break
        if (
            result.certified
            or result.certificate is None
            and "form-closure" in result.reason
            or "observable" in result.reason
            and result.certificate is None
        ):
            break  # certified, or no goal grasp at all (independent of th_1)
    row = {k: "" for k in FIELDS}
    row.update(
        shape=shape.name,
        fingers=n_fingers,
        steps=args.steps,
        rule=rule,
        certified=result.certified,
        iterations=n_iter,
        build_s=round(build, 3),
        solve_s=round(solve, 3),
        verify_s=round(verify, 3),
        total_s=round(time.perf_counter() - t0, 3),
        theta1_deg=theta0 if result.certified else "",
        status=result.iterations[-1].mip_status if result.iterations else "no-model",
        reason=result.reason[:300],
    )
    cert = result.certificate
    if cert is not None:
        st = cert.solver_stats
        row.update(n_binary=st.get("n_binary"), n_continuous=st.get("n_continuous"), n_rows=st.get("n_rows"))
        if cert.final_error_bound is not None:
            row.update(
                final_err_mm=round(cert.final_error_bound[0] * 1e3, 4),
                final_err_deg=round(math.degrees(cert.final_error_bound[1]), 4),
            )
        if cert.initial_set is not None:
            lo, hi = cert.initial_set.theta_range
            row.update(
                init_theta_lo_deg=round(math.degrees(lo), 3), init_theta_hi_deg=round(math.degrees(hi), 3)
            )
            if cert.initial_set.inscribed_box is not None:
                hx, hy, ht = cert.initial_set.inscribed_box.half_widths
                row.update(
                    box_x_mm=round(hx * 1e3, 3),
                    box_y_mm=round(hy * 1e3, 3),
                    box_theta_deg=round(math.degrees(ht), 3),
                )
        if result.certified:
            if args.out:
                cert.to_json(Path(args.out) / f"cert_{shape.name}_N{n_fingers}.json")
            n, fails = cross_check(cert, args.n_check, args.seed)
            row.update(check_poses=n, check_failures=fails)
            other = other_consistent_pose(cert.shape, cert.waypoints[-1], cert.finger_radius)
            row.update(
                observable_check="only goal" if other is None else f"other pose {np.round(other, 4).tolist()}"
            )
    return row


def summary(rows: list[dict]) -> str:
    """Markdown: per-instance table, then time-to-certificate statistics per finger count."""
    lines = [
        "| shape | N | rule | status | certified | th1 deg | iters | bin/rows | build s | solve s | verify s "
        "| total s | "
        "init θ (deg) | box ±mm,±mm,±deg | final mm/deg | check | reason |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['shape']} | {r['fingers']} | {r['rule']} | {r['status']} | "
            f"{'yes' if r['certified'] else 'no'} | "
            f"{r['theta1_deg']} | {r['iterations']} | {r['n_binary']}/{r['n_rows']} | {r['build_s']} | "
            f"{r['solve_s']} | {r['verify_s']} | "
            f"{r['total_s']} | {r['init_theta_lo_deg']}..{r['init_theta_hi_deg']} | "
            f"{r['box_x_mm']},{r['box_y_mm']},{r['box_theta_deg']} | "
            f"{r['final_err_mm']}/{r['final_err_deg']} | "
            f"{r['check_failures']}/{r['check_poses']} {r['observable_check']} | "
            f"{'' if r['certified'] else r['reason'][:120]} |"
        )
    lines.append("")
    for n in sorted({r["fingers"] for r in rows}):
        ok = [r for r in rows if r["fingers"] == n and r["certified"]]
        tried = [r for r in rows if r["fingers"] == n]
        if not ok:
            lines.append(f"N = {n}: 0 of {len(tried)} instances certified")
            continue
        tt = np.array([r["total_s"] for r in ok])
        b, s, v = (sum(r[k] for r in ok) for k in ("build_s", "solve_s", "verify_s"))
        tot = b + s + v
        lines.append(
            f"N = {n}: {len(ok)} of {len(tried)} certified; time to a verified certificate: median "
            f"{np.median(tt):.1f} s, 90th percentile {np.percentile(tt, 90):.1f} s; shares: build "
            f"{100 * b / tot:.0f} %, solve {100 * s / tot:.0f} %, verify {100 * v / tot:.0f} %"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and write ``bench_certify.csv`` and ``bench_certify.md`` into ``--out``."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--shapes", nargs="*", default=None, help="library shapes (default: all)")
    p.add_argument("--fingers", nargs="*", type=int, default=[2, 3, 4])
    p.add_argument("--random", type=int, default=12, help="number of seeded random polygons random:0..K-1")
    p.add_argument("--random-fingers", nargs="*", type=int, default=[4])
    p.add_argument("--steps", type=int, default=5)
    p.add_argument(
        "--theta0",
        type=float,
        nargs="*",
        default=[22.5, 15.0, 7.5],
        help="th_1 values in degrees, tried largest first until one certifies (default: 22.5 15 7.5)",
    )
    p.add_argument("--rule", choices=("isolating", "antipodal", "both"), default="both")
    p.add_argument("--time-limit", type=float, default=15.0, help="seconds per MIP solve")
    p.add_argument("--refinements", type=int, default=2)
    p.add_argument("--n-check", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/bench")
    args = p.parse_args(argv)
    args.theta0 = sorted(args.theta0, reverse=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [
        (get_shape(s), n)
        for s in (args.shapes if args.shapes is not None else shape_names())
        for n in args.fingers
    ]
    jobs += [(get_shape(f"random:{k}"), n) for k in range(args.random) for n in args.random_fingers]
    rows = []
    with open(out / "bench_certify.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        for shape, n in tqdm(jobs, desc="bench certify"):
            row = run_instance(shape, n, args)
            rows.append(row)
            writer.writerow(row)
            fh.flush()
    text = summary(rows)
    (out / "bench_certify.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark of cage synthesis (thesis Fig. 2-13): seeded random polygons with 2, 3 and 4 fingers.

For every instance: model size, Pyomo build time, HiGHS solve time (wall time of the solver call,
which includes Pyomo's translation to HiGHS), MIP status, and the independent verifier's verdict and
time on every cage found. Writes ``results.csv``, ``solve_time_hist.png`` and ``time_vs_complexity.png``
under ``--out`` and prints median / 90th percentile solve times per finger count.

    .venv/bin/python -m scripts.bench.cage --seeds 30 --time-limit 6 --library
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from certifier.geometry import Shape, get_shape, random_polygon, shape_names
from certifier.jsonio import atomic_write
from certifier.mip.cage import CageOptions, synthesize_cage
from certifier.mip.solve import SolverOptions
from certifier.verify import verify_cage
from scripts.common import use_file_backend


@dataclass(frozen=True)
class BenchConfig:
    """Benchmark settings (one place for every number)."""

    seeds: int = 30
    fingers: tuple[int, ...] = (2, 3, 4)
    n_vertices: int = 8
    n_slices: int = 7
    time_limit: float = 6.0
    library: bool = True
    out: str = "out/bench_cage"


@dataclass
class Row:
    """One benchmark instance."""

    shape: str
    seed: int
    n_parts: int
    n_fingers: int
    n_slices: int
    n_binary: int
    n_continuous: int
    n_rows: int
    build_s: float
    solve_s: float
    status: str
    timed_out: bool
    verdict: str
    verify_s: float
    mip_limits_deg: str
    verifier_extent_deg: str
    verifier_reason: str


def _instances(cfg: BenchConfig) -> list[tuple[Shape, int]]:
    shapes: list[tuple[Shape, int]] = [
        (random_polygon(s, n_vertices=cfg.n_vertices), s) for s in range(cfg.seeds)
    ]
    if cfg.library:
        shapes += [(get_shape(n), -1) for n in shape_names()]
    return shapes


def _deg(pair: tuple[float, float] | None) -> str:
    return "" if pair is None else f"[{math.degrees(pair[0]):.1f}, {math.degrees(pair[1]):.1f}]"


def run_instance(shape: Shape, seed: int, n: int, cfg: BenchConfig) -> Row:
    """Synthesise one cage and verify it independently."""
    opts = CageOptions(n_slices=cfg.n_slices, solver=SolverOptions(time_limit=cfg.time_limit))
    sol = synthesize_cage(shape, n, opts)
    st = sol.solve
    verdict, vs, extent, reason = "", 0.0, None, ""
    if sol.found:
        res = verify_cage(shape, sol.slots)
        verdict, vs, extent, reason = res.verdict.value, res.seconds, res.theta_extent, res.reason
    return Row(
        shape=shape.name,
        seed=seed,
        n_parts=len(shape.parts),
        n_fingers=n,
        n_slices=cfg.n_slices,
        n_binary=st.n_binary if st else 0,
        n_continuous=st.n_continuous if st else 0,
        n_rows=st.n_rows if st else 0,
        build_s=st.build_seconds if st else 0.0,
        solve_s=st.solve_seconds if st else 0.0,
        status=sol.status,
        timed_out=sol.timed_out,
        verdict=verdict,
        verify_s=vs,
        mip_limits_deg=_deg(sol.limits),
        verifier_extent_deg=_deg(extent),
        verifier_reason=reason[:200],
    )


def summarise(rows: list[Row]) -> str:
    """Per finger count: instances, found / infeasible / timed out, verdicts, median and p90 solve time."""
    lines = []
    for n in sorted({r.n_fingers for r in rows}):
        sub = [r for r in rows if r.n_fingers == n]
        t = np.array([r.solve_s for r in sub])
        counts = {s: sum(r.status == s for r in sub) for s in ("found", "infeasible", "timed_out", "error")}
        ver = {v: sum(r.verdict == v for r in sub) for v in ("CERTIFIED", "REFUTED", "UNKNOWN")}
        lines.append(
            f"N={n}: {len(sub)} instances; found {counts['found']}, infeasible {counts['infeasible']}, "
            f"timed out {counts['timed_out']}, error {counts['error']}; verifier on found: "
            f"CERTIFIED {ver['CERTIFIED']}, REFUTED {ver['REFUTED']}, UNKNOWN {ver['UNKNOWN']}; "
            f"solve time median {np.median(t):.2f} s, p90 {np.percentile(t, 90):.2f} s"
        )
    build = sum(r.build_s for r in rows)
    total = build + sum(r.solve_s for r in rows)
    lines.append(
        f"Pyomo build time {build:.1f} s of {total:.1f} s build+solve "
        f"({100 * build / max(total, 1e-9):.1f} %);"
        " Pyomo->HiGHS translation is inside the solve wall time"
    )
    return "\n".join(lines)


def plot(rows: list[Row], out: Path) -> None:
    """Histogram of solve times per finger count; solve time against model binaries."""
    import matplotlib.pyplot as plt

    from certifier.plotting import save as save_figure

    fingers = sorted({r.n_fingers for r in rows})
    fig, ax = plt.subplots(figsize=(6, 4))
    t_all = [r.solve_s for r in rows]
    bins = np.logspace(np.log10(max(min(t_all), 1e-3)), np.log10(max(t_all) + 1e-3), 20)
    ax.hist(
        [[r.solve_s for r in rows if r.n_fingers == n] for n in fingers],
        bins=bins,
        stacked=True,
        label=[f"N = {n}" for n in fingers],
    )
    ax.set_xscale("log")
    ax.set_xlabel("solve time [s] (time limit hits at the right edge)")
    ax.set_ylabel("instances")
    ax.set_title("Cage synthesis: solve-time histogram")
    ax.legend()
    save_figure(fig, out / "solve_time_hist.png")

    fig, ax = plt.subplots(figsize=(6, 4))
    markers = {"found": "o", "infeasible": "x", "timed_out": "^", "error": "s"}
    for n in fingers:
        for status, mk in markers.items():
            sub = [r for r in rows if r.n_fingers == n and r.status == status]
            if sub:
                ax.scatter(
                    [r.n_binary for r in sub],
                    [r.solve_s for r in sub],
                    marker=mk,
                    s=22,
                    color=f"C{fingers.index(n)}",
                    label=f"N={n} {status}",
                )
    ax.set_yscale("log")
    ax.set_xlabel("problem complexity γ = number of binaries")
    ax.set_ylabel("solve time [s]")
    ax.set_title("Solve time vs problem complexity")
    ax.legend(fontsize=6, ncol=2)
    save_figure(fig, out / "time_vs_complexity.png")


def agreement(cfg: BenchConfig, per_shape: int = 40, seed: int = 0) -> list[dict]:
    """Verification mode vs the verifier on random finger placements around every library shape.

    Fingers are drawn on the object's boundary offset by ``U(0.5, 4) mm``, roughly evenly spaced along it
    with seeded jitter; placements in collision are skipped. Each placement the verifier CERTIFIES is given to
    :func:`check_cage_mip` with the default options and, if rejected, with finer slices, smaller margins
    and the arbitrary-loop extension
    (to tell which sufficient condition is the stricter one).
    """
    from certifier.mip.cage import check_cage_mip
    from certifier.verify.exact import finger_clearances

    rng = np.random.default_rng(seed)
    out = []
    fine = CageOptions(
        n_slices=13,
        theta_max=math.pi / 2,
        overlap_margin=1e-4,
        cap_margin=1e-4,
        ray_margin=1e-4,
        arbitrary_loop=True,
        solver=SolverOptions(time_limit=cfg.time_limit),
    )
    default = CageOptions(n_slices=cfg.n_slices, solver=SolverOptions(time_limit=cfg.time_limit))
    for name in tqdm(shape_names(), desc="agreement", file=sys.stderr):
        shape = get_shape(name)
        for _ in range(per_shape):
            n = int(rng.integers(3, 5))
            ring = shape.polygon.buffer(float(rng.uniform(5e-4, 4e-3)), quad_segs=4).exterior
            t = (np.arange(n) + rng.uniform(-0.3, 0.3, n) + rng.uniform()) / n % 1.0
            f = np.array([ring.interpolate(float(x), normalized=True).coords[0] for x in t])
            if finger_clearances(shape, f, 0.0, np.zeros(3))[0].min() < 1e-6:
                continue
            v = verify_cage(shape, f)
            if v.verdict.value != "CERTIFIED":
                continue
            a = check_cage_mip(shape, f, default)
            b = a if a.found else check_cage_mip(shape, f, fine)
            out.append(
                {
                    "shape": name,
                    "n": n,
                    "fingers": f.round(5).tolist(),
                    "default": a.status,
                    "fine": b.status,
                    "extent_deg": _deg(v.theta_extent),
                }
            )
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and write the CSV, the figures and the summary."""
    use_file_backend()
    d = BenchConfig()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=d.seeds, help=f"random polygons (default {d.seeds})")
    ap.add_argument("--fingers", type=int, nargs="+", default=list(d.fingers))
    ap.add_argument("--vertices", type=int, default=d.n_vertices)
    ap.add_argument("--slices", type=int, default=d.n_slices)
    ap.add_argument("--time-limit", type=float, default=d.time_limit, help="per-instance solver limit [s]")
    ap.add_argument("--no-library", action="store_true", help="skip the library shapes")
    ap.add_argument("--out", default=d.out)
    ap.add_argument(
        "--agreement",
        type=int,
        default=0,
        metavar="K",
        help="instead: K random placements per library shape, verifier vs MIP verification mode",
    )
    a = ap.parse_args(argv)
    cfg = BenchConfig(
        seeds=a.seeds,
        fingers=tuple(a.fingers),
        n_vertices=a.vertices,
        n_slices=a.slices,
        time_limit=a.time_limit,
        library=not a.no_library,
        out=a.out,
    )
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.agreement:
        import json

        res = agreement(cfg, per_shape=a.agreement)
        atomic_write(out / "agreement.json", json.dumps(res, indent=1) + "\n")
        acc = sum(r["default"] == "found" for r in res)
        fine = sum(r["fine"] == "found" for r in res)
        print(
            f"{len(res)} verifier-CERTIFIED placements; MIP verification mode accepts {acc} with the default "
            f"options, {fine} with finer slices / smaller margins"
        )
        for name in shape_names():
            sub = [r for r in res if r["shape"] == name]
            if sub:
                print(
                    f"  {name}: {len(sub)} certified, accepted {sum(r['default'] == 'found' for r in sub)} / "
                    f"fine {sum(r['fine'] == 'found' for r in sub)}"
                )
        return 0
    jobs = [(s, seed, n) for s, seed in _instances(cfg) for n in cfg.fingers]
    rows: list[Row] = []
    t0 = time.perf_counter()
    with open(out / "results.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(Row.__dataclass_fields__))
        writer.writeheader()
        for shape, seed, n in tqdm(jobs, desc="cage bench", file=sys.stderr):
            row = run_instance(shape, seed, n, cfg)
            rows.append(row)
            writer.writerow(asdict(row))
            fh.flush()
    plot(rows, out)
    text = summarise(rows) + f"\nwall time {time.perf_counter() - t0:.0f} s; config {cfg}"
    atomic_write(out / "summary.txt", text + "\n")
    print(text)
    bad = [r for r in rows if r.verdict == "REFUTED"]
    for r in bad:
        print(f"REFUTED: {r.shape} N={r.n_fingers}: {r.verifier_reason}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

"""Simulation validation of the shipped certificates (the thesis' Fig. 3-8/3-9 experiment).

For every library shape with a shipped certificate: the certified expert runs from ``--episodes``
initial poses drawn from the certified initial set, and from the same number drawn from pose boxes
``k`` times the certified set's extent (``k`` in ``--scales``; box half-widths are the set's largest
|x|, |y| and |θ|, the orientation at most ±180°) to show where the guarantee ends; the in-set poses
are also run to completion (no early success termination) to compare the final error with the
certified bound. Writes ``episodes.csv`` (every episode), ``summary.csv`` (one row per shape and pose set) and
``validation.png`` (success rate against the box scale, and the distribution of the final pose
error of the completed in-set runs) to ``--out``. ``--files`` validates certificate files instead
(each loaded only if its verdicts are all CERTIFIED; the rows are named by the file's stem).

The episodes run on ``--env-id`` (default :data:`grasp_env.LATEST_ENV_ID`); ``--compare-env-id``
runs the in-set poses once more on another id (row ``certified on ID``, e.g. the ``-v0`` physics).
Every row records the CPU seconds of this process and the control steps it took, so the two ids'
costs are compared on the same poses in the same run. ``run.json`` records the command, the
commit and the machine; :mod:`scripts.bench.validate_doc` renders one or more such runs as a page.

    python -m scripts.bench.validate --episodes 200 --seed 0 --out out/validation
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from certifier.jsonio import atomic_write, atomic_write_csv
from scripts.common import use_file_backend


def _degrees(half_width: float) -> float:
    """An orientation half-width in degrees, at most 180 (a scaled every-orientation set)."""
    return min(math.degrees(half_width), 180.0)


def set_extent(initial_set) -> tuple[float, float, float]:
    """Largest |x|, |y| (m) and |θ| (rad) of a sliced initial set."""
    xs = np.concatenate([np.asarray(s.polygon.exterior.coords) for s in initial_set.slices])
    lo, hi = initial_set.theta_range
    return float(np.abs(xs[:, 0]).max()), float(np.abs(xs[:, 1]).max()), float(max(abs(lo), abs(hi)))


def main(argv: list[str] | None = None) -> int:
    """Run the validation and write the table and plot."""
    use_file_backend()
    import matplotlib.pyplot as plt

    from agents.plan_library import library_plan, library_status
    from agents.simulate import simulate
    from certifier.plotting import save as save_figure

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scales", type=float, nargs="+", default=[1.5, 2.0, 3.0, 5.0])
    p.add_argument("--shapes", nargs="+", default=None)
    p.add_argument("--out", default="out/validation")
    p.add_argument("--largest", action="store_true", help="validate the largest-set certificates instead")
    p.add_argument("--files", nargs="+", default=None,
                   help="certificate files to validate instead of shipped ones (rows named by the file stem)")
    p.add_argument("--env-id", default=None, help="environment id (default: grasp_env.LATEST_ENV_ID)")
    p.add_argument("--compare-env-id", default=None,
                   help="also run the in-set poses on this id (e.g. grasp_env/SensorlessGrasp-v0)")
    args = p.parse_args(argv)
    if args.files and (args.shapes or args.largest):
        p.error("--files replaces --shapes and --largest")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.files:
        from certifier.certificate import Certificate

        plans = {Path(f).stem: Certificate.from_json(Path(f), require_certified=True) for f in args.files}
    else:
        shipped = args.shapes or [r["shape"] for r in library_status() if r.get("shipped")]
        plans = {name: None for name in shipped}
    import grasp_env
    from scripts.bench.sets import tree_commit

    env_id = args.env_id or grasp_env.LATEST_ENV_ID
    commit = tree_commit(str(Path(__file__).resolve().parents[2]))  # the code this run imported
    shapes = list(plans)
    summaries, episodes, errors = [], [], {}
    for name in shapes:
        cert = plans[name] or library_plan(name, "largest" if args.largest else "mip")
        ex, ey, eth = set_extent(cert.initial_set)
        sets = [("certified", "certified", 1.0, env_id), ("to completion", "certified", 1.0, env_id)] + [
            (f"box x{k:g}", f"box:{k * ex * 1e3:.4f},{k * ey * 1e3:.4f},{_degrees(k * eth):.4f}", k, env_id)
            for k in args.scales
        ]
        if args.compare_env_id:
            sets.insert(1, (f"certified on {args.compare_env_id}", "certified", 1.0, args.compare_env_id))
        for label, spec, k, run_id in sets:
            outcomes, s = simulate(cert, args.episodes, args.seed, spec, progress=True,
                                   to_completion=label == "to completion", env_id=run_id)
            steps = sum(o.steps for o in outcomes)
            print(f"{name:<10} {label:<10} {s.line()}")
            summaries.append(
                {
                    "shape": name,
                    "pose_set": label,
                    "spec": spec,
                    "scale": k,
                    "env_id": run_id,
                    **{key: val for key, val in asdict(s).items() if key != "interval"},
                    "interval_lo": s.interval[0],
                    "interval_hi": s.interval[1],
                    "crushed": sum(o.crushed for o in outcomes),
                    "control_steps": steps,
                    "ms_per_step": 1e3 * s.cpu_s / steps,
                }
            )
            for o in outcomes:
                episodes.append({"shape": name, "pose_set": label, **asdict(o)})
            if label == "to completion":
                errors[name] = (
                    np.array([o.error_mm for o in outcomes]),
                    np.array([o.error_deg for o in outcomes]),
                )
    for fname, rows in (("summary.csv", summaries), ("episodes.csv", episodes)):
        atomic_write_csv(out / fname, rows)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for name in shapes:
        rows = [r for r in summaries if r["shape"] == name and r["env_id"] == env_id
                and r["pose_set"] != "to completion"]
        ks = [r["scale"] for r in rows]
        rate = np.array([r["rate"] for r in rows])
        lo = rate - np.array([r["interval_lo"] for r in rows])
        hi = np.array([r["interval_hi"] for r in rows]) - rate
        axes[0].errorbar(ks, 100 * rate, yerr=100 * np.vstack([lo, hi]), marker="o", capsize=3, label=name)
        axes[1].hist(errors[name][0], bins=30, alpha=0.6, label=name)
        axes[2].hist(errors[name][1], bins=30, alpha=0.6, label=name)
    axes[0].axvline(1.0, color="k", lw=0.8, ls="--")
    axes[0].set(
        xlabel="pose set (1 = certified set, k = box k x its extent)",
        ylabel="success rate (%)",
        title="expert success, 95% Wilson intervals",
    )
    axes[1].set(
        xlabel="final translation error (mm)", ylabel="episodes", title="in-set error, plan completed"
    )
    axes[2].set(xlabel="final rotation error (deg)", ylabel="episodes", title="in-set error, plan completed")
    for a in axes:
        a.legend(fontsize=8)
    save_figure(fig, out / "validation.png", dpi=120)
    _write_run(out, args, env_id, argv, commit)
    print(f"wrote {out / 'summary.csv'}, {out / 'episodes.csv'}, {out / 'validation.png'}")
    return 0


def _write_run(out: Path, args: argparse.Namespace, env_id: str, argv: list[str] | None, commit: str) -> None:
    """``run.json``: the command, the commit (at the start), the ids and the machine of this run."""
    run = {
        "argv": list(sys.argv[1:] if argv is None else argv),
        "commit": commit,
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
        "env_id": env_id,
        "compare_env_id": args.compare_env_id,
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count(), "load_average_1min_at_end": os.getloadavg()[0]},
    }
    atomic_write(out / "run.json", json.dumps(run, indent=2) + "\n")


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

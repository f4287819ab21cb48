"""Time of the independent verifier (``verify_plan``) on the shipped certificates, by phase.

    nice -n 10 python -m scripts.bench.verify [--plans square largest/T ...] [--repeats 3]
        [--wedge-poses 64] [--config stored|default] [--baseline DIR] [--out out/bench_verify]
        [--doc docs/bench_verify.md]

Every shipped certificate (``agents/plans/*.json`` and ``agents/plans/largest/*.json``, named
``square``, ``largest/square``, ...) is verified ``--repeats`` times with ``verify_plan``: with its
stored verifier configuration (``--config stored``, the default; what ``certgrasp verify`` runs) or
``VerifierConfig()`` (``--config default``), and ``--wedge-poses`` poses of the adversarial wedge search
(64, certify's and the certified-set search's setting; 0 = off). Each run is a fresh process (this
file run as a worker), so caches start cold as in ``certgrasp verify``. Reported per plan: the
work units of :mod:`certifier.verify.limits` (deterministic), the median wall and CPU seconds
(``time.process_time``) and the median CPU seconds of each phase, taken by
timing the verifier's own functions in the same run: the reachable sets (``_advance``: slices,
seeds, flood), the crush proof (``prove_window``), the wedge-risk test (``_wedge_verdict``), the
initial set (``initial_set``), observability (``consistent_pose_search``), the adversarial wedge
search (``wedge_search``) and the rest. ``result`` is a digest of what the verifier returned
(verdicts with reasons, initial set as WKB, error bound, step summaries): equal digests mean
bit-identical results.

``--baseline DIR`` (a checkout of other code, e.g. ``git worktree add /tmp/before main``) verifies
the same certificate files with that code too, alternating run by run with this checkout's, so both
see the same machine load; the table then gives both medians, the speed-up and whether the digests
agree. Writes ``bench_verify.json`` to ``--out`` and the whole ``--doc`` (both atomically); prints
the table.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

#: The verifier's phases: (label, module, function name) of the function timed for it.
PHASES = (
    ("reach", "certifier.verify.plan", "_advance"),
    ("crush", "certifier.verify.plan", "prove_window"),
    ("wedge risk", "certifier.verify.plan", "_wedge_verdict"),
    ("initial set", "certifier.verify.plan", "initial_set"),
    ("observability", "certifier.verify.plan", "consistent_pose_search"),
    ("wedge search", "certifier.verify.crosscheck", "wedge_search"),
)
DEFAULT_DOC = "docs/bench_verify.md"
DEFAULT_OUT = "out/bench_verify"


def plan_names() -> list[str]:
    """Every shipped certificate: ``NAME`` for agents/plans/NAME.json, ``largest/NAME`` for the others."""
    from agents.plan_library import LARGEST_DIR, PLANS_DIR

    return sorted(p.stem for p in PLANS_DIR.glob("*.json")) + sorted(
        f"largest/{p.stem}" for p in LARGEST_DIR.glob("*.json")
    )


def plan_path(name: str) -> Path:
    """The file of a shipped certificate named as in :func:`plan_names`."""
    from agents.plan_library import PLANS_DIR

    path = PLANS_DIR / f"{name}.json"
    if not path.is_file():
        raise SystemExit(f"bench verify: no shipped certificate {name!r} (have: {', '.join(plan_names())})")
    return path


def result_digest(res: Any) -> str:
    """SHA-256 (16 hex digits) of the verdicts, initial set (WKB), error bound and step summaries."""
    import shapely

    h = hashlib.sha256(json.dumps(res.verdicts(), sort_keys=True, default=repr).encode())
    h.update(repr(res.final_error_bound).encode())
    for s in res.steps:
        h.update(repr((s.waypoint, s.substeps, s.slices, s.theta_range, s.max_xy_error, s.area)).encode())
    if res.initial_set is not None:
        for piece in res.initial_set.slices:
            h.update(repr((piece.theta_lo, piece.theta_hi)).encode())
            h.update(shapely.to_wkb(piece.polygon))
        h.update(repr(res.initial_set.inscribed_box).encode())
    return h.hexdigest()[:16]


class _PhaseTimer:
    """Wraps the phase functions of :data:`PHASES` for one run and sums their CPU seconds.

    Nested calls are not double counted: only the outermost timed call of a phase counts."""

    def __init__(self) -> None:
        import importlib

        self.spent = {label: 0.0 for label, _, _ in PHASES}
        self._saved: list[tuple[Any, str, Callable[..., Any]]] = []
        for label, module_name, func in PHASES:
            module = importlib.import_module(module_name)
            original = getattr(module, func, None)
            if original is None:  # another code version without this function: phase not timed
                continue
            self._saved.append((module, func, original))
            setattr(module, func, self._wrap(label, original))

    def _wrap(self, label: str, original: Callable[..., Any]) -> Callable[..., Any]:
        depth = [0]

        def timed(*args: Any, **kwargs: Any) -> Any:
            depth[0] += 1
            t = time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                depth[0] -= 1
                if depth[0] == 0:
                    self.spent[label] += time.process_time() - t

        return timed

    def restore(self) -> None:
        for module, func, original in self._saved:
            setattr(module, func, original)


def run_once(path: str, wedge_poses: int, config_mode: str) -> dict[str, Any]:
    """Verify one certificate file once in this process: seconds, phase seconds, digest, verdicts."""
    from certifier.certificate import Certificate
    from certifier.verify import VerifierConfig, verify_plan

    cert = Certificate.from_json(path)
    base = (cert.verifier_config() if config_mode == "stored" else None) or VerifierConfig()
    config = replace(base, wedge_search_poses=wedge_poses)
    timer = _PhaseTimer()
    try:
        wall, cpu = time.perf_counter(), time.process_time()
        res = verify_plan(cert.shape, cert.waypoints, cert.finger_radius, cert.goal_pose, config)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    finally:
        timer.restore()
    return {
        "wall": wall,
        "cpu": cpu,
        "phases": dict(timer.spent),
        "digest": result_digest(res),
        "intervals": config.plan_theta_intervals,
        "windows": res.invariance.details.get("windows"),
        "work": getattr(res, "work", None),  # work units (certifier.verify.limits), None for older code
        "verdicts": "/".join(
            p.verdict.value[0] for p in (res.invariance, res.convergence, res.observability)
        ),
        "stored_set_confirmed": res.is_certified and cert.mismatch(res) is None,
    }


def _worker(root: Path, path: Path, wedge_poses: int, config_mode: str) -> dict[str, Any]:
    """:func:`run_once` in a fresh process importing the code of the checkout ``root``."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    argv = [sys.executable, str(Path(__file__).resolve()), "--worker", str(path),
            "--wedge-poses", str(wedge_poses), "--config", config_mode]
    done = subprocess.run(argv, env=env, capture_output=True, text=True, cwd=root)
    if done.returncode != 0:
        raise SystemExit(f"bench verify: the run of {path} with {root} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _summary(name: str, runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Medians over the runs of one plan and one code version."""
    digests = sorted({r["digest"] for r in runs})
    last = runs[-1]
    return {
        "plan": name,
        **{k: last[k] for k in ("intervals", "windows", "verdicts", "stored_set_confirmed")},
        "work": last.get("work"),  # deterministic: the same in every run
        "wall": statistics.median(r["wall"] for r in runs),
        "cpu": statistics.median(r["cpu"] for r in runs),
        "phases": {
            label: statistics.median(r["phases"].get(label, 0.0) for r in runs) for label, _, _ in PHASES
        },
        "digest": digests[0] if len(digests) == 1 else "differs: " + ",".join(digests),
        "repeats": len(runs),
        "runs": runs,
    }


def measure(
    name: str, repeats: int, wedge_poses: int, config_mode: str, baseline: Path | None = None
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Verify one shipped certificate ``repeats`` times (and as often with ``baseline``, alternating)."""
    root = Path(__file__).resolve().parents[2]
    path = plan_path(name)
    mine: list[dict[str, Any]] = []
    theirs: list[dict[str, Any]] = []
    for _ in range(repeats):
        if baseline is not None:
            theirs.append(_worker(baseline, path, wedge_poses, config_mode))
        mine.append(_worker(root, path, wedge_poses, config_mode))
    return _summary(name, mine), (_summary(name, theirs) if baseline is not None else None)


def table(rows: list[dict[str, Any]], before: dict[str, dict[str, Any]] | None = None) -> str:
    """Markdown table of :func:`measure` rows (with the earlier run's medians when given)."""
    labels = [label for label, _, _ in PHASES]
    head = ["plan", "intervals", "windows", "verdicts", "work units", "wall s", "CPU s"]
    head += [*(f"{x} s" for x in labels), "other s"]
    if before is not None:
        head += ["CPU s before", "speed-up", "same result"]
    head.append("result")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        other = r["cpu"] - sum(r["phases"].values())
        cells = [
            r["plan"], str(r["intervals"]), str(r["windows"]), r["verdicts"],
            "–" if r.get("work") is None else f"{r['work']:.0f}", f"{r['wall']:.2f}",
            f"{r['cpu']:.2f}", *(f"{r['phases'][x]:.2f}" for x in labels), f"{max(other, 0.0):.2f}",
        ]
        if before is not None:
            old = before.get(r["plan"])
            if old is None:
                cells += ["–", "–", "–"]
            else:
                cells += [f"{old['cpu']:.2f}", f"{old['cpu'] / max(r['cpu'], 1e-9):.2f}×",
                          "yes" if old["digest"] == r["digest"] else "**no**"]
        cells.append(f"`{r['digest']}`")
        lines.append("| " + " | ".join(cells) + " |")
    total = sum(r["cpu"] for r in rows)
    foot = f"\nTotal CPU: {total:.1f} s"
    if before is not None:
        shared = [r for r in rows if r["plan"] in before]
        old = sum(before[r["plan"]]["cpu"] for r in shared)
        new = sum(r["cpu"] for r in shared)
        foot += f"; before: {old:.1f} s over the same plans ({old / max(new, 1e-9):.2f}× faster now)"
    return "\n".join(lines) + "\n" + foot + ".\n"


def document(report: dict[str, Any], argv: list[str]) -> str:
    """The whole markdown page of one run."""
    rows, before = report["rows"], report.get("baseline_rows")
    lines = [
        "# Verifier timing on the shipped certificates",
        "",
        "Generated by `python -m scripts.bench.verify " + " ".join(argv) + "` "
        f"({report['repeats']} run(s) per plan and code version, each in a fresh process, medians; "
        f"`--config {report['config']}`, wedge search {report['wedge_poses']} poses; Python "
        f"{report['python']}; on the project machine: 2 cores shared with other jobs, so the seconds "
        "vary with the load, wall seconds more than CPU seconds).",
        "",
        "Phases (CPU seconds, see the module docstring of `scripts/bench/verify.py`): *reach* = the "
        "reachable sets of all motion windows (slices, seeds, flood fill), *crush* = the crush proof, "
        "*wedge risk* = the vanishing-component test, *initial set*, *observability*, *wedge search* = "
        "the adversarial motion model, *other* = the rest (static start, convergence). *work units* = the "
        "verifier's deterministic work count (`certifier.verify.limits.WorkCosts`; what a "
        "`VerificationLimit(work=...)` bounds, e.g. the certified-set search's per-candidate limit). "
        "*result* is a "
        "digest of the verifier's full result (verdicts with reasons, initial set as WKB, error bound, "
        "step summaries); equal digests mean bit-identical results.",
        "",
    ]
    if before is not None:
        lines += [
            f"*before* = `{report['baseline']}`, run on the same certificate files alternately with "
            "this checkout (same load).",
            "",
        ]
    lines.append(table(rows, None if before is None else {r["plan"]: r for r in before}))
    bad = [r["plan"] for r in rows if not r["stored_set_confirmed"]]
    lines.append(
        "Every stored initial set and error bound confirmed by the re-run (`Certificate.mismatch`)."
        if not bad
        else "Stored set or bound NOT confirmed for: " + ", ".join(bad) + "."
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--plans", nargs="*", default=None, help="shipped plans, e.g. square largest/T (default: all)"
    )
    ap.add_argument("--repeats", type=int, default=3, help="runs per plan (medians are reported)")
    ap.add_argument("--wedge-poses", type=int, default=64, help="poses of the wedge search (0: off)")
    ap.add_argument("--config", choices=("stored", "default"), default="stored",
                    help="the certificate's stored verifier configuration or VerifierConfig()")
    ap.add_argument("--baseline", default=None,
                    help="checkout of other code to time alternately on the same files (before/after)")
    ap.add_argument("--out", default=DEFAULT_OUT, help="directory of bench_verify.json")
    ap.add_argument("--doc", default=DEFAULT_DOC, help="markdown page to write ('-': none)")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)  # one run of one file, JSON out
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.wedge_poses < 0:
        ap.error("--repeats must be at least 1 and --wedge-poses at least 0")
    if args.worker is not None:
        print(json.dumps(run_once(args.worker, args.wedge_poses, args.config)))
        return 0
    from certifier.jsonio import atomic_write

    baseline = None
    if args.baseline is not None:
        baseline = Path(args.baseline).resolve()
        if not (baseline / "certifier" / "verify" / "plan.py").is_file():
            ap.error(f"--baseline {args.baseline}: not a checkout of this project (no certifier/verify)")
    names = args.plans if args.plans else plan_names()
    rows, before = [], []
    for name in names:
        mine, theirs = measure(name, args.repeats, args.wedge_poses, args.config, baseline)
        rows.append(mine)
        msg = (
            f"{name}: {mine['verdicts']} wall {mine['wall']:.2f} s, CPU {mine['cpu']:.2f} s, "
            f"result {mine['digest']}"
        )
        if theirs is not None:
            before.append(theirs)
            msg += f"; before: CPU {theirs['cpu']:.2f} s, result {theirs['digest']}"
        print(msg, flush=True)
    report = {
        "config": args.config,
        "wedge_poses": args.wedge_poses,
        "repeats": args.repeats,
        "python": platform.python_version(),
        "rows": rows,
    }
    if baseline is not None:
        report.update(baseline=str(args.baseline), baseline_rows=before)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "bench_verify.json", json.dumps(report, indent=1))
    print(table(rows, None if baseline is None else {r["plan"]: r for r in before}))
    print(f"wrote {out / 'bench_verify.json'}")
    if args.doc != "-":
        atomic_write(args.doc, document(report, argv))
        print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
        sys.path.pop(0)  # run as a file (a worker): import the project from PYTHONPATH, not scripts/bench
    raise SystemExit(main())

"""Time of the independent verifier (``verify_plan``) on the shipped certificates, by phase.

    nice -n 10 python -m scripts.bench.verify [--plans square largest/T ...] [--repeats 3]
        [--wedge-poses 64] [--config stored|default] [--compare BEFORE.json] [--out out/bench_verify]
        [--doc docs/bench_verify.md]

Every shipped certificate (``agents/plans/*.json`` and ``agents/plans/largest/*.json``, named
``square``, ``largest/square``, ...) is verified ``--repeats`` times with ``verify_plan``: with its
stored verifier configuration (``--config stored``, the default; what ``certgrasp verify`` runs) or
``VerifierConfig()`` (``--config default``), and ``--wedge-poses`` poses of the adversarial wedge search
(64, certify's and the certified-set search's setting; 0 = off). Reported per plan: the median wall
and CPU seconds (``time.process_time``: on a shared machine the CPU time varies less than the wall
time) and the median CPU seconds of each phase, taken by timing the verifier's own functions in the
same run: the reachable sets (``_advance``: slices, seeds, flood), the crush proof
(``prove_window``), the wedge-risk test (``_wedge_verdict``), the initial set (``initial_set``),
observability (``consistent_pose_search``), the adversarial wedge search (``wedge_search``) and the
rest. ``result`` is a digest of what the verifier returned (verdicts with reasons, initial set as
WKB, error bound, step summaries): runs of two code versions with the same digest returned the same
result bit for bit; the table marks a plan whose repeats disagree.

``--compare BEFORE.json`` (the ``bench_verify.json`` of an earlier run, e.g. of the code before a
change, run with this script from another checkout) adds the earlier medians, the speed-up and
whether the digests agree. Writes ``bench_verify.json`` to ``--out`` and the whole ``--doc`` (both
atomically); prints the table.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import statistics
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
            original = getattr(module, func)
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


def measure(name: str, repeats: int, wedge_poses: int, config_mode: str) -> dict[str, Any]:
    """Verify one shipped certificate ``repeats`` times; medians of the wall, CPU and phase seconds."""
    from certifier.certificate import Certificate
    from certifier.verify import VerifierConfig, verify_plan

    cert = Certificate.from_json(plan_path(name))
    base = (cert.verifier_config() if config_mode == "stored" else None) or VerifierConfig()
    config = replace(base, wedge_search_poses=wedge_poses)
    runs = []
    for _ in range(repeats):
        timer = _PhaseTimer()
        try:
            wall, cpu = time.perf_counter(), time.process_time()
            res = verify_plan(cert.shape, cert.waypoints, cert.finger_radius, cert.goal_pose, config)
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        finally:
            timer.restore()
        runs.append({"wall": wall, "cpu": cpu, "phases": dict(timer.spent), "digest": result_digest(res)})
    digests = sorted({r["digest"] for r in runs})
    windows = res.invariance.details.get("windows")
    return {
        "plan": name,
        "intervals": config.plan_theta_intervals,
        "windows": windows,
        "wedge_poses": wedge_poses,
        "verdicts": "/".join(
            p.verdict.value[0] for p in (res.invariance, res.convergence, res.observability)
        ),
        "stored_set_confirmed": res.is_certified and cert.mismatch(res) is None,
        "wall": statistics.median(r["wall"] for r in runs),
        "cpu": statistics.median(r["cpu"] for r in runs),
        "phases": {
            label: statistics.median(r["phases"][label] for r in runs) for label, _, _ in PHASES
        },
        "digest": digests[0] if len(digests) == 1 else "differs: " + ",".join(digests),
        "repeats": repeats,
        "runs": runs,
    }


def table(rows: list[dict[str, Any]], before: dict[str, dict[str, Any]] | None = None) -> str:
    """Markdown table of :func:`measure` rows (with the earlier run's medians when given)."""
    labels = [label for label, _, _ in PHASES]
    head = ["plan", "intervals", "windows", "verdicts", "wall s", "CPU s"]
    head += [*(f"{x} s" for x in labels), "other s"]
    if before is not None:
        head += ["CPU s before", "speed-up", "same result"]
    head.append("result")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        other = r["cpu"] - sum(r["phases"].values())
        cells = [
            r["plan"], str(r["intervals"]), str(r["windows"]), r["verdicts"], f"{r['wall']:.2f}",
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


def document(report: dict[str, Any], before: dict[str, Any] | None, argv: list[str]) -> str:
    """The whole markdown page of one run."""
    rows = report["rows"]
    lines = [
        "# Verifier timing on the shipped certificates",
        "",
        "Generated by `python -m scripts.bench.verify " + " ".join(argv) + "` "
        f"({report['repeats']} run(s) per plan, medians; `--config {report['config']}`, "
        f"wedge search {report['wedge_poses']} poses; Python {report['python']}, on the project machine: "
        "2 cores shared with other jobs, so wall seconds vary with the load and CPU seconds much less).",
        "",
        "Phases (CPU seconds, see the module docstring of `scripts/bench/verify.py`): *reach* = the "
        "reachable sets of all motion windows (slices, seeds, flood fill), *crush* = the crush proof, "
        "*wedge risk* = the vanishing-component test, *initial set*, *observability*, *wedge search* = "
        "the adversarial motion model, *other* = the rest (static start, convergence). "
        "*result* is a digest of the verifier's full result (verdicts with reasons, initial set as WKB, "
        "error bound, step summaries); equal digests mean bit-identical results.",
        "",
    ]
    if before is not None:
        lines += [
            f"*before* is `{before['label']}`: the same script run on that code "
            f"({before['repeats']} repeats, `--config {before['config']}`, wedge search "
            f"{before['wedge_poses']} poses).",
            "",
        ]
    b = None if before is None else {r["plan"]: r for r in before["rows"]}
    lines.append(table(rows, b))
    bad = [r["plan"] for r in rows if not r["stored_set_confirmed"]]
    lines.append(
        "Every stored initial set and error bound confirmed by the re-run (`Certificate.mismatch`)."
        if not bad
        else "Stored set or bound NOT confirmed for: " + ", ".join(bad) + "."
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    from certifier.jsonio import atomic_write

    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--plans", nargs="*", default=None, help="shipped plans, e.g. square largest/T (default: all)"
    )
    ap.add_argument("--repeats", type=int, default=3, help="runs per plan (medians are reported)")
    ap.add_argument("--wedge-poses", type=int, default=64, help="poses of the wedge search (0: off)")
    ap.add_argument("--config", choices=("stored", "default"), default="stored",
                    help="the certificate's stored verifier configuration or VerifierConfig()")
    ap.add_argument("--compare", default=None, help="bench_verify.json of an earlier run (before/after)")
    ap.add_argument("--label", default="this checkout", help="name of this run in a later --compare")
    ap.add_argument("--out", default=DEFAULT_OUT, help="directory of bench_verify.json")
    ap.add_argument("--doc", default=DEFAULT_DOC, help="markdown page to write ('-': none)")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.wedge_poses < 0:
        ap.error("--repeats must be at least 1 and --wedge-poses at least 0")
    before = json.loads(Path(args.compare).read_text()) if args.compare else None
    names = args.plans if args.plans else plan_names()
    rows = []
    for name in names:
        rows.append(measure(name, args.repeats, args.wedge_poses, args.config))
        r = rows[-1]
        print(f"{name}: {r['verdicts']} wall {r['wall']:.2f} s, CPU {r['cpu']:.2f} s, result {r['digest']}",
              flush=True)
    report = {
        "label": args.label,
        "config": args.config,
        "wedge_poses": args.wedge_poses,
        "repeats": args.repeats,
        "python": platform.python_version(),
        "rows": rows,
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "bench_verify.json", json.dumps(report, indent=1))
    print(table(rows, None if before is None else {r["plan"]: r for r in before["rows"]}))
    print(f"wrote {out / 'bench_verify.json'}")
    if args.doc != "-":
        atomic_write(args.doc, document(report, before, argv))
        print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Cost and statistics of the crush proof on the shipped certificates.

    nice -n 10 python -m scripts.bench.crush [--plans square T ...] [--doc docs/crush_proof.md]

Every shipped certificate (``agents/plans/*.json``) is re-verified once with its stored verifier
configuration (``Certificate.reverify``), the crush proof of :mod:`certifier.verify.crush` included
(it is always on). The table gives the verdicts, the whole verification's seconds, the seconds spent
inside the crush proof in the same run (so "without" = total - crush), and the proof's statistics
from the invariance details: windows, components, witness spans, bisection splits, components shown
vacuous (no real pose can enter them), witness sources and the smallest witness clearance. The table
replaces the part of ``--doc`` between the markers ``<!-- bench_crush:start -->`` and
``<!-- bench_crush:end -->`` (written atomically); it is also printed.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import certifier.verify.plan as plan_module
from agents.plan_library import PLANS_DIR, shipped_path
from certifier.certificate import Certificate
from certifier.jsonio import atomic_write

START, END = "<!-- bench_crush:start -->", "<!-- bench_crush:end -->"
DEFAULT_DOC = "docs/crush_proof.md"


def measure(name: str) -> dict[str, object]:
    """Re-verify one shipped certificate; its verdicts, seconds and crush statistics.

    The crush proof's own time is measured by timing every call of ``prove_window`` made by
    ``verify_plan`` in this run (the verdict details hold no timings, so certificates stay
    reproducible).
    """
    cert = Certificate.from_json(shipped_path(name))
    config = cert.verifier_config()
    spent = [0.0]
    original = plan_module.prove_window

    def timed(*args: object, **kwargs: object) -> object:
        t = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - t

    plan_module.prove_window = timed
    try:
        t0 = time.perf_counter()
        res = cert.reverify()
        seconds = time.perf_counter() - t0
    finally:
        plan_module.prove_window = original
    crush = {**(res.invariance.details.get("crush") or {}), "seconds": spent[0]}
    return {
        "plan": name,
        "intervals": 512 if config is None else config.plan_theta_intervals,
        "verdicts": "/".join(
            p.verdict.value[0] for p in (res.invariance, res.convergence, res.observability)
        ),
        "certified": res.is_certified,
        "reason": "" if res.is_certified else res.failure_summary(),
        "seconds": seconds,
        "crush": crush,
    }


def table(rows: list[dict[str, object]]) -> str:
    """Markdown table of :func:`measure` rows."""
    head = (
        "| plan | intervals | verdicts (I/C/O) | verify s | crush s | overhead | windows | components (max) "
        "| witness spans | splits | vacuous | sources prev/goal/pole | min clearance |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        c = r["crush"]
        secs = float(r["seconds"])
        cs = float(c.get("seconds", 0.0))
        src = c.get("sources", {})
        clear = c.get("min_clearance_mm")
        lines.append(
            f"| {r['plan']} | {r['intervals']} | {r['verdicts']} | {secs:.1f} | {cs:.2f} | "
            f"{100 * cs / max(secs - cs, 1e-9):.1f} % | {c.get('windows', '')} | "
            f"{c.get('components', '')} ({c.get('max_components', '')}) | {c.get('witness_spans', '')} | "
            f"{c.get('splits', '')} | {c.get('vacuous_components', '')} | "
            f"{src.get('previous', '')}/{src.get('goal', '')}/{src.get('pole', '')} | "
            f"{'' if clear is None else f'{clear * 1e3:.3g} µm'} |"
        )
    failed = [f"* {r['plan']}: {r['reason']}" for r in rows if not r["certified"]]
    return head + "\n".join(lines) + ("\n\nNot certified:\n" + "\n".join(failed) if failed else "") + "\n"


def write_section(doc: Path, text: str) -> None:
    """Replace the marked section of ``doc`` by ``text`` (atomic write)."""
    body = doc.read_text()
    if START not in body or END not in body:
        raise SystemExit(f"bench_crush: {doc} has no {START} ... {END} section")
    head, rest = body.split(START, 1)
    _, tail = rest.split(END, 1)
    new = f"{head}{START}\n{text}{END}{tail}"
    atomic_write(doc, new)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = sorted(p.stem for p in PLANS_DIR.glob("*.json"))
    ap.add_argument("--plans", nargs="*", default=names, help="shipped plans (default: all)")
    ap.add_argument("--doc", default=DEFAULT_DOC, help="markdown file with the marked table section")
    ap.add_argument("--no-write", action="store_true", help="only print the table")
    args = ap.parse_args(argv)
    rows = []
    for name in args.plans:
        rows.append(measure(name))
        print(f"{name}: {rows[-1]['verdicts']} {float(rows[-1]['seconds']):.1f} s", flush=True)
    text = table(rows)
    print(text)
    if not args.no_write:
        write_section(Path(args.doc), text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

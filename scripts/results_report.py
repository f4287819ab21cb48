"""Write the comparison's tables into docs/results_table.md and the README from evaluation runs.

    .venv/bin/certgrasp evaluate --all --episodes 50 --out out/eval/all
    .venv/bin/python -m scripts.results_report out/eval/all [MORE_RUNS ...]

Reads ``OUT/summary.csv``, ``OUT/episodes.csv`` and the configuration and code lines of
``OUT/results.md`` (written by :func:`agents.evaluate.write_outputs`) of one or more runs (whose
cells must not overlap, e.g. the certified sets at one episode count and the larger sets at
another), and replaces the marked sections (``<!-- results:start -->``
... ``<!-- results:end -->``) of ``--doc`` (the full table, a success matrix per pose set, the
imitation learners' 95 % check, every cell where a learned agent beats the certified expert and
the cage check's outcomes per pose set) and ``--readme`` (the success matrix on the certified sets,
success and cage outcomes per pose set pooled over the shapes, and the same lists), so nothing in
them is typed by hand. The success plot is drawn from
the combined cells and the square's L1 box plot copied, into ``--img``. Files are written
atomically.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluate import markdown_table
from agents.metrics import wilson_interval
from certifier.jsonio import atomic_write

START, END = "<!-- results:start -->", "<!-- results:end -->"
#: Learned agents whose success the issue asks to be at least this on every shipped shape.
IMITATION = ("bc", "dagger")
IMITATION_TARGET = 0.95
#: The success plot drawn from the combined cells, and the L1 box plots copied from the run(s).
SUCCESS_PLOT = "success_vs_uncertainty.png"
L1_PLOTS = ("l1_boxplot_square.png",)
LABELS = {
    "expert": "certified expert",
    "force_closure": "force closure (Ferrari–Canny, open loop)",
    "centroid": "close toward the centroid",
    "goldberg": "Goldberg squeeze (2 fingers as jaws)",
    "random": "random",
    "bc": "behaviour cloning",
    "dagger": "DAgger (expert labeller)",
}


def read_run(out: Path) -> tuple[list[dict[str, Any]], dict[str, Any], str, str]:
    """Summaries (numbers as floats), the evaluation configuration, the code line and the wall time line."""
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise SystemExit(f"results_report: {out / 'summary.csv'} holds no cells")
    for r in rows:
        for k, v in r.items():
            if k not in ("agent", "shape", "pose_set"):
                r[k] = float(v) if v not in ("", "nan") else math.nan
        r["episodes"] = int(r["episodes"])
        r["cage_checked"] = int(r["cage_checked"])
        r["certified_checked"] = int(r["certified_checked"])
    text = (out / "results.md").read_text()
    config, code, wall = {}, "", ""
    for line in text.splitlines():
        if line.startswith("Evaluation wall time"):
            wall = line.split(".")[0]
            config = json.loads(line.split("Configuration: `", 1)[1].rstrip("`"))
        if line.startswith("Code: "):
            code = line[len("Code: "):]
    return rows, config, code, wall


def command_of(config: dict[str, Any], out: Path) -> str:
    """The ``certgrasp evaluate`` command line of a configuration."""
    from certifier.geometry import shape_names

    shapes = ("--all" if list(config["shapes"]) == list(shape_names())
              else "--shapes " + " ".join(config["shapes"]))
    return (f"certgrasp evaluate {shapes} --plan {config['plan']} --agents {' '.join(config['agents'])} "
            f"--pose-sets {' '.join(config['pose_sets'])} --episodes {config['episodes']} "
            f"--certify-episodes {config['certify_episodes']} "
            f"--certify-episodes-learned {config['certify_episodes_learned']} --seed {config['seed']} "
            f"--env-version {env_version_of(config)} --out {out}")


def env_version_of(config: dict[str, Any]) -> str:
    """The environment version of a run's configuration (runs written before the field existed: v0)."""
    return str(config.get("env_version", "v0"))


def _cells(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str], dict[str, Any]]:
    return {(r["agent"], r["shape"], r["pose_set"]): r for r in rows}


def _order(rows: list[dict[str, Any]], key: str) -> list[str]:
    seen: list[str] = []
    for r in rows:
        if r[key] not in seen:
            seen.append(r[key])
    return seen


def success_matrix(rows: list[dict[str, Any]], pose_set: str, ci: bool = False) -> str:
    """Agents × shapes: success rate on ``pose_set`` (with the Wilson 95 % interval when ``ci``)."""
    cells = _cells(rows)
    shapes = _order(rows, "shape")
    lines = ["| agent | " + " | ".join(shapes) + " |", "|---|" + "---|" * len(shapes)]
    for agent in _order(rows, "agent"):
        vals = []
        for shape in shapes:
            c = cells.get((agent, shape, pose_set))
            if c is None:
                vals.append("–")
            elif ci:
                vals.append(f"{100 * c['success_rate']:.0f} [{100 * c['success_lo']:.0f}, "
                            f"{100 * c['success_hi']:.0f}]")
            else:
                vals.append(f"{100 * c['success_rate']:.0f}")
        lines.append(f"| {LABELS.get(agent, agent)} | " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def pooled_table(rows: list[dict[str, Any]]) -> str:
    """Agents × pose sets: successes pooled over the shapes evaluated (k/n, %, Wilson 95 %)."""
    sets = _order(rows, "pose_set")
    lines = ["| agent | " + " | ".join(sets) + " |", "|---|" + "---|" * len(sets)]
    for agent in _order(rows, "agent"):
        vals = []
        for ps in sets:
            group = [r for r in rows if r["agent"] == agent and r["pose_set"] == ps]
            n = sum(r["episodes"] for r in group)
            k = round(sum(r["success_rate"] * r["episodes"] for r in group))
            if n == 0:
                vals.append("–")
                continue
            lo, hi = wilson_interval(k, n)
            vals.append(f"{100 * k / n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}] ({len(group)} shapes)")
        lines.append(f"| {LABELS.get(agent, agent)} | " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def cage_table(rows: list[dict[str, Any]]) -> str:
    """Agents × pose sets: the per-step cage check's episode outcomes pooled over the shapes, as
    kept / proven escape / unproven of the episodes checked (:func:`agents.evaluate.cage_outcome`:
    "escape" only where the verifier refutes the cage after a caged step; "unproven" where some step
    from the first caged one on, or every step, is neither proven caged nor refuted)."""
    sets = _order(rows, "pose_set")
    lines = ["| agent | " + " | ".join(sets) + " |", "|---|" + "---|" * len(sets)]
    for agent in _order(rows, "agent"):
        vals = []
        for ps in sets:
            group = [r for r in rows if r["agent"] == agent and r["pose_set"] == ps and r["cage_checked"] > 0]
            n = sum(r["cage_checked"] for r in group)
            if n == 0:
                vals.append("–")
                continue
            rates = [(r["cage_violation_rate"], r.get("cage_unproven_rate", math.nan)) for r in group]
            if any(math.isnan(v) for pair in rates for v in pair):  # an older run: no unproven column
                vals.append("–")
                continue
            escaped = sum(round(v * r["cage_checked"]) for (v, _), r in zip(rates, group, strict=True))
            unproven = sum(round(u * r["cage_checked"]) for (_, u), r in zip(rates, group, strict=True))
            vals.append(f"{n - escaped - unproven} / {escaped} / {unproven} ({n})")
        lines.append(f"| {LABELS.get(agent, agent)} | " + " | ".join(vals) + " |")
    return ("Cage check per pose set, episodes pooled over the shapes: kept / proven escape / unproven "
            "(episodes checked):\n\n" + "\n".join(lines) + "\n")


def imitation_check(rows: list[dict[str, Any]], pose_set: str = "certified") -> str:
    """Per imitation learner: the shapes where it reaches :data:`IMITATION_TARGET` on ``pose_set``,
    and those it misses."""
    out = []
    for agent in IMITATION:
        group = [r for r in rows if r["agent"] == agent and r["pose_set"] == pose_set]
        if not group:
            out.append(f"- {LABELS[agent]}: not evaluated.")
            continue
        met = [r["shape"] for r in group if r["success_rate"] >= IMITATION_TARGET]
        missed = [f"{r['shape']} {100 * r['success_rate']:.0f} %" for r in group
                  if r["success_rate"] < IMITATION_TARGET]
        out.append(f"- {LABELS[agent]}: ≥ {100 * IMITATION_TARGET:.0f} % on {len(met)} of {len(group)} shapes"
                   + (f"; below on {', '.join(missed)}" if missed else "") + ".")
    return "\n".join(out) + "\n"


def read_episodes(out: Path) -> list[dict[str, Any]]:
    """The rows of ``OUT/episodes.csv`` (empty when the run wrote none)."""
    path = out / "episodes.csv"
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def failure_breakdown(rows: list[dict[str, Any]], episodes: list[dict[str, Any]], episode_steps: int,
                      pose_set: str = "certified") -> str:
    """How the imitation learners' episodes fail where they miss :data:`IMITATION_TARGET` on
    ``pose_set``: crushed (the crush guard ended the episode), ran to the step limit (never
    succeeded while at rest), ended otherwise; the failures' median final L1 error, final finger
    penetration and tracking distance to the certified trajectory, against the successes'."""
    lines = []
    for r in rows:
        if r["agent"] not in IMITATION or r["pose_set"] != pose_set or r["success_rate"] >= IMITATION_TARGET:
            continue
        cell = (r["agent"], r["shape"], pose_set)
        eps = [e for e in episodes if (e["agent"], e["shape"], e["pose_set"]) == cell]
        fail = [e for e in eps if e["success"] == "0"]
        ok = [e for e in eps if e["success"] == "1"]
        if not fail:
            continue
        crushed = sum(e.get("crushed") in ("True", "1") for e in fail)
        limit = sum(int(e["length"]) >= episode_steps for e in fail)

        def med(group: list[dict[str, Any]], key: str) -> str:
            vals = sorted(float(e[key]) for e in group if e.get(key) not in (None, ""))
            return "–" if not vals else f"{1e3 * vals[len(vals) // 2]:.2f}"

        lines.append(
            f"| {LABELS[r['agent']]} | {r['shape']} | {len(fail)}/{len(eps)} | {crushed} | {limit} | "
            f"{len(fail) - crushed - limit} | {med(fail, 'l1_error')} | {med(fail, 'final_penetration')} | "
            f"{med(ok, 'final_penetration')} | {med(fail, 'tracking')} | {med(ok, 'tracking')} |")
    if not lines:
        return ""
    head = ("| agent | shape | failed | crushed | ran to the step limit | ended otherwise | L1 median mm "
            "(failed) | penetration median mm (failed) | (succeeded) | tracking median mm (failed) "
            "| (succeeded) |\n|" + "---|" * 11 + "\n")
    return (f"Where BC or DAgger miss {100 * IMITATION_TARGET:.0f} % on the {pose_set} sets, how the "
            "episodes fail:\n\n" + head + "\n".join(lines) + "\n")


def learned_vs_expert(rows: list[dict[str, Any]]) -> str:
    """Every cell where a learned agent's success exceeds the certified expert's on the same poses,
    marked when the Wilson intervals do not overlap; and the number of cells where it is lower."""
    cells = _cells(rows)
    better, worse, ties = [], 0, 0
    for (agent, shape, ps), c in cells.items():
        e = cells.get(("expert", shape, ps))
        if agent not in IMITATION or e is None:
            continue
        if c["success_rate"] > e["success_rate"]:
            sep = " (intervals separate)" if c["success_lo"] > e["success_hi"] else ""
            better.append(f"{LABELS[agent]} on {shape}, {ps}: {100 * c['success_rate']:.0f} % vs "
                          f"{100 * e['success_rate']:.0f} %{sep}")
        elif c["success_rate"] < e["success_rate"]:
            worse += 1
        else:
            ties += 1
    head = (f"- Learned (BC, DAgger) vs the certified expert, same poses: higher in {len(better)} cells, "
            f"equal in {ties}, lower in {worse}.")
    return head + "".join(f"\n  - {b}" for b in better) + "\n"


@dataclass(frozen=True)
class Run:
    """One evaluation run read back: its directory, cell summaries, configuration, code and wall time
    lines, and episode rows."""

    out: Path
    rows: list[dict[str, Any]]
    config: dict[str, Any]
    code: str
    wall: str
    episodes: list[dict[str, Any]]

    @classmethod
    def read(cls, out: Path) -> Run:
        """:func:`read_run` and :func:`read_episodes` of ``out``."""
        rows, config, code, wall = read_run(out)
        return cls(out, rows, config, code, wall, read_episodes(out))


def provenance(runs: list[Run]) -> str:
    """Which command(s) made the tables, with the code and wall time of each run, and which of the
    comparison's pose sets (:data:`agents.evaluate.POSE_SETS`) no run covers."""
    dirs = " ".join(str(r.out) for r in runs)
    versions = sorted({env_version_of(r.config) for r in runs})
    lines = [f"Generated by `python -m scripts.results_report {dirs}` (environment "
             f"{', '.join('-' + v for v in versions)}) from"]
    lines += [f"- `{command_of(r.config, r.out)}` ({r.code}; {r.wall.lower()})" for r in runs]
    missing = missing_pose_sets(runs)
    if missing:
        lines.append(f"\nNot in these tables: the pose sets {', '.join(missing)}, which no run above covers "
                     "(not re-run with this code; results of earlier code are not mixed in).")
    return "\n".join(lines) + "\n"


def missing_pose_sets(runs: list[Run]) -> list[str]:
    """The comparison's pose sets (:data:`agents.evaluate.POSE_SETS`) that none of ``runs`` evaluated."""
    from agents.evaluate import POSE_SETS

    seen = {r["pose_set"] for run in runs for r in run.rows}
    return [ps for ps in POSE_SETS if ps not in seen]


def combined(runs: list[Run]) -> list[dict[str, Any]]:
    """The cell summaries of every run (a cell in two runs, or runs on two environment versions:
    ``SystemExit``, the tables would mix them)."""
    versions = {env_version_of(run.config) for run in runs}
    if len(versions) > 1:
        raise SystemExit(f"results_report: the runs are on environment versions {sorted(versions)}; "
                         "tables of two physics are not mixed (re-run them with one --env-version)")
    seen: dict[tuple[str, str, str], Path] = {}
    rows = []
    for run in runs:
        for r in run.rows:
            key = (r["agent"], r["shape"], r["pose_set"])
            if key in seen:
                raise SystemExit(f"results_report: cell {'/'.join(key)} is in both {seen[key]} and {run.out}")
            seen[key] = run.out
            rows.append(r)
    return rows


def pose_coverage(runs: list[Run]) -> str:
    """Per shape and pose set: how many of the initial poses run lie outside the certified initial set
    (modulo the shape's rotational symmetry) and the largest |θ| among them (modulo symmetry). Poses
    that overlap either finger start are redrawn by the harness, so a large set holds only the poses
    the first waypoints leave room for; this says how far beyond the guarantee a cell really went."""
    from agents.evaluate import load_certificate
    from certifier.geometry.symmetry import symmetry_group

    lines = []
    for run in runs:
        if run.config.get("certificates_dir"):
            continue
        first_agent = run.config["agents"][0] if run.config.get("agents") else None
        for shape in run.config["shapes"]:
            cert = load_certificate(shape, None, run.config["plan"])
            sym = symmetry_group(cert.shape)
            for ps in run.config["pose_sets"]:
                cell = (first_agent, shape, ps)
                eps = [e for e in run.episodes if (e["agent"], e["shape"], e["pose_set"]) == cell]
                if not eps:
                    continue
                poses = [np.array([float(e["x0"]), float(e["y0"]), float(e["theta0"])]) for e in eps]
                outside = sum(not any(cert.initial_set.contains(sym.rotate_pose(q, a)) for a in sym.angles)
                              for q in poses)
                theta = max(abs(float(sym.angle_offset(q[2]))) for q in poses)
                share = 100 * outside / len(poses)
                lines.append(f"| {shape} | {ps} | {len(poses)} | {outside} ({share:.0f} %) | "
                             f"{math.degrees(theta):.1f} |")
    if not lines:
        return ""
    return ("Initial poses run per shape and pose set (the same for every agent): how many lie outside the "
            "certified initial set (modulo the shape's symmetry), and the largest |θ| among them (modulo "
            "symmetry). Poses overlapping a finger start are redrawn, so the larger sets hold only what the "
            "first fingers leave room for.\n\n| shape | pose set | poses | outside the certified set | "
            "largest abs(θ) ° |\n|---|---|---|---|---|\n" + "\n".join(lines) + "\n")


def doc_section(runs: list[Run]) -> str:
    """The generated part of docs/results_table.md."""
    rows = combined(runs)
    parts = [provenance(runs), "### Success (%) per pose set\n"]
    for ps in _order(rows, "pose_set"):
        parts.append(f"**{ps}**\n\n" + success_matrix(rows, ps))
    parts.append("### Checks\n\n" + imitation_check(rows) + learned_vs_expert(rows))
    parts.append("### Cage check\n\n" + cage_table(rows))
    for run in runs:
        breakdown = failure_breakdown(run.rows, run.episodes, int(run.config.get("episode_steps", 200)))
        if breakdown:
            parts.append(breakdown)
    coverage = pose_coverage(runs)
    if coverage:
        parts.append("### Initial poses\n\n" + coverage)
    parts.append("### Every cell\n\n" + markdown_table(rows))
    return "\n".join(parts)


def readme_section(runs: list[Run]) -> str:
    """The generated part of the README's results section."""
    rows = combined(runs)
    return "\n".join([
        provenance(runs),
        "Success on the certified initial sets (%, Wilson 95 % intervals and every other column in "
        "[docs/results_table.md](docs/results_table.md)):\n",
        success_matrix(rows, "certified"),
        "Success per pose set, pooled over the shapes:\n",
        pooled_table(rows),
        cage_table(rows),
        imitation_check(rows) + learned_vs_expert(rows),
    ])


def success_plot(rows: list[dict[str, Any]], path: Path) -> Path:
    """:func:`agents.eval_plots.plot_success` of the combined cells, written to ``path``."""
    from types import SimpleNamespace

    from agents.eval_plots import plot_success

    cfg = SimpleNamespace(shapes=_order(rows, "shape"), pose_sets=_order(rows, "pose_set"))
    made = plot_success(SimpleNamespace(summaries=rows), cfg, path.parent)
    if made != path:
        shutil.move(made, path)
    return path


def replace_section(path: Path, text: str, start: str = START, end: str = END) -> None:
    """Replace the section of ``path`` between the markers ``start`` and ``end`` by ``text``
    (atomic write); ``SystemExit`` naming the file when it has no such section."""
    body = path.read_text()
    if start not in body or end not in body:
        raise SystemExit(f"{path} has no {start} ... {end} section")
    head, rest = body.split(start, 1)
    _, tail = rest.split(end, 1)
    atomic_write(path, f"{head}{start}\n{text}{end}{tail}")


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, nargs="+",
                    help="the --out directories of the evaluation runs (their cells must not overlap)")
    ap.add_argument("--doc", type=Path, default=Path("docs/results_table.md"))
    ap.add_argument("--readme", type=Path, default=Path("README.md"))
    ap.add_argument("--img", type=Path, default=Path("docs/img/results"))
    args = ap.parse_args(argv)
    runs = [Run.read(out) for out in args.out]
    replace_section(args.doc, doc_section(runs))
    replace_section(args.readme, readme_section(runs))
    args.img.mkdir(parents=True, exist_ok=True)
    success_plot(combined(runs), args.img / SUCCESS_PLOT)
    for run in runs:
        for path in sorted(run.out.glob("l1_boxplot_*.png")):
            if path.name in L1_PLOTS:
                shutil.copyfile(path, args.img / path.name)
    print(f"wrote {args.doc}, {args.readme}, plots in {args.img}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

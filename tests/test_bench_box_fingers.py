"""The box-per-finger-count report (scripts.bench.box_fingers) over a synthetic run directory."""

from __future__ import annotations

import json
from pathlib import Path

from scripts.bench.box_fingers import cage_scales, main, planner_family, tally_by_planner


def _cell(shape: str, n: int, satisfied: bool, volume: float | None) -> dict:
    return {"shape": shape, "n_fingers": n, "certified": volume is not None, "satisfied": satisfied,
            "theta_lo_deg": None if volume is None else -20.5,
            "theta_hi_deg": None if volume is None else 21.0,
            "box_mm": None if volume is None else 5.2, "box_deg": None if volume is None else 20.1,
            "volume": volume, "seconds": 12.0, "trials": 3, "planner": "largest+lift+cagefirst(x=1)",
            "reason": "no certified plan among 3 candidates", "xy_at_20_mm": 5.2 if satisfied else None,
            "theta_at_5_deg": 21.0 if satisfied else None, "failures": {"escape": 3}}


def _trial(candidate: str, reason: str, certified: bool) -> dict:
    return {"candidate": candidate, "reason": reason, "size": {"volume": 1e-6} if certified else None}


TRIALS = [
    _trial("largest+lift(shape=T, lifted_from=4)", "certified", True),
    _trial("largest+lift+cagefirst(shape=T, plan=x+cagefirst(cage_scale=0.5), lifted_from=4, "
           "cagefirst=direct, cage_scale=1)",
           "invariance REFUTED: the object at the nominal pose can escape at segment 0", False),
    _trial("largest+lift+cagefirst(shape=T, lifted_from=4, cagefirst=sequential, cage_scale=1)",
           "certified", True),
    _trial("funnel(goal=largest, backoff_mm=2)", "invariance UNKNOWN: a reachable part of the free space "
           "vanishes; convergence UNKNOWN: not evaluated", False),
]


def test_trials_are_tallied_by_planner_family_and_cage_scale() -> None:
    assert planner_family(TRIALS[0]["candidate"]) == "lift: parked"
    assert planner_family(TRIALS[1]["candidate"]) == "lift: connection"
    assert planner_family("largest+lift+growth(lifted_from=4, backoff_mm=4)") == "growth"
    assert planner_family("shipped+cagefirst(join=0)") == "cagefirst"
    assert planner_family("shipped+growth(backoff_mm=4)") == "growth"
    tally = tally_by_planner(TRIALS)
    assert tally["lift: parked"] == {"candidates": 1, "certified": 1}
    assert tally["lift: connection"] == {"candidates": 2, "certified": 1, "escape": 1}
    assert tally["funnel"] == {"candidates": 1, "certified": 0, "wedge": 1}
    assert cage_scales(TRIALS) == [1.0]  # the connections' own, not the seed's 0.5


def test_the_report_names_the_smallest_n_holding_the_box_and_regenerates(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    cells = [_cell("T", 5, True, 900.0), _cell("T", 6, False, None), _cell("L", 5, False, 20.0)]
    (run / "bench_sets.json").write_text(json.dumps(cells))
    (run / "T-5.json").write_text(json.dumps({"payload": {"solver_stats": {"trials": TRIALS}}}))
    (run / "report.md").write_text("# x\n\n`python -m scripts.bench.sets --shapes T L --fingers 5` on ...\n")
    doc, data = tmp_path / "doc.md", tmp_path / "data"
    args = ["--run", f"lift={run}", "--note", "lift=at abc123", "--data", str(data), "--doc", str(doc)]
    assert main(args) == 0
    text = doc.read_text()
    assert "`python -m scripts.bench.sets --shapes T L --fingers 5` (at abc123)" in text
    assert "* **T**: N = 5 (N tried: 5, 6)." in text
    assert "* **L**: none of N = 5 in these runs" in text and "no box at ±20°" in text
    assert "| lift | T | 5 | lift: connection | 2 | 1 | escape 1 | 1 |" in text
    assert "N = 5: start cage scale 1, 2 connections of a lifted seed" not in text  # T holds the box
    assert json.loads((data / "lift.json").read_text())["cells"][0]["trials_recorded"] == 4
    doc.unlink()
    assert main(["--from-data", "--data", str(data), "--doc", str(doc)]) == 0
    assert doc.read_text() == text

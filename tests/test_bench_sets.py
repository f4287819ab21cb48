"""The certified-set benchmark's plumbing: seeds, saved certificates, the report (no search run)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from agents.plan_library import largest_plan, largest_seed_candidates, seed_candidates
from certifier.geometry import get_shape
from scripts.bench import sets as bench


def test_largest_seed_is_the_shipped_largest_plan() -> None:
    t = get_shape("T")
    (seed,) = largest_seed_candidates(t)
    assert seed.planner == "largest"
    np.testing.assert_allclose(seed.waypoints, largest_plan("T").waypoints)
    assert seed_candidates(t)[0].planner == "shipped"
    assert largest_seed_candidates(get_shape("irregular:0")) == []


def test_report_names_the_seeding_and_the_cells(tmp_path) -> None:
    cell = bench.Cell("rectangle", 4, True, False, -23.2, 23.2, 3.27, 11.2, 42.0, 25.0, 100.0, 45, "x", "")
    args = type(
        "A",
        (),
        {"argv": ["--seed-largest"], "budget": 60.0, "workers": 1, "seed_largest": True, "growth_share": 0.5},
    )()
    text = bench.report([cell], args)
    assert "Seeded with the shipped largest-set plans" in text
    assert "| rectangle | 4 | -23.2°..23.2° | ±3.27 mm × ±11.2° | 42 | 0.38 | 111 | – | – | – |" in text
    doc = tmp_path / "doc.md"
    assert bench.main(["--shapes", "--out", str(tmp_path), "--doc", str(doc), "--save", str(tmp_path)]) == 0
    assert doc.read_text().startswith("# Certified-set search benchmark")


def test_report_only_adds_the_target_figures_of_saved_certificates(tmp_path) -> None:
    import json
    from dataclasses import asdict

    from agents.plan_library import shipped_path

    cell = bench.Cell("T", 4, True, False, -21.8, 21.8, 1.7, 9.1, 224.0, 20.0, 30.0, 1, "shipped", "")
    (tmp_path / "bench_sets.json").write_text(json.dumps([asdict(cell)]))
    (tmp_path / "T-4.json").write_text(shipped_path("T").read_text())
    doc = tmp_path / "doc.md"
    argv = ["--report-only", "--out", str(tmp_path), "--save", str(tmp_path), "--doc", str(doc)]
    assert bench.main(argv) == 0
    row = next(line for line in doc.read_text().splitlines() if line.startswith("| T | 4 |"))
    from certifier.certificate import Certificate

    figures = bench.target_figures(Certificate.from_json(shipped_path("T")).initial_set)
    t20 = figures["xy_at_20_mm"]
    assert t20 is not None and f"| ±{t20:.2f} mm |" in row  # the MIP T's set spans ±21.8°


def test_failure_kinds_and_the_tally_in_the_report() -> None:
    esc = (
        "invariance REFUTED: the object at the nominal pose can escape at the first waypoint: escape "
        "path; convergence REFUTED: the object at the nominal pose can escape"
    )
    crush = "invariance REFUTED: no collision-free pose remains at segment 3; convergence UNKNOWN: ..."
    wedge = (
        "invariance UNKNOWN: a reachable part of the free space vanishes after segments 1-1: the "
        "fingers may wedge an object there; convergence UNKNOWN: not evaluated"
    )
    conv = "convergence UNKNOWN: the final reachable set spans 2.4 mm"
    start = ("invariance REFUTED: the nominal pose is in collision with finger 0 at the first waypoint "
             "(penetration 2.1 mm); convergence REFUTED: the nominal pose is in collision with finger 0")
    assert [bench.bench_failure_kind(r) for r in (esc, crush, wedge, conv, start, "")] == [
        "escape", "crush", "wedge", "convergence", "start", "other"]
    assert bench.failure_kind(start) == "convergence"  # the corpus's records keep that
    none = (None,) * 6
    cell = bench.Cell("cross", 8, False, False, *none, 50.0, 3, "", "no certified plan",
                      failures={"wedge": 2, "escape": 1})
    opts = {"argv": [], "budget": 60.0, "workers": 1, "seed_largest": False, "growth_share": 0.0,
            "ring_only": True, "ray_phases": ["auto"], "uncertainty": "5,5,180"}
    args = type("A", (), opts)()
    text = bench.report([cell], args)
    assert "failed: escape 1, wedge 2. no certified plan |" in text and "Ring planner only" in text
    assert "request `5,5,180`" in text
    assert "Ray rings start" not in text
    args.ray_start_clearances = ["-0.2"]
    assert "Ray rings start -0.2 mm beyond the circumradius" in bench.report([cell], args)


def test_ray_start_clearances_need_ray_phases_and_millimetres() -> None:
    with pytest.raises(SystemExit):
        bench.main(["--shapes", "cross", "--ray-start-clearances", "-0.2"])
    with pytest.raises(SystemExit):
        bench.main(["--shapes", "cross", "--ray-phases", "45", "--ray-start-clearances", "x"])


def _irr(
    seed: int, n: int, certified: bool, first: float | None, seconds: float, reason: str = ""
) -> bench.Cell:
    size = (-10.0, 12.0, 1.2, 2.1, 5.0) if certified else (None,) * 5
    return bench.Cell(
        f"irregular:{seed}",
        n,
        certified,
        False,
        *size,
        first,
        seconds,
        3,
        "funnel(x)" if certified else "",
        reason,
        first_wall_seconds=first,
        theta_at_3_deg=None,
    )


def test_irregular_report_counts_shapes_escalation_and_failures() -> None:
    cells = [
        _irr(0, 4, True, 10.0, 40.0),
        _irr(1, 4, False, None, 50.0, "no certified plan ...; possible wedge: x"),
        _irr(1, 6, True, 20.0, 45.0),
        _irr(
            2,
            4,
            False,
            None,
            30.0,
            "no certified plan; goal grasps with 4 contacts: none of the 40 "
            "form-closure goal grasps is observable; no goal grasp for the funnel and the ring: x",
        ),
        _irr(2, 6, False, None, 30.0, "no goal grasp for the funnel and the ring, none is observable"),
    ]
    assert bench.shape_time(cells[1:3]) == 70.0  # the failed N = 4 counts toward the shape's time
    args = type(
        "A",
        (),
        {
            "argv": ["--irregular", "3"],
            "budget": 40.0,
            "growth_share": 0.5,
            "workers": 1,
            "irregular_fingers": [4, 6],
            "escalate": True,
        },
    )()
    text = bench.irregular_report(cells, args)
    assert "**Certified with N ≤ 6: 2/3 (67 %)**; with N = 4: 1/3 run; with N = 6: 1/2 run" in text
    assert "median 40 s, 90th percentile 70 s over the 2 certified shapes" in text
    assert "no observable form-closure goal grasp: 1" in text
    assert text.count("| 1 | ") == 2  # seed 1 has a row per finger count
    assert "union of 2–3 overlapping random convex polygons" in text
    assert "requested shapes" not in text
    args.irregular = 5
    assert "**3 of the 5 requested shapes** were measured" in bench.irregular_report(cells, args)


def test_irregular_benchmark_resumes_from_its_checkpoint(tmp_path, monkeypatch) -> None:
    import json
    from dataclasses import asdict

    (tmp_path / "bench_sets_irregular.json").write_text(json.dumps([asdict(_irr(0, 4, True, 5.0, 9.0))]))
    ran = []

    def fake(spec, counts, *rest):
        ran.append(spec)
        return [_irr(int(spec.split(":")[1]), counts[0], False, None, 1.0, "x")]

    monkeypatch.setattr(bench, "run_irregular", fake)
    monkeypatch.setattr(bench, "ProcessPoolExecutor", _InlinePool)
    doc = tmp_path / "irr.md"
    argv = ["--shapes", "--irregular", "2", "--resume", "--out", str(tmp_path), "--irregular-doc", str(doc)]
    assert bench.main(argv) == 0
    assert ran == ["irregular:1"]  # irregular:0 was in the checkpoint
    rows = json.loads((tmp_path / "bench_sets_irregular.json").read_text())
    assert [r["shape"] for r in rows] == ["irregular:0", "irregular:1"]
    assert "**Certified with N ≤ 4: 1/2 (50 %)**" in doc.read_text()


class _InlinePool:
    """A ProcessPoolExecutor stand-in that runs each task at once (monkeypatched functions stay)."""

    def __init__(self, max_workers: int = 1) -> None:
        pass

    def __enter__(self) -> _InlinePool:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def submit(self, fn, *args):
        from concurrent.futures import Future

        f: Future = Future()
        f.set_result(fn(*args))
        return f

    def map(self, fn, *its):
        return map(fn, *its)


def test_comparison_alternates_the_codes_and_reports_both(tmp_path, monkeypatch) -> None:
    import json
    from dataclasses import replace

    ran = []

    def fake(tree, spec, n, budget, growth_share, library=None, climb=False):
        code = "this" if tree != str(tmp_path / "base") else "baseline"
        ran.append((spec, n, code))
        vol = 8.0 if code == "this" else 2.0
        return replace(_irr(int(spec.split(":")[1]), n, True, 3.0, 9.0), volume=vol)

    (tmp_path / "base" / "scripts" / "bench").mkdir(parents=True)
    (tmp_path / "base" / "scripts" / "bench" / "sets.py").write_text("")
    (tmp_path / "base" / "COMMIT").write_text("abcdef0123456789\n")
    monkeypatch.setattr(bench, "run_cell_in", fake)
    doc = tmp_path / "cmp.md"
    argv = [
        "--against",
        str(tmp_path / "base"),
        "--irregular",
        "2",
        "--irregular-fingers",
        "4",
        "6",
        "--budget",
        "5",
        "--out",
        str(tmp_path),
        "--irregular-doc",
        str(doc),
    ]
    assert bench.main(argv) == 0
    # both codes per cell, the first alternating with seed + N
    assert ran[:4] == [
        ("irregular:0", 4, "baseline"),
        ("irregular:0", 4, "this"),
        ("irregular:0", 6, "baseline"),
        ("irregular:0", 6, "this"),
    ]
    assert ran[4:6] == [("irregular:1", 4, "this"), ("irregular:1", 4, "baseline")]
    rows = json.loads((tmp_path / "bench_sets_irregular_compare.json").read_text())
    assert len(rows) == 8 and {r["code"] for r in rows} == {"baseline", "this"}
    text = doc.read_text()
    assert "commit `abcdef012345`" in text
    assert "| 4 | this | 2/2 | 0/2 | 8 (8) |" in text and "| 4 | baseline | 2/2 | 0/2 | 2 (2) |" in text
    assert "| ≤ 6 | this |" in text
    assert "this code 4, baseline 0, equal 0 (of 4)" in text
    assert "| 1 | 6 | 2 → 8 |" in text
    ran.clear()
    assert bench.main([*argv, "--resume"]) == 0
    assert ran == []  # every pair in the checkpoint


def test_comparison_of_library_shapes_passes_the_seeds_and_reports_the_climb(tmp_path, monkeypatch) -> None:
    from dataclasses import replace

    ran = []

    def fake(tree, spec, n, budget, growth_share, library=None, climb=False):
        code = "this" if tree != str(tmp_path / "base") else "baseline"
        ran.append((spec, code, library, climb, growth_share))
        cell = replace(_irr(0, n, True, 3.0, 9.0), shape=spec, theta_at_3_deg=25.0 if spec == "U" else 4.0)
        if code == "this":
            cell = replace(cell, planner="shipped+climb(x)", volume=7.0, climb="climb: 3 candidates verified")
        return cell

    (tmp_path / "base" / "scripts" / "bench").mkdir(parents=True)
    (tmp_path / "base" / "scripts" / "bench" / "sets.py").write_text("")
    monkeypatch.setattr(bench, "run_cell_in", fake)
    doc = tmp_path / "lib.md"
    argv = ["--against", str(tmp_path / "base"), "--shapes", "T", "U", "--seed-largest", "--budget", "5",
            "--out", str(tmp_path), "--doc", str(doc)]
    assert bench.main(argv) == 0
    # library cells: seeded (shipped MIP and largest plans), each code at its own default shares
    assert {(s, c) for s, c, *_ in ran} == {(s, c) for s in ("T", "U") for c in ("baseline", "this")}
    assert all(lib == (True, True) and not climb and share is None for _, _, lib, climb, share in ran)
    assert (tmp_path / "bench_sets_compare.json").is_file()
    text = doc.read_text()
    assert "on library shapes" in text and "shipped largest-set plan" in text
    # U holds ±3 mm at ±25°: one of two sets holds ±3 mm × ±20° for either code; the climb's plan wins
    assert "| 4 | this | 2/2 | 1/2 | 7 (7) |" in text and text.count("| 2 |\n") >= 1
    assert "| T | 4 | 5 → 7 |" in text and "3 candidates verified |" in text
    ran.clear()
    assert bench.main([*argv, "--climb", "--growth-share", "0.3"]) == 0
    # the climb for this tree only (a baseline may have none), the growth share for both
    assert all(climb == (code == "this") and share == 0.3 for _, code, _, climb, share in ran)


@pytest.mark.slow
def test_a_cell_runs_in_another_source_tree() -> None:
    from pathlib import Path

    here = str(Path(bench.__file__).resolve().parents[2])
    cell = bench.run_cell_in(here, "irregular:0", 4, 0.5, 0.4)
    assert cell.shape == "irregular:0" and cell.n_fingers == 4 and cell.seconds > 0


def test_ray_tally_counts_ray_rings_per_start_and_the_report_lists_them() -> None:
    from certifier.search import Trial

    ray = "ring(goal=rays, phase_deg=45, contact_every={e}, start_clear_mm={s}, stages=3, squeeze_gap_mm=4)"
    esc = "invariance REFUTED: the object at the nominal pose can escape at the first waypoint: escape path"
    conv = "convergence UNKNOWN: the final reachable set spans 2.4 mm"
    trials = [
        Trial(ray.format(e=1, s=-0.2), {}, object(), 1.0, ""),  # certified (a set size)
        Trial(ray.format(e=2, s=-0.2), {}, None, 1.0, esc),
        Trial(ray.format(e=1, s=-5), {}, None, 1.0, conv),
        Trial("ring(goal=mip-goal-0, rule=normal)", {}, None, 1.0, esc),  # not a ray ring
    ]
    tally = bench.ray_tally(trials)
    assert tally == {"-0.2": {"candidates": 2, "certified": 1, "escape": 1},
                     "-5": {"candidates": 1, "certified": 0, "convergence": 1}}
    none = (None,) * 6
    cell = bench.Cell("T", 4, False, False, *none, 9.0, 4, "", "no certified plan", ray_failures=tally)
    args = type("A", (), {"argv": [], "budget": 60.0, "workers": 1, "seed_largest": False,
                          "growth_share": 0.0, "ring_only": True})()
    text = bench.report([cell], args)
    assert "## Ray rings by start clearance" in text
    assert "| T | 4 | -0.2 | 2 | 1 | 0 | 1 | 0 | 0 | 0 | 0 | 0 |" in text
    assert text.index("| T | 4 | -0.2 |") < text.index("| T | 4 | -5 |")
    assert "Ray rings by start clearance" not in bench.report([replace(cell, ray_failures=None)], args)

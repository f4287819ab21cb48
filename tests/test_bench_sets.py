"""The certified-set benchmark's plumbing: seeds, saved certificates, the report (no search run)."""

from __future__ import annotations

import numpy as np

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
    args = type("A", (), {"argv": ["--seed-largest"], "budget": 60.0, "workers": 1, "seed_largest": True,
                          "growth_share": 0.5})()
    text = bench.report([cell], [], args)
    assert "Seeded with the shipped largest-set plans" in text
    assert "| rectangle | 4 | -23.2°..23.2° | ±3.27 mm × ±11.2° | 42 | 0.38 | 111 |" in text
    doc = tmp_path / "doc.md"
    assert bench.main(["--shapes", "--out", str(tmp_path), "--doc", str(doc), "--save", str(tmp_path)]) == 0
    assert doc.read_text().startswith("# Certified-set search benchmark")

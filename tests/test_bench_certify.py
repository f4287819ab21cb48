"""The certification benchmark script: spec selection, one fast instance per failure kind, the outputs."""

from __future__ import annotations

import csv
import math

import pytest

from agents.plan_library import LIBRARY_SPECS, PlanSpec, load_checked, shipped_path
from certifier.geometry import get_shape
from scripts.bench import certify as bench


def test_shipped_spec_is_the_one_the_shipped_certificate_was_built_with():
    spec = bench.shipped_spec("square")
    assert spec is not None and spec in LIBRARY_SPECS["square"]
    cert = load_checked(shipped_path("square"), get_shape("square"), spec)  # raises on a key mismatch
    assert cert.n_fingers == spec.n_fingers


def test_candidate_specs_per_mode():
    fixed = (PlanSpec(theta0=0.1, n_steps=4),)
    assert bench.candidate_specs("square", "fixed", fixed) == fixed
    assert bench.candidate_specs(None, "fixed", fixed) == fixed
    assert bench.candidate_specs(None, "shipped", fixed) == bench.RANDOM_POLYGON_SPECS
    assert bench.candidate_specs("square", "library", fixed) == LIBRARY_SPECS["square"]
    assert bench.candidate_specs("square", "shipped", fixed) == (bench.shipped_spec("square"),)


def test_fixed_specs_order_largest_theta_first_isolating_first():
    args = bench.parse_args(["--spec", "fixed", "--theta0", "7.5", "22.5", "--rule", "both", "--steps", "4"])
    specs = bench.fixed_specs(args)
    assert [(round(math.degrees(s.theta0), 6), s.limit_rule) for s in specs] == [
        (22.5, "isolating"),
        (22.5, "antipodal"),
        (7.5, "isolating"),
        (7.5, "antipodal"),
    ]
    assert all(s.n_steps == 4 for s in specs)


def test_instances_cover_library_and_random_seeds_with_every_finger_count():
    args = bench.parse_args(
        [
            "--shapes",
            "square",
            "--fingers",
            "2",
            "4",
            "--random",
            "3",
            "--random-vertices",
            "6",
            "--max-specs",
            "1",
        ]
    )
    jobs = bench.build_instances(args)
    names = [(j.shape.name, j.n_fingers) for j in jobs]
    assert names == [("square", 2), ("square", 4)] + [
        (f"random-{k}-6", n) for k in range(3) for n in (2, 3, 4)
    ]
    assert all(len(j.specs) == 1 for j in jobs)


@pytest.mark.parametrize(
    "argv",
    [["--max-specs", "0"], ["--random", "-1"], ["--random-vertices", "2"], ["--fingers", "1"]],
)
def test_bad_options_are_refused(argv):
    with pytest.raises(SystemExit):
        bench.parse_args(argv)


def test_unknown_library_shape_is_refused():
    with pytest.raises(SystemExit, match="not library shapes"):
        bench.build_instances(bench.parse_args(["--shapes", "nonagon"]))


def test_missing_goal_grasp_stops_the_spec_list(tmp_path):
    specs = (PlanSpec(n_steps=3), PlanSpec(n_steps=5))
    row = bench.run_instance(bench.Instance(get_shape("square"), 2, specs), 10, 0, tmp_path)
    assert row["certified"] is False and row["specs_tried"] == 1
    assert "form-closure" in row["reason"] and row["certificate"] == ""
    assert not list(tmp_path.iterdir())  # nothing written for an uncertified instance


def test_main_writes_csv_and_markdown_for_every_instance(tmp_path, capsys):
    out = tmp_path / "bench"
    argv = "--shapes square --fingers 2 --random 1 --random-vertices 4 --random-fingers 2".split()
    argv += ["--out", str(out)]
    assert bench.main(argv) == 0
    with open(out / "bench_certify.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["shape"], r["fingers"], r["certified"]) for r in rows] == [
        ("square", "2", "False"),
        ("random-0-4", "2", "False"),
    ]
    text = (out / "bench_certify.md").read_text()
    assert "| square | 2 |" in text and "| random-0-4 | 2 |" in text
    assert "N = 2: 0 of 2 certified (random polygons: 0 of 1)" in text
    assert "N = 2: 0 of 2" in capsys.readouterr().out
    merged = tmp_path / "merged"
    assert bench.main(["--summarize", str(out / "bench_certify.csv"), "--out", str(merged)]) == 0
    assert (merged / "bench_certify.md").read_text() == text  # the table is rebuilt from the CSV alone


def test_summarize_refuses_a_foreign_csv(tmp_path):
    bad = tmp_path / "other.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(SystemExit, match="not a bench_certify CSV"):
        bench.main(["--summarize", str(bad), "--out", str(tmp_path / "o")])


def test_verifier_config_note_is_reported_and_the_default_resolution_rechecked():
    from dataclasses import asdict, replace

    from certifier.certify import VERIFIER_CONFIG_NOTE, verifier_config_of
    from certifier.verify import VerifierConfig

    cert = load_checked(shipped_path("square"), get_shape("square"))
    assert verifier_config_of(cert) is None
    assert bench.config_label(cert) == "default"
    assert bench.default_reverify(cert) == "CERTIFIED (same config)"
    finer = VerifierConfig(plan_theta_intervals=1024, observability_theta_cells=128)
    noted = replace(cert, notes={**cert.notes, VERIFIER_CONFIG_NOTE: asdict(finer)})
    assert verifier_config_of(noted) == finer
    assert bench.config_label(noted) == "plan_theta_intervals=1024 obs_theta_cells=128"
    assert (
        bench.default_reverify(noted) == "CERTIFIED"
    )  # the square is certified at the default resolution too


def test_seeds_option_runs_the_listed_random_polygons_in_order():
    args = bench.parse_args(
        ["--shapes", "--seeds", "5", "2", "--random-fingers", "4", "--random-vertices", "6"]
    )
    assert [(j.shape.name, j.n_fingers) for j in bench.build_instances(args)] == [
        ("random-5-6", 4),
        ("random-2-6", 4),
    ]
    with pytest.raises(SystemExit):
        bench.parse_args(["--seeds", "-1"])


def test_counts_report_time_statistics_and_shares_of_the_total():
    def row(shape, ok, b, s, v, t):
        return {
            "shape": shape,
            "fingers": 4,
            "certified": ok,
            "build_s": b,
            "solve_s": s,
            "verify_s": v,
            "total_s": t,
        }

    rows = [
        row("random-0-6", True, 2.0, 6.0, 2.0, 10.0),
        row("random-1-6", True, 2.0, 14.0, 2.0, 30.0),
        row("random-2-6", False, 1.0, 99.0, 0.0, 100.0),
    ]
    (line,) = bench.counts(rows)
    assert line.startswith("N = 4: 2 of 3 certified (random polygons: 2 of 3)")
    assert "median 20.0 s" in line and "max 30.0 s" in line
    # over the certified rows only: build 4 / 40, solve 20 / 40, verify 4 / 40, other 12 / 40
    assert "build 10 %, solve 50 %, verify (with its wedge search) 10 %, other 30 %" in line


def test_skip_specs_starts_each_candidate_list_later_and_refuses_an_empty_one():
    argv = ["--shapes", "--seeds", "0", "--random-fingers", "4", "--skip-specs", "1"]
    (job,) = bench.build_instances(bench.parse_args(argv))
    assert job.specs == bench.RANDOM_POLYGON_SPECS[1:]
    (job,) = bench.build_instances(bench.parse_args(argv + ["--max-specs", "1"]))
    assert job.specs == bench.RANDOM_POLYGON_SPECS[1:2]
    too_many = str(len(bench.RANDOM_POLYGON_SPECS))
    with pytest.raises(SystemExit, match="leaves none"):
        bench.build_instances(bench.parse_args(argv[:-1] + [too_many]))
    with pytest.raises(SystemExit):
        bench.parse_args(["--skip-specs", "-1"])


def _row(shape, ok, **kw):
    row = {k: "" for k in bench.FIELDS}
    row.update(shape=shape, fingers=4, certified=ok, specs_tried=2, iterations=3)
    row.update(build_s=1.0, solve_s=10.0, verify_s=2.0, total_s=14.0, status="infeasible", reason="first")
    row.update(kw)
    return row


def test_merge_continued_adds_a_continuation_to_the_uncertified_row_it_continues():
    first = [_row("random-0-6", True), _row("random-2-6", False), _row("random-3-6", False)]
    first[1]["history"] = "10°: infeasible -> stop"
    later = [_row("random-2-6", True, specs_tried=1, iterations=1, total_s=6.0, status="optimal", reason="")]
    later[0]["history"] = "5°: optimal -> certified"
    merged = bench.merge_continued(first + later)
    assert [r["shape"] for r in merged] == ["random-0-6", "random-2-6", "random-3-6"]
    two = merged[1]
    assert two["certified"] is True and two["status"] == "optimal" and two["reason"] == ""
    assert (two["specs_tried"], two["iterations"], two["build_s"], two["solve_s"], two["total_s"]) == (
        3,
        4,
        2.0,
        20.0,
        20.0,
    )
    assert two["history"] == "10°: infeasible -> stop; 5°: optimal -> certified"
    assert merged[2] == first[2] and merged[0] == first[0]
    with pytest.raises(SystemExit, match="already|earlier CSV"):
        bench.merge_continued(first + [_row("random-0-6", False)])


def test_iteration_label_names_the_failed_verdicts_the_wedge_search_and_the_action():
    from certifier.certify import Iteration

    spec = PlanSpec(theta0=math.radians(5.0))
    wedged = Iteration(
        1,
        "optimal",
        1.0,
        2.0,
        3.0,
        {"invariance": "REFUTED", "convergence": "CERTIFIED", "observability": "CERTIFIED"},
        "no-good cut on the whole plan",
        {"invariance": "REFUTED: the fingers wedge 3 of 64 sampled poses (adversarial outward drift)"},
    )
    assert bench.iteration_label(spec, wedged) == (
        "5°: optimal, invariance REFUTED (wedge search) -> no-good cut on the whole plan"
    )
    stop = Iteration(2, "infeasible", 1.0, 2.0, 0.0, {}, "stop")
    assert bench.iteration_label(spec, stop) == "5°: infeasible -> stop"


def test_supersede_replaces_rerun_instances_in_place_and_appends_new_ones():
    rows = [_row("random-0-6", True), _row("random-5-6", True), _row("random-9-6", False)]
    reruns = [_row("random-5-6", False, reason="wedged"), _row("random-16-6", True)]
    out = bench.supersede(rows, reruns)
    assert [(r["shape"], r["certified"]) for r in out] == [
        ("random-0-6", True),
        ("random-5-6", False),
        ("random-9-6", False),
        ("random-16-6", True),
    ]
    assert out[1]["reason"] == "wedged"
    with pytest.raises(SystemExit, match="twice"):
        bench.supersede(rows, reruns + reruns[:1])


def test_a_stored_configuration_at_the_default_resolution_is_labelled_default():
    # certify stores its configuration (with the wedge search) in every certificate: a stored
    # configuration at the default resolutions must not be reported as a finer one
    from dataclasses import asdict, replace

    from certifier.certify import VERIFIER_CONFIG_NOTE
    from certifier.verify import VerifierConfig

    cert = load_checked(shipped_path("square"), get_shape("square"))
    wedge = VerifierConfig(wedge_search_poses=64)
    noted = replace(cert, notes={**cert.notes, VERIFIER_CONFIG_NOTE: asdict(wedge)})
    assert bench.config_label(noted) == "default"
    assert bench.default_reverify(noted) == "CERTIFIED (same resolution)"
    old_row = {
        "verifier_config": "plan_theta_intervals=512 obs_theta_cells=64",
        "default_reverify": "CERTIFIED",
    }
    assert bench._verifier_cell(old_row) == "default"
    finer_row = {"verifier_config": "plan_theta_intervals=1024 obs_theta_cells=128", "default_reverify": "x"}
    assert bench._verifier_cell(finer_row).startswith("finer (plan_theta_intervals=1024")

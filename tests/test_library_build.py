"""``certgrasp library build`` (agents.library_build, agents.corpus) with the local backend."""

from __future__ import annotations

import json

import executor_tasks as T
import pytest

from agents import corpus
from agents.library_build import BuildOptions, build_library, candidate_specs, expand_shape_specs
from agents.plan_library import LIBRARY_SPECS, RANDOM_POLYGON_SPECS, PlanSpec, SearchSpec, load_checked
from certifier.executor import ExecutorConfig
from certifier.geometry import get_shape
from scripts.cli import main

FAST = ExecutorConfig(workers=2, time_limit=3.0, progress=False)
ONE_SPEC = BuildOptions(fingers=(3,), spec=PlanSpec(n_steps=2))


def test_seed_ranges_expand_inclusively_and_keep_order():
    assert expand_shape_specs(["T", "irregular:2..4", "random:0..1:6", "T"]) == [
        "T", "irregular:2", "irregular:3", "irregular:4", "random:0:6", "random:1:6"]
    with pytest.raises(ValueError, match="bad seed range"):
        expand_shape_specs(["irregular:5..2"])


def test_candidate_specs_are_the_plan_librarys_with_the_finger_count():
    assert [s.theta0 for s in candidate_specs("t", 5, None)] == [s.theta0 for s in LIBRARY_SPECS["T"]]
    assert all(s.n_fingers == 5 for s in candidate_specs("irregular:3", 5, None))
    assert len(candidate_specs("irregular:3", 4, None)) == len(RANDOM_POLYGON_SPECS)
    assert candidate_specs("square", 6, PlanSpec(n_steps=2)) == (PlanSpec(n_fingers=6, n_steps=2),)


def test_failures_are_recorded_the_rest_finish_and_a_rerun_does_no_work(tmp_path):
    report = build_library(["irregular:0..3"], tmp_path, ONE_SPEC, FAST, task_fn=T.fake_certify)
    status = {r["shape_spec"]: r["status"] for r in report.records}
    assert status == {"irregular:0": "not_certified", "irregular:1": "error",
                      "irregular:2": "timeout", "irregular:3": "killed"}
    reasons = {r["shape_spec"]: r["reason"] for r in report.records}
    assert reasons["irregular:0"] == "fake: irregular-0 N=3"
    assert "planner crashed on irregular-1" in reasons["irregular:1"]
    assert "time limit" in reasons["irregular:2"] and "worker died" in reasons["irregular:3"]
    assert report.ran == 4 and len(list((tmp_path / "records").glob("*.json"))) == 4
    lines = (tmp_path / "index.jsonl").read_text().splitlines()
    assert sorted(json.loads(x)["key"] for x in lines) == sorted(r["key"] for r in report.records)
    assert not list(tmp_path.rglob("*.tmp"))  # atomic writes leave no temporary files
    # a rerun does no work (the task body would fail loudly if it ran)
    again = build_library(["irregular:0..3"], tmp_path, ONE_SPEC, FAST, task_fn=T.fail)
    assert again.ran == 0 and again.skipped == 4
    assert [r["status"] for r in again.records] == [r["status"] for r in report.records]
    # --retry-failed repeats exactly the three failures
    retried = build_library(["irregular:0..3"], tmp_path, BuildOptions(fingers=(3,), spec=PlanSpec(n_steps=2),
                            retry_failed=True), FAST, task_fn=T.square_record)
    assert retried.ran == 3 and retried.skipped == 1
    assert sorted(r["status"] for r in retried.records) == ["not_certified"] * 4
    # --retry-not-certified repeats the attempts that finished without a certificate too
    again = build_library(["irregular:0..3"], tmp_path, BuildOptions(fingers=(3,), spec=PlanSpec(n_steps=2),
                          retry_not_certified=True), FAST, task_fn=T.fake_certify)
    assert again.ran == 4 and again.skipped == 0
    assert sorted(r["status"] for r in again.records) == ["error", "killed", "not_certified", "timeout"]


def test_candidate_rounds_stop_at_the_first_certified_spec_and_records_load(tmp_path):
    report = build_library(["irregular:0"], tmp_path, BuildOptions(fingers=(4,)), FAST,
                           task_fn=T.fake_certify)
    assert [r["spec_index"] for r in report.records] == list(range(len(RANDOM_POLYGON_SPECS)))
    entries = list(corpus.iter_corpus(tmp_path))
    assert len(entries) == len(RANDOM_POLYGON_SPECS) and not any(e.certified for e in entries)
    assert entries[0].shape.name == "irregular-0" and entries[0].certificate() is None
    sheet = corpus.datasheet(tmp_path)
    assert "**1 shapes**, 3 attempts" in sheet and "not_certified: 1" in sheet


def test_cli_library_build_and_datasheet(tmp_path, capsys):
    out = tmp_path / "lib"
    # real certifier, fast answer: 3 point fingers cannot hold a square in form closure
    assert main(["library", "build", "--shapes", "square", "--fingers", "3", "--steps", "2",
                 "--out", str(out), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "1 attempt(s) run" in text and "| 3 | 1 | 0 (0 %)" in text
    rec = corpus.load_records(out)[0]
    assert rec["status"] == "not_certified" and "form-closure" in rec["reason"]
    assert main(["library", "datasheet", str(out)]) == 0
    assert (out / "DATASHEET.md").read_text().startswith("# Certificate library")


def test_search_spec_build_splits_its_candidates_and_a_rerun_does_no_work(tmp_path, capsys):
    """The real search (rectangle: its shipped plan verifies in seconds) through the CLI: three
    candidates, two for the planners (the shipped plan, a funnel) and one for the growth; the record and
    certificate name the search spec, the certificate loads against it, and a rerun is skipped."""
    out = tmp_path / "lib"
    argv = ["library", "build", "--shapes", "rectangle", "--planner", "search", "--candidates", "3",
            "--out", str(out), "--workers", "1"]
    assert main(argv) == 0
    (rec,) = corpus.load_records(out)
    assert rec["status"] == "certified" and rec["spec"]["planner"] == "search"
    assert rec["budget"] == {"time_budget": None}
    cert = load_checked(out / rec["certificate"], get_shape("rectangle"), SearchSpec(max_candidates=3))
    planners = [t["candidate"].split("(")[0] for t in cert.solver_stats["trials"]]
    assert planners[:2] == ["shipped", "funnel"] and planners[2].endswith("growth") and len(planners) == 3
    # the record keeps the search's trials and the wall time to the first verified certificate
    search = rec["search"]
    assert [t["candidate"] for t in search["trials"]] == [t["candidate"] for t in cert.solver_stats["trials"]]
    first = next(t["elapsed"] for t in search["trials"] if t["certified"])
    assert search["first_certificate_seconds"] == pytest.approx(search["setup_seconds"] + first, abs=2e-3)
    assert search["wall_seconds"] >= search["first_certificate_seconds"] > 0
    capsys.readouterr()
    assert main(argv) == 0
    assert "0 attempt(s) run, 1 already done" in capsys.readouterr().out


def test_cli_library_search_flags_need_the_search_planner(tmp_path, capsys):
    base = ["library", "build", "--shapes", "square", "--out", str(tmp_path)]
    assert main(base + ["--candidates", "5"]) == 2
    assert "--candidates needs --planner search" in capsys.readouterr().err
    assert main(base + ["--planner", "search", "--steps", "2"]) == 2
    assert "--steps is a trajectory-MIP option" in capsys.readouterr().err
    assert main(base + ["--planner", "search", "--uncertainty", "5,5"]) == 2
    assert "--uncertainty must be" in capsys.readouterr().err
    assert main(base + ["--planner", "search", "--candidates", "0"]) == 2
    assert "max_candidates must be >= 1" in capsys.readouterr().err


def test_cli_library_bad_input_is_a_one_line_error(tmp_path, capsys):
    assert main(["library", "build", "--shapes", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown shape 'nope'" in capsys.readouterr().err
    assert main(["library", "build", "--shapes", "square", "--out", str(tmp_path), "--workers", "0"]) == 2
    assert "positive integer" in capsys.readouterr().err
    assert main(["library", "datasheet", str(tmp_path / "missing")]) == 2
    assert "not a certificate library" in capsys.readouterr().err


def test_plans_rebuild_runs_one_executor_task_per_shape_and_reports_a_timeout(tmp_path):
    from agents.plan_library import rebuild_library

    rows = rebuild_library(["square"], tmp_path, progress=False, executor=ExecutorConfig(time_limit=2.0))
    assert [(r.shape, r.certified) for r in rows] == [("square", False)]
    assert rows[0].reason.startswith("timeout: time limit of 2 s")
    assert not list(tmp_path.iterdir())  # nothing shipped


def test_index_alone_loads_and_a_malformed_record_is_a_format_error(tmp_path):
    import shutil

    from certifier.errors import FormatError

    build_library(["irregular:0"], tmp_path, ONE_SPEC, FAST, task_fn=T.fake_certify)
    first = corpus.load_records(tmp_path)
    shutil.rmtree(tmp_path / "records")
    assert corpus.load_records(tmp_path) == first  # the index alone is a complete corpus
    (tmp_path / "index.jsonl").write_text('{"format": "other"}\n')
    with pytest.raises(FormatError, match="expected 'certgrasp.library-record'"):
        corpus.load_records(tmp_path)

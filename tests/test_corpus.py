"""The corpus as a dataset (agents.corpus): build log, pack, checked loader, datasheet, bench report."""

from __future__ import annotations

import gzip
import json

import executor_tasks as T
import pytest

from agents import corpus
from agents.library_build import BuildOptions, build_library
from agents.plan_library import SearchSpec
from certifier.errors import FormatError
from certifier.executor import ExecutorConfig
from scripts.cli import main

FAST = ExecutorConfig(workers=1, time_limit=30.0, progress=False)
SEARCH = BuildOptions(fingers=(4,), spec=SearchSpec(uncertainty="3,3,20", time_budget=5.0))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A 2-shape library (irregular:0 'certified' with a relabelled certificate, irregular:1 not),
    built once by a command that asked for 3 shapes."""
    lib = tmp_path_factory.mktemp("corpus") / "lib"
    build_library(["irregular:0..1"], lib, SEARCH, FAST, task_fn=T.relabelled_certified,
                  command="certgrasp library build --shapes irregular:0..2")
    # the build log says what was asked for: make it a partial corpus of 3 planned shapes
    log = lib / corpus.BUILDS_FILE
    entry = json.loads(log.read_text())
    log.write_text(json.dumps({**entry, "shape_specs": ["irregular:0..2"]}) + "\n")
    return lib


@pytest.fixture
def library(built, tmp_path):
    """A fresh copy of :func:`built` per test."""
    import shutil

    return shutil.copytree(built, tmp_path / "lib")


def test_the_build_log_names_the_command_options_and_commit(library):
    (entry,) = corpus.load_builds(library)
    assert entry["command"] == "certgrasp library build --shapes irregular:0..2"
    assert entry["fingers"] == [4] and entry["spec"]["planner"] == "search"
    assert entry["spec"]["time_budget"] == 5.0 and entry["executor"]["task_time_limit"] == 30.0
    assert set(entry["code"]) == {"certgrasp", "commit", "dirty"}


def test_pack_writes_a_checked_dataset_that_loads_from_its_index(library, tmp_path):
    dest = tmp_path / "ds"
    manifest = corpus.pack(library, dest, "test-corpus", "v0")
    assert manifest["counts"] == {"shapes": 2, "attempts": 2, "certificates": 1}
    assert manifest["generators"][0]["parameters"]["SIZE_RANGE"] == [0.03, 0.08]
    assert [b["command"] for b in manifest["builds"]] == ["certgrasp library build --shapes irregular:0..2"]
    assert not (dest / corpus.RECORD_DIR).exists()
    (cert_file,) = (dest / corpus.CERT_DIR).glob("*.json.gz")
    assert gzip.decompress(cert_file.read_bytes()).startswith(b"{")
    assert cert_file.stat().st_size < (library / corpus.CERT_DIR / cert_file.name[:-3]).stat().st_size
    entries = list(corpus.iter_corpus(dest))
    assert [(e.shape_spec, e.certified) for e in entries] == [("irregular:0", True), ("irregular:1", False)]
    cert = entries[0].certificate()
    assert cert.notes["plan_key"] == entries[0].record["key"] and cert.is_certified
    assert entries[1].certificate() is None
    assert entries[1].failure == "not_certified: no certified plan among 1 candidates"
    assert [t["candidate"] for t in entries[0].trials] == ["funnel(a)", "funnel(b)"]
    assert corpus.check_manifest(dest)["name"] == "test-corpus"
    # packing again is reproducible: the same certificate bytes
    before = cert_file.read_bytes()
    corpus.pack(library, dest, "test-corpus", "v0")
    assert cert_file.read_bytes() == before


def test_the_datasheet_is_computed_from_the_records(library, tmp_path):
    dest = tmp_path / "ds"
    corpus.pack(library, dest, "test-corpus", "v0", title="Test corpus")
    sheet = (dest / corpus.DATASHEET_FILE).read_text()
    assert sheet.startswith("# Test corpus\n")
    assert "Dataset **`test-corpus`**, version **`v0`**" in sheet
    assert "**2 of the 3 planned shapes**" in sheet and "Not yet built: 1 shapes (irregular:2)" in sheet
    assert "**Certified with N ≤ 4: 1/2 (50.0 %)**" in sheet
    assert "**Certified set containing ±3 mm × ±3 mm × ±20°: 0/2**" in sheet
    # time to the first certificate: the task's setup (2 s) plus the certified trial's elapsed (2.5 s)
    assert "min / p10 / median / p90 / max (shapes): 4 / 4 / 4 / 4 / 4 (1)" in sheet
    assert "by the last attempt's reason: other: 1" in sheet
    assert "Verified candidates: 3 (1 certified); the others by the condition the verifier failed " \
           "first: escape: 2" in sheet
    assert "`certgrasp library build --shapes irregular:0..2`" in sheet


def test_a_modified_or_malformed_dataset_is_a_clear_error(library, tmp_path):
    dest = tmp_path / "ds"
    corpus.pack(library, dest, "test-corpus", "v0")
    index = dest / corpus.INDEX_FILE
    good = index.read_text()
    index.write_text(good.replace('"irregular:1"', '"irregular:7"'))
    with pytest.raises(FormatError, match="SHA-256 differs from the manifest"):
        list(corpus.iter_corpus(dest))
    index.write_text(good)
    (cert_file,) = (dest / corpus.CERT_DIR).glob("*.json.gz")
    cert_file.write_bytes(b"not gzip")
    with pytest.raises(FormatError, match="SHA-256 differs"):
        corpus.check_manifest(dest)
    with pytest.raises(FormatError, match="not a readable gzip file"):
        next(corpus.iter_corpus(dest)).certificate()
    # a record whose certificate belongs to another record is refused by the plan-key check
    (dest / corpus.MANIFEST_FILE).unlink()
    first, second = (json.loads(x) for x in good.splitlines())
    second.update(status="certified", certificate=first["certificate"])
    index.write_text(json.dumps(second) + "\n")
    cert_file.write_bytes(gzip.compress((library / corpus.CERT_DIR / cert_file.name[:-3]).read_bytes()))
    with pytest.raises(FormatError, match="is for shape 'irregular-0', not 'irregular-1'"):
        next(corpus.iter_corpus(dest)).certificate()
    index.write_text('{"format": "certgrasp.library-record", "version": 1, "key": "k"}\n')
    with pytest.raises(FormatError, match=r"index.jsonl:1: record lacks shape_spec"):
        corpus.load_records(dest)
    (dest / corpus.MANIFEST_FILE).write_text('{"format": "other"}')
    with pytest.raises(FormatError, match="expected 'certgrasp.corpus'"):
        list(corpus.iter_corpus(dest))


def test_cli_library_pack_and_the_bench_report_from_the_corpus(library, tmp_path, capsys):
    from scripts.bench import sets as bench

    dest = tmp_path / "ds"
    assert main(["library", "pack", str(library), str(dest), "--name", "c", "--version", "v9"]) == 0
    assert "packed 2 shapes, 2 attempts, 1 certificates" in capsys.readouterr().out
    assert main(["library", "datasheet", str(dest)]) == 0
    assert (dest / "DATASHEET.md").read_text().startswith("# c v9\n")
    doc = tmp_path / "irr.md"
    assert bench.main(["--from-corpus", str(dest), "--irregular", "2", "--irregular-doc", str(doc)]) == 0
    text = doc.read_text()
    assert "nothing was run for this report; it reads the records of the corpus" in text
    assert "`certgrasp library build --shapes irregular:0..2`" in text
    assert "**Certified with N ≤ 4: 1/2 (50 %)**" in text
    assert "| 0 | 4 | yes |" in text and "funnel(b)" in text
    assert "| 1 | 4 | no |" in text
    assert "median 4 s" in text  # the record's wall-clock time to the first certificate
    with pytest.raises(SystemExit):
        bench.main(["--from-corpus", str(dest), "--irregular", "1", "--irregular-start", "5",
                    "--irregular-doc", str(doc)])


def test_escalate_tries_a_larger_finger_count_only_where_a_smaller_one_certified_nothing(library):
    from dataclasses import replace

    report = build_library(["irregular:0..1"], library, replace(SEARCH, fingers=(4, 6), escalate=True), FAST,
                           task_fn=T.relabelled_certified)
    assert report.ran == 1 and report.skipped == 2  # N = 4 done before; N = 6 on irregular:1 only
    builds = [(b["fingers"], b["escalate"]) for b in corpus.load_builds(library)]
    assert builds == [([4], False), ([4, 6], True)]
    got = sorted((r["shape_spec"], r["n_fingers"], r["status"]) for r in corpus.load_records(library))
    assert got == [("irregular:0", 4, "certified"), ("irregular:1", 4, "not_certified"),
                   ("irregular:1", 6, "not_certified")]
    sheet = corpus.datasheet(library)
    assert ("**Certified with N ≤ 6: 1/2 (50.0 %)**; with N = 6: 0 of the 1 shapes tried with 6 fingers"
            in sheet)


def test_failure_kinds_name_the_executor_and_the_goal_grasp_deadline():
    assert corpus.irregular_failure_kind("timeout: time limit of 150 s exceeded") == "timeout"
    assert corpus.irregular_failure_kind("error: AttributeError: x") == "error"
    deadline = ("no certified plan among 0 candidates; no goal grasp for the funnel and the ring: the "
                "goal-grasp search reached its deadline (the search's time budget) before the tries above")
    assert corpus.irregular_failure_kind(deadline) == "goal-grasp search out of time"
    assert corpus.irregular_failure_kind("no goal grasp for the funnel; none is observable") == (
        "no observable form-closure goal grasp")
    assert corpus.quantile([3.0, 1.0, 2.0], 0.9) == 3.0 and corpus.quantile([], 0.5) is None


def test_the_shipped_corpus_matches_its_manifest_and_its_datasheet_is_generated():
    manifest = corpus.check_manifest(corpus.SHIPPED_CORPUS)  # every file's SHA-256
    assert manifest["name"] == "certgrasp-irregular" and manifest["counts"]["shapes"] >= 50
    shipped = (corpus.SHIPPED_CORPUS / corpus.DATASHEET_FILE).read_text()
    assert shipped == corpus.datasheet(corpus.SHIPPED_CORPUS, manifest["title"])


def test_the_irregular_benchmark_doc_is_the_report_of_the_corpus_records(tmp_path):
    from pathlib import Path

    from scripts.bench import sets as bench

    doc = tmp_path / "irr.md"
    assert bench.main(["--from-corpus", "data/irregular-corpus", "--irregular", "50",
                       "--irregular-doc", str(doc)]) == 0
    shipped = (Path(__file__).resolve().parent.parent / "docs" / "bench_sets_irregular.md").read_text()
    # the first paragraph names the command (here with another --irregular-doc); the rest is equal
    assert doc.read_text().split("\n\n", 2)[2] == shipped.split("\n\n", 2)[2]


@pytest.mark.slow
def test_every_shipped_certificate_loads_checked_and_one_reverifies():
    entries = list(corpus.iter_corpus(corpus.SHIPPED_CORPUS, status=corpus.CERTIFIED))
    certs = [e.certificate() for e in entries]
    assert certs and all(c.is_certified for c in certs)
    assert entries[0].certificate(reverify=True).is_certified


def test_unpack_turns_a_dataset_back_into_a_library_that_resumes_and_repacks(library, tmp_path, capsys):
    """pack -> unpack -> build (a rerun does no work; a new shape is one new task) -> pack: the records
    and certificates survive the round trip and the build log keeps every step."""
    from dataclasses import replace

    ds, lib2, ds2 = tmp_path / "ds", tmp_path / "lib2", tmp_path / "ds2"
    corpus.pack(library, ds, "c", "v1")
    assert main(["library", "unpack", str(ds), str(lib2)]) == 0
    assert "unpacked 2 records" in capsys.readouterr().out
    strip = lambda rs: sorted((r["key"], r["status"], r["reason"]) for r in rs)  # noqa: E731
    assert strip(corpus.load_records(lib2)) == strip(corpus.load_records(library))
    (cert_entry,) = list(corpus.iter_corpus(lib2, status=corpus.CERTIFIED))
    assert cert_entry.record["certificate"].endswith(".json") and cert_entry.certificate() is not None
    report = build_library(["irregular:0..1"], lib2, SEARCH, FAST, task_fn=T.relabelled_certified)
    assert (report.ran, report.skipped) == (0, 2)
    report = build_library(["irregular:0..1"], lib2, replace(SEARCH, fingers=(4, 6), escalate=True), FAST,
                           task_fn=T.relabelled_certified)
    assert report.ran == 1  # N = 6 on the shape N = 4 did not certify
    builds = corpus.load_builds(lib2)
    assert len(builds) == len(corpus.load_builds(library)) + 3 and "unpacked_from" in builds[-3]
    assert builds[-3]["unpacked_from"]["dataset_version"] == "v1"
    manifest = corpus.pack(lib2, ds2, "c", "v2")
    assert manifest["counts"] == {"shapes": 2, "attempts": 3, "certificates": 1}
    # unpacking over a library would mix two histories: a one-line error, exit status 2
    assert main(["library", "unpack", str(ds), str(lib2)]) == 2
    assert "already holds a library" in capsys.readouterr().err

"""The climb benchmark's command line and its recording planner (scripts.bench.climb)."""

from __future__ import annotations

import pytest

from scripts.bench.climb import Recording, main


@pytest.mark.parametrize("argv", [["--box", "5,5"], ["--box", "0,0,0", "--objective", "box"],
                                  ["--rejudge-set", "no_such_field=1"], ["--rejudge-set", "motion_step=-1"],
                                  ["--rejudge-set", "escape_margin"], ["--rejudge", "-1"]])
def test_bad_arguments_exit_before_any_work(argv: list[str], capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as e:
        main(["--shapes", "no-such-shape", *argv])
    assert e.value.code == 2
    assert "error" in capsys.readouterr().err


def test_the_recording_planner_passes_candidates_and_verdicts_through() -> None:
    class Inner:
        deadline = None
        notes = ["n"]

        def propose(self, shape, request):  # noqa: ANN001, ANN202
            got = yield "a"
            got = yield f"b after {got}"
            assert got == "vb"

    rec = Recording(Inner())
    rec.deadline = 5.0
    assert rec.inner.deadline == 5.0 and rec.notes == ["n"]
    gen = rec.propose(None, None)
    assert next(gen) == "a"
    assert gen.send("va") == "b after va"
    with pytest.raises(StopIteration):
        gen.send("vb")
    assert rec.judged == [("a", "va"), ("b after va", "vb")]


def test_append_keeps_the_other_shapes_rows_with_their_command(tmp_path) -> None:  # noqa: ANN001
    """A row written before ``--append`` existed gets the file's command, commit and options; the
    report then names each row's command (no shape is run: the shape list is empty)."""
    import json
    from dataclasses import asdict

    from scripts.bench.climb import Row

    old = ["--shapes", "cross", "--objective", "box", "--budget", "77", "--steps", "1", "0.5"]
    path = tmp_path / "bench_climb.json"
    path.write_text(json.dumps({"argv": old, "commit": "abc", "rows": [asdict(Row("cross"))]}))
    doc = tmp_path / "doc.md"
    argv = ["--shapes", "--objective", "box", "--append", "--out", str(tmp_path), "--doc", str(doc)]
    assert main(argv) == 0
    text = doc.read_text()
    assert "at commit abc" in text and "budget 77 s" in text and "steps=(1, 0.5) mm" in text
    rows = json.loads(path.read_text())["rows"]
    assert [r["shape"] for r in rows] == ["cross"] and rows[0]["budget"] == 77
    # --merge adds another file's rows (the same shape too), each with its own command
    other = tmp_path / "other"
    other.mkdir()
    (other / "bench_climb.json").write_text(json.dumps({"argv": old[:2] + ["--budget", "55"], "commit": "def",
                                                        "rows": [asdict(Row("cross"))]}))
    assert main([*argv, "--merge", str(other / "bench_climb.json")]) == 0
    assert [r["budget"] for r in json.loads(path.read_text())["rows"]] == [77, 55]
    assert "at commit def" in doc.read_text()

"""``certgrasp bench NAME``: every benchmark runs one way, through scripts/bench/."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from scripts.bench import BENCHMARKS, validate_doc
from scripts.cli import main


def test_bench_env_runs_at_tiny_size(tmp_path, capsys):
    out = tmp_path / "env"
    argv = ["bench", "env", "--steps", "5", "--repeats", "1", "--frames", "1", "--out", str(out)]
    assert main(argv) == 0
    report = json.loads((out / "bench_env.json").read_text())
    assert report  # the benchmark wrote its measurements
    assert "wrote" in capsys.readouterr().out


def test_bench_physics_runs_at_tiny_size(tmp_path, capsys):
    out, doc = tmp_path / "physics", tmp_path / "bench_physics.md"
    argv = ["bench", "physics", "--shapes", "square", "--steps", "20", "--adversarial-steps", "10",
            "--throughput-steps", "20", "--out", str(out), "--doc", str(doc)]
    assert main(argv) == 0
    report = json.loads((out / "bench_physics_square.json").read_text())
    assert [r["policy"] for r in report["rows"]] == ["random", "squeeze", "pinch"]
    assert "| square | pinch |" in doc.read_text()
    # the default is the -v1 physics, recorded in the report and on the page
    assert report["env_id"] == "grasp_env/SensorlessGrasp-v1" and report["config"]["substep_growth"] == 2.0
    assert "on `grasp_env/SensorlessGrasp-v1`" in doc.read_text()
    assert main(argv[:-2] + ["--env-version", "v0", "--out", str(tmp_path / "v0")]) == 0
    v0 = json.loads((tmp_path / "v0" / "bench_physics_square.json").read_text())
    assert v0["env_id"] == "grasp_env/SensorlessGrasp-v0" and v0["config"]["substep_growth"] is None
    (out / "bench_physics_other.json").write_text(json.dumps({**v0, "command": "x"}))
    capsys.readouterr()
    assert main(["bench", "physics", "--render-only", "--out", str(out), "--doc", str(doc)]) != 0
    assert "different ids" in capsys.readouterr().err  # one page never mixes two physics


def test_bench_unknown_name_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "nonexistent"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.parametrize("name", sorted(BENCHMARKS))
def test_every_benchmark_module_has_main(name):
    import importlib

    module = importlib.import_module(f"scripts.bench.{name}")
    assert callable(module.main)


def test_bench_verify_runs_at_tiny_size(tmp_path, capsys):
    out, doc = tmp_path / "verify", tmp_path / "bench_verify.md"
    argv = ["bench", "verify", "--plans", "square", "--repeats", "1", "--wedge-poses", "0",
            "--out", str(out), "--doc", str(doc)]
    assert main(argv) == 0
    report = json.loads((out / "bench_verify.json").read_text())
    (row,) = report["rows"]
    assert row["plan"] == "square" and row["verdicts"] == "C/C/C" and row["stored_set_confirmed"]
    assert 0 < sum(row["phases"].values()) <= row["cpu"] * 1.01 + 1e-3  # phases are parts of the run
    # this checkout as its own baseline: the same result digest, alternating runs
    assert main([*argv, "--baseline", str(Path(__file__).resolve().parents[1])]) == 0
    line = next(x for x in doc.read_text().splitlines() if x.startswith("| square |"))
    assert line.endswith(f"× | yes | `{row['digest']}` |")


def _csv(path: Path) -> list[dict[str, str]]:
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_bench_cage_runs_at_tiny_size(tmp_path, capsys):
    out = tmp_path / "cage"
    assert main(["bench", "cage", "--seeds", "1", "--fingers", "3", "--time-limit", "5", "--no-library",
                 "--out", str(out)]) == 0
    (row,) = _csv(out / "results.csv")
    assert row["n_fingers"] == "3" and row["status"] in ("found", "infeasible", "timed_out")  # not "error"
    if row["status"] == "found":  # every cage the MIP finds is judged by the verifier
        assert row["verdict"] in ("CERTIFIED", "REFUTED", "UNKNOWN")
    assert (out / "solve_time_hist.png").is_file() and "N=3: 1 instances" in capsys.readouterr().out


def test_bench_crosscheck_runs_at_tiny_size(tmp_path):
    out = tmp_path / "cc"
    assert main(["bench", "crosscheck", "--poses", "3", "--modes", "push", "--shapes", "square",
                 "--out", str(out)]) == 0
    (row,) = _csv(out / "crosscheck.csv")
    assert (row["certificate"], row["mode"], row["poses"]) == ("square", "push", "3")
    assert row["jammed"] == "0" and row["passed"] == "True"
    assert "square" in (out / "crosscheck.md").read_text()


def test_bench_validate_runs_at_tiny_size(tmp_path):
    out = tmp_path / "val"
    assert main(["bench", "validate", "--episodes", "2", "--scales", "1", "--shapes", "square",
                 "--compare-env-id", "grasp_env/SensorlessGrasp-v0", "--out", str(out)]) == 0
    rows = _csv(out / "summary.csv")
    certified = next(r for r in rows if r["pose_set"] == "certified")
    assert certified["episodes"] == "2" and certified["in_set_fraction"] == "1.0"
    assert int(certified["successes"]) == 2  # the expert inside its certified set
    assert [r["pose_set"] for r in rows] == ["certified", "certified on grasp_env/SensorlessGrasp-v0",
                                             "to completion", "box x1"]
    assert certified["env_id"] == "grasp_env/SensorlessGrasp-v1"
    assert all(float(r["ms_per_step"]) > 0 and r["crushed"] == "0" for r in rows)
    run = json.loads((out / "run.json").read_text())
    assert run["compare_env_id"] == "grasp_env/SensorlessGrasp-v0" and run["argv"][0] == "--episodes"
    # one in-set episode marked as a crush-guard failure: the rendered page must list it
    episodes = _csv(out / "episodes.csv")
    episodes[1].update(success="False", crushed="True")
    with (out / "episodes.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(episodes[0]))
        w.writeheader()
        w.writerows(episodes)
    page = validate_doc.render([validate_doc.load_run(out)])
    assert "| square | `grasp_env/SensorlessGrasp-v1` | 1 |" in page and "| yes |" in page
    assert "`grasp_env/SensorlessGrasp-v1` / `grasp_env/SensorlessGrasp-v0`" in page
    # a later run of the same shape supersedes the earlier run's rows; other shapes' rows stay
    first = validate_doc.load_run(out)
    other = {**first, "summary": [{**r, "shape": "T"} for r in first["summary"]],
             "episodes": [{**e, "shape": "T"} for e in first["episodes"]]}
    rerun = {**first, "summary": [{**r, "successes": "1"} for r in first["summary"]], "episodes": []}
    kept = validate_doc.supersede([first, other, rerun])
    assert [k["shapes"] for k in kept] == [["T"], ["square"]]
    assert all(r["successes"] == "1" for r in kept[1]["summary"])
    page = validate_doc.render([first, other, rerun])
    assert page.count("| square | certified |") == 1 and page.count("| T | certified |") == 1
    assert "rows shown: T." in page and "rows shown: square." in page


def test_bench_validate_scales_an_every_orientation_set_to_at_most_180_degrees(tmp_path):
    out = tmp_path / "val"
    assert main(["bench", "validate", "--largest", "--episodes", "1", "--scales", "2", "--shapes", "square",
                 "--out", str(out)]) == 0  # the square's largest set holds every orientation
    (box,) = [r for r in _csv(out / "summary.csv") if r["pose_set"] == "box x2"]
    assert box["spec"].endswith(",180.0000")


def test_bench_executor_overhead_runs_at_tiny_size(tmp_path):
    doc, raw = tmp_path / "ex.md", tmp_path / "ex.json"
    assert main(["bench", "executor", "--skip-speedup", "--empty", "3", "--repeats", "1",
                 "--doc", str(doc), "--raw", str(raw)]) == 0
    report = json.loads(raw.read_text())
    assert report["speed"] is None and set(report["overhead"]) == {"local", "ray"}
    for backend in ("local", "ray"):
        assert report["overhead"][backend]["n"] == 3 and report["overhead"][backend]["per_task"] > 0
    assert "| ray | 3 × 1 |" in doc.read_text()


def test_bench_validate_takes_certificate_files(tmp_path):
    out = tmp_path / "val"
    cert = Path(__file__).resolve().parents[1] / "agents" / "plans" / "square.json"
    assert main(["bench", "validate", "--episodes", "2", "--scales", "1", "--files", str(cert),
                 "--out", str(out)]) == 0
    rows = _csv(out / "summary.csv")
    assert {r["shape"] for r in rows} == {"square"}
    certified = next(r for r in rows if r["pose_set"] == "certified")
    assert certified["episodes"] == "2" and int(certified["successes"]) == 2
    with pytest.raises(SystemExit):
        main(["bench", "validate", "--files", str(cert), "--largest", "--out", str(out)])


@pytest.mark.parametrize("name, extra", [("climb", []), ("cagefirst", ["--starts", "1"])])
def test_bench_set_growth_runs_at_tiny_size(tmp_path, name, extra):
    """The cage-first and volume-climb benchmarks end to end on the square with a 5 s budget: their
    JSON and report are written, and the square's shipped set is what the search judged first."""
    out = tmp_path / name
    assert main(["bench", name, "--shapes", "square", "--budget", "5", *extra, "--out", str(out),
                 "--doc", str(out / "doc.md")]) == 0
    record = json.loads((out / f"bench_{name}.json").read_text())
    assert [r["shape"] for r in record["rows"]] == ["square"] and record["argv"][:2] == ["--shapes", "square"]
    assert "| square |" in (out / "doc.md").read_text()


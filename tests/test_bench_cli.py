"""``certgrasp bench NAME``: every benchmark runs one way, through scripts/bench/."""

from __future__ import annotations

import json

import pytest

from scripts.bench import BENCHMARKS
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

"""The results report: tables generated from an evaluation's summary into the marked doc sections."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from agents.evaluate import SUMMARY_COLUMNS, EvalConfig
from scripts.results_report import END, START, main


def _row(agent: str, shape: str, pose_set: str, k: int, n: int = 20) -> dict:
    from agents.metrics import wilson_interval

    lo, hi = wilson_interval(k, n)
    base = {c: 0.0 for c in SUMMARY_COLUMNS}
    base.update(agent=agent, shape=shape, pose_set=pose_set, episodes=n, success_rate=k / n,
                success_lo=lo, success_hi=hi, cage_checked=n, certified_checked=0,
                certified_share=float("nan"), penetration_p90=2e-4, penetration_max=3e-4)
    return base


ROWS = [_row("expert", "square", "certified", 20), _row("bc", "square", "certified", 20),
        _row("expert", "T", "certified", 20), _row("bc", "T", "certified", 16),
        _row("expert", "T", "box5", 2), _row("bc", "T", "box5", 12)]


def _fake_run(out: Path, rows: list[dict] = ROWS) -> None:
    out.mkdir()
    with open(out / "summary.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(SUMMARY_COLUMNS))
        w.writeheader()
        w.writerows(rows)
    cfg = EvalConfig(shapes=("square", "T"), agents=("expert", "bc"), pose_sets=("certified", "box5"),
                     episodes=20)
    from dataclasses import asdict

    (out / "results.md").write_text(f"| table |\n\nEvaluation wall time 12 s. Configuration: "
                                    f"`{json.dumps(asdict(cfg))}`\n\nCode: certgrasp 0.1, git commit abc\n")


def test_report_replaces_only_the_marked_sections(tmp_path):
    out = tmp_path / "run"
    _fake_run(out)
    doc, readme = tmp_path / "doc.md", tmp_path / "README.md"
    for p in (doc, readme):
        p.write_text(f"hand-written head\n{START}\nold table\n{END}\nhand-written tail\n")
    assert main([str(out), "--doc", str(doc), "--readme", str(readme), "--img", str(tmp_path / "img")]) == 0
    text = doc.read_text()
    assert text.startswith("hand-written head\n") and text.endswith("hand-written tail\n")
    assert "old table" not in text and "git commit abc" in text
    assert "--shapes square T --plan largest --agents expert bc --pose-sets certified box5" in text
    assert "≥ 95 % on 1 of 2 shapes; below on T 80 %" in text  # 16/20 on the T
    assert "behaviour cloning on T, box5: 60 % vs 10 % (intervals separate)" in text
    assert "higher in 1 cells, equal in 1, lower in 1" in text
    assert "0.20 / 0.30" in text  # penetration p90 / max in mm
    assert "Not in these tables: the pose sets box2, all-orientations, which no run above covers" in text
    pooled = readme.read_text()
    assert "| certified expert | 100 | 100 |" in pooled  # success matrix, certified set
    assert "90 % [" in pooled and "(2 shapes)" in pooled  # bc pooled on the certified sets: 36/40


def test_report_refuses_a_doc_without_markers(tmp_path):
    out = tmp_path / "run"
    _fake_run(out)
    (tmp_path / "doc.md").write_text("no markers\n")
    with pytest.raises(SystemExit, match="no <!-- results:start -->"):
        main([str(out), "--doc", str(tmp_path / "doc.md"), "--readme", str(tmp_path / "doc.md")])


def test_train_all_resume_skips_only_the_same_spec_and_certificate(tmp_path):
    from dataclasses import asdict

    from agents.learn.train import TrainSpec
    from agents.plan_library import library_plan
    from scripts.train_all import already_trained

    spec = TrainSpec("bc", "square", episodes=2, epochs=1)
    largest, mip = library_plan("square"), library_plan("square", "mip")
    assert not already_trained(tmp_path, spec, largest)
    d = tmp_path / "square" / "bc"
    d.mkdir(parents=True)
    from agents.learn.train import imitation_configs

    learner = asdict(imitation_configs(spec)[0])
    meta = {"spec": asdict(spec), "certificate_digest": largest.digest(), "learner": learner}
    (d / "train.json").write_text(json.dumps(meta))
    assert already_trained(tmp_path, spec, largest)
    assert not already_trained(tmp_path, spec, mip)
    # a record written before TrainSpec had its observation fields: that run had their defaults
    old = {k: v for k, v in meta["spec"].items() if k not in ("obs_type", "obs_size")}
    (d / "train.json").write_text(json.dumps(meta | {"spec": old}))
    assert already_trained(tmp_path, spec, largest)
    (d / "train.json").write_text(json.dumps(meta))
    from dataclasses import replace

    assert not already_trained(tmp_path, replace(spec, obs_type="state"), largest)

    assert not already_trained(tmp_path, replace(spec, epochs=2), largest)
    # the learner settings of the hyperparameter file changed since: retrain
    (d / "train.json").write_text(json.dumps(meta | {"learner": learner | {"normalize": False}}))
    assert not already_trained(tmp_path, spec, largest)


def test_failure_breakdown_counts_the_failures_of_a_missed_cell():
    from scripts.results_report import failure_breakdown

    rows = [_row("bc", "T", "certified", 2, n=4), _row("dagger", "T", "certified", 4, n=4)]

    def ep(agent, success, length, crushed, l1):
        return {"agent": agent, "shape": "T", "pose_set": "certified", "success": str(success),
                "length": str(length), "crushed": str(crushed), "l1_error": str(l1),
                "final_penetration": "0.0003", "tracking": "0.002"}

    episodes = [ep("bc", 1, 20, False, 1e-4), ep("bc", 1, 22, False, 2e-4), ep("bc", 0, 200, False, 0.03),
                ep("bc", 0, 31, True, 0.004)] + [ep("dagger", 1, 20, False, 1e-4)] * 4
    text = failure_breakdown(rows, episodes, 200)
    (line,) = [s for s in text.splitlines() if s.startswith("| behaviour cloning")]
    assert line.startswith("| behaviour cloning | T | 2/4 | 1 | 1 | 0 | 30.00 |")  # median of the two: upper
    assert "| DAgger" not in text  # 100 %: not a miss


def test_report_combines_runs_with_disjoint_cells(tmp_path):
    """The certified sets from one run, the larger sets from another: one table; a cell in both refuses."""
    _fake_run(tmp_path / "a", ROWS[:4])
    _fake_run(tmp_path / "b", ROWS[4:])
    doc = tmp_path / "doc.md"
    doc.write_text(f"{START}\n{END}\n")
    argv = ["--doc", str(doc), "--readme", str(doc), "--img", str(tmp_path / "img")]
    assert main([str(tmp_path / "a"), str(tmp_path / "b"), *argv]) == 0
    text = doc.read_text()
    assert text.count("git commit abc") == 2  # one provenance line per run (README section here)
    assert "behaviour cloning on T, box5: 60 % vs 10 %" in text
    assert (tmp_path / "img" / "success_vs_uncertainty.png").stat().st_size > 0
    _fake_run(tmp_path / "c", ROWS[3:5])
    with pytest.raises(SystemExit, match="cell bc/T/certified is in both"):
        main([str(tmp_path / "a"), str(tmp_path / "c"), *argv])


def test_imitation_diag_reports_a_missing_model(tmp_path, capsys):
    from scripts.imitation_diag import main as diag

    assert diag(["--shapes", "square", "--agents", "bc", "--episodes", "1", "--models", str(tmp_path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("| agent | shape | success") and out[2] == "| bc | square | no trained model |"


def test_pose_coverage_counts_poses_outside_the_certified_set(tmp_path):
    """Modulo symmetry: the square turned by 90° at the nominal position is inside; 5 cm off is not."""
    from scripts.results_report import Run, pose_coverage

    cfg = {"shapes": ["square"], "pose_sets": ["box5"], "agents": ["expert"], "plan": "largest"}
    cell = {"agent": "expert", "shape": "square", "pose_set": "box5"}
    eps = [{**cell, "x0": str(x), "y0": "0", "theta0": str(t)}
           for x, t in ((0.0, 0.0), (0.0, np.pi / 2), (0.05, 0.1))]
    text = pose_coverage([Run(tmp_path, [], cfg, "", "", eps)])
    assert "| square | box5 | 3 | 1 (33 %) | 5.7 |" in text


def test_cage_table_keeps_proven_escapes_apart_from_unproven_episodes(tmp_path):
    """Pooled over the shapes: kept / proven escape / unproven of the checked episodes; a run without
    the unproven column (older code, whose "violation" meant unproven) shows no count."""
    from scripts.results_report import cage_table

    rows = [_row("expert", "square", "certified", 20) | {"cage_violation_rate": 0.1,
                                                         "cage_unproven_rate": 0.25},
            _row("expert", "T", "certified", 10, n=10) | {"cage_unproven_rate": 0.5},
            _row("bc", "T", "certified", 20) | {"cage_unproven_rate": math.nan}]
    text = cage_table(rows)
    assert "| certified expert | 18 / 2 / 10 (30) |" in text  # 20: 2 escaped, 5 unproven; 10: 5 unproven
    assert "| behaviour cloning | – |" in text
    _fake_run(tmp_path / "run", rows[:2])
    doc = tmp_path / "doc.md"
    doc.write_text(f"{START}\n{END}\n")
    assert main([str(tmp_path / "run"), "--doc", str(doc), "--readme", str(doc), "--img", str(tmp_path)]) == 0
    assert "| certified expert | 18 / 2 / 10 (30) |" in doc.read_text()

"""Every known CLI error path: one ``certgrasp: error: ...`` line, one ``hint: ...`` line, exit status 2.

Paths that do not meet this yet are listed with ``xfail(strict=True)`` and the reason, so that the
suite stays green while the defect is visible, and a fix makes the test fail until the mark goes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from helpers_certificates import square_certificate

from certifier.certificate import unverified_verdicts
from scripts.cli import _command_modules, main


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Bad and good input files, by name."""
    d = tmp_path_factory.mktemp("cli")
    cert = square_certificate()
    paths = {name: d / f"{name}.json" for name in
             ("cert", "tampered", "uncertified", "bad_json", "self_intersecting", "missing", "ten_metres")}
    cert.to_json(paths["cert"])
    doc = json.loads(paths["cert"].read_text())
    doc["payload"]["n_fingers"] = 3
    paths["tampered"].write_text(json.dumps(doc))
    replace(cert, verdicts=unverified_verdicts("not verified")).to_json(paths["uncertified"])
    paths["bad_json"].write_text("{not json")
    bowtie = {"name": "bowtie", "parts": [[[0, 0], [1, 1], [1, 0], [0, 1]]]}
    paths["self_intersecting"].write_text(json.dumps(bowtie))
    ten_metres = {"name": "big", "parts": [[[-5, -5], [5, -5], [5, 5], [-5, 5]]]}  # given in metres
    paths["ten_metres"].write_text(json.dumps(ten_metres))
    paths["no_dir"] = d / "no_such_dir" / "plan.json"
    paths["file_parent"] = paths["bad_json"] / "demo"
    return {k: str(v) for k, v in paths.items()}


# (argv with {file} placeholders, a fragment the error line must contain)
CASES = [
    ("demo --shape nosuch", "unknown shape"),
    ("demo --shape {missing}", "not found"),
    ("demo --shape {bad_json}", "malformed JSON"),
    ("demo --shape {self_intersecting}", "self-intersecting"),
    ("demo --episodes 0", "--episodes"),
    ("demo --fingers 1", "--fingers"),
    ("demo --time-limit 0", "--time-limit"),
    ("demo --animated -1", "--animated"),
    ("demo --shape square --certificate {missing}", "not found"),
    ("demo --shape square --certificate {tampered}", "hash mismatch"),
    ("demo --shape square --certificate {uncertified}", "not certified"),
    ("demo --shape square --certificate {bad_json}", "malformed JSON"),
    ("demo --shape T --certificate {cert}", "for shape 'square'"),
    ("demo --shape square --fingers 3 --certificate {cert}", "4 fingers"),
    ("certify nosuch", "unknown shape"),
    ("cage nosuch", "unknown shape"),
    ("simulate nosuch", "unknown shape"),
    ("simulate square --episodes 0", "--episodes"),
    ("shape-info {self_intersecting}", "self-intersecting"),
    ("shape-info square --box 0", "--box"),
    ("verify-cage {missing}", "not found"),
    ("verify-cage {bad_json}", "malformed JSON"),
    ("verify-cage {cert}", "expected 'certgrasp.cage'"),
    ("plans --rebuild --shapes nosuch", "not library shapes"),
    pytest.param("verify {tampered}", "hash mismatch"),
    pytest.param("evaluate --episodes 0", "--episodes"),
    pytest.param("train --algo bc --steps 0", "--steps"),
    pytest.param("train --algo ppo --waypoint-cost -1", "--waypoint-cost"),
    pytest.param("train --algo ppo --waypoint-timing per-finger", "--waypoint-timing needs"),
    pytest.param("certify square --fingers 1", "--fingers"),
    pytest.param("certify square --steps 0", "--steps"),
    pytest.param("cage square --wall 0.1 --wall-points 0", "--wall-points"),
    # issue 14: bad input that crashed, hung or was accepted
    ("cage square --fingers 0", "--fingers"),
    ("certify square --fingers 100", "--fingers must be between 2 and 8"),
    ("demo --fingers 100", "--fingers must be between 2 and 8"),
    ("certify square --refinements -1", "--refinements"),
    ("certify square --improve -3", "--improve"),
    ("certify square --time-limit 0", "--time-limit"),
    ("certify square --out {no_dir}", "does not exist"),
    ("certify square --plot {no_dir}", "does not exist"),
    ("cage square --out {no_dir}", "does not exist"),
    ("demo --shape square --out {file_parent}", "not a writable directory"),
    ("shape-info {ten_metres}", "workspace"),
    ("certify {ten_metres}", "workspace"),
    ("demo --shape {ten_metres}", "workspace"),
    ("shape-info random:0:200", "boundary vertices"),
    ("certify random:0:200", "boundary vertices"),
    ("verify {cert} --wedge-poses -1", "--wedge-poses"),
    ("verify {cert} --plot {no_dir}", "does not exist"),
    ("simulate square --out {no_dir}", "does not exist"),
    ("evaluate --out {file_parent}", "not a writable directory"),
    # answers in the units of the option (mm and degrees in box:X,Y,DEG), naming the option
    ("simulate square --pose-set box:500,500,20", "below the workspace half-width, 150 mm"),
    ("simulate square --pose-set box:5,5,400", "at most 180 degrees"),
    ("cage square --slices 4", "--slices must be odd"),
    ("cage square --wall nan", "--wall must be finite"),
    ("certify square --steps 2 --jaw 0,1 --jaw-angle nan", "--jaw-angle must be finite"),
    ("certify square --steps 2 --jaw 0,1 --min-opening 0.2 --max-opening 0.1",
     "--max-opening must be at least --min-opening (0.2 m), got 0.1 m"),
    ("certify square --steps 2 --jaw 0,9", "--jaw 0,9: no finger 9"),
    # --plan: a largest set ships for library shapes only; evaluate's shape and pose-set choices
    ("simulate random:3", "no largest-set certificate ships for 'random:3'"),
    ("demos --shape random:3 --out certgrasp/r3/x-v0", "no largest-set certificate ships"),
    ("evaluate --all --shapes square", "--all and --shapes exclude each other"),
    ("evaluate --pose-sets ball", "unknown pose set 'ball'"),
    ("evaluate --pose-sets box0", "must be positive"),
]


def _run(argv: list[str], capsys) -> tuple[int | None, list[str], str]:
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse errors
        rc = exc.code
    except Exception as exc:  # noqa: BLE001 - a traceback is exactly the failure this test reports
        pytest.fail(f"{' '.join(argv)} raised {type(exc).__name__}: {exc}")
    out = capsys.readouterr()
    return rc, [line for line in out.err.splitlines() if line.strip() and "it/s" not in line], out.out


@pytest.mark.parametrize(("command", "fragment"), CASES)
def test_error_is_one_line_with_a_hint(command, fragment, files, capsys):
    argv = command.format(**files).split()
    rc, err, _ = _run(argv, capsys)
    assert rc == 2, f"exit status {rc}"
    assert len(err) == 2, err
    assert err[0].startswith("certgrasp: error: ") and fragment in err[0], err[0]
    assert err[1].startswith("hint: ") and len(err[1]) > len("hint: "), err[1]


def test_console_script_exit_status_and_no_traceback(files):
    """The real process: non-zero status, two lines on stderr, nothing on stdout."""
    script = Path(sys.executable).with_name("certgrasp")
    if not script.is_file():
        pytest.skip("the certgrasp console script is not installed next to this interpreter")
    proc = subprocess.run([str(script), "demo", "--shape", "square", "--certificate", files["tampered"]],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith("certgrasp: error: ") and lines[1].startswith("hint: ")
    assert "Traceback" not in proc.stderr and proc.stdout == ""


@pytest.mark.parametrize("command", [m.NAME for m in _command_modules()])
def test_every_subcommand_has_help_with_examples(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text and f"certgrasp {command}" in text.split("examples:")[1]


def test_uncertifiable_request_is_one_line(tmp_path, monkeypatch, capsys):
    """Three fingers on the square: no form-closure goal exists, the MIP is infeasible for every option."""
    monkeypatch.setenv("CERTGRASP_CACHE", str(tmp_path))
    argv = ["demo", "--shape", "square", "--fingers", "3", "--quiet", "--out", str(tmp_path)]
    rc, err, _ = _run(argv, capsys)
    assert rc == 2 and len(err) == 2, err
    assert err[0].startswith("certgrasp: error: no certificate for 'square' with 3 fingers"), err[0]
    assert err[1].startswith("hint: ")
    assert not list(tmp_path.glob("*.json"))   # nothing uncertified was cached

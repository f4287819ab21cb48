"""CLI conventions: --version, one jaw syntax (A,B) for certify and cage, angles answered in degrees."""

from __future__ import annotations

import pytest

from scripts.cli import build_parser, main


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("certgrasp ")


@pytest.mark.parametrize("command", ["certify", "cage"])
def test_one_jaw_syntax_and_the_old_one_still_parses(command, capsys):
    parser = build_parser()
    new = parser.parse_args([command, "T", "--jaw", "0,1", "--jaw", "2,3"])
    assert new.jaw == [(0, 1), (2, 3)]
    assert capsys.readouterr().err == ""
    old = parser.parse_args([command, "T", "--jaw", "0", "1"])
    assert old.jaw == [(0, 1)]
    assert "deprecated" in capsys.readouterr().err
    assert parser.parse_args([command, "T"]).jaw == []


@pytest.mark.parametrize("argv, fragment", [
    (["certify", "T", "--theta0", "100"], "--theta0: must be in [0, 90) degrees, got 100"),
    (["cage", "T", "--theta-max", "200"], "--theta-max: must be in (0, 180] degrees, got 200"),
    (["library", "build", "--shapes", "T", "--out", "x", "--steps", "2", "--theta0", "100"],
     "--theta0: must be in [0, 90) degrees, got 100"),
    (["certify", "T", "--jaw", "0,x"], "--jaw: expected two comma-separated finger indices"),
])
def test_bad_values_are_answered_in_the_units_of_the_option(argv, fragment, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert fragment in capsys.readouterr().err

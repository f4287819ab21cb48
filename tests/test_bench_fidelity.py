"""``scripts.bench.fidelity``: its cases parse, and bad ones are refused."""

from __future__ import annotations

import argparse

import pytest

from scripts.bench import fidelity


def test_fidelity_cases_parse_and_bad_ones_are_refused():
    assert fidelity.parse_case("I-beam:12") == ("I-beam", 12)
    for bad in ("T", "T:", ":3", "T:x"):
        with pytest.raises(argparse.ArgumentTypeError):
            fidelity.parse_case(bad)
    with pytest.raises(ValueError, match="beyond the pool"):
        fidelity.make_cases([("T", 5)], seed=1, pool=5)

"""Plan library: keys, the cache, re-verification on load, and refusal of corrupted or mismatched files."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from helpers_certificates import square_certificate

from agents.plan_library import (
    PLANS_DIR,
    PlanSpec,
    SearchSpec,
    cached_path,
    find_plan_path,
    get_plan,
    library_plan,
    library_status,
    load_checked,
    plan_key,
    spec_from_dict,
)
from certifier.errors import FormatError
from certifier.geometry import get_shape, shape_names

SQUARE = get_shape("square")
SPEC = PlanSpec(theta0=0.3, n_steps=3)


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CERTGRASP_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def stored(spec=SPEC):
    """The test certificate carrying the plan key of ``spec``."""
    cert = square_certificate()
    return replace(cert, notes={"plan_key": plan_key(SQUARE, spec), "plan_spec": spec.key_fields()})


def test_plan_key_depends_on_the_problem_not_on_the_budget():
    assert plan_key(SQUARE, SPEC) == plan_key(SQUARE, replace(SPEC, time_limit=5.0, max_refinements=0))
    assert plan_key(SQUARE, SPEC) != plan_key(SQUARE, replace(SPEC, theta0=0.31))
    assert plan_key(SQUARE, SPEC) != plan_key(get_shape("rectangle"), SPEC)
    assert plan_key(SQUARE, SPEC) != plan_key(SQUARE, replace(SPEC, n_fingers=5))


def test_search_spec_keys_round_trip_and_bad_specs_are_named():
    spec = SearchSpec(uncertainty="1,1,5", max_candidates=7)
    assert spec_from_dict(spec.key_fields()) == spec and spec_from_dict(SPEC.key_fields()) == SPEC
    assert plan_key(SQUARE, spec) == plan_key(SQUARE, replace(spec, time_budget=30.0))  # not hashed
    assert plan_key(SQUARE, spec) != plan_key(SQUARE, replace(spec, max_candidates=8))
    assert plan_key(SQUARE, spec) != plan_key(SQUARE, replace(spec, uncertainty=None))
    assert plan_key(SQUARE, SearchSpec()) != plan_key(SQUARE, PlanSpec())
    with pytest.raises(FormatError, match="unknown planner 'magic'"):
        spec_from_dict({"planner": "magic"})
    with pytest.raises(FormatError, match="max_candidates must be >= 1"):
        spec_from_dict({"planner": "search", "max_candidates": 0})
    with pytest.raises(ValueError, match="--uncertainty must be"):
        SearchSpec(uncertainty="5,5")
    with pytest.raises(ValueError, match="time_budget must be positive"):
        SearchSpec(time_budget=0.0)


def test_cache_round_trip(cache):
    path = cached_path(SQUARE, SPEC)
    assert path.parent == cache and not path.exists()
    with pytest.raises(ValueError, match="no certified plan"):
        get_plan(SQUARE, SPEC)
    path.parent.mkdir(parents=True)
    stored().to_json(path)
    assert find_plan_path(SQUARE, SPEC) == path
    cert = get_plan(SQUARE, SPEC)
    assert cert.is_certified and cert.digest() == stored().digest()


def test_corrupted_cache_file_is_refused(cache):
    path = cached_path(SQUARE, SPEC)
    path.parent.mkdir(parents=True)
    text = stored().to_json()
    doc = json.loads(text)
    doc["payload"]["waypoints"][0][0][0] += 1e-3  # an edited plan, old hash
    path.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="hash mismatch"):
        get_plan(SQUARE, SPEC)
    path.write_text(text[: len(text) // 2])  # truncated file
    with pytest.raises(FormatError, match="malformed JSON"):
        get_plan(SQUARE, SPEC)


def test_uncertified_or_mismatched_certificates_are_refused(cache, tmp_path):
    path = cached_path(SQUARE, SPEC)
    path.parent.mkdir(parents=True)
    bad = stored()
    bad = replace(bad, verdicts={**bad.verdicts, "observability": {"verdict": "UNKNOWN", "reason": "x"}})
    bad.to_json(path)  # valid hash, but not certified
    with pytest.raises(FormatError, match="not certified"):
        get_plan(SQUARE, SPEC)
    stored(replace(SPEC, theta0=0.1)).to_json(path)  # planned with other options
    with pytest.raises(FormatError, match="other options"):
        get_plan(SQUARE, SPEC)
    other = tmp_path / "other.json"
    stored().to_json(other)
    with pytest.raises(FormatError, match="not 'rectangle'"):
        load_checked(other, get_shape("rectangle"))
    forged = tmp_path / "forged.json"
    replace(stored(), notes={"plan_key": "0" * 16, "plan_spec": SPEC.key_fields()}).to_json(forged)
    with pytest.raises(FormatError, match="does not match"):
        load_checked(forged)


def test_shipped_certificates_load_and_are_certified():
    status = {row["shape"]: row for row in library_status()}
    shipped = [name for name, row in status.items() if row["shipped"]]
    assert set(status) == set(shape_names())
    assert shipped, f"no certificate is shipped in {PLANS_DIR}"
    for name in shipped:
        cert = get_plan(name)
        assert cert.is_certified and cert.shape.name == name
        assert cert.notes["plan_key"] == status[name]["key"]


def test_plans_command_lists_the_library(capsys):
    from scripts.cli import main

    assert main(["plans"]) == 0
    out = capsys.readouterr().out
    largest, mip = out.split("trajectory-MIP plans")
    assert "largest certified sets" in largest and "every orientation" in largest  # the square's ring
    for part in (largest, mip):
        assert all(name in part for name in shape_names()) and "not shipped" not in part
    assert main(["plans", "--plan", "mip", "--shapes", "T"]) == 0
    out = capsys.readouterr().out
    assert "largest" not in out and "T " in out and "square" not in out
    assert main(["plans", "--rebuild", "--shapes", "nonsense"]) == 2


def test_library_status_measures_the_shipped_sets():
    """The largest sets hold at least the MIP plans' boxes (they are the largest found), and the held
    figures agree with the set: ±t over ±20° is held, a little more is not."""
    from certifier.uncertainty import Uncertainty

    largest = {r["shape"]: r for r in library_status("largest")}
    mip = {r["shape"]: r for r in library_status("mip")}
    for name in shape_names():
        big, small = largest[name], mip[name]
        assert big["size"].volume >= small["size"].volume > 0
        if big["held_xy"] is not None:
            pose_set = library_plan(name, "largest").initial_set
            t, th = big["held_xy"], math.radians(20.0)
            assert Uncertainty((t, t, th)).contained_in(pose_set)
            assert not Uncertainty((t + 1e-4, t + 1e-4, th)).contained_in(pose_set)
    with pytest.raises(ValueError, match="largest"):
        library_status("nonsense")


def test_the_readme_table_of_shipped_sets_is_the_files(tmp_path):
    """The README's table is what ``scripts.plans_report`` writes from the shipped files (re-run it
    after changing a plan); the report rewrites only its section and draws the picture."""
    from scripts.plans_report import END, START, main, sets_markdown

    readme = Path(__file__).resolve().parents[1] / "README.md"
    block = readme.read_text().split(START, 1)[1].split(END, 1)[0]
    assert block == "\n" + sets_markdown(library_status("largest"), library_status("mip")), (
        "README.md's shipped-sets table is stale: run python -m scripts.plans_report"
    )
    doc = tmp_path / "README.md"
    doc.write_text(f"head\n{START}\nold\n{END}\ntail\n")
    assert main(["--readme", str(doc), "--img", str(tmp_path / "sets.png")]) == 0
    text = doc.read_text()
    assert text.startswith("head\n") and text.endswith("tail\n") and "old" not in text and block in text
    assert (tmp_path / "sets.png").stat().st_size > 10_000
    doc.write_text("no markers")
    with pytest.raises(SystemExit, match="no <!-- plans:start -->"):
        main(["--readme", str(doc), "--no-plot"])


def test_solving_writes_the_cache_and_failures_are_clear(cache, monkeypatch):
    import agents.plan_library as lib
    from certifier.certify import CertifyResult
    from certifier.errors import InfeasibleError

    calls = []

    def fake_certify(shape, spec, progress=False):
        calls.append(spec)
        return CertifyResult(True, "certified by the independent verifier", stored(spec))

    monkeypatch.setattr(lib, "build_plan", fake_certify)
    cert = get_plan(SQUARE, SPEC, solve=True)
    assert calls == [SPEC] and cached_path(SQUARE, SPEC).is_file() and cert.is_certified
    assert (
        get_plan(SQUARE, SPEC, solve=True).digest() == cert.digest() and len(calls) == 1
    )  # served from cache
    monkeypatch.setattr(
        lib, "build_plan", lambda shape, spec, progress=False: CertifyResult(False, "MIP infeasible", None)
    )
    with pytest.raises(InfeasibleError, match="MIP infeasible"):
        get_plan(SQUARE, replace(SPEC, theta0=0.25), solve=True)


def test_dilation_segments_are_hashed_only_when_set_and_reach_the_planner():
    from dataclasses import replace

    from agents.plan_library import PlanSpec, plan_key
    from certifier.geometry import get_shape

    shape = get_shape("hourglass")
    auto = PlanSpec()
    assert "dilation_segments" not in auto.key_fields()  # keys of earlier specs are unchanged
    seven = replace(auto, dilation_segments=7)
    assert seven.key_fields()["dilation_segments"] == 7
    assert plan_key(shape, seven) != plan_key(shape, auto)
    assert seven.certify_options().grasp.dilation_segments == 7
    assert auto.certify_options().grasp.dilation_segments is None

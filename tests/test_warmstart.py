"""Warm starts: descriptor and alignment, contact transfer, the screens, the lazy goal source, the
funnel's per-goal back-off, the model's file format and the search's record of a warm-start goal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.corpus import SHIPPED_CORPUS
from agents.warmstart import fit, load_model, plan_backoff, save_model, seed_range, warm_start
from certifier.errors import FormatError
from certifier.geometry import Shape
from certifier.planners import FunnelOptions, FunnelPlanner, GoalGrasp, PlanRequest
from certifier.planners.goals import GoalSource
from certifier.planners.warmstart import (
    PROFILE_ANGLES,
    SAMPLE_SPACING,
    WarmStartModel,
    WarmStartOptions,
    align,
    contact_normals,
    contact_samples,
    match_contacts,
    radial_profile,
    screen_goal,
)
from certifier.verify.exact import finger_clearances
from scripts.common import load_shape

R = 0.005


@pytest.fixture(scope="module")
def model() -> WarmStartModel:
    """Fitted on the corpus's seeds 0..159 (the benchmark's split)."""
    return fit(SHIPPED_CORPUS, seed_range(0, 159))


def _rotated(shape: Shape, angle: float, mirror: bool = False) -> Shape:
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, s], [-s, c]])
    flip = np.array([1.0, -1.0]) if mirror else np.ones(2)
    parts = [(np.asarray(p) * flip) @ rot for p in shape.parts]
    return Shape.from_parts(parts, name="turned", recenter=False)


def test_descriptor_is_scale_free_and_alignment_recovers_a_rotation_and_a_reflection() -> None:
    shape = load_shape("irregular:7")
    p, scale = radial_profile(shape)
    assert p.shape == (PROFILE_ANGLES,) and np.mean(p) == pytest.approx(1.0) and scale > 0
    big = Shape.from_parts([2.0 * np.asarray(q) for q in shape.parts], name="big", recenter=False)
    p2, scale2 = radial_profile(big)
    assert np.allclose(p2, p, atol=1e-9) and scale2 == pytest.approx(2.0 * scale)
    al = align(p, p)
    assert (al.shift, al.mirror) == (0, False) and al.distance == pytest.approx(0.0, abs=1e-12)
    for mirror in (False, True):
        turned = _rotated(shape, 7 * 2 * math.pi / PROFILE_ANGLES, mirror)
        al = align(radial_profile(turned)[0], p)
        assert al.mirror == mirror and al.distance < 1e-6
        pts = np.array([[0.01, 0.002], [-0.003, 0.008]])
        flip = np.array([1.0, -1.0]) if mirror else np.ones(2)
        c, s = math.cos(al.angle), math.sin(al.angle)
        # the alignment maps the exemplar's frame onto the turned shape's
        assert np.allclose(al.apply(pts), (pts * flip) @ np.array([[c, s], [-s, c]]))
        mapped, target = al.apply(shape.boundary), turned.boundary  # the same vertices, in any order
        assert len(mapped) == len(target)
        assert all(np.min(np.linalg.norm(target - v, axis=1)) < 1e-9 for v in mapped)


def test_transferring_a_shapes_own_certified_contacts_reproduces_them(model) -> None:
    entry = next(e for e in model.exemplars if e.name == "irregular:0")
    shape = load_shape("irregular:0")
    samples = contact_samples(shape, R)
    assert np.allclose(finger_clearances(shape, samples[0], R, np.zeros(3))[0], 0.0, atol=1e-7)
    al = align(radial_profile(shape)[0], np.array(entry.profile))
    assert (al.shift, al.mirror) == (0, False)
    normals = [al.apply(np.array([[math.cos(a), math.sin(a)] for a in ns])) for ns in entry.normals]
    got = match_contacts(samples, np.array(entry.contacts), normals, entry.scale, shape.circumradius,
                         choices=1)
    assert got is not None
    pts, margin = got
    assert margin > 0
    assert np.max(np.linalg.norm(pts - np.array(entry.contacts), axis=1)) <= SAMPLE_SPACING
    # a concave-corner contact keeps both of its normals
    assert [len(contact_normals(shape, p, R)) for p in pts] == [len(ns) for ns in entry.normals]


def test_screens_reject_what_the_goal_search_would(model) -> None:
    shape = load_shape("irregular:0")
    entry = next(e for e in model.exemplars if e.name == "irregular:0")
    pts = np.array(entry.contacts)
    assert screen_goal(shape, pts, 4, R) is None  # its own certified goal passes
    assert "form closure" in screen_goal(shape, pts[:2], 4, R)
    assert "does not touch" in screen_goal(shape, pts + [0.001, 0.0], 4, R)
    assert "contacts for" in screen_goal(shape, np.vstack([pts, pts]), 4, R)


def test_a_held_out_shape_gets_screened_proposals_in_a_deterministic_order(model) -> None:
    shape = load_shape("irregular:162")
    props = model.proposals(shape, 4, R)
    goals = list(props)
    assert goals, props.screened
    opts = WarmStartOptions()
    assert len(goals) <= opts.max_goals
    for g in goals:
        assert g.source.startswith("warm-irregular:") and int(g.source.split(":")[1]) < 160
        assert screen_goal(shape, g.points, 4, R) is None
        assert g.max_trials == opts.max_trials and 0 < g.backoff <= opts.max_start_backoff
        assert np.allclose(finger_clearances(shape, g.points, R, np.zeros(3))[0], 0.0, atol=1e-7)
    again = list(model.proposals(shape, 4, R))
    assert [g.source for g in again] == [g.source for g in goals]
    assert all(np.array_equal(a.points, b.points) for a, b in zip(again, goals, strict=True))
    absent = min(set(range(3, 9)) - {e.n_fingers for e in model.exemplars})
    assert list(model.proposals(shape, absent, R)) == []  # no exemplar with that finger count


def test_goal_source_draws_given_goals_lazily_and_searches_only_past_them(monkeypatch) -> None:
    import certifier.planners.goals as goals_mod

    calls = []

    def fake_search(shape, n, radius, max_count=1, deadline=None):
        calls.append(n)
        return [GoalGrasp(np.zeros((1, 2)), (None,), "mip-goal-0")], ()

    monkeypatch.setattr(goals_mod, "goal_grasps", fake_search)
    drawn = []

    def given():
        for k in range(2):
            drawn.append(k)
            yield GoalGrasp(np.full((1, 2), k), (None,), f"given-{k}")

    src = GoalSource(load_shape("square"), 4, R, given())
    it = iter(src)
    assert next(it).source == "given-0" and drawn == [0] and calls == []
    assert next(it).source == "given-1" and calls == []
    assert next(it).source == "mip-goal-0" and calls == [4]
    assert [g.source for g in src] == ["given-0", "given-1", "mip-goal-0"] and calls == [4]
    assert len(src) == 3 and drawn == [0, 1]


def test_funnel_starts_at_the_goals_own_backoff_and_stops_at_its_trials(model) -> None:
    shape = load_shape("irregular:0")
    entry = next(e for e in model.exemplars if e.name == "irregular:0")
    goal = GoalGrasp(np.array(entry.contacts), (None,) * len(entry.contacts), "warm-x", 1e-3, 2)
    one_lane = FunnelOptions(extra_starts=(None,))  # one bisection per goal (main's lanes aside)
    gen = FunnelPlanner([goal], one_lane).propose(shape, PlanRequest(n_fingers=4, finger_radius=R))
    first = next(gen)
    assert first.params["backoff_mm"] == pytest.approx(1.0)
    refuted = type("R", (), {"is_certified": False, "observability": None})()
    second = gen.send(refuted)
    assert second.params["backoff_mm"] == pytest.approx(0.5)
    with pytest.raises(StopIteration):
        gen.send(refuted)


def test_model_file_round_trip_and_errors(model, tmp_path) -> None:
    path = save_model(model, tmp_path / "m.json")
    back = load_model(path)
    assert [e.name for e in back.exemplars] == [e.name for e in model.exemplars]
    assert np.allclose(back.exemplars[0].contacts, model.exemplars[0].contacts, atol=1e-9)
    assert back.to_dict() == WarmStartModel.from_dict(back.to_dict()).to_dict()
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(FormatError, match="not a"):
        load_model(tmp_path / "bad.json")
    with pytest.raises(FormatError, match="neither"):
        load_model(tmp_path / "missing.json")
    with pytest.raises(FormatError, match="no certified"):
        fit(SHIPPED_CORPUS, seed_range(100000, 100001))
    note = "funnel+growth(goal=mip-goal-0, backoff_mm=3.25, growth_round=0)"
    assert plan_backoff(note) == pytest.approx(3.25e-3)
    assert plan_backoff("ring(goal=mip-goal-0)") is None
    with pytest.raises(ValueError):
        WarmStartOptions(max_goals=0)


def test_search_with_a_warm_start_records_the_transferred_goal_in_its_trials(model) -> None:
    from certifier.search import SearchOptions, search_fingers

    shape = load_shape("irregular:0")  # in the corpus: its own certified goal is the nearest
    full = fit(SHIPPED_CORPUS, seed_range(0, 9))
    request = PlanRequest(n_fingers=4, finger_radius=R)
    options = SearchOptions(time_budget=math.inf, max_candidates=2, grow=False, climb=False)
    _, res = search_fingers(shape, request, (4,), (), options, warm_start=warm_start(full, R))
    assert res.trials and "goal=warm-irregular:0" in res.trials[0].candidate
    assert res.certified and "warm-irregular:0" in res.certificate.notes["planner"]


def test_bench_warmstart_runs_at_tiny_size_and_reports(tmp_path, capsys) -> None:
    import json

    from scripts.cli import main

    out, doc = tmp_path / "ws", tmp_path / "bench_warmstart.md"
    argv = ["bench", "warmstart", "--seeds", "174", "174", "--budget", "3", "--out", str(out),
            "--doc", str(doc)]
    assert main(argv) == 0
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(r["mode"] for r in rows) == ["baseline", "warm"]
    warm = next(r for r in rows if r["mode"] == "warm")
    assert warm["warm_screened"] and all(r["seed"] == 174 for r in rows)
    assert "| 174 |" in doc.read_text() and "held-out seeds 174..174" in doc.read_text()
    assert main(["bench", "warmstart", "--report-only", "--out", str(out), "--doc", str(doc)]) == 0
    with pytest.raises(SystemExit):  # the searched seeds must be held out of the fitted ones
        main(["bench", "warmstart", "--fit", "0", "10", "--seeds", "5", "6", "--out", str(out)])


def test_model_digest_names_its_content() -> None:
    small = fit(SHIPPED_CORPUS, seed_range(0, 9))
    again = WarmStartModel.from_dict(small.to_dict())
    assert again.digest() == small.digest() and len(small.digest()) == 16
    assert WarmStartModel(small.exemplars[1:]).digest() != small.digest()


def test_library_build_with_a_warm_start_keys_records_and_reruns(tmp_path, capsys) -> None:
    """``certgrasp library build --warm-start MODEL``: the model's digest enters the spec and the plan
    key (a build without it is another attempt), the funnel tries the transferred goal first, the
    certificate loads against the spec, and a rerun does no work."""
    from agents import corpus
    from agents.plan_library import SearchSpec, load_checked, plan_key
    from scripts.cli import main

    small = fit(SHIPPED_CORPUS, seed_range(0, 9))
    path = save_model(small, tmp_path / "model.json")
    out = tmp_path / "lib"
    argv = ["library", "build", "--shapes", "irregular:0", "--planner", "search", "--candidates", "2",
            "--warm-start", str(path), "--out", str(out), "--workers", "1"]
    assert main(argv) == 0
    (rec,) = corpus.load_records(out)
    assert rec["status"] == "certified" and rec["spec"]["warm_start"] == small.digest()
    spec = SearchSpec(max_candidates=2, warm_start=small.digest())
    shape = load_shape("irregular:0")
    assert rec["key"] == plan_key(shape, spec) != plan_key(shape, SearchSpec(max_candidates=2))
    assert "warm-irregular:0" in rec["search"]["trials"][0]["candidate"]
    cert = load_checked(out / rec["certificate"], shape, spec)
    assert cert.notes["plan_spec"]["warm_start"] == small.digest()
    capsys.readouterr()
    assert main(argv) == 0
    assert "0 attempt(s) run, 1 already done" in capsys.readouterr().out
    assert corpus.load_builds(out)[-1]["warm_start"] == {"digest": small.digest(),
                                                         "exemplars": len(small.exemplars)}


def test_a_warm_start_spec_needs_its_model_and_the_search() -> None:
    from agents.library_build import BuildOptions, build_library
    from agents.plan_library import PlanSpec, SearchSpec

    small = fit(SHIPPED_CORPUS, seed_range(0, 9))
    with pytest.raises(ValueError, match="warm-start model"):
        SearchSpec(warm_start="0123456789abcdef").build(load_shape("irregular:0"))
    with pytest.raises(ValueError, match="warm-start model"):
        SearchSpec().build(load_shape("irregular:0"), warm_start=small)
    with pytest.raises(ValueError, match="needs the certified-set search"):
        build_library(["irregular:0"], "unused", BuildOptions(spec=PlanSpec(), warm_start=small))

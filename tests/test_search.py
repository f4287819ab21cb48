"""Planners (ring, growth), the uncertainty request, observability with clear fingers, the search."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from shapely.geometry import box

from agents.plan_library import seed_candidates, shipped_path
from certifier.certificate import Certificate
from certifier.geometry import get_shape
from certifier.planners import Candidate, GivenPlans, GrowthOptions, GrowthPlanner, PlanRequest, goal_of_plan
from certifier.planners.ring import extra_angles, ring_angles, ring_plan
from certifier.pose_set import PoseSlice, SlicedPoseSet
from certifier.search import SearchOptions, search
from certifier.uncertainty import Uncertainty, coverage_gap, max_rotation_at, max_translation_at
from certifier.verify import VerifierConfig
from certifier.verify.exact import finger_clearances
from certifier.verify.observe import consistent_pose_search
from certifier.verify.types import Verdict

R = 0.005


def _square_cert() -> Certificate:
    return Certificate.from_json(shipped_path("square"))


def test_uncertainty_parse_and_errors() -> None:
    u = Uncertainty.parse("5,5,30")
    assert u.half_widths == pytest.approx((0.005, 0.005, math.radians(30)))
    assert Uncertainty.parse("all-orientations").all_orientations
    for bad in ("5,5", "a,b,c", "5,-1,3", "nan,1,1"):
        with pytest.raises(ValueError, match="uncertainty"):
            Uncertainty.parse(bad)


def test_containment_needs_every_orientation_and_the_rectangle() -> None:
    w = 2 * math.pi / 8
    slices = tuple(
        PoseSlice(-math.pi + k * w, -math.pi + (k + 1) * w, box(-0.004, -0.004, 0.004, 0.004))
        for k in range(8)
    )
    full = SlicedPoseSet(slices)
    assert Uncertainty((0.003, 0.003, math.pi)).contained_in(full)
    assert not Uncertainty((0.005, 0.003, 0.1)).contained_in(full)
    gappy = SlicedPoseSet(slices[:1] + slices[2:])  # no slice for θ in [-3π/4, -π/2]
    assert "no certified pose" in coverage_gap(Uncertainty((0.0, 0.0, math.pi)), gappy)
    assert Uncertainty((0.001, 0.001, 0.5)).contained_in(gappy)  # the gap is away from θ = 0


def test_a_request_of_one_orientation_is_checked_against_the_slices_meeting_there() -> None:
    """θ half-width 0 between two slices whose ends round to ±2e-16 (as the verifier's do): both
    slices are checked, so a translation neither holds is not contained (it was, for any size)."""
    small, large = box(-0.002, -0.002, 0.002, 0.002), box(-0.01, -0.01, 0.01, 0.01)
    meeting = SlicedPoseSet((PoseSlice(-0.1, -2e-16, small), PoseSlice(2e-16, 0.1, large)))
    assert Uncertainty((0.001, 0.001, 0.0)).contained_in(meeting)
    assert not Uncertainty((0.005, 0.005, 0.0)).contained_in(meeting)  # the left slice misses it
    assert max_translation_at(meeting, 0.0) == pytest.approx(0.002, abs=2e-5)
    far = SlicedPoseSet((PoseSlice(0.2, 0.3, large),))  # no slice near θ = 0 at all
    assert "no certified pose" in coverage_gap(Uncertainty((0.0, 0.0, 0.0)), far)
    assert max_rotation_at(far, 0.001) is None


def test_ring_angles_spread_and_assign() -> None:
    assert extra_angles([0.0, math.pi], 2) == pytest.approx([math.pi / 2, 3 * math.pi / 2])
    pts = np.array([[1.0, 0.1], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    uni = ring_angles("uniform", pts, pts, 8, 0.0)
    assert len(uni) == 8 and len({round(a % (2 * math.pi), 9) for a in uni}) == 8
    gaps = np.diff(np.sort(np.mod(uni, 2 * math.pi)))
    assert gaps == pytest.approx([2 * math.pi / 8] * 7)


@pytest.mark.parametrize("n", [4, 6, 8])
def test_ring_plan_starts_clear_of_every_orientation_and_ends_on_the_goal(n: int) -> None:
    sq = get_shape("square")
    goal = goal_of_plan(sq, _square_cert().waypoints, R, "shipped")
    w = ring_plan(sq, goal, n, R, "uniform" if n > 4 else "normal", 0.0, 3, 4e-3, "slide")
    assert w.shape == (6, n, 2)
    thetas = np.linspace(-math.pi, math.pi, 73)
    poses = np.stack([np.zeros_like(thetas), np.zeros_like(thetas), thetas], axis=1)
    assert finger_clearances(sq, w[0], R, poses).min() > 0  # the ring clears every orientation
    gap = finger_clearances(sq, w[-1], R, np.zeros(3))[0]
    assert np.abs(gap[:4]).max() < 1e-6  # the goal fingers touch
    assert (gap[4:] > 1e-3).all()  # the extra fingers end clear


def test_observability_ignores_clear_fingers_but_not_penetrating_ones() -> None:
    sq, cert = get_shape("square"), _square_cert()
    goal = cert.waypoints[-1]
    cfg = VerifierConfig()
    far = np.vstack([goal, [[0.06, 0.06]]])
    res = consistent_pose_search(sq, far, R, np.zeros(3), cfg)
    assert res.verdict is Verdict.CERTIFIED and "contact fingers" in res.reason
    inside = np.vstack([goal, [[0.0, 0.0]]])
    assert consistent_pose_search(sq, inside, R, np.zeros(3), cfg).verdict is Verdict.REFUTED


def _fake(volume: float | None, escape: np.ndarray | None = None) -> SimpleNamespace:
    """A PlanResult stand-in: certified with one slice of the given volume, or refuted."""
    if volume is None:
        inv = SimpleNamespace(verdict=Verdict.REFUTED, witness={"escape_path": escape})
        return SimpleNamespace(
            is_certified=False, invariance=inv, initial_set=None, limit_reached=False, work=0.0
        )
    s = SlicedPoseSet((PoseSlice(0.0, 1.0, box(0, 0, volume, 1.0)),))
    return SimpleNamespace(
        is_certified=True,
        invariance=SimpleNamespace(verdict=Verdict.CERTIFIED),
        initial_set=s,
        limit_reached=False,
        work=0.0,
    )


def test_growth_bisects_the_backoff_and_repairs_at_the_escape() -> None:
    w = np.array([[[0.04, 0.0], [0.0, 0.04], [-0.04, 0.0], [0.0, -0.04]]] * 2)
    seed = Candidate(w, "seed")
    opts = GrowthOptions(max_backoff=8e-3, bisections=2, rounds=1, finger_bisections=0)
    gen = GrowthPlanner(seed, 1.0, opts).propose(get_shape("square"), PlanRequest())
    c = next(gen)
    assert c.params["backoff_mm"] == pytest.approx(8.0)
    assert np.linalg.norm(c.waypoints[0, 0] - w[0, 0]) == pytest.approx(8e-3)
    escape = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])  # out along +x, past fingers 0 (and 1 or 3)
    c = gen.send(_fake(None, escape))
    assert c.params.get("repaired") and np.linalg.norm(c.waypoints[0, 0] - w[0, 0]) == pytest.approx(4e-3)
    assert np.linalg.norm(c.waypoints[0, 2] - w[0, 2]) == pytest.approx(8e-3)
    c = gen.send(_fake(None))  # the repair failed too: bisect down to 4 mm
    assert c.params["backoff_mm"] == pytest.approx(4.0) and not c.params.get("repaired")
    with pytest.raises(StopIteration):
        gen.send(_fake(2.0))  # certified and larger: kept; the single round ends


def test_growth_backs_single_fingers_off_further_after_the_uniform_step() -> None:
    w = np.array([[[0.04, 0.0], [0.0, 0.04], [-0.04, 0.0], [0.0, -0.04]]] * 2)
    opts = GrowthOptions(max_backoff=8e-3, bisections=1, rounds=1, finger_bisections=2)
    gen = GrowthPlanner(Candidate(w, "seed"), 1.0, opts).propose(get_shape("square"), PlanRequest())
    c = next(gen)  # uniform 8 mm
    uniform = c.waypoints
    c = gen.send(_fake(2.0))  # certified: finger 0 alone goes 8 mm further
    assert c.params["finger0_extra_mm"] == pytest.approx(8.0)
    assert np.linalg.norm(c.waypoints[0, 0]) == pytest.approx(0.056)
    np.testing.assert_allclose(c.waypoints[0, 1:], uniform[0, 1:])
    np.testing.assert_allclose(c.waypoints[1:], uniform[1:])  # the same prepended row, no new one
    c = gen.send(_fake(None))  # refuted: bisect finger 0's extra to 4 mm
    assert c.params["finger0_extra_mm"] == pytest.approx(4.0)
    c = gen.send(_fake(3.0))  # certified and larger: kept, on to finger 1 (finger 0's extra recorded)
    assert c.params["finger0_extra_mm"] == pytest.approx(4.0)
    assert c.params["finger1_extra_mm"] == pytest.approx(8.0)
    assert np.linalg.norm(c.waypoints[0, 0]) == pytest.approx(0.052)
    c = gen.send(_fake(2.5))  # certified but smaller than the best: not kept
    assert "finger1_extra_mm" in c.params and c.params["finger1_extra_mm"] == pytest.approx(4.0)
    c = gen.send(_fake(None))
    assert c.params["finger2_extra_mm"] == pytest.approx(8.0) and "finger1_extra_mm" not in c.params


def test_search_keeps_the_verifier_certified_plan() -> None:
    rect = get_shape("rectangle")  # its shipped MIP plan verifies in seconds
    seeds = seed_candidates(rect)
    assert len(seeds) == 1
    broken = Candidate(np.zeros((2, 4, 2)), "broken")  # every finger inside the object: refuted
    request = PlanRequest(uncertainty=Uncertainty((2e-4, 2e-4, math.radians(2))))
    options = SearchOptions(grow=False, climb=False, verifier=VerifierConfig())
    res = search(rect, request, [GivenPlans([broken] + seeds)], options)
    assert [t.verdicts["invariance"] for t in res.trials] == ["REFUTED", "CERTIFIED"]
    assert res.certified and res.satisfied
    assert res.certificate.notes["symmetry"]["order"] == 2
    reloaded = Certificate.from_json(res.certificate.to_json())
    assert reloaded.is_certified


def test_cli_search_meets_or_reports_the_request(tmp_path, capsys) -> None:
    from scripts.cli import main

    out = tmp_path / "rect.json"
    # the planners' phase (60 % of the budget) bounds their verifications: 3.6 s hold the shipped
    # plan's (about 1 s under load)
    base = ["certify", "rectangle", "--budget", "6", "--wedge-poses", "0", "--out", str(out)]
    assert main(base + ["--uncertainty", "0.2,0.2,2"]) == 0
    assert Certificate.from_json(out).is_certified
    text = capsys.readouterr().out
    assert "CERTIFIED: the certified set contains the request" in text
    assert main(base + ["--uncertainty", "50,50,5", "--budget", "3"]) == 2
    text = capsys.readouterr().out
    assert "REQUEST NOT MET" in text and "climb:" not in text  # no climb by default
    assert main(base + ["--uncertainty", "50,50,5", "--climb"]) == 2
    (note,) = [line for line in capsys.readouterr().out.splitlines() if line.strip().startswith("climb: ")]
    assert "candidates verified" in note and "certified volume" in note  # the climb phase ran
    assert main(base + ["--uncertainty", "5,5"]) == 2
    assert "--uncertainty must be" in capsys.readouterr().err


@pytest.mark.slow
def test_square_ring_plan_is_certified_from_every_orientation() -> None:
    from certifier.verify import verify_plan

    sq = get_shape("square")
    goal = goal_of_plan(sq, _square_cert().waypoints, R, "shipped")
    w = ring_plan(sq, goal, 4, R, "normal", 0.0, 3, 4e-3, "slide")
    res = verify_plan(sq, w, R)
    assert res.is_certified, res.failure_summary()
    assert Uncertainty.parse("all-orientations").contained_in(res.initial_set)
    assert res.convergence.details["symmetry_order"] == 4


def test_largest_plans_ship_and_the_square_covers_every_orientation() -> None:
    from agents.plan_library import largest_plan

    sq = largest_plan("square")
    assert sq.is_certified and sq.n_fingers == 4
    assert Uncertainty.parse("all-orientations").contained_in(sq.initial_set)
    t = largest_plan("T")
    assert (
        t.initial_set.inscribed_box.half_widths[0]
        > Certificate.from_json(shipped_path("T")).initial_set.inscribed_box.half_widths[0]
    )
    with pytest.raises(ValueError, match="no largest-set certificate"):
        largest_plan("irregular:0")


def test_every_shipped_largest_set_is_certified_and_beats_the_mip_plan() -> None:
    from agents.plan_library import LARGEST_DIR, largest_plan
    from certifier.uncertainty import set_size

    names = sorted(p.stem for p in LARGEST_DIR.glob("*.json"))
    assert {"square", "T"} <= set(names)
    for name in names:
        big = largest_plan(name)
        assert big.is_certified and big.shape.name == name
        mip = Certificate.from_json(shipped_path(name))
        assert set_size(big.initial_set).volume > set_size(mip.initial_set).volume, name


def test_ring_fingers_needed_follows_the_gap_and_the_minimum_width() -> None:
    from certifier.planners.ring import min_width, ring_fingers_needed, ring_gap

    sq, rect = get_shape("square"), get_shape("rectangle")
    assert min_width(sq) == pytest.approx(0.06) and min_width(rect) == pytest.approx(0.05)
    n = ring_fingers_needed(rect, R)
    assert ring_gap(rect, n, R) < 0.05 <= ring_gap(rect, n - 1, R)
    assert ring_fingers_needed(sq, R) == 4  # the 4-finger ring that certifies the square (slow test)
    assert ring_fingers_needed(rect, R, max_fingers=n - 1) is None
    # a ring that also clears every orientation translated by ±5 mm is wider: the square needs one more
    assert ring_gap(sq, 4, R, clearance=7.5e-3) > 0.06 > ring_gap(sq, 5, R, clearance=7.5e-3)
    assert ring_fingers_needed(sq, R, clearance=7.5e-3) == 5


def test_a_candidate_is_judged_at_its_certificate_resolution(monkeypatch) -> None:
    import certifier.search as search_mod
    from certifier.certificate import VERIFIER_CONFIG_NOTE

    (seed,) = seed_candidates(get_shape("I-beam"))  # certified at 1024 plan orientation intervals
    assert seed.verifier.plan_theta_intervals == 1024
    used = []

    def fake_verify(shape, waypoints, radius, config, limit=None):
        used.append(config)
        res = _fake(1.0)
        res.verdicts = lambda: {k: {"verdict": "CERTIFIED"} for k in ("invariance", "convergence")}
        return res

    monkeypatch.setattr(search_mod, "verify_plan", fake_verify)
    monkeypatch.setattr(search_mod.Certificate, "with_verification", lambda self, res: self)
    options = SearchOptions(grow=False, climb=False, verifier=VerifierConfig(wedge_search_poses=3))
    plain = Candidate(seed.waypoints[::-1].copy(), "plain")
    res = search(get_shape("I-beam"), PlanRequest(), [GivenPlans([seed, plain])], options)
    assert [c.plan_theta_intervals for c in used] == [1024, VerifierConfig().plan_theta_intervals]
    assert all(c.wedge_search_poses == 3 for c in used)  # the search's wedge search either way
    assert res.certificate.notes[VERIFIER_CONFIG_NOTE]["plan_theta_intervals"] == 1024


@pytest.mark.parametrize("name", ["U", "L", "T", "hourglass"])
def test_growth_directions_back_every_finger_away_from_the_object(name: str) -> None:
    from certifier.planners.growth import backoff_directions, outward

    shape = get_shape(name)
    first = seed_candidates(shape)[0].waypoints[0]
    before = finger_clearances(shape, first, R, np.zeros(3))[0]
    dirs = backoff_directions(shape, first, "auto")
    gain = finger_clearances(shape, first + 1e-3 * dirs, R, np.zeros(3))[0] - before
    assert np.all(gain >= 0.5e-3)
    if name == "U":  # its shipped start has fingers in the pocket: the radial ray goes into the object
        radial = finger_clearances(shape, first + 1e-3 * outward(first), R, np.zeros(3))[0] - before
        assert np.any(radial < 0)


def test_target_figures_of_a_set() -> None:
    from certifier.uncertainty import max_rotation_at, max_translation_at

    sq4 = box(-4e-3, -4e-3, 4e-3, 4e-3)
    narrow = SlicedPoseSet(tuple(PoseSlice(a, a + 0.25, sq4) for a in (-0.5, -0.25, 0, 0.25)))
    assert max_translation_at(narrow, 0.35) == pytest.approx(4e-3, abs=2e-5)
    assert max_rotation_at(narrow, 3e-3) == pytest.approx(0.5, abs=2e-4)
    assert max_translation_at(narrow, 0.6) is None and max_rotation_at(narrow, 5e-3) is None
    edges = np.linspace(-math.pi, math.pi, 9)
    sq6 = box(-6e-3, -6e-3, 6e-3, 6e-3)
    full = SlicedPoseSet(tuple(PoseSlice(a, b, sq6) for a, b in zip(edges, edges[1:], strict=False)))
    assert max_rotation_at(full, 5e-3) == math.pi
    assert max_translation_at(full, math.pi) == pytest.approx(6e-3, abs=2e-5)


def test_ray_ring_starts_clear_of_every_orientation_with_a_5mm_box_and_ends_on_its_contacts() -> None:
    from certifier.planners.ring import RingOptions, RingPlanner, auto_phases, ray_ring_plan

    tri = get_shape("triangle")
    w, contacts = ray_ring_plan(tri, 6, R, math.radians(30), 3)  # edge normals and vertex directions
    assert w.shape == (6, 6, 2)
    thetas = np.linspace(-math.pi, math.pi, 145)
    for dx, dy in ((0.005, 0.005), (-0.005, 0.005), (0.005, -0.005), (-0.005, -0.005)):
        poses = np.stack([np.full_like(thetas, dx), np.full_like(thetas, dy), thetas], axis=1)
        assert finger_clearances(tri, w[0], R, poses).min() > 0
    gap = finger_clearances(tri, w[-1], R, np.zeros(3))[0]
    touching = [c is not None for c in contacts]
    assert touching == [True, False] * 3  # the rays at the vertices end clear
    assert np.abs(gap[touching]).max() < 1e-6 and (gap[~np.array(touching)] > 1e-3).all()
    _, every2 = ray_ring_plan(get_shape("cross"), 8, R, math.radians(45), 3, contact_every=2)
    assert [c is not None for c in every2] == [True, False] * 4  # the pockets touch, the arm rays end clear
    assert [round(math.degrees(a), 6) for a in auto_phases(get_shape("cross"), 4)] == [0.0, 45.0]
    with pytest.raises(ValueError, match="ray ring"):
        ray_ring_plan(tri, 6, R, 0.0, 0)
    opts = RingOptions(ray_phases=("auto",), ray_start_clearances=(7.5e-3,), ray_contact_every=(1,))
    cands = list(RingPlanner([], opts).propose(get_shape("square"), PlanRequest(n_fingers=4)))
    assert [c.params["goal"] for c in cands] == ["rays"] and cands[0].params["phase_deg"] == 0.0


def test_every_orientation_plans_hold_every_orientation_with_the_fewest_fingers() -> None:
    from agents.plan_library import EVERY_ORIENTATION_DIR, every_orientation_plan, largest_plan

    sq = every_orientation_plan("square")  # the 4-finger ring of the largest-set plans
    assert sq.n_fingers == 4 and sq.waypoints.tobytes() == largest_plan("square").waypoints.tobytes()
    for path in EVERY_ORIENTATION_DIR.glob("*.json"):
        name, n = path.stem.rsplit("-N", 1)
        cert = every_orientation_plan(name)  # loading checks the hash and the three CERTIFIED verdicts
        assert Uncertainty.parse("all-orientations").contained_in(cert.initial_set)
        assert cert.n_fingers <= int(n)
    for name in ("rectangle", "irregular:0"):  # no every-orientation certificate (docs/sets.md)
        with pytest.raises(ValueError, match="no every-orientation certificate"):
            every_orientation_plan(name)


def test_a_plan_that_covers_no_initial_pose_is_not_kept() -> None:
    """The square's goal grasp held still: every proof holds for the touching pose, but no initial
    pose is surely free, so the verifier does not certify it and the search keeps nothing."""
    from agents.plan_library import get_plan

    c = get_plan("square")
    still = np.stack([c.waypoints[-1], c.waypoints[-1]])
    plans = GivenPlans([Candidate(still, "still")])
    options = SearchOptions(verifier=VerifierConfig(), grow=False, climb=False)
    res = search(get_shape("square"), PlanRequest(finger_radius=c.finger_radius), [plans], options)
    assert not res.certified and res.certificate is None
    assert res.trials[0].verdicts["invariance"] == "UNKNOWN"
    assert "initial set is empty" in res.trials[0].reason


def test_the_growth_moves_to_the_next_seed_when_the_best_does_not_grow(monkeypatch) -> None:
    from dataclasses import replace

    import certifier.search as search_mod

    grown = []

    class FakeGrowth:  # one candidate per seed: its waypoints scaled by 1.01
        name = "growth"

        def __init__(self, seed, volume, options) -> None:
            self.seed = seed

        def propose(self, shape, request):
            grown.append(self.seed.params["goal"])
            w = np.asarray(self.seed.waypoints) * 1.01
            yield Candidate(w, "funnel+growth", {**self.seed.params, "g": 1})

    rng = np.random.default_rng(0)
    plans = {k: rng.normal(size=(2, 4, 2)) for k in "abcd"}
    volume = {np.round(plans[k], 9).tobytes(): v for k, v in zip("abcd", (3.0, 2.0, 1.0, 0.5), strict=True)}
    volume[np.round(plans["b"] * 1.01, 9).tobytes()] = 5.0  # only b's growth certifies, larger than a

    def fake_verify(shape, waypoints, radius, config, limit=None):
        vol = volume.get(np.round(np.asarray(waypoints), 9).tobytes())
        res = _fake(None if vol is None else vol * 1e-6)
        res.verdicts = lambda: {}
        res.failure_summary = lambda: "invariance REFUTED: escape"
        return res

    monkeypatch.setattr(search_mod, "verify_plan", fake_verify)
    monkeypatch.setattr(search_mod, "GrowthPlanner", FakeGrowth)
    monkeypatch.setattr(search_mod.Certificate, "with_verification", lambda self, res: self)
    given = [Candidate(plans[k], "funnel", {"goal": k}) for k in "abcd"]
    opts = SearchOptions(verifier=VerifierConfig(), growth_seeds=3, time_budget=1e6)
    res = search(get_shape("square"), PlanRequest(), [GivenPlans(given)], opts)
    # a does not grow, b does (5 > 3) and its grown plan is grown again, then c; d is past growth_seeds
    assert grown == ["a", "b", "b", "c"]
    assert res.certificate.notes["planner"] == "funnel+growth(goal=b, g=1)"
    grown.clear()
    search(get_shape("square"), PlanRequest(), [GivenPlans(given)], replace(opts, growth_seeds=1))
    assert grown == ["a"]  # one seed: the best only
    with pytest.raises(ValueError, match="growth_seeds"):
        SearchOptions(growth_seeds=0)


class _FakeClimb:
    """Stands in for VolumeClimbPlanner: proposes its seed, then the seed's waypoints scaled by 1.01."""

    name = "climb"
    made: list[_FakeClimb] = []

    def __init__(self, seeds, options) -> None:
        self.seeds, self.deadline, self.rounds, self.steps_taken = list(seeds), None, [], 0
        _FakeClimb.made.append(self)

    def propose(self, shape, request):
        seed = self.seeds[0]
        yield seed  # verified before: the search answers from its cache
        self.rounds.append((1, 1, 0.0))
        self.steps_taken = 1
        yield Candidate(np.asarray(seed.waypoints) * 1.01, "given+climb", {"climb_round": 0})


def _phased_search(monkeypatch, volumes: dict[float, float | None], **kw):
    """A search over one given plan whose candidates' verdicts are looked up by their scale in
    ``volumes`` (a plan's first coordinate over the seed's); records each verification's time limit."""
    import certifier.search as search_mod

    rng = np.random.default_rng(1)
    seed = rng.normal(size=(2, 4, 2)) + 5.0
    limits: list[tuple[float, float]] = []  # (scale, limit seconds)

    def fake_verify(shape, waypoints, radius, config, limit=None):
        scale = round(float(np.asarray(waypoints)[0, 0, 0] / seed[0, 0, 0]), 4)
        limits.append((scale, limit.seconds))
        vol = volumes.get(scale)
        res = _fake(None if vol is None else vol * 1e-6)
        res.verdicts = lambda: {}
        res.failure_summary = lambda: "invariance REFUTED: escape"
        return res

    class Growth:  # one candidate: the plan scaled by 1.5
        name = "growth"

        def __init__(self, plan, volume, options) -> None:
            self.plan = plan

        def propose(self, shape, request):
            yield Candidate(np.asarray(self.plan.waypoints) * 1.5, "given+growth", {})

    _FakeClimb.made.clear()
    monkeypatch.setattr(search_mod, "verify_plan", fake_verify)
    monkeypatch.setattr(search_mod, "GrowthPlanner", Growth)
    monkeypatch.setattr(search_mod, "VolumeClimbPlanner", _FakeClimb)
    monkeypatch.setattr(search_mod, "static_volume", lambda *a: 1.0)
    monkeypatch.setattr(search_mod.Certificate, "with_verification", lambda self, res: self)
    opts = SearchOptions(verifier=VerifierConfig(), time_budget=1000.0, candidate_seconds=900.0, **kw)
    res = search(get_shape("square"), PlanRequest(), [GivenPlans([Candidate(seed, "given")])], opts)
    return res, limits


def test_the_climb_runs_last_from_the_best_plan_and_the_notes_say_what_it_did(monkeypatch) -> None:
    res, limits = _phased_search(monkeypatch, {1.0: 2.0, 1.5: None, 1.01: 3.0}, climb=True)
    # the given plan, its growth (refuted), then the climb from the given plan (its seed answered from
    # the cache, not verified again) whose larger certified plan wins
    assert [s for s, _ in limits] == [1.0, 1.5, 1.01]
    assert [t.candidate for t in res.trials][-1] == "given+climb(climb_round=0)"
    assert res.certificate.notes["planner"] == "given+climb(climb_round=0)"
    (climber,) = _FakeClimb.made
    assert climber.seeds[0].planner == "given" and climber.deadline is not None
    (note,) = [n for n in res.notes if n.startswith("climb:")]
    assert "1 candidates verified" in note and "2 -> 3 mm²·rad" in note and "1/1" in note
    res, limits = _phased_search(monkeypatch, {1.0: 2.0, 1.5: None, 1.01: 3.0})  # the default: no climb
    assert [s for s, _ in limits] == [1.0, 1.5] and not _FakeClimb.made
    assert not any(n.startswith("climb:") for n in res.notes)


def test_each_verification_is_limited_to_the_end_of_its_phase(monkeypatch) -> None:
    # budget 1000 s: the planners end at 60 %, the growth at 80 %, the climb at 100 %; a verification
    # may not run past its phase (it used to be limited by the whole budget only)
    _, limits = _phased_search(monkeypatch, {1.0: 2.0, 1.5: None, 1.01: 3.0}, climb=True, growth_share=0.2)
    (_, planners), (_, growth), (_, climb) = limits
    assert 590.0 < planners <= 600.0 and 790.0 < growth <= 800.0 and 890.0 <= climb <= 900.0
    _, limits = _phased_search(monkeypatch, {1.0: 2.0, 1.5: None}, growth_share=0.5, climb=False)
    (_, planners), (_, growth) = limits
    assert 490.0 < planners <= 500.0 and growth == 900.0  # candidate_seconds bounds the last phase
    with pytest.raises(ValueError, match="below 1"):
        SearchOptions(growth_share=0.5, climb=True, climb_share=0.5)
    with pytest.raises(ValueError, match="climb_share"):
        SearchOptions(climb_share=-0.1)


def test_a_verification_stopped_at_the_end_of_its_phase_is_unknown() -> None:
    """Real verifier: the square's shipped plan needs far more than the planners' 0.05 s phase (5 % of
    a 1 s budget), so its verification is stopped there and answers UNKNOWN, not CERTIFIED."""
    plans = GivenPlans(seed_candidates(get_shape("square")))
    opts = SearchOptions(time_budget=1.0, growth_share=0.95, climb=False,
                         verifier=VerifierConfig(wedge_search_poses=0))
    res = search(get_shape("square"), PlanRequest(), [plans], opts)
    (trial,) = res.trials
    assert trial.limit == "time" and trial.verdicts["invariance"] == "UNKNOWN"
    assert re.search(r"time limit of 0\.0[0-5]\d* s", trial.reason), trial.reason  # not the budget's 1 s
    assert not res.certified and res.certificate is None

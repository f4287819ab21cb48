"""The volume climb (certifier.planners.climb): static walks, collinear merging, the prefix bisection."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from shapely.geometry import box as shapely_box

from agents.plan_library import shipped_path
from certifier.certificate import Certificate
from certifier.planners import Candidate, PlanRequest
from certifier.planners import climb as climb_mod
from certifier.planners.climb import (
    ClimbOptions,
    VolumeClimbPlanner,
    Walk,
    gains,
    merge_collinear,
    set_score,
    static_volume,
    static_walk,
    unit_directions,
)
from certifier.pose_set import PoseSlice, SlicedPoseSet
from certifier.uncertainty import Uncertainty, max_box_scale
from certifier.verify.types import VerifierConfig


def _fake_score(res, options):  # noqa: ANN001, ANN202 - a fake verdict's volume as its score
    vol = getattr(res, "volume", None)
    return None if vol is None else (vol,)


def test_unit_directions_are_unit_vectors_evenly_spaced() -> None:
    d = unit_directions(8)
    assert d.shape == (8, 2)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.allclose(d[2], [0.0, 1.0], atol=1e-12)


def test_merge_collinear_drops_only_straight_on_waypoints() -> None:
    a = np.zeros((2, 2))
    b = a.copy()
    b[0] = [1.0, 0.0]  # finger 0 one step along +x
    c = a.copy()
    c[0] = [3.0, 0.0]  # and further on the same line: b is dropped
    d = c.copy()
    d[1] = [0.0, 2.0]  # then finger 1 moves: a corner, kept
    e = d.copy()
    e[0] = [3.0, 1.0]  # finger 0 turns: kept
    w = np.stack([a, b, c, d, e])
    m = merge_collinear(w)
    assert len(m) == 4
    assert np.array_equal(m[0], a) and np.array_equal(m[1], c) and np.array_equal(m[2], d)
    assert np.array_equal(m[-1], e)
    # both fingers moving in proportion is one straight segment too
    both = np.stack([a, a + 0.5, a + 1.0])
    assert len(merge_collinear(both)) == 2
    # going back is not straight on
    back = np.stack([a, b, a])
    assert len(merge_collinear(back)) == 3


@pytest.mark.parametrize("kw", [{"steps": ()}, {"steps": (1e-3, 2e-3)}, {"steps": (0.0,)}, {"directions": 0},
                                {"retries": -1}, {"robust_margin": 0.0}, {"max_radius": 0.0},
                                {"min_gain": -0.1}])
def test_options_reject_bad_values(kw: dict) -> None:
    with pytest.raises(ValueError):
        ClimbOptions(**kw)


def test_a_static_walk_moves_one_finger_per_step_and_keeps_its_key_rising() -> None:
    cert = Certificate.from_json(shipped_path("square"))
    sq, r = cert.shape, cert.finger_radius
    config = VerifierConfig(plan_theta_intervals=128)  # coarse: the walk's mechanics, fast
    opts = ClimbOptions(steps=(2e-3,), directions=4, max_walk=1)
    start = np.asarray(cert.waypoints[0], dtype=float)
    walk = static_walk(sq, start, r, config, opts)
    assert np.array_equal(walk.placements[0], start)
    assert len(walk.moves) == len(walk.placements) - 1 >= 1
    dirs = unit_directions(4)
    for k, (i, j) in enumerate(walk.moves):
        step = walk.placements[k + 1] - walk.placements[k]
        assert np.allclose(step[i], 2e-3 * dirs[j])
        assert np.allclose(np.delete(step, i, axis=0), 0.0)  # the other fingers hold
        assert walk.volumes[k + 1] == pytest.approx(static_volume(sq, walk.placements[k + 1], r, config))
        # the key (robust, volume) rises: a robust walk stays robust and gains volume
        if walk.robust[k]:
            assert walk.robust[k + 1] and walk.volumes[k + 1] > walk.volumes[k]
    # a banned first move is not taken
    again = static_walk(sq, start, r, config, opts, banned={walk.moves[0]})
    assert not again.moves or again.moves[0] != walk.moves[0]


def test_a_start_that_does_not_cage_is_refused() -> None:
    cert = Certificate.from_json(shipped_path("square"))
    far = np.array([[0.1, 0.0], [0.0, 0.1], [-0.1, 0.0], [0.0, -0.1]])
    assert static_volume(cert.shape, far, cert.finger_radius, VerifierConfig()) is None
    with pytest.raises(ValueError, match="does not cage"):
        static_walk(cert.shape, far, cert.finger_radius, VerifierConfig())


def test_the_planner_bisects_the_walk_with_the_verifiers_verdicts(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fake walks and verdicts: the seed (volume 1) is certified; of the first walk's prefixes the
    verifier certifies k <= 2 only (k = 2: volume 3), so k = 4, 2, 3 are proposed and k = 2 kept; the
    second walk's first move fails, so it is banned and the walk repeated once, then the climb stops."""
    seed_w = np.zeros((3, 4, 2))
    seed_w[:, :, 0] = np.arange(4)  # any distinct plan
    seed = Candidate(seed_w, "given")
    walks: list[tuple] = []

    def fake_walk(shape, start, radius, config, options, banned, late):  # noqa: ANN001, ANN202
        walks.append((start.copy(), set(banned)))
        pl = np.stack([start + 1e-3 * k for k in range(5)])
        return Walk(pl, tuple((k % 4, 0) for k in range(4)), tuple(float(k) for k in range(5)), (True,) * 5)

    monkeypatch.setattr(climb_mod, "static_walk", fake_walk)
    monkeypatch.setattr(climb_mod, "_score", _fake_score)
    planner = VolumeClimbPlanner([seed], ClimbOptions(rounds=2, retries=1, orders=0, stepwise_moves=0))
    gen = planner.propose(None, PlanRequest(n_fingers=4))  # type: ignore[arg-type]
    assert next(gen) is seed
    cand = gen.send(SimpleNamespace(volume=1.0))
    proposed = []
    verdicts = {4: None, 2: 3.0, 3: None}
    try:
        while True:
            k = cand.params["climb_moves"]
            proposed.append((cand.params["climb_round"], k))
            rnd = cand.params["climb_round"]
            vol = verdicts[k] if rnd == 0 else None
            cand = gen.send(None if vol is None else SimpleNamespace(volume=vol, failure_summary=lambda: ""))
    except StopIteration:
        pass
    assert proposed[:3] == [(0, 4), (0, 2), (0, 3)]
    assert planner.rounds[0] == (4, 2, 3.0)
    # round 1 starts at the certified prefix's first waypoint: p_2 of the first walk
    assert np.allclose(walks[1][0], seed_w[0] + 2e-3)
    # its prefixes fail down to k = 1: the first move is banned and the walk repeated once
    assert [p for p in proposed[3:] if p[1] == 1]
    assert walks[2][1] == {(0, 0)} and len(walks) == 3


def test_a_failed_walk_prefix_is_retried_one_finger_at_a_time(monkeypatch: pytest.MonkeyPatch) -> None:
    """After the walk order fails, each finger goes straight from p_k back to p_0 on its own, the
    longest travel first; a failure in that connection moves the failing segment's finger last."""
    seed_w = np.zeros((2, 4, 2))
    seed_w[:, :, 0] = np.arange(4)
    seed = Candidate(seed_w, "given")
    travel = np.array([[3e-3, 0], [0, 1e-3], [0, 0], [-2e-3, 0]])

    def fake_walk(shape, start, radius, config, options, banned, late):  # noqa: ANN001, ANN202
        pl = np.stack([start, start + travel])
        return Walk(pl, ((0, 0),), (1.0, 2.0), (True, True))

    monkeypatch.setattr(climb_mod, "static_walk", fake_walk)
    monkeypatch.setattr(climb_mod, "_score", _fake_score)
    planner = VolumeClimbPlanner([seed], ClimbOptions(rounds=1, retries=0, orders=2, stepwise_moves=0))
    gen = planner.propose(None, PlanRequest(n_fingers=4))  # type: ignore[arg-type]
    next(gen)
    walk_cand = gen.send(SimpleNamespace(volume=1.0))
    assert walk_cand.params["climb_order"] == "walk"
    fail = SimpleNamespace(invariance=SimpleNamespace(details={"step": 0}, witness=None),
                           failure_summary=lambda: "escape")
    first = gen.send(fail)
    assert first.params["climb_order"] == "0-3-1"  # finger 2 does not move
    w = first.waypoints
    assert len(w) == 4 + len(seed_w) - 1
    assert np.allclose(w[0], seed_w[0] + travel) and np.allclose(w[3], seed_w[0])
    assert np.allclose(w[1][0], seed_w[0][0]) and np.allclose(w[1][1:], (seed_w[0] + travel)[1:])
    second = gen.send(fail)  # failed in segment 0 (finger 0's move): finger 0 moves last
    assert second.params["climb_order"] == "3-1-0"
    with pytest.raises(StopIteration):
        gen.send(fail)  # the orders are used up
    assert planner.rounds == [(1, 0, 1.0)]


def test_after_the_walks_single_moves_are_judged_one_by_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """No walk gains; the verified single moves: of the ranked moves that gain static volume, the
    best ``tries`` are proposed with the moved start prepended; the first certified larger is kept
    and the ranking is redone from it; a step with none certified halves, and the climb stops."""
    seed_w = np.zeros((2, 4, 2))
    seed_w[:, :, 0] = np.arange(4)
    seed = Candidate(seed_w, "given")

    def no_walk(shape, start, radius, config, options, banned, late):  # noqa: ANN001, ANN202
        return Walk(start[None], (), (1.0,), (True,))

    calls = []

    def fake_ranked(shape, start, radius, config, options, step, score, late=None):  # noqa: ANN001, ANN202
        calls.append((step, score[-1]))
        volume = score[-1]
        moved = [start.copy() for _ in range(3)]
        for j, f in enumerate(moved):
            f[j, 0] += step
        # (robust, static volume): the third move does not gain and is never proposed
        return [((True, volume * 3), moved[0], (0, 0)), ((False, volume * 2), moved[1], (1, 0)),
                ((True, volume), moved[2], (2, 0))]

    monkeypatch.setattr(climb_mod, "static_walk", no_walk)
    monkeypatch.setattr(climb_mod, "ranked_moves", fake_ranked)
    monkeypatch.setattr(climb_mod, "_score", _fake_score)
    planner = VolumeClimbPlanner([seed], ClimbOptions(steps=(2e-3, 1e-3), tries=3, stepwise_moves=5))
    gen = planner.propose(None, PlanRequest(n_fingers=4))  # type: ignore[arg-type]
    next(gen)
    c1 = gen.send(SimpleNamespace(volume=1.0))
    assert c1.params["climb_order"] == "single" and np.allclose(c1.waypoints[0][0], seed_w[0][0] + [2e-3, 0])
    assert np.allclose(c1.waypoints[1:], seed_w)
    c2 = gen.send(None)  # not certified: the next ranked move
    assert np.allclose(c2.waypoints[0][1], seed_w[0][1] + [2e-3, 0])
    c3 = gen.send(SimpleNamespace(volume=2.0))  # certified larger: kept, the ranking redone from it
    assert calls[-1] == (2e-3, 2.0) and len(c3.waypoints) == len(c2.waypoints) + 1
    c4 = gen.send(None)
    c5 = gen.send(None)  # both gaining moves of the 2 mm step failed: 1 mm
    assert calls[-1] == (1e-3, 2.0) and c4 is not c5
    gen.send(None)
    with pytest.raises(StopIteration):
        gen.send(None)
    assert planner.steps_taken == 1


def _rect_set(hx: float, hy: float, ht: float, n: int = 8) -> SlicedPoseSet:
    """A pose set of ``n`` slices over [-ht, ht], each the rectangle ±hx × ±hy."""
    edges = np.linspace(-ht, ht, n + 1)
    return SlicedPoseSet(tuple(PoseSlice(float(a), float(b), shapely_box(-hx, -hy, hx, hy))
                               for a, b in zip(edges[:-1], edges[1:], strict=True)))


def test_max_box_scale_is_the_bottleneck_of_the_scaled_box() -> None:
    """±4 mm × ±2 mm × ±30° holds s·(±5 mm × ±5 mm × ±20°) up to the y bottleneck s = 0.4; with
    ±0.6 rad it is the θ range that binds (s = 1.5 of ±0.4 rad)."""
    box = (5e-3, 5e-3, math.radians(20))
    s = max_box_scale(_rect_set(4e-3, 2e-3, math.radians(30)), box, tol=1e-4)
    assert s == pytest.approx(0.4, abs=1e-4)
    assert Uncertainty(tuple(s * v for v in box)).contained_in(_rect_set(4e-3, 2e-3, math.radians(30)))
    theta_bound = max_box_scale(_rect_set(1.0, 1.0, 0.6), (1e-3, 1e-3, 0.4), tol=1e-4)
    assert theta_bound == pytest.approx(1.5, abs=1e-4)
    assert max_box_scale(_rect_set(1.0, 1.0, 0.6), (1e-3, 1e-3, 0.1)) == 4.0  # capped at s_max
    off = SlicedPoseSet((PoseSlice(-0.1, 0.1, shapely_box(1e-3, 1e-3, 2e-3, 2e-3)),))
    assert max_box_scale(off, box) is None and max_box_scale(None, box) is None
    with pytest.raises(ValueError):
        max_box_scale(off, (0.0, 0.0, 0.0))


def test_box_scores_rank_the_scale_before_the_volume() -> None:
    box = (5e-3, 5e-3, math.radians(20))
    opts = ClimbOptions(objective="box", box=box)
    wide, tall = _rect_set(4e-3, 2e-3, math.radians(30)), _rect_set(3e-3, 3e-3, math.radians(20))
    sw, st = set_score(wide, opts), set_score(tall, opts)
    assert sw is not None and st is not None
    assert sw[1] > st[1] and st[0] > sw[0]  # the wide set has more volume, the tall one a larger box
    assert gains(st, sw, 0.0) and not gains(sw, st, 0.0)
    assert set_score(wide) == (pytest.approx(sw[1]),)  # the volume objective: the volume alone
    assert gains((0.5, 1.1), (0.5, 1.0), 0.05) and not gains((0.5, 1.04), (0.5, 1.0), 0.05)
    assert not gains((0.4, 9.0), (0.5, 1.0), 0.0)
    with pytest.raises(ValueError, match="needs options.box"):
        set_score(wide, ClimbOptions(objective="box"))


@pytest.mark.parametrize("kw", [{"objective": "area"}, {"box": (0.0, 0.0, 0.0)}, {"box": (1e-3, -1e-3, 0.1)},
                                {"box": (1e-3, 0.1)}])
def test_box_options_reject_bad_values(kw: dict) -> None:
    with pytest.raises(ValueError):
        ClimbOptions(**kw)


def test_the_box_objective_needs_a_box() -> None:
    planner = VolumeClimbPlanner([], ClimbOptions(objective="box"))
    with pytest.raises(ValueError, match="box objective"):
        planner.propose(None, PlanRequest(n_fingers=4))  # type: ignore[arg-type]
    # the request's uncertainty is the box when the options give none
    request = PlanRequest(n_fingers=4, uncertainty=Uncertainty((5e-3, 5e-3, 0.35)))
    assert list(planner.propose(None, request)) == []  # type: ignore[arg-type]


def test_the_box_climb_keeps_a_larger_box_over_a_larger_volume(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fake verdicts scored (box scale, volume): of a walk's prefixes, k = 2 has more volume but a
    smaller box than the seed, k = 1 a larger box with less volume; the climb keeps k = 1."""
    seed_w = np.zeros((3, 4, 2))
    seed_w[:, :, 0] = np.arange(4)
    seed = Candidate(seed_w, "given")

    def fake_walk(shape, start, radius, config, options, banned, late):  # noqa: ANN001, ANN202
        pl = np.stack([start + 1e-3 * k for k in range(3)])
        return Walk(pl, ((0, 0), (1, 0)), (1.0, 2.0, 3.0), (True,) * 3)

    monkeypatch.setattr(climb_mod, "static_walk", fake_walk)
    monkeypatch.setattr(climb_mod, "_score", lambda res, o: getattr(res, "score", None))
    planner = VolumeClimbPlanner([seed], ClimbOptions(objective="box", box=(5e-3, 5e-3, 0.35), rounds=1,
                                                      retries=0, orders=0, stepwise_moves=0))
    gen = planner.propose(None, PlanRequest(n_fingers=4))  # type: ignore[arg-type]
    assert next(gen) is seed
    verdicts = {2: (0.3, 5.0), 1: (0.6, 0.5)}
    cand = gen.send(SimpleNamespace(score=(0.5, 1.0)))
    proposed = []
    with pytest.raises(StopIteration):
        while True:
            k = cand.params["climb_moves"]
            proposed.append(k)
            cand = gen.send(SimpleNamespace(score=verdicts[k], failure_summary=lambda: ""))
    assert proposed == [2, 1]
    assert planner.best is not None and planner.best[1] == (0.6, 0.5)
    assert planner.best[0].params["climb_moves"] == 1
    assert planner.rounds == [(2, 1, 0.5)]


def _square_moves():  # noqa: ANN202 - (certificate, config, start, static volume, ranked moves)
    """The 2 mm moves of the square's shipped start ranked without a cap (4 directions, no screen)."""
    cert = Certificate.from_json(shipped_path("square"))
    config = VerifierConfig(plan_theta_intervals=128)
    start = np.asarray(cert.waypoints[0], dtype=float)
    free = ClimbOptions(steps=(2e-3,), directions=4, robust_margin=None, min_gain=0.0)
    vol = static_volume(cert.shape, start, cert.finger_radius, config)
    return cert, config, start, vol, climb_mod.ranked_moves(cert.shape, start, cert.finger_radius,
                                                            config, free, 2e-3, (vol,))


def test_max_volume_ratio_skips_moves_that_take_in_too_much_set() -> None:
    cert, config, start, vol, moves = _square_moves()
    assert moves, "some 2 mm move gains volume"
    ratio = 1 + 0.5 * (max(m[0][1] for m in moves) / vol - 1)  # between 1 and the largest gain
    capped_opts = ClimbOptions(steps=(2e-3,), directions=4, robust_margin=None, min_gain=0.0,
                               max_volume_ratio=ratio)
    kept = climb_mod.ranked_moves(cert.shape, start, cert.finger_radius, config, capped_opts, 2e-3, (vol,))
    assert len(kept) < len(moves) and all(m[0][1] <= ratio * vol for m in kept)
    with pytest.raises(ValueError):
        ClimbOptions(max_volume_ratio=1.0)


def test_max_theta_skips_moves_whose_cage_turns_too_far() -> None:
    cert, config, start, vol, moves = _square_moves()

    def reach(f: np.ndarray) -> float:
        _, ps = climb_mod.start_set(cert.shape, f, cert.finger_radius, config)
        return max(abs(t) for t in ps.theta_range)

    turns = sorted(reach(m[1]) for m in moves)
    assert turns[0] < turns[-1], "the moves' cages reach different orientations"
    cap = 0.5 * (turns[0] + turns[-1])
    kept = climb_mod.ranked_moves(cert.shape, start, cert.finger_radius, config,
                                  ClimbOptions(steps=(2e-3,), directions=4, robust_margin=None, min_gain=0.0,
                                               max_theta=cap), 2e-3, (vol,))
    assert 0 < len(kept) < len(moves) and all(reach(m[1]) <= cap for m in kept)


def test_joint_moves_move_every_finger_along_its_turned_radial_direction() -> None:
    start = np.array([[2.0, 0.0], [0.0, 3.0], [-1.0, 0.0]])
    single = list(climb_mod._moves(start, 0.5, ClimbOptions(directions=4)))
    assert len(single) == 12 and all(mv[0] >= 0 for _, mv in single)
    joint = [(f, mv) for f, mv in climb_mod._moves(start, 0.5, ClimbOptions(directions=4, joint_moves=True))
             if mv[0] == -1]
    assert [mv for _, mv in joint] == [(-1, k) for k in range(4)]
    out, ccw, inward = (f for f, _ in joint[:3])
    assert np.allclose(out, [[2.5, 0.0], [0.0, 3.5], [-1.5, 0.0]])  # radially outward
    assert np.allclose(ccw, [[2.0, 0.5], [-0.5, 3.0], [-1.0, -0.5]])  # turned 90° counter-clockwise
    assert np.allclose(inward, [[1.5, 0.0], [0.0, 2.5], [-0.5, 0.0]])


def test_the_climbs_candidates_carry_its_motion_step(monkeypatch: pytest.MonkeyPatch) -> None:
    seed_w = np.zeros((2, 4, 2))
    seed_w[:, :, 0] = np.arange(4)
    seed = Candidate(seed_w, "given", verifier=VerifierConfig(plan_theta_intervals=256))

    def fake_walk(shape, start, radius, config, options, banned, late):  # noqa: ANN001, ANN202
        return Walk(np.stack([start, start + 1e-3]), ((0, 0),), (1.0, 2.0), (True, True))

    monkeypatch.setattr(climb_mod, "static_walk", fake_walk)
    monkeypatch.setattr(climb_mod, "_score", _fake_score)
    for step, want in ((None, 1e-3), (5e-4, 5e-4)):
        planner = VolumeClimbPlanner([seed], ClimbOptions(rounds=1, retries=0, orders=0, stepwise_moves=0,
                                                          motion_step=step))
        gen = planner.propose(None, PlanRequest(n_fingers=4))  # type: ignore[arg-type]
        assert next(gen) is seed
        cand = gen.send(SimpleNamespace(volume=1.0))
        assert cand.verifier.motion_step == want and cand.verifier.plan_theta_intervals == 256
    with pytest.raises(ValueError):
        ClimbOptions(motion_step=0.0)

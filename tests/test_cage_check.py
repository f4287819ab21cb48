"""The oracle's fast cage check: its rotation-invariant shortcuts never claim a cage the independent
verifier refutes, never change a "caged" answer of the band flood into "not caged", and the
soundness check below would catch an optimistic shortcut (an inflated chord width)."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from agents.plan_library import get_plan
from certifier.verify import Verdict, finger_clearances, verify_cage
from grasp_env.cage_check import BandCage, BandCageConfig, ChordCycle, free_ray, inner_simplify
from scripts.bench.oracle import sampled_states

SHORTCUT = "rotation-invariant"
#: The cage check with unsimplified cores.
PLAIN = BandCageConfig(simplify_tol=0.0, fallback_simplify_tol=0.0)


@pytest.fixture(scope="module", params=["square", "T"])
def case(request):
    cert = get_plan(request.param)
    fast = BandCage(cert.shape, cert.finger_radius)
    slow = BandCage(cert.shape, cert.finger_radius, BandCageConfig(shortcuts=False))
    states = sampled_states(cert.shape, cert.waypoints, cert.finger_radius, 45, np.random.default_rng(7))
    return cert, fast, slow, states


def test_fast_path_agrees_with_the_slow_path(case):
    """The free ray only rejects what the band flood rejects; a shortcut proof only adds proofs."""
    cert, fast, slow, states = case
    reasons = {"ray": 0, "chord": 0, "same": 0}
    for pose, fingers in states:
        a, b = fast.check(pose, fingers), slow.check(pose, fingers)
        if a.reason.startswith("a straight ray"):  # the slice's obstacles leave a free ray
            assert not b.caged, (pose, fingers, b.reason)
            reasons["ray"] += 1
        elif a.reason.startswith(SHORTCUT):
            assert a.caged
            reasons["chord"] += 1
        else:  # the same floods (their order follows each check's own history: band_after_open)
            assert a.caged == b.caged, (pose, fingers, a.reason, b.reason)
            reasons["same"] += 1
        assert a.caged or not b.caged  # the shortcuts never lose a proof of the band flood
        if a.caged and b.caged:
            assert a.area == pytest.approx(b.area, rel=1e-12, abs=1e-15)  # same slice, same area
    assert reasons["chord"] >= 5, reasons  # the proof shortcut is exercised


def _shortcut_verdicts(cert, band, states) -> dict:
    """Verifier verdicts of the states the band's chord-cycle shortcut declares caged."""
    out: dict = {}
    for pose, fingers in states:
        sig = band.check(pose, fingers)
        if sig.caged and sig.reason.startswith(SHORTCUT):
            v = verify_cage(cert.shape, fingers, cert.finger_radius, pose).verdict
            out[v] = out.get(v, 0) + 1
    return out


def test_shortcut_proofs_are_never_refuted_by_the_verifier(case):
    cert, fast, _, states = case
    verdicts = _shortcut_verdicts(cert, fast, states)
    assert verdicts.get(Verdict.REFUTED, 0) == 0, verdicts
    assert verdicts.get(Verdict.CERTIFIED, 0) >= 10, verdicts
    # the same sample catches an optimistic shortcut: a chord width inflated by 30 %
    wide = BandCage(cert.shape, cert.finger_radius)
    wide.chord.width *= 1.3
    assert _shortcut_verdicts(cert, wide, states).get(Verdict.REFUTED, 0) >= 1


def _ring(n: int, radius: float, phase: float = 0.3) -> np.ndarray:
    a = phase + 2 * np.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(a), np.sin(a)])


def test_an_inflated_chord_width_would_be_caught():
    """Fingers spaced just above the chord width around the square: the true test declines, a 25 %
    wider chord would claim a cage, and the verifier refutes it (the object slips out)."""
    cert = get_plan("square")
    chord = ChordCycle(cert.shape, cert.finger_radius, quad_segs=2, n_directions=1024)
    wide = ChordCycle.__new__(ChordCycle)
    wide.__dict__.update(chord.__dict__, width=1.25 * chord.width)
    fingers = _ring(4, 1.05 * chord.width / np.sqrt(2))  # side 1.05 W
    pose = np.zeros(3)
    assert not chord.encloses(pose, fingers)
    assert wide.encloses(pose, fingers)
    assert verify_cage(cert.shape, fingers, cert.finger_radius, pose).verdict is Verdict.REFUTED
    tight = _ring(4, 0.95 * chord.width / np.sqrt(2))
    assert chord.encloses(pose, tight)
    assert verify_cage(cert.shape, tight, cert.finger_radius, pose).verdict is Verdict.CERTIFIED


def test_chord_cycle_needs_a_winding_cycle():
    cert = get_plan("T")
    chord = ChordCycle(cert.shape, cert.finger_radius, quad_segs=2, n_directions=256)
    assert 0.9 * 0.0697 < chord.width < 1.1 * 0.0697  # the T's chord width through the origin
    ring = _ring(5, 0.6 * chord.width)
    assert chord.encloses(np.zeros(3), ring)
    assert not chord.encloses(np.array([0.2, 0.0, 0.0]), ring)  # the ring does not wind around it
    assert not chord.encloses(np.zeros(3), ring[:2])  # two fingers form no cycle
    line = np.column_stack([np.linspace(-0.05, 0.05, 4), np.full(4, 0.03)])
    assert not chord.encloses(np.zeros(3), line)


def test_free_ray():
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]) * 0.01
    ring = _ring(6, 0.05)
    around = ring[:, None, :] + square[None] * 3.0  # 6 cm squares every 5 cm: they overlap
    assert not free_ray(np.zeros(2), around)
    assert free_ray(np.zeros(2), ring[:, None, :] + square[None])  # 2 cm squares: gaps
    assert free_ray(np.zeros(2), around[:3])  # one side is open
    assert not free_ray(ring[0], around)  # the point is inside a polygon
    assert free_ray(np.zeros(2), np.zeros((0, 4, 2)))
    cert = get_plan("T")
    band = BandCage(cert.shape, cert.finger_radius)
    fingers = cert.waypoints[0]
    obstacles = band.slice_obstacles(fingers, 5)
    assert obstacles.shape[0] == len(fingers) * len(band._obstacle_rings(5))
    np.testing.assert_allclose(obstacles[1], fingers[1] + band._obstacle_rings(5)[0])


def _encloses_by_enumeration(chord: ChordCycle, pose: np.ndarray, fingers: np.ndarray) -> bool:
    """The chord-cycle test by brute force: every simple cycle of close fingers, its winding number."""
    import itertools
    import math

    c, s = math.cos(pose[2]), math.sin(pose[2])
    b = pose[:2] + np.array([[c, -s], [s, c]]) @ chord.ref
    n = len(fingers)
    for k in range(3, n + 1):
        for cyc in itertools.permutations(range(n), k):
            pts = fingers[list(cyc)]
            nxt = np.roll(pts, -1, axis=0)
            if np.any(np.linalg.norm(nxt - pts, axis=1) >= chord.width):
                continue
            d = nxt - pts
            t = np.clip(np.einsum("ij,ij->i", b - pts, d) / np.einsum("ij,ij->i", d, d), 0, 1)
            if np.any(np.linalg.norm(pts + t[:, None] * d - b, axis=1) <= 1e-7):
                continue
            ang = np.arctan2(pts[:, 1] - b[1], pts[:, 0] - b[0])
            turn = (np.roll(ang, -1) - ang + np.pi) % (2 * np.pi) - np.pi
            if abs(turn.sum()) > np.pi:
                return True
    return False


def test_chord_cycle_matches_the_enumeration_of_cycles():
    """The fundamental-cycle test equals the brute-force enumeration of every simple cycle."""
    cert = get_plan("square")
    chord = ChordCycle(cert.shape, cert.finger_radius, quad_segs=2, n_directions=256)
    rng = np.random.default_rng(2)
    found = 0
    for k in range(200):
        n = 3 + k % 3
        fingers = rng.uniform(-0.05, 0.05, (n, 2))
        pose = np.array([*rng.uniform(-0.01, 0.01, 2), rng.uniform(-np.pi, np.pi)])
        got = chord.encloses(pose, fingers)
        assert got == _encloses_by_enumeration(chord, pose, fingers), (pose, fingers)
        found += got
    assert 15 <= found <= 185


def test_config_errors():
    with pytest.raises(ValueError, match="chord_directions"):
        BandCageConfig(chord_directions=15)
    with pytest.raises(ValueError, match="fallback_intervals"):
        BandCageConfig(fallback_intervals=4)
    with pytest.raises(ValueError, match="core_samples"):
        BandCageConfig(core_samples=0)
    with pytest.raises(ValueError, match="extra_core_samples"):
        BandCageConfig(extra_core_samples=-1)


def test_inner_simplify_cuts_only_ears_inside_the_polygon():
    """The simplified ring lies inside the input, keeps its reflex vertices, and never cuts an ear that
    holds another vertex; tol 0 changes nothing."""
    # a square whose top edge carries a shallow convex bump, and a reflex notch at the bottom
    ring = np.array([[0, 0], [0.4, 0], [0.5, 0.05], [0.6, 0], [1, 0], [1, 1], [0.5, 1.0004], [0, 1]])
    assert np.array_equal(inner_simplify(ring, 0.0), ring)
    out = inner_simplify(ring, 1e-3)
    assert len(out) == len(ring) - 1 and not any(np.allclose(p, [0.5, 1.0004]) for p in out)
    assert any(np.allclose(p, [0.5, 0.05]) for p in out)  # the notch's reflex vertex stays
    assert Polygon(ring).covers(Polygon(out))
    # the bump's ear holds the tip of a spike rising from the bottom edge: nothing may be cut
    spike = np.array(
        [[0, 0], [0.49, 0], [0.5, 1.0005], [0.51, 0], [1, 0], [1, 1], [0.5, 1.001], [0, 1]], dtype=float
    )
    assert Polygon(spike).is_valid
    assert np.array_equal(inner_simplify(spike, 2e-3), spike)
    assert len(inner_simplify(np.delete(spike, [1, 2, 3], axis=0), 2e-3)) == len(spike) - 4  # no spike: cut
    for name in ("cross", "U"):
        cert = get_plan(name)
        simple = BandCage(cert.shape, cert.finger_radius)
        plain = BandCage(cert.shape, cert.finger_radius, PLAIN)
        levels = [(simple, plain, 1e-3), (simple._middle, plain._middle, 1e-3)]
        levels.append((simple._fallback, plain._fallback, 0.05))  # saw-tooth cut at 1 mm: a few % of area
        for a, b, loss in levels:
            assert len(a._rings) == len(b._rings)
            for ra, rb in zip(a._rings, b._rings, strict=True):
                assert len(ra) <= len(rb) and Polygon(rb).buffer(1e-12).contains(Polygon(ra))
                assert Polygon(rb).area - Polygon(ra).area <= loss * Polygon(rb).area
        assert len(simple._fallback._rings[0]) < len(plain._fallback._rings[0]) / 2  # it does simplify
        assert len(simple._middle._rings[0]) < len(plain._middle._rings[0])
    for name in ("simplify_tol", "fallback_simplify_tol"):
        with pytest.raises(ValueError, match=name):
            BandCageConfig(**{name: -1.0})


@pytest.mark.parametrize("name", ["U", "I-beam"])
def test_simplified_cores_prove_only_what_the_plain_cores_prove(name):
    """Smaller obstacles can only lose proofs: on hands around the plan (and opened ones) every cage the
    simplified check proves, the unsimplified one proves too, and the two differ on few states."""
    cert = get_plan(name)
    states = sampled_states(cert.shape, cert.waypoints, cert.finger_radius, 30, np.random.default_rng(5))
    simple = BandCage(cert.shape, cert.finger_radius)
    plain = BandCage(cert.shape, cert.finger_radius, PLAIN)
    flags = [(simple.check(p, f).caged, plain.check(p, f).caged) for p, f in states]
    assert all(b for a, b in flags if a), flags
    assert sum(a for a, _ in flags) >= 5 and sum(a != b for a, b in flags) <= 2, flags


def test_sampled_and_united_cores_contain_the_plain_core():
    """More copies per interval erode less; the union option contains the plain core (sound either way,
    checked against the verifier above; here the geometry)."""
    cert = get_plan("rectangle")
    plain = BandCage(cert.shape, cert.finger_radius)
    sampled = BandCage(cert.shape, cert.finger_radius, BandCageConfig(core_samples=4))
    united = BandCage(cert.shape, cert.finger_radius, BandCageConfig(extra_core_samples=4))
    assert sampled.erosion == pytest.approx((plain.erosion - 1e-7) / 4 + 1e-7)
    area = {k: sum(Polygon(g).area for g in b._rings) for k, b in (("plain", plain), ("united", united))}
    assert area["united"] > area["plain"]
    assert Polygon(united._rings[0]).buffer(1e-12).contains(Polygon(plain._rings[0]))


def test_middle_resolution_proofs_are_never_refuted_by_the_verifier():
    """States the coarse flood leaves unproven and the middle resolution (32 intervals, 4 copies each)
    proves: the verifier refutes none (hands around the I-beam's plan, loose or turned)."""
    cert = get_plan("I-beam")
    band = BandCage(cert.shape, cert.finger_radius)
    states = sampled_states(cert.shape, cert.waypoints, cert.finger_radius, 150, np.random.default_rng(11))
    verdicts: dict = {}
    for pose, fingers in states:
        sig = band.check(pose, fingers)
        if sig.caged and sig.reason.endswith("(middle)"):
            v = verify_cage(cert.shape, fingers, cert.finger_radius, pose).verdict
            verdicts[v] = verdicts.get(v, 0) + 1
        if sum(verdicts.values()) >= 6:
            break
    assert verdicts.get(Verdict.REFUTED, 0) == 0, verdicts
    assert verdicts.get(Verdict.CERTIFIED, 0) >= 3, verdicts
    with pytest.raises(ValueError, match="middle_intervals"):
        BandCageConfig(middle_intervals=24)  # does not divide 128


def test_fallback_proofs_are_never_refuted_by_the_verifier():
    """I-beam states of an agent drifting off the plan: the full-circle fallback proves cages the band
    budget leaves undecided (the object may turn all the way round), and the verifier refutes none.
    (The fixture holds the I-beam plan stored before the verifier's component wedge check, which
    leaves it UNKNOWN at 512 orientation intervals; the shipped I-beam certificate has the same
    waypoints, CERTIFIED at 1024. Only the cage checks are judged here.)"""
    from pathlib import Path

    from agents.plan_library import expert_env
    from certifier.certificate import Certificate
    from grasp_env.oracle import CertifierOracle
    from scripts.bench.oracle import TimedOracle, run_episode

    timer = TimedOracle(CertifierOracle())
    plan = Certificate.from_json(Path(__file__).parent / "test_env_data" / "ibeam_withdrawn_certificate.json")
    env, expert = expert_env(plan, reward_mode="certificate", reward_oracle=timer)
    cert = expert.certificate
    band = BandCage(cert.shape, cert.finger_radius)
    ep = run_episode(env, expert, timer, "agent", 0)
    verdicts: dict = {}
    for pose, fingers in zip(ep.poses, ep.fingers, strict=True):
        sig = band.check(pose, fingers)
        if sig.caged and sig.reason.endswith("(fallback)"):
            if finger_clearances(cert.shape, fingers, cert.finger_radius, pose).min() > 0:
                v = verify_cage(cert.shape, fingers, cert.finger_radius, pose).verdict
                verdicts[v] = verdicts.get(v, 0) + 1
        if sum(verdicts.values()) >= 8:
            break
    assert verdicts.get(Verdict.REFUTED, 0) == 0, verdicts
    assert verdicts.get(Verdict.CERTIFIED, 0) >= 3, verdicts


@pytest.mark.parametrize("name", ["U", "hourglass"])
def test_clipper_slices_agree_with_the_geos_reference(name):
    """The Clipper backend (the default) and the GEOS reference give the same flags and free areas
    (same order of floods); the former order (coarse flood after ±4, no middle level) proves no
    state the default does not."""
    cert = get_plan(name)
    states = sampled_states(cert.shape, cert.waypoints, cert.finger_radius, 18, np.random.default_rng(3))
    states += [(p, f * 2.5) for p, f in states[:6]]  # hands opened 2.5-fold: open
    geos = BandCage(cert.shape, cert.finger_radius, BandCageConfig(backend="geos"))
    clip = BandCage(cert.shape, cert.finger_radius, BandCageConfig(backend="clipper"))
    former = BandCage(cert.shape, cert.finger_radius, BandCageConfig(fallback_after=4, middle_intervals=0))
    caged = 0
    for pose, fingers in states:
        a, b = geos.check(pose, fingers), clip.check(pose, fingers)
        assert a.caged == b.caged, (pose, fingers, a.reason, b.reason)
        if a.caged and b.caged:
            assert b.area == pytest.approx(a.area, rel=1e-6)
        assert b.caged or not former.check(pose, fingers).caged
        caged += a.caged
    assert 3 <= caged <= len(states) - 2, caged  # both answers occur
    with pytest.raises(ValueError, match="backend"):
        BandCageConfig(backend="cgal")


def test_band_after_open_keeps_the_flags_and_saves_slices():
    """Random hands around the U's largest plan (episode order, as the oracle sees them): running the
    fine band before the middle flood after an unproven check gives the same caged flags and builds
    fewer slices in all."""
    from agents.plan_library import expert_env
    from grasp_env.oracle import CertifierOracle
    from scripts.bench.oracle import TimedOracle, run_episode

    timer = TimedOracle(CertifierOracle())
    env, expert = expert_env("U", plan="largest", reward_mode="certificate", reward_oracle=timer)
    cert = expert.certificate
    episodes = [run_episode(env, expert, timer, "random", seed) for seed in (0, 1)]
    states = [(p, f) for ep in episodes for p, f in zip(ep.poses, ep.fingers, strict=True)]
    now = BandCage(cert.shape, cert.finger_radius)
    before = BandCage(cert.shape, cert.finger_radius, BandCageConfig(band_after_open=False))
    a = [now.check(p, f) for p, f in states]
    b = [before.check(p, f) for p, f in states]
    assert [s.caged for s in a] == [s.caged for s in b]
    assert 3 <= sum(s.caged for s in a) <= len(states) - 10, [s.caged for s in a]
    assert sum(s.slices for s in a) < sum(s.slices for s in b)


#: The fine band alone (no coarse or middle flood).
FINE_ONLY = BandCageConfig(fallback_intervals=0, middle_intervals=0)
#: The flood order of main before the adaptive one (coarse, middle, fine; after an unproven check
#: coarse, fine, middle), every flood run from scratch and the collector left running.
FORMER_ORDER = BandCageConfig(coarse_after_open=False, skip_coarse_after_miss=False, pause_gc=False)


def _episode_states(name: str, plan: str, motion: str, seeds: tuple[int, ...]) -> tuple:
    """(certificate, off-trajectory states in episode order) of seeded benchmark episodes."""
    from agents.plan_library import expert_env
    from grasp_env.oracle import CertifierOracle
    from scripts.bench.oracle import TimedOracle, run_episode

    timer = TimedOracle(CertifierOracle())
    env, expert = expert_env(name, plan=plan, reward_mode="certificate", reward_oracle=timer)
    episodes = [run_episode(env, expert, timer, motion, seed) for seed in seeds]
    states = [
        (p, f)
        for ep in episodes
        for p, f, t in zip(ep.poses, ep.fingers, ep.terms, strict=True)
        if not t["certificate_path"]
    ]
    return expert.certificate, states


@pytest.mark.parametrize(
    ("name", "plan", "motion"),
    [("U", "largest", "random"), ("L", "largest", "perturbed"), ("U", "mip", "perturbed")],
)
def test_adaptive_flood_order_keeps_the_flags_and_saves_slices(name, plan, motion):
    """Benchmark episodes off the plan, in episode order (as the oracle sees them): the adaptive order
    with the nested skips gives the caged flags and free areas of the former order and builds fewer
    slices in all; each state is decided alike by a fresh check (no history) too."""
    cert, states = _episode_states(name, plan, motion, (0, 1))
    now = BandCage(cert.shape, cert.finger_radius)
    former = BandCage(cert.shape, cert.finger_radius, FORMER_ORDER)
    a = [now.check(p, f) for p, f in states]
    b = [former.check(p, f) for p, f in states]
    assert [s.caged for s in a] == [s.caged for s in b]
    assert [s.area for s in a] == pytest.approx([s.area for s in b], rel=1e-12, abs=1e-15)
    assert sum(s.caged for s in a) >= 2, [s.caged for s in a]
    assert sum(s.slices for s in a) < sum(s.slices for s in b)
    fresh = [BandCage(cert.shape, cert.finger_radius).check(p, f).caged for p, f in states[:12]]
    assert fresh == [s.caged for s in a[:12]]


def test_the_levels_are_nested():
    """The premise of the skips, on hands around the U's, L's and I-beam's plans (tight, loose and
    turned ones): a coarse proof is a middle proof too, and when the fine band (alone) meets the
    unbounded free region, neither the middle nor the coarse flood proves the cage."""
    counts = {"coarse": 0, "outside": 0}
    for name in ("U", "L", "I-beam"):
        cert = get_plan(name)
        rng = np.random.default_rng(13)
        states = sampled_states(cert.shape, cert.waypoints, cert.finger_radius, 45, rng)
        states += [(p, f * 1.25) for p, f in states[::3]]  # looser hands: more of them leak
        full = BandCage(cert.shape, cert.finger_radius)
        fine = BandCage(cert.shape, cert.finger_radius, FINE_ONLY)
        assert full._coarse_nested
        for pose, fingers in states:
            coarse, middle = full._fallback.check(pose, fingers), full._middle.check(pose, fingers)
            if coarse.caged:
                counts["coarse"] += 1
                assert middle.caged, (name, pose, fingers)
            if fine.check(pose, fingers).reason.startswith("the over-approximate component meets"):
                counts["outside"] += 1
                assert not middle.caged and not coarse.caged, (name, pose, fingers)
    assert counts["coarse"] >= 5 and counts["outside"] >= 2, counts
    # coarse sample angles off the fine grid: not nested, the coarse flood is never skipped
    assert not BandCage(cert.shape, cert.finger_radius, BandCageConfig(fallback_samples=6))._coarse_nested


def test_resumed_band_flood_proves_what_a_fresh_flood_proves():
    """The fine band resumed as it widens is "closed" at a half-band exactly when a flood started afresh
    at that half-band is (loose hands around the U's plan)."""
    from grasp_env.cage_check import _BandFlood, _ClipHoles

    cert = get_plan("U")
    band = BandCage(cert.shape, cert.finger_radius)
    states = sampled_states(cert.shape, cert.waypoints, cert.finger_radius, 24, np.random.default_rng(17))
    outcomes = {"closed": 0, "other": 0}
    for pose, fingers in states:
        space = _ClipHoles(band, np.asarray(fingers, dtype=float))
        j0 = band._interval(float(pose[2]))
        seeds = [(0, i) for i in space.covering(j0, float(pose[0]), float(pose[1]))]
        if not seeds:
            continue
        resumed = _BandFlood(space, j0, seeds)
        for m in (1, 2, 4, 8, 16):
            got, fresh = resumed.run(m), _BandFlood(space, j0, seeds).run(m)
            assert (got == "closed") == (fresh == "closed"), (pose, fingers, m, got, fresh)
            outcomes["closed" if got == "closed" else "other"] += 1
            if got != "open":
                break
    assert outcomes["closed"] >= 3 and outcomes["other"] >= 3, outcomes


def test_pause_gc_restores_the_collector():
    """The collector runs again after a check (also when the check fails), stays off when it was off,
    and the answer is the same without the pause."""
    import gc

    cert = get_plan("U")
    rng = np.random.default_rng(2)
    pose, fingers = sampled_states(cert.shape, cert.waypoints, cert.finger_radius, 1, rng)[0]
    paused = BandCage(cert.shape, cert.finger_radius)
    running = BandCage(cert.shape, cert.finger_radius, BandCageConfig(pause_gc=False))
    assert gc.isenabled()
    assert paused.check(pose, fingers) == running.check(pose, fingers)
    assert gc.isenabled()
    with pytest.raises(ValueError):
        paused.check(pose[:2], fingers)  # a pose without its angle
    assert gc.isenabled()
    gc.disable()
    try:
        paused.check(pose, fingers)
        assert not gc.isenabled()
    finally:
        gc.enable()

"""The verifier's fast paths return what the plain ones do: batched slices, cached neighbour tests,
and pinned verdicts and sets of small shipped certificates."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import shapely

from agents.plan_library import shipped_path
from certifier.certificate import Certificate
from certifier.geometry import get_shape
from certifier.verify import Verdict, VerifierConfig, verify_plan
from certifier.verify.cage import workspace
from certifier.verify.cspace import SliceSpace

SQUARE = get_shape("square")
T_SHAPE = get_shape("T")
GRASP = np.array([[0.03, 0.01], [-0.03, -0.01], [0.01, 0.03], [-0.01, -0.03]])


def _space(shape, fingers, r, n, mode="over", motion=0.0):
    bounds, _, _ = workspace(shape, fingers, r, 0.01)
    return SliceSpace.from_config(shape, fingers, r, n, bounds, mode, VerifierConfig(), motion=motion)


CASES = [
    (SQUARE, GRASP * 1.08, 0.0, 128, "over", 0.0),
    (SQUARE, GRASP * 1.03, 0.0, 128, "over", 4e-4),  # a motion window's erosion
    (T_SHAPE, np.array([[0.0, 0.05], [0.045, 0.0], [-0.045, 0.0], [0.0, -0.05]]), 0.005, 64, "over", 0.0),
    (SQUARE, GRASP * 1.08, 0.005, 64, "under", 0.0),
]


@pytest.mark.parametrize("shape, fingers, r, n, mode, motion", CASES)
def test_batched_slices_are_the_slices_built_one_by_one(shape, fingers, r, n, mode, motion):
    one, batch = _space(shape, fingers, r, n, mode, motion), _space(shape, fingers, r, n, mode, motion)
    batch.build(range(-1, n + 1))
    assert batch.slices_built == 0  # built ahead, not yet asked for: the flood budget is unchanged
    for j in range(n):
        a, b = one.slice(j), batch.slice(j)
        assert [shapely.to_wkb(p) for p in a] == [shapely.to_wkb(p) for p in b]
    assert batch.slices_built == n


@pytest.mark.parametrize("shape, fingers, r, n, mode, motion", CASES[:3])
def test_neighbours_are_every_touching_polygon_in_order(shape, fingers, r, n, mode, motion):
    space = _space(shape, fingers, r, n, mode, motion)
    nodes = [(j, i) for j in range(n) for i in range(len(space.slice(j)))]
    for node in nodes:
        j, i = node
        want = [
            (jj, k)
            for jj in sorted({(j - 1) % n, j, (j + 1) % n})
            for k, p in enumerate(space.slice(jj))
            if (jj, k) != node and p.intersects(space.polygon(node))
        ]
        assert space.neighbours(node) == want
    assert any(space.neighbours(node) for node in nodes)  # the graph has edges: the test bites


@pytest.mark.parametrize("name", ["square", "rectangle"])
def test_shipped_certificate_reverifies_to_its_stored_set_and_bound(name):
    # pins the verdicts, the certified initial set and the error bound of two small shipped plans to
    # the files (which 'certgrasp verify --reissue' regenerates when the verifier changes on purpose)
    cert = Certificate.from_json(shipped_path(name))
    config = replace(cert.verifier_config() or VerifierConfig(), wedge_search_poses=0)
    res = verify_plan(cert.shape, cert.waypoints, cert.finger_radius, cert.goal_pose, config)
    assert all(v["verdict"] == Verdict.CERTIFIED.value for v in res.verdicts().values())
    stored, got = cert.initial_set.slices, res.initial_set.slices
    assert len(stored) == len(got)
    for a, b in zip(stored, got, strict=True):
        assert (a.theta_lo, a.theta_hi) == pytest.approx((b.theta_lo, b.theta_hi), abs=1e-15)
        assert shapely.equals_exact(a.polygon, b.polygon, 1e-12)
    assert res.final_error_bound == pytest.approx(cert.final_error_bound, rel=1e-12, abs=1e-15)
    assert res.initial_set.inscribed_box.half_widths == pytest.approx(
        cert.initial_set.inscribed_box.half_widths, rel=1e-12, abs=1e-15
    )


def _reference_inscribed_box(pieces, n):
    """The box search without skipping: every window's pieces intersected."""
    import math

    from certifier.pose_set import PoseBox
    from certifier.verify.cspace import slice_of
    from certifier.verify.plan import _square_half_size

    w, centre = 2 * math.pi / n, slice_of(0.0, n)
    right = max(centre) if len(centre) > 1 else centre[0]
    best, best_vol = None, 0.0
    for m in range(1, n // 2 + 1):
        js = ([(right - m + k) % n for k in range(2 * m)] if len(centre) > 1
              else [(right - m + 1 + k) % n for k in range(2 * m - 1)])
        if any(j not in pieces for j in js):
            break
        common = pieces[js[0]]
        for j in js[1:]:
            common = common.intersection(pieces[j])
        hth = m * w if len(centre) > 1 else (m - 0.5) * w
        h = _square_half_size(common)
        if h > 0 and h * h * hth > best_vol:
            best, best_vol = PoseBox((h, h, hth)), h * h * hth
    return best


@pytest.mark.parametrize(
    "path", ["square", "largest/T", pytest.param("largest/square", marks=pytest.mark.slow)]
)
def test_inscribed_box_skipping_windows_finds_the_same_box(path):
    import math

    from agents.plan_library import PLANS_DIR
    from certifier.verify.plan import _inscribed_box

    cert = Certificate.from_json(PLANS_DIR / f"{path}.json")
    n = (cert.verifier_config() or VerifierConfig()).plan_theta_intervals
    w = 2 * math.pi / n
    pieces = {round((s.theta_lo + math.pi) / w) % n: s.polygon for s in cert.initial_set.slices}
    space = _space(cert.shape, cert.waypoints[0], cert.finger_radius, n)
    got = _inscribed_box(pieces, space)
    assert got == _reference_inscribed_box(pieces, n) and got is not None
    assert got.half_widths == pytest.approx(cert.initial_set.inscribed_box.half_widths, rel=1e-12)

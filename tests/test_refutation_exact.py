"""The refuting side is exact (issue 14, item 4): the wedge search never refutes on a linearised QP,
a sampled motion outside the recorded reachable set is an internal error, and ``check_path`` proves
clearance between its samples."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely
from helpers_certificates import square_certificate

from certifier.geometry import get_shape
from certifier.verify import VerifierConfig, verify_plan
from certifier.verify import crosscheck as cc
from certifier.verify.exact import check_path, finger_clearances
from certifier.verify.types import Verdict


# ------------------------------------------------------------------------------------------
# check_path
def _corner_clip_path(depth_offset: float, step: float = 1e-5) -> np.ndarray:
    """A translation of the 6 cm square past a point finger at the origin whose body-frame path
    crosses the corner (3 cm, 3 cm) on the line x + y = 0.06 − h, h = 5.66 µm − ``depth_offset``:
    the chord inside the object (8 µm long, up to 2.8 µm deep) lies between two samples 10 µm apart."""
    h = 8e-6 / math.sqrt(2) - depth_offset
    mid = np.array([0.03 - h / 2, 0.03 - h / 2])
    d = np.array([1.0, -1.0]) / math.sqrt(2)
    length = 2 * step
    u0, u1 = mid - 0.25 * length * d, mid + 0.75 * length * d  # the samples fall at s = 0, 0.5, 1
    return np.array([[-u0[0], -u0[1], 0.0], [-u1[0], -u1[1], 0.0]])  # t = p − u with p = 0


def test_check_path_finds_a_dip_between_samples():
    shape, finger = get_shape("square"), np.zeros((1, 2))
    path = _corner_clip_path(0.0)
    samples = path[0] + np.linspace(0, 1, 3)[:, None] * (path[1] - path[0])
    assert finger_clearances(shape, finger, 0.0, samples).min() > 0  # every sample of the old check is free
    dense = path[0] + np.linspace(0, 1, 2001)[:, None] * (path[1] - path[0])
    assert finger_clearances(shape, finger, 0.0, dense).min() < -2e-6  # the dip is real
    ok, _ = check_path(shape, finger, 0.0, path, step=1e-5)
    assert not ok


def test_check_path_accepts_a_free_path_and_a_touching_one():
    shape, finger = get_shape("square"), np.zeros((1, 2))
    ok, best = check_path(shape, finger, 0.0, _corner_clip_path(1e-5), step=1e-5)  # 3 µm off the corner
    assert ok and best > 0
    # sliding along an edge in contact (clearance 0 throughout) is touching, not penetrating
    slide = np.array([[-0.0, -0.03 - 1e-12, 0.0], [0.001, -0.03 - 1e-12, 0.0]])
    ok, best = check_path(shape, np.array([[0.0, 0.0]]), 0.0, slide + [0, 0.0, 0], step=1e-4)
    assert ok


def test_check_path_rotation_is_bounded_too():
    """A rotation sweeps the fingers along arcs: the Lipschitz bound uses the arc length."""
    shape = get_shape("square")
    finger = np.array([[0.0301, 0.0]])  # 0.1 mm outside the right edge at θ = 0
    # rotating by 20° brings the corner past the finger: a collision wherever the samples fall
    ok, _ = check_path(shape, finger, 0.0, np.array([[0, 0, 0.0], [0, 0, math.radians(20)]]), step=1e-3)
    assert not ok
    ok, _ = check_path(shape, finger, 0.0, np.array([[0, 0, 0.0], [0, 0, math.radians(1)]]), step=1e-5)
    assert ok


# ------------------------------------------------------------------------------------------
# wedge search
@pytest.fixture(scope="module")
def square_records():
    """The hand-made square plan's verifier run with its reachable-set records."""
    cert = square_certificate()
    records = []
    res = verify_plan(cert.shape, cert.waypoints, cert.finger_radius, on_reach=records.append)
    assert res.is_certified
    return cert, res, records


def _search(cert, res, records, poses: int = 6):
    config = replace(VerifierConfig(), wedge_search_poses=poses)
    return cc.wedge_search(cert.shape, cert.waypoints, cert.finger_radius, records, res.initial_set,
                           res.final_error_bound, cert.goal_pose, config, res.invariance)


def test_wedge_search_passes_a_sound_plan(square_records):
    out = _search(*square_records)
    assert out.verdict is Verdict.CERTIFIED and out.details["wedge_search"]["wedged"] == 0
    assert "wedged none of 6 sampled poses" in out.reason


def test_motion_outside_the_recorded_set_is_an_internal_error(square_records):
    cert, res, records = square_records
    k = len(records) // 2
    shrunk = replace(records[k], reach={j: shapely.Point(1.0, 1.0).buffer(1e-6)
                                        for j in records[k].reach})  # a "verifier bug": a wrong set
    out = _search(cert, res, records[:k] + [shrunk] + records[k + 1:])
    assert out.verdict is Verdict.UNKNOWN
    assert out.reason.startswith("internal error: sampled motion left the verifier's reachable set")
    assert out.details["wedge_search"]["outside"] > 0
    fake = replace(res, invariance=out)
    assert not fake.is_certified and not fake.is_inconclusive  # no escalation to a finer resolution


@pytest.mark.parametrize("why", ["infeasible", "not converged"])
def test_a_linearised_jam_is_unknown_not_refuted(square_records, monkeypatch, why):
    """A jam of the linearised pose-change QP is no exact witness: UNKNOWN with the jam recorded."""
    cert, res, records = square_records
    real = cc.crosscheck_records

    def jamming(*args, **kwargs):
        out = real(*args, **kwargs)
        jam = {"pose_index": 0, "initial_pose": [0.0, 0.0, 0.0], "pose": [1e-4, 0.0, 0.01], "segment": 1,
               "s": 0.5, "record_index": 3, "fingers": cert.waypoints[1].tolist(), "reason": why}
        jammed = out.jammed.copy()
        jammed[0] = True
        return replace(out, jammed=jammed, worst={**out.worst, "jams": [jam]})

    monkeypatch.setattr(cc, "crosscheck_records", jamming)
    out = _search(cert, res, records)
    assert out.verdict is Verdict.UNKNOWN and out.verdict is not Verdict.REFUTED
    assert "possible wedge" in out.reason and why in out.reason and "not an exact witness" in out.reason
    assert out.details["wedge_search"]["jam"]["reason"] == why

"""Metric functions on hand-made episodes with known answers."""

import math

import numpy as np
import pytest

from agents.metrics import (
    EpisodeRecord,
    pose_l1_error,
    share_within_tolerance,
    summarise,
    tracking_distance,
    wilson_interval,
)


def test_wilson_known_values():
    # textbook value: 8 of 10 -> (0.490, 0.943)
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    lo, hi = wilson_interval(0, 100)
    assert lo == pytest.approx(0.0, abs=1e-12) and hi == pytest.approx(0.0370, abs=1e-4)
    lo, hi = wilson_interval(100, 100)
    assert hi == pytest.approx(1.0, abs=1e-12) and lo == pytest.approx(0.9630, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_share_within_tolerance_counts_translation_and_wrapped_rotation():
    poses = [
        (0.0006, 0.0008, 0.0),  # 1.0 mm: on the boundary, inside
        (0.0008, 0.0008, 0.0),  # 1.13 mm: outside
        (0.0, 0.0, 2 * math.pi - 0.02),  # 0.02 rad after wrapping: inside
        (0.0, 0.0, 0.04),  # outside in rotation
    ]
    assert share_within_tolerance(poses, (0, 0, 0), 1e-3 + 1e-12, 0.03) == pytest.approx(0.5)
    assert share_within_tolerance(poses, (0.0008, 0.0008, 0.0), 1e-4, 0.03) == pytest.approx(0.25)
    with pytest.raises(ValueError, match="shape"):
        share_within_tolerance(np.zeros((0, 3)), (0, 0, 0), 1e-3, 0.03)


def test_pose_l1_error_wraps_and_scales():
    assert pose_l1_error((0.01, -0.02, 0.0), (0, 0, 0), 0.05) == pytest.approx(0.03)
    assert pose_l1_error((0, 0, 0.1), (0, 0, 0), 0.05) == pytest.approx(0.005)
    # 2π - 0.1 is 0.1 away from 0 after wrapping
    assert pose_l1_error((0, 0, 2 * math.pi - 0.1), (0, 0, 0), 1.0) == pytest.approx(0.1)
    with pytest.raises(ValueError):
        pose_l1_error((0, 0), (0, 0, 0), 1.0)


def test_tracking_distance_pads_reference():
    ref = np.zeros((2, 1, 2))
    ref[1, 0] = (1.0, 0.0)
    traj = np.zeros((4, 1, 2))
    traj[:, 0, 0] = (0.0, 1.0, 1.0, 3.0)  # last step is 2 m beyond the held end of the reference
    assert tracking_distance(traj, ref) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        tracking_distance(np.zeros((3, 2, 2)), ref)


def _rec(success, l1, caged=None, cert=None, length=10):
    z = np.zeros(3)
    return EpisodeRecord(
        "a",
        "T",
        "box",
        0,
        z,
        z,
        success,
        length,
        np.zeros((length + 1, 1, 2)),
        l1,
        0.01 * length,
        caged_violation=caged,
        certified=cert,
        tracking=0.002,
    )


def test_summarise_hand_made_group():
    recs = [
        _rec(True, 0.001, caged=False, cert=True),
        _rec(True, 0.002, caged=False),
        _rec(False, 0.010, caged=True, cert=False),
        _rec(False, 0.020),
    ]
    s = summarise(recs)
    assert s["episodes"] == 4 and s["success_rate"] == 0.5
    assert s["l1_median"] == pytest.approx(0.006)
    assert s["l1_p90"] == pytest.approx(0.017)
    assert s["cage_violation_rate"] == pytest.approx(1 / 3) and s["cage_checked"] == 3
    assert s["certified_share"] == 0.5 and s["certified_checked"] == 2
    assert s["inference_ms_per_step"] == pytest.approx(10.0)
    assert (s["success_lo"], s["success_hi"]) == wilson_interval(2, 4)
    with pytest.raises(ValueError):
        summarise([])

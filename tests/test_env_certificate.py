"""Certificates in the environment: initial fingers, certified initial sets, and refusal of bad ones."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from fake_certificates import FakeCertificate
from scipy import stats
from shapely.geometry import box

import grasp_env  # noqa: F401
from certifier.errors import FormatError
from certifier.geometry import get_shape
from certifier.pose_set import PoseBox, PoseSlice, SlicedPoseSet

EASY = "grasp_env/SensorlessGraspEasy-v0"


def make_certificate(**changes: Any) -> FakeCertificate:
    start = np.array([[0.01, 0.07], [-0.07, -0.01], [-0.01, -0.07], [0.07, 0.01]])
    goal = np.array([[0.01, 0.035], [-0.035, -0.01], [-0.01, -0.035], [0.035, 0.01]])
    slices = (PoseSlice(-0.06, 0.0, box(-0.004, -0.004, 0.004, 0.004)),   # volume 3.84e-6
              PoseSlice(0.0, 0.02, box(-0.002, -0.002, 0.002, 0.002)))    # volume 3.2e-7
    init = SlicedPoseSet(slices, PoseBox((0.002, 0.002, 0.01), (0.0, 0.0, -0.01)))
    cert = FakeCertificate(get_shape("square"), 4, 0.005, np.stack([start, goal]), init)
    return replace(cert, **changes)


def test_fingers_start_on_the_first_waypoints() -> None:
    cert = make_certificate()
    env = gym.make(EASY, certificate=cert)
    _, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["fingers"], cert.waypoints[0])
    assert env.unwrapped.certificate is cert


def test_samples_follow_the_certified_slices() -> None:
    cert = make_certificate()
    env = gym.make(EASY, certificate=cert).unwrapped
    env.reset(seed=1)
    poses = np.array([env.reset()[1]["object_pose"] for _ in range(400)])
    assert all(cert.initial_set.contains(p, tol=1e-9) for p in poses)
    in_first = int(np.sum(poses[:, 2] < 0.0))
    w = np.array([3.84e-6, 3.2e-7])
    res = stats.chisquare([in_first, len(poses) - in_first], f_exp=len(poses) * w / w.sum())
    assert res.pvalue > 1e-3
    xs = poses[poses[:, 2] < 0.0, 0]
    assert stats.kstest(xs, stats.uniform(loc=-0.004, scale=0.008).cdf).pvalue > 1e-3


def test_inscribed_box_sampling() -> None:
    cert = make_certificate()
    env = gym.make(EASY, certificate=cert, certificate_sampling="inscribed_box").unwrapped
    env.reset(seed=2)
    poses = np.array([env.reset()[1]["object_pose"] for _ in range(100)])
    assert all(cert.initial_set.inscribed_box.contains(p, tol=1e-12) for p in poses)


def test_certificate_in_reset_options_applies_to_that_episode() -> None:
    env = gym.make(EASY)
    cert = make_certificate()
    _, info = env.reset(seed=0, options={"certificate": cert})
    np.testing.assert_array_equal(info["fingers"], cert.waypoints[0])
    _, info = env.reset(seed=0)
    assert not np.array_equal(info["fingers"], cert.waypoints[0])


@pytest.mark.parametrize("changes, error, match", [
    ({"is_certified": False}, ValueError, "not certified"),
    ({"shape": get_shape("T")}, ValueError, "shape"),
    ({"n_fingers": 3}, ValueError, "fingers"),
    ({"finger_radius": 0.004}, ValueError, "finger_radius"),
    ({"waypoints": np.zeros((2, 4, 3))}, FormatError, "shape"),
    ({"waypoints": np.full((2, 4, 2), np.nan)}, FormatError, "NaN"),
    ({"waypoints": [["a"]]}, FormatError, "numeric"),
    ({"waypoints": np.full((2, 4, 2), 0.5)}, ValueError, "workspace"),
    ({"initial_set": {"kind": "box"}}, FormatError, "initial_set"),
])
def test_bad_certificates_are_refused(changes: dict, error: type, match: str) -> None:
    cert = make_certificate(**changes)
    with pytest.raises(error, match=match):
        gym.make(EASY, certificate=cert)
    env = gym.make(EASY)
    with pytest.raises(error, match=match):
        env.reset(options={"certificate": cert})


def test_certificate_missing_fields_and_missing_file() -> None:
    with pytest.raises(FormatError, match="missing"):
        gym.make(EASY, certificate=object())
    with pytest.raises(FormatError, match="not found"):
        gym.make(EASY, certificate="/nonexistent/cert.json")

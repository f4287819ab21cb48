"""The observability search bisects the cells far from the goal past its smallest cell size.

The goal grasp below is the trajectory MIP's first observable form-closure grasp of
``irregular:42`` with 4 disk fingers of radius 5 mm (snapped onto the object); at the uniform
smallest cell size a few cells beside the consistent set around the goal survive only by their
cell-size slack, which made the verdict UNKNOWN.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from certifier.geometry.irregular import irregular_shape
from certifier.verify.exact import finger_clearances, pose_distance_mod_symmetry
from certifier.verify.observe import consistent_pose_search
from certifier.verify.types import Verdict, VerifierConfig

RADIUS = 0.005
FINGERS = np.array([
    [0.0008298897553404538, 0.009921507096052656],
    [-0.0005109098418795658, 0.012010106155281802],
    [-0.011510679451209866, -0.012041938493283005],
    [0.015018206917296236, 0.014323649096962386],
])


@pytest.fixture(scope="module")
def shape():
    return irregular_shape(42)


def test_the_goal_is_the_contact_state(shape) -> None:
    gap = finger_clearances(shape, FINGERS, RADIUS, np.zeros(3))[0]
    assert np.all(np.abs(gap) <= 1e-6)


def test_far_cells_are_resolved_past_the_smallest_cell(shape) -> None:
    uniform = consistent_pose_search(
        shape, FINGERS, RADIUS, np.zeros(3), VerifierConfig(observability_far_levels=0)
    )
    assert uniform.verdict is Verdict.UNKNOWN and uniform.details["far_cells"] > 0
    res = consistent_pose_search(shape, FINGERS, RADIUS, np.zeros(3), VerifierConfig())
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert res.details["far_levels"] >= 1 and res.details["far_cells"] == 0


def test_consistent_poses_found_by_descent_lie_within_the_stated_bound(shape) -> None:
    """Poses driven onto the consistent set by least squares from random starts (some end beside
    the far cells) lie within the certified bound: a check that fails if far cells were dropped
    unsoundly."""
    config = VerifierConfig()
    res = consistent_pose_search(shape, FINGERS, RADIUS, np.zeros(3), config)
    eps_xy, eps_th = res.details["eps_mm"] * 1e-3, np.radians(res.details["eps_deg"])
    rng = np.random.default_rng(0)
    found = 0
    for start in rng.uniform([-3e-3, -3e-3, -0.1], [3e-3, 3e-3, 0.1], size=(60, 3)):
        q = least_squares(lambda q: finger_clearances(shape, FINGERS, RADIUS, q)[0], start,
                          x_scale=np.array([1.0, 1.0, 0.03])).x
        if np.max(np.abs(finger_clearances(shape, FINGERS, RADIUS, q)[0])) > config.contact_tol:
            continue
        found += 1
        dxy, dth = pose_distance_mod_symmetry(shape, q, np.zeros(3))
        assert dxy <= eps_xy and dth <= eps_th, (q, dxy, dth)
    assert found >= 20  # the descent reaches the consistent set


def test_negative_far_levels_are_rejected() -> None:
    with pytest.raises(ValueError, match="observability_far_levels"):
        VerifierConfig(observability_far_levels=-1)

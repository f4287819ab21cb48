"""The rotational symmetry group (certifier.geometry.symmetry) and the errors modulo it everywhere."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import grasp_env
from agents.metrics import pose_l1_error, share_within_tolerance
from certifier.geometry import Shape, get_shape, random_polygon
from certifier.geometry.symmetry import SYMMETRY_TOL, symmetry_group
from certifier.verify.exact import pose_distance_mod_symmetry
from certifier.verify.plan import final_error_mod_symmetry
from grasp_env.rewards import pose_error

EXPECTED = {"square": 4, "rectangle": 2, "triangle": 3, "T": 1, "L": 1, "I-beam": 2, "hourglass": 2,
            "U": 1, "cross": 4}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_library_shapes_have_their_symmetry_order(name: str) -> None:
    assert symmetry_group(get_shape(name)).order == EXPECTED[name]


def test_regular_polygons_and_perturbations() -> None:
    for k in (5, 6, 8):
        pts = [[0.04 * math.cos(2 * math.pi * i / k), 0.04 * math.sin(2 * math.pi * i / k)] for i in range(k)]
        assert symmetry_group(Shape.from_polygon(pts)).order == k
        bent = [list(p) for p in pts]
        bent[0][0] += 10 * SYMMETRY_TOL  # beyond the tolerance: the symmetry is gone
        assert symmetry_group(Shape.from_polygon(bent)).order == 1
    assert symmetry_group(random_polygon(3)).order == 1


def test_off_centre_body_origin_rotates_about_the_centroid() -> None:
    sq = Shape.from_parts([[[0.0, 0.0], [0.06, 0.0], [0.06, 0.06], [0.0, 0.06]]], recenter=False)
    sym = symmetry_group(sq)
    assert sym.order == 4 and sym.centre == pytest.approx((0.03, 0.03))
    pose = np.array([0.01, -0.02, 0.3])
    copy = sym.rotate_pose(pose, math.pi / 2)
    from certifier.geometry.transforms import placed_polygon

    a, b = placed_polygon(sq, pose), placed_polygon(sq, copy)
    assert a.symmetric_difference(b).area < 1e-12
    assert sym.distance(copy, pose) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_errors_modulo_symmetry_agree_everywhere() -> None:
    sq = get_shape("square")
    sym = symmetry_group(sq)
    pose = np.array([0.0004, -0.0003, math.pi / 2 + 0.01])
    want = (0.0005, 0.01)
    assert pose_distance_mod_symmetry(sq, pose, np.zeros(3)) == pytest.approx(want)
    assert pose_error(pose, (0.0, 0.0, 0.0), sym) == pytest.approx(want)
    assert pose_error(pose, (0.0, 0.0, 0.0))[1] == pytest.approx(math.pi / 2 + 0.01)
    et, er = sym.errors(np.stack([pose, pose * [1, 1, -1]]), np.zeros(3))
    assert et == pytest.approx([0.0005] * 2) and er == pytest.approx([0.01] * 2)
    assert pose_l1_error(pose, np.zeros(3), 0.05, sym) == pytest.approx(0.0007 + 0.05 * 0.01)
    assert share_within_tolerance(pose[None], np.zeros(3), 1e-3, 0.03, sym) == 1.0
    assert share_within_tolerance(pose[None], np.zeros(3), 1e-3, 0.03) == 0.0


def test_final_error_bound_uses_the_nearest_copy_per_slice() -> None:
    import shapely

    n = 64
    w = 2 * math.pi / n
    sq = shapely.box(-1e-4, -1e-4, 1e-4, 1e-4)
    js = [n // 2, n // 2 + n // 4]  # the slices at θ = w/2 and at θ = π/2 + w/2
    reach = {j: sq for j in js}
    eps_xy, eps_th = final_error_mod_symmetry(reach, np.zeros(3), n, symmetry_group(get_shape("square")))
    assert eps_th == pytest.approx(w)
    assert eps_xy == pytest.approx(math.sqrt(2) * 1e-4)
    _, eps_plain = final_error_mod_symmetry(reach, np.zeros(3), n, symmetry_group(get_shape("T")))
    assert eps_plain == pytest.approx(math.pi / 2 + w)


def test_env_success_error_is_modulo_symmetry() -> None:
    env = gym.make(list(grasp_env.VARIANTS)[0], shape="square")
    _, info = env.reset(seed=0, options={"initial_pose": [0.0, 0.0, math.pi / 2 + 0.01]})
    assert info["rotation_error"] == pytest.approx(0.01)


def test_the_group_is_looked_up_by_identity_and_agrees_with_the_geometry_cache() -> None:
    sq = get_shape("square")
    first = symmetry_group(sq)
    assert symmetry_group(sq) is first  # no re-hashing of the vertices per call
    copy = Shape.from_parts([p.copy() for p in sq.parts], name=sq.name, recenter=False)
    assert copy is not sq and symmetry_group(copy) == first  # another object, the same geometry
    assert symmetry_group(sq, tol=1e-3).order == first.order  # another tolerance is its own entry

"""The environment's vectorised signed distance agrees with the shapely-based reference geometry."""

from __future__ import annotations

import numpy as np
import pytest

from certifier.geometry import get_shape
from certifier.geometry.transforms import signed_distance
from grasp_env.clearance import ShapeDistance
from grasp_env.rewards import probe_directions


@pytest.mark.parametrize("name", ["T", "U", "square", "hourglass", "random:3"])
def test_signed_distance_matches_shapely(name: str) -> None:
    shape = get_shape(name)
    rng = np.random.default_rng(0)
    poses = rng.uniform(-0.02, 0.02, (4, 3))
    points = rng.uniform(-0.1, 0.1, (30, 2))
    ours = ShapeDistance(shape).signed_distance(poses, points)
    ref = np.array([[signed_distance(shape, p, q) for q in points] for p in poses])
    np.testing.assert_allclose(ours, ref, atol=1e-12)
    assert (ours < 0).any() and (ours > 0).any()  # both inside and outside points were tested


def test_probe_directions_are_26_distinct_unit_vectors() -> None:
    u = probe_directions()
    assert u.shape == (26, 3)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
    assert len({tuple(np.round(v, 9)) for v in u}) == 26

"""The shared planar primitives (certifier/geometry/primitives.py): conventions and one home each."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from certifier.geometry.facets import outward_normal_angle
from certifier.geometry.primitives import edge_normals, interval_index, rotate, rotation, wrap_angle

ROOT = Path(__file__).resolve().parents[1]


def test_wrap_angle_is_half_open_at_pi():
    assert wrap_angle(math.pi) == -math.pi and wrap_angle(-math.pi) == -math.pi
    assert wrap_angle(3 * math.pi / 2) == -math.pi / 2
    x = np.linspace(-20, 20, 1001)
    w = wrap_angle(x)
    assert np.all((w >= -math.pi) & (w < math.pi)) and np.allclose(np.cos(w), np.cos(x))
    assert isinstance(wrap_angle(np.float64(1.0)), float)


def test_interval_index_is_half_open_and_wraps():
    n = 8
    w = 2 * math.pi / n
    assert interval_index(-math.pi, n) == 0 and interval_index(math.pi, n) == 0
    assert interval_index(-math.pi + w, n) == 1 and interval_index(-math.pi + w - 1e-12, n) == 0
    assert interval_index(0.0, n) == n // 2 and interval_index(-1e-12, n) == n // 2 - 1
    x = np.linspace(-20, 20, 4001)
    j = interval_index(x, n)
    assert j.dtype.kind == "i" and list(j) == [interval_index(float(t), n) for t in x]
    lo = -math.pi + j * w  # the wrapped angle lies in its interval
    off = np.asarray(wrap_angle(x - lo))
    assert np.all((off >= -1e-9) & (off < w + 1e-9))


def test_facet_normal_angles_keep_atan2_range():
    """An edge walking down (normal pointing to -x) has normal angle pi, not -pi."""
    assert outward_normal_angle(np.array([0.0, 1.0]), np.array([0.0, 0.0])) == math.pi
    assert outward_normal_angle(np.array([0.0, 0.0]), np.array([1.0, 0.0])) == -math.pi / 2


def test_rotation_and_rotate_agree():
    u = np.array([[0.3, -0.2], [1.0, 0.5]])
    np.testing.assert_allclose(rotate(u, 0.7), u @ rotation(0.7).T, rtol=0, atol=1e-15)


def test_edge_normals_of_the_unit_square():
    n, off = edge_normals(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    np.testing.assert_array_equal(n, [[0, -1], [1, 0], [0, 1], [-1, 0]])
    np.testing.assert_array_equal(off, [0, 1, 1, 0])


def test_one_definition_each_across_the_packages():
    """Angle wrapping, interval indices, rotations and edge normals are defined once (grep, three
    packages)."""
    pattern = re.compile(r"^\s*def (wrap_angle|_wrap|rotation|_rot|rotate|edge_normals|unit_normals)\(", re.M)
    found = {}
    for pkg in ("certifier", "grasp_env", "agents"):
        for path in (ROOT / pkg).rglob("*.py"):
            for name in pattern.findall(path.read_text()):
                found.setdefault(name, []).append(str(path.relative_to(ROOT)))
    expected = "certifier/geometry/primitives.py"
    assert found == {name: [expected] for name in ("wrap_angle", "rotation", "rotate", "edge_normals",
                                                   "unit_normals")}
    inline = re.compile(
        r"\[:, 1\], -\w*\[:, 0\]\]\) / np\.linalg\.norm|% \(2(\.0)? \* math\.pi\) - math\.pi"
        r"|floor\(\(\(.*% \(2 \* math\.pi\)\) / "  # an inline orientation-interval index
    )
    copies = [str(p.relative_to(ROOT)) for pkg in ("certifier", "grasp_env", "agents")
              for p in (ROOT / pkg).rglob("*.py") if inline.search(p.read_text())]
    assert copies == [expected]

"""Facets (boundary walk, normals, vertex points) and contact relations: hand-checkable cases."""

import math

import numpy as np
import pytest
from shapely.geometry import Point

from certifier.geometry import Shape, contact_relations, facets, get_shape, shape_names
from certifier.geometry.facets import RELATIONS, outward_normal_angle


def _by_normal(fs, normal):
    """Indices of edge facets whose normal equals ``normal``."""
    return {f.index for f in fs if not f.is_vertex_point and np.allclose(f.normal, normal, atol=1e-12)}


def test_square_facets_and_antipodal_pairs():
    s = get_shape("square")
    fs = facets(s)
    assert len(fs) == 4 and not any(f.is_vertex_point for f in fs)
    normals = {tuple(np.round(f.normal, 12)) for f in fs}
    assert normals == {(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)}
    right, left = _by_normal(fs, (1, 0)).pop(), _by_normal(fs, (-1, 0)).pop()
    top, bottom = _by_normal(fs, (0, 1)).pop(), _by_normal(fs, (0, -1)).pop()
    rel = contact_relations(s)
    assert rel.antipodal == {(right, left), (left, right), (top, bottom), (bottom, top)}
    # reference table for PolyS (formulation.md 1.5.1), with the self-pairs removed
    assert rel.of("parallel", right) == {left}
    assert rel.of("non_parallel", right) == {top, bottom}
    assert rel.of("different_direction", right) == {left, top, bottom}


def test_t_has_two_concave_vertex_points_at_the_stem_bar_corners():
    s = get_shape("T")
    fs = facets(s)
    vps = [f for f in fs if f.is_vertex_point]
    assert len(fs) == 10 and len(vps) == 2
    # T: bar [-5, 5] x [4, 7] cm on stem [-1.5, 1.5] x [0, 4] cm; area centroid at y = 4.5 cm
    expected = {(0.015, -0.005), (-0.015, -0.005)}
    assert {tuple(np.round(f.start, 12)) for f in vps} == expected
    for f in vps:
        assert np.array_equal(f.start, f.end)
        side = np.sign(f.start[0])  # the right corner joins the stem's +x side and the bar's underside
        got = {tuple(np.round(n, 12)) for n in f.normals}
        assert got == {(side * 1.0, 0.0), (0.0, -1.0)}
        assert np.allclose(f.normal, np.array([side, -1.0]) / math.sqrt(2))
        # the vertex point sits between its two edges in the walk and carries their normals in order
        prev, nxt = fs[f.index - 1], fs[(f.index + 1) % len(fs)]
        assert np.array_equal(prev.end, f.start) and np.array_equal(nxt.start, f.start)
        assert np.array_equal(f.normals[0], prev.normal) and np.array_equal(f.normals[1], nxt.normal)


def test_t_antipodal_relations_use_normal_cones():
    s = get_shape("T")
    fs = facets(s)
    rel = contact_relations(s)
    stem_right = next(f.index for f in fs if np.allclose(f.normal, (1, 0)) and f.start[0] < 0.02)
    bar_left = next(f.index for f in fs if np.allclose(f.normal, (-1, 0)) and f.start[0] < -0.04)
    stem_left = next(f.index for f in fs if np.allclose(f.normal, (-1, 0)) and f.start[0] > -0.02)
    left_corner = next(f.index for f in fs if f.is_vertex_point and f.start[0] < 0)
    right_corner = next(f.index for f in fs if f.is_vertex_point and f.start[0] > 0)
    # the right stem side is opposed by both left sides and by the left corner (whose cone holds -x),
    # but not by its own adjacent corner (the reference code's opp() wrongly includes that one)
    assert rel.of("antipodal", stem_right) == {bar_left, stem_left, left_corner}
    assert right_corner not in rel.of("antipodal", stem_right)


def test_walk_is_closed_counter_clockwise_and_indexed():
    for name in shape_names():
        fs = facets(get_shape(name))
        assert [f.index for f in fs] == list(range(len(fs)))
        for a, b in zip(fs, fs[1:] + fs[:1], strict=True):
            assert np.array_equal(a.end, b.start)
        edges = [f for f in fs if not f.is_vertex_point]
        area = 0.5 * sum(f.start[0] * f.end[1] - f.end[0] * f.start[1] for f in edges)
        assert area == pytest.approx(get_shape(name).area, rel=1e-9)


@pytest.mark.parametrize("name", shape_names())
def test_normals_are_unit_and_point_outward(name):
    s = get_shape(name)
    for f in facets(s):
        assert np.linalg.norm(f.normal) == pytest.approx(1.0, abs=1e-12)
        mid = f.point(0.5)
        eps = 1e-5
        assert not s.polygon.contains(Point(mid + eps * f.normal)), f
        if not f.is_vertex_point:
            assert s.polygon.contains(Point(mid - eps * f.normal)), f


def test_normal_angle_is_atan2_correct_for_every_quadrant():
    # a CCW edge direction d has outward normal d rotated by -90 degrees, for any slope
    for k in range(16):
        phi = -math.pi + (k + 0.37) * 2 * math.pi / 16
        d = np.array([math.cos(phi), math.sin(phi)])
        got = outward_normal_angle(np.zeros(2), 0.03 * d)
        n = np.array([math.cos(got), math.sin(got)])
        assert np.allclose(n, [d[1], -d[0]], atol=1e-12)
        assert -math.pi < got <= math.pi


def test_triangle_normals_have_general_slopes():
    fs = facets(get_shape("triangle"))
    angles = sorted(math.degrees(math.atan2(f.normal[1], f.normal[0])) for f in fs)
    assert angles == pytest.approx([-90.0, 30.0, 150.0], abs=1e-9)


def test_relations_are_symmetric_and_partition_the_pairs():
    for name in shape_names():
        s = get_shape(name)
        rel = contact_relations(s)
        n = len(facets(s))
        pairs = {(i, j) for i in range(n) for j in range(n) if i != j}
        for r in RELATIONS:
            got = getattr(rel, r)
            assert got <= pairs
            assert got == {(j, i) for i, j in got}, r
        assert rel.parallel | rel.non_parallel == pairs
        assert not rel.parallel & rel.non_parallel


def test_relation_tolerance_matters_for_nearly_parallel_edges():
    # a quadrilateral whose top edge is tilted by 1e-6 rad relative to the bottom edge
    tilt = 1e-6
    w = 0.05
    s = Shape.from_parts([[[0, 0], [w, 0], [w, 0.03 + w * math.tan(tilt)], [0, 0.03]]], name="trapezoid")
    fs = facets(s)
    bottom = _by_normal(fs, (0, -1)).pop()
    top = next(f.index for f in fs if f.normal[1] > 0.99)
    assert (bottom, top) not in contact_relations(s, angle_tol=1e-9).antipodal
    assert (bottom, top) in contact_relations(s, angle_tol=1e-5).antipodal


def test_unknown_relation_and_bad_tolerance_raise():
    rel = contact_relations(get_shape("square"))
    with pytest.raises(ValueError, match="unknown contact relation"):
        rel.of("opposite", 0)
    with pytest.raises(ValueError, match="angle_tol"):
        contact_relations(get_shape("square"), angle_tol=-1.0)


def test_facet_point_rejects_out_of_range_parameter():
    f = facets(get_shape("square"))[0]
    assert np.allclose(f.point(0.0), f.start) and np.allclose(f.point(1.0), f.end)
    with pytest.raises(ValueError, match="rho"):
        f.point(1.5)


def test_facets_are_cached_and_immutable():
    s = get_shape("T")
    a, b = facets(s), facets(s)
    assert a is not b and all(x is y for x, y in zip(a, b, strict=True))
    with pytest.raises(ValueError):
        a[0].normal[0] = 5.0


# ------------------------------------------------------------------------------------------------
# the ``certgrasp shape-info`` command (it reports these facets, relations, tables and regions)


def test_shape_info_json_reports_facets_tables_and_regions(capsys, tmp_path):
    import json

    from scripts.cli import main

    assert main(["shape-info", "T", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert len(info["facets"]) == 10 and sum(f["vertex_point"] for f in info["facets"]) == 2
    assert len(info["free_space"]["regions"]) == 6
    assert len(info["immobilization"]["form_closure"]) > 0
    expected = sorted(contact_relations(get_shape("T")).antipodal)
    assert sorted(map(tuple, info["relations"]["antipodal"])) == expected
    path = tmp_path / "sq.json"
    get_shape("square").to_json(path)
    assert main(["shape-info", str(path), "--box", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "4 convex regions" in out and "form_closure" in out


def test_shape_info_bad_input_is_one_line_error(capsys):
    from scripts.cli import main

    assert main(["shape-info", "no-such-shape"]) == 2
    assert main(["shape-info", "T", "--box", "-1"]) == 2
    err = capsys.readouterr().err
    assert "unknown shape" in err and "--box" in err and "Traceback" not in err

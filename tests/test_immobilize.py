"""Positive spanning, first-order form closure and the immobilisation tables."""

import itertools
import math

import numpy as np
import pytest

from certifier.geometry import (
    contact_relations,
    facets,
    form_closure_witness,
    get_shape,
    immobilization_table,
    is_form_closure,
    positively_spans_plane,
)

AXES = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


def _unit(deg):
    return np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])


def test_positive_span_of_the_plane():
    assert positively_spans_plane(AXES)
    assert positively_spans_plane(np.array([_unit(a) for a in (90, 210, 330)]))
    assert not positively_spans_plane(AXES[[0, 2]])  # antipodal pair: a line, not the plane
    assert not positively_spans_plane(np.array([_unit(a) for a in (0, 90, 180)]))  # closed half-plane
    assert not positively_spans_plane(np.array([_unit(a) for a in (0, 60, 120, 170)]))
    assert positively_spans_plane(np.array([_unit(a) for a in (0, 90, 180.1)]))  # largest gap 179.9 deg
    assert not positively_spans_plane(np.array([_unit(a) for a in (0, 90, 179.9)]))  # gap 180.1 deg
    with pytest.raises(ValueError, match="zero-length"):
        positively_spans_plane(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    with pytest.raises(ValueError, match=r"\(k, 2\)"):
        positively_spans_plane(np.array([1.0, 0.0]))


def test_square_side_midpoints_are_not_form_closure_but_a_pinwheel_is():
    h = 0.03
    normals = AXES
    midpoints = h * AXES  # the four normal lines all pass through the centre: free rotation
    assert not is_form_closure(midpoints, normals)
    a = 0.01  # order of AXES: right, top, left, bottom
    # offsets whose torques do not cancel pairwise: right/left pair turns clockwise, top/bottom pair
    # counter-clockwise, so a positive combination balances forces and torque with rank 3
    offset = np.array([[h, a], [a, h], [-h, -a], [-a, -h]])
    assert is_form_closure(offset, normals)
    # a pinwheel (every torque of the same sign) cannot balance: the object turns the other way
    pinwheel = np.array([[h, a], [-a, h], [-h, -a], [a, -h]])
    assert not is_form_closure(pinwheel, normals)
    # all four normal lines through (a, a): the object can rotate about that point
    concurrent = np.array([[h, a], [a, h], [-h, a], [a, -h]])
    assert not is_form_closure(concurrent, normals)
    # three contacts can never be first-order form closure in the plane
    assert not is_form_closure(offset[:3], normals[:3])


def test_form_closure_is_invariant_under_rigid_motion_and_normal_sign():
    rng = np.random.default_rng(0)
    h, a = 0.03, 0.01
    pts = np.array([[h, a], [a, h], [-h, -a], [-a, -h]])
    for _ in range(20):
        th = rng.uniform(-math.pi, math.pi)
        R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        t = rng.uniform(-0.1, 0.1, 2)
        assert is_form_closure(pts @ R.T + t, AXES @ R.T)
        assert is_form_closure(pts @ R.T + t, -(AXES @ R.T))


def test_square_tables():
    s = get_shape("square")
    tab = immobilization_table(s)
    assert tab.translational == ((0, 1, 2, 3),)
    assert tab.form_closure == ((0, 1, 2, 3),)
    rel = contact_relations(s)
    assert len(tab.antipodal) == 2 + 4 + 1  # both pairs, every triple, the full set
    for ids in tab.antipodal:
        assert any((i, j) in rel.antipodal for i, j in itertools.combinations(ids, 2))


def test_triangle_needs_two_contacts_on_one_edge():
    tab = immobilization_table(get_shape("triangle"))
    assert tab.translational == ((0, 1, 2),)
    assert tab.form_closure == ()
    assert len(tab.form_closure_repeated) == 3
    for ids in tab.form_closure_repeated:
        assert sorted(set(ids)) == [0, 1, 2] and len(ids) == 4


@pytest.mark.parametrize("name", ["T", "L", "hourglass"])
def test_table_entries_are_consistent_and_witnessed(name):
    s = get_shape(name)
    fs = facets(s)
    tab = immobilization_table(s)
    for kind in ("translational", "antipodal", "form_closure", "form_closure_repeated"):
        sets = getattr(tab, kind)
        assert len(set(sets)) == len(sets)
        for ids in sets:
            assert 2 <= len(ids) <= 4 and list(ids) == sorted(ids)
    trans = set(tab.translational)
    for ids in tab.translational:
        assert len(set(ids)) == len(ids)
        assert positively_spans_plane(np.array([n for i in ids for n in fs[i].normals]))
    for ids in tab.form_closure + tab.form_closure_repeated:
        assert (ids in trans) or len(set(ids)) < len(ids)  # form closure needs a translational pinch
        pts = form_closure_witness(s, ids)
        assert pts is not None and pts.shape == (len(ids), 2)
        rows_p = [p for i, p in zip(ids, pts, strict=True) for _ in fs[i].normals]
        rows_n = [n for i in ids for n in fs[i].normals]
        assert is_form_closure(np.array(rows_p), np.array(rows_n))
        for i, p in zip(ids, pts, strict=True):  # witnesses lie on their facets
            f = fs[i]
            d = f.end - f.start
            if f.is_vertex_point:
                assert np.allclose(p, f.start)
            else:
                rho = float((p - f.start) @ d / (d @ d))
                assert -1e-12 <= rho <= 1 + 1e-12 and np.allclose(f.start + rho * d, p, atol=1e-12)


def _random_contacts_are_form_closure(fs, ids, rng, tries):
    for _ in range(tries):
        pts, nrm = [], []
        for i in ids:
            p = fs[i].point(float(rng.uniform()))
            for n in fs[i].normals:
                pts.append(p)
                nrm.append(n)
        if is_form_closure(np.array(pts), np.array(nrm)):
            return True
    return False


def test_table_agrees_with_random_contact_sampling_on_the_i_beam():
    """Independent check: random contacts that happen to be form closure must come from listed sets.

    The hard negatives are facet sets whose normals positively span the plane (so the translational
    test passes) but which the table rejects as form closure.
    """
    s = get_shape("I-beam")
    fs = facets(s)
    tab = immobilization_table(s)
    listed = set(tab.form_closure) | set(tab.form_closure_repeated)
    rng = np.random.default_rng(1)
    multisets = itertools.chain.from_iterable(
        itertools.combinations_with_replacement(range(len(fs)), size) for size in (3, 4))
    spanning = [ids for ids in multisets  # (a corner point is never listed twice)
                if not any(fs[i].is_vertex_point and ids.count(i) > 1 for i in ids)
                and positively_spans_plane(np.array([n for i in ids for n in fs[i].normals]))]
    negatives = [ids for ids in spanning if ids not in listed]
    positives = [ids for ids in spanning if ids in listed]
    assert len(negatives) > 20 and len(positives) > 20
    for k in rng.choice(len(negatives), size=40, replace=False):
        assert not _random_contacts_are_form_closure(fs, negatives[k], rng, 12), negatives[k]
    hits = sum(_random_contacts_are_form_closure(fs, positives[k], rng, 12)
               for k in rng.choice(len(positives), size=20, replace=False))
    assert hits >= 10  # random contacts often succeed on listed sets: the check has teeth


def test_rho_margin_shrinks_the_form_closure_table():
    s = get_shape("T")
    full = immobilization_table(s)
    inner = immobilization_table(s, rho_margin=0.45)
    assert set(inner.form_closure) <= set(full.form_closure)
    assert inner.translational == full.translational


def test_bad_arguments_raise_clear_errors():
    s = get_shape("square")
    with pytest.raises(ValueError, match="max_size"):
        immobilization_table(s, max_size=1)
    with pytest.raises(ValueError, match="out of range"):
        form_closure_witness(s, (0, 1, 2, 9))
    with pytest.raises(ValueError, match="rho_margin"):
        form_closure_witness(s, (0, 1, 2, 3), rho_margin=0.7)
    with pytest.raises(ValueError, match="must both be"):
        is_form_closure(np.zeros((4, 2)), AXES[:3])


def test_minimal_sets():
    sq = immobilization_table(get_shape("square"))
    assert set(sq.minimal("antipodal")) == {(0, 2), (1, 3)}
    assert sq.minimal("form_closure") == ((0, 1, 2, 3),)
    tab = immobilization_table(get_shape("T"))
    mins = tab.minimal("translational")
    assert 0 < len(mins) < len(tab.translational)
    for m in mins:  # no listed set is a proper subset of a minimal one
        assert not any(set(t) < set(m) for t in tab.translational)
    for s in tab.translational:  # every listed set contains a minimal one
        assert any(set(m) <= set(s) for m in mins)
    with pytest.raises(ValueError, match="unknown immobilisation table"):
        tab.minimal("rotational")

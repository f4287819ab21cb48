"""Fuzz tests (Hypothesis, derandomised, few examples): shapes, CLI arguments and environment actions
never give a traceback, stay bounded, and never yield a certificate without three CERTIFIED verdicts
(issue 14, item 7).

Each example runs at tiny budgets (MIP time limits of about a second). Hypothesis' deadline is a
generous hang guard, not a performance assertion: an example that does not return within it fails.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from certifier.errors import FormatError, ShapeError
from certifier.geometry import Shape, box_from_half_width, free_space_regions
from scripts.cli import main

#: Hang guard per example (milliseconds); examples take well under a second to a few seconds.
DEADLINE_MS = 120_000
FAST = settings(derandomize=True, database=None, deadline=DEADLINE_MS, max_examples=40,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
CLI = settings(FAST, max_examples=6)

coordinate = st.one_of(
    st.floats(-0.06, 0.06, allow_nan=False),
    st.sampled_from([0.0, 1e-12, -1e-12, 0.03, -0.03, 5.0, -5.0, 1e-7]),
)
vertex = st.tuples(coordinate, coordinate)
#: Random vertex lists, degenerate ones included: repeated and collinear points, slivers, tiny and
#: huge polygons, self-intersections.
polygons = st.one_of(
    st.lists(vertex, min_size=0, max_size=9),
    st.lists(vertex, min_size=3, max_size=6).map(lambda v: v + v[:1]),  # a repeated vertex
    st.floats(1e-9, 10.0).map(lambda s: [(0, 0), (s, 0), (2 * s, 0)]),  # collinear
    st.floats(1e-9, 10.0).map(lambda s: [(-s, -s), (s, -s), (s, s), (-s, s)]),  # any size
)


@FAST
@given(polygons)
def test_any_polygon_is_a_shape_or_a_shape_error(vertices):
    """A vertex list is either a valid shape (whose free space is built or refused with ShapeError)
    or refused with ShapeError naming the problem: never another exception."""
    try:
        shape = Shape.from_polygon(vertices, name="fuzz")
    except ShapeError as exc:
        assert str(exc).startswith("fuzz")
        return
    assert shape.area > 0 and math.hypot(*shape.centroid) < 1e-9
    try:
        regions = free_space_regions(shape, box_from_half_width(0.15))
    except ShapeError as exc:
        assert "covers the whole workspace" in str(exc)
        return
    assert regions


def _cli(argv: list[str]) -> int:
    """Run the CLI in-process: an argparse error is exit status 2; any exception fails the test."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


@pytest.fixture(scope="module")
def cert_file(tmp_path_factory):
    from helpers_certificates import square_certificate

    path = tmp_path_factory.mktemp("fuzz") / "square.json"
    square_certificate().to_json(path)
    return path


flag_number = st.one_of(st.integers(-3, 12).map(str),
                        st.sampled_from(["0", "-1", "nan", "inf", "1e9", "0.5"]))


@CLI
@given(box=st.sampled_from(["0.15", "0", "-1", "nan", "inf", "0.04", "1e-9", "2"]),
       size=st.integers(-2, 6),
       shape=st.sampled_from(["square", "triangle", "random:3", "nosuch", "random:1:200"]))
def test_shape_info_arguments(box, size, shape, capsys):
    rc = _cli(["shape-info", shape, "--box", box, "--max-size", str(size), "--json"])
    assert rc in (0, 2)
    err = capsys.readouterr().err
    assert "Traceback" not in err and (rc == 0 or "error" in err)


@CLI
@given(wedge=flag_number, rerun=st.booleans(), tamper=st.sampled_from([None, "n_fingers", "initial_set"]))
def test_verify_arguments(wedge, rerun, tamper, cert_file, tmp_path_factory, capsys):
    """``verify``: only a genuine certificate passes; a tampered one or bad flags exit 2."""
    path = cert_file
    if tamper is not None:
        doc = json.loads(cert_file.read_text())
        doc["payload"][tamper] = 3 if tamper == "n_fingers" else None
        path = tmp_path_factory.mktemp("tampered") / "t.json"
        path.write_text(json.dumps(doc))
    argv = ["verify", str(path), "--wedge-poses", wedge] + ([] if rerun else ["--no-rerun"])
    rc = _cli(argv)
    assert rc in (0, 2)
    if tamper is not None:
        assert rc == 2
    capsys.readouterr()


@CLI
@given(fingers=flag_number, slices=st.sampled_from(["3", "5", "4", "0", "-1"]),
       radius=st.sampled_from(["0", "0.005", "-0.001", "nan"]),
       shape=st.sampled_from(["square", "triangle", "T"]))
def test_cage_arguments(fingers, slices, radius, shape, tmp_path_factory, capsys):
    out = tmp_path_factory.mktemp("cage") / "cage.json"
    rc = _cli(["cage", shape, "--fingers", fingers, "--slices", slices, "--finger-radius", radius,
               "--time-limit", "1", "--no-verify", "--out", str(out)])
    assert rc in (0, 2, 3)
    err = capsys.readouterr().err
    assert "Traceback" not in err


@settings(CLI, max_examples=3)
@given(fingers=st.sampled_from(["4", "3", "100", "0"]), steps=st.sampled_from(["1", "2", "0"]),
       theta0=st.sampled_from(["5", "0", "-3", "200"]), refinements=st.sampled_from(["0", "-1"]))
def test_certify_never_labels_an_unverified_plan(fingers, steps, theta0, refinements, tmp_path_factory,
                                                  capsys):
    """Whatever ``certify`` writes: exit 0 only with a certificate whose three verdicts are CERTIFIED."""
    from certifier.certificate import Certificate

    out = tmp_path_factory.mktemp("certify") / "plan.json"
    rc = _cli(["certify", "square", "--fingers", fingers, "--steps", steps, "--theta0", theta0,
               "--refinements", refinements, "--time-limit", "1", "--out", str(out)])
    assert rc in (0, 2)
    capsys.readouterr()
    if out.exists():
        loose = Certificate.from_json(out, require_certified=False)
        verdicts = {v["verdict"] for v in loose.verdicts.values()}
        if rc == 0:
            assert loose.is_certified and verdicts == {"CERTIFIED"}
        if verdicts != {"CERTIFIED"}:
            with pytest.raises(FormatError):
                Certificate.from_json(out)
    else:
        assert rc == 2


@pytest.fixture(scope="module")
def env():
    import gymnasium as gym

    import grasp_env  # noqa: F401  (registers the ids)

    e = gym.make("grasp_env/SensorlessGrasp-v0", shape="square", episode_steps=12)
    yield e
    e.close()


extreme = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                    st.sampled_from([0.0, 1.0, -1.0, 1e9, -1e9, 1e-30, 3.4e38]))


@settings(FAST, max_examples=25)
@given(seed=st.integers(0, 2**16), actions=st.lists(st.lists(extreme, min_size=8, max_size=8), min_size=1,
                                                    max_size=12),
       bad_shape=st.booleans())
def test_env_actions(env, seed, actions, bad_shape):
    """Any action array: a finite observation and reward, or a ValueError naming the problem."""
    obs, _ = env.reset(seed=seed)
    assert np.all(np.isfinite(obs))
    for a in actions:
        arr = np.asarray(a, dtype=np.float32).reshape(4, 2)
        if bad_shape:
            arr = arr[:3]
        try:
            obs, reward, terminated, truncated, info = env.step(arr)
        except ValueError as exc:
            assert "NaN" in str(exc) or "shape" in str(exc)
            assert bad_shape or not np.all(np.isfinite(arr))
            return
        assert np.all(np.isfinite(obs)) and math.isfinite(float(reward))
        if terminated or truncated:
            return

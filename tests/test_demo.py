"""``certgrasp demo`` end to end at a tiny size, on a verifier-certified hand-made square plan."""

from __future__ import annotations

import io
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers_certificates import square_certificate
from PIL import Image

from agents.demo import BASELINE, EXPERT, DemoConfig, run_demo
from certifier.certificate import Certificate
from scripts.cli import main

EPISODES = 3
FILES = ("certificate.json", "plan.png", "cspace.png", "funnel.png", "errors.png", "rollouts.gif",
         "results.json")


def table_rows(text: str) -> list[str]:
    """The method rows of the printed table (name, then k/n successes)."""
    return [line for line in text.splitlines() if re.match(rf"^({EXPERT}|{BASELINE})\s+\d+/\d+", line)]


@pytest.fixture(scope="module")
def cert_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cert") / "square4.json"
    square_certificate().to_json(path)
    return path


@pytest.fixture(scope="module")
def demo_run(cert_file, tmp_path_factory):
    """One CLI run: (exit status, stdout, output directory)."""
    out = tmp_path_factory.mktemp("demo")
    capture = pytest.MonkeyPatch()
    buf = io.StringIO()
    capture.setattr(sys, "stdout", buf)
    try:
        rc = main(["demo", "--shape", "square", "--fingers", "4", "--certificate", str(cert_file),
                   "--episodes", str(EPISODES), "--animated", "2", "--seed", "1", "--out", str(out),
                   "--quiet"])
    finally:
        capture.undo()
    return rc, buf.getvalue(), out


def test_demo_writes_every_file_and_a_table(demo_run):
    rc, text, out = demo_run
    assert rc == 0
    for name in FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert "invariance CERTIFIED, convergence CERTIFIED, observability CERTIFIED" in text
    assert [r.split()[0] for r in table_rows(text)] == [EXPERT, BASELINE]


def test_table_numbers_are_the_ones_computed_in_the_run(demo_run, cert_file):
    _, text, out = demo_run
    res = json.loads((out / "results.json").read_text())
    assert res["episodes"] == EPISODES and res["certificate_digest"] == square_certificate().digest()
    rows = table_rows(text)
    assert len(rows) == 2
    for line in rows:
        name, frac = line.split()[:2]
        k, n = (int(v) for v in frac.split("/"))
        m = res["methods"][name]
        assert (k, n) == (m["successes"], EPISODES)
        assert f"{m['l1_median'] * 1e3:.2f} mm" in line
    # the written certificate is the one used, and it still loads as certified
    assert Certificate.from_json(out / "certificate.json").digest() == square_certificate().digest()


def test_animation_overlays_two_panels_and_moves(demo_run):
    _, _, out = demo_run
    gif = Image.open(out / "rollouts.gif")
    assert gif.n_frames > 5
    gif.seek(0)
    first = np.asarray(gif.convert("RGB"), dtype=int)
    gif.seek(gif.n_frames - 1)
    last = np.asarray(gif.convert("RGB"), dtype=int)
    assert first.shape[1] > 1.8 * first.shape[0]      # two panels side by side
    assert np.abs(first - last).sum() > 0             # something moved


def test_results_are_computed_not_stored(cert_file):
    """Another seed draws other initial poses; the certified plan succeeds from each of them."""
    cfg = DemoConfig(n_fingers=4, episodes=2, seed=7, animated_rollouts=0, certificate=str(cert_file))
    res = run_demo(square_certificate().shape, cfg, out_dir=None, progress=False, log=lambda _: None)
    other = run_demo(square_certificate().shape, DemoConfig(**{**cfg.__dict__, "seed": 8}), out_dir=None,
                     progress=False, log=lambda _: None)
    assert not np.allclose(res.initial_poses, other.initial_poses)
    for r in (res, other):
        assert all(r.certificate.initial_set.contains(p) for p in r.initial_poses)
        assert np.array_equal(r.initial_poses, np.array([x.initial_pose for x in r.rollouts[BASELINE]]))
        s = r.summaries[EXPERT]
        assert s.successes == sum(x.success for x in r.rollouts[EXPERT]) == 2


def test_docs_links_and_pictures_exist():
    """Every relative link and picture of the README and the docs points at a file."""
    root = Path(__file__).resolve().parents[1]
    docs = root / "docs"
    pages = [root / "README.md", *sorted(docs.glob("*.md"))]
    for page in pages:
        for target in re.findall(r"\]\(([^)#\s]+)\)", page.read_text()):
            if "://" not in target:
                assert (page.parent / target).is_file(), f"{page.name}: broken link {target}"
    for img in (p for p in (docs / "img").rglob("*") if p.is_file()):
        assert img.stat().st_size < 1_000_000, f"{img.name} is larger than 1 MB"


@pytest.mark.slow
def test_shape_without_shipped_certificate_is_certified_then_cached(tmp_path, monkeypatch, capsys):
    """A custom polygon: the first run certifies (MIP -> verifier) and caches, the second reuses the cache."""
    from certifier.geometry import Shape

    monkeypatch.setenv("CERTGRASP_CACHE", str(tmp_path / "cache"))
    shape_file = tmp_path / "box7x5.json"
    Shape.from_polygon([[0, 0], [0.07, 0], [0.07, 0.05], [0, 0.05]], name="box7x5").to_json(shape_file)
    argv = ["demo", "--shape", str(shape_file), "--fingers", "4", "--episodes", "2", "--animated", "0",
            "--quiet", "--out", str(tmp_path / "out")]
    assert main(argv) == 0
    first = capsys.readouterr().out
    assert "certified in this run" in first and "invariance CERTIFIED" in first
    assert main(argv) == 0
    assert "cached certificate" in capsys.readouterr().out
    assert len(list((tmp_path / "cache").glob("*.json"))) == 1


def test_cspace_helpers_tell_an_enclosed_component_from_an_open_one():
    from certifier.plotting_extra import (
        angular_order,
        component_view,
        disk_c_obstacles,
        free_component_at,
        loop_overlaps,
    )

    cert = square_certificate()
    for scale, enclosed in ((1.0, True), (3.0, False)):
        fingers = np.asarray(cert.waypoints[0]) * scale
        obstacles = disk_c_obstacles(cert.shape, fingers, 0.0, cert.finger_radius)
        overlaps = loop_overlaps(obstacles, angular_order(fingers))
        comp = free_component_at(obstacles, 0.15)
        assert comp is not None and comp.area > 0
        assert (component_view(comp, 0.15) is not None) is enclosed
        assert all(not ov.is_empty for ov in overlaps) is enclosed


def test_animation_frames_cover_every_stride_and_hold_the_end():
    from agents.animation import AnimationStyle, frame_indices

    assert frame_indices(10, AnimationStyle(stride=3, hold_frames=2)) == [0, 3, 6, 9, 9, 9]
    assert frame_indices(9, AnimationStyle(stride=4, hold_frames=0)) == [0, 4, 8]

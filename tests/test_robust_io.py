"""Robust files and shapes (issue 14, item 6): atomic writes, a corrupt evaluation cache entry is
recomputed, off-centre shapes are recentred with the offset reported, overlapping parts count once
in the moment of inertia."""

from __future__ import annotations

import json
import math
import threading

import numpy as np
import pytest
from fake_certificates import square_pinwheel

from certifier.geometry import Shape, get_shape
from certifier.jsonio import atomic_open, atomic_write, atomic_write_csv


def test_atomic_write_replaces_whole_files_and_cleans_up(tmp_path):
    path = tmp_path / "f.json"
    atomic_write(path, "old")
    with pytest.raises(RuntimeError), atomic_open(path) as fh:
        fh.write("half a fi")
        raise RuntimeError("the writer dies mid-file")
    assert path.read_text() == "old"  # the old file is intact
    assert [p.name for p in tmp_path.iterdir()] == ["f.json"]  # no temporary file left behind
    atomic_write(path, b"new")
    assert path.read_bytes() == b"new"


def test_concurrent_readers_never_see_a_partial_file(tmp_path):
    """A reader racing a writer sees one complete document or the other, never a prefix."""
    path = tmp_path / "cert.json"
    docs = [json.dumps({"k": k, "pad": "x" * 200_000}) for k in range(2)]
    atomic_write(path, docs[0])
    stop, bad = threading.Event(), []

    def read() -> None:
        while not stop.is_set():
            text = path.read_text()
            if text not in docs:
                bad.append(len(text))

    reader = threading.Thread(target=read)
    reader.start()
    for k in range(200):
        atomic_write(path, docs[k % 2])
    stop.set()
    reader.join()
    assert bad == []


def test_certificate_and_shape_writers_are_atomic(tmp_path, monkeypatch):
    """Certificate.to_json and Shape.to_json go through the atomic writer (a failed write keeps the file)."""
    import certifier.jsonio as jsonio

    shape = get_shape("T")
    path = tmp_path / "t.json"
    shape.to_json(path)
    before = path.read_text()

    def failing_fsync(fd: int) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(jsonio.os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="disk full"):
        get_shape("square").to_json(path)
    assert path.read_text() == before and len(list(tmp_path.iterdir())) == 1


def test_csv_and_figure_writers_are_atomic(tmp_path, monkeypatch):
    """CSV tables and figures go through the atomic writer: a failed write keeps the old file, a new
    file lands in a directory created on the way, and no temporary file is left behind."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import certifier.jsonio as jsonio
    from certifier.plotting import save

    table = tmp_path / "deep" / "rows.csv"
    atomic_write_csv(table, [{"a": 1, "b": 2}, {"a": 3, "b": 4}])
    assert table.read_text().splitlines() == ["a,b", "1,2", "3,4"]
    atomic_write_csv(table, [{"a": 5, "b": 6, "c": 7}], ["a", "b"], extrasaction="ignore")
    assert table.read_text().splitlines() == ["a,b", "5,6"]
    with pytest.raises(ValueError, match="no rows"):
        atomic_write_csv(tmp_path / "empty.csv", [])
    figure = tmp_path / "fig.png"
    save(plt.subplots()[0], figure)
    png = figure.read_bytes()
    assert png.startswith(b"\x89PNG")

    def failing_fsync(fd: int) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(jsonio.os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="disk full"):
        save(plt.subplots()[0], figure)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_csv(table, [{"a": 0, "b": 0}])
    assert figure.read_bytes() == png and table.read_text().splitlines() == ["a,b", "5,6"]
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["deep", "fig.png", "rows.csv"]


def test_corrupt_evaluation_cache_entry_is_recomputed_with_a_warning(tmp_path):
    from agents.evaluate import EvalConfig, evaluate

    cfg = EvalConfig(shapes=("square",), agents=("centroid",), pose_sets=("box2",), episodes=2,
                     certify_episodes=0, episode_steps=40, models_dir=str(tmp_path / "models"),
                     cache_dir=str(tmp_path / "cells"))
    first = evaluate(cfg, progress=False, certificates={"square": square_pinwheel()})
    (cell,) = list((tmp_path / "cells").glob("*.pkl"))
    cell.write_bytes(cell.read_bytes()[: cell.stat().st_size // 2])  # truncated, as by a killed writer
    with pytest.warns(RuntimeWarning, match="unreadable"):
        again = evaluate(cfg, progress=False, certificates={"square": square_pinwheel()})
    assert [r.final_pose.tolist() for r in again.records] == [r.final_pose.tolist() for r in first.records]
    third = evaluate(cfg, progress=False, certificates={"square": square_pinwheel()})  # rewritten: no warning
    assert len(third.records) == len(first.records)


def test_off_centre_shape_is_recentred_and_the_offset_reported(tmp_path, capsys):
    from scripts.common import load_shape

    half, c = 0.03, 0.05
    square = [[c - half, c - half], [c + half, c - half], [c + half, c + half], [c - half, c + half]]
    path = tmp_path / "off.json"
    path.write_text(json.dumps({"name": "off", "parts": [square]}))
    shape = load_shape(str(path))
    assert math.hypot(*shape.centroid) < 1e-12
    assert np.allclose(np.sort(shape.parts[0], axis=0), np.sort(get_shape("square").parts[0], axis=0))
    err = capsys.readouterr().err
    assert "re-centred" in err and "-50" in err
    # the environment's shape and a certificate's shape are the centred one
    assert Shape.from_dict(shape.to_dict()) == shape
    # a centred description keeps its exact coordinates (its digest, and cached certificates, stay valid)
    t = get_shape("T")
    assert Shape.from_json(t.to_json()).parts[0].tobytes() == t.parts[0].tobytes()
    load_shape(str(tmp_path / "off.json"))
    assert "re-centred" in capsys.readouterr().err


def test_overlapping_parts_count_once_in_the_moment_of_inertia():
    from grasp_env.config import EnvConfig
    from grasp_env.physics import GraspScene, polygon_moment

    left = [[-0.03, -0.01], [0.01, -0.01], [0.01, 0.01], [-0.03, 0.01]]
    right = [[-0.01, -0.01], [0.03, -0.01], [0.03, 0.01], [-0.01, 0.01]]
    bar = Shape.from_parts([left, right], name="overlapping bar", allow_overlap=True)
    assert bar.area == pytest.approx(0.0012)
    exact = bar.area * (0.06**2 + 0.02**2) / 12  # a 6 cm x 2 cm bar about its centre
    assert bar.polar_moment_of_area == pytest.approx(exact, rel=1e-12)
    assert sum(polygon_moment(p, 1.0) for p in bar.parts) > 1.05 * exact  # what the parts double count
    config = EnvConfig()
    scene = GraspScene(bar, config, (0.0, 0.0, 0.0), np.array([[0.1, 0.1]]))
    assert scene.body.moment == pytest.approx(config.object_mass / bar.area * exact, rel=1e-9)

"""Demonstrations: record a Minari dataset, load it, replay the stored actions from the stored seeds."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers_certificates import square_certificate

from agents.datasets import (
    dataset_root,
    episode_metadata,
    load_dataset,
    load_demos,
    record_demos,
    replay_episode,
)
from certifier.certificate import Certificate

DATASET = "certgrasp/square/test-v0"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("minari")
    cert = square_certificate()
    path = root / "square.json"
    cert.to_json(path)
    record_demos(path, DATASET, episodes=4, seed=7, root=root)
    return root, cert


def test_round_trip_replays_the_same_observations(recorded):
    root, cert = recorded
    ds = load_dataset(DATASET, root)
    metas = episode_metadata(ds)
    assert ds.total_episodes == 4 and len(metas) == 4
    with dataset_root(root):
        env = ds.recover_environment()
    assert env.spec.id == "grasp_env/SensorlessGrasp-v0"
    for k, (ep, meta) in enumerate(zip(ds.iterate_episodes(), metas, strict=True)):
        assert int(meta["seed"]) == 7 + k
        assert str(meta["certificate_sha256"]) == cert.digest()
        assert bool(meta["success"]) and cert.initial_set.contains(meta["initial_pose"])
        np.testing.assert_array_equal(np.asarray(meta["options"]["initial_pose"]), meta["initial_pose"])
        np.testing.assert_array_equal(replay_episode(ds, ep, meta, env), ep.observations)


def test_bc_arrays(recorded):
    root, _ = recorded
    arr = load_demos(DATASET, root)
    n = len(arr.observations)
    assert arr.observations.shape == (n, 9) and arr.actions.shape == (n, 4, 2)
    assert arr.next_observations.shape == (n, 9) and arr.episode_ids.shape == (n,)
    assert set(arr.episode_ids.tolist()) == {0, 1, 2, 3}
    assert arr.terminals.sum() == 4  # every expert episode ends in success
    np.testing.assert_array_equal(
        arr.observations[1:][arr.episode_ids[1:] == arr.episode_ids[:-1]],
        arr.next_observations[:-1][arr.episode_ids[1:] == arr.episode_ids[:-1]],
    )
    assert np.all(np.abs(arr.actions) <= 1.0)


def test_demos_command(tmp_path, capsys):
    from scripts.cli import main

    args = [
        "demos",
        "--shape",
        "square",
        "--episodes",
        "2",
        "--out",
        "certgrasp/square/cli-v0",
        "--root",
        str(tmp_path),
    ]
    assert main(args) == 0
    assert "2 episodes" in capsys.readouterr().out
    assert main(args) == 2  # the id exists: a clear error, not an overwrite
    assert "already exists" in capsys.readouterr().err


def test_dataset_is_self_contained_and_documented(recorded):
    """No file path in the dataset; author, code_permalink, eval_env, infos and the time limit are stored."""
    root, cert = recorded
    (root / "square.json").unlink(missing_ok=True)  # the certificate file the dataset was recorded from
    meta_path = next(root.rglob("metadata.json"))
    text = meta_path.read_text()
    assert str(root) not in text and "square.json" not in text
    meta = json.loads(text)
    assert meta["author"] and "certgrasp" in meta["code_permalink"]
    for key in ("env_spec", "eval_env_spec"):
        spec = json.loads(meta[key])
        assert spec["max_episode_steps"] == spec["kwargs"].get("episode_steps", 200)
        assert Certificate.from_json(spec["kwargs"]["certificate"]).digest() == cert.digest()
    ds = load_dataset(DATASET, root)
    ep = next(ds.iterate_episodes())
    assert len(ep.infos["object_pose"]) == len(ep.observations)
    assert bool(ep.infos["is_success"][-1])


def test_recover_environment_from_another_checkout(recorded, tmp_path):
    """A fresh process elsewhere (no certificate file, another working directory) replays an episode."""
    root, _ = recorded
    (root / "square.json").unlink(missing_ok=True)
    script = (
        "import minari, numpy as np\n"
        f"ds = minari.load_dataset({DATASET!r})\n"
        "meta = next(iter(ds.storage.get_episode_metadata([0])))\n"
        "ep = next(ds.iterate_episodes([0]))\n"
        "for env in (ds.recover_environment(), ds.recover_environment(eval_env=True)):\n"
        "    opts = {k: np.asarray(v).tolist() for k, v in meta['options'].items()}\n"
        "    obs = [env.reset(seed=int(meta['seed']), options=opts)[0]]\n"
        "    obs += [env.step(a)[0] for a in ep.actions]\n"
        "    assert np.array_equal(np.stack(obs), ep.observations)\n"
        "print('replayed', len(ep.actions))\n"
    )
    env = {**os.environ, "MINARI_DATASETS_PATH": str(root)}
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("replayed")


def test_recording_is_atomic_and_never_overwrites(recorded, monkeypatch):
    """The dataset is written under a staging root and moved in by one rename: after a recording
    nothing is left behind, an existing id is refused untouched, and a failure mid-write leaves no
    dataset under the final id."""
    import minari

    root, cert = recorded
    assert not [p for p in root.iterdir() if p.name.startswith(".staging-")]
    before = sorted(p.name for p in (root / DATASET).rglob("*"))
    with pytest.raises(FileExistsError, match="already exists"):
        record_demos(cert, DATASET, episodes=1, seed=0, root=root)
    assert sorted(p.name for p in (root / DATASET).rglob("*")) == before

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(minari, "create_dataset_from_buffers", fail)
    with pytest.raises(OSError, match="disk full"):
        record_demos(cert, "certgrasp/square/failed-v0", episodes=1, seed=0, root=root)
    assert not (root / "certgrasp/square/failed-v0").exists()
    assert not [p for p in root.iterdir() if p.name.startswith(".staging-")]

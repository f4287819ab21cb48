"""The oracle benchmark script: its state helpers and a tiny end-to-end run (no timing assertions)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from agents.plan_library import get_plan
from certifier.verify import finger_clearances
from scripts.bench import oracle as bench_oracle


def test_separated_pushes_sunken_fingers_out():
    cert = get_plan("square")
    pose = np.zeros(3)
    sunk = np.array(cert.waypoints[-1], dtype=float)  # the goal hand touches the object
    sunk[0] -= 2e-4 * sunk[0] / np.linalg.norm(sunk[0])  # and one finger sinks in by about 0.2 mm
    assert finger_clearances(cert.shape, sunk, cert.finger_radius, pose).min() < 0
    out = bench_oracle.separated(cert.shape, pose, sunk, cert.finger_radius)
    assert out is not None
    assert finger_clearances(cert.shape, out, cert.finger_radius, pose).min() > bench_oracle.SAMPLE_CLEARANCE
    assert np.abs(out - sunk).max() < 1e-3
    far = sunk * 1.5  # nothing to do
    np.testing.assert_array_equal(bench_oracle.separated(cert.shape, pose, far, cert.finger_radius), far)
    inside = sunk.copy()
    inside[1] = pose[:2]  # a finger centre inside the object
    assert bench_oracle.separated(cert.shape, pose, inside, cert.finger_radius) is None


def test_motions_are_seeded_and_leave_the_trajectory():
    from agents.plan_library import expert_env
    from grasp_env.oracle import CertifierOracle

    timer = bench_oracle.TimedOracle(CertifierOracle())
    env, expert = expert_env("square", plan="mip", reward_mode="certificate", reward_oracle=timer)
    a = bench_oracle.run_episode(env, expert, timer, "agent", 3)
    b = bench_oracle.run_episode(env, expert, timer, "agent", 3)
    np.testing.assert_array_equal(np.stack(a.fingers), np.stack(b.fingers))
    assert len(a.cpu) == len(a.actions) == len(a.terms)
    assert not any(t["certificate_path"] for t in a.terms[2:])
    cert_ep = bench_oracle.run_episode(env, expert, timer, "certified", 0)
    assert all(t["certificate_path"] for t in cert_ep.terms)
    with pytest.raises(ValueError, match="unknown motion"):
        bench_oracle.motion_actions("wobble", expert, None, 4, np.random.default_rng(0), np.zeros((4, 2)))


def test_tiny_run_writes_tables(tmp_path, capsys):
    argv = [
        "--shapes",
        "square",
        "--episodes",
        "1",
        "--repeats",
        "1",
        "--agree-states",
        "2",
        "--plans",
        "mip",
        "largest",
        "--out",
        str(tmp_path),
    ]
    assert bench_oracle.main(argv) == 0  # exit status 1 would mean an optimistic disagreement
    with open(tmp_path / "timing.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["plan"], r["motion"]) for r in rows] == [
        (p, m) for p in ("mip", "largest") for m in bench_oracle.MOTIONS
    ]
    assert all(float(r["oracle_cpu_median_ms"]) > 0 and float(r["physics_cpu_median_ms"]) > 0 for r in rows)
    text = (tmp_path / "bench_oracle.md").read_text()
    assert "optimistic (caged but REFUTED): 0" in text
    assert "| square | mip | agent |" in text and "| square | largest | certified |" in text
    assert text in capsys.readouterr().out
    with pytest.raises(SystemExit):
        bench_oracle.main(["--shapes", "nonexistent"])


@pytest.mark.slow
def test_ppo_throughput_times_both_rewards():
    """The PPO throughput helper (``--ppo-steps``) trains with the certificate and the sparse reward."""
    row = bench_oracle.ppo_throughput("square", "mip", 64, 0)
    assert row["certificate_env_steps"] >= 64 and row["sparse_env_steps"] >= 64  # at least one rollout
    assert row["certificate_cpu_s"] > 0 and row["sparse_cpu_s"] > 0
    assert row["hours_per_1M_cpu"] == pytest.approx(1e6 / row["certificate_steps_per_cpu_s"] / 3600)


def test_baseline_revision_is_timed_on_the_same_states(tmp_path):
    """``--baseline REV`` loads the cage check of a git revision and times it beside the current one."""
    import shutil
    import subprocess

    root = bench_oracle.Path(bench_oracle.__file__).resolve().parents[2]
    if shutil.which("git") is None or subprocess.run(
        ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True
    ).returncode:
        pytest.skip("not a git checkout")
    argv = ["--shapes", "T", "--episodes", "1", "--repeats", "1", "--agree-states", "0"]
    argv += ["--out", str(tmp_path)]
    assert bench_oracle.main([*argv, "--baseline", "HEAD"]) == 0
    with open(tmp_path / "baseline.csv") as fh:
        rows = list(csv.DictReader(fh))
    motions = {r["motion"] for r in rows}
    assert motions <= set(bench_oracle.MOTIONS) and "random" in motions
    for r in rows:
        assert float(r["baseline_cpu_median_ms"]) > 0 and float(r["now_cpu_median_ms"]) > 0
        assert 0 <= int(r["baseline_caged"]) <= int(r["states"])
        assert 0 <= int(r["now_caged"]) <= int(r["states"])
        assert int(r["flags_differ"]) == 0  # the same code
    text = (tmp_path / "bench_oracle.md").read_text()
    assert "baseline: `grasp_env/cage_check.py` at `HEAD`" in text and "Load average" in text
    module = bench_oracle.load_revision_module("HEAD")
    assert hasattr(module, "BandCage")
    with pytest.raises(SystemExit):
        bench_oracle.main([*argv, "--baseline", "no-such-revision"])


def test_baseline_rows_count_the_states_whose_flags_differ():
    """A baseline that never proves a cage differs from the current check on every state it proves."""
    import types

    from agents.plan_library import expert_env
    from grasp_env.cage_check import CageSignal
    from grasp_env.oracle import CertifierOracle

    class NeverCaged:
        def __init__(self, shape, radius):
            pass

        def check(self, pose, fingers):
            return CageSignal(False, "never", 0.0, 0, 0)

    timer = bench_oracle.TimedOracle(CertifierOracle())
    env, expert = expert_env("square", reward_mode="certificate", reward_oracle=timer)
    episodes = {m: [] for m in bench_oracle.MOTIONS}
    episodes["perturbed"] = [bench_oracle.run_episode(env, expert, timer, "perturbed", 0)]
    rows = bench_oracle.baseline_rows(
        "square", "mip", expert.certificate, episodes, types.SimpleNamespace(BandCage=NeverCaged), 1
    )
    assert [r["motion"] for r in rows] == ["perturbed"]
    assert rows[0]["baseline_caged"] == 0 and rows[0]["now_caged"] >= 1
    assert rows[0]["flags_differ"] == rows[0]["now_caged"]

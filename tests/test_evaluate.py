"""The evaluation harness end to end on a tiny budget, and its helpers on hand-made inputs."""

import csv
from dataclasses import replace

import numpy as np
import pytest
from fake_certificates import square_pinwheel

from agents.evaluate import (
    POSE_SETS,
    EvalConfig,
    _cell_inputs,
    _cell_key,
    cage_outcome,
    cage_unproven,
    cage_violation,
    evaluate,
    load_certificate,
    markdown_table,
    pose_set_named,
    run_episode,
    theta_half_width,
    write_outputs,
)
from agents.zoo import parse_ppo_name
from certifier.pose_set import PoseBox


def test_cage_violation_definition():
    assert cage_violation(None) is None and cage_unproven(None) is None
    # oracle flags (booleans): False is "not proven", never an escape
    assert cage_outcome([False, False]) == "unproven"  # never proven caged
    assert cage_outcome([False, True, True]) == "kept"  # caged once reached, and kept
    assert cage_violation([True, True, False, True]) is False and cage_unproven([True, True, False, True])
    # cage states: only a proven escape after a cage is a violation
    assert cage_outcome(["caged", "unproven", "caged"]) == "unproven"
    assert cage_violation(["caged", "unproven", "escaped"]) is True
    assert cage_outcome(["escaped", "caged", "caged"]) == "kept"  # before the cage: not a lost cage
    assert cage_outcome(["unproven", "escaped"]) == "violated"  # never caged, escape proven
    with pytest.raises(ValueError, match="unknown cage states"):
        cage_outcome(["caged", "maybe"])


class _Offset:
    """The expert with its action shifted: fingers off the certificate by micrometres (like BC's)."""

    def __init__(self, agent, shift):
        self.agent, self.shift = agent, shift

    def reset(self, seed):
        self.agent.reset(seed)

    def act(self, obs):
        return np.clip(self.agent.act(obs) + self.shift, -1.0, 1.0)


def test_off_certificate_grasp_is_not_a_cage_violation():
    """Issue #15: on the rectangle's largest plan the band check cannot prove the final squeeze off the
    certificate; the verifier does, so an episode a hair off the certified path is not "violated"."""
    from agents.zoo import build_agent
    from grasp_env.oracle import CertifierOracle

    cfg = EvalConfig(shapes=("rectangle",), agents=("expert",), pose_sets=("certified",), episodes=1)
    cert = load_certificate("rectangle", None, cfg.plan)
    inputs = _cell_inputs(cfg, "rectangle", "certified", cert)
    agent = _Offset(build_agent("expert", inputs.ctx), 0.02)
    env, oracle = inputs.envs["certificate"], CertifierOracle()
    runs = {
        resolve: run_episode(env, agent, inputs.seeds[0], inputs.poses[0], oracle, cert, 5, resolve)
        for resolve in (False, True)
    }
    info, fingers, flags, _ = runs[True]
    assert info["is_success"] and not oracle._in_force  # succeeded, off the certificate
    assert "unproven" in runs[False][2]  # the oracle alone proves no cage at some step
    assert set(flags) == {"caged"}  # the verifier certifies those states
    assert cage_violation(flags) is False and cage_unproven(flags) is False
    assert cage_unproven(runs[False][2]) is True and cage_violation(runs[False][2]) is False


def test_pose_sets_and_names():
    cert = square_pinwheel()
    assert pose_set_named("certified", cert) is cert.initial_set
    b = pose_set_named("box1.5", cert)
    assert isinstance(b, PoseBox) and b.half_widths == pytest.approx((0.003, 0.003, 0.045))
    b5 = pose_set_named("box5", cert)
    assert isinstance(b5, PoseBox) and b5.half_widths == pytest.approx((0.01, 0.01, 0.15))
    every = pose_set_named("all-orientations", cert)
    assert every.half_widths == pytest.approx((0.002, 0.002, np.pi)) and every.center == (0.0, 0.0, 0.0)
    assert theta_half_width(every) == pytest.approx(np.pi)
    assert POSE_SETS == ("certified", "box2", "box5", "all-orientations")
    for bad, fragment in (("ball", "unknown pose set"), ("boxx", "not a number"), ("box0", "positive"),
                          ("box-2", "positive")):
        with pytest.raises(ValueError, match=fragment):
            pose_set_named(bad, cert)
    assert parse_ppo_name("ppo-certificate-h4") == ("certificate", 4)
    with pytest.raises(ValueError):
        parse_ppo_name("ppo-shaped")


def test_harness_end_to_end(tmp_path):
    cfg = EvalConfig(
        shapes=("square",),
        agents=("expert", "centroid", "random", "bc"),
        pose_sets=("certified", "box2"),
        episodes=3,
        certify_episodes=1,
        episode_steps=60,
        models_dir=str(tmp_path / "models"),
        cache_dir=str(tmp_path / "cells"),
    )
    res = evaluate(cfg, progress=False, certificates={"square": square_pinwheel()})
    assert len(res.summaries) == 6 and len(res.records) == 18
    assert {s["agent"] for s in res.skipped} == {"bc"}  # no trained model: reported, not faked
    # every agent saw the same initial poses in a cell
    for ps in cfg.pose_sets:
        poses = [
            np.array([r.initial_pose for r in res.records if r.agent == a and r.pose_set == ps])
            for a in ("expert", "centroid", "random")
        ]
        assert np.array_equal(poses[0], poses[1]) and np.array_equal(poses[0], poses[2])
    expert = [r for r in res.records if r.agent == "expert"]
    assert all(r.tracking < 1e-4 for r in expert)  # the expert follows the reference
    assert all(r.certified is not None for r in res.records[:1])
    paths = write_outputs(res, cfg, tmp_path / "out")
    for key in ("episodes", "summary", "table", "success_plot", "l1_square", "overlay_square"):
        assert paths[key].is_file() and paths[key].stat().st_size > 0
    rows = list(csv.DictReader(open(paths["summary"])))
    assert len(rows) == 6 and float(rows[0]["success_lo"]) <= float(rows[0]["success_rate"])
    assert "Not evaluated" in paths["table"].read_text()
    # a second run reuses the stored cells and reproduces the numbers exactly
    again = evaluate(cfg, progress=False, certificates={"square": square_pinwheel()})
    assert [s["l1_median"] for s in again.summaries] == [s["l1_median"] for s in res.summaries]
    fresh = evaluate(
        replace(cfg, cache_dir=None, agents=("centroid",)),
        progress=False,
        certificates={"square": square_pinwheel()},
    )
    assert [r.final_pose.tolist() for r in fresh.records] == [
        r.final_pose.tolist() for r in res.records if r.agent == "centroid"
    ]


def test_markdown_table_formats_a_row():
    s = {
        "agent": "a",
        "shape": "T",
        "pose_set": "certified",
        "episodes": 10,
        "success_rate": 0.8,
        "success_lo": 0.49,
        "success_hi": 0.94,
        "l1_median": 0.0012,
        "l1_p90": 0.003,
        "cage_violation_rate": float("nan"),
        "certified_share": 0.5,
        "certified_checked": 2,
        "tracking_mean": 0.001,
        "length_mean": 50.0,
        "inference_ms_per_step": 0.1,
    }
    row = markdown_table([s]).splitlines()[2]
    assert "80% [49, 94]" in row and "1.20" in row and "| – |" in row and "50% (2)" in row
    assert "| – / – | – |" in row  # a summary of an older run without penetration columns
    assert "| – | – | 50% (2) |" in row  # no cage check run; an older run without the unproven column
    s.update(cage_violation_rate=0.0, cage_unproven_rate=0.25)
    assert "| 0% | 25% | 50% (2) |" in markdown_table([s]).splitlines()[2]
    s.update(penetration_p90=0.0004, penetration_max=0.00051, crushed_rate=0.1)
    row = markdown_table([s]).splitlines()[2]
    assert "| 0.40 / 0.51 | 10% |" in row


def test_paired_comparison_on_hand_made_records():
    from agents.evaluate import paired_comparison
    from agents.metrics import EpisodeRecord

    def rec(agent, seed, l1):
        z = np.zeros(3)
        return EpisodeRecord(agent, "T", "certified", seed, z + seed, z, True, 1,
                            np.zeros((2, 1, 2)), l1, 0.0)

    recs = [rec("expert", 0, 0.001), rec("expert", 1, 0.002), rec("expert", 2, 0.010),
            rec("force_closure", 0, 0.010), rec("force_closure", 1, 0.020), rec("force_closure", 2, 0.005)]
    (row,) = paired_comparison(recs)
    assert row["pairs"] == 3 and row["ratio"] == pytest.approx(5.0)
    assert row["expert_closer_share"] == pytest.approx(2 / 3)


def test_cell_key_distinguishes_the_plans():
    """A cell of one shipped plan is never reused for another: the plan choice and the certificate's
    content hash are part of the cache key, whatever else (poses, seeds, environment) is equal."""
    cfg = EvalConfig(shapes=("square",), episodes=2, cache_dir=None)
    largest, mip = (load_certificate("square", None, plan) for plan in ("largest", "mip"))
    assert largest.digest() != mip.digest()
    inputs = _cell_inputs(cfg, "square", "certified", largest)
    try:
        args = ("expert", "square", "certified")
        rest = (inputs.poses, inputs.seeds, inputs.cert_cfg)

        def key(c, cert):
            return _cell_key(c, *args, cert, *rest)

        assert key(cfg, largest) == key(cfg, largest)  # deterministic
        assert key(cfg, largest) != key(cfg, mip)  # another certificate, same poses and seeds
        assert key(cfg, largest) != key(replace(cfg, plan="mip"), largest)  # another plan label
    finally:
        inputs.close()
    with pytest.raises(ValueError, match="plan must be one of"):
        load_certificate("square", None, "biggest")


def test_models_trained_on_another_certificate_are_skipped(tmp_path):
    """A learned agent runs only with the certificate its train.json names; otherwise it is reported
    as skipped with the reason, and no cell is run or cached for it."""
    import json

    cert = square_pinwheel()
    models = tmp_path / "models"
    short = {"certificate_digest": cert.digest(), "spec": {"episode_steps": 15}}
    for name, meta in (("bc", {"certificate_digest": "0" * 64}), ("dagger", {}), ("ppo-short", short)):
        (models / "square" / name).mkdir(parents=True)
        (models / "square" / name / "train.json").write_text(json.dumps(meta))
    cfg = EvalConfig(shapes=("square",), agents=("expert", "bc", "dagger", "ppo-short"),
                     pose_sets=("certified",), episodes=1, certify_episodes=0, check_cage=False,
                     episode_steps=40, models_dir=str(models), cache_dir=str(tmp_path / "cells"))
    res = evaluate(cfg, progress=False, certificates={"square": cert})
    reasons = {s["agent"]: s["reason"] for s in res.skipped}
    assert set(reasons) == {"bc", "dagger", "ppo-short"} and [s["agent"] for s in res.summaries] == ["expert"]
    assert "trained on another certificate" in reasons["bc"]
    assert "records no certificate" in reasons["dagger"]
    # the observation holds step / episode_steps: a policy trained on 15-step episodes sees other
    # states in 40-step ones, so it is not run there
    assert "trained with 15-step episodes, evaluated with 40" in reasons["ppo-short"]
    assert len(list((tmp_path / "cells").glob("*.pkl"))) == 1  # the expert's cell only


def test_cell_key_hashes_the_verifier_sources():
    """The episode-level oracle runs the independent verifier: its modules are part of every cell's key."""
    from agents.evaluate import _verdict_sources

    names = {(p.parent.name, p.name) for p in _verdict_sources()}
    assert {("verify", "plan.py"), ("verify", "crush.py"), ("certifier", "trajectory.py"),
            ("grasp_env", "env.py")} <= names

"""The Ray backend on a local instance (ray.init(num_cpus=2)): same results as the local pool.

Skipped only when Ray is not installed (``pip install -e ".[ray]"``).
"""

from __future__ import annotations

import executor_tasks as T
import numpy as np
import pytest

from agents import corpus
from agents.library_build import BuildOptions, build_library
from agents.plan_library import PlanSpec, load_checked
from certifier.executor import KILLED, OK, ExecutorConfig, Task, local_ray_options, run_tasks

ray = pytest.importorskip("ray", reason='Ray is not installed (pip install -e ".[ray]")')

#: One real certification that is fast (the square, 4 fingers, 2 steps, ±0.1 rad) and three fast real
#: "not certifiable" answers (3 point fingers cannot hold a polygon in frictionless form closure).
SPEC = PlanSpec(n_steps=2, theta0=0.1, time_limit=60.0, max_refinements=1)
BUILD = ((["square"], BuildOptions(fingers=(4,), spec=SPEC)),
         (["square", "rectangle", "triangle"], BuildOptions(fingers=(3,), spec=SPEC)))


@pytest.fixture(scope="module")
def ray_instance():
    ray.init(**local_ray_options(2))
    yield ray
    ray.shutdown()


def _comparable(root, rec):
    """What must agree between backends: outcome, reason, and the certificate's content (not timings)."""
    out = {"key": rec["key"], "status": rec["status"], "reason": rec["reason"]}
    if rec["status"] == "certified":
        cert = load_checked(root / rec["certificate"])
        out.update(waypoints=np.asarray(cert.waypoints).tolist(), initial_set=cert.initial_set.to_dict(),
                   verdicts={k: v["verdict"] for k, v in cert.verdicts.items()}, goal=list(cert.goal_pose))
    return out


def _build(root, cfg):
    records, ran = [], 0
    for shapes, options in BUILD:
        report = build_library(shapes, root, options, cfg)
        records += report.records
        ran += report.ran
    return records, ran


def test_ray_library_build_gives_the_local_backends_certificates(ray_instance, tmp_path):
    local, ran_local = _build(tmp_path / "local", ExecutorConfig(workers=2, progress=False))
    on_ray, ran_ray = _build(tmp_path / "ray", ExecutorConfig(backend="ray", workers=2, progress=False))
    assert ran_local == ran_ray == 4
    a = [_comparable(tmp_path / "local", r) for r in local]
    assert a == [_comparable(tmp_path / "ray", r) for r in on_ray]
    assert [r["status"] for r in local] == ["certified"] + ["not_certified"] * 3
    names = sorted(p.name for p in (tmp_path / "ray" / "certificates").iterdir())
    assert len(names) == 1
    assert names == sorted(p.name for p in (tmp_path / "local" / "certificates").iterdir())


def test_ray_records_raise_timeout_and_kill_and_a_rerun_does_no_work(ray_instance, tmp_path):
    cfg = ExecutorConfig(backend="ray", workers=2, time_limit=3.0, progress=False)
    one = BuildOptions(fingers=(3,), spec=PlanSpec(n_steps=2))
    report = build_library(["irregular:0..3"], tmp_path, one, cfg, task_fn=T.fake_certify)
    status = {r["shape_spec"]: r["status"] for r in report.records}
    assert status == {"irregular:0": "not_certified", "irregular:1": "error",
                      "irregular:2": "timeout", "irregular:3": "killed"}
    assert len(corpus.load_records(tmp_path)) == 4
    again = build_library(["irregular:0..3"], tmp_path, one, cfg, task_fn=T.fail)
    assert again.ran == 0 and again.skipped == 4


def test_ray_retries_a_killed_worker_once(ray_instance, tmp_path):
    tasks = [Task("once", T.die_once, (str(tmp_path / "marker"),)), Task("always", T.die),
             Task("fine", T.square, (4,))]
    out = {r.key: r for r in run_tasks(tasks, ExecutorConfig(backend="ray", workers=2, progress=False))}
    assert out["once"].status == OK and out["once"].value == "survived" and out["once"].attempts == 2
    assert out["always"].status == KILLED and out["always"].attempts == 2
    assert out["fine"].value == 16

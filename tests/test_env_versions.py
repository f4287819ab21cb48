"""The ``-v0`` / ``-v1`` ids: same tasks, the ``-v1`` physics, and one certified episode the ``-v0``
physics stops with the crush guard (docs/environment.md, "Versions"; docs/bench_fidelity.md)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest

import grasp_env
from agents.plan_library import expert_env
from grasp_env.config import PHYSICS_V0, PHYSICS_V1, EnvConfig
from scripts.bench.fidelity import make_cases, run_case

#: Episode 356 of ``scripts.bench.validate --largest --episodes 2000 --seed 1`` on the T: the -v0
#: physics stops the hand after 2 control steps (the stress validation's shortest failure).
T_CASE = ("T", 356)


def test_every_task_is_registered_at_both_versions_with_only_the_physics_changed() -> None:
    for v0 in [grasp_env.versioned(i, "v0") for i in grasp_env.REGISTERED_IDS]:
        v1 = grasp_env.versioned(v0, "v1")
        assert v0 in grasp_env.REGISTERED_IDS and v1 in grasp_env.REGISTERED_IDS
        old, new = gym.spec(v0).kwargs, gym.spec(v1).kwargs
        assert "substep_growth" not in old  # recorded -v0 specs replay with the same keywords
        assert new == {**old, **PHYSICS_V1.overrides()}
        assert gym.spec(v1).version == 1 and gym.spec(v0).version == 0
    assert grasp_env.LATEST_ENV_ID == "grasp_env/SensorlessGrasp-v1"
    assert EnvConfig().substep_growth == PHYSICS_V0.substep_growth  # direct construction stays -v0


def test_versioned_rejects_unknown_versions_and_ids() -> None:
    with pytest.raises(ValueError, match="unknown environment version"):
        grasp_env.versioned(grasp_env.ENV_ID, "v7")
    with pytest.raises(ValueError, match="version suffix"):
        grasp_env.versioned("grasp_env/SensorlessGrasp", "v1")


@pytest.mark.parametrize("bad", [1.0, 0.5, -2.0, float("inf"), float("nan"), True, "2"])
def test_substep_growth_must_be_none_or_above_one(bad) -> None:
    with pytest.raises(ValueError, match="substep_growth"):
        EnvConfig.from_kwargs(substep_growth=bad)


def test_the_v1_physics_removes_a_crush_guard_stop_of_the_certified_t_plan() -> None:
    (case,) = make_cases([T_CASE], seed=1, pool=2000)
    outcomes = {}
    for version in ("v0", "v1"):
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*is out of date.*")
            env, expert = expert_env("T", env_id=grasp_env.versioned(grasp_env.ENV_ID, version))
        outcomes[version] = run_case(env, expert, case)
        assert env.unwrapped.config.substep_growth == grasp_env.PHYSICS_VERSIONS[version].substep_growth
        env.close()
    assert expert.certificate.initial_set.contains(case.pose)  # a pose the certificate covers
    assert outcomes["v0"]["crushed"] and not outcomes["v0"]["success"]
    assert outcomes["v1"]["success"] and not outcomes["v1"]["crushed"]
    assert outcomes["v1"]["max_penetration_mm"] < 0.4  # below the crush guard's limit

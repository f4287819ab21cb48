"""``grasp_env/SensorlessGraspCertified-v0``, ``expert_env`` and the demo on the shipped largest-set plans
(issue #13 item 6), with ``plan="mip"`` selecting the MIP plans. Only the T's plans are rolled out
here (a few control steps each); the square's every-orientation plan is slower and is covered by the
validation benchmark (``python -m scripts.bench.validate --largest``)."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import grasp_env
from agents.demo import DemoConfig, obtain_certificate, shipped_candidates
from agents.expert import CertifiedExpert
from agents.plan_library import LARGEST_DIR, PLAN_CHOICES, expert_env, get_plan, largest_plan, library_plan
from certifier.geometry import get_shape

ID = grasp_env.LATEST_CERTIFIED_ENV_ID


@pytest.fixture(scope="module")
def t_env():
    env = gym.make(ID)
    yield env
    env.close()


def test_the_certified_id_defaults_to_the_largest_T_plan(t_env):
    cert = t_env.unwrapped.plan_certificate
    assert cert.digest() == largest_plan("T").digest() != get_plan("T").digest()
    physics = grasp_env.PHYSICS_VERSIONS["v1"].overrides()
    assert t_env.spec.kwargs == {"shape": "T", "plan": "largest", **physics}
    json.loads(t_env.spec.to_json())  # Minari stores this
    assert t_env.spec.max_episode_steps == t_env.unwrapped.config.episode_steps


def test_initial_poses_come_from_the_certified_set_and_the_expert_succeeds(t_env):
    cert = t_env.unwrapped.plan_certificate
    expert = CertifiedExpert(cert, t_env)
    for seed in range(3):
        obs, info = t_env.reset(seed=seed)
        assert cert.initial_set.contains(info["object_pose"]), seed
        np.testing.assert_allclose(info["fingers"], cert.waypoints[0], atol=1e-9)
        done = False
        while not done:
            obs, _, terminated, truncated, info = t_env.step(expert.act(obs))
            done = terminated or truncated
        assert info["is_success"], seed


def test_plan_mip_and_other_shapes_select_their_shipped_files():
    env = gym.make(ID, shape="square", plan="mip", obs_type="state")
    assert env.unwrapped.plan_certificate.digest() == get_plan("square").digest()
    assert env.unwrapped.config.obs_type == "state"
    assert json.loads(env.spec.to_json())["kwargs"]["plan"] == "mip"
    env.close()


@pytest.mark.parametrize("kwargs, match", [
    ({"plan": "biggest"}, "plan must be one of 'largest', 'mip'"),
    ({"shape": "random:3"}, "no largest-set certificate ships for 'random:3'.*plan='mip'"),
    ({"certificate": "x.json"}, "takes its certificate from plan="),
])
def test_bad_requests_are_refused_with_the_reason(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ID, **kwargs)


def test_the_certified_id_passes_the_gymnasium_checker():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(ID, render_mode="rgb_array")
        check_env(env.unwrapped)
    env.close()


def test_library_plan_and_expert_env_default_to_the_largest_set():
    assert PLAN_CHOICES[0] == "largest"
    assert library_plan("T").digest() == largest_plan("T").digest()
    assert library_plan("T", "mip").digest() == get_plan("T").digest()
    _, expert = expert_env("T")
    assert expert.certificate.digest() == largest_plan("T").digest()
    _, expert = expert_env("T", plan="mip")
    assert expert.certificate.digest() == get_plan("T").digest()


def test_library_plan_refuses_what_it_cannot_select():
    with pytest.raises(ValueError, match="plan must be one of 'largest', 'mip'"):
        library_plan("T", "biggest")
    with pytest.raises(ValueError, match="needs a library shape name"):
        library_plan(get_shape("T"), "largest")
    with pytest.raises(ValueError, match="no largest-set certificate ships for 'random:3'.*plan='mip'"):
        library_plan("random:3")


def test_the_demo_takes_the_largest_set_unless_told_otherwise():
    shape = get_shape("T")
    cert, source = obtain_certificate(shape, DemoConfig(), log=lambda _: None)
    assert cert.digest() == largest_plan("T").digest() and "largest-set" in source
    cert, source = obtain_certificate(shape, DemoConfig(plan="mip"), log=lambda _: None)
    assert cert.digest() == get_plan("T").digest() and "MIP" in source
    # every library shape ships a largest-set file today; the demo falls back to the MIP one otherwise
    names = [p for p, _ in shipped_candidates("T", "largest")]
    assert names[0].parent == LARGEST_DIR and len(names) == 2
    with pytest.raises(ValueError, match="plan must be"):
        DemoConfig(plan="biggest")


def test_the_certified_env_pickles_and_vectorises(t_env):
    import pickle

    t_env.reset(seed=1)
    copy = pickle.loads(pickle.dumps(t_env))
    assert copy.unwrapped.plan_certificate.digest() == t_env.unwrapped.plan_certificate.digest()
    action = np.full(t_env.action_space.shape, 0.3, np.float32)
    np.testing.assert_array_equal(t_env.step(action)[0], copy.step(action)[0])
    venv = gym.make_vec(ID, num_envs=2, vectorization_mode="sync")
    assert venv.reset(seed=0)[0].shape == (2, *t_env.observation_space.shape)
    venv.close()
